"""Profile load time: the slowest files of each library, loaded cold, in CPU and wall seconds.

    python bench/bench_profiles.py [--largest N] [--baseline]

For each library (OFL, QLC+, gdtf-more) the N largest files (the slowest to
load: load time grows with size) are read through the profile registry with
every cache cleared, as a user's first ``fixtures show`` would, after the OFL
schema validator has been compiled once (it is per process; its cost is
printed). ``--baseline`` also times the stock jsonschema validator on the
largest OFL file, which showrender used before (tens of seconds).

CPU seconds are the figure to compare on a shared machine; wall seconds
depend on the load. Needs ../shared/data beside the repository.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
LIBRARIES = {
    "ofl": (SHARED / "libraries" / "ofl" / "fixtures", "**/*.json"),
    "qlcplus": (SHARED / "libraries" / "qlcplus", "**/*.qxf"),
    "gdtf": (SHARED / "gdtf-more", "*.gdtf"),
}


def cold_load(path: Path) -> tuple[float, float]:
    from showrender.formats import ofl_json
    from showrender.formats.registry import registry
    from showrender.profiles import _read_cached

    ofl_json._VALIDATED.clear()
    _read_cached.cache_clear()
    c0, w0 = time.process_time(), time.perf_counter()
    registry("profile").read(str(path))
    return time.process_time() - c0, time.perf_counter() - w0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--largest", type=int, default=5, help="files per library (default 5)")
    ap.add_argument("--baseline", action="store_true", help="also time the stock jsonschema validator")
    args = ap.parse_args()
    from showrender.formats import load_all, ofl_json

    load_all()
    c0 = time.process_time()
    ofl_json._validator(str(ofl_json.schema_dir()))
    print(f"OFL schema validator compiled once per process: {time.process_time() - c0:.3f} s CPU")
    print(f"{'library':<8} {'file':<52} {'kB':>6} {'CPU s':>7} {'wall s':>7}")
    for name, (base, pattern) in LIBRARIES.items():
        if not base.is_dir():
            print(f"{name}: {base} not found")
            continue
        files = sorted(base.glob(pattern), key=lambda p: p.stat().st_size)
        files = [p for p in files if p.name not in ("manufacturers.json",)]
        worst = (0.0, 0.0, None)
        for path in files[-args.largest:]:
            try:
                cpu, wall = cold_load(path)
            except Exception as err:  # a refused file (redirect) is not a load
                print(f"{name:<8} {path.name[:52]:<52} refused: {err}")
                continue
            print(f"{name:<8} {str(path.relative_to(base))[:52]:<52} {path.stat().st_size / 1024:6.0f} "
                  f"{cpu:7.3f} {wall:7.3f}")
            worst = max(worst, (cpu, wall, path.name), key=lambda r: r[0])
        print(f"{name:<8} slowest: {worst[2]}, {worst[0]:.3f} s CPU, {worst[1]:.3f} s wall")
    if args.baseline:
        from jsonschema import Draft202012Validator
        from referencing import Registry, Resource

        directory = ofl_json.schema_dir()
        res = [(d["$id"], Resource.from_contents(d)) for d in
               (json.loads(p.read_text()) for p in sorted(directory.glob("*.json"))) if "$id" in d]
        stock = Draft202012Validator(json.loads((directory / "fixture.json").read_text()),
                                     registry=Registry().with_resources(res))
        base, pattern = LIBRARIES["ofl"]
        path = max(base.glob(pattern), key=lambda p: p.stat().st_size)
        data = json.loads(path.read_text())
        c0, w0 = time.process_time(), time.perf_counter()
        errors = list(stock.iter_errors(data))
        print(f"baseline: stock jsonschema on {path.name}: {time.process_time() - c0:.2f} s CPU, "
              f"{time.perf_counter() - w0:.2f} s wall ({len(errors)} errors)")


if __name__ == "__main__":
    main()
