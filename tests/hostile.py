"""Small hostile files the tests build themselves (issue 12): each one crashed,
hung or blew up a reader before the limits of ``showrender.formats.limits``."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

BIG_INT = "1" * 5000  # Python refuses int() of more than 4,300 digits


def png_chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)


def huge_png(path: Path, side: int = 40_000, size: int = 1_500_000) -> Path:
    """A ``size``-byte PNG whose header claims ``side`` x ``side`` grey pixels (6.4 GB as float):
    the first 2,000 rows of zeros compressed, padded by a private chunk to look plausible."""
    rows = zlib.compress(b"\0" * (side + 1) * 2000, 9)
    head = b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", struct.pack(">IIBBBBB", side, side, 8, 0, 0, 0, 0))
    pad = max(0, size - len(head) - len(rows) - 36)
    path.write_bytes(head + png_chunk(b"prVt", bytes(pad)) + png_chunk(b"IDAT", rows) + png_chunk(b"IEND", b""))
    return path


def billion_laughs(levels: int = 9) -> str:
    """Nine levels of ten aliases: 6 KB of YAML that names 10**9 nodes."""
    lines = ["l0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, levels):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]")
    return "\n".join(lines) + "\n"


def merge_bomb(levels: int = 24) -> str:
    """Merge keys that double at every level: PyYAML's flattening hangs on it."""
    lines = ["m0: &m0 {a: 1}"]
    for i in range(1, levels):
        lines.append(f"m{i}: &m{i} {{<<: [*m{i - 1}, *m{i - 1}], k{i}: 1}}")
    return "\n".join(lines) + "\n"


def deep_json(depth: int = 100_000) -> str:
    return "[" * depth + "]" * depth


def deep_yaml(depth: int = 900) -> str:
    return "a: " + "[" * depth + "]" * depth + "\n"
