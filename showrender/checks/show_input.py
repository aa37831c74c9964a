"""From a show file to the checks' plain inputs: frames of fixture states, spans of cues, DMX.

Uses the show loader and playback of :mod:`showrender.pipeline.show_render`
(``prepare``): a cue list is played through the same DMX pipeline as
``showrender render``, a recording is sampled at the show's fps; every
frame's DMX goes through the rig (fixture models, strobe integrated over
the exposure, spinning gobos) to one LightState per fixture. Runs of equal
DMX that nothing animates are taken once and repeated.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from showrender.checks.config import ChecksConfig, parse_checks
from showrender.checks.states import CueSpan, FixtureInfo, ShowStates, StatesBuilder
from showrender.model.show import Show
from showrender.model.timeline import Frame, Timeline


def checks_config(show: Show, marks: set[str] | None = None) -> ChecksConfig:
    """The show file's ``checks:`` section as a ChecksConfig, validated here and only here;
    errors name the line the show reader kept. ``marks``: the mark names a requirement
    may name (default: the show's venue's)."""
    from showrender.errors import FormatError
    from showrender.formats.yaml_fields import located

    if marks is None:
        marks = {m.name for m in show.marks}
    try:
        return parse_checks(show.checks.data, str(show.path), marks)
    except FormatError as err:
        if err.field:
            raise FormatError(show.path, located(show.checks.lines, err.field), err.detail) from None
        raise


def resolve_in_venue(show: Show, venue: Path) -> Show:
    """The show moved to another venue: ``aim`` marks re-solved at that venue's marks."""
    from showrender.errors import ShowrenderError
    from showrender.formats.venue_json import read_venue_json

    from showrender.model.venue import mark_aim_name

    spec = read_venue_json(venue)
    marks = {m.name: m for m in spec.marks}
    cues = []
    for cue in show.cues:
        levels = {}
        for fid, lv in cue.levels.items():
            if lv.aim_mark is not None:
                name, at_floor = mark_aim_name(lv.aim_mark)
                if name not in marks:
                    raise ShowrenderError(f"{venue}: no mark {name!r}, which cue {cue.number_text} aims {fid} at")
                lv = dataclasses.replace(lv, aim=marks[name].aim_point(bool(at_floor)))
            levels[fid] = lv
        cues.append(dataclasses.replace(cue, levels=levels))
    return dataclasses.replace(show, venue=venue, marks=spec.marks, cues=tuple(cues))


def open_gobo_cues(show: Show, prep) -> list[str]:
    """One line per cue level that asks for a gobo the render cannot show: a slot of the
    fixture's wheel with no image in its profile and none of its name in the venue's gobos
    (the render shows an open beam there: the pattern the desk will project is unknown).
    Each names the show file, the cue's line, the cue, the fixture, the gobo and the venue's
    gobos, so ``show check`` says it before a render."""
    from showrender.dmx.model import imageless_gobo_slots

    venue_gobos = set(prep.venue.spec.gobos)
    known = ", ".join(sorted(venue_gobos)) or "none"
    profile_of = {fx.id: fx.profile for fx in show.patch}
    out = []
    for cue in show.cues:
        for fid, lv in cue.levels.items():
            model = prep.rig.models.get(fid)
            if lv.gobo is None or model is None or lv.gobo in venue_gobos:
                continue
            wanted = lv.gobo.strip().lower()
            if any(label.lower() == wanted for _, _, label in imageless_gobo_slots(model.profile)):
                where = f"{show.path}: line {cue.line}" if cue.line else str(show.path)
                out.append(f"{where}: cue {cue.number_text}: {fid}: gobo {lv.gobo!r} has no image (not in "
                           f"{profile_of.get(fid, 'its profile')} nor the "
                           f"venue's gobos: {known}): it renders as an open beam; add \"{lv.gobo}\": "
                           f"\"gobos/<file>.png\" to venue.json's gobos or pick another")
    return out


def cue_spans(segments) -> list[CueSpan]:
    """Consecutive segments of one cue (its incoming transition, then its hold) as one span."""
    spans: list[CueSpan] = []
    for seg in segments:
        if spans and spans[-1].cue == seg.cue and spans[-1].stop == seg.start:
            last = spans[-1]
            hold = last.hold_start
            if seg.kind == "hold" and hold is None:
                hold = seg.start
            spans[-1] = dataclasses.replace(last, stop=seg.stop, hold_start=hold, label=last.label or seg.label)
        else:
            spans.append(CueSpan(seg.cue, seg.label, seg.start, seg.stop, seg.start if seg.kind == "hold" else None))
    return [s if s.hold_start is not None else dataclasses.replace(s, hold_start=s.stop) for s in spans]


