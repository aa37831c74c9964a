"""The checks' plain input: every frame's state of every fixture, interned.

A show of two hours at 30 fps is 216,000 frames; most of them repeat the
frame before (holds). :class:`StatesBuilder` takes one mapping of fixture
id -> :class:`~showrender.model.look.LightState` per frame and keeps each
distinct (fixture, state) once, so a frame is one row of small integers
and every check can work per distinct state and gather per frame.

Units: ``LightState.intensity`` is the look's multiplier of the venue
light's ``pass_intensity`` (candela = intensity x pass_intensity), as in
FORMATS.md; ``FixtureInfo.full_intensity`` is that multiplier with the
fixture at full and the shutter open, so ``intensity / full_intensity``
times the brightest colour multiplier is the fixture's output as a fraction
(the "level"; a fixture without a dimmer dims by its colour). A state that
emits nothing (intensity or colour 0) is interned as OFF.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from showrender.model.look import Fog, LightState, Look

OFF = LightState(intensity=0.0)


@dataclass(frozen=True)
class FixtureInfo:
    """One patched fixture: its venue light (None: not in this venue) and its full output.
    ``emits`` is False for a raw channel block (``generic/raw-<N>``: a fixture whose
    definition is missing), whose light is unknown: it is always off to the checks."""

    id: str
    light: str | None
    full_intensity: float = 1.0
    emits: bool = True


@dataclass(frozen=True)
class CueSpan:
    """Frames ``[start, stop)`` belonging to cue ``cue``; ``hold_start`` is the first frame
    after the cue's incoming fade (== start for a cue without one)."""

    cue: str
    label: str
    start: int
    stop: int
    hold_start: int | None = None

    @property
    def hold_from(self) -> int:
        return self.start if self.hold_start is None else self.hold_start


@dataclass
class ShowStates:
    """Every frame of a show.

    fps: frames per second; frame ``i`` is at ``i / fps`` s.
    fixtures: (X,) the fixtures, in column order.
    states: the distinct states; ``state_fixture[u]`` is the column state u belongs to.
    index: (F, X) int32 into ``states`` (0 = OFF for every fixture).
    cues: spans covering the frames in order (see :meth:`cue_of_frame`).
    """

    fps: float
    fixtures: list[FixtureInfo]
    states: list[LightState]
    state_fixture: np.ndarray
    index: np.ndarray
    cues: list[CueSpan]
    fog: Fog | None = None
    exposure_ev: float = 0.0
    name: str = "show"
    warnings: list[str] = field(default_factory=list)
    state_level: np.ndarray | None = None  # (U,) output fraction of each state, when the builder was told
    strobe_hz: np.ndarray | None = None  # (F, X) float32 strobe rate of each fixture (0: none), when told

    def strobe_window(self) -> np.ndarray:
        """(F,) int: frames in one period of the slowest strobe running at each frame (1: none),
        as the frames see it: a strobe faster than half the frame rate is integrated by the
        shutter into its alias (25 Hz at 30 fps pulses at 5 Hz in the frames), one at a
        multiple of the frame rate into steady light (1)."""
        if self.strobe_hz is None or not self.fixtures:
            return np.ones(self.frames, dtype=np.int64)
        seen = np.abs(self.strobe_hz - self.fps * np.round(self.strobe_hz / self.fps))
        hz = np.where((self.strobe_hz > 0) & (seen > 1e-3), seen, np.inf).min(axis=1)
        window = np.round(self.fps / np.where(np.isfinite(hz), hz, self.fps))
        return np.clip(window, 1, 4 * self.fps).astype(np.int64)

    @property
    def frames(self) -> int:
        return int(self.index.shape[0])

    @property
    def duration_s(self) -> float:
        return self.frames / self.fps

    def cue_of_frame(self) -> np.ndarray:
        """(F,) int: index into ``cues`` of each frame (-1 where no span covers it)."""
        out = np.full(self.frames, -1, dtype=np.int32)
        for k, span in enumerate(self.cues):
            out[span.start:span.stop] = k
        return out

    def cue_name(self, frame: int) -> str | None:
        for span in self.cues:
            if span.start <= frame < span.stop:
                return span.cue
        return None

    def levels(self) -> np.ndarray:
        """(F, X) float32 output of each fixture as a fraction of its full."""
        if not self.fixtures:
            return np.zeros(self.index.shape, dtype=np.float32)
        if self.state_level is not None:
            return self.state_level.astype(np.float32)[self.index]
        inten = np.array([s.intensity for s in self.states], dtype=np.float64)
        full = np.array([self.fixtures[x].full_intensity for x in self.state_fixture], dtype=np.float64)
        per_state = np.where(full > 0, inten / np.maximum(full, 1e-30), 0.0).astype(np.float32)
        return per_state[self.index]

    def look(self, frame: int) -> Look:
        """The frame as a look of its venue lights."""
        return self.look_of_row(self.index[frame])

    def look_of_row(self, row: np.ndarray, name: str = "frame") -> Look:
        lights = {}
        for x, u in enumerate(row):
            light = self.fixtures[x].light
            if light is not None and u != 0:
                lights[light] = self.states[int(u)]
        return Look(name=name, lights=lights, fog=self.fog)


