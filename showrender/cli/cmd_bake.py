"""``showrender bake``: render a venue's passes with Mitsuba 3 from a bake file."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click


class _Bars:
    """One click progress bar per pass, with the time left in that pass."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.bar = None

    def begin(self, label: str, steps: int) -> None:
        if not self.quiet:
            self.bar = click.progressbar(length=steps, label=f"{label:<14}", show_eta=True, show_percent=True,
                                         file=sys.stderr)
            self.bar.__enter__()

    def step(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def end(self, message: str) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None
        if not self.quiet:
            click.echo(message)

    def warn(self, message: str) -> None:
        click.echo(f"warning: {message}", err=True)

    def info(self, message: str) -> None:
        if not self.quiet:
            click.echo(message)


def _ids(ctx, param, value):
    if value is None:
        return None
    ids = [v.strip() for v in value.split(",") if v.strip()]
    if not ids:
        raise click.BadParameter("expected light ids such as L3,L7")
    return ids


@click.command("bake")
@click.argument("bake_file", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="Venue folder to write  [default: the bake file's out]")
@click.option("--only", callback=_ids, help="Re-bake only these light ids (comma separated), even if up to date.")
@click.option("--indirect/--direct", default=None, help="Add bounced light to the passes  [default: the bake file's]")
@click.option("--spp", type=click.IntRange(1), default=None,
              help="Random samples per pixel  [default: one pixel-centre sample; 64 with --indirect]")
@click.option("--width", type=click.IntRange(1, 65536), default=None, help="Override the resolution (with --height).")
@click.option("--height", type=click.IntRange(1, 65536), default=None)
@click.option("--variant", default="scalar_rgb", show_default=True,
              help="Mitsuba variant; others are probed in a subprocess first (llvm_ad_rgb crashes on some machines).")
@click.option("--float", "full_float", is_flag=True, help="Write 32-bit float passes and maps instead of half.")
@click.option("--no-shadows", is_flag=True,
              help="Make no distance maps (shadows inside beams in fog) and record none in venue.json.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bars, warnings only.")
def cli(bake_file, out, only, indirect, spp, width, height, variant, full_float, no_shadows, quiet):
    """Bake BAKE_FILE (YAML) into a venue folder: position pass, one pass per light, venue.json.

    Each light also gets a distance map (shadows/<id>.exr, the bake file's
    shadow_maps resolution, 2048x1024 by default) for shadows inside its beam
    in fog, unless --no-shadows. Passes and maps already baked with the same
    settings are kept, so an interrupted bake resumes; a changed setting
    re-bakes what it affects.

    \b
    Example:
      showrender bake venues/demo/bake.yaml
      showrender bake venues/demo/bake.yaml --width 1920 --height 1080 --out /tmp/demo-hd
    """
    from showrender.bake import mitsuba_bake as mb
    from showrender.bake.bake_file import run_bake
    from showrender.errors import ShowrenderError
    from showrender.formats.bake_yaml import read_bake_yaml

    if (width is None) != (height is None):
        raise ShowrenderError("--width and --height go together")
    spec = read_bake_yaml(bake_file)
    mb.mitsuba()
    mb.use_variant(variant)
    started = time.perf_counter()
    report = run_bake(spec, out=out, only=only, indirect=indirect, spp=spp, width=width, height=height,
                      progress=_Bars(quiet), half=not full_float, shadows=not no_shadows)
    baked = report.baked
    kept = [p for p in report.passes if p.status == "up to date"]
    light_times = [p.seconds for p in baked if p.kind == "light"]
    map_times = [p.seconds for p in baked if p.kind == "shadow"]
    line = f"{report.out}: baked {len(baked) - len(map_times)} pass(es)"
    if report.shadows:
        line += f" and {len(map_times)} distance map(s)"
    line += f", {len(kept)} up to date"
    if light_times:
        line += f", {sum(light_times) / len(light_times):.2f} s per light pass"
    if map_times:
        line += f", {sum(map_times) / len(map_times):.2f} s per map"
    line += f", {time.perf_counter() - started:.1f} s in all"
    if report.venue_json is not None:
        size = sum(p.stat().st_size for p in report.out.rglob("*") if p.is_file())
        line += f"; venue {size / 1e6:.2f} MB"
    click.echo(line)
