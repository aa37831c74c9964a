"""Checks on the analytic lux at marks: unlit marks, dark stage, overexposed faces."""

from __future__ import annotations

import math

import numpy as np

from showrender.checks.config import DarkStageConfig, MarksConfig, OverexposureConfig
from showrender.checks.lux import LuxTable
from showrender.checks.problems import Problem, bridge, frame_runs
from showrender.checks.states import ShowStates

MID_GREY = 0.18


def _top_fixtures(lux: LuxTable, states: ShowStates, frame: int, m: int, receiver: int | slice, n: int = 3):
    """The fixtures lighting mark ``m`` most at ``frame``: [(fixture id, lux)], brightest first."""
    contrib = lux.contributions(states, frame)[:, m, receiver]
    if contrib.ndim > 1:
        contrib = contrib.min(axis=-1)
    order = np.argsort(-contrib, kind="stable")[:n]
    return [(states.fixtures[x].id, float(contrib[x])) for x in order if contrib[x] > 0]


def _required_frames(req, states: ShowStates, cue_of: np.ndarray) -> np.ndarray:
    need = np.zeros(states.frames, dtype=bool)
    cues = set(req.cues)
    if cues or not req.times:
        for k, span in enumerate(states.cues):
            if not cues or span.cue in cues:
                need[span.start if req.include_fades else span.hold_from: span.stop] = True
    for a, b in req.times:
        need[max(0, math.ceil(a * states.fps - 1e-9)): min(states.frames, math.floor(b * states.fps + 1e-9) + 1)] = True
    return need


