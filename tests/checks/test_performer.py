"""Lux on the performer against the rendered performer: the demo show, every cue (issue 11).

The figure a check reports for a mark must follow what the render shows of
the performer standing there: where it says a face gets less than
``min_lux``, the rendered face is dark in proportion, and a performer the
render shows lit is not reported unlit.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

from showrender.checks import run_checks
from showrender.checks.lux import MIN_PERFORMER_PIXELS, _performer_pixels, mark_lux
from showrender.checks.show_input import load_for_check
from showrender.kernel.illuminance import LUMA
from showrender.pipeline.render import render_looks

ROOT = Path(__file__).resolve().parents[2]
MIN_LUX = 300.0


def demo_show(tmp_path: Path, extra_mark: str = "{mark: SR, min_lux: 300, cues: [4]}") -> Path:
    """cues/demo.yaml with the issue's SR requirement added, beside a link to the demo venue."""
    (tmp_path / "cues").mkdir()
    shutil.copytree(ROOT / "venues" / "demo", tmp_path / "venues" / "demo")  # 6 MB; the show must stay inside
    text = (ROOT / "cues" / "demo.yaml").read_text()
    old = "marks: [{mark: DSC, min_lux: 300, cues: [4]}]"
    assert old in text
    show = tmp_path / "cues" / "demo.yaml"
    show.write_text(text.replace(old, f"marks: [{{mark: DSC, min_lux: 300, cues: [4]}}, {extra_mark}]"))
    return show


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    show, prep, states, timeline, config = load_for_check(demo_show(tmp_path_factory.mktemp("demo")))
    return prep, states, config, mark_lux(prep.venue, states)


def rendered_faces(venue, states, frames):
    """Mean rendered luminance (passes' units, no fog) of each mark's face pixels: (frames, marks)."""
    looks = [dataclasses.replace(states.look(f), fog=None) for f in frames]
    luma = render_looks(venue, looks, fog_steps=1) @ np.array(LUMA)
    out = np.full((len(frames), len(venue.spec.marks)), np.nan)
    for m, mark in enumerate(venue.spec.marks):
        pix = _performer_pixels(venue, mark, mark.height - 0.25, mark.height + 0.15).numpy()
        if pix.shape[0] >= MIN_PERFORMER_PIXELS:
            out[:, m] = luma[:, pix[:, 0], pix[:, 1]].mean(axis=1)
    return out


def test_the_face_figure_follows_the_rendered_face_in_every_cue(demo):
    prep, states, _, lux = demo
    venue = prep.venue
    frames = [span.stop - 1 for span in states.cues]  # the end of each cue's hold
    pixels = rendered_faces(venue, states, frames)
    figure = lux.total[frames][:, [lux.marks.index(m.name) for m in venue.spec.marks], 1]
    assert np.isfinite(pixels).all()  # the demo's five figures all show in the camera
    lit = figure >= 30.0
    ratio = np.median(pixels[lit] / figure[lit])  # the faces' albedo / pi, as the bake has it
    assert 0.1 < ratio < 0.6
    # dark in proportion: where the figure says below min_lux, the rendered face is no
    # brighter than a face at min_lux (with a factor 2 for the figures' albedos)
    below = figure < MIN_LUX
    assert (pixels[below] <= 2.0 * ratio * MIN_LUX).all(), (pixels[below], figure[below])
    # and in proportion everywhere: the figure follows the face within a factor 4 (the
    # side-lit marks SL and KEYS are the farthest from the median)
    bright = pixels > 0.05 * ratio * MIN_LUX
    assert (pixels[bright] <= 4.0 * ratio * np.maximum(figure[bright], 1.0)).all(), (pixels, figure)
    assert (pixels[lit] >= ratio * figure[lit] / 4.0).all(), (pixels, figure)
    assert (figure[pixels <= 0] == 0).all()  # black in the render: no light in the figure


