"""QLC+ workspaces (``.qxw``) as shows: fixtures, scenes and one chaser's steps.

Parsed with defusedxml (the empty ``<!DOCTYPE Workspace>`` is allowed,
entities and external references are not). What is read:

- ``Engine/Fixture``: manufacturer, model, mode, name, universe and
  address (both 0-based in QLC+, 1-based here), channel count. The profile
  is the ``.qxf`` whose manufacturer and model match, found in the folders
  given; QLC+'s ``Generic``/``Generic`` dimmer packs become one
  ``generic/dimmer`` per channel (``<name>.1``, ``<name>.2``...).
- ``Function Type="Scene"``: ``FixtureVal`` lists ``channel,value,...``
  (0-based channel within the fixture) and the scene's ``Speed``.
- ``Function Type="EFX"``: algorithm, width, height, rotation, the X/Y
  axis offsets and frequencies, direction, propagation, run order and its
  fixtures (each maybe reversed). A chaser step running an EFX becomes a
  cue that moves the EFX's fixtures to its centre and starts a showrender
  effect (``docs/show.md``) of the same shape, size and cycle time; the
  next step stops it. QLC+'s width and height are 8-bit DMX either side of
  the centre, so the effect's size is ``2 x width / 255`` of the fixture's
  pan range (tilt likewise); serial and asymmetric propagation spread the
  fixtures' phases evenly; Leaf becomes a circle, and a single-shot or
  ping-pong run order a loop, with a warning.
- ``Function Type="Chaser"`` (a cue list is a chaser in QLC+): its steps in
  order, each with fade in, hold and fade out. ``SpeedModes`` picks, per
  time, the chaser's ``Speed`` (``Common``), the step's own (``PerStep``)
  or the scene's (``Default``). A step's ``Duration`` includes its fade in
  (QLC+ 4 shows hold = duration - fade in). Infinite times
  (4294967294 ms) become a 5 s hold with a warning.

Each step becomes a cue with raw DMX levels: cue ``n`` = step ``n``;
``up`` = the step's fade in; ``down`` = the previous step's fade out (QLC+
fades the leaving step out while the next fades in); intensity channels
that the previous step set and this one does not go to 0 (the leaving
scene releases them), other channels track. One pass through the steps is
rendered (a looping chaser is shown once).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from defusedxml import ElementTree as SafeET
from defusedxml.common import DefusedXmlException

from showrender.errors import FormatError, NotMine
from showrender.formats.registry import Format, registry

INFINITE_MS = 4294967294
INFINITE_HOLD_S = 5.0


@dataclass
class QlcFixture:
    id: int
    manufacturer: str
    model: str
    mode: str
    name: str
    universe: int   # 1-based
    address: int    # 1-based
    channels: int


@dataclass
class QlcSpeed:
    fade_in: int = 0
    fade_out: int = 0
    duration: int = 0


@dataclass
class QlcStep:
    function: int
    speed: QlcSpeed


@dataclass
class QlcFunction:
    id: int
    kind: str
    name: str
    speed: QlcSpeed
    values: dict[int, dict[int, int]] = field(default_factory=dict)  # fixture id -> channel -> value
    steps: list[QlcStep] = field(default_factory=list)
    speed_modes: dict[str, str] = field(default_factory=dict)
    efx: QlcEfx | None = None


@dataclass
class QlcEfx:
    """An EFX function's movement: QLC+ works in 8-bit pan/tilt DMX units (offset 0..255,
    width and height 0..127 either side of it)."""

    algorithm: str = "Circle"
    width: int = 127
    height: int = 127
    rotation: int = 0
    x_offset: int = 127
    y_offset: int = 127
    x_frequency: int = 1
    y_frequency: int = 1
    reverse: bool = False
    propagation: str = "Parallel"
    run_order: str = "Loop"
    fixtures: list[tuple[int, bool]] = field(default_factory=list)  # (fixture id, reversed)


@dataclass
class Workspace:
    path: Path
    fixtures: list[QlcFixture]
    functions: dict[int, QlcFunction]
    warnings: list[str] = field(default_factory=list)

    def chasers(self) -> list[QlcFunction]:
        return [f for f in self.functions.values() if f.kind == "Chaser"]


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _kids(node, name):
    return [c for c in node if _local(c.tag) == name]


def _text(node, name, default=""):
    for c in node:
        if _local(c.tag) == name:
            return (c.text or "").strip()
    return default


def _int(text: str, where: str, path: Path) -> int:
    try:
        return int(text)
    except ValueError:
        raise FormatError(path, where, f"expected a whole number, found {text!r}") from None


def _speed(node, path: Path, where: str) -> QlcSpeed:
    if node is None:
        return QlcSpeed()
    return QlcSpeed(*(_int(node.get(k, "0"), f"{where}@{k}", path) for k in ("FadeIn", "FadeOut", "Duration")))


def read_workspace(path: str | Path) -> Workspace:
    """Parse a QLC+ workspace file."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise FormatError(path, None, f"cannot read: {err.strerror}") from None
    if b"<Workspace" not in data[:4096]:
        raise NotMine()
    try:
        root = SafeET.fromstring(data, forbid_dtd=False, forbid_entities=True, forbid_external=True)
    except DefusedXmlException as err:
        raise FormatError(path, None, f"refused unsafe XML: {err}") from None
    except SafeET.ParseError as err:
        raise FormatError(path, f"line {err.position[0]}", f"invalid XML: {err}") from None
    engines = _kids(root, "Engine")
    if _local(root.tag) != "Workspace" or not engines:
        raise FormatError(path, None, "not a QLC+ workspace (no <Workspace><Engine>)")
    engine = engines[0]
    fixtures = []
    for i, fx in enumerate(_kids(engine, "Fixture")):
        where = f"Engine/Fixture[{i}]"
        fixtures.append(QlcFixture(
            id=_int(_text(fx, "ID"), f"{where}/ID", path), manufacturer=_text(fx, "Manufacturer"),
            model=_text(fx, "Model"), mode=_text(fx, "Mode"), name=_text(fx, "Name") or f"fixture{i}",
            universe=_int(_text(fx, "Universe", "0"), f"{where}/Universe", path) + 1,
            address=_int(_text(fx, "Address", "0"), f"{where}/Address", path) + 1,
            channels=_int(_text(fx, "Channels", "1"), f"{where}/Channels", path)))
    functions: dict[int, QlcFunction] = {}
    for i, fn in enumerate(_kids(engine, "Function")):
        where = f"Engine/Function[{i}]"
        speed = next(iter(_kids(fn, "Speed")), None)
        f = QlcFunction(_int(fn.get("ID", ""), f"{where}@ID", path), fn.get("Type", ""), fn.get("Name", ""),
                        _speed(speed, path, f"{where}/Speed"))
        for fv in _kids(fn, "FixtureVal"):
            fid = _int(fv.get("ID", ""), f"{where}/FixtureVal@ID", path)
            parts = [p for p in (fv.text or "").split(",") if p.strip()]
            if len(parts) % 2:
                raise FormatError(path, f"{where}/FixtureVal", f"expected channel,value pairs, found {fv.text!r}")
            vals = f.values.setdefault(fid, {})
            for ch, v in zip(parts[::2], parts[1::2]):
                vals[_int(ch, f"{where}/FixtureVal", path)] = max(0, min(255, _int(v, f"{where}/FixtureVal", path)))
        for st in _kids(fn, "Step"):
            f.steps.append(QlcStep(_int((st.text or "").strip(), f"{where}/Step", path),
                                   QlcSpeed(*(_int(st.get(k, "0"), f"{where}/Step@{k}", path)
                                              for k in ("FadeIn", "FadeOut", "Duration")))))
        if f.kind == "EFX":
            f.efx = _efx(fn, path, where)
        modes = next(iter(_kids(fn, "SpeedModes")), None)
        if modes is not None:
            f.speed_modes = {k: modes.get(k, "Default") for k in ("FadeIn", "FadeOut", "Duration")}
        functions[f.id] = f
    return Workspace(path, fixtures, functions)


