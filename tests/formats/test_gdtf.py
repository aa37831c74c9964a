"""GDTF reader: physical units per attribute, colour families, unset ranges, strobes, slots, speed, hostile files.

Each defect of issue 10's GDTF part is tested on a real file from
``../shared/data/gdtf`` or ``gdtf-more``; the hostile cases of issue 12 are
small archives the tests build themselves.
"""

from __future__ import annotations

import io
import re
import time
import zipfile

import pytest

from showrender.dmx import color as col
from showrender.dmx.model import DEFAULTS, BeamTarget, FixtureModel
from showrender.errors import FormatError
from showrender.formats import gdtf

VIPER = "gdtf-more/Martin Professional@MAC Viper AirFX.gdtf"
ASTERA = "gdtf-more/Astera LED Technology@AX2-100 PixelBar.gdtf"
ADB = "gdtf-more/ADB@Klemantis_AS_1000@Revision_1.gdtf"
SGM = "gdtf-more/SGM_Light@P-6@Rev_B.gdtf"
ADJ = "gdtf-more/ADJ@Mega_TriPar_Profile_Plus@28122021.gdtf"
SHENZHEN = "gdtf-more/Shenzhen@Mini_Led_Spot_60W@REV1.0TEST.gdtf"
ROXX = "gdtf-more/Custom@Roxx_Cluster_B4_FC.gdtf"
MOMENT = "gdtf-more/MomentFactory-resources-test.gdtf"
BMFL = "gdtf/Robe lighting s.r.o.@BMFL Spot@cannot assign 0 to frost function.gdtf"
PAR = "gdtf/BlenderDMX@LED_PAR_64_RGBW@v0.3.gdtf"


def _load(shared, rel):
    gdtf._CACHE.clear()
    return gdtf.read(shared / rel)


def _channel(model: FixtureModel, suffix: str):
    """The (channel, coarse offset) of the mode whose name ends with ``suffix``."""
    for mc in model.mode.channels:
        if mc.channel and mc.byte == 0 and model.profile.channels[mc.channel].name.endswith(suffix):
            return model.profile.channels[mc.channel], mc.offset
    raise AssertionError(f"no channel {suffix} in {model.mode.name}")


def _set(model: FixtureModel, dmx: bytearray, suffix: str, value: int) -> bytearray:
    """``value`` (8-bit scale) into the channel's coarse byte and its fine bytes as 0."""
    ch, off = _channel(model, suffix)
    dmx[off] = value
    return dmx


def _is_red(rgb) -> bool:
    r, g, b = rgb
    return r > 0.1 and g <= 0.2 * r and b <= 0.2 * r


# -- 1. physical units per attribute -------------------------------------------------


def test_cto_in_kelvin_leaves_a_white_source_white(shared):
    """MAC Viper AirFX: CTO 6000..3200 K on a 6000 K lamp (the old reader read 6000 as a fraction)."""
    prof = _load(shared, VIPER)
    cto = next(ch for ch in prof.channels.values() if ch.name.endswith("_CTO"))
    cap = next(c for c in cto.capabilities if c.type == "ColorTemperature")
    assert [e.number for e in cap.props["colorTemperature"]] == [6000.0, 3200.0]
    assert {e.unit for e in cap.props["colorTemperature"]} == {"K"}
    model = FixtureModel(prof, "Extended")
    dmx = model.defaults()
    for suffix in ("_ColorSub_C", "_ColorSub_M", "_ColorSub_Y", "_CTO"):
        _set(model, dmx, suffix, 0)
    dmx[_channel(model, "_Color1")[1]] = 0
    white = model.evaluate(bytes(dmx)).color
    assert min(white) > 0.9 * max(white), white  # no correction: the 6000 K lamp as it is
    warm = model.evaluate(bytes(_set(model, dmx, "_CTO", 255))).color
    assert warm == pytest.approx(col.filter_for_kelvin(3200.0, model.lamp_k), rel=0.02)
    assert warm[2] < 0.7 * warm[0]


def test_physical_units_follow_the_attribute_definitions():
    assert gdtf.physical_unit("CTO") == "Temperature" and gdtf.physical_unit("CTB") == "Temperature"
    assert gdtf.physical_unit("Pan") == "Angle" and gdtf.physical_unit("Gobo2Pos") == "Angle"
    assert gdtf.physical_unit("Shutter1StrobeRandom") == "Frequency"
    assert gdtf.physical_unit("Prism1PosRotate") == "AngularSpeed"
    assert gdtf.physical_unit("Dimmer") == "None" and gdtf.physical_unit("HSB_Saturation") == "Percent"


