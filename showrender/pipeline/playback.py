"""Playback: a programmed cue list -> the DMX a desk would send, and recordings -> cues.

A cue's levels are encoded into each fixture's DMX through the fixture
model's inverse mapping (``FixtureModel.encode``) starting from the
previous cue's DMX, so whatever a cue does not touch tracks. Between two
cues every channel (16-bit channels as one composed value) fades on its
own clock after the cue's delay:

- intensity channels (``Intensity``; the emitters of a fixture without a
  dimmer) rising take the cue's ``up`` time, falling its ``down`` time;
- other continuous attributes (pan, tilt, zoom, colour mixing, iris,
  frost, focus, indexed rotation) take ``move`` (latest takes precedence:
  the cue's value replaces the previous one);
- discrete attributes (wheel slots, shutter/strobe, prism, anything else)
  snap when the transition starts.

Fades are linear in DMX value, rounded to the nearest step. Show time 0 is
cue 1's GO; frame ``i`` is at ``i / fps``. The result is a
:class:`DmxShow`: state at any time, the transitions and holds as
:class:`Segment` s, and the same DMX as a :class:`Timeline` (what a
recording of the desk would hold).

Recorded timelines are split into cues by :func:`split_states`: a state
stable for at least ``min_hold_s`` is a hold, the frames between holds
are transitions.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import fields
from pathlib import Path
from typing import Callable, Iterable, Iterator

from showrender.errors import FormatError, NotMine
from showrender.dmx.channels import channel_groups
from showrender.dmx.model import BeamTarget, FixtureModel
from showrender.model.show import Cue, Effect, Segment, Show
from showrender.model.timeline import MAX_SLOTS, Frame, Timeline, merge_state
from showrender.pipeline.effects import pan_tilt_offset

# A cue's physical levels are exactly a BeamTarget's fields (plus the mark
# name and raw DMX); copying by field name keeps the two from drifting.
_TARGET_FIELDS = fields(BeamTarget)

Levels = dict[int, bytes]  # universe -> 512 slots


def fixture_models(show: Show, positions: dict[str, tuple[float, float, float]]) -> dict[str, FixtureModel]:
    """One physical model per patched fixture, positioned at its venue light."""
    from showrender.errors import ShowrenderError, UnknownDimmerCurve, UnknownMode
    from showrender.profiles import load_profile

    base = show.path.parent
    out = {}
    for i, fx in enumerate(show.patch):
        try:
            profile = load_profile(fx.profile, base=base)
        except ShowrenderError as err:
            raise FormatError(show.path, f"patch[{i}].profile", str(err)) from None
        try:
            out[fx.id] = FixtureModel(profile, fx.mode, mounting=fx.mounting,
                                      position=positions.get(fx.light or "", (0.0, 0.0, 0.0)),
                                      output_cd=fx.output_cd, dimmer_curve=fx.dimmer_curve)
        except UnknownMode as err:
            raise FormatError(show.path, f"patch[{i}].mode", str(err)) from None
        except UnknownDimmerCurve as err:
            raise FormatError(show.path, f"patch[{i}].dimmer_curve", str(err)) from None
    check_addresses(show, out)
    return out


def check_addresses(show: Show, models: dict[str, FixtureModel]) -> None:
    """Refuse a patch whose footprints overlap or run past 512, naming the fixture and the
    show file's line: two fixtures on one address would each read the other's DMX (a gobo
    slot out of a pan byte...), and the render would stop later at some symptom of it."""
    from showrender.model.patch import check_patch

    footprints = {fx.id: models[fx.id].mode.footprint for fx in show.patch if fx.id in models}
    problems = [p for p in check_patch(list(show.patch), footprints) if p.field == "address"]
    if not problems:
        return
    first = problems[0]
    i = next(k for k, fx in enumerate(show.patch) if fx.id == first.fixture)
    fx = show.patch[i]
    field = f"patch[{i}].address"
    try:
        from showrender.formats.yaml_fields import load_yaml

        _, lines = load_yaml(show.path, "show file")
        line = lines.get(field) or lines.get(f"patch[{i}]")
    except (FormatError, OSError):
        line = None
    more = f" (and {len(problems) - 1} more patch problem(s): showrender patch check lists them)" if len(problems) > 1 else ""
    raise FormatError(show.path, f"line {line}: {field}" if line else field,
                      f"{fx.id} at {fx.universe}.{fx.address} ({footprints.get(fx.id)} channels): {first.message}{more}")


def _value(slots: bytes | bytearray, offsets: tuple[int, ...]) -> int:
    v = 0
    for o in offsets:
        v = (v << 8) | slots[o]
    return v


def _put(slots: bytearray, offsets: tuple[int, ...], value: int) -> None:
    n = len(offsets)
    for i, o in enumerate(offsets):
        slots[o] = (value >> (8 * (n - 1 - i))) & 0xFF


class DmxShow:
    """A cue list played back: DMX state at any time, cue times, segments.

    Args:
        show: a show with ``cues``.
        models: fixture id -> FixtureModel (see :func:`fixture_models`).
    """

    def __init__(self, show: Show, models: dict[str, FixtureModel]):
        self.show = show
        self.fps = show.fps
        self.cues = list(show.cues)
        self.warnings: list[str] = []
        self.groups = [g for fx in show.patch for g in channel_groups(fx, models[fx.id])]
        universes = sorted({fx.universe for fx in show.patch})
        start = {u: bytearray(MAX_SLOTS) for u in universes}
        current = {}
        for fx in show.patch:
            current[fx.id] = models[fx.id].defaults()
            start[fx.universe][fx.address - 1: fx.address - 1 + len(current[fx.id])] = current[fx.id]
        self.states: list[Levels] = [{u: bytes(b) for u, b in start.items()}]
        by_id = {fx.id: fx for fx in show.patch}
        for k, cue in enumerate(self.cues):
            state = {u: bytearray(b) for u, b in self.states[-1].items()}
            for fid, lv in cue.levels.items():
                fx, model = by_id[fid], models[fid]
                target = BeamTarget(**{f.name: getattr(lv, f.name) for f in _TARGET_FIELDS})
                dmx, warns = model.encode(target, bytes(current[fid]))
                for offset, value in lv.dmx.items():
                    if offset > len(dmx):
                        raise FormatError(show.path, f"line {cue.line}: cue {cue.number_text}: levels.{fid}.dmx.{offset}",
                                          f"{fid} has {len(dmx)} channels ({fx.profile})")
                    dmx[offset - 1] = value
                current[fid] = dmx
                state[fx.universe][fx.address - 1: fx.address - 1 + len(dmx)] = dmx
                for w in warns:
                    self.warnings.append(f"cue {cue.number_text}: {fid}: {w}")
            self.states.append({u: bytes(b) for u, b in state.items()})
        # cue timing: GO, fade start, fade end
        self.go: list[float] = []
        self.fade_start: list[float] = []
        self.fade_end: list[float] = []
        t = 0.0
        for k, cue in enumerate(self.cues):
            self.go.append(t)
            dur = self._duration(k)
            self.fade_start.append(t + cue.delay)
            self.fade_end.append(t + cue.delay + dur)
            t = t + cue.follow if cue.follow is not None else t + cue.delay + dur + cue.hold
        self.end_s = t
        self.models = models
        self._by_id = by_id
        self._effect_changes = self._effects()
        self._effect_times = [c[0] for c in self._effect_changes]
        self._base_pan_tilt: dict[tuple[str, bytes], tuple[float, float]] = {}

    def _effects(self) -> list[tuple[float, dict[str, tuple[Effect, float]]]]:
        """``(time, running effects)`` after each cue that changes them, in time order: a
        cue's effects start at its fade start; one given again unchanged keeps running."""
        changes: list[tuple[float, dict[str, tuple[Effect, float]]]] = []
        running: dict[str, tuple[Effect, float]] = {}
        for k in sorted(range(len(self.cues)), key=lambda k: self.fade_start[k]):
            cue = self.cues[k]
            if not cue.effects:
                continue
            running = dict(running)
            for fid, effect in cue.effects.items():
                if effect is None:
                    running.pop(fid, None)
                elif not (self.models[fid].has("Pan") and self.models[fid].has("Tilt")):
                    self.warnings.append(f"cue {cue.number_text}: {fid}: an effect needs pan and tilt; left out")
                elif fid not in running or running[fid][0] != effect:
                    running[fid] = (effect, self.fade_start[k])
            changes.append((self.fade_start[k], running))
        return changes

    def effects_at(self, t: float) -> dict[str, tuple[Effect, float]]:
        """The effects running at show time ``t``: fixture -> (effect, start time)."""
        k = bisect_right(self._effect_times, t + 1e-9) - 1
        return self._effect_changes[k][1] if k >= 0 else {}

    def moving_at(self, t: float) -> bool:
        """Whether an effect moves some fixture at ``t`` (a hold then is live)."""
        return bool(self.effects_at(t))

    def _duration(self, k: int) -> float:
        cue, a, b = self.cues[k], self.states[k], self.states[k + 1]
        dur = 0.0
        for g in self.groups:
            va, vb = _value(a[g.universe], g.offsets), _value(b[g.universe], g.offsets)
            if va != vb:
                dur = max(dur, self._time(cue, g.kind, va, vb))
        return dur

    @staticmethod
    def _time(cue: Cue, kind: str, va: int, vb: int) -> float:
        if kind == "intensity":
            return cue.up if vb > va else cue.down
        return cue.move if kind == "fade" else 0.0

    @property
    def frame_count(self) -> int:
        return max(0, math.ceil(self.end_s * self.fps - 1e-6))

    def cue_index_at(self, t: float) -> int:
        """Index of the last cue whose GO is at or before ``t`` (-1 before the first)."""
        return bisect_right(self.go, t + 1e-9) - 1

    def state_at(self, t: float) -> Levels:
        """The DMX output at show time ``t`` (seconds), running effects included."""
        state = self._cue_state_at(t)
        running = self.effects_at(t)
        if not running:
            return state
        out = {u: bytearray(v) for u, v in state.items()}
        for fid, (effect, start) in running.items():
            fx, model = self._by_id[fid], self.models[fid]
            a, n = fx.address - 1, model.mode.footprint
            slots = bytes(out[fx.universe][a:a + n])
            base = self._base_pan_tilt.get((fid, slots))
            if base is None:  # the cues' pan/tilt: the same through a hold, so kept
                if len(self._base_pan_tilt) > 4096:
                    self._base_pan_tilt.clear()
                beam = model.evaluate(slots)
                base = self._base_pan_tilt[(fid, slots)] = (beam.pan_deg, beam.tilt_deg)
            dpan, dtilt = pan_tilt_offset(effect, t - start)
            pan = min(max(base[0] + dpan, -model.pan_range / 2), model.pan_range / 2)
            tilt = min(max(base[1] + dtilt, -model.tilt_range / 2), model.tilt_range / 2)
            dmx, _ = model.encode(BeamTarget(pan_deg=pan, tilt_deg=tilt), slots)
            out[fx.universe][a:a + n] = dmx
        return {u: bytes(v) for u, v in out.items()}

    def _cue_state_at(self, t: float) -> Levels:
        """The cues' DMX at ``t``, before effects."""
        k = self.cue_index_at(t)
        if k < 0:
            return dict(self.states[0])
        cue, a, b = self.cues[k], self.states[k], self.states[k + 1]
        local = t - self.fade_start[k]
        if local >= self.fade_end[k] - self.fade_start[k]:
            return dict(b)
        out = {u: bytearray(v) for u, v in a.items()}
        for g in self.groups:
            va, vb = _value(a[g.universe], g.offsets), _value(b[g.universe], g.offsets)
            if va == vb:
                continue
            span = self._time(cue, g.kind, va, vb)
            p = (1.0 if local >= 0 else 0.0) if span <= 0 else min(max(local / span, 0.0), 1.0)
            _put(out[g.universe], g.offsets, int(round(va + (vb - va) * p)))
        return {u: bytes(v) for u, v in out.items()}

    def segments(self) -> list[Segment]:
        """Holds and transitions in frame order, covering ``[0, frame_count)``."""
        n = self.frame_count
        first = lambda t: min(n, max(0, math.ceil(t * self.fps - 1e-6)))  # noqa: E731  first frame at or after t
        out: list[Segment] = []
        cursor = 0
        for k, cue in enumerate(self.cues):
            a, b = first(self.fade_start[k]), first(self.fade_end[k])
            if a > cursor:  # before the first fade (a delay of cue 1): the starting state
                out.append(Segment("hold", self.cues[k - 1].number_text if k else "0",
                                   self.cues[k - 1].label if k else "(before the first cue)", cursor, a))
            if b > a:
                out.append(Segment("transition", cue.number_text, cue.label, a, b))
            cursor = max(cursor, b)
            nxt = first(self.fade_start[k + 1]) if k + 1 < len(self.cues) else n
            if nxt > cursor:
                out.append(Segment("hold", cue.number_text, cue.label, cursor, nxt))
                cursor = nxt
        return out

    def timeline(self, rate_hz: float | None = None) -> Timeline:
        """The DMX as a recording would hold it: one full frame per universe every
        ``1 / rate_hz`` s (default: the show's fps), source ``showrender:playback``."""
        rate = rate_hz or self.fps
        frames = []
        count = max(1, math.ceil(self.end_s * rate - 1e-6)) + 1
        for i in range(count):
            t = min(i / rate, self.end_s)
            state = self.state_at(t)
            for u in sorted(state):
                frames.append(Frame(int(round(t * 1e6)), u, state[u], source="showrender:playback"))
        return Timeline(frames=frames, meta={"source_format": "showrender cue list", "show": self.show.name})


