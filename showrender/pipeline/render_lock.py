"""One render at a time per output folder: a lock file, refused with one line.

A whole render holds ``<out>/render.lock``; a farm's part (``--part I/N``)
holds ``<out>/render.part-I-of-N.lock``, so the N parts of one render run side
by side while a whole render (or an ``--assemble``) and any part exclude each
other, and one part never runs twice at once. The file says who holds it:
host, pid, the command's start time (JSON).

Stale locks. On the same host a lock whose pid no longer runs is stale (the
render was killed) and is taken over, with a note. A lock from another host
cannot be judged by its pid, so its holder touches the file every
:data:`HEARTBEAT_S` seconds while it runs; one from another host not touched
for :data:`STALE_AFTER_S` seconds is stale (that host died or lost the
storage). A fresh lock from another host is refused with its host and pid.
"""

from __future__ import annotations

import json
import os
import socket
import threading
import time
from pathlib import Path

from showrender.errors import ShowrenderError

WHOLE_LOCK = "render.lock"
HEARTBEAT_S = 30.0
STALE_AFTER_S = 600.0


class RenderLockedError(ShowrenderError):
    """Another render writes into the same folder now."""


def lock_name(part: tuple[int, int] | None) -> str:
    return WHOLE_LOCK if part is None else f"render.part-{part[0]}-of-{part[1]}.lock"


def _holder(path: Path) -> dict | None:
    """The lock's content, ``{}`` for a lock being written or unreadable, None when gone."""
    try:
        doc = json.loads(path.read_text())
        return doc if isinstance(doc, dict) else {}
    except FileNotFoundError:
        return None
    except (OSError, ValueError):
        return {}


def _pid_runs(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError, TypeError):
        return True  # someone else's process, or a pid we cannot judge: not ours to break
    return True


def is_stale(path: Path, now: float | None = None) -> bool:
    """A lock whose holder is gone (see the module docstring)."""
    doc = _holder(path)
    if doc is None:
        return True
    try:
        age = (time.time() if now is None else now) - path.stat().st_mtime
    except FileNotFoundError:
        return True
    if doc.get("host") == socket.gethostname() and "pid" in doc:
        return not _pid_runs(doc["pid"])
    return age > STALE_AFTER_S


class RenderLock:
    """Hold the folder's lock for ``part`` (None: the whole render) while in the ``with``."""

    def __init__(self, out: Path, part: tuple[int, int] | None = None, echo=print):
        self.out, self.part, self.echo = Path(out), part, echo
        self.path = self.out / lock_name(part)
        self._stop = threading.Event()
        self._beat: threading.Thread | None = None

    def _others(self) -> list[Path]:
        """The locks that exclude this one: for a part, the whole render's; for the whole,
        every part's."""
        if self.part is not None:
            return [self.out / WHOLE_LOCK]
        return sorted(self.out.glob("render.part-*-of-*.lock"))

    def _refuse(self, path: Path) -> None:
        doc = _holder(path) or {}
        who = f"pid {doc.get('pid', '?')} on {doc.get('host', '?')}"
        since = doc.get("started")
        when = f", started {time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(since))}" if since else ""
        raise RenderLockedError(
            f"{path}: another render writes into {self.out} now ({who}{when}); wait for it, or remove the lock "
            "file if that render is no longer running")

    def _clear_stale(self, path: Path) -> None:
        if path.exists() and is_stale(path):
            doc = _holder(path) or {}
            path.unlink(missing_ok=True)
            self.echo(f"removed a stale lock of pid {doc.get('pid', '?')} on {doc.get('host', '?')} ({path.name})")

    def acquire(self) -> None:
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ShowrenderError(f"{self.out}: cannot write: {err.strerror or err}") from None
        for other in self._others():
            self._clear_stale(other)
            if other.exists():
                self._refuse(other)
        self._clear_stale(self.path)
        doc = {"host": socket.gethostname(), "pid": os.getpid(), "started": time.time(),
               "part": None if self.part is None else list(self.part)}
        try:
            # O_EXCL: of two renders starting at once exactly one creates the file
            fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            self._refuse(self.path)
        except OSError as err:
            raise ShowrenderError(f"{self.path}: cannot write: {err.strerror or err}") from None
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(json.dumps(doc) + "\n")
        except OSError as err:
            # a full disk takes the empty file but not its bytes: an empty lock, which names no
            # host or pid, would read as another render's for STALE_AFTER_S
            self.path.unlink(missing_ok=True)
            raise ShowrenderError(f"{self.path}: cannot write: {err.strerror or err}") from None
        # one that started between our check and our create: both see each other and yield
        for other in self._others():
            if other.exists() and not is_stale(other):
                self.release()
                self._refuse(other)
        self._beat = threading.Thread(target=self._heartbeat, name="showrender-lock", daemon=True)
        self._beat.start()

    def _heartbeat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            try:
                os.utime(self.path)
            except OSError:
                pass

    def release(self) -> None:
        self._stop.set()
        if self._beat is not None:
            self._beat.join(timeout=1)
        doc = _holder(self.path)
        if doc is not None and doc.get("pid") == os.getpid() and doc.get("host") == socket.gethostname():
            self.path.unlink(missing_ok=True)

    def __enter__(self) -> RenderLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()
