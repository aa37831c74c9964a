"""GDTF fixture types (``.gdtf``: a zip of description.xml and resources, DIN SPEC 15800).

The archive is opened with bounds (member count, member and total sizes,
no absolute or ``..`` names) and a corrupt zip is one clear error.
description.xml is first parsed with defusedxml, refusing any DTD, so the
stdlib parser inside pygdtf only ever sees entity-free XML; pygdtf then
gives the fixture structure. Channel functions become OFL capabilities by
their GDTF attribute (Dimmer, Pan, ColorAdd_R, ColorSub_C, CTO, ColorN,
GoboN, GoboNPos, Zoom, FocusN, Iris, FrostN, PrismN, ShutterN,
ShutterNStrobe...); channel sets with a wheel slot index become
``WheelSlot`` ranges. Wheel slot images (``wheels/*.png``) become gobos:
``image`` is ``archive.gdtf#wheels/name.png`` with the bytes alongside.
The beam geometry gives flux, colour temperature and beam angle.
"""

from __future__ import annotations

import io
import re
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any

from defusedxml import ElementTree as SafeET
from defusedxml.common import DefusedXmlException

from showrender.errors import FormatError, NotMine
from showrender.dmx import color as col
from showrender.formats.registry import Format, registry
from showrender.model.fixture import (
    Capability,
    Channel,
    Entity,
    FixtureProfile,
    Mode,
    ModeChannel,
    Physical,
    Wheel,
    WheelSlot,
)

MAX_MEMBERS = 4096
MAX_MEMBER_BYTES = 32 * 1024 * 1024
MAX_TOTAL_BYTES = 256 * 1024 * 1024
MAX_DESCRIPTION_BYTES = 16 * 1024 * 1024

_ADD = {"R": "Red", "G": "Green", "B": "Blue", "W": "White", "A": "Amber", "UV": "UV", "C": "Cyan",
        "M": "Magenta", "Y": "Yellow", "WW": "Warm White", "CW": "Cold White", "L": "Lime", "LY": "Lime"}
_SUB = {"C": "Cyan", "M": "Magenta", "Y": "Yellow"}


class SafeZip:
    """A zip archive read with bounds; members are only ever read into memory."""

    def __init__(self, path: Path):
        self.path = path
        try:
            self.zf = zipfile.ZipFile(path)
        except (zipfile.BadZipFile, OSError, ValueError, EOFError) as err:
            raise FormatError(path, None, f"corrupt or unreadable zip archive ({err})") from None
        infos = self.zf.infolist()
        if len(infos) > MAX_MEMBERS:
            raise FormatError(path, None, f"archive has {len(infos)} members, more than {MAX_MEMBERS}")
        total = 0
        self.names = set()
        for info in infos:
            name = info.filename
            pure = PurePosixPath(name.replace("\\", "/"))
            if pure.is_absolute() or ".." in pure.parts or re.match(r"^[A-Za-z]:", name):
                raise FormatError(path, name, "archive member escapes the archive (absolute or '..' path)")
            if info.file_size > MAX_MEMBER_BYTES:
                raise FormatError(path, name, f"archive member of {info.file_size} bytes exceeds {MAX_MEMBER_BYTES}")
            total += info.file_size
            self.names.add(name)
        if total > MAX_TOTAL_BYTES:
            raise FormatError(path, None, f"archive expands to {total} bytes, more than {MAX_TOTAL_BYTES}")

    def read(self, name: str, limit: int = MAX_MEMBER_BYTES) -> bytes:
        try:
            with self.zf.open(name) as f:
                data = f.read(limit + 1)
        except (zipfile.BadZipFile, OSError, ValueError, EOFError, RuntimeError, NotImplementedError) as err:
            raise FormatError(self.path, name, f"corrupt archive member ({err})") from None
        if len(data) > limit:
            raise FormatError(self.path, name, f"archive member larger than {limit} bytes")
        return data


def _num(v: Any) -> float | None:
    v = getattr(v, "value", v)
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def _beam(geoms) -> Any:
    for g in geoms or []:
        if type(g).__name__ == "GeometryBeam":
            return g
        found = _beam(getattr(g, "geometries", None))
        if found is not None:
            return found
    return None


def _cie_to_hex(c) -> str | None:
    x, y = _num(getattr(c, "x", None)), _num(getattr(c, "y", None))
    if not x or not y:
        return None
    X, Z = x / y, (1 - x - y) / y
    rgb = [3.2404542 * X - 1.5371385 - 0.4985314 * Z,
           -0.9692660 * X + 1.8760108 + 0.0415560 * Z,
           0.0556434 * X - 0.2040259 + 1.0572252 * Z]
    rgb = [max(v, 0.0) for v in rgb]
    top = max(rgb) or 1.0
    return col.linear_to_hex(tuple(v / top for v in rgb))


