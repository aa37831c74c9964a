from __future__ import annotations

import io
import zipfile

import pytest

from showrender.errors import FormatError, NotMine
from showrender.dmx.model import BeamTarget, FixtureModel
from showrender.formats import gdtf, qlc_qxf
from showrender.profiles import load_profile

QXF_FOOTPRINTS = {
    "Martin/Martin-MAC-Viper-Performance.qxf": {"Extended": 40, "Basic": 32},
    "Clay_Paky/Clay-Paky-Sharpy.qxf": {"Standard": 16, "Vector": 20},
    "Vari-Lite/Vari-Lite-VL2500-Wash.qxf": {"Normal Mode": 15},
    "Vari-Lite/Vari-Lite-VL3000-Spot.qxf": {"Standard": 28},
}
GDTF_FOOTPRINTS = {
    "Robe lighting s.r.o.@BMFL Spot@cannot assign 0 to frost function.gdtf":
        {"Mode 1 - Standard 16 bit": 41, "Mode 2 - Reduced 8 bit": 33},
    "BugInChannelSetDmxJumps.gdtf": {"Mode 1 - Standard 16 bit": 32, "Mode 2 - Reduced 8 bit": 26},
    "BlenderDMX@LED_PAR_64_RGBW@v0.3.gdtf": {"Default": 5},
}


def test_every_qxf_sample_loads_with_its_mode_sizes(shared):
    import defusedxml.ElementTree as ET

    for path in sorted((shared / "qlcplus/resources/fixtures").glob("*/*.qxf")):
        prof = qlc_qxf.read(path)
        root = ET.parse(path, forbid_dtd=False)
        modes = [m for m in root.getroot() if m.tag.endswith("Mode")]
        assert [m.footprint for m in prof.modes] == [len([c for c in m if c.tag.endswith("Channel")]) for m in modes]
        for m in prof.modes:
            FixtureModel(prof, m.name).evaluate(bytes(m.footprint))
        rel = f"{path.parent.name}/{path.name}"
        for name, n in QXF_FOOTPRINTS.get(rel, {}).items():
            assert prof.mode(name).footprint == n


def test_every_gdtf_sample_loads_and_its_wheel_images_are_gobos(shared):
    for name, sizes in GDTF_FOOTPRINTS.items():
        prof = gdtf.read(shared / "gdtf" / name)
        assert {m.name: m.footprint for m in prof.modes} == sizes
    bmfl = gdtf.read(shared / "gdtf" / next(iter(GDTF_FOOTPRINTS)))
    assert bmfl.physical.lumens == 40000 and bmfl.physical.pan_range_deg == 540
    model = FixtureModel(bmfl, "Mode 1 - Standard 16 bit")
    slot = bmfl.wheels["Gobo1"].slots[2]
    dmx, warnings = model.encode(BeamTarget(intensity=1.0, gobo=slot.name, pan_deg=20.0))
    assert not warnings
    state = model.evaluate(dmx)
    assert state.gobos[0].name == slot.name and state.gobos[0].image.endswith(".png")
    assert slot.image_bytes.startswith(b"\x89PNG")
    assert state.pan_deg == pytest.approx(20.0, abs=0.01) and state.shutter == "open"


def _same_model(ofl, qlc, mode_ofl, mode_qlc, targets):
    a = FixtureModel(ofl, mode_ofl, output_cd=1000.0)
    b = FixtureModel(qlc, mode_qlc, output_cd=1000.0)
    assert a.mode.footprint == b.mode.footprint
    assert (a.pan_range, a.tilt_range) == (b.pan_range, b.tilt_range)
    for t in targets:
        da, _ = a.encode(t)
        db, _ = b.encode(t)
        sa, sb = a.evaluate(da), b.evaluate(db)
        for field in ("intensity", "pan_deg", "tilt_deg", "zoom_deg"):
            assert getattr(sa, field) == pytest.approx(getattr(sb, field), abs=1e-3), (t, field)
        # light out: the QLC+ file has no default shutter value (0 = closed), OFL's opens it
        assert sa.intensity * sa.shutter_factor() == pytest.approx(sb.intensity * sb.shutter_factor(), abs=1e-3)
        assert sa.direction == pytest.approx(sb.direction, abs=1e-4)
        assert sa.color == pytest.approx(sb.color, abs=1e-3)


