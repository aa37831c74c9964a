"""A recorded DMX timeline: frames per universe, gaps, counters.

Units and frames of reference:

- time: integer microseconds (``t_us``) since the start of the recording;
  the wall-clock start, where known, is ``Timeline.meta["start_unix_us"]``.
- universe: 1-based showrender universe numbers. Importers map their
  source's numbering onto it (Art-Net Port-Address 0 is universe 1, sACN
  universe N is universe N, an OLA universe id is kept as it is).
- slots: the levels after the START code, ``bytes`` of length 0..512;
  ``slots[0]`` is DMX channel 1.

Nothing here reads files.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

MAX_SLOTS = 512
LEVEL_START_CODE = 0x00
# E1.31 6.7.1: a source not heard from for 2.5 s has gone (network data loss).
SACN_SOURCE_TIMEOUT_US = 2_500_000


@dataclass(frozen=True, slots=True)
class Frame:
    """One received DMX packet for one universe.

    ``source`` names where it came from (``"enttec:/dev/ttyUSB0"``,
    ``"artnet:10.0.0.5"``, ``"sacn:<cid hex>"``...). ``priority`` (0..200)
    is set for sACN only; ``sequence`` (0..255) for protocols that carry
    one (sACN, Art-Net; Art-Net 0 means "not used").
    """

    t_us: int
    universe: int
    slots: bytes
    start_code: int = LEVEL_START_CODE
    source: str = ""
    priority: int | None = None
    sequence: int | None = None

    @property
    def is_levels(self) -> bool:
        return self.start_code == LEVEL_START_CODE


@dataclass(frozen=True, slots=True)
class Gap:
    """No data could be received from ``start_us`` to ``end_us``.

    Written by the recorder when a device went away (USB unplugged) and
    came back; ``universe`` is ``None`` when every universe of the source
    was affected.
    """

    start_us: int
    end_us: int
    universe: int | None = None
    reason: str = ""


@dataclass(frozen=True, slots=True)
class Count:
    """``n`` more events of kind ``name`` (``"corrupt"``, ``"overrun"``,
    ``"sequence_lost"``...) at ``t_us``, for ``universe`` or the whole
    input (``None``)."""

    t_us: int
    name: str
    n: int = 1
    universe: int | None = None


@dataclass
class Timeline:
    """Frames sorted by time, plus the gaps and counts seen while recording.

    ``warnings`` are per-item messages from the importer that made it.
    """

    frames: list[Frame] = field(default_factory=list)
    gaps: list[Gap] = field(default_factory=list)
    counts: list[Count] = field(default_factory=list)
    meta: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def universes(self) -> list[int]:
        return sorted({f.universe for f in self.frames})

    def frames_of(self, universe: int, levels_only: bool = True) -> list[Frame]:
        return [f for f in self.frames
                if f.universe == universe and (f.is_levels or not levels_only)]

    @property
    def duration_us(self) -> int:
        if not self.frames:
            return 0
        return self.frames[-1].t_us - self.frames[0].t_us

    def totals(self) -> dict[str, int]:
        """Counts added up by name over the whole recording."""
        out: dict[str, int] = {}
        for c in self.counts:
            out[c.name] = out.get(c.name, 0) + c.n
        return out

    def state_at(self, t_us: int) -> "DmxState":
        """The merged output at ``t_us`` (see :func:`merge_state`)."""
        times = [f.t_us for f in self.frames]
        return merge_state(self.frames[: bisect_right(times, t_us)], t_us)


@dataclass(frozen=True)
class DmxState:
    """What every universe outputs at time ``t_us``: ``levels[u]`` is the
    512-or-fewer slot buffer, ``winner[u]`` the source it came from."""

    t_us: int
    levels: dict[int, bytes]
    winner: dict[int, str]


def merge_state(frames: Iterable[Frame], t_us: int) -> DmxState:
    """Merge the level frames received up to ``t_us`` into one state.

    Each source's latest frame replaces that source's previous one (as OLA
    plays a show back). Between sources of one universe, the policy is
    E1.31's: the highest priority wins; a source without a priority
    (Art-Net, USB) counts as the sACN default, 100; sources of equal
    priority are merged highest-takes-precedence per slot. sACN sources
    silent for more than 2.5 s before ``t_us`` drop out; others never do.
    """
    latest: dict[tuple[int, str], Frame] = {}
    for f in frames:
        if f.start_code == LEVEL_START_CODE and f.t_us <= t_us:
            latest[(f.universe, f.source)] = f
    by_universe: dict[int, list[Frame]] = {}
    for f in latest.values():
        if _live(f, t_us):
            fs = by_universe.get(f.universe)
            if fs is None:
                by_universe[f.universe] = [f]
            else:
                fs.append(f)
    levels: dict[int, bytes] = {}
    winner: dict[int, str] = {}
    for u, fs in by_universe.items():
        if len(fs) == 1:  # one source, the common case: called once per rendered frame
            levels[u], winner[u] = fs[0].slots, fs[0].source
            continue
        best = top_priority(fs)
        if len(best) == 1:
            levels[u], winner[u] = best[0].slots, best[0].source
            continue
        levels[u] = highest_takes_precedence(best)
        winner[u] = "+".join(sorted(f.source for f in best))
    return DmxState(t_us, levels, winner)


def top_priority(frames: list[Frame]) -> list[Frame]:
    """Of one universe's live sources (their latest frames), those :func:`merge_state` merges:
    the highest priority (no priority counts as 100)."""
    top = max(100 if f.priority is None else f.priority for f in frames)
    return [f for f in frames if (100 if f.priority is None else f.priority) == top]


def highest_takes_precedence(frames: list[Frame]) -> bytes:
    """The per-slot maximum of sources of equal priority (a shorter frame's missing slots are 0)."""
    n = max(len(f.slots) for f in frames)
    return np.maximum.reduce([np.frombuffer(f.slots.ljust(n, b"\0"), dtype=np.uint8) for f in frames]).tobytes()


def _live(f: Frame, t_us: int) -> bool:
    """Whether a source's latest level frame ``f`` is still heard at ``t_us`` (an sACN source
    silent for more than 2.5 s has dropped out; others never do)."""
    return f.priority is None or t_us - f.t_us <= SACN_SOURCE_TIMEOUT_US


def live_sources(frames: Iterable[Frame], t_us: int) -> list[Frame]:
    """Of one universe's sources (their latest level frames), those still heard at ``t_us``."""
    return [f for f in frames if _live(f, t_us)]


def sorted_frames(frames: Iterable[Frame]) -> list[Frame]:
    """Frames in time order, keeping arrival order for equal times."""
    return sorted(frames, key=lambda f: f.t_us)


def changing_channels(frames: Iterable[Frame]) -> dict[int, list[int]]:
    """Per universe, the 1-based channels whose level ever changes."""
    acc = TimelineSummary()
    for f in frames:
        acc.add_frame(f)
    return acc.changing_channels()


class TimelineSummary:
    """What ``timeline info`` reports, gathered one frame at a time, so a
    recording of hours is summarised while it streams, in memory that does
    not grow with its length (a few integers per universe and source).

    Frames must come in time order per universe for the silences to be
    right (``Timeline.frames`` are; ``ShowrecReader.iter_time_ordered``
    gives them so). Times in the result are seconds since the recording's
    first level frame (START code 0; the first frame when there is none),
    the convention of every showrender output (plot, render, CSV);
    ``first_frame_after_start_s`` says where that frame lies after the
    recording's start.
    """

    def __init__(self, min_gap_us: int = 1_000_000):
        self.min_gap_us = min_gap_us
        self.frames = 0
        self.t_first: int | None = None
        self.t_last: int | None = None
        self._n: dict[int, int] = {}
        self._span: dict[int, list[int]] = {}  # universe -> [first, last] level frame time
        self._prev: dict[int, int] = {}
        self._sources: dict[int, set[str]] = {}
        self._non_level: dict[int, int] = {}
        # Differences as one big integer per universe (slot i is byte i, XOR
        # against the universe's first frame): fast on hours of frames.
        self._ref: dict[int, int] = {}
        self._diff: dict[int, int] = {}
        self._silences: list[tuple[int, int, int]] = []
        self.gaps: list[Gap] = []
        self.counts: dict[str, int] = {}
        #: False once a universe's level frames went back in time (the silences then need the
        #: frames sorted first: a writer's running summary is not kept for such a file)
        self.ordered = True

    def add_frame(self, f: Frame) -> None:
        self.frames += 1
        t = f.t_us
        if self.t_first is None or t < self.t_first:
            self.t_first = t
        if self.t_last is None or t > self.t_last:
            self.t_last = t
        u = f.universe
        if not f.is_levels:
            self._non_level[u] = self._non_level.get(u, 0) + 1
            return
        self._n[u] = self._n.get(u, 0) + 1
        span = self._span.get(u)
        if span is None:
            self._span[u] = [t, t]
        else:
            span[0] = min(span[0], t)
            span[1] = max(span[1], t)
        prev = self._prev.get(u)
        if prev is not None and t < prev:
            self.ordered = False
        if prev is not None and t - prev > self.min_gap_us:
            self._silences.append((prev, t, u))
        self._prev[u] = t
        srcs = self._sources.get(u)
        if srcs is None:
            srcs = self._sources[u] = set()
        srcs.add(f.source)
        v = int.from_bytes(f.slots.ljust(MAX_SLOTS, b"\0"), "big")
        ref = self._ref.get(u)
        if ref is None:
            self._ref[u] = v
            self._diff[u] = 0
        else:
            self._diff[u] |= v ^ ref

    def add_gap(self, g: Gap) -> None:
        self.gaps.append(g)

    def to_state(self) -> dict:
        """The accumulators as JSON-ready data (a ``.showrec``'s summary section), so that
        :meth:`from_state` of it gives the same :meth:`result` without the frames."""
        return {
            "min_gap_us": self.min_gap_us, "frames": self.frames, "t_first": self.t_first, "t_last": self.t_last,
            "universes": [[u, self._n.get(u, 0), self._span.get(u), sorted(self._sources.get(u, ())),
                           self._non_level.get(u, 0), format(self._diff[u], "x") if u in self._diff else None]
                          for u in sorted(set(self._n) | set(self._non_level))],
            "silences": [list(x) for x in self._silences],
            "gaps": [[g.start_us, g.end_us, g.universe, g.reason] for g in self.gaps],
            "counts": self.counts,
        }

    @classmethod
    def from_state(cls, state: dict) -> "TimelineSummary":
        """The inverse of :meth:`to_state`; ValueError, KeyError or TypeError on data that is not one."""
        acc = cls(int(state["min_gap_us"]))
        acc.frames = int(state["frames"])
        acc.t_first = None if state["t_first"] is None else int(state["t_first"])
        acc.t_last = None if state["t_last"] is None else int(state["t_last"])
        for u, n, span, sources, non_level, diff in state["universes"]:
            u = int(u)
            if n:
                acc._n[u] = int(n)
                acc._span[u] = [int(span[0]), int(span[1])]
                acc._sources[u] = {str(x) for x in sources}
            if non_level:
                acc._non_level[u] = int(non_level)
            if diff is not None:
                value = int(diff, 16)
                if value.bit_length() > 8 * MAX_SLOTS:
                    raise ValueError("changed slots past the last")
                acc._ref[u], acc._diff[u] = 0, value
        acc._silences = [(int(a), int(b), int(u)) for a, b, u in state["silences"]]
        acc.gaps = [Gap(int(a), int(b), None if u is None else int(u), str(r)) for a, b, u, r in state["gaps"]]
        acc.counts = {str(k): int(v) for k, v in dict(state["counts"]).items()}
        return acc

    def add_count(self, c: Count) -> None:
        self.counts[c.name] = self.counts.get(c.name, 0) + c.n

    def changing_channels(self) -> dict[int, list[int]]:
        out: dict[int, list[int]] = {}
        for u in sorted(self._ref):
            d = self._diff[u].to_bytes(MAX_SLOTS, "big")
            out[u] = [i + 1 for i, b in enumerate(d) if b]
        return out

    def result(self, source_names: dict[str, str] | None = None) -> dict:
        """JSON-ready data; ``source_names`` maps a source id to the name
        the packets carry (sACN), shown instead of the bare id."""
        # the first level frame, where a render of the recording starts (an RDM, text or sACN
        # per-address-priority packet before it is no time 0); else the first frame
        t0 = min((span[0] for span in self._span.values()), default=self.t_first or 0)
        names = source_names or {}

        def s(t_us: int) -> float:
            return (t_us - t0) / 1e6

        changing = self.changing_channels()
        universes = []
        for u in sorted(set(self._n) | set(self._non_level)):
            n = self._n.get(u, 0)
            first, last = self._span.get(u, (t0, t0))
            span = (last - first) / 1e6
            universes.append({
                "universe": u,
                "frames": n,
                "first_s": s(first),
                "last_s": s(last),
                "rate_hz": round((n - 1) / span, 3) if span > 0 else 0.0,
                "sources": sorted(source_label(x, names) for x in self._sources.get(u, ())),
                "changing_channels": changing.get(u, []),
                "non_level_frames": self._non_level.get(u, 0),
            })
        gaps = [{"start_s": s(g.start_us), "end_s": s(g.end_us), "universe": g.universe,
                 "reason": g.reason or "gap marker"} for g in self.gaps]
        gaps += [{"start_s": s(a), "end_s": s(b), "universe": u, "reason": "silence"} for a, b, u in self._silences]
        # every field in the key: equal starts come out alike whatever order they were met in
        gaps.sort(key=lambda g: (g["start_s"], g["universe"] or 0, g["end_s"], g["reason"]))
        end = max([self.t_last or 0] + [g.end_us for g in self.gaps]) if self.frames or self.gaps else 0
        return {
            "time_origin": "first frame",
            "first_frame_after_start_s": t0 / 1e6,
            "duration_s": (end - t0) / 1e6 if self.frames else 0.0,
            "frames": self.frames,
            "universes": universes,
            "gaps": gaps,
            "counts": dict(sorted(self.counts.items())),
        }


def source_label(source: str, names: dict[str, str] | None = None) -> str:
    """A source id as a person reads it: an sACN source by the name its
    packets carry, with its CID after it (``sacn:Desk A (cid 0123abcd...)``)."""
    source = "".join(c if c.isprintable() else "?" for c in source)  # a file's bytes, printed
    kind, _, rest = source.partition(":")
    if kind != "sacn":
        return source
    cid, sep, name = rest.partition("|")
    name = name if sep else "".join(c if c.isprintable() else "?" for c in (names or {}).get(cid, ""))
    if not name:
        return source
    return f"sacn:{name} (cid {cid})"


def summarize(tl: Timeline, min_gap_us: int = 1_000_000) -> dict:
    """What ``timeline info`` reports, as JSON-ready data (see :class:`TimelineSummary`).

    Times are seconds since the recording's first frame. ``gaps`` holds the
    recorder's gap markers and every silence longer than ``min_gap_us`` in a
    universe's level frames.
    """
    acc = TimelineSummary(min_gap_us)
    for f in tl.frames:
        acc.add_frame(f)
    for g in tl.gaps:
        acc.add_gap(g)
    for c in tl.counts:
        acc.add_count(c)
    return acc.result(sacn_source_names(tl.meta))


def sacn_source_names(meta: dict[str, str]) -> dict[str, str]:
    """CID hex -> source name, from the ``sacn.source.<cid>`` metadata a capture import writes."""
    return {k[len("sacn.source."):]: v for k, v in meta.items() if k.startswith("sacn.source.")}
