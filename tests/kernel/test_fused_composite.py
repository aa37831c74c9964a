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
