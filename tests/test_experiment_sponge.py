"""The sponge scene: a bed of springs whose indentation is the deformation, and detection stops the push."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("drivers.sim.skin")

from app.experiments.sponge import SPONGE_THICKNESS_MM, Sensor, SpongeScene, run_trial  # noqa: E402
from app.experiments.trials import Trial  # noqa: E402
from app.task_loader import load_task  # noqa: E402
from drivers.base import FingertipKind  # noqa: E402

TASK = Path(__file__).resolve().parents[1] / "tasks" / "tea_cup.yaml"
force_sensor = Sensor(0.002, lambda contacts: np.array([contacts.total_n]))
"""A stand-in sensor: the total normal force on the skin (N), every step."""


def scene(kind: FingertipKind, modulus: float, tilt=(0.0, 0.0)) -> SpongeScene:
    doc = load_task(TASK, overrides={"task.fingertip": kind.value}).resolved
    return SpongeScene(doc, kind, modulus_kpa=modulus, tilt_rad=tilt)


@pytest.mark.parametrize("kind", list(FingertipKind))
def test_a_four_times_stiffer_sponge_is_dented_a_quarter_as_deep(kind) -> None:
    depths = []
    for modulus in (10.0, 40.0):
        result = scene(kind, modulus).push(5.0, force_sensor, lambda frame: frame.values[0] >= 1.0, kind)
        assert result.detected
        assert result.force_n == pytest.approx(1.0, rel=0.1)  # the skin feels what the sponge pushes
        depths.append(result.deformation_mm)
    assert depths[0] / depths[1] == pytest.approx(4.0, rel=0.15)


def test_a_flat_pad_pressed_square_compresses_the_sponge_by_e_a_over_t() -> None:
    kind = FingertipKind.WTS_FT
    doc = load_task(TASK, overrides={"task.fingertip": kind.value}).resolved
    length, width = doc["sim"]["fingertips"]["wts_ft"]["size_mm"][:2]
    result = scene(kind, 10.0).push(5.0, force_sensor, lambda frame: frame.values[0] >= 2.0, kind)
    expected_n_per_mm = 10e3 * (length * width * 1e-6) / (SPONGE_THICKNESS_MM * 1e-3) / 1000.0
    assert result.force_n / result.deformation_mm == pytest.approx(expected_n_per_mm, rel=0.3)


def test_a_fingertip_that_never_detects_reaches_the_full_depth() -> None:
    kind = FingertipKind.BIOTAC_SP
    result = scene(kind, 40.0).push(40.0, force_sensor, lambda frame: False, kind)
    assert not result.detected and result.deformation_mm is None
    assert result.max_deformation_mm == pytest.approx(SPONGE_THICKNESS_MM, abs=1.0)


def test_a_push_through_the_tree_detector_is_reproducible_from_its_seed() -> None:
    trial = Trial("touch", str(TASK), "sponge", "biotac_sp", 0.0, 0, 1234, (), (("speed_mm_s", 10.0),))
    a, b = run_trial(trial), run_trial(trial)
    assert a.outcome == "detected"
    assert a.extra == b.extra
    assert 0.0 < a.extra["deformation_mm"] < SPONGE_THICKNESS_MM
