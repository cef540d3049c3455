"""Sensor-to-command latency through the emulators, with and without contact-event ticks.

    python bench/bench_latency.py [--trials 30] [--tick-hz 100] [--frame-hz 200] [--zenoh] [--emulators-apart]
                                  [--switch-interval S]

From the moment the WTS-FT emulator writes the first frame whose pressure
crosses the contact threshold, to the moment the Maestro emulator receives
the command that holds that finger (its target stops closing): the real
serial drivers, the real leaves (fingertip sensing + closing with Kp1), over
pseudo-terminals, paced by the hardware rig's ``TickPacer``. Prints p50 and
p99 (goal: p99 <= 5 ms) with the rig's contact watch waking the pacer
(``tick: {wake_on_contact: true}``, the shipped default) and, as the baseline
measured in the same run (trial by trial in turn), without it: a fixed tick
schedule, whose latency is bounded by the tick period. The defaults are the
shipped hardware configuration's: a 100 Hz tick and WTS-FT frames at 200 Hz.

With ``--zenoh`` also the Zenoh path: the same, with the fingertips served over
Zenoh on loopback (``graspapp serve`` in another process) and the tree reading
them through ``transport: zenoh`` drivers; p50 and p99 as a ratio to the local
path measured in the same run (goal <= 1.2x), with the wake and without.

The emulators run as threads of the bench's process by default; ``--emulators-apart`` runs them
in a process of their own, as real devices are not threads of the tree's process (their times are
``time.monotonic``, one clock for the whole machine).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import py_trees
from py_trees.common import ParallelPolicy, Status

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.contact_wake import ContactWake  # noqa: E402
from drivers.base import AR10_JOINT_IDS, FINGERS  # noqa: E402
from drivers.clock import WallClock  # noqa: E402
from drivers.emulators.bench_rig import EmulatedHand, start_emulated_hand  # noqa: E402
from drivers.fingertips.wts_ft import WTS_FT  # noqa: E402
from drivers.hardware.ar10 import Ar10Hand  # noqa: E402
from drivers.hardware.ar10_calibration import read_calibration  # noqa: E402
from drivers.hardware.config import WTS_RATE_HZ  # noqa: E402
from drivers.hardware.rig import TickPacer  # noqa: E402
from drivers.hardware.wts_ft import WtsFingertip  # noqa: E402
from drivers.zenoh.fingertip import open_zenoh_fingertips  # noqa: E402
from trees.leaves.hand import CloseGrasp, GraspLimits  # noqa: E402
from trees.leaves.sensing import SenseFingertips  # noqa: E402
from trees.numerics.detector import ContactDetector  # noqa: E402
from trees.state import GraspState  # noqa: E402

OBJECT_AT = 6000.0
OPEN, PRE_SHAPE = 7950.0, 6600.0
ZETA, PSI, FULL_SCALE = 0.30, 3, 4095.0
PROXIMAL_CHANNEL = {f: AR10_JOINT_IDS[2 * k] + 10 for k, f in enumerate(FINGERS)}
SERVE = ("-c", "import sys; from app.cli import main; sys.exit(main())")
"""How the bench starts ``graspapp serve`` (arguments to the interpreter, before ``serve CONFIG``)."""


def serve_command(switch_interval_s: float | None) -> tuple[str, ...]:
    """``SERVE``, with ``sys.setswitchinterval(switch_interval_s)`` first when one is given."""
    if switch_interval_s is None:
        return SERVE
    return ("-c", f"import sys; sys.setswitchinterval({float(switch_interval_s)!r}); from app.cli import main; "
                  "sys.exit(main())")

Observer = Callable[[bool, dict[str, float], list[tuple[float, int, int]]], None]


class Recorder:
    """Times of threshold-crossing frames (WTS side) and of targets received (Maestro side)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.crossed: dict[str, float] = {}
        self.targets: list[tuple[float, int, int]] = []

    def reset(self) -> None:
        with self.lock:
            self.crossed.clear()
            self.targets.clear()

    def wrap_pattern(self, finger: str, pattern):  # noqa: ANN001, ANN201
        def recorded(t: float) -> np.ndarray:
            cells = pattern(t)
            if np.count_nonzero(cells >= ZETA * FULL_SCALE) >= PSI:
                with self.lock:
                    self.crossed.setdefault(finger, time.monotonic())
            return cells

        return recorded

    def wrap_set_target(self, set_target):  # noqa: ANN001, ANN201
        def recorded(channel: int, target: int) -> None:
            with self.lock:
                self.targets.append((time.monotonic(), channel, target))
            set_target(channel, target)

        return recorded

    def events(self) -> tuple[dict[str, float], list[tuple[float, int, int]]]:
        """Copies of the crossing times and the targets received since the last ``reset``."""
        with self.lock:
            return dict(self.crossed), list(self.targets)

    def latencies(self) -> list[float]:
        return latencies(*self.events())

    def install(self, hand_emu: EmulatedHand) -> None:
        """Time the emulators' crossing frames and received targets (bench instrumentation)."""
        for finger, emu in hand_emu.fingertips.items():
            emu.set_pattern(self.wrap_pattern(finger, emu._pattern))  # noqa: SLF001
        hand_emu.maestro._set_target = self.wrap_set_target(hand_emu.maestro._set_target)  # noqa: SLF001


