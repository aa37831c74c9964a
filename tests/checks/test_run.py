"""Crafted shows with one known problem each are flagged exactly once; a clean show gives none."""

from __future__ import annotations


import pytest

from .scenes import FPS, build, clean_cues, flood, front, scene_venue, spot

from showrender.checks import parse_checks, run_checks
from showrender.pipeline.render import load_venue

REQUIRE = {"marks": [{"mark": "C", "min_lux": 80}, {"mark": "SL", "min_lux": 60}]}


@pytest.fixture(scope="module")
def venue(tmp_path_factory):
    return load_venue(scene_venue(tmp_path_factory.mktemp("scene") / "v"))


def problems(venue, cues, checks=REQUIRE, **kw):
    return run_checks(venue, build(cues, **kw), parse_checks(checks)).problems


def only(found, kind):
    assert [p.kind for p in found] == [kind], [p.message for p in found]
    return found[0]


def test_clean_show_has_no_problems(venue):
    assert problems(venue, clean_cues()) == []


def test_a_cue_that_leaves_a_mark_dark(venue):
    # the front light is the only one facing the camera: without it no face is lit
    cues = clean_cues() + [("3", 2.0, {"front": front(0.0), "spot": spot(), "flood": flood(1.0)})]
    checks = {"marks": [{"mark": "C", "min_lux": 80, "cues": [1, 2]}, {"mark": "SL", "min_lux": 60, "cues": [1, 2, 3]}]}
    p = only(problems(venue, cues, checks), "unlit_mark")
    assert (p.cue, p.mark, p.start_s, p.end_s) == ("3", "SL", 4.0, 6.0)
    assert p.measured < 60 and p.limit == 60 and 120 <= p.frame < 180
    assert p.measured == 0 and p.fixture is None  # the face: nothing lights it from the front


def test_an_exposure_that_clips(venue):
    hot = {"front": front(), "spot": spot(150.0), "flood": flood(0.3)}
    p = only(problems(venue, clean_cues() + [("3", 1.0, hot)]), "overexposure")
    assert (p.cue, p.start_s, p.end_s) == ("3", 4.0, 5.0)
    assert p.measured > 0.02 and p.detail["box"] is not None


def test_an_8_hz_strobe_over_the_whole_stage(venue):
    def strobe(t):
        on = (t * 8.0) % 1.0 < 0.5
        return {"front": front(), "spot": spot(), "flood": flood(3.0 if on else 0.0)}

    found = problems(venue, clean_cues() + [("3", 3.0, strobe), ("4", 2.0, clean_cues()[0][2])])
    # the flood's pulses at 3x also wash the stage out: one event, not one per pulse
    washed = [q for q in found if q.kind == "overexposure"]
    assert len(washed) <= 1 and all(q.fixture == "flood" for q in washed), [q.message for q in found]
    p = only([q for q in found if q.kind != "overexposure"], "flash")
    assert p.cue == "3" and p.fixture == "flood"  # the fixture whose output flashes
    assert 4.0 <= p.start_s < 4.5 and 6.0 <= p.end_s <= 7.1
    assert p.measured > 3


def test_a_pan_move_at_full(venue):
    def pan(t):
        a = min(max((t - 4.5) / 1.0, 0.0), 1.0)
        return {"front": front(), "spot": spot(aim=(1.5 - 2.5 * a, 1.5, 0.0)), "flood": flood(0.3)}

    p = only(problems(venue, clean_cues() + [("3", 2.0, pan)]), "live_move")
    assert (p.cue, p.fixture) == ("3", "spot")
    assert p.start_s == pytest.approx(4.5, abs=1.5 / FPS) and p.end_s == pytest.approx(5.5, abs=1.5 / FPS)
    assert p.measured > 10


def test_a_move_in_black_is_fine(venue):
    cues = clean_cues() + [("3", 1.0, {"front": front(), "spot": spot(0.0), "flood": flood(0.3)}),
                           ("4", 1.0, {"front": front(), "spot": spot(0.0, aim=(-1.0, 1.5, 0.0)), "flood": flood(0.3)}),
                           ("5", 1.0, {"front": front(), "spot": spot(1.0, aim=(-1.0, 1.5, 0.0)), "flood": flood(0.3)})]
    assert problems(venue, cues) == []


def test_report_is_one_unwrapped_line_per_problem_off_a_terminal(venue):
    """A log or pipe gets one line per problem, never wrapped at 80 columns; a terminal gets the tables."""
    import io

    from rich.console import Console

    from showrender.checks.report import print_report

    cues = clean_cues() + [("3", 2.0, {"front": front(0.0), "spot": spot(), "flood": flood(1.0)})]
    checks = {"marks": [{"mark": "SL", "min_lux": 60, "cues": [1, 2, 3]}]}
    report = run_checks(venue, build(cues), parse_checks(checks))
    assert report.problems
    piped = io.StringIO()
    print_report(report, Console(file=piped, width=80, force_terminal=False))
    lines = piped.getvalue().splitlines()
    problem_lines = [line for line in lines if line.startswith(("error  ", "warning  ", "info  "))]
    assert len(problem_lines) == len(report.problems)
    assert any(len(line) > 80 for line in problem_lines)  # the message is whole, not folded
    for line, p in zip(problem_lines, report.problems):
        assert line.endswith(p.message) and "  cue 3  unlit_mark  " in line
    tty = io.StringIO()
    print_report(report, Console(file=tty, width=100, force_terminal=True))
    assert "severity" in tty.getvalue()  # the table header
