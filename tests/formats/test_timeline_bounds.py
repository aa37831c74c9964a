"""Hostile and damaged timeline files: every length read from a file is
checked against the file's size and a limit before it is used, and every
failure is one line (issue 12). Each case builds its own small input."""

from __future__ import annotations

import io
import struct
import tracemalloc
import zlib
from pathlib import Path

import dpkt
import pytest

from showrender.errors import FormatError, NotMine
from showrender.formats import showrec
from showrender.formats.dmx_csv import read_dmx_csv
from showrender.formats.dmx_pcap import read_dmx_pcap
from showrender.formats.ola_show import read_ola_show
from showrender.formats.showrec import ShowrecReader, read_showrec, write_showrec
from showrender.model.timeline import Frame, Timeline
from showrender.protocols.artnet import build_artdmx

V4_SRC, V4_DST = bytes([10, 0, 0, 5]), bytes([10, 0, 0, 9])


def one_line(err: BaseException) -> str:
    text = str(err)
    assert "\n" not in text and "\r" not in text and "\0" not in text, text
    assert len(text) < 400, text
    return text


# --- .showrec ----------------------------------------------------------------

def small_showrec(path: Path, frames: int = 200) -> Path:
    write_showrec(Timeline(frames=[Frame(i * 22_727, 1, bytes([i % 256]) * 512) for i in range(frames)]), path)
    return path


def rewrite_index(data: bytes, entries: list[tuple[int, int, int, int, tuple[int, ...]]]) -> bytes:
    """The file with its index replaced by ``entries`` (offset, first, last, records, universes),
    checksums valid: only the offsets lie."""
    (index_at,) = struct.unpack_from("<Q", data, len(data) - showrec.TRAILER.size)
    payload = b"".join(showrec.INDEX_ENTRY.pack(o, a, b, r, len(u)) + struct.pack(f"<{len(u)}I", *u)
                       for o, a, b, r, u in entries)
    head = showrec.INDEX_HEAD.pack(showrec.INDEX_MAGIC, len(entries), len(payload), zlib.crc32(payload))
    off = struct.pack("<Q", index_at)
    return data[:index_at] + head + payload + showrec.TRAILER.pack(index_at, zlib.crc32(off), showrec.TRAILER_MAGIC)


def test_index_pointing_past_the_end_is_not_a_struct_error(tmp_path):
    path = small_showrec(tmp_path / "a.showrec")
    data = path.read_bytes()
    with ShowrecReader(path) as r:
        good = r.blocks
    lying = rewrite_index(data, [(b.offset, b.first_us, b.last_us, b.records, b.universes) for b in good]
                          + [(len(data) * 10, 0, 10, 5, (1,))])
    path.write_bytes(lying)
    tl = read_showrec(path)  # was: struct.error
    assert len(tl.frames) == 200  # the blocks are read from their headers instead
    assert any("index: damaged" in w for w in tl.warnings)


def test_index_entry_inside_a_payload_is_skipped_with_a_warning(tmp_path):
    path = small_showrec(tmp_path / "b.showrec")
    with ShowrecReader(path) as r:
        b = r.blocks[0]
    data = path.read_bytes()
    # an offset in the middle of the block's payload: no block header there
    path.write_bytes(rewrite_index(data, [(b.offset + 60, b.first_us, b.last_us, b.records, b.universes)]))
    with ShowrecReader(path) as r:
        frames = list(r.iter_frames())
    assert frames == []
    assert any("no block header there" in w or "checksum" in w for w in r.warnings)


def block_bytes(number: int, payload: bytes, raw_len: int, records: int, universes=(1,)) -> bytes:
    head = showrec.BLOCK_HEAD.pack(showrec.BLOCK_MAGIC, number, 0, 0, records, len(payload), raw_len,
                                   zlib.crc32(payload), len(universes), 0) + struct.pack(f"<{len(universes)}I", *universes)
    return head + showrec.CRC.pack(zlib.crc32(head)) + payload


def header_bytes() -> bytes:
    head = showrec.FILE_HEAD.pack(showrec.MAGIC, 1, 0, 1, 0, 2) + b"{}"
    return head + showrec.CRC.pack(zlib.crc32(head))


def zeros_bomb(mib: int) -> bytes:
    """A zlib stream that inflates to ``mib`` MiB of zeros, built in
    milliseconds: full flushes make every 1 MiB segment identical, so one is
    repeated (the final checksum is wrong, which only a full inflate sees)."""
    c = zlib.compressobj(9)
    first = c.compress(bytes(1 << 20)) + c.flush(zlib.Z_FULL_FLUSH)
    seg = c.compress(bytes(1 << 20)) + c.flush(zlib.Z_FULL_FLUSH)
    return first + seg * (mib - 1) + c.flush()


