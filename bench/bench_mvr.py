"""MVR import at scale: a generated rig of trusses, fixtures, set and focus points, imported, baked, rendered.

    python bench/bench_mvr.py [--lines 5] [--per-line 24] [--resolution 960x540] [--out DIR] [--keep]
                              [--import-only] [--no-render]

The rig (written with pymvr, models as tiny 3DS and GLB boxes, the GDTFs from
../shared/data): ``--lines`` truss lines of four 3 m box-truss segments
(Symbol instances of one Symdef) in a nested group at 7 m, ``--per-line``
fixtures hung under each line (Robe BMFL, Martin MAC Viper AirFX and the
BlenderDMX LED par in turn, sequential DMX addresses, each moving head
focused on one of six focus points), a 12 x 8 m deck 1 m high, a cyclorama
and two risers. Prints counts, the import's wall and CPU seconds, the bake's
and one cue's render; docs/baking.md records a run.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import pymvr  # noqa: E402

from mvr_files import (  # noqa: E402
    BMFL, BMFL_MODE, PAR, box_3ds, box_glb, fixture, gdtf_bytes, geometries, matrix, uid, write_mvr,
)

VIPER = ("gdtf-more/Martin Professional@MAC Viper AirFX.gdtf", "Basic")
MARKS = {"DSL": (-4, 1.5), "DSC": (0, 1.5), "DSR": (4, 1.5), "USL": (-4, 5.5), "USC": (0, 5.5), "USR": (4, 5.5)}


def make_rig(path: Path, lines: int, per_line: int) -> Path:
    n = 1000
    segment = pymvr.Symdef(name="Box truss 3 m", uuid=uid(1), child_list=pymvr.SymdefChildList(
        geometry3d=[pymvr.Geometry3D(file_name="truss3m.3ds", matrix=pymvr.Matrix(0))]))
    trusses, fixtures, focus = [], [], []
    for name, (x, y) in MARKS.items():
        focus.append(pymvr.FocusPoint(name=name, uuid=uid(n), matrix=matrix(offset_mm=(x * 1000, y * 1000, 2200))))
        n += 1
    kinds = [("BMFL.gdtf", BMFL_MODE, True), ("Viper.gdtf", VIPER[1], True), ("par.gdtf", "Default", False)]
    address = 1
    for line in range(lines):
        y_mm = -3000 + line * (11000 / max(lines - 1, 1))
        symbols = [pymvr.Symbol(uuid=uid(n + s), symdef=uid(1), matrix=matrix(offset_mm=(-4500 + 3000 * s, 0, 0)))
                   for s in range(4)]
        n += 4
        trusses.append(pymvr.Truss(name=f"Truss {line + 1}", uuid=uid(n), matrix=matrix(offset_mm=(0, y_mm, 0)),
                                   geometries=pymvr.Geometries(symbol=symbols)))
        n += 1
        for i in range(per_line):
            gdtf, mode, moving = kinds[(line + i) % 3]
            width = {"BMFL.gdtf": 33, "Viper.gdtf": 20, "par.gdtf": 5}[gdtf]
            if (address - 1) % 512 + width > 512:  # a fixture never straddles two universes
                address = (address - 1) // 512 * 512 + 513
            x_mm = -5750 + i * (11500 / max(per_line - 1, 1))
            mark = list(MARKS)[(line * per_line + i) % len(MARKS)]
            fx = fixture(n, f"{gdtf.split('.')[0]} {line + 1}.{i + 1}", gdtf, mode, offset_mm=(x_mm, y_mm, 6800),
                         address=address, fixture_id=str(100 * (line + 1) + i + 1),
                         focus=uid(1000 + list(MARKS).index(mark)) if moving else None)
            n += 1
            address += width
            fixtures.append(fx)
    grid = pymvr.GroupObject(name="Grid", uuid=uid(n), matrix=matrix(offset_mm=(0, 0, 7000)),
                             child_list=pymvr.ChildList(trusses=trusses))
    n += 1
    set_objects = [
        pymvr.SceneObject(name="Deck", uuid=uid(n), matrix=matrix(offset_mm=(0, 4000, 500)),
                          geometries=geometries(("deck.3ds", pymvr.Matrix(0)))),
        pymvr.SceneObject(name="Cyc", uuid=uid(n + 1), matrix=matrix(offset_mm=(0, 9000, 3500)),
                          geometries=geometries(("cyc.glb", pymvr.Matrix(0)))),
        pymvr.SceneObject(name="Riser SL", uuid=uid(n + 2), matrix=matrix(offset_mm=(-3500, 6500, 1300)),
                          geometries=geometries(("riser.glb", pymvr.Matrix(0)))),
        pymvr.SceneObject(name="Riser SR", uuid=uid(n + 3), matrix=matrix(offset_mm=(3500, 6500, 1300)),
                          geometries=geometries(("riser.glb", pymvr.Matrix(0)))),
    ]
    files = {"BMFL.gdtf": gdtf_bytes(BMFL), "Viper.gdtf": gdtf_bytes(VIPER[0]), "par.gdtf": gdtf_bytes(PAR),
             "truss3m.3ds": box_3ds((3000, 300, 300), (170, 170, 180)),
             "deck.3ds": box_3ds((12000, 8000, 1000), (90, 70, 60)),
             "cyc.glb": box_glb((14, 0.2, 7), (0.6, 0.6, 0.65)), "riser.glb": box_glb((3, 2, 0.6), (0.2, 0.2, 0.25))}
    layer = lambda name, k, **kw: pymvr.Layer(name=name, uuid=uid(k), child_list=pymvr.ChildList(**kw))  # noqa: E731
    return write_mvr(path, [layer("Rigging", 90, group_objects=[grid]),
                            layer("Lights", 91, fixtures=fixtures, focus_points=focus),
                            layer("Set", 92, scene_objects=set_objects)], files, symdefs=[segment])


def add_look(show_path: Path) -> None:
    """A third cue for the picture: the moving heads at 40 % on their focus points in two colours, the pars amber."""
    import yaml

    show = yaml.safe_load(show_path.read_text())
    levels = {}
    for n, (fid, lit) in enumerate(show["cues"][1]["levels"].items()):
        if "aim" in lit:
            levels[fid] = {"intensity": 0.4, "aim": lit["aim"], "color": "#ff5a1e" if n % 2 else "#3c64ff"}
        else:
            levels[fid] = {"intensity": 0.25, "color": "#ffb040"}
    show["cues"].append({"cue": 3, "label": "Look", "fade": 0, "hold": 2, "levels": levels})
    show_path.write_text(yaml.safe_dump(show, sort_keys=False))


def timed(cmd: list[str]) -> tuple[float, float, str]:
    """Wall and CPU (user + sys of the child) seconds of a command, and its output."""
    before = os.times()
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = os.times()
    if done.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{done.stdout}\n{done.stderr}")
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    return wall, cpu, done.stdout + done.stderr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--lines", type=int, default=5)
    ap.add_argument("--per-line", type=int, default=24)
    ap.add_argument("--resolution", default="960x540")
    ap.add_argument("--out", type=Path, help="work folder (default: a temporary one)")
    ap.add_argument("--keep", action="store_true", help="keep the work folder")
    ap.add_argument("--no-render", action="store_true")
    ap.add_argument("--import-only", action="store_true", help="stop after the import (for large rigs)")
    args = ap.parse_args()
    work = args.out or Path(tempfile.mkdtemp(prefix="bench-mvr-"))
    work.mkdir(parents=True, exist_ok=True)
    rig = make_rig(work / "rig.mvr", args.lines, args.per_line)
    print(f"rig: {rig} ({rig.stat().st_size / 1e3:.0f} kB), load average {os.getloadavg()[0]:.1f}")
    sr = [sys.executable, "-c", "from showrender.cli.main import cli; cli()"]
    wall, cpu, _ = timed(sr + ["venue", "from-mvr", str(rig), "--info"])
    print(f"info: {wall:.2f} s wall, {cpu:.2f} s CPU")
    venue = work / "venue"
    shutil.rmtree(venue, ignore_errors=True)
    wall, cpu, text = timed(sr + ["venue", "from-mvr", str(rig), "--out", str(venue), "--resolution", args.resolution])
    print(text.strip().splitlines()[-3])
    print(f"import: {wall:.2f} s wall, {cpu:.2f} s CPU, load average {os.getloadavg()[0]:.1f}")
    if args.import_only:
        if not args.keep and args.out is None:
            shutil.rmtree(work, ignore_errors=True)
        return
    wall, cpu, text = timed(sr + ["bake", str(venue / "bake.yaml"), "-q"])
    print(text.strip().splitlines()[-1])
    print(f"bake: {wall:.1f} s wall, {cpu:.1f} s CPU, load average {os.getloadavg()[0]:.1f}")
    if not args.no_render:
        add_look(venue / "show.yaml")
        wall, cpu, text = timed(sr + ["render", str(venue / "show.yaml"), "--cues", "2-3",
                                      "--out", str(venue / "render")])
        print(f"render cues 2 and 3: {wall:.1f} s wall, {cpu:.1f} s CPU, load average {os.getloadavg()[0]:.1f}")
        for still in sorted((venue / "render" / "holds").glob("cue_*.png")):
            print("hold still:", still)
    if not args.keep and args.out is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
