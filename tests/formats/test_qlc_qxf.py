"""QLC+ fixture definitions: names matched as QLC+ matches them, every channel preset, warnings."""

from __future__ import annotations

import re

import pytest

from showrender.dmx.model import BeamTarget, FixtureModel
from showrender.formats import qlc_qxf

# every channel preset of QLCChannel::Preset (QLC+ 4.12+, engine/src/qlcchannel.h), without Custom
# and LastPreset; docs/fixtures.md lists what each becomes
QLC_PRESETS = """
IntensityMasterDimmer IntensityMasterDimmerFine IntensityDimmer IntensityDimmerFine IntensityRed IntensityRedFine
IntensityGreen IntensityGreenFine IntensityBlue IntensityBlueFine IntensityCyan IntensityCyanFine IntensityMagenta
IntensityMagentaFine IntensityYellow IntensityYellowFine IntensityAmber IntensityAmberFine IntensityWhite
IntensityWhiteFine IntensityUV IntensityUVFine IntensityIndigo IntensityIndigoFine IntensityLime IntensityLimeFine
IntensityHue IntensityHueFine IntensitySaturation IntensitySaturationFine IntensityLightness IntensityLightnessFine
IntensityValue IntensityValueFine PositionPan PositionPanFine PositionTilt PositionTiltFine PositionXAxis
PositionYAxis SpeedPanSlowFast SpeedPanFastSlow SpeedTiltSlowFast SpeedTiltFastSlow SpeedPanTiltSlowFast
SpeedPanTiltFastSlow ColorMacro ColorWheel ColorWheelFine ColorRGBMixer ColorCTOMixer ColorCTCMixer ColorCTBMixer
GoboWheel GoboWheelFine GoboIndex GoboIndexFine ShutterStrobeSlowFast ShutterStrobeFastSlow ShutterIrisMinToMax
ShutterIrisMaxToMin ShutterIrisFine BeamFocusNearFar BeamFocusFarNear BeamFocusFine BeamZoomSmallBig
BeamZoomBigSmall BeamZoomFine PrismRotationSlowFast PrismRotationFastSlow NoFunction
""".split()
# presets with nothing physical to map to: HSL/HSV mixing and wheels whose file lists no slots
UNMODELLED = {"IntensityHue", "IntensitySaturation", "IntensityLightness", "IntensityValue", "ColorMacro",
              "ColorWheel", "GoboWheel", "ColorRGBMixer"}


def _lib(shared, rel):
    return shared / "libraries" / "qlcplus" / rel


def test_names_with_a_trailing_space_match_exactly_as_qlc_does(shared):
    """Library files name a channel 'Red ' (definition and mode alike); the reader stripped
    the mode's text only, and refused the file whole."""
    prof = qlc_qxf.read(_lib(shared, "Elation/Elation-OPTI-TRI-30.qxf"))
    assert [mc.name for mc in prof.mode("3 Channel").channels][:1] == ["Red "]
    prof = qlc_qxf.read(_lib(shared, "Martin/Martin-ERA-300-Profile.qxf"))  # 'Dimmer Fine '
    mode = prof.mode("21 Channel")
    assert mode.bytes_of("Dimmer")[1:] == [2] and not prof.warnings
    # a name defined twice: the first definition, as QLC+'s lookup finds it
    prof = qlc_qxf.read(_lib(shared, "Stairville/Stairville-LED-PAR56-MKII-RGBA.qxf"))
    assert any("'Mode' defined twice" in w for w in prof.warnings)


def test_every_library_file_with_a_spaced_channel_name_loads(shared):
    spaced = []
    for path in sorted((shared / "libraries" / "qlcplus").rglob("*.qxf")):
        text = path.read_text(encoding="utf-8", errors="replace")
        if re.search(r'<Channel Name="(\s[^"]*|[^"]*\s)"', text):
            spaced.append(path.name)
            prof = qlc_qxf.read(path)
            assert all(m.footprint for m in prof.modes)
    assert len(spaced) >= 15, spaced


