"""The runner of one check on a Dask cluster: tasks submitted at once, gathered in task order.

Completions are reported to the caller as the scheduler announces them (``as_completed``), in
whatever order they finish; the results are returned in task order. A result is fetched and
released as soon as its task finishes, so a worker lost later cannot take it along. A worker
lost while running a task is Dask's to survive: the scheduler gives the task to another worker
(up to ``distributed.scheduler.allowed-failures`` losses of the same task, 3 by default, after
which it is declared a ``KilledWorker``). Exceptions the task itself raises are not retried:
the tasks are deterministic, and a second run would fail the same way.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from concurrent.futures import CancelledError
from typing import TYPE_CHECKING, TypeVar

from abfcert.check.cluster.plugin import CandidatePlugin, run_task
from abfcert.check.pool import Compiled, Done
from abfcert.check.settings import Settings
from abfcert.errors import ClusterError

if TYPE_CHECKING:
    from distributed import Client

T = TypeVar("T")
R = TypeVar("R")


class DaskRunner:
    """Maps task functions over tasks on the cluster of ``client``, for one candidate."""

    def __init__(self, client: Client, candidate_bytes: bytes, settings: Settings) -> None:
        self.client = client
        self.plugin = CandidatePlugin(candidate_bytes, settings)
        client.register_plugin(self.plugin, name=self.plugin.name)

    def map(
        self, fn: Callable[[Compiled, T], R], tasks: Sequence[T], done: Done | None = None
    ) -> list[R]:
        from distributed import KilledWorker, as_completed

        name = self.plugin.name
        label = f"{name}-{getattr(fn, '__name__', 'task')}"  # keys the dashboard shows
        futures = [
            self.client.submit(run_task, name, fn, t, key=f"{label}-{i}", pure=False)
            for i, t in enumerate(tasks)
        ]
        position = {f.key: i for i, f in enumerate(futures)}
        out: dict[int, R] = {}
        try:
            for f in as_completed(futures):
                i = position[f.key]
                if i in out:  # announced twice (a recomputation): the first result stands
                    continue
                out[i] = f.result()
                f.release()
                if done:
                    done(i)
        except KilledWorker as exc:
            raise ClusterError(
                f"{_workers(exc.allowed_failures + 1)} died running task {exc.task!r} "
                "(distributed.scheduler.allowed-failures); no certificate written"
            ) from None
        except (OSError, TimeoutError, CancelledError) as exc:  # CommClosedError: an OSError
            raise ClusterError(
                f"lost the Dask scheduler mid-run ({type(exc).__name__}); no certificate written"
            ) from None
        finally:
            self.client.cancel([f for f in futures if not f.done()])
        # a missing result is never filled in: the coverage check refuses the short list
        return [out[i] for i in sorted(out)]

    def close(self) -> None:
        """Remove the candidate from the workers (best effort: the scheduler may be gone)."""
        with contextlib.suppress(Exception):  # a vanished cluster holds no candidate either
            self.client.unregister_worker_plugin(self.plugin.name)


def _workers(n: int) -> str:
    return f"{n} Dask worker{'s' if n != 1 else ''}"
