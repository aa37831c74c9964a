"""Limits of the timeline readers: lengths read from a recording or a capture.

A length taken from a file (a pcap record's ``caplen``, a pcapng block
length, a ``.showrec`` block's payload) is checked against the bytes left
in the file and against one of these limits before anything is read or
inflated, so a damaged or hostile file cannot make a reader ask for
gigabytes. Each default is far above real files (the largest real capture
in ``shared/data`` has 1,514-byte packets; the recorder writes blocks of at
most 256 KiB of records) and is raised by an environment variable,
``SHOWRENDER_`` + the name in capitals, the convention of every showrender
limit (docs/timeline.md lists these).
"""

from __future__ import annotations

import os

from showrender.errors import FormatError

# name: (default, unit, what)
TIMELINE_LIMITS: dict[str, tuple[int, str, str]] = {
    # libpcap's MAXIMUM_SNAPLEN is 262,144 bytes; a pcapng block adds its options
    "max_capture_record_bytes": (1 << 20, "bytes", "one pcap record or pcapng block"),
    # the writer closes a block at 256 KiB of records; 256x that is room for other writers
    "max_showrec_block_bytes": (64 << 20, "bytes", "one .showrec block, decompressed"),
    "max_showrec_meta_bytes": (1 << 20, "bytes", "the metadata of a .showrec header"),
}


def env_name(name: str) -> str:
    return "SHOWRENDER_" + name.upper()


def timeline_limit(name: str) -> int:
    """The limit's value: its environment variable when set, else the default."""
    default, unit, _ = TIMELINE_LIMITS[name]
    raw = os.environ.get(env_name(name), "").strip()
    if not raw:
        return default
    try:
        value = int(raw.replace("_", ""))
    except ValueError:
        raise FormatError(None, env_name(name), f"expected a whole number of {unit}, found {raw[:40]!r}") from None
    if value < 1:
        raise FormatError(None, env_name(name), f"expected a whole number >= 1, found {value}")
    return value


def over_limit(name: str, found: int) -> str:
    """The message for a length beyond a limit: the limit, its value and how to raise it."""
    default, unit, what = TIMELINE_LIMITS[name]
    return (f"{what} of {found:,} {unit} is over the limit of {timeline_limit(name):,} {unit} "
            f"(set {env_name(name)} to raise it)")
