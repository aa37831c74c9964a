"""A cue asking for a gobo the render cannot show is named by ``show check`` before a render (issue 11).

The demo's spots carry generic/moving-spot's gobo wheel, whose slots are
named for venue gobos (rings, dots, breakup, star, bars, cone); the demo
venue has images for rings, breakup and star only. A cue that puts ``dots``
in renders an open beam, so ``show check`` and ``check`` say so with the
show file's line, the cue, the fixture and the venue's gobos.
"""

from __future__ import annotations

from click.testing import CliRunner

from showrender.checks.show_input import load_for_check
from showrender.cli.main import cli

from .test_performer import demo_show

OLD = "spot3: {intensity: 0, aim: USC, zoom_deg: 18, gobo: rings}"


def dots_show(tmp_path):
    show = demo_show(tmp_path)
    text = show.read_text()
    assert OLD in text
    show.write_text(text.replace(OLD, OLD.replace("gobo: rings", "gobo: dots")))
    line = next(i for i, t in enumerate(show.read_text().splitlines(), 1) if "- {cue: 1," in t)
    return show, line


def test_show_check_names_the_cue_fixture_line_and_gobo(tmp_path):
    show, line = dots_show(tmp_path)
    r = CliRunner().invoke(cli, ["show", "check", str(show)])
    assert r.exit_code == 0, r.output
    warned = [t for t in r.output.splitlines() if "'dots'" in t]
    assert len(warned) == 1, r.output
    assert f"line {line}: cue 1: spot3: gobo 'dots' has no image" in warned[0]
    assert "breakup, rings, star" in warned[0] and "open beam" in warned[0]


def test_the_demo_as_committed_has_no_such_warning(tmp_path):
    r = CliRunner().invoke(cli, ["show", "check", str(demo_show(tmp_path))])
    assert r.exit_code == 0 and "has no image" not in r.output, r.output


def test_check_reports_it_among_its_notes(tmp_path):
    show, _ = dots_show(tmp_path)
    states = load_for_check(show)[2]
    assert [w for w in states.warnings if "spot3: gobo 'dots' has no image" in w]
