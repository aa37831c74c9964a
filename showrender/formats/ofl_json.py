"""Open Fixture Library fixture JSON (``schemas/fixture.json``, version 12).

A file is validated against the OFL JSON schemas (jsonschema, draft 2020-12,
references resolved from a local copy, never the network): the copy shipped
in the package (``ofl_schemas/``, OFL's MIT licence beside it), or
``$SHOWRENDER_OFL_SCHEMAS``. The validator is compiled once per schema
folder and a document is validated once per content (see
:class:`_FastSchema` for why this takes milliseconds, not seconds). The
reader's own structural checks still refuse every field it uses that has
the wrong shape, with the file and the field named, so a file read without
validation (the built-ins, validated by the test suite) is still safe.

Matrix fixtures (``templateChannels`` + ``matrix``) are expanded into plain
channels per pixel so that footprints and offsets are the real ones.
"""

from __future__ import annotations

import json
import os
import re
from functools import lru_cache
from pathlib import Path
from typing import Any

from showrender.errors import FormatError, NotMine
from showrender.formats.limits import parse_json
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

SCHEMA_URL = "https://raw.githubusercontent.com/OpenLightingProject/open-fixture-library/master/schemas/fixture.json"
MAX_BYTES = 8 * 1024 * 1024
_ENTITY = re.compile(r"^(-?[0-9]+(?:\.[0-9]+)?)(deg|%|Hz|rpm|bpm|K|lm|ms|s|m\^3/min|m)$")
_RESOLUTION = {"8bit": 1, "16bit": 2, "24bit": 3}


def parse_entity(value: Any, where: str, source: str) -> Entity:
    """``"44deg"`` -> Entity(44, "deg"); ``"fast CW"`` -> Entity(keyword=...); numbers stay bare."""
    if isinstance(value, bool) or not isinstance(value, (str, int, float)):
        raise FormatError(source, where, f"expected a value such as '10deg' or 'fast', found {value!r}")
    if not isinstance(value, str):
        return Entity(float(value), "")
    m = _ENTITY.match(value.strip())
    if m:
        return Entity(float(m.group(1)), m.group(2))
    if not value.strip():
        raise FormatError(source, where, "expected a value, found an empty string")
    return Entity(keyword=value.strip())


# ---------------------------------------------------------------------------
# Schema validation

PACKAGED_SCHEMAS = Path(__file__).parent / "ofl_schemas"


def schema_dir() -> Path | None:
    """The OFL schemas: ``$SHOWRENDER_OFL_SCHEMAS`` when set, else the copy shipped in the package."""
    env = os.environ.get("SHOWRENDER_OFL_SCHEMAS")
    for c in ([Path(env)] if env else []) + [PACKAGED_SCHEMAS]:
        if (c / "fixture.json").is_file():
            return c
    return None


def _canonical(value: Any) -> Any:
    """A hashable form of a JSON value under JSON Schema equality (1 == 1.0, True != 1)."""
    if isinstance(value, bool):
        return ("b", value)
    if isinstance(value, (int, float)):
        return ("n", value)
    if isinstance(value, str):
        return ("s", value)
    if value is None:
        return ("z",)
    if isinstance(value, list):
        return ("l", tuple(_canonical(v) for v in value))
    if isinstance(value, dict):
        return ("d", frozenset((k, _canonical(v)) for k, v in value.items()))
    return ("o", repr(value))


