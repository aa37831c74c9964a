"""OLA show files, as ``ola_recorder --record`` writes and ``--verify`` reads them.

Semantics follow OLA's ShowLoader and DmxBuffer (see
shared/data/DMX-FORMAT-NOTES.md): line 1 is exactly ``OLA Show`` (one
trailing CR is dropped from every line, so CRLF files read); then frame
and delay lines alternate, starting with a frame. A frame line is
``<universe> <v1>,<v2>,...``, split on single spaces into exactly two
tokens; values are read like C ``atoi`` into a byte (so ``256`` is 0),
at most 512 are used. A delay line is the milliseconds between the frame
before it and the frame after it. An empty line ends the show. Universe
ids are OLA's, kept as showrender universe numbers unchanged.

Time: frame k is at the sum of the delays before it, in whole
milliseconds; the first frame is at 0.

A last line without its newline was cut (a recorder killed mid-write): it
is left out with a warning naming the file and the line, never read as a
frame of fewer slots. A short frame line before it is a legal short frame.
"""

from __future__ import annotations

import re
from pathlib import Path

from showrender.errors import FormatError, NotMine
from showrender.formats.atomic import write_text_atomic
from showrender.formats.registry import Format, registry
from showrender.model.timeline import MAX_SLOTS, Frame, Timeline, sorted_frames

HEADER = "OLA Show"
_UINT32_MAX = 2**32 - 1
# what C atoi reads: isspace, a sign, digits
_ATOI = re.compile(r"[ \t\n\v\f\r]*([+-]?)(\d*)")
_INT64_MAX = 2**63 - 1
_MAX_SHOW_MS = _INT64_MAX // 1000
_PLAIN = re.compile(r"\d{1,3}(?:,\d{1,3}){0,511}")


def _strict_uint32(token: str) -> int | None:
    """ola::StringToInt(token, &uint32, strict=true): a whole decimal
    number (leading space and a sign allowed, as strtoll does) in 0..2^32-1."""
    m = re.fullmatch(r"[ \t\n\v\f\r]*([+-]?)(\d+)", token)
    if m is None:
        return None
    digits = m.group(2).lstrip("0") or "0"
    if len(digits) > 10:  # over 2^32 whatever the digits; int() refuses more than 4,300
        return None
    v = int(digits)
    if m.group(1) == "-" and v != 0:
        return None
    return v if v <= _UINT32_MAX else None


def _atoi_byte(token: str) -> int:
    """C ``atoi`` (glibc: strtol, clamped to 64 bits, then cut to int), stored in a uint8."""
    m = _ATOI.match(token)
    digits = m.group(2)
    if not digits:
        return 0
    digits = digits.lstrip("0") or "0"
    # strtol saturates: past 19 digits the value is the clamp, and int()
    # would refuse a string of more than 4,300 digits anyway
    v = _INT64_MAX + (m.group(1) == "-") if len(digits) > 19 else min(int(digits), _INT64_MAX + (m.group(1) == "-"))
    if m.group(1) == "-":
        v = -v
    return v & 0xFF


def parse_ola_show(text: str, path: str | Path | None = None) -> Timeline:
    """Parse a show file's text (decoded as Latin-1, so any bytes read)."""
    lines = text.split("\n")
    first = lines[0][:-1] if lines[0].endswith("\r") else lines[0]
    if first != HEADER:
        raise NotMine()
    tl = Timeline(meta={"format": "ola-show"})
    # ola_recorder ends every line it writes with a newline, so a last line without one was cut
    # (the recorder killed mid-write, a copy that stopped): its last value or its universe may
    # be a prefix of what was meant ("25" of "255"), so it is no frame. One ending in CR is a
    # CRLF line cut between CR and LF: whole. The header alone is never "cut".
    cut_at = len(lines) if len(lines) > 1 and lines[-1] and not lines[-1].endswith("\r") else None
    t_ms = 0
    expect_frame = True
    lineno = 1
    for lineno, line in enumerate(lines[1:], start=2):
        if lineno == cut_at:
            where = f"{path}: line {lineno}" if path is not None else f"line {lineno}"
            tl.warnings.append(
                f"{where}: the file ends in the middle of this line (a recording cut while it was written?); "
                f"its {'frame' if expect_frame else 'delay'} {_show(line)} is left out")
            break
        if line.endswith("\r"):
            line = line[:-1]
        if not line:
            rest = [n for n, extra in enumerate(lines[lineno:], start=lineno + 1) if extra.strip("\r")]
            if rest:
                tl.warnings.append(
                    f"line {lineno}: empty line ends the show (as in OLA); "
                    f"{len(rest)} non-empty lines after it ignored, first at line {rest[0]}")
            break
        if expect_frame:
            tl.frames.append(_parse_frame(line, lineno, t_ms, path, tl.warnings))
        else:
            delay = _strict_uint32(line)
            if delay is None:
                raise FormatError(path, f"line {lineno}", f"expected a delay in ms (0..{_UINT32_MAX}), found {_show(line)}")
            t_ms += delay
            if t_ms > _MAX_SHOW_MS:
                raise FormatError(path, f"line {lineno}", f"the delays add up to {t_ms} ms, past the "
                                  f"{_MAX_SHOW_MS} ms a recording's 64-bit microsecond times hold")
        expect_frame = not expect_frame
    if expect_frame and tl.frames:
        # the show ended on a delay line: OLA waits it out before looping
        last = tl.frames[-1].t_us // 1000
        tl.meta["ola.trailing_delay_ms"] = str(t_ms - last)
    return tl