def test_ctc_kelvin_range_on_a_pixel_bar(shared):
    """Astera AX2: CTC 1750..9910 K; the 'CTC Off' function is the lamp's own colour."""
    prof = _load(shared, ASTERA)
    kelvins = {(c.props["colorTemperature"][0], c.props["colorTemperature"][1]) for ch in prof.channels.values()
               if ch.name.endswith("_CTC") for c in ch.capabilities if c.type == "ColorTemperature"}
    assert (gdtf.Entity(1750.0, "K"), gdtf.Entity(9910.0, "K")) in kelvins
    assert (gdtf.Entity(0.0, "%"), gdtf.Entity(0.0, "%")) in kelvins


def test_unset_ctc_range_takes_the_kelvin_its_names_give(shared):
    """SGM P-6: CTC 0..1 in the file, but functions '5600K' and 'RAW' and sets '2000K' .. '10000K'."""
    prof = _load(shared, SGM)
    ctc = next(ch for ch in prof.channels.values() if ch.name.endswith("_CTC"))
    got = [(c.dmx_range, c.props["colorTemperature"]) for c in ctc.capabilities if c.type == "ColorTemperature"]
    assert got == [((0, 0), (gdtf.Entity(5600.0, "K"),) * 2), ((1, 4), (gdtf.Entity(0.0, "%"),) * 2),
                   ((5, 255), (gdtf.Entity(2000.0, "K"), gdtf.Entity(10000.0, "K")))]


# -- 2. colour families ----------------------------------------------------------------


def test_color_add_family_mixes_red(shared):
    prof = _load(shared, PAR)
    model = FixtureModel(prof)
    state = model.evaluate(bytes(model.encode(BeamTarget(intensity=1.0, color="#ff0000"))[0]))
    assert _is_red(state.color) and state.intensity == pytest.approx(1.0)
    # ColorAdd_RY (GDTF's amber) is an amber emitter
    astera = _load(shared, ASTERA)
    ry = next(ch for ch in astera.channels.values() if ch.name.endswith("_ColorAdd_RY"))
    assert ry.capabilities[0].type == "ColorIntensity" and ry.capabilities[0].extra["color"] == "Amber"


def test_color_rgb_family_gdtf_1_1_names(shared):
    """SGM P-6 writes its emitters as ColorRGB_Red/Green/Blue (ignored before: only upper-case suffixes matched)."""
    prof = _load(shared, SGM)
    red = [ch for ch in prof.channels.values() if ch.name.endswith("ColorAdd_R")]
    assert red and all(ch.capabilities[0].type == "ColorIntensity" and ch.capabilities[0].extra["color"] == "Red"
                       for ch in red)
    model = FixtureModel(prof, prof.modes[0].name)
    dmx, warnings = model.encode(BeamTarget(intensity=1.0, color="#ff0000"))
    assert not [w for w in warnings if "colour" in w]
    assert _is_red(model.evaluate(bytes(dmx)).color)


def test_color_sub_family_cmy_makes_red(shared):
    prof = _load(shared, VIPER)
    model = FixtureModel(prof, "Extended")
    state = model.evaluate(bytes(model.encode(BeamTarget(intensity=1.0, color="#ff0000"))[0]))
    assert _is_red(state.color)


def test_color_wheel_family_picks_red_and_colour_slots_are_filters(shared):
    """BMFL's colour wheel slots carry swatch images: they filter (Color), they are not gobos."""
    prof = _load(shared, BMFL)
    slots = prof.wheels["Color1"].slots
    assert slots[0].type == "Open" and all(s.type == "Color" and s.colors for s in slots[1:])
    shenzhen = _load(shared, SHENZHEN)
    assert shenzhen.wheels["COLOR"].slots[0].type == "Open"  # 'WHITE' on a colour wheel: the open beam
    model = FixtureModel(shenzhen)
    state = model.evaluate(bytes(model.encode(BeamTarget(intensity=1.0, color="#ff0000"))[0]))
    assert _is_red(state.color) and not state.gobos


