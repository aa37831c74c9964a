"""``showrender check`` through CliRunner: exit codes, the JSON schema, the HTML report, a recorded gap."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner
from showfiles import make_project

from showrender.cli.main import cli
from showrender.checks.problems import JSON_KEYS
from showrender.formats.showrec import write_showrec
from showrender.model.timeline import Frame, Timeline

HEAD = "showrender: 1\nname: test\nvenue: ../venues/floor\nfps: 10\nexposure_ev: -8\n"
# spot1 lights the mark from above, spot2 lights the face, the dimmer lights the floor
CUES = """  - {cue: 1, fade: 0, hold: 1, levels: {spot1: {intensity: 1, aim: C, zoom_deg: 30},
                                       spot2: {intensity: 1, aim: C, zoom_deg: 30}, dim1: {intensity: 1}}}
  - {cue: 2, label: Down, fade: 1, hold: 1, levels: {spot1: {intensity: 0.6}, spot2: {intensity: 0.6}}}
"""


def check(*args):
    return CliRunner().invoke(cli, ["check", *map(str, args)])


def test_a_clean_show_exits_0_and_writes_the_schema(tmp_path):
    show = make_project(tmp_path, CUES, header=HEAD, extra="checks:\n  marks: [{mark: C, min_lux: 100, cues: [1, 2], measure: horizontal}]\n")
    out = tmp_path / "report.json"
    r = check(show, "--json", out)
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    assert set(doc) == {"show", "venue", "problems", "summary"}
    assert doc["problems"] == [] and doc["summary"]["frames"] == 30 and "no problems" in r.output


def test_problems_exit_1_at_or_above_fail_on(tmp_path):
    show = make_project(tmp_path, CUES, header=HEAD, extra="checks:\n  marks: [{mark: C, min_lux: 1000000}]\n")
    out = tmp_path / "report.json"
    r = check(show, "--json", out)
    assert r.exit_code == 1, r.output
    problems = json.loads(out.read_text())["problems"]
    assert [p["kind"] for p in problems] == ["unlit_mark", "unlit_mark"]
    assert all(tuple(p) == JSON_KEYS for p in problems)
    assert [p["cue"] for p in problems] == ["1", "2"] and problems[0]["limit"] == 1000000
    warn = make_project(tmp_path / "w", CUES.replace("dim1: {intensity: 1}", "dim1: {intensity: 0}"), header=HEAD)
    assert check(warn).exit_code == 0  # a fixture that never lights is a warning
    r = check(warn, "--fail-on", "warning")
    assert r.exit_code == 1 and "never_lit" in r.output and "dim1" in r.output


def test_a_bad_checks_section_or_a_missing_venue_exit_2(tmp_path):
    show = make_project(tmp_path, CUES, header=HEAD, extra="checks:\n  flash: {max_flashs: 2}\n")
    r = check(show)
    assert r.exit_code == 2 and "checks.flash.max_flashs: unknown setting" in r.output
    assert r.output.count("\n") == 1
    gone = make_project(tmp_path / "g", CUES, header=HEAD.replace("../venues/floor", "../venues/none"))
    assert check(gone).exit_code == 2


def test_a_3_s_gap_in_a_recording(tmp_path):
    slots = bytearray(512)
    slots[0:2] = b"\xff\xff"  # spot1 shutter open, dimmer full
    slots[39] = 255
    times = [i / 10 for i in range(20)] + [5.0 + i / 10 for i in range(20)]
    rec = tmp_path / "recordings" / "gap.showrec"
    rec.parent.mkdir(parents=True)
    write_showrec(Timeline(frames=[Frame(int(t * 1e6), 1, bytes(slots), source="test") for t in times]), rec)
    show = make_project(tmp_path, "", header=HEAD, extra="timeline: ../recordings/gap.showrec\n")
    out = tmp_path / "r.json"
    r = check(show, "--json", out, "--no-images")
    gaps = [p for p in json.loads(out.read_text())["problems"] if p["kind"] == "dmx_gap"]
    assert len(gaps) == 1, r.output
    assert gaps[0]["start_s"] == pytest.approx(1.9) and gaps[0]["end_s"] == pytest.approx(5.0)


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


@pytest.mark.slow
@pytest.mark.skipif(_chromium() is None, reason="no headless Chromium (apt-get install -y chromium)")
def test_html_report_in_a_headless_browser(tmp_path):
    show = make_project(tmp_path, CUES, header=HEAD, extra="checks:\n  marks: [{mark: C, min_lux: 1000000}]\n")
    r = check(show, "--html", tmp_path / "html")
    assert r.exit_code == 1, r.output
    page = tmp_path / "html" / "index.html"
    dom = subprocess.run([_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--dump-dom", page.as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    assert dom.count('class="problem error"') == 2 and dom.count('data-kind="unlit_mark"') == 2
    assert 'alt="lux at C"' in dom and "data:image/png;base64," in dom


def test_tour_check_re_solves_aims_in_the_other_venue(tmp_path):
    from synthetic import make_floor_venue

    show = make_project(tmp_path, CUES, header=HEAD,
                        extra="checks:\n  marks: [{mark: C, min_lux: 100, measure: horizontal}]\n")
    other = make_floor_venue(tmp_path / "venues" / "other", width=48, height=32,
                             lights=[("L1", (0.0, 0.0, 5.0)), ("L2", (-2.0, 1.0, 4.0)), ("L3", (2.0, -1.0, 4.0))])
    doc = json.loads((other / "venue.json").read_text())
    doc["marks"][0]["position"] = [1.5, 1.0, 0.0]  # mark C elsewhere: the spots follow it there
    (other / "venue.json").write_text(json.dumps(doc))
    out = tmp_path / "tour.json"
    r = check(show, "--venue", other, "--json", out, "--no-images")
    tour = json.loads(out.read_text())["summary"]["tour"]
    assert tour["home_venue"] == "floor" and json.loads(out.read_text())["venue"] == "other", r.output
    lux = tour["marks"]["C"]
    assert lux["away_min_lux"] > 100 and lux["home_min_lux"] > 100  # re-aimed: still lit


def _demo(tmp_path, edit=None):
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    shutil.copytree(root / "venues" / "demo", tmp_path / "venues" / "demo")
    (tmp_path / "cues").mkdir()
    text = (root / "cues" / "demo.yaml").read_text()
    if edit:
        assert edit[0] in text
        text = text.replace(*edit)
    path = tmp_path / "cues" / "demo.yaml"
    path.write_text(text)
    return path


def test_a_patch_overlap_is_the_error_not_a_gobo(tmp_path):
    """spot2 moved onto spot1's addresses: every command that plays the show names the overlap."""
    show = _demo(tmp_path, ("address: 20, light: L2", "address: 10, light: L2"))
    line = next(i for i, l in enumerate(show.read_text().splitlines(), 1) if "fixture: spot2" in l)
    for args in (["show", "check", show], ["check", show, "--no-images"], ["render", show, "--out", tmp_path / "r"]):
        r = CliRunner().invoke(cli, list(map(str, args)))
        assert r.exit_code == 2, (args, r.output)
        assert "overlap" in r.output and "spot2" in r.output and f"line {line}" in r.output, (args, r.output)
        assert "gobo" not in r.output and r.output.count("\n") == 1