def latencies(crossed: dict[str, float], targets: list[tuple[float, int, int]]) -> list[float]:
    """Per finger: from the crossing to the first command after it from which its proximal target stays put."""
    held = hold_times(crossed, targets)
    return [held[finger] - t_cross for finger, t_cross in crossed.items() if finger in held]


def hold_times(crossed: dict[str, float], targets: list[tuple[float, int, int]]) -> dict[str, float]:
    """Per finger: when the Maestro received the first command after the crossing from which its
    proximal target stays put.

    The controller latches the hold, so every later command repeats it. Times are ``time.monotonic``
    (CLOCK_MONOTONIC: the same clock in every process of the machine).
    """
    out = {}
    for finger, t_cross in crossed.items():
        channel = PROXIMAL_CHANNEL[finger]
        after = [(t, v) for t, ch, v in targets if ch == channel and t >= t_cross]
        if not after:
            continue
        held = after[-1][1]
        start = len(after) - 1
        while start > 0 and after[start - 1][1] == held:
            start -= 1
        out[finger] = after[start][0]
    return out


class RemoteRecorder:
    """The Recorder of emulators running in another process (``--emulate-in``), over its stdin/stdout."""

    def __init__(self, child: subprocess.Popen) -> None:
        self._child = child

    def _ask(self, line: str) -> str:
        assert self._child.stdin is not None and self._child.stdout is not None
        self._child.stdin.write(line + "\n")
        self._child.stdin.flush()
        answer = self._child.stdout.readline()
        if not answer:
            raise RuntimeError(f"the emulator process ended (exit code {self._child.poll()})")
        return answer

    def reset(self) -> None:
        self._ask("reset")

    def events(self) -> tuple[dict[str, float], list[tuple[float, int, int]]]:
        got = json.loads(self._ask("report"))
        return got["crossed"], [tuple(t) for t in got["targets"]]

    def latencies(self) -> list[float]:
        return latencies(*self.events())