def test_block_that_inflates_to_3_gib_is_refused_without_inflating(tmp_path):
    bomb = zeros_bomb(3 * 1024)  # 3 GiB of zeros in about 3 MB
    path = tmp_path / "bomb.showrec"
    path.write_bytes(header_bytes() + block_bytes(0, bomb, raw_len=4096, records=1))
    tracemalloc.start()
    try:
        tl = read_showrec(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert tl.frames == []
    assert any("does not inflate to the 4096 bytes" in w for w in tl.warnings), tl.warnings
    assert peak < 64 << 20, f"peak {peak / 1e6:.0f} MB"  # was: 3 GiB inflated


def test_block_declaring_a_huge_raw_length_names_the_limit(tmp_path, monkeypatch):
    payload = zlib.compress(b"\x02\x00\x00\x00\x00")
    path = tmp_path / "big.showrec"
    path.write_bytes(header_bytes() + block_bytes(0, payload, raw_len=3 << 30, records=1))
    with pytest.raises(FormatError) as err:
        read_showrec(path)
    msg = one_line(err.value)
    assert "a block of 3,221,225,472 bytes decompressed" in msg
    assert "beyond the limit max_showrec_block_bytes = 67108864 bytes" in msg
    assert "SHOWRENDER_MAX_SHOWREC_BLOCK_BYTES" in msg


def test_header_metadata_length_past_the_end(tmp_path):
    head = showrec.FILE_HEAD.pack(showrec.MAGIC, 1, 0, 1, 0, 0xFFFFFFF0)
    path = tmp_path / "m.showrec"
    path.write_bytes(head + b"{}" + bytes(4))
    with pytest.raises(FormatError, match="metadata of 4,294,967,280 bytes runs past the end"):
        read_showrec(path)


def test_header_only_file_is_not_closed_cleanly(tmp_path):
    path = tmp_path / "h.showrec"
    path.write_bytes(header_bytes())
    with ShowrecReader(path) as r:
        assert r.closed_cleanly is False and r.blocks == []
        assert any("not closed cleanly" in w and "0 complete blocks" in w for w in r.warnings)


def test_writer_refuses_a_universe_beyond_32_bits(tmp_path):
    with pytest.raises(ValueError, match="32 bits"):
        write_showrec(Timeline(frames=[Frame(0, 2**32 + 1, b"\x01")]), tmp_path / "u.showrec")
    assert not (tmp_path / "u.showrec").exists()  # and no 60-byte file left behind
    assert list(tmp_path.iterdir()) == []


# --- captures -------------------------------------------------------------------

def artnet_packet(i: int) -> bytes:
    u = dpkt.udp.UDP(sport=50000, dport=6454, data=build_artdmx(0, bytes([i]) * 4))
    u.ulen = len(u)
    ip = bytes(dpkt.ip.IP(src=V4_SRC, dst=V4_DST, p=17, data=u))
    return bytes(dpkt.ethernet.Ethernet(src=b"\x02" * 6, dst=b"\xff" * 6, type=0x0800)) + ip


def capture(n: int, ng: bool) -> bytes:
    out = io.BytesIO()
    w = (dpkt.pcapng.Writer if ng else dpkt.pcap.Writer)(out, linktype=1)
    for i in range(n):
        w.writepkt(artnet_packet(i), ts=i * 0.025)
    return out.getvalue()


@pytest.mark.parametrize("claim", [1 << 30, 4_000_000_000])
def test_pcap_first_record_claiming_gigabytes_is_an_error_not_0_frames(tmp_path, claim):
    data = bytearray(capture(20, ng=False))
    struct.pack_into("<I", data, 24 + 8, claim)  # the first record's caplen
    path = tmp_path / "c.pcap"
    path.write_bytes(bytes(data))
    tracemalloc.start()
    try:
        with pytest.raises(FormatError) as err:
            read_dmx_pcap(path)  # was: "0 frames", exit 0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    msg = one_line(err.value)
    assert "first record" in msg and f"{claim:,}" in msg
    assert peak < 16 << 20


def test_pcap_record_over_the_limit_but_inside_the_file(tmp_path, monkeypatch):
    monkeypatch.setenv("SHOWRENDER_MAX_CAPTURE_RECORD_BYTES", "32")  # the packets are 64 bytes
    path = tmp_path / "c.pcap"
    path.write_bytes(capture(3, ng=False))
    with pytest.raises(FormatError) as err:
        read_dmx_pcap(path)
    msg = one_line(err.value)
    assert "beyond the limit max_capture_record_bytes = 32 bytes" in msg and "SHOWRENDER_MAX_CAPTURE_RECORD_BYTES" in msg


def test_pcap_cut_in_a_later_record_keeps_the_packets_before(tmp_path):
    data = bytearray(capture(6, ng=False))
    rec = 16 + len(artnet_packet(0))
    struct.pack_into("<I", data, 24 + 3 * rec + 8, 3_000_000_000)  # the 4th record
    path = tmp_path / "c.pcap"
    path.write_bytes(bytes(data))
    tl = read_dmx_pcap(path)
    assert [f.slots[0] for f in tl.frames] == [0, 1, 2]
    assert any("claims 3,000,000,000 bytes" in w and "read up to there" in w for w in tl.warnings)


@pytest.mark.parametrize("length", [0xFFFFFF00, 4])
def test_pcapng_block_length_is_checked_before_reading(tmp_path, length):
    data = bytearray(capture(5, ng=True))
    # the first Enhanced Packet Block (type 6) after the section and interface blocks
    pos = 0
    while struct.unpack_from("<I", data, pos)[0] != 6:
        pos += struct.unpack_from("<I", data, pos + 4)[0]
    struct.pack_into("<I", data, pos + 4, length)
    path = tmp_path / "c.pcapng"
    path.write_bytes(bytes(data))
    with pytest.raises(FormatError) as err:
        read_dmx_pcap(path)
    one_line(err.value)


def test_pcapng_section_header_length_is_checked(tmp_path):
    data = bytearray(capture(2, ng=True))
    struct.pack_into("<I", data, 4, 0x7FFFFFF0)
    path = tmp_path / "c.pcapng"
    path.write_bytes(bytes(data))
    with pytest.raises(FormatError, match="header") as err:
        read_dmx_pcap(path)
    one_line(err.value)


# --- CSV and OLA numbers -----------------------------------------------------------

@pytest.mark.parametrize("text, where", [
    ("time_s,universe,1\n0.0,4294967297,5\n", "column 2 (universe)"),      # 2**32 + 1: was struct.error
    ("time_s,universe,1\n0.0," + "9" * 5000 + ",5\n", "column 2 (universe)"),
    ("time_s,universe,1\n" + "9" * 5000 + ",1,5\n", "column 1 (time_s)"),
    ("time_s,universe,1\n0.0,1," + "9" * 5000 + "\n", "column 3 (channel 1)"),
    ("time_s,universe,1,2\n0.0,1,1," + "9" * 5000 + "\n", "column 4 (channel 2)"),
    ("time_s,universe,1\n99999999999999.0,1,5\n", "column 1 (time_s)"),    # past 64-bit microseconds
])
def test_csv_numbers_are_bounded_before_int(tmp_path, text, where):
    path = tmp_path / "x.csv"
    path.write_text(text)
    with pytest.raises(FormatError) as err:
        read_dmx_csv(path)
    msg = one_line(err.value)
    assert where in msg


def test_csv_universe_of_32_bits_converts_to_showrec(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("time_s,universe,1\n0.0,4294967295,5\n")
    write_showrec(read_dmx_csv(path), tmp_path / "x.showrec")
    assert read_showrec(tmp_path / "x.showrec").frames[0].universe == 2**32 - 1


@pytest.mark.parametrize("line2, expect", [
    ("1 " + "9" * 5000, "atoi"),                       # a level of 5000 digits: C atoi saturates
    ("1 -" + "9" * 5000, "atoi"),
    ("9" * 5000 + " 1,2", "universe"),                # universe: an error naming the line
    ("0000000000000000000001 7", None),               # leading zeros are still universe 1
])
def test_ola_long_numbers(tmp_path, line2, expect):
    path = tmp_path / "x.show"
    path.write_text(f"OLA Show\n{line2}\n")
    if expect == "universe":
        with pytest.raises(FormatError, match="line 2: universe") as err:
            read_ola_show(path)
        one_line(err.value)
        return
    tl = read_ola_show(path)
    if expect is None:
        assert (tl.frames[0].universe, tl.frames[0].slots) == (1, b"\x07")
    else:
        assert len(tl.frames[0].slots) == 1 and any("atoi" in w for w in tl.warnings)
        assert all(len(w) < 300 for w in tl.warnings)


def test_ola_delay_of_5000_digits(tmp_path):
    path = tmp_path / "x.show"
    path.write_text("OLA Show\n1 5\n" + "9" * 5000 + "\n1 6\n")
    with pytest.raises(FormatError, match="line 3") as err:
        read_ola_show(path)
    one_line(err.value)


# --- empty files ------------------------------------------------------------------------

@pytest.mark.parametrize("reader", [read_showrec, read_dmx_csv, read_ola_show, read_dmx_pcap])
def test_empty_file_is_nobodys(tmp_path, reader):
    path = tmp_path / "empty.showrec"
    path.write_bytes(b"")
    with pytest.raises(NotMine):
        reader(path)  # the CSV reader used to read it as 0 frames
