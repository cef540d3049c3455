"""Recording overhead: a can_850g run with and without the recorder, in one process.

    python bench/bench_recording.py [--repeat N] [--stub]

Prints the CPU time of each (this process only, the fastest of ``--repeat``
runs: the machine may be shared, and time spent descheduled is not the
recorder's), their ratio (goal: <= 1.05x), the recorder's
cost per tick, the MCAP size per simulated second, the ratio with the
live view added (``graspapp run --live``, drawn to a null terminal), and the
ratios with the Foxglove live server (``graspapp run --foxglove`` as an
unpaced simulated run has it): without a client, and with a client
subscribed to every channel (in another process, so its own CPU time is not
counted; the server's sending threads are, and the main thread's time is
shown apart); and the recording with the smaller batches ``--foxglove`` uses
on a paced run (``--realtime``, hardware), alone.
On a shared machine the difference of two whole runs is noisy (a few %), so
the recorder's own CPU time is also measured inside its hooks (thread CPU
time around ``on_start``, ``on_tick``, ``on_finish``): ``inside`` below, and
the ratio it implies against the run without recording; ``timer floor`` is the same timer
around a do-nothing observer (a run of its own), the part of ``inside`` that is the hook
calls and the timer, not the recorder's work. Uses the simulation
backend when it is available (``drivers.sim.rig``); otherwise (or with
``--stub``) the stub rig, and says so: the stub's ticks cost far less than
simulated physics, so its ratio is the worst case.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from rich.console import Console  # noqa: E402

from app.commands.run import LIVE_BATCH_TICKS  # noqa: E402
from app.recording import Recorder  # noqa: E402
from app.recording.live import LiveView  # noqa: E402
from app.runner import rig_spec, run_task  # noqa: E402
from app.task_loader import load_task  # noqa: E402
from drivers.errors import DriverError  # noqa: E402
from drivers.registry import open_rig  # noqa: E402
from drivers.stub import StubWorld, open_stub_rig  # noqa: E402

_CLIENT = """
import sys
sys.path.insert(0, sys.argv[1])
from app.recording import messages as m
from tests.foxglove_client import FoxgloveClient
with FoxgloveClient(sys.argv[2]) as client:
    assert client.poll_until(lambda: set(m.TOPICS) <= set(client.topics), 120), sorted(client.topics)
    client.subscribe()
    client.poll_until(lambda: client.closed, 600)
