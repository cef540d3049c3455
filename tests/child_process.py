"""A graspapp command in a subprocess, its output read on a thread, so that waits have deadlines."""

from __future__ import annotations

import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

START_DEADLINE_S = 60.0
"""Generous: Python processes importing MuJoCo, numpy and zenoh on a busy 2-core machine."""
STOP_DEADLINE_S = 30.0
"""How long ``stop()`` lets SIGTERM work before SIGKILL: a clean stop (sessions closed, devices
released) can take seconds on a starved machine, and tests assert its exit code."""

_MAIN = "import sys; from app.cli import main; sys.exit(main(sys.argv[1:]))"


class Child:
    """``graspapp ARGS…``; its stdout and stderr lines, in order, read on a thread."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-c", _MAIN, *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, cwd=Path(__file__).resolve().parents[1])
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def wait_for_line(self, needle: str, timeout_s: float = START_DEADLINE_S) -> str:
        """The first line holding ``needle``; fails the test if none comes within ``timeout_s`` or
        the process ended without it."""
        deadline = time.monotonic() + timeout_s
        while not any(needle in line for line in self.seen):
            left = deadline - time.monotonic()
            try:
                self.seen.append(self.lines.get(timeout=max(0.0, min(left, 0.5))))
                continue
            except queue.Empty:
                pass
            # Lines still come after the process has ended, until its output is read to the end.
            assert left > 0 and (self.proc.poll() is None or self._reader.is_alive()), \
                f"no {needle!r} from {self.proc.args}: {self.seen}"
        return next(line for line in self.seen if needle in line)

    def output(self) -> list[str]:
        """Every line read so far, for a failure message."""
        while True:
            try:
                self.seen.append(self.lines.get_nowait())
            except queue.Empty:
                return self.seen

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(STOP_DEADLINE_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
