"""OLA show files: the five OLA samples, OLA's parsing quirks, round trips."""

from __future__ import annotations

from pathlib import Path

import pytest

from showrender.errors import FormatError, NotMine
from showrender.formats.ola_show import format_ola_show, parse_ola_show, read_ola_show, write_ola_show
from showrender.formats.showrec import read_showrec, write_showrec
from showrender.model.timeline import Frame, Timeline

OLA_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "ola" / "examples" / "testdata"


def sample(name: str) -> Path:
    path = OLA_DATA / name
    if not path.is_file():
        pytest.skip(f"OLA sample not found at {path}")
    return path


def frame_counts(tl: Timeline) -> dict[int, int]:
    counts: dict[int, int] = {}
    for f in tl.frames:
        counts[f.universe] = counts.get(f.universe, 0) + 1
    return counts


def test_single_uni():
    tl = read_ola_show(sample("single_uni"))
    assert frame_counts(tl) == {1: 24}
    assert [f.t_us for f in tl.frames[:5]] == [0, 463_000, 1_016_000, 2_020_000, 2_163_000]
    assert all(len(f.slots) == 512 for f in tl.frames)
    assert tl.warnings == []


def test_multiple_unis_interleave_with_zero_delays():
    tl = read_ola_show(sample("multiple_unis"))
    assert frame_counts(tl) == {1: 8, 3: 10}
    assert [(f.universe, f.t_us) for f in tl.frames[:3]] == [(1, 0), (3, 0), (1, 360_000)]
    assert tl.frames[0].slots[:6] == bytes([208, 0, 228, 0, 0, 238])


def test_partial_frames_keep_their_length_and_trailing_comma_slot():
    tl = read_ola_show(sample("partial_frames"))
    assert [len(f.slots) for f in tl.frames] == [18, 28, 20]
    assert tl.frames[1].slots[0] == 2 and tl.frames[1].slots[-1] == 0
    assert [f.t_us for f in tl.frames] == [0, 463_000, 1_016_000]


def test_trailing_timeout_is_kept():
    tl = read_ola_show(sample("trailing_timeout"))
    assert [f.t_us for f in tl.frames] == [0, 463_000]
    assert tl.meta["ola.trailing_delay_ms"] == "1006"


def test_dos_line_endings_read_like_unix():
    tl = read_ola_show(sample("dos_line_endings"))
    assert [f.t_us for f in tl.frames] == [0, 463_000, 1_016_000]
    assert all(len(f.slots) == 512 for f in tl.frames)


@pytest.mark.parametrize(
    "text, slots, warned",
    [
        ("OLA Show\n1 0,127,128,255\n", [0, 127, 128, 255], False),
        ("OLA Show\n1 256,257,-1\n", [0, 1, 255], True),     # atoi into a byte
        ("OLA Show\n1 x,12abc,\t7\n", [0, 12, 7], True),     # atoi: non-numeric -> 0
        ("OLA Show\n1 \n", [], False),                        # zero-length frame
        ("OLA Show\n1 5,\n", [5, 0], False),                  # trailing comma
        ("OLA Show\n1 " + ",".join(["1"] * 513) + "\n", [1] * 512, True),
    ],
)
def test_value_edge_cases(text, slots, warned):
    tl = parse_ola_show(text)
    assert list(tl.frames[0].slots) == slots
    assert bool(tl.warnings) == warned


@pytest.mark.parametrize(
    "text, field",
    [
        ("OLA Show\n1  2,3\n", "line 2"),              # two spaces
        ("OLA Show\n1 2,3 \n", "line 2"),              # trailing space
        ("OLA Show\n1x 2,3\n", "line 2: universe"),
        ("OLA Show\n-1 2,3\n", "line 2: universe"),
        ("OLA Show\n4294967296 2\n", "line 2: universe"),
        ("OLA Show\n1 2\n12ms\n1 3\n", "line 3"),
        ("OLA Show\n1 2\n-5\n1 3\n", "line 3"),
    ],
)
def test_invalid_lines_name_the_line(text, field):
    with pytest.raises(FormatError, match=f"show.ola: {field}: expected"):
        parse_ola_show(text, "show.ola")


def test_empty_line_ends_the_show_with_a_warning():
    tl = parse_ola_show("OLA Show\n1 1\n10\n\n1 2\n")
    assert [f.slots for f in tl.frames] == [b"\x01"]
    assert "line 4: empty line ends the show" in tl.warnings[0]


@pytest.mark.parametrize("text", ["", "OLA Show V2\n", "ola show\n1 2\n", "time_s,universe\n"])
def test_not_mine(text, tmp_path):
    path = tmp_path / "x.show"
    path.write_text(text)
    with pytest.raises(NotMine):
        read_ola_show(path)


