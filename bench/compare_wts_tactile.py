"""MuJoCo's own ``tactile`` sensor against the product's WTS-FT cell model (issue 12).

    python bench/compare_wts_tactile.py [--figure docs/figures/wts_tactile_comparison.png] [--quick]

Each case of ``bench/wts_tactile_cases.py`` (a sphere r 10 mm on the matrix centre, on two cells
and on the rim; the can lying across; the cube box's flat wooden face square and tilted 5° and
16° about the pad's y axis, touching at the pad's tip edge; a box edge across the pad on a row
and between rows) is pressed onto one WTS-FT pad, built as the product builds it, with 1, 5 and
10 N. Both models read the settled contact:

- ``cells``: ``drivers.sim.wts.WtsModel`` (counts); active = counts ≥ ζ of full scale
  (tasks/library/fingertips.yaml);
- ``tactile``: MuJoCo's sensor on a 4 × 8 plate on the cell centres (penetration depth, µm).
  To count its active cells it is read as a Winkler cover, pressure = k · depth, with one k for
  all cases: the flat square face at 5 N, whose depth is uniform, gives k = F / (face area ·
  depth). The cell's counts then follow the product's gain and threshold (sim.yaml).

Per case and force: active cells (ψ is 3), the centroid (row, col; rows along the finger from
its base, cols across), the total (counts), and the correlation of the two 32-cell patterns;
then how depth depends on the pressing body's mass, and the per-step cost of each model
against a bare ``mj_step`` of the same world (measured in this run). Findings:
docs/calibration.md, "MuJoCo's tactile sensor against the WTS-FT cell model".
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from wts_tactile_cases import REPO, Probe, TactileWorld, cases, product  # noqa: E402

from drivers.base import WTS_COLS, WTS_ROWS  # noqa: E402
from drivers.sim import wts  # noqa: E402
from drivers.sim.skin import SkinLog  # noqa: E402

FORCES_N = (1.0, 5.0, 10.0)
REFERENCE = ("flat wooden face, square", 5.0)
"""The case whose uniform depth sets the tactile reading's one pressure-per-depth constant."""
MASSES_KG = (0.05, 0.2, 1.0)
TIMED_STEPS = 3000
STEPS_PER_TICK = 5
"""Physics steps per 10 ms control tick: the rig turns the kept contacts into frames once a tick."""


@dataclass(frozen=True)
class Reading:
    probe: Probe
    force_n: float
    counts: np.ndarray
    """The cell model's counts (32,), device order."""
    depth_m: np.ndarray
    """The tactile sensor's depths (32,), device order."""
    felt_n: float
    slide_mm: float


def centroid(values: np.ndarray) -> tuple[float, float] | None:
    """The value-weighted (row, col) of a 32-cell pattern; None when nothing reads."""
    total = float(values.sum())
    if total <= 0:
        return None
    grid = values.reshape(WTS_ROWS, WTS_COLS)
    rows, cols = np.mgrid[0:WTS_ROWS, 0:WTS_COLS]
    return float((grid * rows).sum() / total), float((grid * cols).sum() / total)


FLAT = 0.05
"""A pattern whose cells differ by less than this fraction of its largest is uniform: its
correlation would measure the noise (the cell model's 6 counts), not the shape."""


def correlation(a: np.ndarray, b: np.ndarray) -> float | str:
    """Pearson correlation of two patterns, or why there is none."""
    flat = [float(np.ptp(v)) <= FLAT * float(v.max()) for v in (a, b)]
    if a.max() <= 0 or b.max() <= 0:
        return "one reads 0"
    if all(flat):
        return "both uniform"
    if any(flat):
        return "one uniform"
    return float(np.corrcoef(a, b)[0, 1])


def tactile_counts(depth_m: np.ndarray, k_pa_per_m: float) -> np.ndarray:
    """Depths read as the product's cells would read a Winkler cover's pressure k · depth (no noise)."""
    pad = product().pad
    kpa = k_pa_per_m * depth_m / 1000.0
    return np.clip(pad.cell_counts_per_kpa * np.maximum(kpa - pad.cell_threshold_kpa, 0.0), 0.0, 4095.0)


def press_all(probes: list[Probe], forces: tuple[float, ...]) -> list[Reading]:
    out = []
    for p in probes:
        w = TactileWorld(p)
        for f in forces:
            w.press(f)
            out.append(Reading(p, f, w.wts_counts(), w.depth(), w.contact_force_n(), w.skin_slide_m() * 1000.0))
    return out


def flip_reads_the_same(probe: Probe) -> bool:
    """Whether the plate's side matters: the sensor takes each vertex's depth inside the touching geom."""
    depths = []
    for flip in (False, True):
        w = TactileWorld(probe, flip_plate=flip)
        w.press(5.0)
        depths.append(w.depth())
    return bool(depths[0].max() > 0 and np.allclose(depths[0], depths[1], rtol=1e-3, atol=1e-7))


