"""``showrender still`` through click's CliRunner."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from showrender.cli.main import cli
from showrender.formats.exr import read_exr, read_exr_header


@pytest.fixture
def look_file(tmp_path):
    path = tmp_path / "look.json"
    path.write_text(json.dumps({"name": "centre", "fog": {"density": 0.05},
                                "lights": {"L1": {"aim": [0, 0, 0], "field_angle_deg": 30, "softness": 0.2}}}))
    return path


def test_still_writes_exr_with_header_and_png(floor_venue, look_file, tmp_path):
    out, png = tmp_path / "o.exr", tmp_path / "o.png"
    result = CliRunner().invoke(cli, ["still", str(floor_venue), str(look_file), "-o", str(out), "--png", str(png)])
    assert result.exit_code == 0, result.output
    assert "wrote" in result.output and "centre" in result.output
    img, channels = read_exr(out)
    assert channels == ["R", "G", "B"] and img.shape == (64, 96, 3) and img.max() > 0
    header = read_exr_header(out)
    assert header["showrender:look"] == "centre"
    assert json.loads(header["showrender:look_json"])["lights"]["L1"]["field_angle_deg"] == 30
    assert header["compression"].name == "ZIP_COMPRESSION"
    assert header["showrender:fog_steps"] == 8
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(out))
    assert str(inp.spec().format) == "half"
    inp.close()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_exr_holds_the_rendered_values(floor_venue, look_file, tmp_path):
    import showrender

    out = tmp_path / "f.exr"
    assert CliRunner().invoke(cli, ["still", str(floor_venue), str(look_file), "-o", str(out), "--float"]).exit_code == 0
    expected = showrender.render_look(floor_venue, look_file)
    np.testing.assert_array_equal(read_exr(out)[0], expected)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--device", "cuda:7"], "device 'cuda:7' asked for"),
        (["--device", "tpu"], "unknown device 'tpu'"),
        (["--fog-steps", "1000"], "'--fog-steps': 1000 is not in the range 0<=x<=256"),
        (["--exposure-ev", "bright", "--png", "p.png"], "--exposure-ev: expected a number or 'auto'"),
    ],
)
def test_user_mistakes_are_one_line_with_exit_2(floor_venue, look_file, tmp_path, args, message):
    result = CliRunner().invoke(cli, ["still", str(floor_venue), str(look_file), "-o", str(tmp_path / "o.exr"), *args])
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_missing_venue_and_bad_look(floor_venue, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"lights": {"L1": {"softness": 2}}}')
    runner = CliRunner()
    result = runner.invoke(cli, ["still", str(tmp_path / "none"), str(bad), "-o", str(tmp_path / "o.exr")])
    assert result.exit_code == 2 and "no such venue" in result.output
    result = runner.invoke(cli, ["still", str(floor_venue), str(bad), "-o", str(tmp_path / "o.exr")])
    assert result.exit_code == 2 and "lights.L1.softness: expected <= 1, found 2" in result.output


def test_unwritable_output_keeps_the_old_file(floor_venue, look_file, tmp_path):
    out = tmp_path / "o.exr"
    out.write_bytes(b"previous render")
    blocker = tmp_path / "blocker"
    blocker.write_text("a file, not a folder")
    result = CliRunner().invoke(cli, ["still", str(floor_venue), str(look_file), "-o", str(blocker / "o.exr")])
    assert result.exit_code == 2 and "cannot write EXR" in result.output
    assert out.read_bytes() == b"previous render"


def test_help_reads_well():
    runner = CliRunner()
    top = runner.invoke(cli, ["--help"])
    assert top.exit_code == 0 and "still" in top.output and "formats" in top.output
    still = runner.invoke(cli, ["still", "--help"])
    assert still.exit_code == 0 and "--fog-steps" in still.output and "Example" in still.output


def test_formats_lists_every_registry():
    result = CliRunner().invoke(cli, ["formats"])
    assert result.exit_code == 0
    for kind in ("venue:", "look:", "image:"):
        assert kind in result.output