class StatesBuilder:
    """Collects frames one at a time (see the module docstring)."""

    def __init__(self, fps: float, fixtures: list[FixtureInfo], fog: Fog | None = None,
                 exposure_ev: float = 0.0, name: str = "show"):
        self.fps = float(fps)
        self.fixtures = list(fixtures)
        self.column = {fx.id: i for i, fx in enumerate(self.fixtures)}
        self.fog, self.exposure_ev, self.name = fog, exposure_ev, name
        self.states: list[LightState] = [OFF]
        self.state_fixture: list[int] = [-1]
        self.state_level: list[float] = [0.0]
        self._intern: dict[tuple[int, LightState], int] = {}
        self._rows: list[np.ndarray] = []
        self._block = np.zeros((4096, len(self.fixtures)), dtype=np.int32)
        self._fill = 0
        self._last = np.zeros(len(self.fixtures), dtype=np.int32)
        self._strobe: list[np.ndarray] = []  # (X,) per frame, once some frame named a strobe
        self._last_strobe = np.zeros(len(self.fixtures), dtype=np.float32)

    def _id(self, column: int, state: LightState, level: float | None) -> int:
        if state.intensity <= 0 or max(state.color) <= 0:
            return 0
        key = (column, state)
        u = self._intern.get(key)
        if u is None:
            u = self._intern[key] = len(self.states)
            self.states.append(state)
            self.state_fixture.append(column)
            full = self.fixtures[column].full_intensity
            if level is None:
                level = state.intensity / full * max(state.color) if full > 0 else 0.0
            self.state_level.append(level)
        return u

    def add(self, states: Mapping[str, LightState], levels: Mapping[str, float] | None = None,
            strobe_hz: Mapping[str, float] | None = None) -> None:
        """One frame: fixture id -> state; fixtures not named are off. ``levels`` (fixture id ->
        output fraction) overrides ``intensity / full_intensity`` (for fixtures whose candela
        at full changes with zoom); ``strobe_hz`` the strobe rate of fixtures whose shutter
        strobes (the state is then one frame's integral of it)."""
        row = np.zeros(len(self.fixtures), dtype=np.int32)
        for fid, state in states.items():
            col = self.column[fid]
            row[col] = self._id(col, state, None if levels is None else levels.get(fid))
        strobe = np.zeros(len(self.fixtures), dtype=np.float32)
        for fid, hz in (strobe_hz or {}).items():
            strobe[self.column[fid]] = hz
        if strobe.any() and not self._strobe:
            self._strobe = [np.zeros(len(self.fixtures), dtype=np.float32)] * self.frames
        if self._strobe:
            self._strobe.append(strobe)
        self._last_strobe = strobe
        self._push(row)

    def repeat(self, n: int = 1) -> None:
        """``n`` more frames equal to the last one."""
        for _ in range(n):
            if self._strobe:
                self._strobe.append(self._last_strobe)
            self._push(self._last)

    def _push(self, row: np.ndarray) -> None:
        if self._fill == self._block.shape[0]:
            self._rows.append(self._block)
            self._block = np.zeros_like(self._block)
            self._fill = 0
        self._block[self._fill] = row
        self._fill += 1
        self._last = row

    @property
    def frames(self) -> int:
        return sum(b.shape[0] for b in self._rows) + self._fill

    def build(self, cues: list[CueSpan] | None = None) -> ShowStates:
        index = np.concatenate(self._rows + [self._block[: self._fill]]) if self.fixtures else \
            np.zeros((self.frames, 0), dtype=np.int32)
        cues = cues if cues is not None else [CueSpan("1", "", 0, index.shape[0])]
        fixture_of = np.array(self.state_fixture, dtype=np.int32)
        fixture_of[0] = 0
        strobe = np.stack(self._strobe) if self._strobe else None
        return ShowStates(self.fps, self.fixtures, self.states, fixture_of, index, cues,
                          self.fog, self.exposure_ev, self.name, state_level=np.array(self.state_level),
                          strobe_hz=strobe)
