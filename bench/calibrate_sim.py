"""Check the simulated world against the study's published results (docs/calibration.md).

    python bench/calibrate_sim.py [touch] [perturb] [--masses 300,500,850] [--seeds 1]

- ``touch``: a sponge (``SPONGE_N_PER_MM``) is pushed onto one fingertip at
  ``PUSH_MM_S``; the task's own contact detector watches the frames; prints
  the sponge's deformation when contact registers (study: BioTac SP 5 mm,
  WTS-FT 30 mm).
- ``perturb``: full task runs through graspapp's runner for the can and the
  tea cup at the given masses, both fingertips; prints each outcome (study:
  heaviest held — can 850 g BioTac / 300 g WTS, tea cup 500 g / 400 g).

Nothing here changes a parameter: it measures. Physical parameters live in
tasks/library/sim.yaml and materials.yaml.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.runner import run_task  # noqa: E402
from app.task_loader import load_task  # noqa: E402
from drivers.base import FingertipFrame, FingertipKind  # noqa: E402
from drivers.sim.bench import FingertipBench  # noqa: E402
from trees.builder import detector_for  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SPONGE_N_PER_MM = 0.11
"""A soft kitchen sponge (polyurethane foam, E ≈ 10 kPa, 45 mm thick) loaded over a fingertip-sized
patch (≈ 5 cm²): k = E·A/L ≈ 0.11 N/mm. The study does not give its sponge; this is the assumption."""
PUSH_MM_S = 10.0
"""How fast the sponge is pushed onto the fingertip (by hand, slowly)."""


def touch(kind: FingertipKind, seed: int = 1) -> float | None:
    """Sponge deformation (mm) when the task's detector first reports contact, None if never."""
    loaded = load_task(REPO / "tasks" / "can_850g.yaml", {"task.fingertip": kind.value, "task.seed": seed})
    doc = loaded.document.model_dump(mode="json")
    detector = detector_for(loaded.document)
    bench = FingertipBench(doc, kind, seed=seed, sponge_n_per_mm=SPONGE_N_PER_MM)
    bench.set_height(0.002)
    tick = 0.01
    used = 0
    for _ in range(int(6.0 / tick)):
        bench.run(tick, descend_m_s=PUSH_MM_S / 1000.0)
        new = bench.frames[used:]
        used = len(bench.frames)
        frames = [FingertipFrame("index", kind, values, t, t) for t, values in new]
        contact = detector.update({"index": frames})
        if contact[1]:
            return bench.sponge_deflection_m * 1000.0
    return None


def perturb(task: str, kind: FingertipKind, mass_g: float, seed: int) -> tuple[str, float | None]:
    loaded = load_task(REPO / "tasks" / f"{task}.yaml",
                       {"task.fingertip": kind.value, "task.mass_g": mass_g, "task.seed": seed})
    result = run_task(loaded)
    return result.outcome.value, result.max_slip_mm


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", nargs="*", default=["touch", "perturb"], help="touch and/or perturb")
    parser.add_argument("--masses", default="300,400,500,850")
    parser.add_argument("--seeds", default="1")
    parser.add_argument("--tasks", default="can_850g,tea_cup")
    args = parser.parse_args()
    if not set(args.what) <= {"touch", "perturb"}:
        parser.error(f"unknown check(s) {args.what}; choose touch and/or perturb")
    seeds = [int(s) for s in args.seeds.split(",")]
    if "touch" in args.what:
        print(f"touch sensitivity: sponge {SPONGE_N_PER_MM} N/mm pushed at {PUSH_MM_S} mm/s")
        for kind, study in ((FingertipKind.BIOTAC_SP, 5.0), (FingertipKind.WTS_FT, 30.0)):
            got = [touch(kind, s) for s in seeds]
            shown = ", ".join("none" if g is None else f"{g:.1f}" for g in got)
            print(f"  {kind.value:10s} deformation at contact: {shown} mm   (study: {study:g} mm)")
    if "perturb" in args.what:
        masses = [float(m) for m in args.masses.split(",")]
        print("perturbation (outcome, max slip mm) per mass")
        for task in args.tasks.split(","):
            for kind in FingertipKind:
                cells = []
                for mass in masses:
                    outs = [perturb(task, kind, mass, s) for s in seeds]
                    held = sum(o == "held" for o, _ in outs)
                    slips = [s for _, s in outs if s is not None]
                    worst = f"{max(slips):.0f}" if slips else "-"
                    cells.append(f"{mass:.0f} g: {held}/{len(outs)} held (slip ≤ {worst})")
                print(f"  {task:9s} {kind.value:10s} " + "; ".join(cells))
    return 0


if __name__ == "__main__":
    np.set_printoptions(precision=2)
    sys.exit(main())
