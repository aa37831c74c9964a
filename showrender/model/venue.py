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


@dataclass(frozen=True)
class Mark:
    """A performer position on the floor; ``height`` is the face above it (m)."""

    name: str
    position: Vec3
    radius: float
    height: float = 1.7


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
