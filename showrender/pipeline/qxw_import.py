"""A QLC+ workspace (read by :mod:`showrender.formats.qlc_qxw`) converted to a show file.

The patch: each fixture whose ``.qxf`` (same manufacturer and model) is in
the folders given, with its mode; QLC+'s Generic dimmer packs as one
``generic/dimmer`` per channel; a fixture with no usable definition (a
user-made fixture, or one the ``.qxf`` reader refuses) as a raw block
``generic/raw-<N>`` of its channel count, patched without a venue light (its
DMX is played and checked, it is not drawn), all listed in one warning.
Venue lights go to the drawn fixtures in patch order; the ones past the
last light are patched without one, with a warning.

The cues: one pass through the chosen chaser (the cue list), each step
flattened into one or more states:

- a Scene: its values; an EFX: an effect (below);
- a Sequence step: the bound scene's channels, at 0 unless the step
  stores a value (QLC+ writes only the non-zero ones);
- a Collection: its members at once; scenes (and collections of them)
  merge, highest value on intensity channels, the later member on the
  others; a member chaser, sequence or EFX runs with that look under each of
  its steps (one per collection; others are left out with a warning);
- a nested Chaser or Sequence: one pass through its steps in place of the
  step, the step's fade in starting it, its own times after; a chaser that
  runs itself is cut there with a warning;
- RGBMatrix, Show, Audio, Video, Script and other functions: left out, one
  warning per function saying what it held.

Each state becomes a cue with raw DMX levels: ``up`` = its fade in;
``down`` = the previous state's fade out (QLC+ fades the leaving step out
while the next fades in); intensity channels that the previous state set
and this one does not go to 0 (the leaving scene releases them), other
channels track. ``SpeedModes`` picks, per time, the chaser's ``Speed``
(``Common``), the step's own (``PerStep``) or the function's (``Default``).
A step's duration includes its fade in (hold = duration - fade in).
Infinite times (4294967294 ms, a cue list waiting for GO) become a 5 s
hold, counted in one warning; a step without duration is held one frame.
A chaser none of whose steps sets a level is refused (nothing to render);
steps that set nothing are named in a warning.

A state running an EFX becomes a cue that moves the EFX's fixtures to
its centre and starts a showrender effect (``docs/show.md``) of the same
shape, size and cycle time; the next step stops it. QLC+'s width and height
are 8-bit DMX either side of the centre, so the effect's size is
``2 x width / 255`` of the fixture's pan range (tilt likewise); serial and
asymmetric propagation spread the fixtures' phases evenly; Leaf becomes a
circle, and a single-shot or ping-pong run order a loop, with a warning.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from showrender.dmx.channels import channel_groups
from showrender.dmx.model import FixtureModel
from showrender.errors import FormatError, ShowrenderError
from showrender.formats.qlc_qxw import (
    INFINITE_HOLD_S,
    INFINITE_MS,
    QlcEfx,
    QlcFunction,
    QlcSpeed,
    QlcStep,
    Workspace,
    qxf_index,
)
from showrender.model.patch import PatchedFixture
from showrender.profiles import RAW_PREFIX, load_profile, raw_mode


# QLC+ algorithm -> showrender effect shape
EFX_SHAPES = {"Circle": "circle", "Eight": "eight", "Line": "line", "Line2": "line", "Diamond": "diamond",
              "Square": "square", "SquareChoppy": "square", "SquareTrue": "square", "Triangle": "triangle",
              "Lissajous": "lissajous"}


def _flow(item: dict) -> str:
    """One YAML flow mapping on a line (integer DMX offsets stay integers, unlike JSON keys)."""
    import yaml

    return yaml.safe_dump(item, default_flow_style=True, width=1 << 20, sort_keys=False).strip()


class _Times:
    """A step's resolved times in seconds; ``waits`` counts the times that were infinite in QLC+."""

    def __init__(self, t: QlcSpeed):
        self.waits = 0
        self.fade_in = self._s(t.fade_in)
        self.fade_out = self._s(t.fade_out)
        self.duration = self._s(t.duration)

    def _s(self, ms: int) -> float:
        if ms >= INFINITE_MS:
            self.waits += 1
            return INFINITE_HOLD_S
        return ms / 1000.0


