"""Show files: the demo reads; every kind of bad file gets one line with file, line and field."""

from __future__ import annotations

from pathlib import Path

import pytest

from showfiles import make_project
from showrender.errors import FormatError
from showrender.formats.show_yaml import read_show

ROOT = Path(__file__).resolve().parents[2]

GOOD = """  - {cue: 1, label: Preset, fade: 0, hold: 1, levels: {spot1: {intensity: 0}}}
  - {cue: 2, label: Verse, up: 2, down: 1, hold: 3,
     levels: {spot1: {intensity: 1, aim: C, color: "#ff8000", zoom_deg: 20}, dim1: {dmx: {1: 128}}}}
  - {cue: 2.5, fade: 1, follow: 2, levels: {spot2: {intensity: 0.5, gobo: rings}}}
"""


def test_demo_show_reads():
    show = read_show(ROOT / "cues" / "demo.yaml")
    assert show.name == "demo" and show.fps == 30
    assert [fx.light for fx in show.patch] == [f"L{i}" for i in range(1, 9)] + ["L21", "L22"]
    assert [c.number_text for c in show.cues] == ["1", "2", "3", "3.5", "4", "5"]
    assert show.venue == (ROOT / "venues" / "demo").resolve()
    four = show.cues[4]
    assert (four.up, four.down, four.move, four.delay, four.hold) == (1, 1, 2, 0.5, 2)
    assert show.cues[3].follow == 2
    assert show.cues[1].levels["canL"].color == (0.1, 0.15, 0.5)


def test_good_show_fields(tmp_path):
    show = read_show(make_project(tmp_path, GOOD))
    c1, c2, c3 = show.cues
    assert (c2.up, c2.down, c2.move) == (2, 1, 2)   # move defaults to the up time
    # aim: C aims at the performer: two thirds of the mark's 1.7 m face height (aim: C@floor: the floor)
    assert c2.levels["spot1"].aim == pytest.approx((0.0, 0.0, 1.7 * 2 / 3)) and c2.levels["spot1"].aim_mark == "C"
    assert c2.levels["dim1"].dmx == {1: 128}
    assert c3.number == 2.5 and c3.number_text == "2.5" and c3.follow == 2


def error_of(tmp_path, cues: str, **kw) -> str:
    with pytest.raises(FormatError) as err:
        read_show(make_project(tmp_path, cues, **kw))
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(str(tmp_path / "cues" / "show.yaml"))
    return message


def test_unknown_fixture_in_a_cue(tmp_path):
    m = error_of(tmp_path, GOOD + "  - {cue: 3, levels: {spot9: {intensity: 1}}}\n")
    assert "line 14: cues[3].levels.spot9: no fixture 'spot9' in the patch" in m
    assert "spot1" in m


def test_missing_venue(tmp_path):
    m = error_of(tmp_path, GOOD, header="showrender: 1\nname: test\nvenue: ../venues/nowhere\n")
    assert "line 3: venue: no such venue folder: ../venues/nowhere" in m


def test_cue_numbers_out_of_order(tmp_path):
    m = error_of(tmp_path, GOOD + "  - {cue: 2.2, levels: {}}\n")
    assert "line 14: cues[3].cue: cue 2.2 comes after cue 2.5" in m


def test_fade_longer_than_its_follow(tmp_path):
    m = error_of(tmp_path, "  - {cue: 1, fade: 3, delay: 1, follow: 2, levels: {spot1: {intensity: 1}}}\n"
                           "  - {cue: 2, levels: {}}\n")
    assert "line 10: cues[0].follow: cue 1 follows on to 2 after 2 s, but its own delay and fade take 4 s" in m


@pytest.mark.parametrize("cue, expected", [
    ("{cue: 1, fade: -1}", ["line 10: cues[0].fade: input should be greater than or equal to 0, found -1"]),
    ("{cue: 1, levels: {spot1: {intensty: 1}}}", ["line 10: cues[0].levels.spot1.intensty: unknown field"]),
    ("{cue: 1, levels: {spot1: {intensity: 2}}}", ["cues[0].levels.spot1.intensity: input should be less than or equal to 1"]),
    ("{cue: 1, levels: {spot1: {aim: BACK}}}", ["cues[0].levels.spot1.aim: no mark 'BACK' in the venue (marks: C)"]),
    ("{cue: 1, hold: 1, follow: 2}", ["cues[0].follow: give hold"]),
    ("{cue: '1'}", ["cues[0].cue"]),
    ("{cue: 1, effects: {spot9: {shape: circle}}}", ["line 10: cues[0].effects.spot9: no fixture 'spot9' in the patch"]),
    ("{cue: 1, effects: {spot1: {shape: spiral}}}", ["cues[0].effects.spot1", "spiral"]),
    ("{cue: 1, effects: {spot1: {period_s: 0}}}", ["cues[0].effects.spot1.period_s: input should be greater than 0"]),
])
def test_schema_errors_name_line_and_field(tmp_path, cue, expected):
    m = error_of(tmp_path, f"  - {cue}\n")
    assert all(e in m for e in expected), m


