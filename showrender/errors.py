"""Errors meant for people.

A :class:`ShowrenderError` is a user mistake or an environment problem (a
malformed file, a wrong field, a missing device). The CLI prints it as one
line and exits non-zero, without a traceback. Anything else is a bug and
keeps its traceback.
"""

from __future__ import annotations

import re
from pathlib import Path

MAX_MESSAGE = 1000  # characters of one error line; a message quoting a whole file is cut
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")


def one_line(text: object, limit: int = MAX_MESSAGE) -> str:
    """``text`` as one printable line: lines joined by " | ", tabs as spaces, control
    characters (NUL...) shown as ``\\xNN``, cut to ``limit`` characters (ending "...").
    The CLI's error line and every message that quotes a library's own text go through it."""
    parts = [p.strip() for p in str(text).replace("\r", "\n").split("\n")]
    line = " | ".join(p for p in parts if p)
    line = _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", line.replace("\t", " "))
    return line if len(line) <= limit else line[: limit - 3] + "..."


def cause(err: BaseException, limit: int = 200) -> str:
    """An exception from a library as a short cause inside a message: its text on one line
    (:func:`one_line`), or its type's name when it has none."""
    return one_line(err, limit) or type(err).__name__


class ShowrenderError(Exception):
    """A problem the user can fix; ``str(err)`` is the one-line message."""


class FormatError(ShowrenderError):
    """A file that does not follow its format.

    The message names the file, the field (a dotted path such as
    ``lights[2].pass``) and what was expected against what was found.
    """

    def __init__(self, path: str | Path | None, field: str | None, message: str):
        self.path = None if path is None else str(path)
        self.field = field
        self.detail = message
        where = self.path or "<input>"
        if field:
            where += f": {field}"
        super().__init__(f"{where}: {message}")


class NotMine(Exception):
    """Raised by a format reader for a file it does not read.

    Never reaches the user: the registry catches it and tries the next
    reader, then names every reader it tried.
    """


class UnknownMode(ShowrenderError):
    """A fixture mode asked for by name that the profile does not have; names the known modes."""

    def __init__(self, profile: str, mode: str, known: list[str]):
        self.profile = profile
        self.mode = mode
        self.known = list(known)
        listed = ", ".join(repr(k) for k in known) or "none"
        super().__init__(f"unknown mode {mode!r} of {profile} (modes: {listed})")


class UnknownDimmerCurve(ShowrenderError):
    """A dimmer curve name that is not one of the curves the fixture model knows."""

    def __init__(self, curve: str, known: tuple[str, ...]):
        self.curve = curve
        super().__init__(f"unknown dimmer curve {curve!r} (expected one of {', '.join(known)})")
