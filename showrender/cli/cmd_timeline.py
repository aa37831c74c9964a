"""``showrender timeline``: import, export, inspect and plot DMX recordings."""

from __future__ import annotations

import json
import re
from pathlib import Path

import click

from showrender.errors import ShowrenderError


def _registry():
    from showrender.formats import load_all
    from showrender.formats.registry import registry

    load_all()
    return registry("timeline")


def _check_readable(path: Path) -> None:
    """One clear line for a path that is no recording at all, before any reader runs."""
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ShowrenderError(f"{path}: no such timeline file") from None
    except (OSError, ValueError) as err:  # a NUL in the path is a ValueError
        raise ShowrenderError(f"{path}: cannot read: {getattr(err, 'strerror', None) or err}") from None
    if path.is_dir():
        raise ShowrenderError(f"{path}: is a folder, expected a timeline file")
    if size == 0:
        raise ShowrenderError(f"{path}: file is empty (0 bytes), expected a timeline (.showrec, pcap, OLA show, CSV)")


def _read(path: Path):
    _check_readable(path)
    try:
        return _registry().read(path)
    except OSError as err:
        raise ShowrenderError(f"{path}: cannot read: {err.strerror or err}") from None


def _writer_for(out: Path, fmt: str | None):
    reg = _registry()
    if fmt:
        chosen = reg.get(fmt)
    else:
        suffix = out.suffix.lower()
        matches = [f for f in reg.formats if f.write and suffix in f.extensions]
        if not matches:
            names = ", ".join(f"{f.name} ({' '.join(f.extensions)})" for f in reg.formats if f.write)
            raise ShowrenderError(f"{out}: cannot tell the format from '{suffix}'; give --format (one of: {names})")
        chosen = matches[0]
    if chosen.write is None:
        raise ShowrenderError(f"timeline format {chosen.name!r} is read-only")
    return chosen


def _echo_warnings(warnings: list[str], source: Path) -> None:
    for w in warnings:
        click.echo(f"warning: {source}: {w}" if not w.startswith(str(source)) else f"warning: {w}", err=True)


@click.group("timeline")
def cli() -> None:
    """DMX recordings: import captures and show files, export, inspect, plot."""


def _check_replace(src: Path, out: Path, force: bool) -> None:
    """Refuse to replace an existing OUT without --force, as `record` does: a recording a typo
    names as the output (`import desk.pcapng -o show.showrec` over the night's recording) is
    gone for good. SRC written back onto itself keeps what it holds, so that is allowed."""
    if force or not out.exists():
        return
    if out.is_dir():
        raise ShowrenderError(f"{out}: is a folder, expected a file to write")
    try:
        same = src.exists() and out.samefile(src)
    except OSError:
        same = False
    if not same:
        raise ShowrenderError(f"{out}: already exists; choose another -o, or --force to replace it")


@cli.command("import")
@click.argument("src", type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path), help="native .showrec file to write")
@click.option("--force", is_flag=True, help="Replace OUTPUT if it exists.")
def import_cmd(src: Path, out: Path, force: bool) -> None:
    """Read SRC (pcap/pcapng, OLA show, CSV or .showrec; found from its content) into a native recording.

    An existing OUTPUT is never replaced without --force."""
    from showrender.formats.showrec import write_showrec

    _check_replace(src, out, force)
    tl = _read(src)
    _echo_warnings(tl.warnings, src)
    write_showrec(tl, out)  # atomic: a killed import leaves no partial recording
    click.echo(f"{src}: {len(tl.frames)} frames, {len(tl.universes())} universes "
               f"({tl.meta.get('format', '?')}) -> {out} ({out.stat().st_size} bytes)")


