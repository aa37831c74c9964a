"""The paper's caching: recompute only the fixtures whose beam changes between frames.

A fixture's contribution to the image is linear in its ``intensity x
colour`` (the kernel multiplies both the surface and the fog term by it),
so the cache keeps, per venue light, its *unit* contribution (rendered at
intensity 1, white) for its current beam geometry (direction, cone,
softness, gobo and its rotation, up), and makes each frame as

    image = sum_l rgb_l * unit_l

- a fixture whose geometry changes (a move, zoom, gobo change or spin) is
  re-rendered by the kernel alone (a one-light subset of the venue:
  ``venue.scene(..., light_index=[l])`` + ``beam_params`` + ``relight``),
  several frames of it in one batched call;
- a fixture whose intensity or colour alone changes is weighted anew in the
  frame's composite, no kernel call;
- an unchanged fixture costs nothing: the fixtures that stay as they are over
  a span of frames are summed once into the span's base, and each frame is
  the base plus the changing fixtures, in one pass over the image
  (``kernel/fused_composite.py``). Every frame is summed from the
  contributions, so no rounding accumulates.

Each :class:`ContributionCache` starts cold: a
render chunk (a transition, or part of a long one) warms its own, so chunks
are independent and give the same pixels whichever order they run in.

Memory (P = width x height pixels, L venue lights, B = ``max_pending``):
``(L + B) x P x 3`` contributions in ``dtype`` plus the float32 base,
whatever the show's length. At 1280x720: 11.1 MB per
contribution in float32, 5.5 MB in float16.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from showrender.kernel.fused_composite import composite, segment_mask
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


SPAN_MAX = 240  # frames the composite looks ahead for fixtures that stay as they are


class ContributionStore:
    """The last unit contribution of each venue light, kept from one render unit to the next.

    A render unit starts with a cold :class:`ContributionCache` (units are independent), but a
    cue changes a few fixtures: the rest start the next unit with the geometry they ended the
    last one with. A store shared by the caches of one process (``show_render.Renderer`` keeps
    one) hands those contributions over instead of rendering them again. What ``relight``
    renders for one fixture depends on its geometry and the render's settings alone (not on the
    frames batched with it, nor on what was rendered before), so the pixels are the ones a cold
    cache gives, bit for bit, whatever order the units run in. One contribution per light: no
    memory beyond the caches' own (they hold the same tensors).
    """

    def __init__(self) -> None:
        self.context: tuple | None = None
        self.units: dict[int, tuple[tuple, torch.Tensor, torch.Tensor | None]] = {}
        self.hits = 0

    def bind(self, context: tuple) -> None:
        """Use the store for renders of ``context`` (venue, fog, steps, seed, ...): another drops it."""
        if context != self.context:
            self.units.clear()
            self.context = context

    def get(self, light: int, key: tuple) -> tuple[torch.Tensor, torch.Tensor | None] | None:
        """(unit, its segment mask) of ``light`` if its last geometry is ``key``, else None."""
        entry = self.units.get(light)
        return entry[1:] if entry is not None and entry[0] == key else None

    def put(self, light: int, key: tuple, unit: torch.Tensor, mask: torch.Tensor | None) -> None:
        self.units[light] = (key, unit, mask)


class ContributionCache:
    """Per-fixture contributions and their sums for consecutive frames of one chunk.

    Args:
        venue: the loaded venue.
        device: torch device.
        steps: fog ray-march steps.
        seed: fog jitter seed.
        fog: the chunk's fog (one for the chunk: a change of fog changes every contribution).
        dtype: storage of contributions.
        max_pending: most new contributions rendered ahead of assembling frames.
        compiled: march the fog through the compiled path.
        fog_step: pixels between the fog's samples (1 / ``render.fog_scale``).
        store: a :class:`ContributionStore` shared with the process's other units, or None.
    """

    def __init__(self, venue: Venue, device: torch.device, steps: int = 8, seed: int = 0,
                 fog: Fog | None = None, dtype: torch.dtype = torch.float32,
                 max_pending: int = 16, compiled: bool = False, fog_step: int = 1,
                 store: ContributionStore | None = None):
        self.venue = venue
        self.fog_step = fog_step
        self.device = device
        self.steps = steps
        self.compiled = compiled
        self.seed = seed
        self.fog = fog
        self.dtype = dtype
        self.max_pending = max(1, max_pending)
        self.index = {lid: i for i, lid in enumerate(venue.light_ids)}
        self.pixels = venue.height * venue.width
        self.shape = (venue.height, venue.width, 3)
        # unit contribution (H, W, 3) of each venue light for its geometry self.keys[l]
        self.units: dict[int, torch.Tensor] = {}
        self.masks: dict[int, torch.Tensor | None] = {}  # fused_composite.segment_mask of each unit
        self.keys: dict[int, tuple] = {}
        self.base: torch.Tensor | None = None  # the sum of the fixtures fixed over the current span
        self.frames = 0
        self.light_frames = 0     # contributions rendered by the kernel
        self.updates = 0          # contributions read by the composite (a base's or a frame's)
        self.store = store
        if store is not None:
            store.bind((id(venue), venue.name, str(device), steps, seed, repr(fog), dtype, compiled, fog_step))

    @property
    def bytes_held(self) -> int:
        """Bytes of the contributions and the base held between frames (a batch being rendered aside)."""
        held = sum(u.numel() * u.element_size() for u in self.units.values())
        return held + (self.base.numel() * 4 if self.base is not None else 0)

    def render(self, looks: list[Look]) -> list[np.ndarray]:
        """(H, W, 3) float32 linear radiance of each look, in order (consecutive frames)."""
        return list(self.iter_render(looks))

    def iter_render(self, looks: list[Look], half: bool = False):
        """The images of :meth:`render` one at a time, so a long chunk never holds them all;
        with ``half``, (H, W, 3) float16 CPU tensors instead, as ``formats.exr.to_half`` would
        make of them (clamped to +-65504), for the files, with no float32 image in between.

        Frames go in *spans*: the fixtures lit at a span's first frame that stay exactly as
        they are through it (geometry and colour x intensity) are summed once into the span's
        base; each frame is then the base plus its changing fixtures' contributions, in one
        pass over the image (``kernel/fused_composite.py``). A span ends where starting a new
        one is cheaper (:meth:`_span`): a cue's fade is one span."""
        states = [dict(self._states(look)) for look in looks]  # per frame: light -> (geometry, rgb)
        start, span_end, varying = 0, 0, []
        while start < len(looks):
            stop, pending = self._window(states, start)
            rendered = self._render_pending(pending)
            for f in range(start, stop):
                self._take(states[f], rendered)
                if f >= span_end:
                    span_end, fixed, varying = self._span(states, f)
                    self.base = None
                    if fixed:
                        self.base = composite([self.units[l] for l in fixed], [states[f][l][1] for l in fixed],
                                              masks=[self.masks[l] for l in fixed])
                        self.updates += len(fixed)
                lit = [l for l in varying if l in states[f] and any(states[f][l][1])]
                image = composite([self.units[l] for l in lit], [states[f][l][1] for l in lit], self.base,
                                  self.shape, half=half, masks=[self.masks[l] for l in lit])
                self.updates += len(lit)
                self.frames += 1
                if f == stop - 1:
                    self._unbatch(last=stop == len(looks))
                yield image.cpu() if half else image.cpu().numpy()
            start = stop

    def _unbatch(self, last: bool) -> None:
        """At a window's end: the units kept from batches of several frames copied out (a view
        would keep its whole batch alive); at the last frame, the store given the units the chunk
        ends with (before the last image is handed out: a caller need not run the iterator dry)."""
        for l, u in self.units.items():
            if u.untyped_storage().nbytes() > u.numel() * u.element_size():
                self.units[l] = u.clone()
        if last and self.store is not None:  # the state this unit ends in: where the next one starts
            for l, u in self.units.items():
                self.store.put(l, self.keys[l], u, self.masks[l])

    # -- steps -----------------------------------------------------------------------

    def _states(self, look: Look):
        for lid, state in look.lights.items():
            if lid not in self.index:
                raise KeyError(lid)
            yield self.index[lid], (geometry_key(state), light_rgb(state), state)

    def _window(self, states: list[dict], start: int) -> tuple[int, dict[int, dict[tuple, LightState]]]:
        """Frames from ``start`` whose new geometries fit in ``max_pending``; those geometries."""
        pending: dict[int, dict[tuple, LightState]] = {}
        count = 0
        keys = dict(self.keys)
        stop = start
        for frame in states[start:]:
            new = []
            for l, (k, rgb, state) in frame.items():
                if not any(rgb):
                    continue
                if keys.get(l) != k and k not in pending.get(l, {}):
                    if self.store is not None and self.store.get(l, k) is not None:
                        keys[l] = k  # the last unit ended with it: taken from the store
                        continue
                    new.append((l, k, state))
            if new and count + len(new) > self.max_pending and stop > start:
                break
            for l, k, state in new:
                pending.setdefault(l, {})[k] = state
                keys[l] = k
            count += len(new)
            stop += 1
        return stop, pending

    def _take(self, frame: dict, rendered: dict[tuple[int, tuple], torch.Tensor]) -> None:
        """The units of the frame's lit fixtures: a new geometry's from this window's renders."""
        for l, (k, rgb, _) in frame.items():
            if any(rgb) and self.keys.get(l) != k:
                unit = rendered.get((l, k))
                if unit is None:  # not rendered in this window: _window found it in the store
                    self.units[l], self.masks[l] = self.store.get(l, k)
                    self.store.hits += 1
                else:  # the runs of pixels its beam leaves dark, skipped by every composite it is in
                    self.units[l], self.masks[l] = unit, segment_mask(unit)
                self.keys[l] = k

    @staticmethod
    def _span(states: list[dict], first: int) -> tuple[int, list[int], list[int]]:
        """(end, fixed, varying) of the span from frame ``first``: the end chosen (up to
        SPAN_MAX frames ahead) for the least pixel traffic per frame, counted in images read
        or written: the base costs its fixed fixtures + 1, each frame its varying ones + 2."""
        at = states[first]
        lit = {l for l, (_, rgb, _) in at.items() if any(rgb)}
        changed: set[int] = set()
        best = (float("inf"), first + 1, set())
        for end in range(first + 1, min(len(states), first + SPAN_MAX) + 1):
            for l, (k, rgb, _) in states[end - 1].items():
                if l in changed or not (any(rgb) or l in lit):
                    continue
                if l not in at or at[l][:2] != (k, rgb):
                    changed.add(l)
            fixed = len(lit - changed)
            frames = end - first
            cost = ((fixed + 1 if fixed else 0) + frames * (2 + len(changed))) / frames
            if cost <= best[0]:
                best = (cost, end, set(changed))
        end, changed = best[1], best[2]
        return end, sorted(lit - changed), sorted(changed)

    def _render_pending(self, pending: dict[int, dict[tuple, LightState]]) -> dict[tuple[int, tuple], torch.Tensor]:
        """Unit contributions (H, W, 3) of each pending (light, geometry), one kernel call per light."""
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
                images = images.to(self.dtype).contiguous()
                for (k, _), img in zip(part, images):
                    rendered[(l, k)] = img
                self.light_frames += len(part)
        return rendered
