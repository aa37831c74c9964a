"""Art-Net and sACN captures: the sample capture, every link layer, IPv6,
fragments, sequence checks."""

from __future__ import annotations

import io
import statistics
import struct
from pathlib import Path

import dpkt
import pytest

from showrender.errors import FormatError, NotMine
from showrender.formats.dmx_pcap import read_dmx_pcap
from showrender.protocols.artnet import build_artdmx, build_artpoll, build_artsync
from showrender.protocols.sacn import build_sacn

CAPTURE = (Path(__file__).resolve().parents[2].parent / "shared" / "data" / "captures"
           / "Network_A2R_Swisson_DMXW_02.pcapng")
V4_SRC, V4_DST = bytes([10, 0, 0, 5]), bytes([10, 0, 0, 9])
V6_SRC, V6_DST = bytes(15) + b"\x05", bytes(15) + b"\x09"


def test_sample_capture():
    if not CAPTURE.is_file():
        pytest.skip(f"sample capture not found at {CAPTURE}")
    tl = read_dmx_pcap(CAPTURE)
    # Art-Net SubUni 1 / Net 0 = Port-Address 1 = showrender universe 2
    assert tl.universes() == [2]
    assert len(tl.frames) == 433
    assert {len(f.slots) for f in tl.frames} == {512}
    assert len({f.slots for f in tl.frames}) == 234
    assert {f.source for f in tl.frames} == {"artnet:2.0.0.102"}
    gaps = [b.t_us - a.t_us for a, b in zip(tl.frames, tl.frames[1:])]
    assert statistics.median(gaps) == pytest.approx(31_300, abs=200)
    span = tl.frames[-1].t_us - tl.frames[0].t_us
    assert 432 / (span / 1e6) == pytest.approx(32, abs=0.5)
    assert tl.meta["start_unix_us"] == "1774025894209215"
    totals = tl.totals()
    assert totals["artsync"] == 400
    assert totals["skipped ArtPollReply"] == 672
    assert "sequence_lost" not in totals and "out_of_order" not in totals
    assert tl.meta["artnet.port_address.1"] == "universe 2"


def udp(payload: bytes, port: int = 6454) -> dpkt.udp.UDP:
    u = dpkt.udp.UDP(sport=50000, dport=port, data=payload)
    u.ulen = len(u)
    return u


def ipv4(payload: bytes, port: int = 6454, mf: int = 0) -> bytes:
    return bytes(dpkt.ip.IP(src=V4_SRC, dst=V4_DST, p=17, mf=mf, data=udp(payload, port)))


def ipv6(payload: bytes, port: int = 6454) -> bytes:
    u = udp(payload, port)
    return bytes(dpkt.ip6.IP6(src=V6_SRC, dst=V6_DST, nxt=17, hlim=64, data=u, plen=len(u)))


def frame_for(linktype: int, ip: bytes, version: int = 4) -> bytes:
    ethertype = 0x0800 if version == 4 else 0x86DD
    if linktype == 1:
        return bytes(dpkt.ethernet.Ethernet(src=b"\x02" * 6, dst=b"\xff" * 6, type=ethertype)) + ip
    if linktype == 0:
        return struct.pack("<I", 2 if version == 4 else 30) + ip
    if linktype == 108:
        return struct.pack(">I", 2 if version == 4 else 24) + ip
    if linktype == 113:
        return struct.pack(">HHH8sH", 0, 1, 6, b"\x02" * 6, ethertype) + ip
    if linktype == 276:
        return struct.pack(">HHIHBB8s", ethertype, 0, 2, 1, 0, 6, b"\x02" * 6) + ip
    if linktype == 101:
        return ip
    raise AssertionError(linktype)


def capture(packets: list[tuple[float, bytes]], linktype: int = 1, ng: bool = False) -> bytes:
    out = io.BytesIO()
    writer = (dpkt.pcapng.Writer if ng else dpkt.pcap.Writer)(out, linktype=linktype)
    for ts, buf in packets:
        writer.writepkt(buf, ts=ts)
    return out.getvalue()


@pytest.mark.parametrize("linktype", [1, 0, 108, 113, 276, 101])
@pytest.mark.parametrize("version", [4, 6])
@pytest.mark.parametrize("ng", [False, True])
def test_link_layers_and_ip_versions(tmp_path, linktype, version, ng):
    make_ip = ipv4 if version == 4 else ipv6
    packets = [
        (1000.0, frame_for(linktype, make_ip(build_artdmx(0, bytes([1, 2, 3, 4]), sequence=1)), version)),
        (1000.025, frame_for(linktype, make_ip(build_artpoll()), version)),
        (1000.05, frame_for(linktype, make_ip(build_sacn(7, bytes([9] * 10), sequence=0, priority=150), 5568), version)),
        (1000.5, frame_for(linktype, make_ip(build_artdmx(0x123, bytes([5, 6]), sequence=2)), version)),
    ]
    path = tmp_path / "c.pcap"
    path.write_bytes(capture(packets, linktype, ng))
    tl = read_dmx_pcap(path)
    got = [(f.t_us, f.universe, f.slots, f.priority, f.sequence) for f in tl.frames]
    assert got == [
        (0, 1, bytes([1, 2, 3, 4]), None, 1),
        (50_000, 7, bytes([9] * 10), 150, 0),
        (500_000, 0x124, bytes([5, 6]), None, 2),
    ]
    assert tl.totals()["skipped ArtPoll"] == 1
    src = "10.0.0.5" if version == 4 else "::5"
    assert tl.frames[0].source == f"artnet:{src}"