def test_sr_lit_by_spot2_in_cue_4_is_not_reported_unlit(demo):
    prep, states, config, lux = demo
    report = run_checks(prep.venue, states, config, images=False)
    unlit = [p for p in report.problems if p.kind == "unlit_mark"]
    assert not [p for p in unlit if p.mark == "SR"], [p.message for p in unlit]
    sr, cue4 = lux.marks.index("SR"), next(s for s in states.cues if s.cue == "4")
    top = lux.contributions(states, cue4.stop - 1)[:, sr, 1]
    assert states.fixtures[int(np.argmax(top))].id == "spot2"  # the light the cue aims at SR
    # one note per light without shadow data, not one per (mark, light) pair
    notes = [w for w in report.warnings if "no shadow data" in w]
    assert len(notes) == len(set(w.split(":")[0] for w in notes)) <= len(prep.venue.spec.lights)


def test_aim_at_a_mark_aims_at_the_performer_and_at_floor_at_the_floor(tmp_path):
    from showrender.formats.show_yaml import read_show

    show = read_show(demo_show(tmp_path))
    spot2 = show.cues[0].levels["spot2"]
    mark = next(m for m in prep_marks() if m.name == "DSC")
    assert spot2.aim == pytest.approx((mark.position[0], mark.position[1], mark.position[2] + 2 * mark.height / 3))
    text = (tmp_path / "cues" / "demo.yaml").read_text().replace("spot2: {intensity: 0, aim: DSC,", "spot2: {intensity: 0, aim: DSC@floor,")
    (tmp_path / "cues" / "demo.yaml").write_text(text)
    assert read_show(tmp_path / "cues" / "demo.yaml").cues[0].levels["spot2"].aim == pytest.approx(mark.position)


def prep_marks():
    from showrender.formats.venue_json import read_venue_json

    return read_venue_json(ROOT / "venues" / "demo").marks


# The demo figures' materials (venues/demo/bake.yaml) that are diffuse, as Rec.709 luminance
# reflectance: for these the true illuminance of a face pixel is pi x its radiance / reflectance.
DIFFUSE_FIGURES = {"USC": (0.7, 0.7, 0.68), "SL": (0.12, 0.2, 0.42), "KEYS": (0.12, 0.2, 0.42)}


def test_side_light_does_not_overstate_the_face():
    """The figure against the illuminance the render implies, light by light, from the front
    (L21, FOH), the sides (L5, L6, booms at 1.8 m) and above (L2): where the figure is diffuse
    (white tee at USC, denim at SL and KEYS) ``E = pi L / rho``. The side-lit marks' low
    rendered / lux in the demo's cues (0.08-0.10 against 0.26-0.32) is their dark denim, not the
    direction of the light: for every light the face figure is within 25 % below and 10 % above
    the render's illuminance, and one mark's ratio varies by under 5 % between lights."""
    from showrender.checks.states import CueSpan, FixtureInfo, StatesBuilder
    from showrender.model.look import LightState
    from showrender.pipeline.render import load_venue

    venue = load_venue(ROOT / "venues" / "demo")
    marks = {m.name: m for m in venue.spec.marks}
    lights = ("L21", "L5", "L6", "L2")
    b = StatesBuilder(30, [FixtureInfo(l, l, 1.0) for l in lights])
    combos = []
    for name in DIFFUSE_FIGURES:
        aim = marks[name].aim_point(False)
        for light in lights:
            b.add({light: LightState(intensity=1.0, aim=aim, field_angle_deg=30, softness=0.1)})
            combos.append((name, light))
    states = b.build([CueSpan("1", "", 0, len(combos))])
    lux = mark_lux(venue, states, marks=list(DIFFUSE_FIGURES))
    pixels = rendered_faces(venue, states, list(range(len(combos))))
    ratios: dict[str, list[float]] = {}
    for f, (name, light) in enumerate(combos):
        rho = float(np.dot(LUMA, DIFFUSE_FIGURES[name]))
        implied = np.pi * pixels[f, [m.name for m in venue.spec.marks].index(name)] / rho
        figure = float(lux.total[f, lux.marks.index(name), 1])
        assert figure > 0.5 and 0.75 <= figure / implied <= 1.10, (name, light, figure, implied)
        ratios.setdefault(name, []).append(figure / implied)
    for name, r in ratios.items():
        assert max(r) / min(r) < 1.05, (name, r)
