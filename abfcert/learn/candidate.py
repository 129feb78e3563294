"""Assemble (and validate) the candidate document the checker certifies."""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime
from typing import Any

import numpy as np

from abfcert.learn.instance import STATES, Instance


def _timestamp() -> str:
    """Now, or ``SOURCE_DATE_EPOCH`` when set (reproducible builds: byte-identical files)."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    when = (
        datetime.fromtimestamp(int(epoch), UTC) if epoch and epoch.isdigit() else datetime.now(UTC)
    )
    return when.strftime("%Y-%m-%dT%H:%M:%SZ")


def _points(x: np.ndarray, limit: int) -> dict[str, Any]:
    if x.shape[0] > limit:
        x = x[np.linspace(0, x.shape[0] - 1, limit).astype(np.int64)]
    return {"dims": list(STATES), "points": [[float(v) for v in row] for row in x]}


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
) -> dict[str, Any]:
    """The candidate as a dict (validate with :func:`to_bytes`)."""
    samples: dict[str, Any] = {}
    if holdout is not None and holdout.size:
        samples["safe_holdout"] = _points(holdout, sample_limit)
    if unsafe_samples is not None and unsafe_samples.size:
        samples["unsafe"] = _points(unsafe_samples, sample_limit)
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
        "condition": {"kind": "boundary"},
        "loop": {"kind": "continuous"},
        "mode": {"kind": "interval"},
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
