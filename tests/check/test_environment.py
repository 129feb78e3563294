"""The environment fingerprint decides whether a recheck compares hex bounds: it must change
with what changes the bounds' last bits (the CPU, numpy's SIMD dispatch), and a recheck in
another environment compares decisions only."""

from __future__ import annotations

import pytest
from builders import to_bytes
from cases import leaking_arc

from abfcert.check import environment as envmod
from abfcert.check.recheck import recheck
from abfcert.check.run import check_candidate
from abfcert.check.settings import Settings

ARC = to_bytes(leaking_arc(2.0, 30))


def test_the_environment_names_the_cpu_and_its_simd_dispatch() -> None:
    env = envmod.environment()
    assert env["cpu"] and env["simd"]
    assert envmod.fingerprint({**env, "simd": env["simd"] + " X"}) != envmod.fingerprint(env)
    assert envmod.fingerprint({**env, "cpu": "another"}) != envmod.fingerprint(env)


def _findings(fingerprint: str | None = None) -> dict[str, tuple[bool, str]]:
    pred = check_candidate(ARC, Settings(workers=1)).predicate
    if fingerprint is not None:
        pred = pred.model_copy(
            update={"checker": pred.checker.model_copy(update={"fingerprint": fingerprint})}
        )
    return {f.name: (f.passed, f.detail) for f in recheck(pred, ARC)}


def test_a_recheck_in_the_same_environment_compares_hex_bounds() -> None:
    passed, detail = _findings()["recheck: hex bounds"]
    assert passed and "bit-identical" in detail


@pytest.mark.parametrize("what", ["cpu", "simd"])
def test_a_recheck_on_another_cpu_compares_decisions_only(what: str) -> None:
    env = envmod.environment()
    other = envmod.fingerprint({**env, what: "another"})
    found = _findings(other)
    assert found["recheck: hex bounds"] == (
        True,
        "skipped: another environment (decisions compared instead)",
    )
    assert found["recheck: decisions"][0]
