"""Flat tables of a recording (columns of numpy arrays), for export and plots.

Every table has ``time_s``: task time, seconds since the run started.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from app.recording.reader import Recording, yaw_pitch
from drivers.base import ARM_JOINTS, FINGERS, HAND_JOINTS
from drivers.fingertips.registry import find_fingertip
from drivers.replay.format import fingertip_topic

Table = dict[str, np.ndarray]


def frame_columns(sensor_type: str, n: int) -> list[str]:
    """Column names of a raw frame's words, as its fingertip type names them (BioTac channel names
    with PAC numbered, WTS cells by row/column); ``w<i>`` for a type or size this build does not know."""
    tip = find_fingertip(sensor_type)
    if tip is not None and n == len(tip.frame_words):
        return list(tip.frame_words)
    return [f"w{i}" for i in range(n)]


def _matrix(rows: list[np.ndarray], width: int) -> np.ndarray:
    return np.vstack(rows) if rows else np.zeros((0, width))


def tables(rec: Recording) -> dict[str, Table]:
    """All tables that have data, by name."""
    out: dict[str, Table] = {}
    sensors = [s for s in rec.info.get("sensors", "").split(",") if s]
    for finger in FINGERS:
        msgs = rec.topic(fingertip_topic(finger))
        if msgs:
            first = msgs[0][1]
            values = _matrix([np.asarray(x.values) for _, x in msgs], len(first.values))
            table: Table = {
                "time_s": np.array([rec.t(ns) for ns, _ in msgs]),
                "tick": np.array([x.tick for _, x in msgs], dtype=np.int64),
                "device_time_s": np.array([x.device_time_s for _, x in msgs]),
                "receive_time_s": np.array([x.receive_time_s for _, x in msgs]),
            }
            for j, name in enumerate(frame_columns(first.sensor_type, values.shape[1])):
                table[name] = values[:, j].astype(np.uint16)
            out[f"frames_{finger}"] = table
    contact = rec.topic("/graspapp/contact")
    for k, finger in enumerate(FINGERS):
        msgs = [(ns, x.fingers[k]) for ns, x in contact if x.fingers[k].updated]
        if msgs:
            act = _matrix([np.asarray(a.activation, dtype=float) for _, a in msgs], len(msgs[0][1].activation))
            names = sensors if len(sensors) == act.shape[1] else [f"s{j}" for j in range(act.shape[1])]
            ticks = [x.tick for _, x in contact if x.fingers[k].updated]
            flags = [bool(getattr(x, finger)) for _, x in contact if x.fingers[k].updated]
            table = {"time_s": np.array([rec.t(ns) for ns, _ in msgs]),
                     "tick": np.array(ticks, dtype=np.int64),
                     "active": np.array([a.active for _, a in msgs], dtype=np.int64),
                     "contact": np.array(flags, dtype=bool)}
            for j, name in enumerate(names):
                table[name] = act[:, j]
            out[f"activation_{finger}"] = table
    msgs = rec.topic("/graspapp/contact")
    if msgs:
        out["contact"] = {"time_s": np.array([rec.t(ns) for ns, _ in msgs]),
                          "tick": np.array([x.tick for _, x in msgs], dtype=np.int64),
                          **{f: np.array([getattr(x, f) for _, x in msgs], dtype=bool) for f in FINGERS}}
    for name, topic, joints in [("hand", "/hand/joint_states", HAND_JOINTS),
                                ("hand_targets", "/hand/targets", HAND_JOINTS),
                                ("arm", "/arm/joint_states", ARM_JOINTS)]:
        msgs = rec.topic(topic)
        if msgs:
            pos = _matrix([np.asarray(x.position, dtype=float) for _, x in msgs], len(joints))
            out[name] = {"time_s": np.array([rec.t(ns) for ns, _ in msgs]),
                         **{j: pos[:, i] for i, j in enumerate(joints)}}
    msgs = rec.topic("/graspapp/grasp_command")
    if msgs:
        targets = _matrix([np.asarray(x.targets, dtype=float) for _, x in msgs], 6)
        hold = _matrix([np.asarray(x.hold, dtype=float) for _, x in msgs], 6)
        mind = _matrix([np.asarray(x.min_detector, dtype=bool) for _, x in msgs], 3).astype(bool)
        out["grasp_command"] = {
            "time_s": np.array([rec.t(ns) for ns, _ in msgs]),
            "tick": np.array([x.tick for _, x in msgs], dtype=np.int64),
            "phase": np.array([x.phase for _, x in msgs], dtype="U16"),
            **{f"target_{j}": targets[:, i] for i, j in enumerate(HAND_JOINTS)},
            **{f"hold_{j}": hold[:, i] for i, j in enumerate(HAND_JOINTS)},
            **{f"min_detector_{f}": mind[:, k] for k, f in enumerate(FINGERS)},
            "complete": np.array([x.complete for _, x in msgs], dtype=bool)}
    msgs = rec.topic("/imu/data")
    if msgs:
        yp = np.array([yaw_pitch(x.orientation) for _, x in msgs])
        out["imu"] = {"time_s": np.array([rec.t(ns) for ns, _ in msgs]), "yaw_rad": yp[:, 0], "pitch_rad": yp[:, 1]}
    msgs = rec.topic("/graspapp/phase")
    if msgs:
        out["phases"] = {"time_s": np.array([x.task_time_s for _, x in msgs]),
                         "tick": np.array([x.tick for _, x in msgs], dtype=np.int64),
                         "phase": np.array([x.phase for _, x in msgs], dtype="U16"),
                         "previous": np.array([x.previous for _, x in msgs], dtype="U16")}
    msgs = rec.topic("/graspapp/ground_truth")
    if msgs:
        out["ground_truth"] = {"time_s": np.array([rec.t(ns) for ns, _ in msgs]),
                               "tick": np.array([x.tick for _, x in msgs], dtype=np.int64),
                               "slip_mm": np.array([x.slip_mm for _, x in msgs]),
                               "dropped": np.array([x.dropped for _, x in msgs], dtype=bool)}
    return out


def write_csv(table: Table, path: Path) -> None:
    names = list(table)
    columns = [table[n] for n in names]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in zip(*columns, strict=True):
            w.writerow([_cell(v) for v in row])


def _cell(v: object) -> object:
    if isinstance(v, np.bool_ | bool):
        return int(v)
    if isinstance(v, np.floating):
        return repr(float(v))
    if isinstance(v, np.integer):
        return int(v)
    return v


def structured(table: Table) -> np.ndarray:
    """A table as one numpy structured array (saved in .npz without pickling)."""
    n = len(next(iter(table.values())))
    arr = np.zeros(n, dtype=[(name, col.dtype) for name, col in table.items()])
    for name, col in table.items():
        arr[name] = col
    return arr
