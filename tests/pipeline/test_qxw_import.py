"""QLC+ workspaces converted to shows: collections, sequences, nested chasers, user fixtures,
more fixtures than lights, and the real workspaces imported, checked and rendered."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from showrender.errors import FormatError
from showrender.formats.qlc_qxw import read_workspace
from showrender.formats.show_yaml import read_show
from showrender.formats.venue_json import read_venue_json
from showrender.pipeline.playback import DmxShow, fixture_models
from showrender.pipeline.qxw_import import workspace_show
from showrender.pipeline.show_render import RenderOptions, prepare, render_show

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "venues" / "demo"

# Two dimmer packs of 2 channels (channel 0 of each an intensity), a user fixture whose
# definition nobody has, scenes, a collection of two scenes, a sequence, a nested chaser,
# an RGB matrix and an audio function in the cue list.
WS = """<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE Workspace>
<Workspace xmlns="http://www.qlcplus.org/Workspace">
 <Creator><Name>Q Light Controller Plus</Name><Version>4.12.0</Version></Creator>
 <Engine>
  <Fixture><Manufacturer>Generic</Manufacturer><Model>Generic</Model><Mode>1 Channel</Mode>
   <ID>0</ID><Name>A</Name><Universe>0</Universe><Address>0</Address><Channels>2</Channels></Fixture>
  <Fixture><Manufacturer>Nobody</Manufacturer><Model>Homemade Bar</Model><Mode>7ch</Mode>
   <ID>1</ID><Name>Bar</Name><Universe>0</Universe><Address>10</Address><Channels>7</Channels></Fixture>
  <Function ID="1" Type="Scene" Name="low"><Speed FadeIn="0" FadeOut="0" Duration="0"/>
   <FixtureVal ID="0">0,100,1,10</FixtureVal><FixtureVal ID="1">0,1,6,77</FixtureVal></Function>
  <Function ID="2" Type="Scene" Name="high"><Speed FadeIn="0" FadeOut="0" Duration="0"/>
   <FixtureVal ID="0">0,50,1,200</FixtureVal></Function>
  <Function ID="3" Type="Collection" Name="both"><Step Number="0">1</Step><Step Number="1">2</Step></Function>
  <Function ID="4" Type="Sequence" Name="seq" BoundScene="1"><Speed FadeIn="0" FadeOut="0" Duration="0"/>
   <SpeedModes FadeIn="PerStep" FadeOut="PerStep" Duration="PerStep"/>
   <Step Number="0" FadeIn="0" Hold="700" FadeOut="0" Values="4">0:1,33:1:6,9</Step>
   <Step Number="1" FadeIn="200" Hold="300" FadeOut="0" Values="4">0:0,255</Step></Function>
  <Function ID="5" Type="Chaser" Name="inner"><Speed FadeIn="0" FadeOut="0" Duration="500"/>
   <SpeedModes FadeIn="Default" FadeOut="Default" Duration="Common"/>
   <Step Number="0" FadeIn="0" Hold="0" FadeOut="0">2</Step>
   <Step Number="1" FadeIn="0" Hold="0" FadeOut="0">1</Step></Function>
  <Function ID="6" Type="RGBMatrix" Name="sparkle"><Speed FadeIn="0" FadeOut="0" Duration="50"/>
   <Algorithm Type="Script">TwinkleFox</Algorithm><FixtureGroup>3</FixtureGroup></Function>
  <Function ID="7" Type="Audio" Name="song"><Speed FadeIn="0" FadeOut="0" Duration="0"/><Source>intro.mp3</Source></Function>
  <Function ID="8" Type="Chaser" Name="Master Cue List"><Speed FadeIn="0" FadeOut="0" Duration="4294967294"/>
   <SpeedModes FadeIn="PerStep" FadeOut="PerStep" Duration="Common"/>
   <Step Number="0" FadeIn="1000" Hold="0" FadeOut="500" Note="Q1">3</Step>
   <Step Number="1" FadeIn="0" Hold="0" FadeOut="0" Note="Q2">4</Step>
   <Step Number="2" FadeIn="250" Hold="0" FadeOut="0" Note="Q3">5</Step>
   <Step Number="3" FadeIn="0" Hold="0" FadeOut="0" Note="Q4">6</Step>
   <Step Number="4" FadeIn="0" Hold="0" FadeOut="0" Note="Q5">7</Step>
   <Step Number="5" FadeIn="0" Hold="0" FadeOut="0" Note="Q6">6</Step>
  </Function>
 </Engine>
