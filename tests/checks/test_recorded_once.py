"""``check`` on a recorded show decodes the recording once (issue 12).

The hold split, the per-frame states and the DMX faults used to read the
``.showrec`` three times (each its own pass, 31 % of the check's time on
a 20-minute recording). Now one pass feeds all three; the results are
exactly those of the three passes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from showrender.checks import run_checks
from showrender.checks.dmx import dmx_faults
from showrender.checks.show_input import checks_config, load_for_check, show_states
from showrender.formats.show_yaml import read_show
from showrender.formats.showrec import ShowrecReader
from showrender.pipeline.playback import open_timeline
from showrender.pipeline.show_render import RenderOptions, prepare

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
from bench_check import record_project, write_project  # noqa: E402


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    show = record_project(write_project(tmp_path_factory.mktemp("rec"), 3, 30, 64, 36))
    # a gap limit under the 44 Hz frame period: DMX-fault problems to compare
    show.write_text(show.read_text().replace("checks:\n", "checks:\n  dmx: {max_gap_s: 0.02}\n"))
    return show


def test_one_decode_of_the_recording(recorded, monkeypatch):
    calls = []
    real = ShowrecReader.read_block
    monkeypatch.setattr(ShowrecReader, "read_block", lambda self, info: calls.append(info.offset) or real(self, info))
    show, prep, states, timeline, config = load_for_check(recorded)
    run_checks(prep.venue, states, config, timeline=timeline, patch=show.patch, models=prep.rig.models, images=False)
    with ShowrecReader(recorded.parent / "show.showrec") as reader:
        blocks = len(reader.blocks)
    assert blocks >= 5
    # every block once, and the first and last few again to find the recording's ends
    assert len(calls) <= blocks + 4, (len(calls), blocks)


def test_the_one_pass_gives_what_the_three_passes_gave(recorded):
    show, prep, states, timeline, config = load_for_check(recorded)
    old_show = read_show(recorded)
    old_prep = prepare(old_show, RenderOptions(progress=False))  # the split's own pass
    old_states, old_timeline = show_states(old_prep)  # the states' pass, and the file for the faults
    assert prep.segments == old_prep.segments and len(prep.segments) > 3
    assert np.array_equal(states.index, old_states.index) and states.cues == old_states.cues
    assert prep.warnings == old_prep.warnings
    dmx = checks_config(old_show).dmx
    spans = states.cues

    def cue_at(t):
        f = int(t * states.fps)
        return next((s.cue for s in spans if s.start <= f < s.stop), None)

    old = dmx_faults(old_timeline, list(old_show.patch), old_prep.rig.models, dmx, cue_at, states.duration_s)
    new = dmx_faults(timeline, list(show.patch), prep.rig.models, dmx, cue_at, states.duration_s)
    assert new and [p.to_json() for p in new] == [p.to_json() for p in old]
    assert isinstance(open_timeline(old_show.timeline), ShowrecReader)
