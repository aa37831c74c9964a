"""Load time of every GDTF in ../shared/data (gdtf, gdtf-more), slowest first.

Each file is read cold (the in-process cache cleared) ``--repeat`` times; the
best wall and CPU seconds are printed, then one cached read of the slowest.
CPU time is the figure to compare on a shared machine (wall time includes
waiting for the other users' processes). ``--pygdtf`` also times pygdtf's
own full parse of the slowest file (its per-mode deep copies: tens of
seconds), the way the reader worked before.

    python bench/bench_gdtf.py [--repeat 3] [--pygdtf]
"""

from __future__ import annotations

import argparse
import io
import os
import platform
import sys
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT.parent / "shared" / "data"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pygdtf", action="store_true", help="also time pygdtf's full parse of the slowest file")
    args = ap.parse_args()
    from showrender.formats import gdtf

    files = sorted([*DATA.glob("gdtf/*.gdtf"), *DATA.glob("gdtf-more/*.gdtf")])
    if not files:
        print(f"no GDTF files under {DATA}", file=sys.stderr)
        return 2
    print(f"{platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; "
          f"best of {args.repeat} cold reads")
    rows = []
    for path in files:
        best_wall = best_cpu = float("inf")
        for _ in range(args.repeat):
            gdtf._CACHE.clear()
            wall, cpu = time.perf_counter(), time.process_time()
            prof = gdtf.read(path)
            best_wall = min(best_wall, time.perf_counter() - wall)
            best_cpu = min(best_cpu, time.process_time() - cpu)
        rows.append((best_cpu, best_wall, path, len(prof.modes), len(prof.channels)))
    rows.sort(key=lambda r: r[0], reverse=True)
    for cpu, wall, path, modes, channels in rows:
        print(f"{cpu:7.3f} s CPU {wall:7.3f} s wall  {modes:4d} modes {channels:5d} channels  {path.name}")
    slowest = rows[0][2]
    gdtf.read(slowest)
    wall = time.perf_counter()
    gdtf.read(slowest)
    print(f"cached read of {slowest.name}: {time.perf_counter() - wall:.4f} s")
    if args.pygdtf:
        import pygdtf

        data = zipfile.ZipFile(slowest).read("description.xml")
        wall, cpu = time.perf_counter(), time.process_time()
        pygdtf.FixtureType(dsc_file=io.BytesIO(data))
        print(f"pygdtf's full parse of {slowest.name}: {time.process_time() - cpu:.2f} s CPU, "
              f"{time.perf_counter() - wall:.2f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
