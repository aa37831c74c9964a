"""``venue.json``, format ``showrender-venue/1`` (FORMATS.md "Venue").

:func:`read_venue_json` is the one reader of the file: the show reader, the
patch check, the checks and the venue loader all take what they need from
its :class:`VenueSpec`. It reads and validates the JSON only; the passes are loaded by
:mod:`showrender.pipeline.venue`, which checks their sizes and content.
"""

from __future__ import annotations

from pathlib import Path

from showrender.errors import FormatError, NotMine
from showrender.formats.atomic import write_text_atomic
from showrender.formats.fields import Fields, load_json
from showrender.formats.registry import Format, registry
from showrender.model.venue import Camera, Mark, VenueLight, VenueSpec

FORMAT = "showrender-venue/1"
_TOP = {"format", "name", "units", "up", "camera", "position_pass", "lights", "marks", "gobos", "fog_far_m", "notes"}
_CAMERA = {"position", "look_at", "up", "fov_deg", "fov_axis", "width", "height"}
_LIGHT = {"id", "position", "pass", "pass_intensity", "shadow", "notes"}


def read_venue_json(path: str | Path) -> VenueSpec:
    """Read and validate a venue description.

    Args:
        path: the venue folder or its ``venue.json``.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "venue.json"
    if not path.exists():
        raise FormatError(path, None, "no such venue (expected a folder with venue.json)")
    root = path.parent
    doc = load_json(path)
    f = Fields(path)
    f.obj(doc, None)
    fmt = f.required(doc, "format")
    if not isinstance(fmt, str) or not fmt.startswith("showrender-venue/"):
        raise f.fail("format", f"expected {FORMAT!r}, found {fmt!r}")
    if fmt != FORMAT:
        raise f.fail("format", f"unknown venue format version {fmt!r} (this version reads {FORMAT!r})")
    f.unknown(doc, _TOP)
    units = doc.get("units", "m")
    if units != "m":
        raise f.fail("units", f"only metres are supported, expected \"m\", found {units!r}")
    up = doc.get("up", "z")
    if up != "z":
        raise f.fail("up", f"only a Z-up world is supported, expected \"z\", found {up!r}")

    camera = _camera(f, f.obj(f.required(doc, "camera"), "camera"))
    position_pass = f.inside(root, f.required(doc, "position_pass"), "position_pass")
    lights_doc = f.required(doc, "lights")
    if not isinstance(lights_doc, list) or not lights_doc:
        raise f.fail("lights", "expected a non-empty list of fixture positions")
    lights = []
    seen: set[str] = set()
    for i, item in enumerate(lights_doc):
        prefix = f"lights[{i}]."
        f.obj(item, f"lights[{i}]")
        f.unknown(item, _LIGHT, prefix)
        light_id = f.string(f.required(item, "id", prefix), prefix + "id")
        if light_id in seen:
            raise f.fail(prefix + "id", f"duplicate light id {light_id!r}")
        seen.add(light_id)
        lights.append(
            VenueLight(
                id=light_id,
                position=f.vec3(f.required(item, "position", prefix), prefix + "position"),
                pass_path=f.inside(root, f.required(item, "pass", prefix), prefix + "pass"),
                pass_intensity=f.number(
                    f.required(item, "pass_intensity", prefix), prefix + "pass_intensity", lo=0, lo_open=True
                ),
                notes=None if item.get("notes") is None else str(item["notes"]),
                shadow_path=None if item.get("shadow") is None else f.inside(root, item["shadow"], prefix + "shadow"),
            )
        )
    marks = [Mark(**m) for m in f.marks(doc.get("marks", []))]
    gobos_doc = f.obj(doc.get("gobos", {}), "gobos")
    gobos = {}
    for name, rel in gobos_doc.items():
        gobos[name] = f.inside(root, rel, f"gobos.{name}")
    far = doc.get("fog_far_m")
    fog_far = None if far is None else f.number(far, "fog_far_m", lo=0, lo_open=True)
    return VenueSpec(
        path=root.resolve(),
        name=f.string(doc.get("name", root.name), "name"),
        camera=camera,
        position_pass=position_pass,
        lights=tuple(lights),
        marks=tuple(marks),
        gobos=gobos,
        fog_far_m=fog_far,
    )


def _camera(f: Fields, cam: dict) -> Camera:
    f.unknown(cam, _CAMERA, "camera.")
    position, look_at, up, fov, fov_axis = f.camera_pose(cam)
    return Camera(
        position=position,
        look_at=look_at,
        up=up,
        fov_deg=fov,
        fov_axis=fov_axis,
        width=f.integer(f.required(cam, "width", "camera."), "camera.width", 1, 65536),
        height=f.integer(f.required(cam, "height", "camera."), "camera.height", 1, 65536),
    )


def _sniff(path: Path) -> VenueSpec:
    candidate = path / "venue.json" if path.is_dir() else path
    if candidate.suffix != ".json" or not candidate.exists():
        raise NotMine()
    head = candidate.read_text(encoding="utf-8", errors="replace")[:4096]
    if "showrender-venue/" not in head:
        raise NotMine()
    return read_venue_json(candidate)


registry("venue").register(
    Format("showrender-venue", f"{FORMAT}: camera, passes, lights, marks, gobos", (".json",), read=_sniff)
)


def write_venue_json(folder: str | Path, name: str, camera: dict, lights: list[dict], marks: list[dict],
                     gobos: dict[str, str], fog_far_m: float | None = None) -> Path:
    """Write ``folder/venue.json`` (FORMATS.md venue v1) atomically; paths relative to ``folder``.

    ``camera`` is a full FORMATS.md camera (world metres, degrees, pixels);
    ``lights`` are ``{id, position, pass, pass_intensity[, notes]}``.
    """
    import json

    def rounded(values) -> list[float]:
        return [round(float(v), 6) + 0.0 for v in values]

    doc = {
        "format": FORMAT, "name": name, "units": "m", "up": "z",
        "camera": {"position": rounded(camera["position"]), "look_at": rounded(camera["look_at"]),
                   "up": rounded(camera["up"]), "fov_deg": float(camera["fov_deg"]),
                   "fov_axis": camera.get("fov_axis", "x"), "width": camera["width"], "height": camera["height"]},
        "position_pass": "position.exr",
        "lights": [{**light, "position": rounded(light["position"])} for light in lights],
        "marks": list(marks),
        "gobos": dict(gobos),
    }
    if fog_far_m is not None:
        doc["fog_far_m"] = fog_far_m
    return write_text_atomic(Path(folder) / "venue.json", json.dumps(doc, indent=2) + "\n")
