"""An MVR rig to a bake file, meshes, GDTFs and a starter show (``showrender venue from-mvr``).

What :func:`import_mvr` writes into ``out`` (docs/baking.md, "MVR"):

- ``bake.yaml``: the converted meshes, one venue light per fixture at its
  GDTF beam lens (pan and tilt at home), the focus points as marks, a
  camera, the resolution; ``out: .`` so ``showrender bake`` fills ``out``.
- ``scene/*.ply``: the trusses, scene objects, supports, screens and
  symbols, in world metres (Z up), one PLY per material, and a floor.
- ``gdtf/*.gdtf``: the fixture types the rig uses, as found in the MVR.
- ``show.yaml``: ``venue: .``, the whole patch (one entry per fixture and
  DMX break, each fixture's mounting rotation from its MVR matrix, so DMX
  pan and tilt drive the beam the right way) and two cues.

Everything is written into a temporary folder beside ``out`` and renamed
at the end, so a failed import leaves nothing half written.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import yaml

from showrender.errors import FormatError, ShowrenderError, UnknownMode
from showrender.formats.gdtf import ModeGeometry, mode_geometry
from showrender.formats.gltf import write_ply
from showrender.formats.mvr import (
    MvrFixture, MvrScene, euler_xyz_deg, norm_uuid, read_model, read_mvr, rotation_part,
)

PASS_INTENSITY_CD = 1000.0
EYE_HEIGHT_M = 1.7
DEFAULT_FOV_DEG = 60.0
DEFAULT_RESOLUTION = (1920, 1080)
GREY = (0.5, 0.5, 0.5)   # linear reflectance of objects without a colour, and of the floor
FLOOR_MARGIN_M = 5.0


@dataclass
class PlannedFixture:
    """One MVR fixture as it will be patched: ids, profile file, mode, light position (world m)."""

    fixture: MvrFixture
    id: str
    gdtf_file: str            # relative to the output folder
    mode: str
    geometry: ModeGeometry
    light: tuple[float, float, float]
    rotation_deg: tuple[float, float, float]
    footprint: int
    pan_tilt: bool
    universe: int | None = None
    address: int | None = None
    auto_address: bool = False
    extra: list[dict[str, Any]] = field(default_factory=list)   # patch entries of further DMX breaks


@dataclass
class MeshGroup:
    """Triangles of one material, world metres."""

    material: str
    color: tuple[float, float, float]
    positions: list[np.ndarray] = field(default_factory=list)
    faces: list[np.ndarray] = field(default_factory=list)
    count: int = 0

    def add(self, positions: np.ndarray, faces: np.ndarray) -> None:
        self.faces.append(faces + self.count)
        self.positions.append(positions)
        self.count += len(positions)


@dataclass
class RigPlan:
    """Everything the import will write, computed before anything is written."""

    scene: MvrScene
    layers: list[str]
    fixtures: list[PlannedFixture]
    groups: dict[str, MeshGroup]
    marks: list[dict[str, Any]]
    floor_z: float
    bbox: tuple[tuple[float, float, float], tuple[float, float, float]] | None
    warnings: list[str]
    skipped_models: list[str]
    objects_used: int


@dataclass
class ImportReport:
    out: Path
    plan: RigPlan
    camera: dict[str, Any]
    bake_yaml: Path
    show_yaml: Path
    warnings: list[str]


def slug(text: str) -> str:
    """A name usable as a light id and file name: letters, digits, ``-``, ``_`` and ``.``."""
    s = re.sub(r"[^A-Za-z0-9_.-]+", "-", text.strip()).strip("-.") or "fixture"
    return s[:60]


def parse_layers(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise ShowrenderError("--layers: expected layer names separated by commas")
    return names


# -- planning ----------------------------------------------------------------------


def plan_rig(path: str | Path, layers: list[str] | None, workdir: Path) -> RigPlan:
    """Read the MVR and work out the patch, lights, meshes and marks (nothing written but ``workdir``'s GDTFs).

    ``workdir`` receives the GDTF files (``workdir/gdtf/``). Raises :class:`ShowrenderError` for a missing GDTF, a
    mode the GDTF lacks or an unknown layer; a model that cannot be read is
    skipped with a warning naming it.
    """
    scene = read_mvr(path)
    chosen = _choose_layers(scene, layers)
    warnings = list(scene.warnings)
    work = Path(workdir)
    fixtures = _plan_fixtures(scene, [f for f in scene.fixtures if f.layer in chosen], work, warnings)

    groups: dict[str, MeshGroup] = {}
    skipped: list[str] = []
    objects = [o for o in scene.objects if o.layer in chosen]
    for obj in objects:
        for geom in obj.geometries:
            try:
                meshes = read_model(scene, geom)
            except FormatError as err:
                skipped.append(f"{obj.kind} {obj.name!r}: {err}")
                continue
            for mesh in meshes:
                color = mesh.color if mesh.color is not None else GREY
                name = "grey" if mesh.color is None else "rgb-" + "".join(
                    f"{round(255 * min(max(c, 0.0), 1.0)):02x}" for c in color)
                groups.setdefault(name, MeshGroup(name, tuple(float(c) for c in color))).add(
                    mesh.positions, mesh.faces)
    warnings.extend(f"model skipped: {s}" for s in skipped)

    points = [np.asarray(f.light) for f in fixtures]
    points += [np.asarray(p.position) for p in scene.focus_points if p.layer in chosen]
    for g in groups.values():
        for p in g.positions:
            if len(p):
                points += [p.min(axis=0), p.max(axis=0)]
    bbox = None
    lowest = 0.0
    if points:
        stack = np.vstack(points)
        bbox = (tuple(float(v) for v in stack.min(axis=0)), tuple(float(v) for v in stack.max(axis=0)))
        lowest = bbox[0][2]
    floor_z = 0.0 if lowest >= -1e-6 else round(lowest - 0.01, 4)
    marks = _marks(scene, chosen, floor_z, warnings)
    return RigPlan(scene, chosen, fixtures, groups, marks, floor_z, bbox, warnings, skipped, len(objects))


def _choose_layers(scene: MvrScene, layers: list[str] | None) -> list[str]:
    if layers is None:
        return list(scene.layers)
    known = {name.lower(): name for name in scene.layers}
    chosen = []
    for name in layers:
        if name.lower() not in known:
            raise FormatError(scene.path, "--layers", f"no layer {name!r} (layers: "
                                                      f"{', '.join(repr(n) for n in scene.layers) or 'none'})")
        chosen.append(known[name.lower()])
    return chosen


def _fixture_ids(fixtures: list[MvrFixture]) -> list[str]:
    """Stable, unique patch ids: FixtureID and name; a repeated one gets the fixture's uuid prefix."""
    # FixtureID 0 is what writers put for "none" (pymvr, Vectorworks' unnumbered fixtures)
    base = [slug(f"{f.fixture_id}-{f.name}" if f.fixture_id not in ("", "0") else f.name) for f in fixtures]
    counts: dict[str, int] = {}
    for b in base:
        counts[b] = counts.get(b, 0) + 1
    out = []
    for b, f in zip(base, fixtures):
        out.append(b if counts[b] == 1 else f"{b}-{re.sub('[^0-9A-Fa-f]', '', f.uuid)[:8].lower()}")
    return out


def _plan_fixtures(scene: MvrScene, fixtures: list[MvrFixture], work: Path,
                   warnings: list[str]) -> list[PlannedFixture]:
    from showrender.profiles import load_profile

    gdtf_dir = work / "gdtf"
    gdtf_dir.mkdir(parents=True, exist_ok=True)
    written: dict[str, str] = {}
    geometry_cache: dict[tuple[str, str], tuple[ModeGeometry, int, bool]] = {}
    planned = []
    for fx, fid in zip(fixtures, _fixture_ids(fixtures)):
        where = f"Fixture {fx.name!r} ({fx.uuid})"
        if not fx.gdtf_spec:
            raise FormatError(scene.path, f"{where} GDTFSpec", "the fixture names no GDTF file")
        if fx.gdtf is None:
            raise FormatError(scene.path, f"{where} GDTFSpec", f"{fx.gdtf_spec!r} is not in the archive "
                                                               "(the MVR must carry the GDTF of every fixture)")
        if fx.gdtf not in written:
            name = slug(PurePosixPath(fx.gdtf).stem) + ".gdtf"
            while name in written.values():
                name = "x" + name
            (gdtf_dir / name).write_bytes(scene.member_bytes(fx.gdtf))
            written[fx.gdtf] = name
        local = gdtf_dir / written[fx.gdtf]
        key = (written[fx.gdtf], fx.mode or "")
        if key not in geometry_cache:
            try:
                geometry = mode_geometry(local, fx.mode)
                profile = load_profile(local)
                mode = profile.mode(geometry.mode)
            except UnknownMode as err:
                raise FormatError(scene.path, f"{where} GDTFMode",
                                  f"{fx.mode!r} is not a mode of {fx.gdtf} (modes: "
                                  f"{', '.join(repr(k) for k in err.known) or 'none'})") from None
            except FormatError as err:
                raise FormatError(scene.path, f"{where} GDTFSpec", f"its GDTF cannot be read: {err}") from None
            if fx.mode is None:
                warnings.append(f"{where}: no GDTFMode; using the GDTF's first mode {geometry.mode!r}")
            types = {cap.type for mc in mode.channels if mc.channel
                     for cap in profile.channels[mc.channel].capabilities}
            geometry_cache[key] = (geometry, mode.footprint, {"Pan", "Tilt"} <= types)
            if not geometry.lenses:
                warnings.append(f"{fx.gdtf}: no Beam geometry in mode {geometry.mode!r}: "
                                "the light is placed at the fixture's origin")
        geometry, footprint, pan_tilt = geometry_cache[key]
        lens = fx.to_world @ np.array([*geometry.beam_offset, 1.0])
        rot = euler_xyz_deg(rotation_part(fx.to_world))
        planned.append(PlannedFixture(fx, fid, f"gdtf/{written[fx.gdtf]}", geometry.mode, geometry,
                                      tuple(round(float(c), 6) + 0.0 for c in lens[:3]), rot, footprint, pan_tilt))
    _patch(scene, planned, warnings)
    return planned


def _patch(scene: MvrScene, planned: list[PlannedFixture], warnings: list[str]) -> None:
    """Universe and address of every break; fixtures without an address are patched after the others."""
    used: dict[int, int] = {}  # universe -> highest slot taken
    unpatched = []
    for p in planned:
        by_break = {a.dmx_break: a for a in p.fixture.addresses}
        main = by_break.get(0)
        if main is not None and p.footprint > 0:
            if main.address + p.footprint - 1 > 512:
                raise FormatError(scene.path, f"Fixture {p.fixture.name!r} Address",
                                  f"{main} with a footprint of {p.footprint} runs past address 512")
            p.universe, p.address = main.universe, main.address
            used[main.universe] = max(used.get(main.universe, 0), main.address + p.footprint - 1)
        elif p.footprint > 0:
            unpatched.append(p)
        for b, a in sorted(by_break.items()):
            if b == 0:
                continue
            n = p.geometry.breaks.get(b + 1, 0)   # MVR counts breaks from 0, GDTF from 1
            if n == 0:
                warnings.append(f"{p.id}: the MVR gives break {b} an address ({a}) but mode {p.mode!r} has no "
                                f"channels on DMX break {b + 1}: not patched")
                continue
            p.extra.append({"fixture": f"{p.id}.break{b + 1}", "profile": f"generic/raw-{n}",
                            "universe": a.universe, "address": a.address})
            used[a.universe] = max(used.get(a.universe, 0), a.address + n - 1)
        for brk, n in sorted(p.geometry.breaks.items()):
            if brk > 1 and (brk - 1) not in by_break:
                warnings.append(f"{p.id}: mode {p.mode!r} uses DMX break {brk} ({n} channels) but the MVR gives it "
                                "no address: not patched")
    if unpatched:
        universe = max(used) if used else 1
        slot = used.get(universe, 0)
        for p in unpatched:
            if slot + p.footprint > 512:
                universe, slot = universe + 1, 0
            p.universe, p.address, p.auto_address = universe, slot + 1, True
            slot += p.footprint
        first = unpatched[0]
        warnings.append(f"{len(unpatched)} fixture(s) have no DMX address in the MVR (address 0 or none): patched "
                        f"in file order from {first.universe}.{first.address} on; change them in show.yaml")


def _marks(scene: MvrScene, chosen: list[str], floor_z: float, warnings: list[str]) -> list[dict[str, Any]]:
    """Focus points as venue marks: on the floor below the point, the point's height as the face height."""
    marks = []
    names: set[str] = set()
    for fp in scene.focus_points:
        if fp.layer not in chosen:
            continue
        name = slug(fp.name)
        n = 2
        while name in names:
            name, n = f"{slug(fp.name)}-{n}", n + 1
        names.add(name)
        x, y, z = fp.position
        mark: dict[str, Any] = {"name": name, "position": [round(x, 4), round(y, 4), round(floor_z, 4)],
                                "radius": 0.5}
        if z - floor_z > 0.2:
            mark["height"] = round(z - floor_z, 4)
        marks.append(mark)
    return marks


# -- camera ------------------------------------------------------------------------


def parse_point(text: str, option: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ShowrenderError(f"{option}: expected x,y,z in metres, found {text!r}")
    return values  # type: ignore[return-value]


def front_of_house(plan: RigPlan, fov_deg: float, width: int, height: int) -> dict[str, Any]:
    """A camera on the audience side (-Y; MVR has none) at eye height, framing the rig's bounding box.

    The box is the fixtures' lenses, the models and the focus points, down
    to the floor (world metres). The camera looks at the box's centre and
    steps back along -Y until all eight corners project inside the image
    with a 4 % margin (:func:`showrender.kernel.camera.project_points`).
    """
    import torch

    from showrender.kernel.camera import project_points

    if plan.bbox is None:
        lo, hi = (-2.0, -2.0, plan.floor_z), (2.0, 2.0, plan.floor_z + 3.0)
    else:
        lo, hi = plan.bbox
    # the stage under the rig is what the view is for: the box reaches down to the floor
    eye = plan.floor_z + EYE_HEIGHT_M
    lo, hi = [lo[0], lo[1], min(lo[2], plan.floor_z)], [hi[0], hi[1], max(hi[2], eye)]
    for axis in (0, 1):  # a single fixture still gets a few metres of stage around it
        if hi[axis] - lo[axis] < 4.0:
            mid = (lo[axis] + hi[axis]) / 2
            lo[axis], hi[axis] = mid - 2.0, mid + 2.0
    cx, cy, cz = ((a + b) / 2 for a, b in zip(lo, hi))
    corners = torch.tensor([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])],
                           dtype=torch.float64)
    target = torch.tensor([cx, cy, cz], dtype=torch.float64)
    up = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    distance = 1.0
    while distance < 10_000:
        position = torch.tensor([cx, lo[1] - distance, eye], dtype=torch.float64)
        col, row, depth = project_points(corners, position, target, up, fov_deg, width, height)
        inside = ((depth > 0).all() and (col >= 0.04 * width).all() and (col <= 0.96 * width).all()
                  and (row >= 0.04 * height).all() and (row <= 0.96 * height).all())
        if inside:
            break
        distance *= 1.05
    return {"position": [round(cx, 3), round(lo[1] - distance, 3), round(eye, 3)],
            "look_at": [round(cx, 3), round(cy, 3), round(cz, 3)], "up": [0, 0, 1],
            "fov_deg": fov_deg, "fov_axis": "x"}


