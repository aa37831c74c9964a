"""The ``patch:`` and ``venue:`` sections of a show file (YAML, FORMATS.md "Show file").

Only these two sections are read here; the rest of the show schema is the
show reader's, which hands its parsed file to :func:`patch_from_doc` (a
show file is parsed once). Errors name the file, the line and the field
(``patch[2].address``). The venue's light ids come from the one reader of
``venue.json`` (:func:`showrender.formats.venue_json.read_venue_json`),
which loads no passes, so a patch can be checked without them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from showrender.errors import FormatError
from showrender.formats.yaml_fields import load_yaml, located
from showrender.model.patch import MOUNTINGS, Mounting, PatchedFixture

MAX_UNIVERSE = 63999  # sACN's highest universe; Art-Net's 32,768 port addresses fit below it
_FIELDS = {"fixture", "profile", "mode", "universe", "address", "light", "mounting", "output_cd", "dimmer_curve"}


def read_show_patch(path: str | Path) -> tuple[list[PatchedFixture], Path | None, dict[str, int]]:
    """The patch entries, the venue folder (or None) and a field -> line map."""
    path = Path(path)
    data, lines = load_yaml(path, "show file")
    fixtures, venue = patch_from_doc(data, lines, path)
    return fixtures, venue, lines


def patch_from_doc(data: Any, lines: dict[str, int], path: Path) -> tuple[list[PatchedFixture], Path | None]:
    """The patch entries and the venue folder (or None) of a parsed show file ``path``."""
    if not isinstance(data, dict):
        raise FormatError(path, None, "expected a YAML mapping (showrender: 1, venue: ..., patch: [...])")

    def fail(field: str, msg: str):
        raise FormatError(path, located(lines, field), msg)

    venue = None
    if "venue" in data:
        if not isinstance(data["venue"], str) or not data["venue"]:
            fail("venue", f"expected a path to the venue folder, found {data['venue']!r}")
        venue = (path.parent / data["venue"]).resolve()
    raw = data.get("patch")
    if raw is None:
        fail("patch", "the show has no patch: list")
    if not isinstance(raw, list):
        fail("patch", f"expected a list of fixtures, found {type(raw).__name__}")
    out = []
    for i, e in enumerate(raw):
        where = f"patch[{i}]"
        if not isinstance(e, dict):
            fail(where, f"expected a mapping such as {{fixture: spot1, profile: ..., universe: 1, address: 1}}, found {e!r}")
        unknown = sorted(set(map(str, e)) - _FIELDS)
        if unknown:
            fail(f"{where}.{unknown[0]}", f"unknown field (expected: {', '.join(sorted(_FIELDS))})")
        for key in ("fixture", "profile", "universe", "address"):
            if key not in e:
                fail(where, f"missing {key!r}")
        fid, profile = e["fixture"], e["profile"]
        if not isinstance(fid, (str, int)) or isinstance(fid, bool) or str(fid) == "":
            fail(f"{where}.fixture", f"expected a fixture id, found {fid!r}")
        if not isinstance(profile, str) or not profile:
            fail(f"{where}.profile", f"expected a built-in key or a file path, found {profile!r}")
        for key, hi in (("universe", MAX_UNIVERSE), ("address", 512)):
            if isinstance(e[key], bool) or not isinstance(e[key], int):
                fail(f"{where}.{key}", f"expected an integer, found {e[key]!r}")
            if not 1 <= e[key] <= hi:  # 10**23 would reach the DMX buffers as an IndexError
                fail(f"{where}.{key}", f"expected 1..{hi} ({key}s are 1-based), found {e[key]}")
        mode = e.get("mode")
        if mode is not None and not isinstance(mode, (str, int)):
            fail(f"{where}.mode", f"expected a mode name, found {mode!r}")
        light = e.get("light")
        if light is not None and not isinstance(light, str):
            fail(f"{where}.light", f"expected a venue light id, found {light!r}")
        mounting = _mounting(e.get("mounting", "hanging"), f"{where}.mounting", fail)
        cd = e.get("output_cd")
        if cd is not None and (isinstance(cd, bool) or not isinstance(cd, (int, float)) or cd <= 0):
            fail(f"{where}.output_cd", f"expected candela > 0, found {cd!r}")
        curve = e.get("dimmer_curve")
        from showrender.dmx.model import DIMMER_CURVES

        if curve is not None and curve not in DIMMER_CURVES:
            fail(f"{where}.dimmer_curve", f"expected one of {', '.join(DIMMER_CURVES)}, found {curve!r}")
        out.append(PatchedFixture(id=str(fid), profile=profile, universe=e["universe"], address=e["address"],
                                  light=light, mode=None if mode is None else str(mode), mounting=mounting,
                                  output_cd=None if cd is None else float(cd), dimmer_curve=curve))
    return out, venue


def _mounting(value: Any, where: str, fail) -> Mounting:
    if isinstance(value, str):
        if value not in MOUNTINGS[:2]:
            fail(where, f"expected hanging, standing or {{rotation_deg: [x, y, z]}}, found {value!r}")
        return Mounting(value)
    if isinstance(value, dict):
        kind = value.get("kind", "explicit")
        rot = value.get("rotation_deg", [0, 0, 0])
        if kind not in MOUNTINGS:
            fail(f"{where}.kind", f"expected one of {', '.join(MOUNTINGS)}, found {kind!r}")
        if (not isinstance(rot, list) or len(rot) != 3
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in rot)):
            fail(f"{where}.rotation_deg", f"expected [x, y, z] in degrees, found {rot!r}")
        extra = set(value) - {"kind", "rotation_deg"}
        if extra:
            fail(f"{where}.{sorted(extra)[0]}", "unknown field (expected kind, rotation_deg)")
        return Mounting(kind, tuple(float(v) for v in rot))
    fail(where, f"expected hanging, standing or {{rotation_deg: [x, y, z]}}, found {value!r}")
    raise AssertionError
