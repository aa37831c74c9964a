"""Files written whole or not at all: a temp file beside the target, then a rename.

A full disk or a killed process leaves the previous file (or none), never a
truncated one; the failure is one :class:`~showrender.errors.FormatError`.
Every writer names its temp with :func:`temp_path`
(``.<name>.<pid>.tmp``), so :data:`TEMP_NAME` finds those a killed
process left behind.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from showrender.errors import FormatError


TEMP_NAME = re.compile(r"^\..+\.(\d+)\.tmp(\.[A-Za-z0-9]+)?$")  # group 1: the writer's pid


def temp_path(path: Path, keep_suffix: bool = False) -> Path:
    """The temp file beside ``path`` for this process: ``.<name>.<pid>.tmp``, or
    ``.<stem>.<pid>.tmp<suffix>`` for writers that choose the format by suffix."""
    if keep_suffix:
        return path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def remove_quietly(path: Path) -> None:
    """Delete a temp file if it is there; a failure to delete is not the error to report."""
    try:
        path.unlink(missing_ok=True)
    except OSError:
        pass


def copy_file_atomic(source: Path, dest: Path) -> Path:
    """Copy ``source`` to ``dest`` (parent folders made) atomically; returns ``dest``."""
    tmp = temp_path(dest)
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, tmp)
        os.replace(tmp, dest)
    except OSError as err:
        remove_quietly(tmp)
        raise FormatError(dest, None, f"cannot write: {err.strerror or err}") from None
    except BaseException:  # Ctrl-C mid-copy: no temp stays beside the target
        remove_quietly(tmp)
        raise
    return dest


def write_text_atomic(path: str | Path, text: str, encoding: str = "utf-8", newline: str | None = None) -> Path:
    """Write ``text`` to ``path`` atomically (parent folders made); returns the path."""
    path = Path(path)
    tmp = temp_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "w", encoding=encoding, newline=newline) as fh:
            fh.write(text)
        os.replace(tmp, path)
    except OSError as err:
        remove_quietly(tmp)
        raise FormatError(path, None, f"cannot write: {err.strerror or err}") from None
    except BaseException:  # Ctrl-C, or text the encoding cannot hold (a bug): no temp stays either
        remove_quietly(tmp)
        raise
    return path
