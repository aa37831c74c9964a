"""What --resume costs before it renders anything (a benchmark, not a test).

Times, on a show file (default the demo), the fingerprints of every render
unit (one pass over the show's DMX at every sampled instant) and the check
of a unit's files (one EXR header read and chunk table check per image), and extrapolates both to
a 2-hour show of 86,400 transition frames and 1,440 holds.

    python bench/bench_resume.py [SHOW.yaml] [--scale 0.25]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> None:
    from showrender.formats.exr import chunks_complete, read_exr_header, write_exr
    from showrender.formats.show_yaml import read_show
    from showrender.pipeline.show_render import RenderOptions, Renderer, plan_chunks, plan_units, prepare

    ap = argparse.ArgumentParser()
    ap.add_argument("show", nargs="?", default=str(Path(__file__).resolve().parents[1] / "cues" / "demo.yaml"))
    ap.add_argument("--scale", type=float, default=1.0)
    args = ap.parse_args()
    show = read_show(args.show)
    with tempfile.TemporaryDirectory() as tmp:
        opts = RenderOptions(out=Path(tmp), progress=False, scale=args.scale)
        prep = prepare(show, opts)
        chunks, first, last = plan_chunks(prep, opts)
        units = plan_units(chunks)
        renderer = Renderer(prep, Path(tmp), opts)
        images = sum(1 if c.still else c.stop - c.start for c in chunks)
        best = min(_timed(lambda: renderer.fingerprints(units)) for _ in range(3))
        # one EXR of the render's size with a full header, read back as a resume does
        path = Path(tmp) / "f.exr"
        write_exr(path, np.zeros((prep.venue.height, prep.venue.width, 3), np.float32),
                  header=renderer.header(chunks[0], 0, "0" * 64), half=True)
        reads = 200
        header = min(_timed(lambda: [read_exr_header(path) for _ in range(reads)]) for _ in range(3)) / reads
        height, comp = prep.venue.height, renderer.compression
        table = min(_timed(lambda: [chunks_complete(path, height, comp) for _ in range(reads)]) for _ in range(3)) / reads
    per_image = best / images
    show_images = 86_400 + 1_440
    print(f"{show.name}: {len(units)} units, {images} images, {last - first} frames, "
          f"{prep.venue.width}x{prep.venue.height}")
    print(f"fingerprints: {best:.3f} s, {per_image * 1e3:.2f} ms per image")
    print(f"EXR header read: {header * 1e3:.2f} ms, its chunk table checked (the file whole): {table * 1e3:.3f} ms")
    print(f"2-hour show ({show_images} images): fingerprints {per_image * show_images:.0f} s, "
          f"checking the files {(header + table) * show_images:.0f} s")


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


if __name__ == "__main__":
    main()
