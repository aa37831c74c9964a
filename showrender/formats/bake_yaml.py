"""Bake files (YAML, ``showrender-bake: 1``): what ``showrender bake`` renders.

A bake file names the scene (a Mitsuba 3 XML file and/or OBJ, PLY and glTF
meshes with materials), the camera (FORMATS.md camera), the fixture
positions, marks and gobos of the venue to write, its resolution and the
samples per pixel. docs/baking.md has the reference and a full example.

Paths are relative to the bake file. Every field is checked here, before
Mitsuba is imported; errors name the file, the line and the field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from showrender.formats.yaml_fields import YamlFields, load_yaml

FORMAT_KEY = "showrender-bake"
VERSION = 1
MESH_SUFFIXES = (".obj", ".ply", ".gltf", ".glb")
# Built-in material kinds -> their fields (besides "type"). "mitsuba" passes a
# BSDF dict through unchanged for anything else Mitsuba has.
MATERIAL_FIELDS = {
    "diffuse": {"color"},
    "plastic": {"color", "roughness"},
    "metal": {"color", "preset", "roughness"},
    "mitsuba": {"bsdf"},
}
METAL_PRESETS = ("Ag", "Al", "Au", "Cr", "Cu", "Hg", "none")

_TOP = {FORMAT_KEY, "name", "out", "scene", "materials", "camera", "resolution", "spp", "indirect",
        "lights", "marks", "gobos", "fog_far_m", "shadow_maps", "notes"}
_SCENE = {"xml", "meshes"}
_MESH = {"file", "material", "translate", "rotate_z_deg", "scale", "flip_normals", "name"}
_CAMERA = {"position", "look_at", "up", "fov_deg", "fov_axis", "width", "height"}
_LIGHT = {"id", "position", "pass_intensity", "notes"}
_SHADOW_MAPS = {"resolution", "supersample", "near_m"}

# Distance maps (FORMATS.md lights[].shadow), one per fixture position, unless
# ``shadow_maps: false``: lat-long, width = 2 x height.
SHADOW_RESOLUTION = (2048, 1024)  # 0.18 degrees per texel at the equator: 2 cm at 6 m
SHADOW_HEIGHTS = (8, 4096)        # bounds on the height; 8192 x 4096 is 34 M rays per map
SHADOW_SUPERSAMPLE = 2            # rays per axis in a texel at a depth edge (minimum kept)
SHADOW_NEAR_M = 0.05              # surfaces this near the lens (its own fixture) are ignored


@dataclass(frozen=True)
class Material:
    """A named BSDF: ``kind`` one of MATERIAL_FIELDS; colours linear RGB in [0, 1]."""

    name: str
    kind: str
    color: tuple[float, float, float] = (0.5, 0.5, 0.5)
    roughness: float = 0.0
    preset: str = "none"
    bsdf: dict | None = None  # kind "mitsuba": a Mitsuba BSDF dict


@dataclass(frozen=True)
class MeshEntry:
    """A mesh file placed in the world: scale, then rotate about +Z (degrees), then translate (m)."""

    file: Path
    material: str | None
    translate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotate_z_deg: float = 0.0
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    flip_normals: bool = False
    name: str = ""
    field: str = ""  # the bake-file field, for errors found later (Mitsuba load)


@dataclass(frozen=True)
class BakeLight:
    """A fixture position: world metres; ``pass_intensity`` candela (W/sr)."""

    id: str
    position: tuple[float, float, float]
    pass_intensity: float = 1000.0
    notes: str | None = None


@dataclass(frozen=True)
class ShadowMaps:
    """The bake file's ``shadow_maps``: map size (texels) and how its rays are cast."""

    width: int = SHADOW_RESOLUTION[0]
    height: int = SHADOW_RESOLUTION[1]
    supersample: int = SHADOW_SUPERSAMPLE
    near_m: float = SHADOW_NEAR_M


