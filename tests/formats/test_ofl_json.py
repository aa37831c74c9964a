from __future__ import annotations

import json
import re

import pytest

from showrender.errors import FormatError, NotMine
from showrender.formats import ofl_json
from showrender.profiles import builtin_keys, builtin_path, load_builtin

# footprints per mode, counted from the files; matrix modes expanded by hand
# (sl-nitro-510c: 7 fixture channels + zones x 17 template channels)
FOOTPRINTS = {
    "martin/mac-viper-performance.json": {"Basic 16-bit": 32, "Extended 16-bit": 40},
    "clay-paky/sharpy.json": {"Standard": 16, "Vector": 20},
    "showline/sl-nitro-510c.json": {"RGBW Full 1-zone": 24, "RGBW Full 2-zone": 41, "RGBW Full 3-zone": 58,
                                    "RGBW Full 6-zone": 109, "6-channel": 6, "Mapping 16-Bit": 48},
    "generic/4-channel-dimmer-pack.json": {"1-channel": 1, "2-channel": 2, "4-channel": 4},
    "generic/desk-channel.json": {"8 bit": 1, "16 bit": 2, "24 bit": 3},
}


def _samples(shared):
    return sorted(p for p in (shared / "ofl" / "fixtures").glob("*/*.json"))


def test_every_sample_loads_with_the_files_footprints(shared):
    for path in _samples(shared):
        raw = json.loads(path.read_text())
        prof = ofl_json.read(path)
        assert prof.name == raw["name"]
        assert prof.manufacturer
        assert len(prof.modes) == len(raw["modes"])
        for mode, raw_mode in zip(prof.modes, raw["modes"]):
            if not any(isinstance(c, dict) for c in raw_mode["channels"]):
                assert mode.footprint == len(raw_mode["channels"]), (path.name, mode.name)
        rel = f"{path.parent.name}/{path.name}"
        for name, n in FOOTPRINTS.get(rel, {}).items():
            assert prof.mode(name).footprint == n, (rel, name)


def test_fine_channels_and_switching_are_resolved(shared):
    prof = ofl_json.read(shared / "ofl/fixtures/martin/mac-viper-performance.json")
    mode = prof.mode("Extended 16-bit")
    assert mode.bytes_of("Pan") == [30, 31]
    assert mode.bytes_of("Dimmer fade") == [1, 2]
    basic = prof.mode("basic 16-bit")  # names match case-insensitively
    assert basic.bytes_of("Dimmer fade") == [1]  # no fine byte in this mode
    switched = [mc for mc in mode.channels if mc.switch_alias]
    assert {mc.switch_alias for mc in switched} >= {"Gobo indexing angle / rotation speed"}
    assert prof.physical.lumens == 26000 and prof.physical.lens_deg == (10, 44)
    assert prof.physical.pan_range_deg == 540 and prof.physical.tilt_range_deg == 268


def test_gobo_resources_resolve_to_the_image_files(shared):
    prof = ofl_json.read(shared / "ofl/fixtures/varytec/hero-spot-230.json")
    images = [s.image for w in prof.wheels.values() for s in w.slots if s.type == "Gobo"]
    # the reader resolves symlinks (a worktree's shared/ links to the one data folder)
    assert images and all(i is None or i.startswith(str(shared.resolve())) for i in images)
    assert any(i is not None for i in images)


@pytest.mark.parametrize("key", builtin_keys())
def test_builtin_profiles_follow_the_ofl_schema(shared, key):
    directory = shared / "ofl" / "schemas"
    data = json.loads(builtin_path(key).read_text())
    assert ofl_json.validate_schema(data, key, directory) is True
    assert load_builtin(key).modes


def test_builtins_load_without_a_schema_copy(monkeypatch):
    monkeypatch.setattr(ofl_json, "schema_dir", lambda: None)
    load_builtin.cache_clear()
    prof = load_builtin("vari-lite/vl2500-spot")
    assert prof.mode("standard").footprint == 22
    assert prof.manufacturer == "Vari-Lite"


