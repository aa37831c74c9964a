"""Field checks shared by the JSON readers.

Each check names the file and the dotted field at fault and says what was
expected and what was found, as a :class:`FormatError`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from showrender.errors import FormatError

MARK_FIELDS = {"name", "position", "radius", "height", "aim_height"}


class Fields:
    """Checks values of one file; ``where`` is the file's path for messages."""

    def __init__(self, where: str | Path):
        self.where = where

    def fail(self, field: str | None, message: str) -> FormatError:
        return FormatError(self.where, field, message)

    def obj(self, value: Any, field: str | None) -> dict:
        if not isinstance(value, dict):
            raise self.fail(field, f"expected an object, found {_kind(value)}")
        return value

    def required(self, parent: dict, key: str, prefix: str = "") -> Any:
        if key not in parent:
            raise self.fail(prefix + key, "missing required field")
        return parent[key]

    def unknown(self, parent: dict, allowed: set[str], prefix: str = "") -> None:
        extra = sorted(set(parent) - allowed)
        if extra:
            raise self.fail(prefix + extra[0], f"unknown field (expected one of: {', '.join(sorted(allowed))})")

    def string(self, value: Any, field: str) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(field, f"expected a non-empty string, found {_kind(value)}")
        return value

    def number(
        self,
        value: Any,
        field: str,
        lo: float | None = None,
        hi: float | None = None,
        lo_open: bool = False,
        hi_open: bool = False,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(field, f"expected a number, found {_kind(value)}")
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(field, f"expected a finite number, found {value}")
        if lo is not None and (x < lo or (lo_open and x == lo)):
            raise self.fail(field, f"expected {'>' if lo_open else '>='} {lo:g}, found {x:g}")
        if hi is not None and (x > hi or (hi_open and x == hi)):
            raise self.fail(field, f"expected {'<' if hi_open else '<='} {hi:g}, found {x:g}")
        return x

    def integer(self, value: Any, field: str, lo: int | None = None, hi: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(field, f"expected a whole number, found {_kind(value)}")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise self.fail(field, f"expected a whole number in {lo}..{hi}, found {value}")
        return value

    def vec3(self, value: Any, field: str, nonzero: bool = False) -> tuple[float, float, float]:
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise self.fail(field, f"expected [x, y, z], found {_kind(value)}")
        v = tuple(self.number(c, f"{field}[{i}]") for i, c in enumerate(value))
        if nonzero and all(c == 0 for c in v):
            raise self.fail(field, "expected a non-zero vector, found [0, 0, 0]")
        return v  # type: ignore[return-value]

    def camera_pose(self, cam: dict) -> tuple[tuple, tuple, tuple, float, str]:
        """The pose and field of view of a FORMATS.md camera object:
        (position, look_at, up, fov_deg, fov_axis), refusing a camera with
        no direction or an up along the view."""
        position = self.vec3(self.required(cam, "position", "camera."), "camera.position")
        look_at = self.vec3(self.required(cam, "look_at", "camera."), "camera.look_at")
        up = self.vec3(cam.get("up", [0, 0, 1]), "camera.up", nonzero=True)
        forward = [a - b for a, b in zip(look_at, position)]
        if all(c == 0 for c in forward):
            raise self.fail("camera.look_at", "look_at equals position: the camera has no direction")
        cross = (
            forward[1] * up[2] - forward[2] * up[1],
            forward[2] * up[0] - forward[0] * up[2],
            forward[0] * up[1] - forward[1] * up[0],
        )
        if math.hypot(*cross) <= 1e-9 * math.hypot(*forward) * math.hypot(*up):
            raise self.fail("camera.up", "up is parallel to the viewing direction")
        fov_axis = cam.get("fov_axis", "x")
        if fov_axis not in ("x", "y"):
            raise self.fail("camera.fov_axis", f"expected \"x\" or \"y\", found {fov_axis!r}")
        fov = self.number(self.required(cam, "fov_deg", "camera."), "camera.fov_deg", 0, 180, True, True)
        return position, look_at, up, fov, fov_axis

    def marks(self, value: Any, field: str = "marks") -> list[dict[str, Any]]:
        """Venue marks (FORMATS.md): ``{name, position, radius, height[, aim_height]}`` each, names
        unique; radius > 0 (default 0.5 m), height >= 0 (default 1.7 m, the face above the mark),
        aim_height >= 0 (what ``aim: MARK`` aims at; absent: two thirds of height)."""
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(field, "expected a list of marks ({name: DSC, position: [x, y, z]})")
        out: list[dict[str, Any]] = []
        for i, item in enumerate(value):
            pre = f"{field}[{i}]."
            self.obj(item, f"{field}[{i}]")
            self.unknown(item, MARK_FIELDS, pre)
            name = self.string(self.required(item, "name", pre), pre + "name")
            if any(m["name"] == name for m in out):
                raise self.fail(pre + "name", f"duplicate mark name {name!r}")
            out.append({"name": name, "position": self.vec3(self.required(item, "position", pre), pre + "position"),
                        "radius": self.number(item.get("radius", 0.5), pre + "radius", lo=0, lo_open=True),
                        "height": self.number(item.get("height", 1.7), pre + "height", lo=0)})
            if item.get("aim_height") is not None:
                out[-1]["aim_height"] = self.number(item["aim_height"], pre + "aim_height", lo=0)
        return out

    def inside(self, root: Path, relative: Any, field: str) -> Path:
        """A path relative to ``root`` that must stay inside it."""
        text = self.string(relative, field)
        if Path(text).is_absolute():
            raise self.fail(field, f"expected a path relative to {root}, found absolute path {text!r}")
        resolved = (root / text).resolve()
        if not resolved.is_relative_to(root.resolve()):
            raise self.fail(field, f"path {text!r} escapes the folder {root}")
        return resolved


def load_json(path: Path) -> Any:
    """Parse a JSON file, turning syntax errors into one-line messages; size, nesting and
    integers bounded (:mod:`.limits`)."""
    from showrender.formats.limits import load_json_file

    return load_json_file(path)


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"number {value}"
    if isinstance(value, str):
        return f"string {value!r}" if len(value) < 40 else "a long string"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__