@dataclass
class BakeSpec:
    """A validated bake file; paths absolute."""

    path: Path
    name: str
    out: Path
    xml: Path | None
    meshes: list[MeshEntry]
    materials: dict[str, Material]
    camera: dict[str, Any]  # FORMATS.md camera without width/height
    width: int | None
    height: int | None
    spp: int | None
    indirect: bool
    lights: list[BakeLight]
    marks: list[dict[str, Any]]
    gobos: dict[str, Path]
    fog_far_m: float | None = None
    lines: dict[str, int] = field(default_factory=dict)
    shadow_maps: ShadowMaps | None = field(default_factory=ShadowMaps)  # None: ``shadow_maps: false``

    def fail(self, field_name: str | None, message: str):
        """A FormatError naming this file, the field's line and the field (for errors found later)."""
        return YamlFields(self.path, self.lines).fail(field_name, message)


def read_bake_yaml(path: str | Path) -> BakeSpec:
    """Read and validate a bake file (every field, every referenced file)."""
    path = Path(path)
    data, lines = load_yaml(path, "bake file")
    f = YamlFields(path, lines)
    root = path.parent.resolve()
    if not isinstance(data, dict):
        raise f.fail(None, f"expected a YAML mapping starting with '{FORMAT_KEY}: {VERSION}'")
    if FORMAT_KEY not in data:
        raise f.fail(None, f"not a bake file: missing '{FORMAT_KEY}: {VERSION}'")
    if data[FORMAT_KEY] != VERSION:
        raise f.fail(FORMAT_KEY, f"unknown bake file version {data[FORMAT_KEY]!r} (this version reads {VERSION})")
    f.unknown(data, _TOP)

    def file_in(value: Any, field_name: str, what: str, suffixes: tuple[str, ...] | None = None) -> Path:
        text = f.string(value, field_name)
        p = (root / text).resolve() if not Path(text).is_absolute() else Path(text)
        if suffixes and p.suffix.lower() not in suffixes:
            raise f.fail(field_name, f"expected a {' / '.join(suffixes)} file, found {text!r}")
        if not p.is_file():
            raise f.fail(field_name, f"no such {what}: {text}")
        return p

    # Materials first: meshes refer to them.
    materials: dict[str, Material] = {}
    mats_doc = f.obj(data.get("materials", {}) or {}, "materials")
    for name, m in mats_doc.items():
        pre = f"materials.{name}"
        f.obj(m, pre)
        kind = f.required(m, "type", pre + ".")
        if kind not in MATERIAL_FIELDS:
            raise f.fail(pre + ".type", f"unknown material type {kind!r} (expected one of: {', '.join(MATERIAL_FIELDS)})")
        f.unknown(m, MATERIAL_FIELDS[kind] | {"type"}, pre + ".")
        if kind == "mitsuba":
            bsdf = f.obj(f.required(m, "bsdf", pre + "."), pre + ".bsdf")
            if not isinstance(bsdf.get("type"), str):
                raise f.fail(pre + ".bsdf.type", "expected a Mitsuba BSDF plugin name (diffuse, roughplastic, ...)")
            materials[str(name)] = Material(str(name), kind, bsdf=bsdf)
            continue
        color = _color(f, m.get("color", [0.5, 0.5, 0.5]), pre + ".color")
        rough = f.number(m.get("roughness", 0.0), pre + ".roughness", 0.0, 1.0)
        preset = m.get("preset", "none")
        if preset not in METAL_PRESETS:
            raise f.fail(pre + ".preset", f"unknown metal {preset!r} (expected one of: {', '.join(METAL_PRESETS)})")
        materials[str(name)] = Material(str(name), kind, color, rough, preset)

    scene = f.obj(f.required(data, "scene"), "scene")
    f.unknown(scene, _SCENE, "scene.")
    xml = file_in(scene["xml"], "scene.xml", "Mitsuba XML scene", (".xml",)) if "xml" in scene else None
    meshes: list[MeshEntry] = []
    meshes_doc = scene.get("meshes", []) or []
    if not isinstance(meshes_doc, list):
        raise f.fail("scene.meshes", "expected a list of meshes ({file: stage.obj, material: ...})")
    for i, mesh in enumerate(meshes_doc):
        pre = f"scene.meshes[{i}]"
        f.obj(mesh, pre)
        f.unknown(mesh, _MESH, pre + ".")
        mfile = file_in(f.required(mesh, "file", pre + "."), pre + ".file", "mesh file", MESH_SUFFIXES)
        material = mesh.get("material")
        if material is None and mfile.suffix.lower() in (".obj", ".ply"):
            raise f.fail(pre + ".material", "missing: OBJ and PLY meshes need a material from 'materials'")
        if material is not None:
            material = f.string(material, pre + ".material")
            if material not in materials:
                known = ", ".join(sorted(materials)) or "none defined"
                raise f.fail(pre + ".material", f"unknown material {material!r} (materials: {known})")
        scale = mesh.get("scale", 1.0)
        if isinstance(scale, (int, float)) and not isinstance(scale, bool):
            s = f.number(scale, pre + ".scale", 0, lo_open=True)
            scale3 = (s, s, s)
        else:
            scale3 = f.vec3(scale, pre + ".scale")
            if any(c == 0 for c in scale3):
                raise f.fail(pre + ".scale", "expected non-zero scale factors")
        flip = mesh.get("flip_normals", False)
        if not isinstance(flip, bool):
            raise f.fail(pre + ".flip_normals", f"expected true or false, found {flip!r}")
        meshes.append(MeshEntry(
            file=mfile, material=material,
            translate=f.vec3(mesh.get("translate", [0, 0, 0]), pre + ".translate"),
            rotate_z_deg=f.number(mesh.get("rotate_z_deg", 0.0), pre + ".rotate_z_deg"),
            scale=scale3, flip_normals=flip,
            name=f.string(mesh.get("name", f"mesh{i}"), pre + ".name"), field=pre + ".file",
        ))
    if xml is None and not meshes:
        raise f.fail("scene", "expected 'xml' (a Mitsuba scene) and/or 'meshes' (OBJ, PLY, glTF)")

    camera, width, height = camera_fields(f, f.obj(f.required(data, "camera"), "camera"))
    if "resolution" in data:
        res = data["resolution"]
        if not isinstance(res, list) or len(res) != 2:
            raise f.fail("resolution", f"expected [width, height], found {res!r}")
        rw = f.integer(res[0], "resolution[0]", 1, 65536)
        rh = f.integer(res[1], "resolution[1]", 1, 65536)
        if (width, height) != (None, None) and (width, height) != (rw, rh):
            raise f.fail("resolution", f"{rw}x{rh} disagrees with camera.width/height {width}x{height}: give one")
        width, height = rw, rh

    spp = data.get("spp")
    if spp is not None:
        spp = f.integer(spp, "spp", 1, 1 << 20)
    indirect = data.get("indirect", False)
    if not isinstance(indirect, bool):
        raise f.fail("indirect", f"expected true or false, found {indirect!r}")

    lights_doc = f.required(data, "lights")
    if not isinstance(lights_doc, list) or not lights_doc:
        raise f.fail("lights", "expected a non-empty list of fixture positions ({id: L1, position: [x, y, z]})")
    lights: list[BakeLight] = []
    for i, item in enumerate(lights_doc):
        pre = f"lights[{i}]"
        f.obj(item, pre)
        f.unknown(item, _LIGHT, pre + ".")
        lid = f.required(item, "id", pre + ".")
        if isinstance(lid, int) and not isinstance(lid, bool):
            lid = str(lid)
        lid = f.string(lid, pre + ".id")
        if "/" in lid or "\\" in lid or lid.startswith(".") or any(c.isspace() for c in lid):
            raise f.fail(pre + ".id", f"not usable as a file name: {lid!r}")
        if any(light.id == lid for light in lights):
            raise f.fail(pre + ".id", f"duplicate light id {lid!r}")
        notes = item.get("notes")
        if notes is not None and not isinstance(notes, str):
            raise f.fail(pre + ".notes", "expected text")
        lights.append(BakeLight(lid, f.vec3(f.required(item, "position", pre + "."), pre + ".position"),
                                f.number(item.get("pass_intensity", 1000.0), pre + ".pass_intensity", 0, lo_open=True),
                                notes))

    marks = [{**m, "position": list(m["position"])} for m in f.marks(data.get("marks"))]

    gobos = {}
    for name, rel in f.obj(data.get("gobos", {}) or {}, "gobos").items():
        name = str(name)
        if not name or "/" in name or name.startswith("."):
            raise f.fail(f"gobos.{name}", "gobo name not usable as a file name")
        gobos[name] = file_in(rel, f"gobos.{name}", "gobo image")

    out = data.get("out")
    out_path = root if out is None else (root / f.string(out, "out")).resolve()
    far = data.get("fog_far_m")
    return BakeSpec(
        path=path, name=f.string(data.get("name", path.parent.name), "name"), out=out_path, xml=xml,
        meshes=meshes, materials=materials, camera=camera, width=width, height=height, spp=spp,
        indirect=indirect, lights=lights, marks=marks, gobos=gobos,
        fog_far_m=None if far is None else f.number(far, "fog_far_m", 0, lo_open=True), lines=lines,
        shadow_maps=_shadow_maps(f, data.get("shadow_maps", True)),
    )


