"""GDTF fixture types (``.gdtf``: a zip of description.xml and resources, DIN SPEC 15800).

Reading, in order:

1. The archive is opened with bounds (member count, member and total sizes
   from the zip directory, checked before any member is inflated; no
   absolute or ``..`` names); a corrupt zip or member is one clear error.
2. description.xml is parsed with defusedxml, refusing any DTD, so the stdlib
   parser inside pygdtf only ever sees entity-free XML.
3. Every number that sizes something (DMX offsets, breaks, DMX values and
   their byte counts, geometry nesting) is checked against its limit
   (:data:`MAX_OFFSET` ...) before pygdtf sees the file: pygdtf builds lists
   as long as the largest offset it meets.
4. pygdtf parses the fixture type without its DMX modes (its per-mode
   geometry expansion deep-copies every channel per geometry reference and
   took 34 s for a 165-mode pixel bar); each mode's DMX channels are parsed
   with pygdtf's ``DmxChannel`` and instantiated per geometry reference here,
   without copies.
5. Channel functions become OFL capabilities by their GDTF attribute, with
   physical values read in the unit the GDTF attribute definitions (annex A
   of DIN SPEC 15800, as shipped with pygdtf) give the attribute: ``CTO``
   6000..3200 is kelvin, ``Pan`` -270..270 degrees, ``Dimmer`` 0..1 a
   fraction. A physical range the file leaves unset (PhysicalFrom =
   PhysicalTo, or the 0..1 defaults on an attribute with a physical unit) is
   unknown: the capability is given in percent of the fixture's range (or as
   ``slow``/``fast``), so the model's documented defaults apply, and the
   profile carries a warning.

Wheel slot images (``wheels/*.png``) become gobos: ``image`` is
``archive.gdtf#wheels/name.png`` with the bytes alongside; slots without
media are open (``Open``, ``No function``, unnamed, white on a colour
wheel), prisms, colours, or named gobos without an image.
"""

from __future__ import annotations

import hashlib
import io
import math
import re
import zipfile
import zlib
from collections import OrderedDict, defaultdict, deque
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path, PurePosixPath
from typing import Any
from xml.etree.ElementTree import Element, tostring

from defusedxml import ElementTree as SafeET
from defusedxml.common import DefusedXmlException

from showrender.dmx import color as col
from showrender.errors import FormatError, NotMine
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
#: DMX offsets (and geometry-reference break offsets) live in one universe.
MAX_OFFSET = 512
#: Bytes of one DMX channel (coarse, fine, ultra, uber) and of a DMX value.
MAX_CHANNEL_BYTES = 4
#: DMX breaks a fixture type may use (real files use 1 to 4).
MAX_BREAK = 64
#: Channels one mode may instantiate across its geometry references (virtual ones included).
MAX_MODE_INSTANCES = 8192
#: Nesting depth of the geometry tree (pygdtf parses it recursively).
MAX_GEOMETRY_DEPTH = 64
#: Geometries of a fixture type (the Astera pixel bar has 446) and DMX modes (it has 165):
#: every mode walks the geometry tree once.
MAX_GEOMETRIES = 16384
MAX_MODES = 1024

_ADD = {"R": "Red", "G": "Green", "B": "Blue", "W": "White", "A": "Amber", "UV": "UV", "C": "Cyan",
        "M": "Magenta", "Y": "Yellow", "WW": "Warm White", "CW": "Cold White", "L": "Lime", "LY": "Lime",
        # GDTF's mixed-hue emitters, named by the nearest emitter the model knows (CIE x,y of annex A)
        "RY": "Amber", "GY": "Lime", "GC": "Cyan", "BC": "Cyan", "BM": "Indigo", "RM": "Magenta",
        # GDTF 1.1/1.2 ColorRGB_* names
        "RED": "Red", "GREEN": "Green", "BLUE": "Blue", "CYAN": "Cyan", "MAGENTA": "Magenta",
        "YELLOW": "Yellow", "WHITE": "White", "AMBER": "Amber", "LIME": "Lime"}
_SUB = {"C": "Cyan", "M": "Magenta", "Y": "Yellow", "CYAN": "Cyan", "MAGENTA": "Magenta", "YELLOW": "Yellow"}


_OPEN_WORDS = re.compile(r"\b(open|on|hole|no\s*function|no\s*strobe|strobe\s*off|empty)\b", re.I)
_CLOSED_WORDS = re.compile(r"\b(closed?|off|blackout|dark)\b", re.I)
_PRISM_OUT = re.compile(r"\b(open|hole|no\s*prism|prism\s*(off|out)|empty|no\s*function)\b", re.I)
_FACETS = re.compile(r"\b([2-9]|1\d)\s*-?\s*(?:x\s*)?fac(?:et|e)s?\b", re.I)
_STROBE_WORDS = re.compile(r"puls|strob|random|flash|fps|hz\b|slow|fast|ramp|lightning|burst", re.I)


class SafeZip:
    """A zip archive read with bounds; members are only ever read into memory."""

    def __init__(self, path: Path):
        self.path = path
        try:
            self.zf = zipfile.ZipFile(path)
        except (zipfile.BadZipFile, OSError, ValueError, EOFError, zlib.error) as err:
            raise FormatError(path, None, f"corrupt or unreadable zip archive ({err})") from None
        infos = self.zf.infolist()
        if len(infos) > MAX_MEMBERS:
            raise FormatError(path, None, f"archive has {len(infos)} members, more than the limit of {MAX_MEMBERS}")
        total = 0
        self.names = set()
        for info in infos:
            name = info.filename
            pure = PurePosixPath(name.replace("\\", "/"))
            if pure.is_absolute() or ".." in pure.parts or re.match(r"^[A-Za-z]:", name):
                raise FormatError(path, name, "archive member escapes the archive (absolute or '..' path)")
            if info.file_size > MAX_MEMBER_BYTES:
                raise FormatError(path, name, f"archive member inflates to {info.file_size} bytes, more than the "
                                              f"limit of {MAX_MEMBER_BYTES} (showrender.formats.gdtf.MAX_MEMBER_BYTES)")
            total += info.file_size
            self.names.add(name)
        if total > MAX_TOTAL_BYTES:
            raise FormatError(path, None, f"archive inflates to {total} bytes, more than the limit of "
                                          f"{MAX_TOTAL_BYTES} (showrender.formats.gdtf.MAX_TOTAL_BYTES)")

    def read(self, name: str, limit: int = MAX_MEMBER_BYTES) -> bytes:
        """A member's bytes; never more than ``limit`` + 1 bytes are inflated, whatever its header says."""
        try:
            with self.zf.open(name) as f:
                data = f.read(limit + 1)
        except (zipfile.BadZipFile, OSError, ValueError, EOFError, RuntimeError, NotImplementedError,
                zlib.error) as err:
            raise FormatError(self.path, name, f"corrupt archive member ({type(err).__name__}: {err})") from None
        if len(data) > limit:
            raise FormatError(self.path, name, f"archive member larger than the limit of {limit} bytes")
        return data


# -- bounds, checked on the XML before pygdtf ----------------------------------

_DMX_VALUE = re.compile(r"\s*(?:none|(\d{1,10})(?:/(\d{1,3}))?)\s*", re.I)


def _check_address(path, field: str, text: str | None) -> None:
    if text is None:
        return
    parts = text.strip().split(".")
    if len(parts) > 2 or not all(re.fullmatch(r"\d{1,6}", p) for p in parts) or not (
            1 <= int(parts[-1]) <= MAX_OFFSET):
        raise FormatError(path, field, f"expected a DMX address 1..{MAX_OFFSET} (one universe, "
                                       f"showrender.formats.gdtf.MAX_OFFSET), found {text[:40]!r}")