def show_states(prep, progress=None, dmx=None) -> tuple[ShowStates, object]:
    """Every frame of a prepared show, and the DMX that produced it: for a cue list a
    timeline of one frame per change; for a recording the recording itself (a ``.showrec``
    open for streaming), or with ``dmx`` given, a :class:`~showrender.checks.dmx.DmxScan`
    already fed every frame.

    ``dmx``: (patch, models, DmxConfig) for a recording: the hold split (when ``prepare``
    left it, ``RenderOptions(split=False)``), the per-frame states and the DMX-fault scan
    then share **one** decode of the file, where each used to read it again."""
    from showrender.pipeline.playback import open_timeline, split_states

    show, rig = prep.show, prep.rig
    pass_cd = {l.id: l.pass_intensity for l in prep.venue.spec.lights}
    from showrender.profiles import raw_channels

    # a raw channel block (a fixture whose definition is missing) has no known light: its
    # model has no dimmer, so it read as full on whatever its DMX, and lit every blackout
    fixtures = [FixtureInfo(fx.id, fx.light if fx.light in pass_cd else None, emits=raw_channels(fx.profile) is None)
                for fx in show.patch]
    builder = StatesBuilder(prep.fps, fixtures, show.fog, show.exposure_ev, show.name)
    dark = {f.id for f in fixtures if not f.emits}
    frames: list[Frame] = []
    scan = None
    state_at = prep.state_at
    if not show.cues and dmx is not None and hasattr(prep.source, "tap"):
        from showrender.checks.dmx import DmxScan

        scan = DmxScan(*dmx)
        prep.source.tap = scan.add

    def frame_levels():
        """The frames' DMX in order, each turned into its states as it passes."""
        prev, live = None, True
        for i in range(prep.frame_count):
            t = i / prep.fps
            levels = state_at(t)
            if prev is not None and not live and levels == prev:
                builder.repeat()
                yield levels
                continue
            if levels != prev and show.cues:
                frames.extend(Frame(int(round(t * 1e6)), u, bytes(s), source="showrender:playback")
                              for u, s in sorted(levels.items()))
            prev, live = levels, rig.is_live(levels)
            _add_frame(builder, rig, show, pass_cd, levels, t, dark)
            if progress is not None and i % 2000 == 0:
                progress(i, prep.frame_count)
            yield levels

    if not show.cues and not prep.segments and prep.frame_count:
        # the hold split of the same pass (prepare left it to us), over the patched slots
        spans = [(fx.universe, fx.address - 1, fx.address - 1 + rig.models[fx.id].mode.footprint) for fx in show.patch]
        prep.segments = split_states(frame_levels(), prep.fps, show.render.min_hold_s,
                                     lambda state: tuple(state[u][a:b] for u, a, b in spans))
        prep.warnings += getattr(getattr(prep.source, "timeline", None), "warnings", [])
    else:
        for _ in frame_levels():
            pass
    if scan is not None:
        prep.source.drain()
        prep.source.tap = None
        scan.markers = prep.source.gaps
        scan.counts = prep.source.counts
    result = builder.build(cue_spans(prep.segments))
    result.warnings = list(prep.warnings)
    if show.cues:
        return result, Timeline(frames=frames)
    return result, (scan if scan is not None else open_timeline(show.timeline))


def _add_frame(builder: StatesBuilder, rig, show: Show, pass_cd: dict, levels, t: float,
               dark: set[str] = frozenset()) -> None:
    """One frame's DMX through the rig to every fixture's state, output and strobe rate;
    the fixtures in ``dark`` (raw channel blocks) stay off."""
    look = rig.look(levels, t)
    states, out, strobe = {}, {}, {}
    for fx in show.patch:
        if fx.id in dark:
            continue
        beam = rig.beam(fx.id, rig.fixture_slots(levels, fx))
        if beam.shutter == "strobe" and beam.intensity > 0 and beam.strobe_hz:
            strobe[fx.id] = float(beam.strobe_hz)
        if fx.light in look.lights:
            state = look.lights[fx.light]
            full = beam.output_cd / pass_cd[fx.light]
        else:  # not in this venue: its output as a fraction, for the DMX and move checks
            state = beam.to_light_state(1.0, t)
            state = dataclasses.replace(state, intensity=state.intensity / max(beam.output_cd, 1e-30))
            full = 1.0
        states[fx.id] = state
        out[fx.id] = state.intensity / full * max(state.color) if full > 0 else 0.0
    builder.add(states, out, strobe)


def load_for_check(show_path: Path, venue: Path | None = None, allow_outside: bool = False):
    """(show, prepared, states, timeline, config) for ``showrender check``; ``allow_outside``:
    paths outside the show's folder tree are allowed (``--allow-outside``, as for ``render``)."""
    from showrender.formats.show_yaml import read_show
    from showrender.pipeline.show_render import RenderOptions, prepare

    show = read_show(show_path, allow_outside=allow_outside)
    if venue is not None:
        show = resolve_in_venue(show, Path(venue).resolve())
    prep = prepare(show, RenderOptions(progress=False, split=False))
    config = checks_config(show)
    dmx = (list(show.patch), prep.rig.models, config.dmx) if show.timeline is not None else None
    states, timeline = show_states(prep, dmx=dmx)
    states.warnings += open_gobo_cues(show, prep)
    return show, prep, states, timeline, config


def duration_text(seconds: float) -> str:
    return f"{math.floor(seconds / 60)}:{seconds % 60:06.3f}"
