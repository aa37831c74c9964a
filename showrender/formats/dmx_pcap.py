"""Art-Net and sACN from packet captures (classic pcap and pcapng).

The capture container is read by dpkt. Link layers: Ethernet (with VLAN
tags), BSD null/loopback, Linux cooked SLL and SLL2, raw IPv4/IPv6;
network layers IPv4 and IPv6; UDP only. DMX packets are recognised by
content (the Art-Net or ACN header), on any port. IP fragments are not
reassembled: they are refused and counted. Each DMX packet becomes one
frame at its capture time, in microseconds since the capture's first
packet (its wall-clock time is ``meta["start_unix_us"]``).

Sequence checks per universe and sender: sACN packets 0..19 behind the
last are out of order and dropped (E1.31 6.7.2); forward jumps count the
packets lost. Art-Net frames are all kept, jumps and reorders counted.
ArtSync: once a sender has sent one, its ArtDmx frames are stamped with
the time of the ArtSync that follows them (when a synchronous node shows
them), as the live recorder does.
"""

from __future__ import annotations

import os
import socket
import struct
from dataclasses import replace
from pathlib import Path

import dpkt

from showrender.errors import FormatError, NotMine, cause
from showrender.formats.registry import Format, registry
from showrender.formats.limits import limit, over
from showrender.model.timeline import Count, Frame, Timeline
from showrender.protocols import artnet, sacn
from showrender.protocols.sequence import ArtSyncGate, SequenceTracker

PCAP_MAGICS = {b"\xd4\xc3\xb2\xa1", b"\xa1\xb2\xc3\xd4", b"\x4d\x3c\xb2\xa1", b"\xa1\xb2\x3c\x4d"}
PCAPNG_MAGIC = b"\x0a\x0d\x0d\x0a"
DLT_NULL, DLT_EN10MB, DLT_RAW, DLT_LOOP, DLT_LINUX_SLL = 0, 1, 101, 108, 113
DLT_IPV4, DLT_IPV6, DLT_LINUX_SLL2 = 228, 229, 276
LINK_NAMES = {DLT_NULL: "BSD null", DLT_EN10MB: "Ethernet", DLT_RAW: "raw IP", 12: "raw IP", 14: "raw IP",
              DLT_LOOP: "OpenBSD loopback", DLT_LINUX_SLL: "Linux SLL", DLT_IPV4: "IPv4", DLT_IPV6: "IPv6",
              DLT_LINUX_SLL2: "Linux SLL2"}
_BSD_INET6 = {24, 28, 30}  # AF_INET6 on NetBSD/OpenBSD, FreeBSD, macOS
MAX_WARNINGS = 200


class _BadLength(Exception):
    """A length read from the capture that the file cannot hold; ``args``:
    (offset, asked, bytes left, over the limit)."""


class _BoundedFile:
    """The capture file as dpkt sees it: every ``read(n)`` is checked
    against the bytes left and ``max_capture_record_bytes`` before it
    happens. dpkt reads a record's ``caplen`` or a block's length straight
    from the file and asks for that many bytes: a damaged length of 4 GB
    would allocate 4 GB (and swallow the rest of the capture in one short
    read); a negative one would read the whole file."""

    def __init__(self, f, size: int):
        self._f = f
        self._size = size
        self._limit = limit("max_capture_record_bytes")
        self.name = getattr(f, "name", "<capture>")

    def read(self, n: int = -1) -> bytes:
        pos = self._f.tell()
        left = self._size - pos
        if left == 0 and n is not None and n >= 0:
            return b""  # the end of the capture, where dpkt stops
        if n is None or n < 0 or n > left or n > self._limit:
            # past the end wins: a capture cut short, not a record too long
            raise _BadLength(pos, n, left, n is not None and left >= n > self._limit)
        return self._f.read(n)

    def tell(self) -> int:
        return self._f.tell()

    def fileno(self) -> int:
        return self._f.fileno()


