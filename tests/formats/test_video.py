"""Movies out (H.264, HEVC 10-bit, ProRes) decode with their tags; projector media frames by time."""

from __future__ import annotations

import numpy as np
import pytest

from showrender.errors import FormatError
from showrender.formats.video import MediaGobo, VideoWriter, fps_fraction, probe_video


@pytest.mark.parametrize("codec,pix_fmt,suffix", [("h264", "yuv420p", ".mp4"), ("hevc10", "yuv420p10le", ".mp4"),
                                                  ("prores", "yuv422p10le", ".mov")])
def test_codecs_decode_with_count_rate_and_bt709(tmp_path, codec, pix_fmt, suffix):
    w = VideoWriter(tmp_path / f"m{suffix}", 33, 17, 25, codec=codec)   # odd sizes are padded to even
    for i in range(12):
        w.write(np.full((17, 33, 3), i * 20, np.uint8))
    path = w.close()
    info = probe_video(path)
    assert info["frames"] == 12 and info["fps"] == 25 and info["duration_s"] == pytest.approx(12 / 25)
    assert info["pix_fmt"] == pix_fmt and (info["width"], info["height"]) == (34, 18)
    assert (info["color_primaries"], info["color_trc"], info["colorspace"]) == (1, 1, 1)
    assert not list(tmp_path.glob(".*tmp*"))


def test_fractional_rates():
    assert fps_fraction(29.97) == fps_fraction(30000 / 1001) and fps_fraction(30000 / 1001).denominator == 1001
    assert fps_fraction(24) == 24


def test_media_frame_by_show_time(tmp_path):
    w = VideoWriter(tmp_path / "clip.mp4", 16, 16, 4)
    for i in range(4):
        w.write(np.full((16, 16, 3), 60 * i, np.uint8))
    w.close()

    class V:
        gobo_images: dict = {}
        gobo_sources: dict = {}

    loop = MediaGobo("p", tmp_path / "clip.mp4", V(), loop=True, start_s=1.0)
    held = MediaGobo("p", tmp_path / "clip.mp4", V(), loop=False)
    assert loop.is_movie and loop.count == 4 and loop.rate == 4
    assert [loop.frame_index(t) for t in (0.0, 1.0, 1.3, 1.99, 2.0, 2.26)] == [0, 0, 1, 3, 0, 1]
    assert [held.frame_index(t) for t in (0.0, 0.9, 5.0)] == [0, 3, 3]
    key = held.gobo_key(0.6)
    img = V.gobo_sources["media:p:"](key)
    assert key == "media:p:2" and img.shape == (16, 16, 3)
    assert float(img.mean()) == pytest.approx(((120 / 255 + 0.055) / 1.055) ** 2.4, rel=0.05)


def test_narrow_hevc_does_not_corrupt_the_heap(tmp_path):
    """x265's SIMD code corrupted the heap on 34-48 px wide frames (the process died later, in malloc).

    Run in a child process: a regression fails this test with glibc's message instead of killing the suite.
    """
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent(f"""
        import numpy as np
        from showrender.formats.video import VideoWriter, probe_video
        for k in range(40):
            w = VideoWriter({str(tmp_path)!r} + f"/n{{k}}.mp4", 40, 64, 25, codec="hevc10")
            for i in range(12):
                w.write(np.full((64, 40, 3), i * 20, np.uint8))
            assert probe_video(w.close())["frames"] == 12
    """)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                         env={**__import__("os").environ, "LIBC_FATAL_STDERR_": "1"})
    assert run.returncode == 0, run.stderr.strip().splitlines()[:3]


def test_a_folder_that_cannot_be_made_is_one_line(tmp_path):
    (tmp_path / "segments").write_text("a file where the segments' folder goes")
    with pytest.raises(FormatError, match=r"segments/u1\.mp4: cannot open video for writing: .*File exists"):
        VideoWriter(tmp_path / "segments" / "u1.mp4", 32, 16, 25)


class _Interrupting:
    """``target`` with its method ``name`` raising KeyboardInterrupt once, after it has run
    (Ctrl-C as the call returns)."""

    def __init__(self, target, name):
        self._target, self._name, self._raised = target, name, False

    def __getattr__(self, attr):
        value = getattr(self._target, attr)
        if attr != self._name or self._raised:
            return value

        def interrupted(*args, **kw):
            value(*args, **kw)
            self._raised = True
            raise KeyboardInterrupt

        return interrupted


@pytest.mark.parametrize("where", ["write", "close"])
def test_ctrl_c_while_encoding_or_closing_leaves_no_temp_file(tmp_path, where):
    w = VideoWriter(tmp_path / "m.mp4", 32, 16, 25)
    w.write(np.full((16, 32, 3), 40, np.uint8), repeat=60)   # past x264's look-ahead: packets in the file
    assert w.tmp.is_file()
    if where == "write":
        w.stream = _Interrupting(w.stream, "encode")
        call = lambda: w.write(np.full((16, 32, 3), 80, np.uint8), repeat=3)  # noqa: E731
    else:
        w.container = _Interrupting(w.container, "close")
        call = w.close
    with pytest.raises(KeyboardInterrupt):
        call()
    assert list(tmp_path.iterdir()) == []
