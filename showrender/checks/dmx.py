"""DMX faults of a recording (or of a cue list's playback) against the patch.

- ``dmx_gap``: a patched universe silent for more than ``max_gap_s`` (no level
  frame), from the show's start, between frames, and the recorder's own gap
  markers; overlapping silences of several universes are one problem. In a
  universe fed by several sources, a source silent while the others went on
  (a desk lost, its backup on) is a gap of that source.
- ``unpatched_data``: non-zero levels on addresses no patched fixture
  occupies (one problem per run of addresses).
- ``reserved_value``: a fixture channel at a value its profile reserves: a
  range of type ``NoFunction`` that lies between two functional ranges (unless
  its comment names a state, ``Open``: the wheel or prism out) or whose comment
  says "reserved", or a value no capability covers.
  ``NoFunction`` at either end of a channel is the usual "off" (prism out,
  no effect) and is fine.
- ``no_data``: a patched fixture whose universe never appears, or whose
  footprint runs past the longest frame received for its universe.
- ``never_lit``: a patched fixture whose output never rises above
  ``never_lit_level`` in the whole show.

A universe fed by several sources is judged by its merged output (the
merge playback plays, ``model.timeline.merge_state``), not by each source's
frames. Show time 0 is the first level frame of the timeline.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterator

import numpy as np

from showrender.checks.config import DmxConfig
from showrender.checks.problems import Problem
from showrender.checks.states import ShowStates
from showrender.dmx.channels import channels_in_mode
from showrender.dmx.model import FixtureModel
from showrender.model.patch import PatchedFixture
from showrender.model.timeline import (MAX_SLOTS, Frame, Gap, highest_takes_precedence, live_sources, source_label,
                                       top_priority)


def _merge(intervals: list[tuple[float, float, object]]) -> list[tuple[float, float, list]]:
    """Silences that overlap in time, grouped: (first start, last end, [(start, end, universe)]).
    Silences that only touch are apart: the frame that ends one and starts the next arrived."""
    out: list[tuple[float, float, list]] = []
    for a, b, tag in sorted(intervals, key=lambda x: (x[0], x[1])):
        if out and a < out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b), out[-1][2] + [(a, b, tag)])
        else:
            out.append((a, b, [(a, b, tag)]))
    return out


def _gap_message(group: list[tuple[float, float, object]], limit: float) -> str:
    """``no DMX for 2.00 s (universe 1; limit 1 s)`` for one silence; for several that overlap,
    each universe's own silences (DMX kept coming on one while another was silent)."""
    def name(u) -> str:
        if isinstance(u, tuple):  # one source of a universe fed by several
            return f"universe {u[0]} from {source_label(u[1])}"
        return "every universe" if u == "all" else f"universe {u}"

    if len(group) == 1:
        a, b, u = group[0]
        if isinstance(u, tuple):
            return (f"no DMX for {b - a:.2f} s ({name(u)}, while its other sources went on; "
                    f"limit {limit:g} s)")
        return f"no DMX for {b - a:.2f} s ({name(u)}; limit {limit:g} s)"
    by: dict[object, list[tuple[float, float]]] = {}
    for a, b, u in group:
        by.setdefault(u, []).append((a, b))
    parts = [f"{name(u)} for " + ", ".join(f"{b - a:.2f} s ({a:.2f}-{b:.2f} s)" for a, b in spans)
             for u, spans in sorted(by.items(), key=lambda kv: (kv[0] == "all", str(kv[0]).zfill(10)))]
    return f"no DMX on {'; '.join(parts)} (limit {limit:g} s)"


def level_frames(timeline) -> tuple[Iterator[Frame], list[Gap], list]:
    """The level frames of a recording in time order, its gap markers and its counts: a
    :class:`Timeline` in memory, or a ``.showrec`` reader streamed block by block
    (its markers and counts are gathered as the blocks are read: complete once the frames are)."""
    from showrender.formats.showrec import ShowrecReader
    from showrender.pipeline.playback import time_ordered

    if isinstance(timeline, ShowrecReader):
        gaps: list[Gap] = []
        counts: list = []
        return (f for f in time_ordered(timeline, gaps, counts) if f.is_levels), gaps, counts
    return (iter(sorted((f for f in timeline.frames if f.is_levels), key=lambda f: f.t_us)), list(timeline.gaps),
            list(timeline.counts))


@dataclass
class _Universe:
    """What one pass over a universe's frames keeps: O(slots), not O(frames)."""

    last_s: float = 0.0            # the previous frame's time (0: the show's start)
    final_s: float = 0.0           # the last frame's time
    frames: int = 0
    longest: int = 0
    seen: int = 0                  # OR of every frame's slots, as one big integer
    first_s: np.ndarray = field(default_factory=lambda: np.full(MAX_SLOTS, np.inf))  # first non-zero time
    latest: dict = field(default_factory=dict)  # source -> its latest frame (several: the output is merged)
    heard: dict = field(default_factory=dict)   # source -> the time it was last heard from


