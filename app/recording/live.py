"""``graspapp run --live``: a terminal view of a run, redrawn a few times a second.

Redrawing is throttled by wall time (``refresh_s``), never done per tick: a
tick costs one clock read here. The view shows the phase, the tree with each
node's status, the contact vector, per-finger activation bars (sensors at or
above ζ against ψ, and the strongest sensor), the slip so far when the rig
knows it (simulation), and simulated against wall time.
"""

from __future__ import annotations

import logging
import time
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text
from rich.tree import Tree

from drivers.base import FINGERS

log = logging.getLogger(__name__)

_STATUS_STYLE = {"RUNNING": "bold yellow", "SUCCESS": "green", "FAILURE": "bold red", "INVALID": "dim"}
_HELD_PHASES = frozenset({"lift", "shake", "drop_off"})
_BAR = 20


class LiveView:
    """A RunObserver drawing a rich Live view on ``console`` (stderr by default)."""

    def __init__(self, console: Console | None = None, refresh_s: float = 0.25) -> None:
        self.console = console or Console(stderr=True)
        self.refresh_s = refresh_s
        self.renders = 0
        self._live: Live | None = None
        self._next = 0.0
        self._max_slip: float | None = None

    def on_start(self, loaded, rig, compiled) -> None:  # noqa: ANN001 - RunObserver protocol
        self._task = loaded.document.task
        self._rig, self._root, self._state = rig, compiled.root, compiled.state
        self._zeta, self._psi = compiled.detector.zeta, compiled.detector.psi
        self._clock0, self._wall0 = rig.clock.now(), time.perf_counter()
        self._now = self._clock0
        self._live = Live(console=self.console, auto_refresh=False, transient=False, redirect_stderr=False,
                          redirect_stdout=False)
        self._live.start()
        self._draw()
        self._next = time.perf_counter() + self.refresh_s

    def on_tick(self, now_s: float, state) -> None:  # noqa: ANN001 - RunObserver protocol
        wall = time.perf_counter()
        if wall < self._next or self._live is None:
            return
        self._next = wall + self.refresh_s
        self._now = now_s
        self._safe_draw()

    def _safe_draw(self) -> None:
        try:
            self._draw()
        except Exception:  # noqa: BLE001 - a display problem must never stop the robot
            log.exception("the live view failed; the run goes on without it")
            self.close()

    def on_finish(self, result) -> None:  # noqa: ANN001 - RunObserver protocol
        if self._live is not None:
            self._now = self._rig.clock.now()
            self._outcome = result.outcome.value
            if result.max_slip_mm is not None:  # the runner's own maximum, sampled more often than we redraw
                self._max_slip = result.max_slip_mm
            self._safe_draw()
        self.close()

    def close(self) -> None:
        if self._live is not None:
            self._live.stop()
            self._live = None

    # -- drawing -----------------------------------------------------------------------------
    def _draw(self) -> None:
        assert self._live is not None
        self._live.update(self.render(), refresh=True)
        self.renders += 1

    def render(self) -> Group:
        state, rig = self._state, self._rig
        if rig.tracker is not None and state.phase in _HELD_PHASES:
            slip = rig.tracker.read().slip_mm
            self._max_slip = slip if self._max_slip is None else max(self._max_slip, slip)
        sim = self._now - self._clock0
        wall = time.perf_counter() - self._wall0
        t = self._task
        head = Text.assemble(
            (f"{t.name}", "bold"), f"  {t.object} {t.mass_g:g} g, {t.fingertip.value}, {rig.backend}   ",
            ("phase ", "dim"), (f"{state.phase or '-'}", "bold cyan"),
            f"   sim {sim:6.2f} s  wall {wall:5.1f} s  ({sim / max(wall, 1e-9):.1f}x)",
        )
        if getattr(self, "_outcome", None):
            head.append(f"   outcome {self._outcome.upper()}", style="bold")
        if state.fault:
            head.append(f"\n{state.fault}", style="red")
        return Group(head, self._contacts(), self._tree())

    def _contacts(self) -> Table:
        table = Table(box=None, pad_edge=False, show_header=True, header_style="dim")
        table.add_column("finger")
        table.add_column("C")
        table.add_column(f"sensors >= {self._zeta:g} (psi {self._psi})")
        table.add_column("max")
        state = self._state
        for k, finger in enumerate(FINGERS):
            act = state.activation.get(finger)
            n = 0 if act is None else int((act >= self._zeta).sum())
            peak = 0.0 if act is None or len(act) == 0 else float(act.max())
            filled = min(_BAR, round(_BAR * n / max(2 * self._psi, 1)))
            bar = Text("█" * filled, style="green" if state.contact[k] else "yellow")
            bar.append("·" * (_BAR - filled), style="dim")
            bar.append(f" {n}")
            table.add_row(finger, Text("●", "bold green") if state.contact[k] else Text("○", "dim"), bar,
                          f"{100 * peak:5.1f} %")
        slip = "n/a" if self._max_slip is None else f"{self._max_slip:.1f} mm"
        table.add_row("slip", "", slip, "")
        return table

    def _tree(self) -> Tree:
        def label(node: Any) -> Text:
            status = node.status.value
            text = Text(f"{node.name} ", style=_STATUS_STYLE.get(status, ""))
            text.append(status.lower(), style="dim")
            if node.feedback_message:
                text.append(f"  {node.feedback_message}", style="italic")
            return text

        root = Tree(label(self._root))
        stack = [(self._root, root)]
        while stack:
            node, branch = stack.pop()
            for child in node.children:
                stack.append((child, branch.add(label(child))))
        return root
