"""``timeline info`` on a .showrec from its summary section, not its frames (issue 12).

The writer keeps what ``timeline info`` reports as it writes (the
accumulators of :class:`TimelineSummary`) and stores them before the
index on close; ``ShowrecReader.summary`` reads them with the index,
after checking every block's checksums, and decodes no frame. A file
without the section (never closed, written before it existed, frames
written out of time order) or with a damaged block is summarised from
its decoded, time-ordered frames as before. Either way the result equals
the summary of the decoded, time-ordered frames.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import pytest

from showrender.formats import showrec
from showrender.formats.showrec import ShowrecReader, ShowrecWriter, write_showrec
from showrender.model.timeline import Count, Frame, Gap, Timeline, TimelineSummary, sacn_source_names

from .test_showrec import fade_frames


def ordered_summary(path: Path) -> dict:
    """The reference: every frame decoded, in time order, through TimelineSummary.add_frame."""
    with ShowrecReader(path) as r:
        acc, gaps, counts = TimelineSummary(), [], []
        for fr in r.iter_time_ordered(gaps, counts):
            acc.add_frame(fr)
        for g in gaps:
            acc.add_gap(g)
        for c in counts:
            acc.add_count(c)
        return {**acc.result(sacn_source_names(r.meta)), "closed_cleanly": r.closed_cleanly}


def summary(path: Path) -> dict:
    with ShowrecReader(path) as r:
        return r.summary()


def no_frames(monkeypatch):
    def refuse(*_):
        raise AssertionError("decoded into frames")
    monkeypatch.setattr(showrec, "_decode_records", refuse)


def test_a_closed_recording_is_summarised_without_decoding_frames(tmp_path, monkeypatch):
    """Two sources on universe 1 (sACN priority and sequence), a non-level START code, a
    silence over a second, a gap marker and counts, over many blocks of delta frames."""
    frames = fade_frames(600, universes=(1, 2, 3))
    frames += [Frame(f.t_us + 1, 1, f.slots[:200], source="sacn:abcd|Desk B", priority=120, sequence=i % 256)
               for i, f in enumerate(frames[::9])]
    frames += [Frame(f.t_us + 2, 2, b"\x01\x02", start_code=0xCC, source="test") for f in frames[::50]]
    frames = [f for f in frames if not (f.universe == 3 and 4_000_000 < f.t_us < 6_500_000)]  # a silence
    frames.sort(key=lambda f: f.t_us)
    path = tmp_path / "rec.showrec"
    with ShowrecWriter(path, flush_interval_s=None, block_span_us=700_000) as w:
        for f in frames:
            w.add_frame(f)
        w.add_gap(Gap(9_000_000, 9_400_000, 2, "usb unplugged"))
        w.add_count(Count(9_500_000, "overflow", 7, None))
    expected = ordered_summary(path)
    no_frames(monkeypatch)
    got = summary(path)
    assert got == expected
    assert any(g["reason"] == "silence" and g["universe"] == 3 for g in got["gaps"])
    assert got["counts"] == {"overflow": 7} and got["universes"][1]["non_level_frames"] > 0


def test_frames_out_of_order_fall_back_to_the_ordered_summary(tmp_path):
    """Frames written out of time order get no summary section (its silences would need them
    sorted): the reader decodes them, in time order."""
    frames = fade_frames(200)
    frames[10], frames[30] = frames[30], frames[10]  # a capture's reordered packets
    path = tmp_path / "sorted.showrec"
    write_showrec(Timeline(frames=frames), path)  # the whole-timeline writer sorts them back
    path2 = tmp_path / "raw.showrec"
    with ShowrecWriter(path2, flush_interval_s=None) as w:
        for f in frames:
            w.add_frame(f)
    assert summary(path2) == ordered_summary(path2)
    assert summary(path) == ordered_summary(path)


def test_a_damaged_block_is_reported_once_as_before(tmp_path):
    path = tmp_path / "dmg.showrec"
    with ShowrecWriter(path, flush_interval_s=None, block_span_us=500_000) as w:
        for f in fade_frames(100):
            w.add_frame(f)
    with ShowrecReader(path) as r:
        victim = r.blocks[2]
    data = bytearray(path.read_bytes())
    data[victim.offset + 60] ^= 0xFF
    path.write_bytes(bytes(data))
    with ShowrecReader(path) as r:
        got = r.summary()
        warned = list(r.warnings)
    assert got == ordered_summary(path) and len([w for w in warned if "checksum" in w]) == 1


@pytest.mark.parametrize("name", ["captures/Network_A2R_Swisson_DMXW_02.pcapng", "ola/examples/testdata/multiple_unis",
                                  "ola/examples/testdata/partial_frames", "ola/examples/testdata/trailing_timeout"])
def test_real_recordings_summarise_alike(shared, tmp_path, monkeypatch, name):
    from showrender.formats import load_all
    from showrender.formats.registry import registry

    load_all()
    path = tmp_path / "real.showrec"
    write_showrec(registry("timeline").read(shared / name), path)
    expected = ordered_summary(path)
    no_frames(monkeypatch)
    assert summary(path) == expected


def test_a_file_without_the_section_or_never_closed_is_summarised_from_its_frames(tmp_path):
    """A file the recorder never closed has no index and no section; one written before the
    section existed (here: the section cut out, the index moved up) has an index only."""
    path = tmp_path / "rec.showrec"
    with ShowrecWriter(path, flush_interval_s=None, block_span_us=300_000) as w:
        for f in fade_frames(120):
            w.add_frame(f)
    data = path.read_bytes()
    index_at = struct.unpack("<Q", data[-16:-8])[0]
    length, magic = showrec.SUMMARY_FOOT.unpack(data[index_at - showrec.SUMMARY_FOOT.size:index_at])
    start = index_at - showrec.SUMMARY_FOOT.size - length - showrec.SUMMARY_HEAD.size
    old = tmp_path / "old.showrec"
    off = struct.pack("<Q", start)
    old.write_bytes(data[:start] + data[index_at:-16] + off + struct.pack("<I", zlib.crc32(off)) + b"SREN")
    unclosed = tmp_path / "unclosed.showrec"
    unclosed.write_bytes(data[:start])
    expected = ordered_summary(path)
    for p, cleanly in ((old, True), (unclosed, False)):
        with ShowrecReader(p) as r:
            before = r.decoded_blocks
            got = r.summary()
            assert r.decoded_blocks - before >= len(r.blocks)  # every block decoded
        assert got == {**expected, "closed_cleanly": cleanly}
