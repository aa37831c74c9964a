"""``showrender venue``: info, check and import of venue folders."""

from __future__ import annotations

import sys
from pathlib import Path

import click


def _size(n: int) -> str:
    return f"{n / 1e6:.2f} MB" if n >= 1e5 else f"{n / 1e3:.1f} kB"


@click.group("venue")
def cli() -> None:
    """Inspect, validate and import venues (a camera, a position pass, one pass per fixture)."""


@cli.command("info")
@click.argument("venue", type=click.Path(path_type=Path))
def info(venue):
    """Print VENUE's camera, resolution, fixtures, marks, gobos and size on disk."""
    from showrender.pipeline.venue_check import venue_info

    data = venue_info(venue)
    spec, notes, sizes, shadows = data["spec"], data["notes"], data["sizes"], data["shadows"]
    cam = spec.camera
    click.echo(f"venue {spec.name!r} ({spec.path})")
    click.echo(f"camera: position {list(cam.position)}, look_at {list(cam.look_at)}, up {list(cam.up)}, "
               f"fov {cam.fov_deg:g} deg across {cam.fov_axis}")
    click.echo(f"resolution: {cam.width}x{cam.height}")
    click.echo(f"fixtures: {len(spec.lights)}")
    for light in spec.lights:
        note = f"  {notes[light.id]}" if notes.get(light.id) else ""
        shadow = f", distance map {shadows[light.id]}" if shadows.get(light.id) else ", no distance map"
        click.echo(f"  {light.id:<6} at {[round(c, 3) for c in light.position]!s:<24} "
                   f"pass {light.pass_intensity:g} cd{shadow}{note}")
    click.echo(f"marks: {len(spec.marks)}")
    for mark in spec.marks:
        click.echo(f"  {mark.name:<6} at {[round(c, 3) for c in mark.position]!s:<24} "
                   f"radius {mark.radius:g} m, face {mark.height:g} m")
    mapped = sum(1 for size in shadows.values() if size)
    click.echo(f"distance maps (fog shadows in beams): {mapped} of {len(spec.lights)} fixtures")
    click.echo(f"gobos: {', '.join(sorted(spec.gobos)) or 'none'}")
    click.echo("size on disk: " + ", ".join(f"{k} {_size(v)}" for k, v in sizes.items()))


@cli.command("check")
@click.argument("venue", type=click.Path(path_type=Path))
def check(venue):
    """Validate VENUE: pass sizes, NaNs, hit mask, all-black passes, marks out of view or hidden.

    Exits 1 when there is a problem, 0 otherwise (warnings alone pass).
    """
    from showrender.pipeline.venue_check import check_venue

    report = check_venue(venue)
    for line in report.checked:
        click.echo(f"checked {line}")
    for finding in report.findings:
        click.echo(str(finding), err=finding.level == "problem")
    if report.problems:
        click.echo(f"{venue}: {len(report.problems)} problem(s)", err=True)
        sys.exit(1)
    click.echo(f"{venue}: ok")


@cli.command("import")
@click.argument("folder", type=click.Path(path_type=Path))
@click.option("--mapping", type=click.Path(path_type=Path),
              help="Mapping file (YAML)  [default: FOLDER/import.yaml]")
@click.option("--out", type=click.Path(path_type=Path), help="Venue folder to write  [default: beside the mapping]")
@click.option("--float", "full_float", is_flag=True, help="Write 32-bit float passes instead of half.")
def import_(folder, mapping, out, full_float):
    """Build a venue from EXRs rendered elsewhere (a position AOV and one point-light pass per fixture).

    Single-layer, multi-layer (Blender "MultiLayer") and multi-part EXRs;
    the mapping names the file, layer and channels of each pass.
    """
    from showrender.pipeline.venue_import import find_mapping, import_venue

    report = import_venue(find_mapping(folder, mapping), out=out, half=not full_float)
    for warning in report.warnings:
        click.echo(f"warning: {warning}", err=True)
    click.echo(f"wrote {report.venue_json} ({report.width}x{report.height}, "
               f"{100 * report.hit_pixels / (report.width * report.height):.1f} % of pixels hit)")
