"""Every fault reaches the safe stop: an exception from any device, observer or the safe stop's
own actions, a stalled motion, a stop requested by a signal (the CLI in a subprocess), and
device threads that die (Sawyer command stream, fingertip readers)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import termios
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.recording import Recorder, open_run, read_recording
from app.runner import Outcome, RunResult, run_task
from app.task_loader import load_task
from drivers import registry
from drivers.base import FINGERS
from drivers.stub import StubEvent, StubWorld, open_stub_rig
from drivers.stub.world import StubCamera
from tests.conftest import TASKS, top_view_of_a_box
from tests.waiting import wait_until
from trees.leaves.arm import SHAKE_MARGIN_FRACTION, SHAKE_MARGIN_S
from trees.state import GraspState

REPO = Path(__file__).resolve().parents[1]
SHORT_SHAKE = {"task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}
TICK_S = 0.01
# On the stub rig with SHORT_SHAKE: grasp from tick 18, lift from 208, shake 213..1115.
IN_GRASP, IN_SHAKE = 100, 400


class Spy:
    """An observer that keeps the run's state, to look at it after the run."""

    def __init__(self) -> None:
        self.state: GraspState | None = None
        self.ticks = 0

    def on_start(self, loaded, rig, compiled) -> None:  # noqa: ANN001 - RunObserver protocol
        self.state = compiled.state

    def on_tick(self, now_s: float, state: GraspState) -> None:
        self.ticks += 1

    def on_finish(self, result: RunResult) -> None:
        pass


def run(world: StubWorld, task: str = "can_850g.yaml", observers: tuple = (), camera=None,  # noqa: ANN001
        **overrides) -> tuple[RunResult, GraspState]:
    loaded = load_task(TASKS / task, overrides={**SHORT_SHAKE, **overrides})
    world.kind = loaded.document.task.fingertip
    spy = Spy()
    result = run_task(loaded, rig=open_stub_rig(world, camera=camera), observers=[*observers, spy])
    assert spy.state is not None
    return result, spy.state


def raising(tick: int, device: str, method: str, error: Exception) -> StubEvent:
    return StubEvent(tick, "raise", device=device, method=method, error=error)


def assert_safe_stopped(result: RunResult, state: GraspState, world: StubWorld, *named: str) -> None:
    assert result.outcome is Outcome.ABORTED and result.outcome.exit_code == 3
    assert state.safe_stopped and result.phases[-1]["name"] == "safe_stop"
    assert world.arm.stops >= 1
    assert "safe stop: arm stopped" in result.reason
    for text in named:
        assert text in result.reason, result.reason


# -- a plain exception from each kind of device -------------------------------------------------
def test_hand_position_read_raising_termios_error_ends_in_the_safe_stop() -> None:
    world = StubWorld(events=[raising(IN_GRASP, "hand", "positions", termios.error(5, "Input/output error"))])
    result, state = run(world)
    assert_safe_stopped(result, state, world, "close with Kp1 (hand): termios.error: (5, 'Input/output error')")
    assert "hand held" in result.reason
    assert np.array_equal(world.hand.commands[-1], state.targets)  # held where the controller left it


def test_arm_raising_mid_shake_ends_in_the_safe_stop() -> None:
    world = StubWorld(events=[raising(IN_SHAKE, "arm", "motion_state", RuntimeError("rosbridge reply garbled"))])
    result, state = run(world)
    assert_safe_stopped(result, state, world, "shake (arm): RuntimeError: rosbridge reply garbled")
    assert round(result.phases[-1]["start_s"] / TICK_S) == IN_SHAKE  # on the very tick