def _preset_file(tmp_path, preset):
    p = tmp_path / f"{preset}.qxf"
    p.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE FixtureDefinition>
<FixtureDefinition xmlns="http://www.qlcplus.org/FixtureDefinition">
 <Manufacturer>Test</Manufacturer><Model>{preset}</Model><Type>Other</Type>
 <Channel Name="A" Preset="{preset}"/>
 <Mode Name="m"><Channel Number="0">A</Channel></Mode>
 <Physical><Lens DegreesMin="10" DegreesMax="40"/><Focus PanMax="540" TiltMax="270"/></Physical>
</FixtureDefinition>""")
    return p


@pytest.mark.parametrize("preset", QLC_PRESETS)
def test_every_qlc_channel_preset_is_mapped(tmp_path, preset):
    prof = qlc_qxf.read(_preset_file(tmp_path, preset))
    caps = [c for ch in prof.channels.values() for c in ch.capabilities]
    kinds = {c.type for c in caps}
    base = preset[:-4] if preset.endswith("Fine") else preset
    if base in UNMODELLED:
        assert kinds == {"Generic"} and prof.warnings, (preset, kinds)
    else:
        assert "Generic" not in kinds and not prof.warnings, (preset, kinds, prof.warnings)
    FixtureModel(prof).evaluate(bytes([0])), FixtureModel(prof).evaluate(bytes([255]))


def test_shutter_strobe_preset_strobes_slow_to_fast_and_is_open_at_zero(shared):
    prof = qlc_qxf.read(_lib(shared, "TSSS/TSSS-XL35.qxf"))  # Strobe Speed: ShutterStrobeSlowFast
    m = FixtureModel(prof)
    off = m.mode.bytes_of("Strobe Speed")[0]
    dmx = bytearray(m.defaults())
    assert m.evaluate(dmx).shutter == "open"
    dmx[off] = 255
    fast = m.evaluate(dmx)
    dmx[off] = 1
    slow = m.evaluate(dmx)
    assert fast.shutter == slow.shutter == "strobe" and fast.strobe_hz > slow.strobe_hz > 0


def test_a_position_channel_with_several_ranges_maps_linearly_and_heads_move_together(shared):
    prof = qlc_qxf.read(_lib(shared, "Martin/Martin-EFX-600.qxf"))  # Tilt ranges 0-1, 2-63, ...
    m = FixtureModel(prof, "Normal")
    state = m.evaluate(m.encode(BeamTarget(tilt_deg=90))[0])
    assert state.tilt_deg == pytest.approx(90, abs=m.tilt_range / 255)
    prof = qlc_qxf.read(_lib(shared, "American_DJ/American-DJ-Event-Bar-Q4.qxf"))  # four heads
    m = FixtureModel(prof, "12 Channel Mode")
    dmx, _ = m.encode(BeamTarget(pan_deg=90))
    pans = [dmx[m.mode.bytes_of(f"Pan (Head {i})")[0]] for i in range(1, 5)]
    assert len(set(pans)) == 1 and m.evaluate(dmx).pan_deg == pytest.approx(90, abs=m.pan_range / 255)


def test_intensity_group_ranges_read_by_their_text(shared):
    prof = qlc_qxf.read(_lib(shared, "Contest/Contest-Tri4U.qxf"))  # Black-out / Dimmer / Strobe / Full-on
    m = FixtureModel(prof, "4 Ch mode")
    state = m.evaluate(m.encode(BeamTarget(intensity=1.0))[0])
    assert state.intensity * state.shutter_factor() == pytest.approx(1.0)
    ch = prof.channels["Dimmer & Strobe"]
    assert [c.type for c in ch.capabilities] == ["Intensity", "Intensity", "ShutterStrobe", "Intensity"]


def test_a_mode_channel_filed_under_intensity_is_no_dimmer(shared):
    """Eurolite LED PAR56 (the definition Sample.qxw patches): channel 6 "Mode" is filed under
    Intensity with 0-31 "Dimmer" (the manual RGB mode), 32-63 "Decreasing brightness"... Read as a
    fader, 0-31 was a dimmer at 0 %, so the workspace's red scene (255,0,0,0,0,0) rendered black and
    `check` called the pars never lit. beamZ LCB-252's "Auto Program" 0-15 "Off" was a blackout."""
    prof = qlc_qxf.read(shared / "qlcplus/resources/fixtures/Eurolite/Eurolite-LED-PAR56.qxf")
    assert [c.type for c in prof.channels["Mode"].capabilities][:3] == ["NoFunction", "Generic", "Generic"]
    m = FixtureModel(prof, "Mode 1")
    red = m.evaluate(bytes([255, 0, 0, 0, 0, 0]))
    assert red.intensity * red.shutter_factor() == pytest.approx(1.0) and red.color == pytest.approx((1.0, 0, 0))
    beamz = FixtureModel(qlc_qxf.read(_lib(shared, "beamZ/beamZ-LCB-252.qxf")), "6 Ch.")
    state = beamz.evaluate(beamz.encode(BeamTarget(intensity=1.0))[0])
    assert state.intensity * state.shutter_factor() * min(state.color) > 0.3, state
    # what stays: a dimmer whose name has "mode" in brackets, and a light switched off by a setting
    shocker = qlc_qxf.read(_lib(shared, "Chauvet/Chauvet-Shocker-90-IRC-QRG.qxf"))
    assert "Intensity" in [c.type for c in shocker.channels["Dimmer (5ch mode)"].capabilities]
    bar = qlc_qxf.read(_lib(shared, "Stairville/Stairville-LED-BAR-240-8-RGB.qxf"))
    off = bar.channels["2-channel DMX mode - 1. Channel"].capabilities[0]  # 0-7 "LEDs off"
    assert off.type == "Intensity" and off.props["brightness"][0].number == 0.0


