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


def _resolution(ctx, param, value):
    import re

    m = re.fullmatch(r"\s*(\d{1,5})\s*[xX]\s*(\d{1,5})\s*", value or "")
    if not m or not all(1 <= int(v) <= 65536 for v in m.groups()):
        raise click.BadParameter(f"expected WIDTHxHEIGHT such as 1920x1080, found {value!r}")
    return int(m.group(1)), int(m.group(2))


@cli.command("from-mvr")
@click.argument("rig", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="Folder to write (bake.yaml, scene/, gdtf/, show.yaml).")
@click.option("--info", is_flag=True, help="Only say what the file holds and what an import leaves out.")
@click.option("--json", "as_json", is_flag=True, help="With --info: print JSON.")
@click.option("--camera", default="FOH", show_default=True,
              help="FOH (audience side, eye height, framing the rig) or x,y,z in metres.")
@click.option("--look-at", help="x,y,z in metres  [default: the rig's centre]")
@click.option("--fov", type=click.FloatRange(0, 180, min_open=True, max_open=True), default=60.0, show_default=True,
              help="Horizontal field of view, degrees.")
@click.option("--resolution", default="1920x1080", show_default=True, callback=_resolution, help="WIDTHxHEIGHT")
@click.option("--layers", help="Import only these MVR layers (comma separated names).")
@click.option("--no-floor", is_flag=True, help="Add no floor plane under the rig.")
@click.option("--force", is_flag=True, help="Replace OUT if it exists (once the new folder is complete).")
def from_mvr(rig, out, info, as_json, camera, look_at, fov, resolution, layers, no_floor, force):
    """Turn an MVR rig (Vectorworks, grandMA3, Capture, ...) into a bake file, meshes and a starter show.

    \b
    Then:
      showrender bake OUT/bake.yaml
      showrender venue check OUT
      showrender render OUT/show.yaml
    """
    import json

    from showrender.errors import ShowrenderError
    from showrender.pipeline.mvr_import import import_mvr, mvr_info, parse_layers

    chosen = parse_layers(layers)
    if info:
        data = mvr_info(rig, chosen)
        if as_json:
            click.echo(json.dumps(data, indent=2))
            return
        _print_mvr_info(data)
        return
    if as_json:
        raise ShowrenderError("--json goes with --info")
    if out is None:
        raise ShowrenderError("--out DIR is needed (or --info to only look)")
    report = import_mvr(rig, out, camera=camera, look_at=look_at, fov_deg=fov, resolution=resolution,
                        layers=chosen, force=force, floor=not no_floor)
    for warning in report.warnings:
        click.echo(f"warning: {warning}", err=True)
    plan, cam = report.plan, report.camera
    tris = sum(sum(len(f) for f in g.faces) for g in plan.groups.values())
    click.echo(f"wrote {report.out}: {len(plan.fixtures)} fixtures, {plan.objects_used} objects "
               f"({tris} triangles in {len(plan.groups)} material(s)), {len(plan.marks)} marks, "
               f"layers {', '.join(plan.layers)}")
    if not plan.marks:
        click.echo("marks: the MVR has no focus points; add marks to bake.yaml "
                   "(marks: [{name: DSC, position: [x, y, z], radius: 0.5}]) before baking")
    click.echo(f"camera: position {cam['position']}, look_at {cam['look_at']}, fov {cam['fov_deg']:g} deg "
               f"(change with --camera x,y,z --look-at x,y,z, or in bake.yaml)")
    click.echo(f"next: showrender bake {report.bake_yaml} && showrender venue check {report.out} && "
               f"showrender render {report.show_yaml}")


def _print_mvr_info(data: dict) -> None:
    c = data["counts"]
    click.echo(f"{data['file']}: MVR {data['mvr_version']}{' by ' + data['provider'] if data['provider'] else ''}: "
               f"{c['layers']} layers, {c['fixtures']} fixtures, {c['trusses']} trusses, "
               f"{c['scene_objects']} other objects ({c['models']} models, {c['triangles']} triangles), "
               f"{c['focus_points']} focus points")
    if data["bbox_m"]:
        click.echo(f"bounding box (m): min {data['bbox_m']['min']}, max {data['bbox_m']['max']}")
    for layer in data["layers"]:
        click.echo(f"layer {layer['name']!r}{'' if layer['imported'] else ' (left out)'}:")
        for f in layer["fixtures"]:
            patch = f.get("patch")
            auto = " (no address in the MVR: assigned)" if f.get("auto_address") else ""
            click.echo(f"  fixture {f['name']!r} FixtureID {f['fixture_id'] or '-'}: {f['gdtf']}, mode {f['mode']!r}"
                       + (f", patch {patch}{auto}" if patch else ""))
        for key, label in (("trusses", "truss"), ("scene_objects", "scene object"), ("supports", "support"),
                           ("video_screens", "video screen"), ("projectors", "projector")):
            for o in layer[key]:
                click.echo(f"  {label} {o['name']!r} at {o['origin']}: {len(o['models'])} model(s)")
        for fp in layer["focus_points"]:
            click.echo(f"  focus point {fp['name']!r} at {fp['position']}")
    for item in data["left_out"]:
        click.echo(f"left out: {item}")
    for w in data["warnings"]:
        click.echo(f"warning: {w}")
