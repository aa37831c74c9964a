"""The rig: patch + fixture models + media -> one Look per frame from DMX.

Each fixture's slots go through its ``FixtureModel`` (``evaluate``, memoised
by the bytes, so a hold costs one evaluation) to a ``BeamState`` and then a
``LightState`` for its venue light. Time enters in three places:

- strobe: the shutter is integrated over the frame's exposure interval
  ``[t, t + shutter_deg / 360 / fps)``: the exact fraction of it during
  which the 50 % duty square wave is open (the limit of infinitely many
  sub-frame samples), so a 10 Hz strobe at 30 fps gives 1, 1/2, 0, ...;
- spinning gobos and prisms turn with the exposure's middle time;
- projectors (``media:``): the gobo is the movie frame at show time.

Fixtures without a venue light are evaluated for nothing and skipped.
"""

from __future__ import annotations

import math
from dataclasses import replace

from showrender.dmx.model import BeamState, FixtureModel, imageless_gobo_slots
from showrender.model.look import Look
from showrender.model.show import Show
from showrender.pipeline.playback import Levels
from showrender.profiles import builtin_path


def strobe_open_fraction(hz: float, t0: float, exposure: float) -> float:
    """Fraction of ``[t0, t0 + exposure]`` during which a 50 % duty square wave of
    ``hz`` (open for the first half of each period from t = 0) is open."""
    if hz <= 0:
        return 1.0
    if exposure <= 0:
        return 1.0 if (t0 * hz) % 1.0 < 0.5 else 0.0

    def open_until(x: float) -> float:  # open time in periods, from 0 to x periods
        whole = math.floor(x)
        return 0.5 * whole + min(x - whole, 0.5)

    return (open_until(hz * (t0 + exposure)) - open_until(hz * t0)) / (hz * exposure)


class Rig:
    """Turns DMX states into looks for one venue.

    Args:
        show: the show (patch, fog, media).
        models: fixture id -> FixtureModel.
        lights: venue light id -> pass_intensity (candela of the pass's source).
        media: fixture id -> a MediaGobo (see showrender.formats.media) or None.
    """

    def __init__(self, show: Show, models: dict[str, FixtureModel], lights: dict[str, float], media=None,
                 gobos=None):
        self.show = show
        self.models = models
        self.fixtures = [fx for fx in show.patch if fx.light is not None and fx.light in lights]
        self.pass_intensity = lights
        self.media = media or {}
        self.warnings: list[str] = []
        # gobo slots with neither an image nor a venue gobo of their name render open (a named
        # slot whose pattern is unknown), with one warning per fixture naming them
        self._open_slots: dict[str, set[tuple[str, int]]] = {}
        if gobos is not None:
            names = set(gobos)
            for fx in self.fixtures:
                missing = [(w, n, label) for w, n, label in imageless_gobo_slots(models[fx.id].profile)
                           if label not in names]
                if missing:
                    self._open_slots[fx.id] = {(w, n) for w, n, _ in missing}
                    if builtin_path(fx.profile) is not None:
                        continue  # the built-ins' slots are named for venue gobos by design (docs/fixtures.md)
                    listed = ", ".join(f"{label!r} ({w} slot {n})" for w, n, label in missing)
                    self.warnings.append(
                        f"{fx.id}: gobo slot(s) {listed} of {fx.profile} have no image: rendered as an open beam; "
                        f"give one an image in the venue's gobos, e.g. \"gobos\": {{\"{missing[0][2]}\": "
                        f"\"gobos/<file>.png\"}} in venue.json")
        self.exposure = show.render.shutter_deg / 360.0 / show.fps
        self._memo: dict[tuple[str, bytes], BeamState] = {}

    def beam(self, fid: str, slots: bytes) -> BeamState:
        key = (fid, slots)
        state = self._memo.get(key)
        if state is None:
            if len(self._memo) > 20000:
                self._memo.clear()
            state = self._memo[key] = self.models[fid].evaluate(slots)
        return state

    def fixture_slots(self, levels: Levels, fx) -> bytes:
        n = self.models[fx.id].mode.footprint
        return levels[fx.universe][fx.address - 1: fx.address - 1 + n]

    def is_live(self, levels: Levels) -> bool:
        """Whether this state changes with time by itself (strobe, spinning gobo or
        prism, a playing movie): such a hold must be rendered frame by frame."""
        for fx in self.fixtures:
            b = self.beam(fx.id, self.fixture_slots(levels, fx))
            if b.intensity <= 0 or b.shutter == "closed":
                continue
            if b.shutter == "strobe" or any(g.rotation_hz or g.shake_hz for g in b.gobos):
                return True
            if b.prism_facets >= 2 and b.prism_rotation_hz:
                return True
            m = self.media.get(fx.id)
            if m is not None and m.is_movie:
                return True
        return False

    def look(self, levels: Levels, t: float, name: str = "frame", exposure: float | None = None) -> Look:
        """The look of the frame whose exposure starts at show time ``t`` and lasts
        ``exposure`` seconds (default the show's shutter; a motion sample's slice is shorter)."""
        exposure = self.exposure if exposure is None else exposure
        mid = t + exposure / 2
        lights = {}
        for fx in self.fixtures:
            b = self.beam(fx.id, self.fixture_slots(levels, fx))
            pi = self.pass_intensity[fx.light]
            state = b.to_light_state(pi, time_s=mid)
            if b.gobos and (b.gobos[0].wheel, b.gobos[0].slot) in self._open_slots.get(fx.id, ()):
                state = replace(state, gobo=None, gobo_rotation_deg=0.0)
            shutter = 0.0 if b.shutter == "closed" else (
                strobe_open_fraction(b.strobe_hz, t, exposure) if b.shutter == "strobe" else 1.0)
            state = replace(state, intensity=b.intensity * shutter * b.output_cd / pi)
            m = self.media.get(fx.id)
            if m is not None:
                state = replace(state, gobo=m.gobo_key(t), gobo_rotation_deg=0.0)
            lights[fx.light] = state
        return Look(name=name, lights=lights, fog=self.show.fog)