def test_a_colour_wheel_named_only_in_its_texts_filters_the_beam(shared):
    """Futurelight DJScan250 (Sample.qxw's scanners): the colour channel lists "White", "Dark Blue",
    "Pink", ..., "Cherry Red" with no Res1 colours. They were Generic: every slot rendered white
    and `color: "#ff0000"` warned that the fixture cannot make colours."""
    prof = qlc_qxf.read(shared / "qlcplus/resources/fixtures/Futurelight/Futurelight-DJScan250.qxf")
    m = FixtureModel(prof, "Mode 1")
    dmx = bytearray(m.encode(BeamTarget(intensity=1.0))[0])
    assert m.evaluate(dmx).color == pytest.approx((1.0, 1.0, 1.0))  # 0-18 "White": open
    dmx[2] = 27  # 19-35 "Dark Blue"
    blue = m.evaluate(dmx).color
    assert blue[2] > 0.9 and max(blue[:2]) < 0.05, blue
    dmx, warnings = m.encode(BeamTarget(intensity=1.0, color="#ff0000"))
    assert dmx[2] == 127 and not warnings  # 127 "Cherry Red"
    assert m.evaluate(dmx).color == pytest.approx((1.0, 0.0, 0.0))
    # a text naming no single colour stays a setting of the wheel
    assert [c.type for c in prof.channels["Colour"].capabilities][-2:] == ["Generic", "Generic"]  # rainbows


def test_a_frost_or_iris_pulse_is_not_the_shutter(shared):
    """QLC+'s Robe Robin T1 Profile files its frost and iris pulses with shutter presets ("Frost"
    54-63 "Close Pulse", Preset PulseSlowToFast). They were read as shutter strobes: `strobe_hz: 5`
    went to the frost channel (the first such channel of the mode), so the rig's frost pulsed
    while the shutter stayed open."""
    prof = qlc_qxf.read(shared / "libraries/qlcplus/Robe/Robe-Robin-T1-Profile.qxf")
    for name in ("Frost", "Iris"):
        pulses = [c for c in prof.channels[name].capabilities if "Pulse" in c.comment]
        assert pulses and all(c.type == "Generic" for c in pulses)
    m = FixtureModel(prof, "1")
    dmx, warnings = m.encode(BeamTarget(intensity=1.0, strobe_hz=5.0))
    frost, shutter = (m.mode.bytes_of(k)[0] for k in ("Frost", "Shutter"))
    assert not warnings and dmx[frost] == 0 and 64 <= dmx[shutter] <= 95  # 64-95 "Strobe %"
    assert m.evaluate(dmx).shutter == "strobe"


