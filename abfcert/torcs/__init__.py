"""Real TORCS as a black-box simulator (the ``torcs`` extra).

- :mod:`~abfcert.torcs.setup` / :mod:`~abfcert.torcs.doctor`: install and diagnose.
- :mod:`~abfcert.torcs.bridge`: one TORCS process driven in lock step (no gymnasium needed).
- :mod:`~abfcert.torcs.env`: the gymnasium env ``abfcert/TorcsPathTracking-v0``.
- :mod:`~abfcert.torcs.observe`: observation, commands and reward shared by everything.
- :mod:`~abfcert.torcs.policy`: the exported MLP policy, evaluated in numpy;
  :mod:`~abfcert.torcs.export` writes it from an SB3 actor.
- :mod:`~abfcert.torcs.evaluate`: lap statistics of a policy.
- :mod:`~abfcert.torcs.record` / :mod:`~abfcert.torcs.driver`: transition datasets and the
  answers to the checker's queries.
- :mod:`~abfcert.torcs.train`: SAC training (needs torch and stable-baselines3).

The checker never imports this package.
"""
