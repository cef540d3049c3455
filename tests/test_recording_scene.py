"""The Foxglove-ready parts of a recording: the bodies on /tf (and the joints they come back to),
the scene from the MuJoCo geoms, the tree as BT.CPP XML and nav2 BehaviorTreeLog, QoS metadata;
every topic read back by mcap_ros2 and by rosbags (an independent reader and CDR decoder)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from app.recording import Recorder, read_recording
from app.recording import messages as m
from app.recording.cdr import compile_encoder
from app.recording.recorder import _preorder
from app.recording.scene import RESOLUTION, JointsFromTf, PoseBatcher, TfEncoder, relative_poses, scene_update
from app.recording.tree_xml import BT_STATUS, tree_xml
from app.runner import run_task
from app.task_loader import load_task

mujoco = pytest.importorskip("mujoco")

REPO = Path(__file__).resolve().parents[1]
SHORT = {"task.shake.amplitude_deg": 2.0,
         "task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}
ARM = """
<mujoco><worldbody>
  <geom name="floor" type="plane" size="1 1 .1" rgba=".5 .5 .5 1"/>
  <body name="base" pos="0 0 .1"><geom type="box" size=".1 .1 .05"/>
    <body name="link" pos=".1 0 .2" quat=".92 .38 0 0"><joint name="j1" type="hinge" axis="0 1 0" pos="0 0 -.05"/>
      <geom type="capsule" fromto="0 0 0 0 0 .2" size=".03"/>
      <body name="tip" pos="0 0 .25"><joint name="s1" type="slide" axis="0 0 1"/><geom type="sphere" size=".02"/></body>
    </body>
  </body>
  <body name="ball" pos=".4 0 .5"><freejoint/><geom type="sphere" size=".05" rgba="0 0 1 1"/></body>
</worldbody></mujoco>"""


def _decoder(kind: str):
    return DecoderFactory().decoder_for("cdr", Schema(id=1, name=kind, encoding="ros2msg",
                                                      data=m.SCHEMAS[kind].encode()))


def _messages(batcher: PoseBatcher, stamps: list[int], final: bool = False) -> list[tuple[int, bytes]]:
    """(log time ns, CDR bytes) of the /tf messages ``batcher.records`` makes of these ticks."""
    block = batcher.records(stamps, 0, final)
    return [] if block is None else [(t, data) for _, t, data in block.messages()]


def _world(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(xpos, xquat) for ``qpos`` by MuJoCo's forward kinematics."""
    kin = mujoco.MjData(model)
    kin.qpos[:] = qpos
    mujoco.mj_kinematics(model, kin)
    return kin.xpos, kin.xquat


@pytest.fixture(scope="module")
def arm() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(ARM)


def _world_from_relative(rel: np.ndarray, parent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Compose the relative poses down the chain (MuJoCo's own functions), back to world poses."""
    n = len(parent)
    pos, quat = np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1))
    for b in range(1, n):
        p = int(parent[b])
        q_rel = np.array([rel[b, 6], *rel[b, 3:6]])
        rotated = np.zeros(3)
        mujoco.mju_rotVecQuat(rotated, rel[b, :3], quat[p])
        pos[b] = pos[p] + rotated
        mujoco.mju_mulQuat(quat[b], quat[p], q_rel)
    return pos, quat


def test_relative_poses_compose_back_to_mujocos_world_poses(arm: mujoco.MjModel) -> None:
    d = mujoco.MjData(arm)
    d.qpos[:] = [0.7, 0.03, 0.4, 0.1, 0.6, 0.9, 0.1, 0.3, 0.2]
    mujoco.mj_normalizeQuat(arm, d.qpos)
    mujoco.mj_kinematics(arm, d)
    rel = relative_poses(d.xpos[None], d.xquat[None], arm.body_parentid)[0]
    pos, quat = _world_from_relative(rel, arm.body_parentid)
    assert np.abs(pos - d.xpos).max() < 1e-12
    # q and -q are the same rotation
    assert np.minimum(np.abs(quat - d.xquat).max(axis=1), np.abs(quat + d.xquat).max(axis=1)).max() < 1e-12


