"""Lux at marks against the analytic I cos / d^2, in shadow and in fog."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from synthetic import floor_hits, floor_radiance, make_floor_venue

from showrender.checks.lux import mark_lux, project
from showrender.checks.states import FixtureInfo, StatesBuilder
from showrender.formats.exr import write_exr
from showrender.model.look import Fog, LightState
from showrender.pipeline.render import load_venue

L1 = (1.0, -1.0, 5.0)
CAMERA = np.array([0.0, -6.0, 4.0])


def one_fixture(venue, state, fog=None):
    b = StatesBuilder(30, [FixtureInfo("s1", "L1", 1.0)], fog=fog)
    b.add({"s1": state})
    return mark_lux(venue, b.build())


def analytic(candela, light, point, normal):
    rel = np.array(light) - point
    d = np.linalg.norm(rel)
    return candela * max(0.0, float(normal @ rel) / d) / d**2, d


def receivers(height=1.7):
    p, q = np.zeros(3), np.array([0.0, 0.0, height])
    n_face = CAMERA - q
    n_face[2] = 0
    return [(p, np.array([0.0, 0.0, 1.0])), (q, n_face / np.linalg.norm(n_face))]


@pytest.fixture
def venue(tmp_path):
    return load_venue(make_floor_venue(tmp_path / "v", lights=[("L1", L1), ("L2", (-2.0, 1.0, 4.0))]))


def point_lux(table, candela, light, fog=0.0):
    """Analytic lux at every sample point of mark 0: (S,)."""
    g = table.geometry
    pts, nrm = g.points[0].numpy(), g.normals[0].numpy()
    rel = np.array(light)[None] - pts
    d = np.linalg.norm(rel, axis=1)
    return candela * np.maximum(0.0, (rel * nrm).sum(1) / d) / d**2 * np.exp(-fog * d)


def test_lux_from_one_fixture_is_i_cos_over_d2_at_every_point(venue):
    state = LightState(intensity=2.5, color=(1.0, 0.5, 0.25), aim=(0.0, 0.0, 0.0), field_angle_deg=80)
    table = one_fixture(venue, state)
    cd = 2.5 * 100.0 * (0.2126 * 1.0 + 0.7152 * 0.5 + 0.0722 * 0.25)
    want = point_lux(table, cd, L1)
    np.testing.assert_allclose(table.per_state[1, 0], want, rtol=0.01, atol=1e-3)
    disc, face = table.receiver_points(0), table.receiver_points(1)
    assert table.total[0, 0, 0] == pytest.approx(want[disc].mean(), rel=0.01)  # the statistic: the mean
    assert table.total[0, 0, 1] == pytest.approx(want[face].mean(), rel=0.01)
    assert table.best[0, 0, 1] == pytest.approx(want[face].max(), rel=0.01)
    assert table.worst[0, 0, 0] == pytest.approx(want[disc].min(), rel=0.01)
    # the floor is looked up in the passes; nothing stands on the mark, so the body's
    # shadowing is unknown: said once for the light, not per point
    assert set(table.assumed) == {"L1", "L2"} and table.assumed["L1"] == ["C/vertical"]


def test_fog_attenuates_the_light_path(venue):
    state = LightState(intensity=1.0, aim=(0.0, 0.0, 0.0), field_angle_deg=80)
    clear = one_fixture(venue, state).per_state[1, 0]
    foggy = one_fixture(venue, state, Fog(density=0.1))
    d = np.linalg.norm(np.array(L1)[None] - foggy.geometry.points[0].numpy(), axis=1)
    np.testing.assert_allclose(foggy.per_state[1, 0], clear * np.exp(-0.1 * d), rtol=1e-4, atol=1e-6)


def test_outside_the_beam_is_zero(venue):
    state = LightState(intensity=1.0, aim=(3.0, 3.0, 0.0), field_angle_deg=10)
    assert one_fixture(venue, state).total[0, 0].tolist() == [0.0, 0.0]


def test_a_prism_shares_the_light_between_its_facets(venue):
    """A wide beam through a 4-facet prism with a small spread still covers the mark:
    4 facets x 1/4 of the light give about the lux of the open beam."""
    wide = dict(intensity=2.0, aim=(0.0, 0.0, 0.0), field_angle_deg=60)
    open_beam = one_fixture(venue, LightState(**wide)).total[0, 0]
    split = one_fixture(venue, LightState(**wide, prism_facets=4, prism_spread_deg=3.0)).total[0, 0]
    np.testing.assert_allclose(split, open_beam, rtol=0.03)
    # a narrow beam whose facets all miss the mark: no light on it
    narrow = LightState(intensity=2.0, aim=(0.0, 0.0, 0.0), field_angle_deg=6, prism_facets=3, prism_spread_deg=15)
    assert one_fixture(venue, narrow).total[0, 0].tolist() == [0.0, 0.0]


def test_in_shadow_it_is_zero(tmp_path):
    """An occluder between L1 and the floor around the mark: its pass is dark there."""
    root = make_floor_venue(tmp_path / "v", lights=[("L1", L1), ("L2", (-2.0, 1.0, 4.0))])
    doc = json.loads((root / "venue.json").read_text())
    points, hit = floor_hits(doc["camera"])
    img = floor_radiance(points, hit, np.array(L1), 100.0, 0.5)
    shadow = np.hypot(points[..., 0], points[..., 1]) < 0.9  # covers the mark and its face's shadow point
    img[shadow] = 0.0
    write_exr(root / "lights" / "L1.exr", img.astype(np.float32), half=False)
    venue = load_venue(root)
    state = LightState(intensity=2.0, aim=(0.0, 0.0, 0.0), field_angle_deg=50)
    table = one_fixture(venue, state)
    assert table.total[0, 0, 0] == 0.0 and table.best[0, 0, 0] == 0.0  # the floor disc, seen dark in the pass
    assert table.total[0, 0, 1] > 0  # the body above it: no figure, no distance map, taken as lit
    assert table.assumed["L1"] == ["C/vertical"]


def test_a_distance_map_shadows_the_performer(tmp_path):
    """lights[].shadow (FORMATS.md): a wall 1 m from L1 towards the mark hides all of it."""
    root = make_floor_venue(tmp_path / "v", lights=[("L1", L1), ("L2", (-2.0, 1.0, 4.0))])
    h, w = 64, 128
    dist = np.full((h, w, 1), 1e30, np.float32)
    theta = np.pi / 2 - np.pi * (np.arange(h) + 0.5) / h
    down = theta[:, None] < -np.radians(45)  # every direction more than 45 degrees below L1's horizon
    dist[..., 0] = np.where(np.broadcast_to(down, (h, w)), 1.0, 1e30)
    write_exr(root / "lights" / "L1_shadow.exr", dist, channels="Z", half=False)
    doc = json.loads((root / "venue.json").read_text())
    doc["lights"][0]["shadow"] = "lights/L1_shadow.exr"
    (root / "venue.json").write_text(json.dumps(doc))
    venue = load_venue(root)
    table = one_fixture(venue, LightState(intensity=2.0, aim=(0.0, 0.0, 1.0), field_angle_deg=80))
    assert table.total[0, 0].tolist() == [0.0, 0.0]
    assert "L1" not in table.assumed and table.mapped == ["L1"]


def test_project_inverts_the_camera_rays(venue):
    cam = venue.spec.camera
    col, row, depth = project(venue.positions[10:12, 20:22].reshape(-1, 3), cam)
    assert np.allclose(col.numpy(), [20.5, 21.5, 20.5, 21.5], atol=1e-3)
    assert np.allclose(row.numpy(), [10.5, 10.5, 11.5, 11.5], atol=1e-3)
    assert bool((depth > 0).all())