@pytest.mark.parametrize("rel, mode", [
    ("Robe/Robe-Robin-T1-Profile.qxf", "1"),             # 0-19 "Open", 20-127 "Prism"
    ("Robe/Robe-ColorSpot-700E-AT.qxf", None),
])
def test_a_prism_channel_open_range_takes_the_prism_out(shared, rel, mode):
    """A Prism-group channel's "Open" range (no word "prism" in it) was Generic, so `prism: false`
    found no value taking the prism out ("no prism channel") and a prism once in stayed in: 179
    library modes, 19 now (files whose first range is "Reserved", "Stop" or a second prism)."""
    m = FixtureModel(qlc_qxf.read(shared / "libraries/qlcplus" / rel), mode)
    dmx, warnings = m.encode(BeamTarget(intensity=1.0, prism=True))
    assert m.evaluate(dmx).prism_facets >= 2 and not warnings
    dmx, warnings = m.encode(BeamTarget(prism=False), dmx)
    assert m.evaluate(dmx).prism_facets == 0 and not warnings


@pytest.mark.parametrize("rel, mode", [
    ("Ayrton/Ayrton-Domino-LT.qxf", "Standard"),                   # "Frost 1" 0-255 "0-100%"
    ("Chauvet/Chauvet-Maverick-MK3-Profile-CX.qxf", "38 Channel"),  # likewise
])
def test_a_frost_range_written_as_percentages_runs_as_written(shared, rel, mode):
    """"0-100%" names no end in words and its bare 0 matched neither, so the "100%" was read as
    the end named first: the frost ran from full at 0 to none at 255, and `frost: 0` put full frost
    in (24 library frost channels: "0-100%", "Frost (0 to 100%)", "0~100%", "Frost1 0->100%")."""
    prof = qlc_qxf.read(shared / "libraries/qlcplus" / rel)
    cap = prof.channels["Frost 1"].capabilities[0]
    assert [e.number for e in cap.props["frostIntensity"]] == [0.0, 100.0]
    m = FixtureModel(prof, mode)
    assert m.evaluate(bytes(m.mode.footprint)).frost == 0.0
    for want in (0.0, 1.0):
        assert m.evaluate(m.encode(BeamTarget(frost=want))[0]).frost == pytest.approx(want)


@pytest.mark.parametrize("rel, channel, value, frost", [
    ("Clay_Paky/Clay-Paky-Alpha-Spot-575-HPE.qxf", "Frost", 200, 1.0),     # 189-255 "Heavy frost"
    ("Clay_Paky/Clay-Paky-Alpha-Spot-575-HPE.qxf", "Frost", 100, 1 / 3),   # 63-125 "Light frost"
    ("Clay_Paky/Clay-Paky-Alpha-Beam-1500.qxf", "Light Frost", 200, 1.0),  # 128-255 "Frost Inserted"
    ("Ayrton/Ayrton-Rivale-Profile.qxf", "Frost2 heavy", 255, 1.0),        # "Frost off…high"
    ("Elation/Elation-Platinum-Beam-5R.qxf", "Frost", 200, 1.0),           # 128-255 "Enable frost"
])
def test_frost_channels_and_ranges_named_for_their_filter_are_frost(shared, rel, channel, value, frost):
    """Channels named for their frost filter ("Light Frost", "Frost2 heavy") were not read as
    frosts, nor ranges named by strength ("Heavy frost") or as switches ("Enable frost"): all were
    Generic, so the beam never softened and `frost: 1` warned "no frost channel" (modes with a
    frost-named channel and a frost: 203 of 259 in the library, 231 now)."""
    prof = qlc_qxf.read(shared / "libraries/qlcplus" / rel)
    m = FixtureModel(prof, None)
    dmx = bytearray(m.mode.footprint)
    dmx[m.mode.bytes_of(channel)[0]] = value
    assert m.evaluate(dmx).frost == pytest.approx(frost)
    out, warnings = m.encode(BeamTarget(frost=0.0), dmx)
    assert m.evaluate(out).frost == 0.0 and not warnings


