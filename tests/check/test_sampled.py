"""The sampled mode: queries → driver → transitions → an *estimated* certificate."""

from __future__ import annotations

import json

import pytest
from builders import to_bytes
from cases import stable

from abfcert.check.sampled import _queries, check_sampled, emit_queries
from abfcert.check.settings import Settings
from abfcert.drivers.equations import answer
from abfcert.errors import InputError


def _candidate(accel: float = 1.0) -> bytes:
    c = stable()
    c["mode"] = {
        "kind": "sampled",
        "sampled": {
            "dt": 0.01,
            "jacobian_step": 0.001,
            "accel_bound": accel,
            "second_order_bound": 0.5,
        },
    }
    return to_bytes(c)


@pytest.fixture(scope="module")
def answered(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, dict]:  # type: ignore[type-arg]
    cand = _candidate()
    q = tmp_path_factory.mktemp("s") / "q.json"
    n = emit_queries(cand, q)
    assert n > 0
    ts = answer(cand, q.read_bytes())
    return cand, ts.model_dump(mode="json")


def test_sampled_mode_is_estimated_never_proved(answered) -> None:  # type: ignore[no-untyped-def]
    cand, ts = answered
    res = check_sampled(cand, json.dumps(ts).encode(), Settings(workers=1))
    pred = res.predicate
    assert pred.verdict.evidence == "estimated"
    assert "estimated" in pred.claim.text and "not proved" in pred.claim.text
    assert pred.sampled is not None and pred.sampled.cells_without_data == 0
    assert pred.settings.mode == "sampled" and pred.counts.violation == 0
    # the stable system certifies in sampled mode too (small cells, small constants)
    assert pred.epsilon.cells is not None and pred.epsilon.cells < 0.2


def test_cells_without_data_stay_uncertified(answered) -> None:  # type: ignore[no-untyped-def]
    cand, ts = answered
    keep = [i for i in range(len(ts["state"])) if i % 7]  # drop every 7th answer
    thin = dict(ts)
    for k in ("state", "next_state", "query"):
        thin[k] = [ts[k][i] for i in keep]
    res = check_sampled(cand, json.dumps(thin).encode(), Settings(workers=1))
    assert res.predicate.sampled is not None and res.predicate.sampled.cells_without_data > 0
    assert res.predicate.counts.uncertified >= res.predicate.sampled.cells_without_data


def test_asserted_constants_are_compared_with_the_data(answered) -> None:  # type: ignore[no-untyped-def]
    _, ts = answered
    small = _candidate(accel=1e-6)
    q = _queries  # same queries: the candidate differs only in its constants
    assert q is not None
    res = check_sampled(small, json.dumps(ts).encode(), Settings(workers=1))
    checks = res.predicate.sampled.constant_checks  # type: ignore[union-attr]
    assert checks and checks[0].agrees is False


def test_bad_transitions_are_refused(answered) -> None:  # type: ignore[no-untyped-def]
    cand, ts = answered
    wrong_dt = dict(ts, dt=0.02)
    with pytest.raises(InputError, match="dt"):
        check_sampled(cand, json.dumps(wrong_dt).encode(), Settings(workers=1))
    no_query = dict(ts, query=None)
    with pytest.raises(InputError, match="query"):
        check_sampled(cand, json.dumps(no_query).encode(), Settings(workers=1))
    with pytest.raises(InputError):
        check_sampled(cand, b"{", Settings(workers=1))


def test_driver_refuses_queries_of_another_candidate(tmp_path) -> None:  # type: ignore[no-untyped-def]
    q = tmp_path / "q.json"
    emit_queries(_candidate(), q)
    with pytest.raises(InputError, match="another candidate"):
        answer(_candidate(accel=2.0), q.read_bytes())


def test_sampled_certificates_recheck_from_their_transitions(answered) -> None:  # type: ignore[no-untyped-def]
    from abfcert import attest
    from abfcert.check.verify import verify_certificate

    cand, ts = answered
    data = json.dumps(ts).encode()
    res = check_sampled(cand, data, Settings(workers=1))
    env = attest.sign(res.statement, attest.load_private_key(attest.example_private_key_path()))
    rep = verify_certificate(env, candidate=cand, do_recheck=True, transitions=data)
    assert rep.ok, [f for f in rep.findings if not f.passed]
    with pytest.raises(InputError, match="transitions"):
        verify_certificate(env, candidate=cand, do_recheck=True)
    other = json.dumps(dict(ts, source="changed")).encode()
    rep = verify_certificate(env, candidate=cand, do_recheck=True, transitions=other)
    assert not rep.ok


