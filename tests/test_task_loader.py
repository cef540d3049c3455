"""Task files: every error reported at once, on the right line, with what is allowed."""

from __future__ import annotations

import subprocess
import sys

import pytest

from app.task_loader import load_task
from app.yaml_marks import TaskFileError
from tests.conftest import TASKS, VALID_TASK, write_task

N_INCLUDES = 5  # the "include:" line and four library entries


def problems_of(path) -> list[str]:
    with pytest.raises(TaskFileError) as info:
        load_task(path)
    return [str(p) for p in info.value.problems]


def line_of(problem: str) -> int:
    return int(problem.split(":")[1])


@pytest.mark.parametrize("name", sorted(p.name for p in TASKS.glob("*.yaml")))
def test_every_shipped_task_validates(name: str) -> None:
    loaded = load_task(TASKS / name)
    assert loaded.document.task.object in loaded.document.objects
    assert [f.name for f in loaded.files[1:5]] == ["objects.yaml", "pre_grasps.yaml", "fingertips.yaml",
                                                   "robot.yaml"]


def test_valid_task_loads(tmp_path) -> None:
    loaded = load_task(write_task(tmp_path, VALID_TASK))
    assert loaded.document.task.mass_g == 300
    assert loaded.document.fingertip.psi == 5


def test_task_overrides_a_library_value(tmp_path) -> None:
    path = write_task(tmp_path, VALID_TASK + "fingertips:\n  biotac_sp:\n    zeta: 0.2\n")
    doc = load_task(path).document
    assert doc.fingertips["biotac_sp"].zeta == 0.2
    assert doc.fingertips["biotac_sp"].psi == 5  # the rest of the library entry is kept


@pytest.mark.parametrize(
    ("old", "new", "key", "expect"),
    [
        ("object: can", "object: canz", "task.object", "unknown object 'canz'; known: plastic_cup"),
        ("pre_grasp: large_diameter", "pre_grasp: huge", "task.pre_grasp", "known: auto, sphere_3_finger"),
        ("mass_g: 300", "mass_g: 20", "task.mass_g", "less than the empty can"),
        ("mass_g: 300", "mass_g: -3", "task.mass_g", "greater than 0"),
        ("mass_g: 300", "mass_g: heavy", "task.mass_g", "valid number"),
        ("fingertip: biotac_sp", "fingertip: biotac", "task.fingertip", "'biotac_sp' or 'wts_ft'"),
        ("kp1: 10", "kp1: [1, 2, 3]", "task.gains.kp1", "at least 6 items"),
        ("joint: right_j0", "joint: right_j9", "task.shake.oscillations[0].joint", "unknown arm joint 'right_j9'"),
        ("  name: t\n", "  name: t\n  colour: red\n", "task.colour", "unknown key 'colour'; allowed: name"),
        ("speed_peak_rad_s: 0.13", "speed_peak_rad_s: 0.05", "task.shake.speed_peak_rad_s", "at least"),
    ],
)
def test_bad_value_is_reported_on_its_line(tmp_path, old, new, key, expect) -> None:
    body = VALID_TASK.replace(old, new)
    assert body != VALID_TASK
    path = write_task(tmp_path, body)
    [problem] = problems_of(path)
    expected_line = N_INCLUDES + 1 + next(i for i, text in enumerate(body.splitlines()) if new.split("\n")[-2 if
                                          new.endswith("\n") else -1].strip() in text)
    assert problem.startswith(f"{path}:{expected_line}:")
    assert f": {key}: " in problem
    assert expect in problem


def test_every_error_is_reported_at_once(tmp_path) -> None:
    body = VALID_TASK.replace("object: can", "object: canz").replace("mass_g: 300", "mass_g: -1")
    body = body.replace("  name: t\n", "  name: t\n  colour: red\n")
    problems = problems_of(write_task(tmp_path, body))
    assert len(problems) == 3
    assert [line_of(p) for p in problems] == sorted(line_of(p) for p in problems)


def test_degrees_where_radians_are_expected(tmp_path) -> None:
    body = VALID_TASK + "robot:\n  poses:\n    home: [0, -67, 0, 125, 0, 33, 190]\n"
    problems = problems_of(write_task(tmp_path, body))
    assert any("robot.poses.home[1]" in p and "values are radians" in p for p in problems)


def test_wrong_joint_count_in_pre_grasp(tmp_path) -> None:
    body = VALID_TASK + "pre_grasps:\n  large_diameter:\n    pre_shape: [6000, 7000, 7000]\n"
    [problem] = problems_of(write_task(tmp_path, body))
    assert "pre_grasps.large_diameter.pre_shape" in problem and "at least 6 items" in problem
    assert line_of(problem) == N_INCLUDES + VALID_TASK.count("\n") + 3


def test_maestro_units_out_of_range(tmp_path) -> None:
    body = VALID_TASK + "pre_grasps:\n  large_diameter:\n    s_max: [7950, 7950, 7950, 7950, 7950, 9000]\n"
    [problem] = problems_of(write_task(tmp_path, body))
    assert "pre_grasps.large_diameter.s_max[5]" in problem and "less than or equal to 7950" in problem


def test_missing_required_key(tmp_path) -> None:
    body = VALID_TASK.replace("  success: {max_slip_mm: 10}\n", "")
    [problem] = problems_of(write_task(tmp_path, body))
    assert "task.success: required key is missing" in problem


def test_yaml_syntax_error_names_line(tmp_path) -> None:
    path = write_task(tmp_path, VALID_TASK + "  broken: [1, 2\n")
    [problem] = problems_of(path)
    assert problem.startswith(str(path)) and "YAML syntax error" in problem


