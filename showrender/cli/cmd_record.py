"""``showrender record``: record the desk's DMX output live into a .showrec file."""

from __future__ import annotations

import os
import re
import signal
import sys
import time
from pathlib import Path

import click

from showrender.errors import ShowrenderError


def parse_universes(spec: str | None) -> set[int] | None:
    """``1,3-5`` -> {1, 3, 4, 5}; None for all."""
    if not spec:
        return None
    out: set[int] = set()
    for part in spec.split(","):
        m = re.fullmatch(r"\s*(\d+)(?:-(\d+))?\s*", part)
        if m is None or int(m.group(1)) < 1 or int(m.group(2) or m.group(1)) < int(m.group(1)):
            raise ShowrenderError(f"--universe: expected numbers from 1 or ranges such as 1,3-5, found {part!r}")
        out.update(range(int(m.group(1)), int(m.group(2) or m.group(1)) + 1))
    return out


@click.command("record")
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path), help=".showrec file to write")
@click.option("--port", "ports", multiple=True, help="serial device of a DMX USB Pro-compatible widget (repeatable)")
@click.option("--port-universe", default=1, show_default=True, help="universe number of the first --port (next ports count up)")
@click.option("--changes-only", is_flag=True, help="widget sends changes only (label 9) instead of every frame")
@click.option("--artnet", is_flag=True, help="listen for Art-Net (UDP 6454)")
@click.option("--sacn", is_flag=True, help="listen for sACN / E1.31 (UDP 5568, multicast per --universe)")
@click.option("--bind", default="0.0.0.0", show_default=True, help="address the UDP listeners bind to")
@click.option("--universe", "universe_spec", default=None, help="record only these universes, e.g. 1,3-5")
@click.option("--artnet-port", default=6454, show_default=True, hidden=True)
@click.option("--sacn-port", default=5568, show_default=True, hidden=True)
@click.option("--duration", type=float, default=None, help="stop after this many seconds")
@click.option("--until-silence", type=float, default=None, help="stop once no frame has come for this many seconds")
@click.option("--fsync/--no-fsync", default=True, show_default=True, help="force each block to disk (power cuts)")
@click.option("--force", "--overwrite", "force", is_flag=True, help="replace OUT if it exists (default: refuse)")
def cli(out, ports, port_universe, changes_only, artnet, sacn, bind, universe_spec, artnet_port, sacn_port,
        duration, until_silence, fsync, force) -> None:
    """Record DMX from USB widgets, Art-Net and sACN until Ctrl-C (or --duration / --until-silence).

    The file is flushed at least every 0.5 s, so a crash loses at most that.
    A status line shows frames/s per universe, the last change, dropped and
    corrupt counts and the file size. SIGTERM and SIGHUP (a service manager,
    `timeout`, a closed terminal) stop it as Ctrl-C does: the file is closed
    with its index and the summary printed. An existing OUT is never
    replaced without --force.
    """
    from showrender.formats.showrec import ShowrecWriter
    from showrender.record.recorder import Recorder, summary

    if not (ports or artnet or sacn):
        raise ShowrenderError("nothing to record from: give --port DEVICE, --artnet or --sacn")
    universes = parse_universes(universe_spec)
    _check_universes(universes, artnet, sacn)
    _check_output(out, force)
    sources = []
    try:
        for i, port in enumerate(ports):
            from showrender.record.enttec_source import EnttecSource

            sources.append(EnttecSource(port, port_universe + i, changes_only))
        if artnet:
            from showrender.record.udp_source import ArtnetSource

            sources.append(ArtnetSource(bind, artnet_port, universes))
        if sacn:
            from showrender.record.udp_source import SacnSource

            sources.append(SacnSource(bind, sacn_port, universes))
    except OSError as err:
        for s in sources:
            s.close()
        from showrender.record.udp_source import PortInUse

        if isinstance(err, PortInUse):
            raise ShowrenderError(f"--bind {bind}: {err.strerror}") from None
        raise ShowrenderError(f"--bind {bind}: cannot listen ({err.strerror or err})") from None
    for s in sources:
        for w in getattr(s, "warnings", []):
            click.echo(f"warning: {w}", err=True)
    meta = {"recorder": "showrender record", "inputs": ",".join(getattr(s, "name", "?") for s in sources)}
    try:
        # 0.4 s, not 0.5: the recorder's loop may wake up to ~0.1 s late on a
        # loaded machine, and a kill must lose at most the 0.5 s promised
        writer = ShowrecWriter(out, meta=meta, start_unix_us=time.time_ns() // 1000, flush_interval_s=FLUSH_S,
                               fsync=fsync, exclusive=not force)
    except OSError as err:
        for s in sources:
            s.close()
        raise ShowrenderError(_cannot_write(out, err)) from None
    recorder = Recorder(writer, sources)
    live = sys.stderr.isatty()

    def show(line: str) -> None:
        try:
            click.echo("\r" + line + "\x1b[K", nl=False, err=True)
        except OSError:
            pass  # the terminal went away (SIGHUP follows): recording goes on to a clean stop

    signalled: list[str] = []
    previous = {}
    for sig in (signal.SIGTERM, signal.SIGHUP):
        previous[sig] = signal.signal(sig, lambda num, _frame: signalled.append(signal.Signals(num).name))
    try:
        reason = recorder.run(duration, until_silence, status=show if live else None,
                              stop=lambda: signalled[0] if signalled else None)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    size = out.stat().st_size if out.exists() else 0
    try:
        if live:
            click.echo("", err=True)
        for line in summary(recorder.stats, out, size, reason):
            click.echo(line)
    except OSError:
        pass  # no terminal left to print to after SIGHUP; the file is closed all the same
    if recorder.write_error is not None:
        raise ShowrenderError(_cannot_write(out, recorder.write_error)
                              + f"; the file keeps the {size} bytes written before (timeline info reads them)")


