"""The demo show in a second venue baked from the demo's bake file with its marks moved (issue 11).

The issue's case: in such a venue DSC's face read 0 lux for all of cue 4
while the render showed the singer lit. Here the singer's figure and the
DSC mark move together (1 m to stage right, 1.4 m downstage: there the code before the performer sampling read 0 lux on the face for all of cue 4, the issue's finding), the venue
is baked with Mitsuba at half the demo's size, and the show is checked
there as ``showrender check cues/demo.yaml --venue OTHER`` does (every
``aim: DSC`` re-solved at the moved mark): DSC's face figure in cue 4
must be lit, as its rendered face is, in the same proportion as at home.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mitsuba")

from click.testing import CliRunner  # noqa: E402

from showrender.checks import run_checks  # noqa: E402
from showrender.checks.lux import mark_lux  # noqa: E402
from showrender.checks.show_input import load_for_check  # noqa: E402
from showrender.cli.main import cli  # noqa: E402

from .test_performer import ROOT, demo_show, rendered_faces  # noqa: E402

MOVED = (-1.0, -2.0, 0.0)


def bake_moved_venue(folder: Path) -> Path:
    """venues/demo's bake file with the singer and DSC at MOVED, baked at 480x270 into ``folder``."""
    demo = ROOT / "venues" / "demo"
    folder.mkdir(parents=True)
    shutil.copytree(demo / "scene", folder / "scene")
    shutil.copytree(demo / "gobos", folder / "gobos")
    text = (demo / "bake.yaml").read_text()
    for old, new in (
            ("name: demo-stage", "name: demo-moved"),
            ("material: sequins,  translate: [0.0, -0.6, 0.0]", f"material: sequins,  translate: [{MOVED[0]}, {MOVED[1]}, 0.0]"),
            ("{name: DSC,  position: [0.0, -0.6, 0.0]", f"{{name: DSC,  position: [{MOVED[0]}, {MOVED[1]}, 0.0]")):
        assert old in text, old
        text = text.replace(old, new)
    (folder / "bake.yaml").write_text(text)
    r = CliRunner().invoke(cli, ["bake", str(folder / "bake.yaml"), "--width", "480", "--height", "270", "-q"])
    assert r.exit_code == 0, r.output
    return folder


@pytest.fixture(scope="module")
def moved(tmp_path_factory):
    root = tmp_path_factory.mktemp("moved")
    venue = bake_moved_venue(root / "venues" / "moved")
    show, prep, states, timeline, config = load_for_check(demo_show(root), venue=venue)
    return show, prep, states, config


def test_aims_follow_the_moved_mark(moved):
    show, prep, _, _ = moved
    dsc = next(m for m in prep.venue.spec.marks if m.name == "DSC")
    assert tuple(dsc.position) == MOVED
    aims = [lv.aim for cue in show.cues for lv in cue.levels.values() if lv.aim_mark == "DSC"]
    assert aims and all(a == pytest.approx((*MOVED[:2], 2 * dsc.height / 3)) for a in aims), aims


def test_dsc_face_reads_lit_in_cue_4_where_the_render_shows_the_singer_lit(moved):
    _, prep, states, config = moved
    venue = prep.venue
    lux = mark_lux(venue, states)
    dsc = lux.marks.index("DSC")
    cue4 = next(s for s in states.cues if s.cue == "4")
    frames = list(range(cue4.hold_from, cue4.stop, 15))
    figure = lux.total[frames, dsc, 1]
    rendered = rendered_faces(venue, states, frames)[:, [m.name for m in venue.spec.marks].index("DSC")]
    assert np.isfinite(rendered).all()  # the moved singer shows in the camera
    assert (figure >= 300.0).all(), figure  # the show's own requirement: DSC 300 lux in cue 4
    # in proportion: rendered / lux within a factor 4 of the home venue's 0.3 at DSC (docs/checks.md;
    # test_performer's bound). The gold sequins' highlights move with the figure: 0.63 here
    ratio = rendered / figure
    assert ((0.3 / 4 < ratio) & (ratio < 0.3 * 4)).all(), (rendered, figure)
    report = run_checks(venue, states, config, images=False)
    unlit = [p for p in report.problems if p.kind == "unlit_mark" and p.mark == "DSC"]
    assert not unlit, [p.message for p in unlit]