def test_tf_encoder_bytes_equal_the_checking_encoder() -> None:
    frames = [("world", "a"), ("a", "link_b"), ("link_b", "c3"), ("world", "object")]
    rng = np.random.default_rng(3)
    encode = compile_encoder(m.TF_MESSAGE, m.SCHEMAS[m.TF_MESSAGE])
    for index in ([0], [1, 3], [3, 2, 1, 0], [2]):
        poses = rng.normal(size=(len(index), 7))
        expected = encode({"transforms": [
            {"header": {"stamp": {"sec": 17, "nanosec": 5}, "frame_id": frames[i][0]}, "child_frame_id": frames[i][1],
             "transform": {"translation": {"x": p[0], "y": p[1], "z": p[2]},
                           "rotation": {"x": p[3], "y": p[4], "z": p[5], "w": p[6]}}}
            for i, p in zip(index, poses, strict=True)]})
        assert TfEncoder(frames).encode(17, 5, index, poses) == expected


def test_pose_batcher_writes_what_moved_and_decodes(arm: mujoco.MjModel) -> None:
    batcher = PoseBatcher(arm)
    d = mujoco.MjData(arm)
    mujoco.mj_forward(arm, d)
    ticks = []
    for k in range(150):
        q = d.qpos.copy()
        if k >= 50:
            q[0] = 0.01 * (k - 50)  # the hinge turns from tick 50 on
        q[1] = 0.3 * RESOLUTION * k  # the slide creeps, less than one RESOLUTION a tick
        ticks.append((1_000_000_000 * 100 + 10_000_000 * k, q))
    out = []
    for lo, hi in ((0, 70), (70, 150)):
        for _, q in ticks[lo:hi]:
            batcher.capture(q)
        out += _messages(batcher, [t for t, _ in ticks[lo:hi]], final=hi == 150)
    tf = _decoder(m.TF_MESSAGE)
    tfs = [(ns, tf(data)) for ns, data in out]
    names = {b: mujoco.mj_id2name(arm, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(arm.nbody)}
    link = [ns for ns, msg in tfs if "link" in {t.child_frame_id for t in msg.transforms}]
    # the first tick, then every tick the hinge turned
    assert link == [ticks[0][0]] + [t for t, _ in ticks[51:]]
    # the free body leads every message (it fixes the layout of the others)
    assert all(msg.transforms[0].child_frame_id == "ball" for _, msg in tfs)
    # the creeping slide: written whenever it crossed a RESOLUTION step, about every 3.3 ticks
    tip = [ns for ns, msg in tfs if "tip" in {t.child_frame_id for t in msg.transforms}]
    assert 150 * 0.3 - 3 <= len(tip) <= 150 * 0.3 + 3
    # the values are the exact relative poses of that tick
    expected = batcher.poses(*_world(arm, ticks[120][1]))  # MuJoCo's kinematics, then relative
    msg = dict(tfs)[ticks[120][0]]
    for t in msg.transforms:
        body = [b for b, n in names.items() if n == t.child_frame_id][0]
        assert t.header.frame_id == names[int(arm.body_parentid[body])]
        got = [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
               t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w]
        assert np.abs(np.array(got) - expected[body]).max() < 1e-12, t.child_frame_id


def test_joints_come_back_from_the_poses(arm: mujoco.MjModel) -> None:
    """Hinge angle, slide travel and the free body's pose, from /tf as decoded."""
    batcher, joints = PoseBatcher(arm), JointsFromTf(arm)
    rng = np.random.default_rng(7)
    tf = _decoder(m.TF_MESSAGE)
    for _ in range(5):
        q = np.concatenate([rng.uniform(-3, 3, 1), rng.uniform(-0.1, 0.1, 1), rng.normal(size=3),
                            rng.normal(size=4)])
        mujoco.mj_normalizeQuat(arm, q)
        batcher._last = None  # a fresh start: every body written
        batcher.capture(q)
        [(_, data)] = _messages(batcher, [0], final=True)
        back = np.zeros(arm.nq)
        for t in tf(data).transforms:
            r = t.transform
            joints.apply(back, t.child_frame_id, np.array([r.translation.x, r.translation.y, r.translation.z,
                                                           r.rotation.x, r.rotation.y, r.rotation.z, r.rotation.w]))
        assert np.abs(back[:2] - q[:2]).max() < 1e-9 and np.abs(back[2:5] - q[2:5]).max() < 1e-12
        assert min(np.abs(back[5:] - q[5:]).max(), np.abs(back[5:] + q[5:]).max()) < 1e-12


def test_scene_draws_every_visible_geom(arm: mujoco.MjModel) -> None:
    update = _decoder(m.SCENE_UPDATE)(compile_encoder(m.SCENE_UPDATE, m.SCHEMAS[m.SCENE_UPDATE])(
        scene_update(arm, 5, 0)))
    by_frame = {e.frame_id: e for e in update.entities}
    assert set(by_frame) == {"world", "base", "link", "tip", "ball"}
    assert all(e.frame_locked for e in update.entities)
    assert len(by_frame["base"].cubes) == 1 and by_frame["base"].cubes[0].size.x == pytest.approx(0.2)
    assert len(by_frame["link"].cylinders) == 1 and len(by_frame["link"].spheres) == 2  # a capsule
    assert by_frame["ball"].spheres[0].size.z == pytest.approx(0.1) and by_frame["ball"].spheres[0].color.b == 1.0


# -- a recorded simulated run ------------------------------------------------------------------

@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory):
    loaded = load_task(REPO / "tasks/can_850g.yaml", overrides=SHORT)
    out = tmp_path_factory.mktemp("run")
    recorder = Recorder(out, strict=True)
    nodes: list = []

    class Tree:  # keeps the tree, to check the XML against it
        def on_start(self, loaded, rig, compiled) -> None:  # noqa: ANN001
            nodes.extend(_preorder(compiled.root))
            self.root = compiled.root

        def on_tick(self, now_s, state) -> None: ...  # noqa: ANN001
        def on_finish(self, result) -> None: ...  # noqa: ANN001

    tree = Tree()
    result = run_task(loaded, observers=[recorder, tree])
    recorder.close()
    return out, result, tree.root, nodes