print(sum(map(len, client.messages.values())))
"""
"""A Foxglove client in its own process: every channel subscribed, until the server closes; prints
how many messages it got."""


def _foxglove_run(loaded, make_rig, out: Path, client: bool) -> tuple[float, float, int, int, float]:  # noqa: ANN001
    """A recorded run with the live server (and a client): process CPU s, main thread CPU s,
    messages published, messages the client got (-1: no client), CPU s inside the recorder's hooks
    (its publishing included)."""
    try:
        from app.recording.foxglove_live import FoxgloveLive
    except ImportError as exc:
        raise SystemExit(f"--foxglove case: {exc}") from exc
    live = FoxgloveLive.start(port=0, wait_s=120.0 if client else 0.0)
    reader = None
    if client:
        reader = subprocess.Popen([sys.executable, "-c", _CLIENT, str(REPO), live.url], stdout=subprocess.PIPE,
                                  text=True)
    rig = make_rig()
    recorder = Recorder(out, live=live)  # an unpaced run's batches (app/commands/run.py, LIVE_BATCH_TICKS)
    timed = _Timed(recorder)
    try:
        t0, m0 = time.process_time(), time.thread_time()
        run_task(loaded, rig=rig, observers=[timed, live])  # the wait for the client is idle: no CPU
        cpu, main_cpu = time.process_time() - t0, time.thread_time() - m0
    finally:
        rig.close()
        recorder.close()
        live.close()
    got = -1
    if reader is not None:
        out_text, _ = reader.communicate(timeout=120)
        got = int(out_text.strip() or -1)
    return cpu, main_cpu, live.published, got, timed.ns / 1e9


class _NoOp:
    """A run observer that does nothing: timed like the recorder, it is the floor of ``inside``."""

    def on_start(self, *args) -> None:  # noqa: ANN002
        pass

    def on_tick(self, *args) -> None:  # noqa: ANN002
        pass

    def on_finish(self, *args) -> None:  # noqa: ANN002
        pass


class _Timed:
    """Forwards the run observer hooks to ``inner``, adding up the thread CPU time they take."""

    def __init__(self, inner: Recorder) -> None:
        self.inner, self.ns = inner, 0

    def _call(self, name: str, *args) -> None:  # noqa: ANN002
        t = time.thread_time_ns()
        try:
            getattr(self.inner, name)(*args)
        finally:
            self.ns += time.thread_time_ns() - t

    def on_start(self, *args) -> None:  # noqa: ANN002
        self._call("on_start", *args)

    def on_tick(self, *args) -> None:  # noqa: ANN002
        self._call("on_tick", *args)

    def on_finish(self, *args) -> None:  # noqa: ANN002
        self._call("on_finish", *args)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3, help="runs of each kind (the median is reported)")
    parser.add_argument("--stub", action="store_true", help="use the stub rig even if the simulation is there")
    parser.add_argument("--task", default=str(REPO / "tasks/can_850g.yaml"))
    parser.add_argument("--short", action="store_true", help="one 2-degree oscillation instead of the full shake")
    parser.add_argument("--no-foxglove", action="store_true", help="skip the --foxglove cases")
    args = parser.parse_args()
    short = {"task.shake.amplitude_deg": 2.0,
             "task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}
    loaded = load_task(args.task, overrides=short if args.short else None)

    def make_rig():  # noqa: ANN202
        return open_stub_rig(StubWorld(kind=loaded.document.task.fingertip))

    backend = "stub"
    if not args.stub:
        try:
            open_rig(rig_spec(loaded)).close()
        except DriverError as exc:
            print(f"simulation not available ({exc}); using the stub rig")
        else:
            backend = "sim"

            def make_rig():  # noqa: ANN202
                return open_rig(rig_spec(loaded))

    print(f"backend: {backend}  task: {loaded.document.task.name}")
    plain: list[float] = []
    recorded: list[float] = []
    live: list[float] = []
    inside: list[float] = []
    floor: list[float] = []  # the same timer around a do-nothing observer's hooks
    sizes: list[tuple[int, float, int]] = []
    foxglove: list[tuple[float, float, int, int]] = []  # without a client
    watched: list[tuple[float, float, int, int]] = []  # with a client subscribed to every channel
    plain_main: list[float] = []
    batched: list[float] = []  # recording with the live server's batching, no server: what that costs alone
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):  # alternate, so that drifts in machine load hit both
            rig = make_rig()
            try:
                t0, m0 = time.process_time(), time.thread_time()
                result = run_task(loaded, rig=rig)
                plain.append(time.process_time() - t0)
                plain_main.append(time.thread_time() - m0)
            finally:
                rig.close()
            rig = make_rig()
            idle = _Timed(_NoOp())
            try:
                run_task(loaded, rig=rig, observers=[idle])
                floor.append(idle.ns / 1e9)
            finally:
                rig.close()
            rig = make_rig()
            recorder = Recorder(Path(tmp) / f"run{i}")
            timed = _Timed(recorder)
            try:
                t0 = time.process_time()
                result = run_task(loaded, rig=rig, observers=[timed])
                recorded.append(time.process_time() - t0)
                inside.append(timed.ns / 1e9)
            finally:
                rig.close()
                recorder.close()
            if recorder.error:
                print(f"recording failed: {recorder.error}")
                return 1
            sizes.append((recorder.mcap_path.stat().st_size, result.sim_time_s, result.ticks))
            rig = make_rig()
            recorder = Recorder(Path(tmp) / f"live{i}")
            with open(os.devnull, "w") as null:
                view = LiveView(console=Console(file=null, force_terminal=True, width=120))
                try:
                    t0 = time.process_time()
                    run_task(loaded, rig=rig, observers=[recorder, view])
                    live.append(time.process_time() - t0)
                finally:
                    rig.close()
                    recorder.close()
                    view.close()
            if not args.no_foxglove:
                rig = make_rig()
                recorder = Recorder(Path(tmp) / f"batched{i}", batch_ticks=LIVE_BATCH_TICKS,
                                    pose_batch_ticks=LIVE_BATCH_TICKS)
                try:
                    t0 = time.process_time()
                    run_task(loaded, rig=rig, observers=[recorder])
                    batched.append(time.process_time() - t0)
                finally:
                    rig.close()
                    recorder.close()
                foxglove.append(_foxglove_run(loaded, make_rig, Path(tmp) / f"foxglove{i}", client=False))
                watched.append(_foxglove_run(loaded, make_rig, Path(tmp) / f"watched{i}", client=True))
    base, rec = min(plain), min(recorded)
    size, sim_s, ticks = sizes[-1]
    print(f"without recording  {base:7.3f} s CPU (fastest of {args.repeat})")
    print(f"with recording     {rec:7.3f} s CPU")
    caveat = "; stub ticks are cheap, so this is the worst case" if backend == "stub" else ""
    print(f"ratio              {rec / base:7.3f}x   (goal <= 1.05x{caveat})")
    print(f"recorder per tick  {1e6 * (rec - base) / ticks:7.1f} us over {ticks} ticks")
    own = min(inside)
    print(f"inside             {1e6 * own / ticks:7.1f} us per tick in the recorder's hooks "
          f"= {(base + own) / base:.3f}x of the run without recording")
    idle = min(floor)
    print(f"timer floor        {1e6 * idle / ticks:7.1f} us per tick in a do-nothing observer's hooks, timed alike "
          f"(in inside; inside less it: {1e6 * (own - idle) / ticks:.1f} us = {(base + own - idle) / base:.3f}x)")
    print(f"+ live view        {min(live) / base:7.3f}x   (recording and --live together)")
    if foxglove:
        alone, seen = min(foxglove), min(watched)
        main_base = min(plain_main)
        print(f"live batching      {min(batched) / base:7.3f}x   (recording every {LIVE_BATCH_TICKS} ticks, /tf too, "
              "as --foxglove on a paced run; no server)")
        print(f"+ foxglove         {alone[0] / base:7.3f}x   (recording and --foxglove, no client; "
              f"{alone[0] / rec:.3f}x of recording alone)")
        print(f"+ foxglove, client {seen[0] / base:7.3f}x   (a client subscribed to every channel; "
              f"{seen[0] / rec:.3f}x of recording alone; main thread alone {seen[1] / main_base:.3f}x; "
              f"it got {seen[3]} of {seen[2]} messages)")
        print(f"inside, foxglove   {1e6 * min(r[4] for r in foxglove) / ticks:7.1f} us per tick in the recorder's "
              f"hooks, publishing included; {1e6 * min(r[4] for r in watched) / ticks:.1f} us with the client "
              f"(recording alone {1e6 * own / ticks:.1f} us)")
    print(f"MCAP size          {size / 1e6:7.3f} MB for {sim_s:.1f} s simulated "
          f"= {size / 1e3 / sim_s:.1f} kB per simulated s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
