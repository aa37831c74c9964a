"""``showrender show check|cues|play`` through CliRunner."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from showfiles import make_project
from showrender.cli.main import cli
from showrender.formats.showrec import read_showrec

ROOT = Path(__file__).resolve().parents[2]
CUES = """  - {cue: 1, fade: 0, hold: 1, levels: {dim1: {intensity: 0.2}}}
  - {cue: 2, fade: 1, hold: 1, levels: {dim1: {intensity: 1}}}
"""


def test_check_the_demo_show():
    r = CliRunner().invoke(cli, ["show", "check", str(ROOT / "cues" / "demo.yaml")])
    assert r.exit_code == 0, r.output
    assert "show ok: demo, 10 fixtures, 6 cues, 480 frames at 30 fps (16.00 s)" in r.output


def test_the_demo_show_passes_its_own_checks():
    """The example is programmed as a designer would (moves preset in black, key light from the front),
    so the checks it configures find nothing."""
    r = CliRunner().invoke(cli, ["check", str(ROOT / "cues" / "demo.yaml")])
    assert r.exit_code == 0, r.output
    assert "6 cues: no problems" in r.output


def test_play_to_a_timeline_then_split_it_as_a_recorded_show(tmp_path):
    show = make_project(tmp_path, CUES, fps=10)
    rec = tmp_path / "recordings" / "out.showrec"
    rec.parent.mkdir()
    r = CliRunner().invoke(cli, ["show", "play", str(show), "-o", str(rec), "--rate", "20"])
    assert r.exit_code == 0, r.output
    tl = read_showrec(rec)
    assert tl.duration_us == 3_000_000 and tl.frames[-1].slots[39] == 255
    recorded = make_project(tmp_path, "", fps=10, extra="timeline: ../recordings/out.showrec\n")
    r = CliRunner().invoke(cli, ["show", "cues", str(recorded), "--json"])
    assert r.exit_code == 0, r.output
    segs = json.loads(r.output)["segments"]
    assert [(s["kind"], s["start_frame"], s["stop_frame"]) for s in segs] == [
        ("hold", 0, 11), ("transition", 11, 20), ("hold", 20, 31)]


def test_check_reports_a_bad_show_in_one_line(tmp_path):
    show = make_project(tmp_path, CUES + "  - {cue: 1.5, levels: {}}\n")
    r = CliRunner().invoke(cli, ["show", "check", str(show)])
    assert r.exit_code == 2
    assert r.output.count("\n") == 1 and "cues[2].cue: cue 1.5 comes after cue 2" in r.output


def test_import_qxw_writes_a_show_that_checks(tmp_path, shared):
    from synthetic import make_floor_venue

    make_floor_venue(tmp_path / "venues" / "floor", 24, 16, lights=[("L1", (0, 0, 4)), ("L2", (1, 0, 4))])
    res = shared / "qlcplus" / "resources"
    out = tmp_path / "cues" / "qlc.yaml"
    r = CliRunner().invoke(cli, ["show", "import-qxw", str(res / "samples" / "Sample.qxw"), "-o", str(out),
                                 "--venue", str(tmp_path / "venues" / "floor"), "--chaser", "SC Pan", "--fps", "10"])
    assert r.exit_code == 0, r.output
    assert "wrote" in r.output and "3 cues" in r.output
    r = CliRunner().invoke(cli, ["show", "check", str(out), "--allow-outside"])
    assert r.exit_code == 0, r.output
    assert "show ok: sample, 26 fixtures, 3 cues" in r.output


def test_import_qxw_bad_input_is_one_line(tmp_path):
    from synthetic import make_floor_venue

    venue = make_floor_venue(tmp_path / "venues" / "floor", 8, 8, lights=[("L1", (0, 0, 4))])
    cases = {"notmine.qxw": "hello, not a workspace\n",
             "enc.qxw": '<?xml version="1.0" encoding="x-bogus"?><Workspace><Engine/></Workspace>'}
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        r = CliRunner().invoke(cli, ["show", "import-qxw", str(tmp_path / name), "-o", str(tmp_path / "o.yaml"),
                                     "--venue", str(venue)])
        assert r.exit_code == 2, r.output
        lines = r.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {tmp_path / name}") and "Traceback" not in r.output
        assert not (tmp_path / "o.yaml").exists()
    r = CliRunner().invoke(cli, ["show", "import-qxw", str(tmp_path / "enc.qxw"), "-o", str(tmp_path / "o.yaml"),
                                 "--venue", str(venue), "--fixtures", str(tmp_path / "missing")])
    assert r.exit_code == 2 and "does not exist" in r.output


def test_a_real_workspace_imports_into_a_project_that_showrender_check_passes(tmp_path, shared):
    """surfacetesting.qxw (QLC+ 4.14: a cue list of Collections, 133 user fixtures) imported into a
    self-contained project (the demo venue and the .qxf files it uses copied in, as a user's
    project holds them), then the whole validator run on it."""
    import shutil

    from showrender.formats.qlc_qxw import qxf_index, read_workspace

    ws_path = shared / "qlcplus-workspaces" / "surfacetesting.qxw"
    shutil.copytree(ROOT / "venues" / "demo", tmp_path / "venues" / "demo")
    (tmp_path / "fixtures").mkdir()
    index = qxf_index([shared / "libraries" / "qlcplus"])
    for fx in read_workspace(ws_path).fixtures:
        if (fx.manufacturer, fx.model) in index:
            shutil.copy(index[(fx.manufacturer, fx.model)], tmp_path / "fixtures")
    out = tmp_path / "cues" / "surface.yaml"
    r = CliRunner().invoke(cli, ["show", "import-qxw", str(ws_path), "-o", str(out), "--venue",
                                 str(tmp_path / "venues" / "demo"), "--fixtures", str(tmp_path / "fixtures")])
    assert r.exit_code == 0, r.output
    assert "136 fixtures, 7 cues from chaser 'Full Show', 5 warnings" in r.output
    assert "133 fixtures have no usable definition" in r.output
    # one model's 96 fixtures counted, not named one by one (the line was 8,000 characters)
    raw = next(line for line in r.output.splitlines() if "no usable definition" in line)
    assert "96 x PHS Chorus Step Row 64 Heads (192 ch: no definition): US1 #1, US1 #2, US1 #3 and 93 more" in raw
    assert len(raw) < 1000, len(raw)
    r = CliRunner().invoke(cli, ["check", str(out), "--no-images", "--json", str(tmp_path / "report.json")])
    assert r.exit_code == 0, r.output
    report = json.loads((tmp_path / "report.json").read_text())
    assert not [p for p in report["problems"] if p["severity"] == "error"]
    # the raw blocks are not drawn, so they are not reported as never lit
    from showrender.formats.show_yaml import read_show

    raw = {fx.id for fx in read_show(out).patch if fx.profile.startswith("generic/raw-")}
    assert len(raw) == 133
    assert not [p for p in report["problems"] if p["kind"] == "never_lit" and p["fixture"] in raw]


def test_show_check_refuses_a_bad_checks_section_at_its_line(tmp_path):
    """One validator of the checks: section (the checks' own): ``show check`` runs it too."""
    show = make_project(tmp_path, CUES, extra="checks:\n  flash: {max_flashs: 2}\n")
    r = CliRunner().invoke(cli, ["show", "check", str(show)])
    assert r.exit_code == 2, r.output
    assert "line 10: checks.flash.max_flashs: unknown setting" in r.output


def test_a_red_scene_of_the_sample_workspace_lights_its_eurolite_pars(tmp_path, shared):
    """Sample.qxw's chaser 'LST Red Strobo' sets the Eurolite LED PAR56 pars to red at full
    (R 255, Mode 0 = 'Dimmer', the manual mode); `check` said they never light (peak 0 %)."""
    out = tmp_path / "cues" / "red.yaml"
    r = CliRunner().invoke(cli, ["show", "import-qxw", str(shared / "qlcplus/resources/samples/Sample.qxw"),
                                 "-o", str(out), "--venue", str(ROOT / "venues" / "demo"),
                                 "--fixtures", str(shared / "libraries" / "qlcplus"), "--chaser", "LST Red Strobo"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(cli, ["check", str(out), "--no-images", "--allow-outside",
                                 "--json", str(tmp_path / "report.json")])
    assert r.exit_code == 0, r.output
    never = {p["fixture"] for p in json.loads((tmp_path / "report.json").read_text())["problems"]
             if p["kind"] == "never_lit"}
    assert not never & {"eurolite-led-par-group-1", "eurolite-led-par-group-2",
                        "stairville-led-par-group-1", "stairville-led-par-group-2"}, never
