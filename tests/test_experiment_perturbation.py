"""The perturbation protocol: scheduling, files, worker invariance, the hardware prompts.

The table logic runs on a fake trial function (no physics): each trial's
outcome is drawn from its own seed with a failure probability rising with
mass, so a search over it is deterministic but not trivially monotonic.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from app.experiments import perturbation as pert
from app.experiments.perturbation import PerturbationConfig, run_perturbation, write_outputs
from app.experiments.trials import Trial, TrialRecord, trial_seed

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
CAPACITY_G = {("can", "biotac_sp"): 420.0, ("can", "wts_ft"): 210.0,
              ("tea_cup", "biotac_sp"): 480.0, ("tea_cup", "wts_ft"): 390.0}


def fake_trial(trial: Trial) -> TrialRecord:
    """Not held with probability logistic((mass - capacity) / 20 g), drawn from the trial's seed."""
    capacity = CAPACITY_G[(trial.object, trial.fingertip)]
    p_fail = 1.0 / (1.0 + math.exp(-(trial.level - capacity) / 20.0))
    rng = np.random.default_rng(trial.seed)
    outcome = "dropped" if rng.random() < p_fail else "held"
    return TrialRecord("perturbation", trial.object, trial.fingertip, trial.level, trial.rep, trial.seed,
                       outcome, max_slip_mm=float(rng.uniform(0, 5)))


FAKE = f"{__name__}:fake_trial"


def config(**kw) -> PerturbationConfig:
    base = dict(tasks=[TASKS / "can_850g.yaml"], fingertips=["biotac_sp", "wts_ft"], reps=4, step_g=20,
                max_g=800, coarse_steps=8, trial_fn=FAKE)
    base.update(kw)
    return PerturbationConfig(**base)


def test_seed_is_a_hash_of_the_trial_not_of_its_order() -> None:
    a = trial_seed(0, "can", "wts_ft", 300.0, 3)
    assert a == trial_seed(0, "can", "wts_ft", 300.0, 3)
    others = {trial_seed(1, "can", "wts_ft", 300.0, 3), trial_seed(0, "tea_cup", "wts_ft", 300.0, 3),
              trial_seed(0, "can", "biotac_sp", 300.0, 3), trial_seed(0, "can", "wts_ft", 310.0, 3),
              trial_seed(0, "can", "wts_ft", 300.0, 4)}
    assert a not in others and len(others) == 5
    assert 0 <= a < 2**31 - 1


def test_search_runs_per_fingertip_and_feeds_verdicts_by_the_fail_rule() -> None:
    result = run_perturbation(config(), progress=False)
    assert not result.partial
    by_tip = {c.fingertip: (c, r) for c, r in result.results()}
    for tip, (combo, found) in by_tip.items():
        assert found.complete
        for mass, (not_held, ran) in combo.verdicts.items():
            recs = sorted((r for r in result.records if r.fingertip == tip and r.level == mass), key=lambda r: r.rep)
            assert [r.rep for r in recs] == list(range(ran))  # a prefix of the repetitions
            assert not_held == sum(r.outcome != "held" for r in recs)
            # the settled verdict is the fail rule's answer over all 4 repetitions
            everything = [fake_trial(Trial("perturbation", "", combo.object, tip, mass, rep,
                                           trial_seed(0, combo.object, tip, mass, rep))) for rep in range(4)]
            assert found.tested[mass] == (2 * sum(r.outcome != "held" for r in everything) >= 4)
    # the stronger fake fingertip holds more
    assert by_tip["biotac_sp"][1].held_g > by_tip["wts_ft"][1].held_g
    # and near its capacity (within the logistic's spread and the grid)
    assert abs(by_tip["biotac_sp"][1].held_g - 420) <= 80


def test_all_reps_runs_every_repetition_and_reaches_the_same_verdicts() -> None:
    quick = run_perturbation(config(reps=6), progress=False)
    full = run_perturbation(config(reps=6, all_reps=True), progress=False)
    assert [r.tested for _, r in quick.results()] == [r.tested for _, r in full.results()]
    assert all(ran == 6 for c, _ in full.results() for _, ran in c.verdicts.values())
    assert len(quick.records) < len(full.records)


def test_results_are_identical_with_one_or_two_workers() -> None:
    one = run_perturbation(config(workers=1, reps=6), progress=False)
    two = run_perturbation(config(workers=2, reps=6), progress=False)
    rows = lambda res: sorted((r.key, r.seed, r.outcome, r.max_slip_mm) for r in res.records)  # noqa: E731
    assert rows(one) == rows(two)
    assert [(c.object, c.fingertip, r.held_g, r.first_fail_g) for c, r in one.results()] == \
           [(c.object, c.fingertip, r.held_g, r.first_fail_g) for c, r in two.results()]


