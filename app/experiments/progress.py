"""A progress bar for a protocol: trials done / total and an ETA (rich, on stderr)."""

from __future__ import annotations

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn


class TrialProgress:
    """``advance()`` per finished trial; ``set_total()`` when an adaptive
    search changes its estimate of how many trials are left."""

    def __init__(self, description: str, total: int, *, enabled: bool = True) -> None:
        self._progress = Progress(
            TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("trials"), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
            console=Console(stderr=True), disable=not enabled, transient=False,
        )
        self._task = self._progress.add_task(description, total=max(total, 1))
        self.done = 0

    def __enter__(self) -> TrialProgress:
        self._progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._progress.stop()

    def advance(self, n: int = 1) -> None:
        self.done += n
        self._progress.update(self._task, advance=n)

    def set_total(self, total: int) -> None:
        self._progress.update(self._task, total=max(total, self.done, 1))

    def note(self, text: str) -> None:
        self._progress.update(self._task, description=text)

    def print(self, text: str) -> None:
        """A line above the bar (e.g. an operator prompt's context)."""
        self._progress.console.print(text, markup=False, highlight=False)
