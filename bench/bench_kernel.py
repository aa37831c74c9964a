"""Light-frames per second of the relighting kernel against a naive numpy version.

A light-frame is one fixture's contribution to one frame. Everything is
measured in one run on the same synthetic 1280x720 venue (a floor under a
row of overhead spots with gobos), so the ratios hold on a shared, noisy
machine even when the absolute figures move. Each row gives the wall-clock
rate, the CPU seconds of that run (all threads; less affected by other
jobs than the wall clock) and the load average when it was measured. The
fog rows time the whole relight with fog (its surface term included).

    python bench/bench_kernel.py [--width 1280 --height 720 --lights 8 --looks 4 --steps 8 --device cpu]
                                 [--threads 2] [--before DIR]

``--malloc render`` (the default) sets the C library's memory thresholds as every render
process does (``show_render.keep_freed_memory``: freed blocks up to 512 MB are reused, not
mapped and page-faulted afresh); ``--malloc glibc`` leaves glibc's own tuning, whose 32 MB
ceiling maps each 44 MB output anew.

``--before DIR``: also time another checkout's kernel (for example main's,
``git worktree add --detach DIR main``) on the same case in this run, in a
subprocess with ``PYTHONPATH=DIR``.

    python bench/bench_kernel.py --fused-only [--threads 1]   # the surface rows and the fused fog rows only
    python bench/bench_kernel.py --fog-shadows [--compiled | --fused-only]   # the fog term with and without maps
    python bench/bench_kernel.py --surface [--threads 1]      # the surface term alone: eager, fused, naive

The surface rows time ``relight`` without fog: "eager" with the fused surface kernel
turned off (``SHOWRENDER_NO_FUSED_SURFACE=1``), "fused C++" as it runs by default on a CPU.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from showrender.kernel.beam import beam_frame  # noqa: E402
from showrender.kernel.relight import BeamParams, FogParams, make_scene, relight  # noqa: E402

try:  # this checkout's additions; absent in an older one timed with --before
    from showrender.kernel.fused_fog import fused_fog_problem  # noqa: E402
    from showrender.kernel.relight import with_fog_samples  # noqa: E402
except ImportError:  # pragma: no cover
    fused_fog_problem = with_fog_samples = None
try:  # the fused surface kernel (issue 17); absent in an older checkout
    from showrender.kernel.fused_surface import fused_surface_problem  # noqa: E402
except ImportError:  # pragma: no cover
    fused_surface_problem = None
from synthetic import floor_hits, floor_radiance  # noqa: E402


def make_case(width, height, lights, looks, steps, seed=0):
    camera = {"position": [0.0, -9.0, 4.0], "look_at": [0.0, 1.0, 0.5], "up": [0, 0, 1],
              "fov_deg": 60.0, "fov_axis": "x", "width": width, "height": height}
    points, hit = floor_hits(camera)
    rng = np.random.default_rng(seed)
    light_pos = np.stack([np.linspace(-4, 4, lights), np.full(lights, 2.0), np.full(lights, 6.0)], axis=1)
    passes = np.stack([floor_radiance(points, hit, p, 1000.0, 0.5) for p in light_pos]).astype(np.float16)
    c = (np.arange(256) + 0.5) / 256 - 0.5
    rings = (np.sin(np.hypot(c[None], c[:, None]) * 60) > 0).astype(np.float32)
    gobos = np.stack([np.ones((256, 256)), rings])[..., None].astype(np.float32)  # grey, as metal gobos are
    cam = np.array(camera["position"])
    rel = points - cam
    dist = np.linalg.norm(rel, axis=-1)
    pixels = width * height
    scene = dict(
        points=points.reshape(pixels, 3).astype(np.float32), hit=hit.reshape(pixels),
        passes=passes.reshape(lights, pixels, 3), light_pos=light_pos.astype(np.float32),
        view=(rel / np.maximum(dist, 1e-9)[..., None]).reshape(pixels, 3).astype(np.float32),
        t_max=np.where(hit, dist, 60.0).reshape(pixels).astype(np.float32), cam=cam.astype(np.float32),
        gobos=gobos, jitter=rng.random((pixels, steps), dtype=np.float32),
    )
    aims = np.stack([rng.uniform(-3, 3, (looks, lights)), rng.uniform(0, 4, (looks, lights)),
                     np.zeros((looks, lights))], axis=-1)
    beams = dict(
        axis=aims - light_pos[None], half=np.radians(rng.uniform(10, 20, (looks, lights))),
        soft=rng.uniform(0.1, 0.5, (looks, lights)), rot=rng.uniform(0, 360, (looks, lights)),
        gobo=rng.integers(0, 2, (looks, lights)), rgb=rng.uniform(0.2, 1.0, (looks, lights, 3)),
    )
    return scene, beams


def to_torch(scene, beams, device, width, height):
    t = lambda a, dt=torch.float32: torch.as_tensor(a, dtype=dt, device=device)  # noqa: E731
    right, up, fwd = beam_frame(torch.as_tensor(beams["axis"]), None, torch.as_tensor(beams["rot"]))
    half = torch.as_tensor(beams["half"])
    img = lambda a, c: t(a).reshape(height, width, c) if c else t(a).reshape(height, width)  # noqa: E731
    lights = len(scene["light_pos"])
    st = make_scene(img(scene["points"], 3), img(scene["hit"], 0),
                    t(scene["passes"], torch.float16).reshape(lights, height, width, 3), t(scene["light_pos"]),
                    t(np.full(lights, 1000.0)), t(scene["cam"]), img(scene["view"], 3), img(scene["t_max"], 0),
                    t(scene["gobos"]), img(scene["jitter"], scene["jitter"].shape[1]))
    bp = BeamParams(t(beams["rgb"]), t(torch.stack([right, up, fwd], 2)), t(half), t(torch.cos(half)),
                    t(torch.tan(half)), t(1 / (torch.as_tensor(beams["soft"]) * half)),
                    torch.as_tensor(beams["gobo"], dtype=torch.long, device=device))
    n = beams["rgb"].shape[0]
    fog = FogParams(t(np.full(n, 0.05)), t(np.full(n, 0.045)), t(np.full(n, 0.3)))
    return st, bp, fog


def naive_numpy(scene, beams, look, fog, steps):
    """One light at a time, whole-frame numpy arrays: the straightforward port of the maths."""
    out = np.zeros_like(scene["points"])
    p, cam, view, t_max = scene["points"], scene["cam"], scene["view"], scene["t_max"]
    gobos = scene["gobos"]
    size = gobos.shape[1]
    for l, lp in enumerate(scene["light_pos"]):
        axis = beams["axis"][look, l] / np.linalg.norm(beams["axis"][look, l])
        up0 = np.cross(np.cross(axis, [0, 0, 1]), axis)
        up0 /= np.linalg.norm(up0)
        right0 = np.cross(axis, up0)
        a = math.radians(beams["rot"][look, l])
        right = math.cos(a) * right0 + math.sin(a) * up0
        up = math.cos(a) * up0 - math.sin(a) * right0
        half, soft = beams["half"][look, l], beams["soft"][look, l]
        g = beams["gobo"][look, l]

        def shade(w):
            r = np.linalg.norm(w, axis=-1)
            z = w @ axis
            theta = np.arccos(np.clip(z / r, -1, 1))
            mask = np.clip((half - theta) / (soft * half), 0, 1)
            if g == 0:  # open beam: no lookup, as the kernel does
                return mask[:, None], r
            zt = np.maximum(z, 1e-12) * math.tan(half)
            u = np.clip(0.5 + 0.5 * (w @ right) / zt, 0, 1) * size - 0.5
            v = np.clip(0.5 - 0.5 * (w @ up) / zt, 0, 1) * size - 0.5
            x0 = np.clip(np.floor(u).astype(int), 0, size - 1)
            y0 = np.clip(np.floor(v).astype(int), 0, size - 1)
            x1, y1 = np.minimum(x0 + 1, size - 1), np.minimum(y0 + 1, size - 1)
            fx, fy = (u - np.floor(u))[:, None], (v - np.floor(v))[:, None]
            img = gobos[g]
            tex = (img[y0, x0] * (1 - fx) + img[y0, x1] * fx) * (1 - fy) + (img[y1, x0] * (1 - fx) + img[y1, x1] * fx) * fy
            return mask[:, None] * tex, r

        w = p - lp
        weight, r = shade(w)
        atten = np.exp(-fog[0] * (r + t_max))[:, None] if fog else 1.0
        out += scene["passes"][l].astype(np.float32) * weight * atten * beams["rgb"][look, l]
        if fog:
            acc = np.zeros_like(out)
            for k in range(steps):
                t = (k + scene["jitter"][:, k]) / steps * t_max
                x = cam + t[:, None] * view
                wk = x - lp
                wgt, rk = shade(wk)
                phase_cos = -(wk * view).sum(-1) / rk
                gg = fog[2]
                phase = (1 - gg * gg) / (4 * math.pi * (1 + gg * gg - 2 * gg * phase_cos) ** 1.5)
                acc += wgt * (phase * np.exp(-fog[0] * (rk + t)) / rk**2 * t_max / steps)[:, None]
            out += acc * fog[1] * 1000.0 * beams["rgb"][look, l]
    return out


def timed(fn, repeat):
    """Best of ``repeat`` runs after a warm-up: (wall seconds, CPU seconds of that run, load average)."""
    fn()  # warm-up (and compilation)
    best = (math.inf, math.inf)
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        fn()
        if torch.cuda.is_available():
            torch.cuda.synchronize()
        best = min(best, (time.perf_counter() - start, time.process_time() - cpu))
    return best[0], best[1], os.getloadavg()[0]


def kernel_rows(args, dev, light_frames, with_new=True):
    """{(path, term): (light-frames/s, CPU s per run, load)} for the kernel's paths."""
    scene, beams = make_case(args.width, args.height, args.lights, args.looks, args.steps)
    st, bp, fog = to_torch(scene, beams, dev, args.width, args.height)
    rows = {}

    def row(key, fn):
        wall, cpu, load = timed(fn, args.repeat)
        rows[key] = (light_frames / wall, cpu, load)

    fused_only = getattr(args, "fused_only", False)
    with torch.inference_mode():
        rows.update(surface_rows(st, bp, args, dev, light_frames))
        if not fused_only:
            row(("eager", "fog"), lambda: relight(st, bp, fog, steps=args.steps))
            os.environ["SHOWRENDER_NO_FUSED_FOG"] = "1"  # the torch.compile'd march alone
            try:
                row(("torch.compile march", "fog"), lambda: relight(st, bp, fog, steps=args.steps, compiled=True))
            finally:
                del os.environ["SHOWRENDER_NO_FUSED_FOG"]
        if with_new and with_fog_samples is not None:
            fused = fused_fog_problem() is None and dev.type == "cpu"
            if fused:
                row(("fused C++", "fog"), lambda: relight(st, bp, fog, steps=args.steps, compiled=True))
            for step in (2, 4):
                small = with_fog_samples(st, step)
                if not fused_only:
                    row((f"eager, fog_scale 1/{step}", "fog"), lambda: relight(small, bp, fog, steps=args.steps))
                if fused:
                    row((f"fused, fog_scale 1/{step}", "fog"),
                        lambda: relight(small, bp, fog, steps=args.steps, compiled=True))
    return rows, scene, beams