def dmx_faults(timeline, patch: list[PatchedFixture], models: dict[str, FixtureModel],
               cfg: DmxConfig, cue_at: Callable[[float], str | None] = lambda t: None,
               end_s: float | None = None) -> list[Problem]:
    """Gaps, unpatched data, reserved values and fixtures without data (module docstring).

    One pass over the frames (``timeline`` as :func:`level_frames` takes it), so a
    streamed recording is checked in memory that does not grow with its length; a
    :class:`DmxScan` already fed the frames (``showrender check`` feeds it from the one
    pass that also samples the states) is finished instead of reading them again.
    """
    if isinstance(timeline, DmxScan):
        return timeline.finish(cue_at, end_s)
    if not cfg.enabled:
        return []
    frames, markers, counts = level_frames(timeline)
    scan = DmxScan(patch, models, cfg)
    for f in frames:
        scan.add(f)
    scan.markers, scan.counts = markers, counts
    return scan.finish(cue_at, end_s)


class DmxScan:
    """The DMX-fault pass, fed one level frame at a time in time order (:meth:`add`), then
    turned into problems by :meth:`finish`; ``markers``: the recording's gap markers (a streamed
    file's are complete once its frames are). Memory is O(universes x slots)."""

    def __init__(self, patch: list[PatchedFixture], models: dict[str, FixtureModel], cfg: DmxConfig):
        self.patch, self.cfg = list(patch), cfg
        self.footprint = {fx.id: models[fx.id].mode.footprint for fx in patch if fx.id in models}
        tables = {fx.id: reserved_ranges(models[fx.id]) for fx in patch if cfg.reserved and fx.id in models}
        self.watch: dict[int, list[PatchedFixture]] = {}
        for fx in patch:
            if tables.get(fx.id):
                self.watch.setdefault(fx.universe, []).append(fx)
        self.reserved = {fx.id: _ReservedScan(fx, models[fx.id], tables[fx.id])
                         for fs in self.watch.values() for fx in fs}
        self.state: dict[int, _Universe] = {fx.universe: _Universe() for fx in patch}
        self.silences: list = []
        self.source_silences: list = []  # (start, end, (universe, source)): one source of several
        self._frames_at: dict = {}  # (universe, source) -> the universe's frame count at its last frame
        self.t0: int | None = None
        self.markers: list[Gap] = []
        self.counts: list = []  # the recording's counts: an sACN source's stream-terminated ones

    def add(self, f: Frame) -> None:
        """The next level frame of the recording (times must not go back)."""
        if not self.cfg.enabled:
            return
        if self.t0 is None:
            self.t0 = f.t_us
        t = (f.t_us - self.t0) / 1e6
        u = self.state.get(f.universe)
        if u is None:
            u = self.state[f.universe] = _Universe()
        if t - u.last_s > self.cfg.max_gap_s:
            self.silences.append((u.last_s, t, f.universe))
        u.last_s = u.final_s = t
        u.frames += 1
        heard = u.heard.get(f.source)
        if heard is not None and t - heard > self.cfg.max_gap_s and u.frames - 1 > self._frames_at.get(
                (f.universe, f.source), 0):
            # this source was silent while another kept the universe going (a desk lost, its
            # backup on): the universe's own silences do not show it
            self.source_silences.append((heard, t, (f.universe, f.source)))
        u.heard[f.source] = t
        self._frames_at[(f.universe, f.source)] = u.frames
        u.latest[f.source] = f
        slots = f.slots
        if len(u.latest) > 1:
            # several sources: what the universe outputs is their merge (E1.31 priority, then
            # highest takes precedence), as playback plays it; a losing source's levels never
            # reach a fixture
            slots = _merged(u.latest.values(), f.t_us)
        if len(slots) > u.longest:
            u.longest = len(slots)
        value = int.from_bytes(slots.ljust(MAX_SLOTS, b"\0")[:MAX_SLOTS], "big")
        if value & ~u.seen:  # new bits: some slots may be non-zero for the first time
            fresh = np.frombuffer((value & ~u.seen).to_bytes(MAX_SLOTS, "big"), dtype=np.uint8) > 0
            u.first_s[fresh & np.isinf(u.first_s)] = t
            u.seen |= value
        for fx in self.watch.get(f.universe, ()):
            self.reserved[fx.id].add(slots, t)

    def finish(self, cue_at: Callable[[float], str | None] = lambda t: None,
               end_s: float | None = None) -> list[Problem]:
        cfg, patch, state, footprint = self.cfg, self.patch, self.state, self.footprint
        if not cfg.enabled:
            return []
        silences = list(self.silences)
        t0 = 0 if self.t0 is None else self.t0
        sec = lambda t_us: (t_us - t0) / 1e6  # noqa: E731
        last = max((u.final_s for u in state.values() if u.frames), default=0.0)
        end = max(end_s if end_s is not None else 0.0, last)
        out: list[Problem] = []

        # gaps: between frames (add), after each universe's last frame, and the recorder's markers
        for number, u in state.items():
            if u.frames and end > u.final_s and end - u.final_s > cfg.max_gap_s:
                silences.append((u.final_s, end, number))
            for source, heard in u.heard.items():
                # a source that stopped while others went on, to the universe's last frame
                # (the universe's own silence after it is the one above)
                if u.final_s - heard > cfg.max_gap_s:
                    silences.append((heard, u.final_s, (number, source)))
        silences += self.source_silences
        # an sACN source that said goodbye (E1.31 Stream_Terminated, sent as its last packets:
        # a desk handing over on purpose) stopped, it was not lost; the count has no source,
        # so a termination on its universe within 2.5 s of its last frame stands for it
        ends = [(sec(c.t_us), c.universe) for c in self.counts if c.name == "sacn_terminated"]
        silences = [x for x in silences if not isinstance(x[2], tuple) or not any(
            u == x[2][0] and x[0] - 1e-6 <= t <= x[0] + 2.5 for t, u in ends)]
        # a source's silence inside its universe's own silence is that silence: said once
        whole = [(a, b, tag) for a, b, tag in silences if not isinstance(tag, tuple)]
        silences = [x for x in silences if not isinstance(x[2], tuple) or not any(
            tag == x[2][0] and a <= x[0] and x[1] <= b for a, b, tag in whole)]
        for g in self.markers:
            # the show starts at the first level frame: a marker before it (the recorder waiting
            # for a widget plugged in later) is no gap of the show, and none starts before 0
            a, b = max(0.0, sec(g.start_us)), sec(g.end_us)
            if self.t0 is not None:
                b = min(b, end)
            if b > a:
                silences.append((a, b, g.universe if g.universe is not None else "all"))
        # a universe no fixture is patched on plays no part in the show: its silence (another
        # desk's house lights stopping) is no fault of it; its levels are unpatched_data below
        used = {fx.universe for fx in patch}
        silences = [x for x in silences if (x[2][0] if isinstance(x[2], tuple) else x[2]) in used or x[2] == "all"]
        for a, b, group in _merge(silences):
            # measured: the longest one silence (the group's span is not one: DMX came on some
            # universe during it)
            out.append(Problem(
                "dmx_gap", cfg.severity, cue_at(a), a, b, _gap_message(group, cfg.max_gap_s),
                measured=round(max(e - s for s, e, _ in group), 6), limit=cfg.max_gap_s, unit="s",
            ))

        # unpatched data: slots that ever carried a level where no fixture is patched
        patched = {number: np.zeros(MAX_SLOTS, dtype=bool) for number in state}
        for fx in patch:
            n = footprint.get(fx.id, 1)
            patched[fx.universe][fx.address - 1: fx.address - 1 + n] = True
        for number in sorted(state):
            u = state[number]
            nonzero = np.isfinite(u.first_s)
            for lo, hi in _runs(nonzero & ~patched[number]):
                first = float(u.first_s[lo:hi + 1].min())
                out.append(Problem(
                    "unpatched_data", "warning", cue_at(first), first, u.final_s,
                    f"universe {number} addresses {lo + 1}..{hi + 1} carry levels but no fixture is patched there",
                    measured=float(lo + 1), limit=None, unit="address",
                ))

        # fixtures without data
        for fx in patch:
            n = footprint.get(fx.id, 1)
            u = state[fx.universe]
            if not u.frames:
                why = f"universe {fx.universe} never appears in the DMX"
            elif u.longest < fx.address - 1 + n:
                why = f"universe {fx.universe} frames have at most {u.longest} slots, the fixture needs {fx.address - 1 + n}"
                got = u.longest - (fx.address - 1)
                if got > 0:  # a short frame covers part of its footprint (OLA's partial_frames)
                    out.append(Problem("no_data", cfg.severity, None, 0.0, end,
                                       f"{fx.id} receives only its first {got} of {n} channels: {why}",
                                       fixture=fx.id, unit=""))
                    continue
            else:
                continue
            out.append(Problem("no_data", cfg.severity, None, 0.0, end, f"{fx.id} never receives data: {why}",
                               fixture=fx.id, unit=""))

        for fx in patch:
            if fx.id in self.reserved:
                out += self.reserved[fx.id].problems(cue_at)
        return out


