"""merge_state: how the frames of several sources merge into what a universe outputs (E1.31 rules).

Exact cases: one source; sACN priority; highest-takes-precedence (HTP) per
slot at equal priority; a source without a priority counting as 100; the
2.5 s sACN source time-out, at its edge; each source's latest frame
replacing its earlier ones; frames after the query time ignored.
"""

from __future__ import annotations

import pytest

from showrender.model.timeline import SACN_SOURCE_TIMEOUT_US, Frame, Timeline, merge_state


def sacn(t_us: int, slots: bytes, source: str, priority: int = 100, universe: int = 1) -> Frame:
    return Frame(t_us, universe, slots, source=f"sacn:{source}", priority=priority)


def test_one_source_is_passed_through():
    state = merge_state([sacn(0, b"\x10\x20\x30", "a")], 0)
    assert state.levels == {1: b"\x10\x20\x30"} and state.winner == {1: "sacn:a"} and state.t_us == 0


def test_the_higher_priority_wins_whole_even_with_lower_levels():
    frames = [sacn(0, b"\xff\xff\xff", "desk", priority=100), sacn(10, b"\x01\x00\x02", "backup", priority=150)]
    state = merge_state(frames, 20)
    assert state.levels[1] == b"\x01\x00\x02" and state.winner[1] == "sacn:backup"


def test_equal_priority_is_highest_takes_precedence_per_slot():
    frames = [sacn(0, b"\x80\x00\x10\x05", "a"), sacn(5, b"\x10\xff\x10", "b")]
    state = merge_state(frames, 10)
    # slot by slot the higher level; the shorter buffer counts as zeros past its end
    assert state.levels[1] == b"\x80\xff\x10\x05"
    assert state.winner[1] == "sacn:a+sacn:b"


def test_htp_only_among_the_top_priority():
    frames = [sacn(0, b"\x10\x10", "a", 120), sacn(0, b"\x20\x00", "b", 120), sacn(0, b"\xff\xff", "c", 100)]
    assert merge_state(frames, 0).levels[1] == b"\x20\x10"


def test_a_source_without_priority_counts_as_the_sacn_default():
    artnet = Frame(0, 1, b"\x40\x00", source="artnet:10.0.0.5")
    assert merge_state([artnet, sacn(0, b"\x00\x80", "a", 100)], 0).levels[1] == b"\x40\x80"  # HTP at 100
    assert merge_state([artnet, sacn(0, b"\x00\x80", "a", 101)], 0).levels[1] == b"\x00\x80"  # 101 beats it


def test_an_sacn_source_times_out_after_two_and_a_half_seconds():
    assert SACN_SOURCE_TIMEOUT_US == 2_500_000
    frames = [sacn(0, b"\xff", "hi", priority=200), sacn(2_000_000, b"\x10", "lo", priority=50)]
    at_edge = merge_state(frames, SACN_SOURCE_TIMEOUT_US)        # exactly 2.5 s of silence: still there
    assert at_edge.levels[1] == b"\xff" and at_edge.winner[1] == "sacn:hi"
    gone = merge_state(frames, SACN_SOURCE_TIMEOUT_US + 1)      # past it: the lower priority takes over
    assert gone.levels[1] == b"\x10" and gone.winner[1] == "sacn:lo"
    assert merge_state(frames, 4_500_001).levels == {}          # both silent too long: nothing output


def test_sources_without_priority_never_time_out():
    usb = Frame(0, 1, b"\x33", source="enttec:/dev/ttyUSB0")
    assert merge_state([usb], 3_600_000_000).levels[1] == b"\x33"


def test_the_latest_frame_of_a_source_replaces_its_earlier_ones():
    frames = [sacn(0, b"\xff\xff", "a"), sacn(100, b"\x00\x01", "a")]
    assert merge_state(frames, 200).levels[1] == b"\x00\x01"     # not HTP with its own past


def test_frames_after_the_time_and_other_start_codes_are_ignored():
    frames = [sacn(0, b"\x05", "a"), sacn(500, b"\xff", "a"),
              Frame(10, 1, b"\xee", start_code=0xCC, source="sacn:a", priority=100)]
    assert merge_state(frames, 499).levels[1] == b"\x05"


def test_universes_merge_independently():
    frames = [sacn(0, b"\x01", "a", 100, universe=1), sacn(0, b"\x02", "b", 200, universe=2),
              sacn(0, b"\x03", "c", 100, universe=2)]
    state = merge_state(frames, 0)
    assert state.levels == {1: b"\x01", 2: b"\x02"} and state.winner == {1: "sacn:a", 2: "sacn:b"}


@pytest.mark.parametrize("t_us, expected", [(0, b"\x10"), (999, b"\x10"), (1000, b"\x20"), (10**9, b"\x20")])
def test_timeline_state_at_takes_the_frames_up_to_the_time(t_us, expected):
    tl = Timeline(frames=[Frame(0, 1, b"\x10", source="usb"), Frame(1000, 1, b"\x20", source="usb")])
    assert tl.state_at(t_us).levels[1] == expected
