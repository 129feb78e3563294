"""The learner (the ``learn`` extra): the paper's §IV pipeline in torch.

gymnasium environment → SAC policy → safe rollouts and kNN-labelled unsafe states → barrier
trained with loss (5) → adversarial loop against the independent checker → candidate.json.
The checker never imports this package; this package calls the checker's Python API.
"""

from __future__ import annotations
