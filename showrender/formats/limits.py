"""Bounded parsing shared by every reader: files from strangers cannot crash, hang or eat the host.

Each limit has a name, a default far above any real file (a 2-hour show,
the largest real fixtures, captures and passes) and an environment
variable that raises it: ``SHOWRENDER_`` + the name in capitals
(``SHOWRENDER_MAX_YAML_NODES=50000000``). A file beyond a limit is refused
with one :class:`~showrender.errors.FormatError` that names the file, the
limit, its value and that variable. docs/hostile-input.md lists them all.

What is bounded here:

- the size of a document, read from the file system before it is read;
- JSON: the nesting depth, found by one vectorised pass over the text
  before parsing (``json.loads`` recurses in C and raises RecursionError
  beyond about 1,000 levels), and integers of too many digits (Python
  refuses more than 4,300 with a ValueError);
- YAML: the nesting depth, aliases counted as the number of nodes they
  expand to (the "billion laughs" of 6 KB that would build 3 GB, and the
  merge-key variant that hangs in PyYAML), and integers of too many digits.
  All of it from libyaml's event stream, before any node is built.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from showrender.errors import FormatError


@dataclass(frozen=True)
class Limit:
    name: str
    default: int
    unit: str
    what: str

    @property
    def env(self) -> str:
        return "SHOWRENDER_" + self.name.upper()


LIMITS: dict[str, Limit] = {}


def _define(name: str, default: int, unit: str, what: str) -> Limit:
    LIMITS[name] = Limit(name, default, unit, what)
    return LIMITS[name]


_define("max_json_bytes", 64 * 1024 * 1024, "bytes", "size of one JSON file (looks, venues, OFL fixtures)")
_define("max_yaml_bytes", 8 * 1024 * 1024, "bytes", "size of one YAML file (shows, bake files, import mappings)")
_define("max_depth", 64, "levels", "nesting of lists and mappings in a JSON or YAML file")
_define("max_int_digits", 4300, "digits", "digits of one integer in a JSON or YAML file (Python's own limit)")
_define("max_yaml_nodes", 1_000_000, "nodes", "nodes of a YAML file once its aliases are expanded")
_define("max_image_pixels", 8192 * 8192, "pixels", "width x height of one image (passes, gobos, media stills)")
_define("max_show_seconds", 24 * 3600, "seconds", "length of a cue list, every hold, fade and follow added")
_define("max_show_frames", 24 * 3600 * 30, "frames", "frames of a show (length x fps): 24 h at 30 fps")
_define("max_media_frames", 1_000_000, "frames", "frames of a projector's movie")
# the timeline readers (formats/dmx_pcap.py, formats/showrec.py; docs/timeline.md):
# libpcap's largest snap length is 256 KiB, the .showrec writer closes blocks at 256 KiB
_define("max_capture_record_bytes", 1 << 20, "bytes", "one pcap record or pcapng block of a capture")
_define("max_showrec_block_bytes", 64 << 20, "bytes", "one .showrec block, decompressed")
_define("max_showrec_meta_bytes", 1 << 20, "bytes", "the metadata of a .showrec header")


def limit(name: str) -> int:
    """The value of one limit: its environment variable when set, else its default."""
    spec = LIMITS[name]
    raw = os.environ.get(spec.env)
    if raw is None or not raw.strip():
        return spec.default
    try:
        value = int(raw.strip().replace("_", ""))
    except ValueError:
        raise FormatError(None, spec.env, f"expected a whole number of {spec.unit}, found {raw!r}") from None
    if value < 1:
        raise FormatError(None, spec.env, f"expected a whole number >= 1, found {value}")
    return value


def over(name: str, found: str) -> str:
    """The message for a file beyond limit ``name``: what was found, the limit, how to raise it."""
    spec = LIMITS[name]
    return f"{found}: beyond the limit {spec.name} = {limit(name)} {spec.unit} (set {spec.env} to raise it)"


def check(name: str, value: float, path: str | Path | None, field: str | None, found: str) -> None:
    """Refuse ``value`` beyond limit ``name`` with one FormatError; ``found`` says what it is."""
    if value > limit(name):
        raise FormatError(path, field, over(name, found))


def read_bounded(path: Path, limit_name: str, what: str = "file") -> bytes:
    """The bytes of ``path``, its size checked against ``limit_name`` before anything is read."""
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FormatError(path, None, f"no such {what}") from None
    except OSError as err:
        raise FormatError(path, None, f"cannot read: {err.strerror or err}") from None
    if path.is_dir():
        raise FormatError(path, None, f"expected a {what}, found a folder")
    check(limit_name, st.st_size, path, None, f"{what} of {st.st_size} bytes")
    try:
        with open(path, "rb") as f:
            # a file growing while it is read (or a device) still stops at the limit
            data = f.read(limit(limit_name) + 1)
    except OSError as err:
        raise FormatError(path, None, f"cannot read: {err.strerror or err}") from None
    check(limit_name, len(data), path, None, f"{what} of more than {len(data) - 1} bytes")
    return data


def decode_utf8(data: bytes, path: str | Path | None) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise FormatError(path, None, f"not UTF-8 text ({err.reason} at byte {err.start})") from None


# -- JSON -------------------------------------------------------------------------

_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"?', re.DOTALL)


def json_depth(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` in JSON text, strings left out (C speed:
    a regex and a numpy cumulative sum, about 40 ms for 10 MB)."""
    import numpy as np

    bare = _JSON_STRING.sub("", text)
    if "[" not in bare and "{" not in bare:
        return 0
    codes = np.frombuffer(bare.encode("utf-8", errors="replace"), dtype=np.uint8)
    step = np.zeros(codes.shape, dtype=np.int32)
    step[(codes == ord("[")) | (codes == ord("{"))] = 1
    step[(codes == ord("]")) | (codes == ord("}"))] = -1
    return int(np.cumsum(step).max(initial=0))


