"""Fog at reduced resolution: the samples, the joint bilateral upsample, and the kernel with both."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from showrender.kernel.beam import beam_frame
from showrender.kernel.camera import camera_rays
from showrender.kernel.relight import BeamParams, FogParams, from_tiles, make_scene, relight, with_fog_samples
from showrender.kernel.upsample import bilateral_guide, sample_pixels, subsample, upsample


def test_samples_are_every_step_th_pixel_from_the_middle_of_the_first_block():
    assert sample_pixels(10, 2).tolist() == [1, 3, 5, 7, 9]
    assert sample_pixels(9, 4).tolist() == [2, 6, 8]  # the last block is short: its last pixel
    assert sample_pixels(5, 1).tolist() == [0, 1, 2, 3, 4]
    image = torch.arange(6 * 8, dtype=torch.float32).reshape(1, 6, 8, 1)
    assert subsample(image, 2)[0, :, :, 0].tolist() == [[9, 11, 13, 15], [25, 27, 29, 31], [41, 43, 45, 47]]


@pytest.mark.parametrize("step", [2, 4])
def test_at_one_depth_the_upsample_is_bilinear(step):
    """A linear ramp comes back exactly between the samples; the weights sum to 1."""
    height, width = 24, 40
    guide = bilateral_guide(torch.full((height, width), 7.0), step)
    assert torch.allclose(guide.weight.sum(0), torch.ones(height * width))
    rows, cols = sample_pixels(height, step).float(), sample_pixels(width, step).float()
    ramp = (2.0 * rows[:, None] - 3.0 * cols[None, :])[None, ..., None]
    out = upsample(ramp, guide)[0, ..., 0]
    y, x = torch.meshgrid(torch.arange(height).float(), torch.arange(width).float(), indexing="ij")
    inner = (y >= rows[0]) & (y <= rows[-1]) & (x >= cols[0]) & (x <= cols[-1])
    assert torch.allclose(out[inner], (2.0 * y - 3.0 * x)[inner], atol=1e-4)


def test_a_depth_edge_stays_sharp_where_bilinear_would_blur():
    """Samples in front of and behind an edge do not mix: every pixel keeps its own side's value."""
    height, width, step = 16, 32, 2
    depth = torch.full((height, width), 10.0)
    depth[:, :13] = 2.0  # a performer's silhouette, not on a sample boundary
    samples = torch.where(subsample(depth[None, ..., None], step) < 5, 1.0, 5.0)  # fog grows with depth
    want = torch.where(depth < 5, 1.0, 5.0)
    sharp = upsample(samples, bilateral_guide(depth, step))[0, ..., 0]
    assert (sharp - want).abs().max() < 1e-6
    blurred = upsample(samples, bilateral_guide(depth, step, sigma=1e9))[0, ..., 0]  # plain bilinear
    assert (blurred - want).abs().max() > 1.0


def test_a_pixel_with_no_sample_at_its_depth_takes_the_nearest_in_depth():
    depth = torch.full((8, 8), 10.0)
    depth[1::2, 1::2] = torch.tensor([[1.0, 3.0, 1.0, 3.0]] * 4)  # the samples: 1 m and 3 m only
    depth[2, 2] = 2.4  # between them all, nearer to 3 m
    samples = subsample(depth[None, ..., None], 2)
    out = upsample(samples, bilateral_guide(depth, 2))[0, ..., 0]
    assert out[2, 2] == 3.0


def _occluded_floor(width=64, height=48, steps=32):
    """A camera over a floor with a pillar in front: a beam shaft seen beside and behind it."""
    cam = torch.tensor([0.0, -6.0, 3.0])
    rays = camera_rays(cam, torch.zeros(3), torch.tensor([0.0, 0.0, 1.0]), 60.0, width, height)
    t_floor = -cam[2] / rays[..., 2]
    t_max = t_floor.clone()
    t_max[:, 29:36] = t_floor[:, 29:36] * 0.4  # the pillar: 7 pixels wide, nearer the camera
    positions = cam + t_max[..., None] * rays
    passes = torch.zeros((1, height, width, 3))
    gen = torch.Generator().manual_seed(3)
    return make_scene(positions, torch.ones((height, width)), passes, torch.tensor([[0.0, 1.0, 5.0]]),
                      torch.tensor([1000.0]), cam, rays, t_max, None,
                      torch.rand((height, width, steps), generator=gen))


def _beam():
    axis = torch.tensor([[[0.0, -0.5, -5.0]]])
    right, up, fwd = beam_frame(axis)
    half = torch.full((1, 1), math.radians(25.0))
    return BeamParams(torch.ones((1, 1, 3)), torch.stack([right, up, fwd], 2), half, half.cos(), half.tan(),
                      1 / (0.3 * half), torch.zeros((1, 1), dtype=torch.long))


