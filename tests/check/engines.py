"""Engines that misbehave on purpose: a worker killed mid-run, results dropped or repeated.

They wrap a real engine (the process pool or Dask) and change only what reaches the pipeline,
so the tests show what the pipeline does when an engine fails, not what a mock does.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from abfcert.check.pool import Compiled, Done, Engine, Runner


@dataclass(frozen=True)
class KillOnce:
    """A task function that kills its own worker process the first time any task of ``fn``
    runs (a marker file remembers it across processes), then behaves like ``fn``."""

    fn: Callable[[Compiled, Any], Any]
    marker: str

    def __call__(self, c: Compiled, task: Any) -> Any:
        m = Path(f"{self.marker}-{self.fn.__name__}")
        try:
            fd = os.open(m, os.O_CREAT | os.O_EXCL | os.O_WRONLY)  # exactly one task wins
        except FileExistsError:
            return self.fn(c, task)
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        os._exit(1)  # the worker process dies mid-task, its result never sent


@dataclass(frozen=True)
class KillAlways:
    """A task function whose every task kills its worker process."""

    fn: Callable[[Compiled, Any], Any]

    def __call__(self, c: Compiled, task: Any) -> Any:
        os._exit(1)


class Wrapped:
    """A runner whose results pass through ``change`` (and whose task functions may be
    wrapped by ``wrap``) on the way from the real runner to the pipeline."""

    def __init__(
        self,
        inner: Runner,
        change: Callable[[list[Any]], list[Any]] = lambda r: r,
        wrap: Callable[[Any], Any] = lambda fn: fn,
    ) -> None:
        self.inner, self.change, self.wrap = inner, change, wrap

    def map(self, fn: Any, tasks: Sequence[Any], done: Done | None = None) -> list[Any]:
        return self.change(self.inner.map(self.wrap(fn), tasks, done))

    def close(self) -> None:
        self.inner.close()


def wrapping(engine: Engine, **kw: Any) -> Engine:
    """``engine`` with every runner it makes :class:`Wrapped` by ``kw``."""

    def make(candidate_bytes: bytes, state: Compiled) -> Runner:
        return Wrapped(engine(candidate_bytes, state), **kw)

    return make
