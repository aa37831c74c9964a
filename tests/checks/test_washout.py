"""Overexposure a person sees: a frame that loses detail short of clipping (issue 11).

The demo's chorus (cue 4) with the front lights at full, at +4 EV over the
show's exposure, looks washed out though only about 0.6 % of its pixels
clip: it must be flagged, naming the cue and the fixtures that make the
highlights. The demo as written is not.
"""

from __future__ import annotations

import pytest
from .test_performer import demo_show

from showrender.checks import run_checks
from showrender.checks.show_input import load_for_check


def check(path, **kw):
    show, prep, states, timeline, config = load_for_check(path)
    return run_checks(prep.venue, states, config, **kw)


@pytest.fixture(scope="module")
def hot(tmp_path_factory):
    path = demo_show(tmp_path_factory.mktemp("hot"))
    text = path.read_text()
    for old, new in (("exposure_ev: -8 ", "exposure_ev: -4 "), ("front1: {intensity: 0.8}", "front1: {intensity: 1}"),
                     ("front2: {intensity: 0.8}", "front2: {intensity: 1}")):
        assert old in text
        text = text.replace(old, new)
    path.write_text(text)
    return check(path)


def test_plus_4_ev_with_the_front_lights_at_full_is_flagged(hot):
    washed = [p for p in hot.problems if p.kind == "overexposure"]
    # cue 4, and the first frames of cue 5's fade out of it: one per run per cue
    assert [p.cue for p in washed] in (["4"], ["4", "5"]), [p.message for p in hot.problems]
    p = washed[0]
    assert p.cue == "4" and "cue 4 washes out" in p.message
    assert p.measured > p.limit == 0.25
    assert p.fixture in {"front1", "front2", "spot1", "spot4"}  # the light that makes the highlights
    assert hot.scan.clipped[p.frame] < 0.02  # the clipping test alone passes this frame


def test_the_demo_as_written_is_not_washed_out(tmp_path):
    report = check(demo_show(tmp_path))
    assert not [p for p in report.problems if p.kind == "overexposure"]
    assert float(report.scan.highlight.max()) < 0.02  # its brightest cue: far under the 25 % default
