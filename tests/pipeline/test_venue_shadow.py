"""Loading and validating the fixture positions' distance maps (FORMATS.md ``lights[].shadow``).

Each bad map is refused with one line naming venue.json, the field and what was
found; ``venue check`` reports the same problems without stopping, and ``venue
info`` / ``venue check`` say which lights have a map.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from click.testing import CliRunner

import showrender
from showrender.cli.main import cli
from showrender.errors import FormatError
from showrender.formats.exr import write_exr
from showrender.pipeline.venue_check import check_venue
from synthetic import make_floor_venue


def _venue(tmp_path, write=None, field="lights/L2_shadow.exr"):
    """A floor venue whose second light (lights[1]) names a distance map written by ``write(path)``."""
    root = make_floor_venue(tmp_path / "v")
    doc = json.loads((root / "venue.json").read_text())
    doc["lights"][1]["shadow"] = field
    (root / "venue.json").write_text(json.dumps(doc))
    if write is not None:
        write(root / field)
    return root


def _good(path):
    write_exr(path, np.full((16, 32, 1), 7.5, np.float32), channels="Z", half=False)


BAD = {
    "missing": (None, "missing distance map file L2_shadow.exr"),
    "three channels": (lambda p: write_exr(p, np.ones((16, 32, 3), np.float32), half=False),
                       "has channels R,G,B; expected one channel named Z"),
    "channel not Z": (lambda p: write_exr(p, np.ones((16, 32, 1), np.float32), channels="Y", half=False),
                      "has channels Y; expected one channel named Z"),
    "not 2:1": (lambda p: write_exr(p, np.ones((16, 30, 1), np.float32), channels="Z", half=False),
                "is 30x16; expected width = 2 x height"),
    "NaN": (lambda p: write_exr(p, np.where(np.arange(32) == 5, np.nan, 1.0)[None, :, None].repeat(16, 0)
                                .astype(np.float32), channels="Z", half=False),
            "has 16 NaN distances (first at x=5, y=0)"),
    "negative": (lambda p: write_exr(p, np.full((16, 32, 1), -0.5, np.float32), channels="Z", half=True),
                 "has 512 negative distances (first -0.5 m at x=0, y=0)"),
    "not an image": (lambda p: (p.parent.mkdir(parents=True, exist_ok=True), p.write_bytes(b"not an exr")),
                     "L2_shadow.exr: cannot read image"),
}


@pytest.mark.parametrize("case", list(BAD), ids=list(BAD))
def test_a_bad_map_is_refused_in_one_line_naming_the_file_and_field(tmp_path, case):
    write, expected = BAD[case]
    root = _venue(tmp_path, write)
    with pytest.raises(FormatError) as err:
        showrender.load_venue(root)
    message = str(err.value)
    assert message.startswith(f"{root.resolve() / 'venue.json'}: lights[1].shadow: "), message
    assert expected in message and "\n" not in message
    # venue check finds the same problem and goes on
    report = check_venue(root)
    assert [f.where for f in report.problems] == ["lights[1].shadow (L2)"]
    assert expected in report.problems[0].message


def test_the_cli_prints_the_one_line_and_exits_2(tmp_path):
    root = _venue(tmp_path, BAD["negative"][0])
    (tmp_path / "look.json").write_text(json.dumps({"lights": {"L1": {}}}))
    result = CliRunner().invoke(cli, ["still", str(root), str(tmp_path / "look.json"),
                                      "-o", str(tmp_path / "out.exr")])
    assert result.exit_code == 2, result.output
    assert "lights[1].shadow" in result.output and "negative distances" in result.output
    assert "Traceback" not in result.output


def test_a_good_map_loads_as_half_floats_with_nothing_hit_as_inf(tmp_path):
    def write(path):
        depth = np.full((16, 32, 1), 7.5, np.float32)
        depth[0] = 1e30  # FORMATS.md: 1e30 or more is nothing hit
        depth[1] = np.inf
        depth[2] = 0.0  # a surface touching the light is a distance, not an error
        write_exr(path, depth, channels="Z", half=False)

    venue = showrender.load_venue(_venue(tmp_path, write))
    assert venue.shadows[0] is None
    depth = venue.shadows[1]
    assert depth.dtype == torch.float16 and depth.shape == (16, 32)
    assert torch.isinf(depth[:2]).all() and (depth[2] == 0).all() and (depth[3:] == 7.5).all()
    scene = venue.scene(torch.device("cpu"), steps=0, seed=0)
    assert scene.shadow_rows.tolist() == [0, 16] and scene.shadow_texels.numel() == 16 * 32
    # a one-light subset (the per-fixture cache's) keeps the map with its light
    only = venue.scene(torch.device("cpu"), steps=0, seed=0, light_index=[1])
    assert only.shadow_rows.tolist() == [16] and only.shadow_offset.tolist() == [0]


def test_info_and_check_say_which_lights_have_a_map(tmp_path):
    root = _venue(tmp_path, _good)
    runner = CliRunner()
    info = runner.invoke(cli, ["venue", "info", str(root)])
    assert info.exit_code == 0, info.output
    lines = info.output.splitlines()
    assert any(line.strip().startswith("L1") and "no distance map" in line for line in lines)
    assert any(line.strip().startswith("L2") and "distance map 32x16" in line for line in lines)
    assert "distance maps (fog shadows in beams): 1 of 2 fixtures" in info.output
    assert "distance maps" in next(line for line in lines if line.startswith("size on disk"))
    check = runner.invoke(cli, ["venue", "check", str(root)])
    assert check.exit_code == 0, check.output
    assert "checked distance maps (fog shadows in beams): 1 of 2 lights: L2 32x16; unshadowed fog: L1" in check.output

