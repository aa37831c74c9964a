"""The fused fog kernel's bound tables (kernel/shadow.py "Bounds"): a sample the table settles
gets exactly what the 2x2 filter would give, so the table changes no bit of the fog."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from showrender.kernel import fused_fog
from showrender.kernel.relight import relight
from showrender.kernel.shadow import bound_cells, cube_cell

from test_fused_fog import FOG, _beams, _scene


@pytest.fixture(scope="module")
def fused():
    problem = fused_fog.fused_fog_problem()
    if problem is not None:
        pytest.skip(f"the fused fog kernel cannot be built here: {problem}")


def _footprint(distances: torch.Tensor, w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The least and the greatest of the four texels ``shadow_lookup`` reads for directions w (R, 3)."""
    height, width = distances.shape
    x, y, z = w.unbind(-1)
    col = torch.atan2(y, x) * (height / math.pi) + (height - 0.5)
    row = torch.acos((z / w.norm(dim=-1)).clamp(-1, 1)) * (height / math.pi) - 0.5
    c0 = torch.floor(col).long()
    c0 = torch.where(c0 < 0, c0 + width, c0)
    c1 = torch.where(c0 + 1 == width, 0, c0 + 1)
    r0 = torch.floor(row).long()
    r1 = torch.minimum(r0 + 1, torch.tensor(height - 1))
    r0 = r0.clamp(min=0)
    texels = torch.stack([distances[r0, c0], distances[r0, c1], distances[r1, c0], distances[r1, c1]], -1).float()
    return texels.amin(-1), texels.amax(-1)


def _directions(cells: int, gen: torch.Generator) -> torch.Tensor:
    """Directions everywhere, and where a table is easiest to get wrong: at the poles, along the
    cube's edges and corners, on cell edges, and along the axes."""
    rand = lambda *shape: torch.randn(*shape, generator=gen, dtype=torch.float64)  # noqa: E731
    uniform = rand(200_000, 3)
    poles = rand(50_000, 3) * torch.tensor([1e-3, 1e-3, 1.0], dtype=torch.float64)
    seam = rand(50_000, 3) * torch.tensor([1.0, 1e-4, 0.3], dtype=torch.float64)  # phi = +-pi: longitude wraps
    seam[:, 0] = -seam[:, 0].abs()
    edges = rand(50_000, 3)
    edges[:, 1] = edges[:, 0].abs() * torch.sign(edges[:, 1])  # |x| = |y|: between two faces
    corners = torch.sign(rand(20_000, 3)) + rand(20_000, 3) * 1e-5
    on_cells = rand(50_000, 3)  # on the lines between cells of the +-X faces
    on_cells[:, 1] = torch.round(on_cells[:, 1] / on_cells[:, 0].abs() * cells / 2) * 2 / cells * on_cells[:, 0].abs()
    axes = torch.cat([torch.eye(3), -torch.eye(3)]).double()
    return torch.cat([uniform, poles, seam, edges, corners, on_cells, axes]).float()


@pytest.mark.parametrize("rows, storage", [(16, torch.float16), (64, torch.float32), (256, torch.float16)])
def test_the_table_holds_every_texel_the_filter_reads(fused, rows, storage):
    """For each direction the cell's (minimum, maximum) bracket the four texels the filter reads,
    on a map of random distances (any texel left out shows)."""
    gen = torch.Generator().manual_seed(rows)
    distances = (torch.rand(rows, 2 * rows, generator=gen) * 20).to(storage)
    distances.view(-1)[::53] = float("inf")  # nothing hit
    table = fused_fog.shadow_bounds(distances)
    cells = bound_cells(rows)
    assert table.shape == (6, cells, cells, 2) and table.dtype == torch.float32
    w = _directions(cells, gen)
    low, high = _footprint(distances, w)
    bound = table.reshape(-1, 2)[cube_cell(w[:, 0], w[:, 1], w[:, 2], cells)]
    missed = (bound[:, 0] > low) | (bound[:, 1] < high)
    assert not bool(missed.any()), f"{int(missed.sum())} of {w.shape[0]} directions read texels outside their cell's bounds"
    # and it bounds closely: a cell spans a few texels, not the map
    assert float((table[..., 0] > distances.float().min()).float().mean()) > 0.5