def test_arm_stop_raising_during_the_cancel_still_holds_the_hand() -> None:
    """A hand fault cancels the shake; the arm's stop() raises there and again in the safe stop."""
    world = StubWorld(events=[
        raising(IN_SHAKE, "arm", "stop", OSError("connection reset")),
        StubEvent(IN_SHAKE, "hand_fault", message="error bits: serial timeout"),
    ])
    result, state = run(world)
    assert result.outcome is Outcome.ABORTED and state.safe_stopped
    assert result.reason.startswith("hand: error bits: serial timeout - safe stop: ")
    assert "arm FAILED (OSError: connection reset), hand held" in result.reason
    assert "shake (arm), stopping: OSError: connection reset" in result.reason  # the cancel, reported too
    assert np.array_equal(world.hand.commands[-1], state.targets)


@pytest.mark.parametrize("finger", FINGERS)
@pytest.mark.parametrize("method", ["poll", "fault", "last_receive_time"])
def test_a_fingertip_raising_ends_in_the_safe_stop_naming_the_finger(finger: str, method: str) -> None:
    world = StubWorld(events=[raising(IN_GRASP, finger, method, OSError(19, "No such device"))])
    result, state = run(world)
    assert_safe_stopped(result, state, world, f"fingertip {finger} (biotac_sp): OSError: [Errno 19] No such device")


def test_the_camera_raising_ends_in_the_safe_stop() -> None:
    world = StubWorld(events=[raising(1, "camera", "capture", RuntimeError("frame didn't arrive within 5000"))])
    result, state = run(world, "cube_box.yaml", camera=StubCamera(top_view_of_a_box()))
    assert_safe_stopped(result, state, world, "detect object (camera): RuntimeError: frame didn't arrive")
    assert "hand not moved yet" in result.reason  # nothing to hold: the hand never had a target


@pytest.mark.parametrize("recording", [False, True])
def test_the_imu_raising_ends_in_the_safe_stop(tmp_path: Path, recording: bool) -> None:
    """The tree reads the IMU (device health), recording or not: a read that raises is a device
    fault, and the recorder keeps what it had."""
    world = StubWorld(events=[raising(IN_SHAKE, "imu", "read", RuntimeError("IMU node crashed"))])
    recorder = Recorder(tmp_path / "run")  # not strict: the product's behaviour
    result, state = run(world, observers=(recorder,) if recording else ())
    assert_safe_stopped(result, state, world, "imu: RuntimeError: IMU node crashed")
    assert IN_SHAKE <= round(result.phases[-1]["start_s"] / TICK_S) <= IN_SHAKE + 3
    if not recording:
        return
    assert read_recording(recorder.mcap_path).complete  # what was recorded before it is kept


def test_the_imu_fault_query_raising_ends_in_the_safe_stop() -> None:
    world = StubWorld(events=[raising(IN_SHAKE, "imu", "fault", ValueError("bad quaternion"))])
    result, state = run(world)
    assert_safe_stopped(result, state, world, "imu: asking for its faults raised ValueError: bad quaternion")


def test_the_hand_fault_query_raising_ends_in_the_safe_stop() -> None:
    world = StubWorld(events=[raising(IN_GRASP, "hand", "fault", KeyError("bits"))])
    result, state = run(world)
    assert_safe_stopped(result, state, world, "hand: asking for its faults raised KeyError: 'bits'")


def test_the_ground_truth_raising_ends_in_the_safe_stop() -> None:
    world = StubWorld(events=[raising(IN_SHAKE, "tracker", "read", FloatingPointError("mj_step diverged"))])
    result, state = run(world)
    assert_safe_stopped(result, state, world, "object tracker: FloatingPointError: mj_step diverged")


def test_the_rig_raising_while_moving_time_on_ends_in_the_safe_stop() -> None:
    world = StubWorld()
    loaded = load_task(TASKS / "can_850g.yaml", overrides=SHORT_SHAKE)
    rig = open_stub_rig(world)
    step = rig.advance_fn
    assert step is not None

    def advance(dt_s: float) -> None:
        if world.tick >= IN_SHAKE:
            raise RuntimeError("physics: mjWARN_BADQACC")
        step(dt_s)

    rig.advance_fn = advance
    spy = Spy()
    result = run_task(loaded, rig=rig, observers=[spy])
    assert spy.state is not None
    assert_safe_stopped(result, spy.state, world, "rig (stub): moving time on raised RuntimeError: physics")


