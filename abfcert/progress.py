"""Progress on the terminal for long checker steps (a transient rich bar on stderr)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from rich.console import Console


@dataclass(frozen=True)
class Callbacks:
    """``cells(done, total)`` as cells are decided; ``stage(name)`` as a step starts."""

    cells: Callable[[int, int], None] | None = None
    stage: Callable[[str], None] | None = None


@contextmanager
def progress_bar(
    console: Console | None, description: str = "checking cells"
) -> Iterator[Callbacks]:
    """A bar with the stage, cells done and the rate; no bar (empty callbacks) without a
    console."""
    if console is None:
        yield Callbacks()
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        task = bar.add_task(description, total=None, rate="")
        t0 = time.perf_counter()

        def cells(done: int, total: int) -> None:
            dt = max(time.perf_counter() - t0, 1e-9)
            bar.update(task, completed=done, total=total, rate=f"{done / dt:,.0f} cells/s")

        def stage(name: str) -> None:
            bar.update(task, description=name)

        yield Callbacks(cells, stage)
