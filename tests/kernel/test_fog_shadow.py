"""Shadows inside beams: the fog march shadowed by each fixture position's distance map.

Analytic first: one box between a fixture and the fog below it, its distance map
made exactly by ray/box intersection over the map's texel directions; the shaft
it cuts must have the box's projected shape, sample by sample and integrated
along camera rays, against a quadrature that knows the box. Then: a map that
hits nothing changes nothing, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import showrender
from showrender.formats.exr import write_exr
from showrender.kernel import fog as fog_module
from showrender.kernel.beam import beam_frame
from showrender.kernel.relight import BeamParams, FogParams, make_scene, relight
from showrender.kernel.shadow import NOTHING_HIT, shadow_lookup
from synthetic import box_distance_map, make_floor_venue, ray_box_distance

LIGHT = np.array([0.0, 0.0, 5.0])
BOX_LO, BOX_HI = np.array([-0.3, -0.25, 3.4]), np.array([0.7, 0.25, 3.6])  # off-centre, longer in x
ROWS = 512  # map height: 0.35 degree texels
CAMERA = np.array([-7.0, -1.0, 1.6])
SIGMA_T, ALBEDO, G = 0.06, 0.9, 0.3
HALF = math.radians(35.0)
SOFT = 0.2


def _map(rows=ROWS):
    return torch.from_numpy(box_distance_map(LIGHT, BOX_LO, BOX_HI, rows))


def _lookup(texels, rows, points):
    w = torch.as_tensor(points - LIGHT, dtype=torch.float32)
    dist = w.norm(dim=-1)
    shape = dist.shape
    return shadow_lookup(texels.reshape(-1), torch.zeros(shape, dtype=torch.long),
                         torch.full(shape, rows), w[..., 0].contiguous(), w[..., 1].contiguous(),
                         w[..., 2].contiguous(), dist)


def _box_sees(points):
    """(...) 1 where the segment light -> point misses the box (exact), else 0."""
    rel = points - LIGHT
    d = np.linalg.norm(rel, axis=-1)
    return (ray_box_distance(LIGHT, rel / d[..., None], BOX_LO, BOX_HI) >= d).astype(float)


def test_shadow_of_the_box_on_a_plane_has_its_projected_shape():
    """Every sample on a plane under the box is exactly lit (1) or shadowed (0) by the
    box's projection, except within the filter's reach (one texel) of the edge."""
    xs = np.linspace(-2.5, 2.5, 201)
    grid = np.stack(np.meshgrid(xs, xs, indexing="xy"), -1)
    for z in (0.5, 2.0, 3.0):
        points = np.concatenate([grid, np.full(grid.shape[:2] + (1,), z)], -1)
        exact = _box_sees(points)
        ours = _lookup(_map(), ROWS, points).double().numpy()
        # Far from the edge: the box's visibility is the same all round a circle of
        # 1.5 texels about the point's direction (the projection is convex).
        far = _same_all_round(points, exact, 1.5 * math.pi / ROWS)
        assert far.sum() > 0.8 * far.size
        assert np.array_equal(ours[far], exact[far]), f"z={z}: {(ours[far] != exact[far]).sum()} samples wrong"
        assert exact.min() == 0 and exact.max() == 1  # the plane holds both shadow and light
        # Near the edge the filter blends: values within [0, 1] and the shadow's area is kept.
        assert ours.min() >= 0 and ours.max() <= 1
        assert abs(ours.mean() - exact.mean()) < 0.01


def _same_all_round(points, exact, angle, count=24):
    """(...) True where the exact visibility of directions ``angle`` radians around each
    point's direction (at its distance from the light) all equal its own."""
    rel = points - LIGHT
    dist = np.linalg.norm(rel, axis=-1, keepdims=True)
    d = rel / dist
    u = np.cross(d, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = np.cross(d, u)
    same = np.ones(exact.shape, bool)
    for a in np.linspace(0, 2 * math.pi, count, endpoint=False):
        around = d + math.tan(angle) * (math.cos(a) * u + math.sin(a) * v)
        around /= np.linalg.norm(around, axis=-1, keepdims=True)
        same &= _box_sees(LIGHT + around * dist) == exact
    return same


def test_longitude_wraps_and_latitude_clamps():
    """Directions at the map's left/right seam and at the poles read the texels beside them."""
    rows = 8
    texels = torch.full((rows, 2 * rows), float("inf"))
    texels[:, 0] = 1.0  # a wall in the first column only (longitude just above -pi)
    seam = np.array([[-10.0, -1e-4, 0.0], [-10.0, 1e-4, 0.0]])  # either side of phi = +-pi
    lit = _lookup(texels, rows, seam + LIGHT)
    # Both sides of the seam lie half a texel's width from the first column's centre:
    # half shadowed each, the second only through the wrap.
    assert torch.allclose(lit, torch.tensor([0.5, 0.5]), atol=1e-3)
    texels = torch.full((rows, 2 * rows), float("inf"))
    texels[0] = 1.0  # the top row sees a ceiling
    pole = _lookup(texels, rows, np.array([[0.0, 0.0, 10.0], [0.0, 0.0, -10.0]]) + LIGHT)
    assert pole.tolist() == [0.0, 1.0]


def test_bias_keeps_a_surface_lit_and_puts_what_is_behind_it_in_shadow():
    rows = 16
    texels = torch.full((rows, 2 * rows), 4.0)
    direction = np.array([0.3, 0.4, -0.5])
    direction /= np.linalg.norm(direction)
    at = [_lookup(texels, rows, (LIGHT + d * direction)[None]).item() for d in (3.0, 4.0, 4.05, 4.2)]
    assert at == [1.0, 1.0, 1.0, 0.0]


def _ray_scene(maps):
    """A one-row image of camera rays from CAMERA through points under the box, escaping at 12 m;
    zero passes (so the render is the fog term alone)."""
    ys = np.linspace(-2.0, 2.0, 41)
    targets = np.array([[0.0, y, z] for z in (2.0, 2.8) for y in ys])
    rays = targets - CAMERA
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    width = rays.shape[0]
    t_max = np.full(width, 12.0)
    f = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    scene = make_scene(torch.zeros(1, width, 3), torch.zeros(1, width), torch.zeros(1, 1, width, 3),
                       f(LIGHT[None]), f([1.0]), f(CAMERA), f(rays[None]), f(t_max[None]),
                       jitter=f(np.random.default_rng(3).random((1, width, 64))), shadow_maps=maps)
    return scene, rays, t_max


def _beam():
    axis = torch.tensor([[[0.0, 0.0, -1.0]]], dtype=torch.float64)
    right, up, fwd = beam_frame(axis, None, torch.zeros(1, 1, dtype=torch.float64))
    half = torch.tensor([[HALF]])
    return BeamParams(torch.ones(1, 1, 3), torch.stack([right, up, fwd], 2).float(), half, torch.cos(half),
                      torch.tan(half), 1.0 / (SOFT * half), torch.zeros(1, 1, dtype=torch.long))


def _reference(rays, t_max, shadowed, samples=20000):
    """Midpoint quadrature of FORMATS.md single scattering, the box's shadow exact."""
    out = np.zeros(len(rays))
    for i, (d, tm) in enumerate(zip(rays, t_max)):
        t = (np.arange(samples) + 0.5) * (tm / samples)
        x = CAMERA + t[:, None] * d
        w = x - LIGHT
        r = np.linalg.norm(w, axis=-1)
        angle = np.arccos(np.clip(-w[:, 2] / r, -1, 1))
        mask = np.clip((HALF - angle) / (SOFT * HALF), 0, 1)
        cos = (w / r[:, None]) @ -d
        phase = (1 - G * G) / (4 * math.pi * (1 + G * G - 2 * G * cos) ** 1.5)
        vis = _box_sees(x) if shadowed else 1.0
        f = ALBEDO * SIGMA_T * phase * mask * vis * np.exp(-SIGMA_T * (r + t)) / r**2
        out[i] = f.sum() * (tm / samples)
    return out


def test_shaft_along_camera_rays_matches_a_quadrature_that_knows_the_box():
    scene, rays, t_max = _ray_scene([_map().half()])
    fog = FogParams(torch.tensor([SIGMA_T]), torch.tensor([SIGMA_T * ALBEDO]), torch.tensor([G]))
    ours = relight(scene, _beam(), fog, steps=64)[0, 0, :, 0].double().numpy()
    exact = _reference(rays, t_max, shadowed=True)
    open_ = _reference(rays, t_max, shadowed=False)
    inside = open_ > 0.05 * open_.max()  # rays that cross the beam
    shadow_part = (open_ - exact)[inside] / open_[inside]  # the fraction of each ray's fog the box takes away
    assert shadow_part.max() > 0.4 and (shadow_part == 0).sum() > 20  # rays through the shaft and beside it
    ours_part = (open_ - ours)[inside] / open_[inside]
    # 64 jittered steps against 20,000: the step noise is about 1 % of the open fog.
    assert np.abs(ours_part - shadow_part).max() < 0.025, np.abs(ours_part - shadow_part).max()
    assert np.abs(ours - exact).max() < 0.02 * open_.max()
    # And the unshadowed march (no map) is what the box is measured against: it misses by the shaft.
    plain, _, _ = _ray_scene(None)
    unshadowed = relight(plain, _beam(), fog, steps=64)[0, 0, :, 0].double().numpy()
    assert np.abs(unshadowed - exact).max() > 0.15 * open_.max()


def _fog_looks():
    return [{"fog": {"density": 0.08, "albedo": 0.9, "anisotropy": 0.3},
             "lights": {"L1": {"aim": [0.5, 0, 0], "field_angle_deg": 40, "softness": 0.3},
                        "L2": {"aim": [0, 0.5, 0], "field_angle_deg": 30, "gobo": "ring"}}}]


def _shadow_venue(tmp_path, maps: dict[str, np.ndarray], half=False):
    c = (np.arange(64) + 0.5) / 64 - 0.5
    ring = ((np.hypot(c[None], c[:, None]) < 0.4) & (np.hypot(c[None], c[:, None]) > 0.2)).astype(np.float32)
    root = make_floor_venue(tmp_path / "v", gobos={"ring": ring[..., None].repeat(3, 2)})
    import json

    doc = json.loads((root / "venue.json").read_text())
    for light in doc["lights"]:
        if light["id"] in maps:
            write_exr(root / "lights" / f"{light['id']}_shadow.exr", maps[light["id"]][..., None],
                      channels="Z", half=half)
            light["shadow"] = f"lights/{light['id']}_shadow.exr"
    (root / "venue.json").write_text(json.dumps(doc))
    return showrender.load_venue(root)


def test_a_map_that_hits_nothing_changes_nothing_bit_for_bit(tmp_path, monkeypatch):
    plain = showrender.render_looks(_shadow_venue(tmp_path / "a", {}), _fog_looks())
    calls = []
    real = fog_module.shadow_lookup
    monkeypatch.setattr(fog_module, "shadow_lookup", lambda *a, **k: calls.append(1) or real(*a, **k))
    # 1e30 ("nothing hit", FORMATS.md) in one light's map, +inf in the other's.
    nothing = {"L1": np.full((32, 64), NOTHING_HIT, np.float32), "L2": np.full((16, 32), np.inf, np.float32)}
    shadowed = showrender.render_looks(_shadow_venue(tmp_path / "b", nothing), _fog_looks())
    assert calls, "the maps were not fetched"
    assert torch.equal(torch.from_numpy(shadowed), torch.from_numpy(plain))
    # The same maps read as half floats (inf) and one light mapped, the other not.
    half = showrender.render_looks(_shadow_venue(tmp_path / "c", {"L2": nothing["L2"]}, half=True), _fog_looks())
    assert torch.equal(torch.from_numpy(half), torch.from_numpy(plain))


def test_a_map_that_hits_everything_near_takes_that_light_out_of_the_fog(tmp_path):
    """A wall 0.2 m around L1 in every direction: L1 lights no fog, while its surface term
    (the pass carries surface shadows) and L2 are untouched."""
    look = _fog_looks()[0]
    venue = _shadow_venue(tmp_path / "a", {"L1": np.full((32, 64), 0.2, np.float32)})
    plain = _shadow_venue(tmp_path / "b", {})

    def only(v, lid, albedo=0.9):
        return showrender.render_looks(v, [{"fog": {**look["fog"], "albedo": albedo},
                                            "lights": {lid: look["lights"][lid]}}])[0]

    no_scatter = only(plain, "L1", albedo=0.0)  # the same extinction, no in-scattering
    assert float((only(plain, "L1") - no_scatter).max()) > 0.01 * float(no_scatter.max())
    assert np.array_equal(only(venue, "L1"), no_scatter)
    assert np.array_equal(only(venue, "L2"), only(plain, "L2"))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_shadowed_fog_on_cuda_matches_cpu():
    scene, _, _ = _ray_scene([_map().half()])
    fog = FogParams(torch.tensor([SIGMA_T]), torch.tensor([SIGMA_T * ALBEDO]), torch.tensor([G]))
    cpu = relight(scene, _beam(), fog, steps=64)
    to = lambda x: x.cuda() if isinstance(x, torch.Tensor) else x  # noqa: E731
    from dataclasses import fields, replace

    on_gpu = replace(scene, **{f.name: to(getattr(scene, f.name)) for f in fields(scene)})
    beams = _beam()
    beams = replace(beams, **{f.name: to(getattr(beams, f.name)) for f in fields(beams)})
    gpu = relight(on_gpu, beams, FogParams(*(to(x) for x in (fog.sigma_t, fog.sigma_s, fog.anisotropy))), steps=64)
    np.testing.assert_allclose(gpu.cpu().numpy(), cpu.numpy(), rtol=1e-3, atol=1e-7)


@pytest.mark.slow
def test_compiled_shadowed_march_matches_eager():
    pytest.importorskip("torch._inductor")
    from showrender.kernel.relight import compiled_march_problem

    assert compiled_march_problem(16, shadows=True) is None
    scene, _, _ = _ray_scene([_map().half()])
    fog = FogParams(torch.tensor([SIGMA_T]), torch.tensor([SIGMA_T * ALBEDO]), torch.tensor([G]))
    eager = relight(scene, _beam(), fog, steps=16)
    compiled = relight(scene, _beam(), fog, steps=16, compiled=True)
    assert float(eager.max()) > 0
    np.testing.assert_allclose(compiled.numpy(), eager.numpy(), rtol=1e-3, atol=1e-7)