def _parse_frame(line: str, lineno: int, t_ms: int, path, warnings: list[str]) -> Frame:
    tokens = line.split(" ")
    if len(tokens) != 2:
        raise FormatError(path, f"line {lineno}",
                          f"expected '<universe> <v1>,<v2>,...' with one space, found {_show(line)}")
    universe = _strict_uint32(tokens[0])
    if universe is None:
        raise FormatError(path, f"line {lineno}: universe",
                          f"expected a whole number 0..{_UINT32_MAX}, found {_show(tokens[0])}")
    if _PLAIN.fullmatch(tokens[1]):
        # the common case, what ola_recorder writes: levels 0..255, nothing odd
        try:
            return Frame(t_ms * 1000, universe, bytes(map(int, tokens[1].split(","))), source="ola")
        except ValueError:
            pass  # a value over 255: the slow path says which
    values = tokens[1].split(",") if tokens[1] else []
    if len(values) > MAX_SLOTS:
        warnings.append(f"line {lineno}: {len(values)} values, only the first {MAX_SLOTS} are used (as in OLA)")
        values = values[:MAX_SLOTS]
    slots = bytearray(len(values))
    for i, tok in enumerate(values):
        if len(tok) <= 3 and _PLAIN.fullmatch(tok) and int(tok) <= 255:
            slots[i] = int(tok)
            continue
        slots[i] = _atoi_byte(tok)
        if not tok and i == len(values) - 1:
            continue  # a trailing comma: OLA's own files have them
        warnings.append(f"line {lineno}: slot {i + 1}: {_show(tok)} is not a level 0..255; read as {slots[i]} (as C atoi into a byte)")
    return Frame(t_ms * 1000, universe, bytes(slots), source="ola")


def _show(s: str, limit: int = 40) -> str:
    return repr(s if len(s) <= limit else s[:limit] + "...")


def read_ola_show(path: str | Path, **_: object) -> Timeline:
    path = Path(path)
    with open(path, "rb") as f:
        head = f.read(len(HEADER) + 2)
        if not head.startswith(HEADER.encode()):
            raise NotMine()
        data = head + f.read()
    return parse_ola_show(data.decode("latin-1"), path)


def format_ola_show(timeline: Timeline) -> tuple[str, list[str]]:
    """The show file text and per-item warnings for what OLA cannot hold.

    Delays are whole milliseconds, taken from each frame's time
    truncated to the millisecond since the first frame, so they never
    drift; a START code other than 0 cannot be stored and is left out.
    """
    warnings: list[str] = []
    frames = []
    for f in sorted_frames(timeline.frames):
        if f.is_levels:
            frames.append(f)
        else:
            warnings.append(f"{f.t_us / 1e6:.6f} s, universe {f.universe}: START code 0x{f.start_code:02X} frame left out (OLA stores levels only)")
    sources: dict[int, set[str]] = {}
    for f in frames:
        sources.setdefault(f.universe, set()).add(f.source)
    for u, s in sorted(sources.items()):
        if len(s) > 1:
            warnings.append(f"universe {u}: {len(s)} sources interleaved; OLA replays each frame as the whole universe")
    if timeline.gaps:
        warnings.append(f"{len(timeline.gaps)} gap markers left out (OLA has none)")
    out = [HEADER]
    t0 = frames[0].t_us if frames else 0
    prev_ms = 0
    for k, f in enumerate(frames):
        ms = (f.t_us - t0) // 1000
        if k:
            out.append(str(ms - prev_ms))
        prev_ms = ms
        out.append(f"{f.universe} " + ",".join(map(str, f.slots)))
    trailing = timeline.meta.get("ola.trailing_delay_ms")
    if trailing and re.fullmatch(r"[0-9]+", trailing) and frames:
        out.append(trailing)
    return "\n".join(out) + "\n", warnings


def write_ola_show(timeline: Timeline, path: str | Path, **_: object) -> list[str]:
    text, warnings = format_ola_show(timeline)
    write_text_atomic(path, text, encoding="ascii", newline="\n")
    return warnings


FORMAT = registry("timeline").register(Format(
    name="ola-show",
    description="OLA ola_recorder show file (text, millisecond delays)",
    extensions=(".show", ".ola"),
    read=read_ola_show,
    write=write_ola_show,
))
