"""Where the frame-to-command latency goes, hop by hop: ``bench/bench_latency.py``'s grasps, instrumented.

    python bench/trace_latency.py [--trials 10] [--emulators-apart] [--switch-interval S]

Runs the contact-wake grasps of ``bench_latency`` (local serial ports, then served over Zenoh by
``graspapp serve`` in another process) with stamps at every hop of the contact frame's way, in
every process: CLOCK_MONOTONIC (``time.monotonic_ns``) is one clock for the whole machine, so
stamps taken in different processes compare directly. The stamps are patched in here, around the
product's functions (the serve process is started through this file, ``--serve-traced``): the
product code carries no instrumentation. Each patch costs a few µs on its hop.

Hops of the crossing frame (the first frame of a grasp with ψ cells at ζ or more):

- ``emulator``: the WTS-FT emulator computes it (bench_latency's crossing time) and writes it to the pty;
- served only: ``serve read`` (the serve process's reader has the bytes, ``WtsFingertip._accept``
  entered), ``serve parsed`` (the frame decoded), ``encoded`` (CDR), ``put`` (``Publisher.put``
  called; how long the call takes is shown apart: the sample may reach the workstation before it returns);
- ``received``: the workstation has it: the serial reader's bytes (local), the subscriber callback
  entered (Zenoh);
- ``watch``: the contact watch is called with the queued frame (local: after the parse; Zenoh: after
  the CDR decode and the queue); ``wake``: the watch calls ``TickPacer.wake``;
- ``tick``: the pacer returns (the tick that holds the finger starts); ``read hand`` and
  ``hand read``: the controller's ``positions()`` (a Maestro round trip); ``command``: ``set_targets``
  called; ``maestro``: the Maestro emulator received the holding command (bench_latency's end).

``--switch-interval S`` sets ``sys.setswitchinterval`` in the bench and in the serve process
(CPython's default 0.005 s): how long a thread that wants the GIL waits before it asks the holder
to drop it.
"""

from __future__ import annotations

import argparse
import atexit
import json
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import bench_latency as bl  # noqa: E402

from drivers.hardware import wts_protocol as wp  # noqa: E402
from drivers.hardware.wts_ft import WtsFingertip  # noqa: E402

ns = time.monotonic_ns


