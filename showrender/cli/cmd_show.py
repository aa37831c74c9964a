"""``showrender show``: check a show file, print its cues, play a cue list out to a DMX timeline."""

from __future__ import annotations

from pathlib import Path

import click

from showrender.cli import params

_ALLOW = click.option("--allow-outside", is_flag=True, help="Allow paths outside the show's folder tree.")


@click.group("show")
def cli() -> None:
    """Show file tools (see also: showrender render)."""


def _load(show: Path, allow_outside: bool):
    from showrender.formats.show_yaml import read_show
    from showrender.pipeline.show_render import RenderOptions, prepare

    loaded = read_show(show, allow_outside=allow_outside)
    return loaded, prepare(loaded, RenderOptions(progress=False))


@cli.command("check")
@click.argument("show", type=click.Path(dir_okay=False, path_type=Path))
@_ALLOW
def check(show: Path, allow_outside: bool) -> None:
    """Validate SHOW: schema, paths, patch, venue, profiles, cue timing. Exit 2 on the first problem."""
    from showrender.checks.show_input import checks_config, open_gobo_cues

    loaded, prep = _load(show, allow_outside)
    checks_config(loaded)  # the checks: section too, by the checks' own validator
    for w in prep.warnings + open_gobo_cues(loaded, prep):
        click.echo(f"warning: {w}")
    source = f"{len(loaded.cues)} cues" if loaded.cues else f"timeline {loaded.timeline.name}"
    click.echo(f"show ok: {loaded.name}, {len(loaded.patch)} fixtures, {source}, "
               f"{prep.frame_count} frames at {prep.fps:g} fps ({prep.frame_count / prep.fps:.2f} s)")


@cli.command("cues")
@click.argument("show", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the segments as JSON.")
@click.option("--min-hold", type=params.POSITIVE, help="Seconds a recorded state must stay to count as a hold.")
@_ALLOW
def cues(show: Path, as_json: bool, min_hold: float | None, allow_outside: bool) -> None:
    """Print the holds and transitions of SHOW (the cue split of a recording)."""
    import dataclasses
    import json

    from showrender.formats.show_yaml import read_show
    from showrender.pipeline.playback import describe_segments
    from showrender.pipeline.show_render import RenderOptions, prepare

    loaded = read_show(show, allow_outside=allow_outside)
    if min_hold is not None:
        loaded = dataclasses.replace(loaded, render=dataclasses.replace(loaded.render, min_hold_s=min_hold))
    prep = prepare(loaded, RenderOptions(progress=False))
    if as_json:
        click.echo(json.dumps({"fps": prep.fps, "segments": [
            {"kind": s.kind, "cue": s.cue, "label": s.label, "start_frame": s.start, "stop_frame": s.stop,
             "start_s": s.start / prep.fps, "stop_s": s.stop / prep.fps} for s in prep.segments]}, indent=1))
        return
    for line in describe_segments(prep.segments, prep.fps):
        click.echo(line)


@cli.command("play")
@click.argument("show", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Timeline to write (.showrec, .csv, .show/.ola by extension).")
@click.option("--rate", type=params.POSITIVE, default=44.0, show_default=True, help="DMX frames per second.")
@_ALLOW
def play(show: Path, out: Path, rate: float, allow_outside: bool) -> None:
    """Play SHOW's cue list out to the DMX timeline a recording of the desk would hold."""
    from showrender.errors import ShowrenderError
    from showrender.formats import load_all
    from showrender.formats.registry import registry

    loaded, prep = _load(show, allow_outside)
    if not loaded.cues:
        raise ShowrenderError(f"{show}: has a recorded timeline, not a cue list, to play")
    tl = prep.source.timeline(rate)
    load_all()
    reg = registry("timeline")
    suffix = out.suffix.lower()
    fmt = next((f for f in reg.formats if f.write and suffix in f.extensions), None)
    if fmt is None:
        raise ShowrenderError(f"{out}: no timeline writer for {suffix or 'no extension'} "
                              f"(known: {', '.join(e for f in reg.formats if f.write for e in f.extensions)})")
    fmt.write(tl, out)
    click.echo(f"wrote {out}: {len(tl.frames)} frames, {tl.duration_us / 1e6:.2f} s at {rate:g} Hz")


@cli.command("import-qxw")
@click.argument("workspace", type=click.Path(dir_okay=False, exists=True, path_type=Path))
@click.option("-o", "--out", required=True, type=click.Path(dir_okay=False, path_type=Path), help="Show YAML to write.")
@click.option("--venue", required=True, type=click.Path(file_okay=False, exists=True, path_type=Path),
              help="Venue folder the show plays in.")
@click.option("--chaser", help="Chaser (cue list) or sequence name or ID to import  [default: the chaser with the most steps]")
@click.option("--fixtures", "folders", multiple=True, type=click.Path(file_okay=False, exists=True, path_type=Path),
              help="Folders searched for the workspace's .qxf profiles (repeatable)  "
                   "[default: ../fixtures beside the workspace's folder]")
@click.option("--lights", help="Venue light ids for the drawn fixtures in patch order, comma separated; '-' leaves "
                               "that fixture without a light  [default: all, in order]")
@click.option("--fps", type=params.POSITIVE, default=30.0, show_default=True)
def import_qxw(workspace: Path, out: Path, venue: Path, chaser, folders, lights, fps) -> None:
    """Import a QLC+ workspace's fixtures and one chaser (its scenes, sequences, collections,
    nested chasers and EFX) as a show."""
    from showrender.errors import FormatError, NotMine
    from showrender.formats.atomic import write_text_atomic
    from showrender.formats.qlc_qxw import read_workspace
    from showrender.formats.venue_json import read_venue_json
    from showrender.pipeline.qxw_import import pick_chaser, workspace_show

    try:
        ws = read_workspace(workspace)
    except NotMine:
        raise FormatError(workspace, None, "not a QLC+ workspace (no <Workspace> element in its first 4 KB)") from None
    dirs = list(folders) or [workspace.resolve().parent.parent / "fixtures"]
    ids = [i.strip() for i in lights.split(",")] if lights else [light.id for light in read_venue_json(venue).lights]
    text, warnings = workspace_show(ws, out.resolve(), venue.resolve(), chaser, [d.resolve() for d in dirs], ids, fps)
    write_text_atomic(out, text)
    for w in warnings:
        click.echo(f"warning: {w}", err=True)
    cues = sum(1 for line in text.splitlines() if line.startswith("  - {cue:"))
    click.echo(f"wrote {out}: {text.count('{fixture:')} fixtures, {cues} cues from chaser "
               f"{pick_chaser(ws, chaser).name!r}, "
               f"{len(warnings)} warnings")