def check_bounds(root: Element, path) -> None:
    """Refuse sizes that would make pygdtf (or this reader) allocate without bound.

    Checks every DMXChannel ``Offset`` (1..``MAX_OFFSET``, at most
    ``MAX_CHANNEL_BYTES`` bytes), ``DMXBreak`` (1..``MAX_BREAK``), DMX values
    and the geometry nesting depth; DMX values (``Default``, ``DMXFrom``) are
    checked as each channel is parsed (:func:`_dmx_value`). Raises
    :class:`FormatError` naming the field and the limit.
    """
    ft = root.find("FixtureType")
    modes = ft.find("DMXModes") if ft is not None else None
    mode_list = modes.findall("DMXMode") if modes is not None else []
    if len(mode_list) > MAX_MODES:
        raise FormatError(path, "DMXModes", f"{len(mode_list)} DMX modes, more than the limit of {MAX_MODES} "
                                            "(showrender.formats.gdtf.MAX_MODES)")
    for mi, mode in enumerate(mode_list):
        mname = mode.get("Name") or str(mi)
        for ci, ch in enumerate(mode.iter("DMXChannel")):
            where = f"DMXMode {mname!r} DMXChannel {ci + 1}"
            off = ch.get("Offset")
            if off is not None and off.strip() not in ("", "None"):
                parts = off.split(",")
                if len(parts) > MAX_CHANNEL_BYTES:
                    raise FormatError(path, f"{where} Offset", f"expected at most {MAX_CHANNEL_BYTES} offsets "
                                                               f"(coarse..uber), found {len(parts)}")
                for p in parts:
                    if not re.fullmatch(r"\s*\d{1,9}\s*", p) or not 1 <= int(p) <= MAX_OFFSET:
                        raise FormatError(path, f"{where} Offset",
                                          f"expected DMX offsets 1..{MAX_OFFSET} (one universe, the limit "
                                          f"showrender.formats.gdtf.MAX_OFFSET), found {p.strip()[:40]!r}")
            brk = ch.get("DMXBreak")
            if brk is not None and brk != "Overwrite":
                if not re.fullmatch(r"\s*\d{1,9}\s*", brk) or not 1 <= int(brk) <= MAX_BREAK:
                    raise FormatError(path, f"{where} DMXBreak", f"expected a DMX break 1..{MAX_BREAK} or "
                                                                 f"'Overwrite', found {brk[:40]!r}")
    geoms = ft.find("Geometries") if ft is not None else None
    if geoms is None:
        return
    stack = [(g, 1) for g in geoms]
    count = 0
    while stack:
        g, depth = stack.pop()
        count += 1
        if count > MAX_GEOMETRIES:
            raise FormatError(path, "Geometries", f"more than the limit of {MAX_GEOMETRIES} geometries "
                                                  "(showrender.formats.gdtf.MAX_GEOMETRIES)")
        if depth > MAX_GEOMETRY_DEPTH:
            raise FormatError(path, "Geometries", f"geometry tree nested deeper than the limit of {MAX_GEOMETRY_DEPTH}")
        if g.tag == "GeometryReference":
            for b in g.findall("Break"):
                _check_address(path, f"GeometryReference {g.get('Name')!r} Break DMXOffset", b.get("DMXOffset"))
                brk = b.get("DMXBreak")
                if brk is not None and (not re.fullmatch(r"\s*\d{1,9}\s*", brk) or not 1 <= int(brk) <= MAX_BREAK):
                    raise FormatError(path, f"GeometryReference {g.get('Name')!r} Break DMXBreak",
                                      f"expected a DMX break 1..{MAX_BREAK}, found {brk[:40]!r}")
        stack.extend((c, depth + 1) for c in g if c.tag not in ("Break",))


# -- physical units of GDTF attributes ----------------------------------------


def _annex_key(attribute: str) -> str:
    """``Gobo2PosRotate`` -> ``Gobo(n)PosRotate``: the name annex A writes for a numbered attribute."""
    count = [0]

    def sub(_m):
        count[0] += 1
        return "(n)" if count[0] == 1 else "(m)"
    return re.sub(r"\d+", sub, attribute)


@lru_cache(maxsize=None)
def _unit_table() -> dict[str, str]:
    """Annex A attribute name (``Gobo(n)Pos``) -> physical unit, from the GDTF attribute definitions."""
    try:
        from pygdtf.utils.attribute_definitions_data import ANNEX_ATTRIBUTE_DEFINITIONS
        defs = ANNEX_ATTRIBUTE_DEFINITIONS.get("attributes", [])
    except ImportError:  # an older pygdtf: the entries below cover the attributes mapped here
        defs = []
    table = {"Pan": "Angle", "Tilt": "Angle", "Zoom": "Angle", "CTO": "Temperature", "CTC": "Temperature",
             "CTB": "Temperature", "HSB_Hue": "Angle", "HSB_Saturation": "Percent", "HSB_Brightness": "Percent",
             "Gobo(n)Pos": "Angle", "Gobo(n)PosRotate": "AngularSpeed", "Prism(n)PosRotate": "AngularSpeed",
             "AnimationWheel(n)PosRotate": "AngularSpeed", "Color(n)WheelSpin": "AngularSpeed",
             "Gobo(n)WheelSpin": "AngularSpeed", "StrobeFrequency": "Frequency"}
    for kind in ("", "Pulse", "PulseClose", "PulseOpen", "Random", "RandomPulse", "RandomPulseClose",
                 "RandomPulseOpen", "Effect"):
        table[f"Shutter(n)Strobe{kind}"] = "Frequency"
    for d in defs:
        table[str(d.get("name") or "")] = str(d.get("physical_unit") or "None")
    return table


def physical_unit(attribute: str) -> str:
    """The GDTF physical unit of an attribute (``Angle``, ``Temperature``, ``Frequency``, ``None``...)."""
    table = _unit_table()
    return table.get(attribute) or table.get(_annex_key(attribute)) or "None"


def _num(v: Any) -> float | None:
    v = getattr(v, "value", v)
    try:
        f = float(v)
    except (TypeError, ValueError, OverflowError):
        return None
    return f if math.isfinite(f) else None


def _unset(pf: float, pt: float) -> bool:
    """A physical range the file left at GDTF's defaults: it says nothing about the fixture."""
    return pf == pt or (min(pf, pt), max(pf, pt)) == (0.0, 1.0)


def _cie_to_hex(x: float | None, y: float | None) -> str | None:
    if not x or not y:
        return None
    X, Z = x / y, (1 - x - y) / y
    rgb = [3.2404542 * X - 1.5371385 - 0.4985314 * Z,
           -0.9692660 * X + 1.8760108 + 0.0415560 * Z,
           0.0556434 * X - 0.2040259 + 1.0572252 * Z]
    rgb = [max(v, 0.0) for v in rgb]
    top = max(rgb) or 1.0
    return col.linear_to_hex(tuple(v / top for v in rgb))


@dataclass(frozen=True)
class _Dmx:
    """A GDTF DMX value: ``value`` written in ``byte_count`` bytes (``128/1``)."""

    value: int = 0
    byte_count: int = 1


def _part_of(cap: Capability, a: int, b: int) -> Capability:
    """``cap`` over the part ``a``..``b`` of its DMX range, its ranged numbers taken at the part's ends."""
    lo, hi = cap.dmx_range
    props = {}
    for key, (ea, eb) in cap.props.items():
        if ea.number is not None and eb.number is not None and ea.unit == eb.unit and hi > lo:
            at = [ea.number + (eb.number - ea.number) * (v - lo) / (hi - lo) for v in (a, b)]
            ea, eb = Entity(at[0], ea.unit), Entity(at[1], eb.unit)
        props[key] = (ea, eb)
    return replace(cap, dmx_range=(a, b), props=props)


