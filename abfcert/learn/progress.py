"""Progress bars (rich, a core dependency) and one-line status messages on stderr."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

console = Console(stderr=True, highlight=False)


def say(message: str) -> None:
    console.print(message, markup=False)


class Bar:
    """One task of a rich progress display: ``advance``, ``update(total=…, info=…)``."""

    def __init__(self, progress: Progress | None, task: int | None) -> None:
        self._p, self._t = progress, task

    def advance(self, n: float = 1) -> None:
        if self._p is not None and self._t is not None:
            self._p.advance(self._t, n)

    def update(
        self, *, completed: float | None = None, total: float | None = None, info: str | None = None
    ) -> None:
        if self._p is None or self._t is None:
            return
        kw: dict[str, object] = {}
        if completed is not None:
            kw["completed"] = completed
        if total is not None:
            kw["total"] = total
        if info is not None:
            kw["info"] = info
        self._p.update(self._t, **kw)  # type: ignore[arg-type]


@contextmanager
def bar(description: str, total: float | None, *, enabled: bool = True) -> Iterator[Bar]:
    """A progress bar on stderr (a no-op when disabled, e.g. in tests)."""
    if not enabled:
        yield Bar(None, None)
        return
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[info]}"),
        console=console,
        transient=False,
    ) as p:
        yield Bar(p, p.add_task(description, total=total, info=""))
