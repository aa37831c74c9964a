"""The native recording: exact round trips, crash safety, seeking."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from showrender.errors import FormatError, NotMine
from showrender.formats import showrec
from showrender.formats.showrec import ShowrecReader, ShowrecWriter, read_showrec, write_showrec
from showrender.model.timeline import Count, Frame, Gap, Timeline

REPO = Path(__file__).resolve().parents[2]


def fade_frames(n: int, universes=(1, 2), rate_hz: float = 44.0, source: str = "test") -> list[Frame]:
    """Two fades crossing on every universe, one frame per universe per tick."""
    out = []
    for i in range(n):
        t = int(i * 1e6 / rate_hz)
        for u in universes:
            slots = bytearray(512)
            slots[0:8] = bytes([(i + u) % 256] * 8)
            slots[100 + u] = 255 - i % 256
            out.append(Frame(t, u, bytes(slots), source=source))
    return out


def test_round_trip_keeps_every_field(tmp_path):
    frames = [
        Frame(0, 1, bytes(512), source="enttec:/dev/ttyUSB0"),
        Frame(10, 1, bytes([1]) + bytes(511), source="enttec:/dev/ttyUSB0"),
        Frame(10, 1, bytes([1]) + bytes(511), source="enttec:/dev/ttyUSB0"),  # repeat
        Frame(20, 7, bytes([9, 8, 7]), source="sacn:ab", priority=150, sequence=255),
        Frame(21, 7, bytes([9, 8]), source="sacn:ab", priority=0, sequence=0),  # length change
        Frame(22, 7, b"", source="sacn:ab"),  # zero slots
        Frame(30, 1, bytes([0xCC, 1, 2]), start_code=0xCC, source="enttec:/dev/ttyUSB0"),
        Frame(2**40, 63999, bytes(range(256)) * 2, source="artnet:10.0.0.1", sequence=3),
    ]
    tl = Timeline(
        frames=frames,
        gaps=[Gap(15, 19, None, "unplugged"), Gap(25, 26, 7, "")],
        counts=[Count(11, "corrupt", 2, 1), Count(12, "artpoll", 1, None)],
        meta={"source": "test", "start_unix_us": "1700000000000000"},
    )
    path = tmp_path / "a.showrec"
    write_showrec(tl, path)
    back = read_showrec(path)
    assert back.frames == frames
    assert back.gaps == tl.gaps
    assert back.counts == tl.counts
    assert back.meta == {**tl.meta, "format": "showrec"}
    assert back.warnings == []


def test_unchanged_frames_cost_a_few_bytes(tmp_path):
    frames = [Frame(i * 22727, 1, bytes(range(256)) * 2) for i in range(4000)]
    path = tmp_path / "still.showrec"
    write_showrec(Timeline(frames=frames), path)
    assert read_showrec(path).frames == frames
    assert path.stat().st_size < 4000 * 5  # 1% of the raw 512 bytes per frame


def test_not_mine_and_wrong_version(tmp_path):
    other = tmp_path / "x.showrec"
    other.write_bytes(b"OLA Show\n")
    with pytest.raises(NotMine):
        read_showrec(other)
    path = tmp_path / "v2.showrec"
    write_showrec(Timeline(frames=fade_frames(3)), path)
    data = bytearray(path.read_bytes())
    data[8:10] = struct.pack("<H", 2)
    path.write_bytes(bytes(data))
    with pytest.raises(FormatError, match=r"v2.showrec: header.version: version 2.0; this showrender reads 1.x"):
        read_showrec(path)


def test_flushes_by_wall_clock(tmp_path):
    now = [0.0]
    path = tmp_path / "live.showrec"
    w = ShowrecWriter(path, clock=lambda: now[0], flush_interval_s=0.5)
    w.add_frame(Frame(0, 1, bytes(512)))
    assert ShowrecReader(path).blocks == []  # still buffered
    now[0] = 0.6
    w.tick()
    with ShowrecReader(path) as r:
        assert len(r.blocks) == 1
        assert list(r.iter_frames()) == [Frame(0, 1, bytes(512))]
    w.close()


def test_every_truncation_reads_back_the_complete_blocks(tmp_path):
    path = tmp_path / "full.showrec"
    frames = fade_frames(200)
    with ShowrecWriter(path, flush_interval_s=None, block_span_us=500_000) as w:
        for f in frames:
            w.add_frame(f)
    data = path.read_bytes()
    with ShowrecReader(path) as r:
        blocks = r.blocks
    assert len(blocks) >= 8
    index_at = struct.unpack("<Q", data[-16:-8])[0]
    # the last block ends where the summary section (before the index) starts
    length, magic = showrec.SUMMARY_FOOT.unpack(data[index_at - showrec.SUMMARY_FOOT.size:index_at])
    assert magic == showrec.SUMMARY_END
    last_end = index_at - showrec.SUMMARY_FOOT.size - length - showrec.SUMMARY_HEAD.size
    ends = [b.offset for b in blocks[1:]] + [last_end]  # where each block ends
    cut_points = sorted({blocks[0].offset, *ends, *(e - 1 for e in ends), *(e + 7 for e in ends), len(data) - 5})
    for cut in cut_points:
        cut_path = tmp_path / f"cut{cut}.showrec"
        cut_path.write_bytes(data[:cut])
        tl = read_showrec(cut_path)
        complete = sum(1 for e in ends if e <= cut)
        expected = sum(b.records for b in blocks[:complete])
        assert len(tl.frames) == expected
        assert tl.frames == frames[:expected]
        if cut not in ends and blocks[0].offset < cut < index_at:  # a torn block
            assert any("not closed cleanly" in w for w in tl.warnings)


def test_damaged_block_is_skipped_and_reading_resumes(tmp_path):
    path = tmp_path / "dmg.showrec"
    frames = fade_frames(100)
    with ShowrecWriter(path, flush_interval_s=None, block_span_us=500_000) as w:
        for f in frames:
            w.add_frame(f)
    with ShowrecReader(path) as r:
        blocks = r.blocks
    data = bytearray(path.read_bytes())
    victim = blocks[2]
    data[victim.offset + 60] ^= 0xFF  # inside the payload
    path.write_bytes(bytes(data))
    tl = read_showrec(path)
    lost = victim.records
    assert len(tl.frames) == len(frames) - lost
    assert any("checksum does not match" in w for w in tl.warnings)
    # and the same damage in a header, on a file without its index
    data = bytearray(path.read_bytes())
    data[victim.offset + 60] ^= 0xFF
    data[victim.offset + 10] ^= 0xFF
    index_at = struct.unpack("<Q", bytes(data[-16:-8]))[0]
    path.write_bytes(bytes(data[:index_at]))
    tl = read_showrec(path)
    assert len(tl.frames) == len(frames) - lost
    assert any("damaged block" in w and "resumes" in w for w in tl.warnings)


def test_seek_reads_few_blocks_of_a_long_recording(tmp_path):
    path = tmp_path / "long.showrec"
    frames = fade_frames(44 * 600, universes=(1, 2, 3, 4))  # 10 minutes
    with ShowrecWriter(path, flush_interval_s=None) as w:
        for f in frames:
            w.add_frame(f)
    with ShowrecReader(path) as r:
        assert len(r.blocks) > 250
        t = 377_123_456
        state = r.state_at(t)
        assert r.decoded_blocks <= 3
        expected = Timeline(frames=frames).state_at(t)
        assert state == expected
        assert list(r.iter_frames(t, t + 100_000)) == [f for f in frames if t <= f.t_us <= t + 100_000]
        assert r.decoded_blocks <= 6


def test_seek_without_index_reads_headers_only(tmp_path):
    path = tmp_path / "crashed.showrec"
    frames = fade_frames(44 * 60, universes=(1,))
    w = ShowrecWriter(path, flush_interval_s=None, block_span_us=500_000)
    for f in frames:
        w.add_frame(f)
    w.flush()  # never closed: no index
    with ShowrecReader(path) as r:
        assert len(r.blocks) > 100
        assert r.state_at(30_000_000).levels[1] == [f for f in frames if f.t_us <= 30_000_000][-1].slots
        assert r.decoded_blocks <= 7  # 2.5 s of sACN timeout at 0.5 s blocks


def test_sigkill_mid_stream_loses_at_most_the_last_half_second(tmp_path):
    path = tmp_path / "killed.showrec"
    progress = tmp_path / "progress"
    script = textwrap.dedent(f"""
        import time
        from showrender.formats.showrec import ShowrecWriter
        from showrender.model.timeline import Frame
        w = ShowrecWriter({str(path)!r}, flush_interval_s=0.2)
        t0 = time.monotonic()
        i = 0
        while True:
            w.add_frame(Frame(i * 1000, 1, bytes([i % 256]) * 512))
            i += 1
            if i % 50 == 0:
                with open({str(progress)!r}, "w") as p:
                    p.write(f"{{i}} {{time.monotonic() - t0}}")
            time.sleep(0.001)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=REPO)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        if progress.exists() and progress.read_text().split() and int(progress.read_text().split()[0]) >= 600:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    written = int(progress.read_text().split()[0])
    tl = read_showrec(path)
    assert len(tl.frames) >= 300
    assert [f.t_us for f in tl.frames] == [i * 1000 for i in range(len(tl.frames))]
    assert all(f.slots == bytes([i % 256]) * 512 for i, f in enumerate(tl.frames))
    assert written - len(tl.frames) < 600


