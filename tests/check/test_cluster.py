"""Dask as the engine of the cell pipeline: the same payload as the process pool, byte for
byte; a worker killed mid-run is survived with the same payload; lost results fail loudly; the
workers' environment is checked. One LocalCluster of 2 single-threaded workers for the module."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from builders import to_bytes
from cases import leaking_arc
from engines import KillAlways, KillOnce, wrapping

from abfcert.attest import canonicalize
from abfcert.check.run import check_candidate
from abfcert.check.settings import Settings

pytest.importorskip("distributed")
pytestmark = pytest.mark.dask

from abfcert.check.cluster import open_engine  # noqa: E402
from abfcert.check.cluster.engine import DaskEngine  # noqa: E402
from abfcert.check.coverage import CoverageError  # noqa: E402
from abfcert.errors import ClusterError  # noqa: E402

ARC = to_bytes(leaking_arc(2.0, 30))  # 900 cells; open cells that refine into violations
S = Settings(chunk_size=7, workers=2)  # 129 chunks, so that tasks interleave on the workers


def payload(res: object) -> bytes:
    """The canonical payload without the issue time and the timings."""
    st = json.loads(json.dumps(res.statement))  # type: ignore[attr-defined]
    st["predicate"].pop("issued_at")
    st["predicate"].pop("timings")
    return canonicalize(st)


@pytest.fixture(scope="module")
def engine() -> Iterator[DaskEngine]:
    with open_engine(local=2) as e:
        yield e


@pytest.fixture(scope="module")
def reference() -> bytes:
    return payload(check_candidate(ARC, S))  # the process pool of 2 forked workers


def test_payload_is_byte_identical_to_the_process_pool(
    engine: DaskEngine, reference: bytes
) -> None:
    seen: list[tuple[int, int]] = []
    res = check_candidate(ARC, S, engine=engine, progress=lambda d, n: seen.append((d, n)))
    assert res.predicate.counts.violation > 0 and res.cells.opened > 0  # both phases ran
    assert payload(res) == reference
    # progress from the scheduler: every task of both phases reported, ending at the totals
    assert (900, 900) in seen and seen[-1] == (res.cells.opened, res.cells.opened)
    assert len(seen) == 129 + 1
    assert engine.describe() == "Dask LocalCluster, 2 workers"


def test_a_worker_killed_mid_run_is_survived(
    engine: DaskEngine, reference: bytes, tmp_path: Path
) -> None:
    marker = str(tmp_path / "killed")
    killing = wrapping(engine, wrap=lambda fn: KillOnce(fn, marker))
    res = check_candidate(ARC, S, engine=killing)
    # one worker died in each phase (its pid is in the marker), and nothing changed
    died = {p.name: int(p.read_text()) for p in tmp_path.iterdir()}
    assert set(died) == {"killed-chunk_task", "killed-refine_task"}
    assert payload(res) == reference
    engine.client.wait_for_workers(2, timeout=60)  # the nanny restarted the dead worker


def test_a_task_that_keeps_killing_its_workers_stops_the_check_in_one_line() -> None:
    import dask

    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),
        open_engine(local=1) as one,
        pytest.raises(
            ClusterError, match=r"^1 Dask worker died running task 'abfcert-\S+-\d+' \(distributed"
        ),
    ):
        check_candidate(ARC, S, engine=wrapping(one, wrap=KillAlways))


def test_a_result_lost_on_the_way_fails_loudly(engine: DaskEngine) -> None:
    dropping = wrapping(engine, change=lambda r: r[:3] + r[4:])
    with pytest.raises(CoverageError, match="7 missing"):
        check_candidate(ARC, S, engine=dropping)


def test_a_worker_in_another_environment_is_refused(
    engine: DaskEngine, monkeypatch: pytest.MonkeyPatch
) -> None:
    import abfcert.check.cluster.identity as ident

    # this process claims another numpy; the workers (other processes) report their real one
    real = ident.environment
    monkeypatch.setattr(ident, "environment", lambda: {**real(), "numpy": "0.0.0"})
    with pytest.raises(ClusterError, match=r"another environment: numpy 2\.\S+ \(this machine: 0"):
        open_engine(client=engine.client)
    assert engine.client.status == "running"  # the caller's client is left open


def test_a_late_worker_in_another_environment_refuses_its_tasks() -> None:
    from abfcert.check.cluster.plugin import CandidatePlugin

    plugin = CandidatePlugin(ARC, S)
    plugin.expected = {**plugin.expected, "abfcert": "0.0.0"}
    with pytest.raises(ClusterError, match="another environment than the client: abfcert"):
        plugin.state()


def test_the_plugin_ships_bytes_not_a_compiled_problem() -> None:
    from distributed.protocol.pickle import dumps, loads

    from abfcert.check.cluster.plugin import CandidatePlugin

    plugin = CandidatePlugin(ARC, S)
    plugin.state()  # compiled here
    shipped = loads(dumps(plugin))  # as Dask sends it to a worker
    assert shipped._state is None and shipped.candidate_bytes == ARC
    assert shipped.state().grid.n_cells == 900


def test_the_python_api_runs_on_the_callers_client(engine: DaskEngine, reference: bytes) -> None:
    import abfcert

    with open_engine(client=engine.client) as attached:
        cert = abfcert.check(ARC, settings=S, engine=attached)
        assert attached.describe().startswith("Dask scheduler tcp://127.0.0.1:")
    assert payload(cert.result) == reference
    assert engine.client.status == "running"  # closing the attached engine kept it open
