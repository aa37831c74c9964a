"""Run every enabled check over plain inputs and collect one :class:`CheckReport`."""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import torch

from showrender.checks.config import ChecksConfig
from showrender.checks.dmx import dmx_faults, never_lit
from showrender.checks.images import ImageScan, flashes, overexposure, scan_images, washed_out
from showrender.checks.lux import LuxTable, mark_lux
from showrender.checks.marks import dark_stage, face_overexposure, face_stops, unlit_marks
from showrender.checks.moves import live_moves
from showrender.checks.problems import Problem, severity_rank
from showrender.checks.states import ShowStates
from showrender.pipeline.venue import Venue


@dataclass
class CheckReport:
    show: str
    venue: str
    problems: list[Problem]
    states: ShowStates
    lux: LuxTable | None = None
    scan: ImageScan | None = None
    config: ChecksConfig = field(default_factory=ChecksConfig)
    timings: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    tour: dict | None = None  # with --venue: what changed against the home venue (checks.tour)

    def summary(self) -> dict:
        by_sev = {s: 0 for s in ("error", "warning", "info")}
        by_kind: dict[str, int] = {}
        for p in self.problems:
            by_sev[p.severity] += 1
            by_kind[p.kind] = by_kind.get(p.kind, 0) + 1
        return {
            "problems": len(self.problems), "by_severity": by_sev, "by_kind": dict(sorted(by_kind.items())),
            "frames": self.states.frames, "fps": self.states.fps, "duration_s": round(self.states.duration_s, 6),
            "cues": len(self.states.cues),
            "rendered_frames": self.scan.rendered if self.scan else 0,
            "image_scale": (1.0 / self.scan.factor) if self.scan else None,
            "seconds": {k: round(v, 3) for k, v in self.timings.items()},
            "lux_statistic": self.lux.statistic if self.lux else None,
            "assumed_unshadowed": dict(self.lux.assumed) if self.lux else {},
            "warnings": self.warnings,
        }

    def to_json(self) -> dict:
        summary = self.summary()
        if self.tour is not None:
            summary["tour"] = self.tour
        return {"show": self.show, "venue": self.venue,
                "problems": [p.to_json() for p in self.problems], "summary": summary}

    def worst(self) -> str | None:
        return max((p.severity for p in self.problems), key=severity_rank, default=None)


def run_checks(venue: Venue, states: ShowStates, config: ChecksConfig | None = None, *,
               timeline=None, patch=None, models=None, visibility: dict | None = None,
               images: bool = True, check_gaps: bool = True, progress=None, recorded: bool = False) -> CheckReport:
    """Every enabled check of ``config`` (defaults when None).

    Args:
        venue: the loaded venue (full resolution).
        states: every frame's fixture states.
        timeline, patch, models: the DMX (a recording or the cue list's playback),
            the patched fixtures and their FixtureModels, for the DMX checks
            (skipped when ``timeline`` is None).
        visibility: mark -> light -> shadow factor, for marks the passes cannot show.
        images: run the image checks (overexposure, flash).
        check_gaps: look for DMX gaps (off for a cue list's playback, which has none).
        recorded: the show is a recording (live moves are the desk's, not this file's cues).
    """
    cfg = config or ChecksConfig()
    threads = torch.get_num_threads()
    if cfg.images.threads > 0:
        torch.set_num_threads(cfg.images.threads)
    try:
        return _run(venue, states, cfg, timeline, patch, models, visibility, images, check_gaps, progress, recorded)
    finally:
        torch.set_num_threads(threads)


def _run(venue, states, cfg, timeline, patch, models, visibility, images, check_gaps, progress,
         recorded=False) -> CheckReport:
    timings: dict[str, float] = {}
    problems: list[Problem] = []
    t = time.perf_counter()
    levels = states.levels()
    lux = mark_lux(venue, states, visibility)
    problems += unlit_marks(lux, states, cfg.marks)
    problems += dark_stage(lux, states, cfg.dark_stage, levels)
    problems += face_overexposure(lux, states, cfg.overexposure)
    timings["lux"] = time.perf_counter() - t
    t = time.perf_counter()
    positions = {l.id: l.position for l in venue.spec.lights}
    problems += live_moves(states, cfg.live_moves, levels, positions, recorded=recorded)
    timings["moves"] = time.perf_counter() - t
    t = time.perf_counter()
    if timeline is not None and patch is not None:
        spans = states.cues

        def cue_at(sec: float):
            f = int(sec * states.fps + 1e-9)
            for s in spans:
                if s.start <= f < s.stop:
                    return s.cue
            return spans[-1].cue if spans and f >= spans[-1].stop else None

        dmx_cfg = cfg.dmx if check_gaps else replace(cfg.dmx, max_gap_s=float("inf"))
        problems += dmx_faults(timeline, list(patch), models or {}, dmx_cfg, cue_at, states.duration_s)
    problems += never_lit(states, cfg.dmx, levels)
    timings["dmx"] = time.perf_counter() - t
    scan = None
    if images and (cfg.overexposure.enabled or cfg.flash.enabled):
        t = time.perf_counter()
        scan = scan_images(venue, states, cfg.images, cfg.flash, progress=progress,
                           highlight_level=cfg.overexposure.highlight_level)
        problems += overexposure(scan, states, cfg.overexposure, cfg.images)
        stops = face_stops(lux.total[:, :, 1], states.exposure_ev, cfg.overexposure.skin_reflectance)
        problems += washed_out(scan, states, cfg.overexposure, (stops, lux.marks))
        problems += flashes(scan, states, cfg.flash)
        timings["images"] = time.perf_counter() - t
    order = {s.cue: i for i, s in enumerate(states.cues)}
    problems.sort(key=lambda p: (p.start_s, order.get(p.cue, -1), p.kind, p.fixture or "", p.mark or ""))
    warnings = list(states.warnings)
    for light, pairs in lux.assumed.items():  # once per light, not per (mark, light) pair
        warnings.append(f"{light}: no shadow data (no distance map, and its pass does not show "
                        f"{', '.join(pairs)}): taken as unshadowed there")
    return CheckReport(states.name, venue.name, problems, states, lux, scan, cfg, timings, warnings)
