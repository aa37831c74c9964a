"""What made a render's files: one fingerprint per render unit, and the folder's settings.

A unit's fingerprint (sha256, hex) covers everything its pixels and headers
depend on, and nothing else:

- the showrender version;
- the venue: the bytes of ``venue.json`` and, for every file it names (the
  position pass, each light's pass, each gobo, each light's distance map),
  its size and modification time (cheap: no pass is read again; a re-baked
  or copied pass or map changes it);
- the patch and, per patched fixture, the content of its profile (the
  parsed profile, so a built-in and a file are alike);
- the settings that change pixels or headers: resolution and scale, fps,
  exposure, fog, fog steps, seed, shutter, motion samples, cache dtype,
  EXR compression, PNG previews and their caption;
- projector media (path, size, modification time, loop, start);
- the unit itself: its chunks (cue, label, kind, frames) and the DMX state
  at every instant the renderer samples (each frame, each motion sample),
  which is all of the show's content that reaches the unit. Editing cue 5
  changes the fingerprints of the units that play cue 5's DMX, not cue 2's.

Not in it: the device and the fog march (``compiled``/``eager``: the same
maths, equal to rounding, recorded in each EXR's header) and the movie's
settings (the movie is encoded anew on every run).

The fingerprint is written into every EXR of the unit
(``showrender:fingerprint``). A PNG preview is written before its EXR, so an
EXR with the right fingerprint vouches for its PNG too.

The folder's settings (:data:`FOLDER_FILE`) say which render a folder holds:
show, resolution (scale), fog steps and motion samples. A render whose
settings differ is refused with one line, with or without ``--resume``: a
draft and a full render never mix in one folder.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from showrender.errors import ShowrenderError

FOLDER_FILE = "render.json"
FOLDER_FORMAT = "showrender-render-folder/1"
# what makes one render differ from another (a draft from a full render)
FOLDER_KEYS = ("show", "width", "height", "scale", "fog_steps", "fog_scale", "motion_samples")


class RenderFolderError(ShowrenderError):
    """An output folder that holds another render (another show, scale or quality)."""


def file_stamp(path: Path, base: Path | None = None) -> list:
    """[name, size, mtime_ns] of a file, or [name, None, None] when it is missing; the
    name relative to ``base`` when it is inside (a project moved as a whole keeps it)."""
    name = str(path)
    if base is not None:
        try:
            name = str(Path(path).relative_to(base))
        except ValueError:
            pass
    try:
        st = Path(path).stat()
        return [name, st.st_size, st.st_mtime_ns]
    except OSError:
        return [name, None, None]


def venue_stamp(spec) -> str:
    """sha256 of venue.json's bytes and the stamps of every file it names."""
    h = hashlib.sha256()
    venue_file = Path(spec.path) / "venue.json"
    try:
        h.update(venue_file.read_bytes())
    except OSError:
        h.update(repr(spec).encode())
    # the distance maps last, and only those there: a venue without any keeps its stamp
    files = [spec.position_pass] + [light.pass_path for light in spec.lights] + \
            [spec.gobos[name] for name in sorted(spec.gobos)] + \
            [light.shadow_path for light in spec.lights if light.shadow_path is not None]
    h.update(json.dumps([file_stamp(p, Path(spec.path)) for p in files]).encode())
    return h.hexdigest()


def profile_stamp(profile) -> str:
    """sha256 of a parsed profile (frozen dataclasses: their repr is their content)."""
    return hashlib.sha256(repr(profile).encode()).hexdigest()


def digest(doc) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=repr).encode()).hexdigest()


class UnitHasher:
    """Fingerprints of units: a base digest of the render, then each unit's own content."""

    def __init__(self, base: dict):
        self.base = digest(base)

    def unit(self, chunks: list[tuple], states: list[dict]) -> str:
        """``chunks``: (kind, cue, label, start, stop, live) of each chunk; ``states``: the DMX
        ({universe: bytes}) at each instant sampled, in order."""
        h = hashlib.sha256(self.base.encode())
        h.update(json.dumps(chunks).encode())
        for state in states:
            for u in sorted(state):
                h.update(b"u%d:" % u)
                h.update(bytes(state[u]))
        return h.hexdigest()


def read_folder(out: Path) -> dict | None:
    path = out / FOLDER_FILE
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise RenderFolderError(f"{path}: cannot read the folder's render settings ({err}); "
                                "remove it or render into another --out") from None
    if not isinstance(doc, dict) or doc.get("format") != FOLDER_FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else doc
        raise RenderFolderError(f"{path}: expected format {FOLDER_FORMAT!r}, found {found!r}")
    return doc


def _describe(doc: dict) -> str:
    if doc.get("scale") is None:  # a render from before the folder file: only its size is known
        return f"{doc.get('width')}x{doc.get('height')} (an earlier showrender's render)"
    return (f"show {doc.get('show')!r} at {doc.get('width')}x{doc.get('height')} (scale {doc.get('scale'):g}, "
            f"fog_steps {doc.get('fog_steps')}, fog_scale {doc.get('fog_scale', 1)}, motion_samples {doc.get('motion_samples')})")


def _legacy_size(out: Path) -> tuple[int, int] | None:
    """The size of an EXR a render from before the folder file left, if any."""
    from showrender.formats.exr import read_exr_header

    for sub in ("holds", "frames"):
        folder = out / sub
        if folder.is_dir():
            for path in sorted(folder.glob("*.exr"))[:1]:
                try:
                    box = read_exr_header(path)["dataWindow"]
                except (OSError, RuntimeError, KeyError, ValueError):
                    return None
                (x0, y0), (x1, y1) = box
                return int(x1 - x0 + 1), int(y1 - y0 + 1)
    return None


def check_folder(out: Path, settings: dict, default_hint: str) -> None:
    """Refuse a folder that holds another render (see the module docstring)."""
    held = read_folder(out)
    if held is None:
        size = _legacy_size(out)
        if size is None or size == (settings["width"], settings["height"]):
            return
        held = {"width": size[0], "height": size[1]}
    differ = [k for k in FOLDER_KEYS if k in held and held[k] != settings[k]]
    if not differ:
        return
    raise RenderFolderError(
        f"{out}: holds a render of {_describe(held)}; this render is {_describe(settings)} "
        f"({', '.join(differ)} differ): a draft and a full render never share a folder; "
        f"render into another --out ({default_hint}) or remove {out}")


def write_folder(out: Path, settings: dict, version: str) -> None:
    from showrender.formats.atomic import write_text_atomic

    doc = {"format": FOLDER_FORMAT, **{k: settings[k] for k in FOLDER_KEYS}, "showrender_version": version}
    write_text_atomic(out / FOLDER_FILE, json.dumps(doc, indent=1) + "\n")