class _Skip(Exception):
    """A packet that is not DMX; ``args[0]`` is the count to add to."""


def _network_layer(linktype: int, buf: bytes) -> tuple[int, bytes]:
    """(4 or 6, IP packet bytes) from one captured frame."""
    if linktype == DLT_EN10MB:
        eth = dpkt.ethernet.Ethernet(buf)
        ip = eth.data
        if isinstance(ip, dpkt.ip.IP):
            return 4, bytes(ip)
        if isinstance(ip, dpkt.ip6.IP6):
            return 6, bytes(ip)
        raise _Skip("not_ip")
    if linktype in (DLT_NULL, DLT_LOOP):
        if len(buf) < 4:
            raise ValueError("loopback header shorter than 4 bytes")
        # null: host byte order of the capturing machine; loop: network order
        family = struct.unpack(">I" if linktype == DLT_LOOP else "<I", buf[:4])[0]
        if linktype == DLT_NULL and family > 0xFFFF:
            family = struct.unpack(">I", buf[:4])[0]
        if family == socket.AF_INET:
            return 4, buf[4:]
        if family in _BSD_INET6:
            return 6, buf[4:]
        raise _Skip("not_ip")
    if linktype in (DLT_LINUX_SLL, DLT_LINUX_SLL2):
        if linktype == DLT_LINUX_SLL:
            if len(buf) < 16:
                raise ValueError("Linux SLL header shorter than 16 bytes")
            proto, payload = struct.unpack(">H", buf[14:16])[0], buf[16:]
        else:
            if len(buf) < 20:
                raise ValueError("Linux SLL2 header shorter than 20 bytes")
            proto, payload = struct.unpack(">H", buf[0:2])[0], buf[20:]
        if proto == 0x0800:
            return 4, payload
        if proto == 0x86DD:
            return 6, payload
        raise _Skip("not_ip")
    if linktype in (DLT_RAW, 12, 14, DLT_IPV4, DLT_IPV6):
        version = buf[0] >> 4 if buf else 0
        if version in (4, 6):
            return version, buf
        raise _Skip("not_ip")
    raise FormatError(None, "linktype", f"link layer {linktype} is not one this version reads "
                      f"(reads: {', '.join(sorted(set(LINK_NAMES.values())))})")


def _udp_payload(version: int, packet: bytes) -> tuple[str, bytes]:
    """(sender address, UDP payload); _Skip for non-UDP and for fragments."""
    if version == 4:
        ip = dpkt.ip.IP(packet)
        if ip.mf or ip.offset:
            raise _Skip("ip_fragment")
        src = socket.inet_ntop(socket.AF_INET, ip.src)
    else:
        ip = dpkt.ip6.IP6(packet)
        if ip.extension_hdrs.get(dpkt.ip.IP_PROTO_FRAGMENT) is not None or ip.nxt == dpkt.ip.IP_PROTO_FRAGMENT:
            raise _Skip("ip_fragment")
        src = socket.inet_ntop(socket.AF_INET6, ip.src)
    udp = ip.data
    if not isinstance(udp, dpkt.udp.UDP):
        raise _Skip("not_udp")
    return src, bytes(udp.data)