def _merged(latest, t_us: int) -> bytes:
    """One universe's output from its sources' latest frames, as ``merge_state`` merges them
    (the same sources: live, highest priority; equal ones highest-takes-precedence per slot)."""
    best = live_sources(latest, t_us)
    if not best:
        return b""
    best = top_priority(best)
    return best[0].slots if len(best) == 1 else highest_takes_precedence(best)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    return [(int(a), int(b)) for a, b in zip(starts, ends)]


_NOTHING = ("reserved", "unused", "not used", "no function", "nothing", "undefined", "n/a")


def _names_a_state(comment: str) -> bool:
    """A NoFunction range the profile names (``Open``, ``No prism``, ``Stop``): a state the
    fixture is in on purpose, not a value it reserves; one said to be nothing is not."""
    return bool(comment) and not any(word in comment for word in _NOTHING)


def reserved_ranges(model: FixtureModel) -> dict[str, list[tuple[int, int, str]]]:
    """Per channel key of the fixture's mode: reserved ranges (lo, hi, why) at the mode's resolution,
    including the holes no capability covers."""
    out = {}
    for ch in channels_in_mode(model.profile, model.mode):
        offs = model.mode.bytes_of(ch.key)
        if not offs:
            continue
        ranges = sorted(ch.ranges_for(len(offs)), key=lambda r: r[0])
        top = (1 << (8 * len(offs))) - 1
        bad = []
        expect = 0
        for i, (lo, hi, cap) in enumerate(ranges):
            if lo > expect:
                bad.append((expect, lo - 1, "not covered by the profile"))
            inner = 0 < i < len(ranges) - 1
            said = cap.comment.strip().lower()
            if cap.type == "NoFunction" and ("reserved" in said or (inner and not _names_a_state(said))):
                bad.append((lo, hi, f"NoFunction{' (' + cap.comment + ')' if cap.comment else ''}"))
            expect = max(expect, hi + 1)
        if expect <= top:
            bad.append((expect, top, "not covered by the profile"))
        if bad:
            out[ch.key] = bad
    return out