def test_outputs_hold_every_trial_and_the_published_comparison(tmp_path: Path) -> None:
    result = run_perturbation(config(tasks=[TASKS / "can_850g.yaml", TASKS / "tea_cup.yaml"]), progress=False)
    data = write_outputs(tmp_path, result, {"reps": 4})
    for name in ("trials.csv", "summary.md", "summary.json", "perturbation.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    with (tmp_path / "trials.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(result.records)
    assert {"object", "fingertip", "mass_g", "seed", "outcome", "max_slip_mm"} <= set(rows[0])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["partial"] is False
    can_bt = next(r for r in summary["results"] if r["object"] == "can" and r["fingertip"] == "biotac_sp")
    assert can_bt["published_g"] == 850.0
    assert can_bt["ratio"] == pytest.approx(can_bt["held_g"] / 850.0)
    md = (tmp_path / "summary.md").read_text()
    assert "| can | biotac_sp |" in md and "850.0" in md
    assert data["trials"] == len(rows)


def test_ctrl_c_keeps_what_was_measured_marked_partial(tmp_path: Path, monkeypatch) -> None:
    calls = {"n": 0}

    def interrupting(trial: Trial) -> TrialRecord:
        calls["n"] += 1
        if calls["n"] == 7:
            raise KeyboardInterrupt
        return fake_trial(trial)

    result = run_perturbation(config(trial_fn=interrupting, fingertips=["wts_ft"]), progress=False)
    assert result.partial
    assert len(result.records) == 6  # the interrupted trial is not a measurement
    write_outputs(tmp_path, result, {})
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["partial"] is True and summary["results"][0]["complete"] is False
    assert "PARTIAL" in (tmp_path / "summary.md").read_text()


def test_hardware_asks_the_operator_to_add_each_step(monkeypatch) -> None:
    prompts: list[str] = []
    cfg = config(fingertips=["wts_ft"], reps=2, step_g=10, max_g=200, overrides={"task.backend": "hardware"})
    result = run_perturbation(cfg, progress=False, input_fn=lambda text: prompts.append(text) or "")
    combo, found = result.results()[0]
    assert combo.search.linear  # the operator can only add weight
    adds = [p for p in prompts if p.startswith("add ")]
    assert adds[0] == "add 10 g of sugar (total 55 g), press Enter"
    masses = sorted(combo.verdicts)
    assert len(adds) == len(masses) - 1  # the empty object needs no addition
    assert found.first_fail_g == masses[-1] or found.reached_max
    ran = [r for _, r in combo.verdicts.values()]
    assert sum(p.startswith("place the can") for p in prompts) == sum(r - 1 for r in ran)
    assert len(result.records) == sum(ran)


def test_shake_overrides_scale_and_shorten_the_shake() -> None:
    from app.task_loader import load_task

    loaded = load_task(TASKS / "can_850g.yaml")
    out = pert.shake_overrides(loaded, 1.5, 1)
    shake = loaded.document.task.shake
    assert out["task.shake.amplitude_deg"] == pytest.approx(shake.amplitude_deg * 1.5)
    assert out["task.shake.speed_peak_rad_s"] == pytest.approx(shake.speed_peak_rad_s * 1.5)
    assert all(o["count"] == 1 for o in out["task.shake.oscillations"])
    assert load_task(TASKS / "can_850g.yaml", overrides=out).document.task.shake.oscillations[0].count == 1
    assert pert.shake_overrides(loaded, 1.0, None) == {}
    with pytest.raises(ValueError):
        pert.shake_overrides(loaded, 0.0, None)


def test_known_pre_grasp_replaces_auto_with_the_objects_class(tmp_path: Path) -> None:
    seen: list[dict] = []
    cfg = config(tasks=[TASKS / "tea_cup.yaml"], fingertips=["wts_ft"], reps=1, max_g=260, known_pre_grasp=True)
    combos, overrides_of, _ = pert._prepare(cfg)
    seen.append(overrides_of[str(TASKS / "tea_cup.yaml")])
    from app.task_loader import load_task

    doc = load_task(TASKS / "tea_cup.yaml").document
    assert doc.task.pre_grasp == "auto"
    assert seen[0]["task.pre_grasp"] == doc.pre_grasp_for(doc.object.shape_class)
    plain = pert._prepare(config(tasks=[TASKS / "tea_cup.yaml"], fingertips=["wts_ft"], max_g=260))[1]
    assert "task.pre_grasp" not in plain[str(TASKS / "tea_cup.yaml")]


def test_the_same_object_twice_is_bad_input() -> None:
    with pytest.raises(ValueError, match="already in this sweep"):
        run_perturbation(config(tasks=[TASKS / "can_850g.yaml", TASKS / "can_850g.yaml"]), progress=False)


def always_held(trial: Trial) -> TrialRecord:
    return TrialRecord("perturbation", trial.object, trial.fingertip, trial.level, trial.rep, trial.seed, "held",
                       max_slip_mm=0.0)


def test_the_search_stops_at_the_object_filled_to_capacity(tmp_path: Path) -> None:
    """The study raised the mass by filling the object: a tea cup full of sugar is as heavy as it gets."""
    cfg = config(tasks=[TASKS / "tea_cup.yaml"], fingertips=["biotac_sp"], step_g=10, max_g=1500,
                 trial_fn=f"{__name__}:always_held")
    full_g = 260 + 277 * 0.85  # objects.yaml: empty mass + inner volume × sugar's bulk density
    result = run_perturbation(cfg, progress=False)
    combo, found = result.results()[0]
    assert combo.full_g == pytest.approx(full_g)
    assert max(combo.verdicts) <= full_g < max(combo.verdicts) + 10
    assert found.reached_max and found.held_g == max(combo.verdicts)
    data = write_outputs(tmp_path, result, {})
    assert data["results"][0]["description"] == f"held up to the object full of sugar ({found.held_g:g} g)"
    assert f"| tea_cup | biotac_sp | {found.held_g:g} (full) |" in (tmp_path / "summary.md").read_text()


def test_a_max_below_the_full_object_caps_the_search_as_before() -> None:
    cfg = config(tasks=[TASKS / "tea_cup.yaml"], fingertips=["biotac_sp"], step_g=10, max_g=400,
                 trial_fn=f"{__name__}:always_held")
    combo, found = run_perturbation(cfg, progress=False).results()[0]
    assert combo.full_g is None and max(combo.verdicts) == 400
    assert "the maximum tried" in found.describe()
