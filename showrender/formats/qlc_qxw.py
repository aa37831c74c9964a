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
  order, each with fade in, hold and fade out, and its ``SpeedModes``.

:func:`find_qxf` finds the ``.qxf`` definition of a fixture in folders. The
conversion into a show is :mod:`showrender.pipeline.qxw_import`'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from defusedxml import ElementTree as SafeET
from defusedxml.common import DefusedXmlException

from showrender.errors import FormatError, NotMine
from showrender.formats.registry import Format, registry

INFINITE_MS = 4294967294
INFINITE_HOLD_S = 5.0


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
    fade_in: int = 0
    fade_out: int = 0
    duration: int = 0


@dataclass
class QlcStep:
    function: int
    speed: QlcSpeed


@dataclass
class QlcFunction:
    id: int
    kind: str
    name: str
    speed: QlcSpeed
    values: dict[int, dict[int, int]] = field(default_factory=dict)  # fixture id -> channel -> value
    steps: list[QlcStep] = field(default_factory=list)
    speed_modes: dict[str, str] = field(default_factory=dict)
    efx: QlcEfx | None = None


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
    path: Path
    fixtures: list[QlcFixture]
    functions: dict[int, QlcFunction]
    warnings: list[str] = field(default_factory=list)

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
        raise FormatError(path, where, f"expected a whole number, found {text!r}") from None


def _speed(node, path: Path, where: str) -> QlcSpeed:
    if node is None:
        return QlcSpeed()
    return QlcSpeed(*(_int(node.get(k, "0"), f"{where}@{k}", path) for k in ("FadeIn", "FadeOut", "Duration")))


def read_workspace(path: str | Path) -> Workspace:
    """Parse a QLC+ workspace file."""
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
    engines = _kids(root, "Engine")
    if _local(root.tag) != "Workspace" or not engines:
        raise FormatError(path, None, "not a QLC+ workspace (no <Workspace><Engine>)")
    engine = engines[0]
    fixtures = []
    for i, fx in enumerate(_kids(engine, "Fixture")):
        where = f"Engine/Fixture[{i}]"
        fixtures.append(QlcFixture(
            id=_int(_text(fx, "ID"), f"{where}/ID", path), manufacturer=_text(fx, "Manufacturer"),
            model=_text(fx, "Model"), mode=_text(fx, "Mode"), name=_text(fx, "Name") or f"fixture{i}",
            universe=_int(_text(fx, "Universe", "0"), f"{where}/Universe", path) + 1,
            address=_int(_text(fx, "Address", "0"), f"{where}/Address", path) + 1,
            channels=_int(_text(fx, "Channels", "1"), f"{where}/Channels", path)))
    functions: dict[int, QlcFunction] = {}
    for i, fn in enumerate(_kids(engine, "Function")):
        where = f"Engine/Function[{i}]"
        speed = next(iter(_kids(fn, "Speed")), None)
        f = QlcFunction(_int(fn.get("ID", ""), f"{where}@ID", path), fn.get("Type", ""), fn.get("Name", ""),
                        _speed(speed, path, f"{where}/Speed"))
        for fv in _kids(fn, "FixtureVal"):
            fid = _int(fv.get("ID", ""), f"{where}/FixtureVal@ID", path)
            parts = [p for p in (fv.text or "").split(",") if p.strip()]
            if len(parts) % 2:
                raise FormatError(path, f"{where}/FixtureVal", f"expected channel,value pairs, found {fv.text!r}")
            vals = f.values.setdefault(fid, {})
            for ch, v in zip(parts[::2], parts[1::2]):
                vals[_int(ch, f"{where}/FixtureVal", path)] = max(0, min(255, _int(v, f"{where}/FixtureVal", path)))
        for st in _kids(fn, "Step"):
            f.steps.append(QlcStep(_int((st.text or "").strip(), f"{where}/Step", path),
                                   QlcSpeed(*(_int(st.get(k, "0"), f"{where}/Step@{k}", path)
                                              for k in ("FadeIn", "FadeOut", "Duration")))))
        if f.kind == "EFX":
            f.efx = _efx(fn, path, where)
        modes = next(iter(_kids(fn, "SpeedModes")), None)
        if modes is not None:
            f.speed_modes = {k: modes.get(k, "Default") for k in ("FadeIn", "FadeOut", "Duration")}
        functions[f.id] = f
    return Workspace(path, fixtures, functions)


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


def find_qxf(fixture: QlcFixture, folders: list[Path]) -> Path | None:
    """The .qxf file describing ``fixture`` (manufacturer and model match) in ``folders``."""
    for folder in folders:
        for p in sorted(folder.rglob("*.qxf")):
            try:
                head = p.read_text(encoding="utf-8", errors="replace")[:4000]
            except OSError:
                continue
            if f"<Manufacturer>{fixture.manufacturer}</Manufacturer>" in head and \
                    f"<Model>{fixture.model}</Model>" in head:
                return p
    return None


registry("workspace").register(Format("qlc-qxw", "QLC+ workspace: fixtures, scenes, chasers (import as a show)",
                                      (".qxw",), read=read_workspace))