class TimelineSampler:
    """Merged DMX of a recording at increasing times, without re-merging from the start.

    The recording is a :class:`Timeline` in memory or an open
    :class:`~showrender.formats.showrec.ShowrecReader`, which is streamed:
    blocks are decoded as the time reaches them and dropped once passed, so
    a render of a 2-hour recording holds a few blocks, not 1.3 million
    frames. Universes the patch uses but the recording lacks are all zeros.

    ``tap``, when set (before the first :meth:`state_at`), is called with every
    level frame as the pass reaches it, and :meth:`drain` feeds it the frames
    after the last sampled time: a second consumer (``showrender check``'s DMX
    faults) reads the same decode instead of decoding the file again. ``gaps``
    collects a streamed file's gap markers as its blocks are decoded.
    """

    def __init__(self, timeline, universes: Iterable[int]):
        from showrender.formats.showrec import ShowrecReader

        self.timeline = timeline
        self.tap: Callable[[Frame], None] | None = None
        self.gaps: list = [] if isinstance(timeline, ShowrecReader) else list(getattr(timeline, "gaps", ()))
        self.counts: list = [] if isinstance(timeline, ShowrecReader) else list(getattr(timeline, "counts", ()))
        if isinstance(timeline, ShowrecReader):
            reader = timeline
            self._open = lambda: (f for f in time_ordered(reader, self._pass_gaps(), self._pass_counts()) if f.is_levels)
            first = next((f for f in time_ordered(reader) if f.is_levels), None)
            self.t0 = first.t_us if first is not None else 0
            self.t_end = max((f.t_us for f in _last_level_frames(reader)), default=self.t0)
        else:
            frames = sorted((f for f in timeline.frames if f.is_levels), key=lambda f: f.t_us)
            self._open = lambda: iter(frames)
            self.t0 = frames[0].t_us if frames else 0
            self.t_end = frames[-1].t_us if frames else 0
        self.universes = sorted(set(universes))
        self._restart()

    def _pass_gaps(self) -> list:
        self.gaps = []  # a new pass gathers the markers again
        return self.gaps

    def _pass_counts(self) -> list:
        self.counts = []  # and the counts (an sACN source's stream-terminated, ...)
        return self.counts

    def _restart(self) -> None:
        self._frames = self._open()
        self._pending = next(self._frames, None)
        self._latest: dict[tuple[int, str], Frame] = {}
        self._last_t: int | None = None

    @property
    def duration_s(self) -> float:
        return (self.t_end - self.t0) / 1e6

    def state_at(self, t: float) -> Levels:
        """State ``t`` seconds after the recording's first level frame (times must not go back
        between calls, except to restart from 0)."""
        t_us = self.t0 + int(round(t * 1e6))
        if self._last_t is not None and t_us < self._last_t:
            self._restart()
        self._last_t = t_us
        tap = self.tap
        while self._pending is not None and self._pending.t_us <= t_us:
            f = self._pending
            self._latest[(f.universe, f.source)] = f
            if tap is not None:
                tap(f)
            self._pending = next(self._frames, None)
        merged = merge_state(self._latest.values(), t_us).levels
        return {u: bytes(merged.get(u, b"")).ljust(MAX_SLOTS, b"\0")[:MAX_SLOTS] for u in self.universes}

    def drain(self) -> None:
        """Feed :attr:`tap` the level frames the samples have not reached (the pass's end)."""
        while self._pending is not None:
            if self.tap is not None:
                self.tap(self._pending)
            self._pending = next(self._frames, None)


