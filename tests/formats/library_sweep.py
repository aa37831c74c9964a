"""The conformance checks of one fixture profile against the file it was read from.

Used by ``test_library_sweep.py`` over every file of the OFL and QLC+
libraries and of ``gdtf-more/``, and by ``bench/bench_profiles.py``. Each
check returns problems as ``(mode name, text)``; an empty list is a pass.

What is checked, per mode (see docs/fixtures.md, "Conformance sweep"):

- the footprint and the channel order agree with the file (read here
  independently of the readers: OFL mode lists with their matrix inserts,
  QLC+ ``<Mode><Channel Number=>``, GDTF ``DMXChannel`` offsets);
- evaluating the defaults, all-zero, all-255 and random frames gives a
  physical state: finite, intensity and iris and frost in 0..1, colour
  non-negative, a beam angle in (0, 180) degrees, unit direction vectors;
- ``intensity: 1`` alone lights a fixture that can emit (a dimmer or
  emitters), white where it mixes (emitters, CMY) or has an open slot on its
  colour wheel;
- ``color: "#ff0000"`` makes red where the fixture mixes red (a red emitter,
  or magenta and yellow flags) or has a red slot;
- encode then evaluate round-trips intensity, pan and tilt within the DMX step.
"""

from __future__ import annotations

import json
import math
import random
import zipfile
import zlib
from pathlib import Path

from defusedxml import ElementTree as SafeET

from showrender.dmx import color as col
from showrender.dmx.model import BeamTarget, FixtureModel

# Random frames per mode; one mode of every file (chosen by a hash of its path) gets DEEP_FRAMES.
FRAMES = 12
DEEP_FRAMES = 300


# -- what the file says, read independently of the readers ---------------------


def ofl_modes(path: Path) -> dict[str, list[str | None]] | None:
    """Mode name -> channel names in order (None for null and inserted matrix slots' unknown keys).

    Matrix inserts are expanded to ``'<template>'`` placeholders: their count
    is checked, and their names are checked by pattern in :func:`check_order`.
    """
    raw = json.loads(path.read_text(encoding="utf-8"))
    if "modes" not in raw:
        return None
    matrix = raw.get("matrix", {})
    if "pixelKeys" in matrix:
        pixels = sum(1 for zs in matrix["pixelKeys"] for ys in zs for k in ys if k is not None)
    elif "pixelCount" in matrix:
        pixels = math.prod(matrix["pixelCount"])
    else:
        pixels = 0
    groups = len(matrix.get("pixelGroups", {}))
    out = {}
    for mode in raw["modes"]:
        names: list[str | None] = []
        for entry in mode["channels"]:
            if isinstance(entry, dict):
                repeat = entry["repeatFor"]
                n = len(repeat) if isinstance(repeat, list) else groups if repeat == "eachPixelGroup" else pixels
                templates = entry["templateChannels"]
                if entry.get("channelOrder", "perPixel") == "perPixel":
                    names += [f"<{t}>" for _ in range(n) for t in templates]
                else:
                    names += [f"<{t}>" for t in templates for _ in range(n)]
            else:
                names.append(entry)
        out[mode["name"]] = names
    return out


def qxf_modes(path: Path) -> dict[str, list[str | None]]:
    root = SafeET.fromstring(path.read_bytes(), forbid_dtd=False)
    out = {}
    for mode in root:
        if mode.tag.rsplit("}", 1)[-1] != "Mode":
            continue
        slots = {int(c.get("Number")): (c.text or "").strip() for c in mode if c.tag.rsplit("}", 1)[-1] == "Channel"}
        out[mode.get("Name")] = [slots[i] for i in sorted(slots)]
    return out


def gdtf_footprints(path: Path) -> dict[str, int]:
    """DMX mode name -> the highest offset any of its channels occupies (GDTF offsets are 1-based).

    A channel of a geometry that the mode's root geometry references (pixels of
    a bar, heads of a cluster) repeats at each GeometryReference's DMXOffset
    of break 1, so its top address is that offset - 1 plus its own.
    """
    with zipfile.ZipFile(path) as zf:
        root = SafeET.fromstring(zf.read("description.xml"))
    tops = {g.get("Name"): g for g in root.iter() if g.get("Name") and g.tag in _GEOMETRY_TAGS}
    out = {}
    for mode in root.iter("DMXMode"):
        shifts: dict[str, list[int]] = {}
        base = tops.get(mode.get("Geometry"))
        for ref in (base.iter("GeometryReference") if base is not None else ()):
            for brk in ref.iter("Break"):
                if brk.get("DMXBreak", "1") == "1" and (brk.get("DMXOffset") or "").isdigit():
                    shifts.setdefault(ref.get("Geometry"), []).append(int(brk.get("DMXOffset")) - 1)
        top = 0
        for ch in mode.iter("DMXChannel"):
            offs = [int(x) for x in (ch.get("Offset") or "").split(",") if x.strip().isdigit()]
            if offs and (ch.get("DMXBreak") in (None, "", "1", "Overwrite")):
                top = max(top, *(o + s for o in offs for s in shifts.get(ch.get("Geometry"), [0])))
        out[mode.get("Name")] = top
    return out


