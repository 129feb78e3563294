"""A monitor file as the report's monitor section (:class:`abfcert.report.monitor.MonitorView`).

The monitor is verified (signature, schema, levels) and must have been built from the very
certificate being reported (the SHA-256 of its bytes); the section shows the monitor's claim,
its numbers and its levels, and a base cell counts as *flagged* when any of its sub-cells may
reach danger within the horizon.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from abfcert.errors import InputError, VerificationError
from abfcert.monitor.runtime import Monitor
from abfcert.report.monitor import MonitorView
from abfcert.schema import sha256_hex


def flagged_cells(levels: np.ndarray, refine: tuple[int, ...], steps: int) -> np.ndarray:
    """Per base cell (flat, C order): does any of its sub-cells have a level in 1 … N?"""
    shape = levels.shape
    coarse = tuple(n // r for n, r in zip(shape, refine, strict=True))
    split = [x for n, r in zip(coarse, refine, strict=True) for x in (n, r)]
    may = ((levels >= 1) & (levels <= steps)).reshape(split)
    return np.asarray(may.any(axis=tuple(range(1, 2 * len(shape), 2))).ravel(), dtype=bool)


def monitor_view(
    monitor: bytes, certificate: bytes, trusted_keys: Sequence[Ed25519PublicKey] | None = None
) -> MonitorView:
    """The report's view of a monitor file (see the module doc); :class:`InputError` when it
    does not verify or belongs to another certificate."""
    try:
        mon = Monitor.from_bytes(monitor, trusted_keys)
    except VerificationError as exc:
        raise InputError(f"the monitor file does not verify: {exc.one_line()}") from None
    p = mon.predicate
    digest = sha256_hex(certificate)
    if p.certificate.sha256 != digest:
        raise InputError(
            f"the monitor was built from another certificate (it records sha256 "
            f"{p.certificate.sha256}, this certificate is {digest})",
            field="monitor",
        )
    c, n = p.counts, p.horizon.steps
    inside = c.safe_for_horizon + c.may_reach
    share = c.safe_for_horizon / inside if inside else 0.0
    refine = tuple(p.grid.refine)
    key = (
        "the public EXAMPLE key (integrity, not authority)"
        if mon.example_key
        else f"key {mon.keyid[:16]}…" + ("" if mon.key_trusted else " (not a trusted key)")
    )
    rows = (
        (
            "horizon",
            f"N = {n} control periods of Δt = {p.horizon.dt:g} s ({p.horizon.seconds:g} s)",
        ),
        ("loop", p.assumptions.loop_text),
        (
            "monitor grid",
            f"{' × '.join(map(str, p.grid.monitor_cells))} sub-cells (each certificate cell "
            f"split {' × '.join(map(str, refine))})",
        ),
        (
            "safe for the horizon",
            f"{c.safe_for_horizon:,} of {inside:,} sub-cells ({100 * share:.1f} %)",
        ),
        ("may reach danger within it", f"{c.may_reach:,} sub-cells"),
        ("assumptions", "; ".join(p.assumptions.statements)),
        ("monitor signature", key),
    )
    return MonitorView(
        horizon_steps=n,
        flagged=flagged_cells(mon.levels, refine, n),
        dt=p.horizon.dt,
        description=(
            "Built from this certificate: for every state at a sampling instant, the number of "
            "control periods for which the closed loop provably stays away from danger "
            "(leaking and outside cells, the domain's edge) under every disturbance in its "
            "box, computed by sound backward reachability over the cells."
        ),
        levels=mon.levels,
        edges=mon.grid.edges,
        refine=refine,
        claim=p.claim,
        rows=rows,
    )