@cli.command("export")
@click.argument("src", type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--format", "fmt", default=None, help="ola-show, dmx-csv or showrec (default: from the extension of -o)")
@click.option("--force", is_flag=True, help="Replace OUTPUT if it exists.")
def export_cmd(src: Path, out: Path, fmt: str | None, force: bool) -> None:
    """Write the recording SRC as an OLA show file, CSV or native file.

    An existing OUTPUT is never replaced without --force."""
    chosen = _writer_for(out, fmt)
    _check_replace(src, out, force)
    tl = _read(src)
    _echo_warnings(tl.warnings, src)
    warnings = chosen.write(tl, out) or []
    _echo_warnings(list(warnings), out)
    click.echo(f"{src}: {len(tl.frames)} frames -> {out} ({chosen.name})")


@cli.command("info")
@click.argument("src", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="print JSON instead of text")
def info_cmd(src: Path, as_json: bool) -> None:
    """Duration, universes, frames, rates, gaps over 1 s, counts, changing channels.

    Times are seconds since the recording's first frame, as in `timeline plot`
    and a render; the first frame's offset from the start of the recording is
    printed. A .showrec is streamed block by block (memory does not grow with
    its length) and a file the recorder did not close is said so.
    """
    from showrender.model.timeline import summarize

    _check_readable(src)
    reader = _open_showrec(src)
    if reader is not None:
        with reader:
            summary = reader.summary()
            warnings, fmt = reader.warnings, "showrec"
    else:
        tl = _read(src)
        summary, warnings, fmt = summarize(tl), tl.warnings, tl.meta.get("format", "showrec")
    info = {"file": str(src), "format": fmt, **summary, "warnings": warnings}
    if as_json:
        click.echo(json.dumps(info, indent=2))
        return
    state = "" if info.get("closed_cleanly", True) else ", NOT CLOSED CLEANLY"
    click.echo(f"{src}: {info['format']}, {info['duration_s']:.3f} s, {info['frames']} frames{state}")
    click.echo(f"  times in seconds from the first frame, which came "
               f"{info['first_frame_after_start_s']:.3f} s after the recording started")
    for u in info["universes"]:
        ch = u["changing_channels"]
        click.echo(f"  universe {u['universe']}: {u['frames']} frames, {u['first_s']:.3f}-{u['last_s']:.3f} s, "
                   f"{u['rate_hz']:.2f} Hz, {len(ch)} channels change{_ranges(ch)}"
                   + (f", {u['non_level_frames']} non-level START code frames" if u["non_level_frames"] else "")
                   + f", from {', '.join(u['sources']) or '?'}")
    for g in info["gaps"]:
        who = "all universes" if g["universe"] is None else f"universe {g['universe']}"
        click.echo(f"  gap {g['start_s']:.3f}-{g['end_s']:.3f} s ({g['end_s'] - g['start_s']:.3f} s, {who}, {g['reason']})")
    if info["counts"]:
        click.echo("  counts: " + ", ".join(f"{k} {v}" for k, v in info["counts"].items()))
    _echo_warnings(warnings, src)


def _open_showrec(path: Path):
    """A streaming reader when ``path`` is a .showrec by content, else None."""
    from showrender.errors import NotMine
    from showrender.formats.showrec import ShowrecReader

    try:
        return ShowrecReader(path)
    except NotMine:
        return None
    except OSError as err:
        raise ShowrenderError(f"{path}: cannot read: {err.strerror or err}") from None


def _ranges(channels: list[int]) -> str:
    if not channels:
        return ""
    parts, start, prev = [], channels[0], channels[0]
    for c in channels[1:] + [None]:
        if c is not None and c == prev + 1:
            prev = c
            continue
        parts.append(str(start) if start == prev else f"{start}-{prev}")
        if c is not None:
            start = prev = c
    return " (" + ",".join(parts) + ")"


_SPEC = re.compile(r"(\d+)/(\d+)(?:-(\d+))?")


def parse_channels(spec: str) -> list[tuple[int, int]]:
    """``1/1-16,2/5`` -> [(1, 1), ..., (1, 16), (2, 5)] as (universe, channel)."""
    out = []
    for part in spec.split(","):
        m = _SPEC.fullmatch(part.strip())
        if m is None:
            raise ShowrenderError(f"--channels: expected UNIVERSE/FIRST[-LAST] such as 1/1-16, found {part!r}")
        u, a, b = int(m.group(1)), int(m.group(2)), int(m.group(3) or m.group(2))
        if not 1 <= a <= b <= 512:
            raise ShowrenderError(f"--channels: channels must be 1..512 and ascending, found {part!r}")
        out += [(u, c) for c in range(a, b + 1)]
    return out


@cli.command("plot")
@click.argument("src", type=click.Path(path_type=Path))
@click.option("--channels", default="1/1-16", show_default=True, help="UNIVERSE/FIRST-LAST, comma-separated")
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path), help="PNG to write")
def plot_cmd(src: Path, channels: str, out: Path) -> None:
    """Draw channel levels over time (seconds), to see the fades."""
    from showrender.plot.timeline import plot_channels

    wanted = parse_channels(channels)
    tl = _read(src)
    _echo_warnings(tl.warnings, src)
    missing = sorted({u for u, _ in wanted} - set(tl.universes()))
    if missing:
        # Art-Net's Port-Address 1 is universe 2 here (Wireshark shows "Universe: 1"): say so,
        # or the sample capture's universe 1 reads as an empty recording
        artnet = sorted((int(k.rsplit(".", 1)[1]), v) for k, v in tl.meta.items()
                        if k.startswith("artnet.port_address."))
        hint = ("; Art-Net Port-Address " + ", ".join(f"{p} is {v}" for p, v in artnet)
                + " (Port-Address 0 is universe 1)") if artnet else ""
        raise ShowrenderError(f"{src}: universe {missing[0]} is not in the recording (it has {tl.universes()}){hint}")
    plot_channels(tl, wanted, out, title=src.name)
    click.echo(f"{src}: {len(wanted)} channels -> {out}")
