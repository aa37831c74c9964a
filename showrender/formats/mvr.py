"""MVR (My Virtual Rig, DIN SPEC 15801): a zip of ``GeneralSceneDescription.xml``, GDTFs and models.

Reading, in order:

1. The archive is opened with the GDTF reader's bounds
   (:class:`showrender.formats.gdtf.SafeZip`: member count and sizes from
   the zip directory before anything is inflated, no absolute or ``..``
   names); a corrupt zip is one clear error.
2. ``GeneralSceneDescription.xml`` is parsed with defusedxml (no DTD, no
   entities). Before the tree is built, every ``Matrix`` must be twelve
   finite numbers, every ``Address`` an absolute address or
   ``universe.address``, and every ``uuid`` unique in the file.
3. pymvr builds the scene's node tree from that checked XML; this module
   walks it (layers, nested ``GroupObject``s, ``Symbol`` instances of
   ``Symdef``s) composing the matrices into world transforms.

Frames and units. An MVR ``Matrix`` is written ``{u1,u2,u3}{v1,v2,v3}
{w1,w2,w3}{o1,o2,o3}``: ``u``, ``v``, ``w`` are the images of the local X,
Y and Z axes in the parent's frame and ``o`` the local origin there, in
millimetres (row vectors: ``p_parent = x u + y v + z w + o``). Here every
transform is a 4x4 column-vector matrix in metres,
``[[u1 v1 w1 o1/1000], [u2 v2 w2 o2/1000], [u3 v3 w3 o3/1000], [0 0 0 1]]``,
and a child's world transform is ``parent @ child``. World: right-handed,
Z up, metres (as showrender's). Model files: 3DS in millimetres, glTF in
metres with glTF's Y up (read by :mod:`showrender.formats.gltf`);
:func:`read_model` returns world-ready triangles for a given transform.
"""

from __future__ import annotations

import math
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any, Iterator
from xml.etree.ElementTree import Element

import numpy as np
from defusedxml import ElementTree as SafeET
from defusedxml.common import DefusedXmlException

from showrender.errors import FormatError, NotMine
from showrender.formats.gdtf import SafeZip
from showrender.formats.registry import Format, registry

ROOT_FILE = "GeneralSceneDescription.xml"
#: The largest scene description read (a 2,000-fixture rig is about 4 MB).
MAX_SCENE_BYTES = 64 * 1024 * 1024
#: Nesting of groups and symbols (a Symdef that instances itself would never end).
MAX_DEPTH = 64
#: Objects, fixtures and geometry instances, all together, after symbols are expanded.
MAX_INSTANCES = 200_000
#: Triangles read from one model file.
MAX_MODEL_TRIANGLES = 5_000_000

#: Object kinds (MVR node names) whose ``Geometries`` are scene geometry.
GEOMETRY_NODES = {"Truss": "truss", "SceneObject": "scene object", "Support": "support",
                  "VideoScreen": "video screen", "Projector": "projector"}
MODEL_UNITS_M = {".3ds": 0.001, ".gltf": 1.0, ".glb": 1.0}

_FLOAT = r"\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*"
_MATRIX = re.compile(r"\s*" + r"\s*".join([r"\{" + ",".join([_FLOAT] * 3) + r"\}"] * 4) + r"\s*")
_ADDRESS = re.compile(r"\s*(\d{1,9})(?:\.(\d{1,9}))?\s*")


@dataclass(frozen=True)
class Address:
    """One DMX address of a fixture: MVR break index (0-based), universe (1-based), address 1..512."""

    dmx_break: int
    universe: int
    address: int

    def __str__(self) -> str:
        return f"{self.universe}.{self.address}"


