"""QLC+ workspaces imported as shows: fixtures, scenes, chaser step times."""

from __future__ import annotations

from pathlib import Path

import pytest

from showrender.errors import FormatError
from showrender.formats.qlc_qxw import INFINITE_MS, qxf_index, read_workspace
from showrender.formats.show_yaml import read_show
from showrender.formats.venue_json import read_venue_json
from showrender.pipeline.playback import DmxShow, fixture_models
from showrender.pipeline.qxw_import import workspace_show

ROOT = Path(__file__).resolve().parents[2]

WS = """<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE Workspace>
<Workspace xmlns="http://www.qlcplus.org/Workspace">
 <Engine>
  <Fixture><Manufacturer>Generic</Manufacturer><Model>Generic</Model><Mode>Generic</Mode>
   <ID>0</ID><Name>Pack A</Name><Universe>0</Universe><Address>9</Address><Channels>2</Channels></Fixture>
  <Function Type="Scene" Name="one" ID="1"><Speed FadeIn="500" FadeOut="0" Duration="0"/>
   <FixtureVal ID="0">0,255,1,100</FixtureVal></Function>
  <Function Type="Scene" Name="two" ID="2"><Speed FadeIn="0" FadeOut="0" Duration="0"/>
   <FixtureVal ID="0">1,200</FixtureVal></Function>
  <Function Type="Chaser" Name="list" ID="3"><Speed FadeIn="0" FadeOut="0" Duration="0"/>
   <SpeedModes FadeIn="PerStep" FadeOut="PerStep" Duration="PerStep"/>
   <Step Number="0" FadeIn="1000" FadeOut="2000" Duration="3000">1</Step>
   <Step Number="1" FadeIn="500" FadeOut="0" Duration="4294967294">2</Step>
  </Function>
 </Engine>
</Workspace>
"""


def project(tmp_path):
    from synthetic import make_floor_venue

    make_floor_venue(tmp_path / "venues" / "floor", 24, 16, lights=[("L1", (0, 0, 4)), ("L2", (1, 0, 4))])
    (tmp_path / "cues").mkdir()
    return tmp_path


def test_a_chaser_becomes_a_cue_list(tmp_path):
    root = project(tmp_path)
    (root / "ws.qxw").write_text(WS)
    out = root / "cues" / "ws.yaml"
    text, warnings = workspace_show(read_workspace(root / "ws.qxw"), out, root / "venues" / "floor", "list", [],
                                    ["L1", "L2"], fps=10)
    out.write_text(text)
    show = read_show(out)
    assert [(fx.id, fx.profile, fx.address, fx.light) for fx in show.patch] == [
        ("pack-a.1", "generic/dimmer", 10, "L1"), ("pack-a.2", "generic/dimmer", 11, "L2")]
    c1, c2 = show.cues
    assert (c1.up, c1.down, c1.hold) == (1.0, 0.0, 2.0)          # hold = duration - fade in
    assert c1.levels["pack-a.1"].dmx == {1: 255} and c1.levels["pack-a.2"].dmx == {1: 100}
    assert (c2.up, c2.down, c2.hold) == (0.5, 2.0, 4.5)           # infinite: 5 s, less the fade in
    assert c2.levels["pack-a.1"].dmx == {1: 0}                    # released by the leaving scene
    assert any("infinite" in w for w in warnings)
    spec = read_venue_json(show.venue)
    d = DmxShow(show, fixture_models(show, {l.id: l.position for l in spec.lights}))
    assert d.state_at(3.0)[1][9:11] == bytes([255, 100])
    assert d.state_at(4.0)[1][9:11] == bytes([128, 200])          # 1 s into the 2 s fade out


def test_the_qlcplus_sample_workspace(tmp_path, shared):
    sample = shared / "qlcplus" / "resources" / "samples" / "Sample.qxw"
    ws = read_workspace(sample)
    assert len(ws.fixtures) == 13 and len(ws.chasers()) == 13
    root = project(tmp_path)
    out = root / "cues" / "sample.yaml"
    text, warnings = workspace_show(ws, out, root / "venues" / "floor", "Group chaser 1",
                                    [shared / "qlcplus" / "resources" / "fixtures"], ["L1", "L2"])
    out.write_text(text)
    show = read_show(out, allow_outside=True)
    assert len(show.patch) == 26 and len(show.cues) == 4
    assert [c.label for c in show.cues] == ["par g1", "par g2", "par g3", "par g4"]
    assert show.cues[0].levels["6-ch-dimmer-1.1"].dmx == {1: 255} and show.cues[0].up == 1.0
    with pytest.raises(FormatError, match="no chaser 'nope'"):
        workspace_show(ws, out, root / "venues" / "floor", "nope", [], [])