class Stamps:
    """Stamps of one process: each crossing frame's hops, and (workstation) every tick and hand call."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.local = threading.local()
        """The hop stamps of the frame being handled on this thread (reader, Zenoh callback)."""
        self.above = {f: False for f in bl.FINGERS}
        self.crossings: list[dict[str, Any]] = []
        self.calls: dict[str, list[tuple[int, int]]] = {"tick": [], "positions": [], "set_targets": []}

    def mark(self, hop: str) -> None:
        setattr(self.local, hop, ns())

    def crossing(self, finger: str, values: np.ndarray, **hops: int) -> None:
        """Keep ``hops`` (and this thread's marks) if ``values`` is ``finger``'s first frame above ζ."""
        above = np.count_nonzero(np.asarray(values) >= bl.ZETA * bl.FULL_SCALE) >= bl.PSI
        with self.lock:
            first = above and not self.above[finger]
            self.above[finger] = above
            if first:
                self.crossings.append({"finger": finger, **vars(self.local), **hops})

    def timed(self, kind: str, fn: Callable) -> Callable:  # noqa: ANN001
        calls = self.calls[kind]

        def wrapper(*a: Any, **kw: Any) -> Any:
            t0 = ns()
            try:
                return fn(*a, **kw)
            finally:
                calls.append((t0, ns()))

        return wrapper


def _patch_reader(st: Stamps) -> None:
    """The WTS-FT serial reader (both processes): bytes in, frame decoded."""
    accept, decode = WtsFingertip._accept, wp.decode_frame  # noqa: SLF001

    def _accept(self: WtsFingertip, data: bytes, want: int = wp.CMD_FRAME) -> int:
        st.local.__dict__.clear()
        st.mark("read")
        return accept(self, data, want)

    def decode_frame(packet: wp.Packet) -> Any:
        out = decode(packet)
        st.mark("parsed")
        return out

    WtsFingertip._accept = _accept  # noqa: SLF001
    wp.decode_frame = decode_frame


def _patch_zenoh_config(options: list[list[str]]) -> None:
    """Every peer session opened with ``options`` (JSON5 key, value) inserted too (to try Zenoh's settings)."""
    import app.serving as serving
    import drivers.zenoh.session as session

    peer_config = session.peer_config

    def with_options(**kw: Any) -> Any:
        conf = peer_config(**kw)
        for key, value in options:
            conf.insert_json5(key, value)
        return conf

    session.peer_config = serving.peer_config = with_options


def install_serve(out_dir: str, switch_interval: float | None, options: list[list[str]]) -> None:
    """The serve process's stamps, written to ``out_dir`` at exit."""
    import app.serving as serving

    if switch_interval:
        sys.setswitchinterval(switch_interval)
    _patch_zenoh_config(options)
    st = Stamps()
    _patch_reader(st)
    encode, pack_attachment, publisher = serving.encode_fingertip_frame, serving.pack_attachment, serving._publisher  # noqa: SLF001

    def timed_encoder(*a: Any) -> bytes:
        out = encode(*a)
        st.mark("encoded")
        return out

    def marked_attachment(*a: Any) -> bytes:
        out = pack_attachment(*a)
        st.mark("put")
        return out

    def traced_publisher(tip: Any, gid: bytes, origin_ns: int) -> Callable:
        publish = publisher(tip, gid, origin_ns)

        def traced(frame: Any) -> None:
            st.mark("publish")
            publish(frame)
            st.crossing(frame.finger, frame.values, put_returned=ns())

        return traced

    serving.encode_fingertip_frame, serving.pack_attachment, serving._publisher = (  # noqa: SLF001
        timed_encoder,
        marked_attachment,
        traced_publisher,
    )
    atexit.register(lambda: Path(out_dir, f"serve-{os.getpid()}.json").write_text(json.dumps(st.crossings)))


def install_workstation(st: Stamps, direct: bool = False) -> None:
    from app.contact_wake import ContactWake
    from drivers.hardware.ar10 import Ar10Hand
    from drivers.hardware.rig import TickPacer
    from drivers.zenoh.fingertip import ZenohFingertip

    _patch_reader(st)
    if direct:  # subscriber callbacks on the network thread, not handed to a Python thread (the default)
        import zenoh

        from drivers.zenoh.session import RemoteDevice

        open_device = RemoteDevice._open  # noqa: SLF001

        def _open(self: RemoteDevice, *a: Any) -> None:  # the last of ``a`` is on_sample, when given
            if len(a) == 7 and a[-1] is not None:
                a = (*a[:-1], zenoh.handlers.Callback(a[-1], indirect=False))
            open_device(self, *a)

        RemoteDevice._open = _open  # noqa: SLF001
    on_sample, on_frame, wake = ZenohFingertip._on_sample, ContactWake.on_frame, TickPacer.wake  # noqa: SLF001

    def _on_sample(self: ZenohFingertip, sample: Any) -> None:
        st.local.__dict__.clear()
        st.mark("read")
        on_sample(self, sample)

    def traced_on_frame(self: ContactWake, frame: Any) -> None:
        st.mark("watch")
        on_frame(self, frame)
        st.crossing(frame.finger, frame.values)

    def marked_wake(self: TickPacer) -> None:
        st.mark("wake")
        wake(self)

    ZenohFingertip._on_sample = _on_sample  # noqa: SLF001
    ContactWake.on_frame, TickPacer.wake = traced_on_frame, marked_wake
    TickPacer.__call__ = st.timed("tick", TickPacer.__call__)
    Ar10Hand.positions = st.timed("positions", Ar10Hand.positions)
    Ar10Hand.set_targets = st.timed("set_targets", Ar10Hand.set_targets)


HOPS_SERVED = ["emulator", "serve read", "serve parsed", "encoded", "put"]
HOPS_TREE = ["received", "parsed", "watch", "wake", "tick", "read hand", "hand read", "command", "maestro"]


def _last_before(calls: list[tuple[int, int]], t: int, end: bool = False) -> tuple[int, int] | None:
    """The last call that started (``end``: ended) at or before ``t``."""
    best = None
    for call in calls:
        if call[1 if end else 0] <= t:
            best = call
    return best


def _first_after(items: list[dict[str, Any]], finger: str, key: str, t: int, limit_ns: int) -> dict[str, Any] | None:
    for item in items:
        if item["finger"] == finger and key in item and t <= item[key] <= t + limit_ns:
            return item
    return None


def chains(
    trials: list[tuple[dict[str, float], dict[str, float]]], st: Stamps, served: list[dict[str, Any]], zenoh: bool
) -> list[dict[str, int]]:
    """Each contact's stamps, hop by hop, from the emulator's crossing to the Maestro's hold."""
    out = []
    for crossed, held in trials:
        for finger, t_cross_s in crossed.items():
            if finger not in held:
                continue
            t0, t_end = round(t_cross_s * 1e9), round(held[finger] * 1e9)
            chain = {"emulator": t0}
            if zenoh:
                hop = _first_after(served, finger, "read", t0, 100_000_000)
                if hop is None:
                    continue
                chain |= {
                    "serve read": hop["read"],
                    "serve parsed": hop.get("parsed"),
                    "encoded": hop.get("encoded"),
                    "put": hop.get("put"),
                    "put returned": hop["put_returned"],
                }
            mine = _first_after(st.crossings, finger, "read", t0, t_end - t0)
            command = _last_before(st.calls["set_targets"], t_end)
            if mine is None or command is None:
                continue
            hand = _last_before(st.calls["positions"], command[0])
            tick = _last_before(st.calls["tick"], hand[0] if hand else command[0], end=True)
            chain |= {
                "received": mine["read"],
                "parsed": mine.get("parsed"),
                "watch": mine.get("watch"),
                "wake": mine.get("wake"),
                "tick": tick[1] if tick else None,
                "read hand": hand[0] if hand else None,
                "hand read": hand[1] if hand else None,
                "command": command[0],
                "maestro": t_end,
            }
            out.append(chain)
    return out


def table(label: str, got: list[dict[str, int]]) -> None:
    hops = [h for h in HOPS_SERVED + HOPS_TREE if any(c.get(h) is not None for c in got)]
    print(f"\n{label}: {len(got)} contacts; hop: median / p90 ms (n)")
    for a, b in zip(hops, hops[1:], strict=False):
        d = np.array([(c[b] - c[a]) / 1e6 for c in got if c.get(a) is not None and c.get(b) is not None])
        if d.size:
            print(
                f"  {a:>13} -> {b:<13} {np.median(d):7.3f} / {np.percentile(d, 90):7.3f}  ({d.size}; "
                f"{np.count_nonzero(d < 0)} negative)"
            )
    put = np.array([(c["put returned"] - c["put"]) / 1e6 for c in got if c.get("put") is not None])
    if put.size:
        print(f"  {'(put call':>13} -> returned)    {np.median(put):7.3f} / {np.percentile(put, 90):7.3f}")
    total = np.array([(c["maestro"] - c["emulator"]) / 1e6 for c in got])
    print(
        f"  {'total':>13}                 {np.median(total):7.3f} / {np.percentile(total, 90):7.3f}  "
        f"p99 {np.percentile(total, 99):.3f}"
    )


def trace(
    trials: int,
    apart: bool,
    switch_interval: float | None,
    options: list[list[str]],
    direct: bool = False,
    tick_hz: float = 100.0,
) -> None:
    if switch_interval:
        sys.setswitchinterval(switch_interval)
    _patch_zenoh_config(options)
    st = Stamps()
    install_workstation(st, direct)
    with tempfile.TemporaryDirectory() as out_dir:
        serve_with = [
            __file__,
            "--serve-traced",
            out_dir,
            "--switch-interval",
            str(switch_interval or 0),
            "--zenoh-options",
            json.dumps(options),
            "--",
        ]
        for zenoh in (False, True):
            seen: list[tuple[dict[str, float], dict[str, float]]] = []

            def observe(wake: bool, crossed: dict[str, float], targets: list, seen: list = seen) -> None:
                if wake:
                    seen.append((crossed, bl.hold_times(crossed, targets)))

            bl.measure(tick_hz, trials, zenoh=zenoh, apart=apart, serve_with=serve_with, observe=observe)
            served = [c for f in Path(out_dir).glob("serve-*.json") for c in json.loads(f.read_text())]
            table("served over Zenoh" if zenoh else "local serial ports", chains(seen, st, served, zenoh))
            with st.lock:
                st.crossings.clear()
                st.above = dict.fromkeys(st.above, False)
            for calls in st.calls.values():
                calls.clear()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=10, help="grasps with the wake per path (three contacts each)")
    parser.add_argument("--emulators-apart", action="store_true", help="the emulators in a process of their own")
    parser.add_argument("--switch-interval", type=float, default=None, help="sys.setswitchinterval in every process")
    parser.add_argument(
        "--zenoh-options",
        type=json.loads,
        default=[],
        help="JSON list of [key, json5 value] added to every Zenoh session, e.g. "
        '\'[["transport/unicast/lowlatency", "true"]]\'',
    )
    parser.add_argument(
        "--direct",
        action="store_true",
        help="the workstation's subscriber callbacks on Zenoh's network thread "
        "(zenoh.handlers.Callback(..., indirect=False)), not on zenoh-python's Python thread",
    )
    parser.add_argument("--serve-traced", metavar="DIR", help=argparse.SUPPRESS)  # the serve process, traced
    args, rest = parser.parse_known_args()
    if args.serve_traced:
        install_serve(args.serve_traced, args.switch_interval, args.zenoh_options)
        from app.cli import main as cli_main

        sys.exit(cli_main(rest[1:] if rest[:1] == ["--"] else rest))
    trace(args.trials, args.emulators_apart, args.switch_interval, args.zenoh_options, args.direct)


if __name__ == "__main__":
    main()