def test_venue_is_taken_from_the_show_file_and_a_missing_one_is_one_line(tmp_path, monkeypatch):
    show = make_project(tmp_path, CUES, header=HEAD,
                        extra="checks:\n  marks: [{mark: C, min_lux: 100, measure: horizontal}]\n")
    monkeypatch.chdir(tmp_path / "venues")  # elsewhere: ../venues/floor from here is not the venue
    out = tmp_path / "tour.json"
    r = check(show, "--venue", "../venues/floor", "--json", out, "--no-images")
    assert r.exit_code in (0, 1), r.output
    assert json.loads(out.read_text())["summary"]["tour"]["home_venue"] == "floor"
    # the comparison is in the terminal report too
    assert "tour: floor against home venue floor" in r.output and "C: lowest lux where required" in r.output
    r = check(show, "--venue", "../venues/nowhere")
    assert r.exit_code == 2 and "--venue ../venues/nowhere: no venue" in r.output and r.output.count("\n") == 1


def test_tour_lowest_lux_is_where_the_mark_is_required(tmp_path):
    """The demo requires DSC in cue 4 only: its home figure is cue 4's, not the blackout's 0."""
    show = _demo(tmp_path)
    out = tmp_path / "t.json"
    html_dir = tmp_path / "h"
    r = check(show, "--venue", "../venues/demo", "--json", out, "--no-images", "--html", html_dir)
    doc = json.loads(out.read_text())
    assert not [p for p in doc["problems"] if p["kind"] == "unlit_mark"], r.output  # the home check passes
    dsc = doc["summary"]["tour"]["marks"]["DSC"]
    assert dsc["home_min_lux"] >= 300 and dsc["away_min_lux"] == dsc["home_min_lux"]
    page = (html_dir / "index.html").read_text()
    assert 'id="tour-marks"' in page and 'data-mark="DSC"' in page


def test_allow_outside_lets_check_read_a_qlc_import_whose_profiles_stay_in_the_library(tmp_path, shared):
    """A real QLC+ workspace imported against the shared QLC+ library: its profiles lie outside
    the show's folder, so check refuses them and names --allow-outside, which check then accepts."""
    root = Path(__file__).resolve().parents[2]
    shutil.copytree(root / "venues" / "demo", tmp_path / "venues" / "demo")
    show = tmp_path / "cues" / "sample.yaml"
    r = CliRunner().invoke(cli, ["show", "import-qxw", str(shared / "qlcplus-workspaces" / "Sample-2012-0f39cb44.qxw"),
                                 "-o", str(show), "--venue", str(tmp_path / "venues" / "demo"),
                                 "--fixtures", str(shared / "libraries" / "qlcplus")])
    assert r.exit_code == 0, r.output
    refused = CliRunner().invoke(cli, ["check", str(show), "--no-images"])
    assert refused.exit_code == 2 and "use --allow-outside" in refused.output, refused.output
    allowed = CliRunner().invoke(cli, ["check", str(show), "--no-images", "--allow-outside"])
    assert allowed.exit_code in (0, 1), allowed.output
    assert "6 cues" in allowed.output


