"""Shared fixtures: the repository's task files and a stub-rig runner."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.task_loader import LoadedTask, load_task

REPO = Path(__file__).resolve().parent.parent
TASKS = REPO / "tasks"
LIBRARY = TASKS / "library"


@pytest.fixture
def can_task() -> LoadedTask:
    return load_task(TASKS / "can_850g.yaml")


def write_task(tmp_path: Path, body: str, name: str = "task.yaml") -> Path:
    """A task file in tmp_path that includes the real library, followed by ``body``."""
    includes = "".join(f"  - {LIBRARY / f}\n" for f in ("objects.yaml", "pre_grasps.yaml",
                                                      "fingertips.yaml", "robot.yaml"))
    path = tmp_path / name
    path.write_text("include:\n" + includes + body)
    return path


VALID_TASK = """\
task:
  name: t
  object: can
  mass_g: 300
  fingertip: biotac_sp
  pre_grasp: large_diameter
  gains: {kp1: 10, kp2: 5}
  shake:
    speed_start_rad_s: 0.1
    speed_peak_rad_s: 0.13
    amplitude_deg: 10
    oscillations:
      - {axis: horizontal, joint: right_j0, count: 1}
  success: {max_slip_mm: 10}
"""
