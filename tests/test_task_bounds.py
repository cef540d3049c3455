"""Physical bounds of task files: a value the robot, the sensors or the simulation cannot
honour is a load error on its own key and line, never a late crash, a hang or a silent clip."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from app.cli import main
from app.commands.devices import load_hardware
from app.task_loader import load_task
from app.yaml_marks import Problem, TaskFileError, load_marked
from tests.conftest import LIBRARY, TASKS

CAN = TASKS / "can_850g.yaml"
CUBE = TASKS / "cube_box.yaml"  # pre_grasp: auto, so every pre-grasp may be used

LIFT = "[3.0, -0.3892, -0.0575, 1.6104, 0.2054, -1.2171, 3.2983]"  # right_j0 3.0 rad: 10° more passes 3.0503
SPEEDS = [1.74, 1.328, 1.957, 1.957, 3.485, 3.485, 4.545]


def speeds(j: int, value: str) -> str:
    return "[" + ", ".join(value if i == j else str(v) for i, v in enumerate(SPEEDS)) + "]"


def edited(tmp_path: Path, key: str, value: str, base: Path = CAN) -> tuple[Path, int]:
    """A task that includes the shipped ``base`` and restates ``key`` (dotted) as ``value`` (YAML);
    returns the file and the line of the restated key."""
    parts = key.split(".")
    lines = ["include:", f"  - {base}"]
    lines += [f"{'  ' * depth}{part}:" for depth, part in enumerate(parts[:-1])]
    lines.append(f"{'  ' * (len(parts) - 1)}{parts[-1]}: {value}")
    path = tmp_path / "edited.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path, len(lines)


def line_in(path: Path, marker: str) -> int:
    return next(i for i, text in enumerate(path.read_text().splitlines(), 1) if marker in text)


def problems_of(path: Path) -> list[Problem]:
    with pytest.raises(TaskFileError) as info:
        load_task(path)
    return info.value.problems


# (key restated, YAML value, key path blamed, message fragment, where: None = the restated line,
#  else (file, text on the blamed line))
CASES = [
    # finite numbers everywhere, list items too
    ("task.mass_g", ".nan", "task.mass_g", "finite number", None),
    ("task.gains.kp1", ".inf", "task.gains.kp1", "finite number", None),
    ("task.gains.kp2", "[5, 5, 5, 5, 5, .nan]", "task.gains.kp2[5]", "finite number", None),
    ("task.shake.amplitude_deg", ".nan", "task.shake.amplitude_deg", "finite number", None),
    ("robot.poses.home", "[0, .nan, 0, 2.18, 0, 0.57, 3.3161]", "robot.poses.home[1]", "finite number", None),
    ("fingertips.biotac_sp.zeta", ".nan", "fingertips.biotac_sp.zeta", "finite number", None),
    # true/false (and YAML's yes/no/on/off) are not numbers: pydantic alone would read true as 1
    ("task.gains.kp1", "true", "task.gains.kp1", "a number is needed here, not true", None),
    ("task.gains.kp2", "[5, 5, 5, yes, 5, 5]", "task.gains.kp2[3]", "a number is needed here, not true", None),
    ("task.mass_g", "off", "task.mass_g", "a number is needed here, not false", None),
    ("sim.physics.timestep_s", "on", "sim.physics.timestep_s", "a number is needed here, not true", None),
    ("objects.can.empty_mass_g", ".inf", "objects.can.empty_mass_g", "finite number", None),
    ("materials.friction.silicone.foil_plastic", "{mu: .nan, source: x}",
     "materials.friction.silicone.foil_plastic.mu", "finite number", None),
    ("sim.world.table_top_z_m", ".nan", "sim.world.table_top_z_m", "finite number", None),
    ("sim.physics.contact_solref", "[.nan, 1.0]", "sim.physics.contact_solref[0]", "finite number", None),
    ("sim.physics.timestep_s", ".nan", "sim.physics.timestep_s", "finite number", None),
    ("sim.fingertips.wts_ft.size_mm", "[38, .inf, 12]", "sim.fingertips.wts_ft.size_mm[1]", "finite number",
     None),
    ("sim.fingertips.biotac_sp.skin_start_temp_c", ".nan", "sim.fingertips.biotac_sp.skin_start_temp_c",
     "finite number", None),
    ("hardware.wts_ft", "{ports: {thumb: a, index: b, ring: c}, rate_hz: .nan}", "hardware.wts_ft.rate_hz",
     "finite number", None),
    ("hardware.camera", "{kind: opencv, intrinsics: [.nan, 500, 320, 240]}", "hardware.camera.intrinsics[0]",
     "finite number", None),
    # arm speeds within the Sawyer's published joint limits
    ("robot.arm.max_speed_rad_s", speeds(0, "174"), "robot.arm.max_speed_rad_s[0]", "1.74", None),
    ("robot.arm.max_speed_rad_s", speeds(6, ".inf"), "robot.arm.max_speed_rad_s[6]", "finite number", None),
    ("robot.arm.max_speed_rad_s", speeds(1, "1.5"), "robot.arm.max_speed_rad_s[1]", "published 1.328", None),
    ("robot.arm.max_speed_rad_s", speeds(3, "0"), "robot.arm.max_speed_rad_s[3]", "greater than 0", None),
    ("robot.arm.speed_fraction", "1.5", "robot.arm.speed_fraction", "less than or equal to 1", None),
    ("task.shake.speed_peak_rad_s", "1.8", "task.shake.speed_peak_rad_s", "right_j0's max speed 1.74", None),
    # positive slopes and gains
    ("sim.hand.feedback_slope", "0", "sim.hand.feedback_slope", "divide by zero", None),
    ("sim.hand.feedback_slope", "6.3", "sim.hand.feedback_slope", "less than or equal to -2", None),
    ("sim.hand.feedback_intercept", "20000", "sim.hand.feedback_intercept", "outside the potentiometer", None),
    ("task.gains.kp1", "0", "task.gains.kp1", "never closes", None),
    ("task.gains.kp2", "-5", "task.gains.kp2", "greater than 0", None),
    ("task.gains.kp1", "[10, 10, 10, 0, 10, 10]", "task.gains.kp1[3]", "greater than 0", None),
    # finite, positive timeouts
    ("robot.arm.move_timeout_s", ".inf", "robot.arm.move_timeout_s", "finite number", None),
    ("robot.hand.move_timeout_s", "0", "robot.hand.move_timeout_s", "greater than 0", None),
    ("robot.hand.move_timeout_s", "100000.0", "robot.hand.move_timeout_s", "at most 600 s", None),
    ("fingertips.wts_ft.stale_after_s", ".inf", "fingertips.wts_ft.stale_after_s", "finite number", None),
    ("fingertips.biotac_sp.stale_after_s", "0.01", "fingertips.biotac_sp.stale_after_s", "one BioTac SP frame",
     None),
    ("hardware.ar10", "{port: /dev/null, calibration_file: c.txt, error_poll_s: .inf}",
     "hardware.ar10.error_poll_s", "finite number", None),
    ("hardware.camera", "{kind: realsense, timeout_ms: 0}", "hardware.camera.timeout_ms", "greater than or equal",
     None),
    ("robot.arm.move_timeout_s", "1", "robot.arm.move_timeout_s", "shorter than the move home -> pick_up", None),
    ("robot.hand.speed", "1", "robot.hand.speed", "longer than robot.hand.move_timeout_s", None),
    # shakes that finish
    ("task.shake.speed_start_rad_s", "0.000001", "task.shake.speed_start_rad_s", "fill memory", None),
    ("task.shake.speed_peak_rad_s", "10", "task.shake.speed_peak_rad_s", "less than or equal to 4.545", None),
    ("task.shake", "{speed_start_rad_s: 0.01, speed_peak_rad_s: 0.02, amplitude_deg: 30, "
     "oscillations: [{axis: horizontal, joint: right_j0, count: 20}]}",
     "task.shake.speed_start_rad_s", "would last up to", None),
    ("task.shake.oscillations", "[{axis: horizontal, joint: right_j0, count: 0}]",
     "task.shake.oscillations[0].count", "greater than or equal to 1", None),
    ("robot.poses.lift", LIFT, "task.shake.amplitude_deg", "leaves the joint's limits", (CAN, "amplitude_deg")),
    # the release and the pre-shape inside [s_min, s_max]
    ("robot.hand.open", "[7950, 7950, 7950, 7950, 7950, 4250]", "robot.hand.open[5]", "'large_diameter'", None),
    ("pre_grasps.large_diameter.s_max", "[7950, 7950, 7950, 7950, 7950, 7920]", "robot.hand.open[5]",
     "s_max[5]", (LIBRARY / "robot.yaml", "open:")),
    ("pre_grasps.large_diameter.pre_shape", "[7300, 7900, 7900, 7900, 7900, 4200]",
     "pre_grasps.large_diameter.pre_shape[5]", "outside [s_min, s_max]", None),
    # arm joint limits: ordered, finite, the robot's own; blamed on the limit, not on the poses
    ("robot.arm.limits_rad.right_j0", "[3.0, -3.0]", "robot.arm.limits_rad.right_j0", "must be below", None),
    ("robot.arm.limits_rad.right_j1", "[.nan, 2.0]", "robot.arm.limits_rad.right_j1[0]", "finite number", None),
    ("robot.arm.limits_rad.right_j2", "[-4.0, 3.0]", "robot.arm.limits_rad.right_j2[0]", "published", None),
    ("robot.arm.limits_rad.right_j6", "[-4.7, .inf]", "robot.arm.limits_rad.right_j6[1]", "finite number", None),
    # simulation parameters in their physical ranges
    ("sim.physics.contact_solref", "[0.001, 1.0]", "sim.physics.contact_solref[0]", "under 2 timesteps", None),
    ("sim.physics.contact_solref", "[0.004, 0]", "sim.physics.contact_solref[1]", "damping ratio", None),
    ("sim.physics.deformable_solref", "[-0.02, 0.7]", "sim.physics.deformable_solref[0]", "greater than 0", None),
    ("sim.physics.contact_solimp", "[0.95, 1.2, 0.001, 0.5, 2.0]", "sim.physics.contact_solimp[1]",
     "less than 1", None),
    ("sim.physics.contact_solimp", "[0.95, 0.99, 0.001, 0.5, 0.5]", "sim.physics.contact_solimp[4]",
     "MuJoCo needs >= 1", None),
    ("sim.world.table_top_z_m", "5", "sim.world.table_top_z_m", "reach", None),
    ("sim.world.grasp_region_xy_m", "[1.2, 0.6]", "sim.world.grasp_region_xy_m", "beyond the Sawyer's", None),
    ("sim.world.grasp_height_m", "0", "sim.world.grasp_height_m", "greater than 0", None),
    ("sim.world.drop_below_table_m", "0.8", "sim.world.drop_below_table_m", "floor", None),
    ("sim.hand.proximal_range_rad", "7", "sim.hand.proximal_range_rad", "at most π", None),
    ("sim.fingertips.biotac_sp.electrode_floor_counts", "2500", "sim.fingertips.biotac_sp.electrode_floor_counts",
     "not below the rest reading", None),
    ("sim.fingertips.wts_ft.cell_pitch_mm", "6", "sim.fingertips.wts_ft.cell_pitch_mm", "more than the", None),
    ("sim.fingertips.wts_ft.skin_stiffness_n_per_mm", "1000000000.0", "sim.fingertips.wts_ft.skin_stiffness_n_per_mm",
     "no longer a skin", None),
    ("sim.fingertips.biotac_sp.pdc_counts_per_n", "1000000000.0", "sim.fingertips.biotac_sp.pdc_counts_per_n",
     "one newton would saturate", None),
    ("sim.hand.armature_kgm2", "5", "sim.hand.armature_kgm2", "less than or equal to 1", None),
    # every object's material in the friction table of every surface touching it
    ("objects.can.material", "steel", "objects.can.material", "no friction against table, hand_plastic", None),
    ("objects.tea_cup.material", "granite", "objects.tea_cup.material", "'granite' has no friction", None),
    ("sim.fingertips.wts_ft.skin", "latex", "sim.fingertips.wts_ft.skin", "no surface 'latex'", None),
    # counts, fractions and rates
    ("fingertips.biotac_sp.psi", "30", "fingertips.biotac_sp.psi", "the channels count 28", None),
    ("fingertips.biotac_sp.filter", "{p: 1.0}", "fingertips.biotac_sp.filter.p", "freeze", None),
    ("robot.control.tick_hz", "0", "robot.control.tick_hz", "greater than or equal to 1", None),
    ("objects.cube_box.shape", "{kind: tapered_box, size_mm: [30, 30, 80], taper_deg: 20}",
     "objects.cube_box.shape.taper_deg", "before its top", None),
    ("objects.can.filling", "{substance: sugar, capacity_ml: 2000}", "objects.can.filling.capacity_ml",
     "more than the cylinder's outer volume (1270 ml)", None),
    ("hardware.camera", "{kind: opencv, width: 0}", "hardware.camera.width", "greater than or equal to 1", None),
]


@pytest.mark.parametrize(("key", "value", "blamed", "expect", "where"), CASES,
                         ids=[f"{c[0]}={c[1]}"[:60] for c in CASES])
def test_an_out_of_bounds_value_is_blamed_on_its_key_and_line(
    tmp_path: Path, key: str, value: str, blamed: str, expect: str, where: tuple[Path, str] | None
) -> None:
    path, line = edited(tmp_path, key, value)
    problems = problems_of(path)
    file, line = (path, line) if where is None else (where[0], line_in(where[0], where[1]))
    hits = [p for p in problems if p.key_path == blamed]
    assert hits, [str(p) for p in problems]
    assert any(p.mark.file.resolve() == file.resolve() and p.mark.line == line and expect in p.message
               for p in hits), [str(p) for p in hits]


def test_there_are_enough_cases() -> None:
    assert len(CASES) >= 40


def test_a_bound_error_says_why_the_bound_is_there(tmp_path: Path) -> None:
    path, _ = edited(tmp_path, "robot.arm.max_speed_rad_s", speeds(0, "174"))
    [problem] = problems_of(path)
    assert "less than or equal to 1.74" in problem.message
    assert "sawyer_base.urdf.xacro" in problem.message  # the published source of the bound


def test_inverted_limits_are_reported_once_not_on_every_pose(tmp_path: Path) -> None:
    path, line = edited(tmp_path, "robot.arm.limits_rad.right_j3", "[3.0, -3.0]")
    problems = problems_of(path)
    assert [(p.key_path, p.mark.line) for p in problems] == [("robot.arm.limits_rad.right_j3", line)]


def test_a_missing_material_is_one_problem_per_object(tmp_path: Path) -> None:
    path, _ = edited(tmp_path, "objects.can.material", "steel")
    assert len(problems_of(path)) == 1


def test_a_skin_without_the_objects_material_blames_the_object_in_the_library(tmp_path: Path) -> None:
    """Found at load, on objects.<name>.material, not as exit 3 when the simulated world is built."""
    materials = (LIBRARY / "materials.yaml").read_text()
    rubber = materials.index("    rubber:")
    cut = materials.index("      foil_plastic:", rubber)
    edited_materials = materials[:cut] + materials[materials.index("\n", cut) + 1:]
    (tmp_path / "materials.yaml").write_text(edited_materials)
    task = CAN.read_text().replace("library/materials.yaml", str(tmp_path / "materials.yaml"))
    task = task.replace("  - library/", f"  - {LIBRARY}/")
    (tmp_path / "task.yaml").write_text(task)
    [problem] = problems_of(tmp_path / "task.yaml")
    objects = LIBRARY / "objects.yaml"
    assert problem.key_path == "objects.can.material" and "against rubber" in problem.message
    assert problem.mark.file.resolve() == objects.resolve()
    assert problem.mark.line == line_in(objects, "material: foil_plastic")


def test_the_release_is_checked_against_every_pre_grasp_auto_may_choose(tmp_path: Path) -> None:
    narrow = "[7900, 7950, 7950, 7950, 7950, 7950]"
    path, _ = edited(tmp_path, "pre_grasps.precision_sphere.s_max", narrow, base=CUBE)
    [problem] = problems_of(path)
    assert problem.key_path == "robot.hand.open[0]" and "'precision_sphere'" in problem.message
    # A task with its own pre-grasp never releases under precision_sphere's limits.
    path, _ = edited(tmp_path, "pre_grasps.precision_sphere.s_max", narrow, base=CAN)
    assert load_task(path).document.pre_grasps["precision_sphere"].s_max[0] == 7900


def test_a_shake_speed_of_a_micro_radian_per_second_is_refused_before_planning(tmp_path: Path) -> None:
    """It used to plan for 54 s and then raise MemoryError; now it is a load error naming the key."""
    path, line = edited(tmp_path, "task.shake.speed_start_rad_s", "0.000001")
    [problem] = problems_of(path)
    assert (problem.key_path, problem.mark.line) == ("task.shake.speed_start_rad_s", line)


@pytest.mark.parametrize("name", sorted(p.name for p in TASKS.glob("*.yaml")))
def test_every_shipped_task_still_validates(name: str) -> None:
    doc = load_task(TASKS / name).document
    assert doc.sim is not None and doc.materials is not None  # the sim sections were checked too


@pytest.mark.parametrize("name", sorted(p.name for p in (TASKS / "hardware").glob("*.yaml")))
def test_every_shipped_hardware_file_still_validates(name: str) -> None:
    spec = load_hardware(TASKS / "hardware" / name)
    assert spec.ar10 is not None and spec.wts_ft is not None


def test_a_hardware_file_with_a_nan_rate_is_refused(tmp_path: Path) -> None:
    text = (TASKS / "hardware" / "emulated.yaml").read_text().replace("rate_hz: 200", "rate_hz: .nan")
    (tmp_path / "hw.yaml").write_text(text)
    with pytest.raises(TaskFileError) as info:
        load_hardware(tmp_path / "hw.yaml")
    [problem] = info.value.problems
    assert problem.key_path == "hardware.wts_ft.rate_hz" and problem.mark.line == line_in(tmp_path / "hw.yaml",
                                                                                           "rate_hz")


def test_cli_validate_exits_2_naming_the_bound_without_a_traceback(tmp_path: Path, capsys) -> None:
    path, line = edited(tmp_path, "sim.hand.feedback_slope", "0")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{line}:" in err and "sim.hand.feedback_slope" in err
    assert "Traceback" not in err


def test_the_shipped_schema_carries_the_bounds() -> None:
    """Editors check task files against it (tests/test_cli.py checks it is regenerated)."""
    shipped = json.loads((TASKS / "schema" / "task.schema.json").read_text())
    speeds_schema = shipped["$defs"]["ArmSpec"]["properties"]["max_speed_rad_s"]["prefixItems"]
    assert [item["maximum"] for item in speeds_schema] == SPEEDS


def _numeric_leaves(data: object, path: tuple = ()) -> list[tuple]:
    """Key paths of every number (and every list item that is a number) in ``data``."""
    if isinstance(data, dict):
        return [leaf for key, value in data.items() for leaf in _numeric_leaves(value, (*path, key))]
    if isinstance(data, list):
        return [leaf for i, value in enumerate(data) for leaf in _numeric_leaves(value, (*path, i))]
    return [path] if isinstance(data, int | float) and not isinstance(data, bool) else []


def _with(data: dict, leaf: tuple, value: float) -> dict:
    """A deep copy of ``data`` with the number at ``leaf`` replaced by ``value``."""
    out = copy.deepcopy(data)
    node = out
    for key in leaf[:-1]:
        node = node[key]
    node[leaf[-1]] = value
    return out


def test_no_number_anywhere_in_a_shipped_task_may_be_nan_or_infinite() -> None:
    import pydantic

    from trees.task_model import Document

    resolved = load_task(CAN).resolved
    leaves = _numeric_leaves(resolved)
    assert len(leaves) > 150  # task, library, robot, materials and sim numbers
    for leaf in leaves:
        for bad in (float("nan"), float("inf"), float("-inf")):
            with pytest.raises(pydantic.ValidationError):
                Document.model_validate(_with(resolved, leaf, bad))


def test_no_number_of_the_lab_hardware_file_may_be_nan_or_infinite() -> None:
    import pydantic

    from drivers.hardware.config import HardwareSpec

    section = load_marked(TASKS / "hardware" / "lab.yaml").data["hardware"]
    section = {**section, "camera": {**section["camera"], "kind": "opencv", "intrinsics": [600, 600, 320, 240]}}
    leaves = _numeric_leaves(section)
    assert len(leaves) >= 10
    for leaf in leaves:
        with pytest.raises(pydantic.ValidationError):
            HardwareSpec.model_validate(_with(section, leaf, float("nan")))
