"""A video of a recorded simulated run: MuJoCo's offscreen renderer, frame by frame.

The state comes from the recording alone: the model it carries (``world.xml``) and every
body's pose on ``/tf``, turned back into joint positions (``scene.JointsFromTf``), put into a
``MjData`` and ``mj_forward``-ed (no physics is stepped). Each frame shows the state at its instant, the last
message at or before it, with the phase, the task time and the contact vector written on it.

Offscreen OpenGL: ``MUJOCO_GL`` if set, else EGL then OSMesa (Mesa's software renderers work
without a GPU). MuJoCo picks its GL platform when it is first imported, which the app has long
done by then, so ``render_run`` probes each backend in a child process and renders in another
one started with the backend that works (``python -m app.recording.render``).
"""

from __future__ import annotations

import argparse
import bisect
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.cli_io import InputError
from app.recording.reader import Recording
from app.recording.recorder import WORLD_NAME
from app.recording.scene import JointsFromTf, free_bodies

GL_BACKENDS = ("egl", "osmesa")
RENDER_TOPICS = ["/tf", "/graspapp/phase", "/graspapp/contact"]
FORMATS = (".mp4", ".gif")

_PROBE = """
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=".1"/></worldbody></mujoco>')
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
r = mujoco.Renderer(m, 8, 8)
r.update_scene(d)
r.render()
"""


class RenderError(InputError):
    """The run cannot be rendered (not simulated, no GL, a bad option); the message says why."""


@dataclass(frozen=True)
class Video:
    path: Path
    frames: int
    width: int
    height: int
    fps: float
    gl: str


def _probe(backend: str) -> str | None:
    """None when ``backend`` renders here, else the last line of what went wrong."""
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    try:
        out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True,
                             timeout=120, check=False)
    except (OSError, subprocess.SubprocessError) as exc:
        return str(exc)
    if out.returncode == 0:
        return None
    lines = [line for line in out.stderr.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit {out.returncode}"


def choose_gl() -> str:
    """The offscreen GL backend that works here (see the module)."""
    wanted = os.environ.get("MUJOCO_GL", "").strip().lower()
    candidates = (wanted,) if wanted else GL_BACKENDS
    problems = []
    for backend in candidates:
        problem = _probe(backend)
        if problem is None:
            return backend
        problems.append(f"MUJOCO_GL={backend}: {problem}")
    raise RenderError("no offscreen OpenGL to render with (" + "; ".join(problems) + "). Install Mesa's "
                      "EGL (apt-get install libegl-mesa0) or OSMesa (apt-get install libosmesa6), or set "
                      "MUJOCO_GL to a backend that works here")


def parse_size(text: str) -> tuple[int, int]:
    """``WxH`` in pixels -> (width, height)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise RenderError(f"--size {text}: expected WIDTHxHEIGHT in pixels, e.g. 640x480") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise RenderError(f"--size {text}: each side must be 16..4096 pixels")
    return w, h


class _Timeline:
    """Messages of one kind in time order, and the last one at or before an instant."""

    def __init__(self, items: list[tuple[int, Any]]) -> None:
        self.times = [t for t, _ in items]
        self.items = [v for _, v in items]

    def at(self, t_ns: int) -> Any:
        i = bisect.bisect_right(self.times, t_ns) - 1
        return self.items[i] if i >= 0 else None


class RunScene:
    """The recorded run's model and its state at any instant of the recording."""

    def __init__(self, rec: Recording) -> None:
        import mujoco

        xml = rec.attachments.get(WORLD_NAME)
        if xml is None:
            raise RenderError(f"{rec.path}: no {WORLD_NAME} in the recording: only a simulated run recorded "
                              "with this version can be rendered")
        tf = rec.topic("/tf")
        if not tf:
            raise RenderError(f"{rec.path}: no /tf messages to render")
        self.model = mujoco.MjModel.from_xml_string(xml.decode())
        self.data = mujoco.MjData(self.model)
        self._mj = mujoco
        try:
            self._joints = JointsFromTf(self.model)
        except ValueError as exc:
            raise RenderError(f"{rec.path}: {exc}") from None
        self._rest = self.data.qpos.copy()
        # Per tick, the poses written (only bodies that moved): replayed in order up to an instant.
        self._tf_times = [t for t, _ in tf]
        self._tf = [[(tr.child_frame_id, np.array([tr.transform.translation.x, tr.transform.translation.y,
                                                    tr.transform.translation.z, tr.transform.rotation.x,
                                                    tr.transform.rotation.y, tr.transform.rotation.z,
                                                    tr.transform.rotation.w]))
                     for tr in msg.transforms] for _, msg in tf]
        self._applied = 0
        self._qpos = self._rest.copy()
        self._phase = _Timeline([(t, msg.phase) for t, msg in rec.topic("/graspapp/phase")])
        self._contact = _Timeline([(t, (msg.thumb, msg.index, msg.ring)) for t, msg in rec.topic("/graspapp/contact")])
        self.origin_ns = rec.origin_ns
        self.start_ns, self.end_ns = self._tf_times[0], self._tf_times[-1]

    def set_time(self, t_ns: int) -> None:
        """Put the recorded state at ``t_ns`` into ``data`` (kinematics only)."""
        end = bisect.bisect_right(self._tf_times, t_ns)
        if end < self._applied:  # backwards: replay from the start
            self._applied, self._qpos = 0, self._rest.copy()
        for poses in self._tf[self._applied:end]:
            for child, pose in poses:
                self._joints.apply(self._qpos, child, pose)
        self._applied = end
        self.data.qpos[:] = self._qpos
        self._mj.mj_forward(self.model, self.data)

    def caption(self, t_ns: int) -> list[str]:
        contact = self._contact.at(t_ns)
        c = "-" if contact is None else "".join("1" if v else "0" for v in contact)
        return [f"{self._phase.at(t_ns) or '-'}", f"t {(t_ns - self.origin_ns) / 1e9:6.2f} s",
                f"C thumb/index/ring {c}"]


def frame_times(start_ns: int, end_ns: int, fps: float) -> list[int]:
    """One frame every 1/fps from the first state to the last (both ends included)."""
    n = int((end_ns - start_ns) / 1e9 * fps) + 1
    return [start_ns + round(k * 1e9 / fps) for k in range(n)]


def frames(scene: RunScene, width: int, height: int, fps: float) -> Iterator[np.ndarray]:
    """RGB frames (height, width, 3) of the run, captions drawn on."""
    import cv2
    import mujoco

    m = scene.model
    m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), width)
    m.vis.global_.offheight = max(int(m.vis.global_.offheight), height)
    renderer = mujoco.Renderer(m, height, width)
    camera = mujoco.MjvCamera()
    scene.set_time(scene.start_ns)
    # A fixed view of the table, the arm's reach and the object, from the front and above.
    free = free_bodies(m)
    camera.lookat[:] = scene.data.xpos[free[0] if free else 0]  # body 0: the world
    camera.lookat[2] += 0.15
    camera.distance, camera.azimuth, camera.elevation = 1.5, 200.0, -25.0
    scale = height / 480
    try:
        for t in frame_times(scene.start_ns, scene.end_ns, fps):
            scene.set_time(t)
            renderer.update_scene(scene.data, camera)
            image = np.ascontiguousarray(renderer.render())
            for k, text in enumerate(scene.caption(t)):
                y = int((28 + 26 * k) * scale)
                for color, thick in (((0, 0, 0), 4), ((255, 255, 255), 1)):
                    cv2.putText(image, text, (int(10 * scale), y), cv2.FONT_HERSHEY_SIMPLEX, 0.7 * scale, color,
                                max(1, round(thick * scale)), cv2.LINE_AA)
            yield image
    finally:
        renderer.close()


