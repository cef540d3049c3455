"""A device on a pseudo-terminal: one thread, select() with deadlines, no busy loop."""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import select
import threading
import time
import tty
from pathlib import Path

log = logging.getLogger(__name__)

OUTPUT_CAP = 64 * 1024
"""Bytes the emulator queues for a reader that does not read; beyond it whole
packets are dropped (as a USB device drops what the host never collects)."""


class PtyDevice:
    """Base class of the emulators: override ``on_data``, ``deadline`` and ``on_timer``.

    ``device_path`` is the slave side (``/dev/pts/N``); ``link`` optionally
    names a symlink to it so a config file can use a fixed path. The slave is
    held open by the emulator too, so a driver may close and reopen it.
    ``close()`` stops the thread and closes both sides: an open driver then
    sees its port vanish, as when a USB cable is pulled.
    """

    def __init__(self, name: str, link: str | Path | None = None) -> None:
        self.name = name
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.device_path = os.ttyname(self._slave)
        self._link = Path(link) if link is not None else None
        if self._link is not None:
            try:
                self._link.parent.mkdir(parents=True, exist_ok=True)
                with contextlib.suppress(FileNotFoundError):
                    self._link.unlink()
                self._link.symlink_to(self.device_path)
            except OSError:  # the caller names the path; the pty must not outlive the failed start
                os.close(self._master)
                os.close(self._slave)
                raise
        self._wake_r, self._wake_w = os.pipe()
        self._out = bytearray()
        self._lock = threading.RLock()
        self._closed = False
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._serve, name=f"{name}-emulator", daemon=True)

    def start(self) -> None:
        self._thread.start()

    @property
    def path(self) -> str:
        """The path a driver should open: the link if one was made, else the pty."""
        return str(self._link) if self._link is not None else self.device_path

    def elapsed(self) -> float:
        """Seconds since the emulator was created (its device clock)."""
        return time.monotonic() - self._t0

    # --- hooks -----------------------------------------------------------
    def on_data(self, data: bytes) -> None:
        """Bytes the host wrote."""

    def deadline(self) -> float | None:
        """Next ``elapsed()`` time at which ``on_timer`` must run, or None."""
        return None

    def on_timer(self) -> None:
        """Called after every wake-up; do whatever is due."""

    # --- output ----------------------------------------------------------
    def send(self, packet: bytes) -> bool:
        """Queue one whole packet for the host; False if it was dropped (host not reading)."""
        with self._lock:
            if len(self._out) + len(packet) > OUTPUT_CAP:
                return False
            self._out += packet
        return True

    # --- loop ------------------------------------------------------------
    def _serve(self) -> None:
        try:
            while True:
                due = self.deadline()
                timeout = None if due is None else max(0.0, due - self.elapsed())
                with self._lock:
                    writing = [self._master] if self._out else []
                readable, writable, _ = select.select([self._master, self._wake_r], writing, [], timeout)
                if self._wake_r in readable:
                    return
                if self._master in readable:
                    try:
                        data = os.read(self._master, 4096)
                    except OSError as exc:
                        if exc.errno not in (errno.EAGAIN, errno.EIO):
                            raise
                        data = b""
                    if data:
                        self.on_data(data)
                if writable:
                    self._flush()
                self.on_timer()
                with self._lock:
                    if self._out:
                        self._flush()
        except Exception:  # noqa: BLE001 - a dead emulator must say why, then stop
            log.exception("%s emulator stopped", self.name)

    def _flush(self) -> None:
        with self._lock:
            try:
                n = os.write(self._master, self._out)
            except BlockingIOError:
                return
            del self._out[:n]

    def close(self) -> None:
        """Stop serving and close the pty (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._thread.is_alive():
            os.write(self._wake_w, b"x")
            self._thread.join(timeout=5)
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)
        if self._link is not None:
            with contextlib.suppress(FileNotFoundError):
                self._link.unlink()
