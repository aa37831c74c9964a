"""The contribution cache gives the uncached render's pixels and recomputes only what changes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from image_compare import assert_images_close
from showrender.model.look import Fog, LightState, Look
from showrender.pipeline.cache import ContributionCache, ContributionStore
from showrender.pipeline.render import load_venue, render_looks
from synthetic import make_floor_venue


@pytest.fixture
def venue(tmp_path):
    c = (np.arange(32) + 0.5) / 32 - 0.5
    rings = np.repeat((np.sin(np.hypot(c[None], c[:, None]) * 40) > 0).astype(np.float32)[..., None], 3, axis=2)
    return load_venue(make_floor_venue(tmp_path / "v", 40, 30, gobos={"rings": rings},
                                       lights=[("L1", (0, 0, 5)), ("L2", (-2, 1, 4)), ("L3", (2, -1, 4))]))


def sequence(n=12):
    looks = []
    for i in range(n):
        looks.append(Look(name=f"f{i}", fog=Fog(0.05, 0.9, 0.2), lights={
            "L1": LightState(intensity=i / (n - 1), color=(1, 0.5, 0.2), aim=(0, 0, 0), field_angle_deg=30),  # fade
            "L2": LightState(intensity=2.0, aim=(-1 + 0.2 * i, 0, 0), field_angle_deg=25, gobo="rings"),      # move
            "L3": LightState(intensity=0.0 if i < 4 else 1.5, aim=(1, 0, 0), softness=0.3),                  # snap on
        }))
    return looks


@pytest.mark.parametrize("dtype", [torch.float32, torch.float16])
def test_cached_equals_uncached(venue, dtype):
    looks = sequence()
    cache = ContributionCache(venue, torch.device("cpu"), steps=4, fog=looks[0].fog, dtype=dtype, max_pending=5)
    cached = cache.render(looks)
    reference = render_looks(venue, looks, fog_steps=4)
    for got, want in zip(cached, reference):
        assert_images_close(got, want, dtype)   # to the rounding of the cache's dtype
    # L1 fades (one render), L2 moves every frame (12), L3 comes on once (1)
    assert cache.light_frames == 1 + 12 + 1


def test_unchanged_frames_cost_no_kernel_call(venue):
    look = sequence()[5]
    cache = ContributionCache(venue, torch.device("cpu"), steps=4, fog=look.fog)
    images = cache.render([look] * 6)
    assert cache.light_frames == 3
    assert all(np.array_equal(images[0], im) for im in images[1:])


def test_memory_is_stated_and_bounded(venue):
    cache = ContributionCache(venue, torch.device("cpu"), steps=0, dtype=torch.float16)
    look = sequence()[5]  # all three lit: three contributions and the base of a still span
    held = [cache.bytes_held for _ in cache.iter_render([look] * 3)]
    assert held == [3 * 3 * 40 * 30 * 2 + 3 * 40 * 30 * 4] * 3


def _fades(n=40):
    """L1 fades over frames 0-11, L2 moves over frames 15-17, L3 comes on and fades over 29-39."""
    looks = []
    for i in range(n):
        a = min(1.0, i / 11)
        b = min(1.0, max(0.0, (i - 28) / 11))
        aim = -1 + 0.1 * min(max(i - 14, 0), 3)
        looks.append(Look(name=f"f{i}", fog=Fog(0.05, 0.9, 0.2), lights={
            "L1": LightState(intensity=0.2 + a, color=(1, 0.5, 0.2), aim=(0, 0, 0), field_angle_deg=30),
            "L2": LightState(intensity=2.0, aim=(aim, 0, 0), field_angle_deg=25, gobo="rings"),
            "L3": LightState(intensity=1.5 * b, color=(0.2, 0.4, 1.0), aim=(1, 0, 0), softness=0.3),
        }))
    return looks


def test_spans_sum_the_fixed_fixtures_once_and_give_the_uncached_pixels(venue):
    looks = _fades()
    cache = ContributionCache(venue, torch.device("cpu"), steps=4, fog=looks[0].fog)
    states = [dict(cache._states(look)) for look in looks]
    # L1's fade over L2 as the base, up to L2's move (L1's last 3 frames still composited: a new
    # base would cost more); L2's move over L1, up to L3 coming on; L3's fade over L1 and L2
    assert cache._span(states, 0) == (15, [1], [0])
    assert cache._span(states, 15) == (29, [0], [1])
    assert cache._span(states, 29) == (40, [0, 1], [2])
    for got, want in zip(cache.render(looks), render_looks(venue, looks, fog_steps=4)):
        assert_images_close(got, want, torch.float32)
    assert cache.light_frames == 1 + 4 + 1  # L1 once, L2 at its 4 aims, L3 once lit
    # contributions read: each span's base (1, 1, 2) and its changing fixture every frame
    # (15 + 14 + 11 frames), against 92 to sum every lit fixture every frame
    assert cache.updates == (1 + 15) + (1 + 14) + (2 + 11)


def _prism_look(facets=3, rotation=20.0, intensity=3.0, fog=Fog(0.05, 0.9, 0.2)):
    return Look(name="prism", fog=fog, lights={"L1": LightState(
        intensity=intensity, aim=(0, 0, 0), field_angle_deg=12, gobo="rings", prism_facets=facets,
        prism_spread_deg=12.0, prism_rotation_deg=rotation)})


def test_a_prism_is_the_sum_of_its_tilted_facets(venue):
    """L1 hangs at (0, 0, 5) pointing straight down: its beam's up is +Y and right +X, so
    facet k leans 12 degrees towards cos(a) up + sin(a) right, a = 20 + 120 k degrees."""
    import math

    got = render_looks(venue, [_prism_look()], fog_steps=4)[0]
    want = np.zeros_like(got)
    s = math.radians(12.0)
    for k in range(3):
        a = math.radians(20.0 + 120.0 * k)
        axis = (math.sin(s) * math.sin(a), math.sin(s) * math.cos(a), -math.cos(s))
        want += render_looks(venue, [Look(name="facet", fog=Fog(0.05, 0.9, 0.2), lights={"L1": LightState(
            intensity=1.0, direction=axis, field_angle_deg=12, gobo="rings")})], fog_steps=4)[0]
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-6 * want.max())
    plain = render_looks(venue, [_prism_look(facets=0, fog=None)])[0]
    split = render_looks(venue, [_prism_look(fog=None)])[0]
    assert not np.allclose(plain, split)


def test_cached_prism_equals_uncached_as_it_turns_and_goes_out(venue):
    looks = [_prism_look(facets=0)] + [_prism_look(rotation=10.0 * i) for i in range(4)] + [_prism_look(facets=5)]
    cache = ContributionCache(venue, torch.device("cpu"), steps=4, fog=looks[0].fog, max_pending=3)
    for got, want in zip(cache.render(looks), render_looks(venue, looks, fog_steps=4)):
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6 * float(np.abs(want).max()))


def test_cached_fog_at_half_size_equals_uncached(venue):
    """render.fog_scale reaches the per-fixture cache: its pixels are render_looks' at that scale."""
    looks = sequence(6)
    cache = ContributionCache(venue, torch.device("cpu"), steps=4, fog=looks[0].fog, fog_step=2)
    reference = render_looks(venue, looks, fog_steps=4, fog_scale=0.5)
    full = render_looks(venue, looks, fog_steps=4)
    for got, want, exact in zip(cache.render(looks), reference, full):
        assert_images_close(got, want, torch.float32)
        assert not np.allclose(got, exact, rtol=1e-5, atol=1e-6)  # the fog was marched at half size


def test_a_store_hands_the_next_unit_what_the_last_one_ended_with_bit_for_bit(venue):
    looks = _fades()
    first, second = looks[:20], looks[20:]
    store = ContributionStore()
    frames = ContributionCache(venue, torch.device("cpu"), steps=4, fog=looks[0].fog, store=store).iter_render(first)
    for _ in first:  # as the renderer takes them (zip with its frames): the iterator is never run dry
        next(frames)
    assert sorted(store.units) == [0, 1]  # L3 is still off at frame 19: nothing of it to keep
    warm = ContributionCache(venue, torch.device("cpu"), steps=4, fog=looks[0].fog, store=store)
    cold = ContributionCache(venue, torch.device("cpu"), steps=4, fog=looks[0].fog)
    for got, want in zip(warm.render(second), cold.render(second)):
        assert np.array_equal(got, want)  # the same pixels as a cold start, in whichever order units run
    assert (warm.light_frames, cold.light_frames, store.hits) == (1, 3, 2)  # L1 and L2 from the store
    assert sorted(store.units) == [0, 1, 2]
    ContributionCache(venue, torch.device("cpu"), steps=2, fog=looks[0].fog, store=store)
    assert store.units == {}  # other settings: nothing kept is theirs