def winkler_k(readings: list[Reading]) -> float:
    """Pa per m of depth from the reference case: its face covers the pad, so the depth is uniform."""
    ref = next(r for r in readings if (r.probe.label, r.force_n) == REFERENCE)
    length, width, _ = product().pad.size_mm
    depth = float(ref.depth_m.max())
    if depth <= 0 or np.ptp(ref.depth_m) > 0.01 * depth:
        raise AssertionError(f"the reference case's depth is not uniform: {ref.depth_m}")
    return ref.felt_n / (length * width * 1e-6 * depth)


def _fmt_centroid(c: tuple[float, float] | None) -> str:
    return "-" if c is None else f"({c[0]:.1f},{c[1]:.1f})"


def table(readings: list[Reading], k: float) -> list[str]:
    zeta = product().zeta_counts
    head = ("| case | F (N) | cells: active | cells: centroid | cells: total | tactile: max depth (µm) | "
            "tactile: active | tactile: centroid | tactile: total | correlation |")
    lines = [head, "|" + "---|" * 10]
    for r in readings:
        tc = tactile_counts(r.depth_m, k)
        corr = correlation(r.counts, r.depth_m)
        corr_text = corr if isinstance(corr, str) else f"{corr:.2f}"
        lines.append(
            f"| {r.probe.label} | {r.force_n:g} | {int((r.counts >= zeta).sum())} "
            f"| {_fmt_centroid(centroid(r.counts))} | {r.counts.sum():.0f} | {r.depth_m.max() * 1e6:.1f} "
            f"| {int((tc >= zeta).sum())} | {_fmt_centroid(centroid(r.depth_m))} | {tc.sum():.0f} | {corr_text} |")
    return lines


FINE_K = 4
"""Taxels per cell side of the fine plate: 16 × 32 vertices, each cell the mean of its 4 × 4."""


def press_fine(probes: list[Probe]) -> dict[tuple[str, float], np.ndarray]:
    """Per (case, force) the fine plate's cell depths (32,) (m): the mean over each cell's taxels."""
    out = {}
    for probe in probes:
        w = TactileWorld(probe, taxels_per_cell=FINE_K)
        for f in FORCES_N:
            w.press(f)
            out[probe.label, f] = w.depth()
    return out


def fine_rows(readings: list[Reading], fine: dict[tuple[str, float], np.ndarray]) -> list[str]:
    """Cells with any depth, the 4 × 8 plate against the fine one, per case at each force: does
    finer sampling of the cell's area catch the thin footprints of the product's rigid contact?"""
    forces = " / ".join(f"{f:g}" for f in FORCES_N)
    fine_plate = f"{4 * FINE_K} × {8 * FINE_K} plate"
    out = [f"| case | 4 × 8 plate: cells with depth ({forces} N) | {fine_plate}: cells with depth ({forces} N) "
           f"| {fine_plate}: max cell depth at 10 N (µm) |", "|---|---|---|---|"]
    for probe in list(dict.fromkeys(r.probe for r in readings)):
        coarse = [int((r.depth_m > 0).sum()) for r in readings if r.probe == probe]
        lit = [int((fine[probe.label, f] > 0).sum()) for f in FORCES_N]
        out.append(f"| {probe.label} | {' / '.join(map(str, coarse))} | {' / '.join(map(str, lit))} | "
                   f"{fine[probe.label, FORCES_N[-1]].max() * 1e6:.1f} |")
    return out


def direct_solref() -> tuple[float, float]:
    """The product's contact solref (time constant, damping ratio) in MuJoCo's direct form
    (−stiffness, −damping) with the same stiffness and damping at the impedance's top (solimp[1])."""
    physics = product().sim.physics
    tc, ratio = physics.contact_solref
    dmax = physics.contact_solimp[1]
    return -1.0 / (dmax * tc * ratio) ** 2, -2.0 / (dmax * tc)


def mass_rows() -> list[str]:
    """Depth of the flat square face at 5 N for several masses of the pressing body, with the
    product's solref and with the same stiffness given directly (which MuJoCo does not scale)."""
    probe = next(p for p in cases() if p.label == REFERENCE[0])
    direct = direct_solref()
    out = ["| pressing body's mass (kg) | felt force (N) | depth (µm) | skin slide (mm) | "
           f"depth, solref in direct form [{direct[0]:.4g}, {direct[1]:.4g}] (µm) |", "|---|---|---|---|---|"]
    for mass in MASSES_KG:
        w = TactileWorld(replace(probe, mass_kg=mass))
        w.press(REFERENCE[1])
        row = f"| {mass:g} | {w.contact_force_n():.2f} | {w.depth().max() * 1e6:.1f} | {w.skin_slide_m() * 1000:.3f} |"
        w.model.pair_solref[:] = direct
        w.press(REFERENCE[1])
        out.append(row + f" {w.depth().max() * 1e6:.1f} |")
    return out


