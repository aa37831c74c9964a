"""The camera's projection is the inverse of its rays; illuminance and the distance-map shadow by definition."""

from __future__ import annotations

import math

import pytest
import torch

from showrender.kernel.beam import beam_frame
from showrender.kernel.camera import camera_rays, fov_tangents, pixel_footprint, project_points
from showrender.kernel.illuminance import LUMA, distance_map_visibility, illuminance

F64 = torch.float64
CAMERAS = [  # position, look_at, up, fov, axis, width, height
    ((0.0, -13.0, 2.2), (0.0, 4.0, 4.3), (0.0, 0.0, 1.0), 64.0, "x", 96, 54),
    ((3.0, 2.0, 10.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 40.0, "y", 40, 70),
    ((-1.0, 5.0, 1.5), (2.0, -3.0, 0.5), (0.0, 0.0, 1.0), 90.0, "x", 33, 31),
]


@pytest.mark.parametrize("cam", CAMERAS)
def test_project_points_inverts_camera_rays(cam):
    pos, at, up, fov, axis, w, h = cam
    pos, at, up = (torch.tensor(v, dtype=F64) for v in (pos, at, up))
    rays = camera_rays(pos, at, up, fov, w, h, axis)  # (H, W, 3)
    for dist in (0.5, 7.0, 40.0):
        points = pos + rays * dist
        col, row, depth = project_points(points, pos, at, up, fov, w, h, axis)
        cols = torch.arange(w, dtype=F64)[None, :].expand(h, w) + 0.5
        rows = torch.arange(h, dtype=F64)[:, None].expand(h, w) + 0.5
        torch.testing.assert_close(col, cols, atol=1e-9, rtol=0)
        torch.testing.assert_close(row, rows, atol=1e-9, rtol=0)
        forward = (at - pos) / (at - pos).norm()
        torch.testing.assert_close(depth, (rays * dist) @ forward, atol=1e-9, rtol=0)
        assert bool((depth <= dist + 1e-9).all())  # depth along the axis, never more than the distance


def test_points_behind_the_camera_have_negative_depth():
    pos, at, up = torch.zeros(3, dtype=F64), torch.tensor([0.0, 1.0, 0.0], dtype=F64), torch.tensor([0.0, 0.0, 1.0], dtype=F64)
    _, _, depth = project_points(torch.tensor([[0.0, -2.0, 0.0]], dtype=F64), pos, at, up, 60.0, 10, 10)
    assert float(depth[0]) == pytest.approx(-2.0)


def test_fov_tangents_and_footprint():
    tx, ty = fov_tangents(90.0, 200, 100, "x")
    assert (tx, ty) == pytest.approx((1.0, 0.5))
    tx, ty = fov_tangents(90.0, 200, 100, "y")
    assert (tx, ty) == pytest.approx((2.0, 1.0))
    # at depth 10 a 90-degree, 200-pixel-wide image spans 20 m: 0.1 m a pixel
    assert float(pixel_footprint(torch.tensor(10.0), 90.0, 200, 100)) == pytest.approx(0.1)


def _open_beam(axis, field_deg=60.0, n=1):
    right, up, fwd = beam_frame(torch.tensor([axis], dtype=torch.float32))
    half = torch.full((n,), math.radians(field_deg / 2))
    return dict(frame=torch.stack([right, up, fwd], dim=1), half_angle=half, cos_half=half.cos(), tan_half=half.tan(),
                inv_soft_width=torch.full((n,), 1e6), gobo=torch.zeros(n, dtype=torch.long), gobos=None)


def test_illuminance_is_i_cos_over_d_squared_with_fog_and_shadow():
    light = torch.tensor([[1.0, -1.0, 5.0]])
    points = torch.tensor([[0.0, 0.0, 0.0], [0.3, 0.2, 1.7]])
    normals = torch.tensor([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    rgb = torch.tensor([[100.0, 50.0, 25.0]])
    cd = float(rgb[0] @ torch.tensor(LUMA))
    beam = _open_beam([-1.0, 1.0, -5.0])
    shadow = torch.tensor([[1.0, 0.5]])
    lux = illuminance(points, normals, light, rgb, **beam, sigma_t=0.05, shadow=shadow)
    for k in range(2):
        rel = light[0] - points[k]
        d = float(rel.norm())
        want = cd * max(0.0, float(normals[k] @ rel) / d) / d**2 * math.exp(-0.05 * d) * float(shadow[0, k])
        assert float(lux[0, k]) == pytest.approx(want, rel=1e-5)
    # outside the cone: nothing
    narrow = _open_beam([1.0, 0.0, -0.2], field_deg=10.0)
    assert illuminance(points, normals, light, rgb, **narrow, sigma_t=0.0, shadow=torch.ones(1, 2)).tolist() == [[0.0, 0.0]]


def test_distance_map_lights_points_before_the_first_surface():
    h, w = 90, 180
    dist = torch.full((h, w), 1e30)
    # a wall 3 m from the light in every direction with positive x (longitudes -90..90 degrees)
    phi = (torch.arange(w) + 0.5) / w * 2 * math.pi - math.pi
    dist[:, phi.abs() < math.pi / 2] = 3.0
    light = torch.tensor([0.0, 0.0, 4.0])
    points = torch.tensor([[2.0, 0.0, 4.0], [5.0, 0.0, 4.0], [-5.0, 0.0, 4.0], [3.0, 0.0, 4.0]])
    assert distance_map_visibility(dist, light, points).tolist() == [1.0, 0.0, 1.0, 1.0]  # on the wall: lit
    # longitude wraps: a direction just short of +180 degrees reads the last column, just past -180 the first
    dist[:, -1] = 1.0
    assert distance_map_visibility(dist, light, torch.tensor([[-5.0, 0.001, 4.0], [-5.0, -0.001, 4.0]])).tolist() == [0.0, 1.0]
