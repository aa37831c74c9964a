"""A QLC+ workspace (read by :mod:`showrender.formats.qlc_qxw`) converted to a show file.

Each step of the chosen chaser becomes a cue with raw DMX levels: cue ``n`` =
step ``n``; ``up`` = the step's fade in; ``down`` = the previous step's fade
out (QLC+ fades the leaving step out while the next fades in); intensity
channels that the previous step set and this one does not go to 0 (the
leaving scene releases them), other channels track. One pass through the
steps is rendered (a looping chaser is shown once).

``SpeedModes`` picks, per time, the chaser's ``Speed`` (``Common``), the
step's own (``PerStep``) or the scene's (``Default``). A step's duration
includes its fade in (QLC+ 4 shows hold = duration - fade in). Infinite
times (4294967294 ms) become a 5 s hold with a warning.

A chaser step running an EFX becomes a cue that moves the EFX's fixtures to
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
from pathlib import Path

from showrender.dmx.channels import channel_groups
from showrender.dmx.model import FixtureModel
from showrender.errors import FormatError
from showrender.formats.qlc_qxw import (
    INFINITE_HOLD_S,
    INFINITE_MS,
    QlcEfx,
    QlcFunction,
    QlcSpeed,
    QlcStep,
    Workspace,
    find_qxf,
)
from showrender.model.patch import PatchedFixture
from showrender.profiles import load_profile


# QLC+ algorithm -> showrender effect shape
EFX_SHAPES = {"Circle": "circle", "Eight": "eight", "Line": "line", "Line2": "line", "Diamond": "diamond",
              "Square": "square", "SquareChoppy": "square", "SquareTrue": "square", "Triangle": "triangle",
              "Lissajous": "lissajous"}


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
