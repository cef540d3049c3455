"""``graspapp render``: a video of a recorded simulated run, drawn from the recording alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.recording import Recorder, read_recording
from app.recording.render import RenderError, choose_gl, frame_times, render_run
from app.runner import RunOptions, run_task
from app.task_loader import load_task

pytest.importorskip("mujoco")
cv2 = pytest.importorskip("cv2")

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    try:
        choose_gl()
    except RenderError as exc:
        pytest.skip(str(exc))
    out = tmp_path_factory.mktemp("run")
    recorder = Recorder(out, strict=True)
    # Up to the end of the grasp: the arm reaches, the hand closes (about 8 s of task time).
    run_task(load_task(REPO / "tasks/can_850g.yaml"), observers=[recorder],
             options=RunOptions(end_after_phase="grasp"))
    recorder.close()
    return out


def _read(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            return frames
        frames.append(frame)


def test_video_has_the_frames_and_size_asked_for_and_they_differ(run_dir: Path, tmp_path: Path) -> None:
    video = render_run(run_dir, tmp_path / "run.mp4", fps=4, size=(96, 64))
    rec = read_recording(run_dir / "run.mcap", topics=["/tf"])
    states = rec.topic("/tf")
    expected = len(frame_times(states[0][0], states[-1][0], 4))
    assert expected == int((states[-1][0] - states[0][0]) / 1e9 * 4) + 1 > 20
    frames = _read(tmp_path / "run.mp4")
    assert video.frames == len(frames) == expected
    assert all(f.shape == (64, 96, 3) for f in frames)
    # the robot moves: the first and last frames differ well beyond compression noise,
    # and most consecutive frames differ at all
    first, last = frames[0].astype(int), frames[-1].astype(int)
    assert np.abs(first - last).mean() > 2.0
    pairs = zip(frames[:-1], frames[1:], strict=True)
    changed = sum(np.abs(a.astype(int) - b.astype(int)).max() > 10 for a, b in pairs)
    assert changed > len(frames) // 2


def test_gif(run_dir: Path, tmp_path: Path) -> None:
    from PIL import Image

    video = render_run(run_dir, tmp_path / "run.gif", fps=1, size=(48, 32))
    with Image.open(tmp_path / "run.gif") as gif:
        assert gif.size == (48, 32) and gif.n_frames == video.frames > 5


def test_relative_paths_are_the_callers_not_the_packages(run_dir: Path, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """`graspapp render runs/x --out x.gif` from a user's own folder (the renderer's child process
    runs in the package's root)."""
    from app.cli import main

    monkeypatch.chdir(run_dir.parent)
    assert main(["render", run_dir.name, "--out", "relative.gif", "--fps", "1", "--size", "32x24"]) == 0
    assert (run_dir.parent / "relative.gif").stat().st_size > 0


def test_a_run_without_a_scene_is_refused_clearly(tmp_path: Path) -> None:
    from drivers.stub import StubWorld, open_stub_rig

    loaded = load_task(REPO / "tasks/can_850g.yaml")
    recorder = Recorder(tmp_path / "stub", strict=True)
    rig = open_stub_rig(StubWorld(kind=loaded.document.task.fingertip))
    run_task(loaded, rig=rig, observers=[recorder], options=RunOptions(end_after_phase="idle"))
    rig.close()
    recorder.close()
    with pytest.raises(RenderError, match="only a simulated run"):
        render_run(tmp_path / "stub", tmp_path / "x.mp4", fps=2, size=(32, 32))
