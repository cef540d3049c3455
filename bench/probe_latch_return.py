"""The latch's returning pulse and the WTS-FT's can drops, with and without the rod's stall (issue 12).

    python bench/probe_latch_return.py [--seeds 1 2 3 4] [--mass-g 850] [--shake-s 2] [--figure PATH]

Runs ``graspapp run tasks/can_850g.yaml --fingertip wts_ft`` (the product's task through
``bench/probe_grasp_mechanics.run_case``, cut ``--shake-s`` seconds into the shake) for each seed
twice: once as the simulation is (``SimWorld._rod_rate``: a stalled rod stands still while its
pulse runs back to it) and once with the pulse's rate fed forward whatever the rod does, as it
was before issue 12's third step. For each run it prints the outcome and, in the first 0.4 s of
the lift, the least servo torque of the index and ring joints (fraction of stall: −1 pulls the
finger open at its stall), the least Σ normal force of the three pads, and the slip; and it
draws one figure of those traces (docs/figures/issue12_latch_return.png by default).
Findings: docs/calibration.md, "Issue 12, third step".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from probe_grasp_mechanics import Case, RunRecord, hold_tick, run_case, save_figure, verdict  # noqa: E402

from drivers.fingertips.wts_ft import WTS_FT  # noqa: E402
from drivers.sim.rig import SimWorld  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
INDEX_RING = [2, 3, 4, 5]
"""The index and ring joints in HAND_JOINTS order (proximal, distal each)."""
WINDOW_S = 0.4
"""How much of the lift the summary looks at: the latch's pulse is back on its target by then."""


def _pulse_rate_always(self: SimWorld, pulse_angle: list[float], pulse_rate: list[float],
                       joints: list[float]) -> list[float]:
    """Before the third step: the pulse's rate fed forward as the rod's, stalled or not."""
    return pulse_rate


def run(seed: int, mass_g: float, shake_s: float, before: bool) -> RunRecord:
    current = SimWorld._rod_rate
    if before:
        SimWorld._rod_rate = _pulse_rate_always  # type: ignore[method-assign]
    try:
        return run_case(Case("can, WTS-FT", "can_850g", WTS_FT.name, mass_g), seed, shake_s)
    finally:
        SimWorld._rod_rate = current  # type: ignore[method-assign]


def traces(r: RunRecord) -> dict[str, np.ndarray]:
    """Per tick from 0.2 s before the lift: time from the lift, index/ring servo, Σ pad N, slip."""
    start = hold_tick(r)
    t0 = r.ticks[start].t
    ticks = [t for t in r.ticks if t.t >= t0 - 0.2]
    ref = r.ticks[start].in_hand
    return {
        "t": np.array([t.t - t0 for t in ticks]),
        "servo": np.array([t.servo[INDEX_RING].min() for t in ticks]),
        "pads": np.array([float(np.linalg.norm(t.normal[:3], axis=1).sum()) for t in ticks]),
        "slip": np.array([float(np.linalg.norm(t.in_hand - ref)) * 1e3 for t in ticks]),
    }


def summary(r: RunRecord) -> str:
    tr = traces(r)
    early = (tr["t"] >= 0) & (tr["t"] <= WINDOW_S)
    pulled = float(np.count_nonzero(tr["servo"][early] <= -0.99)) * 0.01
    return (f"{verdict(r)}; first {WINDOW_S:g} s of the lift: least index/ring servo {tr['servo'][early].min():+.2f} "
            f"of stall ({pulled:.2f} s at −stall), least Σ pad normal {tr['pads'][early].min():.1f} N; "
            f"slip at the end {tr['slip'][-1]:.1f} mm")


def figure(runs: dict[tuple[str, int], RunRecord], path: Path, mass_g: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True, sharey="row")
    for col, label in enumerate(("before", "now")):
        for (which, seed), r in sorted(runs.items()):
            if which != label:
                continue
            tr = traces(r)
            keep = tr["t"] <= 1.0
            for row, key in enumerate(("servo", "pads", "slip")):
                axes[row, col].plot(tr["t"][keep], tr[key][keep], lw=1, label=f"seed {seed}")
        axes[0, col].set_title(f"{label}: " + ("the pulse's rate fed forward, stalled or not" if label == "before"
                                               else "a stalled rod stands still"), fontsize=9)
        axes[2, col].set_xlabel("time from the first lift tick (s)")
        axes[0, col].axhline(0.0, color="grey", lw=0.6)
    axes[0, 0].set_ylabel("least index/ring servo\n(fraction of stall)", fontsize=8)
    axes[1, 0].set_ylabel("Σ pad normal force (N)", fontsize=8)
    axes[2, 0].set_ylabel("can's slip in the hand (mm)", fontsize=8)
    axes[2, 0].set_ylim(0, 60)
    axes[0, 1].legend(fontsize=7)
    fig.suptitle(f"WTS-FT, can {mass_g:g} g: the latch's returning pulse at the start of the lift", fontsize=10)
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--mass-g", type=float, default=850.0)
    ap.add_argument("--shake-s", type=float, default=2.0, help="seconds of the shake to run")
    ap.add_argument("--figure", type=Path, default=REPO / "docs" / "figures" / "issue12_latch_return.png")
    args = ap.parse_args(argv)
    runs: dict[tuple[str, int], Any] = {}
    for seed in args.seeds:
        for label in ("before", "now"):
            r = run(seed, args.mass_g, args.shake_s, before=label == "before")
            runs[(label, seed)] = r
            print(f"seed {seed}, {label:6s}: {summary(r)}", flush=True)
    figure(runs, args.figure, args.mass_g)
    print(f"wrote {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