def test_fog_at_half_size_matches_full_size_and_keeps_the_pillar_edges():
    scene, beams = _occluded_floor(), _beam()
    fog = FogParams(torch.tensor([0.05]), torch.tensor([0.045]), torch.tensor([0.3]))
    full = relight(scene, beams, fog, steps=32)[0, ..., 0]
    half = relight(with_fog_samples(scene, 2), beams, fog, steps=32)[0, ..., 0]
    peak = full.max()
    assert peak > 0 and full[15:35, 29:36].mean() < 0.5 * full[15:35, 22:28].mean(), "the pillar must hide fog"
    # The columns either side of the pillar's silhouettes, below the rows where the pillar's
    # rays end inside the shaft (there the fog itself bends within a sample's spacing).
    edges = (slice(8, 40), [28, 29, 35, 36])
    err = (half - full).abs() / peak
    assert err.mean() < 0.005 and err[edges].max() < 0.06, (float(err.mean()), float(err[edges].max()))
    scene_b = with_fog_samples(scene, 2)  # the same samples, upsampled by plain bilinear weights
    scene_b.guide = bilateral_guide(_image_t_max(scene), 2, sigma=1e9)
    blurred = relight(scene_b, beams, fog, steps=32)[0, ..., 0]
    # measured: 0.046 against 0.26 of the peak at the worst edge pixel
    assert ((blurred - full).abs() / peak)[edges].max() > 3 * err[edges].max()


def _image_t_max(scene):
    return from_tiles(scene.t_max[..., None], scene.height, scene.width)[..., 0]


def test_the_surface_term_is_never_reduced():
    scene, beams = _occluded_floor(steps=4), _beam()
    scene.passes = torch.rand((1, *scene.passes.shape[1:]), generator=torch.Generator().manual_seed(1))
    fog = FogParams(torch.tensor([0.05]), torch.tensor([0.0]), torch.tensor([0.3]))  # attenuation only
    np.testing.assert_array_equal(relight(with_fog_samples(scene, 4), beams, fog, steps=4).numpy(),
                                  relight(scene, beams, fog, steps=4).numpy())


def _random_guide(height, width, step, seed=3):
    gen = torch.Generator().manual_seed(seed)
    depth = 4.0 + 3.0 * torch.rand((height, width), generator=gen)
    depth[:, width // 3: width // 2] = 1.5  # a silhouette: pixels with no sample at their depth
    return bilateral_guide(depth, step), gen


@pytest.mark.parametrize("step,looks,channels", [(2, 1, 3), (4, 3, 3), (2, 2, 1)])
def test_the_fused_upsample_adds_what_the_torch_code_adds(step, looks, channels):
    from showrender.kernel.fused_upsample import fused_upsample_problem, upsample_add

    if fused_upsample_problem() is not None:
        pytest.skip(f"no fused upsample: {fused_upsample_problem()}")
    height, width = 37, 53  # no multiple of the step or of a tile
    guide, gen = _random_guide(height, width, step)
    samples = torch.rand((looks, guide.sample_height, guide.sample_width, channels), generator=gen) * 5.0
    image = torch.rand((looks, height, width, channels), generator=gen)
    want = image + upsample(samples, guide)
    got = upsample_add(image.clone(), samples, guide)
    assert torch.allclose(got, want, rtol=1e-6, atol=1e-6)
    # a non-contiguous image (a crop, as from_tiles returns for sizes off the tile grid)
    wide = torch.rand((looks, height, width + 5, channels), generator=gen)
    crop = wide[:, :, :width]
    assert torch.allclose(upsample_add(crop, samples, guide), crop + upsample(samples, guide), rtol=1e-6, atol=1e-6)


def test_the_fused_upsample_refuses_what_it_would_read_past():
    from showrender.kernel.fused_upsample import fused_upsample_problem, upsample_add

    if fused_upsample_problem() is not None:
        pytest.skip(f"no fused upsample: {fused_upsample_problem()}")
    guide, _ = _random_guide(16, 24, 2)
    samples = torch.zeros((1, guide.sample_height, guide.sample_width, 3))
    with pytest.raises(ValueError, match="samples are"):
        upsample_add(torch.zeros(1, 16, 24, 3), samples[:, :-1], guide)
    with pytest.raises(ValueError, match="image of"):
        upsample_add(torch.zeros(2, 16, 24, 3), samples, guide)
    guide.index[2, 5] = guide.sample_height * guide.sample_width
    with pytest.raises(ValueError, match="outside"):
        upsample_add(torch.zeros(1, 16, 24, 3), samples, guide)
    guide.index[2, 5] = -1
    with pytest.raises(ValueError, match="outside"):
        upsample_add(torch.zeros(1, 16, 24, 3), samples, guide)


def test_relight_at_half_size_is_the_same_with_and_without_the_fused_upsample(monkeypatch):
    import importlib

    from showrender.kernel import fused_upsample

    relight_module = importlib.import_module("showrender.kernel.relight")  # the package exports relight()

    if fused_upsample.fused_upsample_problem() is not None:
        pytest.skip(f"no fused upsample: {fused_upsample.fused_upsample_problem()}")
    scene, beams = _occluded_floor(), _beam()
    scene.passes = torch.rand((1, *scene.passes.shape[1:]), generator=torch.Generator().manual_seed(2))
    fog = FogParams(torch.tensor([0.05]), torch.tensor([0.045]), torch.tensor([0.3]))
    half = with_fog_samples(scene, 2)
    assert relight_module.fused_upsample_available("cpu")
    fused = relight(half, beams, fog, steps=32)
    monkeypatch.setenv("SHOWRENDER_NO_FUSED_UPSAMPLE", "1")
    assert not relight_module.fused_upsample_available("cpu")
    plain = relight(half, beams, fog, steps=32)
    assert fused.abs().max() > 0
    assert torch.allclose(fused, plain, rtol=1e-6, atol=1e-6)