@contextlib.contextmanager
def emulators(tmp: str, apart: bool):  # noqa: ANN201
    """The emulated hand with its object under ``tmp``, timed: here (threads of this process) or, with
    ``apart``, in a process of its own, as real devices are not threads of the tree's process."""
    if not apart:
        recorder = Recorder()
        hand_emu = start_emulated_hand(Path(tmp), object_at=OBJECT_AT)
        try:
            recorder.install(hand_emu)
            yield recorder
        finally:
            hand_emu.close()
        return
    child = subprocess.Popen([sys.executable, __file__, "--emulate-in", tmp], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        if child.stdout.readline().strip() != "ready":
            raise RuntimeError(f"the emulator process did not start (exit code {child.poll()})")
        yield RemoteRecorder(child)
    finally:
        if child.stdin is not None:
            child.stdin.close()  # end of input: it closes its emulators and exits
        child.wait(10)


def emulate_in(tmp: str) -> None:
    """``--emulate-in DIR``: the emulators and their Recorder, answering ``reset`` and ``report`` lines."""
    recorder = Recorder()
    hand_emu = start_emulated_hand(Path(tmp), object_at=OBJECT_AT)
    try:
        recorder.install(hand_emu)
        print("ready", flush=True)
        for line in sys.stdin:
            if line.strip() == "reset":
                recorder.reset()
                print("ok", flush=True)
            elif line.strip() == "report":
                with recorder.lock:
                    print(json.dumps({"crossed": recorder.crossed, "targets": recorder.targets}), flush=True)
    finally:
        hand_emu.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def served_fingertips(tmp: str, clock: WallClock, frame_hz: float, serve_with: Sequence[str] = SERVE):  # noqa: ANN201
    """The WTS-FT emulators served over Zenoh on loopback by ``graspapp serve`` in another process
    (``python *serve_with serve CONFIG ...``), as on a rig, and the workstation's drivers for them."""
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    config = Path(tmp) / "served.yaml"
    config.write_text(json.dumps({"hardware": {"wts_ft": {
        "ports": {f: str(Path(tmp) / f"wts_{f}") for f in FINGERS}, "rate_hz": frame_hz,
        "transport": "zenoh", "endpoints": [endpoint]}}}))
    server = subprocess.Popen([sys.executable, *serve_with, "serve", str(config), "--host-name", "bench"],
                              stdout=subprocess.PIPE, text=True,
                              cwd=Path(__file__).resolve().parent.parent)
    try:
        assert server.stdout is not None
        for line in server.stdout:  # ends when the server exits (then the open below says why)
            if line.startswith("serving fingertip ring"):
                break
        tips = open_zenoh_fingertips("wts_ft", [endpoint], clock)
        try:
            yield tips
        finally:
            for tip in tips.values():
                tip.close()
    finally:
        server.terminate()
        server.wait(10)


def measure(tick_hz: float, trials: int, *, zenoh: bool = False, frame_hz: float = WTS_RATE_HZ,
            kp_per_s: float = 1000.0, apart: bool = False, serve_with: Sequence[str] = SERVE,
            observe: Observer | None = None) -> dict[bool, list[float]]:
    """Latencies (s) of ``trials`` grasps with the contact wake (True) and as many without (False),
    alternated on the same emulators and drivers so that the machine's noise falls on both.
    ``observe(wake, crossed, targets)`` gets each trial's emulator events (``bench/trace_latency.py``)."""
    with tempfile.TemporaryDirectory() as tmp, emulators(tmp, apart) as recorder, \
            contextlib.ExitStack() as stack:
        clock = WallClock()
        if zenoh:
            tips = stack.enter_context(served_fingertips(tmp, clock, frame_hz, serve_with))
        else:
            tips = {f: WtsFingertip(f, str(Path(tmp) / f"wts_{f}"), clock, rate_hz=frame_hz) for f in FINGERS}
            stack.callback(lambda: [tip.close() for tip in tips.values()])
        hand = Ar10Hand(str(Path(tmp) / "maestro"), read_calibration(Path(tmp) / "ar10_calibration.txt"),
                        speed=0, acceleration=0)
        stack.callback(hand.close)
        return _trials(tick_hz, trials, kp_per_s, recorder, clock, tips, hand, observe)


def _detector() -> ContactDetector:
    return ContactDetector(WTS_FT.name, zeta=ZETA, psi=PSI, channels=["cells"], full_scale_counts=FULL_SCALE)


def _trials(tick_hz, trials, kp_per_s, recorder, clock, tips, hand, observe) -> dict[bool, list[float]]:  # noqa: ANN001
    pacer = TickPacer(clock, 1.0 / tick_hz)
    limits = GraspLimits(np.full(6, PRE_SHAPE), np.full(6, 4300.0), np.full(6, OPEN))
    out: dict[bool, list[float]] = {False: [], True: []}
    for trial in range(2 * trials):
        wake = trial % 2 == 1
        hand.set_targets(np.full(6, PRE_SHAPE))
        time.sleep(0.05)
        for tip in tips.values():
            tip.poll()
        recorder.reset()
        state = GraspState(targets=np.full(6, PRE_SHAPE))
        sense = SenseFingertips("sense", fingertips=tips, detector=_detector(), clock=clock, state=state,
                                stale_after_s=0.5)
        close = CloseGrasp("close", hand=hand, limits=lambda: limits, kp=np.full(6, kp_per_s / tick_hz),
                           timeout_s=10.0, clock=clock, state=state)
        root = py_trees.composites.Parallel("bench", policy=ParallelPolicy.SuccessOnSelected([close]),
                                            children=[sense, close])
        if wake:  # what the runner does on a hardware rig (app.contact_wake), with the same rule as the tree
            watch = ContactWake(_detector(), pacer.wake, 1.0 / tick_hz)
            for tip in tips.values():
                tip.listen(watch.on_frame)
        try:
            while root.status in (Status.INVALID, Status.RUNNING):
                pacer(1.0 / tick_hz)
                root.tick_once()
        finally:
            for tip in tips.values():
                tip.listen(None)
        time.sleep(0.02)
        crossed, targets = recorder.events()
        if observe is not None:
            observe(wake, crossed, targets)
        out[wake] += latencies(crossed, targets)
    return out


def percentiles(label: str, samples: list[float]) -> tuple[float, float]:
    ms = np.array(samples) * 1000
    p50, p90, p99 = np.percentile(ms, 50), np.percentile(ms, 90), np.percentile(ms, 99)
    print(f"{label}: {len(ms)} contacts, p50 {p50:.2f} ms, p90 {p90:.2f} ms, p99 {p99:.2f} ms, "
          f"max {ms.max():.2f} ms, {np.count_nonzero(ms > 5.0)} over 5 ms")
    return float(p50), float(p99)


def compare(tick_hz: float, trials: int, frame_hz: float, zenoh: bool, apart: bool = False, rounds: int = 5,
            serve_with: Sequence[str] = SERVE) -> None:
    """The fixed schedule (baseline) and the contact wake, locally and (``zenoh``) served, in one run:
    ``rounds`` rounds of each path in turn, each alternating the wake off and on trial by trial."""
    paths = [False, True] if zenoh else [False]
    samples: dict[tuple[bool, bool], list[float]] = {(w, z): [] for w in (False, True) for z in paths}
    per_round = max(1, round(trials / rounds))
    for _ in range(rounds):
        for served in paths:
            for wake, got in measure(tick_hz, per_round, zenoh=served, frame_hz=frame_hz, apart=apart,
                                      serve_with=serve_with).items():
                samples[wake, served] += got
    results: dict[tuple[bool, bool], tuple[float, float]] = {}
    for (wake, served), got in samples.items():
        where = "served over Zenoh on loopback" if served else "local serial ports"
        how = "contact wake" if wake else "fixed schedule (baseline)"
        emus = "emulators in their own process" if apart else "emulators in this process"
        results[wake, served] = percentiles(f"tick {tick_hz:g} Hz, frames {frame_hz:g} Hz, {emus}, {where}, {how}",
                                            got)
    for served in paths:
        old, new = results[False, served], results[True, served]
        print(f"{'zenoh' if served else 'local'}: contact wake / fixed schedule: p50 {new[0] / old[0]:.2f}x, "
              f"p99 {new[1] / old[1]:.2f}x; p99 {new[1]:.2f} ms (goal <= 5 ms: "
              f"{'met' if new[1] <= 5 else 'NOT met'})")
    if zenoh:
        for wake in (False, True):
            local, served = results[wake, False], results[wake, True]
            r50, r99 = served[0] / local[0], served[1] / local[1]
            print(f"zenoh / local, {'contact wake' if wake else 'fixed schedule'}: p50 {r50:.2f}x, p99 {r99:.2f}x "
                  f"(goal <= 1.2x: {'met' if max(r50, r99) <= 1.2 else 'NOT met'})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=30,
                        help="grasps per path and setting (three contacts each), in 5 rounds")
    parser.add_argument("--tick-hz", type=float, default=100.0, help="the tree's tick rate (default: the shipped 100)")
    parser.add_argument("--frame-hz", type=float, default=WTS_RATE_HZ,
                        help=f"WTS-FT frames per second (default: the shipped {WTS_RATE_HZ:g})")
    parser.add_argument("--zenoh", action="store_true",
                        help="also the fingertips served over Zenoh, as a ratio to the local path")
    parser.add_argument("--emulators-apart", action="store_true",
                        help="run the emulators in a process of their own (real devices are not threads "
                             "of the tree's process)")
    parser.add_argument("--switch-interval", type=float, default=None, metavar="S",
                        help="sys.setswitchinterval(S) in this process and in graspapp serve (CPython's "
                             "default 0.005 s)")
    parser.add_argument("--emulate-in", metavar="DIR", help=argparse.SUPPRESS)  # the child of --emulators-apart
    args = parser.parse_args()
    if args.emulate_in:
        emulate_in(args.emulate_in)
        return
    if args.switch_interval is not None:
        sys.setswitchinterval(args.switch_interval)
    compare(args.tick_hz, args.trials, args.frame_hz, args.zenoh, args.emulators_apart,
            serve_with=serve_command(args.switch_interval))


if __name__ == "__main__":
    main()