def strobe_average(value: np.ndarray, window: np.ndarray) -> np.ndarray:
    """``value`` (F,) with each frame under a strobe replaced by its mean over one strobe
    period (``window`` (F,) frames, centred): a mark lit by a strobe gets its time-average."""
    if (window <= 1).all():
        return value
    c = np.concatenate([[0.0], np.cumsum(value, dtype=np.float64)])
    f = np.arange(value.size)
    # the window stays inside the run of strobing frames (a cue after the strobe is not
    # averaged into its last pulses), shifted inwards at the run's ends
    strobing = window > 1
    edges = np.flatnonzero(np.diff(strobing.astype(np.int8)) != 0) + 1
    bounds = np.concatenate([[0], edges, [value.size]])
    run = np.searchsorted(bounds, f, side="right") - 1
    first, end = bounds[run], bounds[run + 1]
    lo = np.maximum(first, np.minimum(f - window // 2, end - window))
    hi = np.minimum(end, lo + window)
    avg = (c[hi] - c[lo]) / np.maximum(hi - lo, 1)
    return np.where(strobing, avg, value).astype(value.dtype)


def unlit_marks(lux: LuxTable, states: ShowStates, cfg: MarksConfig) -> list[Problem]:
    """A required mark below ``min_lux``: one problem per run of frames below, per cue. Under a
    strobe the mark's lux is its average over the strobe's period, never judged per pulse."""
    if not cfg.enabled:
        return []
    cue_of = states.cue_of_frame()
    window = states.strobe_window()
    out = []
    for req in cfg.requirements:
        if req.mark not in lux.marks:
            continue
        m = lux.marks.index(req.mark)
        receiver = {"horizontal": 0, "vertical": 1}.get(req.measure)
        if receiver is None:
            value = np.minimum(strobe_average(lux.total[:, m, 0], window), strobe_average(lux.total[:, m, 1], window))
        else:
            value = strobe_average(lux.total[:, m, receiver], window)
        need = _required_frames(req, states, cue_of)
        low = bridge(value < req.min_lux, window) & need
        for a, b in frame_runs(low, cue_of):
            worst = a + int(np.argmin(value[a:b]))
            measured = float(value[worst])
            which = "the lower of horizontal and vertical" if receiver is None else req.measure
            r = (0 if lux.total[worst, m, 0] <= lux.total[worst, m, 1] else 1) if receiver is None else receiver
            top = _top_fixtures(lux, states, worst, m, slice(None) if receiver is None else receiver)
            most = ", ".join(f"{f} {v:.0f} lx" for f, v in top) or "no fixture reaches it"
            points = "face" if r == 1 else "floor disc"
            strobed = int(window[a:b].max())
            if strobed > 1:
                which += f", averaged over the strobe's {strobed / states.fps:.3g} s period"
            out.append(Problem(
                "unlit_mark", cfg.severity, states.cue_name(a), a / states.fps, b / states.fps,
                f"the performer at {req.mark} gets {measured:.0f} lux ({which}; {lux.statistic} of the {points}, "
                f"best point {lux.best[worst, m, r]:.0f}, worst {lux.worst[worst, m, r]:.0f}), "
                f"{req.min_lux - measured:.0f} lux short of {req.min_lux:g}; lit most by: {most}",
                fixture=top[0][0] if top else None, mark=req.mark, measured=round(measured, 3),
                limit=req.min_lux, frame=worst, unit="lux",
                detail={"top": top, "horizontal": float(lux.total[worst, m, 0]), "vertical": float(lux.total[worst, m, 1]),
                        "best": float(lux.best[worst, m, r]), "worst": float(lux.worst[worst, m, r])},
            ))
    return out


def dark_stage(lux: LuxTable, states: ShowStates, cfg: DarkStageConfig, levels: np.ndarray) -> list[Problem]:
    """A cue with some light on whose best-lit mark never reaches ``useful_lux`` (hold frames)."""
    if not cfg.enabled or not lux.marks:
        return []
    out = []
    best = lux.total.max(axis=2)  # (F, M) the better receiver
    for span in states.cues:
        a, b = span.hold_from, span.stop
        if b <= a:
            a = span.start
        if b <= a or not (levels[a:b] > 0).any():
            continue  # a blackout (or an empty span)
        peak = best[a:b].max(axis=0)
        m = int(np.argmax(peak))
        if peak[m] < cfg.useful_lux:
            frame = a + int(np.argmax(best[a:b, m]))
            out.append(Problem(
                "dark_stage", cfg.severity, span.cue, span.start / states.fps, span.stop / states.fps,
                f"cue {span.cue} has light on but no mark gets useful light: the best, {lux.marks[m]}, "
                f"peaks at {peak[m]:.0f} lux (useful: {cfg.useful_lux:g})",
                mark=lux.marks[m], measured=round(float(peak[m]), 3), limit=cfg.useful_lux, frame=frame, unit="lux",
            ))
    return out


def face_stops(vertical_lux: np.ndarray, exposure_ev: float, skin_reflectance: float) -> np.ndarray:
    """Stops above mid-grey of a diffuse face of ``skin_reflectance`` under ``vertical_lux``
    after ``exposure_ev`` (the face's radiance is reflectance / pi x lux, in the passes' units)."""
    radiance = skin_reflectance / math.pi * np.asarray(vertical_lux, dtype=np.float64) * 2.0 ** exposure_ev
    with np.errstate(divide="ignore"):
        return np.log2(np.maximum(radiance, 1e-30) / MID_GREY)


def face_overexposure(lux: LuxTable, states: ShowStates, cfg: OverexposureConfig) -> list[Problem]:
    """Faces more than ``max_face_stops`` above mid-grey: one problem per run, per mark and cue."""
    if not cfg.enabled:
        return []
    cue_of = states.cue_of_frame()
    window = states.strobe_window()
    out = []
    for m, mark in enumerate(lux.marks):
        stops = face_stops(lux.total[:, m, 1], states.exposure_ev, cfg.skin_reflectance)
        for a, b in frame_runs(bridge(stops > cfg.max_face_stops, window), cue_of):  # a strobe: one per run, not per pulse
            worst = a + int(np.argmax(stops[a:b]))
            top = _top_fixtures(lux, states, worst, m, 1)
            out.append(Problem(
                "face_overexposure", cfg.severity, states.cue_name(a), a / states.fps, b / states.fps,
                f"a face at {mark} is {stops[worst]:+.1f} stops from mid-grey (limit {cfg.max_face_stops:+g}): "
                f"{lux.total[worst, m, 1]:.0f} lux vertical; most from "
                + (", ".join(f"{f} {v:.0f} lx" for f, v in top) or "none"),
                fixture=top[0][0] if top else None, mark=mark, measured=round(float(stops[worst]), 3),
                limit=cfg.max_face_stops, frame=worst, unit="stops",
            ))
    return out
