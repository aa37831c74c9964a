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


def _ola(shared, name):
    from showrender.formats.ola_show import read_ola_show

    path = shared / "ola" / "examples" / "testdata" / name
    if not path.is_file():
        pytest.skip(f"OLA sample not found at {path}")
    return read_ola_show(path)


def test_silences_a_frame_apart_are_two_gaps_on_the_ola_sample(shared):
    """OLA's single_uni: a frame at 9.024 s between silences of 1.00 s and 1.02 s. They were
    merged into one 'no DMX for 2.02 s' (the frame between them touches both)."""
    tl = _ola(shared, "single_uni")
    _, patch, models = setup([])
    gaps = [p for p in dmx_faults(tl, patch, models, DmxConfig()) if p.kind == "dmx_gap"]
    spans = [(round(p.start_s, 3), round(p.end_s, 3)) for p in gaps]
    assert (8.02, 9.024) in spans and (9.024, 10.043) in spans, spans
    assert max(p.measured for p in gaps) < 1.1  # no silence of single_uni is longer than 1.05 s
    assert len(gaps) == 8  # the 8 silences timeline info lists


def test_overlapping_silences_of_two_universes_say_each_one_on_the_ola_sample(shared):
    """OLA's multiple_unis: universe 1 silent 0.36-6.63 s and three times more, universe 3 from
    3.305 s to the end; they overlap, so one problem, but DMX kept coming on universe 1 at
    6.63, 7.38, 8.40 and 9.39 s: not 'no DMX for 10.07 s (universe 1, 3)'."""
    tl = _ola(shared, "multiple_unis")
    _, patch, models = setup([])
    patch.append(PatchedFixture("dim3", "generic/dimmer", 3, 1))
    models["dim3"] = models["dim1"]
    gaps = [p for p in dmx_faults(tl, patch, models, DmxConfig(), end_s=10.433) if p.kind == "dmx_gap"]
    assert len(gaps) == 1
    gap = gaps[0]
    assert gap.start_s == pytest.approx(0.36) and gap.end_s == pytest.approx(10.433)
    assert gap.measured == pytest.approx(10.433 - 3.305)  # universe 3's silence, the longest one
    assert "universe 1 for 6.27 s (0.36-6.63 s), 1.02 s (7.38-8.40 s)" in gap.message
    assert "universe 3 for 7.13 s (3.31-10.43 s)" in gap.message
    assert "10.07" not in gap.message


def test_a_gap_marker_inside_a_silence_is_one_problem_naming_both():
    frames = [levels(i / 30) for i in range(30)] + [levels(4.0 + i / 30) for i in range(30)]
    gap, = dmx_faults(*setup(frames, [Gap(1_100_000, 3_900_000, None, "usb unplugged")]), DmxConfig())
    assert gap.measured == pytest.approx(4.0 - 29 / 30)
    assert gap.message.startswith("no DMX on universe 1 for 3.03 s") and "every universe for 2.80 s" in gap.message


DESK = "sacn:" + "0a" * 16 + "|FOH Desk"
BACKUP = "sacn:" + "0b" * 16 + "|Backup"


def sacn(t_s, source, priority, extra=None):
    f = levels(t_s, extra=extra)
    return Frame(f.t_us, 1, f.slots, source=source, priority=priority)


def test_a_desk_lost_while_its_backup_goes_on_is_a_gap_of_that_source():
    """sACN main desk (priority 150) and a tracking backup (100) on universe 1; the desk stops
    at 2 s and the backup carries the show to 6 s. The universe is never silent, so no gap was
    reported: the desk's loss (the look jumping to the backup's after E1.31's 2.5 s) went unseen."""
    frames = sorted([sacn(i / 20, DESK, 150) for i in range(41)] + [sacn(i / 20, BACKUP, 100) for i in range(121)],
                    key=lambda f: f.t_us)
    gap, = dmx_faults(*setup(frames), DmxConfig())
    assert gap.kind == "dmx_gap" and (gap.start_s, gap.end_s) == pytest.approx((2.0, 6.0))
    assert gap.measured == pytest.approx(4.0)
    assert "universe 1 from sacn:FOH Desk (cid 0a0a" in gap.message and "other sources went on" in gap.message