def test_a_smooth_map_is_bounded_by_its_neighbourhood(fused):
    """A floor 5 m under the light: each cell's bounds are the floor's distances over a few texels
    around it, so fog samples in front of the floor are settled as lit without the filter."""
    from synthetic import box_distance_map

    rows = 256
    floor = torch.from_numpy(box_distance_map(np.array([0.0, 0.0, 5.0]), [9.0, 9.0, 9.0], [9.1, 9.1, 9.1], rows))
    table = fused_fog.shadow_bounds(floor.half())
    down = table[5]  # the -Z face, under the light
    assert float(down[..., 0].min()) == pytest.approx(5.0, abs=0.01)  # straight down: the floor at 5 m
    centre = down[bound_cells(rows) // 2, bound_cells(rows) // 2]
    # under the light the floor is flat: the cell's texels agree within the bias (1 % of 5 m)
    assert float(centre[1] - centre[0]) < 0.05
    assert float(table[4, ..., 0].min()) >= 1e30  # the +Z face sees nothing


def _mapped_scene():
    from synthetic import box_distance_map

    lights = [[0.0, 1.0, 5.0], [-2.0, 0.0, 4.0]]
    maps = [torch.from_numpy(box_distance_map(np.array(light), [-0.6, 0.4, 3.0], [0.6, 1.6, 3.3], rows=128)).half()
            for light in lights] + [None]
    scene, grey, _ = _scene(maps=maps)
    scene.gobos = grey
    return scene, _beams(scene, True)


def _tables_with(monkeypatch, low: float, high: float):
    """bound_tables replaced by one whose every cell holds (low, high)."""
    real = fused_fog.bound_tables

    def tables(source, texels, offset, rows):
        bounds, start = real(source, texels, offset, rows)
        fake = bounds.clone().view(-1, 2)
        fake[:, 0], fake[:, 1] = low, high
        return fake.view(-1), start

    monkeypatch.setattr(fused_fog, "bound_tables", tables)


def test_the_table_changes_no_bit_of_the_fog(fused, monkeypatch):
    """The fog with the real tables, bit for bit the fog with tables that settle nothing (every
    sample filtered); and tables that claim everything lit do change it (the kernel reads them)."""
    scene, beams = _mapped_scene()
    fast = relight(scene, beams, FOG, steps=8, compiled=True)
    with monkeypatch.context() as m:
        _tables_with(m, -1e38, 1e38)  # no sample is settled: all go through the filter
        assert torch.equal(relight(scene, beams, FOG, steps=8, compiled=True), fast)
    with monkeypatch.context() as m:
        _tables_with(m, 1e38, 1e38)  # every sample "lit": the box's shafts vanish
        unshadowed = relight(scene, beams, FOG, steps=8, compiled=True)
        assert float((unshadowed - fast).max()) > 0.05 * float(fast.max())
    _close_to_torch = relight(scene, beams, FOG, steps=8)
    assert abs(float(fast.sum() / _close_to_torch.sum()) - 1) < 1e-4


def test_tables_are_made_once_per_map_buffer(fused, monkeypatch):
    scene, beams = _mapped_scene()
    made = []
    real = fused_fog.shadow_bounds
    monkeypatch.setattr(fused_fog, "shadow_bounds", lambda d: made.append(d.shape) or real(d))
    first = relight(scene, beams, FOG, steps=8, compiled=True)
    assert made == [(128, 256), (128, 256)]
    assert torch.equal(relight(scene, beams, FOG, steps=8, compiled=True), first)
    assert len(made) == 2  # kept with the buffer
    other, _ = _mapped_scene()  # another buffer (the same maps): its own tables
    relight(other, beams, FOG, steps=8, compiled=True)
    assert len(made) == 4


def test_a_bad_table_is_refused_not_read_out_of_bounds(fused, monkeypatch):
    scene, beams = _mapped_scene()
    real = fused_fog.bound_tables
    monkeypatch.setattr(fused_fog, "bound_tables", lambda *a: (real(*a)[0][:-2], real(*a)[1]))
    with pytest.raises(ValueError, match="bound table"):
        relight(scene, beams, FOG, steps=8, compiled=True)
