"""QLC+ fixture definitions (``.qxf``, XML, resources/schemas/fixture.xsd).

Parsed with defusedxml (no DTD entity expansion, no external entities).
QLC+ describes channels by preset (``PositionPan``, ``IntensityCyan``,
``BeamZoomSmallBig``...) or by group plus capability presets
(``ShutterOpen``, ``ColorMacro`` with ``Res1`` = colour, ``GoboMacro`` with
``Res1`` = image); these are translated into OFL capability types. Colour
and gobo channels become synthetic wheels whose slots are the distinct
colours/gobos in capability order (slot 1 = open). Free-text capabilities
without a preset become ``Generic`` (no physical effect). Fine channels
(``*Fine`` presets, ``Group Byte="1"``) are paired with the coarse channel
of the same function.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path
from typing import Any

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

MAX_BYTES = 4 * 1024 * 1024
_COLORS = {"Red": "Red", "Green": "Green", "Blue": "Blue", "White": "White", "Amber": "Amber", "UV": "UV",
           "Cyan": "Cyan", "Magenta": "Magenta", "Yellow": "Yellow", "Lime": "Lime", "Indigo": "Indigo",
           "WarmWhite": "Warm White", "ColdWhite": "Cold White"}


# Channel presets whose coarse and fine bytes belong together (QLC+ pairs them by preset family)
_PRESET_FAMILY = {
    "BeamZoomSmallBig": "BeamZoom", "BeamZoomBigSmall": "BeamZoom",
    "BeamFocusNearFar": "BeamFocus", "BeamFocusFarNear": "BeamFocus",
    "ShutterIrisMinToMax": "ShutterIris", "ShutterIrisMaxToMin": "ShutterIris",
}


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _kids(node, name: str):
    return [c for c in node if _local(c.tag) == name]


def _kid(node, name: str):
    for c in node:
        if _local(c.tag) == name:
            return c
    return None


def _e(text: str) -> Entity:
    m = re.fullmatch(r"(-?[0-9.]+)(deg|K|Hz|%)", text)
    return Entity(float(m.group(1)), m.group(2)) if m else Entity(keyword=text)


def _whole(kind: str, res: int = 1, **props: Any) -> Capability:
    top = (1 << (8 * res)) - 1
    extra = {k: v for k, v in props.items() if not isinstance(v, tuple)}
    ranged = {k: v for k, v in props.items() if isinstance(v, tuple)}
    return Capability((0, top), kind, props=ranged, extra=extra)


class _Reader:
    def __init__(self, root, source: str):
        self.root = root
        self.source = source
        self.warnings: list[str] = []

    def warn(self, text: str) -> None:
        if text not in self.warnings:
            self.warnings.append(text)

    def fail(self, where: str, msg: str):
        raise FormatError(self.source, where, msg)

    def int_attr(self, node, name: str, where: str, lo: int | None = None, hi: int | None = None) -> int:
        raw = node.get(name)
        try:
            value = int(raw)
        except (TypeError, ValueError):
            self.fail(f"{where}@{name}", f"expected an integer, found {raw!r}")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            self.fail(f"{where}@{name}", f"expected {lo}..{hi}, found {value}")
        return value

    def float_attr(self, node, name: str, where: str) -> float | None:
        raw = node.get(name) if node is not None else None
        if raw is None or raw == "":
            return None
        try:
            return float(raw)
        except ValueError:
            self.fail(f"{where}@{name}", f"expected a number, found {raw!r}")

    def physical(self) -> Physical:
        ph = _kid(self.root, "Physical")
        if ph is None:
            return Physical()
        bulb, lens, focus = _kid(ph, "Bulb"), _kid(ph, "Lens"), _kid(ph, "Focus")
        dims, tech = _kid(ph, "Dimensions"), _kid(ph, "Technical")
        lumens = self.float_attr(bulb, "Lumens", "Physical.Bulb")
        kelvin = self.float_attr(bulb, "ColourTemperature", "Physical.Bulb")
        lo, hi = self.float_attr(lens, "DegreesMin", "Physical.Lens"), self.float_attr(lens, "DegreesMax", "Physical.Lens")
        pan, tilt = self.float_attr(focus, "PanMax", "Physical.Focus"), self.float_attr(focus, "TiltMax", "Physical.Focus")
        size = None
        if dims is not None:
            w, h, d = (self.float_attr(dims, k, "Physical.Dimensions") for k in ("Width", "Height", "Depth"))
            if None not in (w, h, d):
                size = (w, h, d)
        return Physical(
            lumens=lumens or None,  # QLC+ writes 0 for "unknown"
            color_temperature_k=kelvin or None,
            lens_deg=(lo, hi) if lo is not None and hi is not None and (lo or hi) else None,
            bulb=bulb.get("Type") if bulb is not None else None,
            power_w=self.float_attr(tech, "PowerConsumption", "Physical.Technical") or None,
            weight_kg=self.float_attr(dims, "Weight", "Physical.Dimensions") or None,
            dimensions_mm=size,
            pan_range_deg=pan or None,
            tilt_range_deg=tilt or None,
        )

    def profile(self) -> FixtureProfile:
        manufacturer = (_kid(self.root, "Manufacturer").text or "").strip() if _kid(self.root, "Manufacturer") is not None else ""
        model = _kid(self.root, "Model")
        if model is None or not (model.text or "").strip():
            self.fail("Model", "a fixture definition needs a Model")
        physical = self.physical()
        self.lens = physical.lens_deg or None
        self.pan_max = physical.pan_range_deg
        self.tilt_max = physical.tilt_range_deg
        self.lamp_k = physical.color_temperature_k
        self.wheels: dict[str, Wheel] = {}
        raw_channels = _kids(self.root, "Channel")
        if len(raw_channels) > 1024:
            self.fail("Channel", f"{len(raw_channels)} channels is more than this reader accepts (1024)")
        channels: dict[str, Channel] = {}
        fine_info: dict[str, str] = {}  # fine channel name -> function key to pair by
        coarse_info: dict[str, str] = {}
        for i, node in enumerate(raw_channels):
            name = node.get("Name")
            where = f"Channel[{i}]"
            if not name:
                self.fail(f"{where}@Name", "a channel needs a Name")
            if name in channels:
                # QLC+ keeps both and every lookup by name finds the first
                self.warn(f"{where}@Name: channel {name!r} defined twice; the first definition is used")
                continue
            ch, function, fine = self.channel(node, name, where)
            channels[name] = ch
            (fine_info if fine else coarse_info)[name] = function
        # pair fine channels with the coarse channel of the same function
        fine_of: dict[str, list[str]] = {}
        for fname, function in fine_info.items():
            coarse = self.pair(fname, function, coarse_info)
            if coarse is not None:
                fine_of.setdefault(coarse, []).append(fname)
        for coarse, fines in fine_of.items():
            ch = channels[coarse]
            channels[coarse] = Channel(**{**ch.__dict__, "fine_keys": tuple(fines)})
        paired = {f for fs in fine_of.values() for f in fs}
        modes = []
        for i, node in enumerate(_kids(self.root, "Mode")):
            modes.append(self.mode(node, f"Mode[{i}]", channels, paired, fine_of))
        if not modes:
            self.fail("Mode", "the definition has no modes")
        for f in paired:
            channels.pop(f, None)
        return FixtureProfile(
            name=model.text.strip(),
            manufacturer=manufacturer,
            channels=channels,
            modes=tuple(modes),
            wheels=self.wheels,
            physical=physical,
            categories=tuple(t.text for t in _kids(self.root, "Type") if t.text),
            source=self.source,
            format="qlc-qxf",
            warnings=tuple(self.warnings),
        )

    @staticmethod
    def pair(fname: str, function: str, coarse_info: dict[str, str]) -> str | None:
        base = re.sub(r"[\s,]*fine$", "", fname, flags=re.IGNORECASE).strip()
        if base in coarse_info:
            return base
        same = [c for c, f in coarse_info.items() if f == function]
        return same[0] if len(same) == 1 else None

    def mode(self, node, where: str, channels, paired, fine_of) -> Mode:
        name = node.get("Name")
        if not name:
            self.fail(f"{where}@Name", "a mode needs a Name")
        entries = _kids(node, "Channel")
        if len(entries) > 512:
            self.fail(where, f"{len(entries)} channels do not fit a DMX universe (512)")
        slots: dict[int, str] = {}
        spaced = {}
        for key in channels:
            spaced.setdefault(" ".join(key.split()), []).append(key)
        unknown: dict[int, str] = {}
        for j, e in enumerate(entries):
            number = self.int_attr(e, "Number", f"{where}.Channel[{j}]", 0, 511)
            if number in slots or number in unknown:
                self.fail(f"{where}.Channel[{j}]@Number", f"channel number {number} used twice")
            # QLC+ matches the text exactly (QLCFixtureDef::channel); files of its own library
            # name a channel with a trailing space in one place and without in another
            text = e.text or ""
            cname = text if text in channels else None
            if cname is None:
                near = spaced.get(" ".join(text.split()), [])
                if len(near) == 1:
                    cname = near[0]
                    self.warn(f"{where}.Channel[{j}]: mode {name!r} names channel {text!r}, defined as "
                              f"{cname!r}; matched ignoring spaces")
            if cname is None:
                # QLC+ drops the slot and shifts the rest; the fixture still occupies it
                unknown[number] = text.strip()
                self.warn(f"{where}.Channel[{j}]: mode {name!r} names unknown channel {text.strip()!r}; "
                          f"DMX channel {number + 1} left unused")
                continue
            slots[number] = cname
        count = len(slots) + len(unknown)
        if count and sorted([*slots, *unknown]) != list(range(count)):
            self.fail(where, f"channel numbers are not 0..{count - 1}")
        coarse_for = {f: c for c, fs in fine_of.items() for f in fs}
        out = []
        for offset in range(count):
            if offset in unknown:
                out.append(ModeChannel(offset=offset, channel=None, label=unknown[offset]))
                continue
            cname = slots[offset]
            if cname in paired:
                coarse = coarse_for[cname]
                byte = 1 + fine_of[coarse].index(cname)
                if coarse not in slots.values():  # fine byte without its coarse one: plain channel
                    out.append(ModeChannel(offset=offset, channel=None, label=cname))
                else:
                    out.append(ModeChannel(offset=offset, channel=coarse, byte=byte, label=cname))
            else:
                out.append(ModeChannel(offset=offset, channel=cname))
        return Mode(name=name, channels=tuple(out))

    # -- channels ------------------------------------------------------------

    def channel(self, node, name: str, where: str) -> tuple[Channel, str, bool]:
        """The channel, the function key used to pair fine bytes, and whether it is a fine byte."""
        preset = node.get("Preset")
        group = _kid(node, "Group")
        colour = _kid(node, "Colour")
        default = node.get("Default")
        dv = None
        if default is not None:
            dv = self.int_attr(node, "Default", where, 0, 255)
        if preset:
            caps, function, fine = self.channel_preset(preset, name)
            return Channel(key=name, name=name, capabilities=caps, default_value=dv), function, fine
        gname = (group.text or "").strip() if group is not None else "Nothing"
        if gname in ("Intensity", "Colour") and re.search(r"\bCT[OC]\b", name, re.IGNORECASE):
            # QLC+ files often file a CTO flag under Intensity with Colour White: it is a correction filter
            return Channel(key=name, name=name, capabilities=(self.cto(),), default_value=dv), "CTO", False
        byte = self.int_attr(group, "Byte", f"{where}.Group", 0, 1) if group is not None and group.get("Byte") else 0
        caps = self.capabilities(node, where, name, gname, colour.text.strip() if colour is not None and colour.text else None)
        return Channel(key=name, name=name, capabilities=caps, default_value=dv), gname, byte == 1

    def channel_preset(self, preset: str, name: str) -> tuple[tuple[Capability, ...], str, bool]:
        """The capabilities of a QLC+ channel preset (QLCChannel::Preset, QLC+ 4.12+), its
        function family (to pair fine bytes with) and whether it is a fine byte.

        Every preset QLC+ defines is mapped; docs/fixtures.md lists what each becomes.
        """
        fine = preset.endswith("Fine")
        base = preset[:-4] if fine else preset
        family = _PRESET_FAMILY.get(base, base)
        lens = self.lens or (None, None)

        def whole(kind, **props):
            return (_whole(kind, **props),), family, fine

        if base in ("IntensityDimmer", "IntensityMasterDimmer"):
            return whole("Intensity")
        if base.startswith("Intensity") and base[9:] in _COLORS:
            return whole("ColorIntensity", color=_COLORS[base[9:]])
        if base in ("IntensityHue", "IntensitySaturation", "IntensityLightness", "IntensityValue"):
            self.warn(f"channel {name!r}: {preset} (HSL/HSV colour) is not modelled; it has no effect")
            return whole("Generic")
        if base in ("PositionPan", "PositionTilt", "PositionXAxis", "PositionYAxis"):
            kind = "Pan" if base in ("PositionPan", "PositionXAxis") else "Tilt"
            top = self.pan_max if kind == "Pan" else self.tilt_max
            if top:
                return whole(kind, angle=(Entity(0.0, "deg"), Entity(top, "deg")))
            return whole(kind)
        if base.startswith("Speed"):  # SpeedPan/SpeedTilt/SpeedPanTilt SlowFast|FastSlow
            ends = (Entity(keyword="slow"), Entity(keyword="fast"))
            return whole("PanTiltSpeed", speed=ends if base.endswith("SlowFast") else ends[::-1])
        if base in ("ShutterStrobeSlowFast", "ShutterStrobeFastSlow"):
            # 0 is "strobe off" (QLC+ itself shows an open beam there), then the strobe range
            ends = (Entity(keyword="slow"), Entity(keyword="fast"))
            return ((Capability((0, 0), "ShutterStrobe", extra={"shutterEffect": "Open"}),
                     Capability((1, 255), "ShutterStrobe",
                                props={"speed": ends if base.endswith("SlowFast") else ends[::-1]},
                                extra={"shutterEffect": "Strobe"})), family, fine)
        if base in ("BeamZoomSmallBig", "BeamZoomBigSmall", "BeamZoom"):
            small, big = ((Entity(lens[0], "deg"), Entity(lens[1], "deg")) if lens[0] is not None
                          else (Entity(keyword="narrow"), Entity(keyword="wide")))
            return whole("Zoom", angle=(big, small) if base == "BeamZoomBigSmall" else (small, big))
        if base in ("BeamFocusNearFar", "BeamFocusFarNear", "BeamFocus"):
            ends = (Entity(keyword="near"), Entity(keyword="far"))
            return whole("Focus", distance=ends[::-1] if base == "BeamFocusFarNear" else ends)
        if base in ("ShutterIrisMaxToMin", "ShutterIrisMinToMax", "ShutterIris"):
            ends = (Entity(keyword="open"), Entity(keyword="closed"))
            return whole("Iris", openPercent=ends[::-1] if base == "ShutterIrisMinToMax" else ends)
        if base in ("ColorCTOMixer", "ColorCTCMixer"):
            return (self.cto(),), family, fine
        if base == "ColorCTBMixer":
            return whole("ColorTemperature", colorTemperature=(Entity(self.lamp_k or 3200, "K"), Entity(8000.0, "K")))
        if base == "GoboIndex":
            return whole("WheelSlotRotation", angle=(Entity(0.0, "deg"), Entity(360.0, "deg")))
        if base in ("PrismRotationSlowFast", "PrismRotationFastSlow"):
            ends = (Entity(keyword="slow CW"), Entity(keyword="fast CW"))
            return whole("PrismRotation", speed=ends if base.endswith("SlowFast") else ends[::-1])
        if base == "NoFunction":
            return whole("NoFunction")
        if base in ("ColorMacro", "ColorWheel", "GoboWheel", "ColorRGBMixer"):
            # a wheel or mixer channel whose file lists no slots: nothing to map the values to
            self.warn(f"channel {name!r}: {preset} without capabilities; its slots are unknown, so it has no effect")
            return whole("Generic")
        self.warn(f"channel {name!r}: unknown QLC+ preset {preset!r}; it has no effect")
        return whole("Generic")

    def cto(self) -> Capability:
        start = self.lamp_k or 6500.0
        return _whole("ColorTemperature", colorTemperature=(Entity(start, "K"), Entity(3200.0, "K")))

    def capabilities(self, node, where: str, name: str, group: str, colour: str | None) -> tuple[Capability, ...]:
        raw = _kids(node, "Capability")
        if len(raw) > 256:
            self.fail(where, f"{len(raw)} capabilities is more than a DMX byte has values")
        if not raw:
            return (self.whole_for_group(group, name, colour),)
        caps = []
        expect = 0
        wheel_slots: list[WheelSlot] = [WheelSlot(type="Open")]
        wheel_name = name
        wheel_kind = "Color" if group == "Colour" else "Gobo" if group == "Gobo" else None
        beam = _beam_function(name, group, self.root)
        # a prism's rotation or index channel ("Prism Rotation", "Prism indexing angle, rotation
        # speed and direction") turns the prism another channel puts in, unless it says it takes
        # the prism out too: its "Prism stop, indexed at 0°" put a prism in every cue of the Viper
        prism_turns = group == "Prism" and bool(_PRISM_TURN_NAME.search(name)) and not any(
            _PRISM_TAKEN_OUT.search((c.text or "").lower()) for c in raw)
        for j, c in enumerate(raw):
            w = f"{where}.Capability[{j}]"
            lo = self.int_attr(c, "Min", w, 0, 255)
            hi = self.int_attr(c, "Max", w, 0, 255)
            if lo > hi:
                self.fail(w, f"Min {lo} is after Max {hi}")
            if lo < expect:
                self.fail(f"{w}@Min", f"overlaps the previous capability (expected >= {expect}, found {lo})")
            if lo > expect:  # QLC+ allows gaps: they do nothing
                caps.append(Capability((expect, lo - 1), "NoFunction"))
            expect = hi + 1
            if prism_turns:
                caps.append(_prism_rotation(c, (lo, hi)))
                continue
            if beam and re.match(r"(Strobe|Pulse|Ramp)", c.get("Preset") or ""):
                # a frost's or an iris's own pulse (QLC+ has only shutter presets for it: the Robe
                # Robin T1 Profile's "Frost" 54-63 "Close Pulse"): an effect of that setting, not
                # the shutter; read as a shutter strobe, strobe_hz went to the frost channel
                caps.append(Capability((lo, hi), "Generic", comment=(c.text or "").strip()))
                continue
            caps.append((self.beam_capability(beam, c, (lo, hi)) if beam else None)
                        or self.capability(c, (lo, hi), group, name, colour, wheel_kind, wheel_slots, wheel_name))
        if expect <= 255:
            caps.append(Capability((expect, 255), "NoFunction"))
        if wheel_kind and len(wheel_slots) > 1:
            self.wheels[wheel_name] = Wheel(wheel_name, tuple(wheel_slots))
            caps = [_between_slots(cap, wheel_slots, wheel_name) for cap in caps]
        return tuple(caps)

    def whole_for_group(self, group: str, name: str, colour: str | None) -> Capability:
        if re.search(r"\bCT[OC]\b", name, re.IGNORECASE):
            return self.cto()
        if group == "Intensity":
            if colour in _COLORS:
                return _whole("ColorIntensity", color=_COLORS[colour])
            return _whole("Intensity")
        if group in ("Pan", "Tilt"):
            return self.channel_preset("Position" + group, name)[0][0]
        return _whole("Generic")

    def beam_capability(self, kind: str, c, rng: tuple[int, int]) -> Capability | None:
        """One range of a frost, iris, zoom or focus channel named so but given no channel preset
        (older definitions: the MAC Viper Performance's "Frost" 0-255 "No frost → Full frost"
        and "Iris" "Open → closed", the Sharpy's "Frost"), read by its text; None for what is no
        setting of the beam (a pulse, a macro, an effect), which the other rules read.

        A range whose text names both ends runs from the one named first to the other ("Open →
        closed", "Max -> Min", "0=in 255=out"); one naming a single end of a frost or an iris is
        that state over the whole range ("Frost off", "Full frost", "Open (hard edge)"); one
        naming neither runs the usual way (no frost to full, open to closed, narrow to wide, near
        to far) where it is the whole channel or says it is an amount ("Linear frost", "0-100").
        """
        text = (c.text or "").strip()
        low = text.lower()
        if _BEAM_NOT_A_SETTING.search(low):
            return None
        words = _CAP_PRESET_WORDS.get(c.get("Preset") or "", "") + low
        level = _FROST_LEVEL.fullmatch(low) if kind == "Frost" else None
        if level:  # the Clay Paky Alpha Spot HPE 575's "Light frost", "Medium frost", "Heavy frost"
            amount = Entity(_FROST_LEVELS[level.group(1)], "%")
            return Capability(rng, "Frost", props={"frostIntensity": (amount, amount)}, comment=text)
        m = _PERCENT_SPAN.search(low) if kind == "Frost" else None
        if m:
            # "0-100%", "Frost (0 to 100%)", "0~100%": the amounts as written. The bare 0 named no
            # end, so "100%" alone was read as the start: 24 library frost channels ran backwards
            # (Ayrton Domino LT, Chauvet Maverick MK3 Profile CX: full frost at 0)
            amounts = (Entity(float(m.group(1)), "%"), Entity(float(m.group(2)), "%"))
            return Capability(rng, "Frost", props={"frostIntensity": amounts}, comment=text)
        start, end = _BEAM_ENDS[kind]
        a, b = start.search(words), end.search(words)
        if (a and b) or ((a or b) and rng[1] - rng[0] >= 8 and _RANGE_WORDS.search(words)):
            # "Open → closed", "0=in 255=out", "Open to retracted": from the end named first
            ends = (0, 1) if a and (b is None or a.start() < b.start()) else (1, 0)
        elif a or b:     # "Frost off", "Full frost", "Open (hard edge)": one state over the range
            if kind not in ("Frost", "Iris"):
                return None
            ends = (0, 0) if a else (1, 1)
        elif rng[1] - rng[0] >= 200 or (rng[1] - rng[0] >= 8 and _RANGE_WORDS.search(words)) or \
                _AMOUNT_WORDS.search(words):
            # "Linear frost", "0-100", the whole channel without words: the usual way (a short
            # range named otherwise, "Clear", "CTB" on a Pilot 575's "Zoom", is something else)
            ends = (0, 1)
        else:
            return None
        if kind == "Zoom":
            lens = self.lens or (None, None)
            pair = ((Entity(lens[0], "deg"), Entity(lens[1], "deg")) if lens[0] is not None
                    else (Entity(keyword="narrow"), Entity(keyword="wide")))
        elif kind == "Focus":
            pair = (Entity(keyword="near"), Entity(keyword="far"))
        elif kind == "Iris":
            pair = (Entity(100.0, "%"), Entity(0.0, "%"))    # the start words are the open ones
        else:
            pair = (Entity(0.0, "%"), Entity(100.0, "%"))
        prop = {"Frost": "frostIntensity", "Iris": "openPercent", "Zoom": "angle", "Focus": "distance"}[kind]
        return Capability(rng, kind, props={prop: (pair[ends[0]], pair[ends[1]])}, comment=text)

    def capability(self, c, rng, group, name, colour, wheel_kind, slots, wheel_name) -> Capability:
        preset = c.get("Preset") or ""
        text = (c.text or "").strip()
        low = text.lower()
        res1, res2 = c.get("Res1") or c.get("Res"), c.get("Res2")

        def slot_number(slot: WheelSlot) -> int:
            for i, s in enumerate(slots):
                if s == slot:
                    return i + 1
            slots.append(slot)
            return len(slots)

        if preset in ("ShutterOpen",):
            return Capability(rng, "ShutterStrobe", extra={"shutterEffect": "Open"}, comment=text)
        if preset in ("ShutterClose",):
            return Capability(rng, "ShutterStrobe", extra={"shutterEffect": "Closed"}, comment=text)
        if preset.startswith("Strobe") or preset.startswith("Pulse") or preset.startswith("Ramp"):
            effect = "Pulse" if preset.startswith("Pulse") else ("RampUp" if preset.startswith("RampUp")
                     else "RampDown" if preset.startswith("RampDown") else "Strobe")
            props = {}
            if preset.endswith("SlowToFast"):
                props["speed"] = (Entity(keyword="slow"), Entity(keyword="fast"))
            elif preset.endswith("FastToSlow"):
                props["speed"] = (Entity(keyword="fast"), Entity(keyword="slow"))
            elif res1 and re.fullmatch(r"[0-9.]+", res1):
                props["speed"] = (Entity(float(res1), "Hz"), Entity(float(res2 or res1), "Hz"))
            return Capability(rng, "ShutterStrobe", props=props,
                              extra={"shutterEffect": effect, "randomTiming": "Random" in preset}, comment=text)
        if preset in ("ColorMacro", "ColorDoubleMacro") and res1:
            colors = tuple(x for x in (res1, res2 if preset == "ColorDoubleMacro" else None) if x)
            if all(x.lower() == "#000000" for x in colors):
                # "Black" on a colour macro channel is its "no macro" value (LED fixtures mix
                # with their emitters there); a black filter would be a shutter, not a colour
                return Capability(rng, "WheelSlot", props={"slotNumber": (Entity(1.0), Entity(1.0))},
                                  extra={"wheel": wheel_name}, comment=text)
            if all(re.fullmatch(r"#[0-9a-fA-F]{6}", x) for x in colors):
                n = slot_number(WheelSlot(type="Color", name=text or None, colors=tuple(x.lower() for x in colors)))
                return Capability(rng, "WheelSlot", props={"slotNumber": (Entity(n), Entity(n))},
                                  extra={"wheel": wheel_name}, comment=text)
        if preset in ("GoboMacro", "GoboShakeMacro") and res1:
            # QLC+'s own "Others/open.svg" is the wheel's open slot (434 library ranges): a gobo
            # named "open" without an image put a gobo in the beam at 0 and warned of it
            n = 1 if res1.replace("\\", "/").lower() == "others/open.svg" else \
                slot_number(WheelSlot(type="Gobo", name=Path(res1).stem, resource=res1))
            kind = "WheelShake" if preset == "GoboShakeMacro" else "WheelSlot"
            return Capability(rng, kind, props={"slotNumber": (Entity(n), Entity(n))},
                              extra={"wheel": wheel_name}, comment=text)
        if wheel_kind and re.fullmatch(r"(open|white|no gobo|open/hole)", low):
            return Capability(rng, "WheelSlot", props={"slotNumber": (Entity(1.0), Entity(1.0))},
                              extra={"wheel": wheel_name}, comment=text)
        if wheel_kind == "Color" and _COLOUR_OFF.fullmatch(low):
            # a colour macro switched off: the emitters mix as they are. Read as Generic, the
            # encoder cleared such a channel for a mix with its first white-named range instead
            # (Cameo ROOT Par 6 "11 Channel": 102-109 "Warm White" on a channel that overrides
            # the RGBWA+UV mix, so red sent warm white to the rig)
            return Capability(rng, "NoFunction", comment=text)
        named = col.color_of_name(text) if wheel_kind == "Color" and not preset and not res1 else None
        if named is not None and len(text.split()) <= 3 and not re.search(r"\d", text):
            # a colour named only in the text (older definitions: the Futurelight DJScan250's wheel is
            # "White", "Dark Blue", "Pink"..., no Res1): a slot of that colour, as the GDTF reader
            # reads slot names; without it every colour of the wheel rendered white. Only a plain
            # name: a sentence or a numbered filter ("Filter 4 (Medium Bastard Amber)") may say more
            n = 1 if named == "#ffffff" else slot_number(WheelSlot(type="Color", name=text, colors=(named,)))
            return Capability(rng, "WheelSlot", props={"slotNumber": (Entity(n), Entity(n))},
                              extra={"wheel": wheel_name}, comment=text)
        if group == "Shutter":
            if low.startswith("open") or low == "on":
                return Capability(rng, "ShutterStrobe", extra={"shutterEffect": "Open"}, comment=text)
            if low.startswith("close") or low.startswith("blackout"):
                return Capability(rng, "ShutterStrobe", extra={"shutterEffect": "Closed"}, comment=text)
            if "strobe" in low:
                return _strobe_from_text(rng, low, text)
        if group == "Intensity" and colour in _COLORS:
            return Capability(rng, "ColorIntensity", extra={"color": _COLORS[colour]}, comment=text)
        if group == "Intensity" and not preset and rng != (0, 255) and _SETTING_CHANNEL.search(
                re.sub(r"\(.*?\)", "", name)):
            return _setting_capability(rng, low, text)
        if group == "Intensity" and not preset:
            # a dimmer channel that also blacks out, strobes or snaps to full over parts of its range
            # (QLC+ files put programs and shutters in the Intensity group too: read the text)
            if rng == (0, 255) or re.search(r"dim|intens|brightness|fade|level|%", low):
                return Capability(rng, "Intensity", comment=text)
            if re.search(r"strob", low):
                return _strobe_from_text(rng, low, text)
            if re.search(r"\b(closed?|black[- ]?out|off|dark)\b", low):
                return Capability(rng, "Intensity", props={"brightness": (Entity(0.0, "%"), Entity(0.0, "%"))},
                                  comment=text)
            if re.search(r"\b(open|full|on)\b", low):
                return Capability(rng, "Intensity", props={"brightness": (Entity(100.0, "%"), Entity(100.0, "%"))},
                                  comment=text)
            if low in ("", "no function", "nothing"):
                return Capability(rng, "NoFunction", comment=text)
            return Capability(rng, "Generic", comment=text)
        if group in ("Pan", "Tilt") and re.search(r"\b(control|mode|speed|macro|time|reset)\b", name, re.I):
            return Capability(rng, "Generic", comment=text)  # a Pan-group setting, not a position
        if group in ("Pan", "Tilt"):
            # QLC+ maps a position channel's value linearly over the whole range, whatever
            # the capability texts say: each range is its share of PanMax/TiltMax
            top = self.pan_max if group == "Pan" else self.tilt_max
            ends = ((Entity(rng[0] / 255 * top, "deg"), Entity(rng[1] / 255 * top, "deg")) if top
                    else (Entity(rng[0] / 255 * 100, "%"), Entity(rng[1] / 255 * 100, "%")))
            return Capability(rng, group, props={"angle": ends}, comment=text)
        if group == "Prism" and "prism" in low:
            # "No prism", "Prism excluded": the prism out, where the encoder takes it out
            if _PRISM_OUT.search(low):
                return Capability(rng, "NoFunction", comment=text)
            facets = re.search(r"\b([2-9]|1\d)\s*-?\s*(?:x\s*)?fac(?:et|e)s?\b", low)  # "3 facet prism", "5 Face Prism"
            return Capability(rng, "Prism", extra={"facets": int(facets.group(1))} if facets else {}, comment=text)
        if group == "Prism" and _PRISM_CHANNEL_OUT.fullmatch(low):
            # a prism channel's "Open" or "Off" (the Robe Robin T1 Profile: 0-19 "Open", 20-127
            # "Prism"): the prism out. Read as Generic, prism: false found no value to go to
            return Capability(rng, "NoFunction", comment=text)
        if preset.startswith("Reset") or preset.startswith("Lamp") or group == "Maintenance":
            return Capability(rng, "Maintenance", comment=text)
        if preset == "NoFunction" or low in ("no function", "nothing"):
            return Capability(rng, "NoFunction", comment=text)
        return Capability(rng, "Generic", comment=text)


# A colour-group range that switches the macro or wheel off ("Off", "Color off", "Macro colour off",
# "None", "No colour macro / use RGB channels"); "LEDs off", "Blackout" or "Laser off" are dark, not these
_COLOUR_OFF = re.compile(r"(?:(?:colou?r )?macros? )?(?:colou?r )?off|none|no colou?r(?: macro)?(?: / use rgb channels)?"
                         r"|no function \(off\)|off \(no function\)")


# A channel named for one setting of the beam ("Frost", "Iris", "Zoom - Coarse", "Focus 1"); a fine
# byte, a speed, a time or a macro channel is not one, nor is a laser's "Zoom" (a pattern's size)
_BEAM_NAME = re.compile(r"\s*(frost|iris|zoom|focus)(?:\s*-?\s*(?:coarse|\(coarse\)|msb|[12]))?\s*", re.IGNORECASE)
# a frost channel named for its filter ("Light Frost", "Heavy Frost", "Frost1 light", "Frost Filter")
_FROST_NAME = re.compile(r"\s*(?:(?:light|medium|heavy|soft|strong)\s+frost(?:\s*[12])?|frost\s*[12]?\s*"
                         r"(?:light|medium|heavy|soft|strong|filter))\s*", re.IGNORECASE)
# a frost range named by its strength alone ("Light frost", "Medium frost", "Heavy frost")
_FROST_LEVEL = re.compile(r"(light|slight|soft|medium|heavy|strong)\s+frost")
_FROST_LEVELS = {"light": 100 / 3, "slight": 100 / 3, "soft": 100 / 3, "medium": 200 / 3, "heavy": 100.0, "strong": 100.0}
_BEAM_NOT_A_SETTING = re.compile(r"puls|strob|random|macro|effect|auto|speed|sound|shak|reset|program|chase|"
                                 r"loop|rotat|alternat|mode|time|music|audio|ascen|descen", re.IGNORECASE)
# the words of each end of a beam setting: the first tuple item is frost out, iris open, zoom
# narrow, focus near (the start of the usual direction)
_BEAM_ENDS = {
    "Frost": (re.compile(r"\bno\b|\boff\b|\bopen|exclud|retract|\bout\b|\b0 ?%|\bmin|disabl|deactivat"),
              re.compile(r"\bfull|\bon\b|insert(?!ion)|\b100 ?%|\bmax|\bclos|enabl|(?<!de)activat|\bin\b")),
    "Iris": (re.compile(r"\bopen|\bmax|\bwide|\bbig|\blarge"), re.compile(r"\bclose|\bmin|\bnarrow|\bsmall")),
    "Zoom": (re.compile(r"\bsmall|\bnarrow|\bmin|\bspot|\bin\b"), re.compile(r"\bbig|\bwide|\bmax|\bflood|\bout\b|\blarge")),
    "Focus": (re.compile(r"\bnear|\bclose|\bin\b"), re.compile(r"\bfar|\binfinit|\bout\b")),
}
# a text that runs between two states ("open to closed", "0% - 100%", "Max -> Min")
_RANGE_WORDS = re.compile(r"\bto\b|→|->|>|<|\s[-–~…]\s?|\d\s?[-–~…]\s?\d|…")
_AMOUNT_WORDS = re.compile(r"linear|variable|insertion|adjust|continuous|proportional|%")
# an amount from one percentage to another ("0-100%", "0 to 100 %", "0% -> 100%", "0~100%")
_PERCENT_SPAN = re.compile(r"(?<![\d.])(\d{1,3}(?:\.\d+)?)\s*%?\s*(?:-|–|~|to|->|→|>)\s*(\d{1,3}(?:\.\d+)?)\s*%")
# QLC+ capability presets that say a direction
_CAP_PRESET_WORDS = {"SmallToBig": "small to big ", "BigToSmall": "big to small "}


# a prism taken out ("No prism", "Prism excluded" was a prism put in on the Sharpy)
_PRISM_OUT = re.compile(r"\b(no|open|off|out|excluded?|disengaged?|removed?|disabled?|without|none)\b")
# a prism channel's range that names no prism and only says it is out ("Open", "Off", "Open (no prism)")
_PRISM_CHANNEL_OUT = re.compile(r"(open|off|out|none|empty|no effect|white|clear|single spot|open position|open/hole|"
                                r"open position/hole)(\s*\(.*\))?|.*\(open\)")
# a rotation channel's range that takes the prism out: the channel puts it in too
_PRISM_TAKEN_OUT = re.compile(r"\bno prism|\bprism\s+(off|out|excluded?|disengaged?|removed?|disabled?)\b|"
                              r"\bwithout prism")
_PRISM_TURN_NAME = re.compile(r"\brot\b|rotation|rotate\b|index|speed|spin|angle|direction|zoom|enlarge|\bfine\b",
                              re.IGNORECASE)
_DEGREES = re.compile(r"(-?\d+(?:\.\d+)?)\s*(?:°|deg)")


# "Slot 4 → Slot 5", "Color 1 -> Color 2" (the wheel turning from one slot to the next), "Colour 1/Colour 2" (a split)
_BETWEEN = re.compile(r"\s*(.+?)\s*(→|->|–>|/)\s*(.+?)\s*")


def _between_slots(cap: Capability, slots: list[WheelSlot], wheel_name: str) -> Capability:
    """A wheel range the file names as running from one slot to the next one ("Slot 4 → Slot 5",
    "Open → Slot 1") or split between them ("Colour 1/Colour 2"): a position between the two
    slots, which the model blends, instead of no effect (a Viper colour scroll rendered white
    between its slots). Only neighbours on the wheel (the last slot's next is the first)."""
    m = _BETWEEN.fullmatch(cap.comment) if cap.type == "Generic" and cap.comment else None
    if m is None:
        return cap

    def number(label: str) -> int | None:
        low = label.lower()
        if low in ("open", "white", "open white", "no colour", "no color"):
            return 1
        return next((i + 1 for i, s in enumerate(slots) if s.name and s.name.lower() == low), None)

    a, b = number(m.group(1)), number(m.group(3))
    if a is None or b is None:
        return cap
    if b == 1 and a == len(slots):
        b = a + 1                      # the last slot back to the open one: on round
    if b != a + 1 and a != b + 1:
        return cap
    if m.group(2) == "/":
        half = Entity((a + b) / 2)
        return replace(cap, type="WheelSlot", props={"slotNumber": (half, half)}, extra={"wheel": wheel_name})
    return replace(cap, type="WheelSlot", props={"slotNumber": (Entity(float(a)), Entity(float(b)))},
                   extra={"wheel": wheel_name})


def _prism_rotation(c, rng: tuple[int, int]) -> Capability:
    """One range of a prism rotation or index channel: an indexed angle ("Position 90°", "Prism
    stop, indexed at 45°"), a rotation ("CW rotation, fast → slow", "Rotation (Slow 1.1rph to fast
    43rpm)"; counter-clockwise for ccw/backward/reverse), a stop, else no effect (``Generic``)."""
    text = (c.text or "").strip()
    low = text.lower()
    spins = re.search(r"rotat|spin|turn", low) and re.search(r"fast|slow", low)
    deg = _DEGREES.search(low)
    if deg and not spins:
        a = Entity(float(deg.group(1)), "deg")
        return Capability(rng, "PrismRotation", props={"angle": (a, a)}, comment=text)
    if spins:
        way = (" CCW" if re.search(r"\bccw\b|counter|anti|backward|reverse|left", low)
               else " CW" if re.search(r"\bcw\b|clockwise|forward|right", low) else "")
        rates = [float(n) / (60.0 if u == "rph" else 1.0) for n, u in re.findall(r"(\d+(?:\.\d+)?)\s*(rpm|rph)", low)]
        if len(rates) == 2:  # "Fast 43rpm to slow 1.1rph": the file's own speeds (OFL's sign: + is CW)
            sign = -1.0 if way == " CCW" else 1.0
            return Capability(rng, "PrismRotation", comment=text,
                              props={"speed": (Entity(sign * rates[0], "rpm"), Entity(sign * rates[1], "rpm"))})
        fast_first = low.find("fast") < low.find("slow") if "fast" in low and "slow" in low else "fast" in low
        ends = (Entity(keyword="fast" + way), Entity(keyword="slow" + way))
        return Capability(rng, "PrismRotation", props={"speed": ends if fast_first else ends[::-1]}, comment=text)
    if re.search(r"\bstop", low):
        return Capability(rng, "PrismRotation", props={"speed": (Entity(keyword="stop"), Entity(keyword="stop"))},
                          comment=text)
    if re.search(r"index", low) and rng[1] - rng[0] >= 8:
        return Capability(rng, "PrismRotation", props={"angle": (Entity(0.0, "deg"), Entity(360.0, "deg"))},
                          comment=text)
    return Capability(rng, "Generic", comment=text)


def _beam_function(name: str, group: str, root) -> str | None:
    """Frost, Iris, Zoom or Focus for a channel named so in a group that may hold it, else None."""
    m = _BEAM_NAME.fullmatch(name)
    kind = m.group(1).capitalize() if m else "Frost" if _FROST_NAME.fullmatch(name) else None
    if kind is None or group in ("Speed", "Maintenance", "Nothing", "Intensity", "Pan", "Tilt", "Colour"):
        return None
    if any((t.text or "").strip() == "Laser" for t in _kids(root, "Type")):
        return None
    return kind


def read(path: str | Path, **_: Any) -> FixtureProfile:
    path = Path(path)
    if path.suffix.lower() != ".qxf":
        head = path.read_bytes()[:512] if path.is_file() else b""
        if b"FixtureDefinition" not in head:
            raise NotMine()
    if path.stat().st_size > MAX_BYTES:
        raise FormatError(path, None, f"file is larger than {MAX_BYTES // (1024 * 1024)} MiB")
    data = path.read_bytes()
    try:
        # QLC+ files carry an empty <!DOCTYPE FixtureDefinition>; entities stay forbidden
        root = SafeET.fromstring(data, forbid_dtd=False, forbid_entities=True, forbid_external=True)
    except (LookupError, UnicodeError) as err:  # an XML declaration naming an unknown encoding
        raise FormatError(path, None, f"unreadable XML encoding ({err})") from None
    except DefusedXmlException as err:
        raise FormatError(path, None, f"refused unsafe XML ({type(err).__name__})") from None
    except SafeET.ParseError as err:
        raise FormatError(path, f"line {err.position[0]}", f"invalid XML: {err}") from None
    if _local(root.tag) != "FixtureDefinition":
        raise NotMine()
    return _Reader(root, str(path)).profile()


registry("profile").register(Format(
    name="qlc-qxf",
    description="QLC+ fixture definition",
    extensions=(".qxf",),
    read=read,
))


# An Intensity-group channel named as a setting (QLC+'s Eurolite LED PAR56 "Mode": 0-31 "Dimmer",
# 32-63 "Decreasing brightness"...; beamZ's "Auto Program": 0-15 "Off"; "Sound Sensitivity",
# "Dim Mode"): its ranges choose how the fixture runs, they are no fader. Read as one, "Dimmer"
# made 0-31 a dimmer at 0 % (a red scene rendered black) and "Off" a blackout. Parentheses are
# left out of the name ("Dimmer (5ch mode)" is a dimmer).
_SETTING_CHANNEL = re.compile(r"\b(mode|programs?|auto|automation|sound|sensitivity|functions?)\b", re.IGNORECASE)


def _strobe_from_text(rng: tuple[int, int], low: str, text: str) -> Capability:
    """A strobe range given no preset, read by its text: its rate where the text says it.

    "No strobe" and "Strobe open/off" are open; "1-20 Hz" are those rates; "slow to fast",
    "fast -> slow", "with increasing speed" run so; "Slow strobe" is slow; a range of 16 values or
    more that says nothing of the rate ("Strobe", "Strobe speed") runs slow to fast, as QLC+'s
    own StrobeSlowToFast does. Without a rate a cue's strobe_hz found no strobe to set (127
    library files: the Martin Acrobat's "Strobe, fast to slow", Briteq's "Strobe (slow to fast)").
    """
    if re.search(r"\bno\s+strob|\bstrobe\s+(?:open|off)\b|\bstrobe\s+led\s+on\b", low):
        return Capability(rng, "ShutterStrobe", extra={"shutterEffect": "Open"}, comment=text)
    hz = re.search(r"(\d+(?:\.\d+)?)\s*(?:hz)?\s*(?:-|–|~|to|->|→)\s*(\d+(?:\.\d+)?)\s*hz", low)
    slow, fast = low.find("slow"), low.find("fast")
    if hz:
        speed = (Entity(float(hz.group(1)), "Hz"), Entity(float(hz.group(2)), "Hz"))
    elif slow >= 0 and fast >= 0:
        speed = (Entity(keyword="slow"), Entity(keyword="fast"))[:: 1 if slow < fast else -1]
    elif re.search(r"increas", low):
        speed = (Entity(keyword="slow"), Entity(keyword="fast"))
    elif re.search(r"decreas", low):
        speed = (Entity(keyword="fast"), Entity(keyword="slow"))
    elif slow >= 0 or fast >= 0:
        speed = (Entity(keyword="slow" if slow >= 0 else "fast"),) * 2
    elif rng[1] - rng[0] >= 15:
        speed = (Entity(keyword="slow"), Entity(keyword="fast"))
    else:
        return Capability(rng, "ShutterStrobe", extra={"shutterEffect": "Strobe"}, comment=text)
    return Capability(rng, "ShutterStrobe", props={"speed": speed},
                      extra={"shutterEffect": "Strobe", "randomTiming": "random" in low}, comment=text)


def _setting_capability(rng: tuple[int, int], low: str, text: str) -> Capability:
    """One range of a setting channel (see ``_SETTING_CHANNEL``) by its text.

    Only the light itself switched off (``LEDs off``, ``Laser off``, ``Blackout``) is dark, and
    ``on``/``open``/``full`` lit; a program or sound mode off, the manual (dimmer) mode, a dimmer
    curve or no function leave the DMX channels in control (no function); anything else is a
    program the model does not run (generic).
    """
    if re.search(r"strob", low):
        return Capability(rng, "ShutterStrobe", extra={"shutterEffect": "Strobe"}, comment=text)
    if re.search(r"black[- ]?out|\b(leds?|laser|lamps?|lights?)\b.*\boff\b", low):
        return Capability(rng, "Intensity", props={"brightness": (Entity(0.0, "%"), Entity(0.0, "%"))}, comment=text)
    if re.search(r"\b(open|full|on)\b", low):
        return Capability(rng, "Intensity", props={"brightness": (Entity(100.0, "%"), Entity(100.0, "%"))},
                          comment=text)
    if low == "" or re.search(r"\b(off|no function|nothing|not functional|no effect|manual|dimmer|console|"
                              r"default|standard|linear)\b", low):
        return Capability(rng, "NoFunction", comment=text)
    return Capability(rng, "Generic", comment=text)

