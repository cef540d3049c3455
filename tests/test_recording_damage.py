"""A recording damaged after it was written (a bad disk, a bad copy) loses only its damaged chunks:
every other message is still read, by the reader, the replay backend and the commands."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from mcap.reader import make_reader

from app.cli import main
from app.recording import Recorder, read_recording
from app.runner import run_task
from app.task_loader import load_task
from drivers.replay import open_replay
from drivers.stub import StubWorld, open_stub_rig

REPO = Path(__file__).resolve().parents[1]
SHORT = {"task.shake.amplitude_deg": 1.0,
         "task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}


@pytest.fixture(scope="module")
def intact(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("damage") / "intact"
    loaded = load_task(REPO / "tasks/can_850g.yaml", overrides=SHORT)
    # Small chunks, so that the file has many and damage in one leaves the others.
    run_task(loaded, rig=open_stub_rig(StubWorld(kind=loaded.document.task.fingertip)),
             observers=[Recorder(out, strict=True, chunk_size=16 * 1024)])
    return out


def _chunks(run: Path) -> list:  # noqa: ANN401
    with open(run / "run.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return sorted(summary.chunk_indexes, key=lambda i: i.chunk_start_offset)


def _damaged_copy(intact: Path, tmp_path: Path, at: int, data: bytes) -> Path:
    run = tmp_path / "damaged"
    shutil.copytree(intact, run)
    with open(run / "run.mcap", "r+b") as f:
        f.seek(at)
        f.write(data)
    return run


def _frames(session) -> int:  # noqa: ANN001
    """Every frame a replay session gives back."""
    session.seek(10**9)
    return sum(len(tip.poll()) for tip in session.fingertips.values())


def _count(rec) -> int:  # noqa: ANN001
    return sum(map(len, rec.messages.values()))


def _in_chunk(rec, index) -> int:  # noqa: ANN001
    """Messages of ``rec`` logged in the time span of the chunk ``index`` (its own and any other chunk's)."""
    return sum(index.message_start_time <= t <= index.message_end_time for msgs in rec.messages.values()
               for t, _ in msgs)


@pytest.mark.parametrize("which", ["first", "middle"])
def test_a_chunk_whose_bytes_do_not_check_is_skipped_and_the_rest_read(intact: Path, tmp_path: Path,
                                                                        which: str) -> None:
    chunks = _chunks(intact)
    assert len(chunks) > 5
    index = chunks[0] if which == "first" else chunks[len(chunks) // 2]  # the first declares the channels
    whole = read_recording(intact)
    # Inside the chunk's compressed bytes, well past its header: the framing stays intact.
    run = _damaged_copy(intact, tmp_path, index.chunk_start_offset + index.chunk_length - 200, b"\xa5" * 64)
    rec = read_recording(run)
    assert rec.complete and rec.problem is None
    assert len(rec.damaged) == 1 and str(index.message_start_time) in rec.damaged[0]
    lost = _count(whole) - _count(rec)
    assert 0 < lost <= _in_chunk(whole, index)
    for topic, msgs in whole.messages.items():  # what lies after the damage is all there
        after = [t for t, _ in msgs if t > index.message_end_time]
        assert [t for t, _ in rec.topic(topic) if t > index.message_end_time] == after, topic


def test_damaged_framing_is_read_past_through_the_summary(intact: Path, tmp_path: Path) -> None:
    chunks = _chunks(intact)
    index = chunks[len(chunks) // 3]
    whole = read_recording(intact)
    # The chunk's own record header (opcode and length) overwritten: the file cannot be followed
    # from record to record past it, only through the summary's chunk index.
    run = _damaged_copy(intact, tmp_path, index.chunk_start_offset, b"\x00" + b"\xff" * 8)
    rec = read_recording(run)
    assert rec.complete and rec.damaged
    assert 0 < _count(whole) - _count(rec) <= _in_chunk(whole, index)
    last = max(msgs[-1][0] for msgs in whole.messages.values())
    assert max(msgs[-1][0] for msgs in rec.messages.values()) == last
    assert rec.metadata.keys() == whole.metadata.keys()  # the result written at the end is still there
    damaged = open_replay(run / "run.mcap")
    assert damaged.damaged and 0 < _frames(damaged) <= _frames(open_replay(intact / "run.mcap"))


def test_the_commands_read_a_damaged_run_and_say_so(intact: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    index = _chunks(intact)[2]
    run = _damaged_copy(intact, tmp_path, index.chunk_start_offset + index.chunk_length - 200, b"\x5a" * 64)
    for argv in (["export", str(run), "--format", "npz", "--out", str(tmp_path / "x")], ["replay", str(run)]):
        assert main(argv) == 0
        assert "recording damaged: 1 part skipped" in capsys.readouterr().out


def test_a_file_cut_short_is_still_read_to_the_cut(intact: Path, tmp_path: Path) -> None:
    run = tmp_path / "cut"
    shutil.copytree(intact, run)
    size = (run / "run.mcap").stat().st_size
    with open(run / "run.mcap", "r+b") as f:
        f.truncate(size // 2)
    rec = read_recording(run)
    assert not rec.complete and rec.problem and not rec.damaged
    assert 0 < _count(rec) < _count(read_recording(intact))