class _BigInt(Exception):
    def __init__(self, digits: int):
        self.digits = digits


def _parse_int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > limit("max_int_digits"):
        raise _BigInt(digits)
    return int(text)


def parse_json(text: str, path: str | Path | None = None) -> Any:
    """JSON text to Python objects with every limit applied (a FormatError beyond one).

    A syntax error stays a ``json.JSONDecodeError`` for the caller to word
    (each reader names the line its own way). NaN and Infinity are read as
    floats: the callers' field checks refuse them with the field named.
    """
    depth = json_depth(text)
    check("max_depth", depth, path, None, f"JSON nested {depth} levels deep")
    try:
        return json.loads(text, parse_int=_parse_int, parse_constant=float)
    except _BigInt as err:
        raise FormatError(path, None, over("max_int_digits", f"an integer of {err.digits} digits")) from None
    except RecursionError:  # only with max_depth raised past what the C parser takes
        raise FormatError(path, None, "JSON nested too deeply for this Python") from None


def load_json_file(path: str | Path, what: str = "file") -> Any:
    """Read and parse a JSON file: its size, depth and integers bounded."""
    path = Path(path)
    try:
        return parse_json(decode_utf8(read_bounded(path, "max_json_bytes", what), path), path)
    except json.JSONDecodeError as err:
        raise FormatError(path, None, f"invalid JSON at line {err.lineno}, column {err.colno}: {err.msg}") from None


# -- YAML -------------------------------------------------------------------------


