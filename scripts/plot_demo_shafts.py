#!/usr/bin/env python3
"""Draw docs/demo-shafts.png: the demo's fog-gobo look with and without its distance maps.

The committed demo venue (960x540, 22 fixtures, a 1024x512 distance map each) renders
``looks/fog-gobo.json`` twice in one run: once as baked, once with every
``lights[].shadow`` dropped, so the haze is lit as if nothing stood in the beams. Top:
the two frames (the display transform at +2.5 EV, as docs/demo.png); bottom: the
stage from the drum riser down, where the backlights' shafts pass the performers and
the kit, and the light the maps take out of the haze (without minus with, luminance,
on its own scale). The figures printed are the fog's energy with and without maps.

    python scripts/plot_demo_shafts.py [--out docs/demo-shafts.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from showrender.pipeline.display import to_display  # noqa: E402
from showrender.pipeline.render import render_looks  # noqa: E402
from showrender.pipeline.venue import load_venue  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LUMA = np.array([0.2126, 0.7152, 0.0722])
CROP = (slice(270, 540), slice(240, 760))  # rows, columns of the 960x540 frame


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "demo-shafts.png")
    ap.add_argument("--exposure-ev", type=float, default=2.5)
    args = ap.parse_args()
    look = ROOT / "venues" / "demo" / "looks" / "fog-gobo.json"
    mapped = load_venue(ROOT / "venues" / "demo")
    plain = load_venue(ROOT / "venues" / "demo")  # its own scene cache: the maps are read when it is built
    plain.shadows = [None] * len(plain.shadows)
    frames = [render_looks(v, [look])[0] for v in (mapped, plain)]
    no_fog = [render_looks(v, [look], fog_steps=0)[0] for v in (mapped, plain)]
    fog = [f - s for f, s in zip(frames, no_fog)]
    energy = [float((f @ LUMA).sum()) for f in fog]
    print(f"fog energy: with maps {energy[0]:.1f}, without {energy[1]:.1f} "
          f"({100 * (1 - energy[0] / energy[1]):.1f} % taken out by the maps)")
    shown = [to_display(f, args.exposure_ev) for f in frames]
    taken = (frames[1] - frames[0]) @ LUMA
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.2), dpi=100)
    for ax, img, title in zip(axes[0], shown, ("with distance maps (as baked)", "without (lights[].shadow dropped)")):
        ax.imshow(img)
        ax.set_title(title)
    axes[1, 0].imshow(shown[0][CROP])
    axes[1, 0].set_title("with maps: the stage, rows 270-540")
    im = axes[1, 1].imshow(taken[CROP], cmap="magma", vmin=0)
    axes[1, 1].set_title("light the maps take out of the haze (luminance)")
    fig.colorbar(im, ax=axes[1, 1], fraction=0.03)
    for ax in axes.flat:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
