"""Recording a run on the real hardware drivers (against the emulators): wall clock, frames
from reader threads, the Maestro hand. The recording reads back and replays exactly."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.recording import Recorder, read_recording
from app.recording.replay import replay_run
from app.runner import Outcome, rig_spec, run_task
from app.task_loader import load_task
from drivers.base import FINGERS

pytest.importorskip("roslibpy")

from drivers.hardware.rig import open_rig  # noqa: E402
from tests.test_hardware_end_to_end import _task, emulators  # noqa: E402, F401 - the emulator fixture


def test_a_hardware_run_records_and_replays_exactly(tmp_path: Path, emulators) -> None:  # noqa: ANN001, F811
    hand, ros = emulators
    loaded = load_task(_task(tmp_path, tmp_path / "emu", ros.port))
    rig = open_rig(rig_spec(loaded))
    recorder = Recorder(tmp_path / "run", strict=True)
    try:
        result = run_task(loaded, rig=rig, observers=[recorder])
    finally:
        rig.close()
    assert result.outcome is Outcome.HELD, result.reason
    assert recorder.slow_messages == 0
    rec = read_recording(recorder.mcap_path)
    assert rec.complete and rec.info["backend"] == "hardware"
    for finger in FINGERS:
        frames = [msg for _, msg in rec.topic(f"/graspapp/fingertip/{finger}/raw")]
        assert frames and all(len(f.values) == 32 for f in frames)
        assert all(a.receive_time_s <= b.receive_time_s for a, b in zip(frames, frames[1:], strict=False))
    assert rec.topic("/imu/data") and rec.topic("/arm/joint_states")
    report = replay_run(recorder.out_dir)
    assert report.identical and report.detection_ticks == len(rec.topic("/graspapp/contact")) > 0
