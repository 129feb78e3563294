"""`abfcert check --scheduler` / `--dask-local` on the command line: one-line refusals before
any work (exit 2, nothing written), and certificates identical to the process pool's."""

from __future__ import annotations

import base64
import json
import socket
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from builders import to_bytes
from cases import leaking_arc
from click.testing import CliRunner

from abfcert.cli.main import cli

ARC = to_bytes(leaking_arc(2.0, 30))


def _run(tmp: Path, *extra: str) -> tuple[int, str, Path]:
    cand, out = tmp / "candidate.json", tmp / "cert.json"
    cand.write_bytes(ARC)
    args = ["check", str(cand), "-o", str(out), "--quiet", "--chunk-size", "7", *extra]
    res = CliRunner().invoke(cli, [*args, "--require", "proved rejected"])
    return res.exit_code, res.output, out


def _one_line_refusal(tmp: Path, *extra: str) -> str:
    code, output, out = _run(tmp, *extra)
    lines = [ln for ln in output.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), output
    assert not out.exists() and "Traceback" not in output
    return lines[0]


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])  # nothing listens once it is closed


@pytest.mark.parametrize(
    ("address", "needle"),
    [
        ("foo", "not of the form tcp://HOST:PORT"),
        ("tcp://127.0.0.1", "not of the form tcp://HOST:PORT"),
        ("http://127.0.0.1:8786", "the scheme must be one of tcp"),
        ("tcp://127.0.0.1:99999", "is not a scheduler address"),
        ("tcp://127.0.0.1:{closed}", "cannot reach a Dask scheduler at tcp://127.0.0.1:"),
    ],
)
def test_a_bad_scheduler_is_refused_in_one_line(tmp_path: Path, address: str, needle: str) -> None:
    pytest.importorskip("distributed")
    line = _one_line_refusal(tmp_path, "--scheduler", address.format(closed=_closed_port()))
    assert needle in line and "--scheduler" in line, line


def test_without_the_extra_dask_local_names_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` now fails
    line = _one_line_refusal(tmp_path, "--dask-local", "2")
    assert "--dask-local needs the dask extra" in line and "pip install 'abfcert[dask]'" in line


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--workers", "2", "--dask-local", "2"], "--workers and --dask-local exclude each other"),
        (["--workers", "2", "--scheduler", "tcp://h:1"], "--workers and --scheduler exclude"),
        (["--scheduler", "tcp://h:1", "--dask-local", "2"], "--scheduler and --dask-local exclude"),
        (["--dask-local", "2", "--mode", "sampled"], "the sampled mode runs in this process"),
        (["--dask-local", "0"], "0 is not in the range"),
    ],
)
def test_conflicting_engine_options_are_refused(
    tmp_path: Path, extra: list[str], needle: str
) -> None:
    assert needle in _one_line_refusal(tmp_path, *extra)


def _payload(cert: Path) -> dict[str, object]:
    pred = json.loads(base64.b64decode(json.loads(cert.read_bytes())["payload"]))
    pred["predicate"].pop("issued_at")
    pred["predicate"].pop("timings")
    return pred  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        yield str(cluster.scheduler_address)


@pytest.mark.dask
def test_certificates_from_dask_equal_the_process_pools(tmp_path: Path, scheduler: str) -> None:
    pool, dask_remote, dask_local = (tmp_path / n for n in ("pool", "remote", "local"))
    for d in (pool, dask_remote, dask_local):
        d.mkdir()
    code, output, ref = _run(pool, "--workers", "2")
    assert code == 0 and "wall time" in output and " on Dask" not in output, output
    code, output, remote = _run(dask_remote, "--scheduler", scheduler)
    assert code == 0 and f"on Dask scheduler {scheduler}, 2 workers" in output, output
    code, output, local = _run(dask_local, "--dask-local", "1")
    assert code == 0 and "on Dask LocalCluster, 1 worker" in output, output
    assert _payload(remote) == _payload(ref) == _payload(local)
