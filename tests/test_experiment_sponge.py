"""The sponge scene: a bed of springs whose indentation is the deformation, and detection stops the push."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("drivers.sim.skin")

from app.experiments.sponge import PIN_PITCH_MM, SPONGE_THICKNESS_MM, Sensor, SpongeScene, run_trial  # noqa: E402
from app.experiments.trials import Trial  # noqa: E402
from app.task_loader import load_task  # noqa: E402

TASK = Path(__file__).resolve().parents[1] / "tasks" / "tea_cup.yaml"
force_sensor = Sensor(0.002, lambda contacts: np.array([contacts.force_n.sum()]))
"""A stand-in sensor: the total normal force on the skin (N), every step."""


def scene(kind: str, modulus: float, tilt=(0.0, 0.0)) -> SpongeScene:
    sim = load_task(TASK, overrides={"task.fingertip": kind}).document.sim
    assert sim is not None
    return SpongeScene(sim, kind, modulus_kpa=modulus, tilt_rad=tilt)


def depth_at(kind: str, modulus: float, force: float) -> tuple[float, float]:
    result = scene(kind, modulus).push(5.0, force_sensor, lambda frame: frame.values[0] >= force, kind)
    assert result.detected
    return result.deformation_mm, result.force_n


def test_a_flat_pad_dents_a_four_times_stiffer_sponge_a_quarter_as_deep() -> None:
    (soft, f_soft), (stiff, f_stiff) = (depth_at("wts_ft", e, 1.0) for e in (10.0, 40.0))
    assert soft / stiff == pytest.approx(4.0, rel=0.15)
    # flat on flat: the sponge's springs push exactly what the skin feels
    assert f_soft == pytest.approx(1.0, rel=0.15) and f_stiff == pytest.approx(1.0, rel=0.15)


def test_a_curved_skin_dents_it_as_the_square_root() -> None:
    # a bed of springs pressed by a curved body: F grows as E·d², so d goes as E^-1/2
    soft, _ = depth_at("biotac_sp", 10.0, 1.0)
    stiff, _ = depth_at("biotac_sp", 40.0, 1.0)
    assert soft / stiff == pytest.approx(2.0, rel=0.2)


def test_a_flat_pad_pressed_square_compresses_the_sponge_by_e_a_over_t() -> None:
    kind = "wts_ft"
    sim = load_task(TASK, overrides={"task.fingertip": kind}).document.sim
    assert sim is not None
    length, width = sim.fingertips.wts_ft.size_mm[:2]
    result = scene(kind, 10.0).push(5.0, force_sensor, lambda frame: frame.values[0] >= 2.0, kind)
    # the pins reaching the pad: its face plus about one pin pitch around it
    area_mm2 = (length + PIN_PITCH_MM) * (width + PIN_PITCH_MM)
    expected_n_per_mm = 10e3 * (area_mm2 * 1e-6) / (SPONGE_THICKNESS_MM * 1e-3) / 1000.0
    assert result.force_n / result.deformation_mm == pytest.approx(expected_n_per_mm, rel=0.2)


def test_a_fingertip_that_never_detects_reaches_the_full_depth() -> None:
    kind = "biotac_sp"
    result = scene(kind, 10.0).push(10.0, force_sensor, lambda frame: False, kind)
    assert not result.detected and result.deformation_mm is None
    assert result.max_deformation_mm == pytest.approx(SPONGE_THICKNESS_MM, abs=1.0)


def test_a_push_through_the_tree_detector_is_reproducible_from_its_seed() -> None:
    trial = Trial("touch", str(TASK), "sponge", "wts_ft", 20.0, 0, 1234)
    a, b = run_trial(trial), run_trial(trial)
    assert a.outcome == "detected"
    assert a.extra == b.extra
    assert 0.0 < a.extra["deformation_mm"] < SPONGE_THICKNESS_MM


def test_host_latency_lets_the_sponge_be_pressed_further_before_detection() -> None:
    kind = "wts_ft"
    depths = []
    for latency in (0.0, 0.1):
        sensor = Sensor(0.0025, lambda contacts: np.array([contacts.force_n.sum()]), latency)
        result = scene(kind, 10.0).push(20.0, sensor, lambda frame: frame.values[0] >= 1.0, kind)
        depths.append(result.deformation_mm)
    # nearly all of the plate's travel goes into the soft sponge, not the stiff skin
    assert depths[1] - depths[0] == pytest.approx(20.0 * 0.1, rel=0.25)