_GEOMETRY_TAGS = {"Geometry", "Axis", "FilterBeam", "FilterColor", "FilterGobo", "FilterShaper", "Beam",
                  "MediaServerLayer", "MediaServerCamera", "MediaServerMaster", "Display", "Laser",
                  "WiringObject", "Inventory", "Structure", "Support", "Magnet"}


def check_order(prof, mode, names: list[str | None]) -> list[str]:
    """Problems with the footprint and the channel order of ``mode`` against the file's ``names``."""
    if mode.footprint != len(names):
        return [f"footprint {mode.footprint}, the file lists {len(names)} channels"]
    for mc, name in zip(mode.channels, names):
        if name is None:
            if mc.channel is not None:
                return [f"offset {mc.offset + 1}: the file has no channel there, read {mc.name!r}"]
            continue
        got = mc.name.strip()
        if name.startswith("<") and name.endswith(">"):  # a matrix insert: the template with a pixel key
            head, _, tail = name[1:-1].partition("$pixelKey")
            ok = got.startswith(head) and got.endswith(tail) and len(got) > len(head) + len(tail)
        else:
            ok = got == name.strip()
        if not ok:
            return [f"offset {mc.offset + 1}: the file has {name!r}, read {mc.name!r}"]
    return []


# -- the physical state ---------------------------------------------------------


def state_problems(state) -> list[str]:
    """What is not physical in one BeamState (empty when all is)."""
    out = []
    numbers = {"intensity": state.intensity, "strobe_hz": state.strobe_hz, "pan_deg": state.pan_deg,
               "tilt_deg": state.tilt_deg, "zoom_deg": state.zoom_deg, "field_angle_deg": state.field_angle_deg,
               "softness": state.softness, "frost": state.frost, "iris": state.iris, "output_cd": state.output_cd,
               "prism_rotation_deg": state.prism_rotation_deg, "prism_rotation_hz": state.prism_rotation_hz}
    for name, v in numbers.items():
        if not math.isfinite(v):
            out.append(f"{name} = {v}")
    for name in ("intensity", "iris", "frost", "softness"):
        v = numbers[name]
        if not -1e-9 <= v <= 1 + 1e-9:
            out.append(f"{name} {v:g} outside 0..1")
    if not all(math.isfinite(c) and c >= -1e-9 for c in state.color):
        out.append(f"colour {state.color}")
    if not 0 < state.field_angle_deg < 180 or not 0 < state.zoom_deg < 180:
        out.append(f"beam {state.zoom_deg:g} / field {state.field_angle_deg:g} deg")
    if state.strobe_hz < 0 or state.output_cd < 0:
        out.append(f"strobe {state.strobe_hz:g} Hz, {state.output_cd:g} cd")
    if state.shutter not in ("open", "closed", "strobe"):
        out.append(f"shutter {state.shutter!r}")
    for vec in (state.direction, state.up):
        if abs(math.sqrt(sum(c * c for c in vec)) - 1) > 1e-6:
            out.append(f"direction/up not a unit vector: {vec}")
    if state.focus is not None and not math.isfinite(state.focus):
        out.append(f"focus {state.focus}")
    for g in state.gobos:
        if not (math.isfinite(g.rotation_deg) and math.isfinite(g.rotation_hz) and math.isfinite(g.shake_hz)):
            out.append(f"gobo {g}")
    return out


def _mixes(model) -> tuple[bool, bool]:
    """(mixes white, mixes red) with emitters or CMY flags."""
    names = {cap.extra.get("color") for ch in model._channels_in_mode() for cap in ch.capabilities
             if cap.type == "ColorIntensity"}
    cmy = {"Cyan", "Magenta", "Yellow"} <= names
    additive_white = model.additive and ({"Red", "Green", "Blue"} <= names or "White" in names)
    return additive_white or cmy, (model.additive and "Red" in names) or {"Magenta", "Yellow"} <= names


def _wheel_slots(model) -> list:
    """The colour-wheel slots the mode can select (wheels some WheelSlot capability of the mode names)."""
    out = []
    for ch in model._channels_in_mode():
        for cap in ch.capabilities:
            if cap.type == "WheelSlot":
                wheel = model._wheel_for(cap, ch)
                if wheel is not None and any(s.type == "Color" for s in wheel.slots):
                    out += [s for s in wheel.slots if s not in out]
    return out


def _is_red(rgb, ratio: float = 0.3) -> bool:
    return rgb[0] > 0 and rgb[1] <= ratio * rgb[0] and rgb[2] <= ratio * rgb[0]