def check_options(out: Path, fps: float) -> None:
    if out.suffix.lower() not in FORMATS:
        raise RenderError(f"--out {out}: the video must end in {' or '.join(FORMATS)}")
    if not 1 <= fps <= 120:
        raise RenderError(f"--fps {fps:g}: must be 1..120")


def render_run(run: str | Path, out: Path, *, fps: float = 20.0, size: tuple[int, int] = (640, 480)) -> Video:
    """Render the run folder (or ``run.mcap``) ``run`` to ``out`` (.mp4 or .gif) in a child process
    with a working offscreen GL (module docstring)."""
    check_options(out, fps)
    gl = choose_gl()
    env = {**os.environ, "MUJOCO_GL": gl, "PYOPENGL_PLATFORM": gl}
    # Absolute paths: the child runs in the package's root (so that ``-m`` finds it), not in the caller's folder.
    cmd = [sys.executable, "-m", "app.recording.render", str(Path(run).resolve()), str(Path(out).resolve()),
           f"{fps:g}", f"{size[0]}x{size[1]}"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False,
                          cwd=Path(__file__).resolve().parents[2])
    if done.returncode != 0:
        lines = [line for line in done.stderr.strip().splitlines() if line.strip()]
        raise RenderError(lines[-1] if lines else f"rendering {run} failed (exit {done.returncode})")
    info = json.loads(done.stdout.strip().splitlines()[-1])
    return Video(Path(info["path"]), info["frames"], info["width"], info["height"], info["fps"], gl)


def write_video(rec: Recording, out: Path, *, fps: float = 20.0, size: tuple[int, int] = (640, 480)) -> Video:
    """Render ``rec`` to ``out`` in this process (its GL platform is the one MuJoCo picked on import)."""
    check_options(out, fps)
    suffix = out.suffix.lower()
    scene = RunScene(rec)
    gl = os.environ.get("MUJOCO_GL", "")
    width, height = size
    count = 0
    if suffix == ".mp4":
        import cv2

        writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
        if not writer.isOpened():
            raise RenderError(f"--out {out}: cannot write an MP4 there (OpenCV's mp4v writer did not open)")
        try:
            for image in frames(scene, width, height, fps):
                writer.write(image[:, :, ::-1])  # OpenCV wants BGR
                count += 1
        finally:
            writer.release()
    else:
        from PIL import Image

        images = [Image.fromarray(image) for image in frames(scene, width, height, fps)]
        count = len(images)
        images[0].save(out, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return Video(out, count, width, height, fps, gl)


def _main() -> int:
    """The child process of ``render_run``: render, print the result as JSON."""
    from app.recording.reader import read_run

    parser = argparse.ArgumentParser(prog="python -m app.recording.render")
    parser.add_argument("run")
    parser.add_argument("out")
    parser.add_argument("fps", type=float)
    parser.add_argument("size")
    args = parser.parse_args()
    try:
        _, rec = read_run(args.run, topics=RENDER_TOPICS)
        video = write_video(rec, Path(args.out), fps=args.fps, size=parse_size(args.size))
    except InputError as exc:
        print(exc, file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - one line for the parent to report, not a traceback
        print(f"rendering {args.run} failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print(json.dumps({"path": str(video.path), "frames": video.frames, "width": video.width,
                      "height": video.height, "fps": video.fps}))
    return 0


if __name__ == "__main__":
    sys.exit(_main())
