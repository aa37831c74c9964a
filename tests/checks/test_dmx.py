"""DMX faults: gaps, unpatched data, reserved values, fixtures without data or light."""

from __future__ import annotations

import pytest

from showrender.checks.config import DmxConfig
from showrender.checks.dmx import dmx_faults, reserved_ranges
from showrender.dmx.model import FixtureModel
from showrender.model.patch import PatchedFixture
from showrender.model.timeline import Frame, Gap, Timeline
from showrender.profiles import load_profile


def setup(frames, gaps=()):
    patch = [PatchedFixture("dim1", "generic/dimmer", 1, 1)]
    models = {"dim1": FixtureModel(load_profile("generic/dimmer"))}
    return Timeline(frames=frames, gaps=list(gaps)), patch, models


def levels(t_s, value=200, extra=None):
    slots = bytearray(512)
    slots[0] = value
    for k, v in (extra or {}).items():
        slots[k - 1] = v
    return Frame(int(round(t_s * 1e6)), 1, bytes(slots))


def test_a_3_s_gap_is_flagged_once():
    frames = [levels(i / 30) for i in range(60)] + [levels(5.0 + i / 30) for i in range(60)]
    found = dmx_faults(*setup(frames), DmxConfig(), cue_at=lambda t: "7" if t >= 1.5 else "6")
    assert [p.kind for p in found] == ["dmx_gap"]
    gap = found[0]
    assert gap.start_s == pytest.approx(59 / 30) and gap.end_s == pytest.approx(5.0)
    assert gap.measured == pytest.approx(5.0 - 59 / 30) and gap.cue == "7"


def test_recorder_gap_marker_and_silence_are_one_problem():
    frames = [levels(i / 30) for i in range(30)] + [levels(4.0 + i / 30) for i in range(30)]
    found = dmx_faults(*setup(frames, [Gap(1_100_000, 3_900_000, None, "usb unplugged")]), DmxConfig())
    assert [p.kind for p in found] == ["dmx_gap"]


def test_unpatched_data_and_no_data():
    tl, patch, models = setup([levels(i / 30, extra={100: 5}) for i in range(30)])
    patch.append(PatchedFixture("far", "generic/dimmer", 2, 1))
    models["far"] = FixtureModel(load_profile("generic/dimmer"))
    found = dmx_faults(tl, patch, models, DmxConfig())
    kinds = sorted(p.kind for p in found)
    assert kinds == ["no_data", "unpatched_data"]
    assert next(p for p in found if p.kind == "no_data").fixture == "far"
    assert "addresses 100..100" in next(p for p in found if p.kind == "unpatched_data").message


def test_reserved_value_in_a_middle_no_function_range():
    model = FixtureModel(load_profile("vari-lite/vl2500-wash"))
    table = reserved_ranges(model)
    (key, ranges), = [(k, r) for k, r in table.items() if any(lo == 172 for lo, _, _ in r)]
    offset = model.mode.bytes_of(key)[0]
    patch = [PatchedFixture("w", "vari-lite/vl2500-wash", 1, 1)]
    frames = [levels(0.0, 0, {offset + 1: 10}), levels(1.0, 0, {offset + 1: 200})]
    found = dmx_faults(Timeline(frames=frames), patch, {"w": model}, DmxConfig())
    assert [p.kind for p in found] == ["reserved_value"]
    assert found[0].measured == 200 and found[0].start_s == 1.0


def test_a_streamed_showrec_gives_the_same_faults_as_the_timeline_read_whole(tmp_path):
    """The check reads a .showrec in one pass, block by block, stamps out of order included."""
    from showrender.formats.showrec import ShowrecReader, ShowrecWriter

    model = FixtureModel(load_profile("vari-lite/vl2500-wash"))
    (key, _), = [(k, r) for k, r in reserved_ranges(model).items() if any(lo == 172 for lo, _, _ in r)]
    offset = model.mode.bytes_of(key)[0]
    patch = [PatchedFixture("w", "vari-lite/vl2500-wash", 1, 1), PatchedFixture("far", "generic/dimmer", 3, 1)]
    models = {"w": model, "far": FixtureModel(load_profile("generic/dimmer"))}
    frames = [levels(i / 30 + (0.02 if i % 7 == 3 else 0.0), 0, {offset + 1: 200 if 40 <= i < 50 else 10, 300: 9})
              for i in range(90)]
    frames += [levels(6.0 + i / 30, 0, {offset + 1: 10}) for i in range(30)]           # after a 3 s silence
    frames += [Frame(int(2e6), 2, bytes(8))]                                           # universe 2, once
    path = tmp_path / "faults.showrec"
    with ShowrecWriter(path, flush_interval_s=None, block_span_us=300_000) as w:
        for f in frames:
            w.add_frame(f)
        w.add_gap(Gap(4_000_000, 4_500_000, 1, "cable"))
    with ShowrecReader(path) as reader:
        whole = dmx_faults(reader.timeline(), patch, models, DmxConfig(), end_s=8.0)
        streamed = dmx_faults(reader, patch, models, DmxConfig(), end_s=8.0)
    assert streamed == whole
    assert sorted({p.kind for p in whole}) == ["dmx_gap", "no_data", "reserved_value", "unpatched_data"]


def test_unpatched_data_is_dated_by_its_first_non_zero_frame():
    frames = [levels(0.0), levels(0.1, extra={300: 1}), levels(0.5, extra={300: 2}), levels(0.9, extra={300: 3})]
    found = [p for p in dmx_faults(*setup(frames), DmxConfig()) if p.kind == "unpatched_data"]
    assert len(found) == 1 and (found[0].start_s, found[0].end_s) == (pytest.approx(0.1), pytest.approx(0.9))
