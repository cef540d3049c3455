"""The CLI surface that needs no physics: validate, tree, schema, errors."""

from __future__ import annotations

import json

import pytest

from app.cli import main
from tests.conftest import TASKS, VALID_TASK, write_task


def test_validate_ok(capsys) -> None:
    assert main(["validate", str(TASKS / "can_850g.yaml"), str(TASKS / "tea_cup.yaml")]) == 0
    out = capsys.readouterr().out
    assert "can_850g.yaml: ok (can, 850 g, biotac_sp" in out and "tea_cup.yaml: ok" in out


def test_validate_reports_each_bad_file(tmp_path, capsys) -> None:
    bad = write_task(tmp_path, VALID_TASK.replace("kp1: 10", "kp1: 0"))
    assert main(["validate", str(TASKS / "can_850g.yaml"), str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:" in err and "task.gains.kp1" in err


@pytest.mark.parametrize("fmt", ["ascii", "unicode", "dot"])
def test_tree_shows_the_phases_and_the_guard(fmt, capsys) -> None:
    assert main(["tree", str(TASKS / "can_850g.yaml"), "--format", fmt]) == 0
    out = capsys.readouterr().out
    for name in ("pick_up", "close with Kp1", "adaptive grasp guard", "shake", "safe stop"):
        assert name in out


def test_tree_with_auto_has_detection(capsys) -> None:
    assert main(["tree", str(TASKS / "tea_cup.yaml")]) == 0
    assert "detect object" in capsys.readouterr().out


def test_schema_describes_task_keys(tmp_path) -> None:
    out = tmp_path / "schema.json"
    assert main(["schema", "-o", str(out)]) == 0
    schema = json.loads(out.read_text())
    task = schema["$defs"]["TaskSpec"]
    assert {"object", "mass_g", "gains", "shake"} <= set(task["properties"])
    assert task["additionalProperties"] is False


def test_shipped_schema_is_current() -> None:
    from app.commands.schema import task_schema

    shipped = json.loads((TASKS / "schema" / "task.schema.json").read_text())
    assert shipped == task_schema(), "run: graspapp schema -o tasks/schema/task.schema.json"


def test_run_reports_bad_task_with_exit_2(tmp_path, capsys) -> None:
    bad = write_task(tmp_path, VALID_TASK.replace("object: can", "object: nope"))
    assert main(["run", str(bad)]) == 2
    assert "unknown object 'nope'" in capsys.readouterr().err


def test_run_override_is_validated(capsys) -> None:
    assert main(["run", str(TASKS / "can_850g.yaml"), "--mass-g", "-5"]) == 2
    assert "task.mass_g" in capsys.readouterr().err


def test_run_notes_a_mass_the_object_cannot_hold(capsys) -> None:
    main(["run", str(TASKS / "tea_cup.yaml"), "--mass-g", "800", "--json", "--no-record"])
    captured = capsys.readouterr()
    assert "note: 800 g is more than the tea_cup weighs filled with sugar (495 g)" in captured.err
    assert '"mass_g": 800' in captured.out  # and the run went ahead
