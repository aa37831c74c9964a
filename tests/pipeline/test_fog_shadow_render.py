"""A venue with a distance map renders the same shaft in a still, a cached show render and a
recorded-DMX render (issue 14).

A floor venue (tests/showfiles.py) whose fixture L1 hangs 5 m above the stage with a
box 1.5 m under it in its distance map; the show lights L1 into fog. Against the same
venue without the map, the shaft is where the fog got darker; each render path must
show it, and the same pixels.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import showrender
from showfiles import make_project
from showrender.formats.exr import read_exr, write_exr
from showrender.formats.show_yaml import read_show
from showrender.formats.showrec import ShowrecWriter
from showrender.formats.venue_json import read_venue_json
from showrender.model.timeline import Frame
from showrender.pipeline.playback import DmxShow, fixture_models
from showrender.pipeline.show_render import RenderOptions, prepare, render_show
from synthetic import box_distance_map

FOG = "fog: {density: 0.15, albedo: 0.9, anisotropy: 0.2}\n"
RENDER = "render: {fog_steps: 8, min_hold_s: 0.3}\n"
CUES = """  - {cue: 1, fade: 0, hold: 1.0, levels: {spot1: {intensity: 1, aim: C}, dim1: {intensity: 0.3}}}
  - {cue: 2, fade: 0, hold: 1.0, levels: {spot1: {intensity: 0}, dim1: {intensity: 0.3}}}
"""
BOX = ([-0.35, -0.2, 3.4], [0.35, 0.2, 3.6])  # under L1 at (0, 0, 5)


def _with_map(project):
    """Give L1 of the project's venue its distance map (the box and the floor)."""
    venue = project / "venues" / "floor"
    doc = json.loads((venue / "venue.json").read_text())
    light = next(entry for entry in doc["lights"] if entry["id"] == "L1")
    depth = box_distance_map(np.array(light["position"]), *BOX, rows=256)
    write_exr(venue / "lights" / "L1_shadow.exr", depth[..., None], channels="Z", half=True)
    light["shadow"] = "lights/L1_shadow.exr"
    (venue / "venue.json").write_text(json.dumps(doc))


def _record(show_file, out):
    """The cue list played at 40 Hz into a .showrec (what the recorder writes)."""
    show = read_show(show_file)
    spec = read_venue_json(show.venue)
    dmx = DmxShow(show, fixture_models(show, {light.id: light.position for light in spec.lights}))
    rate = 40.0
    with ShowrecWriter(out, flush_interval_s=None) as writer:
        for i in range(int(dmx.end_s * rate) + 1):
            for universe, slots in dmx.state_at(i / rate).items():
                writer.add_frame(Frame(int(1_000_000 + i * 1e6 / rate), universe, bytes(slots), source="usb:1"))


def _first_hold(result):
    """The still of the first hold (cue 1's state; a recording's holds are named by the split)."""
    paths = sorted((result.out / "holds").glob("*.exr"), key=lambda p: int(p.stem.rsplit("_f", 1)[1]))
    return read_exr(paths[0])[0][..., :3]


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    root = tmp_path_factory.mktemp("shaft")
    shows = {}
    for name in ("plain", "mapped"):
        shows[name] = make_project(root / name, CUES, extra=RENDER, fog=FOG, width=64, height=48)
    _with_map(root / "mapped")
    recorded = root / "mapped" / "recordings" / "take.showrec"
    recorded.parent.mkdir()
    _record(shows["mapped"], recorded)
    shows["recorded"] = make_project(root / "recorded", "", extra=RENDER + "timeline: ../recordings/take.showrec\n",
                                     fog=FOG, width=64, height=48)
    shutil.rmtree(root / "recorded" / "venues")
    shutil.copytree(root / "mapped" / "venues", root / "recorded" / "venues")
    shutil.copytree(root / "mapped" / "recordings", root / "recorded" / "recordings")
    out = {}
    for name, show in shows.items():
        result = render_show(read_show(show), RenderOptions(out=root / f"out-{name}", progress=False, video=False),
                             echo=lambda s: None)
        out[name] = _first_hold(result)
    # the still: the hold's look, from the show's own rig, by render_look
    prep = prepare(read_show(shows["mapped"]), RenderOptions(out=root / "unused", progress=False, video=False))
    t = 0.5
    look = prep.rig.look(prep.state_at(t), t)
    out["still"] = showrender.render_look(prep.venue, look, fog_steps=8, seed=prep.show.render.seed,
                                         fog_scale=prep.show.render.fog_scale)
    return out


def _shaft(plain, shadowed):
    """Pixels whose fog the box took away (more than 2 % of the brightest pixel's light)."""
    return (plain - shadowed).max(-1) > 0.02 * float(plain.max())


def test_the_cached_show_render_has_the_shaft(renders):
    plain, mapped = renders["plain"], renders["mapped"]
    shaft = _shaft(plain, mapped)
    assert shaft.sum() >= 40, shaft.sum()
    # a shadow only takes light away, and only the box's fog
    assert float((mapped - plain).max()) <= 1e-4 * float(plain.max())
    assert not shaft[:, :8].any() and not shaft[:, -8:].any()


def test_a_still_and_a_recorded_dmx_render_show_the_same_shaft(renders):
    mapped = renders["mapped"]
    for name in ("still", "recorded"):
        other = renders[name]
        assert _shaft(renders["plain"], other).sum() >= 40, name
        assert np.array_equal(_shaft(renders["plain"], other), _shaft(renders["plain"], mapped)), name
        # half-float EXRs of the show render against the still's float32
        np.testing.assert_allclose(other, mapped, rtol=2e-3, atol=1e-4 * float(mapped.max()), err_msg=name)
