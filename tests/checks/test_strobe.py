"""One problem per event: a strobe on 1, 4 or 8 fixtures at 3 to 25 Hz, at several exposures (issue 11).

The frames integrate the strobe over a 360-degree shutter as the renderer
does (``pipeline.rig.strobe_open_fraction``). A mark lit by the strobe is
judged by its time-average over the strobe's period, never once per pulse;
a face too bright during the pulses is one warning per run, not per pulse;
the flash check counts flashes from the frames' luminance and names the
fixtures whose output flashes at that rate.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from synthetic import make_floor_venue

from showrender.checks import parse_checks, run_checks
from showrender.checks.images import output_flash_rate, peak_flash_rate
from showrender.checks.states import CueSpan, FixtureInfo, StatesBuilder
from showrender.model.look import LightState
from showrender.pipeline.render import load_venue
from showrender.pipeline.rig import strobe_open_fraction

FPS = 30
# eight fixture positions on a ring over the stage, all aimed at the mark C
RING = [(f"S{i}", (4.0 * math.cos(i * math.pi / 4), 4.0 * math.sin(i * math.pi / 4) - 1.0, 5.0)) for i in range(8)]


@pytest.fixture(scope="module")
def venue(tmp_path_factory):
    return load_venue(make_floor_venue(tmp_path_factory.mktemp("ring") / "v", width=96, height=64,
                                       lights=[("FRONT", (0.0, -4.0, 4.0))] + RING))


def show(n: int, hz: float, exposure: float, level: float = 40.0, seconds: float = 3.0):
    """Cue 1: the front light alone (2 s); cue 2: n ring fixtures strobing at hz over it (``seconds``);
    cue 3: cue 1."""
    fixtures = [FixtureInfo("front", "FRONT", 40.0)] + [FixtureInfo(f"s{i}", f"S{i}", 40.0) for i in range(8)]
    b = StatesBuilder(FPS, fixtures, exposure_ev=exposure, name="strobe")
    front = LightState(intensity=8.0, aim=(0.0, 0.0, 0.0), field_angle_deg=60, softness=0.2)
    spans = []
    for cue, length, strobing in (("1", 2.0, 0), ("2", seconds, n), ("3", 2.0, 0)):
        start = b.frames
        for i in range(round(length * FPS)):
            t = (start + i) / FPS
            states = {"front": front}
            for k in range(strobing):
                shutter = strobe_open_fraction(hz, t, 1.0 / FPS)
                states[f"s{k}"] = LightState(intensity=level * shutter, aim=(0.0, 0.0, 0.0), field_angle_deg=70)
            b.add(states, strobe_hz={f"s{k}": hz for k in range(strobing)})
        spans.append(CueSpan(cue, f"cue {cue}", start, b.frames))
    return b.build(spans)


def problems(venue, states, checks):
    return run_checks(venue, states, parse_checks(checks)).problems


@pytest.mark.parametrize("n", [1, 4, 8])
@pytest.mark.parametrize("hz", [3.0, 10.0, 25.0])
@pytest.mark.parametrize("exposure", [-6.0, -3.0])
def test_a_strobe_is_one_event(venue, n, hz, exposure):
    states = show(n, hz, exposure)
    # the strobe's average light puts C over 40 lux; its dark frames alone are far below
    found = problems(venue, states, {"marks": [{"mark": "C", "min_lux": 40, "cues": [2], "measure": "horizontal"}],
                                     "overexposure": {"max_face_stops": 1.0}})
    kinds = Counter((p.kind, p.cue, p.mark, p.fixture) for p in found)
    assert all(count == 1 for count in kinds.values()), [k for k, c in kinds.items() if c > 1]  # never one per pulse
    assert not [p for p in found if p.kind == "unlit_mark"], [p.message for p in found]
    flashes = [p for p in found if p.kind in ("flash", "red_flash")]
    if hz <= 3.0:
        assert not flashes  # WCAG allows three flashes a second
    for p in flashes:
        assert p.fixture in {f"s{k}" for k in range(n)}, p.message  # the fixtures flashing at that rate
        assert p.cue == "2" and "output flashing at that rate" in p.message


def test_eight_fixtures_at_10_hz_flash_and_are_named(venue):
    found = problems(venue, show(8, 10.0, -3.0), {})
    flash = [p for p in found if p.kind == "flash"]
    assert len(flash) == 1, [p.message for p in found]
    assert flash[0].fixture is not None and all(f"s{k}" in flash[0].message for k in range(8))


STROBE_3_HZ_DMX = 1.0 + 17 * 19 / 159  # 3 Hz asked of generic/moving-spot (1-20 Hz over DMX 64-223): DMX 81


@pytest.mark.parametrize("n", [4, 8])
def test_a_strobe_one_dmx_step_above_3_hz_is_one_problem_naming_it(venue, n):
    """3 Hz through generic/moving-spot's strobe channel is DMX 81, 3.031 Hz: six transitions in
    most seconds, seven in some (WCAG fails those: more than three flashes, six transitions, in
    one second). One cause in one cue is one problem, naming the fixtures by their output's
    peak in one second, as the frames count it (their mean rate is 3.0, not above 3)."""
    flash = [p for p in problems(venue, show(n, STROBE_3_HZ_DMX, -6.0, seconds=20.0), {}) if p.kind == "flash"]
    assert len(flash) == 1, [p.message for p in flash]
    assert flash[0].cue == "2" and flash[0].measured == 3.5
    assert flash[0].fixture in {f"s{k}" for k in range(n)}, flash[0].message
    assert f"s{n - 1} 3.5/s" in flash[0].message


def test_the_benchmarks_strobe_cue_is_one_flash_problem(tmp_path):
    """bench/bench_check.py's show, its third cue strobing (spot1 on SR, as in its sixth): aimed at the performers' bodies,
    spot1's pool (at 3 Hz asked, 3.031 Hz played) fails WCAG in bursts a frame-rate beat
    apart (19 in the 57 s hold): one problem naming spot1, the bursts counted."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    from bench_check import write_project

    from showrender.checks.show_input import load_for_check

    show_file = write_project(tmp_path, 3, 30, 640, 360, strobe_cues=(2,))
    loaded, prep, states, timeline, config = load_for_check(show_file)
    assert states.strobe_hz.max() == pytest.approx(STROBE_3_HZ_DMX, abs=1e-4)
    found = run_checks(prep.venue, states, config).problems
    flash = [p for p in found if p.kind == "flash"]
    assert len(flash) == 1, [p.message for p in flash]
    assert flash[0].cue == "3" and flash[0].fixture == "spot1" and "bursts" in flash[0].message, flash[0].message


