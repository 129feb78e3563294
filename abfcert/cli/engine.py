"""The engine options of ``abfcert check``: the process pool, or Dask.

``--workers N`` sizes the local process pool (the default engine); ``--scheduler ADDRESS``
runs the cell pipeline on an existing Dask cluster and ``--dask-local N`` on a LocalCluster of
N single-threaded worker processes. The three are mutually exclusive: a Dask cluster has the
workers it has, so a pool size beside it would be silently ignored. The options are checked
before any work (their form and the extra when parsed, the cluster itself before the first
cell), and every refusal is one line.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from abfcert.errors import InputError

if TYPE_CHECKING:
    from abfcert.check.cluster.engine import DaskEngine


def validate(
    *, scheduler: str | None, dask_local: int | None, workers: int | None, sampled: bool
) -> None:
    """Refuse conflicting engine options, a malformed address or a missing extra."""
    given = [
        o
        for o, v in (
            ("--workers", workers),
            ("--scheduler", scheduler),
            ("--dask-local", dask_local),
        )
        if v is not None
    ]
    if len(given) > 1:
        raise InputError(
            f"{' and '.join(given)} exclude each other: --workers sizes the local process pool, "
            "--scheduler and --dask-local run on a Dask cluster with the workers it has"
        )
    option = "--scheduler" if scheduler is not None else "--dask-local"
    if scheduler is None and dask_local is None:
        return
    if sampled:
        raise InputError(
            f"{option} runs the interval mode's cell pipeline; the sampled mode runs in this "
            "process (drop the option)"
        )
    from abfcert.check.cluster import require_extra

    require_extra(option)
    if scheduler is not None:
        from abfcert.check.cluster.address import parse_scheduler

        parse_scheduler(scheduler)


@contextmanager
def opened(scheduler: str | None, dask_local: int | None) -> Iterator[DaskEngine | None]:
    """The Dask engine the options ask for, open for the ``with`` block; None for the pool."""
    if scheduler is None and dask_local is None:
        yield None
        return
    from abfcert.check.cluster import open_engine

    with _dask_logs_silenced(), open_engine(scheduler=scheduler, local=dask_local) as engine:
        yield engine


@contextmanager
def _dask_logs_silenced() -> Iterator[None]:
    """The CLI's errors are one line: Dask's own log records (a lost worker, a failed
    reconnect) would add theirs, and what they report ends in one of ours anyway."""
    import distributed  # noqa: F401  (configures its loggers on import)

    loggers = [
        logging.getLogger(n)
        for n in list(logging.root.manager.loggerDict)
        if n == "distributed" or n.startswith("distributed.")
    ]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)
