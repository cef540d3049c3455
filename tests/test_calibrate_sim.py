"""``graspapp calibrate sim``: its input files, the mass-limit estimate, a tiny real study and its resume."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import main
from app.cli_io import InputError
from app.experiments.calibration import make_sampler
from app.experiments.calibration_files import load_calibration
from app.experiments.calibration_measure import fifty_percent_mass
from app.yaml_marks import TaskFileError
from tests.conftest import REPO, TASKS
from tests.waiting import wait_for

SHIPPED = TASKS / "calibration"
# The cheapest real target: one push of the sponge onto the WTS-FT (≈ 1.5 s of wall time).
ONE_PUSH = ("targets:\n"
            f"  - {{kind: touch, fingertip: wts_ft, value: 30, tolerance: 4.5, reps: 1, task: {TASKS}/tea_cup.yaml}}\n")
ONE_GAIN = ("parameters:\n"
            "  sim.fingertips.wts_ft.cell_counts_per_kpa: {low: 150, high: 300, log: true, why: cell gain}\n")


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _problems(params: Path, targets: Path) -> list[str]:
    with pytest.raises(TaskFileError) as info:
        load_calibration(params, targets)
    return [str(p) for p in info.value.problems]


def test_the_shipped_files_load() -> None:
    spec = load_calibration(SHIPPED / "parameters.yaml", SHIPPED / "study_targets.yaml")
    study_rows = {"touch_biotac_sp", "touch_wts_ft", "can_biotac_sp", "can_wts_ft", "tea_cup_biotac_sp",
                  "tea_cup_wts_ft"}
    empties = {f"{o}_{tip}_held" for o in ("plastic_cup", "tea_cup", "can", "water_bottle", "cube_box")
               for tip in ("biotac_sp", "wts_ft")}
    assert {t.name for t in spec.targets} == study_rows | empties
    # Each constraint row is the empty object's mass.
    assert {t.spec.mass_g for t in spec.targets if t.kind == "held_fraction" and t.spec.object == "can"} == {45.0}
    assert all(p.why for p in spec.parameters)
    assert not [p.key for p in spec.parameters if p.key.startswith(("objects.", "task."))]


def test_parameter_file_errors_are_at_their_line(tmp_path: Path) -> None:
    params = _write(tmp_path, "p.yaml", "parameters:\n"
                    "  sim.hand.servo_stiffness_nm_per_rad: {low: 250, high: 12, why: backwards}\n"
                    "  sim.fingertips.wts_ft.cell_counts_per_kpa: {low: 100, high: 600}\n"
                    "  sim.hand.link_mass_g: {low: 0, high: 30, log: true, why: log of zero}\n"
                    "  sim.hand.armature_kgm2: {low: 0.001, high: 0.1, why: x, step: 2}\n")
    problems = _problems(params, _write(tmp_path, "t.yaml", ONE_PUSH))
    assert any(p.startswith(f"{params}:2:") and "low (250) must be below high (12)" in p for p in problems)
    assert any(p.startswith(f"{params}:3:") and "why" in p and "required" in p for p in problems)
    assert any(p.startswith(f"{params}:4:") and "positive low" in p for p in problems)
    assert any(p.startswith(f"{params}:5:") and "unknown key 'step'" in p for p in problems)


def test_a_per_object_parameter_is_refused(tmp_path: Path) -> None:
    params = _write(tmp_path, "p.yaml", ONE_GAIN + "  objects.can.empty_mass_g: {low: 50, high: 80, why: fudge}\n")
    problems = _problems(params, _write(tmp_path, "t.yaml", ONE_PUSH))
    assert len(problems) == 1
    assert problems[0].startswith(f"{params}:3:") and "never fits per-object factors" in problems[0]


def test_a_parameter_must_name_a_number_in_the_task_and_its_range_must_load(tmp_path: Path) -> None:
    params = _write(tmp_path, "p.yaml", "parameters:\n"
                    "  sim.hand.no_such_thing: {low: 1, high: 2, why: typo}\n"
                    "  sim.fingertips.wts_ft.skin: {low: 1, high: 2, why: a material name}\n")
    problems = _problems(params, _write(tmp_path, "t.yaml", ONE_PUSH))
    assert [p.split(" ")[0] for p in problems] == [f"{params}:2:3:", f"{params}:3:3:"]
    assert all("not a number in the task document" in p for p in problems)
    params = _write(tmp_path, "p2.yaml", "parameters:\n"
                    "  materials.friction.rubber.foil_plastic.mu:\n    {low: 0.4, high: 5, why: too high}\n")
    problems = _problems(params, _write(tmp_path, "t.yaml", ONE_PUSH))
    assert len(problems) == 1 and problems[0].startswith(f"{params}:3:") and "high 5 is refused" in problems[0]


def test_target_file_errors_are_at_their_line(tmp_path: Path) -> None:
    targets = _write(tmp_path, "t.yaml", "targets:\n"
                     "  - {kind: touch, fingertip: wts_ft, value: 30, tolerance: -1}\n"
                     "  - {kind: grip, fingertip: wts_ft, value: 30, tolerance: 1}\n"
                     "  - {kind: mass_limit, object: can, fingertip: gecko, value: 300, tolerance: 45}\n"
                     "  - {kind: mass_limit, object: can, fingertip: wts_ft, value: 300, tolerance: 45,\n"
                     "     masses: [400, 300]}\n")
    problems = _problems(_write(tmp_path, "p.yaml", ONE_GAIN), targets)
    assert any(p.startswith(f"{targets}:2:") and "tolerance" in p and "greater than 0" in p for p in problems)
    assert any(p.startswith(f"{targets}:3:") and "grip" in p for p in problems)
    assert any(p.startswith(f"{targets}:4:") and "fingertip" in p for p in problems)
    assert any(p.startswith(f"{targets}:5:") and "ascending" in p for p in problems)


def test_a_mass_target_below_the_empty_object_or_on_another_object_is_refused(tmp_path: Path) -> None:
    targets = _write(tmp_path, "t.yaml", "targets:\n"
                     f"  - {{kind: mass_limit, object: can, fingertip: wts_ft, value: 60, tolerance: 20}}\n"
                     f"  - {{kind: mass_limit, object: can, fingertip: wts_ft, value: 300, tolerance: 45,\n"
                     f"     task: {TASKS}/tea_cup.yaml}}\n")
    problems = _problems(_write(tmp_path, "p.yaml", ONE_GAIN), targets)
    assert any(p.startswith(f"{targets}:2:") and "below the empty can (45 g)" in p for p in problems)
    assert any(p.startswith(f"{targets}:3:") and "grasps 'tea_cup'" in p for p in problems)
    assert any(p.startswith(f"{targets}:3:") and "'can_wts_ft' is used twice" in p for p in problems)


def test_a_held_fraction_target_defaults_to_the_empty_object_and_measures_the_fraction_held(
        tmp_path: Path) -> None:
    from app.experiments.calibration_measure import jobs_for, measure
    from app.experiments.trials import TrialRecord

    targets = _write(tmp_path, "t.yaml", "targets:\n"
                     "  - {kind: held_fraction, object: cube_box, fingertip: wts_ft, seeds: 3}\n"
                     "  - {kind: held_fraction, object: can, fingertip: wts_ft, mass_g: 20}\n")
    problems = _problems(_write(tmp_path, "p.yaml", ONE_GAIN), targets)
    assert len(problems) == 1 and problems[0].startswith(f"{targets}:3:")
    assert "below the empty can (45 g)" in problems[0]

    targets.write_text("targets:\n  - {kind: held_fraction, object: cube_box, fingertip: wts_ft, seeds: 3}\n")
    (target,) = load_calibration(_write(tmp_path, "p.yaml", ONE_GAIN), targets).targets
    assert target.name == "cube_box_wts_ft_held"
    jobs = jobs_for(target, {}, first_id=0)
    assert [j.level for j in jobs] == [140.0] * 3  # the empty cube box, each fixed seed once
    assert len({j.seed for j in jobs}) == 3

    def record(outcome: str) -> TrialRecord:
        return TrialRecord("perturbation", "cube_box", "wts_ft", 140.0, 0, 1, outcome, 0.0)

    result = measure(target, [record("held"), record("dropped"), record("held")])
    assert result.measured == pytest.approx(2 / 3, abs=1e-12)
    assert result.residual == pytest.approx((2 / 3 - 1.0) / 0.1, abs=1e-9)
    assert result.curve[0].outcomes == {"dropped": 1, "held": 2}


def test_the_held_fraction_csv_has_one_column_per_outcome(tmp_path: Path) -> None:
    from app.experiments.calibration_measure import CurvePoint, TargetResult
    from app.experiments.calibration_report import write_curves_csv

    curve = [CurvePoint(250.0, 2, 2, {"held": 2}), CurvePoint(350.0, 0, 2, {"dropped": 1, "slipped": 1})]
    write_curves_csv(tmp_path / "c.csv", [TargetResult("can_wts_ft", "mass_limit", "wts_ft", 300, 45, 300, 0, "",
                                                        curve)])
    with (tmp_path / "c.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["target", "mass_g", "held", "runs", "held_fraction", "dropped", "slipped"]
    assert rows[2] == ["can_wts_ft", "350.0", "0", "2", "0.0", "1", "1"]


def test_the_held_fraction_figure_is_drawn_in_the_fingertips_colour(tmp_path: Path) -> None:
    from app.experiments.calibration_measure import CurvePoint, TargetResult
    from app.experiments.calibration_report import plot_curves

    curve = [CurvePoint(250.0, 2, 2, {"held": 2}), CurvePoint(350.0, 0, 2, {"dropped": 2})]
    plot_curves(tmp_path / "h.png", [TargetResult("can_wts_ft", "mass_limit", "wts_ft", 300, 45, 300, 0, "", curve)])
    assert (tmp_path / "h.png").read_bytes().startswith(b"\x89PNG")


@pytest.mark.parametrize(("fractions", "expected"), [
    ([1, 1, 0, 0], 300.0),      # a sharp limit between 250 and 350 g: the midpoint
    ([1, 1, 1, 1], 500.0),      # held everywhere: beyond the heaviest mass
    ([0, 0, 0, 0], 100.0),      # held nowhere: below the lightest
    ([1, 0.5, 0.5, 0], 300.0),  # a spread limit centred on 300 g
])
def test_the_fifty_percent_mass_of_a_held_fraction_curve(fractions: list[float], expected: float) -> None:
    assert fifty_percent_mass([150, 250, 350, 450], fractions) == pytest.approx(expected, abs=1e-9)


def test_cmaes_missing_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "cmaes", None)  # import cmaes now raises ImportError
    with pytest.raises(InputError, match="pip install cmaes"):
        make_sampler("cmaes", 0)


def _calibrate(tmp_path: Path, out: str, *extra: str) -> int:
    return main(["calibrate", "sim", "--params", str(_write(tmp_path, "p.yaml", ONE_GAIN)),
                 "--targets", str(_write(tmp_path, "t.yaml", ONE_PUSH)), "--out", str(tmp_path / out),
                 "--study-dir", str(tmp_path / "study"), *extra])


def test_a_tiny_calibration_writes_its_report_and_resumes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _calibrate(tmp_path, "first", "--trials", "2") == 0
    err = capsys.readouterr().err
    assert "trial 1/2" in err and "trial 2/2" in err and "ETA" in err
    summary = json.loads((tmp_path / "first" / "summary.json").read_text())
    best = summary["best"]
    (fitted,) = best["parameters"]
    assert 150 <= fitted["value"] <= 300 and fitted["current"] == 215
    (target,) = best["targets"]
    assert target["name"] == "touch_wts_ft"
    assert target["residual"] == pytest.approx((target["measured"] - 30) / 4.5, rel=1e-9)
    assert 10 < target["measured"] < 60  # a push's deformation at detection, mm
    assert "## Fitted parameters" in (tmp_path / "first" / "summary.md").read_text()

    assert _calibrate(tmp_path, "again", "--trials", "3") == 2  # the study exists: --resume, or another folder
    assert f"--study-dir {tmp_path / 'study'}: holds a study already" in capsys.readouterr().err

    assert _calibrate(tmp_path, "resumed", "--trials", "3", "--resume") == 0
    assert "trial 3/3" in capsys.readouterr().err
    with (tmp_path / "resumed" / "trials.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["trial"], r["state"]) for r in rows] == [("0", "COMPLETE"), ("1", "COMPLETE"), ("2", "COMPLETE")]
    assert json.loads((tmp_path / "resumed" / "summary.json").read_text())["completed_trials"] == 3


def test_resume_needs_a_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _calibrate(tmp_path, "out", "--resume") == 2
    assert "no study to resume" in capsys.readouterr().err
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / "study.journal").write_text("not a journal\n")
    assert _calibrate(tmp_path, "out", "--resume") == 2
    assert "study.journal holds no graspapp calibration study" in capsys.readouterr().err


@pytest.mark.parametrize("journal", [
    bytes(range(256)) * 8,  # binary bytes: not text at all
    b'{"op_code": 99, "worker_id": "w"}\n',  # a line of an operation Optuna does not know
    b'{"op_code": 0}\n',  # a study's creation without its fields
])
def test_resume_names_a_damaged_journal(journal: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / "study.journal").write_bytes(journal)
    assert _calibrate(tmp_path, "out", "--resume") == 2
    assert "study.journal holds no graspapp calibration study" in capsys.readouterr().err


def test_ctrl_c_stops_cleanly_and_the_study_resumes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    params, targets = _write(tmp_path, "p.yaml", ONE_GAIN), _write(tmp_path, "t.yaml", ONE_PUSH)
    log = tmp_path / "stderr.txt"
    with log.open("w") as err:
        child = subprocess.Popen(
            [sys.executable, "-c", "import sys; from app.cli import main; sys.exit(main())", "calibrate", "sim",
             "--params", str(params), "--targets", str(targets), "--trials", "50", "--out", str(tmp_path / "out"),
             "--study-dir", str(tmp_path / "study")],
            stdout=subprocess.DEVNULL, stderr=err, env={**os.environ, "PYTHONPATH": str(REPO)})
        try:
            wait_for(lambda: "trial 1/50" in log.read_text(), 120, "the first parameter set")
            child.send_signal(signal.SIGINT)
            assert child.wait(timeout=60) == 130
        finally:
            child.kill()
            child.wait()
    text = log.read_text()
    assert "Traceback" not in text and f"--resume --study-dir {tmp_path / 'study'}" in text
    assert "PARTIAL" in (tmp_path / "out" / "summary.md").read_text()
    done = json.loads((tmp_path / "out" / "summary.json").read_text())["completed_trials"]
    assert 1 <= done < 50

    assert main(["calibrate", "sim", "--params", str(params), "--targets", str(targets), "--trials", str(done + 1),
                 "--out", str(tmp_path / "resumed"), "--study-dir", str(tmp_path / "study"), "--resume"]) == 0
    assert f"trial {done + 1}/{done + 1}" in capsys.readouterr().err
    with (tmp_path / "resumed" / "trials.csv").open() as fh:
        states = [r["state"] for r in csv.DictReader(fh)]
    assert states.count("COMPLETE") == done + 1  # the set cut short is kept as FAIL, and a new one asked


def test_a_parameter_set_that_makes_a_scene_unstable_counts_as_failed(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A WTS-FT cover this stiff makes the sponge scene blow up at the 2 ms step (docs/calibration.md).
    params = _write(tmp_path, "p.yaml", "parameters:\n"
                    "  sim.fingertips.wts_ft.skin_stiffness_n_per_mm: {low: 50, high: 60, why: too stiff}\n")
    three_pushes = _write(tmp_path, "t.yaml", ONE_PUSH.replace("reps: 1", "reps: 3"))
    assert main(["calibrate", "sim", "--params", str(params), "--targets", str(three_pushes),
                 "--trials", "1", "--out", str(tmp_path / "out")]) == 0
    assert "failed (MuJoCo went unstable: touch sponge wts_ft" in capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["completed_trials"] == 0 and summary["unstable_trials"] == 1 and summary["best"] is None
    with (tmp_path / "out" / "trials.csv").open() as fh:
        (row,) = csv.DictReader(fh)
    assert row["state"] == "FAIL" and "QACC" in row["failed"]
    assert row["trials_run"] == "1"  # the set's other pushes were dropped once it had blown up


def test_the_objective_is_the_same_on_worker_processes(tmp_path: Path) -> None:
    """Fixed seeds: the same parameter sets measure the same on 1 worker (in process) and on 2 spawned ones."""
    gain = "sim.fingertips.wts_ft.cell_counts_per_kpa"
    rows = {}
    for workers in ("1", "2"):
        assert _calibrate(tmp_path, f"w{workers}", "--trials", "2", "--workers", workers,
                          "--study-dir", str(tmp_path / f"study{workers}")) == 0
        with (tmp_path / f"w{workers}" / "trials.csv").open() as fh:
            rows[workers] = sorted(csv.DictReader(fh), key=lambda r: float(r[gain]))
    for one, two in zip(rows["1"], rows["2"], strict=True):
        for column in (gain, "touch_wts_ft_measured", "objective"):
            assert float(two[column]) == pytest.approx(float(one[column]), rel=1e-9, abs=1e-12), column
