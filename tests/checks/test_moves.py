"""Live moves of a recording: one move per move, whatever the recording's rate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from showrender.checks.config import LiveMovesConfig
from showrender.checks.moves import live_moves
from showrender.checks.states import FixtureInfo, StatesBuilder
from showrender.model.look import LightState

ROOT = Path(__file__).resolve().parents[2]
CAPTURE = "captures/Network_A2R_Swisson_DMXW_02.pcapng"


def _capture_show(tmp_path, shared) -> Path:
    """The demo show's patch on universe 2 (the capture's Art-Net Port-Address 1) playing the
    shared capture: every channel ramps by one a packet, at 31.9 Hz."""
    capture = shared / CAPTURE
    if not capture.is_file():
        pytest.skip(f"capture not found at {capture}")
    demo = (ROOT / "cues" / "demo.yaml").read_text()
    head = demo.split("# A programmed cue list")[0].replace("venue: ../venues/demo", f"venue: {ROOT / 'venues' / 'demo'}")
    show = tmp_path / "capture.yaml"
    show.write_text(head.replace("universe: 1,", "universe: 2,") + f"timeline: {capture}\n")
    return show


def test_a_recording_slower_than_the_frames_is_not_a_move_every_few_frames(tmp_path, shared):
    """The capture at 31.9 Hz sampled at 30 fps repeats a packet now and then (frames 27 and 28
    hold the same DMX): each repeat, and each intensity-only frame of a strobe, ended the move,
    so spot1's one pan from 0.33 s, as the ramp moved it, was 51 problems in 13.5 s."""
    from showrender.checks.show_input import load_for_check

    _, _, states, _, config = load_for_check(_capture_show(tmp_path, shared), allow_outside=True)
    found = [p for p in live_moves(states, config.live_moves, recorded=True) if p.fixture == "spot1"]
    first = found[0]
    assert first.start_s == pytest.approx(10 / 30) and first.end_s > 2.0  # before: 0.333-0.933 s
    assert len(found) < 30  # before: 51
    # moves still end where the fixture goes dark without a strobe (its shutter closed)
    assert all(b.start_s > a.end_s for a, b in zip(found, found[1:]))


def _states(frames):
    b = StatesBuilder(30, [FixtureInfo("s", "L1", 1.0)])
    for direction, level in frames:
        b.add({"s": LightState(intensity=level, direction=direction)} if level > 0 else {})
    return b.build()


def test_a_pause_under_a_second_joins_and_a_move_in_black_does_not():
    pan = [((np.sin(a), 0.0, -np.cos(a)), 1.0) for a in np.radians(np.arange(0, 20, 2.0))]
    hold = [pan[-1]] * 10
    more = [((np.sin(a), 0.0, -np.cos(a)), 1.0) for a in np.radians(np.arange(20, 40, 2.0))]
    move, = live_moves(_states(pan + hold + more), LiveMovesConfig())
    assert move.measured == pytest.approx(38.0, abs=1e-6)  # the lit changes only
    black = [(pan[-1][0], 0.0)] * 3 + [(more[0][0], 0.0)]  # dark, and moved in the dark
    two = live_moves(_states(pan + black + more), LiveMovesConfig())
    assert [round(p.measured, 3) for p in two] == [18.0, 18.0]
    long = live_moves(_states(pan + [pan[-1]] * 40 + more), LiveMovesConfig())
    assert len(long) == 2  # a hold of over a second: two moves


def test_an_8_bit_rgb_fade_is_no_colour_move_and_a_crossfade_is():
    """An RGB fixture without a dimmer fading up to (163, 163, 162) in DMX steps: its hue
    (the colour over its brightest emitter) wobbles by a step of the dimmest, (13, 13, 12) at
    5 %: 'colour changes by 0.07'. A crossfade from white to red is still a move."""
    def rgb(dmx):
        level = max(dmx) / 255
        return {"s": LightState(intensity=1.0, color=tuple(v / 255 for v in dmx))} if level else {}

    b = StatesBuilder(30, [FixtureInfo("s", "L1", 1.0)])
    for k in range(53):
        dmx = tuple(int(k / 52 * v + 0.5) for v in (163, 163, 162))
        b.add(rgb(dmx), {"s": max(dmx) / 255})
    assert not live_moves(b.build(), LiveMovesConfig())
    b = StatesBuilder(30, [FixtureInfo("s", "L1", 1.0)])
    for k in range(16):
        b.add(rgb((255, int(255 * (1 - k / 15) + 0.5), int(255 * (1 - k / 15) + 0.5))), {"s": 1.0})
    move, = live_moves(b.build(), LiveMovesConfig())
    assert move.measured == pytest.approx(1.0, abs=0.01)


def test_the_led_fades_of_a_real_qlc_workspace_are_not_colour_moves(tmp_path, shared):
    """Lighting.qxw against the shared QLC+ library: its four Showtec LED Par 56 (RGB, no
    dimmer) fade up from black in cues 1-3, each reported as 'moves live (colour changes by
    0.04-0.06)'; cue 4 crossfades them from white to red, a colour move the check must keep."""
    from click.testing import CliRunner

    from showrender.cli.main import cli

    ws = shared / "qlcplus-workspaces" / "Lighting.qxw"
    if not ws.is_file():
        pytest.skip(f"QLC+ workspace not found at {ws}")
    show = tmp_path / "cues" / "lighting.yaml"
    r = CliRunner().invoke(cli, ["show", "import-qxw", str(ws), "-o", str(show), "--venue", str(ROOT / "venues" / "demo"),
                                 "--fixtures", str(shared / "libraries" / "qlcplus")])
    assert r.exit_code == 0, r.output
    from showrender.checks.show_input import load_for_check

    _, _, states, _, config = load_for_check(show, allow_outside=True)
    moves = live_moves(states, config.live_moves)
    assert not [p for p in moves if p.cue in ("1", "2", "3")], [p.message for p in moves if p.cue in ("1", "2", "3")]
    assert len([p for p in moves if p.cue == "4" and "colour changes by 0.9" in p.message]) == 4
