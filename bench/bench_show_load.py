"""Time to read a long show file (``read_show``: YAML, line map, schema, cues).

A show of ``--cues`` cues (2,500 by default: a long evening programmed cue by
cue) over the demo venue's patch is written to a temporary folder; every cue
sets eight fixtures (intensity, aim at a mark or pan/tilt, colour, zoom,
gobo), in the block style of ``cues/demo.yaml``, every tenth adds an effect.
The read is timed best of ``--repeat``; ``--profile`` prints the top of a
cProfile of one read instead.

    python bench/bench_show_load.py [--cues 2500 --repeat 3 --profile]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = ["spot1", "spot2", "spot3", "spot4", "washL", "washR", "front1", "front2"]
MARKS = ["DSC", "SR", "SL", "USC", "KEYS"]
GOBOS = ["star", "breakup", "rings"]


def show_text(cues: int) -> str:
    """The demo show's header and patch, then ``cues`` generated cues."""
    demo = (ROOT / "cues" / "demo.yaml").read_text(encoding="utf-8")
    head = demo[:demo.index("\ncues:")]
    head = head.replace("venue: ../venues/demo", f"venue: {ROOT / 'venues' / 'demo'}")
    out = [head, "cues:"]
    for k in range(cues):
        out += [f"  - cue: {k + 1}", f"    label: Cue {k + 1}", f"    fade: {1 + k % 4}", "    hold: 2", "    levels:"]
        for i, fid in enumerate(FIXTURES):
            level = round(((k + i) % 11) / 10, 2)
            if (k + i) % 2:
                where = f"aim: {MARKS[(k + i) % len(MARKS)]}"
            else:
                where = f"pan_deg: {(k * 7 + i * 13) % 360 - 180}, tilt_deg: {(k + i) % 90 - 45}"
            extra = f", gobo: {GOBOS[(k + i) % 3]}" if fid.startswith("spot") else ""
            out.append(f"      {fid}: {{intensity: {level}, {where}, color: [0.9, 0.{i}, 0.2], "
                       f"zoom_deg: {12 + (k + i) % 20}{extra}}}")
        if k % 10 == 0:
            out += ["    effects:", f"      spot1: {{shape: circle, width_deg: 20, period_s: {2 + k % 5}}}"]
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cues", type=int, default=2500)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profile", action="store_true", help="print a cProfile of one read")
    args = ap.parse_args()

    from showrender.formats.show_yaml import read_show

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "cues" / "long.yaml"
        path.parent.mkdir()
        path.write_text(show_text(args.cues), encoding="utf-8")
        size = path.stat().st_size
        if args.profile:
            import cProfile
            import pstats

            prof = cProfile.Profile()
            prof.runcall(read_show, path, allow_outside=True)
            pstats.Stats(prof).sort_stats("cumulative").print_stats(25)
            return
        walls, cpus = [], []
        for _ in range(args.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            show = read_show(path, allow_outside=True)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        assert len(show.cues) == args.cues
    # CPU time is what the reader costs; wall time on a loaded shared machine adds the waiting
    best, wall = min(cpus), min(walls)
    print(f"{platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
    print(f"{args.cues} cues, {size / 1e6:.2f} MB: read_show best of {args.repeat}: {best:.2f} s CPU "
          f"({1e3 * best / args.cues:.2f} ms per cue), {wall:.2f} s wall")


if __name__ == "__main__":
    main()
