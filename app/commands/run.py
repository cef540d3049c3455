"""``graspapp run TASK``: run one task end to end and report the outcome."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.cli_io import InputError, finite_float, make_output_dir
from app.progress import PhaseProgress
from app.runner import RunObserver, RunOptions, RunResult, run_task
from app.signals import stop_on_signals
from app.task_loader import load_task, parse_value
from drivers.base import FINGERS
from drivers.errors import describe
from drivers.fingertips.registry import fingertip_names
from trees.stop import StopRequest

if TYPE_CHECKING:
    from app.recording import Recorder
    from app.recording.foxglove_live import FoxgloveLive

LIVE_BATCH_TICKS = 10
"""With --foxglove on a paced run (--realtime, hardware), the recorder makes its messages every 10
ticks (0.1 s of a 100 Hz run), /tf too, rather than every 16 and 128 (1.28 s): Foxglove then updates
at 10 Hz. It costs CPU time (bench/bench_recording.py, "live batching"), which a paced run has to
spare; an unpaced simulated run keeps the recorder's batches: 9x faster than real time, 128 ticks
are 0.15 s of wall time."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a task (simulated by default)",
                       description="Run a task file end to end: pick up, grasp, lift, shake, carry, "
                       "release. Exit 0 when the object was held, 1 when the grasp failed, 2 for bad "
                       "input, 3 for a safe-stop on a fault. Ctrl-C or SIGTERM runs the safe stop (arm "
                       "stopped, hand held), closes the recording and prints the summary (exit 3); a "
                       "second Ctrl-C stops at once.")
    p.add_argument("task", metavar="TASK", help="task file, e.g. tasks/can_850g.yaml")
    p.add_argument("--fingertip", choices=fingertip_names(), help="override the task's fingertip")
    # Taken as text and read like a task-file value (parse_value), so a bad one is reported
    # as <command line>:1:1: task.mass_g: ... with the task file's own checks.
    p.add_argument("--mass-g", metavar="G", help="override the object's total mass (g)")
    p.add_argument("--seed", metavar="N", help="override the task's seed")
    p.add_argument("--backend", choices=["sim", "hardware"], help="override the task's backend")
    p.add_argument("--realtime", action="store_true", help="pace simulated time to the wall clock")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--live", action="store_true", help="a live terminal view: phase, tree, contacts, activations")
    p.add_argument("--out", metavar="DIR", help="write the recording into DIR (default runs/<UTC time>-<task>/)")
    p.add_argument("--no-record", action="store_true", help="do not write a recording")
    p.add_argument("--video", action="store_true",
                   help="render the recorded run to RUN/run.mp4 afterwards (as `graspapp render RUN`)")
    p.add_argument("--foxglove", action="store_true",
                   help="serve the recording's channels live to Foxglove over a WebSocket (needs the [live] extra)")
    p.add_argument("--foxglove-port", metavar="PORT", type=_port, default=8765,
                   help="the live server's port (default 8765; 0: any free port, printed at the start)")
    p.add_argument("--foxglove-host", metavar="HOST", default="127.0.0.1",
                   help="the address the live server binds to (default 127.0.0.1: this computer only)")
    p.add_argument("--foxglove-wait", metavar="S", type=_seconds, default=0.0,
                   help="hold the start of the run until a Foxglove client subscribes, at most S seconds")
    p.set_defaults(func=run)


def _port(text: str) -> int:
    if not text.isdigit() or int(text) > 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (0..65535)")
    return int(text)


def _seconds(text: str) -> float:
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds >= 0")
    return value


def task_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """Command-line overrides as task key paths (validated like the file)."""
    pairs = {"task.fingertip": args.fingertip, "task.mass_g": args.mass_g, "task.seed": args.seed,
             "task.backend": getattr(args, "backend", None)}
    return {k: parse_value(v, k) if isinstance(v, str) else v for k, v in pairs.items() if v is not None}


def run(args: argparse.Namespace) -> int:
    loaded = load_task(args.task, overrides=task_overrides(args))
    if (beyond := loaded.document.beyond_full()) is not None and not args.quiet:
        print(f"note: {beyond}; the run goes ahead as if it held something denser", file=sys.stderr)
    observers: list[RunObserver] = []
    if getattr(args, "live", False):
        from app.recording.live import LiveView  # rich's Live only when asked for

        observers.append(LiveView())
    elif not (args.quiet or args.json):
        observers.append(PhaseProgress(sys.stderr))
    recorder: Recorder | None = None
    video = getattr(args, "video", False)
    if video and (getattr(args, "no_record", False) or getattr(loaded.document.task.backend, "value", "") != "sim"):
        raise InputError("--video renders a recording of a simulated run: it needs the sim backend "
                         "and a recording (no --no-record)")
    foxglove = getattr(args, "foxglove", False)
    if foxglove and getattr(args, "no_record", False):
        raise InputError("--foxglove serves what the recorder writes: it needs a recording (no --no-record)")
    stop = StopRequest()
    if not getattr(args, "no_record", False):
        from app.recording import Recorder, default_run_dir

        out = getattr(args, "out", None)
        if out and (Path(out) / "run.mcap").exists():
            raise InputError(f"{out} already holds a recording; choose another --out")
        if out:  # made before the robot moves: a run whose recording cannot even start is lost data
            make_output_dir(Path(out), "--out")
        live = _start_live(args, loaded.document.task.name, stop) if foxglove else None
        paced = args.realtime or getattr(loaded.document.task.backend, "value", "") != "sim"
        batching = ({"batch_ticks": LIVE_BATCH_TICKS, "pose_batch_ticks": LIVE_BATCH_TICKS}
                    if live is not None and paced else {})
        recorder = Recorder(out if out else default_run_dir(loaded.document.task.name), live=live, **batching)
        observers.insert(0, recorder)
        if live is not None:  # after the recorder: its on_start waits (--foxglove-wait) once the channels exist
            observers.insert(1, live)
    # The handlers stay until the summary is out: a signal while the file is finished must not cut it.
    with stop_on_signals(stop):
        try:
            result = run_task(loaded, observers=observers, options=RunOptions(realtime=args.realtime), stop=stop)
        finally:
            for observer in observers:  # a crash still leaves a finished file and a restored terminal
                _close(observer)
        code = _report(args, result, recorder)
    if video and recorder is not None and not recorder.error:
        from app.commands.render import DEFAULT_FPS, DEFAULT_SIZE, render
        from app.recording.render import RenderError

        try:
            render(recorder.out_dir, None, DEFAULT_FPS, DEFAULT_SIZE)
        except RenderError as exc:  # the run and its recording stand; only the video is missing
            print(f"graspapp run: --video: {exc}", file=sys.stderr)
            return code or 2
    return code