class _EnvSet:
    """Set an environment variable for a block, restoring what was there."""

    def __init__(self, name):
        self.name = name

    def __enter__(self):
        self.saved = os.environ.get(self.name)
        os.environ[self.name] = "1"

    def __exit__(self, *exc):
        if self.saved is None:
            del os.environ[self.name]
        else:
            os.environ[self.name] = self.saved


def surface_rows(st, bp, args, dev, light_frames):
    """{(path, "surface"): (light-frames/s, CPU s per run, load)}: relight without fog through the
    torch code (the fused kernel turned off) and, where it builds, the fused C++ kernel (the default)."""
    rows = {}

    def row(key, fn):
        wall, cpu, load = timed(fn, args.repeat)
        rows[key] = (light_frames / wall, cpu, load)

    with _EnvSet("SHOWRENDER_NO_FUSED_SURFACE"):
        row(("eager", "surface"), lambda: relight(st, bp, None, steps=args.steps))
    if fused_surface_problem is not None and dev.type == "cpu" and fused_surface_problem() is None:
        row(("fused C++", "surface"), lambda: relight(st, bp, None, steps=args.steps))
    return rows


def surface_only_rows(args, dev, light_frames, with_new=True):
    """``--surface``: the surface rows alone, as ``kernel_rows`` returns them (with the case)."""
    scene, beams = make_case(args.width, args.height, args.lights, args.looks, args.steps)
    st, bp, _ = to_torch(scene, beams, dev, args.width, args.height)
    with torch.inference_mode():
        return surface_rows(st, bp, args, dev, light_frames), scene, beams


