"""Import mapping files (YAML, ``showrender-import: 1``): passes rendered elsewhere -> a venue.

The mapping says which EXR file, layer and channels hold the position AOV,
the hit mask and each fixture's point-light pass, plus what the EXRs do
not carry: the camera, the fixture positions and intensities, marks and
gobos. docs/baking.md has the reference and the Blender set-up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from showrender.formats.bake_yaml import camera_fields
from showrender.formats.yaml_fields import YamlFields, load_yaml

FORMAT_KEY = "showrender-import"
VERSION = 1
_TOP = {FORMAT_KEY, "name", "camera", "position", "lights", "marks", "gobos", "fog_far_m", "notes"}
_POSITION = {"file", "layer", "channels", "hit"}
_HIT = {"file", "layer", "channel", "threshold"}
_LIGHT = {"id", "position", "pass_intensity", "watts", "file", "layer", "channels", "shadow", "notes"}
_SHADOW = {"file", "layer", "channel", "from", "rotation_deg"}
# Where a distance map comes from: already in the FORMATS.md lat-long layout, or
# a Blender Cycles equirectangular render of its Z pass (docs/baking.md).
SHADOW_SOURCES = ("showrender", "blender")
BLENDER_ROTATION_DEG = (90.0, 0.0, -90.0)  # the camera looking along world +X, up +Z: an exact mirror of ours


@dataclass(frozen=True)
class ChannelRef:
    """Channels ``names`` of ``layer`` ("" = unprefixed) in ``file``; ``field`` names it in errors."""

    file: Path
    layer: str
    names: tuple[str, ...]
    field: str


@dataclass(frozen=True)
class ShadowRef:
    """A light's distance map: one channel in an EXR, in our layout or Blender's.

    ``rotation_deg``: the Blender camera's rotation (XYZ Euler, degrees) when
    ``source`` is "blender".
    """

    channel: ChannelRef
    source: str = "showrender"
    rotation_deg: tuple[float, float, float] = BLENDER_ROTATION_DEG


@dataclass(frozen=True)
class ImportLight:
    id: str
    position: tuple[float, float, float]
    pass_intensity: float  # candela (W/sr)
    channels: ChannelRef
    notes: str | None = None
    shadow: ShadowRef | None = None


@dataclass
class ImportSpec:
    path: Path
    name: str
    camera: dict[str, Any]  # FORMATS.md camera, width/height optional (taken from the EXR)
    width: int | None
    height: int | None
    position: ChannelRef
    hit: ChannelRef | None  # None: A of the position layer if present, else "position is not (0, 0, 0)"
    hit_threshold: float
    lights: list[ImportLight]
    marks: list[dict[str, Any]]
    gobos: dict[str, Path]
    fog_far_m: float | None = None
    lines: dict[str, int] = field(default_factory=dict)

    def fail(self, field_name: str | None, message: str):
        return YamlFields(self.path, self.lines).fail(field_name, message)


def read_import_yaml(path: str | Path) -> ImportSpec:
    """Read and validate a mapping file; EXR paths are relative to it and must exist."""
    path = Path(path)
    data, lines = load_yaml(path, "import mapping")
    f = YamlFields(path, lines)
    root = path.parent.resolve()
    if not isinstance(data, dict) or FORMAT_KEY not in data:
        raise f.fail(None, f"not an import mapping: expected a YAML mapping with '{FORMAT_KEY}: {VERSION}'")
    if data[FORMAT_KEY] != VERSION:
        raise f.fail(FORMAT_KEY, f"unknown version {data[FORMAT_KEY]!r} (this version reads {VERSION})")
    f.unknown(data, _TOP)

    def exr(value: Any, field_name: str) -> Path:
        text = f.string(value, field_name)
        p = (root / text).resolve()
        if not p.is_file():
            raise f.fail(field_name, f"no such EXR file: {text}")
        return p

    def names(value: Any, field_name: str, default: tuple[str, ...]) -> tuple[str, ...]:
        if value is None:
            return default
        if not isinstance(value, list) or len(value) != 3 or not all(isinstance(v, str) and v for v in value):
            raise f.fail(field_name, f"expected three channel names such as [R, G, B], found {value!r}")
        return tuple(value)

    camera, width, height = camera_fields(f, f.obj(f.required(data, "camera"), "camera"))
    pos = f.obj(f.required(data, "position"), "position")
    f.unknown(pos, _POSITION, "position.")
    position = ChannelRef(exr(f.required(pos, "file", "position."), "position.file"),
                          str(pos.get("layer", "") or ""), names(pos.get("channels"), "position.channels", ("X", "Y", "Z")),
                          "position")
    hit = None
    threshold = 0.5
    if pos.get("hit") is not None:
        h = f.obj(pos["hit"], "position.hit")
        f.unknown(h, _HIT, "position.hit.")
        hit = ChannelRef(exr(h.get("file", pos["file"]), "position.hit.file"), str(h.get("layer", "") or ""),
                         (f.string(f.required(h, "channel", "position.hit."), "position.hit.channel"),), "position.hit")
        threshold = f.number(h.get("threshold", 0.5), "position.hit.threshold", 0, 1, True, True)

    lights_doc = f.required(data, "lights")
    if not isinstance(lights_doc, list) or not lights_doc:
        raise f.fail("lights", "expected a non-empty list of fixtures ({id: L1, position: [x, y, z], file: L1.exr})")
    lights: list[ImportLight] = []
    for i, item in enumerate(lights_doc):
        pre = f"lights[{i}]"
        f.obj(item, pre)
        f.unknown(item, _LIGHT, pre + ".")
        lid = f.string(str(f.required(item, "id", pre + ".")), pre + ".id")
        if any(lt.id == lid for lt in lights):
            raise f.fail(pre + ".id", f"duplicate light id {lid!r}")
        if "/" in lid or "\\" in lid or lid.startswith("."):
            raise f.fail(pre + ".id", f"not usable as a file name: {lid!r}")
        if ("pass_intensity" in item) == ("watts" in item):
            raise f.fail(pre, "give exactly one of pass_intensity (candela) or watts (a Blender point light's power)")
        if "watts" in item:
            # Blender's point light (radius 0): radiant flux P in W spread evenly over 4 pi sr.
            intensity = f.number(item["watts"], pre + ".watts", 0, lo_open=True) / (4 * math.pi)
        else:
            intensity = f.number(item["pass_intensity"], pre + ".pass_intensity", 0, lo_open=True)
        ref = ChannelRef(exr(item.get("file", f"{lid}.exr"), pre + ".file"), str(item.get("layer", "") or ""),
                         names(item.get("channels"), pre + ".channels", ("R", "G", "B")), pre)
        notes = item.get("notes")
        shadow = None
        if item.get("shadow") is not None:
            shadow = _shadow(f, item["shadow"], pre + ".shadow", exr)
        lights.append(ImportLight(lid, f.vec3(f.required(item, "position", pre + "."), pre + ".position"),
                                  intensity, ref, notes if isinstance(notes, str) else None, shadow))

    marks = [{**m, "position": list(m["position"])} for m in f.marks(data.get("marks"))]
    gobos = {}
    for name, rel in f.obj(data.get("gobos", {}) or {}, "gobos").items():
        p = (root / f.string(rel, f"gobos.{name}")).resolve()
        if not p.is_file():
            raise f.fail(f"gobos.{name}", f"no such gobo image: {rel}")
        gobos[str(name)] = p
    far = data.get("fog_far_m")
    return ImportSpec(path=path, name=f.string(data.get("name", root.name), "name"), camera=camera,
                      width=width, height=height, position=position, hit=hit, hit_threshold=threshold,
                      lights=lights, marks=marks, gobos=gobos,
                      fog_far_m=None if far is None else f.number(far, "fog_far_m", 0, lo_open=True), lines=lines)


def _shadow(f: YamlFields, doc: Any, pre: str, exr) -> ShadowRef:
    """``lights[i].shadow``: a file name, or {file, layer, channel, from, rotation_deg}."""
    if isinstance(doc, str):
        doc = {"file": doc}
    f.obj(doc, pre)
    f.unknown(doc, _SHADOW, pre + ".")
    source = doc.get("from", "showrender")
    if source not in SHADOW_SOURCES:
        raise f.fail(pre + ".from", f"expected one of {', '.join(SHADOW_SOURCES)}, found {source!r}")
    if "rotation_deg" in doc and source != "blender":
        raise f.fail(pre + ".rotation_deg", "only for a Blender render (from: blender)")
    rotation = f.vec3(doc.get("rotation_deg", list(BLENDER_ROTATION_DEG)), pre + ".rotation_deg")
    ref = ChannelRef(exr(f.required(doc, "file", pre + "."), pre + ".file"), str(doc.get("layer", "") or ""),
                     (f.string(doc.get("channel", "Z"), pre + ".channel"),), pre)
    return ShadowRef(ref, source, rotation)