def _step_times(chaser: QlcFunction, step: QlcStep, fn: QlcFunction | None) -> QlcSpeed:
    out = []
    for key, attr in (("FadeIn", "fade_in"), ("FadeOut", "fade_out"), ("Duration", "duration")):
        mode = chaser.speed_modes.get(key, "Default")
        src = chaser.speed if mode == "Common" else step.speed if mode == "PerStep" else (fn.speed if fn else step.speed)
        out.append(getattr(src, attr))
    return QlcSpeed(*out)


@dataclass
class _State:
    """One cue to write: the QLC+ levels (fixture id -> channel -> value) it sets, or the EFX it runs."""

    label: str
    times: QlcSpeed
    values: dict[int, dict[int, int]] = field(default_factory=dict)
    efx: QlcFunction | None = None


MAX_DEPTH = 16       # chasers in chasers in collections...: deeper than any real workspace
MAX_CUES = 20000     # a 2-hour show at a cue every 0.4 s; an expansion past it is a loop in the file

IMPORTED = "scenes, sequences, collections, chasers and EFX"


def slug(text: str) -> str:
    s = "".join(c if c.isalnum() else " " for c in text).split()
    return "-".join(s).lower() or "fixture"


class _Converter:
    """Patch and cue list of one workspace; every step of the chosen chaser flattened into
    states (:meth:`run`), then written as cues (:meth:`cues`)."""

    def __init__(self, ws: Workspace, folders: list[Path], lights: list[str], rel):
        self.ws = ws
        self.warnings: list[str] = list(ws.warnings)
        self.patch_lines: list[str] = []
        self.entries: dict[int, list[tuple[str, list[int]]]] = {}  # QLC+ fixture id -> (showrender id, channels)
        self.models: dict[str, tuple[FixtureModel, PatchedFixture]] = {}
        self.skipped: set[int] = set()
        self.paletted: dict[int, str] = {}  # scene id -> name, for scenes that apply palettes
        self._patch(folders, lights, rel)

    # -- the patch -----------------------------------------------------------

    def _patch(self, folders: list[Path], lights: list[str], rel) -> None:
        index = qxf_index(folders)
        free = list(lights)
        used: set[str] = set()
        raw: dict[tuple[str, int, str], list[str]] = {}  # (maker and model, channels, why) -> the fixtures' names
        unlit: list[str] = []
        for fx in self.ws.fixtures:
            if fx.manufacturer == "Generic" and fx.model == "Generic":
                parts = [(f"{slug(fx.name)}.{k + 1}", "generic/dimmer", None, fx.address + k, [k])
                         for k in range(fx.channels)]
                source, drawn = "generic/dimmer", True
            else:
                qxf = index.get((fx.manufacturer, fx.model))
                source, mode, drawn, why = (str(qxf) if qxf else None), fx.mode, True, "no definition"
                if qxf is not None:
                    try:
                        prof = load_profile(source)
                    except ShowrenderError as err:  # a definition the .qxf reader refuses
                        source, why = None, f"definition refused: {err}"
                    else:
                        if fx.mode not in [m.name for m in prof.modes]:
                            self.warnings.append(f"fixture {fx.name!r}: mode {fx.mode!r} not in {qxf.name} "
                                                 f"(modes: {', '.join(m.name for m in prof.modes)}); first mode used")
                            mode = prof.modes[0].name
                if source is None:
                    raw.setdefault((f"{fx.manufacturer} {fx.model}", fx.channels, why), []).append(fx.name)
                    source, mode, drawn = f"{RAW_PREFIX}{fx.channels}", raw_mode(fx.channels), False
                    parts = [(slug(fx.name), source, mode, fx.address, list(range(fx.channels)))]
                else:
                    parts = [(slug(fx.name), rel(qxf), mode, fx.address, list(range(fx.channels)))]
            for fid, profile, mode, address, chans in parts:
                while fid in used:
                    fid += "-b"
                used.add(fid)
                light = None
                if drawn:
                    light = free.pop(0) if free else None
                    if light in ("", "-"):  # --lights L1,-,L3: this fixture is patched, not drawn
                        light = None
                    elif light is None:
                        unlit.append(fid)
                item = {"fixture": fid, "profile": profile, "universe": fx.universe, "address": address}
                if mode:
                    item["mode"] = mode
                if light:
                    item["light"] = light
                self.patch_lines.append("  - " + _flow(item))
                self.entries.setdefault(fx.id, []).append((fid, chans))
                pf = PatchedFixture(fid, profile, fx.universe, address, light=light, mode=mode)
                self.models[fid] = (FixtureModel(load_profile(source), mode), pf)
        if raw:
            self.warnings.append(f"{sum(map(len, raw.values()))} fixtures have no usable definition in the folders "
                                 f"given; patched as raw channel blocks (played and checked, not drawn): "
                                 f"{'; '.join(_raw_group(*k, names) for k, names in raw.items())}")
        if unlit:
            self.warnings.append(f"{len(unlit)} fixtures patched without a venue light (the venue has "
                                 f"{len(lights)} lights for {len(lights) + len(unlit)} drawn fixtures; --lights "
                                 f"chooses which are drawn): {', '.join(unlit)}")
        # QLC+ channel numbers of each fixture that are intensities: HTP when collections merge
        self.intensity: dict[int, set[int]] = {}
        self.int_offsets: dict[str, set[int]] = {}  # showrender fixture -> 0-based offsets of its intensity bytes
        for qid, parts in self.entries.items():
            for fid, chans in parts:
                m, pf = self.models[fid]
                offs = {o - (pf.address - 1) for g in channel_groups(pf, m) if g.kind == "intensity" for o in g.offsets}
                self.int_offsets[fid] = offs
                self.intensity.setdefault(qid, set()).update(chans[o] for o in offs if o < len(chans))

    # -- the steps -----------------------------------------------------------

    def _skip(self, fn: QlcFunction, where: str) -> None:
        if fn.id not in self.skipped:
            self.skipped.add(fn.id)
            self.warnings.append(f"{fn.kind} {fn.name!r} (function {fn.id}, {where}) left out: {fn.detail}; "
                                 f"showrender imports {IMPORTED}")

    def _palettes(self, fn: QlcFunction) -> None:
        if fn.palettes and fn.id not in self.paletted:
            self.paletted[fn.id] = f"{fn.name!r} ({len(fn.palettes)})"

    def _merge(self, into: dict[int, dict[int, int]], values: dict[int, dict[int, int]]) -> None:
        """QLC+'s rule when functions run together: highest takes precedence on intensity
        channels, the latest started on the others."""
        for qid, vals in values.items():
            cur = into.setdefault(qid, {})
            htp = self.intensity.get(qid, set())
            for ch, v in vals.items():
                cur[ch] = max(v, cur.get(ch, 0)) if ch in htp else v

    def run(self, chaser: QlcFunction, stack: tuple[int, ...] = ()) -> list[_State]:
        """The states of one pass through ``chaser``'s steps (nested chasers and collections flattened)."""
        if len(stack) >= MAX_DEPTH:
            raise FormatError(self.ws.path, f"function {chaser.id}", f"functions nested deeper than {MAX_DEPTH}")
        stack = stack + (chaser.id,)
        out: list[_State] = []
        for n, step in enumerate(chaser.steps, start=1):
            fn = self.ws.functions.get(step.function)
            times = _step_times(chaser, step, fn)
            label = step.note or (fn.name if fn is not None and step.values is None else f"{chaser.name} {n}")
            if step.values is not None:  # a Sequence step: the bound scene's channels, at 0 unless the step sets them
                values = {qid: {ch: 0 for ch in vals} for qid, vals in (fn.values if fn else {}).items()}
                for qid, vals in step.values.items():
                    values.setdefault(qid, {}).update(vals)
                out.append(_State(label, times, values))
            elif fn is None:
                self.warnings.append(f"{chaser.name!r} step {n}: no function {step.function} in the workspace; left out")
            else:
                out.extend(self._function(fn, times, label, stack, f"step {n} of {chaser.name!r}"))
            if len(out) > MAX_CUES:
                raise FormatError(self.ws.path, f"function {chaser.id}",
                                  f"expands to more than {MAX_CUES} cues (a chaser that runs itself?)")
        return out

    def _function(self, fn: QlcFunction, times: QlcSpeed, label: str, stack: tuple[int, ...],
                  where: str) -> list[_State]:
        if fn.kind == "Scene":
            self._palettes(fn)
            return [_State(label, times, {q: dict(v) for q, v in fn.values.items()})]
        if fn.kind == "EFX":
            return [_State(label, times, efx=fn)]
        if fn.kind in ("Chaser", "Sequence"):
            if fn.id in stack:
                self.warnings.append(f"{fn.kind} {fn.name!r} runs itself ({where}); the inner run left out")
                return []
            inner = self.run(fn, stack)
            if inner:  # the step's own fade in starts the nested run
                inner[0].times = QlcSpeed(times.fade_in, inner[0].times.fade_out, inner[0].times.duration)
            if label != fn.name:  # a cue-list note names the step: keep it on each cue of the run
                for st in inner:
                    st.label = f"{label} / {st.label}"
            return inner
        if fn.kind == "Collection":
            if fn.id in stack:
                self.warnings.append(f"Collection {fn.name!r} runs itself ({where}); the inner run left out")
                return []
            return self._collection(fn, times, label, stack, where)
        self._skip(fn, where)
        return []

    def _collection(self, fn: QlcFunction, times: QlcSpeed, label: str, stack: tuple[int, ...],
                    where: str) -> list[_State]:
        """A Collection runs its members at once: scenes (and collections of scenes) merge into
        one look; a member chaser's steps each become a cue with that look under them."""
        static: dict[int, dict[int, int]] = {}
        moving: list[_State] | None = None
        todo, seen = list(fn.steps), {fn.id}
        while todo:
            member = self.ws.functions.get(todo.pop(0).function)
            if member is None or member.id in seen:
                continue
            seen.add(member.id)
            if member.kind == "Scene":
                self._palettes(member)
                self._merge(static, member.values)
            elif member.kind == "Collection":
                todo.extend(member.steps)
            elif member.kind in ("Chaser", "Sequence", "EFX") and moving is None:
                moving = self._function(member, times, label, stack + (fn.id,), f"in collection {fn.name!r}")
            elif member.kind in ("Chaser", "Sequence", "EFX"):
                self.warnings.append(f"collection {fn.name!r}: {member.kind} {member.name!r} left out (one "
                                     f"chaser or EFX per collection is imported)")
            else:
                self._skip(member, f"in collection {fn.name!r}")
        if not moving:
            return [_State(label, times, static)]
        for st in moving:
            if st.efx is None:
                merged: dict[int, dict[int, int]] = {q: dict(v) for q, v in static.items()}
                self._merge(merged, st.values)
                st.values = merged
            st.label = f"{label}: {st.label}" if st.label != label else label
        return moving


