"""A Dask client as an :data:`~abfcert.check.pool.Engine`: opened, checked, closed.

Opening does everything that can fail for reasons of the cluster before any cell is computed:
the address is checked and probed, the client connects, at least one worker is present, and
every worker runs this machine's environment (:mod:`.identity`). Each failure is one line.
"""

from __future__ import annotations

import logging
from types import TracebackType
from typing import TYPE_CHECKING

from abfcert.check.cluster.address import parse_scheduler, probe
from abfcert.check.cluster.identity import identity, mismatch
from abfcert.check.cluster.runner import DaskRunner
from abfcert.check.pool import Compiled
from abfcert.errors import ClusterError, InputError

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

CONNECT_SECONDS = 20.0
WORKERS_SECONDS = 60.0
"""How long a new check waits for the first worker to join the scheduler."""
ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""One BLAS thread per worker process, as the process pool (the CLI sets it for itself)."""


class DaskEngine:
    """Runs checks' cell pipelines on the cluster of a Dask client."""

    def __init__(self, client: Client, cluster: LocalCluster | None, where: str) -> None:
        self.client, self.cluster, self.where = client, cluster, where
        self.owns_client = True

    @classmethod
    def local(cls, n: int) -> DaskEngine:
        """A new LocalCluster of ``n`` single-threaded worker processes on this machine."""
        from distributed import Client, LocalCluster

        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # its HTTP routes on a free port, never 8787 twice
            silence_logs=logging.ERROR,
            env=ONE_THREAD,
        )
        return cls._checked(Client(cluster), cluster, "LocalCluster")

    @classmethod
    def connect(cls, address: str) -> DaskEngine:
        """The existing cluster whose scheduler listens at ``address``."""
        from distributed import Client

        norm, host, port = parse_scheduler(address)
        probe(norm, host, port)
        try:
            client = Client(norm, timeout=CONNECT_SECONDS)
        except (OSError, TimeoutError) as exc:
            raise InputError(
                f"cannot connect to a Dask scheduler at {norm}: {type(exc).__name__}",
                field="--scheduler",
            ) from None
        return cls._checked(client, None, f"scheduler {norm}")

    @classmethod
    def attach(cls, client: Client) -> DaskEngine:
        """The caller's client (kept open on close: it is the caller's)."""
        address = client.scheduler.address if client.scheduler is not None else "?"
        return cls._checked(client, None, f"scheduler {address}", own=False)

    @classmethod
    def _checked(
        cls, client: Client, cluster: LocalCluster | None, where: str, own: bool = True
    ) -> DaskEngine:
        engine = cls(client, cluster, where)
        engine.owns_client = own
        try:
            engine.check_workers()
        except BaseException:
            engine.close()
            raise
        return engine

    def check_workers(self) -> None:
        """At least one worker, and every worker in this machine's environment."""
        try:
            self.client.wait_for_workers(1, timeout=WORKERS_SECONDS)
        except TimeoutError:
            raise ClusterError(
                f"no Dask worker joined the {self.where} within {WORKERS_SECONDS:g} s"
            ) from None
        mine = identity()
        for addr, theirs in sorted(self.client.run(identity, on_error="return").items()):
            if isinstance(theirs, BaseException):
                raise ClusterError(
                    f"the Dask worker {addr} cannot run abfcert ({type(theirs).__name__}: "
                    f"{theirs}); install abfcert {mine['abfcert']} on every worker"
                )
            why = mismatch(mine, theirs)
            if why is not None:
                raise ClusterError(
                    f"the Dask worker {addr} runs another environment: {why}; the certificate "
                    "records this machine's, so every worker needs the same abfcert and "
                    "dependencies (e.g. one container image)"
                )

    def __call__(self, candidate_bytes: bytes, state: Compiled) -> DaskRunner:
        return DaskRunner(self.client, candidate_bytes, state.settings)

    def describe(self) -> str:
        """E.g. ``Dask LocalCluster, 2 workers``."""
        n = len(self.client.nthreads())
        return f"Dask {self.where}, {n} worker{'s' if n != 1 else ''}"

    def close(self) -> None:
        if self.owns_client:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def __enter__(self) -> DaskEngine:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