def fog_shadow_cost(args) -> None:
    """The fog term with and without distance maps (issue 14), one thread, in one run.

    Every light gets a 2048x1024 map (float16, as venues load them) of the floor and a
    truss (a 10 m x 0.4 m box 1.5 m under the lights), so many fog samples are shadowed.
    The fog term is the fog render minus the surface-only render, wall and CPU seconds, each row
    the best of ``--repeat`` rounds that run every row in turn. ``--fused-only``: only the fused
    kernel's rows (a short run, for more rounds).
    """
    from synthetic import box_distance_map

    torch.set_num_threads(1)  # a ratio: one thread, so the other jobs' load moves both alike
    scene, beams = make_case(args.width, args.height, args.lights, args.looks, args.steps)
    dev = torch.device(args.device)
    st, bp, fog = to_torch(scene, beams, dev, args.width, args.height)
    start = time.perf_counter()
    storage = torch.float32 if args.shadow_float32 else torch.float16
    maps = [torch.from_numpy(box_distance_map(p, [-5.0, 1.8, 4.4], [5.0, 2.2, 4.6], args.shadow_rows)).to(storage)
            for p in scene["light_pos"]]
    made = time.perf_counter() - start
    print(f"# {len(maps)} maps {2 * args.shadow_rows}x{args.shadow_rows} made in {made:.1f} s")
    # the same scene as to_torch's, with the maps
    t = lambda a, dt=torch.float32: torch.as_tensor(a, dtype=dt, device=dev)  # noqa: E731
    img = lambda a, c: t(a).reshape(args.height, args.width, *((c,) if c else ()))  # noqa: E731
    shadowed = make_scene(img(scene["points"], 3), img(scene["hit"], 0),
                          t(scene["passes"], torch.float16).reshape(args.lights, args.height, args.width, 3),
                          t(scene["light_pos"]), t(np.full(args.lights, 1000.0)), t(scene["cam"]),
                          img(scene["view"], 3), img(scene["t_max"], 0), t(scene["gobos"]),
                          img(scene["jitter"], scene["jitter"].shape[1]), shadow_maps=[m.to(dev) for m in maps])
    light_frames = args.lights * args.looks

    def interleaved(fns: dict) -> dict:
        """Best of ``--repeat`` rounds, each running every row once in turn (after a warm-up of each):
        so every row sees the same moments of the machine's load and speed, which drift by more
        than the difference measured between rows run one after the other."""
        for name, fn in fns.items():
            c0 = time.process_time()
            fn()  # warm-up (and the first use's bound tables and ray runs)
            first[name] = time.process_time() - c0
        found = {name: (math.inf, math.inf) for name in fns}
        for _ in range(args.repeat):
            for name, fn in fns.items():
                w0, c0 = time.perf_counter(), time.process_time()
                fn()
                if torch.cuda.is_available():
                    torch.cuda.synchronize()
                wall, cpu = time.perf_counter() - w0, time.process_time() - c0
                found[name] = (min(found[name][0], wall), min(found[name][1], cpu))
        return found

    first = {}  # CPU seconds of each row's first run
    with torch.inference_mode():
        fns = {"surface": lambda: relight(st, bp, None, steps=args.steps)}
        if not args.fused_only:  # the eager torch march (the reference), some seconds a row
            fns["without maps"] = lambda: relight(st, bp, fog, steps=args.steps)
            fns["with maps"] = lambda: relight(shadowed, bp, fog, steps=args.steps)
        if args.compiled or args.fused_only:  # the march through the fused C++ kernel, as a show render of 500+ images runs it
            fns["without maps, compiled"] = lambda: relight(st, bp, fog, steps=args.steps, compiled=True)
            fns["with maps, compiled"] = lambda: relight(shadowed, bp, fog, steps=args.steps, compiled=True)
        rows = interleaved(fns)
        surface = rows.pop("surface")
        a = relight(st, bp, fog, steps=args.steps, compiled=args.fused_only)
        b = relight(shadowed, bp, fog, steps=args.steps, compiled=args.fused_only)
    print(f"# {args.width}x{args.height}, {args.lights} lights x {args.looks} looks, fog {args.steps} steps, "
          f"1 thread, torch {torch.__version__}; the maps take {100 * (1 - float(b.sum() / a.sum())):.1f} % "
          f"of the light away; load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'fog term':<26} {'wall s':>8} {'cpu s':>8} {'light-frames/s':>15}")
    for name, total in rows.items():
        wall, cpu = total[0] - surface[0], total[1] - surface[1]
        print(f"{name:<26} {wall:8.3f} {cpu:8.3f} {light_frames / wall:15.2f}")
    for suffix in ("", ", compiled"):
        if f"with maps{suffix}" in rows:
            mapped, plain = rows[f"with maps{suffix}"], rows[f"without maps{suffix}"]
            ratio_wall = (mapped[0] - surface[0]) / (plain[0] - surface[0])
            ratio_cpu = (mapped[1] - surface[1]) / (plain[1] - surface[1])
            print(f"with / without maps{suffix}: {ratio_wall:.2f}x wall, {ratio_cpu:.2f}x cpu (target <= 1.3x)")
    if "with maps, compiled" in first:  # once per fixture position and camera: tables and ray runs
        made = first["with maps, compiled"] - rows["with maps, compiled"][1]
        print(f"first frame with maps, compiled: {made:.1f} CPU s more (bound tables and ray runs of "
              f"{args.lights} lights, {made / args.lights:.2f} s a light)")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=720)
    ap.add_argument("--lights", type=int, default=8)
    ap.add_argument("--looks", type=int, default=4)
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2, help="torch threads (the fused kernel uses as many)")
    ap.add_argument("--skip-naive", action="store_true")
    ap.add_argument("--fused-only", action="store_true",
                    help="only the eager surface and the fused fog rows (a short run; implies --skip-naive; "
                         "with --fog-shadows: only the fused kernel's rows)")
    ap.add_argument("--malloc", choices=("render", "glibc"), default="render",
                    help="render: keep freed blocks for reuse as every render process does "
                         "(show_render.keep_freed_memory); glibc: the C library's own tuning")
    ap.add_argument("--before", type=Path, help="another checkout whose kernel to time in this run")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # the --before subprocess
    ap.add_argument("--fog-shadows", action="store_true",
                    help="only the fog term with and without distance maps (issue 14)")
    ap.add_argument("--shadow-rows", type=int, default=1024, help="distance map height (width = 2x)")
    ap.add_argument("--shadow-float32", action="store_true", help="maps stored as float32 (default float16)")
    ap.add_argument("--compiled", action="store_true", help="with --fog-shadows: the compiled march too")
    ap.add_argument("--surface", action="store_true",
                    help="only the surface rows (eager, fused C++) and the naive surface (issue 17)")
    args = ap.parse_args()
    malloc = "glibc's own tuning"
    if args.malloc == "render":
        try:  # as every render process runs (show_render.keep_freed_memory, since 012df91)
            from showrender.pipeline.show_render import keep_freed_memory
        except ImportError:  # pragma: no cover - an older checkout timed with --before
            keep_freed_memory = None
        if keep_freed_memory is not None and keep_freed_memory():
            malloc = "freed blocks kept as a render process keeps them"
    if args.fog_shadows:
        fog_shadow_cost(args)
        return
    torch.set_num_threads(args.threads)
    dev = torch.device(args.device)
    light_frames = args.lights * args.looks
    rows_of = surface_only_rows if args.surface else kernel_rows
    if args.json:  # run by --before in another checkout: its kernel's rows only
        rows, _, _ = rows_of(args, dev, light_frames, with_new=False)
        print(json.dumps([[list(k), list(v)] for k, v in rows.items()]))
        return
    print(f"# {args.width}x{args.height}, {args.lights} lights x {args.looks} looks, fog {args.steps} steps, "
          f"device {args.device}, torch {torch.__version__}, {torch.get_num_threads()} threads, "
          f"{os.cpu_count()} CPUs, {platform.processor() or platform.machine()}; fused kernel: "
          f"{(fused_fog_problem() or 'built') if fused_fog_problem else 'absent'}; fused surface: "
          f"{(fused_surface_problem() or 'built') if fused_surface_problem else 'absent'}; malloc: {malloc}")
    rows = {}
    if args.before is not None:
        argv = [sys.executable, str(args.before / "bench" / "bench_kernel.py"), "--json", "--skip-naive",
                *(["--surface"] if args.surface else []), f"--malloc={args.malloc}",
                *(f"--{k}={getattr(args, k)}" for k in ("width", "height", "lights", "looks", "steps", "device",
                                                        "repeat", "threads"))]
        # main's bench has no --json/--threads: this file's own functions run on the other checkout's kernel
        code = (f"import sys; sys.argv = {argv[1:]!r}; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
                "import bench_kernel; bench_kernel.main()")
        env = dict(os.environ, PYTHONPATH=str(args.before))
        # cwd: `python -c` puts the working directory ahead of PYTHONPATH, so run from the
        # repository root the other checkout's showrender would be shadowed by this one's
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                             cwd=str(args.before))
        for key, value in json.loads(out.stdout.strip().splitlines()[-1]):
            rows[(f"before: {key[0]}", key[1])] = tuple(value)
    new_rows, scene, beams = rows_of(args, dev, light_frames)
    rows.update(new_rows)
    if not (args.skip_naive or args.fused_only):
        for term, f in (("surface", None), ("fog", (0.05, 0.045, 0.3)))[: 1 if args.surface else 2]:
            start, cpu = time.perf_counter(), time.process_time()
            naive_numpy(scene, beams, 0, f, args.steps)
            rows[("naive numpy", term)] = (args.lights / (time.perf_counter() - start),
                                           time.process_time() - cpu, os.getloadavg()[0])
    print(f"{'implementation':<28} {'term':<8} {'light-frames/s':>15} {'x naive':>8} {'CPU s/run':>10} {'load':>6}")
    for (name, term), (lfps, cpu, load) in rows.items():
        naive = rows.get(("naive numpy", term))
        ratio = f"{lfps / naive[0]:8.1f}" if naive else "       -"
        print(f"{name:<28} {term:<8} {lfps:15.2f} {ratio} {cpu:10.3f} {load:6.2f}")
    # the fog term alone: each fog row less the surface row of the path relight takes by default
    surface_key = ("fused C++", "surface") if ("fused C++", "surface") in rows else ("eager", "surface")
    surface = rows.get(surface_key)
    if surface is not None:
        print(f"# the fog term alone (a fog row less the {surface_key[0]} surface row): light-frames/s, CPU s per run")
        for (name, term), (lfps, cpu, _) in rows.items():
            if term == "fog" and not name.startswith(("naive", "before")):
                fog_wall = light_frames / lfps - light_frames / surface[0]
                print(f"#   {name:<28} {light_frames / fog_wall:8.2f} {cpu - surface[1]:8.3f}")


if __name__ == "__main__":
    main()
