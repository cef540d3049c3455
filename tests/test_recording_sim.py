"""Recording a simulated run: passive (the same run as without the recorder, although the
simulated hand draws feedback noise on every read) and replayed exactly."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.recording import Recorder, read_recording
from app.recording.replay import replay_run
from app.runner import run_task
from app.task_loader import load_task

pytest.importorskip("mujoco")

REPO = Path(__file__).resolve().parents[1]
SHORT = {"task.shake.amplitude_deg": 2.0,
         "task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}


def test_a_simulated_run_is_the_same_recorded_or_not_and_replays_exactly(tmp_path: Path) -> None:
    loaded = load_task(REPO / "tasks/can_850g.yaml", overrides=SHORT)
    recorder = Recorder(tmp_path / "run", strict=True)
    recorded = run_task(loaded, observers=[recorder])
    plain = run_task(loaded)
    assert recorded.backend == "sim"
    assert recorded.contact_events == plain.contact_events and recorded.max_slip_mm == plain.max_slip_mm
    assert recorder.slow_messages == 0
    rec = read_recording(recorder.mcap_path)
    assert rec.complete and rec.topic("/graspapp/ground_truth") and rec.topic("/imu/data")
    report = replay_run(recorder.out_dir)
    assert report.identical and report.detection_ticks == recorded.ticks