class _FastSchema:
    """The OFL fixture schema compiled once per schema folder, with three speed-ups.

    jsonschema takes 5-45 s for a large OFL file (ax3-lightdrop, 94 kB);
    these keep its answers and cut that to well under a second:

    - ``oneOf`` with OFL's ``discriminator`` (capability and wheel-slot
      types) checks only the branch whose ``type`` constant matches, as OFL's
      own validator (ajv with ``discriminator: true``) does; an unknown type
      falls back to the plain ``oneOf`` and its error.
    - ``uniqueItems`` by hashing a canonical form, not jsonschema's pairwise
      comparison (quadratic in a list of a hundred capabilities).
    - a ``$ref`` whose target already accepted an equal value is not checked
      again (OFL files repeat capabilities, entities and template channels);
      only acceptances are remembered, so every error is found afresh.
    """

    MEMO_LIMIT = 200_000

    def __init__(self, directory: Path):
        from jsonschema import Draft202012Validator, _keywords, validators
        from jsonschema.exceptions import ValidationError
        from referencing import Registry
        from referencing.jsonschema import DRAFT202012

        resources = []
        root = None
        for p in sorted(directory.glob("*.json")):
            doc = json.loads(p.read_text(encoding="utf-8"))
            if not isinstance(doc, dict):
                continue
            # all OFL schemas are draft 2020-12; without "$schema" a $ref keeps this
            # (extended) validator class instead of switching back to the stock one
            doc.pop("$schema", None)
            if p.name == "fixture.json":
                root = doc
            if "$id" in doc:  # plugin.json and a few others are not referenced
                resources.append((doc["$id"], DRAFT202012.create_resource(doc)))
        if root is None:
            raise FileNotFoundError(directory / "fixture.json")
        accepted: set = set()

        def one_of(validator, alternatives, instance, schema):
            disc = schema.get("discriminator")
            prop = disc.get("propertyName") if isinstance(disc, dict) else None
            if prop and isinstance(instance, dict) and prop in instance:
                for i, sub in enumerate(alternatives):
                    const = sub.get("properties", {}).get(prop, {}).get("const") if isinstance(sub, dict) else None
                    if const is not None and const == instance[prop]:
                        yield from validator.descend(instance, sub, schema_path=i)
                        return
            yield from _keywords.oneOf(validator, alternatives, instance, schema)

        def unique_items(validator, unique, instance, schema):
            if unique and validator.is_type(instance, "array"):
                seen: dict = {}
                for i, item in enumerate(instance):
                    key = _canonical(item)
                    if key in seen:
                        yield ValidationError(f"has non-unique elements: [{i}] repeats [{seen[key]}]")
                        return
                    seen[key] = i

        def ref(validator, target, instance, schema):
            # the dict holding "$ref" fixes both the target and the base it resolves from
            key = (id(schema), _canonical(instance))
            if key in accepted:
                return
            errors = list(_keywords.ref(validator, target, instance, schema))
            if not errors:
                if len(accepted) > self.MEMO_LIMIT:
                    accepted.clear()
                accepted.add(key)
            yield from errors

        cls = validators.extend(Draft202012Validator, {"oneOf": one_of, "uniqueItems": unique_items, "$ref": ref})
        self.root = root
        self.validator = cls(root, registry=Registry().with_resources(resources))


@lru_cache(maxsize=4)
def _validator(directory: str) -> _FastSchema:
    return _FastSchema(Path(directory))


# sha256 of a document's canonical JSON -> schema folder it was validated against
_VALIDATED: dict[tuple[str, str], bool] = {}