class _Importer:
    def __init__(self, path: Path):
        self.path = path
        self.tl = Timeline(meta={"format": "pcap"})
        self.t0: int | None = None
        self.artnet_seq = SequenceTracker("artnet")
        self.sacn_seq = SequenceTracker("sacn")
        self.gates: dict[str, ArtSyncGate] = {}
        self.totals: dict[str, int] = {}
        self.dropped_warnings = 0

    def warn(self, msg: str) -> None:
        if len(self.tl.warnings) < MAX_WARNINGS:
            self.tl.warnings.append(msg)
        else:
            self.dropped_warnings += 1

    def count(self, t: int, name: str, universe: int | None = None, n: int = 1) -> None:
        self.tl.counts.append(Count(t, name, n, universe))
        self.totals[name] = self.totals.get(name, 0) + n

    def packet(self, number: int, ts: float, linktype: int, buf: bytes) -> None:
        t_abs = round(ts * 1_000_000)
        if self.t0 is None:
            self.t0 = t_abs
            self.tl.meta["start_unix_us"] = str(t_abs)
        t = t_abs - self.t0
        where = f"packet {number} ({t / 1e6:.6f} s)"
        try:
            version, ip = _network_layer(linktype, buf)
            src, payload = _udp_payload(version, ip)
        except _Skip as skip:
            if skip.args[0] == "ip_fragment":
                self.count(t, "ip_fragment")
            else:
                self.totals[skip.args[0]] = self.totals.get(skip.args[0], 0) + 1
            return
        except (dpkt.UnpackError, dpkt.NeedData, ValueError, struct.error, OSError) as err:
            self.count(t, "malformed")
            self.warn(f"{where}: undecodable packet ({cause(err)}), skipped")
            return
        if artnet.is_artnet(payload):
            self.artnet(t, where, src, payload)
        elif sacn.is_sacn(payload):
            self.sacn(t, where, src, payload)
        else:
            self.totals["udp_other"] = self.totals.get("udp_other", 0) + 1

    def artnet(self, t: int, where: str, src: str, payload: bytes) -> None:
        try:
            pkt = artnet.parse_artnet(payload)
        except ValueError as err:
            self.count(t, "malformed")
            self.warn(f"{where}: {err}, skipped")
            return
        if isinstance(pkt, artnet.ArtSync):
            self.count(t, "artsync")
            for t_out, f in self.gate(src).sync(t):
                self.tl.frames.append(replace(f, t_us=t_out))
            return
        if isinstance(pkt, artnet.ArtOther):
            self.count(t, f"skipped {pkt.name}")
            return
        source = f"artnet:{src}"
        self.tl.meta.setdefault(f"artnet.port_address.{pkt.port_address}", f"universe {pkt.universe}")
        verdict = self.artnet_seq.check((pkt.universe, source), pkt.sequence)
        if verdict.out_of_order:
            self.count(t, "out_of_order", pkt.universe)
        if verdict.lost:
            self.count(t, "sequence_lost", pkt.universe, verdict.lost)
        frame = Frame(t, pkt.universe, pkt.slots, 0, source, None, pkt.sequence or None)
        for t_out, f in self.gate(src).frame(t, frame):
            self.tl.frames.append(replace(f, t_us=t_out))

    def gate(self, src: str) -> ArtSyncGate:
        return self.gates.setdefault(src, ArtSyncGate())

    def sacn(self, t: int, where: str, src: str, payload: bytes) -> None:
        try:
            pkt = sacn.parse_sacn(payload)
        except ValueError as err:
            self.count(t, "malformed")
            self.warn(f"{where}: {err}, skipped")
            return
        if isinstance(pkt, sacn.SacnExtended):
            self.count(t, f"sacn {pkt.name}")
            return
        source = sacn.source_id(pkt)
        verdict = self.sacn_seq.check((pkt.universe, source), pkt.sequence)
        if verdict.out_of_order:
            self.count(t, "out_of_order", pkt.universe)
            self.warn(f"{where}: sACN universe {pkt.universe} sequence {pkt.sequence}: out of order, dropped")
            return
        if verdict.lost:
            self.count(t, "sequence_lost", pkt.universe, verdict.lost)
        if pkt.preview:
            self.count(t, "sacn_preview", pkt.universe)
            return
        if pkt.terminated:
            self.count(t, "sacn_terminated", pkt.universe)
            return
        if pkt.start_code != 0:
            self.count(t, "non_level_start_code", pkt.universe)
        self.tl.meta.setdefault(f"sacn.source.{pkt.cid.hex()}", pkt.source_name)
        self.tl.frames.append(Frame(t, pkt.universe, pkt.slots, pkt.start_code, source, pkt.priority, pkt.sequence))

    def finish(self, packets: int) -> Timeline:
        tl = self.tl
        for gate in self.gates.values():
            tl.frames += [f for _, f in gate.release_unsynced()]
        fragments = self.totals.get("ip_fragment", 0)
        if fragments:
            tl.warnings.insert(0, f"{fragments} IP fragments refused (not reassembled); DMX carried in them is missing")
        skipped = {k[8:]: v for k, v in self.totals.items() if k.startswith("skipped ")}
        if skipped:
            tl.warnings.append("non-DMX Art-Net packets skipped: " + ", ".join(f"{k} {v}" for k, v in sorted(skipped.items())))
        if self.dropped_warnings:
            tl.warnings.append(f"... and {self.dropped_warnings} more warnings")
        tl.meta["packets"] = str(packets)
        for name in ("not_ip", "not_udp", "udp_other"):
            if name in self.totals:
                tl.meta[f"packets.{name}"] = str(self.totals[name])
        tl.frames.sort(key=lambda f: f.t_us)
        return tl


