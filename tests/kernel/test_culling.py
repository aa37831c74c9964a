"""The fog's early-outs: a beam outside the camera's view is never tested tile by tile."""

from __future__ import annotations

import math

import numpy as np
import torch

from showrender.kernel.beam import beam_frame
from showrender.kernel.camera import camera_rays
from showrender.kernel.fog import cone_interval
from showrender.kernel.relight import BeamParams, beams_in_view, fog_items, make_scene

CAM = torch.tensor([0.0, -6.0, 3.0])


def _scene(width=48, height=32, far=40.0):
    rays = camera_rays(CAM.double(), torch.tensor([0.0, 2.0, 0.5]).double(), torch.tensor([0.0, 0.0, 1.0]).double(),
                       60.0, width, height).float()
    t_floor = torch.where(rays[..., 2] < 0, -CAM[2] / rays[..., 2], torch.full((height, width), far)).clamp_max(far)
    positions = CAM + t_floor[..., None] * rays
    return make_scene(positions, torch.ones((height, width)), torch.zeros((1, height, width, 3)),
                      torch.zeros((1, 3)), torch.ones(1), CAM, rays, t_floor)


def _beams(apex, axis, half_deg):
    """(1, B) beams from ``apex`` (B, 3) along ``axis`` (B, 3)."""
    axis = torch.as_tensor(axis, dtype=torch.float32)[None]
    right, up, fwd = beam_frame(axis)
    half = torch.full(axis.shape[:2], math.radians(half_deg))
    return BeamParams(torch.ones((*axis.shape[:2], 3)), torch.stack([right, up, fwd], 2), half, half.cos(),
                      half.tan(), torch.zeros_like(half), torch.zeros(axis.shape[:2], dtype=torch.long))


def _crosses_any_ray(scene, apex, beams, b):
    """Whether beam b's cone meets any camera ray segment (cone_interval on every pixel)."""
    o = scene.camera_pos - apex
    view = scene.view_dirs.reshape(-1, 3)
    frame = beams.frame[0, b]
    ta, tb = cone_interval(beams.cos_half[0, b], (o @ frame[2]), view @ frame[2], (o * o).sum(), view @ o,
                           scene.t_max.reshape(-1))
    real = scene.view_dirs.reshape(-1, 3).norm(dim=-1) > 0.5
    return bool(((tb > ta) & real).any())


def test_beams_out_of_view_are_refused_in_view_kept():
    scene = _scene()
    above, left = [0.0, 0.0, 5.0], [-10.0, 0.0, 2.0]  # over the stage, out past the view's left side
    cases = {  # apex, axis, half-angle: expected in view
        "down at the floor": (above, [0.0, 1.0, -5.0], 20, True),
        "straight up, above the view": (above, [0.0, 0.0, 1.0], 30, False),
        "up and wide: its edge dips into the view": (above, [0.0, 0.0, 1.0], 100, True),
        "out past the side, pointing away": (left, [-1.0, 0.0, 0.05], 10, False),
        "out past the side, pointing in": (left, [1.0, 0.5, -0.2], 10, True),
    }
    for name, (apex, axis, half, want) in cases.items():
        apex = torch.tensor(apex)
        scene.light_pos = apex[None]
        beams = _beams(apex[None], [axis], half)
        assert bool(beams_in_view(scene, beams)[0, 0]) == want, name
        assert _crosses_any_ray(scene, apex, beams, 0) == want, f"{name}: the case itself is wrong"


def test_behind_the_camera_pointing_away():
    scene = _scene()
    apex = torch.tensor([0.0, -8.0, 3.0])
    scene.light_pos = apex[None]
    beams = _beams(apex[None], [[0.0, -1.0, 0.0]], 25)
    assert not bool(beams_in_view(scene, beams)[0, 0])
    assert fog_items(scene, beams).shape[0] == 0


def test_never_refuses_a_beam_that_crosses_a_ray():
    """Random fixtures and aims: a refused beam crosses no camera ray (the test is conservative)."""
    scene = _scene()
    gen = np.random.default_rng(5)
    refused = 0
    for _ in range(300):
        apex = torch.tensor(gen.uniform([-12, -14, -2], [12, 10, 10]), dtype=torch.float32)
        axis = torch.tensor(gen.normal(size=3), dtype=torch.float32)
        beams = _beams(apex[None], [axis.tolist()], float(gen.uniform(2, 60)))
        scene.light_pos = apex[None]
        if not bool(beams_in_view(scene, beams)[0, 0]):
            refused += 1
            assert not _crosses_any_ray(scene, apex, beams, 0), (apex, axis)
    assert refused > 50, "the sample should hold many beams out of view"
