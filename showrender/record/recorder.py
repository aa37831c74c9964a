"""Multiplex the sources into one .showrec writer, with live statistics."""

from __future__ import annotations

import selectors
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

from showrender.formats.showrec import ShowrecWriter
from showrender.model.timeline import Count, Frame, Gap

DROPPED = ("overflow", "overrun", "sequence_lost", "out_of_order", "truncated", "socket_overflow")
CORRUPT = ("corrupt", "malformed")


@dataclass
class UniverseStats:
    frames: int = 0
    last_change_us: int | None = None
    last_slots: bytes | None = None
    recent: deque = field(default_factory=lambda: deque(maxlen=200))

    def rate(self, now_us: int) -> float:
        """Frames per second over the last second."""
        n = sum(1 for t in self.recent if now_us - t <= 1_000_000)
        return float(n)


@dataclass
class RecorderStats:
    started_us: int = 0
    now_us: int = 0
    universes: dict[int, UniverseStats] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    gaps: int = 0
    last_frame_us: int | None = None

    def dropped(self) -> int:
        return sum(self.counts.get(k, 0) for k in DROPPED)

    def corrupt(self) -> int:
        return sum(self.counts.get(k, 0) for k in CORRUPT)


def status_line(stats: RecorderStats, file_bytes: int) -> str:
    """``00:01:23 u1 44.0/s chg 0.2s | u2 ... | dropped 0 corrupt 0 | 1.2 MB``"""
    now = stats.now_us
    el = (now - stats.started_us) // 1_000_000
    parts = [f"{el // 3600:02d}:{el % 3600 // 60:02d}:{el % 60:02d}"]
    for u, s in sorted(stats.universes.items()):
        chg = "-" if s.last_change_us is None else f"{(now - s.last_change_us) / 1e6:.1f}s"
        parts.append(f"u{u} {s.rate(now):.0f}/s chg {chg}")
    if not stats.universes:
        parts.append("no DMX yet")
    parts.append(f"dropped {stats.dropped()} corrupt {stats.corrupt()}")
    if stats.gaps:
        parts.append(f"gaps {stats.gaps}")
    parts.append(f"{file_bytes / 1e6:.1f} MB" if file_bytes >= 1e6 else f"{file_bytes / 1e3:.0f} kB")
    return " | ".join(parts)


class _WriteFailed(Exception):
    """Writing the recording failed (a full disk, a removed drive); ``error`` is the OSError."""

    def __init__(self, error: OSError):
        super().__init__(error)
        self.error = error


class Recorder:
    """Runs sources into ``writer`` until a stop condition or Ctrl-C.

    ``clock_us`` gives microseconds (monotonic); frame times in the file
    are relative to the recorder's start.
    """

    def __init__(self, writer: ShowrecWriter, sources: list, clock_us: Callable[[], int] | None = None):
        self.writer = writer
        self.sources = sources
        self._clock = clock_us or (lambda: time.monotonic_ns() // 1000)
        self.t0 = self._clock()
        self.stats = RecorderStats(started_us=0)
        #: the OSError that stopped the recording (a full disk), if one did
        self.write_error: OSError | None = None

    def now(self) -> int:
        return self._clock() - self.t0

    def record(self, items: list) -> None:
        try:
            self._record(items)
        except OSError as err:
            raise _WriteFailed(err) from err

    def _record(self, items: list) -> None:
        st = self.stats
        for it in items:
            if isinstance(it, Frame):
                self.writer.add_frame(it)
                us = st.universes.setdefault(it.universe, UniverseStats())
                us.frames += 1
                us.recent.append(it.t_us)
                if it.is_levels and it.slots != us.last_slots:
                    if us.last_slots is not None:
                        us.last_change_us = it.t_us
                    us.last_slots = it.slots
                st.last_frame_us = it.t_us
            elif isinstance(it, Gap):
                self.writer.add_gap(it)
                st.gaps += 1
            elif isinstance(it, Count):
                self.writer.add_count(it)
                st.counts[it.name] = st.counts.get(it.name, 0) + it.n

    def run(self, duration_s: float | None = None, until_silence_s: float | None = None,
            status: Callable[[str], None] | None = None, status_every_s: float = 0.25,
            stop: Callable[[], bool] | None = None) -> str:
        """Record; returns why it stopped (``duration``, ``silence``,
        ``interrupted`` by Ctrl-C, ``stopped`` when ``stop()`` returned True,
        or the string it returned, such as ``SIGTERM``; ``write error`` when
        the file could not be written, the error in :attr:`write_error`).
        Whatever the reason, the sources and the file are closed; a file
        that hit a full disk keeps every block written before."""
        sel = selectors.DefaultSelector()
        registered: dict[object, int] = {}
        next_status = 0
        reason = "interrupted"
        try:
            for s in self.sources:
                self.record(s.poll(self.now()))
            while True:
                now = self.now()
                for s in self.sources:
                    fd = s.fileno()
                    if registered.get(s) != fd:
                        if s in registered:
                            self._unregister(sel, s)
                            registered.pop(s)
                        if fd is not None:
                            sel.register(fd, selectors.EVENT_READ, s)
                            registered[s] = fd
                    if fd is None:
                        self.record(s.poll(now))
                # wake in time for the flush deadline: a kill loses at most flush_interval_s
                due = self.writer.flush_due()
                timeout = 0.05 if due is None else min(0.05, due)
                events = sel.select(timeout) if registered else (time.sleep(timeout) or [])
                now = self.now()
                for key, _ in events:
                    self.record(key.data.read(now))
                try:
                    self.writer.tick()
                except OSError as err:
                    raise _WriteFailed(err) from err
                self.stats.now_us = now
                if status and now >= next_status:
                    status(status_line(self.stats, self.writer.bytes_written))
                    next_status = now + int(status_every_s * 1e6)
                asked = stop() if stop is not None else None
                if asked:
                    reason = asked if isinstance(asked, str) else "stopped"
                    break
                if duration_s is not None and now >= duration_s * 1e6:
                    reason = "duration"
                    break
                if until_silence_s is not None:
                    last = self.stats.last_frame_us
                    if last is not None and now - last >= until_silence_s * 1e6:
                        reason = "silence"
                        break
        except KeyboardInterrupt:
            reason = "interrupted"
        except _WriteFailed as failed:
            self.write_error = failed.error
            reason = "write error"
        finally:
            sel.close()
            for s in self.sources:
                s.close()
            try:
                self.writer.close()
            except OSError as err:
                # a full disk: what was written stays, the index is missing
                self.write_error = self.write_error or err
                reason = "write error"
        return reason

    @staticmethod
    def _unregister(sel: selectors.BaseSelector, source) -> None:
        for key in list(sel.get_map().values()):
            if key.data is source:
                sel.unregister(key.fileobj)


def summary(stats: RecorderStats, path, file_bytes: int, reason: str) -> list[str]:
    lines = [f"recorded {stats.now_us / 1e6:.1f} s to {path} ({file_bytes} bytes), stopped by {reason}"]
    for u, s in sorted(stats.universes.items()):
        lines.append(f"  universe {u}: {s.frames} frames")
    if not stats.universes:
        lines.append("  no DMX received")
    if stats.counts:
        lines.append("  counts: " + ", ".join(f"{k} {v}" for k, v in sorted(stats.counts.items())))
    if stats.gaps:
        lines.append(f"  {stats.gaps} gaps (device lost and back)")
    return lines
