"""Built-in fixture profiles, written by the project in OFL JSON.

Keys are ``<manufacturer folder>/<file stem>`` (``vari-lite/vl2500-spot``,
``generic/dimmer``). The files are package data; where each figure came
from is said in each file's ``comment`` and in docs/fixtures.md. They are
validated against the OFL schemas by the tests, so loading them needs no
schema copy at run time (the reader's structural checks still apply).
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

from showrender.errors import FormatError
from showrender.model.fixture import FixtureProfile

HERE = Path(__file__).parent
MANUFACTURERS = {"vari-lite": "Vari-Lite", "generic": "Generic"}
# ``generic/raw-<N>``: N channels with no known function (a fixture whose definition is
# missing, patched so that its DMX is still played and checked); one mode, "<N> channels".
RAW_PREFIX = "generic/raw-"
RAW_MAX = 512


def builtin_keys() -> list[str]:
    return sorted(f"{p.parent.name}/{p.stem}" for p in HERE.glob("*/*.json"))


def builtin_path(key: str) -> Path | None:
    if key.count("/") != 1 or ".." in key:
        return None
    path = HERE / f"{key}.json"
    return path if path.is_file() else None


def raw_channels(key: str) -> int | None:
    """N for a ``generic/raw-<N>`` key (1 <= N <= 512), else None."""
    if not key.startswith(RAW_PREFIX) or not key[len(RAW_PREFIX):].isdigit():
        return None
    n = int(key[len(RAW_PREFIX):])
    return n if 1 <= n <= RAW_MAX else None


def raw_mode(channels: int) -> str:
    return f"{channels} channels"


@lru_cache(maxsize=None)
def load_builtin(key: str) -> FixtureProfile:
    from showrender.formats.ofl_json import profile_from_dict

    n = raw_channels(key)
    if n is not None:
        names = [f"Channel {i + 1}" for i in range(n)]
        data = {"name": f"Raw {n} channels", "categories": ["Other"],
                "comment": "Channels of a fixture whose definition showrender does not have: played and checked, not drawn.",
                "physical": {"lens": {"degreesMinMax": [30, 30]}, "bulb": {"lumens": 0}},
                "availableChannels": {c: {"capability": {"type": "Generic"}} for c in names},
                "modes": [{"name": raw_mode(n), "channels": names}]}
        return profile_from_dict(data, key, manufacturer="Generic", validate=False)
    path = builtin_path(key)
    if path is None:
        raise FormatError(None, "profile", f"unknown built-in profile {key!r} (known: {', '.join(builtin_keys())})")
    data = json.loads(path.read_text(encoding="utf-8"))
    prof = profile_from_dict(data, key, manufacturer=MANUFACTURERS.get(key.split("/")[0], key.split("/")[0]),
                             validate=False)
    return prof


def load_profile(key_or_path: str | Path, base: Path | None = None) -> FixtureProfile:
    """A built-in profile by key, or a profile file read through the ``profile`` registry.

    Relative paths are taken from ``base`` (a show file's folder) when given.
    """
    text = str(key_or_path)
    if builtin_path(text) is not None or raw_channels(text) is not None:
        return load_builtin(text)
    path = Path(text)
    if base is not None and not path.is_absolute():
        path = base / path
    if not path.exists():
        if "/" in text and not text.endswith((".json", ".gdtf", ".qxf")):
            raise FormatError(None, "profile", f"unknown built-in profile {text!r} (known: {', '.join(builtin_keys())})")
        raise FormatError(path, None, "no such profile file")
    from showrender.formats import load_all

    load_all()
    return _read_cached(str(path.resolve()), path.stat().st_mtime_ns, path.stat().st_size)


@lru_cache(maxsize=64)
def _read_cached(path: str, mtime: int, size: int) -> FixtureProfile:
    from showrender.formats.registry import registry

    return registry("profile").read(path)
