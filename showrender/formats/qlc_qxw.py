"""QLC+ workspaces (``.qxw``): the fixtures and functions a workspace holds, as data.

Parsed with defusedxml (the empty ``<!DOCTYPE Workspace>`` is allowed,
entities and external references are not). What is read:

- ``Engine/Fixture``: manufacturer, model, mode, name, universe and
  address (both 0-based in QLC+, 1-based here), channel count.
- ``Function Type="Scene"``: ``FixtureVal`` lists ``channel,value,...``
  (0-based channel within the fixture) and the scene's ``Speed``.
- ``Function Type="EFX"``: algorithm, width, height, rotation, the X/Y
  axis offsets and frequencies, direction, propagation, run order and its
  fixtures (each maybe reversed).
- ``Function Type="Chaser"`` (a cue list is a chaser in QLC+): its steps in
  order, each with fade in, hold (QLC+ 4.12+) or duration (older), fade
  out and cue-list note, and its ``SpeedModes``.
- ``Type="Sequence"``: a chaser over its ``BoundScene`` whose steps store
  their own values (``fixture:channel,value,...:fixture:...``, non-zero
  values only). ``Type="Collection"``: its members, as steps.
- QLC 3 workspaces (``<Value Fixture= Channel=>`` per scene channel, times
  through ``<Bus Role="Fade|Hold">``): the bus values (ticks of QLC 3's 50 Hz
  timer) are read into each function's speed, fade buses as fade in and out,
  hold buses as duration, as QLC+ 4 converts them (without its rounding
  down to whole seconds).
- Every other function (RGBMatrix, Show, Audio, Video, Script...) keeps its
  kind, name, ID and a few words of what it holds (``detail``), so that the
  importer can say what it leaves out. Scenes' palette references (QLC+
  4.13+) are kept as IDs.

:func:`qxf_index` finds the ``.qxf`` definitions of fixtures in folders. The
conversion into a show is :mod:`showrender.pipeline.qxw_import`'s.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field
from pathlib import Path

from defusedxml import ElementTree as SafeET
from defusedxml.common import DefusedXmlException

from showrender.errors import FormatError, NotMine
from showrender.formats.registry import Format, registry

INFINITE_MS = 4294967294
INFINITE_HOLD_S = 5.0
# QLC 3 kept times on shared buses counted in ticks of its 50 Hz master timer.
QLC3_TIMER_HZ = 50
MAX_CHANNELS = 512
# The function types this reader keeps whole; every other one keeps only its kind, name and ID.
READ_KINDS = ("Scene", "Chaser", "Sequence", "Collection", "EFX")


@dataclass
class QlcFixture:
    id: int
    manufacturer: str
    model: str
    mode: str
    name: str
    universe: int   # 1-based
    address: int    # 1-based
    channels: int


@dataclass
class QlcSpeed:
    """Times in milliseconds; ``duration`` includes the fade in (QLC+ 4); INFINITE_MS is "until GO"."""

    fade_in: int = 0
    fade_out: int = 0
    duration: int = 0


@dataclass
class QlcStep:
    """One chaser step: the function it runs, its own times, the cue-list note; for a
    Sequence step the levels it stores (fixture id -> channel -> value) in ``values``."""

    function: int
    speed: QlcSpeed
    note: str = ""
    values: dict[int, dict[int, int]] | None = None


@dataclass
class QlcFunction:
    """A QLC+ function. ``kind`` is QLC+'s type (Scene, Chaser, Sequence, Collection, EFX,
    RGBMatrix, Show, Audio, Script, Video...). A Collection lists its members as steps;
    a Sequence is a chaser over the scene ``bound_scene`` whose steps hold the values."""

    id: int
    kind: str
    name: str
    speed: QlcSpeed
    values: dict[int, dict[int, int]] = field(default_factory=dict)  # fixture id -> channel -> value
    steps: list[QlcStep] = field(default_factory=list)
    speed_modes: dict[str, str] = field(default_factory=dict)
    efx: QlcEfx | None = None
    bound_scene: int | None = None
    palettes: list[int] = field(default_factory=list)  # QLC+ 4.13+ palettes a scene applies (not imported)
    detail: str = ""  # what a function of a kind this reader does not keep holds (for warnings)


@dataclass
class QlcEfx:
    """An EFX function's movement: QLC+ works in 8-bit pan/tilt DMX units (offset 0..255,
    width and height 0..127 either side of it)."""

    algorithm: str = "Circle"
    width: int = 127
    height: int = 127
    rotation: int = 0
    x_offset: int = 127
    y_offset: int = 127
    x_frequency: int = 1
    y_frequency: int = 1
    reverse: bool = False
    propagation: str = "Parallel"
    run_order: str = "Loop"
    fixtures: list[tuple[int, bool]] = field(default_factory=list)  # (fixture id, reversed)


@dataclass
class Workspace:
    """A workspace's fixtures (in patch order) and functions by ID. ``version`` is the
    writing program's (``Creator/Version``); ``qlc3`` marks the QLC 3 format (scene values
    as ``<Value>``, times through buses), whose times are read into each function's speed."""

    path: Path
    fixtures: list[QlcFixture]
    functions: dict[int, QlcFunction]
    warnings: list[str] = field(default_factory=list)
    version: str = ""
    qlc3: bool = False

    def chasers(self) -> list[QlcFunction]:
        return [f for f in self.functions.values() if f.kind == "Chaser"]


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _kids(node, name):
    return [c for c in node if _local(c.tag) == name]


