"""The reader fuzzing harness (issue 12): mutated real files through every registered reader.

One target per reader registered in ``showrender formats`` (the registries
after :func:`showrender.formats.load_all`), seeded from the real sample files
in ``../shared/data``, the project's own ``venues/`` and ``cues/``, and files
the project's writers make. Each input is one mutation of a seed (seeded
random: bit flips, interesting bytes, cuts, splices, repeated blocks, and for
text formats numbers made huge, nesting made deep, aliases...).

Each target's inputs run in one child process (batched: starting Python and
importing the readers costs a second or two) under an address-space limit
(``resource.RLIMIT_AS``, set once the imports are done) and a per-input
timeout. Every input is classified:

- ``read``: the reader returned;
- ``error``: a clean project error (ShowrenderError, or NotMine: "not this format");
- ``traceback``: any other exception (a bug);
- ``hang``: no answer within the timeout (the child is killed and restarted);
- ``memory``: MemoryError, or the child died under its address-space limit;
- ``crash``: the child died otherwise (a signal from C code).

The last four are failures. ``python scripts/fuzz.py`` runs thousands on
demand; ``tests/fuzz/test_fuzz.py`` runs a seeded few hundred per reader.
"""

from __future__ import annotations

import json
import os
import random
import re
import select
import shutil
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data"
REGRESSIONS = Path(__file__).resolve().parent / "regressions"
OUTCOMES = ("read", "error", "traceback", "hang", "memory", "crash")
FAILURES = ("traceback", "hang", "memory", "crash")
MEMORY_BUDGET = 1536 << 20  # bytes of address space a child may add once its imports are done
TEXT_SUFFIXES = {".json", ".yaml", ".yml", ".csv", ".qxf", ".qxw", ".xml", ""}


# -- targets ----------------------------------------------------------------------


@dataclass
class Target:
    """One registered reader: its registry kind, format name, file suffix and seeds."""

    kind: str
    name: str
    suffix: str
    seeds: list[Path] = field(default_factory=list)

    @property
    def id(self) -> str:
        return f"{self.kind}:{self.name}"


def _files(folder: Path, pattern: str, limit: int, max_bytes: int = 300_000) -> list[Path]:
    if not folder.is_dir():
        return []
    found = sorted(p for p in folder.glob(pattern) if p.is_file() and 0 < p.stat().st_size <= max_bytes)
    return found[:limit]


def _generated_seeds(work: Path) -> dict[str, list[Path]]:
    """Seeds made by the project's own writers, for formats with no sample file on disk."""
    import numpy as np

    from showrender.formats.display_image import write_png
    from showrender.formats.dmx_csv import write_dmx_csv
    from showrender.formats.exr import write_exr
    from showrender.formats.ola_show import write_ola_show
    from showrender.formats.showrec import write_showrec
    from showrender.formats.video import VideoWriter
    from showrender.model.timeline import Frame, Timeline

    work.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    frames = [Frame(i * 22_727, 1 + i % 2, bytes((i * 7 + c) % 256 for c in range(48)), source="s",
                    sequence=i % 256) for i in range(40)]
    tl = Timeline(frames=frames)
    out: dict[str, list[Path]] = {}
    out["timeline:showrec"] = [write_showrec(tl, work / "seed.showrec") or work / "seed.showrec"]
    write_dmx_csv(tl, work / "seed.csv")
    out["timeline:dmx-csv"] = [work / "seed.csv"]
    write_ola_show(tl, work / "seed.show")
    out["timeline:ola-show"] = [work / "seed.show"]
    write_exr(work / "seed.exr", rng.random((12, 16, 3), dtype=np.float32), header={"showrender:look": "seed"})
    write_exr(work / "seed-float.exr", rng.random((8, 8, 3), dtype=np.float32), half=False, compression="piz")
    out["image:exr"] = [work / "seed.exr", work / "seed-float.exr"]
    write_png(work / "seed.png", (rng.random((12, 16, 3)) * 255).astype(np.uint8))
    out["image:png"] = [work / "seed.png"]
    movie = VideoWriter(work / "seed.mp4", 32, 32, 10)
    for i in range(6):
        movie.write(np.full((32, 32, 3), i * 40, np.uint8))
    out["video:mp4"] = [movie.close()]
    prores = VideoWriter(work / "seed.mov", 32, 32, 10, codec="prores")
    for i in range(4):
        prores.write(np.full((32, 32, 3), i * 60, np.uint8))
    out["video:mov"] = [prores.close()]
    # Matroska: any container FFmpeg probes; the H.264 MP4's bytes under that name
    shutil.copyfile(work / "seed.mp4", work / "seed.mkv")
    out["video:mkv"] = [work / "seed.mkv"]
    return out