def address_of(text: str, where: str, path: Path) -> Address | None:
    """``"1025"`` (absolute) or ``"3.1"`` (universe.address) -> universe and address; ``"0"`` -> None (unpatched).

    Absolute addresses count from 1: universe = (a - 1) // 512 + 1, address = (a - 1) % 512 + 1.
    """
    m = _ADDRESS.fullmatch(text or "")
    if not m:
        raise FormatError(path, where, f"expected a DMX address (absolute, or universe.address), found {text!r}")
    if m.group(2) is None:
        a = int(m.group(1))
        if a == 0:
            return None
        return Address(0, (a - 1) // 512 + 1, (a - 1) % 512 + 1)
    universe, address = int(m.group(1)), int(m.group(2))
    if universe == 0 and address == 0:
        return None
    if universe < 1 or not 1 <= address <= 512:
        raise FormatError(path, where, f"expected universe >= 1 and address 1..512, found {text.strip()!r}")
    return Address(0, universe, address)


def matrix_of(rows: Any) -> np.ndarray:
    """pymvr's matrix rows ``[u, v, w, o]`` (o in mm) -> the 4x4 column-vector transform in metres."""
    m = np.identity(4)
    for col in range(3):
        m[:3, col] = [float(c) for c in rows[col][:3]]
    m[:3, 3] = [float(c) / 1000.0 for c in rows[3][:3]]
    return m


def rotation_part(m: np.ndarray) -> np.ndarray:
    """The nearest rotation (3x3, det +1) to a transform's linear part (drops scale and shear)."""
    u, _, vt = np.linalg.svd(m[:3, :3])
    r = u @ vt
    if np.linalg.det(r) < 0:  # a mirrored frame: keep it proper, flip the weakest axis
        u[:, -1] *= -1
        r = u @ vt
    return r


def euler_xyz_deg(r: np.ndarray) -> tuple[float, float, float]:
    """Angles (x, y, z) in degrees with ``r = Rz(z) Ry(y) Rx(x)`` (extrinsic X, then Y, then Z).

    The inverse of :func:`showrender.dmx.mounting.euler_xyz_deg`; at gimbal
    lock (y = +-90) x is 0.
    """
    sy = -float(r[2, 0])
    sy = max(-1.0, min(1.0, sy))
    y = math.asin(sy)
    if abs(sy) < 1 - 1e-9:
        x = math.atan2(float(r[2, 1]), float(r[2, 2]))
        z = math.atan2(float(r[1, 0]), float(r[0, 0]))
    else:
        x = 0.0
        z = math.atan2(-float(r[0, 1]), float(r[1, 1]))
    return tuple(round(math.degrees(a), 9) + 0.0 for a in (x, y, z))  # type: ignore[return-value]


@dataclass
class MvrFixture:
    """A fixture: ``to_world`` is its GDTF frame (hanging, beam -Z at home) in the world, metres."""

    uuid: str
    name: str
    fixture_id: str
    layer: str
    gdtf: str | None          # the archive member of its GDTF, None when the file lacks it
    gdtf_spec: str            # as written
    mode: str | None
    to_world: np.ndarray
    addresses: list[Address]
    focus: str | None = None  # normalised uuid of a FocusPoint
    left_out: list[str] = field(default_factory=list)


@dataclass
class MvrGeometry:
    """One model file placed in the world: ``to_world`` maps the file's units and axes to world metres."""

    member: str
    to_world: np.ndarray


@dataclass
class MvrObject:
    """A truss, scene object, support, video screen or projector, with its placed models."""

    kind: str
    uuid: str
    name: str
    layer: str
    origin: tuple[float, float, float]
    geometries: list[MvrGeometry]


@dataclass
class MvrFocusPoint:
    uuid: str
    name: str
    layer: str
    position: tuple[float, float, float]


@dataclass
class MvrScene:
    """What an MVR holds, in world coordinates (Z up, metres)."""

    path: Path
    version: str
    provider: str
    layers: list[str]
    fixtures: list[MvrFixture]
    objects: list[MvrObject]
    focus_points: list[MvrFocusPoint]
    archive: SafeZip
    left_out: list[str] = field(default_factory=list)   # whole-file things not imported, with why
    warnings: list[str] = field(default_factory=list)

    def member_bytes(self, name: str) -> bytes:
        return self.archive.read(name)


def norm_uuid(text: str | None) -> str | None:
    """UUIDs compare without case, dashes or the spaces of MVR 1.4's byte notation."""
    if not text:
        return None
    return re.sub(r"[\s{}-]", "", text).upper() or None


def _parse_xml(path: Path, data: bytes) -> Element:
    try:
        return SafeET.fromstring(data.rstrip(b"\x00"), forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except (LookupError, UnicodeError) as err:
        raise FormatError(path, ROOT_FILE, f"unreadable XML encoding ({err})") from None
    except DefusedXmlException as err:
        raise FormatError(path, ROOT_FILE, f"refused unsafe XML ({type(err).__name__})") from None
    except SafeET.ParseError as err:
        raise FormatError(path, ROOT_FILE, f"invalid XML at line {err.position[0]}: {err}") from None


def _check_xml(path: Path, root: Element) -> None:
    """Matrices, addresses and uuids, checked before pymvr (whose parse would fail without a name)."""
    seen: dict[str, str] = {}
    count = 0
    parents: dict[int, Element] = {}
    for el in root.iter():
        count += 1
        if count > 4 * MAX_INSTANCES:
            raise FormatError(path, ROOT_FILE, f"more than {4 * MAX_INSTANCES} XML elements "
                                               "(showrender.formats.mvr.MAX_INSTANCES)")
        for child in el:
            parents[id(child)] = el
        key = norm_uuid(el.get("uuid"))
        if key:
            label = f"{el.tag} {el.get('name') or ''}".strip()
            if key in seen:
                raise FormatError(path, f"{label} uuid", f"duplicate uuid {el.get('uuid')} (also on {seen[key]}): "
                                                         "every object needs its own")
            seen[key] = label
    for el in root.iter("Matrix"):
        if not _MATRIX.fullmatch(el.text or ""):
            owner = parents.get(id(el))
            label = f"{owner.tag} {owner.get('name') or owner.get('uuid') or ''}".strip() if owner is not None else "?"
            raise FormatError(path, f"{label} Matrix", "expected {u1,u2,u3}{v1,v2,v3}{w1,w2,w3}{o1,o2,o3} "
                                                       f"(12 numbers, offsets in mm), found {(el.text or '')[:80]!r}")
        if not all(math.isfinite(float(v)) for v in re.findall(_FLOAT, el.text)):
            raise FormatError(path, "Matrix", f"non-finite number in {el.text[:80]!r}")
    for el in root.iter("Address"):
        owner = parents.get(id(parents.get(id(el)))) if parents.get(id(el)) is not None else None
        where = f"{owner.tag} {owner.get('name') or ''} Address".strip() if owner is not None else "Address"
        address_of(el.text or "", where, path)
        brk = el.get("break", "0")
        if not re.fullmatch(r"\s*\d{1,3}\s*", brk):
            raise FormatError(path, f"{where} break", f"expected a DMX break index 0, 1, ..., found {brk[:20]!r}")


def read_mvr(path: str | Path) -> MvrScene:
    """Read an ``.mvr`` into world-space fixtures, objects with their models, and focus points.

    Raises :class:`FormatError` (one line naming the file and the node) for a
    broken or hostile archive, unsafe or invalid XML, a malformed matrix or
    address, a duplicate uuid, or a group or symbol nested past
    :data:`MAX_DEPTH`.
    """
    import pymvr

    path = Path(path)
    if not path.is_file():
        raise FormatError(path, None, "no such file")
    archive = SafeZip(path)
    if ROOT_FILE not in archive.names:
        raise FormatError(path, ROOT_FILE, f"not an MVR: the archive has no {ROOT_FILE}")
    root = _parse_xml(path, archive.read(ROOT_FILE, MAX_SCENE_BYTES))
    if root.tag != "GeneralSceneDescription" or root.find("Scene") is None:
        raise FormatError(path, ROOT_FILE, f"expected <GeneralSceneDescription><Scene>, found <{root.tag}>")
    _check_xml(path, root)
    try:
        scene_node = pymvr.Scene(xml_node=root.find("Scene"))
    except (ValueError, TypeError, AttributeError, KeyError, IndexError, RecursionError) as err:
        raise FormatError(path, ROOT_FILE, f"not a scene pymvr can read ({type(err).__name__}: {err})") from None
    walker = _Walker(path, archive, root, scene_node)
    walker.walk()
    version = f"{root.get('verMajor', '?')}.{root.get('verMinor', '?')}"
    return MvrScene(path=path, version=version, provider=root.get("provider", ""), layers=walker.layers,
                    fixtures=walker.fixtures, objects=walker.objects, focus_points=walker.focus_points,
                    archive=archive, left_out=walker.left_out_summary(), warnings=walker.warnings)


class _Walker:
    """Composes the scene tree's matrices into world transforms (see the module docstring)."""

    def __init__(self, path: Path, archive: SafeZip, root: Element, scene):
        self.path = path
        self.archive = archive
        self.scene = scene
        self.elements = {norm_uuid(el.get("uuid")): el for el in root.iter() if el.get("uuid")}
        aux = scene.aux_data
        self.symdefs = {norm_uuid(s.uuid): s for s in (aux.symdefs if aux is not None else [])}
        self.layers: list[str] = []
        self.fixtures: list[MvrFixture] = []
        self.objects: list[MvrObject] = []
        self.focus_points: list[MvrFocusPoint] = []
        self.warnings: list[str] = []
        self.instances = 0
        self._left: dict[str, int] = {}
        self.members_lower = {n.lower(): n for n in archive.names}

    def left(self, what: str) -> None:
        self._left[what] = self._left.get(what, 0) + 1

    def left_out_summary(self) -> list[str]:
        return [f"{what} ({n})" if n > 1 else what for what, n in self._left.items()]

    def count(self) -> None:
        self.instances += 1
        if self.instances > MAX_INSTANCES:
            raise FormatError(self.path, ROOT_FILE, f"more than {MAX_INSTANCES} objects and model instances "
                                                    "after symbols are expanded (showrender.formats.mvr.MAX_INSTANCES)")

    def walk(self) -> None:
        for layer in self.scene.layers:
            name = layer.name or f"Layer {len(self.layers) + 1}"
            self.layers.append(name)
            frame = matrix_of(layer.matrix.matrix)
            if layer.child_list is not None:
                self.child_list(layer.child_list, frame, name, 1)

    def child_list(self, cl, frame: np.ndarray, layer: str, depth: int) -> None:
        if depth > MAX_DEPTH:
            raise FormatError(self.path, ROOT_FILE, f"groups nested deeper than {MAX_DEPTH} levels")
        for fx in cl.fixtures:
            self.fixture(fx, frame @ matrix_of(fx.matrix.matrix), layer)
        for attr, node in (("trusses", "Truss"), ("scene_objects", "SceneObject"), ("supports", "Support"),
                           ("video_screens", "VideoScreen"), ("projectors", "Projector")):
            for obj in getattr(cl, attr, []) or []:
                self.count()
                world = frame @ matrix_of(obj.matrix.matrix)
                geoms = list(self.geometries(obj.geometries, world, depth + 1, f"{node} {obj.name!r}"))
                self.objects.append(MvrObject(GEOMETRY_NODES[node], obj.uuid, obj.name or node, layer,
                                              tuple(float(c) for c in world[:3, 3]), geoms))
                if node in ("VideoScreen", "Projector"):
                    self.left(f"{node} content (its video source): the geometry is kept as a grey object")
                if getattr(obj, "child_list", None) is not None:
                    self.child_list(obj.child_list, world, layer, depth + 1)
        for fp in cl.focus_points:
            self.count()
            world = frame @ matrix_of(fp.matrix.matrix)
            self.focus_points.append(MvrFocusPoint(fp.uuid, fp.name or "Focus", layer,
                                                   tuple(float(c) for c in world[:3, 3])))
        for group in cl.group_objects:
            self.count()
            if group.child_list is not None:
                self.child_list(group.child_list, frame @ matrix_of(group.matrix.matrix), layer, depth + 1)

    def geometries(self, geoms, frame: np.ndarray, depth: int, owner: str) -> Iterator[MvrGeometry]:
        """Model files under a ``Geometries`` (or a Symdef's child list), symbols expanded."""
        if geoms is None:
            return
        if depth > MAX_DEPTH:
            raise FormatError(self.path, f"{owner} Symbol", f"symbols nested deeper than {MAX_DEPTH} levels "
                                                            "(a Symdef that instances itself?)")
        for g3d in geoms.geometry3d:
            self.count()
            name = g3d.file_name or ""
            member = self.member(name if PurePosixPath(name).suffix else f"{name}.3ds")
            if member is None:
                self.warnings.append(f"{owner}: model {name!r} is not in the archive: skipped")
                continue
            yield MvrGeometry(member, frame @ matrix_of(g3d.matrix.matrix))
        for sym in geoms.symbol:
            self.count()
            symdef = self.symdefs.get(norm_uuid(sym.symdef))
            if symdef is None:
                self.warnings.append(f"{owner}: Symbol {sym.uuid} names no Symdef ({sym.symdef}): skipped")
                continue
            yield from self.geometries(symdef.child_list, frame @ matrix_of(sym.matrix.matrix), depth + 1,
                                       f"Symdef {symdef.name!r}")

    def member(self, name: str) -> str | None:
        """The archive member for a file name as MVR writes it (zip names may be cp437-decoded)."""
        for candidate in (name, name.encode("utf-8", "replace").decode("cp437", "replace")):
            if candidate in self.archive.names:
                return candidate
            if candidate.lower() in self.members_lower:
                return self.members_lower[candidate.lower()]
        return None

    def fixture(self, fx, world: np.ndarray, layer: str) -> None:
        self.count()
        el = self.elements.get(norm_uuid(fx.uuid))
        spec = (el.findtext("GDTFSpec") if el is not None else None) or ""
        spec = spec.strip()
        gdtf = None
        if spec:
            gdtf = self.member(spec if spec.lower().endswith(".gdtf") else f"{spec}.gdtf")
        addresses = []
        for a in (el.find("Addresses").findall("Address") if el is not None and el.find("Addresses") is not None
                  else []):
            parsed = address_of(a.text or "", f"Fixture {fx.name!r} Address", self.path)
            if parsed is not None:
                addresses.append(Address(int(a.get("break", "0")), parsed.universe, parsed.address))
        left = []
        color = (el.findtext("Color") or "") if el is not None else ""
        if color.strip() and not re.fullmatch(r"\s*\{?\s*0\.312\d*\s*,\s*0\.32\d*\s*,.*", color):
            left.append("the gel colour")   # D65 white, every writer's default, is no gel
            self.left("fixture gel colour (CIE Color)")
        for tag, why in (("CustomCommands", "custom commands (preset attribute values)"),
                         ("Gobo", "the MVR gobo"), ("Mappings", "pixel mappings"),
                         ("Connections", "connections"), ("Overwrites", "GDTF overwrites"),
                         ("Alignments", "beam alignments"), ("Protocols", "network protocols")):
            node = el.find(tag) if el is not None else None
            if node is not None and (len(node) or (node.text or "").strip()):
                left.append(why)
                self.left(f"fixture {why}")
        for flag, attr in (("DMXInvertPan", "dmx_invert_pan"), ("DMXInvertTilt", "dmx_invert_tilt")):
            if getattr(fx, attr, False):
                left.append(flag)
                self.left(f"fixture {flag} (pan/tilt run the GDTF's way)")
        self.fixtures.append(MvrFixture(
            uuid=fx.uuid, name=fx.name or "Fixture", fixture_id=(fx.fixture_id or "").strip(), layer=layer,
            gdtf=gdtf, gdtf_spec=spec, mode=(fx.gdtf_mode or "").strip() or None, to_world=world,
            addresses=addresses, focus=norm_uuid(fx.focus), left_out=left))


# -- model files -----------------------------------------------------------------


@dataclass
class ModelMesh:
    """Triangles in world space: ``positions`` (N, 3) metres, ``faces`` (M, 3), ``color`` linear RGB or None."""

    positions: np.ndarray
    faces: np.ndarray
    color: tuple[float, float, float] | None


def _srgb_to_linear(c: float) -> float:
    c = min(max(float(c), 0.0), 1.0)
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def read_model(scene: MvrScene, geometry: MvrGeometry) -> list[ModelMesh]:
    """The triangles of one placed model, in world metres (``geometry.to_world`` and the file's unit applied).

    3DS (and any other format assimp reads) through assimp-py; glTF/GLB
    through :func:`showrender.formats.gltf.read_gltf`. The member is
    written to a temporary folder first (both readers take a path).
    Raises :class:`FormatError` naming the archive and the member when the
    model cannot be read.
    """
    member = geometry.member
    suffix = PurePosixPath(member).suffix.lower()
    data = scene.member_bytes(member)
    with tempfile.TemporaryDirectory(prefix="showrender-mvr-") as tmp:
        local = Path(tmp) / f"model{suffix or '.3ds'}"
        local.write_bytes(data)
        if suffix in (".gltf", ".glb"):
            meshes = _read_gltf_member(scene, member, local)
        else:
            meshes = _read_assimp(scene, member, local)
    unit = MODEL_UNITS_M.get(suffix, 0.001)
    out = []
    for positions, faces, color in meshes:
        p = np.asarray(positions, np.float64).reshape(-1, 3)
        if suffix == ".3ds":
            # assimp's 3DS importer turns the file's Z up into its own Y up, (x, y, z) -> (x, z, -y)
            # (measured on a 12 x 8 x 1 m deck box): turn it back
            p = np.c_[p[:, 0], -p[:, 2], p[:, 1]]
        if suffix not in (".gltf", ".glb"):
            p = p * unit
        world = p @ geometry.to_world[:3, :3].T + geometry.to_world[:3, 3]
        f = np.asarray(faces, np.int64).reshape(-1, 3)
        if len(f) and (f.min() < 0 or f.max() >= len(p)):
            raise FormatError(scene.path, member, "model face indices out of range")
        if np.linalg.det(geometry.to_world[:3, :3]) < 0:
            f = f[:, ::-1]  # a mirroring transform turns the faces inside out: keep them facing out
        out.append(ModelMesh(world.astype(np.float32), f.astype(np.int32), color))
    return out


def _read_gltf_member(scene: MvrScene, member: str, local: Path) -> list[tuple]:
    import json

    from showrender.formats.gltf import read_gltf

    if local.suffix == ".gltf":  # side-car buffers live beside it in the archive
        try:
            doc = json.loads(local.read_bytes())
        except (ValueError, UnicodeError) as err:
            raise FormatError(scene.path, member, f"not glTF JSON ({err})") from None
        for buf in doc.get("buffers", []) if isinstance(doc, dict) else []:
            uri = buf.get("uri", "") if isinstance(buf, dict) else ""
            if uri and not uri.startswith("data:"):
                name = PurePosixPath(uri).name
                if name in scene.archive.names:
                    (local.parent / name).write_bytes(scene.member_bytes(name))
    try:
        prims = read_gltf(local)
    except FormatError as err:
        field_part = f"{err.field}: " if err.field else ""
        raise FormatError(scene.path, member, f"unreadable glTF ({field_part}{err.detail})") from None
    # read_gltf gives Z-up metres already; glTF colour factors are linear
    return [(p.positions, p.faces, tuple(float(c) for c in p.base_color[:3])) for p in prims]


def _read_assimp(scene: MvrScene, member: str, local: Path) -> list[tuple]:
    try:
        import assimp_py
    except ImportError as err:  # a dependency, so this is an install problem
        raise FormatError(scene.path, member, "reading 3DS models needs assimp-py (pip install assimp-py)") from err
    flags = (assimp_py.Process_Triangulate | assimp_py.Process_JoinIdenticalVertices
             | assimp_py.Process_PreTransformVertices | assimp_py.Process_SortByPType)
    try:
        loaded = assimp_py.import_file(str(local), flags)
    except Exception as err:  # assimp raises RuntimeError with its own text for any unreadable file
        text = str(err).strip().splitlines()[-1][:200] if str(err).strip() else type(err).__name__
        raise FormatError(scene.path, member, f"unreadable model ({text})") from None
    out = []
    triangles = 0
    for mesh in loaded.meshes:
        verts = np.asarray(mesh.vertices, np.float64).reshape(-1, 3)
        idx = np.asarray(mesh.indices, np.int64)
        if idx.size % 3 or not len(verts):
            continue  # points and lines (SortByPType puts them in their own meshes)
        faces = idx.reshape(-1, 3)
        triangles += len(faces)
        if triangles > MAX_MODEL_TRIANGLES:
            raise FormatError(scene.path, member, f"more than {MAX_MODEL_TRIANGLES} triangles "
                                                  "(showrender.formats.mvr.MAX_MODEL_TRIANGLES)")
        color = None
        if 0 <= mesh.material_index < len(loaded.materials):
            diffuse = loaded.materials[mesh.material_index].get("COLOR_DIFFUSE")
            if diffuse is not None and len(diffuse) >= 3:
                color = tuple(_srgb_to_linear(c) for c in diffuse[:3])
        out.append((verts, faces, color))
    if not out:
        raise FormatError(scene.path, member, "the model has no triangles")
    return out


def _read_registered(path: str | Path, **_: Any) -> MvrScene:
    if Path(path).suffix.lower() != ".mvr":
        raise NotMine()
    return read_mvr(path)


registry("rig").register(Format(
    name="mvr",
    description="MVR (My Virtual Rig, DIN SPEC 15801): fixtures, trusses, set, focus points (venue from-mvr)",
    extensions=(".mvr",),
    read=_read_registered,
))
