"""``graspapp run --foxglove``: the recording's channels served live over the Foxglove SDK's WebSocket.

A client on loopback (tests/foxglove_client.py, the protocol the Foxglove app speaks) sees the
channels advertised with the recording's schemas and gets the very bytes the recorder writes;
a late subscriber gets the latched topics; a taken port, a missing SDK and --no-record are
refused with a clear message.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from app.cli import main
from app.recording import messages as m
from drivers.replay.format import fingertip_topic
from tests.child_process import Child
from tests.conftest import TASKS
from tests.waiting import wait_for

foxglove = pytest.importorskip("foxglove", reason="the [live] extra: pip install -e '.[live]'")
pytest.importorskip("websockets")

from app.recording.foxglove_live import INSTALL_HINT, FoxgloveLive, LiveServerError  # noqa: E402
from tests.foxglove_client import FoxgloveClient  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
RUN_DEADLINE_S = 180.0
"""A generous bound on the short run (about 5 s on an idle machine): a deadline, not a timing claim."""
WAIT_S = 120.0
"""--foxglove-wait: the run waits for the test's client, so the client sees it from its first tick."""


def _short_task(tmp_path: Path) -> Path:
    """The can task with one small oscillation (a run of about 20 s simulated)."""
    text = (TASKS / "can_850g.yaml").read_text()
    text = text.replace("  - library/", f"  - {TASKS}/library/")
    start, end = text.index("    oscillations:"), text.index("  success:")
    text = text[:start] + "    oscillations:\n      - {axis: horizontal, joint: right_j0, count: 1}\n" + text[end:]
    path = tmp_path / "short.yaml"
    path.write_text(text.replace("amplitude_deg: 10", "amplitude_deg: 2"))
    return path


