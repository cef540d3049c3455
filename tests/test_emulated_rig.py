"""``graspapp emulate all`` and ``graspapp run tasks/emulated_rig.yaml`` in two processes, as the
README tells a user without devices: the whole task on the hardware backend, every driver talking
to an emulator of its device's own protocol (ptys for the WTS-FT and the Maestro, rosbridge over a
WebSocket for the Sawyer and the IMU)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.child_process import Child

pytest.importorskip("roslibpy")
pytest.importorskip("websockets")

REPO = Path(__file__).resolve().parents[1]
RUN_DEADLINE_S = 240.0
"""The task takes about 20 s of wall time; generous for a busy 2-core machine."""


def _tasks_for(tmp_path: Path, emu: Path, port: int) -> Path:
    """A copy of tasks/ whose emulated rig points at this test's emulators (its own folder and port,
    so that parallel tests and a user's `graspapp emulate` do not meet)."""
    tasks = tmp_path / "tasks"
    shutil.copytree(REPO / "tasks", tasks)
    rig = tasks / "hardware" / "emulated.yaml"
    text = rig.read_text()
    assert "/tmp/graspapp-emu" in text and "rosbridge_port: 9090" in text
    rig.write_text(text.replace("/tmp/graspapp-emu", str(emu)).replace("rosbridge_port: 9090",
                                                                      f"rosbridge_port: {port}"))
    return tasks / "emulated_rig.yaml"


def test_the_emulated_rig_task_runs_end_to_end_against_graspapp_emulate_all(tmp_path: Path) -> None:
    emu = tmp_path / "emu"
    emulators = Child("emulate", "all", "--object-at", "6000", "--dir", str(emu), "--rosbridge-port", "0")
    try:
        line = emulators.wait_for_line("Sawyer + IMU")
        match = re.search(r"ws://127\.0\.0\.1:(\d+)", line)
        assert match, line
        emulators.wait_for_line("running; Ctrl-C stops")
        task = _tasks_for(tmp_path, emu, int(match.group(1)))
        run = subprocess.run([sys.executable, "-m", "app.cli", "run", str(task), "--json", "--quiet", "--no-record"],
                             capture_output=True, text=True, timeout=RUN_DEADLINE_S, cwd=REPO)
    finally:
        emulators.stop()
    assert run.returncode == 0, run.stdout + run.stderr
    result = json.loads(run.stdout)
    assert result["outcome"] == "held" and result["backend"] == "hardware"
    assert [p["name"] for p in result["phases"]] == ["idle", "pick_up", "grasp", "lift", "shake", "drop_off",
                                                      "release", "home"]
    assert {e["finger"] for e in result["contact_events"] if e["made"]} == {"thumb", "index", "ring"}
    # SIGTERM stopped the emulators as Ctrl-C does: exit 0, their links gone.
    assert emulators.proc.returncode == 0, (emulators.proc.returncode, emulators.output())
    assert not any(emu.glob("wts_*")) and not (emu / "maestro").exists()