def test_color_temperature_family_ctb_built(tmp_path):
    """No real file has a CTB channel: a one-channel fixture with CTB 6500..10000 K."""
    path = _gdtf(tmp_path / "ctb.gdtf", _chan(attr="CTB", pf="6500", pt="10000", offset="1"),
                 attributes='<Attribute Name="CTB" PhysicalUnit="Temperature"/>', beam_k="6500")
    model = FixtureModel(gdtf.read(path))
    assert model.evaluate(bytes([0])).color == pytest.approx((1.0, 1.0, 1.0), abs=0.02)
    cold = model.evaluate(bytes([255])).color
    assert cold[2] == pytest.approx(max(cold)) and cold[0] < 0.9 * cold[2]


def test_color_macro_family_names_colours(tmp_path):
    sets = ('<ChannelSet DMXFrom="0/1" Name="No function"/><ChannelSet DMXFrom="10/1" Name="Deep Red"/>'
            '<ChannelSet DMXFrom="20/1" Name="3200K"/><ChannelSet DMXFrom="30/1" Name="Rainbow chase"/>')
    path = _gdtf(tmp_path / "macro.gdtf", _chan(attr="ColorMacro1", pf="0", pt="1", offset="1",
                                                          sets=sets))
    caps = next(iter(gdtf.read(path).channels.values())).capabilities
    kinds = [(c.dmx_range, c.type) for c in caps]
    assert kinds == [((0, 9), "NoFunction"), ((10, 19), "ColorPreset"), ((20, 29), "ColorPreset"),
                     ((30, 255), "Effect")]
    assert caps[1].extra["colors"] == ("#ff0000",)
    assert caps[2].props["colorTemperature"][0] == gdtf.Entity(3200.0, "K")


def test_color_macro_family_on_a_real_file(shared):
    """SGM P-6: ColorMacro1's channel sets name colours ('Congo', 'Red', ...): presets that filter."""
    prof = _load(shared, SGM)
    mode = next(m for m in prof.modes if any("ColorMacro1" in (mc.channel or "") for mc in m.channels))
    model = FixtureModel(prof, mode.name)
    macro, off = _channel(model, "_ColorMacro1")
    red = next(c for c in macro.capabilities if c.type == "ColorPreset" and c.extra.get("effectName") == "Red")
    assert red.extra["colors"] == ("#ff0000",)
    dmx, _ = model.encode(BeamTarget(intensity=1.0, color="#ffffff"))
    white = model.evaluate(bytes(dmx)).color
    dmx[off] = red.dmx_range[0]
    state = model.evaluate(bytes(dmx))
    assert min(white) > 0.5 * max(white) and _is_red(state.color), (white, state.color)


def test_hsb_family_is_read_as_hue_and_saturation(shared):
    prof = _load(shared, ADB)
    hue = next(ch for ch in prof.channels.values() if ch.name.endswith("_HSB_Hue"))
    cap = hue.capabilities[0]
    assert cap.type == "ColorHue" and [e.number for e in cap.props["angle"]] == [0.0, 360.0]
    sat = next(ch for ch in prof.channels.values() if ch.name.endswith("_HSB_Saturation"))
    assert sat.capabilities[0].type == "ColorSaturation"
    assert [e.number for e in sat.capabilities[0].props["saturation"]] == [0.0, 100.0]


def test_cie_family_is_read_as_chromaticity(shared):
    prof = _load(shared, ASTERA)
    for axis in ("X", "Y"):
        ch = next(ch for ch in prof.channels.values() if ch.name.endswith(f"_CIE_{axis}"))
        cap = ch.capabilities[0]
        assert cap.type == "ColorChromaticity" and cap.extra["axis"] == axis.lower()
        assert [e.number for e in cap.props["chromaticity"]] == [0.0, 0.8]


# -- 3. unset physical ranges ------------------------------------------------------------


@pytest.mark.parametrize("rel", [ROXX, MOMENT])
def test_unset_ranges_fall_back_to_the_defaults_with_a_warning(shared, rel):
    """Pan and Zoom 0..1 in the file (the GDTF defaults) are unknown, not 1 degree."""
    prof = _load(shared, rel)
    assert prof.physical.pan_range_deg is None and prof.physical.lens_deg is None
    assert any("Pan physical range left unset" in w for w in prof.warnings)
    assert any("Zoom physical range left unset" in w for w in prof.warnings)
    mode = next(m for m in prof.modes if m.footprint)
    model = FixtureModel(prof, mode.name)
    assert model.pan_range == DEFAULTS["pan_range_deg"]
    for value in (0, 255):
        state = model.evaluate(bytes([value] * mode.footprint))
        assert state.zoom_deg >= 10.0 and state.field_angle_deg >= 10.0
    dmx = model.defaults()
    _set(model, dmx, "_Pan", 255)
    assert model.evaluate(bytes(dmx)).pan_deg == pytest.approx(DEFAULTS["pan_range_deg"] / 2, abs=3)


