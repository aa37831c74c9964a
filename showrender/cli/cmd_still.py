"""``showrender still``: render one look of a venue to EXR (and a PNG preview)."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import click

from showrender.cli import params


@click.command("still")
@click.argument("venue", type=click.Path(path_type=Path))
@click.argument("look", type=click.Path(path_type=Path))
@click.option("-o", "--out", "out", required=True, type=click.Path(path_type=Path), help="EXR file to write (linear).")
@click.option("--png", type=click.Path(path_type=Path), help="Also write a display preview (exposure, tone map, sRGB).")
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda, cuda:N or auto.")
@click.option("--fog-steps", type=params.FOG_STEPS, default=None, help="Ray-march steps inside each beam  [default: 8]")
@click.option("--fog-scale", type=params.FOG_SCALE, default="1", show_default=True,
              help="March the fog at this fraction of the size, upsampled by depth (a faster preview).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the fog march jitter.")
@click.option("--exposure-ev", default="auto", show_default=True,
              help="Stops of exposure for the PNG, or 'auto' (log-average to mid-grey).")
@click.option("--float", "full_float", is_flag=True, help="Write 32-bit float EXR instead of half.")
@click.option("--compression", default="zip", show_default=True,
              type=click.Choice(["zip", "zips", "piz", "dwaa", "dwab", "none"]), help="EXR compression.")
def cli(venue, look, out, png, device, fog_steps, fog_scale, seed, exposure_ev, full_float, compression):
    """Render LOOK (a look JSON file) in VENUE (a venue folder) to an EXR.

    \b
    Example:
      showrender still venues/demo venues/demo/looks/fog-gobo.json -o fog.exr --png fog.png
    """
    from showrender.version import __version__
    from showrender.errors import ShowrenderError
    from showrender.formats.display_image import write_png
    from showrender.formats.exr import write_exr
    from showrender.formats.look_json import look_to_dict, read_look_json
    from showrender.pipeline.display import auto_exposure_ev, to_display
    from showrender.pipeline.render import DEFAULT_FOG_STEPS, load_venue, render_look

    if exposure_ev != "auto":
        try:
            exposure_ev = float(exposure_ev)
        except ValueError:
            raise ShowrenderError(f"--exposure-ev: expected a number or 'auto', found {exposure_ev!r}") from None
        if not math.isfinite(exposure_ev):
            raise ShowrenderError(f"--exposure-ev: expected a finite number, found {exposure_ev}")
    from showrender.pipeline.device import resolve_device

    resolve_device(device, advice="--device cpu")  # the CLI's wording for a missing GPU
    started = time.perf_counter()
    loaded = load_venue(venue)
    the_look = read_look_json(look)
    image = render_look(loaded, the_look, device=device, fog_steps=fog_steps, seed=seed, fog_scale=float(fog_scale))
    steps = DEFAULT_FOG_STEPS if fog_steps is None else fog_steps
    header = {
        "showrender:version": __version__,
        "showrender:venue": loaded.name,
        "showrender:look": the_look.name,
        "showrender:look_json": json.dumps(look_to_dict(the_look), separators=(",", ":")),
        "showrender:fog_steps": steps,
        "showrender:fog_scale": float(fog_scale),
        "showrender:seed": seed,
        "showrender:device": device,
    }
    write_exr(out, image, header=header, half=not full_float, compression=compression)
    message = f"wrote {out} ({loaded.width}x{loaded.height}, look {the_look.name!r}"
    if png is not None:
        ev = auto_exposure_ev(image) if exposure_ev == "auto" else exposure_ev
        write_png(png, to_display(image, ev))
        message += f"; preview {png} at {ev:+.2f} EV"
    click.echo(message + f") in {time.perf_counter() - started:.2f} s")
