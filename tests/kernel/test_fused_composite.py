"""The cache's one-pass composite: base + sum_k rgb_k * unit_k, as the torch code adds it."""

from __future__ import annotations

import pytest
import torch

from showrender.kernel import fused_composite
from showrender.kernel.fused_composite import composite, fused_composite_problem

pytestmark = pytest.mark.skipif(fused_composite_problem() is not None, reason=f"no fused composite: {fused_composite_problem()}")


@pytest.mark.parametrize("shape,count,dtype,with_base", [((37, 53, 3), 5, torch.float32, True),
                                                         ((8, 1024, 3), 3, torch.float32, False),
                                                         ((30, 41, 3), 4, torch.float16, True),
                                                         ((5, 3), 0, torch.float32, True)])
def test_the_fused_composite_adds_what_the_torch_code_adds(shape, count, dtype, with_base, monkeypatch):
    gen = torch.Generator().manual_seed(7)
    units = [(torch.rand(shape, generator=gen) * 3).to(dtype) for _ in range(count)]
    rgb = [tuple(float(c) for c in torch.rand(3, generator=gen) * 2) for _ in range(count)]
    base = torch.rand(shape, generator=gen) if with_base else None
    got = composite(units, rgb, base)
    want = base.clone() if with_base else torch.zeros(shape)
    for u, w in zip(units, rgb):
        want += u.float() * torch.tensor(w)
    assert got.dtype == torch.float32 and got.shape == shape
    assert torch.allclose(got, want, rtol=1e-6, atol=1e-6)
    monkeypatch.setenv("SHOWRENDER_NO_FUSED_COMPOSITE", "1")  # the torch fallback: the same sum
    assert torch.allclose(composite(units, rgb, base), got, rtol=1e-6, atol=1e-6)
    if base is not None:
        assert composite([], [], base).data_ptr() != base.data_ptr()  # a new image, never the base


def test_no_unit_is_black_and_bad_inputs_are_refused():
    assert torch.equal(composite([], [], None, (4, 6, 3)), torch.zeros(4, 6, 3))
    a = torch.ones(4, 6, 3)
    with pytest.raises(ValueError, match="units and"):
        composite([a], [], None)
    with pytest.raises(ValueError, match="units of"):
        composite([a, torch.ones(4, 5, 3)], [(1, 1, 1)] * 2)
    with pytest.raises(ValueError, match="one dtype"):
        composite([a, a.half()], [(1, 1, 1)] * 2)
    with pytest.raises(ValueError, match="float32 base"):
        composite([a], [(1, 1, 1)], a.half())
    assert fused_composite._build() is not None


def test_half_out_is_the_float32_sum_clamped_and_rounded_as_to_half_makes_it(monkeypatch):
    from showrender.formats.exr import to_half

    gen = torch.Generator().manual_seed(9)
    units = [torch.randn((33, 47, 3), generator=gen) * 3e4 for _ in range(3)]  # past the half range
    units.append(torch.randn((33, 47, 3), generator=gen) * 1e-6)  # half's subnormals
    units[0][0, 0, 0] = float("nan")
    rgb = [(1.0, 0.5, 2.0), (0.25, 1.0, 1.0), (0.0, 0.0, 3.0), (1.0, 1.0, 1.0)]
    for parts in (units, units[3:]):
        full = composite(parts, rgb[-len(parts):])
        got = composite(parts, rgb[-len(parts):], half=True)
        assert got.dtype == torch.float16
        assert torch.equal(got.view(torch.int16), to_half(full).view(torch.int16))  # bit for bit, NaN too
    fused = composite(units, rgb, half=True)
    monkeypatch.setenv("SHOWRENDER_NO_FUSED_COMPOSITE", "1")
    fallback = composite(units, rgb, half=True)
    assert fallback.dtype == torch.float16 and torch.equal(fallback.isnan(), fused.isnan())
    assert torch.allclose(fallback.float().nan_to_num(), fused.float().nan_to_num(), rtol=1e-3, atol=0)


@pytest.mark.parametrize("shape,dtype", [((37, 53, 3), torch.float32), ((48, 1280, 3), torch.float16)])
def test_runs_of_dark_pixels_are_skipped_with_the_same_sum(shape, dtype):
    from showrender.kernel.fused_composite import segment_mask

    gen = torch.Generator().manual_seed(11)
    units = []
    for k in range(4):  # a beam's patch each, the rest exact zeros; one unit all dark
        u = torch.zeros(shape)
        if k < 3:
            u[3 * k: 3 * k + 9, 5 + 7 * k: 31 + 9 * k] = torch.rand((9, 26 + 2 * k, 3), generator=gen) * 2
        units.append(u.to(dtype))
    units[0][0, -1, 2] = float("nan")  # the last pixel of a partial run of 16: not dark
    masks = [segment_mask(u) for u in units]
    pixels = shape[0] * shape[1]
    assert all(m.shape == (-(-pixels // 16),) for m in masks)
    assert int(masks[3].sum()) == 0 and 0 < int(masks[1].sum()) < masks[1].numel() // 2
    rgb = [(1.0, 0.5, 0.25), (2.0, 1.0, 1.0), (0.5, 0.5, 3.0), (1.0, 1.0, 1.0)]
    base = torch.rand(shape, generator=gen)
    for half in (False, True):
        want = composite(units, rgb, base, half=half)
        got = composite(units, rgb, base, half=half, masks=masks)
        assert torch.equal(got.view(torch.int16 if half else torch.int32), want.view(torch.int16 if half else torch.int32))
    wrong = composite(units, rgb, base, masks=[torch.zeros_like(m) for m in masks])  # masks are trusted
    assert torch.equal(wrong, base)
