"""Show files: YAML, ``showrender: 1`` (FORMATS.md "Show file"; docs/show.md).

The YAML is composed with PyYAML's safe loader into nodes that keep their
line numbers; the plain data is validated by a pydantic schema (strict
types, unknown fields refused); every error is raised as one
:class:`FormatError` naming the file, the line and the field
(``cues/demo.yaml: line 31: cues[3].levels.spot9: ...``). The ``patch:``
section goes through :mod:`.show_patch`, the one reader of patches; the
``checks:`` section is kept as written, with its lines, for the checks'
own validator (one validator per section: docs/checks.md).

Paths are relative to the show file and must stay inside the show's folder
tree: the folder holding the show file's folder (a show lives in a
project's ``cues/``, beside ``venues/`` and ``recordings/``), unless
``allow_outside`` is given.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from showrender.errors import FormatError, NotMine
from showrender.formats.limits import check_show_length
from showrender.formats.exr import COMPRESSIONS
from showrender.formats.registry import Format, registry
from showrender.formats.show_patch import patch_from_doc
from showrender.formats.venue_json import read_venue_json
from showrender.formats.yaml_fields import load_yaml, located
from showrender.model.look import Fog
from showrender.model.venue import mark_aim_name
from showrender.model.show import (
    DEFAULT_EXR_COMPRESSION, DEFAULT_FOG_SCALE, DEFAULT_PREVIEWS, FOG_SCALES, PREVIEWS, Cue, Effect, FixtureLevels,
    MediaSpec, RenderSettings, Section, Show, VideoSettings,
)

NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class FogDoc(_Model):
    density: NonNeg
    albedo: Fraction = 0.9
    anisotropy: Annotated[float, Field(gt=-1, lt=1)] = 0.0


class LevelsDoc(_Model):
    intensity: Fraction | None = None
    pan_deg: Finite | None = None
    tilt_deg: Finite | None = None
    aim: Union[str, Annotated[list[Finite], Field(min_length=3, max_length=3)]] | None = None
    color: Union[str, Annotated[list[NonNeg], Field(min_length=3, max_length=3)]] | None = None
    zoom_deg: Annotated[float, Field(gt=0, lt=360)] | None = None
    gobo: str | None = None
    gobo_rotation_deg: Finite | None = None
    frost: Fraction | None = None
    iris: Fraction | None = None
    prism: bool | None = None
    strobe_hz: NonNeg | None = None
    dmx: dict[Annotated[int, Field(ge=1, le=512)], Annotated[int, Field(ge=0, le=255)]] = Field(default_factory=dict)


class EffectDoc(_Model):
    shape: Literal["circle", "eight", "line", "diamond", "square", "triangle", "lissajous"] = "circle"
    width_deg: Annotated[float, Field(ge=0, le=720, allow_inf_nan=False)] = 20.0
    height_deg: Annotated[float, Field(ge=0, le=720, allow_inf_nan=False)] = 20.0
    period_s: Annotated[float, Field(gt=0, le=3600, allow_inf_nan=False)] = 4.0
    phase_deg: Finite = 0.0
    rotation_deg: Finite = 0.0
    reverse: bool = False
    ratio: Annotated[list[Annotated[int, Field(ge=1, le=16)]], Field(min_length=2, max_length=2)] = [1, 2]


class CueDoc(_Model):
    cue: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    label: str = ""
    fade: NonNeg = 0.0
    up: NonNeg | None = None
    down: NonNeg | None = None
    move: NonNeg | None = None
    delay: NonNeg = 0.0
    hold: NonNeg | None = None
    follow: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    levels: dict[str, LevelsDoc] = Field(default_factory=dict)
    effects: dict[str, Union[EffectDoc, Literal[False, "off"]]] = Field(default_factory=dict)  # YAML reads off as false


class MediaDoc(_Model):
    file: str
    loop: bool = True
    start_s: Finite = 0.0


class VideoDoc(_Model):
    codec: Literal["h264", "hevc10", "prores"] = "h264"
    crf: Annotated[int, Field(ge=0, le=51)] = 18
    caption: bool = False


class RenderDoc(_Model):
    fog_steps: Annotated[int, Field(ge=0, le=256)] = 8
    seed: int = 0
    min_hold_s: Annotated[float, Field(gt=0)] = 0.5
    shutter_deg: Annotated[float, Field(gt=0, le=360)] = 360.0
    exr_compression: Literal[COMPRESSIONS] = DEFAULT_EXR_COMPRESSION
    png: bool = True  # the older switch: false is previews: none
    previews: Literal[PREVIEWS] | None = None
    video: VideoDoc = Field(default_factory=VideoDoc)
    chunk_frames: Annotated[int, Field(ge=1, le=100000)] = 240
    cache_dtype: Literal["auto", "float16", "float32"] = "auto"
    motion_samples: Annotated[int, Field(ge=1, le=64)] = 1
    # where the cue and timecode are burnt in; video.caption: true is the older spelling of "movie"
    caption: Literal["movie", "previews", "both", "none"] | None = None
    fog_scale: float = DEFAULT_FOG_SCALE

    @field_validator("fog_scale")
    @classmethod
    def _fog_scale(cls, v: float) -> float:
        if float(v) not in FOG_SCALES:
            raise ValueError(f"expected one of {', '.join(f'{s:g}' for s in FOG_SCALES)}")
        return float(v)


class ShowDoc(_Model):
    showrender: Literal[1]
    name: Annotated[str, Field(min_length=1)]
    venue: Annotated[str, Field(min_length=1)]
    fps: Annotated[float, Field(gt=0, le=240)] = 30.0
    exposure_ev: Finite = 0.0
    fog: FogDoc | None = None
    patch: list[Any]
    timeline: str | None = None
    cues: list[CueDoc] | None = None
    media: dict[str, MediaDoc] = Field(default_factory=dict)
    render: RenderDoc = Field(default_factory=RenderDoc)
    checks: Any = None  # the checks' own section: kept as written for parse_checks (docs/checks.md)
    notes: Any = None

    @field_validator("name")
    @classmethod
    def _plain_name(cls, v: str) -> str:
        if any(c in v for c in "/\\\0") or v in (".", ".."):
            raise ValueError("a show name is used as a folder name: no slashes")
        return v


class _Where:
    """Errors of one show file, located at the line of their field."""

    def __init__(self, path: Path, lines: dict[str, int]):
        self.path, self.lines = path, lines

    def fail(self, field: str, message: str) -> FormatError:
        return FormatError(self.path, located(self.lines, field), message)


def _loc_path(loc: tuple, data: Any) -> str:
    """A pydantic error location as a field path of the document: it is walked
    along the data, so the parts that are not there (the union member or type
    being tried: ``EffectDoc``, ``literal['off']``, ``str``...) drop out."""
    out, node = "", data
    for part in loc:
        if isinstance(part, int) and isinstance(node, list) and 0 <= part < len(node):
            out, node = f"{out}[{part}]", node[part]
        elif isinstance(node, dict) and part in node:
            out, node = (f"{out}.{part}" if out else str(part)), node[part]
    return out


def _describe(err: dict) -> str:
    kind, msg = err["type"], err["msg"]
    found = err.get("input")
    if kind == "extra_forbidden":
        return "unknown field"
    if kind == "missing":
        return "required field missing"
    text = repr(found) if not isinstance(found, (dict, list)) or len(repr(found)) < 60 else type(found).__name__
    return f"{msg[0].lower() + msg[1:]}, found {text}"


# -- the reader -------------------------------------------------------------------


def read_show(path: str | Path, allow_outside: bool = False) -> Show:
    """Read and validate a show file; every path made absolute and checked.

    The file is parsed once (the patch section goes to :func:`patch_from_doc`) and the
    venue's ``venue.json`` read once, by its one reader (no passes loaded): its light
    ids check the patch, its marks resolve ``aim`` and are kept on the show for the
    checks, with the ``checks:`` section as written and its lines.
    """
    path = Path(path)
    data, lines = load_yaml(path, "show file")
    where = _Where(path, lines)
    if not isinstance(data, dict):
        raise FormatError(path, None, "expected a YAML mapping (showrender: 1, name: ..., venue: ..., patch: [...])")
    if "showrender" not in data:
        raise FormatError(path, None, "not a show file: missing 'showrender: 1' at the top")
    try:
        doc = ShowDoc.model_validate(data)
    except ValidationError as err:
        first = err.errors()[0]
        field = _loc_path(first["loc"], data) or ".".join(map(str, first["loc"]))
        if first["type"] == "extra_forbidden" or first["type"] == "missing":
            field = ".".join(str(p) if not isinstance(p, int) else f"[{p}]" for p in first["loc"]).replace(".[", "[")
        raise where.fail(field, _describe(first)) from None
    base = path.resolve().parent
    root = base.parent

    def resolve(rel: str, field: str, kind: str, must: str = "file") -> Path:
        if "\0" in rel:  # no file system takes it; Path.resolve would raise ValueError
            raise where.fail(field, f"expected a path, found {rel!r} (it holds a NUL byte)")
        p = Path(rel)
        full = (p if p.is_absolute() else base / p).resolve()
        if not allow_outside and not full.is_relative_to(root):
            raise where.fail(field, f"{rel} is outside the show's folder tree ({root}); "
                                    "use --allow-outside to allow it")
        ok = full.is_dir() if must == "dir" else full.is_file()
        if not ok:
            raise where.fail(field, f"no such {kind}: {rel} (looked at {full})")
        return full

    venue = resolve(doc.venue, "venue", "venue folder", "dir")
    if not (venue / "venue.json").is_file():
        raise where.fail("venue", f"{doc.venue} has no venue.json")
    if (doc.timeline is None) == (doc.cues is None):
        raise where.fail("cues" if doc.cues is not None else "timeline",
                         "give either a recorded timeline: or a programmed cues: list, exactly one")
    fixtures, _ = patch_from_doc(data, lines, path)
    ids = [fx.id for fx in fixtures]
    for i, fx in enumerate(fixtures):
        # a built-in key (generic/dimmer) has no file ending; a path to a profile file must exist
        if fx.profile.lower().endswith((".json", ".gdtf", ".qxf")):
            resolve(fx.profile, f"patch[{i}].profile", "profile file")
    spec = read_venue_json(venue)
    lights = {light.id for light in spec.lights}
    marks = {m.name: m for m in spec.marks}  # aim: NAME resolves to Mark.aim_point
    warnings: list[str] = []
    cues: list[Cue] = []
    known = set(ids)
    for i, c in enumerate(doc.cues or []):
        cues.append(_cue(c, i, data["cues"][i], where, known, marks, cues))
    _check_follow(cues, where)
    check_show_length(cues, doc.fps, path, located(lines, "cues"))
    timeline = resolve(doc.timeline, "timeline", "timeline file") if doc.timeline else None
    media = []
    for fid, m in doc.media.items():
        if fid not in ids:
            raise where.fail(f"media.{fid}", f"no fixture {fid!r} in the patch (patch has: {', '.join(ids)})")
        media.append(MediaSpec(fid, resolve(m.file, f"media.{fid}.file", "media file"), m.loop, m.start_s))
    for i, fx in enumerate(fixtures):
        if fx.light is not None and fx.light not in lights:
            raise where.fail(f"patch[{i}].light",
                             f"unknown venue light {fx.light!r} (venue has: {', '.join(sorted(lights))})")
    r = doc.render
    caption = r.caption
    if caption is None:
        caption = "movie" if r.video.caption else "none"
    elif "caption" in r.video.model_fields_set and r.video.caption != (caption in ("movie", "both")):
        raise where.fail("render.caption", f"render.caption is {caption!r} but render.video.caption is "
                                           f"{str(r.video.caption).lower()}: give one of them")
    previews = r.previews
    if previews is None:
        previews = DEFAULT_PREVIEWS if r.png else "none"
    elif "png" in r.model_fields_set and r.png != (previews != "none"):
        raise where.fail("render.previews", f"render.previews is {previews!r} but render.png is "
                                            f"{str(r.png).lower()}: give one of them")
    render = RenderSettings(
        fog_steps=r.fog_steps, seed=r.seed, min_hold_s=r.min_hold_s, shutter_deg=r.shutter_deg,
        exr_compression=r.exr_compression, png=previews != "none", previews=previews,
        video=VideoSettings(r.video.codec, r.video.crf, r.video.caption),
        chunk_frames=r.chunk_frames, cache_dtype=r.cache_dtype, motion_samples=r.motion_samples,
        caption=caption, fog_scale=r.fog_scale,
    )
    checks = Section(data.get("checks"), {k: v for k, v in lines.items() if k == "checks" or k.startswith("checks.")})
    return Show(
        path=path.resolve(), name=doc.name, venue=venue, fps=float(doc.fps), patch=tuple(fixtures),
        exposure_ev=doc.exposure_ev,
        fog=None if doc.fog is None else Fog(doc.fog.density, doc.fog.albedo, doc.fog.anisotropy),
        cues=tuple(cues), timeline=timeline, media=tuple(media), render=render,
        marks=spec.marks, checks=checks,
        warnings=tuple(warnings),
    )


def _num_text(v: Any) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return str(v)


def _cue(c: CueDoc, i: int, raw: dict, where: _Where, ids: set[str], marks: dict, before: list[Cue]) -> Cue:
    at = f"cues[{i}]"
    text = _num_text(raw.get("cue"))
    if before and c.cue <= before[-1].number:
        raise where.fail(f"{at}.cue", f"cue {text} comes after cue {before[-1].number_text}: "
                                      "cue numbers must increase down the list")
    if c.hold is not None and c.follow is not None:
        raise where.fail(f"{at}.follow", "give hold (wait after the fade) or follow (auto-follow time), not both")
    up = c.fade if c.up is None else c.up
    down = c.fade if c.down is None else c.down
    move = up if c.move is None else c.move
    levels = {}
    for fid, lv in c.levels.items():
        if fid not in ids:
            raise where.fail(f"{at}.levels.{fid}", f"no fixture {fid!r} in the patch (patch has: {', '.join(sorted(ids))})")
        aim, mark = None, None
        if isinstance(lv.aim, str):
            name, at_floor = mark_aim_name(lv.aim)
            if at_floor is None:
                raise where.fail(f"{at}.levels.{fid}.aim", f"expected a mark name, NAME@floor or [x, y, z], found {lv.aim!r}")
            if name not in marks:
                raise where.fail(f"{at}.levels.{fid}.aim",
                                 f"no mark {name!r} in the venue (marks: {', '.join(marks) or 'none'})")
            aim, mark = marks[name].aim_point(at_floor), lv.aim
        elif lv.aim is not None:
            aim = tuple(lv.aim)
        if lv.aim is not None and (lv.pan_deg is not None or lv.tilt_deg is not None):
            raise where.fail(f"{at}.levels.{fid}.aim", "give aim or pan_deg/tilt_deg, not both")
        color = lv.color
        if isinstance(color, list):
            color = tuple(color)
        levels[fid] = FixtureLevels(
            intensity=lv.intensity, pan_deg=lv.pan_deg, tilt_deg=lv.tilt_deg, aim=aim, aim_mark=mark,
            color=color, zoom_deg=lv.zoom_deg, gobo=lv.gobo, gobo_rotation_deg=lv.gobo_rotation_deg,
            frost=lv.frost, iris=lv.iris, prism=lv.prism, strobe_hz=lv.strobe_hz, dmx=dict(lv.dmx),
        )
    effects: dict[str, Effect | None] = {}
    for fid, e in c.effects.items():
        if fid not in ids:
            raise where.fail(f"{at}.effects.{fid}", f"no fixture {fid!r} in the patch (patch has: {', '.join(sorted(ids))})")
        if e is False or e == "off":
            effects[fid] = None
        else:
            effects[fid] = Effect(e.shape, e.width_deg, e.height_deg, e.period_s, e.phase_deg, e.rotation_deg,
                                  e.reverse, (e.ratio[0], e.ratio[1]))
    return Cue(number=c.cue, number_text=text, label=c.label, up=up, down=down, move=move, delay=c.delay,
               hold=c.hold or 0.0, follow=c.follow, levels=levels, line=where.lines.get(at), effects=effects)


def _check_follow(cues: list[Cue], where: _Where) -> None:
    for i, c in enumerate(cues):
        if c.follow is None:
            continue
        longest = c.delay + max(c.up, c.down, c.move)
        if c.follow + 1e-9 < longest:
            nxt = cues[i + 1].number_text if i + 1 < len(cues) else "the end"
            raise where.fail(f"cues[{i}].follow",
                             f"cue {c.number_text} follows on to {nxt} after {c.follow:g} s, but its own delay and "
                             f"fade take {longest:g} s: make follow at least {longest:g} or the fade shorter")
        if not math.isfinite(c.follow):
            raise where.fail(f"cues[{i}].follow", "expected a finite time")


def _read_for_registry(path: Path, **kwargs: Any) -> Show:
    try:
        head = path.read_bytes()[:4096].decode("utf-8", errors="replace")
    except OSError:
        raise NotMine() from None
    if "showrender:" not in head:
        raise NotMine()
    return read_show(path, allow_outside=kwargs.get("allow_outside", False))


registry("show").register(Format("show-yaml", "showrender show file (YAML, showrender: 1)", (".yaml", ".yml"),
                                 read=_read_for_registry))