# -- 4. strobe functions that mean open ------------------------------------------------------


def test_light_on_strobe_function_is_open(shared):
    """ADB Klemantis: Shutter1Strobe 'Light ON' (1..1 Hz) at 208..255 and 'Light Off' at 0..3."""
    prof = _load(shared, ADB)
    model = FixtureModel(prof, "Default RGB")
    dmx = model.defaults()
    assert model.evaluate(bytes(_set(model, dmx, "_Shutter1Strobe", 255))).shutter == "open"
    assert model.evaluate(bytes(_set(model, dmx, "_Shutter1Strobe", 104))).shutter == "open"
    assert model.evaluate(bytes(_set(model, dmx, "_Shutter1Strobe", 0))).shutter == "closed"
    state = model.evaluate(bytes(_set(model, dmx, "_Shutter1Strobe", 50)))
    assert state.shutter == "strobe" and 1.0 <= state.strobe_hz <= 16.0


def test_strobe_channel_sets_open_and_strobe_off(shared):
    """Shenzhen: the 'STROBO' function ends in an 'OPEN' set; Astera: 'Strobe Off' (set 'Off') is open."""
    model = FixtureModel(_load(shared, SHENZHEN))
    dmx = model.defaults()
    assert model.evaluate(bytes(_set(model, dmx, "_Shutter1Strobe", 255))).shutter == "open"  # the OPEN set
    assert model.evaluate(bytes(_set(model, dmx, "_Shutter1Strobe", 100))).shutter == "strobe"
    astera = _load(shared, ASTERA)
    m2 = FixtureModel(astera, "8: RGBS")
    assert m2.evaluate(bytes(_set(m2, m2.defaults(), "_Shutter1", 0))).shutter == "open"
    adj = FixtureModel(_load(shared, ADJ), _load(shared, ADJ).modes[2].name)
    assert adj.evaluate(bytes(_set(adj, adj.defaults(), "_Shutter1", 0))).shutter == "closed"  # 'LED OFF'


# -- 5. wheel slots without media -------------------------------------------------------------


def test_slots_without_media_are_open_or_named(shared):
    for rel in (VIPER, BMFL, SHENZHEN):
        prof = _load(shared, rel)
        for wheel in prof.wheels.values():
            for slot in wheel.slots:
                if slot.type == "Gobo":
                    assert slot.image is not None or slot.name, (rel, wheel.name, slot)
                if (slot.name or "").lower() in ("open", "white", "no function"):
                    assert slot.type == "Open", (rel, wheel.name, slot)
    shenzhen = _load(shared, SHENZHEN)
    assert shenzhen.wheels["GOBO"].slots[0].type == "Open"  # 'OPEN', drawn as a white disc
    prism = _load(shared, BMFL).wheels["Prism1"].slots
    assert [s.type for s in prism] == ["Open", "Prism", "Prism"]


def test_named_gobo_slot_without_media_is_a_named_slot(tmp_path):
    wheels = ('<Wheels><Wheel Name="Gobo1"><Slot Name="Open"/><Slot Name="Breakup"/>'
              '<Slot Name="No function"/></Wheel></Wheels>')
    sets = ('<ChannelSet DMXFrom="0/1" Name="Open" WheelSlotIndex="1"/>'
            '<ChannelSet DMXFrom="10/1" Name="Breakup" WheelSlotIndex="2"/>'
            '<ChannelSet DMXFrom="20/1" Name="none" WheelSlotIndex="3"/>')
    path = _gdtf(tmp_path / "gobo.gdtf", _chan(attr="Gobo1", pf="0", pt="1", offset="1", sets=sets,
                                                         wheel="Gobo1"), wheels=wheels)
    slots = gdtf.read(path).wheels["Gobo1"].slots
    assert [(s.type, s.name, s.image) for s in slots] == [("Open", "Open", None), ("Gobo", "Breakup", None),
                                                          ("Open", "No function", None)]


