"""Every shipped certificate re-checks on this code: same per-cell decisions, ε, verdict, and
(on the machine that produced it) bit-identical bounds. A change to the checker that alters a
shipped result must regenerate the file with its documented command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from abfcert.api import verify
from abfcert.attest import parse_envelope
from abfcert.report.files import shipped_certificates, shipped_layout
from abfcert.schema import sha256_hex

REPO = Path(__file__).resolve().parents[1]
SHIPPED = [
    (cert, cand)
    for cert in shipped_certificates(REPO / "certificates")
    if (cand := shipped_layout(cert)[0]) is not None
]


# Sampled certificates whose transitions are too large to ship (142,312 of them, 19 MB): the
# documented driver regenerates them (``check --emit-queries`` then ``drive`` with these
# substeps). On the machine that made them they are bit-identical and the recheck compares
# their digest with the certificate's. Elsewhere they are not: the MPC's answers go through
# LAPACK/BLAS (expm, the Riccati solve, the condensing) and OSQP's 1e-6 tolerance, so another
# CPU's kernels move the next states by up to 6e-8 (measured: AMD EPYC, AVX-512, OpenBLAS
# forced to Haswell / SkylakeX / Prescott kernels give three different digests). Then the
# answers are re-checked under the certificate's settings and every per-cell decision, ε and
# the verdict must be the certificate's (:func:`_same_decisions`).
REGENERATED = {"baselines/kinematic-mpc/sampled.cert.json": 2}

# Certificates whose whole re-check takes most of an hour (the 5-D grid): a seeded sample of
# their boundary cells is re-run instead (``verify --recheck-sample``), with every other audit.
SAMPLE_RECHECKED = {"dynamic-5d/interval.cert.json": 200, "dynamic-5d/affine.cert.json": 200}


def _regenerate(cand: Path, substeps: int, tmp: Path) -> Path:
    from click.testing import CliRunner

    from abfcert.cli.main import cli

    q, t = tmp / "queries.json", tmp / "transitions.json"
    runner = CliRunner()
    res = runner.invoke(cli, ["check", str(cand), "--mode", "sampled", "--emit-queries", str(q)])
    assert res.exit_code == 0, res.output
    args = ["drive", str(q), "--candidate", str(cand), "--substeps", str(substeps), "-o", str(t)]
    res = runner.invoke(cli, args)
    assert res.exit_code == 0, res.output
    return t


def _same_decisions(cert: Path, cand: Path, transitions: Path) -> None:
    """The certificate verifies (signature, schema, candidate, arithmetic) and the regenerated
    answers, checked under its recorded settings, give its decisions, ε and verdict."""
    from abfcert.check.decisions import decode_decisions
    from abfcert.check.recheck import recorded_settings
    from abfcert.check.sampled import check_sampled
    from abfcert.schema import certificate as cm

    rep = verify(cert, candidate=cand)
    assert all(f.passed for f in rep.findings), [f.detail for f in rep.findings if not f.passed]
    payload = json.loads(parse_envelope(cert.read_bytes()).payload_bytes())["predicate"]
    pred = cm.Predicate.model_validate(payload)
    s = recorded_settings(pred.settings, 2, pred.witnesses)
    again = check_sampled(cand.read_bytes(), transitions.read_bytes(), s).predicate
    n = pred.grid.total
    before, after = decode_decisions(pred.decisions, n), decode_decisions(again.decisions, n)
    differ = np.nonzero(before != after)[0]
    assert differ.size == 0, f"{differ.size} cells decided otherwise, first {differ[:5].tolist()}"
    assert again.epsilon == pred.epsilon
    assert (again.verdict.evidence, again.verdict.klass) == (
        pred.verdict.evidence,
        pred.verdict.klass,
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    ("cert", "cand"), SHIPPED, ids=[str(c.relative_to(REPO / "certificates")) for c, _ in SHIPPED]
)
def test_shipped_certificate_rechecks(cert: Path, cand: Path, tmp_path: Path) -> None:
    pred = json.loads(parse_envelope(cert.read_bytes()).payload_bytes())["predicate"]
    transitions = None
    if pred["settings"]["mode"] != "interval":  # estimated from the transitions shipped beside it
        transitions = cert.with_name(cert.name.removesuffix(".cert.json") + ".transitions.json")
        key = str(cert.relative_to(REPO / "certificates"))
        if key in REGENERATED:
            assert not transitions.is_file(), f"{key}: shipped and regenerated both"
            pytest.importorskip("cvxpy", reason="the mpc driver needs the learn extra")
            transitions = _regenerate(cand, REGENERATED[key], tmp_path)
            if sha256_hex(transitions.read_bytes()) != pred["sampled"]["transitions_sha256"]:
                _same_decisions(cert, cand, transitions)
                return
        assert transitions.is_file(), f"{cert.name}: no {transitions.name} to recheck it from"
    sample = SAMPLE_RECHECKED.get(str(cert.relative_to(REPO / "certificates")), 0)
    rep = verify(
        cert,
        candidate=cand,
        recheck=not sample,
        recheck_sample=sample,
        transitions=transitions,
        workers=2,
    )
    failed = [f"{f.name}: {f.detail}" for f in rep.findings if not f.passed]
    assert not failed, failed
