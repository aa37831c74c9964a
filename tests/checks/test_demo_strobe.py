"""The issue's strobe on the demo show: 4 fixtures at full strobing at 10 Hz in cue 4 (issue 11).

Found on the old code: 20 ``unlit_mark`` errors (one per pulse) and no flash
error. Now: one flash error naming the four fixtures, and never a problem
once per pulse.
"""

from __future__ import annotations

from collections import Counter

import pytest

from showrender.checks import run_checks
from showrender.checks.show_input import load_for_check

from .test_performer import demo_show

STROBING = ("spot1", "spot4", "front1", "front2")  # cue 4's lights on DSC


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    show = demo_show(tmp_path_factory.mktemp("strobe"))
    text = show.read_text()
    old = """      spot1: {intensity: 1}
      spot4: {intensity: 1}
      front1: {intensity: 0.8}
      front2: {intensity: 0.8}"""
    assert old in text
    show.write_text(text.replace(old, "\n".join(f"      {f}: {{intensity: 1, strobe_hz: 10}}" for f in STROBING)))
    loaded, prep, states, timeline, config = load_for_check(show)
    return run_checks(prep.venue, states, config, timeline=timeline, patch=loaded.patch, models=prep.rig.models,
                      check_gaps=False)


def test_one_flash_error_naming_the_four_fixtures(report):
    flash = [p for p in report.problems if p.kind == "flash"]
    assert len(flash) == 1, [p.message for p in report.problems]
    assert flash[0].severity == "error" and flash[0].cue == "4"
    assert flash[0].fixture in STROBING and all(f in flash[0].message for f in STROBING), flash[0].message


def test_no_problem_once_per_pulse(report):
    per = Counter((p.kind, p.cue, p.mark, p.fixture) for p in report.problems)
    assert all(n == 1 for n in per.values()), [(k, n) for k, n in per.items() if n > 1]
    # DSC under the strobe is judged by its average over the strobe's period (min_lux 300, cue 4)
    unlit = [p for p in report.problems if p.kind == "unlit_mark"]
    assert len(unlit) <= 1 and all("averaged over the strobe" in p.message for p in unlit), [p.message for p in unlit]
