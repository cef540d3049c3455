"""A writer killed with SIGKILL mid-run leaves a file that reads back up to its last chunk."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from app.cli import main
from app.recording import read_recording
from app.recording.reader import list_runs
from app.recording.replay import replay_run
from drivers.base import FINGERS

REPO = Path(__file__).resolve().parents[1]

CHILD = textwrap.dedent("""
    import sys, time
    from app.recording import Recorder
    from app.runner import run_task
    from app.task_loader import load_task
    from drivers.stub import StubWorld, open_stub_rig

    class Pause:
        ticks = 0
        def on_start(self, *a): pass
        def on_finish(self, result): pass
        def on_tick(self, now_s, state):
            self.ticks += 1
            if self.ticks == 2000:
                print("ready", flush=True)
                time.sleep(120)  # the parent kills us here

    recorder = Recorder(sys.argv[1], strict=True, flush_every_s=0.0, chunk_size=64 * 1024)
    run_task(load_task(sys.argv[2]), rig=open_stub_rig(StubWorld()), observers=[recorder, Pause()])
    print("finished", flush=True)
""")


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_sigkill_mid_run_leaves_a_readable_file(tmp_path: Path) -> None:
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(out), str(REPO / "tasks/can_850g.yaml")],
                             stdout=subprocess.PIPE, text=True, env=env, cwd=REPO)
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready"
        child.send_signal(signal.SIGKILL)
    finally:
        child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL

    rec = read_recording(out / "run.mcap")
    assert not rec.complete and rec.problem is not None
    assert rec.info["task"] == "can_850g"
    ticks = [msg.tick for _, msg in rec.topic("/graspapp/contact")]
    # Chunks were closed every 16 ticks: all but the last few ticks before the kill are there, in order.
    assert ticks == list(range(len(ticks))) and 1900 <= len(ticks) <= 2000
    for finger in FINGERS:
        assert len(rec.topic(f"/graspapp/fingertip/{finger}/raw")) >= len(ticks)
    assert not (out / "result.json").exists()
    (row,) = list_runs(tmp_path)  # `graspapp runs` takes what it can from the file itself
    assert (row["outcome"], row["task"], row["fingertip"], row["mass_g"]) == ("incomplete", "can_850g", "biotac_sp",
                                                                             "850")

    # The cut file still plots and exports, and replays: the recorded contacts come back exactly.
    assert main(["plot", str(out), "--at", "5"]) == 0 and (out / "plots" / "heatmap_0005.00s.png").is_file()
    assert main(["export", str(out), "--format", "npz"]) == 0
    report = replay_run(out)
    assert report.detection_ticks == len(ticks) and not report.contact_spans
    assert report.problem is not None
