"""Assemble (and validate) the candidate document the checker certifies.

Sample sets are over the barrier's dimensions (held-out states are projected onto them); for
a barrier over observed dimensions the candidate also carries the hidden-state box H and,
optionally, recorded full states (the sampled mode's nearest-neighbour synthesis and the
share of recorded states outside H).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from typing import Any

import numpy as np

from abfcert.learn.instance import Instance


def _timestamp() -> str:
    """Now, or ``SOURCE_DATE_EPOCH`` when set (reproducible builds: byte-identical files)."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    when = (
        datetime.fromtimestamp(int(epoch), UTC) if epoch and epoch.isdigit() else datetime.now(UTC)
    )
    return when.strftime("%Y-%m-%dT%H:%M:%SZ")


def _points(x: np.ndarray, limit: int, dims: tuple[str, ...]) -> dict[str, Any]:
    if x.shape[0] > limit:
        x = x[np.linspace(0, x.shape[0] - 1, limit).astype(np.int64)]
    return {"dims": list(dims), "points": [[float(v) for v in row] for row in x]}


def build(
    instance: Instance,
    controller: dict[str, Any],
    barrier: dict[str, Any],
    *,
    name: str = "kinematic-sac-barrier",
    description: str = "",
    holdout: np.ndarray | None = None,
    unsafe_samples: np.ndarray | None = None,
    provenance: dict[str, Any] | None = None,
    notes: str = "",
    sample_limit: int = 5000,
    hidden: tuple[np.ndarray, np.ndarray] | None = None,
    full_states: np.ndarray | None = None,
    full_states_limit: int = 20_000,
    sampled_constants: Mapping[str, float | Sequence[float]] | None = None,
    hold_dt: float | None = None,
    precision: str | None = None,
) -> dict[str, Any]:
    """The candidate as a dict (validate with :func:`to_bytes`). ``holdout`` rows are full
    states (or already observations), ``unsafe_samples`` observations; ``hidden`` the box H
    (lo, hi over the instance's hidden states), ``full_states`` recorded full states;
    ``sampled_constants`` the sampled mode's constants (the candidate then carries them for
    the paper's estimate beside the interval mode it claims); ``hold_dt`` and ``precision``
    declare the loop as deployed (the control held over each period ``hold_dt``, the controller
    network executing in ``precision``), which the checker then certifies instead of the
    continuous-time loop of the exact network."""
    samples: dict[str, Any] = {}
    dims = instance.dims
    if holdout is not None and holdout.size:
        obs = instance.observe(holdout) if holdout.shape[1] == instance.n_states else holdout
        samples["safe_holdout"] = _points(obs, sample_limit, dims)
    if unsafe_samples is not None and unsafe_samples.size:
        samples["unsafe"] = _points(unsafe_samples, sample_limit, dims)
    if full_states is not None and full_states.size:
        samples["full_states"] = _points(full_states, full_states_limit, instance.states)
    hidden_block = {}
    if instance.hidden:
        if hidden is None:
            raise ValueError("a barrier over observed dimensions needs the hidden box H")
        hidden_block = {
            "hidden": {
                "dims": list(instance.hidden),
                "lo": [float(v) for v in hidden[0]],
                "hi": [float(v) for v in hidden[1]],
            }
        }
    mode: dict[str, Any] = {"kind": "interval"}
    if sampled_constants is not None:
        mode["sampled"] = {
            k: v if isinstance(v, float | int) else [float(x) for x in v]
            for k, v in sampled_constants.items()
        }
    if controller.get("kind") == "external":  # nothing to bound: estimated from transitions
        if sampled_constants is None:
            raise ValueError("an external controller needs the sampled mode's constants")
        mode["kind"] = "sampled"
    if precision is not None:
        controller = {**controller, "precision": precision}
    loop = {"kind": "continuous"} if hold_dt is None else {"kind": "zero_order_hold", "dt": hold_dt}
    prov = {"created_by": "abfcert.learn", "created_at": _timestamp()}
    prov.update(provenance or {})
    return {
        "schema_version": "abfcert/candidate/v1",
        "name": name,
        "description": description,
        "system": instance.system_block(),
        "controller": controller,
        "barrier": barrier,
        **instance.sets_block(),
        **hidden_block,
        "condition": {"kind": "boundary"},
        "loop": loop,
        "mode": mode,
        "samples": samples,
        "claims": {"notes": notes},
        "provenance": prov,
    }


def to_bytes(candidate: dict[str, Any]) -> bytes:
    """Serialise and validate with the checker's own schema (raises on any problem)."""
    from abfcert.schema import load_candidate

    data = (json.dumps(candidate, allow_nan=False, separators=(",", ":")) + "\n").encode()
    load_candidate(data)
    return data