def test_duplicate_keys_and_yaml_errors(tmp_path):
    m = error_of(tmp_path, "  - {cue: 1, fade: 1, fade: 2}\n")
    assert "line 10: cues[0].fade: key given twice" in m
    m = error_of(tmp_path, "  - {cue: 1, fade: [}\n")
    assert "invalid YAML" in m


def test_paths_stay_inside_the_show_tree(tmp_path):
    outside = tmp_path / "elsewhere"
    make_project(outside, "")  # a venue outside the project
    project = tmp_path / "proj"
    head = f"showrender: 1\nname: t\nvenue: {outside / 'venues' / 'floor'}\n"
    show = make_project(project, GOOD, header=head)
    with pytest.raises(FormatError, match="outside the show's folder tree .* --allow-outside"):
        read_show(show)
    assert read_show(show, allow_outside=True).venue == (outside / "venues" / "floor").resolve()


def test_cues_or_timeline_not_both(tmp_path):
    (tmp_path / "recordings").mkdir()
    (tmp_path / "recordings" / "a.csv").write_text("time_s,universe,1\n0.000000,1,0\n")
    m = error_of(tmp_path, GOOD, extra="timeline: ../recordings/a.csv\n")
    assert "exactly one" in m
    show = read_show(make_project(tmp_path, "", extra="timeline: ../recordings/a.csv\n"))
    assert show.timeline == (tmp_path / "recordings" / "a.csv").resolve() and not show.cues


def test_the_show_keeps_the_venue_marks_and_its_checks_section_with_lines(tmp_path):
    """What the checks need comes from the one read: the venue's marks (read by the venue reader)
    and the checks: section as written, with the lines of its fields."""
    show = read_show(make_project(tmp_path, GOOD, extra="checks:\n  marks: [{mark: C, min_lux: 100}]\n"
                                                        "  flash: {max_flashes: 2}\n"))
    assert [(m.name, m.position, m.radius, m.height) for m in show.marks] == [("C", (0.0, 0.0, 0.0), 0.5, 1.7)]
    assert show.checks.data == {"marks": [{"mark": "C", "min_lux": 100}], "flash": {"max_flashes": 2}}
    assert show.checks.lines["checks"] == 9 and show.checks.lines["checks.flash.max_flashes"] == 11
    assert all(k.startswith("checks") for k in show.checks.lines)
    assert read_show(make_project(tmp_path / "none", GOOD)).checks.data is None


def test_the_show_file_is_parsed_once_and_the_venue_read_by_its_one_reader(tmp_path, monkeypatch):
    import yaml

    import showrender.formats.limits as limits
    import showrender.formats.show_yaml as show_yaml

    parses, venues = [], []
    parse, read_venue = limits._compose_and_construct, show_yaml.read_venue_json
    monkeypatch.setattr(limits, "_compose_and_construct", lambda text: parses.append(1) or parse(text))
    monkeypatch.setattr(show_yaml, "read_venue_json", lambda p: venues.append(p) or read_venue(p))
    monkeypatch.setattr(yaml, "load", lambda *a, **k: pytest.fail("the YAML parsed a second time for its data"))
    monkeypatch.setattr(yaml, "compose", lambda *a, **k: pytest.fail("the YAML parsed a second time for its nodes"))
    read_show(make_project(tmp_path, GOOD))
    assert len(parses) == 1 and len(venues) == 1


def test_a_broken_venue_json_is_named_by_the_venue_reader(tmp_path):
    show = make_project(tmp_path, GOOD)
    venue_json = tmp_path / "venues" / "floor" / "venue.json"
    venue_json.write_text(venue_json.read_text().replace('"radius": 0.5', '"radius": -1'))
    with pytest.raises(FormatError, match=r"venue\.json: marks\[0\]\.radius: expected > 0, found -1"):
        read_show(show)


def test_render_fog_scale_is_read_and_checked(tmp_path):
    assert read_show(make_project(tmp_path / "a", GOOD)).render.fog_scale == 0.5  # the measured default
    show = read_show(make_project(tmp_path / "b", GOOD, extra="render: {fog_scale: 1}\n"))
    assert show.render.fog_scale == 1.0
    m = error_of(tmp_path / "c", GOOD, extra="render: {fog_scale: 0.3}\n")
    assert "line 9: render.fog_scale: value error, expected one of 1, 0.5, 0.25, found 0.3" in m, m