# -- writing -----------------------------------------------------------------------


def import_mvr(path: str | Path, out: str | Path, camera: str | None = None, look_at: str | None = None,
               fov_deg: float = DEFAULT_FOV_DEG, resolution: tuple[int, int] = DEFAULT_RESOLUTION,
               layers: list[str] | None = None, force: bool = False, floor: bool = True) -> ImportReport:
    """Write the bake file, meshes, GDTFs and starter show of an MVR into ``out`` (see the module docstring).

    ``camera``: None or ``"FOH"`` for the default view, or ``"x,y,z"``
    (metres); ``look_at`` ``"x,y,z"`` (default: the rig's centre). ``out``
    must not exist unless ``force`` (then it is replaced, once the new
    folder is complete).
    """
    out = Path(out)
    if out.exists() and not force:
        raise ShowrenderError(f"{out}: already exists; choose another --out, or --force to replace it")
    if not 0 < fov_deg < 180:
        raise ShowrenderError(f"--fov: expected 0 < fov < 180 degrees, found {fov_deg:g}")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.mvr-import-", dir=out.parent))
    try:
        plan = plan_rig(path, layers, tmp)
        if not plan.fixtures:
            raise FormatError(Path(path), None, "no fixtures in the chosen layers: a venue needs at least one light")
        width, height = resolution
        cam = front_of_house(plan, fov_deg, width, height)
        if camera not in (None, "FOH", "foh"):
            cam["position"] = list(parse_point(camera, "--camera"))
        if look_at is not None:
            cam["look_at"] = list(parse_point(look_at, "--look-at"))
        meshes = _write_meshes(plan, tmp, floor)
        bake = _bake_doc(plan, Path(path), cam, resolution, meshes)
        (tmp / "bake.yaml").write_text(_header(path, "bake file") + _yaml(bake), encoding="utf-8")
        (tmp / "show.yaml").write_text(_header(path, "starter show") + _yaml(_show_doc(plan, Path(path))),
                                       encoding="utf-8")
        if out.exists():
            old = out.parent / f".{out.name}.replaced-{os.getpid()}"
            out.rename(old)
            tmp.rename(out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ImportReport(out, plan, cam, out / "bake.yaml", out / "show.yaml", plan.warnings)


class _Dumper(yaml.SafeDumper):
    """Block style, but vectors and small mappings of scalars on one line (as people write them)."""


def _represent_list(dumper, data):
    flow = all(not isinstance(v, (list, dict)) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


def _represent_dict(dumper, data):
    flow = len(data) <= 6 and all(not isinstance(v, dict) for v in data.values()) and "fixture" in data
    return dumper.represent_mapping("tag:yaml.org,2002:map", data.items(), flow_style=flow)


_Dumper.add_representer(list, _represent_list)
_Dumper.add_representer(dict, _represent_dict)


def _yaml(doc: dict[str, Any]) -> str:
    return yaml.dump(doc, Dumper=_Dumper, sort_keys=False, allow_unicode=True, width=120)


def _header(path, what: str) -> str:
    return (f"# {what} written by `showrender venue from-mvr {Path(path).name}`; edit freely "
            "(a new import replaces it only with --force)\n")


def _write_meshes(plan: RigPlan, folder: Path, floor: bool) -> list[dict[str, Any]]:
    scene_dir = folder / "scene"
    scene_dir.mkdir(exist_ok=True)
    entries = []
    for name, group in sorted(plan.groups.items()):
        positions = np.vstack(group.positions).astype(np.float32)
        faces = np.vstack(group.faces).astype(np.uint32)
        write_ply(scene_dir / f"{name}.ply", positions, faces)
        entries.append({"file": f"scene/{name}.ply", "material": name, "name": name})
    if floor:
        if plan.bbox is None:
            lo, hi = (-5.0, -5.0), (5.0, 5.0)
        else:
            lo, hi = plan.bbox[0][:2], plan.bbox[1][:2]
        m = FLOOR_MARGIN_M
        z = plan.floor_z
        quad = np.array([[lo[0] - m, lo[1] - m, z], [hi[0] + m, lo[1] - m, z],
                         [hi[0] + m, hi[1] + m, z], [lo[0] - m, hi[1] + m, z]], np.float32)
        write_ply(scene_dir / "floor.ply", quad, np.array([[0, 1, 2], [0, 2, 3]], np.uint32))
        entries.append({"file": "scene/floor.ply", "material": "floor", "name": "floor"})
    return entries


def _bake_doc(plan: RigPlan, path: Path, camera: dict, resolution: tuple[int, int],
              meshes: list[dict[str, Any]]) -> dict[str, Any]:
    materials: dict[str, Any] = {"floor": {"type": "diffuse", "color": list(GREY)}}
    for name, group in sorted(plan.groups.items()):
        materials[name] = {"type": "diffuse", "color": [round(c, 4) for c in group.color]}
    lights = [{"id": p.id, "position": list(p.light), "pass_intensity": PASS_INTENSITY_CD,
               "notes": f"{p.fixture.name} ({p.gdtf_file}, {p.mode}); GDTF beam lens at pan/tilt home"}
              for p in plan.fixtures]
    doc: dict[str, Any] = {
        "showrender-bake": 1,
        "name": path.stem,
        "out": ".",
        "notes": (f"from {path.name} (MVR {plan.scene.version}): layers {', '.join(plan.layers)}"
                  + ("" if plan.marks else "; the MVR has no focus points: add marks here "
                     "(marks: [{name: DSC, position: [x, y, z], radius: 0.5}])")),
        "scene": {"meshes": meshes},
        "materials": materials,
        "camera": camera,
        "resolution": list(resolution),
        "lights": lights,
    }
    if plan.marks:
        doc["marks"] = plan.marks
    return doc


def _show_doc(plan: RigPlan, path: Path) -> dict[str, Any]:
    patch = []
    black: dict[str, Any] = {}
    full: dict[str, Any] = {}
    chosen_points = [f for f in plan.scene.focus_points if f.layer in plan.layers]
    marks_by_uuid = {norm_uuid(fp.uuid): mark["name"] for fp, mark in zip(chosen_points, plan.marks)}
    for p in plan.fixtures:
        if p.universe is None:
            continue  # a mode without channels: nothing to patch
        patch.append({"fixture": p.id, "profile": p.gdtf_file, "mode": p.mode, "universe": p.universe,
                      "address": p.address, "light": p.id,
                      "mounting": {"kind": "explicit", "rotation_deg": list(p.rotation_deg)}})
        patch.extend(p.extra)
        home = {"pan_deg": 0, "tilt_deg": 0} if p.pan_tilt else {}
        black[p.id] = {"intensity": 0, **home}
        lit: dict[str, Any] = {"intensity": 1, **home}
        focus = marks_by_uuid.get(p.fixture.focus) if p.fixture.focus else None
        if focus and p.pan_tilt:
            lit = {"intensity": 1, "aim": focus}
        full[p.id] = lit
    return {
        "showrender": 1,
        "name": path.stem,
        "venue": ".",
        "fps": 30,
        # as the demo show: faces at about 1500 lux sit near mid-grey in the PNG and MP4 previews
        "exposure_ev": -8,
        "patch": patch,
        "cues": [
            {"cue": 1, "label": "Home, black", "fade": 0, "hold": 2, "levels": black},
            {"cue": 2, "label": "Full, open white", "fade": 0, "hold": 2, "levels": full},
        ],
    }


# -- info --------------------------------------------------------------------------


def mvr_info(path: str | Path, layers: list[str] | None = None) -> dict[str, Any]:
    """What the MVR holds, per layer, and what an import leaves out (a JSON-ready dict; metres)."""
    with tempfile.TemporaryDirectory(prefix="showrender-mvr-info-") as tmp:
        plan = plan_rig(path, layers, Path(tmp))
    scene = plan.scene
    out_layers = []
    for name in scene.layers:
        entry: dict[str, Any] = {"name": name, "imported": name in plan.layers}
        entry["fixtures"] = [
            {"id": p.id, "name": p.fixture.name, "fixture_id": p.fixture.fixture_id,
             "gdtf": p.gdtf_file.split("/", 1)[1], "mode": p.mode,
             "patch": (f"{p.universe}.{p.address}" if p.universe is not None else None),
             "auto_address": p.auto_address, "light": list(p.light)}
            for p in plan.fixtures if p.fixture.layer == name]
        if name not in plan.layers:
            entry["fixtures"] = [{"name": f.name, "fixture_id": f.fixture_id, "gdtf": f.gdtf_spec, "mode": f.mode}
                                 for f in scene.fixtures if f.layer == name]
        for kind in ("truss", "scene object", "support", "video screen", "projector"):
            key = kind.replace(" ", "_") + ("es" if kind == "truss" else "s")
            entry[key] = [{"name": o.name, "models": [g.member for g in o.geometries],
                           "origin": [round(c, 4) for c in o.origin]}
                          for o in scene.objects if o.layer == name and o.kind == kind]
        entry["focus_points"] = [{"name": f.name, "position": [round(c, 4) for c in f.position]}
                                 for f in scene.focus_points if f.layer == name]
        out_layers.append(entry)
    left_out = list(scene.left_out)
    left_out += [f"layer {n!r} (not in --layers)" for n in scene.layers if n not in plan.layers]
    left_out += [f"model {s} (unreadable)" for s in plan.skipped_models]
    left_out.append("fixture bodies (GDTF models): venue lights are the beam lenses only")
    return {
        "file": str(scene.path), "mvr_version": scene.version, "provider": scene.provider,
        "layers": out_layers,
        "counts": {"layers": len(scene.layers), "fixtures": len(scene.fixtures),
                   "trusses": sum(o.kind == "truss" for o in scene.objects),
                   "scene_objects": sum(o.kind != "truss" for o in scene.objects),
                   "models": sum(len(o.geometries) for o in scene.objects),
                   "triangles": int(sum(sum(len(f) for f in g.faces) for g in plan.groups.values())),
                   "focus_points": len(scene.focus_points)},
        "bbox_m": None if plan.bbox is None else {"min": [round(c, 3) for c in plan.bbox[0]],
                                                  "max": [round(c, 3) for c in plan.bbox[1]]},
        "left_out": left_out,
        "warnings": plan.warnings,
    }
