#!/usr/bin/env python3
"""Draw docs/fog-shadow-mapping.png: the lat-long distance-map layout and the fog's 2x2 filter.

Left: the distance map of a fixture 5 m above a stage floor, a 2 x 1 m box 1.5 m
below it and off to one side, in a 20 x 16 x 10 m hall (FORMATS.md ``lights[].shadow``: column i is
longitude phi = 2 pi (i + 0.5) / W - pi from +X toward +Y, row j latitude
theta = pi/2 - pi (j + 0.5) / H, top row first), with the world axes marked.
Right: the percentage-closer filter of one fog sample near the seam: the 2x2 texel
centres around its direction, the left and right edges wrapping.

    python scripts/plot_shadow_mapping.py [--out docs/fog-shadow-mapping.png]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from showrender.kernel.shadow import texel_directions  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LIGHT = np.array([0.0, 0.0, 5.0])
BOX_LO, BOX_HI = [1.5, 1.0, 3.3], [3.5, 2.0, 3.7]  # 2 x 1 m, 1.5 m below and off to +X +Y


def _box_distance(dirs, lo, hi):
    """Distance along unit ``dirs`` from LIGHT to the box lo..hi (slabs), inf on a miss."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (np.asarray(lo) - LIGHT) / dirs, (np.asarray(hi) - LIGHT) / dirs
    near = np.nanmax(np.minimum(a, b), axis=-1)
    far = np.nanmin(np.maximum(a, b), axis=-1)
    return np.where((far >= near) & (far > 0), np.maximum(near, 0), np.inf)


def hall_map(rows: int) -> np.ndarray:
    """(rows, 2 rows) metres: the hall's walls, floor and ceiling from inside, and the box."""
    dirs = texel_directions(rows, 2 * rows).numpy()
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dirs > 0, (np.array([10.0, 8.0, 10.0]) - LIGHT) / dirs,
                     (np.array([-10.0, -8.0, 0.0]) - LIGHT) / dirs)
    hall = np.nanmin(np.where(t > 0, t, np.inf), axis=-1)
    return np.minimum(hall, _box_distance(dirs, BOX_LO, BOX_HI))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "fog-shadow-mapping.png")
    args = ap.parse_args(argv)
    rows = 128
    depth = hall_map(rows)
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(12.5, 4.6), gridspec_kw={"width_ratios": [2.1, 1]})

    im = ax.imshow(depth, cmap="viridis", extent=(0, 2 * rows, rows, 0), vmin=0, vmax=12)
    fig.colorbar(im, ax=ax, shrink=0.8, label="distance to the first surface (m)")
    w = 2 * rows
    ticks = {0: "-X\n(phi = -pi)", w / 4: "-Y", w / 2: "+X\n(phi = 0)", 3 * w / 4: "+Y", w: "-X\n(phi = +pi)"}
    ax.set_xticks(list(ticks), list(ticks.values()))
    ax.set_yticks([0, rows / 2, rows], ["+Z (theta = pi/2)\nrow 0 = top", "horizon", "-Z (theta = -pi/2)"])
    ax.set_xlabel("column i: longitude phi = 2 pi (i + 0.5) / W - pi, from +X toward +Y")
    ax.set_title("distance map of a fixture 5 m above the floor of a hall", fontsize=9)
    box_dir = (np.add(BOX_LO, BOX_HI) / 2 - LIGHT)
    col = (math.atan2(box_dir[1], box_dir[0]) + math.pi) * w / (2 * math.pi)
    row = (math.pi / 2 - math.asin(box_dir[2] / np.linalg.norm(box_dir))) * rows / math.pi
    ax.annotate("a box 1.5 m below, off to +X +Y:\nbehind it the fog is dark", xy=(col, row),
                xytext=(w * 0.08, rows * 0.62), color="white", fontsize=8,
                arrowprops={"color": "white", "arrowstyle": "->"})
    ax.text(w * 0.02, rows * 0.95, "floor", color="white", fontsize=8)
    ax.text(w * 0.02, rows * 0.1, "ceiling", color="white", fontsize=8)

    # The 2x2 filter at the seam: 6 columns either side of phi = +-pi, 4 rows.
    cols = np.r_[w - 3: w, 0: 3]
    for k, c in enumerate(cols):
        for r in range(4):
            zoom.add_patch(plt.Rectangle((k, r), 1, 1, fill=False, lw=0.6, color="grey"))
            zoom.plot(k + 0.5, r + 0.5, ".", color="grey")
    zoom.axvline(3, color="k", lw=1.5, ls="--")
    zoom.text(3, -0.15, "W-1 | 0 (the seam)", fontsize=8, ha="center")
    sample = (2.85, 1.7)  # continuous (col, row) in the zoom's frame
    taps = [(2, 1), (3, 1), (2, 2), (3, 2)]
    for tx, ty in taps:
        zoom.plot(tx + 0.5, ty + 0.5, "o", ms=9, mfc="none", mec="tab:orange", mew=2)
    zoom.plot(*sample, "*", ms=12, color="tab:red")
    zoom.annotate("fog sample's direction", xy=sample, xytext=(0.2, 3.7), fontsize=8,
                  arrowprops={"arrowstyle": "->"})
    zoom.set_xlim(0, len(cols))
    zoom.set_ylim(4, -0.4)
    zoom.set_xticks(np.arange(len(cols)) + 0.5, [str(c) for c in cols], fontsize=7)
    zoom.set_yticks([0.5, 1.5, 2.5, 3.5], ["j", "j+1", "j+2", "j+3"], fontsize=7)
    zoom.set_title("2x2 percentage-closer filter (orange): each texel\n"
                   "compared, answers blended bilinearly; columns wrap", fontsize=9)
    zoom.set_aspect("equal")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