def test_fragments_are_refused_with_a_count(tmp_path):
    packets = [(1.0, frame_for(1, ipv4(build_artdmx(0, bytes(512)), mf=1))),
               (1.1, frame_for(1, ipv4(build_artdmx(0, bytes(512)), mf=1))),
               (1.2, frame_for(1, ipv4(build_artdmx(0, bytes(2)))))]
    path = tmp_path / "frag.pcap"
    path.write_bytes(capture(packets))
    tl = read_dmx_pcap(path)
    assert len(tl.frames) == 1
    assert tl.totals()["ip_fragment"] == 2
    assert tl.warnings[0].startswith("2 IP fragments refused")


def test_sacn_sequence_and_streams(tmp_path):
    seqs = [10, 11, 13, 12, 14, 100, 254, 255, 0, 1]
    packets = [(i * 0.02, frame_for(1, ipv4(build_sacn(1, bytes([s]), sequence=s), 5568))) for i, s in enumerate(seqs)]
    packets.append((0.5, frame_for(1, ipv4(build_sacn(1, bytes([1]), sequence=2, options=0x80), 5568))))  # preview
    packets.append((0.6, frame_for(1, ipv4(build_sacn(1, b"\x01", sequence=3, start_code=0xDD), 5568))))
    packets.append((0.7, frame_for(1, ipv4(build_sacn(1, bytes([1]), sequence=4, options=0x40), 5568))))  # terminated
    path = tmp_path / "s.pcap"
    path.write_bytes(capture(packets))
    tl = read_dmx_pcap(path)
    levels = [f.sequence for f in tl.frames if f.is_levels]
    assert levels == [10, 11, 13, 14, 100, 254, 255, 0, 1]  # 12 came late: dropped
    totals = tl.totals()
    assert totals["out_of_order"] == 1
    assert totals["sequence_lost"] == 1 + 85 + 153  # 12 (then seen late), 15..99, 101..253
    assert totals["sacn_preview"] == 1 and totals["sacn_terminated"] == 1
    assert [f.start_code for f in tl.frames if not f.is_levels] == [0xDD]


def test_artnet_sequence_wraps_past_zero(tmp_path):
    seqs = [254, 255, 1, 2, 5]
    packets = [(i * 0.02, frame_for(1, ipv4(build_artdmx(0, bytes(2), sequence=s)))) for i, s in enumerate(seqs)]
    path = tmp_path / "a.pcap"
    path.write_bytes(capture(packets))
    tl = read_dmx_pcap(path)
    assert len(tl.frames) == 5
    assert tl.totals() == {"sequence_lost": 2}


def test_malformed_dmx_is_counted_and_named(tmp_path):
    bad = build_artdmx(0, bytes(4))[:-2]  # Length 4, 2 data bytes
    packets = [(0.0, frame_for(1, ipv4(bad))), (0.1, frame_for(1, ipv4(build_artsync())))]
    path = tmp_path / "m.pcap"
    path.write_bytes(capture(packets))
    tl = read_dmx_pcap(path)
    assert tl.frames == []
    assert tl.totals() == {"malformed": 1, "artsync": 1}
    assert "packet 1 (0.000000 s): ArtDmx Length 4 but only 2 data bytes" in tl.warnings[0]


def test_truncated_capture_reads_up_to_the_damage(tmp_path):
    packets = [(i * 0.1, frame_for(1, ipv4(build_artdmx(0, bytes([i]) * 2)))) for i in range(5)]
    data = capture(packets)
    path = tmp_path / "t.pcap"
    path.write_bytes(data[:-10])
    tl = read_dmx_pcap(path)
    assert [f.slots[0] for f in tl.frames] == [0, 1, 2, 3]


def test_not_mine_and_unknown_link(tmp_path):
    path = tmp_path / "x.pcap"
    path.write_text("OLA Show\n")
    with pytest.raises(NotMine):
        read_dmx_pcap(path)
    path.write_bytes(capture([(0.0, b"\x00" * 40)], linktype=147))
    with pytest.raises(FormatError, match="x.pcap: linktype: link layer 147"):
        read_dmx_pcap(path)


def test_a_late_artnet_packet_loses_nothing(tmp_path):
    """250, 251, 249 (late), 252 ... 255, 254 (late), then the wrap to 1, 2: nothing is lost,
    two packets came out of order. The late packet was taken as the stream's last, so 252
    counted 250 and 251 lost, and 1 counted 255 (2 in all)."""
    seqs = [250, 251, 249, 252, 253, 254, 255, 254, 1, 2]
    packets = [(i * 0.02, frame_for(1, ipv4(build_artdmx(0, bytes(2), sequence=s)))) for i, s in enumerate(seqs)]
    path = tmp_path / "late.pcap"
    path.write_bytes(capture(packets))
    tl = read_dmx_pcap(path)
    assert len(tl.frames) == 10  # Art-Net frames are all kept
    assert tl.totals() == {"out_of_order": 2}