# -- observers ----------------------------------------------------------------------------------
class Failing:
    def __init__(self, hook: str, at_tick: int = 50) -> None:
        self.hook, self.at_tick, self.calls = hook, at_tick, 0

    def on_start(self, loaded, rig, compiled) -> None:  # noqa: ANN001 - RunObserver protocol
        if self.hook == "on_start":
            raise RuntimeError("no terminal")

    def on_tick(self, now_s: float, state: GraspState) -> None:
        self.calls += 1
        if self.hook == "on_tick" and self.calls == self.at_tick:
            raise ValueError("cannot draw")

    def on_finish(self, result: RunResult) -> None:
        if self.hook == "on_finish":
            raise OSError("result.json: disk full")


def test_an_observer_raising_on_start_is_disabled_and_the_run_safe_stops_before_moving() -> None:
    world = StubWorld()
    observer = Failing("on_start")
    result, state = run(world, observers=(observer,))
    assert_safe_stopped(result, state, world, "observer Failing (on_start): RuntimeError: no terminal")
    assert observer.calls == 0 and result.ticks == 1
    assert world.arm.moves == []  # nothing moved


def test_an_observer_raising_on_tick_is_disabled_and_the_run_safe_stops() -> None:
    world = StubWorld()
    observer = Failing("on_tick", at_tick=IN_GRASP)
    result, state = run(world, observers=(observer,))
    assert_safe_stopped(result, state, world, "observer Failing (on_tick): ValueError: cannot draw; it is disabled")
    assert "also:" not in result.reason  # said once
    assert observer.calls == IN_GRASP  # never called again
    assert result.ticks == IN_GRASP + 1  # the next tick was the safe stop


def test_an_observer_raising_on_finish_does_not_lose_the_result() -> None:
    result, _ = run(StubWorld(), observers=(Failing("on_finish"),))
    assert result.outcome is Outcome.HELD


# -- timeouts -----------------------------------------------------------------------------------
def test_a_stalled_shake_times_out_after_its_duration_plus_the_margin() -> None:
    world = StubWorld(events=[StubEvent(IN_SHAKE, "arm_stall")])
    result, state = run(world)
    assert_safe_stopped(result, state, world, "shake: timed out after")
    shake = next(p for p in result.phases if p["name"] == "shake")
    duration = (1115 - 213) * TICK_S  # the stub arm ends the trajectory on time when not stalled
    expected = duration * (1 + SHAKE_MARGIN_FRACTION) + SHAKE_MARGIN_S
    assert result.phases[-1]["start_s"] - shake["start_s"] == pytest.approx(expected, abs=3 * TICK_S)
    assert result.sim_time_s < 60  # not the 300 s limit of the run


def test_the_run_time_limit_ends_in_the_safe_stop() -> None:
    from app.runner import RunOptions

    world = StubWorld(events=[StubEvent(2, "arm_stall")])  # the pick-up never arrives (its timeout is 30 s)
    loaded = load_task(TASKS / "can_850g.yaml", overrides=SHORT_SHAKE)
    spy = Spy()
    result = run_task(loaded, rig=open_stub_rig(world), observers=[spy], options=RunOptions(max_time_s=2.0))
    assert spy.state is not None
    assert_safe_stopped(result, spy.state, world, "time limit: the task did not finish in 2 s")
    assert result.sim_time_s == pytest.approx(2.0, abs=3 * TICK_S)


