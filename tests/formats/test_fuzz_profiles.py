"""Any bytes or mutated sample gives a profile or a clear error: never a crash or a hang."""

from __future__ import annotations

import copy
import io
import json
import os
import zipfile

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from showrender.errors import NotMine, ShowrenderError
from showrender.dmx.model import FixtureModel
from showrender.formats import gdtf, ofl_json, qlc_qxf
from showrender.model.fixture import FixtureProfile

FUZZ = settings(max_examples=int(os.environ.get("SHOWRENDER_FUZZ_EXAMPLES", "40")), deadline=None, suppress_health_check=list(HealthCheck))


def _try(reader, path):
    try:
        prof = reader(path)
    except (ShowrenderError, NotMine):
        return
    assert isinstance(prof, FixtureProfile)
    for mode in prof.modes:  # the model must cope with whatever the reader accepted
        FixtureModel(prof, mode.name).evaluate(bytes(range(256))[: mode.footprint])


@FUZZ
@given(data=st.binary(max_size=2048), ext=st.sampled_from([".json", ".qxf", ".gdtf"]))
def test_random_bytes(tmp_path_factory, data, ext):
    p = tmp_path_factory.mktemp("fz") / f"f{ext}"
    p.write_bytes(data)
    _try({".json": ofl_json.read, ".qxf": qlc_qxf.read, ".gdtf": gdtf.read}[ext], p)


def _leaves(obj, path=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _leaves(v, path + (i,))
    yield path


JUNK = st.one_of(st.none(), st.booleans(), st.integers(-70000, 70000), st.floats(allow_nan=True),
                 st.text(max_size=12), st.lists(st.integers(-5, 300), max_size=3), st.just({}), st.just("$pixelKey"))


@FUZZ
@given(data=st.data())
def test_mutated_ofl_files(shared, tmp_path_factory, data):
    name = data.draw(st.sampled_from(["generic/desk-channel.json", "generic/pan-tilt.json",
                                      "generic/4-channel-dimmer-pack.json", "cameo/flat-par-can-rgb-10-ir.json"]))
    doc = json.loads((shared / "ofl/fixtures" / name).read_text())
    for _ in range(data.draw(st.integers(1, 3))):
        paths = [p for p in _leaves(doc) if p]
        target = data.draw(st.sampled_from(paths))
        parent = doc
        for k in target[:-1]:
            parent = parent[k]
        parent[target[-1]] = data.draw(JUNK)
    p = tmp_path_factory.mktemp("ofl") / "fixtures" / "generic" / "x.json"
    p.parent.mkdir(parents=True)
    p.write_text(json.dumps(doc))
    _try(ofl_json.read, p)
    try:  # and without the schema: the structural checks alone must hold
        prof = ofl_json.profile_from_dict(copy.deepcopy(doc), str(p), validate=False)
    except ShowrenderError:
        return
    for mode in prof.modes:
        FixtureModel(prof, mode.name).evaluate(bytes(mode.footprint))


def _mutate(raw: bytes, data) -> bytes:
    b = bytearray(raw)
    for _ in range(data.draw(st.integers(1, 8))):
        i = data.draw(st.integers(0, len(b) - 1))
        op = data.draw(st.integers(0, 2))
        if op == 0:
            b[i] = data.draw(st.integers(0, 255))
        elif op == 1:
            del b[i:i + data.draw(st.integers(1, 40))]
        else:
            b[i:i] = data.draw(st.sampled_from([b"<", b">", b'"', b"&", b"Min=\"999\"", b"<Channel>", b"\x00"]))
    return bytes(b)


@FUZZ
@given(data=st.data())
def test_mutated_qxf_files(shared, tmp_path_factory, data):
    name = data.draw(st.sampled_from(["Stairville/Stairville-LED-PAR56.qxf", "Vari-Lite/Vari-Lite-VL2500-Wash.qxf"]))
    raw = (shared / "qlcplus/resources/fixtures" / name).read_bytes()
    p = tmp_path_factory.mktemp("qxf") / "x.qxf"
    p.write_bytes(_mutate(raw, data))
    _try(qlc_qxf.read, p)


@FUZZ
@given(data=st.data())
def test_mutated_gdtf_files(shared, tmp_path_factory, data):
    src = zipfile.ZipFile(shared / "gdtf/BlenderDMX@LED_PAR_64_RGBW@v0.3.gdtf")
    desc = src.read("description.xml")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("description.xml", _mutate(desc, data))
    p = tmp_path_factory.mktemp("gdtf") / "x.gdtf"
    blob = buf.getvalue()
    if data.draw(st.booleans()):
        blob = _mutate(blob, data)  # the zip itself damaged
    p.write_bytes(blob)
    _try(gdtf.read, p)
