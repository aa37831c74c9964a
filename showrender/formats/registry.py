"""One registry per kind of file.

Each reader is a small callable that either returns the parsed object or
raises :class:`~showrender.errors.NotMine` for a file that is not its
format. The registry tries readers in order and, when none accepts a file,
raises one clear error that names the formats it tried.

The order comes from the file's content first, its extension second: a
reader whose signature (:data:`SIGNATURES`, or the format's own ``sniff``)
matches the file's first 4 KB is tried first, so a ``.qxf`` named ``.json``
is read as QLC+ instead of failing as "invalid JSON".
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from showrender.errors import FormatError, NotMine

HEAD_BYTES = 4096


def _json_with(*keys: bytes) -> Callable[[bytes], bool]:
    return lambda head: head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"{") and any(k in head for k in keys)


def _xml_root(tag: bytes) -> Callable[[bytes], bool]:
    pattern = re.compile(rb"<(?:\w+:)?" + tag + rb"[\s>]")
    return lambda head: pattern.search(head) is not None


# What each format's files start with (first 4 KB), by format name. A format
# may also carry its own ``sniff``. A match only orders the readers: each
# reader still decides with NotMine.
SIGNATURES: dict[str, Callable[[bytes], bool]] = {
    "qlc-qxf": _xml_root(b"FixtureDefinition"),
    "qlc-qxw": _xml_root(b"Workspace"),
    "gdtf": lambda head: head.startswith(b"PK\x03\x04"),  # a zip: its members are listed at its end
    "ofl-json": _json_with(b"open-fixture-library", b"availableChannels"),
    "look-json": _json_with(b'"lights"'),
    "showrender-venue": _json_with(b"showrender-venue/"),
    "show-yaml": lambda head: re.search(rb"(?m)^showrender\s*:", head) is not None,
    "exr": lambda head: head.startswith(b"\x76\x2f\x31\x01"),
    "png": lambda head: head.startswith((b"\x89PNG\r\n\x1a\n", b"\xff\xd8\xff", b"II*\x00", b"MM\x00*")),
    "mp4": lambda head: head[4:8] in (b"ftyp", b"moov", b"mdat", b"wide", b"free") or head.startswith(b"\x1a\x45\xdf\xa3"),
}


@dataclass(frozen=True)
class Format:
    name: str
    description: str
    extensions: tuple[str, ...]
    read: Callable[..., Any] | None = None
    write: Callable[..., Any] | None = None
    sniff: Callable[[bytes], bool] | None = None  # True for a file whose first 4 KB are this format's

    def claims(self, head: bytes) -> bool:
        """Whether the file's first bytes say it is this format."""
        test = self.sniff or SIGNATURES.get(self.name)
        try:
            return bool(head) and test is not None and test(head)
        except Exception:  # noqa: BLE001 - a signature test only orders readers; it never decides
            return False


@dataclass
class Registry:
    """The readers and writers of one kind of file (profiles, timelines, images...)."""

    kind: str
    formats: list[Format] = field(default_factory=list)

    def register(self, fmt: Format) -> Format:
        if any(f.name == fmt.name for f in self.formats):
            raise ValueError(f"{self.kind} format {fmt.name!r} registered twice")
        self.formats.append(fmt)
        return fmt

    def get(self, name: str) -> Format:
        for f in self.formats:
            if f.name == name:
                return f
        known = ", ".join(f.name for f in self.formats)
        raise FormatError(None, None, f"unknown {self.kind} format {name!r} (known: {known})")

    def read(self, path: str | Path, **kwargs: Any) -> Any:
        """Read ``path`` with the first reader that accepts it.

        Readers whose signature matches the file's first bytes are tried
        first, then those whose extensions match, then the others, so a file
        with a wrong extension is still recognised by content.
        """
        path = Path(path)
        if not path.exists():
            raise FormatError(path, None, f"no such {self.kind} file")
        suffix = "".join(path.suffixes[-2:]).lower()
        head = _head(path)
        readers = [f for f in self.formats if f.read is not None]
        readers.sort(key=lambda f: (not f.claims(head), not any(suffix.endswith(e) for e in f.extensions)))
        for fmt in readers:
            try:
                return fmt.read(path, **kwargs)
            except NotMine:
                continue
        tried = ", ".join(f.name for f in readers) or "none registered"
        raise FormatError(path, None, f"not a {self.kind} file this version reads (tried: {tried})")


def _head(path: Path) -> bytes:
    """The first HEAD_BYTES of a file (of a folder's venue.json for a venue folder), or b""."""
    try:
        target = path / "venue.json" if path.is_dir() else path
        with open(target, "rb") as f:
            return f.read(HEAD_BYTES)
    except (OSError, ValueError):
        return b""


REGISTRIES: dict[str, Registry] = {}


def registry(kind: str) -> Registry:
    """The registry for one kind of file, created on first use."""
    if kind not in REGISTRIES:
        REGISTRIES[kind] = Registry(kind)
    return REGISTRIES[kind]
