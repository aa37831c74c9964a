"""Bake time of a venue with distance maps (a benchmark, not a test).

Bakes a bake file (default: the demo's 22 fixture positions) into a
temporary folder with ``run_bake`` and prints, from one run: the scene
load, the position and light passes, and the distance maps, each as wall
seconds and CPU seconds (user + sys of this process, all its threads), with
``os.getloadavg()`` before and after. The machine is shared: CPU seconds
move less with the load than wall seconds.

    python bench/bench_bake.py [BAKE.yaml] [--map-width 2048] [--supersample 2] [--only-maps]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


class Clock:
    """Progress that books wall and CPU time to passes or maps as they begin and end."""

    def __init__(self):
        self.kind = None
        self.start = None
        self.totals = {"pass": [0.0, 0.0, 0], "map": [0.0, 0.0, 0]}

    def _now(self):
        return time.perf_counter(), time.process_time()

    def begin(self, label, steps):
        self.kind = "map" if " map " in f" {label} " else "pass"
        self.start = self._now()

    def step(self):
        pass

    def end(self, message):
        wall, cpu = self._now()
        t = self.totals[self.kind]
        t[0] += wall - self.start[0]
        t[1] += cpu - self.start[1]
        t[2] += 1
        print(f"  {message}", flush=True)

    def warn(self, message):
        print(f"  warning: {message}", flush=True)

    def info(self, message):
        print(f"  {message}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bake_file", nargs="?", default=str(ROOT / "venues" / "demo" / "bake.yaml"))
    parser.add_argument("--map-width", type=int, default=2048, help="distance map width (height = width / 2)")
    parser.add_argument("--supersample", type=int, default=2)
    parser.add_argument("--only-maps", action="store_true", help="bake the maps alone (no passes to render)")
    args = parser.parse_args()

    from showrender.bake.bake_file import run_bake
    from showrender.formats.bake_yaml import ShadowMaps, read_bake_yaml

    spec = read_bake_yaml(args.bake_file)
    spec.shadow_maps = dataclasses.replace(spec.shadow_maps or ShadowMaps(), width=args.map_width,
                                           height=args.map_width // 2, supersample=args.supersample)
    print(f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
          f"{len(spec.lights)} lights, maps {args.map_width}x{args.map_width // 2}, supersample {args.supersample}, "
          f"passes {spec.width}x{spec.height}")
    load_before = os.getloadavg()
    clock = Clock()
    with tempfile.TemporaryDirectory(prefix="showrender-bench-bake-") as out:
        if args.only_maps:
            # The passes already there (copied), so only the maps are made.
            import shutil
            for sub in ("position.exr", "lights"):
                src = spec.out / sub
                (shutil.copytree if src.is_dir() else shutil.copy2)(src, Path(out) / sub)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        report = run_bake(spec, out=Path(out), progress=clock)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        size = sum(p.stat().st_size for p in (Path(out) / "shadows").glob("*.exr"))
    load_after = os.getloadavg()
    passes, maps = clock.totals["pass"], clock.totals["map"]
    print(f"scene load: {report.load_seconds:.1f} s wall")
    print(f"passes: {passes[2]} in {passes[0]:.1f} s wall, {passes[1]:.1f} s CPU")
    print(f"maps:   {maps[2]} in {maps[0]:.1f} s wall, {maps[1]:.1f} s CPU "
          f"({maps[1] / max(maps[2], 1):.2f} s CPU per map), {size / 1e6:.1f} MB")
    print(f"whole bake: {wall:.1f} s wall, {cpu:.1f} s CPU")
    print(f"load average before {load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}, "
          f"after {load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f}")


if __name__ == "__main__":
    sys.exit(main())