def test_registered_for_timelines():
    from showrender.formats.registry import registry

    fmt = registry("timeline").get("showrec")
    assert fmt.read is read_showrec and fmt.write is write_showrec
    assert showrec.FORMAT is fmt


def test_merged_state_follows_e131_priority_htp_and_timeout(tmp_path):
    frames = [
        Frame(0, 1, bytes([10, 200, 5]), source="artnet:a"),
        Frame(10, 1, bytes([50, 20]), source="artnet:b"),               # equal priority, shorter: HTP per slot
        Frame(20, 2, bytes([1, 2]), source="sacn:low", priority=50),
        Frame(30, 2, bytes([9]), source="sacn:high", priority=150),     # the highest priority wins alone
        Frame(40, 3, bytes([7]), source="desk", start_code=0xCC),       # RDM: never levels
    ]
    path = tmp_path / "m.showrec"
    write_showrec(Timeline(frames=frames), path)
    with ShowrecReader(path) as r:
        state = r.state_at(1_000)
        assert state.levels == {1: bytes([50, 200, 5]), 2: bytes([9])}
        assert state.winner == {1: "artnet:a+artnet:b", 2: "sacn:high"}
        late = r.state_at(30 + 2_600_000)  # both sACN sources silent for more than 2.5 s
        assert late.levels == {1: bytes([50, 200, 5])}