def _recorded(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """The recording's messages per topic, read with mcap's own reader: (log time, bytes)."""
    out: dict[str, list[tuple[int, bytes]]] = {}
    with path.open("rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out


def test_a_live_run_advertises_the_recording_channels_and_sends_what_it_records(tmp_path) -> None:
    if not (TASKS / "library" / "sim.yaml").exists():
        pytest.skip("no simulation task library")
    pytest.importorskip("mujoco")
    out = tmp_path / "run"
    run = Child("run", str(_short_task(tmp_path)), "--foxglove", "--foxglove-port", "0",
               "--foxglove-wait", f"{WAIT_S:g}", "--out", str(out), "--quiet")
    try:
        line = run.wait_for_line("foxglove: serving the run live at ws://127.0.0.1:", RUN_DEADLINE_S)
        with FoxgloveClient(line.split(" at ", 1)[1].split()[0]) as client:
            _watch_the_run(client)
        assert run.proc.wait(RUN_DEADLINE_S) in (0, 1), run.seen  # held or not: the run ended by itself
    finally:
        run.stop()
    live = client.messages
    recorded = _recorded(out / "run.mcap")
    # The bytes the recorder wrote, at the same log times: a live message is one of the recording's.
    for topic, got in live.items():
        assert set(got) <= set(recorded[topic]), f"{topic}: a live message that is not in the recording"
    for topic in ("/tf", "/tf_static", "/graspapp/scene", "/graspapp/tree_xml", "/hand/joint_states",
                  "/graspapp/contact", "/behavior_tree_log", "/graspapp/phase", fingertip_topic("thumb")):
        assert live.get(topic), f"no live message on {topic} (live got {sorted(live)})"
    assert live["/graspapp/tree_xml"] == recorded["/graspapp/tree_xml"]
    decode = DecoderFactory().decoder_for("cdr", Schema(id=1, name=m.JOINT_STATE, encoding="ros2msg",
                                                        data=m.SCHEMAS[m.JOINT_STATE].encode()))
    joints = decode(live["/hand/joint_states"][-1][1])
    assert len(joints.name) == len(joints.position) == 6
    total_live, total = sum(map(len, live.values())), sum(map(len, recorded.values()))
    print(f"live client got {total_live} of the {total} recorded messages")


def _watch_the_run(client: FoxgloveClient) -> None:
    """Every channel advertised as the recording has it; subscribed to all, until the server closes."""
    assert client.poll_until(lambda: set(m.TOPICS) <= set(client.topics), RUN_DEADLINE_S), \
        f"advertised {sorted(client.topics)}, not every one of {sorted(m.TOPICS)}"
    assert client.server_info is not None and client.server_info["name"].startswith("graspapp")
    for topic, kind in m.TOPICS.items():  # the recording's schemas and encodings, as the MCAP has them
        channel = client.topics[topic]
        assert (channel["encoding"], channel["schemaEncoding"], channel["schemaName"]) == ("cdr", "ros2msg", kind)
        assert channel["schema"] == m.SCHEMAS[kind]
        assert channel["metadata"]["offered_qos_profiles"] == m.offered_qos_profiles(topic)
    client.subscribe()  # every channel; the run starts now (--foxglove-wait)
    assert client.poll_until(lambda: client.closed, RUN_DEADLINE_S), "the server did not close at the run's end"


class _Sink:
    """A live sink that keeps what it is handed, and on which tick (counted by ``Ticks``)."""

    def __init__(self) -> None:
        self.channels: dict[int, str] = {}
        self.messages: list[tuple[str, int, bytes]] = []
        self.tf_calls: list[int] = []  # the tick count at each hand-over that carried /tf
        self.ticks = 0

    def add_channels(self, channels) -> None:  # noqa: ANN001
        self.channels.update({channel_id: topic for channel_id, topic, _kind, _meta in channels})

    def publish(self, messages) -> None:  # noqa: ANN001
        got = [(self.channels[c], ns, bytes(data)) for c, ns, data in messages]
        self.messages += got
        if any(topic == "/tf" for topic, _, _ in got):
            self.tf_calls.append(self.ticks)

    def on_start(self, loaded, rig, compiled) -> None: ...  # noqa: ANN001

    def on_tick(self, now_s, state) -> None:  # noqa: ANN001
        self.ticks += 1

    def on_finish(self, result) -> None: ...  # noqa: ANN001


def test_the_recorder_hands_its_live_sink_every_message_it_writes(tmp_path) -> None:
    pytest.importorskip("mujoco")
    from app.recording import Recorder
    from app.runner import run_task
    from app.task_loader import load_task

    short = {"task.shake.amplitude_deg": 2.0,
             "task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}
    sink = _Sink()
    recorder = Recorder(tmp_path / "run", strict=True, live=sink, batch_ticks=10, pose_batch_ticks=10)
    result = run_task(load_task(TASKS / "can_850g.yaml", overrides=short), observers=[sink, recorder])
    recorded = _recorded(tmp_path / "run" / "run.mcap")
    written = sorted((topic, ns, data) for topic, got in recorded.items() for ns, data in got)
    assert sorted(sink.messages) == written  # every message, the same bytes and times, nothing more
    assert set(sink.channels.values()) == set(m.TOPICS)
    # /tf goes out with every batch of 10 ticks, not every 128: a live 3D view moves at 10 Hz.
    gaps = [b - a for a, b in zip(sink.tf_calls, sink.tf_calls[1:], strict=False)]
    assert result.ticks > 1000 and len(sink.tf_calls) > result.ticks / 20, (result.ticks, len(sink.tf_calls))
    assert max(gaps) <= 20, max(gaps)


def _served(wait_s: float = 0.0) -> FoxgloveLive:
    live = FoxgloveLive.start(port=0, wait_s=wait_s)
    kinds = {"/graspapp/tree_xml": m.STRING, "/hand/joint_states": m.JOINT_STATE}
    live.add_channels([(i + 1, topic, kind, {"offered_qos_profiles": m.offered_qos_profiles(topic)})
                       for i, (topic, kind) in enumerate(kinds.items())])
    return live


def test_a_late_subscriber_gets_the_latched_topics_only() -> None:
    live = _served()
    try:
        live.publish([(1, 10, b"tree"), (2, 11, bytearray(b"old joints"))])  # before anyone listens
        with FoxgloveClient(live.url) as client:
            assert client.poll_until(lambda: len(client.channels) == 2, 10.0)
            client.subscribe()
            assert client.poll_until(lambda: client.messages["/graspapp/tree_xml"], 10.0)
            # The latched message can come as the first subscription is in, before the second one is.
            wait_for(lambda: live.subscriptions == 2, what="both subscriptions at the server")
            live.publish([(2, 12, bytearray(b"new joints"))])  # the recorder's fast paths give bytearrays
            assert client.poll_until(lambda: client.messages["/hand/joint_states"], 10.0)
        assert client.messages["/graspapp/tree_xml"] == [(10, b"tree")]  # transient local: kept and resent
        assert client.messages["/hand/joint_states"] == [(12, b"new joints")]  # volatile: only from now on
        assert live.error is None and live.published == 3
    finally:
        live.close()
        live.close()  # twice: safe


class _FakeSdk:
    """The SDK as far as ``FoxgloveLive`` uses it: channels whose ``log`` delivers to the
    subscribed clients (``sink_id`` None) or to one; the server's subscription set and its
    listener call are two steps, as in the SDK, so a test can publish between them."""

    def __init__(self) -> None:
        self.subscribed: set[tuple[int, int]] = set()  # (client id, SDK channel id)
        self.delivered: list[tuple[int, int, bytes, int]] = []  # (client, SDK channel, data, ns)
        self.Schema = lambda **kw: kw
        sdk = self

        class Channel:
            count = 0

            def __init__(self, topic, **kw) -> None:  # noqa: ANN001, ANN003
                Channel.count += 1
                self._id = Channel.count
                self.base = self

            def id(self) -> int:
                return self._id

            def log(self, data: bytes, ns: int, sink_id: int | None) -> None:
                for client, channel in sorted(sdk.subscribed):
                    if channel == self._id and sink_id in (None, client):
                        sdk.delivered.append((client, channel, data, ns))

        self.Channel = Channel


@pytest.mark.parametrize("order", ["subscribed, published, told", "published, subscribed, told",
                                   "subscribed, told, published"])
def test_a_client_gets_a_latched_message_once_whenever_it_subscribes(order) -> None:
    """CI once saw the tree's XML twice: published while a client's subscription was in the
    server but before the listener was told of it (the broadcast and the resend both reached it)."""
    sdk = _FakeSdk()
    live = FoxgloveLive(context=None, foxglove=sdk, host="127.0.0.1")
    live.add_channels([(7, "/graspapp/tree_xml", m.STRING, {})])
    client = type("Client", (), {"id": 3})()
    channel = type("ChannelView", (), {"id": 1})()
    from app.recording.foxglove_live import _Listener
    listener = _Listener(live)
    steps = {"subscribed": lambda: sdk.subscribed.add((3, 1)),
             "published": lambda: live.publish([(7, 42, bytearray(b"<root/>"))]),
             "told": lambda: listener.on_subscribe(client, channel)}
    for step in order.split(", "):
        steps[step]()
    assert sdk.delivered == [(3, 1, b"<root/>", 42)]
    listener.on_unsubscribe(client, channel)
    sdk.subscribed.clear()
    live.publish([(7, 43, b"<root2/>")])  # nobody subscribed: kept, sent to no one
    assert sdk.delivered == [(3, 1, b"<root/>", 42)] and live.error is None


_COUNTING_CLIENT = """
import subprocess
import sys
from tests.foxglove_client import FoxgloveClient
with FoxgloveClient(sys.argv[1]) as client:
    assert client.poll_until(lambda: len(client.channels) == int(sys.argv[2]), 30)
    client.subscribe()
    client.poll_until(lambda: client.closed, 60)
print(sum(map(len, client.messages.values())))
"""
"""A client in its own process (in this one the loss at the stop did not show): how many it got."""


def test_a_subscribed_client_gets_the_last_messages_before_the_stop() -> None:
    live = _served()
    try:
        reader = subprocess.Popen([sys.executable, "-c", _COUNTING_CLIENT, live.url, "2"], cwd=REPO,
                                  stdout=subprocess.PIPE, text=True)
        wait_for(lambda: live.subscriptions == 2, 30.0, "the client's subscriptions")
        live.publish([(1 + k % 2, k, bytes(1000)) for k in range(1000)])  # under the backlog of 1024
        live.close()  # at once, as at the end of a run
        out, _ = reader.communicate(timeout=60)
        assert out.strip() == "1000"
        wait_for(lambda: live.subscriptions == 0, what="the stop ending the subscriptions")
    finally:
        live.close()


def test_waiting_for_a_client_ends_at_its_deadline_or_on_a_stop() -> None:
    from trees.stop import StopRequest

    stop = StopRequest()
    live = FoxgloveLive.start(port=0, stop=stop)
    try:
        assert live.wait_for_client(0.2) is False
        stop.request("test")
        t0 = time.monotonic()
        assert live.wait_for_client(60.0) is False
        assert time.monotonic() - t0 < 30.0  # returned on the stop, long before its deadline
    finally:
        live.close()


def test_a_taken_port_is_a_clear_error(tmp_path, capsys) -> None:
    taken = FoxgloveLive.start(port=0)
    try:
        code = main(["run", str(TASKS / "can_850g.yaml"), "--foxglove", "--foxglove-port", str(taken.port),
                     "--out", str(tmp_path / "run")])
    finally:
        taken.close()
    err = capsys.readouterr().err
    assert code == 2
    assert f"port {taken.port} on 127.0.0.1 is in use" in err and "--foxglove-port" in err
    assert "Traceback" not in err
    assert not (tmp_path / "run" / "run.mcap").exists()  # refused before the run


def test_foxglove_needs_a_recording(capsys) -> None:
    assert main(["run", str(TASKS / "can_850g.yaml"), "--foxglove", "--no-record"]) == 2
    assert "--foxglove serves what the recorder writes" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["-1", "65536", "http"])
def test_a_bad_port_is_a_usage_error(value, capsys) -> None:
    with pytest.raises(SystemExit) as done:
        main(["run", str(TASKS / "can_850g.yaml"), "--foxglove", "--foxglove-port", value])
    assert done.value.code == 2
    assert "is not a port number" in capsys.readouterr().err


def test_without_the_sdk_it_says_how_to_install_it(monkeypatch, tmp_path, capsys) -> None:
    monkeypatch.setitem(sys.modules, "foxglove", None)  # import foxglove now raises ImportError
    with pytest.raises(LiveServerError, match="not installed") as err:
        FoxgloveLive.start(port=0)
    assert INSTALL_HINT in str(err.value)
    assert main(["run", str(TASKS / "can_850g.yaml"), "--foxglove", "--out", str(tmp_path / "run")]) == 2
    said = capsys.readouterr().err
    assert "graspapp run: --foxglove: the Foxglove SDK (foxglove-sdk) is not installed" in said
    assert INSTALL_HINT in said and "Traceback" not in said


def test_a_client_that_does_not_read_does_not_hold_up_publishing_or_the_stop() -> None:
    live = _served()
    try:
        with FoxgloveClient(live.url) as client:
            assert client.poll_until(lambda: len(client.channels) == 2, 10.0)
            client.subscribe()
            assert client.poll_until(lambda: live._first_subscription.is_set(), 10.0)
            payload = bytes(64 * 1024)
            live.publish([(2, ns, payload) for ns in range(5000)])  # 320 MB the client never reads
            assert live.error is None and live.published == 5000
            t0 = time.monotonic()
            live.close()
            assert time.monotonic() - t0 < 30.0, "stopping the server hung on a client that does not read"
    finally:
        live.close()


def test_ctrl_c_while_waiting_for_a_client_ends_the_wait_and_the_run(tmp_path) -> None:
    pytest.importorskip("mujoco")
    import signal

    run = Child("run", str(_short_task(tmp_path)), "--foxglove", "--foxglove-port", "0",
                "--foxglove-wait", "600", "--out", str(tmp_path / "run"), "--quiet")
    try:
        run.wait_for_line("foxglove: waiting for a client to subscribe at ws://127.0.0.1:", RUN_DEADLINE_S)
        run.proc.send_signal(signal.SIGINT)
        assert run.proc.wait(RUN_DEADLINE_S) == 3  # the safe stop's exit, long before the wait's 600 s
        run.wait_for_line("outcome   ABORTED", 10.0)
    finally:
        run.stop()
    assert (tmp_path / "run" / "result.json").exists()
