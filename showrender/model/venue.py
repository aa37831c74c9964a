"""A venue: a fixed camera, a fixed stage, one illumination pass per fixture position.

World coordinates are right-handed metres with Z up (FORMATS.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Camera:
    """Pinhole camera. ``fov_deg`` is the full field of view across ``fov_axis``."""

    position: Vec3
    look_at: Vec3
    up: Vec3
    fov_deg: float
    width: int
    height: int
    fov_axis: str = "x"


@dataclass(frozen=True)
class VenueLight:
    """A fixture position with its pre-rendered point-light pass.

    ``pass_intensity`` is the radiant intensity (treated as candela) of the
    isotropic point light the pass was rendered with. ``notes``: the file's free text
    about the position (``venue info`` prints it).
    """

    id: str
    position: Vec3
    pass_path: Path
    pass_intensity: float
    notes: str | None = None
    shadow_path: Path | None = None  # lights[].shadow: the lat-long distance map (FORMATS.md), if any


def performer_aim_height(height: float, aim_height: float | None = None) -> float:
    """Height above a mark (m) that ``aim: MARK`` aims at: ``aim_height``, else two
    thirds of the face ``height`` (the middle of the body, where a followspot sits)."""
    return float(aim_height) if aim_height is not None else 2.0 * float(height) / 3.0


def mark_aim_name(text: str) -> tuple[str, bool | None]:
    """``aim:`` text naming a mark: ``NAME`` (the performer) -> (NAME, False), ``NAME@floor``
    -> (NAME, True); any other ``@`` suffix -> (text, None)."""
    name, at, where = text.partition("@")
    if not at:
        return text, False
    return (name, True) if where == "floor" else (text, None)


@dataclass(frozen=True)
class Mark:
    """A performer position on the floor; ``height`` is the face above it (m);
    ``aim_height`` what ``aim: MARK`` aims at above it (None: two thirds of
    ``height``, the performer's body)."""

    name: str
    position: Vec3
    radius: float
    height: float = 1.7
    aim_height: float | None = None

    def aim_point(self, floor: bool = False) -> Vec3:
        """World point (m) that ``aim: NAME`` (``floor``: ``aim: NAME@floor``) aims at."""
        x, y, z = self.position
        return (x, y, z) if floor else (x, y, z + performer_aim_height(self.height, self.aim_height))


@dataclass(frozen=True)
class VenueSpec:
    """The content of ``venue.json``, validated, with paths made absolute."""

    path: Path
    name: str
    camera: Camera
    position_pass: Path
    lights: tuple[VenueLight, ...]
    marks: tuple[Mark, ...] = ()
    gobos: dict[str, Path] = field(default_factory=dict)
    fog_far_m: float | None = None

    def light(self, light_id: str) -> VenueLight:
        for light in self.lights:
            if light.id == light_id:
                return light
        raise KeyError(light_id)

    def mark(self, name: str) -> Mark:
        for mark in self.marks:
            if mark.name == name:
                return mark
        raise KeyError(name)
