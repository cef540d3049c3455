"""The commands' defaults work from any folder, and an output folder that cannot be made is refused
before a run or a sweep starts (not after its trials)."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.cli import main
from app.experiments.perturbation import STUDY_OBJECTS, task_file_for
from app.task_loader import SHIPPED_ROOT, shipped_file

CAN = str(SHIPPED_ROOT / "tasks" / "can_850g.yaml")


def test_default_files_are_this_folders_or_else_graspapps_own(tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    for name in STUDY_OBJECTS:
        assert task_file_for(name).is_file() and task_file_for(name).is_relative_to(SHIPPED_ROOT)
    assert shipped_file("tasks/calibration/parameters.yaml").is_file()
    own = tmp_path / "tasks" / "can_850g.yaml"
    own.parent.mkdir()
    own.write_text("a lab's own copy")
    assert task_file_for("can") == Path("tasks/can_850g.yaml")  # the lab's, as given
    assert task_file_for("can", SHIPPED_ROOT / "tasks") == SHIPPED_ROOT / "tasks" / "can_850g.yaml"


@pytest.mark.parametrize("argv, runner", [
    (["run", CAN, "--quiet"], "app.commands.run.run_task"),
    (["experiment", "touch", "--reps", "1", "--quiet"], "app.experiments.touch.run_touch"),
    (["experiment", "slip", "--reps", "1", "--quiet"], "app.experiments.slip.run_slip"),
    (["experiment", "curve", CAN, "--reps", "1", "--quiet"], "app.experiments.curve.run_curve"),
    (["experiment", "perturbation", "--objects", "can", "--reps", "1", "--quiet"],
     "app.experiments.perturbation.run_perturbation"),
    (["calibrate", "sim", "--trials", "1"], "app.experiments.calibration.open_study"),
])
def test_an_out_folder_that_cannot_be_made_is_refused_before_anything_runs(
        argv: list[str], runner: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    module, name = runner.rsplit(".", 1)
    monkeypatch.setattr(f"{module}.{name}", _must_not_run)
    # A dangling link on the way: nothing existing above it is read-only, yet the folder cannot be made.
    (tmp_path / "dangling").symlink_to(tmp_path / "gone" / "away")
    out = tmp_path / "dangling" / "out"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--out {out}: cannot write" in err, err


def _must_not_run(*args: object, **kwargs: object) -> None:
    raise AssertionError("the run started before its output folder was made")
