"""``showrender render SHOW``: every hold and transition frame of a show to EXR, PNG and MP4."""

from __future__ import annotations

from pathlib import Path

import click

from showrender.cli import params
from showrender.formats.exr import COMPRESSIONS
from showrender.model.show import PREVIEWS


def _cue_range(text: str | None) -> tuple[float, float] | None:
    from showrender.errors import ShowrenderError

    if text is None:
        return None
    lo, sep, hi = text.partition("-")
    try:
        a = float(lo)
        b = float(hi) if sep else a
    except ValueError:
        raise ShowrenderError(f"--cues {text!r}: expected N or N-M (cue numbers, decimals allowed)") from None
    if b < a:
        raise ShowrenderError(f"--cues {text!r}: the range runs backwards")
    return a, b


def _workers(text: str) -> int | None:
    from showrender.errors import ShowrenderError

    if text == "auto":
        return None
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ShowrenderError(f"--workers {text!r}: expected a count of 1 or more, or auto")
    return n


@click.command("render")
@click.argument("show", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", type=click.Path(file_okay=False, path_type=Path),
              help="Output folder  [default: renders/<show name>, a draft (--scale < 1) renders/<show name>-draft]")
@click.option("--resume", is_flag=True,
              help="Keep the units whose files are complete and were made by this same render (fingerprint); "
                   "render the others.")
@click.option("--cues", "cue_range", help="Only these cues, e.g. 5-12 or 3.5.")
@click.option("--from", "start", help="Start time: seconds or HH:MM:SS:FF.")
@click.option("--to", "end", help="End time (exclusive): seconds or HH:MM:SS:FF.")
@click.option("--scale", type=params.SCALE, default=1.0, show_default=True, help="Draft resolution: 1/k (0.5, 0.25).")
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda, cuda:N or auto.")
@click.option("--fog-steps", type=params.FOG_STEPS, default=None, help="Override the show's render.fog_steps.")
@click.option("--fog-scale", type=params.FOG_SCALE, default=None,
              help="March the fog at this fraction of the size, upsampled by depth  [default: the show's render.fog_scale]")
@click.option("--codec", type=click.Choice(["h264", "hevc10", "prores"]), help="Override the show's video codec.")
@click.option("--caption/--no-caption", default=None, help="Burn cue and timecode into the movie (or not).")
@click.option("--captions", type=click.Choice(["movie", "previews", "both", "none"]), default=None,
              help="Where to burn cue and timecode in  [default: the show's render.caption]")
@click.option("--exr-compression", type=click.Choice(list(COMPRESSIONS)),
              help="Override the show's render.exr_compression (dwaa/dwab: lossy, smaller).")
@click.option("--previews", type=click.Choice(list(PREVIEWS)), default=None,
              help="PNG previews of the hold stills, of every frame, or none  [default: the show's render.previews]")
@click.option("--threads", type=click.IntRange(1, 1024), default=None,
              help="torch threads for the kernel  [default: the cores but one, which writes the files]")
@click.option("--compile/--no-compile", "compile_march", default=None,
              help="Fuse the fog march with torch.compile  [default: on from 500 images]")
@click.option("--motion-samples", type=click.IntRange(1, 64), default=None,
              help="Sub-frame samples per moving frame (motion blur)  [default: the show's render.motion_samples]")
@click.option("--workers", default="auto", show_default=True,
              help="Worker processes of a local Dask cluster, one torch thread each; 1: render in this process; "
                   "auto: one per core on 3 cores or more, from 250 image-megapixels (images x width x height "
                   "/ 1e6: about 270 images at 1280x720) and one unit per core.")
@click.option("--scheduler", metavar="tcp://HOST:8786",
              help="Send the units to this Dask cluster (--out, the show and the venue on storage every worker sees).")
@click.option("--part", metavar="I/N", help="Render only the I-th of N parts (whole units), for a farm's job array.")
@click.option("--assemble", is_flag=True,
              help="Join the finished parts: movie, contact sheet, manifest (renders nothing).")
@click.option("--no-video", is_flag=True, help="Write EXR/PNG only.")
@click.option("--allow-outside", is_flag=True, help="Allow paths outside the show's folder tree.")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
@click.option("--progress-every", type=click.FloatRange(min=0), default=30.0, show_default=True,
              help="Seconds between plain progress lines when stderr is not a terminal (a log, a pipe).")
def cli(show, out, resume, cue_range, start, end, scale, device, fog_steps, fog_scale, codec, caption, captions,
        exr_compression, previews, threads, compile_march, motion_samples, workers, scheduler, part, assemble, no_video, allow_outside,
        no_progress, progress_every):
    """Render SHOW (a show YAML): one still per hold, every transition frame.

    \b
    Example:
      showrender render cues/demo.yaml --scale 0.5     # a draft, into renders/demo-draft/
      showrender render cues/demo.yaml --cues 3-4 --resume
      showrender render show.yaml --scheduler tcp://farm:8786 --out /shared/renders/show
      showrender render show.yaml --part 3/8 --out /shared/renders/show   # then --assemble
    """
    from showrender.formats.show_yaml import read_show
    from showrender.pipeline.show_render import RenderOptions, parse_part, parse_time, render_show

    loaded = read_show(show, allow_outside=allow_outside)
    opts = RenderOptions(
        out=out, device=device, resume=resume, cues=_cue_range(cue_range),
        start_s=None if start is None else parse_time(start, loaded.fps),
        end_s=None if end is None else parse_time(end, loaded.fps),
        scale=scale, fog_steps=fog_steps, fog_scale=None if fog_scale is None else float(fog_scale), video=not no_video, codec=codec, caption=caption, captions=captions,
        exr_compression=exr_compression, progress=not no_progress, progress_every=progress_every, compile=compile_march,
        motion_samples=motion_samples, previews=previews, threads=threads, workers=_workers(workers), scheduler=scheduler,
        part=None if part is None else parse_part(part), assemble=assemble,
    )
    render_show(loaded, opts, echo=click.echo)