def test_partial_observation_claim_names_the_nearest_recorded_state(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The sampled mode evaluates one hidden state per cell (the nearest recorded one): its
    claim must say so, never "every hidden state in H"."""
    from cases import partial_observation

    c = partial_observation(invariant=True, cells=20)
    c["mode"] = {
        "kind": "interval",
        "sampled": {
            "dt": 0.01,
            "jacobian_step": 0.001,
            "accel_bound": 1.0,
            "second_order_bound": 0.5,
        },
    }
    data = to_bytes(c)
    q = tmp_path / "q.json"
    emit_queries(data, q)
    ts = answer(data, q.read_bytes())
    res = check_sampled(data, ts.model_dump_json().encode(), Settings(workers=1))
    pred = res.predicate
    assert "nearest recorded full state" in pred.claim.text
    assert "every hidden state in H" not in pred.claim.text and "∀h ∈ H" not in pred.claim.symbols
    assert any("nearest recorded" in a for a in pred.claim.assumptions)
    # the verdict and the hidden section name that premise, not H's invariance, which the
    # sampled mode never uses
    assert pred.hidden.assumption is not None and "nearest recorded" in pred.hidden.assumption
    # the L check cannot see the hidden states' part of ẍ, and says so
    assert pred.sampled is not None
    assert "observed part only" in pred.sampled.constant_checks[0].name
    named = [r for r in pred.verdict.reasons if r.startswith("assumed, not proved")]
    assert named and all("nearest recorded" in r and "stay in H" not in r for r in named)
    from abfcert.report import render_html

    html, _ = render_html(res.statement, candidate=None, signature=None)
    assert "H invariant" not in html and "(not used)" in html
    # the interval mode's claim covers all of H
    from cases import run

    interval = run(c).predicate
    assert "every hidden state in H" in interval.claim.text


# (per-dimension field, the scalar it overrides, a value large enough to move every bound)
PER_DIM = [
    ("accel_bound_per_dim", "accel_bound", 50.0),
    ("second_order_bound_per_dim", "second_order_bound", 500.0),
]


def _per_dim(field: str, per: list[float] | None, value: float) -> bytes:
    """The test candidate with every sampled constant but Δt and δ zero, ``value`` for the
    scalar ``field`` overrides and ``per`` for ``field`` (absent when None)."""
    scalar = dict((f, s) for f, s, _ in PER_DIM)[field]
    c = json.loads(_candidate(0.0))
    c["mode"]["sampled"].update({s: 0.0 for _, s, _ in PER_DIM}, **{scalar: value})
    if per is not None:
        c["mode"]["sampled"][field] = per
    return to_bytes(c)


def _lie(cand: bytes, tmp_path, name: str):  # type: ignore[no-untyped-def]
    q = tmp_path / f"{name}.json"
    emit_queries(cand, q)
    ts = answer(cand, q.read_bytes())
    return check_sampled(cand, ts.model_dump_json().encode(), Settings(workers=1))


@pytest.mark.parametrize(("field", "scalar", "big"), PER_DIM)
def test_per_dimension_constants(tmp_path, field: str, scalar: str, big: float) -> None:  # type: ignore[no-untyped-def]
    """One L_j (or K_j) per barrier dimension replaces the one L (K) in component j: equal
    values give bit-identical bounds, and the per-dimension values, not the scalar, decide."""
    import numpy as np

    def lie(per: list[float] | None, value: float, name: str):  # type: ignore[no-untyped-def]
        return _lie(_per_dim(field, per, value), tmp_path, name)

    np.testing.assert_array_equal(
        lie(None, 3.0, "a").cells.lie_lo, lie([3.0, 3.0], 3.0, "b").cells.lie_lo
    )
    zero = lie(None, 0.0, "c")
    override = lie([0.0, 0.0], 1e6, "d")
    np.testing.assert_array_equal(zero.cells.lie_lo, override.cells.lie_lo)
    # one component at a time: a large value on a single dimension lowers every bound, less
    # than the same value on both
    one = lie([0.0, big], 0.0, "e")
    both = lie([big, big], 0.0, "f")
    assert (one.cells.lie_lo < zero.cells.lie_lo).all()
    assert (both.cells.lie_lo < one.cells.lie_lo).all()
    s = override.predicate.sampled
    assert s is not None
    dims = override.problem.dims
    assert {f"{field}[{d}]" for d in dims} <= set(s.constants) and field not in s.constants
    assert not any(k.startswith(field) for k in zero.predicate.sampled.constants)  # type: ignore[union-attr]
    names = [c.name.split(" vs")[0] for c in s.constant_checks]
    if field == "accel_bound_per_dim":  # each L_j is compared with the data's |(J f)_j|
        assert names == [f"accel_bound_per_dim L[{d}]" for d in dims]
    else:
        assert names == ["accel_bound L"]


@pytest.mark.parametrize("field", [f for f, _, _ in PER_DIM])
def test_per_dimension_constants_need_one_value_per_dimension(tmp_path, field: str) -> None:  # type: ignore[no-untyped-def]
    bad = _per_dim(field, [1.0, 1.0, 1.0], 1.0)
    q = tmp_path / "q.json"
    emit_queries(bad, q)
    ts = answer(bad, q.read_bytes())
    with pytest.raises(InputError, match=f"{field} has 3 values"):
        check_sampled(bad, ts.model_dump_json().encode(), Settings(workers=1))


def test_sampled_report_says_there_is_no_refinement(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from abfcert.report import render_html

    res = _lie(_candidate(), tmp_path, "r")
    html, _ = render_html(res.statement, candidate=None, signature=None)
    assert "no refinement" in html
