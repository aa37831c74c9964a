"""The paper's caching: recompute only the fixtures whose beam changes between frames.

A fixture's contribution to the image is linear in its ``intensity x
colour`` (the kernel multiplies both the surface and the fog term by it),
so the cache keeps, per venue light, its *unit* contribution (rendered at
intensity 1, white) for its current beam geometry (direction, cone,
softness, gobo and its rotation, up), and the running sum

    image = sum_l rgb_l * unit_l

- a fixture whose geometry changes (a move, zoom, gobo change or spin) is
  re-rendered by the kernel alone (a one-light subset of the venue:
  ``venue.scene(..., light_index=[l])`` + ``beam_params`` + ``relight``),
  several frames of it in one batched call;
- a fixture whose intensity or colour alone changes costs one multiply-add
  of its cached contribution into the sum, no kernel call;
- an unchanged fixture costs nothing.

The sum is updated by differences and recomputed from the contributions
every ``resum_every`` frames (and whenever most fixtures change), so
rounding cannot drift. Each :class:`ContributionCache` starts cold: a
render chunk (a transition, or part of a long one) warms its own, so chunks
are independent and give the same pixels whichever order they run in.

Memory (P = width x height pixels, L venue lights, B = ``max_pending``):
``(L + B) x P x 3`` contributions in ``dtype`` plus the float32 sum,
whatever the show's length. At 1280x720: 11.1 MB per
contribution in float32, 5.5 MB in float16.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from showrender.kernel.relight import relight
from showrender.model.look import Fog, LightState, Look
from showrender.pipeline.looks import beam_params, fog_params, light_slots
from showrender.pipeline.venue import Venue

_UNIT_RGB = (1.0, 1.0, 1.0)


def geometry_key(state: LightState) -> tuple:
    """What the unit contribution depends on (everything but intensity and colour)."""
    return (state.aim, state.direction, state.field_angle_deg, state.softness, state.gobo,
            round(state.gobo_rotation_deg, 9), state.up, state.prism_facets, state.prism_spread_deg,
            round(state.prism_rotation_deg, 9))


def light_rgb(state: LightState) -> tuple[float, float, float]:
    return tuple(float(c) * float(state.intensity) for c in state.color)  # type: ignore[return-value]


def resolve_dtype(name: str, device: torch.device) -> torch.dtype:
    """``auto``: float16 on CUDA (half the memory, converted for free), float32 on
    CPU, where converting float16 back costs more than the arithmetic (measured:
    5 ms per 1280x720 contribution on a 2-core x86 CPU)."""
    if name == "float16":
        return torch.float16
    if name == "float32":
        return torch.float32
    return torch.float16 if device.type == "cuda" else torch.float32


class ContributionCache:
    """Per-fixture contributions and their running sum for consecutive frames of one chunk.

    Args:
        venue: the loaded venue.
        device: torch device.
        steps: fog ray-march steps.
        seed: fog jitter seed.
        fog: the chunk's fog (one for the chunk: a change of fog changes every contribution).
        dtype: storage of contributions.
        max_pending: most new contributions rendered ahead of assembling frames.
        resum_every: frames between exact recomputations of the sum.
        compiled: march the fog through the compiled path.
        fog_step: pixels between the fog's samples (1 / ``render.fog_scale``).
    """

    def __init__(self, venue: Venue, device: torch.device, steps: int = 8, seed: int = 0,
                 fog: Fog | None = None, dtype: torch.dtype = torch.float32,
                 max_pending: int = 16, resum_every: int = 64, compiled: bool = False, fog_step: int = 1):
        self.venue = venue
        self.fog_step = fog_step
        self.device = device
        self.steps = steps
        self.compiled = compiled
        self.seed = seed
        self.fog = fog
        self.dtype = dtype
        self.max_pending = max(1, max_pending)
        self.resum_every = max(1, resum_every)
        self.index = {lid: i for i, lid in enumerate(venue.light_ids)}
        self.pixels = venue.height * venue.width
        # contributions of every venue light, (3, L, P): one batched product re-sums them
        self.bank = torch.zeros((3, len(self.index), self.pixels), dtype=dtype, device=device)
        self.has_unit = [False] * len(self.index)
        self.keys: dict[int, tuple] = {}
        self.rgb: dict[int, tuple[float, float, float]] = {}
        self.sum = torch.zeros((3, self.pixels), dtype=torch.float32, device=device)
        self.frames = 0
        self.light_frames = 0     # contributions rendered by the kernel
        self.updates = 0          # multiply-adds of cached contributions into the sum

    @property
    def bytes_held(self) -> int:
        return self.bank.numel() * self.bank.element_size() + self.sum.numel() * 4

    def render(self, looks: list[Look]) -> list[np.ndarray]:
        """(H, W, 3) float32 linear radiance of each look, in order (consecutive frames)."""
        return list(self.iter_render(looks))

    def iter_render(self, looks: list[Look]):
        """The images of :meth:`render` one at a time, so a long chunk never holds them all."""
        start = 0
        while start < len(looks):
            stop, pending = self._window(looks, start)
            rendered = self._render_pending(pending)
            for look in looks[start:stop]:
                yield self._assemble(look, rendered)
            start = stop

    # -- steps -----------------------------------------------------------------------

    def _states(self, look: Look):
        for lid, state in look.lights.items():
            if lid not in self.index:
                raise KeyError(lid)
            yield self.index[lid], state

    def _window(self, looks: list[Look], start: int) -> tuple[int, dict[int, dict[tuple, LightState]]]:
        """Frames from ``start`` whose new geometries fit in ``max_pending``; those geometries."""
        pending: dict[int, dict[tuple, LightState]] = {}
        count = 0
        keys = dict(self.keys)
        stop = start
        for look in looks[start:]:
            new = []
            for l, state in self._states(look):
                if not any(light_rgb(state)):
                    continue
                k = geometry_key(state)
                if keys.get(l) != k and k not in pending.get(l, {}):
                    new.append((l, k, state))
            if new and count + len(new) > self.max_pending and stop > start:
                break
            for l, k, state in new:
                pending.setdefault(l, {})[k] = state
                keys[l] = k
            count += len(new)
            stop += 1
        return stop, pending

    def _render_pending(self, pending: dict[int, dict[tuple, LightState]]) -> dict[tuple[int, tuple], torch.Tensor]:
        """Unit contributions (3, P) of each pending (light, geometry), one kernel call per light."""
        rendered = {}
        for l in sorted(pending):
            lid = self.venue.light_ids[l]
            items = list(pending[l].items())
            for s in range(0, len(items), 16):
                part = items[s: s + 16]
                looks = [Look(name="unit", lights={lid: replace(st, intensity=1.0, color=_UNIT_RGB)}, fog=self.fog)
                         for _, st in part]
                slots = light_slots(self.venue, looks, [l])  # a prism: one beam per facet, summed
                beams, gobo_names = beam_params(self.venue, looks, slots, self.device)
                fog = fog_params(looks, self.device)
                scene = self.venue.scene(self.device, self.steps if fog is not None else 0, self.seed,
                                         [light for light, _ in slots], self.fog_step)
                if gobo_names:
                    scene.gobos = self.venue.gobo_stack(gobo_names, self.device)
                images = relight(scene, beams, fog, steps=self.steps, compiled=self.compiled)  # (N, H, W, 3)
                flat = images.reshape(len(part), self.pixels, 3).permute(0, 2, 1)
                for (k, _), img in zip(part, flat):
                    rendered[(l, k)] = img.to(self.dtype)
                self.light_frames += len(part)
        return rendered

    def _assemble(self, look: Look, rendered: dict[tuple[int, tuple], torch.Tensor]) -> np.ndarray:
        now: dict[int, tuple[tuple, tuple[float, float, float]]] = {}
        for l, state in self._states(look):
            now[l] = (geometry_key(state), light_rgb(state))
        changes: list[tuple[int, tuple[float, float, float]]] = []  # (light, rgb delta), applied in order
        for l in sorted(set(now) | set(self.rgb)):
            key, rgb = now.get(l, (self.keys.get(l), (0.0, 0.0, 0.0)))
            old = self.rgb.get(l, (0.0, 0.0, 0.0))
            if any(rgb) and self.keys.get(l) != key:
                if any(old):  # take the old beam out before its slot is overwritten
                    self._axpy(l, tuple(-c for c in old))
                self.keys[l] = key
                self.bank[:, l].copy_(rendered[(l, key)])
                self.has_unit[l] = True
                changes.append((l, rgb))
                self.rgb[l] = rgb
            elif rgb != old:
                if self.has_unit[l]:
                    changes.append((l, tuple(a - b for a, b in zip(rgb, old))))
                self.rgb[l] = rgb
        self.frames += 1
        if self.frames % self.resum_every == 0 or len(changes) > max(4, len(self.rgb) // 2):
            self._resum()
        else:
            for l, delta in changes:
                self._axpy(l, delta)
        return self.sum.reshape(3, self.venue.height, self.venue.width).permute(1, 2, 0).cpu().numpy().copy()

    def _axpy(self, l: int, rgb: tuple[float, float, float]) -> None:
        self.updates += 1
        for c in range(3):
            if rgb[c]:
                u = self.bank[c, l]
                self.sum[c].add_(u if u.dtype == torch.float32 else u.float(), alpha=rgb[c])

    def _resum(self) -> None:
        """sum = sum_l rgb_l * unit_l exactly, one batched product per colour channel."""
        w = torch.zeros((3, 1, self.bank.shape[1]), dtype=self.dtype, device=self.device)
        for l, rgb in self.rgb.items():
            if self.has_unit[l]:
                w[:, 0, l] = torch.tensor(rgb, dtype=self.dtype)
        self.sum.copy_(torch.bmm(w, self.bank)[:, 0].float())
        self.updates += len(self.rgb)