ROUNDS = 5


def _time_steps(w: TactileWorld, per_step: Callable[[int], None], sensor: bool) -> float:
    """Seconds per step of ``TIMED_STEPS`` steps from the settled state, with MuJoCo's sensors on or off."""
    m, d = w.model, w.data
    if sensor:
        m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    else:
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    t0 = time.perf_counter()
    for i in range(TIMED_STEPS):
        mujoco.mj_step(m, d)
        per_step(i)
    return (time.perf_counter() - t0) / TIMED_STEPS


def _sensor_alone(w: TactileWorld) -> float:
    """Seconds per evaluation of the velocity-stage sensors (the tactile sensor is the world's only
    sensor) on the settled state: the sensor's own cost, without the step's noise around it."""
    m, d = w.model, w.data
    m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    mujoco.mj_forward(m, d)
    best = float("inf")
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        for _ in range(TIMED_STEPS):
            mujoco.mj_sensorVel(m, d)
        best = min(best, (time.perf_counter() - t0) / TIMED_STEPS)
    return best


def cost_rows(labels: tuple[str, ...]) -> list[str]:
    """Per-step cost against a bare step of the same world and contacts (MuJoCo's sensors disabled):
    the tactile sensor (inside mj_step), the cell model frame by frame (``SkinReader.read`` +
    ``WtsModel.frame``) and batched as the rig runs it (``SkinLog.capture`` each step,
    ``frames_from`` once a tick); one frame per step each. The four are timed in turns, ``ROUNDS``
    times, and each keeps its fastest round (the machine is shared)."""
    out = ["| case (5 N) | bare mj_step (µs) | + tactile (µs) | tactile sensor alone (µs) | "
           f"{4 * FINE_K} × {8 * FINE_K} plate alone (µs) | + cells, per frame (µs) | + cells, batched (µs) | "
           "tactile / bare | cells per frame / bare | cells batched / bare |", "|" + "---|" * 10]
    return out + [_cost_row(label) for label in labels]


def product_step_s() -> float:
    """Seconds per bare mj_step of the product's own world (can_850g, WTS-FT, open hand over the
    can on the table): what a per-pad cost is set against in a trial."""
    from app.runner import rig_spec
    from app.task_loader import load_task
    from drivers.fingertips.wts_ft import WTS_FT
    from drivers.sim.rig import open_world

    loaded = load_task(REPO / "tasks" / "can_850g.yaml", {"task.fingertip": WTS_FT.name})
    rig, world = open_world(rig_spec(loaded))
    try:
        m, d = world.model, world.data
        best = float("inf")
        for _ in range(ROUNDS):
            t0 = time.perf_counter()
            mujoco.mj_step(m, d, nstep=TIMED_STEPS)
            best = min(best, (time.perf_counter() - t0) / TIMED_STEPS)
        return best
    finally:
        rig.close()


def _cost_row(label: str) -> str:
    w = TactileWorld(next(p for p in cases() if p.label == label))
    w.press(5.0)
    settled = w.data.qpos.copy(), w.data.qvel.copy()
    log = SkinLog(w.reader)

    def batched(i: int) -> None:
        log.capture(w.data)
        if i % STEPS_PER_TICK == STEPS_PER_TICK - 1:
            wts.frames_from([w.cells], log.take())

    ways = {"bare": (lambda i: None, False), "tactile": (lambda i: None, True),
            "frame": (lambda i: w.wts_counts(), False), "batched": (batched, False)}
    best = dict.fromkeys(ways, float("inf"))
    for _ in range(ROUNDS):
        for name, (per_step, sensor) in ways.items():
            w.data.qpos[:], w.data.qvel[:] = settled
            best[name] = min(best[name], _time_steps(w, per_step, sensor))
    b = best["bare"]
    alone = _sensor_alone(w)
    fine = TactileWorld(w.probe, taxels_per_cell=FINE_K)
    fine.press(5.0)
    alone_fine = _sensor_alone(fine)
    return (f"| {label} | {b * 1e6:.1f} | {best['tactile'] * 1e6:.1f} | {alone * 1e6:.2f} | {alone_fine * 1e6:.2f} | "
            f"{best['frame'] * 1e6:.1f} | {best['batched'] * 1e6:.1f} | {best['tactile'] / b:.2f} | "
            f"{best['frame'] / b:.2f} | {best['batched'] / b:.2f} |")