class _Reader:
    def __init__(self, ft, archive: SafeZip, source: str):
        self.ft = ft
        self.zip = archive
        self.source = source
        self.lamp_k = None

    def wheels(self) -> dict[str, Wheel]:
        out = {}
        for w in getattr(self.ft, "wheels", []) or []:
            slots = []
            for s in getattr(w, "wheel_slots", []) or []:
                name = s.name or None
                media = getattr(s, "media_file_name", None)
                image = data = None
                if media is not None and getattr(media, "name", None):
                    member = f"wheels/{media.name}.{getattr(media, 'extension', None) or 'png'}"
                    if member in self.zip.names:
                        image, data = f"{self.source}#{member}", self.zip.read(member)
                facets = len(getattr(s, "facets", []) or [])
                hexc = _cie_to_hex(getattr(s, "color", None))
                if facets >= 2:
                    kind = "Prism"
                elif image is not None:
                    kind = "Gobo"
                elif name and name.lower() in ("open", "open/hole", "hole"):
                    kind = "Open"
                elif hexc and hexc != "#ffffff":
                    kind = "Color"
                else:
                    kind = "Open" if not name or "open" in name.lower() else "Gobo"
                slots.append(WheelSlot(type=kind, name=name, colors=(hexc,) if kind == "Color" else (),
                                       image=image, image_bytes=data, facets=facets if kind == "Prism" else None))
            if slots:
                out[w.name] = Wheel(w.name, tuple(slots))
        return out

    def capabilities(self, lc, nbytes: int, key: str) -> tuple[Capability, ...]:
        top = (1 << (8 * nbytes)) - 1
        funcs = list(getattr(lc, "channel_functions", []) or [])
        caps: list[Capability] = []
        starts = []
        for cf in funcs:
            v = self._dmx(cf.dmx_from, nbytes)
            starts.append(v)
        for i, cf in enumerate(funcs):
            lo = starts[i]
            later = [s for s in starts[i + 1:] if s > lo]
            hi = min(later) - 1 if later else top
            if caps and lo <= caps[-1].dmx_range[1]:
                continue  # GDTF allows several (mode-dependent) functions from one value: keep the first
            if hi < lo:
                continue
            if caps and lo > caps[-1].dmx_range[1] + 1:
                caps.append(Capability((caps[-1].dmx_range[1] + 1, lo - 1), "NoFunction"))
            elif not caps and lo > 0:
                caps.append(Capability((0, lo - 1), "NoFunction"))
            caps.extend(self.function(cf, lo, hi, nbytes))
        if not caps:
            return (Capability((0, top), "NoFunction"),)
        if caps[-1].dmx_range[1] < top:
            caps.append(Capability((caps[-1].dmx_range[1] + 1, top), "NoFunction"))
        return tuple(caps)

    @staticmethod
    def _dmx(value, nbytes: int) -> int:
        v = int(getattr(value, "value", 0) or 0)
        b = int(getattr(value, "byte_count", nbytes) or nbytes)
        shift = 8 * (nbytes - b)
        return v << shift if shift >= 0 else v >> -shift

    def function(self, cf, lo: int, hi: int, nbytes: int) -> list[Capability]:
        attr = str(getattr(cf, "attribute", "") or "")
        pf, pt = _num(cf.physical_from), _num(cf.physical_to)
        pf = 0.0 if pf is None else pf
        pt = 1.0 if pt is None else pt
        rng = (lo, hi)
        wheel = getattr(getattr(cf, "wheel", None), "str_link", None) or (str(cf.wheel) if getattr(cf, "wheel", None) else None)
        if wheel and wheel.startswith("WheelCollect"):
            wheel = None
        pct = (Entity(pf * 100, "%"), Entity(pt * 100, "%"))
        if attr == "Dimmer":
            return [Capability(rng, "Intensity", props={"brightness": pct})]
        if attr in ("Pan", "Tilt"):
            return [Capability(rng, attr, props={"angle": (Entity(pf, "deg"), Entity(pt, "deg"))})]
        m = re.fullmatch(r"Color(?:Add|RGB)_([A-Z]+)", attr)
        if m and m.group(1) in _ADD:
            return [Capability(rng, "ColorIntensity", props={"brightness": pct}, extra={"color": _ADD[m.group(1)]})]
        m = re.fullmatch(r"ColorSub_([CMY])", attr)
        if m:
            return [Capability(rng, "ColorIntensity", props={"brightness": pct}, extra={"color": _SUB[m.group(1)]})]
        if attr in ("CTO", "CTC"):
            lamp = self.lamp_k or 6500.0
            return [Capability(rng, "ColorTemperature", props={"colorTemperature": (
                Entity(lamp + (3200 - lamp) * pf, "K"), Entity(lamp + (3200 - lamp) * pt, "K"))})]
        if attr == "Zoom":
            return [Capability(rng, "Zoom", props={"angle": (Entity(pf, "deg"), Entity(pt, "deg"))})]
        if re.fullmatch(r"Focus\d*", attr):
            return [Capability(rng, "Focus", props={"distance": pct})]
        if attr == "Iris":
            return [Capability(rng, "Iris", props={"openPercent": pct})]
        if re.fullmatch(r"Frost\d*", attr):
            return [Capability(rng, "Frost", props={"frostIntensity": pct})]
        m = re.fullmatch(r"(Gobo|Color|Prism|AnimationWheel)(\d+)(WheelIndex|SelectSpin|SelectShake|SelectEffects)?", attr)
        if m and wheel:
            kind = "WheelShake" if m.group(3) == "SelectShake" else "WheelSlot"
            sets = [cs for cs in (getattr(cf, "channel_sets", []) or []) if getattr(cs, "wheel_slot_index", None)]
            if sets:
                return self.sets(sets, lo, hi, nbytes, kind, wheel)
            return [Capability(rng, "WheelSlot", extra={"wheel": wheel})]
        m = re.fullmatch(r"(Gobo|Prism|AnimationWheel)(\d+)Pos", attr)
        if m:
            target = f"{m.group(1)}{m.group(2)}"
            kind = "PrismRotation" if m.group(1) == "Prism" else "WheelSlotRotation"
            extra = {} if kind == "PrismRotation" else {"wheel": target}
            return [Capability(rng, kind, props={"angle": (Entity(pf, "deg"), Entity(pt, "deg"))}, extra=extra)]
        m = re.fullmatch(r"(Gobo|Prism|AnimationWheel)(\d+)PosRotate", attr)
        if m:
            target = f"{m.group(1)}{m.group(2)}"
            kind = "PrismRotation" if m.group(1) == "Prism" else "WheelSlotRotation"
            extra = {} if kind == "PrismRotation" else {"wheel": target}
            # GDTF angular speed in deg/s, positive counter-clockwise; OFL's Hz are positive clockwise
            return [Capability(rng, kind, props={"speed": (Entity(-pf / 360, "Hz"), Entity(-pt / 360, "Hz"))},
                               extra=extra)]
        if re.fullmatch(r"Shutter\d+", attr):
            name = " ".join(str(getattr(cs, "name", "") or "") for cs in (getattr(cf, "channel_sets", []) or [])).lower()
            effect = "Closed" if "closed" in name and "open" not in name else "Open"
            return [Capability(rng, "ShutterStrobe", extra={"shutterEffect": effect})]
        if re.fullmatch(r"Shutter\d+(Strobe|StrobeRandom|StrobePulse|StrobeRandomPulse|StrobePulseOpen|StrobePulseClose)", attr):
            return [Capability(rng, "ShutterStrobe", props={"speed": (Entity(pf, "Hz"), Entity(pt, "Hz"))},
                               extra={"shutterEffect": "Strobe", "randomTiming": "Random" in attr})]
        if attr in ("NoFeature", ""):
            return [Capability(rng, "NoFunction")]
        return [Capability(rng, "Generic", comment=attr)]

    def sets(self, sets, lo, hi, nbytes, kind, wheel) -> list[Capability]:
        out = []
        bounds = [max(lo, self._dmx(cs.dmx_from, nbytes)) for cs in sets]
        cur = lo
        for i, cs in enumerate(sets):
            a = max(bounds[i], cur)
            b = (bounds[i + 1] - 1) if i + 1 < len(sets) else hi
            b = min(b, hi)
            if b < a:
                continue
            if a > cur:
                out.append(Capability((cur, a - 1), "WheelSlot", props={"slotNumber": (Entity(float(sets[max(i - 1, 0)].wheel_slot_index)),) * 2},
                                      extra={"wheel": wheel}))
            n = float(cs.wheel_slot_index)
            out.append(Capability((a, b), kind, props={"slotNumber": (Entity(n), Entity(n))}, extra={"wheel": wheel}))
            cur = b + 1
        if cur <= hi:
            out.append(Capability((cur, hi), "NoFunction"))
        return out

    def profile(self) -> FixtureProfile:
        ft = self.ft
        beam = _beam(getattr(ft, "geometries", None))
        self.lamp_k = _num(getattr(beam, "color_temperature", None)) if beam is not None else None
        angle = _num(getattr(beam, "beam_angle", None)) if beam is not None else None
        flux = _num(getattr(beam, "luminous_flux", None)) if beam is not None else None
        wheels = self.wheels()
        channels: dict[str, Channel] = {}
        modes = []
        for mi, dm in enumerate(getattr(ft, "dmx_modes", []) or []):
            slots: dict[int, ModeChannel] = {}
            for ci, ch in enumerate(getattr(dm, "dmx_channels", []) or []):
                offsets = list(getattr(ch, "offset", None) or [])
                if not offsets or getattr(ch, "dmx_break", 1) not in (1, None, "Overwrite"):
                    continue  # virtual channel, or on another DMX break: not patched at this address
                if any(not isinstance(o, int) or not 1 <= o <= 512 for o in offsets):
                    raise FormatError(self.source, f"DMXModes[{mi}].DMXChannels[{ci}].Offset",
                                      f"expected offsets 1..512, found {offsets}")
                lcs = list(getattr(ch, "logical_channels", []) or [])
                key = f"{getattr(ch, 'name', None) or ch.attribute}" if lcs else f"{dm.name}:{ci}"
                key = f"{dm.name}/{key}"
                nbytes = len(offsets)
                caps = self.capabilities(lcs[0], nbytes, key) if lcs else (Capability((0, (1 << 8 * nbytes) - 1), "NoFunction"),)
                default = None
                dv = getattr(ch, "default", None)
                if dv is not None:
                    default = self._dmx(dv, nbytes)
                channels[key] = Channel(key=key, name=str(getattr(ch, "name", "") or getattr(lcs[0], "attribute", key)) if lcs else key,
                                        capabilities=caps, fine_keys=tuple(f"{key} fine{i or ''}" for i in range(nbytes - 1)),
                                        resolution=nbytes, default_value=default)
                for b, off in enumerate(offsets):
                    if off - 1 in slots:
                        raise FormatError(self.source, f"DMXModes[{mi}].DMXChannels[{ci}].Offset",
                                          f"offset {off} used twice in mode {dm.name!r}")
                    label = channels[key].name + ("" if b == 0 else " fine" if b == 1 else f" fine{b}")
                    slots[off - 1] = ModeChannel(offset=off - 1, channel=key, byte=b, label=label)
            size = max(slots) + 1 if slots else 0
            mode_slots = tuple(slots.get(i, ModeChannel(offset=i, channel=None)) for i in range(size))
            modes.append(Mode(name=str(dm.name), channels=mode_slots))
        if not modes:
            raise FormatError(self.source, "DMXModes", "the fixture type has no DMX modes")
        from showrender.formats.ofl_json import _ranges_from_channels

        physical = Physical(lumens=flux or None, color_temperature_k=self.lamp_k or None,
                            lens_deg=(angle, angle) if angle else None, **_ranges_from_channels(channels))
        zooms = [e.number for ch in channels.values() for c in ch.capabilities if c.type == "Zoom"
                 for e in c.props.get("angle", ())]
        if zooms:
            physical = Physical(**{**physical.__dict__, "lens_deg": (min(zooms), max(zooms))})
        return FixtureProfile(name=str(ft.name or ""), manufacturer=str(ft.manufacturer or ""), channels=channels,
                              modes=tuple(modes), wheels=wheels, physical=physical,
                              short_name=getattr(ft, "short_name", None), source=self.source, format="gdtf")


