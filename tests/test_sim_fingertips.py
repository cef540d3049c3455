"""Simulated BioTac SP and WTS-FT: the right sensors respond to a touch, edges do not, slips ring."""

from __future__ import annotations

import numpy as np
import pytest
from sim_scripted import REPO

from app.task_loader import load_task
from drivers.base import (
    BIOTAC_ELECTRODE_SLOTS,
    BIOTAC_PAC_SLOTS,
    BIOTAC_PDC_SLOT,
    WTS_COLS,
    WTS_ROWS,
)
from drivers.sim import biotac
from drivers.sim.config import SimSpec
from tests.fingertip_bench import FingertipBench

ELECTRODES = list(BIOTAC_ELECTRODE_SLOTS)
PAC = list(BIOTAC_PAC_SLOTS)


@pytest.fixture(scope="module")
def doc() -> SimSpec:
    sim = load_task(REPO / "tasks" / "can_850g.yaml").document.sim
    assert sim is not None
    return sim


def _pressed(doc: SimSpec, kind: str, depth_m: float, **bench_kw) -> tuple[FingertipBench, np.ndarray,
                                                                                np.ndarray]:
    bench = FingertipBench(doc, kind, **bench_kw)
    bench.run(0.1)
    rest = np.mean([f for _, f in bench.frames[-5:]], axis=0)
    bench.set_height(-depth_m)
    bench.run(0.3)
    pressed = np.mean([f for _, f in bench.frames[-5:]], axis=0)
    return bench, rest, pressed


def test_biotac_rests_in_its_published_ranges(doc: SimSpec) -> None:
    bench = FingertipBench(doc, "biotac_sp", seed=5)
    bench.run(0.2)
    frame = bench.frames[-1][1]
    assert frame.shape == (54,) and frame.dtype == np.uint16
    assert np.all((frame[ELECTRODES] > 2250) & (frame[ELECTRODES] < 3250))
    assert np.std(frame[ELECTRODES]) > 100  # seeded per-electrode offsets, not one value
    assert np.all(np.abs(frame[PAC].astype(float) - 2048) < 40)


def test_biotac_pressed_on_a_plate_lights_the_electrodes_under_the_contact_only(doc: SimSpec) -> None:
    bench, rest, pressed = _pressed(doc, "biotac_sp", 1.5e-3)
    drop = rest[ELECTRODES] - pressed[ELECTRODES]
    contact = bench.contacts(with_slip=False)
    assert contact.force_n.sum() > 0.5
    where = contact.pos[np.argmax(contact.force_n)]
    distance = np.linalg.norm(biotac.ELECTRODES - where, axis=1)
    near, far = distance < 4e-3, distance > 9e-3
    assert near.any() and far.sum() >= 8
    assert np.all(drop[near] > 100)  # electrode counts fall under compression
    assert np.all(np.abs(drop[far]) < 25)  # noise only
    assert pressed[BIOTAC_PDC_SLOT] - rest[BIOTAC_PDC_SLOT] > 60


def test_biotac_electrodes_fall_toward_a_few_hundred_under_firm_contact(doc: SimSpec) -> None:
    _, rest, pressed = _pressed(doc, "biotac_sp", 6e-3)
    assert pressed[ELECTRODES].min() < 800
    light = _pressed(doc, "biotac_sp", 0.5e-3)[2]
    assert pressed[BIOTAC_PDC_SLOT] > light[BIOTAC_PDC_SLOT]


def test_wts_pressed_by_a_bar_lights_the_cells_under_it_and_not_the_others(doc: SimSpec) -> None:
    cfg = doc.fingertips.wts_ft
    pitch = cfg.cell_pitch_mm / 1000.0
    # A bar two cells wide across the pad, over rows 2 and 3 (counted from the finger's base).
    centre_x = cfg.size_mm[0] / 2000.0 - 0.004
    row_x = (np.arange(WTS_ROWS) - (WTS_ROWS - 1) / 2) * pitch + centre_x
    bar_x = (row_x[2] + row_x[3]) / 2 - centre_x
    bench, _, pressed = _pressed(doc, "wts_ft", 0.6e-3, plate_half_m=(pitch * 0.95, 0.03),
                                 plate_offset_m=(bar_x, 0.0))
    cells = pressed.reshape(WTS_ROWS, WTS_COLS)
    assert bench.normal_force_n > 0.5
    assert np.all(cells[2:4] > 0.3 * 4095)
    assert np.all(cells[[0, 1, 4, 5, 6, 7]] == 0)


def test_wts_gives_nothing_for_a_contact_on_its_edge(doc: SimSpec) -> None:
    bench, rest, pressed = _pressed(doc, "wts_ft", 1.0e-3, side=True)
    assert bench.normal_force_n > 2.0  # pressed hard, on the side of the pad
    assert np.all(pressed == 0) and np.all(rest == 0)