def check_mode(prof, mode, key: str, deep: bool) -> list[str]:
    """Every physical check of one mode; ``key`` seeds its random frames."""
    out: list[str] = []
    model = FixtureModel(prof, mode.name)
    n = mode.footprint
    rng = random.Random(zlib.crc32(f"{key}|{mode.name}".encode()))
    frames = [bytes(model.defaults()), bytes(n), bytes([255]) * n]
    frames += [bytes(rng.randrange(256) for _ in range(n)) for _ in range(DEEP_FRAMES if deep else FRAMES)]
    for i, dmx in enumerate(frames):
        state = model.evaluate(dmx)
        bad = state_problems(state)
        if bad:
            label = ("defaults", "all-zero", "all-255")[i] if i < 3 else f"random frame {dmx.hex()}"
            return [f"{label}: {'; '.join(bad)}"]
        state.to_light_state(1.0, 0.25)
    emits = model.has("Intensity") or model.additive or model.has("ColorIntensity")
    mixes_white, mixes_red = _mixes(model)
    slots = _wheel_slots(model)
    if emits:
        dmx_full, _ = model.encode(BeamTarget(intensity=1.0))
        state = model.evaluate(dmx_full)
        level = state.intensity * state.shutter_factor() * max(state.color)
        if level <= 1e-6:
            out.append(f"intensity 1 alone is dark: {state.intensity:g} x shutter {state.shutter} x colour "
                       f"{tuple(round(c, 3) for c in state.color)}")
        elif (mixes_white or any(s.type == "Open" for s in slots)) and \
                max(state.color) - min(state.color) > 0.05 * max(state.color):
            out.append(f"intensity 1 alone is not white: {tuple(round(c, 3) for c in state.color)}")
        red_slot = any(s.type == "Color" and s.colors and _is_red(model._slot_filter(s)) for s in slots)
        if mixes_red or red_slot:
            dmx, _ = model.encode(BeamTarget(intensity=1.0, color="#ff0000"))
            state = model.evaluate(dmx)
            if not _is_red(state.color, 0.35) or state.intensity * state.shutter_factor() <= 1e-6:
                out.append(f"#ff0000 gives {tuple(round(c, 3) for c in state.color)} at {state.intensity:g}")
        if model.has("Intensity") and level > 1e-6:
            # the light out relative to full: a pixel-group dimmer in front of emitters dims the colour
            dmx, _ = model.encode(BeamTarget(intensity=0.5), current=bytes(dmx_full))
            half = model.evaluate(dmx)
            got = half.intensity * half.shutter_factor() * max(half.color) / level
            if abs(got - 0.5) > 2.5 / 255:
                out.append(f"intensity 0.5 round-trips to {got:g}")
    for axis in ("pan", "tilt"):
        span = model.pan_range if axis == "pan" else model.tilt_range
        if model.has(axis.title()) and span > 0:
            want = span / 4
            dmx, _ = model.encode(BeamTarget(**{f"{axis}_deg": want}))
            got = getattr(model.evaluate(dmx), f"{axis}_deg")
            if abs(got - want) > span / 255 + 1e-6:
                out.append(f"{axis} {want:g} deg round-trips to {got:g}")
    return out


def sweep_file(path: Path, library: str, rel: str) -> tuple[object, dict[str | None, list[str]]]:
    """Load ``path`` through the profile registry and check every mode.

    Returns the profile (or the refusal's one-line message) and problems by
    mode (``None`` for the file as a whole).
    """
    from showrender.errors import ShowrenderError
    from showrender.formats import load_all
    from showrender.formats.registry import registry

    load_all()
    try:
        prof = registry("profile").read(str(path))
    except ShowrenderError as err:
        return str(err), {}
    if library == "ofl":
        names = ofl_modes(path)
        expected = {k: v for k, v in (names or {}).items()}
    elif library == "qlcplus":
        expected = qxf_modes(path)
    else:
        expected = {m: None for m in gdtf_footprints(path)}
        footprints = gdtf_footprints(path)
    problems: dict[str | None, list[str]] = {}
    file_modes = list(expected)
    if [m.name for m in prof.modes] != file_modes:
        problems[None] = [f"modes {[m.name for m in prof.modes]}, the file has {file_modes}"]
        return prof, problems
    deep = zlib.crc32(rel.encode()) % len(prof.modes)
    for i, mode in enumerate(prof.modes):
        found: list[str] = []
        if library == "gdtf":
            if mode.footprint != footprints[mode.name]:
                found.append(f"footprint {mode.footprint}, the file's channels reach offset {footprints[mode.name]}")
        else:
            found += check_order(prof, mode, expected[mode.name])
        if mode.footprint == 0:
            found.append("the mode has no channels")
        else:
            found += check_mode(prof, mode, rel, deep=i == deep)
        if found:
            problems[mode.name] = found
    return prof, problems


def red_of(hexes) -> bool:
    """Whether a slot's colours (sRGB hex) average to a red (used by the docs' counts)."""
    return _is_red(col.average([col.hex_to_linear(c) for c in hexes]))
