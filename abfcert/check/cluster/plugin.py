"""The candidate on the Dask workers: shipped once, compiled once per worker.

A worker plugin, unlike scattered data, lives on the scheduler: every worker gets it, also one
that joins or is restarted after a loss mid-run, so a recomputed task always finds its
candidate. The plugin carries the exact candidate bytes (never a pickled compiled problem) and
the settings; a worker compiles them at its first task (in the task's thread, not the worker's
event loop, which must keep answering heartbeats) and keeps the result until the check ends.
"""

from __future__ import annotations

import hashlib
import threading
import uuid
from collections.abc import Callable
from typing import Any, TypeVar

from distributed import WorkerPlugin, get_worker

from abfcert.check.cluster.identity import identity, mismatch
from abfcert.check.pool import Compiled, compile_state
from abfcert.check.settings import Settings
from abfcert.errors import ClusterError
from abfcert.interval.allocator import keep_freed_memory

T = TypeVar("T")
R = TypeVar("R")


class CandidatePlugin(WorkerPlugin):
    """The candidate bytes and settings of one check, and a worker's compiled state."""

    def __init__(self, candidate_bytes: bytes, settings: Settings) -> None:
        self.candidate_bytes = candidate_bytes
        self.settings = settings
        self.expected = identity()  # the client's: every worker must match it
        self.sha256 = hashlib.sha256(candidate_bytes).hexdigest()
        # one name per check: concurrent checks of one candidate on one cluster stay apart
        self.name = f"abfcert-{self.sha256[:16]}-{uuid.uuid4().hex[:8]}"
        self._state: Compiled | None = None
        self._lock = threading.Lock()

    def __getstate__(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d.pop("_lock")
        d["_state"] = None  # each worker compiles its own
        return d

    def __setstate__(self, d: dict[str, Any]) -> None:
        self.__dict__.update(d)
        self._lock = threading.Lock()

    def teardown(self, worker: object) -> None:
        self._state = None

    def state(self) -> Compiled:
        """The compiled candidate, built at the first call on this worker (once, also when
        the worker runs tasks in several threads)."""
        with self._lock:
            if self._state is None:
                why = mismatch(self.expected, identity())
                if why is not None:
                    raise ClusterError(
                        f"a Dask worker runs another environment than the client: {why}"
                    )
                if hashlib.sha256(self.candidate_bytes).hexdigest() != self.sha256:
                    raise ClusterError("the candidate bytes changed on their way to a worker")
                keep_freed_memory()
                self._state = compile_state(self.candidate_bytes, self.settings)
            return self._state


def run_task(name: str, fn: Callable[[Compiled, T], R], task: T) -> R:
    """A task on a worker: ``fn`` on the compiled candidate of the plugin ``name``."""
    plugin = get_worker().plugins.get(name)
    if not isinstance(plugin, CandidatePlugin):
        raise ClusterError(f"a Dask worker has no candidate {name} (it joined without it)")
    return fn(plugin.state(), task)