def _content_key(data: Any) -> str:
    import hashlib

    text = json.dumps(data, sort_keys=True, ensure_ascii=False, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def validate_schema(data: Any, source: str, directory: Path | None = None) -> bool:
    """Validate ``data`` against the OFL fixture schema; False when no schema copy exists.

    Raises FormatError naming the first offending field. A document whose
    content was validated before (same JSON, same schema folder) is not
    validated again in this process.
    """
    directory = directory or schema_dir()
    if directory is None:
        return False
    key = (_content_key(data), str(directory))
    if key in _VALIDATED:
        return True
    from jsonschema.exceptions import best_match

    err = best_match(_validator(str(directory)).validator.iter_errors(data))
    if err is not None:
        where = ".".join(str(p) for p in err.absolute_path) or None
        msg = err.message if len(err.message) < 240 else err.message[:237] + "..."
        raise FormatError(source, where, f"does not follow the OFL schema: {msg}")
    if len(_VALIDATED) > 4096:
        _VALIDATED.clear()
    _VALIDATED[key] = True
    return True


# ---------------------------------------------------------------------------
# Structural reading


class _Reader:
    def __init__(self, data: dict, source: str, resources: Path | None):
        self.data = data
        self.source = source
        self.resources = resources
        self.warnings: list[str] = []

    def fail(self, where: str, msg: str):
        raise FormatError(self.source, where, msg)

    def obj(self, value: Any, where: str) -> dict:
        if not isinstance(value, dict):
            self.fail(where, f"expected an object, found {type(value).__name__}")
        return value

    def arr(self, value: Any, where: str) -> list:
        if not isinstance(value, list):
            self.fail(where, f"expected a list, found {type(value).__name__}")
        return value

    def text(self, value: Any, where: str) -> str:
        if not isinstance(value, str) or not value:
            self.fail(where, f"expected a non-empty string, found {value!r}")
        return value

    def num(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"expected a number, found {value!r}")
        return float(value)

    def dmx(self, value: Any, where: str, resolution: int) -> int:
        top = (1 << (8 * resolution)) - 1
        if isinstance(value, str) and value.endswith("%"):
            try:
                pct = float(value[:-1])
            except ValueError:
                self.fail(where, f"expected a DMX value or percentage, found {value!r}")
            if not 0 <= pct <= 100:
                self.fail(where, f"percentage out of 0..100%: {value!r}")
            return round(pct / 100 * top)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(where, f"expected an integer DMX value, found {value!r}")
        if not 0 <= value <= top:
            self.fail(where, f"DMX value {value} outside 0..{top} for a {8 * resolution}-bit channel")
        return value

    # -- physical ------------------------------------------------------------

    def physical(self, value: Any, where: str) -> Physical | None:
        if value is None:
            return None
        p = self.obj(value, where)
        bulb = self.obj(p.get("bulb", {}), f"{where}.bulb")
        lens = self.obj(p.get("lens", {}), f"{where}.lens")
        lens_deg = None
        if "degreesMinMax" in lens:
            mm = self.arr(lens["degreesMinMax"], f"{where}.lens.degreesMinMax")
            if len(mm) != 2:
                self.fail(f"{where}.lens.degreesMinMax", "expected [min, max]")
            lens_deg = (self.num(mm[0], f"{where}.lens.degreesMinMax[0]"),
                        self.num(mm[1], f"{where}.lens.degreesMinMax[1]"))
        dims = None
        if "dimensions" in p:
            d = self.arr(p["dimensions"], f"{where}.dimensions")
            if len(d) != 3:
                self.fail(f"{where}.dimensions", "expected [width, height, depth]")
            dims = tuple(self.num(x, f"{where}.dimensions[{i}]") for i, x in enumerate(d))

        def opt(obj, key, w):
            return None if key not in obj else self.num(obj[key], w)

        return Physical(
            lumens=opt(bulb, "lumens", f"{where}.bulb.lumens"),
            color_temperature_k=opt(bulb, "colorTemperature", f"{where}.bulb.colorTemperature"),
            lens_deg=lens_deg,
            bulb=bulb.get("type") if isinstance(bulb.get("type"), str) else None,
            power_w=opt(p, "power", f"{where}.power"),
            weight_kg=opt(p, "weight", f"{where}.weight"),
            dimensions_mm=dims,
        )

    # -- wheels --------------------------------------------------------------

    def slot_warnings(self, wheels: dict[str, Wheel]) -> None:
        for name, wheel in wheels.items():
            for i, slot in enumerate(wheel.slots):
                if slot.type == "Gobo" and slot.resource is not None and slot.image is None:
                    self.warnings.append(f"wheels.{name}.slots[{i}].resource: gobo image {slot.resource!r} not found "
                                         "beside the library; the slot renders open unless the venue names it")

    def wheels(self) -> dict[str, Wheel]:
        out = {}
        raw = self.obj(self.data.get("wheels", {}), "wheels")
        for name, w in raw.items():
            where = f"wheels.{name}"
            w = self.obj(w, where)
            slots = []
            for i, s in enumerate(self.arr(w.get("slots"), f"{where}.slots")):
                slots.append(self.slot(s, f"{where}.slots[{i}]"))
            if not slots:
                self.fail(f"{where}.slots", "a wheel needs at least one slot")
            out[name] = Wheel(name=name, slots=tuple(slots), direction=w.get("direction"))
        return out

    def slot(self, value: Any, where: str) -> WheelSlot:
        s = self.obj(value, where)
        kind = self.text(s.get("type"), f"{where}.type")
        colors = tuple(self.text(c, f"{where}.colors[{i}]")
                       for i, c in enumerate(self.arr(s.get("colors", []), f"{where}.colors")))
        for i, c in enumerate(colors):
            if not re.fullmatch(r"#[0-9a-fA-F]{6}", c):
                self.fail(f"{where}.colors[{i}]", f"expected a colour like '#ff8000', found {c!r}")
        resource = s.get("resource")
        image = None
        if resource is not None:
            resource = self.text(resource, f"{where}.resource")
            image = self.resolve_resource(resource)

        def ent(key):
            return None if key not in s else parse_entity(s[key], f"{where}.{key}", self.source)

        facets = s.get("facets")
        if facets is not None and (isinstance(facets, bool) or not isinstance(facets, int) or facets < 2):
            self.fail(f"{where}.facets", f"expected an integer >= 2, found {facets!r}")
        name = s.get("name")
        return WheelSlot(
            type=kind,
            name=self.text(name, f"{where}.name") if name is not None else None,
            colors=colors,
            color_temperature=ent("colorTemperature"),
            resource=resource,
            image=image,
            facets=facets,
            open_percent=ent("openPercent"),
            frost_intensity=ent("frostIntensity"),
        )

    def resolve_resource(self, resource: str) -> str | None:
        if self.resources is None or ".." in resource:
            return None
        base = self.resources / resource
        for ext in (".svg", ".png", ".jpg", ".jpeg", ".gif"):
            cand = base.with_name(base.name + ext)
            if cand.is_file():
                return str(cand)
        return None

    # -- channels ------------------------------------------------------------

    def capability(self, value: Any, where: str, resolution: int, whole: bool) -> Capability:
        c = self.obj(value, where)
        kind = self.text(c.get("type"), f"{where}.type")
        top = (1 << (8 * resolution)) - 1
        if whole:
            lo, hi = 0, top
        else:
            rng = self.arr(c.get("dmxRange"), f"{where}.dmxRange")
            if len(rng) != 2:
                self.fail(f"{where}.dmxRange", f"expected [start, end], found {rng!r}")
            lo = self.dmx(rng[0], f"{where}.dmxRange[0]", resolution)
            hi = self.dmx(rng[1], f"{where}.dmxRange[1]", resolution)
            if lo > hi:
                self.fail(f"{where}.dmxRange", f"start {lo} is after end {hi}")
        props: dict[str, tuple[Entity, Entity]] = {}
        extra: dict[str, Any] = {}
        if isinstance(c.get("helpWanted"), str):  # OFL's own mark of a figure its authors doubt
            self.warnings.append(f"{where}: OFL asks for help here: {c['helpWanted']}")
        for key, val in c.items():
            if key in ("type", "dmxRange", "comment", "helpWanted", "menuClick", "switchChannels"):
                continue
            if key.endswith("Start") and key[:-5] + "End" in c:
                base = key[:-5]
                if base in ("colors",):
                    extra["colorsStart"] = val
                    continue
                props[base] = (self.entity(base, val, f"{where}.{key}"),
                               self.entity(base, c[base + "End"], f"{where}.{base}End"))
            elif key.endswith("End") and key[:-3] + "Start" in c:
                continue
            elif key.endswith("Start") or key.endswith("End"):
                self.fail(f"{where}.{key}", f"{key} needs its {'End' if key.endswith('Start') else 'Start'} partner")
            elif key == "blade":  # OFL: a side name or a blade number
                extra[key] = val if isinstance(val, (int, float)) and not isinstance(val, bool) \
                    else self.text(val, f"{where}.{key}")
            elif key in ("shutterEffect", "color", "wheel", "effectName", "effectPreset", "fogType", "isShaking"):
                extra[key] = self.text(val, f"{where}.{key}")
            elif key in ("soundControlled", "randomTiming"):
                extra[key] = bool(val)
            elif key == "colors":
                extra["colors"] = tuple(self.text(x, f"{where}.colors[{i}]")
                                        for i, x in enumerate(self.arr(val, f"{where}.colors")))
            else:
                e = self.entity(key, val, f"{where}.{key}")
                props[key] = (e, e)
        if kind == "WheelSlot" or kind.startswith("Wheel"):
            wheel = extra.get("wheel")
            if wheel is not None and not isinstance(wheel, str):
                self.fail(f"{where}.wheel", f"expected a wheel name, found {wheel!r}")
        switch = {}
        if "switchChannels" in c:
            for alias, target in self.obj(c["switchChannels"], f"{where}.switchChannels").items():
                switch[alias] = self.text(target, f"{where}.switchChannels.{alias}")
        comment = c.get("comment", "")
        return Capability(dmx_range=(lo, hi), type=kind, props=props, extra=extra, switch=switch,
                          comment=comment if isinstance(comment, str) else "")

    def entity(self, name: str, value: Any, where: str) -> Entity:
        if name == "slotNumber":
            return Entity(self.num(value, where), "")
        return parse_entity(value, where, self.source)

    def channel(self, key: str, value: Any, where: str) -> Channel:
        ch = self.obj(value, where)
        fine = tuple(self.text(f, f"{where}.fineChannelAliases[{i}]")
                     for i, f in enumerate(self.arr(ch.get("fineChannelAliases", []), f"{where}.fineChannelAliases")))
        if "dmxValueResolution" in ch:
            res = _RESOLUTION.get(ch["dmxValueResolution"])
            if res is None:
                self.fail(f"{where}.dmxValueResolution", f"expected 8bit, 16bit or 24bit, found {ch['dmxValueResolution']!r}")
        else:
            res = 1 + len(fine)
        if res > 1 + len(fine):
            self.fail(f"{where}.dmxValueResolution", f"{8 * res}-bit values need {res - 1} fine channel(s), found {len(fine)}")
        caps: list[Capability] = []
        if "capability" in ch and "capabilities" in ch:
            self.fail(where, "has both 'capability' and 'capabilities'")
        if "capability" in ch:
            caps.append(self.capability(ch["capability"], f"{where}.capability", res, whole=True))
        elif "capabilities" in ch:
            raw = self.arr(ch["capabilities"], f"{where}.capabilities")
            for i, c in enumerate(raw):
                caps.append(self.capability(c, f"{where}.capabilities[{i}]", res, whole=False))
            self.check_ranges(caps, f"{where}.capabilities", res)
        else:
            self.fail(where, "expected 'capability' or 'capabilities'")

        def dmx_opt(name):
            return None if name not in ch else self.dmx(ch[name], f"{where}.{name}", res)

        name = ch.get("name", key)
        return Channel(
            key=key,
            name=self.text(name, f"{where}.name"),
            capabilities=tuple(caps),
            fine_keys=fine,
            resolution=res,
            default_value=dmx_opt("defaultValue"),
            highlight_value=dmx_opt("highlightValue"),
            constant=bool(ch.get("constant", False)),
            precedence=ch.get("precedence", "LTP") if ch.get("precedence") in ("LTP", "HTP") else "LTP",
        )

    def check_ranges(self, caps: list[Capability], where: str, res: int) -> None:
        top = (1 << (8 * res)) - 1
        expect = 0
        for i, cap in enumerate(caps):
            lo, hi = cap.dmx_range
            if lo != expect:
                self.fail(f"{where}[{i}].dmxRange", f"expected to start at {expect} (ranges must be contiguous), found {lo}")
            expect = hi + 1
        if expect != top + 1:
            self.fail(f"{where}[{len(caps) - 1}].dmxRange", f"capabilities end at {expect - 1}, expected {top}")

    # -- matrix --------------------------------------------------------------

    def pixel_keys(self) -> tuple[list[str], dict[str, tuple[int, int, int]], dict[str, list[str]]]:
        matrix = self.obj(self.data.get("matrix"), "matrix")
        positions: dict[str, tuple[int, int, int]] = {}
        if "pixelKeys" in matrix:
            zs = self.arr(matrix["pixelKeys"], "matrix.pixelKeys")
            for z, ys in enumerate(zs):
                for y, xs in enumerate(self.arr(ys, f"matrix.pixelKeys[{z}]")):
                    for x, k in enumerate(self.arr(xs, f"matrix.pixelKeys[{z}][{y}]")):
                        if k is not None:
                            k = self.text(k, f"matrix.pixelKeys[{z}][{y}][{x}]")
                            if k in positions:
                                self.fail(f"matrix.pixelKeys[{z}][{y}][{x}]", f"pixel key {k!r} used twice")
                            positions[k] = (x + 1, y + 1, z + 1)
        elif "pixelCount" in matrix:
            count = self.arr(matrix["pixelCount"], "matrix.pixelCount")
            if len(count) != 3 or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in count):
                self.fail("matrix.pixelCount", f"expected three positive integers, found {count!r}")
            nx, ny, nz = count
            if nx * ny * nz > 4096:
                self.fail("matrix.pixelCount", f"{nx * ny * nz} pixels is more than this reader accepts (4096)")
            for z in range(nz):
                for y in range(ny):
                    for x in range(nx):
                        positions[_default_pixel_key(count, x + 1, y + 1, z + 1)] = (x + 1, y + 1, z + 1)
        else:
            self.fail("matrix", "expected 'pixelKeys' or 'pixelCount'")
        keys = list(positions)
        groups: dict[str, list[str]] = {}
        for g, members in self.obj(matrix.get("pixelGroups", {}), "matrix.pixelGroups").items():
            where = f"matrix.pixelGroups.{g}"
            if members == "all":
                groups[g] = sorted(keys, key=_natural)
            elif isinstance(members, list):
                for i, m in enumerate(members):
                    if not isinstance(m, str) or m not in positions:
                        self.fail(f"{where}[{i}]", f"unknown pixel key {m!r}")
                groups[g] = list(members)
            elif isinstance(members, dict):
                # OFL orders a constrained group by name when a name rule is given, else by X, Y, Z
                order = sorted(keys, key=_natural) if "name" in members else keys
                groups[g] = [k for k in order if self.pixel_matches(k, positions[k], members, where)]
            else:
                self.fail(where, f"expected 'all', a list or constraints, found {members!r}")
        return keys, positions, groups

    def pixel_matches(self, key: str, pos: tuple[int, int, int], cons: dict, where: str) -> bool:
        for axis, value in zip("xyz", pos):
            for rule in cons.get(axis, []):
                if not _pixel_rule(rule, value):
                    return False
        for pattern in cons.get("name", []):
            if not re.search(pattern, key):
                return False
        return True

    def expand_matrix(self):
        """Resolve template channels per pixel (and group): raw channel dicts by key."""
        templates = self.obj(self.data.get("templateChannels", {}), "templateChannels")
        if not templates:
            return {}, [], {}, {}, {}
        keys, positions, groups = self.pixel_keys()
        resolved: dict[str, Any] = {}
        pixel_of: dict[str, str] = {}
        for tkey, raw in templates.items():
            self.obj(raw, f"templateChannels.{tkey}")
            for pixel in keys + list(groups):
                text = json.dumps(raw).replace("$pixelKey", pixel.replace("\\", "\\\\").replace('"', '\\"'))
                resolved[tkey.replace("$pixelKey", pixel)] = json.loads(text)
                pixel_of[tkey.replace("$pixelKey", pixel)] = pixel
        return resolved, keys, positions, groups, pixel_of

    def repeat_order(self, repeat: Any, keys: list[str], positions, groups, where: str) -> list[str]:
        if isinstance(repeat, list):
            for i, k in enumerate(repeat):
                if not isinstance(k, str) or (k not in positions and k not in groups):
                    self.fail(f"{where}[{i}]", f"unknown pixel or group {k!r}")
            return list(repeat)
        if repeat == "eachPixelABC":
            return sorted(keys, key=_natural)
        if repeat == "eachPixelGroup":
            return list(groups)
        if isinstance(repeat, str) and re.fullmatch(r"eachPixel[XYZ]{3}", repeat) and len(set(repeat[-3:])) == 3:
            order = repeat[-3:]
            idx = {"X": 0, "Y": 1, "Z": 2}
            # the first letter changes fastest
            return sorted(keys, key=lambda k: tuple(positions[k][idx[a]] for a in reversed(order)))
        self.fail(where, f"unknown repeatFor {repeat!r}")
        return []

    # -- whole fixture -------------------------------------------------------

    def profile(self) -> FixtureProfile:
        d = self.data
        name = self.text(d.get("name"), "name")
        if "modes" not in d:
            self.fail("modes", "an OFL fixture needs 'modes'")
        raw_channels: dict[str, Any] = dict(self.obj(d.get("availableChannels", {}), "availableChannels"))
        templ, keys, positions, groups, templ_pixel = self.expand_matrix()
        for k, v in list(templ.items()):
            if k in raw_channels:
                # a group key can spell an available channel ('$pixelKey Dimmer' for the group
                # 'Master' is 'Master Dimmer'): OFL finds the available channel first
                del templ[k]
                continue
            raw_channels[k] = v
        if not raw_channels:
            self.fail("availableChannels", "the fixture defines no channels")
        channels: dict[str, Channel] = {}
        fine_of: dict[str, tuple[str, int]] = {}
        for key, raw in raw_channels.items():
            where = f"availableChannels.{key}" if key not in templ else f"templateChannels({key})"
            ch = self.channel(key, raw, where)
            if key in templ:
                ch = Channel(**{**ch.__dict__, "pixel": templ_pixel[key]})
            channels[key] = ch
            for i, f in enumerate(ch.fine_keys):
                if f in fine_of or f in raw_channels:
                    self.fail(f"{where}.fineChannelAliases", f"alias {f!r} is already a channel or alias")
                fine_of[f] = (key, i + 1)
        switch_of: dict[str, tuple[str, list[str]]] = {}
        for key, ch in channels.items():
            for cap in ch.capabilities:
                for alias, target in cap.switch.items():
                    if target not in channels and target not in fine_of:
                        self.fail(f"availableChannels.{key}", f"switchChannels target {target!r} is not a channel")
                    ctrl, targets = switch_of.setdefault(alias, (key, []))
                    if ctrl != key:
                        self.fail(f"availableChannels.{key}", f"switching alias {alias!r} is switched by two channels")
                    if target not in targets:
                        targets.append(target)
        wheels = self.wheels()
        self.slot_warnings(wheels)
        modes = []
        seen_names = set()
        for i, m in enumerate(self.arr(d["modes"], "modes")):
            mode = self.mode(m, f"modes[{i}]", channels, fine_of, switch_of, keys, positions, groups)
            if mode.name.lower() in seen_names:
                self.fail(f"modes[{i}].name", f"mode name {mode.name!r} used twice")
            seen_names.add(mode.name.lower())
            modes.append(mode)
        if not modes:
            self.fail("modes", "the fixture has no modes")
        physical = self.physical(d.get("physical"), "physical") or Physical()
        physical = Physical(**{**physical.__dict__, **_ranges_from_channels(channels)})
        cats = d.get("categories", [])
        for i, mode in enumerate(modes):
            if mode.footprint == 0:
                self.warnings.append(f"modes[{i}]: mode {mode.name!r} has no channels")
        return FixtureProfile(
            name=name,
            manufacturer="",
            channels=channels,
            modes=tuple(modes),
            wheels=wheels,
            physical=physical,
            short_name=d.get("shortName") if isinstance(d.get("shortName"), str) else None,
            categories=tuple(c for c in cats if isinstance(c, str)) if isinstance(cats, list) else (),
            source=self.source,
            format="ofl-json",
            warnings=tuple(self.warnings),
        )

    def mode(self, value, where, channels, fine_of, switch_of, keys, positions, groups) -> Mode:
        m = self.obj(value, where)
        name = self.text(m.get("name"), f"{where}.name")
        slots: list[Any] = []
        for i, entry in enumerate(self.arr(m.get("channels"), f"{where}.channels")):
            w = f"{where}.channels[{i}]"
            if isinstance(entry, dict):
                if entry.get("insert") != "matrixChannels":
                    self.fail(f"{w}.insert", f"expected 'matrixChannels', found {entry.get('insert')!r}")
                if not keys:
                    self.fail(w, "matrix channels inserted but the fixture has no matrix")
                order = self.repeat_order(entry.get("repeatFor"), keys, positions, groups, f"{w}.repeatFor")
                tkeys = self.arr(entry.get("templateChannels"), f"{w}.templateChannels")
                per_pixel = entry.get("channelOrder", "perPixel")
                if per_pixel not in ("perPixel", "perChannel"):
                    self.fail(f"{w}.channelOrder", f"expected perPixel or perChannel, found {per_pixel!r}")
                pairs = ([(p, t) for p in order for t in tkeys] if per_pixel == "perPixel"
                         else [(p, t) for t in tkeys for p in order])
                for p, t in pairs:
                    slots.append(None if t is None else str(t).replace("$pixelKey", p))
            elif entry is None or isinstance(entry, str):
                slots.append(entry)
            else:
                self.fail(w, f"expected a channel key, null or a matrix insert, found {entry!r}")
        if len(slots) > 512:
            self.fail(f"{where}.channels", f"{len(slots)} channels do not fit a DMX universe (512)")
        out = []
        for offset, key in enumerate(slots):
            w = f"{where}.channels[{min(offset, len(slots) - 1)}]"
            if key is None:
                out.append(ModeChannel(offset=offset, channel=None))
            elif key in channels:
                out.append(ModeChannel(offset=offset, channel=key, byte=0))
            elif key in fine_of:
                coarse, byte = fine_of[key]
                out.append(ModeChannel(offset=offset, channel=coarse, byte=byte, label=key))
            elif key in switch_of:
                ctrl, targets = switch_of[key]
                default = targets[0]
                ch = channels.get(ctrl)
                if ch is not None and ch.default_value is not None:
                    for cap in ch.capabilities:
                        if cap.dmx_range[0] <= ch.default_value <= cap.dmx_range[1] and key in cap.switch:
                            default = cap.switch[key]
                base, byte = (default, 0) if default in channels else fine_of[default]
                out.append(ModeChannel(offset=offset, channel=base, byte=byte, switch_alias=key,
                                       switch_targets=tuple(targets), switch_controller=ctrl))
            else:
                self.fail(w, f"unknown channel {key!r} in mode {name!r}")
        short = m.get("shortName")
        return Mode(name=name, channels=tuple(out),
                    short_name=short if isinstance(short, str) else None,
                    physical=self.physical(m.get("physical"), f"{where}.physical"))


