"""Pinhole camera rays (FORMATS.md conventions).

Pixel (0, 0) is the top-left; a pixel's ray goes through its centre. The
camera looks from ``position`` towards ``look_at``; ``right = forward x up``
and the true up is ``right x forward`` (right-handed, Z up world).
"""

from __future__ import annotations

import math

import torch


def _normalize(v: torch.Tensor, eps: float = 1e-12) -> torch.Tensor:
    return v / v.norm(dim=-1, keepdim=True).clamp_min(eps)


def camera_basis(
    position: torch.Tensor, look_at: torch.Tensor, up: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Orthonormal camera frame.

    Args:
        position, look_at, up: (3,) world, metres.

    Returns:
        forward, right, true_up: (3,) unit vectors.
    """
    forward = _normalize(look_at - position)
    right = _normalize(torch.linalg.cross(forward, up))
    true_up = torch.linalg.cross(right, forward)
    return forward, right, true_up


def fov_tangents(fov_deg: float, width: int, height: int, fov_axis: str = "x") -> tuple[float, float]:
    """Tangents of the half field of view across the image's width and height.

    Args:
        fov_deg: full field of view across ``fov_axis`` ("x" or "y"), degrees.
        width, height: image size in pixels (square pixels).

    Returns:
        (tan_x, tan_y): the image plane at unit distance spans [-tan_x, tan_x] x [-tan_y, tan_y].
    """
    tan_half = math.tan(math.radians(fov_deg) / 2.0)
    if fov_axis == "x":
        return tan_half, tan_half * height / width
    return tan_half * width / height, tan_half


def camera_rays(
    position: torch.Tensor,
    look_at: torch.Tensor,
    up: torch.Tensor,
    fov_deg: float,
    width: int,
    height: int,
    fov_axis: str = "x",
) -> torch.Tensor:
    """Unit ray direction through every pixel centre.

    Args:
        position, look_at, up: (3,) world, metres.
        fov_deg: full field of view across ``fov_axis`` ("x" or "y"), degrees.
        width, height: image size in pixels.

    Returns:
        (H, W, 3) unit world directions, row 0 at the top of the image.
    """
    forward, right, true_up = camera_basis(position, look_at, up)
    tan_x, tan_y = fov_tangents(fov_deg, width, height, fov_axis)
    dtype, device = position.dtype, position.device
    cols = (torch.arange(width, dtype=dtype, device=device) + 0.5) / width * 2.0 - 1.0
    rows = 1.0 - (torch.arange(height, dtype=dtype, device=device) + 0.5) / height * 2.0
    sx = (cols * tan_x)[None, :, None]
    sy = (rows * tan_y)[:, None, None]
    dirs = forward + sx * right + sy * true_up
    return _normalize(dirs)


def project_points(
    points: torch.Tensor,
    position: torch.Tensor,
    look_at: torch.Tensor,
    up: torch.Tensor,
    fov_deg: float,
    width: int,
    height: int,
    fov_axis: str = "x",
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """World points to continuous pixel coordinates: the inverse of :func:`camera_rays`.

    A point on the ray of pixel (i, j) (column i, row j) projects to
    (i + 0.5, j + 0.5); pixel (i, j) spans [i, i+1) x [j, j+1).

    Args:
        points: (..., 3) world, metres (computed in the dtype of ``position``).
        position, look_at, up: (3,) world, metres.
        fov_deg, width, height, fov_axis: as for :func:`camera_rays`.

    Returns:
        col, row: (...) continuous pixel coordinates (meaningless where depth <= 0);
        depth: (...) metres along the view axis (<= 0 at or behind the camera).
        The distance to the camera is ``(points - position).norm(dim=-1)``, not depth.
    """
    forward, right, true_up = camera_basis(position, look_at, up)
    tan_x, tan_y = fov_tangents(fov_deg, width, height, fov_axis)
    v = points.to(position.dtype) - position
    depth = v @ forward
    z = depth.clamp_min(1e-12)
    sx, sy = (v @ right) / z, (v @ true_up) / z
    col = (sx / tan_x + 1.0) * 0.5 * width
    row = (1.0 - sy / tan_y) * 0.5 * height
    return col, row, depth


def pixel_footprint(depth: torch.Tensor, fov_deg: float, width: int, height: int, fov_axis: str = "x") -> torch.Tensor:
    """Width in metres of one pixel at ``depth`` (...) metres along the view axis: (...)."""
    tan_x, _ = fov_tangents(fov_deg, width, height, fov_axis)
    return depth * (2.0 * tan_x / width)
