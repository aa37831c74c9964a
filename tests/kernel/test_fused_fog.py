"""The fused C++ fog kernel against the torch code, its reference (``fog.march_fog``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from showrender.kernel.beam import beam_frame
from showrender.kernel.camera import camera_rays
from showrender.kernel.fused_fog import fused_fog_problem
from showrender.kernel.relight import BeamParams, FogParams, make_scene, relight, with_fog_samples


@pytest.fixture(scope="module")
def fused():
    problem = fused_fog_problem()  # builds it once per machine (a minute or more)
    if problem is not None:
        pytest.skip(f"the fused fog kernel cannot be built here: {problem}")


def _scene(width=64, height=48, steps=8, seed=0, maps=None):
    """A camera over a floor with a pillar, three fixtures, a grey and a coloured gobo."""
    cam = torch.tensor([0.0, -6.0, 3.0])
    gen = torch.Generator().manual_seed(seed)
    rays = camera_rays(cam, torch.zeros(3), torch.tensor([0.0, 0.0, 1.0]), 70.0, width, height)
    t_max = torch.where(rays[..., 2] < 0, -cam[2] / rays[..., 2], torch.full((height, width), 40.0)).clamp_max(40.0)
    t_max[:, 20:26] *= 0.5  # a pillar in front
    lights = torch.tensor([[0.0, 1.0, 5.0], [-2.0, 0.0, 4.0], [1.5, 2.0, 0.3]])  # the last one low, seen up close
    c = (torch.arange(32) + 0.5) / 32 - 0.5
    rings = ((torch.hypot(c[None], c[:, None]) * 30).sin() > 0).float()
    grey = torch.stack([torch.ones(32, 32), rings])[..., None]
    colour = torch.stack([torch.ones(32, 32, 3), torch.stack([rings, 1 - rings, 0.5 + 0 * rings], -1)])
    scene = make_scene(cam + t_max[..., None] * rays, torch.ones((height, width)), torch.zeros((3, height, width, 3)),
                       lights, torch.tensor([1000.0, 500.0, 200.0]), cam, rays, t_max, None,
                       torch.rand((height, width, steps), generator=gen), maps)
    return scene, grey, colour


def _beams(scene, gobo: bool):
    looks, lights = 2, 3
    gen = torch.Generator().manual_seed(7)
    aims = torch.stack([torch.rand(looks, lights, generator=gen) * 4 - 2, torch.rand(looks, lights, generator=gen) * 3,
                        torch.zeros(looks, lights)], -1)
    right, up, fwd = beam_frame(aims - scene.light_pos[None], None, torch.rand(looks, lights, generator=gen) * 360)
    half = torch.deg2rad(torch.tensor([[12.0, 20.0, 30.0], [8.0, 25.0, 40.0]]))
    soft = torch.tensor([[0.0, 0.3, 0.6], [0.2, 0.0, 1.0]])
    isw = torch.where(soft > 0, 1 / (soft * half), torch.zeros_like(half))
    index = torch.tensor([[1, 0, 1], [0, 1, 1]]) if gobo else torch.zeros((looks, lights), dtype=torch.long)
    return BeamParams(torch.rand(looks, lights, 3, generator=gen) + 0.2, torch.stack([right, up, fwd], 2), half,
                      half.cos(), half.tan(), isw, index)


FOG = FogParams(torch.tensor([0.05, 0.12]), torch.tensor([0.045, 0.1]), torch.tensor([0.3, -0.2]))


def _close(fast, eager):
    """The fast path to the reference, OIIO style: float32 maths in another order (and
    -ffast-math's acosf) may flip a sample lying on a hard beam edge, so a few pixels
    may differ by up to an eighth of a sample's share; all others agree to 1e-3."""
    peak = float(eager.abs().max())
    assert peak > 0
    diff = (fast - eager).abs()
    off = diff > 1e-3 * eager.abs() + 1e-5 * peak
    assert float(off.float().mean()) < 0.002, f"{float(off.float().mean()):.4%} of values differ"
    assert float(diff.max()) < 0.02 * peak, f"worst {float(diff.max()) / peak:.2%} of the peak"
    assert abs(float(fast.sum() / eager.sum()) - 1) < 1e-4


@pytest.mark.parametrize("kind", ["open", "grey gobo", "coloured gobo"])
def test_fused_fog_matches_the_torch_march(fused, kind):
    scene, grey, colour = _scene()
    gobo = kind != "open"
    if gobo:
        scene.gobos = grey if kind == "grey gobo" else colour
    beams = _beams(scene, gobo)
    eager = relight(scene, beams, FOG, steps=8)
    fast = relight(scene, beams, FOG, steps=8, compiled=True)
    _close(fast, eager)
    assert not torch.equal(fast, eager)  # it really is another code path


def test_fused_fog_at_reduced_resolution_and_other_step_counts(fused):
    scene, grey, _ = _scene(steps=13)
    scene.gobos = grey
    beams = _beams(scene, True)
    for steps in (1, 5, 13):
        _close(relight(scene, beams, FOG, steps=steps, compiled=True), relight(scene, beams, FOG, steps=steps))
    half = with_fog_samples(scene, 2)
    _close(relight(half, beams, FOG, steps=8, compiled=True), relight(half, beams, FOG, steps=8))


@pytest.mark.parametrize("storage", [torch.float16, torch.float32])
def test_fused_fog_fetches_the_distance_maps_as_the_torch_march(fused, storage):
    """Two of the three lights with a map (a box under the first; float16 as loaded, read as
    halves by the kernel, or float32); the third has none and fetches nothing."""
    from synthetic import box_distance_map

    lights = [[0.0, 1.0, 5.0], [-2.0, 0.0, 4.0]]
    maps = [torch.from_numpy(box_distance_map(np.array(light), [-0.6, 0.4, 3.0], [0.6, 1.6, 3.3], rows=128))
            .to(storage) for light in lights] + [None]
    plain, grey, _ = _scene()
    scene, _, _ = _scene(maps=maps)
    plain.gobos = scene.gobos = grey
    beams = _beams(scene, True)
    eager = relight(scene, beams, FOG, steps=8)
    assert float((relight(plain, beams, FOG, steps=8) - eager).max()) > 0.05 * float(eager.max()), "no shadow"
    _close(relight(scene, beams, FOG, steps=8, compiled=True), eager)


def test_fused_fog_reads_half_maps_bit_for_bit_as_float32(fused):
    """The kernel widens each float16 texel it reads (no float32 copy of the maps): the same
    pixels as the maps widened beforehand, bit for bit, with maps whose distances straddle
    the fog samples' (random, 0 to 12 m: every texel's value decides) and hold every kind
    of half (zero, subnormals, the largest finite, inf = nothing hit), and from a buffer
    that starts at an odd half (a view), which the kernel may not read in pairs."""
    from synthetic import box_distance_map

    light = np.array([0.0, 1.0, 5.0])
    box = box_distance_map(light, [-0.6, 0.4, 3.0], [0.6, 1.6, 3.3], rows=64, floor=False)  # inf: nothing hit
    special = torch.tensor([0.0, 2.0**-24, 3 * 2.0**-20, 2.0**-14, 0.1, 1.0, 65504.0, float("inf")])
    half = torch.from_numpy(box).half().reshape(-1)
    gen = torch.Generator().manual_seed(3)
    noisy = torch.rand(half.shape, generator=gen) < 0.5
    half[noisy] = (torch.rand(int(noisy.sum()), generator=gen) * 12.0).half()
    half[::97] = special.half().repeat(-(-half[::97].numel() // 8))[: half[::97].numel()]
    half = half.reshape(64, 128)
    scene, grey, _ = _scene(maps=[half, None, half])
    wide, _, _ = _scene(maps=[half.float(), None, half.float()])
    scene.gobos = wide.gobos = grey
    beams = _beams(scene, True)
    fast = relight(scene, beams, FOG, steps=8, compiled=True)
    assert torch.equal(fast, relight(wide, beams, FOG, steps=8, compiled=True))
    _close(fast, relight(wide, beams, FOG, steps=8))  # and the torch code agrees
    buffer = torch.cat([torch.zeros(1, dtype=torch.float16), scene.shadow_texels])[1:]  # starts at an odd half
    assert buffer.data_ptr() % 4
    scene.shadow_texels = buffer
    assert torch.equal(relight(scene, beams, FOG, steps=8, compiled=True), fast)


def test_fused_fog_sum_does_not_depend_on_the_thread_count(fused):
    """Each (look, tile) is summed by one thread in light order: 1 and 2 threads, same bits."""
    scene, grey, _ = _scene()
    scene.gobos = grey
    beams = _beams(scene, True)
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        one = relight(scene, beams, FOG, steps=8, compiled=True)
        torch.set_num_threads(2)
        two = relight(scene, beams, FOG, steps=8, compiled=True)
    finally:
        torch.set_num_threads(before)
    assert torch.equal(one, two)


def test_bad_arguments_are_refused_not_read_out_of_bounds(fused):
    """The kernel reads raw addresses (through ctypes): what it trusts is checked first."""
    from showrender.kernel.fused_fog import fused_fog_add
    from showrender.kernel.relight import _flat_beams, fog_items

    scene, grey, _ = _scene(maps=[torch.full((16, 32), 2.0).half(), None, None])
    scene.gobos = grey
    beams = _beams(scene, True)
    flat, items = _flat_beams(beams), fog_items(scene, beams)
    tiles, size = scene.hit.shape
    out = torch.zeros((2 * tiles, size, 3))
    fused_fog_add(scene, flat, FOG, items, 3, 8, out)  # as given: fine
    assert float(out.sum()) > 0
    bad_tile = items.clone()
    bad_tile[0, 2] = tiles
    with pytest.raises(ValueError, match="items outside"):
        fused_fog_add(scene, flat, FOG, bad_tile, 3, 8, out)
    with pytest.raises(ValueError, match="out must be"):
        fused_fog_add(scene, flat, FOG, items, 3, 8, out[:tiles])
    with pytest.raises(ValueError, match="jitters"):
        fused_fog_add(scene, flat, FOG, items, 3, 9, out)
    scene.shadow_offset = scene.shadow_offset + 2  # the map would end past the buffer
    with pytest.raises(ValueError, match="outside the texel buffer"):
        fused_fog_add(scene, flat, FOG, items, 3, 8, out)


def test_the_build_is_named_by_the_cpu_it_was_built_for(monkeypatch):
    """-march=native: the build's name carries the CPU's tag (as the fused surface kernel's),
    so a build cache shared by machines with other CPUs does not hand one's build to another."""
    import torch.utils.cpp_extension as extension

    from showrender.kernel import fused_fog
    from showrender.kernel.fused_surface import cpu_tag

    names = []

    def fake_load_inline(name, **kwargs):
        names.append(name)
        raise RuntimeError("not built in this test")

    monkeypatch.setattr(extension, "load_inline", fake_load_inline)
    monkeypatch.setattr(fused_fog, "_MODULE", None)
    monkeypatch.setattr(fused_fog, "_PROBLEM", None)
    monkeypatch.delenv("SHOWRENDER_NO_FUSED_FOG", raising=False)
    assert fused_fog.fused_fog_problem() == "RuntimeError: not built in this test"
    assert len(names) == 1 and names[0].startswith(f"showrender_fused_fog_{cpu_tag()}_")
    # and the sources' digest: another version of the kernel never shares the build folder
    monkeypatch.setattr(fused_fog, "_PROBLEM", None)
    monkeypatch.setattr(fused_fog, "_KERNEL", fused_fog._KERNEL + "\n// another version\n")
    fused_fog.fused_fog_problem()
    assert names[1].startswith(f"showrender_fused_fog_{cpu_tag()}_") and names[1] != names[0]


def test_without_the_kernel_the_compiled_path_is_the_torch_code(monkeypatch):
    """SHOWRENDER_NO_FUSED_FOG (or a failed build) falls back to the torch march, same pixels."""
    monkeypatch.setenv("SHOWRENDER_NO_FUSED_FOG", "1")
    assert fused_fog_problem() == "SHOWRENDER_NO_FUSED_FOG is set"
    from showrender.kernel.relight import fused_fog_available

    assert not fused_fog_available("cpu")