def _yaml_loader():
    import yaml

    return getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def check_yaml(text: str, path: str | Path | None = None) -> None:
    """Walk the YAML event stream (libyaml, no nodes built) and refuse a document beyond the limits.

    Aliases count as the nodes they stand for, so nine levels of ten aliases
    (a billion nodes from 6 KB) are refused at the alias that passes
    ``max_yaml_nodes``; merge keys (``<<: *a``) are aliases too.
    """
    import yaml

    max_depth, max_nodes, max_digits = limit("max_depth"), limit("max_yaml_nodes"), limit("max_int_digits")
    resolver = yaml.resolver.Resolver()
    sizes: dict[str, int] = {}
    opened: list[tuple[str | None, int]] = []  # (anchor, node count when the collection opened)
    total = 0

    def line(event) -> str:
        return f"line {event.start_mark.line + 1}"

    try:
        for event in yaml.parse(text, Loader=_yaml_loader()):
            if isinstance(event, yaml.CollectionStartEvent):
                total += 1
                opened.append((event.anchor, total - 1))
                if len(opened) > max_depth:
                    raise FormatError(path, line(event), over("max_depth", f"YAML nested {len(opened)} levels deep"))
            elif isinstance(event, yaml.CollectionEndEvent):
                anchor, before = opened.pop()
                if anchor is not None:
                    sizes[anchor] = total - before
            elif isinstance(event, yaml.ScalarEvent):
                total += 1
                if event.anchor is not None:
                    sizes[event.anchor] = 1
                value = event.value
                if (len(value) > max_digits and event.implicit[0]
                        and resolver.resolve(yaml.ScalarNode, value, (True, False)) == "tag:yaml.org,2002:int"):
                    raise FormatError(path, line(event), over("max_int_digits", f"an integer of {len(value)} digits"))
            elif isinstance(event, yaml.AliasEvent):
                if event.anchor not in sizes:
                    raise FormatError(path, line(event), f"invalid YAML: alias *{event.anchor} names no anchor before it")
                total += sizes[event.anchor]
            else:
                continue
            if total > max_nodes:
                raise FormatError(path, line(event), over("max_yaml_nodes", f"YAML expanding to {total} nodes or more"))
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else None
        raise FormatError(path, where, f"invalid YAML: {getattr(err, 'problem', None) or err}") from None


def _compose_and_construct(text: str) -> tuple[Any, Any]:
    """The node tree (for the lines) and the data built from that same tree: the text is
    parsed once, not once for the nodes and again for the data (a long show file's
    read was almost all parsing: docs/show.md, Figures)."""
    loader = _yaml_loader()(text)
    try:
        node = loader.get_single_node()
        return node, None if node is None else loader.construct_document(node)
    finally:
        loader.dispose()


def parse_yaml(text: str, path: str | Path | None = None, nodes: bool = False) -> Any:
    """YAML text to Python objects (safe loader) with every limit applied.

    With ``nodes=True`` returns ``(data, node)``: also the composed node tree,
    whose marks give the line of every field.
    """
    import yaml

    check_yaml(text, path)
    try:
        if nodes:
            node, data = _compose_and_construct(text)
        else:
            node, data = None, yaml.load(text, Loader=_yaml_loader())
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else None
        raise FormatError(path, where, f"invalid YAML: {getattr(err, 'problem', None) or err}") from None
    except (ValueError, TypeError, OverflowError) as err:  # a scalar the constructor cannot convert
        raise FormatError(path, None, f"invalid YAML value: {err}") from None
    return (data, node) if nodes else data


# -- shows ------------------------------------------------------------------------


def check_show_length(cues, fps: float, path: str | Path | None, field: str | None = "cues") -> None:
    """Refuse a cue list longer than ``max_show_seconds`` or ``max_show_frames`` at ``fps``.

    ``cues`` are :class:`~showrender.model.show.Cue`; each lasts its follow
    time, else its delay, longest fade and hold (what playback adds up). A
    schema-valid hold of 1e9 s at 240 fps would otherwise make ``show check``
    report 2.4e11 frames and ``check`` grow without end.
    """
    seconds = 0.0
    for c in cues:
        seconds += c.follow if c.follow is not None else c.delay + max(c.up, c.down, c.move) + c.hold
    check("max_show_seconds", seconds, path, field, f"a cue list of {seconds:.6g} s")
    frames = seconds * fps
    check("max_show_frames", frames, path, field, f"{frames:.6g} frames ({seconds:.6g} s at {fps:g} fps)")