def read(path: str | Path, **_: Any) -> FixtureProfile:
    import pygdtf

    path = Path(path)
    if path.suffix.lower() != ".gdtf":
        raise NotMine()
    archive = SafeZip(path)
    if "description.xml" not in archive.names:
        raise FormatError(path, "description.xml", "a GDTF archive needs description.xml")
    data = archive.read("description.xml", MAX_DESCRIPTION_BYTES).rstrip(b"\x00")
    try:
        root = SafeET.fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except (LookupError, UnicodeError) as err:  # an XML declaration naming an unknown encoding
        raise FormatError(path, "description.xml", f"unreadable XML encoding ({err})") from None
    except DefusedXmlException as err:
        raise FormatError(path, "description.xml", f"refused unsafe XML ({type(err).__name__})") from None
    except SafeET.ParseError as err:
        raise FormatError(path, "description.xml", f"invalid XML at line {err.position[0]}: {err}") from None
    if root.tag != "GDTF" or root.find("FixtureType") is None:
        raise FormatError(path, "description.xml", f"expected <GDTF><FixtureType>, found <{root.tag}>")
    try:
        ft = pygdtf.FixtureType(dsc_file=io.BytesIO(data))
    except (ValueError, TypeError, AttributeError, KeyError, IndexError) as err:
        raise FormatError(path, "description.xml", f"not a fixture type pygdtf can read ({type(err).__name__}: {err})") from None
    try:
        return _Reader(ft, archive, str(path)).profile()
    except (ValueError, TypeError, AttributeError, KeyError, IndexError) as err:
        raise FormatError(path, "description.xml", f"unusable fixture type ({type(err).__name__}: {err})") from None


registry("profile").register(Format(
    name="gdtf",
    description="GDTF fixture type (DIN SPEC 15800)",
    extensions=(".gdtf",),
    read=read,
))