def _dmx_value(text: str | None) -> _Dmx | None:
    """``'128/1'`` -> _Dmx; None for absent or ``None``.

    Raises ValueError for anything else, a byte count over ``MAX_CHANNEL_BYTES``
    or a value that does not fit its bytes (the caller names the field).
    """
    if text is None:
        return None
    m = _DMX_VALUE.fullmatch(text)
    if m is None or (m.group(2) is not None and not 1 <= int(m.group(2)) <= MAX_CHANNEL_BYTES):
        raise ValueError(f"expected a DMX value like '128/1' (at most {MAX_CHANNEL_BYTES} bytes), found {text[:40]!r}")
    if m.group(1) is None:
        return None
    value, nbytes = int(m.group(1)), int(m.group(2) or 1)
    if value >= 1 << (8 * nbytes):
        raise ValueError(f"DMX value {value} does not fit in {nbytes} byte(s)")
    return _Dmx(value, nbytes)


@dataclass
class _Set:
    name: str
    dmx_from: _Dmx
    physical_from: float | None
    physical_to: float | None
    wheel_slot_index: int | None


@dataclass
class _Function:
    name: str
    attribute: str
    dmx_from: _Dmx
    default: _Dmx | None
    physical_from: float | None
    physical_to: float | None
    wheel: str | None
    channel_sets: list[_Set]


@dataclass
class _Logical:
    attribute: str
    channel_functions: list[_Function]


@dataclass
class _Chan:
    """A DMXChannel as written (a template where geometry references instantiate it)."""

    geometry: str | None
    offset: list[int] | None
    dmx_break: int | str
    default: _Dmx | None
    attribute: str
    logical_channels: list[_Logical]
    content: tuple  # what the capabilities are built from, to share them between equal channels
    content_id: int = -1


def _parse_channel(el: Element) -> _Chan:
    """One DMXChannel element (GDTF 1.0 to 1.2) to plain data.

    The DMX channel's own ``Default`` (GDTF 1.0/1.1) gives way to the ``Default`` of
    its ``InitialFunction`` (1.2, ``Channel.LogicalChannel.Function``); the attribute
    is that of the initial function's logical channel, else the first one's.
    """
    offset_text = (el.get("Offset") or "").strip()
    offset = [int(p) for p in offset_text.split(",")] if offset_text and offset_text != "None" else None
    brk_text = el.get("DMXBreak")
    dmx_break: int | str = "Overwrite" if brk_text == "Overwrite" else int(brk_text or 1)
    logicals = []
    content = []
    for lc in el.findall("LogicalChannel"):
        funcs = []
        for cf in lc.findall("ChannelFunction"):
            sets = []
            for cs in cf.findall("ChannelSet"):
                wsi = cs.get("WheelSlotIndex")
                sets.append(_Set(cs.get("Name") or "", _dmx_value(cs.get("DMXFrom")) or _Dmx(),
                                 _num(cs.get("PhysicalFrom")), _num(cs.get("PhysicalTo")),
                                 int(wsi) if wsi and wsi.strip().isdigit() and int(wsi) > 0 else None))
            funcs.append(_Function(cf.get("Name") or "", cf.get("Attribute") or "NoFeature",
                                   _dmx_value(cf.get("DMXFrom")) or _Dmx(), _dmx_value(cf.get("Default")),
                                   _num(cf.get("PhysicalFrom")), _num(cf.get("PhysicalTo")),
                                   cf.get("Wheel") or None, sets))
            content.append((cf.get("Name"), cf.get("Attribute"), cf.get("DMXFrom"), cf.get("PhysicalFrom"),
                            cf.get("PhysicalTo"), cf.get("Wheel"),
                            tuple((cs.name, cs.dmx_from, cs.physical_from, cs.physical_to, cs.wheel_slot_index)
                                  for cs in sets)))
        logicals.append(_Logical(lc.get("Attribute") or "NoFeature", funcs))
        content.append(("|", lc.get("Attribute")))
    if not logicals:
        logicals = [_Logical("NoFeature", [])]
    default = _dmx_value(el.get("Default"))
    attribute = logicals[0].attribute
    initial = el.get("InitialFunction")
    if initial:
        parts = initial.rsplit(".", 2)
        for lc in logicals:
            for cf in lc.channel_functions:
                if parts[-1] == cf.name and (len(parts) < 2 or parts[-2] == lc.attribute):
                    default = cf.default if cf.default is not None else default
                    attribute = lc.attribute
    elif default is None and logicals[0].channel_functions:
        default = logicals[0].channel_functions[0].default
    return _Chan(el.get("Geometry"), offset, dmx_break, default, attribute, logicals, tuple(content))


def _mode_channels(source, mode_name: str, el: Element) -> list[_Chan]:
    """A DMXMode element's channels, parsed; a bad one is a FormatError naming the mode and channel."""
    collect = el.find("DMXChannels")
    raw = []
    for ci, c in enumerate(collect.findall("DMXChannel") if collect is not None else []):
        try:
            raw.append(_parse_channel(c))
        except ValueError as err:
            raise FormatError(source, f"DMXMode {mode_name!r} DMXChannel {ci + 1}", str(err)) from None
    return raw


@dataclass
class _Instance:
    """One DMX channel of a mode as patched: a pygdtf channel on one geometry (reference)."""

    channel: Any  # pygdtf.DmxChannel, shared between the instances of a template
    geometry: str
    offsets: list[int]
    dmx_break: int
    pixel: str | None


