"""The ``checks:`` section of a show file: which checks run and their limits.

Every check can be switched off with ``enabled: false`` and given a
``severity`` (info, warning, error). The defaults below are the documented
ones (docs/checks.md); :func:`parse_checks` refuses unknown keys and bad
values with the field named.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

from showrender.errors import FormatError
from showrender.checks.problems import SEVERITIES


@dataclass(frozen=True)
class MarkRequirement:
    """A mark that must be lit: in ``cues`` (empty: every cue) and/or show-time ``times``
    ranges ``(start_s, end_s)``; ``measure`` is horizontal, vertical or both (the lower)."""

    mark: str
    min_lux: float
    cues: tuple[str, ...] = ()
    times: tuple[tuple[float, float], ...] = ()
    measure: str = "both"
    include_fades: bool = False


@dataclass(frozen=True)
class MarksConfig:
    enabled: bool = True
    severity: str = "error"
    requirements: tuple[MarkRequirement, ...] = ()


@dataclass(frozen=True)
class DarkStageConfig:
    """A cue with some fixture on whose best-lit mark never reaches ``useful_lux``."""

    enabled: bool = True
    severity: str = "warning"
    useful_lux: float = 50.0


@dataclass(frozen=True)
class OverexposureConfig:
    """Clipped pixels: a pixel clips when a channel reaches 255 after the show's
    exposure, tone map and sRGB (the PNG/MP4 pipeline). Washed out: more than
    ``max_highlight_fraction`` of the stage (the pixels where the camera sees a
    surface) at or above ``highlight_level`` of display luminance (the tone-mapped
    linear light, 0..1; 0.6 is sRGB 204 of 255), where detail is lost short of
    clipping (defaults measured on the demo's cues, docs/checks.md). Faces: the
    vertical illuminance at a mark's face on skin of ``skin_reflectance``, in
    stops above mid-grey (0.18) after the exposure."""

    enabled: bool = True
    severity: str = "warning"
    max_clipped_fraction: float = 0.02
    highlight_level: float = 0.6
    max_highlight_fraction: float = 0.25
    max_face_stops: float = 3.0
    skin_reflectance: float = 0.35


@dataclass(frozen=True)
class FlashConfig:
    """WCAG 2.x SC 2.3.1 general and red flashes (docs/checks.md): more than
    ``max_flashes`` in any one second over more than ``area_fraction`` of a
    ``window``-sized part of the frame."""

    enabled: bool = True
    severity: str = "error"
    max_flashes: int = 3
    luminance_change: float = 0.1
    dark_limit: float = 0.8
    red_ratio: float = 0.8
    red_chroma_change: float = 0.2
    area_fraction: float = 0.25
    window: str = "wcag"  # wcag: a third of the width and height; screen: the whole frame (ITU-R BT.1702)


@dataclass(frozen=True)
class LiveMovesConfig:
    """Position (beam direction), colour or gobo changing while the fixture's output is
    above ``min_level`` (a fraction of full), outside the cues in ``allow``."""

    enabled: bool = True
    severity: str = "warning"
    min_level: float = 0.05
    min_angle_deg: float = 0.5
    min_color_change: float = 0.02
    allow: tuple[str, ...] = ()


@dataclass(frozen=True)
class DmxConfig:
    enabled: bool = True
    severity: str = "error"
    max_gap_s: float = 1.0
    reserved: bool = True
    never_lit: bool = True
    never_lit_level: float = 0.0


@dataclass(frozen=True)
class ImagesConfig:
    """The reduced render the image checks (overexposure, flash) use."""

    scale: float = 0.25
    fog_steps: int = 4
    device: str = "cpu"
    threads: int = 1  # torch CPU threads: the reduced frames are small, threading them costs more than it gains


@dataclass(frozen=True)
class ChecksConfig:
    marks: MarksConfig = MarksConfig()
    dark_stage: DarkStageConfig = DarkStageConfig()
    overexposure: OverexposureConfig = OverexposureConfig()
    flash: FlashConfig = FlashConfig()
    live_moves: LiveMovesConfig = LiveMovesConfig()
    dmx: DmxConfig = DmxConfig()
    images: ImagesConfig = ImagesConfig()


_SECTIONS = {f.name: f.type for f in fields(ChecksConfig)}


def _cue_text(v: Any) -> str:
    if isinstance(v, bool):
        raise TypeError
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return str(v)


def parse_checks(doc: Any, where: str | None = None, marks: set[str] | None = None) -> ChecksConfig:
    """A :class:`ChecksConfig` from the show file's ``checks`` mapping (None: defaults).

    ``marks`` (the venue's mark names) lets a misspelt mark be refused here.
    """
    if doc is None:
        return ChecksConfig()
    if not isinstance(doc, dict):
        raise FormatError(where, "checks", f"expected a mapping, found {type(doc).__name__}")
    out = ChecksConfig()
    for key, value in doc.items():
        if key == "marks":
            if isinstance(value, list):
                value = {"require": value}
            out = replace(out, marks=_marks(value, where, marks))
            continue
        if key not in _SECTIONS:
            raise FormatError(where, f"checks.{key}", f"unknown check (expected one of {', '.join(_SECTIONS)})")
        out = replace(out, **{key: _section(getattr(out, key), value, f"checks.{key}", where)})
    return out


def _section(base, value: Any, path: str, where):
    if value is False or value is True:
        return replace(base, enabled=value)
    if not isinstance(value, dict):
        raise FormatError(where, path, f"expected a mapping or true/false, found {value!r}")
    known = {f.name: f for f in fields(base)}
    changes = {}
    for k, v in value.items():
        if k not in known:
            raise FormatError(where, f"{path}.{k}", f"unknown setting (expected one of {', '.join(known)})")
        current = getattr(base, k)
        changes[k] = _value(current, v, f"{path}.{k}", where)
    out = replace(base, **changes)
    _validate(out, path, where)
    return out


def _value(current, v, path, where):
    if isinstance(current, bool):
        if not isinstance(v, bool):
            raise FormatError(where, path, f"expected true or false, found {v!r}")
        return v
    if isinstance(current, (int, float)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or v in (float("inf"), float("-inf")):
            raise FormatError(where, path, f"expected a number, found {v!r}")
        if v < 0:
            raise FormatError(where, path, f"expected a number >= 0, found {v!r}")
        return type(current)(v) if isinstance(current, float) or float(v).is_integer() else v
    if isinstance(current, tuple):
        if not isinstance(v, list):
            raise FormatError(where, path, f"expected a list of cue numbers, found {v!r}")
        try:
            return tuple(_cue_text(c) for c in v)
        except TypeError:
            raise FormatError(where, path, f"expected cue numbers, found {v!r}") from None
    if not isinstance(v, str):
        raise FormatError(where, path, f"expected text, found {v!r}")
    return v


def _validate(cfg, path, where) -> None:
    if getattr(cfg, "severity", "error") not in SEVERITIES:
        raise FormatError(where, f"{path}.severity", f"expected one of {', '.join(SEVERITIES)}, found {cfg.severity!r}")
    for name in ("max_clipped_fraction", "highlight_level", "max_highlight_fraction", "area_fraction", "luminance_change", "dark_limit", "red_ratio", "min_level"):
        v = getattr(cfg, name, None)
        if v is not None and not 0 <= v <= 1:
            raise FormatError(where, f"{path}.{name}", f"expected a fraction 0..1, found {v!r}")
    if isinstance(cfg, FlashConfig) and cfg.window not in ("wcag", "screen"):
        raise FormatError(where, f"{path}.window", f"expected wcag or screen, found {cfg.window!r}")
    if isinstance(cfg, ImagesConfig) and not 0 < cfg.scale <= 1:
        raise FormatError(where, f"{path}.scale", f"expected a fraction in (0, 1], found {cfg.scale!r}")


def _marks(value: Any, where, marks: set[str] | None) -> MarksConfig:
    if not isinstance(value, dict):
        raise FormatError(where, "checks.marks", f"expected a list of marks or a mapping, found {value!r}")
    base = MarksConfig()
    reqs = []
    for k, v in value.items():
        if k == "require":
            if not isinstance(v, list):
                raise FormatError(where, "checks.marks", f"expected a list, found {v!r}")
            for i, item in enumerate(v):
                reqs.append(_requirement(item, f"checks.marks[{i}]", where, marks))
        elif k in ("enabled", "severity"):
            base = replace(base, **{k: _value(getattr(base, k), v, f"checks.marks.{k}", where)})
        else:
            raise FormatError(where, f"checks.marks.{k}", "unknown setting (expected require, enabled, severity)")
    _validate(base, "checks.marks", where)
    return replace(base, requirements=tuple(reqs))


def _requirement(item, path, where, marks) -> MarkRequirement:
    if not isinstance(item, dict):
        raise FormatError(where, path, f"expected a mapping with mark and min_lux, found {item!r}")
    allowed = {"mark", "min_lux", "cues", "times", "measure", "include_fades"}
    for k in item:
        if k not in allowed:
            raise FormatError(where, f"{path}.{k}", f"unknown setting (expected one of {', '.join(sorted(allowed))})")
    if "mark" not in item or not isinstance(item["mark"], str):
        found = f", found {item['mark']!r}" if "mark" in item else ", found none"
        if isinstance(item.get("mark"), bool):  # YAML 1.1 reads an unquoted ON/OFF/YES/NO as a boolean
            found += " (YAML reads an unquoted ON, OFF, YES or NO as true or false: quote the mark's name)"
        raise FormatError(where, f"{path}.mark", f"expected a venue mark name{found}")
    if marks is not None and item["mark"] not in marks:
        raise FormatError(where, f"{path}.mark", f"no mark {item['mark']!r} in the venue (marks: {', '.join(sorted(marks)) or 'none'})")
    if "min_lux" not in item:
        raise FormatError(where, f"{path}.min_lux", "expected a number of lux")
    min_lux = _value(0.0, item["min_lux"], f"{path}.min_lux", where)
    cues = _value((), item.get("cues", []), f"{path}.cues", where)
    times = []
    for j, r in enumerate(item.get("times", []) or []):
        if (not isinstance(r, list) or len(r) != 2 or
                not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in r) or r[1] < r[0]):
            raise FormatError(where, f"{path}.times[{j}]", f"expected [start_s, end_s] with start <= end, found {r!r}")
        times.append((float(r[0]), float(r[1])))
    measure = item.get("measure", "both")
    if measure not in ("both", "horizontal", "vertical"):
        raise FormatError(where, f"{path}.measure", f"expected both, horizontal or vertical, found {measure!r}")
    fades = _value(False, item.get("include_fades", False), f"{path}.include_fades", where)
    return MarkRequirement(item["mark"], float(min_lux), cues, tuple(times), measure, fades)
