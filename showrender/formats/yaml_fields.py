"""YAML files with line numbers in their errors (bake files, import mappings).

:func:`load_yaml` parses a file and records the line of every field
(``lights[2].position`` -> 14); :class:`YamlFields` is :class:`Fields` whose
errors say ``file: line 14: lights[2].position: ...``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from showrender.errors import FormatError
from showrender.formats.fields import Fields
from showrender.formats.limits import parse_yaml

MAX_BYTES = 8 * 1024 * 1024


def _lines(node, out: dict[str, int], path: str, where: Path) -> None:
    """Record the line of every field below ``node``; a key given twice is an error
    (YAML loaders keep the last one silently)."""
    out.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        seen: set[str] = set()
        for key, value in node.value:
            name = f"{path}.{key.value}" if path else str(key.value)
            if str(key.value) in seen:
                raise FormatError(where, f"line {key.start_mark.line + 1}: {name}", "key given twice")
            seen.add(str(key.value))
            out[name] = key.start_mark.line + 1
            _lines(value, out, name, where)
    elif isinstance(node, yaml.SequenceNode):
        for i, value in enumerate(node.value):
            _lines(value, out, f"{path}[{i}]", where)


def line_of(lines: Mapping[str, int], field: str | None) -> int | None:
    """The line of ``field`` (``cues[3].levels.spot1``) or of its nearest parent in the map."""
    while field:
        if field in lines:
            return lines[field]
        cut = max(field.rfind("."), field.rfind("["))
        field = field[:cut] if cut > 0 else None
    return None


def located(lines: Mapping[str, int], field: str | None) -> str | None:
    """``field`` as a message names it: ``line 14: cues[3].levels.spot1`` where the line is known."""
    line = line_of(lines, field)
    if line is None:
        return field
    return f"line {line}: {field}" if field else f"line {line}"


def load_yaml(path: Path, what: str) -> tuple[Any, dict[str, int]]:
    """Parse ``path``; returns the data and a field -> line map. ``what`` names the file kind."""
    if not path.is_file():
        raise FormatError(path, None, f"no such {what}")
    if path.stat().st_size > MAX_BYTES:
        raise FormatError(path, None, f"{what} larger than 8 MiB")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise FormatError(path, None, f"not UTF-8 text ({err.reason} at byte {err.start})") from None
    data, node = parse_yaml(text, path, nodes=True)  # depth, aliases and integers bounded
    lines: dict[str, int] = {}
    if node is not None:
        _lines(node, lines, "", path)
    return data, lines


class YamlFields(Fields):
    """Field checks whose errors carry the YAML line of the field (or its nearest parent)."""

    def __init__(self, where: str | Path, lines: dict[str, int]):
        super().__init__(where)
        self.lines = lines

    def fail(self, field: str | None, message: str) -> FormatError:
        return FormatError(self.where, located(self.lines, field), message)
