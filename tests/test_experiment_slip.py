"""The slip protocol: the polynomial fit, the summary and its files (fake pulls, no physics)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from app.experiments.slip import SlipConfig, fit_slip, pull_overrides, run_slip, summarise, write_outputs
from app.experiments.trials import Trial, TrialRecord

TASK = Path(__file__).resolve().parents[1] / "tasks" / "water_bottle.yaml"
CURVES = {"biotac_sp": (0.05, 0.1, 0.0, 8.0), "wts_ft": (0.2, 0.4, 0.0, 4.0)}  # c2, c1, c0, drop force


def fake_pull(trial: Trial) -> TrialRecord:
    """slip = c2 F² + c1 F + noise until the drop force; the trial's seed draws the noise."""
    c2, c1, c0, drop = CURVES[trial.fingertip]
    rng = np.random.default_rng(trial.seed)
    forces, slips, dropped_at = [], [], None
    for f in trial.param("forces_n"):
        forces.append(f)
        if f >= drop:
            slips.append(None)
            dropped_at = f
            break
        slips.append(float(c2 * f * f + c1 * f + c0 + rng.normal(0, 0.05)))
    return TrialRecord("slip", trial.object, trial.fingertip, trial.level, trial.rep, trial.seed, "ok",
                       max_slip_mm=max(s for s in slips if s is not None),
                       extra={"forces_n": forces, "slip_mm": slips, "dropped_at_n": dropped_at})


def test_fit_recovers_a_known_quadratic() -> None:
    f = np.linspace(0, 10, 21)
    fit = fit_slip(f, 0.3 * f**2 - 0.5 * f + 2.0)
    assert fit.coeffs == pytest.approx((0.3, -0.5, 2.0), abs=1e-9)
    assert fit.r2 == pytest.approx(1.0) and fit.n == 21
    assert fit.at(4.0) == pytest.approx(0.3 * 16 - 2.0 + 2.0)


def test_fit_is_least_squares_on_noisy_points() -> None:
    rng = np.random.default_rng(3)
    f = np.repeat(np.linspace(0, 6, 13), 4)
    s = 0.1 * f**2 + 0.2 * f + rng.normal(0, 0.05, f.size)
    fit = fit_slip(f, s)
    assert fit.coeffs == pytest.approx(tuple(np.polyfit(f, s, 2)))
    assert 0.9 < fit.r2 <= 1.0
    assert fit.coeffs[0] == pytest.approx(0.1, abs=0.03)


def test_fit_needs_three_distinct_forces() -> None:
    assert fit_slip([1, 1, 2, 2], [0.1, 0.2, 0.3, 0.4]).coeffs is None
    with pytest.raises(ValueError):
        fit_slip([1.0], [0.0]).at(1.0)


def test_summary_fits_per_fingertip_and_orders_onset_and_drop(tmp_path: Path) -> None:
    config = SlipConfig(task=TASK, reps=2, forces_n=tuple(np.arange(0, 10.5, 0.5)),
                        trial_fn=f"{__name__}:fake_pull")
    result = run_slip(config, progress=False)
    data = write_outputs(tmp_path, result, {"reps": 2})
    rows = {r["fingertip"]: r for r in data["results"]}
    assert rows["wts_ft"]["onset_n_median"] < rows["biotac_sp"]["onset_n_median"]
    assert rows["wts_ft"]["drop_n_median"] == 4.0 and rows["biotac_sp"]["drop_n_median"] == 8.0
    assert rows["wts_ft"]["fit_coeffs"][0] == pytest.approx(0.2, abs=0.05)
    assert rows["biotac_sp"]["graded"] and rows["biotac_sp"]["points"] == 2 * 16
    for name in ("trials.csv", "summary.md", "summary.json", "slip_vs_force.png"):
        assert (tmp_path / name).stat().st_size > 0
    with (tmp_path / "trials.csv").open() as fh:
        csv_rows = list(csv.DictReader(fh))
    assert len(csv_rows) == 2 * 17 + 2 * 9  # every level reached, including the one it dropped at
    assert {"fingertip", "force_n", "seed", "max_slip_mm", "outcome"} <= set(csv_rows[0])
    assert json.loads((tmp_path / "summary.json").read_text())["partial"] is False


def test_a_sudden_release_is_reported_as_not_graded() -> None:
    def all_or_nothing(trial: Trial) -> TrialRecord:
        forces = list(trial.param("forces_n"))[:5]
        return TrialRecord("slip", trial.object, trial.fingertip, 10.0, trial.rep, trial.seed, "ok",
                           extra={"forces_n": forces, "slip_mm": [0.0, 0.0, 0.0, 0.0, None],
                                  "dropped_at_n": forces[-1]})

    result = run_slip(SlipConfig(task=TASK, reps=2, fingertips=["wts_ft"], trial_fn=all_or_nothing),
                      progress=False)
    row = summarise(result)["results"][0]
    assert row["graded"] is False


def test_bad_forces_are_rejected() -> None:
    with pytest.raises(ValueError):
        run_slip(SlipConfig(task=TASK, forces_n=(2.0, 1.0), trial_fn=f"{__name__}:fake_pull"), progress=False)


def test_the_pull_runs_in_the_first_step_held_after_the_lift() -> None:
    from app.task_loader import load_task
    from trees.step_plan import plan_task
    from trees.steps_model import StepKind

    tasks = TASK.parent
    assert plan_task(load_task(TASK).document).pull_step().phase == "shake"
    assert plan_task(load_task(tasks / "pick_and_place.yaml").document).pull_step().phase == "drop_off"
    # A task without steps of its own is pulled in the slip_pull protocol's wait, the object held still.
    pull = plan_task(load_task(TASK, overrides=pull_overrides(SlipConfig(task=TASK))).document).pull_step()
    assert pull.kind is StepKind.WAIT and pull.holding and pull.wait_s > 21 * 0.75


def test_a_task_whose_step_after_the_lift_moves_the_object_is_refused_naming_the_step() -> None:
    with pytest.raises(ValueError, match=r"pick_and_place\.yaml: .*after its lift is 'move' \(drop_off\)"):
        run_slip(SlipConfig(task=TASK.parent / "pick_and_place.yaml", reps=1, fingertips=("biotac_sp",),
                            trial_fn=fake_pull), progress=False)


def test_a_task_that_holds_nothing_after_its_lift_is_refused_naming_the_file(tmp_path: Path) -> None:
    from tests.conftest import write_task

    task = write_task(tmp_path, """\
task:
  name: lift_only
  object: water_bottle
  mass_g: 300
  fingertip: biotac_sp
  pre_grasp: large_diameter
  steps: [idle, pick_up, {grasp: {kp: 10}}, {hold_object: {kp: 5, steps: [lift]}}, release, home]
  success: {max_slip_mm: 10}
  backend: sim
""")
    with pytest.raises(ValueError, match=r"task\.yaml: .*holds nothing after its lift"):
        run_slip(SlipConfig(task=task, reps=1, fingertips=("biotac_sp",), trial_fn=fake_pull))