def time_ordered(reader, gaps: list | None = None, counts: list | None = None) -> Iterator[Frame]:
    """Every frame of a ``.showrec`` in time order, decoding blocks lazily (and each
    block's gap markers into ``gaps``, when given): ``ShowrecReader.iter_time_ordered``,
    the one implementation, which ``timeline info`` streams through too."""
    return reader.iter_time_ordered(gaps, counts)


def _last_level_frames(reader) -> list[Frame]:
    """Enough level frames to hold the recording's last one, latest blocks first."""
    found: list[Frame] = []
    for info in sorted(reader.blocks, key=lambda b: b.last_us, reverse=True):
        if found and info.last_us <= max(f.t_us for f in found):
            break
        found += [f for f in reader.read_block(info)[0] if f.is_levels]
    return found


def split_states(states: Iterator[Levels] | list[Levels], fps: float, min_hold_s: float,
                 key: Callable[[Levels], object] | None = None) -> list[Segment]:
    """Split per-frame DMX states into holds (stable at least ``min_hold_s``) and transitions.

    Holds are numbered 1, 2, ... in order; each transition is labelled with
    the hold it leads to (a trailing one with the number after the last).
    ``key`` reduces a state to what matters (default: the whole state).
    """
    key = key or (lambda s: tuple(sorted(s.items())))
    runs: list[list[int]] = []  # [start, stop] of equal states
    last = object()
    n = 0
    for i, s in enumerate(states):
        k = key(s)
        if runs and k == last:
            runs[-1][1] = i + 1
        else:
            runs.append([i, i + 1])
            last = k
        n = i + 1
    min_frames = max(1, math.ceil(min_hold_s * fps - 1e-6))
    holds = [(a, b) for a, b in runs if b - a >= min_frames]
    out: list[Segment] = []
    cursor = 0
    for number, (a, b) in enumerate(holds, start=1):
        if a > cursor:
            out.append(Segment("transition", str(number), "", cursor, a))
        out.append(Segment("hold", str(number), "", a, b))
        cursor = b
    if cursor < n:
        out.append(Segment("transition", str(len(holds) + 1), "(to the end)", cursor, n))
    return out


