"""Where the eager (and torch.compile'd) fog term spends its time, stage by stage.

The benchmark's case (bench_kernel.make_case: 1280x720, 8 lights x 4 looks, 8
steps), with the stages of ``relight._shade_fog`` timed one by one in CPU
seconds (one thread): the per-tile culling, gathering each tile's rays into
the beam's frame, the cone interval, compacting the rays that cross the
beam, the march, scattering back, and the index_add into the image. Run
with ``TORCH_LOGS=recompiles,graph_breaks`` to see what torch.compile does.

    python bench/profile_fog.py [--compiled]
"""

from __future__ import annotations

import argparse
import collections
import importlib
import os
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_kernel import make_case, to_torch  # noqa: E402
from showrender.kernel import fog as F  # noqa: E402

R = importlib.import_module("showrender.kernel.relight")  # the module (the package exports the function)

spent: dict[str, float] = collections.defaultdict(float)


class stage:
    def __init__(self, name):
        self.name = name

    def __enter__(self):
        self.start = time.process_time()

    def __exit__(self, *exc):
        spent[self.name] += time.process_time() - self.start


def shade_fog(scene, flat, fog, look, light, tile, lights, steps, march):
    """relight._shade_fog (unshadowed), its stages timed."""
    with stage("1 gather the tiles' rays into the beam frame"):
        nl = look * lights + light
        frame = flat["frame"][nl]
        view = scene.view_dirs[tile]
        t_max = scene.t_max[tile]
        origin = scene.camera_pos - scene.light_pos[light]
        c0 = (origin * origin).sum(-1)[:, None]
        b = (view * origin[:, None]).sum(-1)
        origin_frame = torch.einsum("ac,akc->ak", origin, frame)[:, None, :]
        dir_frame = torch.einsum("asc,akc->ask", view, frame)
        half, cos_h, tan_h, isw = (flat[k][nl][:, None] for k in ("half", "cos", "tan", "isw"))
    with stage("2 cone interval (every ray of the tiles)"):
        ta, tb = F.cone_interval(cos_h, origin_frame[..., 2], dir_frame[..., 2], c0, b, t_max)
    with stage("3 compact the rays that cross the beam"):
        item, pixel = (tb > ta).nonzero(as_tuple=True)
        out = torch.zeros((*ta.shape, 3))
        gobo = flat["gobo"][nl][item]
        args = (ta[item, pixel], tb[item, pixel], scene.jitter[tile[item], pixel, :steps],
                origin_frame[item, 0], dir_frame[item, pixel], b[item, pixel],
                half[item, 0], isw[item, 0], cos_h[item, 0], tan_h[item, 0],
                gobo, scene.gobos if bool((gobo > 0).any()) else None,
                fog.sigma_t[look[item]], fog.anisotropy[look[item]])
    with stage("4 march (march_fog)"):
        scattered = march(*args)
    with stage("5 scale and scatter to pixels"):
        scale = flat["rgb"][nl[item]] * (scene.pass_intensity[light[item]] * fog.sigma_s[look[item]])[:, None]
        out[item, pixel] = scattered * scale
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--compiled", action="store_true", help="march through torch.compile (relight.compiled_march)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    scene, beams = make_case(1280, 720, 8, 4, 8)
    st, bp, fog = to_torch(scene, beams, torch.device("cpu"), 1280, 720)
    march = R.compiled_march() if args.compiled else F.march_fog
    flat = R._flat_beams(bp)
    chunk = max(1, R._FOG_CHUNK // (256 * 8))
    with torch.inference_mode():
        for _ in range(2):  # the first run warms up (and compiles)
            spent.clear()
            begin = time.process_time()
            with stage("0 per-tile culling (fog_items)"):
                parts = R._by_gobo(R.fog_items(st, bp), bp)
            out = torch.zeros((4 * st.hit.shape[0], 256, 3))
            rays = marched = 0
            for items in parts:
                for s in range(0, items.shape[0], chunk):
                    look, light, tile = items[s:s + chunk].unbind(1)
                    value = shade_fog(st, flat, fog, look, light, tile, 8, 8, march)
                    with stage("6 index_add into the image"):
                        out.index_add_(0, look * st.hit.shape[0] + tile, value)
            total = time.process_time() - begin
        items = sum(p.shape[0] for p in parts)
    print(f"# {'torch.compile march' if args.compiled else 'eager'}: fog term of 32 light-frames, "
          f"{total:.3f} CPU s ({32 / total:.1f} light-frames per CPU second), {items} items, "
          f"load average {os.getloadavg()[0]:.1f}")
    for name in sorted(spent):
        print(f"{name:<48} {spent[name]:7.3f} s {spent[name] / total:6.1%}")


if __name__ == "__main__":
    main()
