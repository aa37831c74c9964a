"""Wheel slots without an image: an open slot is an open beam, an imageless gobo renders open with a warning."""

from __future__ import annotations

import shutil

from showfiles import make_project
from showrender.formats.show_yaml import read_show
from showrender.pipeline.show_render import RenderOptions, prepare, render_show


def _show(tmp_path, shared, gobo):
    header = "showrender: 1\nname: test\nvenue: ../venues/floor\nfps: 10\n"
    show_file = make_project(tmp_path / "p", "", header=header)
    profile = tmp_path / "p" / "fixtures" / "american-dj" / "inno-pocket-spot.json"  # 'Gobo 1'.. without images
    profile.parent.mkdir(parents=True)
    shutil.copy(shared / "libraries/ofl/fixtures/american-dj/inno-pocket-spot.json", profile)
    text = (header + f"patch:\n  - {{fixture: pocket, profile: {profile}, universe: 1, address: 1, light: L1}}\n"
            f"cues:\n  - {{cue: 1, fade: 0, hold: 1, levels: {{pocket: {{intensity: 1, gobo: {gobo!r}}}}}}}\n")
    show_file.write_text(text)
    return read_show(show_file)


def test_an_imageless_gobo_slot_renders_open_with_one_warning_saying_how_to_give_it_one(tmp_path, shared):
    show = _show(tmp_path, shared, "Gobo 3")
    prep = prepare(show, RenderOptions(progress=False))
    notes = [w for w in prep.warnings if w.startswith("pocket: gobo slot")]
    assert len(notes) == 1 and "'Gobo 3'" in notes[0] and "venue.json" in notes[0] and '"gobos"' in notes[0]
    beam = prep.rig.beam("pocket", prep.rig.fixture_slots(prep.state_at(0.5), show.patch[0]))
    assert beam.gobos and beam.gobos[0].name == "Gobo 3" and beam.gobos[0].image is None
    look = prep.rig.look(prep.state_at(0.5), 0.5)
    assert look.lights["L1"].gobo is None and look.lights["L1"].intensity > 0
    # the whole render goes through (it stopped on "unknown gobo 'Gobo 3'")
    summary = render_show(show, RenderOptions(out=tmp_path / "out", progress=False, video=False), echo=lambda s: None)
    assert summary.stills >= 1