def test_wts_counts_grow_linearly_with_pressure_above_the_threshold(doc: SimSpec) -> None:
    light = _pressed(doc, "wts_ft", 0.5e-3)
    firm = _pressed(doc, "wts_ft", 1.0e-3)
    cfg = doc.fingertips.wts_ft
    area = np.prod(np.array(cfg.size_mm[:2]) / 1000.0)
    for bench, _, cells in (light, firm):
        kpa = bench.normal_force_n / area / 1000.0
        expected = cfg.cell_counts_per_kpa * (kpa - cfg.cell_threshold_kpa)
        assert np.mean(cells) == pytest.approx(expected, rel=0.1)


def test_pac_bursts_while_the_surface_slides_under_the_skin(doc: SimSpec) -> None:
    bench = FingertipBench(doc, "biotac_sp", friction=1.5)
    bench.set_height(-1.0e-3)
    bench.run(0.3)
    still = np.concatenate([f[PAC] for _, f in bench.frames[-10:]]).astype(float)
    bench.surface_speed = 0.05  # 5 cm/s: the plate drags under the pressed skin
    bench.run(0.3)
    sliding = np.concatenate([f[PAC] for _, f in bench.frames[-10:]]).astype(float)
    assert bench.contacts().slip_m_s.max() > 0.01
    assert np.std(sliding) > 4 * np.std(still)
    assert np.max(np.abs(sliding - 2048)) > 60  # enough to count as an activated PAC channel


def _wts_model(doc: SimSpec):  # noqa: ANN202
    from drivers.sim.wts import WtsModel

    return WtsModel(doc.fingertips.wts_ft, np.random.default_rng(0))


def _contacts(pos_mm: list[tuple[float, float, float]], normal: tuple[float, float, float], force_n: float):  # noqa: ANN202
    from drivers.sim.skin import SkinContacts

    n = len(pos_mm)
    return SkinContacts(np.array(pos_mm) / 1000.0, np.tile(np.asarray(normal) / np.linalg.norm(normal), (n, 1)),
                        np.full(n, force_n), np.zeros(n), np.zeros(n, dtype=int))


def test_wts_feels_a_soft_wall_its_edge_sinks_into_where_the_wall_overlaps_the_face(doc: SimSpec) -> None:
    """The empty plastic cup (issue 12): the pad's long edge sinks into the tapered wall, 15° off the
    face, and MuJoCo puts the two contacts of that line beyond the face's outline and below it
    (y 10.1 mm, z 7.7 mm: the face is 16 mm wide at z 10 mm). The wall's plane still covers the
    face's outer strip, and the cells there feel it (the study's ψ = 3 cells over 30 %)."""
    model = _wts_model(doc)
    tilt = np.deg2rad(15.0)
    wall = _contacts([(0.0, 10.1, 7.7), (11.0, 10.1, 7.7)], (0.0, np.sin(tilt), np.cos(tilt)), 2.0)
    cells = model.frame(wall).reshape(WTS_ROWS, WTS_COLS).astype(float)
    over = cells >= 0.3 * 4095
    assert over.sum() >= 3
    assert over[:, :2].sum() == 0  # on the +y half of the face only: the columns at y < 0 feel nothing
    mask, where = model.face_points(wall.pos, wall.normal)
    assert mask.all() and np.all((where[:, 1] > 0.0034) & (where[:, 1] <= 0.008))


def test_wts_still_feels_nothing_where_a_surface_meets_only_its_edge(doc: SimSpec) -> None:
    """A surface whose plane does not reach the face (a rounded corner met from the side) and a
    contact on the pad's side give nothing: the real sensor has no edge sensitivity."""
    model = _wts_model(doc)
    tilt = np.deg2rad(30.0)
    corner = _contacts([(5.0, 11.0, 10.0), (15.0, 11.0, 10.0)], (0.0, np.sin(tilt), np.cos(tilt)), 5.0)
    side = _contacts([(5.0, 8.0, 6.0), (15.0, 8.0, 6.0)], (0.0, 1.0, 0.1), 5.0)
    for contacts in (corner, side):
        assert not model.face_points(contacts.pos, contacts.normal)[0].any()  # which press the face
        assert np.all(model.frame(contacts) == 0)


def test_wts_loads_on_the_face_stay_where_they_are(doc: SimSpec) -> None:
    """Contacts on the face itself are not moved (the sponge and the objects' flat faces)."""
    model = _wts_model(doc)
    on_face = _contacts([(2.0, -3.0, 9.8), (20.0, 4.0, 9.9), (11.0, 7.9, 9.0)], (0.05, 0.0, 1.0), 1.0)
    mask, where = model.face_points(on_face.pos, on_face.normal)
    assert mask.all()
    assert np.array_equal(where, on_face.pos[:, :2])  # the same values, passed through