def _efx(fn, path: Path, where: str) -> QlcEfx:
    num = lambda node, name, default: _int(_text(node, name, str(default)), f"{where}/{name}", path)  # noqa: E731
    e = QlcEfx(algorithm=_text(fn, "Algorithm", "Circle"), width=num(fn, "Width", 127), height=num(fn, "Height", 127),
               rotation=num(fn, "Rotation", 0), reverse=_text(fn, "Direction", "Forward") == "Backward",
               propagation=_text(fn, "PropagationMode", "Parallel"), run_order=_text(fn, "RunOrder", "Loop"))
    for axis in _kids(fn, "Axis"):
        if axis.get("Name") == "X":
            e.x_offset, e.x_frequency = num(axis, "Offset", 127), num(axis, "Frequency", 1)
        elif axis.get("Name") == "Y":
            e.y_offset, e.y_frequency = num(axis, "Offset", 127), num(axis, "Frequency", 1)
    for fx in _kids(fn, "Fixture"):
        e.fixtures.append((num(fx, "ID", 0), _text(fx, "Direction", "Forward") == "Backward"))
    return e


# QLC+ algorithm -> showrender effect shape
EFX_SHAPES = {"Circle": "circle", "Eight": "eight", "Line": "line", "Line2": "line", "Diamond": "diamond",
              "Square": "square", "SquareChoppy": "square", "SquareTrue": "square", "Triangle": "triangle",
              "Lissajous": "lissajous"}


