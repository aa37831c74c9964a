"""The relighting kernel: pure torch, tensors in and tensors out.

Nothing in this subpackage reads files, logs or imports anything but torch
and the standard library. Shapes are stated in each docstring; world space
is right-handed metres with Z up.
"""

from showrender.kernel.beam import beam_frame, beam_mask, gobo_uv, hg_phase, sample_gobo
from showrender.kernel.camera import camera_basis, camera_rays, fov_tangents, pixel_footprint, project_points
from showrender.kernel.fog import cone_interval, march_fog
from showrender.kernel.illuminance import LUMA, distance_map_visibility, illuminance
from showrender.kernel.relight import BeamParams, FogParams, SceneTensors, from_tiles, make_scene, relight, to_tiles

__all__ = [
    "LUMA",
    "BeamParams",
    "FogParams",
    "SceneTensors",
    "beam_frame",
    "beam_mask",
    "camera_basis",
    "camera_rays",
    "cone_interval",
    "distance_map_visibility",
    "fov_tangents",
    "illuminance",
    "pixel_footprint",
    "project_points",
    "from_tiles",
    "make_scene",
    "gobo_uv",
    "hg_phase",
    "march_fog",
    "relight",
    "sample_gobo",
    "to_tiles",
]
