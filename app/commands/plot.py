"""``graspapp plot RUN``: the study's plots of a recorded run, as PNG files."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="plot a recorded run (PNG files)",
                       description="Draw the study's plots from the recording in RUN: per-finger sensor "
                       "activation over time with the phases shaded, a hot colour map of each fingertip at "
                       "chosen instants, IMU yaw and pitch, and hand joint targets against positions.")
    p.add_argument("run", metavar="RUN", help="a run folder (runs/<time>-<task>/)")
    p.add_argument("--at", metavar="T", type=float, nargs="+",
                   help="instants for the fingertip heat maps, s since the run started (default: before contact, "
                   "when the grasp closed, mid-shake)")
    p.add_argument("--out", metavar="DIR", help="output folder (default RUN/plots/)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from app.recording import RecordingError
    from app.recording.plots import write_plots
    from app.recording.reader import cut_note, read_run

    try:
        folder, rec = read_run(args.run, topics=_PLOT_TOPICS)
    except RecordingError as exc:
        print(f"graspapp plot: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else folder.path / "plots"
    written = write_plots(rec, out, args.at)
    print(f"wrote {len(written)} plots to {out}{cut_note(rec)}")
    for path in written:
        print(f"  {path.name}")
    return 0


# Activations come with the contact vector: the raw frames are not needed (nor decoded).
_PLOT_TOPICS = ["/graspapp/phase", "/graspapp/contact", "/hand/joint_states", "/hand/targets",
                "/graspapp/grasp_command", "/imu/data"]
