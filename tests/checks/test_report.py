"""Report details: recorded moves' advice, the lux plots' cue labels."""

from __future__ import annotations

from .scenes import build, clean_cues, flood, front, spot

from showrender.checks.config import LiveMovesConfig
from showrender.checks.moves import live_moves


def _pan_show():
    def pan(t):
        a = min(max((t - 4.5) / 1.0, 0.0), 1.0)
        return {"front": front(), "spot": spot(aim=(1.5 - 2.5 * a, 1.5, 0.0)), "flood": flood(0.3)}

    return build(clean_cues() + [("3", 2.0, pan)])


def test_a_recorded_move_is_not_advised_as_a_cue_to_allow():
    states = _pan_show()
    programmed = live_moves(states, LiveMovesConfig())
    recorded = live_moves(states, LiveMovesConfig(), recorded=True)
    assert len(programmed) == len(recorded) == 1
    assert "allow cue 3" in programmed[0].message
    assert "allow cue" not in recorded[0].message and "recorded" in recorded[0].message


def test_lux_plots_label_the_cue_lines(tmp_path):
    from showrender.checks import parse_checks, run_checks
    from showrender.checks.report import _lux_figure
    from showrender.pipeline.render import load_venue

    from .scenes import scene_venue

    venue = load_venue(scene_venue(tmp_path / "v"))
    states = build(clean_cues() + [("3.5", 1.0, clean_cues()[0][2])])
    report = run_checks(venue, states, parse_checks({"marks": [{"mark": "C", "min_lux": 80}]}), images=False)
    fig = _lux_figure(report, 0, "C", {"C": 80.0})
    labels = [t.get_text() for t in fig.axes[0].texts]
    assert labels == ["1", "2", "3.5"]