def discover(work: Path) -> list[Target]:
    """Every reader registered in ``showrender formats``, with its seed files."""
    from showrender.formats import load_all
    from showrender.formats.registry import REGISTRIES

    load_all()
    generated = _generated_seeds(work / "seeds")
    demo = ROOT / "venues" / "demo"
    on_disk = {
        "look:look-json": _files(demo / "looks", "*.json", 4),
        "venue:showrender-venue": [demo / "venue.json"],
        "show:show-yaml": _files(ROOT / "cues", "*.yaml", 3),
        "profile:ofl-json": [p for p in (SHARED / "ofl" / "fixtures" / n for n in (
            "generic/desk-channel.json", "generic/pan-tilt.json", "cameo/flat-par-can-rgb-10-ir.json"))
            if p.is_file()] + _files(ROOT / "showrender" / "profiles" / "generic", "*.json", 2),
        "profile:qlc-qxf": _files(SHARED / "libraries" / "qlcplus" / "Litecraft", "*.qxf", 3, 20_000),
        "profile:gdtf": [p for p in (SHARED / "gdtf-more" / "MomentFactory-resources-test.gdtf",
                                     SHARED / "gdtf-more" / "Custom@Roxx_Cluster_B4_FC.gdtf") if p.is_file()],
        "workspace:qlc-qxw": _files(SHARED / "qlcplus-workspaces", "*.qxw", 3),
        "rig:mvr": _files(SHARED / "mvr", "*.mvr", 2),
        "timeline:ola-show": _files(SHARED / "ola" / "examples" / "testdata", "*", 3, 30_000),
        "timeline:dmx-pcap": _files(SHARED / "captures", "*.pcapng", 1, 600_000),
        "image:png": _files(demo / "gobos", "*.png", 2),
    }
    targets = []
    for kind in sorted(REGISTRIES):
        for fmt in REGISTRIES[kind].formats:
            if fmt.read is None:
                continue
            t = Target(kind, fmt.name, fmt.extensions[0] if fmt.extensions else "")
            t.seeds = [p for p in on_disk.get(t.id, []) + generated.get(t.id, []) if p.is_file()]
            if t.id == "timeline:dmx-pcap" and not t.seeds:
                t.seeds = [_pcap_seed(work / "seeds")]
            targets.append(t)
    return targets


def _pcap_seed(work: Path) -> Path:
    import dpkt

    from showrender.protocols.artnet import build_artdmx

    path = work / "seed.pcap"
    with open(path, "wb") as f:
        w = dpkt.pcap.Writer(f, linktype=1)
        for i in range(8):
            u = dpkt.udp.UDP(sport=1, dport=6454, data=build_artdmx(0, bytes(range(32)), i))
            u.ulen = len(u)
            ip = dpkt.ip.IP(src=b"\x0a\0\0\x01", dst=b"\x0a\0\0\x02", p=17, data=u)
            w.writepkt(bytes(dpkt.ethernet.Ethernet(src=b"\x02" * 6, dst=b"\xff" * 6, data=ip)), ts=i * 0.02)
    return path


# -- mutations --------------------------------------------------------------------

