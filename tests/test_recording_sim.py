"""Recording a simulated run: passive (the same run as without the recorder or with the live
view too, although the simulated hand draws feedback noise on every read) and replayed exactly."""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any

import pytest
from rich.console import Console

from app.recording import Recorder, read_recording
from app.recording.live import LiveView
from app.recording.replay import replay_run
from app.runner import run_task
from app.task_loader import load_task
from drivers.base import Rig
from trees.state import GraspState

pytest.importorskip("mujoco")

REPO = Path(__file__).resolve().parents[1]
SHORT = {"task.shake.amplitude_deg": 2.0,
         "task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}


class _Stream:
    """An observer keeping every tick's record and node statuses as plain values, and noting on
    its first tick (after the other observers started) any device method replaced and the signal
    handlers."""

    def __init__(self) -> None:
        self.ticks: list[tuple[Any, ...]] = []
        self.replaced: list[str] = []
        self.handlers: list[Any] = []

    def on_start(self, loaded: Any, rig: Rig, compiled: Any) -> None:
        self.rig, self.nodes = rig, list(compiled.root.iterate())

    def on_tick(self, now_s: float, state: GraspState) -> None:
        if not self.ticks:
            self.handlers = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)]
            devices = [*self.rig.fingertips.values(), self.rig.hand, self.rig.arm, self.rig.camera,
                       self.rig.imu, self.rig.tracker]
            self.replaced = [f"{type(d).__name__}.{name}" for d in devices if d is not None
                             for name in getattr(d, "__dict__", {}) if callable(getattr(type(d), name, None))]
        r = state.record

        def raw(a: Any) -> Any:  # exact: the very same run, compared with itself
            return None if a is None else bytes(memoryview(a).cast("B"))

        self.ticks.append((
            r.tick, now_s, state.phase, raw(state.contact), {f: raw(a) for f, a in state.activation.items()},
            {f: [raw(fr.values) for fr in frames] for f, frames in state.frames.items()}, raw(state.targets),
            [raw(p) for p in r.hand_positions], raw(r.arm_joints), r.imu,
            [raw(i.color_bgr) for i in r.images], None if r.truth is None else (r.truth.slip_mm, r.truth.dropped),
            [n.status for n in self.nodes]))

    def on_finish(self, result: Any) -> None:
        pass


def test_a_simulated_run_is_the_same_recorded_or_not_and_live_and_replays_exactly(tmp_path: Path) -> None:
    loaded = load_task(REPO / "tasks/can_850g.yaml", overrides={**SHORT, "task.pre_grasp": "auto"})
    handlers = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)]
    plain_stream, recorded_stream, live_stream = _Stream(), _Stream(), _Stream()
    plain = run_task(loaded, observers=[plain_stream])
    recorder = Recorder(tmp_path / "run", strict=True)
    recorded = run_task(loaded, observers=[recorder, recorded_stream])
    with open(os.devnull, "w") as null:
        view = LiveView(console=Console(file=null, force_terminal=True, width=120), refresh_s=0.0)
        live = run_task(loaded, observers=[Recorder(tmp_path / "live", strict=True), view, live_stream])
    assert view.renders > 10  # it drew during the run, not only at its end
    assert recorded.backend == "sim" and recorded.pre_grasp is not None and recorded.max_slip_mm is not None

    def same(r: Any) -> dict[str, Any]:
        return {k: v for k, v in r.to_json().items() if k != "wall_time_s"}

    assert same(recorded) == same(plain) == same(live)
    assert len(plain_stream.ticks) == plain.ticks
    assert recorded_stream.ticks == plain_stream.ticks and live_stream.ticks == plain_stream.ticks
    assert any(t[10] for t in plain_stream.ticks) and any(t[11] for t in plain_stream.ticks)  # image, truth
    assert recorded_stream.replaced == live_stream.replaced == []
    assert recorded_stream.handlers == live_stream.handlers == handlers  # no observer installs its own
    assert recorder.slow_messages == 0
    rec = read_recording(recorder.mcap_path)
    assert rec.complete and rec.topic("/graspapp/ground_truth") and rec.topic("/imu/data")
    assert rec.topic("/camera/color/image_raw")
    report = replay_run(recorder.out_dir)
    assert report.identical and report.detection_ticks == recorded.ticks
