"""Text outputs are written whole or not at all."""

from __future__ import annotations

import errno
import os

import pytest

from showrender.errors import FormatError
from showrender.formats.atomic import copy_file_atomic, write_text_atomic


def test_a_full_disk_keeps_the_old_file_and_leaves_no_temp(tmp_path, monkeypatch):
    path = write_text_atomic(tmp_path / "sub" / "cues.txt", "old\n")
    real = os.replace

    def full(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(FormatError) as err:
        write_text_atomic(path, "new\n")
    monkeypatch.setattr(os, "replace", real)
    assert str(err.value).endswith("cannot write: No space left on device") and "\n" not in str(err.value)
    assert path.read_text() == "old\n" and [p.name for p in path.parent.iterdir()] == ["cues.txt"]


def test_newline_and_encoding_are_kept(tmp_path):
    path = write_text_atomic(tmp_path / "a.csv", "a,b\r\n1,2\r\n", encoding="ascii", newline="")
    assert path.read_bytes() == b"a,b\r\n1,2\r\n"


@pytest.mark.parametrize("write", ["text", "copy"])
def test_ctrl_c_before_the_rename_leaves_no_temp(tmp_path, monkeypatch, write):
    source = write_text_atomic(tmp_path / "src" / "a.txt", "source\n")
    path = write_text_atomic(tmp_path / "out" / "a.txt", "old\n")

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_text_atomic(path, "new\n") if write == "text" else copy_file_atomic(source, path)
    monkeypatch.undo()
    assert path.read_text() == "old\n" and [p.name for p in path.parent.iterdir()] == ["a.txt"]


def test_text_the_encoding_cannot_hold_leaves_no_temp(tmp_path):
    with pytest.raises(UnicodeEncodeError):
        write_text_atomic(tmp_path / "a.txt", "caf\u00e9\n", encoding="ascii")
    assert list(tmp_path.iterdir()) == []