INTERESTING = [0, 1, 0x7F, 0x80, 0xFF, 0x00, 0x3C, 0x22, 0x5B, 0x7B, 0x0A]
TEXT_JUNK = [
    "1" * 5000, "-" + "9" * 4400, "1e999", "-0", "NaN", "Infinity", str(10**23), "4294967297", "-1", "0",
    "[" * 3000, "{" * 3000, "\x00", "\ud800".encode("utf-8", "surrogatepass").decode("latin-1"), "\xff\xfe",
    "&a [1, 2]", "*a", "<<: *a", "!!python/object:os.system", "<!ENTITY x 'y'>", "&x;", "\r\n", "\t",
    "\"", "'", "\\", "%", ":", "- ", "]]>", "0x" + "f" * 4400, "1:2:3:4:5", "2026-13-45",
]


def mutate(data: bytes, rng: random.Random, others: list[bytes], text: bool) -> bytes:
    """One seeded mutation of ``data`` (1 to 4 steps)."""
    buf = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.random()
        n = len(buf)
        if n == 0:
            buf += bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
            continue
        if text and op < 0.35:
            # a token replaced by something hostile (numbers, nesting, aliases, NULs...)
            junk = rng.choice(TEXT_JUNK).encode("utf-8", "surrogateescape")
            spans = [m.span() for m in re.finditer(rb"-?\d+(\.\d+)?|\"[^\"\n]{0,40}\"|\w+", bytes(buf[:200_000]))]
            if spans:
                a, b = rng.choice(spans)
                buf[a:b] = junk
            else:
                buf[rng.randrange(n):rng.randrange(n)] = junk
        elif op < 0.55:
            for _ in range(rng.randint(1, 8)):
                i = rng.randrange(n)
                buf[i] ^= 1 << rng.randrange(8)
        elif op < 0.7:
            i = rng.randrange(n)
            buf[i] = rng.choice(INTERESTING) if rng.random() < 0.7 else rng.randrange(256)
            if rng.random() < 0.3 and i + 4 <= n:  # a length field made huge
                buf[i:i + 4] = rng.choice([b"\xff\xff\xff\xff", b"\x7f\xff\xff\xff", b"\x00\x00\x00\x00"])
        elif op < 0.8:
            del buf[rng.randrange(n):]  # truncated (a killed writer, a cut download)
        elif op < 0.87:
            a = rng.randrange(n)
            b = min(n, a + rng.randint(1, 4096))
            buf[a:b] = buf[a:b] * rng.randint(2, 16)  # a block repeated
        elif op < 0.93 and others:
            other = rng.choice(others)
            a, b = rng.randrange(n), rng.randrange(max(1, len(other)))
            buf = buf[:a] + bytearray(other[b:b + rng.randint(1, 2048)])  # spliced with another seed
        else:
            a = rng.randrange(n)
            del buf[a:a + rng.randint(1, 256)]
    return bytes(buf)


# -- the child --------------------------------------------------------------------


def _reader(kind: str, name: str):
    from showrender.formats import load_all
    from showrender.formats.registry import registry

    load_all()
    return registry(kind).get(name).read


def _set_memory_limit(budget: int) -> int:
    import resource

    with open("/proc/self/statm") as f:
        used = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    cap = used + budget
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    return cap


