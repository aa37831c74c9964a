"""Every command on a bad input: exit 2, one line on stderr, no traceback (issue 12).

Run as a real process where C libraries could write to file descriptor 2
themselves (libpng), through CliRunner elsewhere (quicker)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import click
import numpy as np
import pytest
from click.testing import CliRunner

from hostile import BIG_INT, billion_laughs, deep_json
from showfiles import make_project
from showrender.cli.main import LazyGroup, cli
from showrender.errors import ShowrenderError, cause, one_line

ROOT = Path(__file__).resolve().parents[2]
CUE = "  - {cue: 1, fade: 1, hold: 1, levels: {dim1: {intensity: 1}}}\n"


def _one_line_error(r, code: int = 2) -> str:
    err = r.stderr
    assert r.exit_code == code, (r.exit_code, r.output, r.exception)
    assert "Traceback" not in r.output and err.count("\n") == 1 and err.startswith("error: "), err
    return err


@pytest.fixture
def project(tmp_path) -> Path:
    return make_project(tmp_path, CUE)


def _edit(show: Path, old: str, new: str) -> Path:
    text = show.read_text()
    assert old in text
    show.write_text(text.replace(old, new, 1))
    return show


def _cases(tmp: Path, show: Path) -> list[tuple[str, list[str], str]]:
    venue = show.parent.parent / "venues" / "floor"
    bad_look = tmp / "look.json"
    bad_look.write_text('{"lights": {"L1": {"intensity": ' + BIG_INT + "}}}")
    deep = tmp / "deep.json"
    deep.write_text('{"availableChannels": ' + deep_json(30_000) + "}")
    junk = tmp / "junk.showrec"
    junk.write_bytes(b"\x00garbage" * 10)
    laughs = tmp / "laughs" / "show.yaml"
    laughs.parent.mkdir()
    laughs.write_text(show.read_text() + "notes:\n" + "".join(f"  {l}\n" for l in billion_laughs().splitlines()))
    long_path = "x" * 300 + ".yaml"
    return [
        ("look with a 5000-digit integer", ["still", str(venue), str(bad_look), "-o", str(tmp / "o.exr")], "max_int_digits"),
        ("--fog-steps -5", ["still", str(venue), str(bad_look), "-o", str(tmp / "o.exr"), "--fog-steps", "-5"],
         "--fog-steps"),
        ("--exposure-ev nan", ["still", str(venue), str(venue / "looks" / "x.json"), "-o", "o.exr", "--exposure-ev",
                               "nan"], "exposure"),
        ("--scale 0", ["render", str(show), "--scale", "0"], "--scale"),
        ("--scale nan", ["render", str(show), "--scale", "nan"], "--scale"),
        ("--fog-steps -5 (render)", ["render", str(show), "--fog-steps", "-5"], "--fog-steps"),
        ("billion laughs", ["check", str(laughs)], "max_yaml_nodes"),
        ("billion laughs (show check)", ["show", "check", str(laughs)], "max_yaml_nodes"),
        ("billion laughs (show cues)", ["show", "cues", str(laughs)], "max_yaml_nodes"),
        ("--rate 0", ["show", "play", str(show), "-o", str(tmp / "o.showrec"), "--rate", "0"], "--rate"),
        ("deep OFL", ["fixtures", "show", str(deep)], "max_depth"),
        ("junk timeline", ["timeline", "info", str(junk)], ""),
        ("path too long", ["show", "check", long_path], "bytes long"),
        ("path with NUL", ["show", "check", "a\0b.yaml"], "NUL"),
        ("no such show", ["patch", "check", str(tmp / "nope.yaml")], "no such"),
        ("missing argument", ["render"], "Missing argument"),
        ("unknown option", ["check", str(show), "--nope"], "No such option"),
    ]


def _failures(cases) -> list[str]:
    """Each case (label, args, text) whose command does not fail with one line holding text."""
    failures = []
    for label, args, found in cases:
        r = CliRunner().invoke(cli, args)
        try:
            err = _one_line_error(r)
            assert found in err, err
        except AssertionError as e:
            failures.append(f"{label}: {e}")
    return failures


def test_each_command_on_a_bad_input(tmp_path, project):
    failures = _failures(_cases(tmp_path, project))
    assert not failures, "\n".join(failures)


def _other_cases(tmp: Path, show: Path) -> list[tuple[str, list[str], str]]:
    """The commands the first table leaves out: bake, venue *, timeline import/export/plot,
    record, show import-qxw and formats, each on an input a stranger could hand it."""
    import json

    venue = show.parent.parent / "venues" / "floor"
    big = tmp / "big-venue"
    shutil.copytree(venue, big)
    doc = (big / "venue.json").read_text()
    (big / "venue.json").write_text(doc.replace(f'"width": {json.loads(doc)["camera"]["width"]}',
                                                '"width": ' + BIG_INT, 1))
    bake = tmp / "bake.yaml"
    bake.write_text("showrender-bake: 1\n" + billion_laughs())
    mapping = tmp / "import"
    mapping.mkdir()
    (mapping / "import.yaml").write_text(billion_laughs())
    junk = tmp / "junk.showrec"
    junk.write_bytes(b"\x00garbage" * 10)
    csv = tmp / "big.csv"
    csv.write_text("time_s,universe,channel,value\n0,4294967297,1,255\n")
    qxw = tmp / "w.qxw"
    qxw.write_bytes(b'<?xml version="1.0" encoding="x-nonsense"?><Workspace/>')
    return [
        ("bake: billion laughs", ["bake", str(bake)], "max_yaml_nodes"),
        ("bake: no such file", ["bake", str(tmp / "nope.yaml")], "no such bake file"),
        ("venue info: 5000-digit width", ["venue", "info", str(big)], "max_int_digits"),
        ("venue info: no venue", ["venue", "info", str(tmp / "nowhere")], "no such venue"),
        ("venue import: billion laughs", ["venue", "import", str(mapping)], "max_yaml_nodes"),
        ("timeline import: universe 2**32+1", ["timeline", "import", str(csv), "-o", str(tmp / "o.showrec")],
         "expected a universe number"),
        ("timeline import: junk", ["timeline", "import", str(junk), "-o", str(tmp / "o2.showrec")], "not a timeline"),
        ("timeline export: junk", ["timeline", "export", str(junk), "-o", str(tmp / "o.csv")], "not a timeline"),
        ("timeline plot: junk", ["timeline", "plot", str(junk), "-o", str(tmp / "o.png")], "not a timeline"),
        ("timeline plot: bad --channels", ["timeline", "plot", str(csv), "--channels", "x/y", "-o", str(tmp / "p.png")],
         "channels"),
        ("record: missing folder", ["record", "--artnet", "--duration", "0.1", "-o", str(tmp / "none" / "r.showrec")],
         "does not exist"),
        ("record: sACN universe 64000", ["record", "--sacn", "--universe", "64000", "--duration", "0.1",
                                         "-o", str(tmp / "r.showrec")], "1..63999"),
        ("show import-qxw: unknown encoding", ["show", "import-qxw", str(qxw), "-o", str(tmp / "s.yaml"),
                                               "--venue", str(venue)], "unknown encoding"),
        ("formats: unknown option", ["formats", "--nope"], "No such option"),
    ]


def test_the_other_commands_on_a_bad_input(tmp_path, project):
    failures = _failures(_other_cases(tmp_path, project))
    assert not failures, "\n".join(failures)
    assert not (tmp_path / "o.showrec").exists() and not (tmp_path / "r.showrec").exists()  # nothing half-written
    # venue check reports a venue.json it cannot read as the venue's problem (exit 1, its own
    # contract, tests/cli/test_cmd_venue.py): one line for it, one for the count, no traceback
    r = CliRunner().invoke(cli, ["venue", "check", str(tmp_path / "big-venue")])
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    lines = r.stderr.splitlines()
    assert len(lines) == 2 and lines[0].startswith("problem: ") and "max_int_digits" in lines[0], r.stderr


@pytest.mark.parametrize("edit, found", [
    (("fps: 10", "fps: 240"), None),
    (("address: 40", f"address: {10**23}"), "expected 1..512"),
    (("universe: 1, address: 40", "universe: 0, address: 40"), "expected 1..63999"),
])
def test_show_and_patch_check_agree(project, edit, found):
    if found is None:  # fps 240 and a hold of 1e9 s: schema-valid, refused by its length
        _edit(project, "hold: 1,", "hold: 1000000000,")
        found = "max_show_seconds"
    _edit(project, *edit)
    for command in (["show", "check"], ["check"]) + ((["patch", "check"],) if "max" not in found else ()):
        err = _one_line_error(CliRunner().invoke(cli, [*command, str(project)]))
        assert found in err, (command, err)


def test_one_line_joins_lines_and_shows_control_characters():
    assert one_line("a\nb\x00c\r\n  d\te\x1b[31m") == "a | b\\x00c | d e\\x1b[31m"
    assert len(one_line("x" * 5000)) == 1000


def test_a_librarys_exception_as_a_short_cause():
    """The one helper both the CLI's error line and the capture reader's causes use."""
    assert cause(ValueError("bad\nthing\x00here")) == "bad | thing\\x00here"
    assert cause(ValueError()) == "ValueError"
    assert len(cause(ValueError("y" * 900))) == 200


def test_a_multi_line_error_is_printed_as_one_line():
    class Group(LazyGroup):
        def get_command(self, ctx, name):
            return click.Group.get_command(self, ctx, name)

    @click.group(cls=Group)
    def group():
        pass

    @group.command()
    def boom():
        raise ShowrenderError("first\nsecond\x00third")

    @group.command()
    def gone():
        open("/nonexistent-folder/x", "rb")

    err = _one_line_error(CliRunner().invoke(group, ["boom"]))
    assert err == "error: first | second\\x00third\n"
    assert "No such file or directory" in _one_line_error(CliRunner().invoke(group, ["gone"]))


def test_libpng_errors_stay_off_stderr(tmp_path):
    """A real process: libpng writes "libpng error: ..." to fd 2 itself, past Python."""
    from synthetic import make_floor_venue

    venue = make_floor_venue(tmp_path / "v")
    from showrender.formats.display_image import write_png

    gobo = write_png(tmp_path / "g.png", np.zeros((8, 8, 3), np.uint8))
    data = bytearray(gobo.read_bytes())
    data[data.find(b"IDAT") + 6] ^= 0xFF
    gobo.write_bytes(data)
    look = tmp_path / "look.json"
    look.write_text('{"lights": {"L1": {"intensity": 1, "field_angle_deg": 30, "gobo": "g.png"}}}')
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-c", "from showrender.cli.main import cli; cli()", "still", str(venue),
                        str(look), "-o", str(tmp_path / "o.exr")], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "libpng error" not in r.stderr, r.stderr
    assert "g.png" in r.stderr