class _ReservedScan:
    """One fixture's reserved values, frame by frame (a frame equal to the last is not read
    again; it only extends the last time of the values it holds)."""

    def __init__(self, fx: PatchedFixture, model: FixtureModel, table: dict[str, list[tuple[int, int, str]]]):
        self.fx, self.model, self.table = fx, model, table
        self.offsets = {key: model.mode.bytes_of(key) for key in table}
        self.n = model.mode.footprint
        self.seen: dict[tuple[str, int], list] = {}  # (channel, range start) -> [first t, last t, value, why, hi]
        self.last: bytes | None = None
        self.active: list[list] = []  # the hits of the last chunk read

    def add(self, slots: bytes, t: float) -> None:
        chunk = slots[self.fx.address - 1: self.fx.address - 1 + self.n]
        if chunk == self.last:
            for hit in self.active:  # held there: the last time goes on (it stayed at 0.0-0.0)
                hit[1] = t
            return
        self.last = chunk
        self.active = []
        for key, offs in self.offsets.items():
            if max(offs) >= len(chunk):
                continue
            v = 0
            for o in offs:
                v = (v << 8) | chunk[o]
            for lo, hi, why in self.table[key]:
                if lo <= v <= hi:
                    hit = self.seen.setdefault((key, lo), [t, t, v, why, hi])
                    hit[1] = t
                    self.active.append(hit)

    def problems(self, cue_at) -> list[Problem]:
        out = []
        for (key, lo), (t_first, t_last, v, why, hi) in self.seen.items():
            name = self.model.profile.channels[key].name
            out.append(Problem(
                "reserved_value", "warning", cue_at(t_first), t_first, t_last,
                f"{self.fx.id} channel {name!r} at {v} (range {lo}..{hi}: {why})",
                fixture=self.fx.id, measured=float(v), limit=None, unit="dmx",
            ))
        return out


def never_lit(states: ShowStates, cfg: DmxConfig, levels: np.ndarray | None = None) -> list[Problem]:
    """Fixtures whose output never rises above ``never_lit_level`` (raw channel blocks, whose
    light is unknown, are never named)."""
    if not cfg.enabled or not cfg.never_lit:
        return []
    levels = states.levels() if levels is None else levels
    peak = levels.max(axis=0) if levels.shape[0] else np.zeros(len(states.fixtures))
    return [Problem("never_lit", "warning", None, 0.0, states.duration_s,
                    f"{fx.id} never lights (peak output {100 * float(peak[x]):.1f} %)",
                    fixture=fx.id, measured=round(float(peak[x]), 6), limit=cfg.never_lit_level, unit="fraction")
            for x, fx in enumerate(states.fixtures) if peak[x] <= cfg.never_lit_level and fx.emits]
