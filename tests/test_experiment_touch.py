"""The touch protocol's statistics and files (fake pushes); the sponge scene is in test_experiment_sponge."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.experiments.touch import TouchConfig, deformation_stats, run_touch, write_outputs
from app.experiments.trials import Trial, TrialRecord

TASK = Path(__file__).resolve().parents[1] / "tasks" / "tea_cup.yaml"


def fake_push(trial: Trial) -> TrialRecord:
    # slower pushes read later, as the BioTac's filtered activation does
    depth = ({"biotac_sp": 4.0, "wts_ft": 25.0}[trial.fingertip] * 20.0 / trial.level
             + np.random.default_rng(trial.seed).normal(0, 1))
    missed = trial.fingertip == "wts_ft" and trial.rep == 0
    return TrialRecord("touch", "sponge", trial.fingertip, trial.level, trial.rep, trial.seed,
                       "missed" if missed else "detected",
                       extra={"deformation_mm": None if missed else float(depth), "force_n": 0.1 * depth,
                              "modulus_kpa": 10.0, "patch_stiffness_n_mm": 0.1})


def test_stats_are_mean_and_sample_spread() -> None:
    stats = deformation_stats([4.0, 6.0, 5.0, None])
    assert stats["mean_mm"] == pytest.approx(5.0)
    assert stats["std_mm"] == pytest.approx(1.0)
    assert stats["min_mm"] == 4.0 and stats["max_mm"] == 6.0
    assert deformation_stats([])["mean_mm"] is None
    assert deformation_stats([3.0])["std_mm"] == 0.0


def test_touch_summary_puts_published_beside_measured(tmp_path: Path) -> None:
    result = run_touch(TouchConfig(task=TASK, reps=4, speeds_mm_s=(20.0, 40.0), trial_fn=f"{__name__}:fake_push"),
                       progress=False)
    data = write_outputs(tmp_path, result, {})
    assert [(r["fingertip"], r["speed_mm_s"]) for r in data["results"]] == [
        ("biotac_sp", 20.0), ("biotac_sp", 40.0), ("wts_ft", 20.0), ("wts_ft", 40.0)]
    fast = {r["fingertip"]: r for r in data["results"] if r["speed_mm_s"] == 40.0}
    rows = {r["fingertip"]: r for r in data["results"] if r["speed_mm_s"] == 20.0}
    assert fast["wts_ft"]["mean_mm"] < rows["wts_ft"]["mean_mm"]
    assert rows["wts_ft"]["detected"] == 3 and rows["wts_ft"]["pushes"] == 4
    assert rows["biotac_sp"]["published_mm"] == 5.0 and rows["wts_ft"]["published_mm"] == 30.0
    assert rows["biotac_sp"]["ratio"] == pytest.approx(rows["biotac_sp"]["mean_mm"] / 5.0)
    for name in ("trials.csv", "summary.md", "summary.json", "touch.png"):
        assert (tmp_path / name).stat().st_size > 0
    md = (tmp_path / "summary.md").read_text()
    assert "3/4" in md and "E = 10 kPa" in md
    assert json.loads((tmp_path / "summary.json").read_text())["results"][0]["fingertip"] == "biotac_sp"
    assert len(result.records) == 2 * 2 * 4 and len({r.seed for r in result.records}) == 16
