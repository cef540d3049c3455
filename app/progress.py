"""A one-line progress display for a run: phase, task time, speed.

Progress output must never end a run: a stream that fails (stderr closed, a
broken pipe) turns the display off and the run goes on (``QuietStream``).
"""

from __future__ import annotations

import time
from typing import TextIO

from app.cli_io import QuietStream
from app.runner import RunResult
from trees.state import GraspState


class PhaseProgress:
    """Prints each phase as it starts (cheap: compares one string per tick)."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream if isinstance(stream, QuietStream) else QuietStream(stream)
        self._phase: str | None = None
        self._wall0 = time.perf_counter()

    def on_start(self, loaded, rig, compiled) -> None:  # noqa: ANN001 - RunObserver protocol
        t = loaded.document.task
        print(f"running {t.name} on {rig.backend}: {t.object} {t.mass_g:g} g, {t.fingertip}",
              file=self.stream, flush=True)

    def on_tick(self, now_s: float, state: GraspState) -> None:
        if state.phase != self._phase and not self.stream.failed:
            self._phase = state.phase
            wall = time.perf_counter() - self._wall0
            print(f"  {now_s:7.2f} s  {self._phase}  (wall {wall:.1f} s)", file=self.stream, flush=True)

    def on_finish(self, result: RunResult) -> None:
        pass
