"""Each protocol end to end in the simulated world, on a small configuration, and worker invariance.

Outcomes are the simulation's: these tests check what must hold whatever the
physics gives (files, seeds, the fail rule applied to the trials run, the
same results on one or two workers), not particular masses.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

pytest.importorskip("drivers.sim.rig")

from app.experiments.perturbation import PerturbationConfig, run_perturbation  # noqa: E402
from app.experiments.perturbation import write_outputs as write_perturbation  # noqa: E402
from app.experiments.search import fails  # noqa: E402
from app.experiments.slip import SlipConfig, run_slip  # noqa: E402
from app.experiments.slip import write_outputs as write_slip  # noqa: E402
from app.experiments.touch import TouchConfig, run_touch  # noqa: E402
from app.experiments.touch import write_outputs as write_touch  # noqa: E402
from app.experiments.trials import trial_seed  # noqa: E402

TASKS = Path(__file__).resolve().parents[1] / "tasks"
QUICK_SHAKE = {"task.shake.amplitude_deg": 2.0, "task.shake.speed_start_rad_s": 0.5,
               "task.shake.speed_peak_rad_s": 0.6}


def tiny_perturbation(**kw) -> PerturbationConfig:
    base = dict(tasks=[TASKS / "can_850g.yaml"], fingertips=["biotac_sp"], reps=1, step_g=100.0, max_g=45.0,
                oscillations=1, overrides=QUICK_SHAKE)
    base.update(kw)
    return PerturbationConfig(**base)


def test_perturbation_end_to_end_writes_its_files(tmp_path: Path) -> None:
    result = run_perturbation(tiny_perturbation(reps=2, max_g=145.0), progress=False)
    write_perturbation(tmp_path, result, {"tiny": True})
    for name in ("trials.csv", "summary.md", "summary.json", "perturbation.png"):
        assert (tmp_path / name).stat().st_size > 0
    combo, found = result.results()[0]
    assert found.complete and found.tested
    for mass, failed in found.tested.items():
        recs = [r for r in result.records if r.level == mass]
        assert recs and all(r.outcome in {"held", "slipped", "dropped", "aborted"} for r in recs)
        assert all(r.seed == trial_seed(0, "can", "biotac_sp", mass, r.rep) for r in recs)
        assert failed == fails(sum(r.outcome != "held" for r in recs), 2) or len(recs) < 2
    with (tmp_path / "trials.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == len(result.records)
    assert json.loads((tmp_path / "summary.json").read_text())["results"][0]["published_g"] == 850.0


def test_perturbation_gives_the_same_trials_on_one_or_two_workers() -> None:
    config = tiny_perturbation(reps=2, all_reps=True)
    one = run_perturbation(config, progress=False)
    two = run_perturbation(PerturbationConfig(**{**config.__dict__, "workers": 2}), progress=False)
    rows = lambda res: sorted((r.key, r.seed, r.outcome, r.max_slip_mm, r.sim_time_s) for r in res.records)  # noqa: E731
    assert len(one.records) == 2
    assert rows(one) == rows(two)


def test_touch_gives_the_same_pushes_on_one_or_two_workers() -> None:
    config = TouchConfig(task=TASKS / "tea_cup.yaml", reps=2, speeds_mm_s=(40.0,))
    one = run_touch(config, progress=False)
    two = run_touch(TouchConfig(**{**config.__dict__, "workers": 2}), progress=False)
    rows = lambda res: sorted((r.key, r.seed, r.outcome, r.extra["deformation_mm"]) for r in res.records)  # noqa: E731
    assert len(one.records) == 4 and rows(one) == rows(two)


def test_touch_end_to_end_detects_through_the_tree_detector(tmp_path: Path) -> None:
    result = run_touch(TouchConfig(task=TASKS / "tea_cup.yaml", reps=2, speeds_mm_s=(40.0,)), progress=False)
    data = write_touch(tmp_path, result, {})
    for name in ("trials.csv", "summary.md", "summary.json", "touch.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert {r["fingertip"] for r in data["results"]} == {"biotac_sp", "wts_ft"}
    for r in result.records:
        assert r.outcome in {"detected", "missed"}
        if r.outcome == "detected":
            assert 0.0 < r.extra["deformation_mm"] <= 40.0 and r.extra["force_n"] > 0.0


def test_slip_end_to_end_pulls_and_writes_its_files(tmp_path: Path) -> None:
    config = SlipConfig(task=TASKS / "water_bottle.yaml", fingertips=["biotac_sp"], reps=1,
                        forces_n=(0.0, 0.5, 1.0), hold_s=0.2, ramp_s=0.1)
    result = run_slip(config, progress=False)
    write_slip(tmp_path, result, {})
    for name in ("trials.csv", "summary.md", "summary.json", "slip_vs_force.png"):
        assert (tmp_path / name).stat().st_size > 0
    (record,) = result.records
    assert record.outcome in {"ok", "aborted"}
    if record.outcome == "ok":
        assert record.extra["forces_n"] == [0.0, 0.5, 1.0][: len(record.extra["forces_n"])]
        reached = [s for s in record.extra["slip_mm"] if s is not None]
        assert all(s >= 0.0 for s in reached)


def test_curve_end_to_end_counts_every_seed_and_writes_its_files(tmp_path: Path) -> None:
    from app.experiments.curve import CurveConfig, run_curve
    from app.experiments.curve import write_outputs as write_curve

    short = {**QUICK_SHAKE, "task.shake.oscillations": [
        {"axis": "horizontal", "joint": "right_j0", "count": 1}, {"axis": "vertical", "joint": "right_j5", "count": 1}]}
    config = CurveConfig(tasks=[TASKS / "can_850g.yaml"], fingertips=["biotac_sp"], masses_g=[45.0, 145.0],
                         reps=2, overrides=short)
    result = run_curve(config, progress=False)
    assert not result.partial and len(result.records) == 4
    assert {r.seed for r in result.records} == {trial_seed(0, "can", "biotac_sp", m, rep)
                                                for m in (45.0, 145.0) for rep in (0, 1)}
    data = write_curve(tmp_path, result, {"reps": 2})
    row = data["results"][0]
    assert [p["reps"] for p in row["points"]] == [2, 2]
    held = sum(r.outcome == "held" for r in result.records)
    assert sum(p["held"] for p in row["points"]) == held
    for name in ("trials.csv", "summary.md", "summary.json", "curve.png"):
        assert (tmp_path / name).is_file()
    with (tmp_path / "trials.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 4
