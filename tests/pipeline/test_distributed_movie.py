"""The movie from per-unit segments: joined by remuxing packets, exact count, rate and times."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from showrender.errors import FormatError
from showrender.formats.video import VideoWriter, join_segments, probe_video


def frames(n, seed, w=48, h=32):
    rng = np.random.default_rng(seed)
    base = (rng.random((h, w, 3)) * 255).astype(np.uint8)
    return [np.roll(base, 2 * i, axis=1) for i in range(n)]


def write(path, pictures, repeat=1, fps=10, codec="h264", crf=18, w=48, h=32):
    vw = VideoWriter(path, w, h, fps, codec, crf)
    for p in pictures:
        vw.write(p, repeat=repeat)
    return vw.close()


def decode(path):
    import av

    with av.open(str(path)) as c:
        s = c.streams.video[0]
        got = list(c.decode(s))
        return np.stack([f.to_ndarray(format="rgb24") for f in got]), [f.pts * s.time_base for f in got]


@pytest.mark.parametrize("fps", [10, 29.97])
def test_joined_segments_play_as_one_movie(tmp_path, fps):
    a = write(tmp_path / "a.mp4", frames(7, 1), fps=fps)
    hold = write(tmp_path / "b.mp4", frames(1, 2), repeat=30, fps=fps)     # a hold: one picture, 30 frames
    c = write(tmp_path / "c.mp4", frames(5, 3), fps=fps)
    out = join_segments([(a, 7), (hold, 30), (c, 5)], tmp_path / "show.mp4", fps, metadata={"title": "t"})
    got, times = decode(out)
    want = np.concatenate([decode(p)[0] for p in (a, hold, c)])
    assert np.array_equal(got, want)                       # the segments' own frames: nothing re-encoded
    rate = Fraction(30000, 1001) if fps != 10 else Fraction(10)
    assert times == [i / rate for i in range(42)]
    info = probe_video(out)
    assert info["frames"] == 42 and info["fps"] == pytest.approx(float(rate))
    # the MP4 muxer's stream duration follows the last packet in decode order, as for one writer
    assert info["duration_s"] == pytest.approx(float(42 / rate), abs=float(1 / rate))
    assert (info["color_primaries"], info["color_trc"], info["colorspace"]) == (1, 1, 1)
    # the hold stays cheap in the joined movie: its key frame, then 29 repeats that cost less together
    import av

    with av.open(str(out)) as m:
        sizes = [p.size for p in m.demux(m.streams.video[0]) if p.size]
    assert len(sizes) == 42 and sum(sizes[8:37]) < sizes[7]


def test_every_segment_starts_on_a_key_frame(tmp_path):
    import av

    paths = [write(tmp_path / f"s{k}.mp4", frames(6, k)) for k in range(3)]
    out = join_segments([(p, 6) for p in paths], tmp_path / "show.mp4", 10)
    with av.open(str(out)) as c:
        keys = [p.is_keyframe for p in c.demux(c.streams.video[0]) if p.size]
    assert len(keys) == 18 and [keys[i] for i in (0, 6, 12)] == [True, True, True]


def test_segments_of_other_settings_or_counts_are_refused(tmp_path):
    a = write(tmp_path / "a.mp4", frames(4, 1))
    other = write(tmp_path / "b.mp4", frames(4, 2, w=64, h=32), w=64)
    with pytest.raises(FormatError, match="encoded with other settings"):
        join_segments([(a, 4), (other, 4)], tmp_path / "show.mp4", 10)
    with pytest.raises(FormatError, match="expected 5 frames, found 4 packets"):
        join_segments([(a, 5)], tmp_path / "show.mp4", 10)
    assert not (tmp_path / "show.mp4").exists() and not list(tmp_path.glob(".*tmp*"))