FLUSH_S = 0.4
# Art-Net: 15-bit Port-Address, universe = Port-Address + 1; sACN: E1.31 universes
UNIVERSE_RANGE = {"artnet": (1, 32768), "sacn": (1, 63999)}


def _check_universes(universes: set[int] | None, artnet: bool, sacn: bool) -> None:
    if not universes:
        return
    for proto, on in (("artnet", artnet), ("sacn", sacn)):
        lo, hi = UNIVERSE_RANGE[proto]
        bad = sorted(u for u in universes if not lo <= u <= hi)
        if on and bad:
            name = "Art-Net" if proto == "artnet" else "sACN (E1.31)"
            raise ShowrenderError(f"--universe: {name} universes are {lo}..{hi}, found {bad[0]}")


def _check_output(out: Path, force: bool) -> None:
    """One clear line for an output that cannot be a new recording, before any port opens."""
    try:
        if out.is_dir():
            raise ShowrenderError(f"-o {out}: is a folder; give a file name such as {out / 'show.showrec'}")
        parent = out.parent
        if not parent.is_dir():
            raise ShowrenderError(f"-o {out}: folder {parent} does not exist; create it first")
        if out.exists() and not force:
            raise ShowrenderError(f"-o {out}: already exists ({out.stat().st_size} bytes); refusing to replace a "
                                  "recording: choose another name or give --force")
        if not os.access(parent, os.W_OK):
            raise ShowrenderError(f"-o {out}: folder {parent} is not writable")
    except (OSError, ValueError) as err:  # a name too long, a NUL byte
        raise ShowrenderError(f"-o {out!s:.200}: not a usable path ({getattr(err, 'strerror', None) or err})") from None


def _cannot_write(out: Path, err: OSError) -> str:
    if isinstance(err, FileExistsError):
        return f"-o {out}: already exists; refusing to replace a recording: choose another name or give --force"
    return f"-o {out}: cannot write ({err.strerror or err})"