def figure(readings: list[Reading], fine: dict[tuple[str, float], np.ndarray], k: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    at5 = [r for r in readings if r.force_n == 5.0]
    n = len(at5)
    fig = plt.figure(figsize=(1.35 * n, 12.0))
    grid = fig.add_gridspec(4, n, height_ratios=[1.0, 1.0, 1.0, 1.1], hspace=0.45)
    for i, r in enumerate(at5):
        fine_um = fine[r.probe.label, 5.0] * 1e6
        for row, values, cmap in ((0, r.counts, "viridis"), (1, r.depth_m * 1e6, "magma"), (2, fine_um, "magma")):
            vmax = 4095.0 if row == 0 else max(1.0, float(values.max()))
            ax = fig.add_subplot(grid[row, i])
            # Row 0 (the finger's base) at the bottom, as the pad is seen from its face, tip up.
            ax.imshow(values.reshape(WTS_ROWS, WTS_COLS), origin="lower", cmap=cmap, vmin=0.0, vmax=vmax)
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(r.probe.label.replace(", ", ",\n"), fontsize=7)
            ax.set_xlabel(f"max {values.max():.0f} counts" if row == 0 else f"max {values.max():.1f} µm", fontsize=7)
    fig.axes[0].set_ylabel("cell model\n(counts, 5 N)", fontsize=8)
    fig.axes[1].set_ylabel("tactile, 4 × 8 plate\n(depth, 5 N)", fontsize=8)
    fig.axes[2].set_ylabel(f"tactile, {4 * FINE_K} × {8 * FINE_K} plate\n(cell mean depth, 5 N)", fontsize=8)
    labels = list(dict.fromkeys(r.probe.label for r in readings))
    bottom = grid[3, :].subgridspec(1, 2, wspace=0.25)
    left, right = fig.add_subplot(bottom[0]), fig.add_subplot(bottom[1])
    zeta = product().zeta_counts
    colours = matplotlib.colormaps["tab10"]
    for i, label in enumerate(labels):
        rs = [r for r in readings if r.probe.label == label]
        f = [r.force_n for r in rs]
        c = colours(i % 10)
        left.plot(f, [int((r.counts >= zeta).sum()) for r in rs], marker="o", color=c, label=label)
        left.plot(f, [int((tactile_counts(r.depth_m, k) >= zeta).sum()) for r in rs], marker="x", ls="--", color=c)
        right.plot(f, [r.depth_m.max() * 1e6 for r in rs], marker="o", color=c, label=label)
    left.axhline(product().rule.psi, color="k", ls=":", lw=1)
    left.set_xlabel("pressing force (N)")
    left.set_ylabel("cells ≥ ζ")
    left.set_title("cell model (o, solid), tactile 4 × 8 as a Winkler cover (x, dashed)", fontsize=8)
    right.set_xlabel("pressing force (N)")
    right.set_ylabel("tactile: max depth (µm)")
    right.legend(fontsize=6, loc="upper left", ncol=2)
    fig.suptitle("One WTS-FT pad pressed by test bodies: the product's cell model and MuJoCo's tactile sensor")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--figure", type=Path, default=REPO / "docs" / "figures" / "wts_tactile_comparison.png")
    ap.add_argument("--quick", action="store_true", help="the table only: no mass rows, no timing, no figure")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    probes = cases()
    readings = press_all(probes, FORCES_N)
    k = winkler_k(readings)
    w = TactileWorld(probes[0])
    print(f"plate vertex order = device order (row-major, x across fastest): {w.native_order_is_device_order}; "
          f"matched to the cell centres vertex by vertex")
    print(f"plate turned over (its -z away from the object) reads the same depths: {flip_reads_the_same(probes[1])}")
    print(f"zeta = {product().zeta_counts:g} counts, psi = {product().rule.psi}; tactile read as a Winkler cover, "
          f"k = {k / 1e9:.3g} kPa/µm (from {REFERENCE[0]} at {REFERENCE[1]:g} N)\n")
    print("\n".join(table(readings, k)))
    worst = max(readings, key=lambda r: abs(r.felt_n - r.force_n))
    print(f"\n(the skin's summed normal force is within {abs(worst.felt_n - worst.force_n):.3g} N of the pressing "
          f"force in every case, the most off: {worst.probe.label} at {worst.force_n:g} N; skin slide at 10 N: "
          f"{max(r.slide_mm for r in readings):.3f} mm, travel {product().pad.skin_travel_mm} mm)")
    if not args.quick:
        fine = press_fine(probes)
        print("\n" + "\n".join(fine_rows(readings, fine)))
        print("\n" + "\n".join(mass_rows()))
        print("\n" + "\n".join(cost_rows(("sphere r10, on cell (2,1)", "flat wooden face, square"))))
        print(f"\nthe product's world (can_850g, WTS-FT, open hand, can on the table): bare mj_step "
              f"{product_step_s() * 1e6:.1f} µs")
        figure(readings, fine, k, args.figure)
        print(f"\nfigure: {args.figure}")
    print(f"\ntime: {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
