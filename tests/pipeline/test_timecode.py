"""One timecode for the caption, the manifest and the EXR header, at every common rate."""

from __future__ import annotations

import pytest

from showfiles import make_project
from showrender.errors import ShowrenderError
from showrender.formats.show_yaml import read_show
from showrender.pipeline.show_render import Chunk, RenderOptions, Renderer, caption_text, parse_time, prepare
from showrender.pipeline.timecode import frame_timecode, nominal_rate, timecode, timecode_frame


@pytest.mark.parametrize("fps", [24, 25, 30])
def test_rates_up_to_30_count_every_frame_of_the_second(fps):
    frame = (3600 + 60 + 1) * fps + 5
    assert timecode(frame, fps) == "01:01:01:05"
    assert timecode(fps - 1, fps) == f"00:00:00:{fps - 1:02d}"
    assert timecode(fps, fps) == "00:00:01:00"
    assert timecode(24 * 3600 * fps, fps) == "00:00:00:00"  # SMPTE hours wrap at 24
    for f in (0, 1, fps - 1, fps, 7 * fps + 3, 3600 * fps + fps // 2):
        assert timecode_frame(timecode(f, fps), fps) == f


@pytest.mark.parametrize("fps", [50, 60])
def test_above_30_fps_frames_are_counted_in_pairs_as_smpte_12m_does(fps):
    assert timecode((3600 + 60 + 1) * fps + 5, fps) == "01:01:01:02.1"   # frame 5 of the second: pair 2, second
    assert timecode((3600 + 60 + 1) * fps + 4, fps) == "01:01:01:02.0"
    assert timecode(fps - 1, fps) == f"00:00:00:{fps // 2 - 1:02d}.1"
    assert timecode(fps, fps) == "00:00:01:00.0"
    for f in (0, 1, fps - 1, fps, 7 * fps + 3, 3600 * fps + fps // 2 + 1):
        assert timecode_frame(timecode(f, fps), fps) == f
    assert timecode_frame("00:00:01:22", fps) == fps + 44                 # a bare FF is FF.0
    with pytest.raises(ShowrenderError, match=f"frames 0-{fps // 2 - 1} and .0-.1"):
        timecode_frame("00:00:01:45", fps)


@pytest.mark.parametrize("fps,k", [(24, 1), (25, 1), (30, 1), (50, 2), (60, 2)])
def test_smpte_frame_number_and_field_bit(fps, k):
    for ff in range(fps):
        tc = frame_timecode(10 * fps + ff, fps)
        number, second = tc.smpte_frame
        assert number <= 29 and number == tc.frames
        assert number * k + int(second) == ff


def test_drop_frame_at_29_97_keeps_to_the_clock():
    assert nominal_rate(29.97) == (30, True) and nominal_rate(30000 / 1001) == (30, True)
    assert nominal_rate(23.976) == (24, False)            # SMPTE has no drop-frame at 23.976
    assert timecode(1799, 29.97) == "00:00:59;29"
    assert timecode(1800, 29.97) == "00:01:00;02"         # ;00 and ;01 are skipped ...
    assert timecode(17982, 29.97) == "00:10:00;00"        # ... except every tenth minute
    assert timecode(107892, 29.97) == "01:00:00;00"       # an hour of frames reads one hour
    assert timecode(215784, 59.94) == "01:00:00;00.0"
    assert timecode(3599, 59.94) == "00:00:59;29.1" and timecode(3600, 59.94) == "00:01:00;02.0"
    for f in list(range(0, 40000, 41)) + [3599, 3600, 3601, 35963, 35964]:
        assert timecode_frame(timecode(f, 59.94), 59.94) == f
    for f in list(range(0, 40000, 37)) + [1798, 1799, 1800, 1801, 17981, 17982, 17983]:
        assert timecode_frame(timecode(f, 29.97), 29.97) == f
    with pytest.raises(ShowrenderError, match="do not exist"):
        timecode_frame("00:01:00;00", 29.97)
    assert parse_time("00:01:00;02", 29.97) == pytest.approx(1800 / 29.97)


def test_parse_time_refuses_frames_past_the_rate():
    with pytest.raises(ShowrenderError, match="frames 0-24"):
        parse_time("00:00:01:25", 25)
    assert parse_time("00:00:01:22.1", 60) == pytest.approx(105 / 60)


@pytest.mark.parametrize("fps", [24, 25, 29.97, 30, 50, 60])
def test_exr_header_caption_and_text_agree(tmp_path, fps):
    show = read_show(make_project(tmp_path / "p", "  - {cue: 1, fade: 0, hold: 70, levels: {dim1: {intensity: 1}}}\n",
                                  fps=fps))
    prep = prepare(show, RenderOptions(out=tmp_path / "o", progress=False))
    renderer = Renderer(prep, tmp_path / "o", RenderOptions(out=tmp_path / "o", progress=False))
    chunk = Chunk(prep.segments[0], 0, prep.frame_count, live=True)
    rate = round(fps)
    for frame in (0, rate - 1, rate + 5, 2 * rate + rate // 2 + 1, 60 * rate + 7):
        h = renderer.header(chunk, frame, "fp")
        tc = h["timeCode"]
        # what a reader of the standard attribute shows: 12M's frame number, the field bit as .1
        text = f"{tc.hours:02d}:{tc.minutes:02d}:{tc.seconds:02d}{';' if tc.dropFrame else ':'}{tc.frame:02d}"
        if fps > 30:
            text += f".{int(tc.fieldPhase)}"
        assert text == h["showrender:timecode"] == timecode(frame, fps)
        assert caption_text(chunk, frame, fps).endswith(h["showrender:timecode"])
        assert bool(tc.dropFrame) is (fps == 29.97)
