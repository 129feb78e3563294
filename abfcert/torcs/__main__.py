"""``python -m abfcert.torcs``: the ``abfcert torcs`` commands before the main CLI has them."""

from abfcert.torcs.cli import main

main()
