"""Images and movies from strangers (formats/exr.py, formats/video.py): one FormatError each,
the header's size checked before decoding, nothing leaked on stderr."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hostile import huge_png
from showrender.errors import FormatError
from showrender.formats.exr import read_exr, write_exr
from showrender.formats.video import MediaGobo, VideoWriter, probe_video

ROOT = Path(__file__).resolve().parents[2]


def test_oiio_error_text_that_is_not_utf8(tmp_path):
    p = write_exr(tmp_path / "a.exr", np.zeros((4, 4, 3), np.float32))
    data = bytearray(p.read_bytes())
    data[data.find(b"chlist")] = 0xFF  # the attribute type name, quoted back in OIIO's error
    p.write_bytes(data)
    with pytest.raises(FormatError, match="not UTF-8"):
        read_exr(p)


def _child(code: str, limit_mb: int = 1500) -> subprocess.CompletedProcess:
    prelude = (f"import resource; resource.setrlimit(resource.RLIMIT_AS, ({limit_mb << 20}, {limit_mb << 20}))\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests")])}
    return subprocess.run([sys.executable, "-c", prelude + code], capture_output=True, text=True, timeout=120, env=env)


def test_a_png_gobo_claiming_40000_by_40000_is_refused_from_its_header(tmp_path):
    p = huge_png(tmp_path / "gobo.png")
    assert 1_400_000 < p.stat().st_size < 1_600_000
    r = _child(f"from showrender.formats.display_image import read_image\nread_image({str(p)!r})")
    assert "FormatError" in r.stderr and "40000 x 40000 pixels: beyond the limit max_image_pixels" in r.stderr, r.stderr


def test_libpng_writes_nothing_to_stderr(tmp_path):
    from showrender.formats.display_image import write_png

    p = write_png(tmp_path / "a.png", np.zeros((8, 8, 3), np.uint8))
    data = bytearray(p.read_bytes())
    data[data.find(b"IDAT") + 6] ^= 0xFF
    p.write_bytes(data)
    r = _child(f"from showrender.formats.display_image import read_image\n"
               f"try:\n    read_image({str(p)!r})\nexcept Exception as e:\n    print(e)")
    assert r.stderr == "" and r.stdout.count("\n") == 1 and "invalid code lengths" in r.stdout, (r.stdout, r.stderr)


@pytest.fixture(scope="module")
def movie(tmp_path_factory) -> bytes:
    w = VideoWriter(tmp_path_factory.mktemp("mv") / "m.mp4", 32, 32, 10)
    for i in range(6):
        w.write(np.full((32, 32, 3), i * 40, np.uint8))
    return w.close().read_bytes()


class _Venue:
    gobo_sources: dict = {}


@pytest.mark.parametrize("box, offset, value, found", [
    (b"ftyp", 4, 0xFF, "not UTF-8"),           # UnicodeDecodeError from the brand
    (b"moov", -2, 0x00, "no video stream"),     # IndexError: the movie box's size cut, no stream
    (b"edts", -1, 0xFF, None),                  # TypeError: no average rate (edit list grown): guessed
    (b"ftyp", -4, 0xFF, "cannot read movie"),   # av.InvalidDataError
])
def test_broken_movies(tmp_path, movie, box, offset, value, found):
    data = bytearray(movie)
    data[data.find(box) + offset] = value
    p = tmp_path / "broken.mp4"
    p.write_bytes(data)
    if found is None:
        assert probe_video(p)["fps"] > 0
        return
    with pytest.raises(FormatError, match=found):
        probe_video(p)


def test_a_truncated_movie_as_projector_media(tmp_path, movie):
    p = tmp_path / "cut.mp4"
    p.write_bytes(movie[: len(movie) // 3])
    try:
        gobo = MediaGobo("p1", p, _Venue())
        for k in (0, 3, 1):
            gobo._load(f"media:p1:{k}")
    except FormatError:
        pass


def test_a_good_movie_still_probes(tmp_path, movie):
    p = tmp_path / "ok.mp4"
    p.write_bytes(movie)
    info = probe_video(p)
    assert info["frames"] == 6 and info["fps"] == 10
