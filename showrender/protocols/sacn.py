"""sACN (ANSI E1.31) packets (UDP port 5568): data packets decoded.

Layout (DMX-FORMAT-NOTES.md): root layer (preamble 0x0010, ``ASC-E1.17``
identifier, vector 4 = data, 8 = extended: sync/discovery), framing layer
(source name, priority 0..200, sync address, sequence, options, universe
1..63999), DMP layer (START code then up to 512 slots). Universe N is
showrender universe N.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

SACN_PORT = 5568
ACN_ID = b"ASC-E1.17\x00\x00\x00"
VECTOR_ROOT_DATA = 0x00000004
VECTOR_ROOT_EXTENDED = 0x00000008
VECTOR_FRAMING_DATA = 0x00000002
OPT_PREVIEW, OPT_TERMINATED, OPT_FORCE_SYNC = 0x80, 0x40, 0x20
DEFAULT_PRIORITY = 100


@dataclass(frozen=True)
class SacnData:
    cid: bytes
    source_name: str
    priority: int
    sync_address: int
    sequence: int
    options: int
    universe: int
    start_code: int
    slots: bytes

    @property
    def preview(self) -> bool:
        return bool(self.options & OPT_PREVIEW)

    @property
    def terminated(self) -> bool:
        return bool(self.options & OPT_TERMINATED)


@dataclass(frozen=True)
class SacnExtended:
    """A synchronisation or universe-discovery packet (root vector 8)."""

    framing_vector: int

    @property
    def name(self) -> str:
        return {1: "sync", 2: "discovery"}.get(self.framing_vector, f"extended vector {self.framing_vector}")


def source_id(pkt: SacnData) -> str:
    """The frame source of an sACN sender: ``sacn:<CID hex>|<source name>``.

    The CID identifies the sender (merging and sequence checks go by it);
    the name is what a desk calls itself and what a person recognises, so
    it travels with every frame (``timeline info`` shows it). Control
    characters in the name, which comes off the wire, are replaced."""
    name = "".join(c if c.isprintable() else "?" for c in pkt.source_name).strip()
    return f"sacn:{pkt.cid.hex()}|{name}" if name else f"sacn:{pkt.cid.hex()}"


def is_sacn(data: bytes) -> bool:
    return data[4:16] == ACN_ID


def multicast_group(universe: int) -> str:
    """239.255.{hi}.{lo}, where a source multicasts universe 1..63999."""
    if not 1 <= universe <= 63999:
        raise ValueError(f"sACN universe {universe}, expected 1..63999")
    return f"239.255.{universe >> 8}.{universe & 0xFF}"


def _flags_length(data: bytes, at: int, layer: str) -> int:
    v = struct.unpack_from(">H", data, at)[0]
    if v >> 12 != 0x7:
        raise ValueError(f"sACN {layer} flags 0x{v >> 12:X}, expected 0x7")
    length = v & 0x0FFF
    if at + length > len(data):
        raise ValueError(f"sACN {layer} length {length} runs past the packet ({len(data) - at} bytes)")
    return length


def parse_sacn(data: bytes) -> SacnData | SacnExtended:
    """Decode one E1.31 packet; ValueError names what is malformed."""
    if len(data) < 16 or not is_sacn(data):
        raise ValueError("not an E1.31 packet (no ACN packet identifier)")
    pre, post = struct.unpack_from(">HH", data, 0)
    if pre != 0x0010 or post != 0:
        raise ValueError(f"sACN preamble/postamble 0x{pre:04X}/0x{post:04X}, expected 0x0010/0x0000")
    if len(data) < 38:
        raise ValueError(f"sACN packet of {len(data)} bytes, expected at least 38")
    _flags_length(data, 16, "root layer")
    root_vector = struct.unpack_from(">I", data, 18)[0]
    if root_vector == VECTOR_ROOT_EXTENDED:
        if len(data) < 44:
            raise ValueError(f"sACN extended packet of {len(data)} bytes, expected at least 44")
        return SacnExtended(struct.unpack_from(">I", data, 40)[0])
    if root_vector != VECTOR_ROOT_DATA:
        raise ValueError(f"sACN root vector 0x{root_vector:08X}, expected 0x00000004")
    if len(data) < 126:
        raise ValueError(f"sACN data packet of {len(data)} bytes, expected at least 126")
    cid = bytes(data[22:38])
    _flags_length(data, 38, "framing layer")
    framing_vector = struct.unpack_from(">I", data, 40)[0]
    if framing_vector != VECTOR_FRAMING_DATA:
        raise ValueError(f"sACN framing vector 0x{framing_vector:08X}, expected 0x00000002")
    name = bytes(data[44:108]).split(b"\0", 1)[0].decode("utf-8", "replace")
    priority, sync_address, sequence, options, universe = struct.unpack_from(">BHBBH", data, 108)
    if priority > 200:
        raise ValueError(f"sACN priority {priority}, expected 0..200")
    if not 1 <= universe <= 63999:
        raise ValueError(f"sACN universe {universe}, expected 1..63999")
    _flags_length(data, 115, "DMP layer")
    vector, addr_type, first, inc, count = struct.unpack_from(">BBHHH", data, 117)
    if vector != 0x02 or addr_type != 0xA1 or first != 0 or inc != 1:
        raise ValueError("sACN DMP layer: expected vector 0x02, type 0xA1, first address 0, increment 1")
    if not 1 <= count <= 513 or 125 + count > len(data):
        raise ValueError(f"sACN property count {count}, expected 1..513 within the packet")
    return SacnData(cid, name, priority, sync_address, sequence, options, universe,
                    data[125], bytes(data[126 : 125 + count]))


def build_sacn(universe: int, slots: bytes, sequence: int = 0, priority: int = DEFAULT_PRIORITY,
               cid: bytes = b"showrender-test!", source_name: str = "showrender", options: int = 0,
               start_code: int = 0, sync_address: int = 0) -> bytes:
    """An E1.31 data packet, as a console sends it."""
    n = len(slots)
    dmp = struct.pack(">HBBHHH", 0x7000 | (10 + 1 + n), 0x02, 0xA1, 0, 1, 1 + n) + bytes([start_code]) + bytes(slots)
    framing = (struct.pack(">HI", 0x7000 | (77 + len(dmp)), VECTOR_FRAMING_DATA)
               + source_name.encode()[:63].ljust(64, b"\0")
               + struct.pack(">BHBBH", priority, sync_address, sequence, options, universe) + dmp)
    root = struct.pack(">HI", 0x7000 | (22 + len(framing)), VECTOR_ROOT_DATA) + cid[:16].ljust(16, b"\0") + framing
    return struct.pack(">HH", 0x0010, 0) + ACN_ID + root