def find_qxf(fixture: QlcFixture, folders: list[Path]) -> Path | None:
    """The .qxf file describing ``fixture`` (manufacturer and model match) in ``folders``."""
    for folder in folders:
        for p in sorted(folder.rglob("*.qxf")):
            try:
                head = p.read_text(encoding="utf-8", errors="replace")[:4000]
            except OSError:
                continue
            if f"<Manufacturer>{fixture.manufacturer}</Manufacturer>" in head and \
                    f"<Model>{fixture.model}</Model>" in head:
                return p
    return None


def _flow(item: dict) -> str:
    """One YAML flow mapping on a line (integer DMX offsets stay integers, unlike JSON keys)."""
    import yaml

    return yaml.safe_dump(item, default_flow_style=True, width=1 << 20, sort_keys=False).strip()


def _seconds(ms: int, what: str, warnings: list[str]) -> float:
    if ms >= INFINITE_MS:
        warnings.append(f"{what} is infinite in QLC+; rendered as {INFINITE_HOLD_S:g} s")
        return INFINITE_HOLD_S
    return ms / 1000.0


def _step_times(chaser: QlcFunction, step: QlcStep, scene: QlcFunction | None) -> QlcSpeed:
    out = []
    for key, attr in (("FadeIn", "fade_in"), ("FadeOut", "fade_out"), ("Duration", "duration")):
        mode = chaser.speed_modes.get(key, "Default")
        src = chaser.speed if mode == "Common" else step.speed if mode == "PerStep" else (scene.speed if scene else step.speed)
        out.append(getattr(src, attr))
    return QlcSpeed(*out)


