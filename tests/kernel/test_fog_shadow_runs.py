"""The fused fog kernel's ray runs (kernel/shadow.py "Ray runs"): where along a camera ray every
point is exactly lit or exactly shadowed by the 2x2 filter, so the march skips the lookup there
and the fog is the same bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from showrender.kernel import fused_fog
from showrender.kernel.relight import relight
from showrender.kernel.shadow import NOTHING_HIT, shadow_lookup

from test_fog_shadow_bounds import _mapped_scene
from test_fused_fog import FOG, _beams, _scene

NONE = torch.tensor([3e38, -3e38] * 3)


@pytest.fixture(scope="module")
def fused():
    problem = fused_fog.fused_fog_problem()
    if problem is not None:
        pytest.skip(f"the fused fog kernel cannot be built here: {problem}")


def _runs_with(monkeypatch, values: torch.Tensor):
    """scene_runs replaced by one whose every block holds ``values`` (6,)."""
    real = fused_fog.scene_runs

    def runs(*args):
        found, start = real(*args)
        return values.repeat(found.numel() // 6).contiguous(), start

    monkeypatch.setattr(fused_fog, "scene_runs", runs)


def test_the_runs_change_no_bit_of_the_fog(fused, monkeypatch):
    """The fog with the real runs, bit for bit the fog with runs that settle nothing; and runs that
    claim every ray lit do change it (the kernel reads them)."""
    scene, beams = _mapped_scene()
    fast = relight(scene, beams, FOG, steps=8, compiled=True)
    with monkeypatch.context() as m:
        _runs_with(m, NONE)
        assert torch.equal(relight(scene, beams, FOG, steps=8, compiled=True), fast)
    with monkeypatch.context() as m:
        _runs_with(m, torch.tensor([0.0, 1e30, 3e38, -3e38, 3e38, -3e38]))  # all lit: the box's shafts vanish
        assert float((relight(scene, beams, FOG, steps=8, compiled=True) - fast).max()) > 0.05 * float(fast.max())
    with monkeypatch.context() as m:
        _runs_with(m, torch.tensor([3e38, -3e38, 0.0, 1e30, 3e38, -3e38]))  # all shadowed: no fog of those lights
        dark = relight(scene, beams, FOG, steps=8, compiled=True)
        assert float(dark.sum()) < 0.9 * float(fast.sum())
    # and the real runs do settle most of this scene's rays
    runs, start = fused_fog.scene_runs(scene, scene.shadow_texels, scene.shadow_offset, scene.shadow_rows, 3)
    blocks = runs.view(-1, 6)
    assert int((start >= 0).sum()) == 2 and blocks.shape[0] == 2 * scene.t_max.shape[0] * fused_fog.run_blocks(256)
    assert fused_fog.run_blocks(256) == 64  # 2 x 2 pixels a block
    assert float((blocks[:, 1] > blocks[:, 0]).float().mean()) > 0.5


@pytest.mark.parametrize("coloured", [False, True])
def test_a_map_that_hits_nothing_marches_as_no_map_bit_for_bit(fused, coloured):
    """Maps of "nothing hit" (every sample lit, weighed by exactly 1.0) give the compiled march of
    the lights without a map bit for bit, grey and coloured gobos and open beams alike."""
    rows = 64
    maps = [torch.full((rows, 2 * rows), NOTHING_HIT).half(), torch.full((rows, 2 * rows), NOTHING_HIT), None]
    mapped, grey, colour = _scene(maps=maps)
    plain, _, _ = _scene()
    mapped.gobos = plain.gobos = colour if coloured else grey
    beams = _beams(plain, True)
    fast = relight(plain, beams, FOG, steps=8, compiled=True)
    assert float(fast.max()) > 0
    assert torch.equal(relight(mapped, beams, FOG, steps=8, compiled=True), fast)


def test_runs_are_made_once_per_fixture_position(fused, monkeypatch):
    scene, beams = _mapped_scene()
    made = []
    real = fused_fog.ray_runs
    monkeypatch.setattr(fused_fog, "ray_runs", lambda *a, **k: made.append(1) or real(*a, **k))
    first = relight(scene, beams, FOG, steps=8, compiled=True)
    assert len(made) == 2  # the two lights with a map
    assert torch.equal(relight(scene, beams, FOG, steps=8, compiled=True), first)
    assert len(made) == 2  # kept: beams change nothing in them
    moved = scene.light_pos.clone()
    moved[0, 0] += 0.5  # another fixture position: its own runs
    from dataclasses import replace
    relight(replace(scene, light_pos=moved), beams, FOG, steps=8, compiled=True)
    assert len(made) == 3


def _boxes_map(light: np.ndarray, rows: int, gen: np.random.Generator) -> np.ndarray:
    """A floor 0.3 to 2 m under ``light``, and three random boxes around it (some above, some below)."""
    from synthetic import ray_box_distance
    from showrender.kernel.shadow import texel_directions

    dirs = texel_directions(rows, 2 * rows).numpy()
    floor = light[2] - gen.uniform(0.3, 2.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (floor - light[2]) / dirs[..., 2]
    dist = np.where(np.isfinite(t) & (t > 0), t, NOTHING_HIT)
    for _ in range(3):
        centre = light + gen.uniform(-1.5, 1.5, 3)
        half = gen.uniform(0.05, 0.5, 3)
        dist = np.minimum(dist, ray_box_distance(light, dirs, centre - half, centre + half))
    return dist.astype(np.float32)


def _rays(light: np.ndarray, camera: np.ndarray, gen: np.random.Generator, kind: str) -> np.ndarray:
    """(256, 3) unit rays from ``camera``, a 16 x 16 tile of them around one aim: past the light's
    poles (straight over or under it), across the longitude seam (on its -X side), close by, or anywhere."""
    aim = {
        "pole": light + np.array([0.0, 0.0, gen.choice([-1.0, 1.0]) * gen.uniform(0.05, 1.0)]),
        "seam": light + np.array([-gen.uniform(0.05, 1.0), 0.0, gen.uniform(-0.5, 0.5)]),
        "close": light + gen.normal(0.0, 0.03, 3),
        "anywhere": light + gen.normal(0.0, 1.0, 3),
    }[kind]
    axis = aim - camera
    axis /= np.linalg.norm(axis)
    side = np.cross(axis, [0.3, 0.5, 0.8])
    side /= np.linalg.norm(side)
    up = np.cross(side, axis)
    spread = gen.uniform(1e-4, 0.02)  # radians a pixel
    j, i = np.mgrid[0:16, 0:16] - 7.5
    rays = axis + spread * (i[..., None] * side + j[..., None] * up)
    return (rays / np.linalg.norm(rays, axis=-1, keepdims=True)).reshape(256, 3)


@pytest.mark.parametrize("rows, storage", [(16, torch.float16), (64, torch.float32), (256, torch.float16)])
def test_every_point_of_a_run_is_what_the_filter_says(fused, rows, storage):
    """On random maps (a floor and boxes, float16 and float32), for tiles of rays past the poles,
    across the longitude seam, close to the light and anywhere: every point of a lit run gets
    exactly 1.0 from shadow_lookup, the torch reference of the filter, and every point of a
    shadowed run exactly 0.0 (the run ends, and points in between, at random)."""
    gen = np.random.default_rng(rows)
    checked = {1.0: 0, 0.0: 0}
    for case in range(24):
        light = gen.uniform(-2, 2, 3) + np.array([0.0, 0.0, 4.0])
        camera = light + gen.normal(0.0, 3.0, 3)
        distances = torch.from_numpy(_boxes_map(light, rows, gen)).to(storage)
        kind = ("pole", "seam", "close", "anywhere")[case % 4]
        view = torch.from_numpy(_rays(light, camera, gen, kind)).float()[None]
        t_max = torch.from_numpy(gen.uniform(1.0, 12.0, (1, 256))).float()
        light_t, camera_t = torch.from_numpy(light).float(), torch.from_numpy(camera).float()
        runs = fused_fog.ray_runs(distances, light_t, camera_t, view, t_max)
        assert runs.shape == (1, 64, 6)
        pixel = torch.arange(256)
        block = (pixel // 16 // 2) * 8 + (pixel % 16) // 2  # 2 x 2 pixels a block
        for first, want in ((0, 1.0), (2, 0.0), (4, 1.0)):
            lo, hi = runs[0, block, first], runs[0, block, first + 1]
            real = hi >= lo
            if not bool(real.any()):
                continue
            u = torch.rand((256, 64), generator=torch.Generator().manual_seed(case))
            u[:, 0], u[:, 1] = 0.0, 1.0  # the run's ends themselves
            s = (lo[:, None] + u * (hi - lo)[:, None])[real]
            # the march's float32 sample: (camera - light) + s * view
            w = (camera_t - light_t)[None, None] + s[..., None] * view[0, real][:, None, :]
            flat = distances.reshape(-1)
            got = shadow_lookup(flat, torch.zeros(1, dtype=torch.long), torch.tensor([rows]),
                                w[..., 0], w[..., 1], w[..., 2], w.norm(dim=-1))
            wrong = got != want
            assert not bool(wrong.any()), (
                f"{kind} rays, map {rows} rows: {int(wrong.sum())} points of a run "
                f"{'lit' if want else 'shadowed'} get {got[wrong][:4].tolist()} from the filter")
            checked[want] += s.numel()
    # the runs are not empty: they settle points on both sides
    assert checked[1.0] > 10_000 and checked[0.0] > 1_000, checked


def test_runs_of_a_map_that_hits_nothing_take_the_whole_ray(fused):
    distances = torch.full((32, 64), math.inf, dtype=torch.float16)
    view = torch.nn.functional.normalize(torch.randn(2, 256, 3, generator=torch.Generator().manual_seed(1)), dim=-1)
    t_max = torch.full((2, 256), 20.0)
    t_max[1, :7] = 0.0  # padding pixels: no ray
    runs = fused_fog.ray_runs(distances, torch.tensor([0.0, 0.0, 5.0]), torch.tensor([1.0, -6.0, 3.0]), view, t_max)
    assert torch.all(runs[..., 0] == 0) and torch.all(runs[..., 1] >= 20.0)
    assert torch.all(runs[..., 3] < runs[..., 2])  # nothing shadowed


def test_bad_rays_are_refused(fused):
    distances = torch.ones((16, 32))
    with pytest.raises(ValueError, match="rays"):
        fused_fog.ray_runs(distances, torch.zeros(3), torch.ones(3), torch.ones((2, 256, 2)), torch.ones((2, 256)))
    with pytest.raises(ValueError, match="tile"):
        fused_fog.ray_runs(distances, torch.zeros(3), torch.ones(3), torch.ones((2, 256, 3)), torch.ones((2, 256)),
                           tiles=torch.tensor([2]))