def _text(node, name, default=""):
    for c in node:
        if _local(c.tag) == name:
            return (c.text or "").strip()
    return default


def _int(text: str, where: str, path: Path) -> int:
    try:
        return int(text)
    except ValueError:
        raise FormatError(path, where, f"expected a whole number, found {text[:40]!r}") from None


def _time(text: str, where: str, path: Path) -> int:
    """A QLC+ time in ms; negative values are QLC+'s "infinite" written as a signed number."""
    v = _int(text, where, path)
    return INFINITE_MS if v < 0 or v >= INFINITE_MS else v


def _speed(node, path: Path, where: str) -> QlcSpeed:
    if node is None:
        return QlcSpeed()
    return QlcSpeed(*(_time(node.get(k, "0"), f"{where}@{k}", path) for k in ("FadeIn", "FadeOut", "Duration")))


def _step_speed(st, path: Path, where: str) -> QlcSpeed:
    """QLC+ 4.12+ writes a step's ``Hold`` (duration = fade in + hold); older files its ``Duration``."""
    fade_in = _time(st.get("FadeIn", "0"), f"{where}@FadeIn", path)
    fade_out = _time(st.get("FadeOut", "0"), f"{where}@FadeOut", path)
    if st.get("Hold") is not None:
        hold = _time(st.get("Hold"), f"{where}@Hold", path)
        duration = INFINITE_MS if INFINITE_MS in (hold, fade_in) else fade_in + hold
    else:
        duration = _time(st.get("Duration", "0"), f"{where}@Duration", path)
    return QlcSpeed(fade_in, fade_out, duration)


def _level(text: str, where: str, path: Path) -> int:
    return max(0, min(255, _int(text, where, path)))


def _sequence_values(text: str, where: str, path: Path) -> dict[int, dict[int, int]]:
    """A Sequence step's ``fixture:channel,value,channel,value:fixture:...`` (QLC+ writes
    only the non-zero values)."""
    out: dict[int, dict[int, int]] = {}
    parts = (text or "").strip().split(":") if (text or "").strip() else []
    if len(parts) % 2:
        raise FormatError(path, where, f"expected fixture:channel,value,... chunks, found {text[:60]!r}")
    for fid, chunk in zip(parts[::2], parts[1::2]):
        pairs = [p for p in chunk.split(",") if p.strip()]
        if len(pairs) % 2:
            raise FormatError(path, where, f"expected channel,value pairs, found {chunk[:60]!r}")
        vals = out.setdefault(_int(fid, where, path), {})
        for ch, v in zip(pairs[::2], pairs[1::2]):
            vals[_int(ch, where, path)] = _level(v, where, path)
    return out


def _detail(fn) -> str:
    """What a function of a kind the importer leaves out holds, in a few words."""
    kind = fn.get("Type", "")
    if kind == "Audio" or kind == "Video":
        return f"the {kind.lower()} file {_text(fn, 'Source')!r}"
    if kind == "Show":
        tracks = _kids(fn, "Track")
        items = sum(len(_kids(t, "ShowFunction")) for t in tracks)
        return f"a timeline of {len(tracks)} tracks and {items} items"
    if kind == "RGBMatrix":
        return f"the pixel pattern {_text(fn, 'Algorithm') or '?'!r} on fixture group {_text(fn, 'FixtureGroup') or '?'}"
    if kind == "Script":
        return f"a script of {len(_text(fn, 'Command').splitlines()) or len(_kids(fn, 'Command'))} commands"
    return "what it does"