def test_duplicate_key_is_an_error(tmp_path) -> None:
    path = write_task(tmp_path, VALID_TASK.replace("  seed_placeholder", "") + "task:\n  name: again\n")
    [problem] = problems_of(path)
    assert "duplicate key" in problem and line_of(problem) == N_INCLUDES + VALID_TASK.count("\n") + 1


def test_broken_include(tmp_path) -> None:
    path = tmp_path / "t.yaml"
    path.write_text("include:\n  - nowhere.yaml\n" + VALID_TASK)
    problems = problems_of(path)
    assert problems[0].startswith(f"{path}:2:") and "included file not found" in problems[0]


def test_include_cycle(tmp_path) -> None:
    (tmp_path / "a.yaml").write_text("include: [b.yaml]\n")
    (tmp_path / "b.yaml").write_text("include: [a.yaml]\n")
    problems = problems_of(tmp_path / "a.yaml")
    assert any("include cycle: a.yaml -> b.yaml -> a.yaml" in p for p in problems)


def test_error_in_included_file_names_that_file(tmp_path) -> None:
    lib = tmp_path / "mine.yaml"
    lib.write_text("fingertips:\n  biotac_sp:\n    psi: 0\n")
    path = write_task(tmp_path, VALID_TASK + "include_extra: 1\n")
    text = path.read_text().replace("robot.yaml\n", f"robot.yaml\n  - {lib}\n", 1)
    path.write_text(text)
    problems = problems_of(path)
    assert any(p.startswith(f"{lib}:3:") and "fingertips.biotac_sp.psi" in p for p in problems)
    assert any("unknown key 'include_extra'" in p for p in problems)


def test_cli_validate_exit_2_without_traceback(tmp_path) -> None:
    path = write_task(tmp_path, VALID_TASK.replace("object: can", "object: canz"))
    proc = subprocess.run([sys.executable, "-m", "app.cli", "validate", str(path)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert "unknown object 'canz'" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_a_robot_file_without_the_retreat_pose_is_rejected(tmp_path) -> None:
    """The tree backs the open hand off the object before going home: a robot file taught before
    that pose existed must say so at load time, not fail when the task reaches the release."""
    robot = (TASKS / "library" / "robot.yaml").read_text()
    without = "".join(line for line in robot.splitlines(keepends=True) if not line.lstrip().startswith("retreat:"))
    assert without != robot
    (tmp_path / "robot.yaml").write_text(without)
    body = write_task(tmp_path, VALID_TASK).read_text().replace(str(TASKS / "library" / "robot.yaml"),
                                                                 str(tmp_path / "robot.yaml"))
    (tmp_path / "task.yaml").write_text(body)
    problems = problems_of(tmp_path / "task.yaml")
    assert any("robot.poses" in p and "'retreat' is required" in p for p in problems), problems


def test_an_unknown_filling_names_the_objects_line(tmp_path) -> None:
    body = VALID_TASK + "objects:\n  can:\n    filling: {substance: sand, capacity_ml: 100}\n"
    [problem] = problems_of(write_task(tmp_path, body))
    assert "objects.can.filling.substance" in problem and "unknown filling 'sand'" in problem
    assert "sugar" in problem


def test_the_full_object_is_its_empty_mass_plus_its_volume_of_filling() -> None:
    doc = load_task(TASKS / "tea_cup.yaml").document
    assert doc.full_mass_g("tea_cup") == pytest.approx(260 + 277 * 0.85)
    assert doc.full_mass_g("water_bottle") == pytest.approx(18 + 480 * 1.0)


def test_a_mass_beyond_the_full_object_is_named() -> None:
    heavy = load_task(TASKS / "tea_cup.yaml", overrides={"task.mass_g": 800}).document
    assert heavy.beyond_full() == "800 g is more than the tea_cup weighs filled with sugar (495 g)"
    assert load_task(TASKS / "tea_cup.yaml", overrides={"task.mass_g": 490}).document.beyond_full() is None


@pytest.mark.parametrize(("library", "section", "key"), [
    ("objects.yaml", "objects", "task.object"),
    ("pre_grasps.yaml", "pre_grasps", "task.pre_grasp"),
    ("fingertips.yaml", "fingertips", "task.fingertip"),
])
def test_an_empty_section_leaves_the_task_s_name_unknown(tmp_path, library: str, section: str, key: str) -> None:
    """A section that is there but empty (not included from the library) names nothing the task can use."""
    body = write_task(tmp_path, VALID_TASK + f"{section}: {{}}\n").read_text()
    (tmp_path / "task.yaml").write_text(body.replace(f"  - {TASKS / 'library' / library}\n", ""))
    problems = problems_of(tmp_path / "task.yaml")
    assert any(f": {key}: " in p for p in problems), problems


def test_a_name_given_as_a_list_is_a_type_error(tmp_path) -> None:
    path = write_task(tmp_path, VALID_TASK.replace("fingertip: biotac_sp", "fingertip: [biotac_sp]"))
    problems = problems_of(path)
    # The name is a registered fingertip type's, checked once it is a string.
    assert any("task.fingertip: Input should be a valid string (found list)" in p for p in problems), problems


def test_a_task_file_error_survives_the_trip_from_a_worker_process(tmp_path) -> None:
    """Trials run in worker processes: their TaskFileError comes back pickled, with its problems."""
    import pickle

    bad = write_task(tmp_path, VALID_TASK.replace("mass_g: 300", "mass_g: -3"))
    with pytest.raises(TaskFileError) as exc:
        load_task(bad)
    back = pickle.loads(pickle.dumps(exc.value))
    assert isinstance(back, TaskFileError)
    assert str(back) == str(exc.value) and len(back.problems) == len(exc.value.problems)
