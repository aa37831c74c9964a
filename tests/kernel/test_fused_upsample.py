"""The fused upsample of fog samples in tile order (as relight marches them) skips only what adds 0."""

from __future__ import annotations

import pytest
import torch

from showrender.kernel.fused_upsample import fused_upsample_problem, upsample_add, upsample_add_tiles
from showrender.kernel.relight import TILE, from_tiles, to_tiles
from showrender.kernel.upsample import bilateral_guide, upsample

pytestmark = pytest.mark.skipif(fused_upsample_problem() is not None, reason=f"no fused upsample: {fused_upsample_problem()}")


def _guide(height, width, step, seed=5):
    gen = torch.Generator().manual_seed(seed)
    depth = 4.0 + 3.0 * torch.rand((height, width), generator=gen)
    depth[:, width // 3: width // 2] = 1.5  # a silhouette: pixels with no sample at their depth
    return bilateral_guide(depth, step), gen


@pytest.mark.parametrize("height,width,step,looks,channels", [(37, 53, 2, 1, 3), (75, 130, 2, 2, 3),
                                                              (101, 90, 4, 3, 3), (64, 96, 2, 2, 1)])
def test_tile_order_samples_give_the_image_order_pixels_exactly(height, width, step, looks, channels):
    guide, gen = _guide(height, width, step)
    h, w = guide.sample_height, guide.sample_width
    samples = torch.rand((looks, h, w, channels), generator=gen) * 5.0
    # fog in a patch of each look only (one beam), so most sample tiles are exactly 0
    for n in range(looks):
        keep = torch.zeros((h, w, 1))
        keep[n * 3: n * 3 + 7, 5 + n: 23 + n] = 1.0
        samples[n] *= keep
    tiles = to_tiles(samples, h, w).reshape(-1, TILE * TILE, channels)
    assert torch.equal(from_tiles(tiles.reshape(looks, -1, TILE * TILE, channels), h, w), samples)
    image = torch.rand((looks, height, width, channels), generator=gen)
    got = upsample_add_tiles(image.clone(), tiles, guide)
    assert torch.equal(got, upsample_add(image.clone(), samples, guide))  # the same sums in the same order
    assert torch.allclose(got, image + upsample(samples, guide), rtol=1e-6, atol=1e-6)
    assert not torch.equal(got, image)


def test_no_fog_leaves_the_image_as_it_is_and_bad_shapes_are_refused():
    guide, gen = _guide(48, 80, 2)
    image = torch.rand((2, 48, 80, 3), generator=gen)
    zero = torch.zeros((2 * 2 * 3, TILE * TILE, 3))  # 24 x 40 samples: 2 x 3 tiles a look
    assert torch.equal(upsample_add_tiles(image.clone(), zero, guide), image)
    with pytest.raises(ValueError, match="tiles"):
        upsample_add_tiles(image.clone(), zero[:-1], guide)
    with pytest.raises(ValueError, match="tiles"):
        upsample_add_tiles(image.clone(), torch.zeros((12, 200, 3)), guide)
    with pytest.raises(ValueError, match="image of"):
        upsample_add_tiles(image[:1].clone(), zero, guide)