def read_workspace(path: str | Path) -> Workspace:
    """Parse a QLC+ (4.x) or QLC (3.x) workspace file into its fixtures and functions."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise FormatError(path, None, f"cannot read: {err.strerror}") from None
    if b"<Workspace" not in data[:4096]:
        raise NotMine()
    try:
        root = SafeET.fromstring(data, forbid_dtd=False, forbid_entities=True, forbid_external=True)
    except DefusedXmlException as err:
        raise FormatError(path, None, f"refused unsafe XML: {err}") from None
    except SafeET.ParseError as err:
        raise FormatError(path, f"line {err.position[0]}", f"invalid XML: {err}") from None
    except (LookupError, ValueError) as err:  # expat: an unknown or a multi-byte declared encoding
        raise FormatError(path, "line 1", f"cannot decode the XML: {err} (QLC+ writes UTF-8)") from None
    engines = _kids(root, "Engine")
    if _local(root.tag) != "Workspace" or not engines:
        raise FormatError(path, None, "not a QLC+ workspace (no <Workspace><Engine>)")
    engine = engines[0]
    creator = next(iter(_kids(root, "Creator")), None)
    version = _text(creator, "Version") if creator is not None else ""
    fixtures = []
    for i, fx in enumerate(_kids(engine, "Fixture")):
        where = f"Engine/Fixture[{i}]"
        f = QlcFixture(
            id=_int(_text(fx, "ID"), f"{where}/ID", path), manufacturer=_text(fx, "Manufacturer"),
            model=_text(fx, "Model"), mode=_text(fx, "Mode"), name=_text(fx, "Name") or f"fixture{i}",
            universe=_int(_text(fx, "Universe", "0"), f"{where}/Universe", path) + 1,
            address=_int(_text(fx, "Address", "0"), f"{where}/Address", path) + 1,
            channels=_int(_text(fx, "Channels", "1"), f"{where}/Channels", path))
        if not 1 <= f.channels <= MAX_CHANNELS:
            raise FormatError(path, f"{where}/Channels", f"expected 1..{MAX_CHANNELS} channels, found {f.channels}")
        if not 1 <= f.address <= MAX_CHANNELS:
            raise FormatError(path, f"{where}/Address", f"expected 0..511 (0-based), found {f.address - 1}")
        if not 1 <= f.universe <= 65536:
            raise FormatError(path, f"{where}/Universe", f"expected 0..65535 (0-based), found {f.universe - 1}")
        fixtures.append(f)
    buses = {}
    for i, bus in enumerate(_kids(engine, "Bus")):  # QLC 3: the shared time buses
        buses[_int(bus.get("ID", ""), f"Engine/Bus[{i}]@ID", path)] = _int(
            _text(bus, "Value", "0"), f"Engine/Bus[{i}]/Value", path)
    qlc3 = bool(buses) or version.startswith(("3.", "2.")) or any(
        _kids(fn, "Value") for fn in _kids(engine, "Function"))
    functions: dict[int, QlcFunction] = {}
    for i, fn in enumerate(_kids(engine, "Function")):
        where = f"Engine/Function[{i}]"
        f = _function(fn, path, where, buses)
        if f.id in functions:
            raise FormatError(path, f"{where}@ID", f"function ID {f.id} is used twice")
        functions[f.id] = f
    return Workspace(path, fixtures, functions, version=version, qlc3=qlc3)


def _function(fn, path: Path, where: str, buses: dict[int, int]) -> QlcFunction:
    kind = fn.get("Type", "")
    speed = next(iter(_kids(fn, "Speed")), None)
    f = QlcFunction(_int(fn.get("ID", ""), f"{where}@ID", path), kind, fn.get("Name", ""),
                    _speed(speed, path, f"{where}/Speed"))
    if kind not in READ_KINDS:
        f.detail = _detail(fn)
        return f
    if fn.get("BoundScene") is not None:
        f.bound_scene = _int(fn.get("BoundScene"), f"{where}@BoundScene", path)
    for fv in _kids(fn, "FixtureVal"):
        fid = _int(fv.get("ID", ""), f"{where}/FixtureVal@ID", path)
        parts = [p for p in (fv.text or "").split(",") if p.strip()]
        if len(parts) % 2:
            raise FormatError(path, f"{where}/FixtureVal", f"expected channel,value pairs, found {fv.text[:60]!r}")
        vals = f.values.setdefault(fid, {})
        for ch, v in zip(parts[::2], parts[1::2]):
            vals[_int(ch, f"{where}/FixtureVal", path)] = _level(v, f"{where}/FixtureVal", path)
    f.palettes = [_int(pl.get("ID", ""), f"{where}/Palette@ID", path) for pl in _kids(fn, "Palette")]
    for j, v in enumerate(_kids(fn, "Value")):  # QLC 3: one <Value Fixture= Channel=> per channel
        w = f"{where}/Value[{j}]"
        f.values.setdefault(_int(v.get("Fixture", ""), f"{w}@Fixture", path), {})[
            _int(v.get("Channel", ""), f"{w}@Channel", path)] = _level((v.text or "").strip(), w, path)
    for j, st in enumerate(_kids(fn, "Step")):
        w = f"{where}/Step[{j}]"
        if st.get("Values") is not None:  # a Sequence step stores its levels, not a function
            f.steps.append(QlcStep(f.bound_scene if f.bound_scene is not None else -1, _step_speed(st, path, w),
                                   st.get("Note", ""), _sequence_values(st.text or "", w, path)))
        else:
            f.steps.append(QlcStep(_int((st.text or "").strip(), w, path), _step_speed(st, path, w),
                                   st.get("Note", "")))
    if kind == "EFX":
        f.efx = _efx(fn, path, where)
    modes = next(iter(_kids(fn, "SpeedModes")), None)
    # QLC+'s defaults for a chaser that does not say: fades from each step's function, one common duration
    f.speed_modes = {"FadeIn": "Default", "FadeOut": "Default", "Duration": "Common"}
    if modes is not None:
        f.speed_modes.update({k: modes.get(k) for k in ("FadeIn", "FadeOut", "Duration") if modes.get(k)})
    for bus in _kids(fn, "Bus"):  # QLC 3: times through a shared bus, as QLC+ 4 reads them
        ms = round(buses.get(_int((bus.text or "").strip(), f"{where}/Bus", path), 0) * 1000 / QLC3_TIMER_HZ)
        if bus.get("Role") == "Fade":
            f.speed.fade_in = f.speed.fade_out = ms
        elif bus.get("Role") == "Hold":
            f.speed.duration = ms
    return f


def _efx(fn, path: Path, where: str) -> QlcEfx:
    num = lambda node, name, default: _int(_text(node, name, str(default)), f"{where}/{name}", path)  # noqa: E731
    e = QlcEfx(algorithm=_text(fn, "Algorithm", "Circle"), width=num(fn, "Width", 127), height=num(fn, "Height", 127),
               rotation=num(fn, "Rotation", 0), reverse=_text(fn, "Direction", "Forward") == "Backward",
               propagation=_text(fn, "PropagationMode", "Parallel"), run_order=_text(fn, "RunOrder", "Loop"))
    for axis in _kids(fn, "Axis"):
        if axis.get("Name") == "X":
            e.x_offset, e.x_frequency = num(axis, "Offset", 127), num(axis, "Frequency", 1)
        elif axis.get("Name") == "Y":
            e.y_offset, e.y_frequency = num(axis, "Offset", 127), num(axis, "Frequency", 1)
    for fx in _kids(fn, "Fixture"):
        e.fixtures.append((num(fx, "ID", 0), _text(fx, "Direction", "Forward") == "Backward"))
    return e


_TAG = {name: re.compile(rf"<{name}>\s*(.*?)\s*</{name}>", re.S) for name in ("Manufacturer", "Model")}


def qxf_index(folders: list[Path]) -> dict[tuple[str, str], Path]:
    """(manufacturer, model) -> the ``.qxf`` file defining it, over ``folders`` (searched
    recursively; the first folder given wins, then file order). Only each file's head is
    read, so the whole QLC+ library (about 1,740 files) indexes in well under a second."""
    out: dict[tuple[str, str], Path] = {}
    for folder in folders:
        for p in sorted(Path(folder).rglob("*.qxf")):
            try:
                with open(p, "rb") as fh:
                    head = fh.read(4096).decode("utf-8", errors="replace")
            except OSError:
                continue
            m, n = _TAG["Manufacturer"].search(head), _TAG["Model"].search(head)
            if m and n:
                out.setdefault((html.unescape(m.group(1)), html.unescape(n.group(1))), p)
    return out


registry("workspace").register(Format("qlc-qxw", "QLC+ workspace: fixtures, scenes, chasers (import as a show)",
                                      (".qxw",), read=read_workspace))