def _start_live(args: argparse.Namespace, task: str, stop: StopRequest) -> FoxgloveLive:
    """The --foxglove server, started and announced; InputError saying why it cannot start."""
    from app.recording.foxglove_live import FoxgloveLive, LiveServerError

    try:
        live = FoxgloveLive.start(args.foxglove_host, args.foxglove_port, name=f"graspapp {task}",
                                  wait_s=args.foxglove_wait, stop=stop, notice=_to_stderr)
    except LiveServerError as exc:
        raise InputError(f"--foxglove: {exc}") from None
    _to_stderr(f"foxglove: serving the run live at {live.url} (Foxglove: Open connection, Foxglove WebSocket)")
    return live


def _to_stderr(text: str) -> None:
    """stderr, flushed: stdout is the summary (one JSON object with --json), and a script may wait on the line."""
    print(text, file=sys.stderr, flush=True)


def _close(observer: RunObserver) -> None:
    """Close one observer; one that fails must not keep the others (the recording) open."""
    close = getattr(observer, "close", None)
    if close is None:
        return
    try:
        close()
    except Exception as exc:  # noqa: BLE001 - reported, and the next observer is closed
        print(f"graspapp: closing {type(observer).__name__} failed: {describe(exc)}", file=sys.stderr)


def _report(args: argparse.Namespace, result: RunResult, recorder: Recorder | None) -> int:
    run_dir = None if recorder is None else str(recorder.out_dir)
    if recorder is not None and recorder.error:
        print(f"graspapp: recording incomplete: {recorder.error}", file=sys.stderr)
    if args.json:
        print(json.dumps({**result.to_json(), "run_dir": run_dir}))
    else:
        print(format_summary(result, run_dir))
    return result.outcome.exit_code


def format_summary(r: RunResult, run_dir: str | None = None) -> str:
    """The run in a few lines; ``run_dir`` is the run folder (None: not recorded)."""
    lines = [
        f"task      {r.task}: {r.object} {r.mass_g:g} g, {r.fingertip}, seed {r.seed}, {r.backend}",
        f"run       {run_dir if run_dir else 'not recorded (--no-record)'}",
        f"outcome   {r.outcome.value.upper()}" + (f" - {r.reason}" if r.reason else ""),
        f"slip      {'n/a' if r.max_slip_mm is None else f'{r.max_slip_mm:.1f} mm max'}",
        f"pre-grasp {r.pre_grasp or '-'}" + (f" (camera saw a {r.shape_class})" if r.shape_class else ""),
        f"time      {r.sim_time_s:.1f} s task, {r.wall_time_s:.1f} s wall "
        f"({r.sim_time_s / max(r.wall_time_s, 1e-9):.0f}x)",
        "phases",
    ]
    for p in r.phases:
        end = p["end_s"] if p["end_s"] is not None else r.sim_time_s
        lines.append(f"  {p['name']:<10} {p['start_s']:7.2f} s .. {end:7.2f} s  ({end - p['start_s']:.2f} s)")
    lines.append("contacts")
    lines += contact_lines(r.contact_events)
    return "\n".join(lines)


def contact_lines(events: list[dict[str, Any]], listed: int = 4) -> list[str]:
    """Per finger: when contact was made and lost; long flickers are summarised."""
    out = []
    for finger in FINGERS:
        mine = [e for e in events if e["finger"] == finger]
        if not mine:
            out.append(f"  {finger:<6} never touched")
            continue
        shown = mine if len(mine) <= 2 * listed else mine[:listed] + mine[-listed:]
        text = ", ".join(f"{'made' if e['made'] else 'lost'} {e['time_s']:.2f} s" for e in shown[:listed])
        if len(shown) < len(mine):
            hidden = mine[listed:-listed]
            text += (f", ... {len(hidden)} more changes {hidden[0]['time_s']:.2f}-{hidden[-1]['time_s']:.2f} s"
                     " (re-closing after a loss) ...")
        if len(shown) > listed:
            text += ", " + ", ".join(f"{'made' if e['made'] else 'lost'} {e['time_s']:.2f} s"
                                     for e in shown[listed:])
        out.append(f"  {finger:<6} {text}")
    return out
