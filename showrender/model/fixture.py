"""Fixture profiles: modes, channels, capabilities by DMX range, wheels, physical figures.

The vocabulary is the Open Fixture Library's (capability types such as
``Intensity``, ``Pan``, ``WheelSlot``; entities such as ``44deg`` or ``fast
CW``), because it is the richest of the three formats read here: the GDTF
and QLC+ readers translate into it. Plain data; the DMX -> physical
mapping lives in :mod:`showrender.dmx`.

DMX values of a capability are stored in the resolution the profile wrote
them in (``Channel.resolution`` bytes); :meth:`Channel.ranges_for` scales
them to the bytes a mode actually patches.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from showrender.errors import UnknownMode


@dataclass(frozen=True)
class Entity:
    """One physical value as a profile states it.

    ``number`` with ``unit`` (``deg``, ``%``, ``Hz``, ``rpm``, ``bpm``, ``K``,
    ``lm``, ``m``, ``s``, ``ms``, ``m^3/min`` or ``""`` for a bare number), or
    a ``keyword`` such as ``fast CW``, ``open``, ``narrow``.
    """

    number: float | None = None
    unit: str = ""
    keyword: str | None = None

    def __str__(self) -> str:
        if self.keyword is not None:
            return self.keyword
        n = f"{self.number:g}"
        return f"{n}{self.unit}"


@dataclass(frozen=True)
class Capability:
    """What a channel does over one DMX range (inclusive, in the channel's resolution).

    ``props`` maps a property (``angle``, ``speed``, ``brightness``,
    ``slotNumber``, ``colorTemperature``, ``openPercent``, ``frostIntensity``,
    ``distance``, ``shakeSpeed``, ``shakeAngle``, ...) to its value at the start
    and at the end of the range (equal for a constant property). ``extra``
    holds the non-ranged fields (``shutterEffect``, ``color``, ``wheel``,
    ``colors``, ``effectName``, ...). ``switch`` maps a switching-channel alias
    to the channel it stands for while this capability is active.
    """

    dmx_range: tuple[int, int]
    type: str
    props: dict[str, tuple[Entity, Entity]] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    switch: dict[str, str] = field(default_factory=dict)
    comment: str = ""

    def describe(self) -> str:
        parts = [self.type]
        for key in ("color", "shutterEffect", "wheel", "effectName"):
            if key in self.extra:
                parts.append(str(self.extra[key]))
        for name, (a, b) in self.props.items():
            parts.append(f"{name} {a}" if a == b else f"{name} {a}..{b}")
        return " ".join(parts)


@dataclass(frozen=True)
class Channel:
    """One function of a fixture, possibly spread over several DMX bytes.

    ``fine_keys`` name the fine byte(s), most significant first after the
    coarse byte; ``resolution`` is the number of bytes the capability ranges
    are written in (1 = 8 bit, 2 = 16 bit, 3 = 24 bit).
    """

    key: str
    name: str
    capabilities: tuple[Capability, ...]
    fine_keys: tuple[str, ...] = ()
    resolution: int = 1
    default_value: int | None = None
    highlight_value: int | None = None
    constant: bool = False
    precedence: str = "LTP"
    dimmer_curve: str = "linear"
    pixel: str | None = None

    @property
    def attribute(self) -> str:
        """A short label of what the channel controls (for listings)."""
        types: list[str] = []
        for cap in self.capabilities:
            label = cap.type
            if cap.type == "ColorIntensity":
                label = f"ColorIntensity({cap.extra.get('color')})"
            elif cap.type.startswith("Wheel") and cap.extra.get("wheel"):
                label = f"{cap.type}({cap.extra['wheel']})"
            if label not in types and cap.type != "NoFunction":
                types.append(label)
        return ", ".join(types) or "NoFunction"

    def ranges_for(self, mode_bytes: int) -> list[tuple[int, int, Capability]]:
        """Capability ranges scaled from the profile's resolution to ``mode_bytes``.

        Scaling down drops the low bytes (OFL's rule); scaling up fills the
        new low bytes of a range's end with 0xFF so ranges stay contiguous.
        """
        shift = 8 * (self.resolution - mode_bytes)
        out = []
        for cap in self.capabilities:
            lo, hi = cap.dmx_range
            if shift >= 0:
                lo, hi = lo >> shift, hi >> shift
            else:
                lo, hi = lo << -shift, (hi << -shift) | ((1 << -shift) - 1)
            out.append((lo, hi, cap))
        return out

    def default_for(self, mode_bytes: int) -> int:
        """The channel's default value at ``mode_bytes`` resolution (0 if none)."""
        if self.default_value is None:
            return 0
        shift = 8 * (self.resolution - mode_bytes)
        return self.default_value >> shift if shift >= 0 else self.default_value << -shift


@dataclass(frozen=True)
class ModeChannel:
    """One DMX slot of a mode.

    ``channel`` is the key of the (coarse) channel this slot belongs to and
    ``byte`` its significance (0 = coarse, 1 = fine, 2 = ultra fine). A
    switching slot has ``switch_alias`` set and ``channel`` is its default
    target; an unused slot has ``channel = None``.
    """

    offset: int
    channel: str | None
    byte: int = 0
    switch_alias: str | None = None
    switch_targets: tuple[str, ...] = ()
    switch_controller: str | None = None
    label: str | None = None

    @property
    def name(self) -> str:
        if self.label:
            return self.label
        return self.switch_alias or self.channel or "(unused)"


@dataclass(frozen=True)
class Mode:
    name: str
    channels: tuple[ModeChannel, ...]
    short_name: str | None = None
    physical: Physical | None = None

    @property
    def footprint(self) -> int:
        """Number of DMX addresses the mode occupies."""
        return len(self.channels)

    def bytes_of(self, channel_key: str) -> list[int]:
        """Offsets (0-based) of a channel's bytes in this mode, coarse first.

        A missing fine byte ends the list: a fine byte without its coarse
        byte is not composed into a value.
        """
        found: dict[int, int] = {}
        for mc in self.channels:
            if mc.channel == channel_key and mc.switch_alias is None:
                found.setdefault(mc.byte, mc.offset)
        out = []
        for b in range(len(found)):
            if b not in found:
                break
            out.append(found[b])
        return out


@dataclass(frozen=True)
class WheelSlot:
    """One slot of a wheel (1-based position on the wheel).

    ``type`` is OFL's slot type: Open, Closed, Color, Gobo, Prism, Iris,
    Frost, AnimationGoboStart, AnimationGoboEnd. ``colors`` are sRGB hex
    strings (two or more for a split colour). ``image`` is a resolved gobo
    image (a file path, or ``archive.gdtf#member`` for an image inside a
    GDTF), ``image_bytes`` its content where it came from an archive.
    """

    type: str
    name: str | None = None
    colors: tuple[str, ...] = ()
    color_temperature: Entity | None = None
    resource: str | None = None
    image: str | None = None
    image_bytes: bytes | None = field(default=None, repr=False, compare=False)
    facets: int | None = None
    open_percent: Entity | None = None
    frost_intensity: Entity | None = None

    @property
    def label(self) -> str:
        if self.name:
            return self.name
        if self.type == "Gobo" and self.resource:
            return self.resource.rsplit("/", 1)[-1]
        return self.type


@dataclass(frozen=True)
class Wheel:
    name: str
    slots: tuple[WheelSlot, ...]
    direction: str | None = None

    def slot(self, number: int) -> WheelSlot:
        """Slot by 1-based number; wheels are round, so numbers wrap."""
        return self.slots[(number - 1) % len(self.slots)]


@dataclass(frozen=True)
class Physical:
    """Physical figures; ``None`` where the profile does not state one."""

    lumens: float | None = None
    color_temperature_k: float | None = None
    lens_deg: tuple[float, float] | None = None
    bulb: str | None = None
    power_w: float | None = None
    weight_kg: float | None = None
    dimensions_mm: tuple[float, float, float] | None = None
    pan_range_deg: float | None = None
    tilt_range_deg: float | None = None

    def merged(self, override: Physical | None) -> Physical:
        """These figures with ``override``'s stated ones taking precedence."""
        if override is None:
            return self
        values = {}
        for name in self.__dataclass_fields__:
            mine, theirs = getattr(self, name), getattr(override, name)
            values[name] = theirs if theirs is not None else mine
        return Physical(**values)


@dataclass(frozen=True)
class FixtureProfile:
    """A fixture type as read from one profile file (or a built-in)."""

    name: str
    manufacturer: str
    channels: dict[str, Channel]
    modes: tuple[Mode, ...]
    wheels: dict[str, Wheel] = field(default_factory=dict)
    physical: Physical = field(default_factory=Physical)
    short_name: str | None = None
    categories: tuple[str, ...] = ()
    source: str = ""
    format: str = ""
    warnings: tuple[str, ...] = ()

    def mode(self, name: str | None) -> Mode:
        """A mode by name or short name (case-insensitive); the first mode when ``None``.

        Raises :class:`UnknownMode` naming the known modes.
        """
        if name is None:
            return self.modes[0]
        for mode in self.modes:
            if mode.name == name:
                return mode
        wanted = name.strip().lower()
        for mode in self.modes:
            if mode.name.lower() == wanted or (mode.short_name or "").lower() == wanted:
                return mode
        raise UnknownMode(self.label, name, self.mode_names())

    @property
    def label(self) -> str:
        """Manufacturer and name, as a person names the fixture type."""
        return f"{self.manufacturer} {self.name}".strip()

    def mode_names(self) -> list[str]:
        return [m.name for m in self.modes]

    def physical_for(self, mode: Mode) -> Physical:
        return self.physical.merged(mode.physical)