def workspace_show(ws: Workspace, out: Path, venue: Path, chaser: str | None, folders: list[Path],
                   lights: list[str], fps: float = 30.0, name: str | None = None) -> tuple[str, list[str]]:
    """A show YAML (text) for ``ws`` and warnings, for writing at ``out``.

    Paths in it (venue, profiles) are written relative to ``out``'s folder.
    ``lights`` are the venue light ids given to the fixtures in patch order.
    """
    import os

    from showrender.dmx.model import FixtureModel
    from showrender.model.patch import PatchedFixture
    from showrender.pipeline.playback import channel_groups
    from showrender.profiles import load_profile

    warnings = list(ws.warnings)
    chasers = ws.chasers()
    if not chasers:
        raise FormatError(ws.path, None, "the workspace has no chaser or cue list to import")
    if chaser is None:
        chosen = chasers[0]
    else:
        chosen = next((c for c in chasers if c.name == chaser or str(c.id) == chaser), None)
        if chosen is None:
            raise FormatError(ws.path, "chaser", f"no chaser {chaser!r} (chasers: {', '.join(c.name for c in chasers)})")
    rel = lambda p: os.path.relpath(p, out.parent)  # noqa: E731
    patch_lines, entries, free = [], {}, list(lights)
    models: dict[str, tuple[FixtureModel, PatchedFixture]] = {}

    def slug(text: str) -> str:
        s = "".join(c if c.isalnum() else " " for c in text).split()
        return "-".join(s).lower() or "fixture"

    used: set[str] = set()
    for fx in ws.fixtures:
        if fx.manufacturer == "Generic" and fx.model == "Generic":
            parts = [(f"{slug(fx.name)}.{k + 1}", "generic/dimmer", None, fx.address + k, [k]) for k in range(fx.channels)]
            source = "generic/dimmer"
        else:
            qxf = find_qxf(fx, folders)
            if qxf is None:
                warnings.append(f"fixture {fx.name!r}: no .qxf for {fx.manufacturer} {fx.model} in "
                                f"{', '.join(map(str, folders)) or 'no folder'}; left out")
                continue
            parts = [(slug(fx.name), rel(qxf), fx.mode, fx.address, list(range(fx.channels)))]
            source = str(qxf)
        for fid, profile, mode, address, chans in parts:
            while fid in used:
                fid += "-b"
            used.add(fid)
            light = free.pop(0) if free else None
            item = {"fixture": fid, "profile": profile, "universe": fx.universe, "address": address}
            if mode:
                item["mode"] = mode
            if light:
                item["light"] = light
            patch_lines.append("  - " + _flow(item))
            entries.setdefault(fx.id, []).append((fid, chans))
            prof = load_profile(source)
            pf = PatchedFixture(fid, profile, fx.universe, address, light=light, mode=mode)
            try:
                models[fid] = (FixtureModel(prof, mode), pf)
            except KeyError:
                models[fid] = (FixtureModel(prof, None), pf)
                warnings.append(f"fixture {fx.name!r}: mode {mode!r} not in {profile}; first mode used")
    intensity = {fid: {o for g in channel_groups(pf, m) if g.kind == "intensity"
                       for o in (x - (pf.address - 1) for x in g.offsets)} for fid, (m, pf) in models.items()}
    cue_lines = []
    previous: dict[str, dict[int, int]] = {}
    prev_fade_out = 0.0
    running: set[str] = set()  # fixtures an EFX step moves
    for n, step in enumerate(chosen.steps, start=1):
        scene = ws.functions.get(step.function)
        if scene is None or scene.kind not in ("Scene", "EFX"):
            warnings.append(f"step {n}: function {step.function} is neither a scene nor an EFX; left out")
            continue
        t = _step_times(chosen, step, scene)
        fade_in = _seconds(t.fade_in, f"step {n} fade in", warnings)
        duration = _seconds(t.duration, f"step {n} duration", warnings)
        hold = max(0.0, duration - fade_in)
        if duration == 0:
            hold = 1.0 / fps
            warnings.append(f"step {n} ({scene.name}) has no duration in QLC+; held for one frame")
        if scene.kind == "EFX":
            cue, running = _efx_cue(n, scene, fade_in, hold, prev_fade_out, entries, models, running, warnings)
            cue_lines.append("  - " + _flow(cue))
            prev_fade_out = _seconds(t.fade_out, f"step {n} fade out", warnings)
            continue
        levels: dict[str, dict[int, int]] = {}
        for qid, vals in scene.values.items():
            for fid, chans in entries.get(qid, []):
                for k, ch in enumerate(chans):
                    if ch in vals:
                        levels.setdefault(fid, {})[k + 1] = vals[ch]
        for fid, vals in previous.items():  # the leaving scene releases its intensities
            for off in vals:
                if off - 1 in intensity.get(fid, set()) and off not in levels.get(fid, {}):
                    levels.setdefault(fid, {})[off] = 0
        previous = {fid: dict(v) for fid, v in levels.items() if any(v.values())}
        cue = {"cue": n, "label": scene.name, "up": fade_in, "down": prev_fade_out, "hold": round(hold, 6),
               "levels": {fid: {"dmx": v} for fid, v in levels.items()}}
        if running:  # the EFX before this scene stops
            cue["effects"] = {fid: "off" for fid in sorted(running)}
            running = set()
        cue_lines.append("  - " + _flow(cue))
        prev_fade_out = _seconds(t.fade_out, f"step {n} fade out", warnings)
    if not cue_lines:
        raise FormatError(ws.path, "chaser", f"chaser {chosen.name!r} has no scene or EFX steps")
    text = "\n".join([
        f"# Imported from the QLC+ workspace {ws.path.name}, chaser {chosen.name!r} (showrender show import-qxw).",
        "showrender: 1",
        f"name: {json.dumps(name or slug(ws.path.stem))}",
        f"venue: {json.dumps(rel(venue))}",
        f"fps: {fps:g}",
        "patch:", *patch_lines,
        "cues:", *cue_lines, "",
    ])
    return text, warnings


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


registry("workspace").register(Format("qlc-qxw", "QLC+ workspace: fixtures, scenes, chasers (import as a show)",
                                      (".qxw",), read=read_workspace))