# -- the CLI ------------------------------------------------------------------------------------
@pytest.mark.parametrize("device, method, error, named", [
    ("hand", "positions", termios.error(5, "Input/output error"), "(hand): termios.error"),
    ("ring", "poll", OSError(5, "Input/output error"), "fingertip ring"),
    ("arm", "motion_state", RuntimeError("boom"), "(arm): RuntimeError: boom"),
])
def test_cli_exits_3_with_the_reason_on_a_device_exception(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    device: str, method: str, error: Exception, named: str,
) -> None:
    at = IN_SHAKE if device == "arm" else IN_GRASP
    monkeypatch.setitem(registry._FACTORIES, "sim", lambda spec: open_stub_rig(
        StubWorld(kind=spec.fingertip, events=[raising(at, device, method, error)])))
    code = main(["run", str(TASKS / "can_850g.yaml"), "--quiet", "--out", str(tmp_path / "run")])
    out = capsys.readouterr().out
    assert code == 3
    assert "outcome   ABORTED - " in out and named in out and "safe stop: arm stopped" in out
    assert open_run(tmp_path / "run").result()["outcome"] == "aborted"
    assert read_recording(tmp_path / "run" / "run.mcap").complete


def test_cli_json_stays_one_json_object_when_the_safe_stop_itself_fails(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture,
) -> None:
    """What the safe stop logs goes to stderr, never into --json's stdout."""
    import json

    events = [raising(IN_SHAKE, "arm", "stop", OSError("connection reset")),
              raising(IN_SHAKE, "arm", "motion_state", RuntimeError("boom"))]
    monkeypatch.setitem(registry._FACTORIES, "sim", lambda spec: open_stub_rig(
        StubWorld(kind=spec.fingertip, events=list(events))))
    code = main(["run", str(TASKS / "can_850g.yaml"), "--json", "--no-record"])
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert code == 3 and result["outcome"] == "aborted"
    assert "shake (arm): RuntimeError: boom - safe stop: arm FAILED (OSError: connection reset), hand held" \
        in result["reason"]
    assert "safe-stop: the arm failed: OSError: connection reset" in caplog.text  # logged, not printed


# -- signals on a real `graspapp run` -----------------------------------------------------------
class _Lines:
    """A child's stderr, read on a thread so the test can wait for a line with a deadline."""

    def __init__(self, stream) -> None:  # noqa: ANN001
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:  # noqa: ANN001
        for line in stream:
            self.lines.append(line)

    def has(self, text: str) -> bool:
        return any(text in line for line in self.lines)


@pytest.mark.parametrize("sig, reason", [
    (signal.SIGINT, "interrupted (Ctrl-C, SIGINT)"),
    (signal.SIGTERM, "terminated (SIGTERM)"),
])
def test_a_signal_runs_the_safe_stop_closes_the_recording_and_prints_the_summary(
    tmp_path: Path, sig: signal.Signals, reason: str,
) -> None:
    out_dir = tmp_path / "run"
    child = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "run", "tasks/can_850g.yaml", "--realtime", "--out", str(out_dir)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        err = _Lines(child.stderr)
        # Building the simulated world takes a while on a busy machine: a generous bound, not a timing.
        assert wait_until(lambda: err.has(" grasp ") or child.poll() is not None, timeout_s=240.0), err.lines
        assert child.poll() is None, "".join(err.lines)
        child.send_signal(sig)
        stdout, _ = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 3, "".join(err.lines)
    assert f"outcome   ABORTED - {reason} - safe stop: arm stopped, hand held" in stdout
    assert "safe_stop" in stdout  # the phase list of the summary
    result = open_run(out_dir).result()
    assert result is not None and result["outcome"] == "aborted" and result["reason"].startswith(reason)
    rec = read_recording(out_dir / "run.mcap")
    assert rec.complete and rec.problem is None
    assert rec.topic("/graspapp/phase")[-1][1].phase == "safe_stop"


# -- device threads that die --------------------------------------------------------------------
def _wait_for_fault(fault: Callable[[], str | None], timeout_s: float) -> str:
    assert wait_until(lambda: fault() is not None, timeout_s=timeout_s), "no fault reported"
    text = fault()
    assert text is not None
    return text