# -- 6. empty modes ---------------------------------------------------------------------------


def test_empty_modes_carry_a_warning(shared):
    prof = _load(shared, ADJ)
    empty = [m.name for m in prof.modes if m.footprint == 0]
    assert len(empty) == 2
    for name in empty:
        assert any(name in w and "no DMX channels" in w for w in prof.warnings)


def test_patch_check_warns_of_an_empty_mode(shared, tmp_path):
    from click.testing import CliRunner

    from showrender.cli.main import cli
    from synthetic import write_venue_json_only

    write_venue_json_only(tmp_path / "venue", ["L1"])  # a whole venue.json: the one venue reader validates it all
    show = tmp_path / "show.yaml"
    show.write_text("showrender: 1\nname: T\nvenue: venue\npatch:\n"
                    f"  - {{fixture: p1, profile: '{shared / ADJ}', mode: '9 CH', universe: 1, address: 1, light: L1}}\n")
    r = CliRunner().invoke(cli, ["patch", "check", str(show)])
    text = r.output + (getattr(r, "stderr", "") or "")
    assert r.exit_code == 0, text
    # the wording of profiles' version of this warning too (either may be the one on main)
    assert re.search(r"p1: (mode: )?warning: mode '9 CH' .* has no (DMX )?channels", text), text


# -- 7. load time -------------------------------------------------------------------------------


def test_the_largest_gdtf_loads_without_deep_copies(shared):
    """Astera AX2-100: 165 modes, 6,957 channels; 34 s (pygdtf's per-mode copies) before.

    CPU time, as the machine is shared: under 0.5 s idle (see docs/fixtures.md), 2 s here
    leaves room for a loaded CI host while failing the old reader by 15x.
    """
    gdtf._CACHE.clear()
    start = time.process_time()
    prof = gdtf.read(shared / ASTERA)
    cpu = time.process_time() - start
    assert len(prof.modes) == 165 and cpu < 2.0, cpu
    start = time.process_time()
    assert gdtf.read(shared / ASTERA) is prof  # the same content: the cached profile
    assert time.process_time() - start < 0.2


def test_pixel_instances_are_separate_channels(shared):
    """A geometry reference per pixel: each pixel's channels are its own (the old reader merged them)."""
    prof = _load(shared, ASTERA)
    mode = prof.mode("16: Effect Mode RGB")
    keys = [mc.channel for mc in mode.channels if "ColorAdd_R" in (mc.channel or "")]
    assert len(set(keys)) == len(keys) > 2
    assert {prof.channels[k].pixel for k in keys} >= {"4/3 Pixel 1", "4/3 Pixel 2", "4/3 Pixel 3"}


# -- 8. hostile files (issue 12) ------------------------------------------------------------------

def _chan(attr: str, pf: str = "0", pt: str = "1", offset: str = "1", sets: str = "", wheel: str = "") -> str:
    """One DMXChannel element with one channel function (``sets``: its ChannelSet elements)."""
    wheel_attr = f' Wheel="{wheel}"' if wheel else ""
    return (f'<DMXChannel DMXBreak="1" Geometry="Body" Offset="{offset}"><LogicalChannel Attribute="{attr}">'
            f'<ChannelFunction Attribute="{attr}" DMXFrom="0/1" PhysicalFrom="{pf}" PhysicalTo="{pt}"{wheel_attr}>'
            f'{sets}</ChannelFunction></LogicalChannel></DMXChannel>')


def _description(channels: str, *, attributes: str = "", wheels: str = "", beam_k: str = "6500",
                 geometry_extra: str = "") -> str:
    return ('<?xml version="1.0" encoding="UTF-8"?><GDTF DataVersion="1.2">'
            '<FixtureType Name="Test" ShortName="T" Manufacturer="Tests" FixtureTypeID="x">'
            f'<AttributeDefinitions><Attributes>{attributes}</Attributes></AttributeDefinitions>{wheels}'
            f'<Geometries><Geometry Name="Body"><Beam Name="Beam" LuminousFlux="1000" BeamAngle="20" '
            f'ColorTemperature="{beam_k}"/></Geometry>{geometry_extra}</Geometries>'
            f'<DMXModes><DMXMode Name="Mode" Geometry="Body"><DMXChannels>{channels}</DMXChannels>'
            '</DMXMode></DMXModes></FixtureType></GDTF>')