def test_viper_from_ofl_and_qlc_is_the_same_fixture(shared):
    ofl = load_profile(shared / "ofl/fixtures/martin/mac-viper-performance.json")
    qlc = load_profile(shared / "qlcplus/resources/fixtures/Martin/Martin-MAC-Viper-Performance.qxf")
    targets = [BeamTarget(intensity=0.7, pan_deg=-100.0, tilt_deg=40.0, zoom_deg=20.0, color=(1.0, 0.5, 0.2)),
               BeamTarget(intensity=0.0, pan_deg=200.0, tilt_deg=-120.0, zoom_deg=44.0, color="#00ff80"),
               BeamTarget(intensity=1.0, pan_deg=0.0, tilt_deg=0.0, zoom_deg=10.0, strobe_hz=0)]
    _same_model(ofl, qlc, "Extended 16-bit", "Extended", targets)
    # the same bytes mean the same thing too: both files list the channels in the same order
    a, b = FixtureModel(ofl, "Extended 16-bit"), FixtureModel(qlc, "Extended")
    dmx = bytes(a.encode(targets[0])[0])
    assert a.evaluate(dmx).pan_deg == pytest.approx(b.evaluate(dmx).pan_deg)
    assert a.evaluate(dmx).color == pytest.approx(b.evaluate(dmx).color, abs=1e-3)


def test_sharpy_from_ofl_and_qlc_is_the_same_fixture(shared):
    ofl = load_profile(shared / "ofl/fixtures/clay-paky/sharpy.json")
    qlc = load_profile(shared / "qlcplus/resources/fixtures/Clay_Paky/Clay-Paky-Sharpy.qxf")
    assert ofl.physical.lumens == qlc.physical.lumens == 7950
    targets = [BeamTarget(intensity=0.5, pan_deg=120.0, tilt_deg=-60.0),
               BeamTarget(intensity=1.0, pan_deg=-269.0, tilt_deg=124.0)]
    for mode in ("Standard", "Vector"):
        _same_model(ofl, qlc, mode, mode, targets)


def test_xml_bombs_and_broken_files_are_clear_errors(tmp_path):
    bomb = tmp_path / "x.qxf"
    bomb.write_text('<?xml version="1.0"?><!DOCTYPE a [<!ENTITY e "xxxxxxxx"><!ENTITY f "&e;&e;&e;">]>'
                    '<FixtureDefinition><Model>&f;</Model></FixtureDefinition>')
    with pytest.raises(FormatError, match="unsafe XML"):
        qlc_qxf.read(bomb)
    bad = tmp_path / "y.qxf"
    bad.write_text("<FixtureDefinition><Model>")
    with pytest.raises(FormatError, match="invalid XML"):
        qlc_qxf.read(bad)
    other = tmp_path / "z.qxf"
    other.write_text("<Workspace/>")
    with pytest.raises(NotMine):
        qlc_qxf.read(other)


def _zip(path, members):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    path.write_bytes(buf.getvalue())
    return path


def test_unsafe_and_corrupt_gdtf_archives(tmp_path):
    with pytest.raises(FormatError, match="escapes the archive"):
        gdtf.read(_zip(tmp_path / "a.gdtf", {"description.xml": "<GDTF/>", "../evil.png": "x"}))
    with pytest.raises(FormatError, match="needs description.xml"):
        gdtf.read(_zip(tmp_path / "b.gdtf", {"other.xml": "<GDTF/>"}))
    (tmp_path / "c.gdtf").write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(FormatError, match="corrupt"):
        gdtf.read(tmp_path / "c.gdtf")
    with pytest.raises(FormatError, match="unsafe XML"):
        gdtf.read(_zip(tmp_path / "d.gdtf", {"description.xml": '<!DOCTYPE GDTF [<!ENTITY a "b">]><GDTF/>'}))
    with pytest.raises(FormatError, match="expected <GDTF><FixtureType>"):
        gdtf.read(_zip(tmp_path / "e.gdtf", {"description.xml": "<Other/>"}))


