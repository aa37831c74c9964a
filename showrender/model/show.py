"""A show: venue, patch, a programmed cue list or a recorded timeline, render settings.

Plain data (FORMATS.md "Show file"); reading YAML is
:mod:`showrender.formats.show_yaml`'s business. Times are seconds, levels
are fractions 0..1 or DMX bytes 0..255, paths are absolute once read.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from showrender.model.look import Fog
from showrender.model.patch import PatchedFixture
from showrender.model.venue import Mark

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class FixtureLevels:
    """What one cue sets on one fixture.

    Physical terms (``None`` = not touched by this cue, so it tracks):
    ``intensity`` 0..1 dimmer, ``pan_deg``/``tilt_deg`` centred,
    ``aim`` a world point (a venue mark is resolved by the reader to the
    performer: the mark's position at its aim height, ``Mark.aim_point``;
    ``NAME@floor`` to the floor point; ``aim_mark`` keeps the text), ``color`` linear RGB, ``#rrggbb`` or a wheel slot name,
    ``zoom_deg`` full field angle, ``gobo`` a slot name (``open`` clears).
    ``dmx`` sets raw channels: 1-based offset within the fixture -> 0..255,
    applied after the physical terms.
    """

    intensity: float | None = None
    pan_deg: float | None = None
    tilt_deg: float | None = None
    aim: Vec3 | None = None
    aim_mark: str | None = None
    color: Vec3 | str | None = None
    zoom_deg: float | None = None
    gobo: str | None = None
    gobo_rotation_deg: float | None = None
    frost: float | None = None
    iris: float | None = None
    prism: bool | None = None
    strobe_hz: float | None = None
    dmx: dict[int, int] = field(default_factory=dict)


@dataclass(frozen=True)
class Cue:
    """One cue of a programmed list.

    ``number`` is the desk's cue number (decimals allowed: 12.5),
    shown as ``number_text``. The cue goes at its GO time; after ``delay``
    its transition starts: intensities rising take ``up`` seconds, falling
    ``down``, every other fading attribute ``move``; discrete attributes
    (wheels, shutter, prism) snap at the start. The next cue goes ``hold``
    seconds after the transition ends, or, with ``follow`` set,
    ``follow`` seconds after this cue's GO (auto-follow).
    ``line`` is the show file line, for messages.
    """

    number: float
    number_text: str
    label: str = ""
    up: float = 0.0
    down: float = 0.0
    move: float = 0.0
    delay: float = 0.0
    hold: float = 0.0
    follow: float | None = None
    levels: dict[str, FixtureLevels] = field(default_factory=dict)
    line: int | None = None
    effects: dict[str, Effect | None] = field(default_factory=dict)  # None stops the fixture's effect


@dataclass(frozen=True)
class Effect:
    """A movement effect on a fixture's pan and tilt, as a desk's effect engine runs it.

    From its cue's fade start until a later cue replaces or stops it, the
    beam traces ``shape`` (a closed curve, x and y in [-1, 1]) around the
    pan/tilt the cues give: ``width_deg`` of pan by ``height_deg`` of tilt
    (peak to peak), turned ``rotation_deg`` in the pan/tilt plane, once every
    ``period_s``, from ``phase_deg`` along the curve (fixtures given
    different phases spread out), backwards with ``reverse``.
    ``ratio`` is the lissajous shape's pan:tilt frequencies.
    """

    shape: str = "circle"
    width_deg: float = 20.0
    height_deg: float = 20.0
    period_s: float = 4.0
    phase_deg: float = 0.0
    rotation_deg: float = 0.0
    reverse: bool = False
    ratio: tuple[int, int] = (1, 2)


@dataclass(frozen=True)
class MediaSpec:
    """A projector's picture: a movie (decoded by show time) or a still image,
    used as the fixture's gobo. ``loop`` repeats a movie, else its last frame holds;
    ``start_s`` is the show time of the movie's first frame."""

    fixture: str
    path: Path
    loop: bool = True
    start_s: float = 0.0