</Workspace>
"""


def project(tmp_path, lights=(("L1", (0, 0, 4)), ("L2", (1, 0, 4)))):
    from synthetic import make_floor_venue

    make_floor_venue(tmp_path / "venues" / "floor", 24, 16, lights=list(lights))
    (tmp_path / "cues").mkdir()
    return tmp_path


def imported(tmp_path, text=WS, lights=("L1", "L2"), chaser=None, folders=(), **kw):
    root = project(tmp_path)
    (root / "ws.qxw").write_text(text)
    out = root / "cues" / "ws.yaml"
    show_text, warnings = workspace_show(read_workspace(root / "ws.qxw"), out, root / "venues" / "floor", chaser,
                                         list(folders), list(lights), **kw)
    out.write_text(show_text)
    return read_show(out, allow_outside=True), warnings


def test_collections_sequences_and_nested_chasers_become_cues(tmp_path):
    show, warnings = imported(tmp_path, fps=10)
    labels = [c.label for c in show.cues]
    # the cue list (most steps) is the default; the nested chaser runs once in place of its step
    assert labels == ["Q1", "Q2 / seq 1", "Q2 / seq 2", "Q3 / high", "Q3 / low"]
    q1 = show.cues[0]
    # collection: intensity (channel 0) highest takes precedence, the other channel the later scene
    assert q1.levels["a.1"].dmx == {1: 100} and q1.levels["a.2"].dmx == {1: 200}
    assert (q1.up, q1.down) == (1.0, 0.0)
    # sequence steps: the bound scene's channels at 0 unless the step stores them
    s1, s2 = show.cues[1], show.cues[2]
    assert s1.levels["a.1"].dmx == {1: 0} and s1.levels["a.2"].dmx == {1: 33}
    assert s1.levels["bar"].dmx == {1: 0, 7: 9} and (s1.up, s1.hold) == (0.0, 0.7)
    assert s2.levels["a.1"].dmx == {1: 255} and (s2.up, s2.hold) == (0.2, 0.3)   # hold = 4.12's Hold
    # nested chaser: the step's fade in starts it, then its own common duration per step
    n1, n2 = show.cues[3], show.cues[4]
    assert (n1.up, n1.hold, n2.up, n2.hold) == (0.25, 0.25, 0.0, 0.5)
    assert n1.levels["a.1"].dmx == {1: 50} and n2.levels["a.1"].dmx == {1: 100}
    # one warning per left-out function, saying what it held
    matrix = [w for w in warnings if "RGBMatrix 'sparkle'" in w]
    assert len(matrix) == 1 and "TwinkleFox" in matrix[0]
    assert any("Audio 'song'" in w and "intro.mp3" in w for w in warnings)
    assert any("1 step times are infinite" in w for w in warnings)  # Q1 (Q2, Q3 run their own times)


def test_a_user_fixture_is_patched_as_raw_channels_and_played(tmp_path):
    show, warnings = imported(tmp_path, fps=10)
    bar = next(fx for fx in show.patch if fx.id == "bar")
    assert (bar.profile, bar.mode, bar.address, bar.light) == ("generic/raw-7", "7 channels", 11, None)
    raw = [w for w in warnings if "raw channel blocks" in w]
    assert len(raw) == 1 and "Bar (Nobody Homemade Bar, 7 ch: no definition)" in raw[0]
    spec = read_venue_json(show.venue)
    d = DmxShow(show, fixture_models(show, {l.id: l.position for l in spec.lights}))
    assert d.state_at(d.fade_end[1] + 0.01)[1][10:17] == bytes([0, 0, 0, 0, 0, 0, 9])  # its DMX is played
    prep = prepare(show, RenderOptions(progress=False))
    assert prep.frame_count > 0


def test_a_definition_the_qxf_reader_refuses_makes_a_raw_block_with_the_reason(tmp_path):
    folder = tmp_path / "defs"
    folder.mkdir()
    (folder / "bar.qxf").write_text('<?xml version="1.0"?><FixtureDefinition xmlns="http://www.qlcplus.org/'
                                    'FixtureDefinition"><Manufacturer>Nobody</Manufacturer><Model>Homemade Bar'
                                    '</Model><Channel Name="x"><Capability Min="0" Max="oops">?</Capability>'
                                    '</Channel></FixtureDefinition>')
    show, warnings = imported(tmp_path / "p", folders=[folder])
    assert next(fx for fx in show.patch if fx.id == "bar").profile == "generic/raw-7"
    raw = next(w for w in warnings if "raw channel blocks" in w)
    assert "Bar (Nobody Homemade Bar, 7 ch: definition refused: " in raw and "bar.qxf" in raw


def test_more_fixtures_than_lights_and_lights_chosen(tmp_path):
    show, warnings = imported(tmp_path, lights=["L1"])
    assert [(fx.id, fx.light) for fx in show.patch] == [("a.1", "L1"), ("a.2", None), ("bar", None)]
    assert any("1 fixtures patched without a venue light" in w and "a.2" in w for w in warnings)
    show, warnings = imported(tmp_path / "b", lights=["-", "L1"])
    assert [(fx.id, fx.light) for fx in show.patch] == [("a.1", None), ("a.2", "L1"), ("bar", None)]
    assert not any("without a venue light" in w for w in warnings)


def test_a_chaser_that_runs_itself_and_steps_that_set_nothing(tmp_path):
    loop = WS.replace('<Step Number="1" FadeIn="0" Hold="0" FadeOut="0">1</Step></Function>',
                      '<Step Number="1" FadeIn="0" Hold="0" FadeOut="0">5</Step></Function>')
    show, warnings = imported(tmp_path, loop, chaser="inner")
    assert [c.label for c in show.cues] == ["high"]
    assert any("runs itself" in w for w in warnings)
    # a collection whose member chaser runs the collection again
    ring = WS.replace('<Step Number="1" FadeIn="0" Hold="0" FadeOut="0">1</Step></Function>',
                      '<Step Number="1" FadeIn="0" Hold="0" FadeOut="0">9</Step></Function>').replace(
        '</Engine>', '<Function ID="9" Type="Collection" Name="ring"><Step Number="0">5</Step>'
                     '<Step Number="1">1</Step></Function></Engine>')
    show, warnings = imported(tmp_path / "c", ring, chaser="inner")
    assert [c.label for c in show.cues] == ["high", "ring"] and any("'inner' runs itself" in w for w in warnings)
    empty = WS.replace('<FixtureVal ID="0">0,50,1,200</FixtureVal>', '')
    with pytest.raises(FormatError, match="no step of chaser 'empty' sets a level"):
        imported(tmp_path / "b", empty.replace('Name="inner"', 'Name="empty"').replace(
            '<Step Number="1" FadeIn="0" Hold="0" FadeOut="0">1</Step></Function>', '</Function>'), chaser="empty")


LIBRARY = ("libraries", "qlcplus")
# workspace, chaser (None: the default), cues to render, and what the import must give
REAL = {
    "Lighting": (("qlcplus-workspaces", "Lighting.qxw"), None, "3-4",
                 {"cues": 150, "fixtures": 19, "raw": 0, "chaser": "Master Cue List (Auto Generated)"}),
    "surfacetesting": (("qlcplus-workspaces", "surfacetesting.qxw"), None, "3-4",
                       {"cues": 7, "fixtures": 136, "raw": 133, "chaser": "Full Show"}),
    "Sample-2012": (("qlcplus-workspaces", "Sample-2012-0f39cb44.qxw"), "Group chaser 1", "1-2",
                    {"cues": None, "fixtures": 26, "raw": 0, "chaser": "Group chaser 1"}),
    "Sample": (("qlcplus", "resources", "samples", "Sample.qxw"), "Group chaser 1", "1-2",
               {"cues": None, "fixtures": 26, "raw": 0, "chaser": "Group chaser 1"}),
}


@pytest.mark.parametrize("name", list(REAL))
def test_real_workspaces_import_check_and_render(tmp_path, shared, name):
    parts, chaser, cues, want = REAL[name]
    ws = read_workspace(shared.joinpath(*parts))
    out = tmp_path / "show.yaml"
    text, warnings = workspace_show(ws, out, DEMO, chaser, [shared.joinpath(*LIBRARY)],
                                    [l.id for l in read_venue_json(DEMO / "venue.json").lights], fps=4)
    out.write_text(text)
    assert f"chaser {want['chaser']!r}" in text.splitlines()[0]
    show = read_show(out, allow_outside=True)
    assert len(show.patch) == want["fixtures"]
    if want["cues"] is not None:
        assert len(show.cues) == want["cues"]
    raw = [fx for fx in show.patch if fx.profile.startswith("generic/raw-")]
    assert len(raw) == want["raw"] and all(fx.light is None for fx in raw)
    # never an empty show: the levels the cues set reach the DMX
    assert sum(len(lv.dmx or {}) for c in show.cues for lv in c.levels.values()) > 0
    prep = prepare(show, RenderOptions(progress=False))       # what `show check` runs
    assert prep.frame_count > 0
    lo, hi = (float(x) for x in cues.split("-"))
    summary = render_show(show, RenderOptions(out=tmp_path / "r", progress=False, video=False, scale=1 / 16,
                                              fog_steps=1, cues=(lo, hi)), echo=lambda s: None)
    assert summary.stills == 2
    from showrender.formats.exr import read_exr

    holds = sorted((tmp_path / "r" / "holds").glob("*.exr"))
    assert len(holds) == 2
    energy = [float(np.asarray(read_exr(p)[0], dtype=np.float64).sum()) for p in holds]
    assert max(energy) > 0  # at least one of the two cues lights the stage


def test_qlc3_scenes_and_bus_times_are_imported(shared, tmp_path):
    ws = read_workspace(shared / "qlcplus-workspaces" / "Sample-2012-0f39cb44.qxw")
    assert ws.qlc3 and ws.version == "3.0.7"
    red = ws.functions[0]
    assert red.values[2] == {0: 255, 1: 0, 2: 0, 3: 0, 4: 0, 5: 0}
    assert (red.speed.fade_in, red.speed.fade_out) == (460, 460)  # bus 2 "Led Fade": 23 ticks of 50 Hz
    out = tmp_path / "show.yaml"
    text, warnings = workspace_show(ws, out, DEMO, "Group chaser 1", [shared.joinpath(*LIBRARY)], ["L1"], fps=10)
    cue1 = next(line for line in text.splitlines() if line.startswith("  - {cue: 1,"))
    assert re.search(r"up: 1\.06,", cue1) and "dmx: {1: 255}" in cue1  # bus 0 "Par Fade": 53 ticks