def read_dmx_pcap(path: str | Path, **_: object) -> Timeline:
    path = Path(path)
    with open(path, "rb") as raw:
        magic = raw.read(4)
        if magic not in PCAP_MAGICS and magic != PCAPNG_MAGIC:
            raise NotMine()
        raw.seek(0)
        f = _BoundedFile(raw, os.fstat(raw.fileno()).st_size)
        try:
            reader = dpkt.pcapng.Reader(f) if magic == PCAPNG_MAGIC else dpkt.pcap.Reader(f)
        except _BadLength as bad:
            raise FormatError(path, "header", _bad_length(bad, "the capture's header")) from None
        except (ValueError, dpkt.UnpackError, dpkt.NeedData, struct.error) as err:
            raise FormatError(path, "header", f"not a readable capture ({cause(err)})") from None
        linktype = reader.datalink()
        imp = _Importer(path)
        imp.tl.meta["format"] = "pcapng" if magic == PCAPNG_MAGIC else "pcap"
        imp.tl.meta["linktype"] = LINK_NAMES.get(linktype, str(linktype))
        n = 0
        try:
            for ts, buf in reader:
                n += 1
                imp.packet(n, ts, linktype, buf)
        except FormatError as err:
            raise FormatError(path, err.field, err.detail) from None
        except _BadLength as bad:
            what = f"the record after packet {n}" if n else "the first record"
            offset, _, left, too_long = bad.args
            # A length past the end with packets read is a capture cut short
            # (killed tcpdump, full disk): keep what came before, say so.
            # Anything else is damage: never a silent "0 frames".
            if too_long or n == 0:
                raise FormatError(path, f"offset {offset}", _bad_length(bad, what)) from None
            imp.warn(f"capture ends inside {what}: {_bad_length(bad, 'it')}; read up to there")
        except (ValueError, dpkt.UnpackError, dpkt.NeedData, struct.error) as err:
            if n == 0:
                raise FormatError(path, "packet 1", f"damaged record ({cause(err)}), no packet read") from None
            imp.warn(f"capture ends in a damaged or truncated record after packet {n} ({cause(err)}); read up to there")
    return imp.finish(n)


def _bad_length(bad: _BadLength, what: str) -> str:
    offset, asked, left, too_long = bad.args
    if too_long:
        return f"{what} at offset {offset}: " + over("max_capture_record_bytes", f"a length of {asked:,} bytes")
    if asked is None or asked < 0:
        return f"{what} at offset {offset}: its length field is negative or too small"
    return f"{what} at offset {offset} claims {asked:,} bytes, but only {left:,} are left in the file"


FORMAT = registry("timeline").register(Format(
    name="dmx-pcap",
    description="Art-Net / sACN in a pcap or pcapng capture (import)",
    extensions=(".pcap", ".pcapng", ".cap"),
    read=read_dmx_pcap,
))