def test_every_topic_decodes_with_mcap_ros2_and_rosbags(recorded) -> None:
    rosbags_mcap = pytest.importorskip("rosbags.rosbag2.storage_mcap")
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    out, result, _, _ = recorded
    rec = read_recording(out / "run.mcap")  # mcap_ros2's decoder
    for topic in ("/tf", "/tf_static", "/graspapp/scene", "/graspapp/tree_xml",
                  "/behavior_tree_log", "/hand/targets"):
        assert rec.topic(topic), topic
    reader = rosbags_mcap.McapReader(out / "run.mcap")
    reader.open()
    try:
        store = get_typestore(Stores.EMPTY)
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        counts: dict[str, int] = {}
        firsts: dict[str, object] = {}
        for conn, _, data in reader.messages(reader.connections):
            msg = store.deserialize_cdr(data, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            firsts.setdefault(conn.topic, msg)
        # every channel offers its QoS, transient local for the latched ones
        for conn in reader.connections:
            qos = conn.ext.offered_qos_profiles
            assert len(qos) == 1, conn.topic
            assert qos[0].durability.name == ("TRANSIENT_LOCAL" if conn.topic in m.LATCHED else "VOLATILE")
    finally:
        reader.close()
    assert counts == {t: len(v) for t, v in rec.messages.items() if v}
    a, b = firsts["/tf"], rec.topic("/tf")[0][1]
    assert [t.child_frame_id for t in a.transforms] == [t.child_frame_id for t in b.transforms]
    assert a.transforms[-1].transform.rotation.w == b.transforms[-1].transform.rotation.w
    # the object's frame follows the object: lifted well above where it started
    obj = [(t, tr.transform.translation.z) for t, msg in rec.topic("/tf") for tr in msg.transforms
           if tr.child_frame_id == "object"]
    assert max(z for _, z in obj) - obj[0][1] > 0.05


def test_hand_targets_cover_the_whole_run(recorded) -> None:
    out, result, _, _ = recorded
    rec = read_recording(out / "run.mcap")
    phases = {p["name"]: p for p in result.phases}
    times = [rec.t(t) for t, _ in rec.topic("/hand/targets")]
    grasp_ticks = {msg.tick for _, msg in rec.topic("/graspapp/grasp_command")}
    # (times are ns stamps of the rig's clock: within 1 µs of the phase's start)
    assert times[0] < phases["grasp"]["start_s"] and times[-1] >= phases["release"]["start_s"] - 1e-6
    assert len(times) >= len(grasp_ticks)  # the controller's targets are there too


def test_bt_xml_names_every_node(recorded) -> None:
    out, _, root, nodes = recorded
    rec = read_recording(out / "run.mcap")
    [(_, msg)] = rec.topic("/graspapp/tree_xml")
    assert msg.data == tree_xml(root, nodes, "can_850g")
    doc = ET.fromstring(msg.data)
    assert doc.tag == "root" and doc.get("BTCPP_format") == "4"
    [tree] = doc.findall("BehaviorTree")
    elements = list(tree.iter())[1:]
    assert [(e.get("name"), int(e.get("_uid"))) for e in elements] == [(n.name, i + 1) for i, n in enumerate(nodes)]
    declared = {e.get("ID") for e in doc.find("TreeNodesModel")}
    builtin = {"Sequence", "Fallback", "Parallel"}
    assert {e.tag for e in elements} - builtin == declared


def test_bt_log_statuses_match_the_tree_snapshots(recorded) -> None:
    """Replaying the status changes gives each node's status at the ticks the recorder also
    wrote a full snapshot of the tree (/graspapp/tree, another code path)."""
    out, _, _, nodes = recorded
    rec = read_recording(out / "run.mcap")
    log = rec.topic("/behavior_tree_log")
    snapshots = rec.topic("/graspapp/tree")
    assert len(log) > 5 and len(snapshots) > 5
    status = ["IDLE"] * len(nodes)
    i = 0
    checked = 0
    for t, snap in snapshots:
        while i < len(log) and log[i][0] <= t:
            for e in log[i][1].event_log:
                assert status[e.uid - 1] == e.previous_status and nodes[e.uid - 1].name == e.node_name
                status[e.uid - 1] = e.current_status
            i += 1
        expected = [BT_STATUS[next(s for s in BT_STATUS if s.value == n.status)] for n in snap.nodes]
        assert status == expected, f"at {rec.t(t):.2f} s"
        checked += 1
    assert checked == len(snapshots)


def test_closed_form_poses_equal_mujocos_kinematics_on_the_world(recorded) -> None:
    """The simulated world's every moving body, at random joint positions."""
    out, _, _, _ = recorded
    rec = read_recording(out / "run.mcap", topics=[])
    model = mujoco.MjModel.from_xml_string(rec.attachments["world.xml"].decode())
    batcher = PoseBatcher(model)
    rng = np.random.default_rng(11)
    q = np.tile(model.qpos0, (4, 1)) + rng.normal(0, 0.5, (4, model.nq))
    for row in q:
        mujoco.mj_normalizeQuat(model, row)
    closed = batcher._joint_poses(q)
    for i in range(len(q)):
        expected = batcher.poses(*_world(model, q[i]))[batcher.moving]
        assert np.abs(closed[i, :, :3] - expected[:, :3]).max() < 1e-12
        # a rotation and its negated quaternion are the same
        dq = np.minimum(np.abs(closed[i, :, 3:] - expected[:, 3:]).max(axis=1),
                        np.abs(closed[i, :, 3:] + expected[:, 3:]).max(axis=1))
        assert dq.max() < 1e-12