def test_a_source_back_after_a_silence_and_both_silent_together():
    desk = [sacn(i / 20, DESK, 150) for i in range(41)] + [sacn(5 + i / 20, DESK, 150) for i in range(21)]
    backup = [sacn(i / 20, BACKUP, 100) for i in range(121)]
    found = dmx_faults(*setup(sorted(desk + backup, key=lambda f: f.t_us)), DmxConfig())
    assert [(p.start_s, p.end_s) for p in found] == [pytest.approx((2.0, 5.0))]
    # both stop: one universe silence, the desk's own silence inside it is not said twice
    both = [f for f in desk + backup if f.t_us <= 2_000_000] + [sacn(4.0, DESK, 150), sacn(4.0, BACKUP, 100)]
    gap, = dmx_faults(*setup(sorted(both, key=lambda f: f.t_us)), DmxConfig())
    assert gap.message == "no DMX for 2.00 s (universe 1; limit 1 s)"


def test_levels_of_a_losing_source_are_not_unpatched_data():
    """A backup at priority 100 holds address 300 at 200; the desk at 150 wins and sends 0
    there, so nothing reaches address 300: no unpatched data (the scan read every source's
    frames as if each were the output). At equal priority the merge is HTP and it does."""
    desk = [sacn(i / 20, DESK, 150) for i in range(40)]
    backup = [sacn(i / 20, BACKUP, 100, extra={300: 200}) for i in range(40)]
    found = dmx_faults(*setup(sorted(desk + backup, key=lambda f: f.t_us)), DmxConfig())
    assert not [p for p in found if p.kind == "unpatched_data"]
    backup = [sacn(i / 20, BACKUP, 150, extra={300: 200}) for i in range(40)]
    found = dmx_faults(*setup(sorted(desk + backup, key=lambda f: f.t_us)), DmxConfig())
    assert [p.kind for p in found] == ["unpatched_data"] and "addresses 300..300" in found[0].message


def test_a_gap_marker_before_the_first_frame_is_no_gap_of_the_show():
    """A USB widget plugged in 3 s after the recorder started (its marker 1.0-4.0 s), the first
    frame at 4.96 s, the show's time 0: the marker was an error 'no DMX for 3.00 s' at
    -3.96..-0.96 s (the table printed 0:00.000-0:00.000). One across time 0 starts there."""
    frames = [Frame(4_960_000 + i * 25_000, 1, levels(0).slots) for i in range(200)]
    _, patch, models = setup([])
    assert dmx_faults(Timeline(frames=frames, gaps=[Gap(1_000_000, 4_000_000, None, "usb")]), patch, models,
                      DmxConfig()) == []
    gap, = dmx_faults(Timeline(frames=frames, gaps=[Gap(4_000_000, 6_960_000, 1, "usb")]), patch, models, DmxConfig())
    assert (gap.start_s, gap.end_s) == pytest.approx((0.0, 2.0))


def test_the_scans_merge_is_merge_states():
    import random

    from showrender.checks.dmx import _merged
    from showrender.model.timeline import merge_state

    rng = random.Random(0)
    for _ in range(2000):
        fs = [Frame(rng.randrange(0, 5_000_000), 1, bytes(rng.randrange(256) for _ in range(rng.randrange(20))),
                    source=f"s{k}", priority=rng.choice([None, 50, 100, 150])) for k in range(rng.randrange(1, 4))]
        assert _merged(fs, 5_000_000) == merge_state(fs, 5_000_000).levels.get(1, b""), fs


def test_a_no_function_range_named_open_is_no_reserved_value(shared):
    """OFL's Varytec Hero Spot 230 prism: 0-7 NoFunction 'Open', 8-99 circular prism,
    100-130 NoFunction 'Open', 131-255 linear prism. 100-130 is the prism out between two
    prisms (the MAC Viper's animation wheel has the same 'Open' at 21-30): it was a
    reserved_value warning whenever a desk parked the prism there."""
    path = shared / "ofl" / "fixtures" / "varytec" / "hero-spot-230.json"
    if not path.is_file():
        pytest.skip(f"OFL fixture not found at {path}")
    model = FixtureModel(load_profile(path), "18-channel")
    key = next(k for k, ch in model.profile.channels.items() if ch.name == "Prism")
    assert not any(lo == 100 for lo, _, _ in reserved_ranges(model).get(key, []))
    offset = model.mode.bytes_of(key)[0]
    patch = [PatchedFixture("hero", str(path), 1, 1)]
    frames = [levels(i / 10, 0, {offset + 1: 115}) for i in range(10)]
    assert not [p for p in dmx_faults(Timeline(frames=frames), patch, {"hero": model}, DmxConfig())
                if p.kind == "reserved_value" and "Prism" in p.message]
    # the uncommented and 'Reserved' ones stay reserved (the VL2500 Wash's control 172-248)
    wash = FixtureModel(load_profile("vari-lite/vl2500-wash"))
    assert any(lo == 172 for r in reserved_ranges(wash).values() for lo, _, _ in r)


