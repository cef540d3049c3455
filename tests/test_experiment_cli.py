"""``graspapp experiment``: argument checking and bad input (no physics)."""

from __future__ import annotations

import pytest

from app.cli import main
from tests.conftest import TASKS, VALID_TASK, write_task


@pytest.mark.parametrize("argv", [
    ["experiment", "perturbation", "--objects", "teapot"],
    ["experiment", "perturbation", str(TASKS / "can_850g.yaml"), "--objects", "can"],
    ["experiment", "perturbation", "--reps", "0"],
    ["experiment", "perturbation", "missing_task.yaml"],
    ["experiment", "curve", "--objects", "teapot"],
    ["experiment", "curve", "--points", "1"],
    ["experiment", "curve", "--masses-g", "0", "300"],
    ["experiment", "touch", "--reps", "0"],
    ["experiment", "slip", "--forces", "3", "1"],
    ["experiment", "slip", "--forces", "-1", "2"],
])
def test_bad_arguments_exit_2_with_one_line(argv, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("graspapp experiment: ")


def test_bad_task_file_is_reported_with_its_place(tmp_path, capsys) -> None:
    bad = write_task(tmp_path, VALID_TASK.replace("mass_g: 300", "mass_g: -3"))
    assert main(["experiment", "perturbation", str(bad), "--quiet"]) == 2
    assert "task.mass_g" in capsys.readouterr().err


def test_each_protocol_has_help(capsys) -> None:
    for protocol in ("perturbation", "curve", "touch", "slip"):
        with pytest.raises(SystemExit) as exc:
            main(["experiment", protocol, "--help"])
        assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "--shake-scale" in out and "--forces" in out and "--modulus-kpa" in out and "--masses-g" in out


def test_a_bad_task_file_stops_the_curve_before_any_trial(tmp_path, capsys) -> None:
    bad = write_task(tmp_path, VALID_TASK.replace("mass_g: 300", "mass_g: -3"))
    assert main(["experiment", "curve", str(bad), "--quiet"]) == 2
    assert "task.mass_g" in capsys.readouterr().err