def test_entities_are_refused(tmp_path):
    bad = tmp_path / "x.qxw"
    bad.write_text('<?xml version="1.0"?><!DOCTYPE Workspace [<!ENTITY a "b">]><Workspace><Engine/></Workspace>')
    with pytest.raises(FormatError, match="unsafe XML"):
        read_workspace(bad)


def test_an_efx_step_becomes_a_cue_with_an_effect(tmp_path, shared):
    """The sample's 'SC Pan' chaser with its 'SC Circle 1' EFX put in as a step: the EFX's
    six scanners get a circle of QLC+'s size and cycle time, and the next step stops it."""
    sample = (shared / "qlcplus" / "resources" / "samples" / "Sample.qxw").read_text()
    step = '<Step Duration="0" Number="1" FadeOut="0" FadeIn="0">85</Step>'
    assert step in sample
    root = project(tmp_path)
    (root / "ws.qxw").write_text(sample.replace(
        step, '<Step Duration="0" Number="1" FadeOut="0" FadeIn="0">67</Step>\n' + step.replace('Number="1"', 'Number="2"')))
    ws = read_workspace(root / "ws.qxw")
    efx = ws.functions[67].efx
    assert (efx.algorithm, efx.width, efx.height, efx.x_offset, len(efx.fixtures)) == ("Circle", 50, 50, 127, 6)
    out = root / "cues" / "efx.yaml"
    text, warnings = workspace_show(ws, out, root / "venues" / "floor", "SC Pan",
                                    [shared / "qlcplus" / "resources" / "fixtures"], ["L1", "L2"])
    out.write_text(text)
    show = read_show(out, allow_outside=True)
    assert [c.label for c in show.cues] == ["SC Pan 1", "SC Circle 1", "SC Pan 2", "SC Pan 3"]
    circle, after = show.cues[1], show.cues[2]
    assert len(circle.effects) == 6 and set(after.effects.values()) == {None}
    spec = read_venue_json(show.venue)
    models = fixture_models(show, {l.id: l.position for l in spec.lights})
    fid = "djscan250-1"
    e = circle.effects[fid]
    assert e.shape == "circle" and e.period_s == 20.0
    assert e.width_deg == pytest.approx(2 * 50 / 255 * models[fid].pan_range, abs=1e-3)
    d = DmxShow(show, models)
    assert d.moving_at(d.fade_start[1] + 0.1) and not d.moving_at(d.fade_start[2] + 0.1)


@pytest.mark.parametrize("encoding, why", [("x-mac-roman", "unknown encoding"), ("shift_jis", "multi-byte")])
def test_an_undecodable_encoding_is_one_error(tmp_path, encoding, why):
    bad = tmp_path / "x.qxw"
    bad.write_text(f'<?xml version="1.0" encoding="{encoding}"?><Workspace><Engine/></Workspace>')
    with pytest.raises(FormatError, match=f"x.qxw: line 1: cannot decode the XML: .*{why}"):
        read_workspace(bad)


def test_qlcplus_4_12_steps_sequences_and_left_out_functions(shared):
    """Lighting.qxw (QLC+ 4.12): steps carry Hold, not Duration; Sequence steps store their values."""
    ws = read_workspace(shared / "qlcplus-workspaces" / "Lighting.qxw")
    assert ws.version == "4.12.0" and not ws.qlc3
    seq = ws.functions[501]
    assert seq.kind == "Sequence" and seq.bound_scene == 28 and len(seq.steps) == 1
    step = seq.steps[0]
    assert (step.speed.fade_in, step.speed.duration) == (0, 7500)          # Hold="7500"
    assert step.values[0] == {1: 23, 2: 255} and step.values[22] == {0: 118}
    # Values="39" counts the bound scene's channels; QLC+ writes only the 25 that are not 0
    assert sum(len(v) for v in step.values.values()) == 25
    assert sum(len(v) for v in ws.functions[28].values.values()) == 39
    cue_list = ws.functions[270]
    assert len(cue_list.steps) == 121 and cue_list.steps[0].note == "LFX1"
    assert cue_list.speed.duration == INFINITE_MS and cue_list.speed_modes["Duration"] == "Common"
    show = ws.functions[500]
    assert show.kind == "Show" and show.detail == "a timeline of 11 tracks and 75 items"
    assert ws.functions[54].detail.startswith("the audio file 'AUDIO FILES/MUSIC/")


def test_a_qxf_index_finds_the_library_definitions(shared):
    index = qxf_index([shared / "libraries" / "qlcplus"])
    assert len(index) > 1500
    assert index[("Showtec", "LED Par 56")].name == "Showtec-LED-Par-56.qxf"