def _pixel_rule(rule: Any, value: int) -> bool:
    if not isinstance(rule, str):
        return False
    if rule == "even":
        return value % 2 == 0
    if rule == "odd":
        return value % 2 == 1
    m = re.fullmatch(r"(=|>=|<=)([0-9]+)", rule)
    if m:
        n = int(m.group(2))
        return {"=": value == n, ">=": value >= n, "<=": value <= n}[m.group(1)]
    m = re.fullmatch(r"([0-9]+)n(?:\+([0-9]+))?", rule)
    if m:
        return value % int(m.group(1)) == int(m.group(2) or 0) % int(m.group(1))
    return False


def _default_pixel_key(count: list[int], x: int, y: int, z: int) -> str:
    """OFL's key of a pixel of a ``pixelCount`` matrix, naming only the axes with more than one pixel.

    One axis: the position (``"3"``); two: ``"(first, second)"`` in X, Y, Z
    order (``"(2, 1)"`` for x = 2, y = 1 of a [4, 2, 1] matrix); three:
    ``"(x, y, z)"``.
    """
    axes = [i for i, n in enumerate(count) if n > 1]
    pos = (x, y, z)
    if len(axes) <= 1:
        return str(max(pos))
    if len(axes) == 2:
        return f"({pos[axes[0]]}, {pos[axes[1]]})"
    return f"({x}, {y}, {z})"