def test_a_dark_frame_strobe_is_judged_by_its_average(venue):
    """A strobe whose pulses light C to 2x min_lux and whose dark frames leave it near 0:
    the average (about min_lux x 1) passes; a min_lux above the average fails once."""
    states = show(4, 10.0, -6.0)
    ok = problems(venue, states, {"marks": [{"mark": "C", "min_lux": 40, "cues": [2], "measure": "horizontal"}]})
    assert not [p for p in ok if p.kind == "unlit_mark"]
    bad = [p for p in problems(venue, states, {"marks": [{"mark": "C", "min_lux": 100000, "cues": [2],
                                                              "measure": "horizontal"}]}) if p.kind == "unlit_mark"]
    assert len(bad) == 1 and "averaged over the strobe" in bad[0].message


def test_output_flash_rate_counts_pairs_of_transitions():
    t = np.arange(90) / FPS
    square = ((t * 5.0) % 1.0 < 0.5).astype(float)
    assert output_flash_rate(square, FPS) == pytest.approx(5.0, abs=0.5)
    assert output_flash_rate(np.ones(90), FPS) == 0.0
    assert output_flash_rate(0.5 + 0.02 * square, FPS) == pytest.approx(5.0, abs=0.5)  # relative to its own range


def test_peak_flash_rate_is_the_most_in_one_second():
    t = np.arange(600) / FPS
    hz = 1.0 + 17 * 19 / 159  # 3.031 Hz: six transitions in most seconds, seven in some
    square = ((t * hz) % 1.0 < 0.5).astype(float)
    assert output_flash_rate(square, FPS) == pytest.approx(hz, abs=0.05)
    assert peak_flash_rate(square, FPS) == 3.5
    assert peak_flash_rate(((t * 3.0) % 1.0 < 0.5).astype(float), FPS) == 3.0
