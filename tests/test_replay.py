"""Replay: the replay fingertip backend and the offline re-run of detection and controller."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.recording import Recorder, read_recording
from app.recording.replay import replay_run
from app.runner import run_task
from app.task_loader import load_task
from drivers.base import FINGERS, Fingertip
from drivers.errors import DriverError
from drivers.replay import open_replay
from drivers.stub import StubEvent, StubWorld, open_stub_rig

REPO = Path(__file__).resolve().parents[1]
SHORT = {"task.shake.amplitude_deg": 1.0,
         "task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}


def _record(tmp_path: Path, kind: str, events=()) -> Path:  # noqa: ANN001
    out = tmp_path / f"run-{kind}"
    loaded = load_task(REPO / "tasks/can_850g.yaml", overrides={**SHORT, "task.fingertip": kind})
    world = StubWorld(kind=kind, events=list(events))
    run_task(loaded, rig=open_stub_rig(world), observers=[Recorder(out, strict=True)])
    return out


@pytest.fixture(scope="module")
def wts_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # The ring finger's surface moves away mid-carry: contact is lost and re-made, so the
    # controller re-closes that finger - decisions worth reproducing.
    return _record(tmp_path_factory.mktemp("replay"), "wts_ft",
                   [StubEvent(tick=280, kind="move_surface", finger="ring", delta=100.0)])


@pytest.fixture(scope="module")
def biotac_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _record(tmp_path_factory.mktemp("replay"), "biotac_sp")


def test_replay_fingertips_give_back_the_recorded_batches(wts_run: Path) -> None:
    session = open_replay(wts_run / "run.mcap")
    rec = read_recording(wts_run, topics=["/graspapp/fingertip/index/raw"])
    recorded = [msg for _, msg in rec.topic("/graspapp/fingertip/index/raw")]
    tip = session.fingertips["index"]
    assert isinstance(tip, Fingertip) and tip.kind == "wts_ft"
    assert tip.poll() == [] and tip.last_receive_time() is None  # before the first tick
    session.seek(0)
    first = tip.poll()
    assert len(first) == 1 and np.array_equal(first[0].values, np.asarray(recorded[0].values))
    assert first[0].values.dtype == np.uint16 and tip.last_receive_time() == recorded[0].receive_time_s
    assert tip.poll() == []  # nothing new until the cursor moves
    session.seek(9)
    assert len(tip.poll()) == 9  # ticks 1..9
    with pytest.raises(ValueError):
        session.seek(3)
    session.rewind()
    session.seek(0)
    assert len(tip.poll()) == 1


def test_replay_backend_refuses_what_is_not_a_recording(tmp_path: Path) -> None:
    with pytest.raises(DriverError, match="no such recording"):
        open_replay(tmp_path / "missing.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap at all")
    with pytest.raises(DriverError, match="junk.mcap"):
        open_replay(junk)


@pytest.mark.parametrize("fixture", ["wts_run", "biotac_run"])
def test_recorded_thresholds_reproduce_the_recording_exactly(fixture: str, request: pytest.FixtureRequest) -> None:
    run = request.getfixturevalue(fixture)
    report = replay_run(run)
    rec = read_recording(run, topics=["/graspapp/contact"])
    recorded = {msg.tick: [msg.thumb, msg.index, msg.ring] for _, msg in rec.topic("/graspapp/contact")}
    assert report.detection_ticks == len(recorded) > 100
    for tick, c in recorded.items():
        assert list(report.replayed_contact[tick]) == c
    assert report.identical and report.command_ticks > 50
    assert report.recorded_grasp_complete_s == report.replayed_grasp_complete_s is not None


def test_the_wts_run_has_contact_changes_to_reproduce(wts_run: Path) -> None:
    """Guards the exactness test above against a trivially constant recording."""
    rec = read_recording(wts_run, topics=["/graspapp/contact"])
    ring = [msg.ring for _, msg in rec.topic("/graspapp/contact")]
    changes = sum(a != b for a, b in zip(ring, ring[1:], strict=False))
    assert changes >= 3  # made, lost when the surface moved, made again, lost at release


def test_a_higher_zeta_reports_where_contacts_and_targets_differ(wts_run: Path) -> None:
    # The stub presses cells to 2500 counts = 61 % of range: zeta 0.7 sees no contact at all.
    report = replay_run(wts_run, zeta=0.7)
    assert report.settings["zeta"] == 0.7 and report.recorded_settings["zeta"] == 0.3
    assert {s.finger for s in report.contact_spans} == set(FINGERS)
    assert all(s.recorded == "contact" and s.replayed == "none" for s in report.contact_spans)
    assert report.target_spans and report.replayed_grasp_complete_s is None
    first = min(s.start_s for s in report.contact_spans)
    rec = read_recording(wts_run, topics=["/graspapp/contact"])
    first_made = min(rec.t(ns) for ns, msg in rec.topic("/graspapp/contact") if msg.thumb or msg.index or msg.ring)
    assert first == pytest.approx(first_made)


def test_psi_up_to_the_pressed_cell_count_changes_nothing(wts_run: Path) -> None:
    # 8 cells are pressed: psi 3 -> 6 still detects the same contacts.
    assert replay_run(wts_run, psi=6).identical
    assert not replay_run(wts_run, psi=9).identical


def test_replay_command(biotac_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(biotac_run)]) == 0
    assert "identical" in capsys.readouterr().out
    assert main(["replay", str(biotac_run), "--psi", "12", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["identical"] is False and report["contact_differences"]
    assert main(["replay", str(biotac_run), "--filter-p", "0.5"]) == 0
    assert main(["replay", str(biotac_run), "--zeta", "2"]) == 2  # outside (0, 1]: the task file check says so
    assert main(["replay", str(biotac_run.parent / "nowhere")]) == 2


def test_a_run_that_ends_in_a_safe_stop_replays_exactly(tmp_path: Path) -> None:
    """Nothing to grasp: closing reaches every limit and fails; its last step was Kp1 alone."""
    out = tmp_path / "run"
    loaded = load_task(REPO / "tasks/can_850g.yaml", overrides=SHORT)
    world = StubWorld(surface={f: None for f in FINGERS})
    result = run_task(loaded, rig=open_stub_rig(world), observers=[Recorder(out, strict=True)])
    assert [p["name"] for p in result.phases][-2:] == ["grasp", "safe_stop"]
    report = replay_run(out)
    assert report.identical and report.command_ticks > 10 and report.replayed_grasp_complete_s is None
    assert report.replayed_object_lost_s == pytest.approx(result.phases[-1]["start_s"])


def test_a_dropped_object_replays_exactly(tmp_path: Path) -> None:
    out = tmp_path / "run"
    loaded = load_task(REPO / "tasks/can_850g.yaml", overrides=SHORT)
    world = StubWorld(events=[StubEvent(tick=260, kind="drop")])
    result = run_task(loaded, rig=open_stub_rig(world), observers=[Recorder(out, strict=True)])
    assert result.outcome.value == "dropped"
    assert replay_run(out).identical
