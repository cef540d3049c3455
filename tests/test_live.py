"""``graspapp run --live``: the view shows the run and redraws by wall time, never per tick."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from rich.console import Console

from app.cli import main
from app.recording.live import LiveView
from app.runner import run_task
from app.task_loader import load_task
from drivers import registry
from drivers.stub import StubEvent, StubWorld, open_stub_rig

REPO = Path(__file__).resolve().parents[1]
SHORT = {"task.shake.amplitude_deg": 1.0,
         "task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}


def _console() -> tuple[Console, io.StringIO]:
    buf = io.StringIO()
    return Console(file=buf, force_terminal=True, width=120, height=80, color_system=None), buf


def test_view_shows_phase_tree_contacts_and_outcome() -> None:
    console, buf = _console()
    view = LiveView(console=console, refresh_s=3600.0)
    result = run_task(load_task(REPO / "tasks/can_850g.yaml", overrides=SHORT), rig=open_stub_rig(StubWorld()),
                      observers=[view])
    text = buf.getvalue()
    assert view.renders == 2  # the first frame and the final one: a tick never redraws by itself
    assert result.ticks > 200
    for expected in ("can_850g", "phase", "home", "close with Kp1", "adaptive grasp guard", "thumb", "index",
                     "ring", "psi 5", "slip", "0.0 mm", "outcome HELD", "success"):
        assert expected in text, expected


def test_view_redraws_mid_run_and_shows_a_fault() -> None:
    console, buf = _console()
    view = LiveView(console=console, refresh_s=0.0)  # redraw at every chance: still bounded by the ticks
    world = StubWorld(events=[StubEvent(tick=250, kind="stop_stream", finger="index")])
    result = run_task(load_task(REPO / "tasks/can_850g.yaml", overrides=SHORT), rig=open_stub_rig(world),
                      observers=[view])
    assert result.outcome.value == "aborted"
    assert 2 < view.renders <= result.ticks + 2
    text = buf.getvalue()
    assert "stale" in text and "failure" in text and "●" in text  # the fault, a failed node, a contact


@pytest.fixture
def stub_sim(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(registry._FACTORIES, "sim",
                        lambda spec: open_stub_rig(StubWorld(kind=spec.fingertip)))


def test_run_live_flag(stub_sim, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:  # noqa: ANN001
    assert main(["run", str(REPO / "tasks/can_850g.yaml"), "--live", "--no-record"]) == 0
    captured = capsys.readouterr()
    assert "HELD" in captured.out  # the summary still goes to stdout


def test_a_broken_view_does_not_stop_the_run() -> None:
    console, _ = _console()
    view = LiveView(console=console, refresh_s=0.0)

    def broken() -> None:
        raise RuntimeError("terminal gone")

    result = run_task(load_task(REPO / "tasks/can_850g.yaml", overrides=SHORT), rig=open_stub_rig(StubWorld()),
                      observers=[_BreakAfterStart(view, broken)])
    assert result.outcome.value == "held"


class _BreakAfterStart:
    """Starts the view normally, then makes every redraw fail."""

    def __init__(self, view: LiveView, broken) -> None:  # noqa: ANN001
        self.view, self.broken = view, broken

    def on_start(self, *args) -> None:  # noqa: ANN002
        self.view.on_start(*args)
        self.view._draw = self.broken  # noqa: SLF001

    def on_tick(self, now_s, state) -> None:  # noqa: ANN001
        self.view.on_tick(now_s, state)

    def on_finish(self, result) -> None:  # noqa: ANN001
        self.view.on_finish(result)
