"""The lat-long distance-map layout (FORMATS.md ``lights[].shadow``)."""

import math

import torch

from showrender.kernel.shadow import direction_texel, texel_directions


def test_texel_centres_round_trip_direction_to_texel():
    h, w = 16, 32
    dirs = texel_directions(h, w)
    col, row = direction_texel(dirs, h, w)
    cols, rows = torch.meshgrid(torch.arange(w) + 0.5, torch.arange(h) + 0.5, indexing="xy")
    assert torch.allclose(col, cols.double(), atol=1e-9)
    assert torch.allclose(row, rows.double(), atol=1e-9)
    assert torch.allclose(dirs.norm(dim=-1), torch.ones(h, w, dtype=torch.float64))


def test_axes_as_the_spec_writes_them():
    h, w = 8, 16
    # +X is longitude 0: the middle of the map's width; +Y a quarter further right.
    col, row = direction_texel(torch.tensor([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, 0, -1.0]]), h, w)
    assert col[0].item() == w / 2 and row[0].item() == h / 2
    assert col[1].item() == 3 * w / 4
    assert row[2].item() == 0 and row[3].item() == h
    # Top row first: the first row looks up.
    assert texel_directions(h, w)[0, :, 2].min() > math.cos(math.pi / h)