@dataclass(frozen=True)
class VideoSettings:
    codec: str = "h264"          # h264 | hevc10 | prores
    crf: int = 18
    caption: bool = False


# render.fog_scale: the fraction of the width and height the fog is marched at (kernel/upsample.py)
FOG_SCALES = (1.0, 0.5, 0.25)
# Measured (docs/rendering.md): at 0.5 the Mitsuba fog case keeps 53 dB at 8 steps (52.7 at 1)
# for a quarter of the marched rays.
DEFAULT_FOG_SCALE = 0.5
# which images get a PNG preview beside their EXR (docs/show.md, "Frame writes"): a fade
# frame's PNG costs as much CPU as its EXR and the movie already shows every fade frame
PREVIEWS = ("holds", "all", "none")
DEFAULT_PREVIEWS = "holds"
DEFAULT_EXR_COMPRESSION = "zip"  # one of formats/exr.py's COMPRESSIONS (docs/show.md, "Frame writes")


@dataclass(frozen=True)
class RenderSettings:
    """How a show is rendered. ``min_hold_s``: a recorded state stable this long is a
    hold; ``shutter_deg``: exposure per frame as a shutter angle (360 = the whole frame);
    ``chunk_frames``: the most frames of one transition rendered as one independent chunk;
    ``motion_samples``: sub-frame samples averaged over each moving frame's exposure
    (motion blur of moves, spins and strobes; 1: none); ``caption``: where the cue and
    timecode are burnt in: ``movie``, ``previews`` (the PNGs), ``both`` or ``none``;
    ``fog_scale``: the fog term is marched at this fraction of the width and height
    (one of ``FOG_SCALES``) and upsampled guided by the depth;
    ``previews``: which images get a PNG preview beside their EXR: ``holds`` (each hold's
    still), ``all`` (every fade frame too) or ``none``; ``png`` is False only for ``none``."""

    fog_steps: int = 8
    seed: int = 0
    min_hold_s: float = 0.5
    shutter_deg: float = 360.0
    exr_compression: str = DEFAULT_EXR_COMPRESSION
    png: bool = True
    video: VideoSettings = VideoSettings()
    chunk_frames: int = 240
    cache_dtype: str = "auto"    # auto | float16 | float32
    motion_samples: int = 1
    caption: str = "none"        # movie | previews | both | none
    fog_scale: float = DEFAULT_FOG_SCALE
    previews: str = DEFAULT_PREVIEWS  # holds | all | none (render.png: false is none)


@dataclass(frozen=True)
class Section:
    """A section of the show file kept as written for the layer that validates it (the
    ``checks:`` section is the checks' own, :func:`showrender.checks.config.parse_checks`):
    its plain YAML data (None: not given) and the 1-based line of each of its fields,
    keyed by the field's path from the top of the file (``checks.marks[0].mark``)."""

    data: Any = None
    lines: Mapping[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class Show:
    """A validated show file. Exactly one of ``cues`` and ``timeline`` is set.

    ``marks`` are the venue's marks (read once with the venue, for the reader's ``aim``
    and the checks); ``checks`` is the ``checks:`` section as written, with its lines."""

    path: Path
    name: str
    venue: Path
    fps: float
    patch: tuple[PatchedFixture, ...]
    exposure_ev: float = 0.0
    fog: Fog | None = None
    cues: tuple[Cue, ...] = ()
    timeline: Path | None = None
    media: tuple[MediaSpec, ...] = ()
    render: RenderSettings = RenderSettings()
    marks: tuple[Mark, ...] = ()
    checks: Section = Section()
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class Segment:
    """A piece of the show's frame range: a ``hold`` (one still, shown for every frame
    in ``[start, stop)``) or a ``transition`` (every frame rendered) leading to cue
    ``cue``. Frame ``i`` is at show time ``i / fps``."""

    kind: str
    cue: str
    label: str
    start: int
    stop: int

    @property
    def frames(self) -> int:
        return self.stop - self.start