def child() -> None:
    """Read a job on stdin, one JSON line of results per input on stdout."""
    import resource
    import traceback

    job = json.loads(sys.stdin.readline())
    from showrender.errors import NotMine, ShowrenderError

    if job.get("plugin"):  # a module that registers extra readers (the harness's own self-test)
        __import__(job["plugin"])

    read = _reader(job["kind"], job["name"])
    if job.get("warm"):  # first use compiles schemas, imports lazily: not the inputs' time
        try:
            read(Path(job["warm"]))
        except Exception:  # noqa: BLE001 - classified below when it is an input
            pass
    # import what the readers load lazily before the limit, so it measures the input
    for module in () if job.get("plugin") else ("numpy", "yaml", "pydantic", "av", "OpenImageIO", "OpenEXR", "pygdtf", "dpkt", "jsonschema",
                   "showrender.formats.show_yaml", "showrender.formats.show_patch"):
        try:
            __import__(module)
        except ImportError:
            pass
    _set_memory_limit(job.get("budget", MEMORY_BUDGET))
    base_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"ready": True}), flush=True)
    for index, path in job["inputs"]:
        started = time.perf_counter()
        detail = ""
        try:
            read(Path(path))
            outcome = "read"
        except (ShowrenderError, NotMine) as err:
            outcome, detail = "error", str(err)[-300:]
        except MemoryError:
            outcome, detail = "memory", "MemoryError"
        except RecursionError:
            outcome, detail = "traceback", "RecursionError"
        except Exception as err:  # noqa: BLE001 - the point: a bug is classified, not raised
            frame = traceback.extract_tb(err.__traceback__)[-1]
            outcome = "traceback"
            detail = f"{type(err).__name__}: {str(err)[:200]} at {Path(frame.filename).name}:{frame.lineno}"
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        print(json.dumps({"i": index, "outcome": outcome, "detail": detail,
                          "s": round(time.perf_counter() - started, 4), "peak_mb": round((rss - base_rss) / 1024, 1)}),
              flush=True)


# -- the parent -------------------------------------------------------------------


@dataclass
class Result:
    target: str
    index: int
    outcome: str
    detail: str
    path: Path
    seconds: float = 0.0
    peak_mb: float = 0.0


def _place(target: Target, work: Path, index: int, data: bytes, seed: Path) -> Path:
    """Where a target's reader expects its input: shows beside ``venues/``, venues beside their passes."""
    if target.id == "show:show-yaml":
        path = work / "cues" / f"in{index}.yaml"
    elif target.id == "venue:showrender-venue":
        path = work / "venue" / f"in{index}.json"
    else:
        path = work / "inputs" / f"in{index}{seed.suffix if seed.suffix else target.suffix}"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def _layout(target: Target, work: Path) -> None:
    """A copy of the demo venue where show and venue inputs need one: paths are resolved
    and must stay inside the project, so links out of it would not do."""
    work.mkdir(parents=True, exist_ok=True)
    demo = ROOT / "venues" / "demo"
    if target.id == "show:show-yaml" and not (work / "venues" / "demo").exists():
        shutil.copytree(demo, work / "venues" / "demo", ignore=shutil.ignore_patterns("scene", "bake.yaml"))
    if target.id == "venue:showrender-venue" and not (work / "venue").exists():
        shutil.copytree(demo, work / "venue", ignore=shutil.ignore_patterns("scene", "bake.yaml", "venue.json"))


def make_inputs(target: Target, count: int, seed: int, work: Path) -> list[tuple[int, Path]]:
    rng = random.Random(f"{seed}:{target.id}")
    seeds = [(p, p.read_bytes()) for p in target.seeds]
    if not seeds:
        return []
    text = all(p.suffix.lower() in TEXT_SUFFIXES for p, _ in seeds)
    _layout(target, work)
    out = []
    for i in range(count):
        path, data = seeds[i % len(seeds)]
        blob = data if i < len(seeds) else mutate(data, rng, [d for _, d in seeds], text)
        out.append((i, _place(target, work, i, blob, path)))
    return out