def _gdtf(path, channels: str, **kw):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("description.xml", _description(channels, **kw))
    path.write_bytes(buf.getvalue())
    return path


@pytest.mark.parametrize("offset", ["65535", "2000000", "513", "0", "1,99999999999", "1,2,3,4,5"])
def test_huge_dmx_offsets_are_refused_quickly_naming_the_limit(tmp_path, offset):
    """Offset 65,535 took 30 s and 2,000,000 over 60 s and 3 GB inside pygdtf."""
    path = _gdtf(tmp_path / "o.gdtf", _chan(attr="Dimmer", pf="0", pt="1", offset=offset))
    start = time.monotonic()
    with pytest.raises(FormatError) as err:
        gdtf.read(path)
    assert time.monotonic() - start < 2.0
    text = str(err.value)
    assert "\n" not in text and "Offset" in text and ("512" in text or "at most 4" in text)


def test_a_huge_break_offset_on_a_geometry_reference_is_refused(tmp_path):
    ref = ('<GeometryReference Name="Pixel 1" Geometry="Cell"><Break DMXBreak="1" DMXOffset="1000000"/>'
           '</GeometryReference>')
    path = _gdtf(tmp_path / "r.gdtf", _chan(attr="Dimmer", pf="0", pt="1", offset="1"),
                 geometry_extra=f'<Geometry Name="Cell"/>{ref}')
    with pytest.raises(FormatError, match="DMXOffset.*512"):
        gdtf.read(path)


@pytest.mark.parametrize("value", ["300/1", "5/99", "1/1000000000", "x"])
def test_dmx_values_out_of_their_bytes_are_refused(tmp_path, value):
    chan = _chan(attr="Dimmer", pf="0", pt="1", offset="1").replace('DMXFrom="0/1"', f'DMXFrom="{value}"')
    with pytest.raises(FormatError, match="DMX value"):
        gdtf.read(_gdtf(tmp_path / "v.gdtf", chan))


def test_broken_deflate_stream_is_one_line(tmp_path):
    """A member whose deflate data is damaged raised zlib.error through the reader."""
    path = _gdtf(tmp_path / "z.gdtf", _chan(attr="Dimmer", pf="0", pt="1", offset="1") * 40)
    data = bytearray(path.read_bytes())
    info = zipfile.ZipFile(io.BytesIO(bytes(data))).getinfo("description.xml")
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    for i in range(start + 5, start + 5 + 40):
        data[i] ^= 0x5A
    path.write_bytes(bytes(data))
    with pytest.raises(FormatError) as err:
        gdtf.read(path)
    assert "\n" not in str(err.value) and "description.xml" in str(err.value)


def test_zip_bombs_are_refused_before_inflating(tmp_path):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("description.xml", _description(""))
        zf.writestr("wheels/bomb.png", b"\0" * (gdtf.MAX_MEMBER_BYTES + 1))
    assert len(buf.getvalue()) < 200_000
    (tmp_path / "b.gdtf").write_bytes(buf.getvalue())
    with pytest.raises(FormatError, match="inflates to .* the limit"):
        gdtf.read(tmp_path / "b.gdtf")


