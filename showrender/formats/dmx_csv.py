"""DMX frames as plain CSV, for spreadsheets and scripts.

One row per frame: ``time_s,universe,1,2,...,N`` as the header, then the
time in seconds (exact to the microsecond, six decimals when written),
the 1-based universe, and that frame's levels 0..255 from channel 1 on.
A row may be shorter than the header (a frame with fewer slots); empty
cells at the end of a row are padding, not levels. Rows need not be in
time order. The header may be left out; a file is recognised by its
content either way.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

from showrender.errors import FormatError, NotMine
from showrender.formats.atomic import write_text_atomic
from showrender.formats.registry import Format, registry
from showrender.model.timeline import MAX_SLOTS, Frame, Timeline, sorted_frames

_TIME_NAMES = {"time_s", "time", "t", "seconds", "time (s)"}
# str.isdigit also takes '²' and other digits that int() refuses; every
# number is bounded in digits before int() sees it (int() refuses more
# than 4,300 digits, and the .showrec stores 32-bit universes, 64-bit times)
_LEVEL = re.compile(r"[0-9]{1,3}")
_UNIVERSE = re.compile(r"\s*0*([0-9]{1,10})\s*")
_UNIVERSE_MAX = 2**32 - 1
_TIME = re.compile(r"\s*0*(\d{1,13})(?:\.(\d{0,6})(\d*))?\s*", re.ASCII)
_MAX_TIME_US = 2**63 - 1


def _parse_universe(cell: str) -> int | None:
    m = _UNIVERSE.fullmatch(cell)
    if m is None or int(m.group(1)) > _UNIVERSE_MAX:
        return None
    return int(m.group(1))


def _show(cell: str, limit: int = 40) -> str:
    return repr(cell if len(cell) <= limit else cell[:limit] + "...")


def _parse_time_us(cell: str) -> int | None:
    m = _TIME.fullmatch(cell)
    if m is None:
        return None
    whole, frac, extra = m.group(1), m.group(2) or "", m.group(3) or ""
    us = int(whole) * 1_000_000 + int(frac.ljust(6, "0") or 0)
    if extra and extra[0] >= "5":  # round half up to the microsecond
        us += 1
    return us if us <= _MAX_TIME_US else None


def _format_time(t_us: int) -> str:
    return f"{t_us // 1_000_000}.{t_us % 1_000_000:06d}"


def parse_dmx_csv(text: str, path: str | Path | None = None) -> Timeline:
    if "\0" in text[:4096] or not text.strip():
        raise NotMine()  # an empty file is nobody's recording, not a CSV of 0 frames
    rows = csv.reader(io.StringIO(text))
    tl = Timeline(meta={"format": "dmx-csv"})
    first = True
    for row in rows:
        lineno = rows.line_num
        if first:
            first = False
            if row and row[0].strip().lower() in _TIME_NAMES:
                if len(row) < 2 or row[1].strip().lower() != "universe":
                    raise FormatError(path, f"line {lineno}, column 2", f"expected header 'universe', found {row[1:2]}")
                continue
            # no header: a DMX CSV starts with a time and a universe
            if len(row) < 2 or _parse_time_us(row[0]) is None or _parse_universe(row[1]) is None:
                raise NotMine()
        if not any(c.strip() for c in row):
            continue
        while row and not row[-1].strip():
            row.pop()
        t = _parse_time_us(row[0])
        if t is None:
            raise FormatError(path, f"line {lineno}, column 1 (time_s)",
                              f"expected seconds 0..9223372036854 such as 1.250000, found {_show(row[0])}")
        universe = _parse_universe(row[1]) if len(row) > 1 else None
        if universe is None:
            found = _show(row[1]) if len(row) > 1 else "nothing"
            raise FormatError(path, f"line {lineno}, column 2 (universe)",
                              f"expected a universe number 0..{_UNIVERSE_MAX}, found {found}")
        values = row[2:]
        if len(values) > MAX_SLOTS:
            raise FormatError(path, f"line {lineno}", f"expected at most {MAX_SLOTS} channels, found {len(values)}")
        try:
            slots = bytes(map(int, values)) if all(map(_LEVEL.fullmatch, values)) else None
        except ValueError:  # over 255: the loop below names the cell
            slots = None
        if slots is not None:
            tl.frames.append(Frame(t, universe, slots, source="csv"))
            continue
        slots = bytearray(len(values))
        for i, cell in enumerate(values):
            c = cell.strip()
            if not _LEVEL.fullmatch(c) or int(c) > 255:
                raise FormatError(path, f"line {lineno}, column {i + 3} (channel {i + 1})",
                                  f"expected a level 0..255, found {_show(cell)}")
            slots[i] = int(c)
        tl.frames.append(Frame(t, universe, bytes(slots), source="csv"))
    tl.frames = sorted_frames(tl.frames)
    return tl


def read_dmx_csv(path: str | Path, **_: object) -> Timeline:
    path = Path(path)
    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise NotMine() from None
    try:
        return parse_dmx_csv(text, path)
    except csv.Error as err:
        raise FormatError(path, None, f"not readable as CSV ({err})") from None


def format_dmx_csv(timeline: Timeline) -> tuple[str, list[str]]:
    """CSV text and per-item warnings (START codes other than 0 are left
    out; sources, priorities and gaps have no column). Times are seconds
    from the first frame written, the convention of every showrender output."""
    warnings: list[str] = []
    frames = []
    for f in sorted_frames(timeline.frames):
        if f.is_levels:
            frames.append(f)
        else:
            warnings.append(f"{_format_time(f.t_us)} s, universe {f.universe}: START code 0x{f.start_code:02X} frame left out")
    width = max((len(f.slots) for f in frames), default=0)
    out = io.StringIO()
    out.write(",".join(["time_s", "universe", *map(str, range(1, width + 1))]) + "\n")
    # seconds from the first frame, as timeline info, plot and a render count
    t0 = min((f.t_us for f in frames), default=0)
    for f in frames:
        out.write(f"{_format_time(f.t_us - t0)},{f.universe}")
        if f.slots:
            out.write("," + ",".join(map(str, f.slots)))
        out.write("\n")
    if timeline.gaps:
        warnings.append(f"{len(timeline.gaps)} gap markers left out (CSV has no column for them)")
    return out.getvalue(), warnings


def write_dmx_csv(timeline: Timeline, path: str | Path, **_: object) -> list[str]:
    text, warnings = format_dmx_csv(timeline)
    write_text_atomic(path, text, encoding="utf-8", newline="")
    return warnings


FORMAT = registry("timeline").register(Format(
    name="dmx-csv",
    description="CSV: time_s, universe, then the levels of channels 1..N",
    extensions=(".csv",),
    read=read_dmx_csv,
    write=write_dmx_csv,
))
