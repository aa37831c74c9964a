"""Every malformed venue field gets a one-line error naming file and field."""

from __future__ import annotations

import json

import numpy as np
import pytest

import showrender
from showrender.errors import FormatError
from showrender.formats.exr import read_exr, write_exr


def _edit(root, change):
    doc = json.loads((root / "venue.json").read_text())
    change(doc)
    (root / "venue.json").write_text(json.dumps(doc))
    return root


def _error(root) -> str:
    with pytest.raises(FormatError) as err:
        showrender.load_venue(root)
    message = str(err.value)
    assert "\n" not in message
    assert "venue.json" in message or root.name in message
    return message


def test_a_good_venue_loads(floor_venue):
    venue = showrender.load_venue(floor_venue)
    assert venue.light_ids == ["L1", "L2"]
    assert venue.passes.shape == (2, 64, 96, 3)
    assert venue.passes.dtype.is_floating_point
    assert venue.spec.marks[0].height == 1.7


@pytest.mark.parametrize(
    "change, expected",
    [
        (lambda d: d.update(format="showrender-venue/2"), "format: unknown venue format version 'showrender-venue/2'"),
        (lambda d: d.update(format="blender"), "format: expected 'showrender-venue/1'"),
        (lambda d: d.update(up="y"), "up: only a Z-up world is supported"),
        (lambda d: d.update(units="ft"), "units: only metres are supported"),
        (lambda d: d.pop("camera"), "camera: missing required field"),
        (lambda d: d["camera"].update(fov_deg=0), "camera.fov_deg: expected > 0"),
        (lambda d: d["camera"].update(width=12.5), "camera.width: expected a whole number"),
        (lambda d: d["camera"].update(look_at=d["camera"]["position"]), "camera.look_at: look_at equals position"),
        (lambda d: d["camera"].update(up=[0, 1, -2 / 3]), "camera.up: up is parallel"),
        (lambda d: d["lights"][0].update(pass_intensity=0), "lights[0].pass_intensity: expected > 0"),
        (lambda d: d["lights"][1].update(id="L1"), "lights[1].id: duplicate light id 'L1'"),
        (lambda d: d["lights"][0].update(position=[0, 0]), "lights[0].position: expected [x, y, z]"),
        (lambda d: d["lights"][0].update(position=[0, "a", 1]), "lights[0].position[1]: expected a number"),
        (lambda d: d["lights"][0].update({"pass": "../../etc/passwd"}), "lights[0].pass: path '../../etc/passwd' escapes"),
        (lambda d: d["lights"][0].update({"pass": "/tmp/x.exr"}), "lights[0].pass: expected a path relative"),
        (lambda d: d["lights"][0].update(beam=3), "lights[0].beam: unknown field"),
        (lambda d: d["lights"].clear(), "lights: expected a non-empty list"),
        (lambda d: d["marks"][0].update(radius=-1), "marks[0].radius: expected > 0"),
        (lambda d: d.update(position_pass="../p.exr"), "position_pass: path '../p.exr' escapes"),
        (lambda d: d.update(gobos={"a": "../../g.png"}), "gobos.a: path '../../g.png' escapes"),
    ],
)
def test_bad_fields_are_named(floor_venue, change, expected):
    assert expected in _error(_edit(floor_venue, change))


def test_missing_pass_file(floor_venue):
    (floor_venue / "lights" / "L2.exr").unlink()
    assert "lights[1].pass: missing pass file L2.exr for light 'L2'" in _error(floor_venue)


def test_wrong_resolution(floor_venue):
    _edit(floor_venue, lambda d: d["camera"].update(width=100))
    assert "position_pass: position.exr is 96x64, expected 100x64" in _error(floor_venue)


def test_mismatched_pass_sizes(floor_venue):
    write_exr(floor_venue / "lights" / "L2.exr", np.ones((32, 48, 3), np.float32))
    assert "lights[1].pass: L2.exr is 48x32, expected 96x64" in _error(floor_venue)


def test_nan_positions(floor_venue):
    pos, _ = read_exr(floor_venue / "position.exr")
    pos[10, 20, 1] = np.nan
    write_exr(floor_venue / "position.exr", pos, half=False, channels="RGBA")
    assert "position_pass: position.exr has 1 hit pixels with NaN or infinite positions (first at x=20, y=10)" \
        in _error(floor_venue)


def test_position_pass_without_hit_mask(floor_venue):
    pos, _ = read_exr(floor_venue / "position.exr")
    write_exr(floor_venue / "position.exr", pos[:, :, :3], half=False)
    assert "expected RGBA (A = hit mask)" in _error(floor_venue)


def test_nan_in_a_pass(floor_venue):
    img, _ = read_exr(floor_venue / "lights" / "L1.exr")
    img[0, 0, 0] = np.inf
    write_exr(floor_venue / "lights" / "L1.exr", img, half=False)
    assert "lights[0].pass: L1.exr contains NaN or infinite pixels" in _error(floor_venue)


def test_not_json(floor_venue):
    (floor_venue / "venue.json").write_text('{"format": "showrender-venue/1",')
    assert "invalid JSON at line 1" in _error(floor_venue)


def test_nan_in_json_is_refused(floor_venue):
    _edit(floor_venue, lambda d: d["lights"][0].update(position=[float("nan"), 0, 5]))  # json writes NaN
    assert "lights[0].position[0]: expected a finite number, found nan" in _error(floor_venue)


def test_corrupt_exr(floor_venue):
    (floor_venue / "lights" / "L1.exr").write_bytes(b"not an exr at all")
    message = _error(floor_venue)
    assert "L1.exr" in message and "cannot read" in message


def test_no_venue_folder(tmp_path):
    with pytest.raises(FormatError, match="no such venue"):
        showrender.load_venue(tmp_path / "nowhere")


def test_light_notes_come_from_the_one_reader(floor_venue):
    """``venue info`` prints a light's notes from the VenueSpec, not from a second read of the file."""
    from showrender.formats.venue_json import read_venue_json

    _edit(floor_venue, lambda d: d["lights"][0].update(notes="FOH truss, left"))
    spec = read_venue_json(floor_venue)
    assert [light.notes for light in spec.lights] == ["FOH truss, left", None]
