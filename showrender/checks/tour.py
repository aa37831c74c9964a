"""Tour check: what changes when the same show plays in another venue."""

from __future__ import annotations


def _key(p) -> tuple:
    return (p.kind, p.cue, p.mark, p.fixture)


def _lowest(report, req, pick) -> float:
    """The mark's lowest lux over the frames its requirement covers (its cues' holds or times),
    the figure the unlit-mark check compares with ``min_lux``."""
    from showrender.checks.marks import _required_frames

    states = report.states
    need = _required_frames(req, states, states.cue_of_frame())
    lux = report.lux.total[:, report.lux.marks.index(req.mark)][:, pick].min(axis=1)
    return float(lux[need].min()) if need.any() else float("nan")


def compare(home, away) -> dict:
    """Problems new in ``away`` and gone from ``home`` (matched by kind, cue, mark, fixture),
    and each required mark's lowest lux where it is required in both (in the requirement's measure)."""
    hk = {_key(p) for p in home.problems}
    ak = {_key(p) for p in away.problems}
    worst = {}
    if home.lux is not None and away.lux is not None:
        for req in away.config.marks.requirements:
            if req.mark in home.lux.marks and req.mark in away.lux.marks:
                pick = {"horizontal": [0], "vertical": [1]}.get(req.measure, [0, 1])
                a = _lowest(home, req, pick)
                b = _lowest(away, req, pick)
                worst[req.mark] = {"home_min_lux": round(a, 3), "away_min_lux": round(b, 3)}
    return {
        "home_venue": home.venue,
        "new": [p.to_json() for p in away.problems if _key(p) not in hk],
        "gone": [p.to_json() for p in home.problems if _key(p) not in ak],
        "marks": worst,
    }