def test_a_member_lying_about_its_size_is_cut_at_the_limit(tmp_path):
    """A directory entry claiming 100 bytes for a member that inflates to 2 MiB is never read whole."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("description.xml", b" " * (2 * 1024 * 1024))
    path = tmp_path / "l.gdtf"
    path.write_bytes(buf.getvalue())
    archive = gdtf.SafeZip(path)
    archive.zf.getinfo("description.xml").file_size = 100
    with pytest.raises(FormatError) as err:
        archive.read("description.xml", limit=1024)
    assert "\n" not in str(err.value)


def test_deep_geometry_nesting_is_refused(tmp_path):
    deep = '<Geometry Name="g">' * (gdtf.MAX_GEOMETRY_DEPTH + 5) + "</Geometry>" * (gdtf.MAX_GEOMETRY_DEPTH + 5)
    path = _gdtf(tmp_path / "d.gdtf", "", geometry_extra=deep)
    with pytest.raises(FormatError, match="nested deeper"):
        gdtf.read(path)


def test_too_many_modes_or_geometries_are_refused(tmp_path):
    """Every mode walks the geometry tree: both counts are bounded."""
    path = _gdtf(tmp_path / "g.gdtf", "", geometry_extra='<Geometry Name="x"/>' * (gdtf.MAX_GEOMETRIES + 1))
    with pytest.raises(FormatError, match="limit of 16384 geometries"):
        gdtf.read(path)
    text = _description("").replace("</DMXModes>", '<DMXMode Name="m"/>' * gdtf.MAX_MODES + "</DMXModes>")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("description.xml", text)
    (tmp_path / "m.gdtf").write_bytes(buf.getvalue())
    with pytest.raises(FormatError, match="DMX modes, more than the limit of 1024"):
        gdtf.read(tmp_path / "m.gdtf")


def test_hsb_modes_mix_red_and_rest_white(shared):
    """ADB Klemantis 'Default HSV' (one hue) and Astera AX2 '99: D CCT GM HUE SAT' (a hue per pixel)."""
    for rel, mode in ((ADB, "Default HSV"), (ASTERA, "99: D CCT GM HUE SAT")):
        model = FixtureModel(_load(shared, rel), mode)
        assert min(model.evaluate(bytes(model.defaults())).color) > 0.95  # saturation 0: white
        for hexc, want in (("#ff0000", (1.0, 0.0, 0.0)), ("#0000ff", (0.0, 0.0, 1.0))):
            dmx, warnings = model.encode(BeamTarget(intensity=1.0, color=hexc))
            assert not [w for w in warnings if "colour" in w]
            assert model.evaluate(bytes(dmx)).color == pytest.approx(want, abs=0.03), (rel, hexc)


def test_cie_modes_mix_red(shared):
    """Astera AX2 '93: D16 X Y': colour as CIE_X/CIE_Y (0..0.8); the file's default x,y is a warm white."""
    prof = _load(shared, ASTERA)
    x = next(ch for ch in prof.channels.values() if ch.name.endswith("_CIE_X"))
    assert x.capabilities[0].type == "ColorChromaticity" and x.capabilities[0].extra["axis"] == "x"
    model = FixtureModel(prof, "93: D16 X Y")
    warm = model.evaluate(bytes(model.defaults())).color
    assert warm[0] == pytest.approx(1.0) and 0.6 < warm[2] < 0.9
    dmx, _ = model.encode(BeamTarget(intensity=1.0, color="#ff0000"))
    assert _is_red(model.evaluate(bytes(dmx)).color)


def test_a_gobo_index_stated_as_one_angle_is_that_angle(shared):
    """MAC Viper AirFX: "Gobo 1 Rotation Stop 90" is PhysicalFrom = PhysicalTo = 90 deg. One
    angle was taken for a range left unset and read as 0..360 deg, with a warning about it."""
    prof = _load(shared, VIPER)
    assert not any("Gobo1Pos physical range left unset" in w for w in prof.warnings)
    pos = next(ch for ch in prof.channels.values() if ch.key.endswith("_Gobo1Pos"))
    stops = [c for c in pos.capabilities if c.type == "WheelSlotRotation" and "angle" in c.props
             and c.props["angle"][0].number == c.props["angle"][1].number]
    assert [c.props["angle"][0].number for c in stops] == [90.0]


VIVA = "gdtf/BugInChannelSetDmxJumps.gdtf"  # Robe ROBIN Viva CMY


def _slot_at(model: FixtureModel, suffix: str, value: int, wheel: str):
    """The wheel slot (1-based) the channel named ``suffix`` selects at ``value`` (8-bit scale)."""
    dmx = _set(model, bytearray(model.defaults()), suffix, value)
    state = model.evaluate(bytes(dmx))
    cap, _ = model._capability(*_channel(model, suffix)[:1], *model._values(bytes(dmx))[_channel(model, suffix)[0].key])
    assert cap.type == "WheelSlot" and cap.extra["wheel"] == wheel, cap
    return int(cap.props["slotNumber"][0].number), state


