"""Auditing a certificate file: signature over the exact bytes, schema, candidate hash, the
internal arithmetic, and optionally a full re-check that compares per-cell decisions and ε and
re-proves the recorded witnesses and zero points (hex bounds only on a matching environment).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from abfcert import attest
from abfcert.check.cells import UNDECIDED, VIOLATION, probe_point
from abfcert.check.environment import environment, fingerprint
from abfcert.check.settings import Settings
from abfcert.errors import InputError, VerificationError
from abfcert.schema import certificate as cm
from abfcert.schema import sha256_hex, validate


@dataclass(frozen=True)
class Finding:
    name: str
    passed: bool
    detail: str


@dataclass
class VerifyReport:
    findings: list[Finding] = field(default_factory=list)
    keyid: str = ""
    key_trusted: bool = False
    example_key: bool = False
    predicate: cm.Predicate | None = None
    statement: dict[str, object] | None = None

    @property
    def ok(self) -> bool:
        return all(f.passed for f in self.findings)

    def add(self, name: str, passed: bool, detail: str) -> None:
        self.findings.append(Finding(name, passed, detail))


def open_certificate(
    envelope: bytes, trusted: list[Ed25519PublicKey] | None
) -> tuple[attest.Verified, cm.Predicate]:
    """Signature first (over the exact bytes), then the schema."""
    v = attest.verify(envelope, trusted)
    st = v.statement
    if st.get("predicateType") != cm.PREDICATE_TYPE:
        raise VerificationError(
            f"predicateType is {st.get('predicateType')!r}, expected {cm.PREDICATE_TYPE}",
            field="schema",
        )
    pred = st.get("predicate")
    if isinstance(pred, dict) and pred.get("schema_version") != cm.CERTIFICATE_VERSION:
        raise InputError(
            f"certificate schema_version {pred.get('schema_version')!r} is not supported (expected {cm.CERTIFICATE_VERSION})",
            field="certificate.predicate.schema_version",
        )
    try:
        statement = validate(cm.Statement, st, what="certificate")
    except InputError as exc:
        raise VerificationError(exc.message, field=exc.field or "schema") from None
    return v, statement.predicate


def arithmetic(pred: cm.Predicate) -> list[Finding]:
    """Internal consistency: counts add up, ε recomputes, decisions match, verdict follows."""
    from abfcert.check.run import decode_decisions

    out: list[Finding] = []
    c = pred.counts
    total = pred.grid.total
    out.append(
        Finding(
            "counts: cells",
            c.outside + c.inside + c.boundary == total,
            f"{c.outside} + {c.inside} + {c.boundary} vs {total}",
        )
    )
    out.append(
        Finding(
            "counts: boundary",
            c.certified + c.uncertified == c.boundary,
            f"{c.certified} + {c.uncertified} vs {c.boundary}",
        )
    )
    out.append(
        Finding(
            "counts: uncertified",
            c.undecided + c.violation == c.uncertified,
            f"{c.undecided} + {c.violation} vs {c.uncertified}",
        )
    )
    e = pred.epsilon
    ok_num = e.numerator == c.uncertified and e.denominator == c.uncertified + c.certified_with_zero
    out.append(Finding("epsilon: terms", ok_num, f"{e.numerator}/{e.denominator}"))
    eps = e.numerator / e.denominator if e.denominator else None
    out.append(Finding("epsilon: value", eps == e.cells, f"{e.cells} vs {eps}"))
    cls_ok = (
        sum(k.uncertified for k in e.per_class) == e.numerator
        and sum(k.denominator for k in e.per_class) == e.denominator
    )
    vals = [k.epsilon for k in e.per_class if k.epsilon is not None]
    vmax = max(vals) if vals else eps
    out.append(Finding("epsilon: classes", cls_ok and vmax == e.verdict_value, f"max class {vmax}"))
    try:
        codes = decode_decisions(pred.decisions, total)
        import hashlib

        dig = hashlib.sha256(codes.tobytes()).hexdigest()
        counted = [int((codes == k).sum()) for k in range(5)]
        dec_ok = (
            codes.size == total
            and dig == pred.decisions.sha256 == pred.digests.decisions_sha256
            and counted == [c.outside, c.inside, c.certified, c.undecided, c.violation]
        )
        out.append(Finding("decisions", dec_ok, "per-cell codes match the counts and digest"))
    except Exception as exc:
        out.append(Finding("decisions", False, f"cannot decode: {exc}"))
    v = pred.verdict
    failing = (
        (not pred.separation.proved)
        or (not pred.enclosure.proved)
        or (pred.cross_check.performed and pred.cross_check.passed is False)
        or pred.condition.interior_failures > 0
    )
    if failing or v.epsilon is None:
        expected = "rejected"
    elif v.epsilon == 0:
        expected = "barrier"
    elif v.epsilon <= v.epsilon_max:
        expected = "almost-barrier"
    else:
        expected = "rejected"
    out.append(
        Finding(
            "verdict",
            v.klass == expected and v.epsilon == e.verdict_value,
            f"{v.evidence} {v.klass} (expected class {expected})",
        )
    )
    if pred.settings.mode == "sampled":
        out.append(
            Finding("evidence", v.evidence == "estimated", "sampled mode must be 'estimated'")
        )
    return out


def recheck(
    pred: cm.Predicate,
    candidate_bytes: bytes,
    *,
    workers: int = 1,
    transitions: bytes | None = None,
) -> list[Finding]:
    """Re-run the check with the recorded settings; compare decisions and ε; re-prove the
    recorded witnesses and zero points. A sampled-mode certificate is re-estimated from the
    same transitions (their digest must match the certificate's)."""
    from abfcert.check.bounds import point_value_bounds
    from abfcert.check.grid import Grid
    from abfcert.check.run import check_candidate
    from abfcert.check.witness import verify_witness

    st = pred.settings
    s = Settings(
        mode=st.mode,
        depth=st.depth,
        tau=st.tau,
        epsilon_max=st.epsilon_max,
        epsilon_max_source=st.epsilon_max_source,
        require=(st.require[0], st.require[1]),
        witness_depth=st.witness_depth,
        max_leaves_per_cell=st.max_leaves_per_cell,
        tight=st.tight,
        near_boundary_only=st.near_boundary_only,
        search=False,
        workers=workers,
    )
    if float(st.tau).hex() != st.tau_hex:
        return [Finding("recheck: settings", False, "tau and tau_hex disagree")]
    out: list[Finding] = []
    if st.mode == "sampled":
        if transitions is None:
            raise InputError("--recheck of a sampled-mode certificate needs its --transitions")
        from abfcert.check.sampled import check_sampled

        recorded = pred.sampled.transitions_sha256 if pred.sampled else None
        if sha256_hex(transitions) != recorded:
            return [
                Finding(
                    "recheck: transitions",
                    False,
                    "the transitions' sha256 differs from the certificate's",
                )
            ]
        res = check_sampled(candidate_bytes, transitions, s)
    else:
        res = check_candidate(candidate_bytes, s)
    p = res.problem
    # re-prove the recorded witnesses
    ws = pred.witnesses
    status = res.cells.status.copy()
    if ws:
        blo = np.array([[float.fromhex(x) for x in w.box_hex[0]] for w in ws])
        bhi = np.array([[float.fromhex(x) for x in w.box_hex[1]] for w in ws])
        pm = np.array([[float.fromhex(x) for x in w.p_minus_hex] for w in ws])
        pp = np.array([[float.fromhex(x) for x in w.p_plus_hex] for w in ws])
        fixed = np.tile(p.var_lo, (len(ws), 1))
        for k, w in enumerate(ws):
            for name, val in w.fixed.items():
                fixed[k, p.variables.index(name)] = val
        good = verify_witness(p, blo, bhi, pm, pp, fixed)
        cells = np.array([w.cell for w in ws])
        grid = Grid.build(p.candidate.domain.lo, p.candidate.domain.hi, p.candidate.grid.cells)
        clo, chi = grid.boxes(cells)
        within = (clo <= blo).all(1) & (bhi <= chi).all(1)
        ok = good & within & (status[cells] == UNDECIDED)
        out.append(
            Finding(
                "recheck: witnesses",
                bool(ok.all()),
                f"{int(ok.sum())} of {len(ws)} re-proved in their cells",
            )
        )
        status[cells[ok]] = VIOLATION
    import hashlib

    dig = hashlib.sha256(status.astype(np.uint8).tobytes()).hexdigest()
    out.append(
        Finding(
            "recheck: decisions",
            dig == pred.digests.decisions_sha256,
            "per-cell decisions identical"
            if dig == pred.digests.decisions_sha256
            else "per-cell decisions differ",
        )
    )
    n_unc = int(((status == UNDECIDED) | (status == VIOLATION)).sum())
    rp = res.predicate
    out.append(
        Finding(
            "recheck: epsilon",
            n_unc == pred.epsilon.numerator and rp.epsilon.denominator == pred.epsilon.denominator,
            f"{n_unc}/{rp.epsilon.denominator} vs {pred.epsilon.numerator}/{pred.epsilon.denominator}",
        )
    )
    # zero points
    zs = pred.zero_points_sample
    if zs:
        grid = Grid.build(p.candidate.domain.lo, p.candidate.domain.hi, p.candidate.grid.cells)
        cells = np.array([z.cell for z in zs])
        lo, hi = grid.boxes(cells)
        neg = np.array([z.pair // 64 for z in zs])
        pos = np.array([z.pair % 64 for z in zs])
        xn = np.stack(
            [probe_point(lo[i : i + 1], hi[i : i + 1], int(neg[i]))[0] for i in range(len(zs))]
        )
        xp = np.stack(
            [probe_point(lo[i : i + 1], hi[i : i + 1], int(pos[i]))[0] for i in range(len(zs))]
        )
        _, vn_hi = point_value_bounds(p, xn)
        vp_lo, _ = point_value_bounds(p, xp)
        zok = (vn_hi < 0) & (vp_lo > 0)
        out.append(
            Finding(
                "recheck: zero points", bool(zok.all()), f"{int(zok.sum())} of {len(zs)} re-proved"
            )
        )
    same_env = fingerprint(environment()) == pred.checker.fingerprint
    if same_env:
        out.append(
            Finding(
                "recheck: hex bounds",
                rp.digests.bounds_sha256 == pred.digests.bounds_sha256,
                "bounds bit-identical (same environment)",
            )
        )
    else:
        out.append(
            Finding(
                "recheck: hex bounds",
                True,
                "skipped: another environment (decisions compared instead)",
            )
        )
    out.append(
        Finding(
            "recheck: verdict",
            (rp.verdict.evidence, rp.verdict.klass) == (pred.verdict.evidence, pred.verdict.klass),
            f"{rp.verdict.evidence} {rp.verdict.klass}",
        )
    )
    return out


def verify_certificate(
    envelope: bytes,
    *,
    candidate: bytes | None = None,
    pubkey: Ed25519PublicKey | None = None,
    do_recheck: bool = False,
    workers: int = 1,
    transitions: bytes | None = None,
) -> VerifyReport:
    """All the checks; failures are findings (the report says which), bad input raises."""
    rep = VerifyReport()
    try:
        v, pred = open_certificate(envelope, [pubkey] if pubkey is not None else None)
    except VerificationError as exc:
        rep.add(str(exc.field or "signature"), False, exc.message)
        return rep
    rep.keyid, rep.key_trusted, rep.example_key = v.keyid, v.key_trusted, v.is_example_key
    rep.predicate, rep.statement = pred, v.statement
    rep.add("signature", True, f"Ed25519 over the exact payload bytes, key {v.keyid[:16]}…")
    rep.add("schema", True, f"{cm.CERTIFICATE_VERSION} in an in-toto Statement v1")
    subj = v.statement.get("subject")
    digest = None
    if isinstance(subj, list) and subj and isinstance(subj[0], dict):
        digest = subj[0].get("digest", {}).get("sha256")
    rep.add(
        "subject",
        digest == pred.candidate.sha256,
        "statement subject digest equals the predicate's candidate digest",
    )
    if candidate is not None:
        h = sha256_hex(candidate)
        rep.add(
            "candidate hash",
            h == pred.candidate.sha256,
            f"sha256 {h[:16]}… {'matches' if h == pred.candidate.sha256 else 'differs from'} the certificate",
        )
    for f in arithmetic(pred):
        rep.findings.append(f)
    if do_recheck:
        if candidate is None:
            raise InputError("--recheck needs the candidate (--candidate)")
        if rep.ok:
            try:
                rep.findings += recheck(pred, candidate, workers=workers, transitions=transitions)
            except VerificationError as exc:  # bad input (InputError) propagates: exit 2
                rep.add("recheck", False, exc.one_line())
    return rep