def test_schema_violation_names_the_field(shared, tmp_path):
    raw = json.loads((shared / "ofl/fixtures/generic/desk-channel.json").read_text())
    raw["availableChannels"]["Intensity"]["capability"]["type"] = "Brightness"
    p = tmp_path / "f" / "generic" / "x.json"
    p.parent.mkdir(parents=True)
    p.write_text(json.dumps(raw))
    with pytest.raises(FormatError) as err:
        ofl_json.read(p)
    assert str(p) in str(err.value) and "availableChannels" in str(err.value)


def test_structural_checks_without_schemas(monkeypatch, tmp_path):
    monkeypatch.setattr(ofl_json, "schema_dir", lambda: None)
    bad = {"$schema": ofl_json.SCHEMA_URL, "name": "X", "availableChannels": {
        "Dim": {"capabilities": [{"dmxRange": [0, 100], "type": "Intensity"},
                                 {"dmxRange": [120, 255], "type": "NoFunction"}]}},
           "modes": [{"name": "a", "channels": ["Dim"]}]}
    p = tmp_path / "x.json"
    p.write_text(json.dumps(bad))
    with pytest.raises(FormatError, match=r"availableChannels.Dim.capabilities\[1\].dmxRange.*contiguous"):
        ofl_json.read(p)
    bad["availableChannels"]["Dim"] = {"capability": {"type": "Intensity"}}
    bad["modes"][0]["channels"] = ["Dim", "Nope"]
    p.write_text(json.dumps(bad))
    with pytest.raises(FormatError, match=r"modes\[0\].channels\[1\].*unknown channel 'Nope'"):
        ofl_json.read(p)


def test_not_mine_and_broken_json(tmp_path):
    p = tmp_path / "venue.json"
    p.write_text('{"format": "showrender-venue/1"}')
    with pytest.raises(NotMine):
        ofl_json.read(p)
    p.write_text('{"$schema": "x", ')
    with pytest.raises(FormatError, match="line 1.*invalid JSON"):
        ofl_json.read(p)


def test_a_capability_colour_that_is_not_a_name_is_refused(shared):
    """Found by the fuzz test: without a schema copy, a list as a colour crashed the fixture model."""
    import json

    from showrender.errors import FormatError
    from showrender.formats.ofl_json import profile_from_dict

    doc = json.loads((shared / "ofl/fixtures/cameo/flat-par-can-rgb-10-ir.json").read_text())
    doc["availableChannels"]["Blue"]["capability"]["color"] = []
    with pytest.raises(FormatError, match=r"availableChannels\.Blue.*color: expected a non-empty string"):
        profile_from_dict(doc, "bad.json", validate=False)


def test_the_schemas_ship_with_the_package_and_are_the_libraries_copy(shared, monkeypatch):
    monkeypatch.delenv("SHOWRENDER_OFL_SCHEMAS", raising=False)
    here = ofl_json.schema_dir()
    assert here == ofl_json.PACKAGED_SCHEMAS and (here / "LICENSE").is_file()
    theirs = sorted((shared / "libraries/ofl/schemas").glob("*.json"))
    assert len(theirs) == 10
    for p in theirs:
        assert (here / p.name).read_bytes() == p.read_bytes(), p.name
    assert "MIT License" in (here / "LICENSE").read_text()


def test_a_large_library_file_validates_fast_and_once_per_content(shared):
    import time

    path = shared / "libraries/ofl/fixtures/clay-paky/alpha-spot-qwo-800.json"  # 99 kB, 8 s+ before
    data = json.loads(path.read_text())
    ofl_json._validator(str(ofl_json.schema_dir()))  # compiled once per process, not per file
    ofl_json._VALIDATED.clear()
    t = time.process_time()
    assert ofl_json.validate_schema(data, str(path)) is True
    first = time.process_time() - t
    t = time.process_time()
    assert ofl_json.validate_schema(json.loads(path.read_text()), str(path)) is True
    again = time.process_time() - t
    assert first < 1.5 and again < first  # CPU seconds; 0.36 s measured on the shared 2-core machine