def _natural(key: str):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"([0-9]+)", key)]


def _ranges_from_channels(channels: dict[str, Channel]) -> dict[str, float]:
    """Pan/tilt ranges in degrees from the Pan/Tilt capabilities' angles."""
    out = {}
    for kind, field in (("Pan", "pan_range_deg"), ("Tilt", "tilt_range_deg")):
        angles = []
        for ch in channels.values():
            for cap in ch.capabilities:
                if cap.type == kind and "angle" in cap.props:
                    for e in cap.props["angle"]:
                        if e.unit == "deg":
                            angles.append(e.number)
        if angles:
            out[field] = max(angles) - min(angles)
    return out


def profile_from_dict(data: Any, source: str, *, resources: Path | None = None,
                      manufacturer: str | None = None, validate: bool = True) -> FixtureProfile:
    """Build a profile from parsed OFL JSON (schema-checked when a schema copy exists)."""
    if not isinstance(data, dict):
        raise FormatError(source, None, f"expected a JSON object, found {type(data).__name__}")
    if validate:
        validate_schema(data, source)
    prof = _Reader(data, source, resources).profile()
    if manufacturer is None:
        manufacturer = _manufacturer_for(Path(source)) or ""
    return FixtureProfile(**{**prof.__dict__, "manufacturer": manufacturer})


