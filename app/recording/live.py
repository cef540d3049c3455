"""``graspapp run --live``: a terminal view of a run, redrawn a few times a second.

Redrawing is throttled by wall time (``refresh_s``), never done per tick: a
tick costs one clock read here. The view shows the phase, the tree with each
node's status, the contact vector, per-finger activation bars (sensors at or
above ζ against ψ, and the strongest sensor), the slip so far when the rig
knows it (simulation: the ground truth the runner read, from the tick record),
and simulated against wall time. It touches no device.
"""

from __future__ import annotations

import logging
import time
from typing import Any

from rich.console import Console
from rich.live import Live
from rich.text import Text

from drivers.base import FINGERS

log = logging.getLogger(__name__)

_STATUS_STYLE = {"RUNNING": "bold yellow", "SUCCESS": "green", "FAILURE": "bold red", "INVALID": "dim"}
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
        self._backend, self._root, self._state = rig.backend, compiled.root, compiled.state
        self._zeta, self._psi = compiled.detector.zeta, compiled.detector.psi
        self._clock0, self._wall0 = rig.clock.now(), time.perf_counter()
        self._now = self._clock0
        self._live = Live(console=self.console, auto_refresh=False, transient=False, redirect_stderr=False,
                          redirect_stdout=False)
        self._live.start()
        self._draw()
        self._next = time.perf_counter() + self.refresh_s

    def on_tick(self, now_s: float, state) -> None:  # noqa: ANN001 - RunObserver protocol
        truth = state.record.truth  # every one the runner read, not only those at redraw times
        if truth is not None:
            self._max_slip = truth.slip_mm if self._max_slip is None else max(self._max_slip, truth.slip_mm)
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
            self._now = self._clock0 + result.sim_time_s
            self._outcome = result.outcome.value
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

    def render(self) -> Text:
        """One styled Text: rich's Table and Tree widgets cost milliseconds to lay out each redraw."""
        state = self._state
        sim = self._now - self._clock0
        wall = time.perf_counter() - self._wall0
        t = self._task
        out = Text.assemble(
            (f"{t.name}", "bold"), f"  {t.object} {t.mass_g:g} g, {t.fingertip}, {self._backend}   ",
            ("phase ", "dim"), (f"{state.phase or '-'}", "bold cyan"),
            f"   sim {sim:6.2f} s  wall {wall:5.1f} s  ({sim / max(wall, 1e-9):.1f}x)",
        )
        if getattr(self, "_outcome", None):
            out.append(f"   outcome {self._outcome.upper()}", style="bold")
        if state.fault:
            out.append(f"\n{state.fault}", style="red")
        out.append(f"\nfinger  C  sensors >= {self._zeta:g} (psi {self._psi})", style="dim")
        out.append(" " * max(1, _BAR - 14) + "max", style="dim")
        for k, finger in enumerate(FINGERS):
            act = state.activation.get(finger)
            n = 0 if act is None else int((act >= self._zeta).sum())
            peak = 0.0 if act is None or len(act) == 0 else float(act.max())
            filled = min(_BAR, round(_BAR * n / max(2 * self._psi, 1)))
            touching = bool(state.contact[k])
            out.append(f"\n{finger:<7} ")
            out.append("●" if touching else "○", style="bold green" if touching else "dim")
            out.append("  ")
            out.append("█" * filled, style="green" if touching else "yellow")
            out.append("·" * (_BAR - filled), style="dim")
            out.append(f" {n:2d}  {100 * peak:5.1f} %")
        slip = "n/a" if self._max_slip is None else f"{self._max_slip:.1f} mm"
        out.append(f"\nslip       {slip}\n")
        self._tree_lines(out)
        out.no_wrap, out.overflow = True, "crop"  # long lines are cut, not re-flowed: cheaper and steadier
        return out

    def _tree_lines(self, out: Text) -> None:
        """The tree as ``graspapp tree`` draws it, each node with its status."""
        stack: list[tuple[Any, str, str]] = [(self._root, "", "")]
        while stack:
            node, lead, branch = stack.pop()
            status = node.status.value
            out.append(f"\n{lead}{branch}", style="dim")
            out.append(f"{node.name} ", style=_STATUS_STYLE.get(status, ""))
            out.append(status.lower(), style="dim")
            if node.feedback_message:
                out.append(f"  {node.feedback_message}", style="italic")
            children = list(node.children)
            inner = lead + ("" if not branch else ("    " if branch == "└── " else "│   "))
            for i, child in reversed(list(enumerate(children))):
                stack.append((child, inner, "└── " if i == len(children) - 1 else "├── "))