@pytest.mark.parametrize("ofl_rel,qlc_rel,modes", [
    ("martin/mac-viper-performance.json", "Martin/Martin-MAC-Viper-Performance.qxf", ("Extended 16-bit", "Extended")),
    ("clay-paky/sharpy.json", "Clay_Paky/Clay-Paky-Sharpy.qxf", ("Standard", "Standard")),
])
def test_frost_and_iris_without_a_channel_preset_work_as_in_ofl(shared, ofl_rel, qlc_rel, modes):
    """The QLC+ Viper's "Frost" (0-255 "No frost → Full frost") and "Iris" ("Open → closed", in
    the Shutter group) and the Sharpy's "Frost" have no channel preset: they were Generic and a
    shutter that is always open, so frost and iris were ignored ("no frost channel")."""
    a = FixtureModel(load_profile(shared / "ofl/fixtures" / ofl_rel), modes[0])
    b = FixtureModel(load_profile(shared / "qlcplus/resources/fixtures" / qlc_rel), modes[1])
    for frost, iris in ((0.0, 1.0), (0.5, None), (1.0, None), (0.0, 0.4)):
        if iris is not None and not a.has("Iris"):
            continue
        t = BeamTarget(intensity=1.0, frost=frost, iris=iris)
        (da, wa), (db, wb) = a.encode(t), b.encode(t)
        assert wa == wb == [], (t, wa, wb)
        sa, sb = a.evaluate(da), b.evaluate(db)
        assert sb.frost == pytest.approx(sa.frost, abs=0.01) and sb.frost == pytest.approx(frost, abs=0.01)
        assert sb.iris == pytest.approx(sa.iris, abs=0.01), t


@pytest.mark.parametrize("ofl_rel,qlc_rel,modes", [
    ("martin/mac-viper-performance.json", "Martin/Martin-MAC-Viper-Performance.qxf", ("Extended 16-bit", "Extended")),
    ("clay-paky/sharpy.json", "Clay_Paky/Clay-Paky-Sharpy.qxf", ("Standard", "Standard")),
])
def test_the_prism_is_in_where_ofl_has_it_in(shared, ofl_rel, qlc_rel, modes):
    """The QLC+ Viper's prism rotation channel ("Prism stop, indexed at 0°") and the Sharpy's
    "Prism excluded" were prism insertions: both rendered a 3-facet prism in every cue."""
    a = FixtureModel(load_profile(shared / "ofl/fixtures" / ofl_rel), modes[0])
    b = FixtureModel(load_profile(shared / "qlcplus/resources/fixtures" / qlc_rel), modes[1])
    assert b.evaluate(b.defaults()).prism_facets == 0
    for i in range(a.mode.footprint):   # both files list the channels in the same order
        for v in (0, 64, 128, 200, 255):
            dmx = bytearray(a.defaults())
            dmx[i] = v
            assert (a.evaluate(bytes(dmx)).prism_facets > 0) == (b.evaluate(bytes(dmx)).prism_facets > 0), (i, v)
    for prism in (True, False):
        dmx, warnings = b.encode(BeamTarget(intensity=1.0, prism=prism))
        assert warnings == [] and (b.evaluate(dmx).prism_facets > 0) == prism


def test_a_colour_wheel_between_two_slots_blends_them_as_in_ofl(shared):
    """The QLC+ Viper's colour wheel names its scroll ranges "Slot 1 → Slot 2"...: they were
    Generic, so a colour scroll rendered white between the slots where OFL blends them."""
    a = FixtureModel(load_profile(shared / "ofl/fixtures/martin/mac-viper-performance.json"), "Extended 16-bit")
    b = FixtureModel(load_profile(shared / "qlcplus/resources/fixtures/Martin/Martin-MAC-Viper-Performance.qxf"),
                     "Extended")
    wheel = [i for i, mc in enumerate(b.mode.channels) if mc.name == "Color Wheel"][0]
    for v in (8, 22, 37, 52, 67, 82, 97):          # Open → Slot 1, then Slot n → Slot n + 1, mid-way
        dmx = bytearray(a.defaults())
        dmx[wheel] = v
        ca, cb = a.evaluate(bytes(dmx)).color, b.evaluate(bytes(dmx)).color
        assert max(abs(x - y) for x, y in zip(ca, cb)) < 0.15, (v, ca, cb)