def test_qlc_plus_open_gobo_image_is_the_open_slot(shared):
    """QLC+ marks a gobo wheel's open position with its own image "Others/open.svg" (434 ranges of
    the library, 235 files). It was read as a gobo named "open" without an image: 450 modes had a
    gobo in the beam at 0 and the render and check warned that gobo "open" has no image."""
    from showrender.dmx.model import imageless_gobo_slots

    prof = qlc_qxf.read(shared / "libraries/qlcplus/Robe/Robe-Robin-600E-Spot.qxf")  # "Static Gobos" 0-7
    assert not any(label == "open" for _, _, label in imageless_gobo_slots(prof))
    m = FixtureModel(prof, None)
    assert m.evaluate(m.defaults()).gobos == ()
    dmx, warnings = m.encode(BeamTarget(gobo="gobo00024"))
    assert m.evaluate(dmx).gobos[0].name == "gobo00024" and not warnings
    dmx, warnings = m.encode(BeamTarget(gobo="open"), dmx)
    assert m.evaluate(dmx).gobos == () and not warnings


def test_a_strobe_range_without_a_preset_takes_its_rate_from_its_text(shared):
    """The Martin Acrobat's "Dimmer, Strobe, Reset" 170-229 "Strobe, fast to slow" has no preset:
    it was a strobe of no stated rate, so `strobe_hz: 5` found nothing to solve and warned "no
    strobe channel" (233 library modes; 82 now). Contest's Tri4U "No strobe" strobed."""
    m = FixtureModel(qlc_qxf.read(shared / "libraries/qlcplus/Martin/Martin-Acrobat.qxf"), "6-Channel")
    cap = next(c for c in m.profile.channels["Dimmer, Strobe, Reset"].capabilities if c.dmx_range == (170, 229))
    assert [e.keyword for e in cap.props["speed"]] == ["fast", "slow"]
    dmx, warnings = m.encode(BeamTarget(strobe_hz=5.0))  # its dimmer shares the channel
    state = m.evaluate(dmx)
    assert not warnings and state.shutter == "strobe" and 170 <= dmx[0] <= 229
    assert state.strobe_hz == pytest.approx(5.0, abs=20 / 59)
    prof = qlc_qxf.read(shared / "libraries/qlcplus/Contest/Contest-Tri4U.qxf")
    off = [c for ch in prof.channels.values() for c in ch.capabilities if c.comment.lower() == "no strobe"]
    assert off and all(c.extra.get("shutterEffect") == "Open" for c in off)


def test_a_prism_range_naming_its_facets_has_them(shared):
    """Prism ranges such as "4-Facet prism into the light beam" (Clay Paky Axcor Profile 600),
    "5 Face Prism", "8-facet-Prism" rendered the default 3 facets (72 library prism ranges name
    their facets)."""
    prof = qlc_qxf.read(shared / "libraries/qlcplus/Clay_Paky/Clay-Paky-Axcor-Profile-600.qxf")
    named = {c.comment: c.extra.get("facets") for ch in prof.channels.values() for c in ch.capabilities
             if c.type == "Prism" and c.extra.get("facets")}
    assert named, [c.comment for ch in prof.channels.values() for c in ch.capabilities if c.type == "Prism"]
    m = FixtureModel(prof, None)
    dmx, warnings = m.encode(BeamTarget(intensity=1.0, prism=True))
    assert m.evaluate(dmx).prism_facets == 4 and set(named.values()) == {4}
