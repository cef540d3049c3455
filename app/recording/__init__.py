"""Recordings of runs: ``run.mcap`` (ROS 2 messages, CDR), ``result.json``, ``task.yaml``.

``Recorder`` writes a run folder while a task runs; ``read_recording`` and
``open_run`` read one back for ``graspapp plot``, ``replay``, ``export`` and
``runs``.
"""

from app.recording.reader import Recording, RecordingError, RunFolder, open_run, read_recording
from app.recording.recorder import Recorder, default_run_dir

__all__ = ["Recorder", "Recording", "RecordingError", "RunFolder", "default_run_dir", "open_run", "read_recording"]