def test_writes_what_it_reads():
    for name in ("single_uni", "multiple_unis", "partial_frames", "trailing_timeout", "dos_line_endings"):
        path = sample(name)
        tl = read_ola_show(path)
        text, warnings = format_ola_show(tl)
        assert warnings == []
        assert parse_ola_show(text).frames == tl.frames
        if name not in ("partial_frames", "dos_line_endings"):  # trailing comma, CRLF
            assert text == path.read_text()


def test_native_to_ola_to_native_keeps_values_and_milliseconds(tmp_path):
    frames = []
    for i in range(300):
        t = 1_000 + i * 22_727 + (i % 7)  # microseconds that do not fall on ms
        for u in (1, 2):
            frames.append(Frame(t, u, bytes((i * u + c) % 256 for c in range(512 if u == 1 else 24)), source="desk"))
    native = tmp_path / "a.showrec"
    write_showrec(Timeline(frames=frames), native)
    ola = tmp_path / "a.show"
    assert write_ola_show(read_showrec(native), ola) == []
    back_native = tmp_path / "b.showrec"
    write_showrec(read_ola_show(ola), back_native)
    back = read_showrec(back_native).frames
    assert [(f.universe, f.slots) for f in back] == [(f.universe, f.slots) for f in frames]
    t0 = frames[0].t_us
    assert [f.t_us for f in back] == [(f.t_us - t0) // 1000 * 1000 for f in frames]


def test_export_leaves_out_non_level_start_codes():
    tl = Timeline(frames=[Frame(0, 1, b"\x01"), Frame(5, 1, b"\x02", start_code=0xCC)])
    text, warnings = format_ola_show(tl)
    assert text == "OLA Show\n1 1\n"
    assert "START code 0xCC" in warnings[0]


def test_latin1_digits_read_as_atoi_does():
    tl = parse_ola_show("OLA Show\n1 \u00b2,5\n")  # atoi stops at the first non-ASCII-digit
    assert list(tl.frames[0].slots) == [0, 5]


@pytest.mark.parametrize("name,cut", [("single_uni", 300), ("single_uni", 1), ("multiple_unis", 40),
                                      ("dos_line_endings", 700)])
def test_a_cut_last_line_is_left_out_with_one_warning(tmp_path, name, cut):
    """A recorder killed mid-write leaves the last line cut: it was read as a frame of fewer
    slots (and its last value could be "25" of "255"). It is left out, with one warning naming
    the file and the line; every whole line before it reads as before."""
    whole = sample(name).read_bytes()
    last = whole.rstrip(b"\r\n").rfind(b"\n") + 1     # start of the last line (a frame)
    cut_copy = tmp_path / name
    cut_copy.write_bytes(whole[:last + cut])
    full, tl = read_ola_show(sample(name)), read_ola_show(cut_copy)
    assert tl.frames == full.frames[:-1]
    n_lines = whole.count(b"\n") + 1 - whole.endswith(b"\n")
    assert tl.warnings == [f"{cut_copy}: line {n_lines}: the file ends in the middle of this line (a recording "
                           f"cut while it was written?); its frame {tl_repr(whole[last:last + cut])} is left out"]


def tl_repr(b: bytes) -> str:
    s = b.decode("latin-1")
    return repr(s if len(s) <= 40 else s[:40] + "...")


def test_a_cut_delay_line_is_left_out_and_a_whole_crlf_line_is_kept(tmp_path):
    tl = parse_ola_show("OLA Show\n1 1,2\n10", "x.show")
    assert [f.slots for f in tl.frames] == [b"\x01\x02"] and "ola.trailing_delay_ms" not in tl.meta
    assert tl.warnings == ["x.show: line 3: the file ends in the middle of this line (a recording cut while it "
                           "was written?); its delay '10' is left out"]
    # cut between CR and LF: the line itself is whole
    assert parse_ola_show("OLA Show\r\n1 1,2\r\n10\r\n1 3\r").frames[-1].slots == b"\x03"


def test_a_short_line_in_the_middle_stays_a_short_frame(tmp_path):
    """Short frames are legal (OLA's partial_frames): only the last line, without its newline, is cut."""
    whole = sample("single_uni").read_text()
    lines = whole.split("\n")
    lines[3] = lines[3][:50].rstrip(",")               # the second frame, cut short
    short = lines[3].split(" ")[1].split(",")
    tl = parse_ola_show("\n".join(lines))
    assert [len(f.slots) for f in tl.frames] == [512, len(short)] + [512] * 22 and tl.warnings == []
    assert list(tl.frames[1].slots) == [int(v) for v in short]
