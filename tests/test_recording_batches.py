"""When the recorder writes its per-tick topics: a batch at a time, when it is full."""

from __future__ import annotations

from pathlib import Path

from app.recording import Recorder, read_recording
from app.runner import run_task
from app.task_loader import load_task
from drivers.stub import StubWorld, open_stub_rig

REPO = Path(__file__).resolve().parents[1]
SHORT = {"task.shake.amplitude_deg": 1.0,
         "task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}


class _ReadAt:
    """An observer after the recorder: at tick ``at`` it reads what the file holds so far."""

    def __init__(self, path: Path, at: int) -> None:
        self.path, self.at, self.ticks, self.seen = path, at, 0, None

    def on_start(self, *args: object) -> None:
        pass

    def on_finish(self, result: object) -> None:
        pass

    def on_tick(self, now_s: float, state: object) -> None:
        if self.ticks == self.at:
            rec = read_recording(self.path)
            self.seen = ([msg.tick for _, msg in rec.topic("/graspapp/contact")],
                         [msg.tick for _, msg in rec.topic("/graspapp/grasp_command")])
        self.ticks += 1


def _run(tmp_path: Path, **recorder: float) -> tuple[Recorder, _ReadAt]:
    loaded = load_task(REPO / "tasks/can_850g.yaml", overrides=SHORT)
    rec = Recorder(tmp_path / "run", strict=True, **recorder)
    reader = _ReadAt(rec.mcap_path, at=300)
    run_task(loaded, rig=open_stub_rig(StubWorld()), observers=[rec, reader])
    return rec, reader


def test_a_batch_waits_until_full(tmp_path: Path) -> None:
    """Ticks 257..300 are captured, not yet written; the batches of ticks 0 and 1..256 are."""
    rec, reader = _run(tmp_path, batch_ticks=256, flush_every_s=1e9, chunk_size=1)
    assert reader.seen is not None
    contact, _ = reader.seen
    assert contact == list(range(257))  # the batches drained at ticks 0 and 256 (chunks of one message)
    assert rec.error is None