def open_timeline(path: Path):
    """A recording for :class:`TimelineSampler`: a ``.showrec`` streamed through its
    reader (its ``warnings`` grow as blocks are decoded), any other format read whole."""
    if path.suffix.lower() == ".showrec":
        from showrender.formats.showrec import ShowrecReader

        if not path.is_file():
            raise FormatError(path, None, "no such timeline file")
        try:
            return ShowrecReader(path)
        except NotMine:
            # named .showrec but not one by content (an empty file, a CSV or capture renamed):
            # read by what it holds, as `timeline info` does, or refused with the formats tried
            return load_timeline(path)
        except OSError as err:
            raise FormatError(path, None, f"cannot read: {err.strerror or err}") from None
    return load_timeline(path)


def load_timeline(path: Path) -> Timeline:
    from showrender.formats import load_all
    from showrender.formats.registry import registry

    load_all()
    if path.is_file() and path.stat().st_size == 0:  # nobody's format (as `timeline info` says)
        raise FormatError(path, None, "file is empty (0 bytes), expected a timeline (.showrec, pcap, OLA show, CSV)")
    return registry("timeline").read(path)


def describe_segments(segments: list[Segment], fps: float) -> list[str]:
    """One line per segment: kind, cue, frames and times (for printing and cues.txt)."""
    lines = []
    for s in segments:
        lines.append(f"{s.kind:<10} cue {s.cue:<6} frames {s.start:>6}-{s.stop - 1:<6} "
                     f"{s.start / fps:9.3f}-{s.stop / fps:9.3f} s  {s.label}".rstrip())
    return lines