def _shadow_maps(f: YamlFields, doc: Any) -> ShadowMaps | None:
    """``shadow_maps``: absent or true (the defaults), false (none), or {resolution, supersample, near_m}."""
    if doc is False:
        return None
    if doc is True or doc is None:
        return ShadowMaps()
    f.obj(doc, "shadow_maps")
    f.unknown(doc, _SHADOW_MAPS, "shadow_maps.")
    width, height = SHADOW_RESOLUTION
    if "resolution" in doc:
        res = doc["resolution"]
        if not isinstance(res, list) or len(res) != 2:
            raise f.fail("shadow_maps.resolution", f"expected [width, height] with width = 2 x height "
                                                   f"(default {list(SHADOW_RESOLUTION)}), found {res!r}")
        lo, hi = SHADOW_HEIGHTS
        width = f.integer(res[0], "shadow_maps.resolution[0]", 2 * lo, 2 * hi)
        height = f.integer(res[1], "shadow_maps.resolution[1]", lo, hi)
        if width != 2 * height:
            raise f.fail("shadow_maps.resolution", f"a lat-long map is twice as wide as high: expected "
                                                   f"[{2 * height}, {height}] or [{width}, {width // 2}], "
                                                   f"found [{width}, {height}]")
    supersample = f.integer(doc.get("supersample", SHADOW_SUPERSAMPLE), "shadow_maps.supersample", 1, 8)
    near = f.number(doc.get("near_m", SHADOW_NEAR_M), "shadow_maps.near_m", 0.0, 1.0)
    return ShadowMaps(width, height, supersample, near)


def _color(f: YamlFields, value: Any, field_name: str) -> tuple[float, float, float]:
    v = f.vec3(value, field_name)
    if any(c < 0 or c > 1 for c in v):
        raise f.fail(field_name, f"expected linear RGB reflectances in [0, 1], found {list(v)}")
    return v


def camera_fields(f: YamlFields, cam: dict) -> tuple[dict[str, Any], int | None, int | None]:
    """A FORMATS.md camera (width and height optional): (camera dict without them, width, height)."""
    f.unknown(cam, _CAMERA, "camera.")
    position, look_at, up, fov, fov_axis = f.camera_pose(cam)
    width = cam.get("width")
    height = cam.get("height")
    if (width is None) != (height is None):
        raise f.fail("camera.width" if width is None else "camera.height", "give both width and height, or neither")
    if width is not None:
        width = f.integer(width, "camera.width", 1, 65536)
        height = f.integer(height, "camera.height", 1, 65536)
    out = {"position": list(position), "look_at": list(look_at), "up": list(up), "fov_deg": fov, "fov_axis": fov_axis}
    return out, width, height
