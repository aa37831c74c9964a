"""Live moves: a fixture's beam direction, colour or gobo changing while it is lit.

A move is "in black" when the fixture's output is at or below ``min_level``
in the frame before or the frame of each change; anything else is live.
Consecutive live frames of one fixture (within one cue) form one move, across
frames where it holds still, lit, for under a second and across its own
strobe's dark frames shorter than the strobe's period; it
is reported when its beam turned by more than ``min_angle_deg`` in total,
its colour changed by more than ``min_color_change`` (largest change of a
linear RGB multiplier, normalised to a brightest multiplier of 1 so that a
fixture dimming by its emitters does not count), or its gobo changed. A spinning gobo (rotation
only) and intensity changes (fades, strobes) are not moves. Cues in
``allow`` are skipped.
"""

from __future__ import annotations

import numpy as np

from showrender.checks.config import LiveMovesConfig
from showrender.checks.problems import Problem, frame_runs
from showrender.checks.states import ShowStates


def _state_arrays(states: ShowStates, light_positions: dict[str, tuple] | None):
    n = len(states.states)
    dirs = np.zeros((n, 3))
    dirs[:, 2] = -1.0
    color = np.zeros((n, 3))
    gobo = np.zeros(n, dtype=np.int64)
    # a DMX step of the brightest emitter, in the normalised colour: an 8-bit fade rounds each
    # emitter by up to half a step, and the brightest one, which the others are divided by,
    # by as much (an RGB fixture dimming by its emitters shifts hue by up to this much)
    tol = np.zeros(n)
    names: dict[str | None, int] = {None: 0}
    for u, s in enumerate(states.states):
        if s.direction is not None:
            d = np.array(s.direction, float)
        elif s.aim is not None:
            light = states.fixtures[int(states.state_fixture[u])].light
            pos = (light_positions or {}).get(light, (0.0, 0.0, 0.0))
            d = np.array(s.aim, float) - np.array(pos, float)
        else:
            d = np.array([0.0, 0.0, -1.0])
        dirs[u] = d / max(np.linalg.norm(d), 1e-12)
        top = max(s.color)
        color[u] = [c / top for c in s.color] if top > 0 else s.color  # the hue: dimming by colour is no move
        tol[u] = 1.0 / 255.0 / top if top > 0 else 0.0
        gobo[u] = names.setdefault(s.gobo, len(names))
    return dirs, color, gobo, tol


def live_moves(states: ShowStates, cfg: LiveMovesConfig, levels: np.ndarray | None = None,
               light_positions: dict[str, tuple] | None = None, recorded: bool = False) -> list[Problem]:
    """One problem per live move (see the module docstring).

    ``recorded``: the show is a recording (its "cues" are the holds found in it), so a
    move is what the desk did; the advice is about the desk's programming, not a cue
    of this file to allow.
    """
    if not cfg.enabled or states.frames < 2:
        return []
    levels = states.levels() if levels is None else levels
    dirs, color, gobo, tol = _state_arrays(states, light_positions)
    strobe = states.strobe_hz if states.strobe_hz is not None else np.zeros(states.index.shape, np.float32)
    window = states.strobe_window()
    fps_frames = max(1, int(round(states.fps)))
    cue_of = states.cue_of_frame()
    allowed = np.array([states.cues[k].cue in cfg.allow if k >= 0 else False for k in cue_of[1:]])
    out = []
    for x, fx in enumerate(states.fixtures):
        idx = states.index[:, x]
        a, b = idx[:-1], idx[1:]
        changed = a != b
        if not changed.any():
            continue
        # off states carry no direction: compare the last lit state instead is not needed,
        # since both frames must be lit for a change to be live
        lit = np.minimum(levels[:-1, x], levels[1:, x]) > cfg.min_level
        cand = changed & lit & ~allowed
        if not cand.any():
            continue
        cos = np.clip((dirs[a] * dirs[b]).sum(-1), -1.0, 1.0)
        angle = np.degrees(np.arccos(cos))
        dcol = _color_change(color, tol, a, b)
        dgobo = gobo[a] != gobo[b]
        shifts = (angle > 1e-3) | (dcol > 1e-6) | dgobo
        moving = cand & shifts
        # One move goes on across frames where the fixture holds still, lit (its beam, colour
        # and gobo unchanged, its intensity may change: a recording sampled faster than the
        # desk sent it repeats frames, and a 32 Hz capture at 30 fps split one pan into a
        # problem every few frames), for under a second, and across its own strobe's dark
        # frames shorter than the strobe's period. Only the lit changes count in it.
        still = lit & ~(changed & shifts)
        joined = _join(moving, still, ~lit & (strobe[1:, x] > 0), fps_frames, window[1:])
        # frame i of ``moving`` is the change from frame i to i + 1: report at frame i + 1
        for r0, r1 in frame_runs(joined, cue_of[1:]):
            turn = float(angle[r0:r1][moving[r0:r1]].sum())
            recolor = float(_color_change(color, tol, a[r0], b[r1 - 1]))
            regobo = bool((dgobo & moving)[r0:r1].any())
            what = []
            if turn > cfg.min_angle_deg:
                what.append(f"beam turns {turn:.1f} deg")
            if recolor > cfg.min_color_change:
                what.append(f"colour changes by {recolor:.2f}")
            if regobo:
                what.append("gobo changes")
            if not what:
                continue
            start, stop = r0 + 1, r1 + 1
            advice = ("recorded so from the desk: if it was not meant to be seen, move it in black in the "
                      "desk's programming" if recorded else
                      f"move it in black or allow cue {states.cue_name(start)}")
            out.append(Problem(
                "live_move", cfg.severity, states.cue_name(start), r0 / states.fps, stop / states.fps,
                f"{fx.id} moves live ({', '.join(what)}) at {100 * float(levels[start:stop, x].max()):.0f} % "
                f"output; {advice}",
                fixture=fx.id, measured=round(turn, 3) if turn > cfg.min_angle_deg else round(recolor, 4),
                limit=cfg.min_angle_deg if turn > cfg.min_angle_deg else cfg.min_color_change,
                frame=start, unit="deg" if turn > cfg.min_angle_deg else "rgb",
            ))
    return out


def _join(moving: np.ndarray, still: np.ndarray, strobe_dark: np.ndarray, pause: int,
          window: np.ndarray) -> np.ndarray:
    """``moving`` (C,) with the gaps between two of its runs filled where the gap is only
    ``still`` frames (lit, unchanged) shorter than ``pause``, or ``still`` and ``strobe_dark``
    frames (the fixture's own strobe between pulses) shorter than the strobe's ``window``."""
    out = moving.copy()
    on = np.flatnonzero(moving)
    for g in np.flatnonzero(np.diff(on) > 1):
        a, b = on[g] + 1, on[g + 1]  # the gap [a, b)
        if still[a:b].all():
            if b - a < pause:
                out[a:b] = True
        elif (still[a:b] | strobe_dark[a:b]).all() and b - a < int(window[a - 1:b + 1].max()):
            out[a:b] = True
    return out


def _color_change(color: np.ndarray, tol: np.ndarray, a, b):
    """The largest change of the normalised colour between states ``a`` and ``b``, less what
    rounding each to a DMX step can make (an 8-bit fade from black to (0, 14, 17) passes
    (0, 1, 1), (0, 3, 4): its hue jumps by a quarter, and nothing moved)."""
    return np.clip(np.abs(color[a] - color[b]) - (tol[a] + tol[b])[..., None], 0.0, None).max(-1)
