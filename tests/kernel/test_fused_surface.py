"""The fused C++ surface kernel against the torch code, its reference (``relight._shade_surface``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

import showrender
from showrender.kernel.beam import beam_frame
from showrender.kernel.camera import camera_rays
from showrender.kernel.fused_surface import cpu_tag, fused_surface, fused_surface_problem
from showrender.kernel.relight import (BeamParams, FogParams, _flat_beams, fused_surface_available, make_scene,
                                       relight, surface_items)

ROOT = Path(__file__).resolve().parents[2]
OFF = "SHOWRENDER_NO_FUSED_SURFACE"


@pytest.fixture(scope="module")
def fused():
    problem = fused_surface_problem()  # builds it once per machine (some seconds)
    if problem is not None:
        pytest.skip(f"the fused surface kernel cannot be built here: {problem}")


def _eager(monkeypatch, fn):
    """``fn()`` with the fused surface kernel turned off: the torch reference."""
    with monkeypatch.context() as m:
        m.setenv(OFF, "1")
        assert not fused_surface_available("cpu")
        return fn()


def _scene(width=70, height=45, pass_dtype=torch.float16, seed=0):
    """A camera over a floor with a pillar (an image size that is no multiple of the tile),
    four fixtures with random passes, a grey and a coloured gobo."""
    cam = torch.tensor([0.0, -6.0, 3.0])
    gen = torch.Generator().manual_seed(seed)
    rays = camera_rays(cam, torch.zeros(3), torch.tensor([0.0, 0.0, 1.0]), 70.0, width, height)
    t_max = torch.where(rays[..., 2] < 0, -cam[2] / rays[..., 2], torch.full((height, width), 40.0)).clamp_max(40.0)
    t_max[:, 20:26] *= 0.5  # a pillar in front
    hit = (rays[..., 2] < 0).float()
    lights = torch.tensor([[0.0, 1.0, 5.0], [-2.0, 0.0, 4.0], [1.5, 2.0, 0.3], [3.0, -1.0, 6.0]])
    passes = (torch.rand((4, height, width, 3), generator=gen) * 5 * hit[..., None]).to(pass_dtype)
    scene = make_scene(cam + t_max[..., None] * rays, hit, passes, lights, torch.full((4,), 1000.0), cam, rays,
                       t_max, None, torch.rand((height, width, 8), generator=gen))
    c = (torch.arange(32) + 0.5) / 32 - 0.5
    rings = ((torch.hypot(c[None], c[:, None]) * 30).sin() > 0).float()
    grey = torch.stack([torch.ones(32, 32), rings, 1 - rings])[..., None]
    colour = torch.stack([torch.ones(32, 32, 3), torch.stack([rings, 1 - rings, 0.5 + 0 * rings], -1),
                          torch.stack([1 - rings, 0.25 + 0 * rings, rings], -1)])
    return scene, grey, colour


def _beams(scene, gobo: bool, looks=3, seed=7):
    """Hard, soft and fully soft (softness 1) edges, narrow to 180 degrees wide, one light
    off in one look and one aimed away from everything seen (no items)."""
    lights = scene.light_pos.shape[0]
    gen = torch.Generator().manual_seed(seed)
    aims = torch.stack([torch.rand(looks, lights, generator=gen) * 4 - 2, torch.rand(looks, lights, generator=gen) * 3,
                        torch.zeros(looks, lights)], -1)
    aims[:, 3] = scene.light_pos[3] + torch.tensor([0.0, 0.0, 1.0])  # straight up: lights nothing
    right, up, fwd = beam_frame(aims - scene.light_pos[None], None, torch.rand(looks, lights, generator=gen) * 360)
    half = torch.deg2rad(torch.tensor([[12.0, 20.0, 30.0, 15.0], [8.0, 25.0, 90.0, 15.0], [40.0, 5.0, 60.0, 15.0]]))
    soft = torch.tensor([[0.0, 0.3, 0.6, 0.2], [0.2, 0.0, 1.0, 0.0], [0.5, 0.1, 0.0, 0.3]])
    isw = torch.where(soft > 0, 1 / (soft * half), torch.zeros_like(half))
    rgb = torch.rand(looks, lights, 3, generator=gen) + 0.2
    rgb[1, 0] = 0.0  # off
    index = torch.randint(0, 3, (looks, lights), generator=gen) if gobo else torch.zeros((looks, lights), dtype=torch.long)
    return BeamParams(rgb, torch.stack([right, up, fwd], 2), half, half.cos(), half.tan(), isw, index)


FOG = FogParams(torch.tensor([0.05, 0.0, 0.12]), torch.tensor([0.045, 0.0, 0.1]), torch.tensor([0.3, 0.0, -0.2]))


def _close(fast, eager):
    """OIIO style: float32 maths in another order (and -ffast-math's acosf) agree to 1e-4;
    a pixel lying exactly on a hard beam edge may flip, so a few may differ by a pixel's value."""
    peak = float(eager.abs().max())
    assert peak > 0
    diff = (fast - eager).abs()
    off = diff > 1e-4 * eager.abs() + 1e-6 * peak
    assert float(off.float().mean()) < 0.001, f"{float(off.float().mean()):.4%} of values differ"
    assert abs(float(fast.sum() / eager.sum()) - 1) < 1e-4


@pytest.mark.parametrize("pass_dtype", [torch.float16, torch.float32], ids=["half passes", "float passes"])
@pytest.mark.parametrize("kind", ["open", "grey gobo", "coloured gobo"])
def test_fused_surface_matches_the_torch_code(fused, monkeypatch, kind, pass_dtype):
    scene, grey, colour = _scene(pass_dtype=pass_dtype)
    if kind != "open":
        scene.gobos = grey if kind == "grey gobo" else colour
    beams = _beams(scene, kind != "open")
    with torch.inference_mode():
        fast = relight(scene, beams)  # straight into the image
        eager = _eager(monkeypatch, lambda: relight(scene, beams))
    _close(fast, eager)
    assert not torch.equal(fast, eager)  # it really is another code path
    # The light aimed at the sky has no items: switching it off changes no bit.
    dark = BeamParams(**{**beams.__dict__, "rgb": beams.rgb.clone()})
    dark.rgb[:, 3] = 0.0
    with torch.inference_mode():
        assert torch.equal(relight(scene, dark), fast)


@pytest.mark.parametrize("kind", ["open", "coloured gobo"])
def test_fused_surface_with_fog_matches_in_tile_order(fused, monkeypatch, kind):
    """With fog the surface term goes to the tiles (the fog adds to them) and is attenuated;
    a look with sigma_t 0 is not; steps 0 is extinction only, written straight to the image."""
    scene, _, colour = _scene(seed=3)
    if kind != "open":
        scene.gobos = colour
    beams = _beams(scene, kind != "open", seed=11)
    with torch.inference_mode():
        for steps in (8, 0):
            fast = relight(scene, beams, FOG, steps=steps)
            eager = _eager(monkeypatch, lambda: relight(scene, beams, FOG, steps=steps))
            _close(fast, eager)
        attenuated = relight(scene, beams, FOG, steps=0)
        clear = relight(scene, beams)
    assert torch.equal(attenuated[1], clear[1])  # sigma_t 0: exactly the unattenuated term
    assert float(attenuated[0].sum()) < 0.9 * float(clear[0].sum())


def test_tile_and_image_order_agree_and_threads_do_not_change_a_bit(fused):
    """Every value is written (tiles no beam reaches are 0), in either order, and a
    (look, tile) sums its lights in one order whatever the thread count."""
    scene, grey, _ = _scene(seed=5)
    scene.gobos = grey
    beams = _beams(scene, True, seed=5)
    flat, items = _flat_beams(beams), surface_items(scene, beams)
    looks, lights = beams.rgb.shape[:2]
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        image = fused_surface(scene, flat, items, looks, lights, None, image_order=True)
        torch.set_num_threads(2)
        tiles = fused_surface(scene, flat, items, looks, lights, None, image_order=False)
        again = fused_surface(scene, flat, items, looks, lights, None, image_order=True)
    finally:
        torch.set_num_threads(threads)
    from showrender.kernel.relight import from_tiles

    assert torch.equal(from_tiles(tiles.reshape(looks, -1, *tiles.shape[1:]), scene.height, scene.width), image)
    assert torch.equal(again, image)
    nothing = fused_surface(scene, flat, items[:0], looks, lights, None, image_order=True)
    assert nothing.shape == image.shape and not nothing.any()


def test_a_wide_open_white_light_is_its_pass_exactly(fused):
    scene, _, _ = _scene(pass_dtype=torch.float16)
    half = torch.full((1, 4), torch.pi)
    beams = BeamParams(torch.ones(1, 4, 3), torch.eye(3).expand(1, 4, 3, 3).clone(), half, half.cos(), half.tan(),
                       torch.zeros(1, 4), torch.zeros((1, 4), dtype=torch.long))
    beams.rgb[0, 1:] = 0.0
    with torch.inference_mode():
        image = relight(scene, beams)[0]
    from showrender.kernel.relight import from_tiles

    expected = from_tiles(scene.passes[0].float(), scene.height, scene.width)
    assert torch.equal(image, expected)


def test_bad_arguments_are_refused_not_read_out_of_bounds(fused):
    scene, _, _ = _scene()
    beams = _beams(scene, False)
    flat, items = _flat_beams(beams), surface_items(scene, beams)
    bad = items.clone()
    bad[0, 2] = scene.hit.shape[0]  # a tile past the last
    with pytest.raises(ValueError, match="items outside"):
        fused_surface(scene, flat, bad, 3, 4, None, image_order=True)
    flat["gobo"] = flat["gobo"] + 5
    with pytest.raises(ValueError, match="gobo index"):
        fused_surface(scene, flat, items, 3, 4, None, image_order=True)


def test_builds_are_named_by_the_cpu_they_were_built_for():
    """-march=native: a build cache shared by machines with other CPUs must not mix builds."""
    zen = "processor\t: 0\nmodel name\t: AMD EPYC\nflags\t\t: fpu sse2 avx2 fma\n\nprocessor\t: 1\n"
    skylake = "processor\t: 0\nmodel name\t: Intel Xeon\nflags\t\t: fpu sse2 avx2 fma avx512f\n"
    assert cpu_tag(zen) == cpu_tag(zen + "model name\t: other\n")  # the first processor only
    assert cpu_tag(zen) != cpu_tag(skylake)
    assert len(cpu_tag()) == 8 and int(cpu_tag(), 16) >= 0


def test_turned_off_by_its_variable_with_a_reason(monkeypatch):
    monkeypatch.setenv(OFF, "1")
    assert fused_surface_problem() == f"{OFF} is set"
    assert not fused_surface_available("cpu")
    assert not fused_surface_available("cuda")


def _looks(folder: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]


@pytest.mark.parametrize("venue_dir", ["venues/demo", "tests/reference/mitsuba/venue"], ids=["demo", "mitsuba"])
def test_real_venues_render_the_same_with_the_fused_kernel(fused, monkeypatch, venue_dir):
    """The demo venue (baked by Mitsuba: 22 fixtures, gobos, fog) and the Mitsuba reference
    room, every look batched, without fog steps so the difference is the surface term."""
    venue = showrender.load_venue(ROOT / venue_dir)
    looks = _looks(ROOT / venue_dir / "looks") if (ROOT / venue_dir / "looks").is_dir() else []
    if not looks:
        looks = [json.loads((ROOT / "tests/reference/mitsuba" / c["look"]).read_text())
                 for c in json.loads((ROOT / "tests/reference/mitsuba/cases.json").read_text())["cases"]]
    fast = showrender.render_looks(venue, looks, fog_steps=0)
    eager = _eager(monkeypatch, lambda: showrender.render_looks(venue, looks, fog_steps=0))
    _close(torch.from_numpy(fast), torch.from_numpy(eager))
    assert np.abs(fast - eager).max() > 0