def test_wheel_functions_whose_sets_name_slots_select_them(shared):
    """Robe's GDTF exports select slots from functions other than ``ColorN``/``GoboN``: the BMFL's
    prism channel is ``Prism1PosRotate`` 0-19 'Open position/hole' (slot 1), 20-49 the 6-facet
    prism (slot 2); its colour wheels' positioning ranges are ``Color1WheelIndex`` (0..33409 of 16
    bits: Open, Deep red, ...) and ``Color2 1`` names no wheel; the Viva's static gobo wheel in
    mode 2 is ``Gobo1Pos`` with 'Gobo 1'... sets. Read as rotations or as Generic, the prism could
    not be taken out (the BMFL rendered a 6-facet prism in every cue once put in) and those
    colours and gobos were white or open."""
    prof = _load(shared, BMFL)
    for mode in prof.modes:
        model = FixtureModel(prof, mode.name)
        assert _slot_at(model, "_Prism1", 10, "Prism1")[1].prism_facets == 0
        assert _slot_at(model, "_Prism1", 30, "Prism1")[1].prism_facets == 6
        dmx, warnings = model.encode(BeamTarget(prism=True))
        assert model.evaluate(bytes(dmx)).prism_facets == 6 and not warnings
        dmx, warnings = model.encode(BeamTarget(prism=False), bytes(dmx))
        assert model.evaluate(bytes(dmx)).prism_facets == 0 and not warnings
    model = FixtureModel(prof, "Mode 1 - Standard 16 bit")
    assert _slot_at(model, "_Color1", 0, "Color1")[0] == 1  # "Open/white - Positioning"
    slot, state = _slot_at(model, "_Color1", 19, "Color1")  # "Deep red - Positioning"
    assert slot == 2 and _is_red(state.color)
    assert _slot_at(model, "_Color2", 19, "Color2")[0] == 2  # Pink, positioning
    assert _slot_at(model, "_Color2", 131, "Color2")[0] == 2  # Pink, indexing (no Wheel named)

    prof = _load(shared, VIVA)
    model = FixtureModel(prof, "Mode 2 - Reduced 8 bit")
    slot, state = _slot_at(model, "_Gobo1", 9, "Gobo1")  # "Gobo 1"
    assert slot == 2 and state.gobos and state.gobos[0].slot == 2


def test_a_prism_without_a_wheel_is_out_where_its_set_says_open(shared):
    """The Robe Viva's ``Prism1SelectSpin`` names no wheel: 0-19 'Open position/hole', 20-127 the
    prism. The whole function was read as a prism, so the defaults (0) rendered it in every cue
    and ``prism: false`` found no value taking it out."""
    prof = _load(shared, VIVA)
    for mode in prof.modes:
        model = FixtureModel(prof, mode.name)
        assert model.evaluate(bytes(model.defaults())).prism_facets == 0
        assert model.evaluate(bytes(_set(model, bytearray(model.defaults()), "_Prism1", 20))).prism_facets >= 2
        dmx, warnings = model.encode(BeamTarget(prism=True))
        dmx, warnings = model.encode(BeamTarget(prism=False), bytes(dmx))
        assert model.evaluate(bytes(dmx)).prism_facets == 0 and not warnings


def test_gobo_index_and_rotation_turn_the_wheel_the_file_names(shared):
    """MAC Viper AirFX: the rotating wheel is "Gobo Wheel 1" and ``Gobo1Pos`` names no Wheel. Its
    index and rotation were given to a wheel named "Gobo1", which the fixture lacks, so
    ``gobo_rotation_deg: 45`` wrote the channel, without a warning, and the gobo stayed at 0 deg."""
    prof = _load(shared, VIPER)
    for mode in prof.modes:
        model = FixtureModel(prof, mode.name)
        dmx, warnings = model.encode(BeamTarget(intensity=1.0, gobo="Gobo 2", gobo_rotation_deg=45.0))
        gobo = model.evaluate(bytes(dmx)).gobos[0]
        assert not warnings and (gobo.wheel, gobo.name) == ("Gobo Wheel 1", "Gobo 2")
        assert abs(gobo.rotation_deg - 45.0) < 395.0 / 600  # 16 bits; 0..600 is 197.5..-197.5 deg
        dmx = _set(model, bytearray(dmx), "_Gobo1Pos", 128)  # the middle of the rotation range
        assert model.evaluate(bytes(dmx)).gobos[0].rotation_hz != 0.0


def test_a_prism_named_with_its_facets_has_them(shared):
    """The Robe Viva's prism (no wheel) is "6 - facet linear prism - indexing": it rendered the
    default 3 facets, with a warning that the file gives no facet count."""
    prof = _load(shared, VIVA)
    model = FixtureModel(prof, None)
    dmx, warnings = model.encode(BeamTarget(intensity=1.0, prism=True))
    assert model.evaluate(bytes(dmx)).prism_facets == 6 and not warnings
    assert not any("prism without a facet count" in w for w in model.warnings)