def _spawn(target: Target, inputs: list[tuple[int, Path]], budget: int) -> subprocess.Popen:
    plugin = "selftest_formats" if target.kind == "fuzz-selftest" else None
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(Path(__file__).resolve().parent)])}
    proc = subprocess.Popen([sys.executable, "-c", "import harness; harness.child()"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=str(ROOT))
    job = {"kind": target.kind, "name": target.name, "budget": budget, "plugin": plugin,
           "warm": str(target.seeds[0]) if target.seeds else None,
           "inputs": [(i, str(p)) for i, p in inputs]}
    proc.stdin.write((json.dumps(job) + "\n").encode())
    proc.stdin.flush()
    return proc


def _line(proc: subprocess.Popen, timeout: float) -> dict | str:
    """The child's next result line, or "timeout" after ``timeout`` seconds, or "eof" when it died."""
    deadline = time.monotonic() + timeout
    buf = b""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return "timeout"
        ready, _, _ = select.select([proc.stdout], [], [], left)
        if not ready:
            return "timeout"
        chunk = os.read(proc.stdout.fileno(), 1)
        if not chunk:
            return "eof"
        buf += chunk
        if buf.endswith(b"\n"):
            return json.loads(buf)


def _stop(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        proc.kill()
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        err = b""
    return (err or b"").decode("utf-8", "replace")[-400:]


def run_target(target: Target, inputs: list[tuple[int, Path]], timeout: float = 10.0,
               budget: int = MEMORY_BUDGET, startup: float = 120.0) -> list[Result]:
    """Run ``inputs`` through one target's reader in child processes; one Result each."""
    results: list[Result] = []
    paths = dict(inputs)
    pending = list(inputs)
    while pending:
        proc = _spawn(target, pending, budget)
        ready = _line(proc, startup)
        if not isinstance(ready, dict) or not ready.get("ready"):
            err = _stop(proc)
            raise RuntimeError(f"{target.id}: the fuzz child did not start: {err}")
        while pending:
            index = pending[0][0]
            line = _line(proc, timeout)
            if not isinstance(line, dict) or line.get("i") != index:
                err = _stop(proc)
                if line == "timeout":
                    outcome, detail = "hang", f"no answer in {timeout:g} s"
                elif proc.returncode == -9 or "MemoryError" in err or "bad_alloc" in err:
                    outcome, detail = "memory", err.strip().splitlines()[-1] if err.strip() else "killed"
                else:
                    outcome, detail = "crash", f"exit {proc.returncode}: {err.strip()[-200:]}"
                results.append(Result(target.id, index, outcome, detail, paths[index]))
                pending.pop(0)
                break
            results.append(Result(target.id, index, line["outcome"], line["detail"], paths[index],
                                  line.get("s", 0.0), line.get("peak_mb", 0.0)))
            pending.pop(0)
        else:
            _stop(proc)
    return results


def save_failure(result: Result, folder: Path = REGRESSIONS) -> Path:
    """Keep a failing input as a regression file: ``regressions/<kind>-<format>/<outcome>-<n><suffix>``."""
    dest = folder / result.target.replace(":", "-")
    dest.mkdir(parents=True, exist_ok=True)
    n = len(list(dest.iterdir()))
    out = dest / f"{result.outcome}-{n}{result.path.suffix}"
    shutil.copyfile(result.path, out)
    return out


def regression_inputs(target: Target, work: Path) -> list[tuple[int, Path]]:
    """The committed regression files of ``target``, placed as its reader expects them."""
    folder = REGRESSIONS / target.id.replace(":", "-")
    if not folder.is_dir():
        return []
    _layout(target, work)
    files = sorted(p for p in folder.iterdir() if p.is_file())
    return [(i, _place(target, work, 10_000 + i, p.read_bytes(), p)) for i, p in enumerate(files)]


def summary(results: list[Result]) -> dict[str, Counter]:
    out: dict[str, Counter] = {}
    for r in results:
        out.setdefault(r.target, Counter())[r.outcome] += 1
    return out


def table(results: list[Result]) -> str:
    """A Markdown table: inputs and outcomes per reader, slowest input and worst peak memory."""
    rows = ["| reader | inputs | " + " | ".join(OUTCOMES) + " | slowest input (s) | peak memory (MB) |",
            "| --- | ---: | " + " | ".join("---:" for _ in OUTCOMES) + " | ---: | ---: |"]
    for target, counts in sorted(summary(results).items()):
        mine = [r for r in results if r.target == target]
        rows.append(f"| {target} | {sum(counts.values())} | " + " | ".join(str(counts[o]) for o in OUTCOMES)
                    + f" | {max(r.seconds for r in mine):.2f} | {max(r.peak_mb for r in mine):.0f} |")
    return "\n".join(rows)
