"""solve_aim: pan and tilt that point a beam at a world point, for every mounting.

Analytic cases first (straight down, along each axis, standing), then the
property every solution must have (the beam it gives points at the target),
then the choice between the two yoke solutions and pan turns, and the
limits.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from showrender.dmx.mounting import mounting_matrix, pan_tilt_to_world, solve_aim

HANG = mounting_matrix("hanging")
STAND = mounting_matrix("standing")
WIDE = ((-270.0, 270.0), (-135.0, 135.0))   # a moving head's usual 540 x 270 degrees


def unit(v):
    n = math.sqrt(sum(c * c for c in v))
    return tuple(c / n for c in v)


def assert_points_at(pan, tilt, mount, position, target):
    beam = pan_tilt_to_world(pan, tilt, mount)
    want = unit(tuple(b - a for a, b in zip(position, target)))
    assert beam == pytest.approx(want, abs=1e-9)


def test_straight_down_is_home_and_keeps_the_current_pan():
    assert solve_aim((0, 0, 6), (0, 0, 0), HANG, *WIDE) == pytest.approx((0.0, 0.0))
    # along the pan axis any pan works: the current one is kept (no needless swing)
    assert solve_aim((0, 0, 6), (0, 0, 0), HANG, *WIDE, current=(37.0, 0.0)) == pytest.approx((37.0, 0.0))


@pytest.mark.parametrize("target, pan, tilt", [
    ((0, 6, 0), 0.0, 45.0),      # towards +Y: tilt forward at pan 0
    ((0, -6, 0), 0.0, -45.0),    # towards -Y: tilt back (closer to current (0, 0) than pan 180)
    ((-6, 0, 0), 90.0, 45.0),    # towards -X: pan +90 turns the yoke counter-clockwise from above
    ((0, 1e9, 6), 0.0, 90.0),    # the horizon
])
def test_analytic_aims_of_a_hanging_fixture(target, pan, tilt):
    got = solve_aim((0, 0, 6), target, HANG, *WIDE)
    assert got == pytest.approx((pan, tilt), abs=1e-6)
    assert_points_at(*got, HANG, (0, 0, 6), target)


def test_a_standing_fixture_points_up_at_home():
    assert solve_aim((0, 0, 0), (0, 0, 5), STAND, *WIDE) == pytest.approx((0.0, 0.0))
    got = solve_aim((0, 0, 0), (0, 5, 5), STAND, *WIDE)
    assert_points_at(*got, STAND, (0, 0, 0), (0, 5, 5))
    assert abs(got[1]) == pytest.approx(45.0)


def test_the_solution_closest_to_the_current_position_wins():
    # one direction is (p, t), (p + 180, -t) and each of them p +- 360: the nearest to where the head is
    back = (0, -6, 0)
    assert solve_aim((0, 0, 6), back, HANG, *WIDE, current=(0.0, 0.0)) == pytest.approx((0.0, -45.0))
    assert solve_aim((0, 0, 6), back, HANG, *WIDE, current=(170.0, 40.0)) == pytest.approx((180.0, 45.0))
    left = (-6, 0, 0)
    turned = solve_aim((0, 0, 6), left, HANG, *WIDE, current=(-260.0, 45.0))
    assert turned == pytest.approx((-270.0, 45.0))       # 90 - 360: no 350-degree swing back
    assert_points_at(*turned, HANG, (0, 0, 6), left)


def test_limits_are_kept_and_out_of_reach_is_an_error():
    # pan 90 is outside -100..0: the other yoke solution, (90 - 180, -45), is inside
    got = solve_aim((0, 0, 6), (-6, 0, 0), HANG, (-100.0, 0.0), (-135.0, 135.0))
    assert got == pytest.approx((-90.0, -45.0))
    assert_points_at(*got, HANG, (0, 0, 6), (-6, 0, 0))
    with pytest.raises(ValueError, match="out of reach"):       # neither 90 nor -90 within +-45
        solve_aim((0, 0, 6), (-6, 0, 0), HANG, (-45.0, 45.0), (-135.0, 135.0))
    with pytest.raises(ValueError, match="out of reach: needs tilt 135.0 deg, limits -90..90"):
        solve_aim((0, 0, 6), (0, 6, 12), HANG, (-270.0, 270.0), (-90.0, 90.0))
    with pytest.raises(ValueError, match="at the fixture's position"):
        solve_aim((1, 2, 3), (1, 2, 3), HANG, *WIDE)


coord = st.floats(-20, 20, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.tuples(coord, coord, coord), st.tuples(coord, coord, coord),
       st.sampled_from(["hanging", "standing"]), st.tuples(*[st.floats(-180, 180)] * 3))
def test_every_solution_points_at_its_target(position, target, kind, rotation):
    if math.dist(position, target) < 1e-3:
        return
    mount = mounting_matrix(kind, rotation)
    pan, tilt = solve_aim(position, target, mount, (-270.0, 270.0), (-180.0, 180.0))
    assert -270.0 - 1e-6 <= pan <= 270.0 + 1e-6 and -180.0 - 1e-6 <= tilt <= 180.0 + 1e-6
    beam = pan_tilt_to_world(pan, tilt, mount)
    want = unit(tuple(b - a for a, b in zip(position, target)))
    assert math.dist(beam, want) < 1e-6