def test_a_dying_sawyer_command_stream_is_a_fault_naming_the_arm() -> None:
    pytest.importorskip("roslibpy")
    from drivers.base import MotionState
    from drivers.clock import WallClock
    from drivers.emulators.rosbridge_server import SAWYER_NEUTRAL, RosbridgeEmulator
    from drivers.hardware.sawyer import SawyerArm
    from tests.test_sawyer_driver import ARM

    with RosbridgeEmulator() as emu:
        arm = SawyerArm("127.0.0.1", emu.port, WallClock(), 100.0, ARM)
        try:
            assert arm.fault() is None

            def broken_publish(q: np.ndarray) -> None:
                raise RuntimeError("websocket closed under us")

            arm._publish_command = broken_publish  # type: ignore[method-assign]  # noqa: SLF001
            goal = np.array(SAWYER_NEUTRAL) + 0.2
            arm.move_to(goal, 0.5)
            # The emulator keeps the joint states fresh, so the fault can only come from the thread's
            # own report (the bound is for a loaded machine, not a timing claim).
            fault = _wait_for_fault(arm.fault, timeout_s=10.0)
            assert "Sawyer command stream" in fault and "RuntimeError: websocket closed under us" in fault
            assert arm.motion_state() is MotionState.FAILED and "died" in (arm.failure_reason or "")
        finally:
            arm.close()


def test_a_dying_biotac_reader_is_a_fault_naming_the_adapter_on_every_finger() -> None:
    from drivers.clock import WallClock
    from drivers.hardware.biotac import open_biotacs
    from tests.cheetah_mock import MockCheetah

    api = MockCheetah()
    tips = open_biotacs("/nonexistent/cheetah.so", {"thumb": 1, "index": 2, "ring": 4}, WallClock(), api=api)
    try:
        assert wait_until(lambda: all(t.last_receive_time() is not None for t in tips.values()), timeout_s=10.0)

        def broken_shift(handle: int, length: int) -> tuple[int, bytes]:
            raise MemoryError("adapter driver")

        api.ch_spi_batch_shift = broken_shift  # type: ignore[method-assign]
        for finger, tip in tips.items():
            fault = _wait_for_fault(tip.fault, timeout_s=10.0)
            assert "BioTac reader for Cheetah port" in fault and "MemoryError" in fault, finger
    finally:
        for tip in tips.values():
            tip.close()


def test_a_maestro_port_that_goes_away_while_discarding_a_short_reply_is_a_device_fault() -> None:
    """reset_input_buffer() on a vanished port raises termios.error, which is no OSError."""
    from drivers.errors import DeviceFault
    from drivers.hardware.maestro_link import MaestroLink

    link = MaestroLink("loop://")

    class Vanished:
        def write(self, data: bytes) -> int:
            return len(data)

        def read(self, n: int) -> bytes:
            return b""  # a short reply ...

        def reset_input_buffer(self) -> None:  # ... and the port is gone when it is discarded
            raise termios.error(5, "Input/output error")

        def close(self) -> None:
            pass

    link._serial = Vanished()  # type: ignore[assignment]  # noqa: SLF001
    with pytest.raises(DeviceFault, match="port lost .*Input/output error"):
        link.positions([10, 11])


# -- the signal handling of `graspapp run` ------------------------------------------------------
def test_the_first_signal_only_requests_the_stop_and_a_second_one_forces() -> None:
    from app.signals import stop_on_signals
    from trees.stop import StopRequest

    stop = StopRequest()
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)  # whatever launched the suite set
    with stop_on_signals(stop):
        signal.raise_signal(signal.SIGTERM)  # handled before raise_signal returns
        assert wait_until(lambda: stop.requested, timeout_s=10.0)
        assert stop.reason == "terminated (SIGTERM)"
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
            wait_until(lambda: False, timeout_s=10.0)  # the handler raises while this waits
    assert stop.reason == "terminated (SIGTERM)"  # the first reason stays
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