def test_raw_channel_blocks_of_a_qlc_import_light_nothing(tmp_path, shared):
    """surfacetesting.qxw against the shared QLC+ library: 133 of its 136 fixtures have no
    definition and are patched as raw blocks (generic/raw-N, no light). Their model has no
    dimmer, so check read each as full on: cues 1 and 2 (every drawn fixture dark) were
    'dark_stage: cue 1 has light on but no mark gets useful light'. A raw block's light is
    unknown: off to the checks, and never named as never lit."""
    root = Path(__file__).resolve().parents[2]
    ws = shared / "qlcplus-workspaces" / "surfacetesting.qxw"
    if not ws.is_file():
        pytest.skip(f"QLC+ workspace not found at {ws}")
    shutil.copytree(root / "venues" / "demo", tmp_path / "venues" / "demo")
    show = tmp_path / "cues" / "surf.yaml"
    r = CliRunner().invoke(cli, ["show", "import-qxw", str(ws), "-o", str(show), "--venue",
                                 str(tmp_path / "venues" / "demo"), "--fixtures", str(shared / "libraries" / "qlcplus")])
    assert r.exit_code == 0, r.output
    raw = {line.split("fixture: ")[1].split(",")[0] for line in show.read_text().splitlines()
           if "profile: generic/raw-" in line}
    assert len(raw) == 133
    out = tmp_path / "r.json"
    r = CliRunner().invoke(cli, ["check", str(show), "--no-images", "--allow-outside", "--json", str(out)])
    assert r.exit_code in (0, 1), r.output
    problems = json.loads(out.read_text())["problems"]
    assert not [p for p in problems if p["kind"] == "dark_stage" and p["cue"] in ("1", "2")], problems
    assert not [p for p in problems if p["fixture"] in raw]
    # the cues where drawn fixtures are lit are still judged
    assert [p["cue"] for p in problems if p["kind"] == "dark_stage"] == ["3", "4", "5"]


def test_a_recording_named_showrec_that_is_not_one(tmp_path, shared):
    """A .showrec timeline was opened by the .showrec reader alone: an empty file, or OLA's
    single_uni sample copied to act1.showrec (which `timeline info` reads by its content),
    ended check (and render) in a NotMine traceback."""
    sample = shared / "ola" / "examples" / "testdata" / "single_uni"
    if not sample.is_file():
        pytest.skip(f"OLA sample not found at {sample}")
    rec = tmp_path / "recordings" / "act1.showrec"
    rec.parent.mkdir(parents=True)
    shutil.copyfile(sample, rec)
    show = make_project(tmp_path, "", header=HEAD, extra="timeline: ../recordings/act1.showrec\n")
    out = tmp_path / "r.json"
    r = check(show, "--json", out, "--no-images")
    assert r.exit_code in (0, 1), r.output
    assert json.loads(out.read_text())["summary"]["frames"] == 191  # 19.062 s of OLA show at 10 fps
    rec.write_bytes(b"")
    r = check(show, "--no-images")
    assert r.exit_code == 2 and "Traceback" not in r.output, r.output
    assert r.output.strip().endswith("act1.showrec: file is empty (0 bytes), expected a timeline "
                                     "(.showrec, pcap, OLA show, CSV)"), r.output
    assert r.output.count("\n") == 1


def test_a_desk_handing_over_to_its_backup_in_a_recording(tmp_path):
    """check streams a .showrec once (the sampler's pass feeds the DMX scan): a desk lost
    while its backup goes on is a dmx_gap; one that terminated its stream handed over."""
    from showrender.formats.showrec import ShowrecWriter
    from showrender.model.timeline import Count

    slots = bytearray(512)
    slots[0:2] = b"\xff\xff"
    desk, backup = "sacn:" + "0a" * 16 + "|FOH Desk", "sacn:" + "0b" * 16 + "|Backup"
    frames = sorted([Frame(int(i * 5e4), 1, bytes(slots), source=desk, priority=150) for i in range(41)]
                    + [Frame(int(i * 5e4), 1, bytes(slots), source=backup, priority=100) for i in range(121)],
                    key=lambda f: f.t_us)
    rec = tmp_path / "recordings" / "h.showrec"
    rec.parent.mkdir(parents=True)
    show = make_project(tmp_path, "", header=HEAD, extra="timeline: ../recordings/h.showrec\n")
    out = tmp_path / "r.json"
    for bye, want in (([], 1), ([Count(2_020_000, "sacn_terminated", 1, 1)], 0)):
        with ShowrecWriter(rec, flush_interval_s=None) as w:
            for f in frames:
                w.add_frame(f)
            for c in bye:
                w.add_count(c)
        check(show, "--json", out, "--no-images")
        gaps = [p for p in json.loads(out.read_text())["problems"] if p["kind"] == "dmx_gap"]
        assert len(gaps) == want, gaps
        rec.unlink()