def _manufacturer_for(path: Path) -> str | None:
    """OFL keeps the manufacturer in the folder name, named in fixtures/manufacturers.json."""
    folder = path.parent
    key = folder.name
    man = folder.parent / "manufacturers.json"
    if man.is_file() and man.stat().st_size < 1_000_000:
        try:
            data = json.loads(man.read_text(encoding="utf-8"))
            entry = data.get(key)
            if isinstance(entry, dict) and isinstance(entry.get("name"), str):
                return entry["name"]
        except (ValueError, UnicodeDecodeError):
            pass
    return key.replace("-", " ").title() if key else None


def _ofl_by_content(path: Path) -> bool:
    """An OFL fixture under another name (the registry's signature of its first 4 KB)."""
    from showrender.formats.registry import SIGNATURES

    try:
        with open(path, "rb") as f:
            return SIGNATURES["ofl-json"](f.read(4096))
    except OSError:
        return False


def read(path: str | Path, **_: Any) -> FixtureProfile:
    path = Path(path)
    if path.suffix.lower() != ".json" and not _ofl_by_content(path):
        raise NotMine()
    if path.stat().st_size > MAX_BYTES:
        raise FormatError(path, None, f"file is larger than {MAX_BYTES // (1024 * 1024)} MiB")
    raw = path.read_bytes()
    try:
        data = parse_json(raw.decode("utf-8"), path)  # nesting and integer digits bounded
    except UnicodeDecodeError as err:
        raise FormatError(path, None, f"not UTF-8 text ({err.reason} at byte {err.start})") from None
    except json.JSONDecodeError as err:
        raise FormatError(path, f"line {err.lineno}", f"invalid JSON: {err.msg}") from None
    except RecursionError:
        raise FormatError(path, None, "invalid JSON: nested too deeply") from None
    if not isinstance(data, dict):
        raise NotMine()
    schema = data.get("$schema", "")
    if isinstance(schema, str) and schema.endswith("manufacturers.json"):
        raise FormatError(path, "$schema", "is the OFL manufacturers list, not a fixture")
    if isinstance(schema, str) and schema.endswith("fixture-redirect.json"):
        raise FormatError(path, "redirectTo", f"is an OFL redirect to {data.get('redirectTo')!r}; open that fixture")
    if not (isinstance(schema, str) and "open-fixture-library" in schema) and "availableChannels" not in data:
        raise NotMine()
    resources = path.resolve().parents[2] / "resources" if len(path.resolve().parents) > 2 else None
    return profile_from_dict(data, str(path), resources=resources)


registry("profile").register(Format(
    name="ofl-json",
    description="Open Fixture Library fixture definition",
    extensions=(".json",),
    read=read,
))
