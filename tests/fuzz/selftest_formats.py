"""A reader that misbehaves on demand, so the harness's classification is tested: its input's
first word says what to do (only imported by tests/fuzz/test_fuzz.py's children)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from showrender.errors import FormatError
from showrender.formats.registry import Format, registry


def misbehave(path: Path) -> str:
    word = Path(path).read_bytes()[:8].split(b" ")[0]
    if word == b"hang":
        time.sleep(3600)
    if word == b"bug":
        raise KeyError("a bug")
    if word == b"memory":
        return "x" * (8 << 30)
    if word == b"crash":
        os.abort()
    if word == b"error":
        raise FormatError(path, None, "a clean error")
    return "read"


if not any(f.name == "misbehave" for f in registry("fuzz-selftest").formats):
    registry("fuzz-selftest").register(Format("misbehave", "test only", (".txt",), read=misbehave))
