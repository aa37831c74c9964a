"""Time to check a synthetic show of two hours (``showrender check`` minus printing).

The project is written to a temporary folder: a 640x360 floor venue with
six fixture positions and three marks (tests/synthetic.py), and a cue list
of one cue a minute (3 s fades, spots re-aimed in black, a strobe chase
every tenth cue) in fog. The phases are timed in one run:

- playback: the cue list through the DMX pipeline to per-frame fixture
  states (``showrender.checks.show_input``);
- lux: analytic lux at every mark for every frame;
- images: the reduced render (a quarter of the width) and the clipping and
  flash tests over every frame;
- the rest (moves, DMX).

    python bench/bench_check.py [--minutes 120 --fps 30 --width 640 --height 360]
    python bench/bench_check.py --minutes 20 --no-images --recorded   # the same show as a recording

``--recorded`` plays the cue list to a ``.showrec`` at 44 Hz (``showrender show
play``) and checks the show file pointed at it with ``timeline:`` (the desk's
recording of the same show); ``--no-images`` skips the image checks, as
``showrender check --no-images`` does. CPU seconds (``time.process_time``) are
printed beside the wall seconds: the machine is shared.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from synthetic import make_floor_venue  # noqa: E402

LIGHTS = [("S1", (-3.0, 1.0, 6.0)), ("S2", (-1.0, 1.0, 6.0)), ("S3", (1.0, 1.0, 6.0)), ("S4", (3.0, 1.0, 6.0)),
          ("F1", (-2.0, -4.0, 5.0)), ("F2", (2.0, -4.0, 5.0))]
MARKS = {"SL": (-2.0, 0.5, 0.0), "C": (0.0, 0.0, 0.0), "SR": (2.0, 0.5, 0.0)}


def write_project(root: Path, minutes: float, fps: int, width: int, height: int,
                  strobe_cues: tuple[int, ...] | None = None) -> Path:
    """The benchmark's project under ``root``; ``strobe_cues``: the 0-based cues with spot1
    strobing (default every tenth from the sixth)."""
    import json

    venue = make_floor_venue(root / "venues" / "floor", width=width, height=height, lights=LIGHTS,
                             camera={"position": [0.0, -9.0, 4.0], "look_at": [0.0, 1.0, 0.5], "up": [0, 0, 1],
                                     "fov_deg": 60.0, "fov_axis": "x", "width": width, "height": height})
    doc = json.loads((venue / "venue.json").read_text())
    doc["marks"] = [{"name": n, "position": list(p), "radius": 0.4, "height": 1.7} for n, p in MARKS.items()]
    (venue / "venue.json").write_text(json.dumps(doc))
    patch = []
    for i, (light, _) in enumerate(LIGHTS[:4]):
        patch.append(f"  - {{fixture: spot{i + 1}, profile: generic/moving-spot, mode: standard, universe: 1, "
                     f"address: {1 + 20 * i}, light: {light}}}")
    for i, (light, _) in enumerate(LIGHTS[4:]):
        patch.append(f"  - {{fixture: front{i + 1}, profile: generic/dimmer, universe: 2, address: {1 + i}, light: {light}}}")
    cues = []
    marks = list(MARKS)
    n = max(2, int(minutes))
    for k in range(n):
        levels = []
        for i in range(4):
            on = (k + i) % 3 != 0
            aim = marks[(k + i) % 3]
            levels.append(f"spot{i + 1}: {{intensity: {0.9 if on else 0}, aim: {aim}, zoom_deg: 20}}")
        levels += [f"front{i + 1}: {{intensity: {0.5 + 0.1 * ((k + i) % 4)}}}" for i in range(2)]
        if (k % 10 == 5) if strobe_cues is None else (k in strobe_cues):  # 3 Hz asked: 3.031 Hz played (DMX 81)
            levels[0] = levels[0].replace("zoom_deg: 20", "zoom_deg: 20, strobe_hz: 3")
        cues.append(f"  - {{cue: {k + 1}, fade: 3, hold: 57, levels: {{{', '.join(levels)}}}}}")
    show = root / "cues" / "show.yaml"
    show.parent.mkdir(parents=True)
    show.write_text(
        f"showrender: 1\nname: bench\nvenue: ../venues/floor\nfps: {fps}\nexposure_ev: -9\n"
        "fog: {density: 0.02, albedo: 0.9, anisotropy: 0.3}\npatch:\n" + "\n".join(patch) + "\n"
        "checks:\n  marks: [{mark: C, min_lux: 200, measure: horizontal}]\n"
        "cues:\n" + "\n".join(cues) + "\n")
    return show


def record_project(show: Path, rate: float = 44.0) -> Path:
    """The show's cue list played to ``show``'s folder as a ``.showrec`` at ``rate`` Hz, and a
    show file beside it that plays that recording instead of the cue list."""
    from click.testing import CliRunner

    from showrender.cli.main import cli

    rec = show.parent / "show.showrec"
    r = CliRunner().invoke(cli, ["show", "play", str(show), "-o", str(rec), "--rate", str(rate)])
    if r.exit_code != 0:
        raise SystemExit(r.output)
    text = show.read_text()
    recorded = show.parent / "recorded.yaml"
    recorded.write_text(text[:text.index("cues:\n  - ")] + "timeline: show.showrec\n")
    return recorded


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=120.0)
    ap.add_argument("--fps", type=int, default=30)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--no-images", action="store_true", help="skip the image checks (check --no-images)")
    ap.add_argument("--recorded", action="store_true", help="check the show as a 44 Hz .showrec recording")
    args = ap.parse_args()
    from showrender.checks.run import run_checks
    from showrender.checks.show_input import load_for_check

    with tempfile.TemporaryDirectory() as tmp:
        show = write_project(Path(tmp), args.minutes, args.fps, args.width, args.height)
        if args.recorded:
            show = record_project(show)
        t0, c0 = time.perf_counter(), time.process_time()
        loaded, prep, states, timeline, config = load_for_check(show)
        t_play, c_play = time.perf_counter() - t0, time.process_time() - c0
        t1, c1 = time.perf_counter(), time.process_time()
        report = run_checks(prep.venue, states, config, timeline=timeline, patch=loaded.patch,
                            models=prep.rig.models, check_gaps=args.recorded, images=not args.no_images)
        t_run, c_run = time.perf_counter() - t1, time.process_time() - c1
    s = report.summary()
    total = t_play + t_run
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, checks on {config.images.threads} torch thread(s), torch {torch.__version__}, "
          f"{platform.python_implementation()} {platform.python_version()}")
    images = (f"images at 1/{report.scan.factor} ({prep.venue.width // report.scan.factor}x"
              f"{prep.venue.height // report.scan.factor}), fog 4 steps" if report.scan else "no images")
    print(f"show: {s['frames']} frames at {args.fps} fps ({s['duration_s'] / 60:.1f} min), {s['cues']} cues"
          f"{' (recorded at 44 Hz)' if args.recorded else ''}, venue {args.width}x{args.height}, {images}")
    print(f"distinct fixture states: {len(states.states) - 1}; one-light renders: {s['rendered_frames']}")
    print("phase            seconds")
    print(f"playback/states  {t_play:8.1f}  (CPU {c_play:.1f} s)")
    for k, v in report.timings.items():
        print(f"{k:<16} {v:8.1f}")
    print(f"total            {total:8.1f}  (CPU {c_play + c_run:.1f} s; {s['duration_s'] / total:.0f}x faster than "
          f"real time); load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"problems: {s['by_kind']}")


if __name__ == "__main__":
    main()