def test_a_reserved_value_held_is_dated_to_its_last_frame():
    """The VL2500 Wash's control channel parked at 200 (reserved 172-248) for 9.9 s: the scan
    skips a frame equal to the last, and so never moved the last time: '0.0-0.0 s'."""
    model = FixtureModel(load_profile("vari-lite/vl2500-wash"))
    (key, _), = [(k, r) for k, r in reserved_ranges(model).items() if any(lo == 172 for lo, _, _ in r)]
    offset = model.mode.bytes_of(key)[0]
    patch = [PatchedFixture("w", "vari-lite/vl2500-wash", 1, 1)]
    frames = [levels(i / 10, 0, {offset + 1: 200}) for i in range(100)] + [levels(10.0, 0, {offset + 1: 10})]
    found, = [p for p in dmx_faults(Timeline(frames=frames), patch, {"w": model}, DmxConfig()) if p.kind == "reserved_value"]
    assert (found.start_s, found.end_s) == (0.0, pytest.approx(9.9))


def test_a_fixture_a_short_frame_covers_in_part_is_told_so_on_the_ola_sample(shared):
    """OLA's partial_frames: frames of 18, 28 and 20 slots. A fixture at 20..38 gets its first
    9 channels; it was told it 'never receives data'."""
    tl = _ola(shared, "partial_frames")
    patch = [PatchedFixture("spot2", "generic/moving-spot", 1, 20), PatchedFixture("spot3", "generic/moving-spot", 1, 39)]
    models = {fx.id: FixtureModel(load_profile("generic/moving-spot")) for fx in patch}
    found = {p.fixture: p.message for p in dmx_faults(tl, patch, models, DmxConfig()) if p.kind == "no_data"}
    assert found["spot2"].startswith("spot2 receives only its first 9 of 19 channels: universe 1 frames have at most 28")
    assert found["spot3"].startswith("spot3 never receives data")


def test_a_universe_no_fixture_uses_is_no_gap_on_the_ola_sample(shared):
    """multiple_unis with the patch on universe 1 only: universe 3 (its levels stop at 3.305 s)
    plays no part in the show, but its silence was an error that failed the check; its levels
    are still unpatched data."""
    tl = _ola(shared, "multiple_unis")
    _, patch, models = setup([])
    found = dmx_faults(tl, patch, models, DmxConfig(), end_s=10.433)
    gaps = [p for p in found if p.kind == "dmx_gap"]
    assert [p.message for p in gaps] == ["no DMX for 6.27 s (universe 1; limit 1 s)",
                                         "no DMX for 1.02 s (universe 1; limit 1 s)",
                                         "no DMX for 1.02 s (universe 1; limit 1 s)"]
    assert "universe 3 addresses 1..2 carry levels but no fixture is patched there" in [
        p.message for p in found if p.kind == "unpatched_data"]


def test_a_desk_that_terminates_its_stream_hands_over_and_is_not_lost(tmp_path):
    """E1.31 Stream_Terminated: the desk says goodbye with its last packets (a handover to the
    backup on purpose). The capture import and the recorder count it (sacn_terminated, per
    universe); the desk's silence after it is no gap, streamed from a .showrec or read whole."""
    from showrender.formats.showrec import ShowrecReader, ShowrecWriter
    from showrender.model.timeline import Count

    frames = sorted([sacn(i / 20, DESK, 150) for i in range(41)] + [sacn(i / 20, BACKUP, 100) for i in range(121)],
                    key=lambda f: f.t_us)
    bye = Count(2_020_000, "sacn_terminated", 1, 1)
    tl, patch, models = setup(frames)
    tl.counts = [bye]
    assert dmx_faults(tl, patch, models, DmxConfig()) == []
    path = tmp_path / "handover.showrec"
    with ShowrecWriter(path, flush_interval_s=None) as w:
        for f in frames:
            w.add_frame(f)
        w.add_count(bye)
    with ShowrecReader(path) as reader:
        assert dmx_faults(reader, patch, models, DmxConfig()) == []
    tl.counts = [Count(5_000_000, "sacn_terminated", 1, 1)]  # a termination long after: the desk was lost
    assert [p.kind for p in dmx_faults(tl, patch, models, DmxConfig())] == ["dmx_gap"]