def test_the_fast_validator_still_finds_what_the_schema_forbids(shared):
    """The discriminator, uniqueItems and the $ref memo keep every error."""
    raw = json.loads((shared / "libraries/ofl/fixtures/clay-paky/alpha-spot-qwo-800.json").read_text())
    ofl_json.validate_schema(raw, "ok")
    bad = json.loads(json.dumps(raw))
    ch = next(c for c in bad["availableChannels"].values() if "capabilities" in c)
    ch["capabilities"][1]["speedStart"] = "fast-ish"  # not an entity
    with pytest.raises(FormatError, match="availableChannels"):
        ofl_json.validate_schema(bad, "bad")
    dup = json.loads(json.dumps(raw))
    key, ch = next((k, c) for k, c in dup["availableChannels"].items() if "capabilities" in c)
    ch["capabilities"].append(dict(ch["capabilities"][0]))  # capabilities must be unique
    with pytest.raises(FormatError, match=rf"availableChannels\.{re.escape(key)}\.capabilities.*non-unique"):
        ofl_json.validate_schema(dup, "dup")
    unknown = json.loads(json.dumps(raw))
    ch = next(c for c in unknown["availableChannels"].values() if "capabilities" in c)
    ch["capabilities"][0]["type"] = "Brightness"  # no such capability type: no branch of the oneOf
    with pytest.raises(FormatError, match="capabilities.0"):
        ofl_json.validate_schema(unknown, "unknown")


def test_two_dimensional_matrices_name_pixels_as_ofl_does(shared):
    """OFL names pixels of a [4, 4, 1] matrix '(x, y)': 'Red (1, 1)', not 'Red (1, 1, 1)'."""
    prof = ofl_json.read(shared / "libraries/ofl/fixtures/american-dj/illusion-dotz-4-4.json")
    names = {mc.name for m in prof.modes for mc in m.channels}
    pixel_names = [n for n in names if re.search(r"\(\d+, \d+", n)]
    assert pixel_names and all(re.search(r"\(\d+, \d+\)$", n) for n in pixel_names), pixel_names[:3]
    assert any(n.endswith("(4, 4)") for n in pixel_names)
    from showrender.formats.ofl_json import _default_pixel_key

    assert _default_pixel_key([4, 1, 1], 3, 1, 1) == "3" and _default_pixel_key([1, 1, 5], 1, 1, 2) == "2"
    assert _default_pixel_key([4, 1, 3], 2, 1, 3) == "(2, 3)" and _default_pixel_key([2, 2, 2], 1, 2, 1) == "(1, 2, 1)"


def test_redirects_and_the_manufacturers_list_are_refused_with_the_right_reason(shared):
    fixtures = shared / "libraries/ofl/fixtures"
    redirect = next(p for p in sorted(fixtures.rglob("*.json")) if "fixture-redirect" in p.read_text()[:400])
    with pytest.raises(FormatError, match="is an OFL redirect to"):
        ofl_json.read(redirect)
    with pytest.raises(FormatError, match="manufacturers list, not a fixture"):
        ofl_json.read(fixtures / "manufacturers.json")


def test_importer_warnings_are_carried_to_the_profile_and_the_model(shared):
    from showrender.dmx.model import FixtureModel
    from showrender.formats import qlc_qxf

    prof = ofl_json.read(shared / "libraries/ofl/fixtures/chauvet-professional/vesuvio-rgba.json")
    assert any("availableChannels.Strobe.capability: OFL asks for help here: At which DMX values" in w
               for w in prof.warnings), prof.warnings
    model = FixtureModel(prof)
    assert any("Vesuvio" in w and "asks for help" in w for w in model.warnings)
    qlc = qlc_qxf.read(shared / "libraries/qlcplus/Stairville/Stairville-LED-PAR56-MKII-RGBA.qxf")
    assert any("defined twice" in w for w in FixtureModel(qlc).warnings)


def test_a_template_that_spells_an_available_channel_is_that_channel(shared):
    """bt-ledrotor's '$pixelKey Dimmer' for the group 'Master' is its 'Master Dimmer' (was refused)."""
    prof = ofl_json.read(shared / "libraries/ofl/fixtures/briteq/bt-ledrotor.json")
    assert [m.footprint for m in prof.modes] == [5, 12, 33]
    assert prof.channels["Master Dimmer"].pixel is None
