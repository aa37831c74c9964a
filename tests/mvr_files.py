"""MVR files for the tests, written at run time with pymvr (and tiny 3DS / GLB box models).

Nothing here reads a format: the 3DS writer only emits the few chunks of a
box (vertices, faces, one diffuse material) so the MVR import can be
tested through assimp on a file whose answer is known.
"""

from __future__ import annotations

import json
import struct
import uuid as uuidlib
import zipfile
from pathlib import Path

import numpy as np
import pymvr

SHARED = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
BMFL = "gdtf/Robe lighting s.r.o.@BMFL Spot@cannot assign 0 to frost function.gdtf"
BMFL_MODE = "Mode 2 - Reduced 8 bit"
BMFL_LENS_M = -(0.105 + 0.389 + 0.319)   # Yoke, Head and Beam offsets in its description.xml (Z, metres)
PAR = "gdtf/BlenderDMX@LED_PAR_64_RGBW@v0.3.gdtf"


def uid(n: int) -> str:
    """A fixed, valid uuid per number (stable files, readable failures)."""
    return str(uuidlib.UUID(int=0x5E0000000000000000000000 + n)).upper()


def matrix(rotation=None, offset_mm=(0.0, 0.0, 0.0)) -> pymvr.Matrix:
    """An MVR matrix: ``rotation`` (3x3, columns = the local axes in the parent) and the offset in mm."""
    r = np.identity(3) if rotation is None else np.asarray(rotation, float)
    rows = [[float(r[0, c]), float(r[1, c]), float(r[2, c]), 0] for c in range(3)]
    rows.append([float(v) for v in offset_mm] + [0])
    return pymvr.Matrix(rows)


def rot_x(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def rot_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def box_mesh(size) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box centred on the origin: (8, 3) corners and (12, 3) outward faces."""
    sx, sy, sz = (s / 2 for s in size)
    v = np.array([[x, y, z] for z in (-sz, sz) for y in (-sy, sy) for x in (-sx, sx)], float)
    f = np.array([[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
                  [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]])
    return v, f


def box_3ds(size_mm, color=(200, 30, 30)) -> bytes:
    """A 3DS file of one box (millimetres) with one diffuse material of ``color`` (sRGB bytes)."""
    v, f = box_mesh(size_mm)

    def chunk(cid: int, payload: bytes) -> bytes:
        return struct.pack("<HI", cid, 6 + len(payload)) + payload

    name = b"Box\x00"
    mat = chunk(0xAFFF, chunk(0xA000, b"Paint\x00") + chunk(0xA020, chunk(0x0011, bytes(color))))
    verts = chunk(0x4110, struct.pack("<H", len(v)) + v.astype("<f4").tobytes())
    faces_payload = struct.pack("<H", len(f)) + b"".join(struct.pack("<4H", *map(int, t), 0) for t in f)
    faces_payload += chunk(0x4130, b"Paint\x00" + struct.pack("<H", len(f)) + struct.pack(f"<{len(f)}H", *range(len(f))))
    mesh = chunk(0x4100, verts + chunk(0x4120, faces_payload))
    edit = chunk(0x3D3D, mat + chunk(0x4000, name + mesh))
    return chunk(0x4D4D, chunk(0x0002, struct.pack("<I", 3)) + edit)


def box_glb(size_m, color=(0.1, 0.6, 0.2)) -> bytes:
    """A GLB of one box (metres, glTF Y up: ``size_m`` is given in world X, Y, Z, Z up)."""
    v, f = box_mesh(size_m)
    v_gltf = np.c_[v[:, 0], v[:, 2], -v[:, 1]].astype("<f4")   # world (x, y, z) -> glTF (x, z, -y)
    idx = f.astype("<u2").tobytes()
    idx += b"\x00" * (-len(idx) % 4)
    blob = idx + v_gltf.tobytes()
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 1}, "indices": 0, "material": 0}]}],
           "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [*color, 1], "metallicFactor": 0,
                                                   "roughnessFactor": 1}}],
           "buffers": [{"byteLength": len(blob)}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(f) * 6},
                           {"buffer": 0, "byteOffset": len(idx), "byteLength": v_gltf.nbytes}],
           "accessors": [{"bufferView": 0, "componentType": 5123, "count": f.size, "type": "SCALAR"},
                         {"bufferView": 1, "componentType": 5126, "count": len(v), "type": "VEC3",
                          "min": v_gltf.min(0).tolist(), "max": v_gltf.max(0).tolist()}]}
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def fixture(n: int, name: str, gdtf: str, mode: str, rotation=None, offset_mm=(0, 0, 0), address=None,
            fixture_id=None, focus=None, breaks=None) -> pymvr.Fixture:
    """A fixture node; ``address`` absolute (break 0), ``breaks`` {break: absolute address} for more."""
    addresses = []
    if address is not None:
        addresses.append(pymvr.Address(dmx_break=0, universe=(address - 1) // 512 + 1,
                                       address=(address - 1) % 512 + 1))
    for b, a in (breaks or {}).items():
        addresses.append(pymvr.Address(dmx_break=b, universe=(a - 1) // 512 + 1, address=(a - 1) % 512 + 1))
    return pymvr.Fixture(name=name, uuid=uid(n), gdtf_spec=gdtf, gdtf_mode=mode,
                         matrix=matrix(rotation, offset_mm), fixture_id=fixture_id,
                         addresses=pymvr.Addresses(addresses=addresses), focus=focus)


def geometries(*files_and_matrices) -> pymvr.Geometries:
    return pymvr.Geometries(geometry3d=[pymvr.Geometry3D(file_name=name, matrix=m) for name, m in files_and_matrices])


def write_mvr(path: Path, layers, files: dict[str, bytes], symdefs=()) -> Path:
    """An .mvr with ``layers`` (pymvr Layer nodes), the given archive members, and ``symdefs``."""
    writer = pymvr.GeneralSceneDescriptionWriter()
    scene = pymvr.Scene(layers=pymvr.Layers(layers=list(layers)),
                        aux_data=pymvr.AUXData(symdefs=list(symdefs)) if symdefs else None)
    writer.serialize_scene(scene)
    stage = path.parent / f".{path.name}-members"
    stage.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        (stage / name).write_bytes(data)
        writer.files_list.append((str(stage / name), name))
    writer.write_mvr(str(path))
    return path


def gdtf_bytes(rel: str) -> bytes:
    return (SHARED / rel).read_bytes()


def rewrite_member(src: Path, dest: Path, name: str, data: bytes | None) -> Path:
    """A copy of an archive with member ``name`` replaced by ``data`` (or removed when None)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if info.filename == name:
                continue
            zout.writestr(info, zin.read(info.filename))
        if data is not None:
            zout.writestr(name, data)
    return dest
