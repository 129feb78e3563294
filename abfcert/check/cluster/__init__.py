"""Dask distributed as the engine of the cell pipeline (the ``dask`` extra).

The process pool of :mod:`~abfcert.check.pool` runs on one machine; this package runs the same
tasks — the phase-1 chunks and the phase-2 groups of open cells, with the same boundaries — on
a Dask cluster: an existing one (``open_engine(scheduler="tcp://HOST:PORT")`` or an existing
``distributed.Client``) or a LocalCluster of single-threaded worker processes
(``open_engine(local=N)``). The candidate bytes and settings travel once, in a worker plugin
(:mod:`.plugin`), and each worker compiles them itself; results come back in task order, and
:mod:`~abfcert.check.coverage` proves every cell was decided once. A worker lost mid-task is
survived: the scheduler runs its task again elsewhere. Nothing about the engine enters the
certificate; the workers must run the environment this machine records (:mod:`.identity`).

Only this module is importable without the extra; :func:`open_engine` says which extra is
missing in one line.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from abfcert.errors import InputError

if TYPE_CHECKING:
    from distributed import Client

    from abfcert.check.cluster.engine import DaskEngine

EXTRA = "pip install 'abfcert[dask]'"


def require_extra(option: str) -> None:
    """Refuse ``option`` in one line when dask.distributed is not installed."""
    try:
        import distributed  # noqa: F401
    except ImportError as exc:
        raise InputError(f"{option} needs the dask extra ({exc}): {EXTRA}", field=option) from None


def open_engine(
    *, scheduler: str | None = None, local: int | None = None, client: Client | None = None
) -> DaskEngine:
    """A Dask engine on the scheduler at ``scheduler``, on a new LocalCluster of ``local``
    single-threaded worker processes, or on an existing ``client`` (exactly one of them).
    Connects, waits for a worker and checks every worker's environment before returning;
    one-line errors otherwise. Use it as a context manager (it closes what it opened)."""
    if sum(x is not None for x in (scheduler, local, client)) != 1:
        raise InputError("give exactly one of a scheduler address, a local worker count, a client")
    require_extra("--scheduler" if scheduler is not None else "--dask-local")
    from abfcert.check.cluster.engine import DaskEngine

    if client is not None:
        return DaskEngine.attach(client)
    if local is not None:
        return DaskEngine.local(local)
    assert scheduler is not None
    return DaskEngine.connect(scheduler)


__all__ = ["EXTRA", "open_engine", "require_extra"]