def pick_chaser(ws: Workspace, chaser: str | None) -> QlcFunction:
    """The chaser (or sequence) named or numbered ``chaser``; ``None``: the chaser with the most steps."""
    chasers = ws.chasers()
    if chaser is None:
        if not chasers:
            raise FormatError(ws.path, None, "the workspace has no chaser or cue list to import")
        return max(chasers, key=lambda c: len(c.steps))  # max keeps the first of equals
    chosen = next((c for c in ws.functions.values() if c.kind in ("Chaser", "Sequence")
                   and (c.name == chaser or str(c.id) == chaser)), None)
    if chosen is None:
        raise FormatError(ws.path, "chaser", f"no chaser {chaser!r} (chasers: "
                          f"{', '.join(c.name for c in chasers) or 'none'})")
    return chosen


def workspace_show(ws: Workspace, out: Path, venue: Path, chaser: str | None, folders: list[Path],
                   lights: list[str], fps: float = 30.0, name: str | None = None) -> tuple[str, list[str]]:
    """A show YAML (text) for ``ws`` and warnings, for writing at ``out``.

    Paths in it (venue, profiles) are written relative to ``out``'s folder.
    ``lights`` are the venue light ids given to the drawn fixtures in patch order
    (``-`` or an empty entry: that fixture patched without a light). ``chaser`` is a
    chaser's (or sequence's) name or ID; ``None`` picks the chaser with the most steps.
    """
    chosen = pick_chaser(ws, chaser)
    rel = lambda p: os.path.relpath(p, out.parent)  # noqa: E731
    conv = _Converter(ws, folders, lights, rel)
    warnings = conv.warnings
    states = conv.run(chosen)
    cue_lines = []
    previous: dict[str, dict[int, int]] = {}
    prev_fade_out = 0.0
    running: set[str] = set()  # fixtures an EFX step moves
    waits, zero, empty = 0, [], []
    for n, st in enumerate(states, start=1):
        t = _Times(st.times)
        waits += t.waits
        hold = max(0.0, t.duration - t.fade_in)
        if t.duration == 0:
            hold = 1.0 / fps
            zero.append(n)
        levels: dict[str, dict[int, int]] = {}
        for qid, vals in st.values.items():
            for fid, chans in conv.entries.get(qid, []):
                for k, ch in enumerate(chans):
                    if ch in vals:
                        levels.setdefault(fid, {})[k + 1] = vals[ch]
        if st.efx is not None:
            cue, running = _efx_cue(n, st.efx, t.fade_in, hold, prev_fade_out, conv.entries, conv.models, running,
                                    warnings)
            cue["label"] = st.label
            for fid, v in levels.items():  # a collection's scenes under its EFX
                cue["levels"].setdefault(fid, {"dmx": v})
            cue_lines.append("  - " + _flow(cue))
            prev_fade_out = t.fade_out
            continue
        if not st.values:
            empty.append(f"{n} ({st.label})")
        for fid, vals in previous.items():  # the leaving scene releases its intensities
            for off in vals:
                if off - 1 in conv.int_offsets[fid] and off not in levels.get(fid, {}):
                    levels.setdefault(fid, {})[off] = 0
        previous = {fid: dict(v) for fid, v in levels.items() if any(v.values())}
        cue = {"cue": n, "label": st.label, "up": t.fade_in, "down": prev_fade_out, "hold": round(hold, 6),
               "levels": {fid: {"dmx": v} for fid, v in levels.items()}}
        if running:  # the EFX before this scene stops
            cue["effects"] = {fid: "off" for fid in sorted(running)}
            running = set()
        cue_lines.append("  - " + _flow(cue))
        prev_fade_out = t.fade_out
    if not cue_lines:
        raise FormatError(ws.path, "chaser", f"chaser {chosen.name!r} has no step showrender can import "
                          f"({IMPORTED})")
    if len(empty) == len(states):
        raise FormatError(ws.path, "chaser", f"no step of chaser {chosen.name!r} sets a level: nothing to render")
    if empty:
        warnings.append(f"{len(empty)} steps set no level in QLC+ and release the previous step's intensities: "
                        f"{_few(empty)}")
    if conv.paletted:
        warnings.append(f"{len(conv.paletted)} scenes apply QLC+ palettes (number of palettes in brackets), which "
                        f"are not imported; only their own channel values are: {_few(list(conv.paletted.values()))}")
    if waits:
        warnings.append(f"{waits} step times are infinite in QLC+ (the step waits for GO); each held "
                        f"{INFINITE_HOLD_S:g} s")
    if zero:
        warnings.append(f"{len(zero)} steps have no duration in QLC+; each held for one frame (cues {_few(zero)})")
    text = "\n".join([
        f"# Imported from the QLC+ workspace {ws.path.name}, chaser {chosen.name!r} (showrender show import-qxw).",
        "showrender: 1",
        f"name: {json.dumps(name or slug(ws.path.stem))}",
        f"venue: {json.dumps(rel(venue))}",
        f"fps: {fps:g}",
        "patch:", *conv.patch_lines,
        "cues:", *cue_lines, "",
    ])
    return text, warnings


