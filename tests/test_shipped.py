"""Every shipped certificate re-checks on this code: same per-cell decisions, ε, verdict, and
(on the machine that produced it) bit-identical bounds. A change to the checker that alters a
shipped result must regenerate the file with its documented command."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from abfcert.api import verify
from abfcert.attest import parse_envelope
from abfcert.report.files import shipped_certificates, shipped_layout

REPO = Path(__file__).resolve().parents[1]
SHIPPED = [
    (cert, cand)
    for cert in shipped_certificates(REPO / "certificates")
    if (cand := shipped_layout(cert)[0]) is not None
]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("cert", "cand"), SHIPPED, ids=[str(c.relative_to(REPO / "certificates")) for c, _ in SHIPPED]
)
def test_shipped_certificate_rechecks(cert: Path, cand: Path) -> None:
    pred = json.loads(parse_envelope(cert.read_bytes()).payload_bytes())["predicate"]
    transitions = None
    if pred["settings"]["mode"] != "interval":  # estimated from the transitions shipped beside it
        transitions = cert.with_name(cert.name.removesuffix(".cert.json") + ".transitions.json")
        assert transitions.is_file(), f"{cert.name}: no {transitions.name} to recheck it from"
    rep = verify(cert, candidate=cand, recheck=True, transitions=transitions, workers=2)
    failed = [f"{f.name}: {f.detail}" for f in rep.findings if not f.passed]
    assert not failed, failed
