"""Fuzz every registered reader on demand: thousands of mutated real files, each classified.

    python scripts/fuzz.py                       # 2,000 inputs per reader, seed 1
    python scripts/fuzz.py --inputs 10000 --seed 7 --only profile:gdtf --save
    python scripts/fuzz.py --structured          # the hypothesis strategies, thousands of examples each

Runs one child process per reader (two at a time on this 2-core machine),
each under an address-space limit and a per-input timeout (tests/fuzz/harness.py),
prints a Markdown table of outcomes per reader and every failure with its
input; ``--save`` copies failing inputs into tests/fuzz/regressions/ to commit.
Exit 1 when any input fails (traceback, hang, memory, crash).

``--structured`` runs tests/fuzz/test_structured.py (hypothesis strategies for
show files, venue.json, looks and .showrec layouts) under the randomized
``showrender-long`` profile (3,000 examples per test) instead; hypothesis
prints the smallest failing input it finds.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "fuzz"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import harness  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--inputs", type=int, default=2000, help="inputs per reader (default 2000)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", action="append", help="kind:format to fuzz (repeatable; default: every reader)")
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds per input before it counts as a hang")
    ap.add_argument("--memory-mb", type=int, default=harness.MEMORY_BUDGET >> 20,
                    help="address space a child may add after its imports (MB)")
    ap.add_argument("--jobs", type=int, default=2, help="readers fuzzed at once")
    ap.add_argument("--save", action="store_true", help="copy failing inputs into tests/fuzz/regressions/")
    ap.add_argument("--structured", action="store_true",
                    help="run the hypothesis strategies (tests/fuzz/test_structured.py) at length instead")
    args = ap.parse_args()
    if args.structured:
        import os
        import subprocess

        root = Path(__file__).resolve().parents[1]
        env = {**os.environ, "SHOWRENDER_HYPOTHESIS": "showrender-long"}
        return subprocess.call([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                                str(root / "tests" / "fuzz" / "test_structured.py")], cwd=root, env=env)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="showrender-fuzz-") as tmp:
        work = Path(tmp)
        targets = [t for t in harness.discover(work) if not args.only or t.id in args.only]

        def one(t: harness.Target) -> list[harness.Result]:
            inputs = harness.make_inputs(t, args.inputs, args.seed, work / t.id.replace(":", "-"))
            return harness.run_target(t, inputs, timeout=args.timeout, budget=args.memory_mb << 20)

        with ThreadPoolExecutor(args.jobs) as pool:
            results = [r for rs in pool.map(one, targets) for r in rs]
        print(harness.table(results))
        failures = [r for r in results if r.outcome in harness.FAILURES]
        for r in failures:
            saved = f" -> {harness.save_failure(r)}" if args.save else ""
            print(f"{r.target} input {r.index}: {r.outcome}: {r.detail}{saved}")
    print(f"{len(results)} inputs, {len(failures)} failures, {time.perf_counter() - started:.0f} s")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
