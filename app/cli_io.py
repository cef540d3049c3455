"""The command line's edges: bad input as one clear line, output files, streams that may break.

Commands raise ``InputError`` (or a subclass, e.g. ``RecordingError``) with a
message that names the file or option; ``app.cli.main`` prints it after the
command's name and exits 2, with no traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
from pathlib import Path
from typing import Any, TextIO

EXIT_BAD_INPUT = 2
EXIT_FAULT = 3
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141


class InputError(Exception):
    """Bad input (a file, a folder, an option value); the message names it."""


def finite_float(text: str) -> float:
    """argparse type: a finite number (``float`` alone takes 'nan' and 'inf')."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, not {text!r}")
    return value


def check_output_dir(path: Path, option: str) -> Path:
    """``path`` if it can be a folder to write into (it is one, or can be made); else InputError naming
    ``option``. Nothing is created: a command checks this before it reads and computes."""
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {path}: exists and is not a folder")
    _check_parent(path, option)
    return path


def make_output_dir(path: Path, option: str) -> Path:
    """The folder ``path``, made now (with its parents); InputError naming ``option`` if it cannot be."""
    check_output_dir(path, option)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(option, path, exc) from None
    return path


def write_output(path: Path, option: str, data: str | bytes) -> None:
    """Write ``data`` to the file ``path`` (its folder made); InputError naming ``option`` on failure."""
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder, not a file")
    _check_parent(path.parent, option, target=path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, bytes):
            path.write_bytes(data)
        else:
            path.write_text(data)
    except OSError as exc:
        raise output_error(option, path, exc) from None


def _check_parent(path: Path, option: str, target: Path | None = None) -> None:
    """The nearest existing folder at or above ``path`` must be a writable folder."""
    target = target or path
    ancestor = path
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"{option} {target}: {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(f"{option} {target}: the folder {ancestor} is not writable")


def output_error(option: str, path: Path, exc: OSError) -> InputError:
    """An InputError for a write to ``path`` (given as ``option``) that failed."""
    where = f" {exc.filename}" if exc.filename and str(exc.filename) != str(path) else ""
    return InputError(f"{option} {path}: cannot write{where}: {exc.strerror or exc}")


def silence(stream: Any) -> None:
    """Point ``stream``'s file descriptor at /dev/null, so that later writes and the interpreter's
    final flush go nowhere instead of failing again (Python's advice for a broken stdout pipe)."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, stream.fileno())
        finally:
            os.close(devnull)


class QuietStream:
    """A text stream that turns itself off the first time writing to it fails.

    Progress and messages on stderr are a courtesy: a closed or broken stderr (the terminal
    went away, a pipe reader exited) must never end a run. The first failing write or flush
    silences the stream (see ``silence``) and every later one is dropped.
    """

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.failed = False

    def write(self, text: str) -> int:
        if not self.failed:
            try:
                return self.stream.write(text)
            except (OSError, ValueError):  # ValueError: the stream was closed
                self._fail()
        return len(text)

    def flush(self) -> None:
        if not self.failed:
            try:
                self.stream.flush()
            except (OSError, ValueError):
                self._fail()

    def isatty(self) -> bool:
        try:
            return not self.failed and self.stream.isatty()
        except (OSError, ValueError):
            return False

    def _fail(self) -> None:
        self.failed = True
        silence(self.stream)

    def __getattr__(self, name: str) -> Any:  # encoding, fileno, errors ... of the real stream
        return getattr(self.stream, name)