class _Reader:
    def __init__(self, ft, root: Element, archive: SafeZip, source: str):
        self.ft = ft
        self.root = root.find("FixtureType")
        self.zip = archive
        self.source = source
        self.lamp_k: float | None = None
        self.warnings: list[str] = []
        self.wheel_kind: dict[str, str] = {}
        self.attribute_wheel: dict[str, str] = {}  # "Color2" -> the wheel its functions name
        self._caps: dict[tuple[int, int], tuple[Capability, ...]] = {}
        self._content_ids: dict[tuple, int] = {}
        self._keys: dict[tuple, str] = {}

    def _warn(self, text: str) -> None:
        if text not in self.warnings:
            self.warnings.append(text)

    # -- wheels (read from the XML: pygdtf fills omitted colours with white) --

    def wheels(self) -> dict[str, Wheel]:
        out = {}
        collect = self.root.find("Wheels")
        for w in collect.findall("Wheel") if collect is not None else []:
            wname = w.get("Name") or ""
            kind_of_wheel = self.wheel_kind.get(wname, "")
            slots = []
            for s in w.findall("Slot"):
                slots.append(self._slot(s, kind_of_wheel))
            if slots:
                out[wname] = Wheel(wname, tuple(slots))
        return out

    def _slot(self, s: Element, wheel_kind: str) -> WheelSlot:
        name = (s.get("Name") or "").strip() or None
        media = (s.get("MediaFileName") or "").strip()
        image = data = None
        if media:
            for member in (f"wheels/{media}", f"wheels/{media}.png", f"wheels/{media}.svg"):
                if member in self.zip.names:
                    image, data = f"{self.source}#{member}", self.zip.read(member)
                    break
        facets = len(s.findall("Facet"))
        hexc = None
        if s.get("Color"):
            try:
                x, y, *_ = (float(v) for v in s.get("Color").split(","))
                hexc = _cie_to_hex(x, y)
            except ValueError:
                hexc = None
        lname = (name or "").lower()
        open_name = not name or bool(_OPEN_WORDS.search(lname)) or lname in ("white", "no gobo", "-")
        if facets >= 2 or (wheel_kind == "Prism" and not open_name):
            return WheelSlot(type="Prism", name=name, facets=facets if facets >= 2 else None)
        if wheel_kind == "Color" or (wheel_kind != "Gobo" and image is None and (hexc or col.color_of_name(lname))):
            # a colour wheel's slot filters the beam, whatever picture the file gives it
            if open_name:
                return WheelSlot(type="Open", name=name)
            named = hexc if hexc and hexc != "#ffffff" else col.color_of_name(lname)
            kelvin = col.kelvin_of_name(lname)
            if named and named != "#ffffff":
                return WheelSlot(type="Color", name=name, colors=(named,))
            if kelvin is not None:
                return WheelSlot(type="Color", name=name, color_temperature=Entity(kelvin, "K"))
            if open_name or named == "#ffffff" or image is None:
                return WheelSlot(type="Open", name=name)
            return WheelSlot(type="Color", name=name)  # a filter of unknown colour: the model passes it white
        if image is not None and lname not in ("open", "open/hole", "hole", "no gobo", "no function"):
            return WheelSlot(type="Gobo", name=name, image=image, image_bytes=data)
        if open_name:
            return WheelSlot(type="Open", name=name)
        if re.search(r"\bfrost\b", lname):
            return WheelSlot(type="Frost", name=name)
        if re.search(r"\bprism\b", lname):
            return WheelSlot(type="Prism", name=name)
        # a named gobo without an image: its pattern is unknown (the model renders it open and says so)
        return WheelSlot(type="Gobo", name=name)

    # -- modes -----------------------------------------------------------------

    def _geometry(self, name: str | None):
        tops = list(getattr(self.ft, "geometries", []) or [])
        stack = deque(tops)
        while stack:
            g = stack.popleft()
            if getattr(g, "name", None) == name:
                return g
            stack.extend(getattr(g, "geometries", []) or [])
        return tops[0] if tops else None

    def instances(self, mode_name: str, geometry: str | None, raw: list) -> list[_Instance]:
        """The mode's DMX channels, instantiated along the geometry tree from the mode's geometry.

        A channel on a geometry that a GeometryReference names is instantiated once per
        reference, its offsets moved by the reference's break offset (``Overwrite``
        channels take the reference's last break); channels are shared, never copied.
        """
        by_geometry: dict[str | None, list] = defaultdict(list)
        for ch in raw:
            by_geometry[ch.geometry].append(ch)
        out: list[_Instance] = []
        start = self._geometry(geometry)
        if start is None:  # no geometry tree at all: the channels as written
            return [_Instance(ch, str(ch.geometry), list(ch.offset), ch.dmx_break if isinstance(ch.dmx_break, int)
                              else 1, None) for ch in raw if ch.offset]
        stack = [start]
        count = 0
        while stack:
            g = stack.pop()
            is_ref = type(g).__name__ == "GeometryReference"
            template = g.geometry if is_ref else g.name
            for ch in by_geometry.get(template, ()):
                count += 1
                if count > MAX_MODE_INSTANCES:
                    raise FormatError(self.source, f"DMXMode {mode_name!r}",
                                      f"mode instantiates more than {MAX_MODE_INSTANCES} channels across its "
                                      "geometry references (the limit showrender.formats.gdtf.MAX_MODE_INSTANCES)")
                if not ch.offset:
                    continue  # a virtual channel: no DMX slot
                brk = ch.dmx_break
                shift = 0
                if is_ref:
                    breaks = list(getattr(g, "breaks", []) or [])
                    if brk == "Overwrite":
                        chosen = breaks[-1] if breaks else None
                        brk = chosen.dmx_break if chosen is not None else 1
                    else:
                        chosen = next((b for b in breaks if b.dmx_break == brk), None)
                    if chosen is not None:
                        shift = int(getattr(chosen.dmx_offset, "address", 1) or 1) - 1
                elif brk == "Overwrite":
                    brk = 1
                out.append(_Instance(ch, str(g.name), [o + shift for o in ch.offset], int(brk),
                                     str(g.name) if is_ref else None))
            stack.extend(reversed(list(getattr(g, "geometries", []) or [])))
        return out

    def mode(self, mi: int, el: Element, channels: dict[str, Channel]) -> Mode:
        name = str(el.get("Name") or f"Mode {mi + 1}")
        raw = _mode_channels(self.source, name, el)
        for ch in raw:  # equal channels (repeated across modes) share one content id, and capabilities
            ch.content_id = self._content_ids.setdefault(ch.content, len(self._content_ids))
        slots: dict[int, ModeChannel] = {}
        used: set[str] = set()
        other_breaks = set()
        for inst in self.instances(name, el.get("Geometry"), raw):
            if inst.dmx_break != 1:
                other_breaks.add(inst.dmx_break)
                continue
            ch = inst.channel
            lcs = ch.logical_channels
            attr = ch.attribute
            label = f"{inst.geometry}_{attr}"
            nbytes = len(inst.offsets)
            default = self._dmx(ch.default, nbytes) if ch.default is not None else None
            # one Channel for equal channels of several modes (the Astera's 165 modes share
            # a few hundred); a second equal channel within one mode gets its own
            sig = (label, ch.content_id, nbytes, default, inst.pixel)
            key = self._keys.get(sig)
            if key is None or key in used:
                key, n = label, 2
                while key in channels:
                    key, n = f"{label} #{n}", n + 1
                ckey = (ch.content_id, nbytes)
                if ckey not in self._caps:
                    top = (1 << 8 * nbytes) - 1
                    self._caps[ckey] = (self.capabilities(lcs[0], nbytes, f"{ch.geometry}_{attr}") if lcs
                                        else (Capability((0, top), "NoFunction"),))
                channels[key] = Channel(key=key, name=label, capabilities=self._caps[ckey],
                                        fine_keys=tuple(f"{key} fine{i or ''}" for i in range(nbytes - 1)),
                                        resolution=nbytes, default_value=default, pixel=inst.pixel)
                self._keys.setdefault(sig, key)
            used.add(key)
            for b, off in enumerate(inst.offsets):
                if off - 1 in slots:
                    raise FormatError(self.source, f"DMXMode {name!r} channel {label!r} Offset",
                                      f"offset {off} used twice in the mode")
                if not 1 <= off <= MAX_OFFSET:
                    raise FormatError(self.source, f"DMXMode {name!r} channel {label!r} Offset",
                                      f"offset {off} (after the geometry reference's break offset) outside "
                                      f"1..{MAX_OFFSET}, one universe")
                text = label + ("" if b == 0 else " fine" if b == 1 else f" fine{b}")
                slots[off - 1] = ModeChannel(offset=off - 1, channel=key, byte=b, label=text)
        if other_breaks:
            self._warn(f"mode {name!r}: channels on DMX break(s) {sorted(other_breaks)} are not patched "
                       "(one DMX break per fixture)")
        size = max(slots) + 1 if slots else 0
        if size == 0:
            self._warn(f"mode {name!r} has no DMX channels: patching it controls nothing")
        mode_slots = tuple(slots.get(i, ModeChannel(offset=i, channel=None)) for i in range(size))
        return Mode(name=name, channels=mode_slots)

    # -- channel functions -> capabilities -------------------------------------

    def capabilities(self, lc, nbytes: int, label: str) -> tuple[Capability, ...]:
        top = (1 << (8 * nbytes)) - 1
        funcs = list(getattr(lc, "channel_functions", []) or [])
        caps: list[Capability] = []
        starts = [min(self._dmx(cf.dmx_from, nbytes), top) for cf in funcs]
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
            caps.extend(self.function(cf, lo, hi, nbytes, label))
        if not caps:
            return (Capability((0, top), "NoFunction"),)
        if caps[-1].dmx_range[1] < top:
            caps.append(Capability((caps[-1].dmx_range[1] + 1, top), "NoFunction"))
        return tuple(caps)

    @staticmethod
    def _dmx(value, nbytes: int) -> int:
        v = int(getattr(value, "value", 0) or 0)
        b = int(getattr(value, "byte_count", nbytes) or nbytes)
        b = min(max(b, 1), MAX_CHANNEL_BYTES)  # bounded by check_bounds; kept safe for direct callers
        shift = 8 * (nbytes - b)
        return v << shift if shift >= 0 else v >> -shift

    def _set_ranges(self, cf, lo: int, hi: int, nbytes: int) -> list[tuple[int, int, Any]]:
        """(from, to, channel set) sub-ranges of a function, in order; gaps belong to the set before."""
        sets = sorted((cs for cs in (getattr(cf, "channel_sets", []) or [])), key=lambda cs: self._dmx(cs.dmx_from, nbytes))
        out = []
        for i, cs in enumerate(sets):
            a = max(lo, self._dmx(cs.dmx_from, nbytes))
            b = min(hi, self._dmx(sets[i + 1].dmx_from, nbytes) - 1) if i + 1 < len(sets) else hi
            if out and a > out[-1][1] + 1:
                out[-1] = (out[-1][0], a - 1, out[-1][2])
            if b >= a:
                out.append((a, b, cs))
        if out and out[0][0] > lo:
            out[0] = (lo, out[0][1], out[0][2])
        return out

    def _physical(self, cf, attr: str, label: str) -> tuple[float, float, bool]:
        """PhysicalFrom, PhysicalTo and whether the range is known (not left at GDTF's defaults)."""
        pf, pt = _num(cf.physical_from), _num(cf.physical_to)
        pf = 0.0 if pf is None else pf
        pt = 1.0 if pt is None else pt
        unit = physical_unit(attr)
        known = not (unit not in ("None", "Percent", "ColorComponent") and _unset(pf, pt))
        if unit == "Temperature" and known and max(abs(pf), abs(pt)) <= 1.0:
            known = False  # a fraction where kelvin belong: no colour temperature is 1 K
        return pf, pt, known

    def function(self, cf, lo: int, hi: int, nbytes: int, label: str) -> list[Capability]:
        attr = str(getattr(cf, "attribute", "") or "")
        pf, pt, known = self._physical(cf, attr, label)
        rng = (lo, hi)
        fname = str(getattr(cf, "name", "") or "")
        wheel = cf.wheel
        pct = (Entity(pf * 100, "%"), Entity(pt * 100, "%"))
        for pattern, handler in _HANDLERS:
            m = pattern.fullmatch(attr)
            if m:
                out = handler(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname)
                if out is not None:
                    return out
                break
        if attr in ("NoFeature", "") or re.fullmatch(r"NoFeature\d*", attr):
            return [Capability(rng, "NoFunction")]
        return [Capability(rng, "Generic", comment=attr)]

    def _unknown(self, label: str, attr: str, what: str, pf: float, pt: float) -> None:
        self._warn(f"{label}: {attr} physical range left unset in the file ({pf:g}..{pt:g}); {what}")

    # one handler per attribute family ------------------------------------------

    def _dimmer(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        return [Capability(rng, "Intensity", props={"brightness": pct})]

    def _pan_tilt(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        kind = m.group(0)
        if not known:
            self._unknown(label, kind, f"using the fixture type's default {kind.lower()} range", pf, pt)
            return [Capability(rng, kind, props={"angle": (Entity(0.0, "%"), Entity(100.0, "%"))})]
        return [Capability(rng, kind, props={"angle": (Entity(pf, "deg"), Entity(pt, "deg"))})]

    def _color_add(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        name = _ADD.get(m.group(2).upper())
        if name is None:
            return None
        # ColorRGB_Cyan/Magenta/Yellow are emitters where the fixture adds light and
        # filters where it has no additive emitter (the model decides by the whole mode)
        return [Capability(rng, "ColorIntensity", props={"brightness": pct}, extra={"color": name})]

    def _color_sub(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        name = _SUB.get(m.group(1).upper())
        if name is None:
            self._warn(f"{label}: ColorSub_{m.group(1)} (a {m.group(1)} filter flag) is not modelled; read as Generic")
            return None
        return [Capability(rng, "ColorIntensity", props={"brightness": pct}, extra={"color": name})]

    def _color_temperature(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        attr = m.group(0)
        if known:
            ent = (Entity(pf, "K"), Entity(pt, "K"))
        elif (named := self._kelvin_from_names(cf, fname)) is not None:
            ent = named
        elif pf == pt == 0.0 or re.search(r"\b(raw|off|none|open|no\s*function)\b", fname, re.I):
            ent = (Entity(0.0, "%"), Entity(0.0, "%"))  # "CTC off", "RAW": the lamp's own temperature
        else:
            # percent of the model's correction scale: -100 % is 3200 K (CTO), +100 % 10000 K (CTB)
            lo, hi = {"CTO": (0.0, -100.0), "CTB": (0.0, 100.0), "CTC": (-100.0, 0.0)}[attr]
            if pf > pt:
                lo, hi = hi, lo
            ent = (Entity(lo, "%"), Entity(hi, "%"))
            self._unknown(label, attr, "using the lamp's temperature to 3200 K (CTO/CTC) or 10000 K (CTB)", pf, pt)
        return [Capability(rng, "ColorTemperature", props={"colorTemperature": ent})]

    @staticmethod
    def _kelvin_from_names(cf, fname: str) -> tuple[Entity, Entity] | None:
        """Kelvin where an unset range's names give them: sets "2000K" .. "10000K", or a function "5600K"."""
        def number(text: str) -> float | None:
            m = re.search(r"(\d{4,5})\s*k\b", text.lower())
            return float(m.group(1)) if m else None

        sets = sorted(cf.channel_sets, key=lambda cs: (cs.dmx_from.value << 8 * (4 - cs.dmx_from.byte_count)))
        first = number(sets[0].name) if sets else None
        last = number(sets[-1].name) if sets else None
        if first is not None and last is not None and len(sets) >= 2 and first != last:
            return Entity(first, "K"), Entity(last, "K")
        constant = number(fname) or (first if len(sets) == 1 else None)
        return (Entity(constant, "K"), Entity(constant, "K")) if constant else None

    def _hsb(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        part = m.group(1)
        if part == "Hue":
            if not known:
                pf, pt = 0.0, 360.0
            return [Capability(rng, "ColorHue", props={"angle": (Entity(pf, "deg"), Entity(pt, "deg"))})]
        scale = 1.0 if max(abs(pf), abs(pt)) > 1.0 else 100.0  # Percent: 0..100, or written as 0..1
        ent = (Entity(pf * scale, "%"), Entity(pt * scale, "%"))
        if part == "Saturation":
            return [Capability(rng, "ColorSaturation", props={"saturation": ent})]
        if part == "Brightness":
            return [Capability(rng, "Intensity", props={"brightness": ent})]
        return None  # HSB_Quality: how the mix is made, not what

    def _cie(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        """CIE_X / CIE_Y: a chromaticity coordinate; CIE_Brightness: an intensity."""
        if m.group(1) == "Brightness":
            return [Capability(rng, "Intensity", props={"brightness": pct})]
        return [Capability(rng, "ColorChromaticity", props={"chromaticity": (Entity(pf), Entity(pt))},
                           extra={"axis": m.group(1).lower()})]

    def _color_macro(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        out = []
        parts = self._set_ranges(cf, rng[0], rng[1], nbytes) or [(rng[0], rng[1], None)]
        for a, b, cs in parts:
            text = f"{getattr(cs, 'name', '') or ''}" or fname
            hexc = col.color_of_name(text)
            k = col.kelvin_of_name(text)
            if hexc:
                out.append(Capability((a, b), "ColorPreset", extra={"colors": (hexc,), "effectName": text}))
            elif k is not None:
                out.append(Capability((a, b), "ColorPreset", props={"colorTemperature": (Entity(k, "K"),) * 2},
                                      extra={"effectName": text}))
            elif _OPEN_WORDS.search(text) or _CLOSED_WORDS.search(text):
                out.append(Capability((a, b), "NoFunction", comment=text))
            else:
                out.append(Capability((a, b), "Effect", extra={"effectName": text or m.group(0)}))
        return out

    def _wheel(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        fam, suffix = m.group(1), m.group(3)
        if not wheel and any(cs.wheel_slot_index for cs in cf.channel_sets):
            # sets naming slots without the function naming its wheel (the BMFL's 'Color2 1',
            # 'Pink - Indexing'...): the wheel the file's other functions of this attribute name
            wheel = self.attribute_wheel.get(f"{fam}{m.group(2)}")
        if not wheel:
            if fam == "Prism":
                return self._prism_sets(cf, rng, nbytes)
            return None
        if suffix in ("WheelSpin",):
            spin = Capability(rng, "WheelRotation", props={"speed": self._speed(cf, pf, pt, known, label)},
                              extra={"wheel": wheel})
            return self._slot_sets(cf, rng, nbytes, wheel, spin) or [spin]
        if suffix == "WheelIndex" and (slots := self._slot_sets(cf, rng, nbytes, wheel, None)):
            return slots
        if suffix in ("WheelIndex", "WheelRandom", "WheelAudio", "SelectEffects"):
            return [Capability(rng, "WheelSlot", extra={"wheel": wheel}, comment=suffix)] if suffix == "SelectEffects" else None
        kind = "WheelShake" if suffix in ("SelectShake", "WheelShake") else "WheelSlot"
        sets = [cs for cs in (getattr(cf, "channel_sets", []) or []) if getattr(cs, "wheel_slot_index", None)]
        if sets:
            return self.sets(sets, rng[0], rng[1], nbytes, kind, wheel)
        return [Capability(rng, kind, extra={"wheel": wheel})]

    def _slot_sets(self, cf, rng, nbytes, wheel: str, own: Capability | None) -> list[Capability] | None:
        """A wheel function split by its channel sets where some name a wheel slot (WheelSlotIndex 1+).

        Those sets select their slot; the rest of the function is ``own`` (its spin, say) over
        the part of its range left, its values taken at the part's ends, or the slot before
        where ``own`` is None. None where no set names a slot.
        """
        parts = self._set_ranges(cf, rng[0], rng[1], nbytes)
        if not any(cs.wheel_slot_index for _, _, cs in parts):
            return None
        out: list[Capability] = []
        slot = None
        for a, b, cs in parts:
            if cs.wheel_slot_index:
                slot = float(cs.wheel_slot_index)
            elif own is not None:
                out.append(_part_of(own, a, b))
                continue
            if slot is None:
                out.append(Capability((a, b), "NoFunction"))
            elif out and out[-1].type == "WheelSlot" and out[-1].props["slotNumber"][0].number == slot:
                out[-1] = replace(out[-1], dmx_range=(out[-1].dmx_range[0], b))
            else:
                out.append(Capability((a, b), "WheelSlot", props={"slotNumber": (Entity(slot),) * 2},
                                      extra={"wheel": wheel}))
        return out

    def _prism_sets(self, cf, rng, nbytes) -> list[Capability]:
        """A prism function without a wheel: in, except where a set takes it out ('Open position/hole')."""
        parts = self._set_ranges(cf, rng[0], rng[1], nbytes) or [(rng[0], rng[1], None)]
        out: list[Capability] = []
        for a, b, cs in parts:
            name = getattr(cs, "name", "") or ""
            kind = "NoFunction" if _PRISM_OUT.search(name) else "Prism"
            facets = _FACETS.search(name)  # "6 - facet linear prism": the Viva's 6 facets, not the default 3
            extra = {"facets": int(facets.group(1))} if kind == "Prism" and facets else {}
            if out and out[-1].type == kind and out[-1].extra == extra:
                out[-1] = replace(out[-1], dmx_range=(out[-1].dmx_range[0], b))
            else:
                out.append(Capability((a, b), kind, extra=extra, comment=name))
        return out

    def _speed(self, cf, pf, pt, known, label) -> tuple[Entity, Entity]:
        attr = str(cf.attribute)
        if not known:
            self._unknown(label, attr, "using slow..fast", pf, pt)
            return (Entity(keyword="slow cw"), Entity(keyword="fast cw"))
        # GDTF angular speed in deg/s, positive counter-clockwise; OFL's Hz are positive clockwise
        return (Entity(-pf / 360, "Hz"), Entity(-pt / 360, "Hz"))

    def _wheel_pos(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        target = f"{m.group(1)}{m.group(2)}"
        kind = "PrismRotation" if m.group(1) == "Prism" else "WheelSlotRotation"
        # the wheel it turns: its own Wheel, else the one the attribute's other functions name
        # (the MAC Viper AirFX's Gobo1Pos turns "Gobo Wheel 1"), not a wheel named like the attribute
        extra = {} if kind == "PrismRotation" else {"wheel": wheel or self.attribute_wheel.get(target, target)}
        if wheel and (slots := self._slot_sets(cf, rng, nbytes, wheel, None)):
            # a position function whose sets name wheel slots selects them (Robe's BMFL 'Prism1PosRotate'
            # 0-19 'Open position/hole', 20-49 the 6-facet prism; the Viva's 'Gobo1Pos' 'Gobo 1'...)
            return slots
        if m.group(3) == "PosRotate":
            return [Capability(rng, kind, props={"speed": self._speed(cf, pf, pt, known, label)}, extra=extra)]
        if not known and pf == pt:
            # one angle over the whole range is an index the file states ("Gobo 1 Rotation Stop 90",
            # 90..90, on the MAC Viper AirFX), not a range left at GDTF's defaults (0..1)
            known = True
        if not known:
            self._unknown(label, m.group(0), "using 0..360 deg", pf, pt)
            pf, pt = 0.0, 360.0
        return [Capability(rng, kind, props={"angle": (Entity(pf, "deg"), Entity(pt, "deg"))}, extra=extra)]

    def _zoom(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        if not known or min(pf, pt) <= 0.0:
            self._unknown(label, "Zoom", "using the fixture type's default lens range", pf, pt)
            return [Capability(rng, "Zoom", props={"angle": (Entity(0.0, "%"), Entity(100.0, "%"))})]
        return [Capability(rng, "Zoom", props={"angle": (Entity(pf, "deg"), Entity(pt, "deg"))})]

    def _focus(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        return [Capability(rng, "Focus", props={"distance": pct})]

    def _iris(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        return [Capability(rng, "Iris", props={"openPercent": pct})]

    def _frost(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        return [Capability(rng, "Frost", props={"frostIntensity": pct})]

    def _shutter(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        """Shutter(n) and its strobe kinds, split by channel set where the sets name open/closed.

        A strobe function (or set) whose name means open/on ("Light ON", "Open",
        "Strobe off") is open there; one meaning off/closed ("Light Off", "LED OFF") is
        closed; the rest strobes at the function's frequencies (``slow``..``fast`` where
        the file leaves them unset).
        """
        strobe = m.group(1) or ""
        parts = self._set_ranges(cf, rng[0], rng[1], nbytes) or [(rng[0], rng[1], None)]
        out: list[Capability] = []
        for a, b, cs in parts:
            text = f"{fname} {getattr(cs, 'name', '') or ''}".strip()
            # the function's name first ("Strobe Off" with a set "Off" is open), then the set's
            meaning = self._open_closed(fname) or self._open_closed(getattr(cs, "name", "") or "")
            if meaning is None and not strobe:
                meaning = "Open"
            if meaning is not None:
                out.append(Capability((a, b), "ShutterStrobe", extra={"shutterEffect": meaning}, comment=text))
                continue
            if cs is not None and len(parts) > 1:
                spf, spt = _num(cs.physical_from), _num(cs.physical_to)
                spf = pf if spf is None else spf
                spt = pt if spt is None else spt
            else:
                spf, spt = pf, pt
            if known and not _unset(spf, spt) and min(spf, spt) > 0:
                speed = (Entity(spf, "Hz"), Entity(spt, "Hz"))
            elif known and spf == spt and spf > 0:
                speed = (Entity(spf, "Hz"), Entity(spt, "Hz"))
            else:
                first = f"{getattr(parts[0][2], 'name', '') or ''}".lower()
                speed = ((Entity(keyword="fast"), Entity(keyword="slow")) if "fast" in first
                         else (Entity(keyword="slow"), Entity(keyword="fast")))
            effect = "Pulse" if "Pulse" in strobe else "Strobe"
            out.append(Capability((a, b), "ShutterStrobe", props={"speed": speed},
                                  extra={"shutterEffect": effect if effect == "Strobe" else "Strobe",
                                         "randomTiming": "Random" in strobe}, comment=text))
        return out

    @staticmethod
    def _open_closed(text: str) -> str | None:
        """``Open``/``Closed`` where a name says so without naming a strobe or pulse, else None."""
        t = text.strip()
        if not t:
            return None
        if re.search(r"\b(no\s*strobe|strobe\s*off)\b", t, re.I):
            return "Open"
        if _STROBE_WORDS.search(t):
            return None
        if _CLOSED_WORDS.search(t):
            return "Closed"
        if _OPEN_WORDS.search(t):
            return "Open"
        return None

    def _strobe_rate(self, m, cf, rng, nbytes, pf, pt, known, pct, wheel, label, fname):
        if not known or physical_unit(m.group(0)) != "Frequency":
            return [Capability(rng, "StrobeSpeed", props={"speed": (Entity(keyword="slow"), Entity(keyword="fast"))})]
        return [Capability(rng, "StrobeSpeed", props={"speed": (Entity(pf, "Hz"), Entity(pt, "Hz"))})]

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

    # -- the fixture type ------------------------------------------------------

    def _beam(self) -> dict[str, float | None]:
        """The first Beam geometry's stated figures (None where the file omits one)."""
        geoms = self.root.find("Geometries")
        beam = next(geoms.iter("Beam"), None) if geoms is not None else None
        out: dict[str, float | None] = {}
        for key, attr in (("flux", "LuminousFlux"), ("kelvin", "ColorTemperature"), ("angle", "BeamAngle"),
                          ("field", "FieldAngle")):
            v = _num(beam.get(attr)) if beam is not None else None
            out[key] = v if v is not None and v > 0 else None
        if beam is not None and out["angle"] is None and out["field"] is None:
            self._warn("beam geometry states no beam or field angle; using the fixture type's default")
        return out

    def _wheel_kinds(self, modes: list[Element]) -> None:
        for mode in modes:
            for cf in mode.iter("ChannelFunction"):
                w, a = cf.get("Wheel"), cf.get("Attribute") or ""
                mm = re.match(r"(Gobo|Color|Prism|AnimationWheel)(\d+)", a)
                if w and mm:
                    self.wheel_kind.setdefault(w, mm.group(1))
                    self.attribute_wheel.setdefault(mm.group(0), w)

    def profile(self, mode_elements: list[Element]) -> FixtureProfile:
        ft = self.ft
        beam = self._beam()
        self.lamp_k = beam["kelvin"]
        self._wheel_kinds(mode_elements)
        wheels = self.wheels()
        channels: dict[str, Channel] = {}
        modes = [self.mode(mi, el, channels) for mi, el in enumerate(mode_elements)]
        if not modes:
            raise FormatError(self.source, "DMXModes", "the fixture type has no DMX modes")
        from showrender.formats.ofl_json import _ranges_from_channels

        angle = beam["angle"] or beam["field"]
        physical = Physical(lumens=beam["flux"], color_temperature_k=self.lamp_k,
                            lens_deg=(angle, angle) if angle else None, **_ranges_from_channels(channels))
        zooms = [e.number for ch in channels.values() for c in ch.capabilities if c.type == "Zoom"
                 for e in c.props.get("angle", ()) if e.unit == "deg"]
        if zooms:
            physical = Physical(**{**physical.__dict__, "lens_deg": (min(zooms), max(zooms))})
        elif any(c.type == "Zoom" for ch in channels.values() for c in ch.capabilities):
            physical = Physical(**{**physical.__dict__, "lens_deg": None})  # zoom range unknown: the model's default
        return FixtureProfile(name=str(ft.name or ""), manufacturer=str(ft.manufacturer or ""), channels=channels,
                              modes=tuple(modes), wheels=wheels, physical=physical,
                              short_name=getattr(ft, "short_name", None), source=self.source, format="gdtf",
                              warnings=tuple(self.warnings))


_W = r"(Gobo|Color|Prism|AnimationWheel)(\d+)"
_HANDLERS: tuple[tuple[re.Pattern, Any], ...] = tuple((re.compile(p), h) for p, h in (
    (r"Dimmer", _Reader._dimmer),
    (r"Pan|Tilt", _Reader._pan_tilt),
    (r"Color(Add|RGB)_([A-Za-z]+)", _Reader._color_add),
    (r"ColorSub_([A-Za-z]+)", _Reader._color_sub),
    (r"CTO|CTC|CTB", _Reader._color_temperature),
    (r"HSB_(Hue|Saturation|Brightness|Quality)", _Reader._hsb),
    (r"CIE_(X|Y|Brightness)", _Reader._cie),
    (r"ColorMacro\d*", _Reader._color_macro),
    (_W + r"(WheelIndex|WheelSpin|WheelRandom|WheelAudio|WheelShake|SelectSpin|SelectShake|SelectEffects)?",
     _Reader._wheel),
    (r"(Gobo|Prism|AnimationWheel)(\d+)(Pos|PosRotate)", _Reader._wheel_pos),
    (r"Zoom", _Reader._zoom),
    (r"Focus\d*", _Reader._focus),
    (r"Iris", _Reader._iris),
    (r"Frost\d*", _Reader._frost),
    (r"Shutter\d+(Strobe\w*)?", _Reader._shutter),
    (r"StrobeRate|StrobeFrequency", _Reader._strobe_rate),
))


def _without_modes(root: Element) -> bytes:
    """description.xml without DMXModes, for pygdtf (the modes are instantiated here)."""
    ft = root.find("FixtureType")
    modes = ft.find("DMXModes")
    if modes is None:
        return tostring(root)
    index = list(ft).index(modes)
    ft.remove(modes)
    try:
        return tostring(root)
    finally:
        ft.insert(index, modes)


_CACHE: OrderedDict[tuple[str, str], FixtureProfile] = OrderedDict()
#: Profiles kept per (path, content hash): a rig patches the same fixture type many times.
CACHE_SIZE = 32
#: The largest .gdtf file read (real ones are under 50 MB, mostly models and images).
MAX_ARCHIVE_BYTES = 512 * 1024 * 1024


def _gdtf_by_content(path: Path) -> bool:
    """A zip holding description.xml: a GDTF under another name."""
    try:
        with zipfile.ZipFile(path) as zf:
            return "description.xml" in zf.namelist()
    except (OSError, zipfile.BadZipFile, ValueError, EOFError):
        return False


def read(path: str | Path, **_: Any) -> FixtureProfile:
    """The fixture type in a ``.gdtf`` file (cached per path and content hash; treat it as read-only)."""
    path = Path(path)
    if path.suffix.lower() != ".gdtf" and not _gdtf_by_content(path):
        raise NotMine()
    try:
        size = path.stat().st_size
        if size > MAX_ARCHIVE_BYTES:
            raise FormatError(path, None, f"file of {size} bytes, more than the limit of {MAX_ARCHIVE_BYTES} "
                                          "(showrender.formats.gdtf.MAX_ARCHIVE_BYTES)")
        digest = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
    except OSError as err:
        raise FormatError(path, None, f"cannot read the file ({err.strerror or err})") from None
    key = (str(path), digest.hexdigest())
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    profile = _read(path)
    _CACHE[key] = profile
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return profile


def _description(path: Path) -> tuple[SafeZip, Element]:
    """The archive and its checked description.xml root (safe zip, defusedxml, :func:`check_bounds`)."""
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
    check_bounds(root, path)
    return archive, root


def _read(path: Path) -> FixtureProfile:
    import pygdtf

    archive, root = _description(path)
    modes_el = root.find("FixtureType").find("DMXModes")
    mode_elements = modes_el.findall("DMXMode") if modes_el is not None else []
    try:
        ft = pygdtf.FixtureType(dsc_file=io.BytesIO(_without_modes(root)))
    except (ValueError, TypeError, AttributeError, KeyError, IndexError, RecursionError) as err:
        raise FormatError(path, "description.xml", f"not a fixture type pygdtf can read ({type(err).__name__}: {err})") from None
    try:
        return _Reader(ft, root, archive, str(path)).profile(mode_elements)
    except (ValueError, TypeError, AttributeError, KeyError, IndexError, RecursionError) as err:
        raise FormatError(path, "description.xml", f"unusable fixture type ({type(err).__name__}: {err})") from None


registry("profile").register(Format(
    name="gdtf",
    description="GDTF fixture type (DIN SPEC 15800)",
    extensions=(".gdtf",),
    read=read,
))


# -- where the light leaves the fixture (MVR import) ---------------------------


@dataclass(frozen=True)
class ModeGeometry:
    """A fixture type's light origin and DMX breaks in one mode.

    ``lenses``: the origin of every Beam geometry under the mode's geometry,
    in the fixture frame (GDTF's: hanging, base up, beam along -Z at pan and
    tilt home; metres), each through the offsets of all its parents and of
    the geometry references on the way. ``breaks``: DMX break (1-based, as
    GDTF counts) -> the number of DMX slots the mode uses on that break.
    """

    mode: str
    lenses: tuple[tuple[float, float, float], ...]
    breaks: dict[int, int]

    @property
    def beam_offset(self) -> tuple[float, float, float]:
        """The mean lens position (fixture frame, metres); the origin for a type without a Beam."""
        if not self.lenses:
            return (0.0, 0.0, 0.0)
        n = len(self.lenses)
        return tuple(sum(p[i] for p in self.lenses) / n for i in range(3))  # type: ignore[return-value]


def _position(g) -> list[list[float]]:
    """A pygdtf geometry's 4x4 Position (rows; translation in the last column, metres)."""
    m = getattr(getattr(g, "position", None), "matrix", None)
    if not m or len(m) < 3:
        return [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]]
    rows = [[float(v) for v in row[:4]] for row in m[:3]]
    return rows + [[0.0, 0.0, 0.0, 1.0]]


def _matmul4(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def mode_geometry(path: str | Path, mode: str | None = None) -> ModeGeometry:
    """The lens positions and per-break footprints of ``mode`` (the first mode when None) in a ``.gdtf``.

    Read with the same safe archive, XML checks and pygdtf parse as
    :func:`read`. Raises :class:`UnknownMode` naming the file's modes.
    """
    import pygdtf

    from showrender.errors import UnknownMode

    path = Path(path)
    archive, root = _description(path)
    ft_el = root.find("FixtureType")
    modes_el = ft_el.find("DMXModes")
    elements = modes_el.findall("DMXMode") if modes_el is not None else []
    names = [str(el.get("Name") or f"Mode {i + 1}") for i, el in enumerate(elements)]
    index = None
    if mode is None:
        index = 0 if elements else None
    else:
        for wanted in (lambda n: n == mode, lambda n: n.strip().lower() == mode.strip().lower()):
            index = next((i for i, n in enumerate(names) if wanted(n)), None)
            if index is not None:
                break
    label = f"{ft_el.get('Manufacturer') or ''} {ft_el.get('Name') or path.stem}".strip()
    if index is None:
        raise UnknownMode(label, mode or "", names)
    el = elements[index]
    try:
        ft = pygdtf.FixtureType(dsc_file=io.BytesIO(_without_modes(root)))
    except (ValueError, TypeError, AttributeError, KeyError, IndexError, RecursionError) as err:
        raise FormatError(path, "description.xml", f"not a fixture type pygdtf can read ({type(err).__name__}: {err})") from None
    reader = _Reader(ft, root, archive, str(path))

    # Lenses: depth-first from the mode's geometry; a reference stands where it is and
    # brings the children of the top-level geometry it names (its Position replaces that one's).
    tops = {g.name: g for g in (getattr(ft, "geometries", []) or [])}
    lenses: list[tuple[float, float, float]] = []
    start = reader._geometry(el.get("Geometry"))
    stack = [(start, _position(start), 1)] if start is not None else []
    visited = 0
    while stack:
        g, frame, depth = stack.pop()
        visited += 1
        if visited > MAX_GEOMETRIES or depth > MAX_GEOMETRY_DEPTH:
            raise FormatError(path, "Geometries", f"geometry tree (with its references) larger than the limit of "
                                                  f"{MAX_GEOMETRIES} geometries or {MAX_GEOMETRY_DEPTH} levels")
        kind = type(g).__name__
        if kind == "GeometryBeam":
            lenses.append((frame[0][3], frame[1][3], frame[2][3]))
        children = list(getattr(g, "geometries", []) or [])
        if kind == "GeometryReference":
            target = tops.get(getattr(g, "geometry", None))
            children = list(getattr(target, "geometries", []) or []) if target is not None else []
        for child in reversed(children):
            stack.append((child, _matmul4(frame, _position(child)), depth + 1))

    # Footprints per break: the mode's channels instantiated as the profile reader does.
    raw = _mode_channels(path, names[index], el)
    breaks: dict[int, int] = {}
    for inst in reader.instances(names[index], el.get("Geometry"), raw):
        breaks[inst.dmx_break] = max([breaks.get(inst.dmx_break, 0), *inst.offsets])
    return ModeGeometry(names[index], tuple(lenses), breaks)