def _few(items: list, n: int = 12) -> str:
    head = ", ".join(str(i) for i in items[:n])
    return head + (f" and {len(items) - n} more" if len(items) > n else "")


def _efx_cue(n: int, fn: QlcFunction, fade_in: float, hold: float, fade_out: float, entries, models,
             running: set[str], warnings: list[str]) -> tuple[dict, set[str]]:
    """The cue of a chaser step that runs an EFX: each of its fixtures moved to the
    EFX's centre (QLC+'s axis offsets) with a showrender effect of the same shape, size
    (QLC+'s width and height are 8-bit DMX either side of the centre) and period; the
    fixtures of an EFX before it that this one does not move stop."""
    e = fn.efx or QlcEfx()
    shape = EFX_SHAPES.get(e.algorithm)
    if shape is None:
        warnings.append(f"step {n} ({fn.name}): EFX algorithm {e.algorithm!r} has no showrender shape; a circle is used")
        shape = "circle"
    if e.run_order != "Loop":
        warnings.append(f"step {n} ({fn.name}): EFX run order {e.run_order} is rendered as a loop")
    period = fn.speed.duration / 1000.0
    if not 0 < period < INFINITE_MS / 1000.0:
        warnings.append(f"step {n} ({fn.name}): EFX without a finite cycle time; 4 s used")
        period = 4.0
    moved = [(fid, rev) for qid, rev in e.fixtures for fid, _ in entries.get(qid, [])]
    levels, effects = {}, {}
    for i, (fid, rev) in enumerate(moved):
        model = models[fid][0]
        if not (model.has("Pan") and model.has("Tilt")):
            warnings.append(f"step {n} ({fn.name}): {fid} has no pan and tilt; left out of the EFX")
            continue
        levels[fid] = {"pan_deg": round((e.x_offset / 255.0 - 0.5) * model.pan_range, 4),
                       "tilt_deg": round((e.y_offset / 255.0 - 0.5) * model.tilt_range, 4)}
        effect = {"shape": shape, "width_deg": round(2 * e.width / 255.0 * model.pan_range, 4),
                  "height_deg": round(2 * e.height / 255.0 * model.tilt_range, 4), "period_s": period,
                  "phase_deg": 0.0 if e.propagation == "Parallel" else round(360.0 * i / len(moved), 4),
                  "rotation_deg": float(e.rotation), "reverse": e.reverse != rev}
        if shape == "lissajous":
            effect["ratio"] = [max(1, e.x_frequency), max(1, e.y_frequency)]
        effects[fid] = effect
    for fid in sorted(running - set(effects)):
        effects[fid] = "off"
    cue = {"cue": n, "label": fn.name, "up": fade_in, "down": fade_out, "move": fade_in, "hold": round(hold, 6),
           "levels": levels, "effects": effects}
    return cue, {fid for fid, v in effects.items() if v != "off"}


def _raw_group(model: str, channels: int, why: str, names: list[str]) -> str:
    """One model's fixtures in the raw-block warning: by name when alone, else counted with the first three
    (surfacetesting.qxw has 96 of one user fixture: listing each made a line of 8,000 characters)."""
    if len(names) == 1:
        return f"{names[0]} ({model}, {channels} ch: {why})"
    more = f" and {len(names) - 3} more" if len(names) > 3 else ""
    return f"{len(names)} x {model} ({channels} ch: {why}): {', '.join(names[:3])}{more}"

