from __future__ import annotations

from click.testing import CliRunner

from showrender.cli.main import cli
from synthetic import write_venue_json_only


def _show(tmp_path, patch: str, lights=("L1", "L2", "L3")):
    write_venue_json_only(tmp_path / "venue", lights)  # the passes need not exist to check a patch
    show = tmp_path / "show.yaml"
    show.write_text("showrender: 1\nname: T\nvenue: venue\npatch:\n" + patch)
    return show


def test_a_good_patch(tmp_path):
    show = _show(tmp_path, "  - {fixture: s1, profile: vari-lite/vl2500-spot, mode: standard, universe: 1, address: 1, light: L1}\n"
                           "  - {fixture: w1, profile: vari-lite/vl2500-wash, universe: 1, address: 23, light: L2,"
                           " mounting: standing}\n")
    r = CliRunner().invoke(cli, ["patch", "check", str(show)])
    assert r.exit_code == 0, r.output
    assert "patch ok: 2 fixture(s)" in r.output


def test_every_problem_is_reported(tmp_path):
    show = _show(tmp_path,
                 "  - {fixture: a, profile: vari-lite/vl2500-spot, universe: 1, address: 1, light: L1}\n"
                 "  - {fixture: b, profile: vari-lite/vl2500-spot, universe: 1, address: 20, light: L1}\n"
                 "  - {fixture: c, profile: generic/moving-wash, universe: 2, address: 505, light: L9}\n"
                 "  - {fixture: d, profile: generic/dimmer, mode: 32-bit, universe: 1, address: 100}\n"
                 "  - {fixture: e, profile: generic/nothing, universe: 1, address: 200}\n")
    r = CliRunner().invoke(cli, ["patch", "check", str(show)])
    assert r.exit_code == 1
    out = r.output
    assert "b: address: universe 1 addresses 20..22 overlap fixture 'a' (1..22)" in out
    assert "b: light: venue light 'L1' is already driven by fixture 'a'" in out
    assert "c: address: footprint of 12 from address 505 runs to 516, past 512" in out
    assert "c: light: unknown venue light 'L9'" in out
    assert "d: mode: unknown mode '32-bit'" in out
    assert "e: profile: " in out and "unknown built-in profile 'generic/nothing'" in out


def test_bad_fields_are_one_line_with_the_line_number(tmp_path):
    show = _show(tmp_path, "  - {fixture: a, profile: generic/dimmer, universe: 1, address: x}\n")
    r = CliRunner().invoke(cli, ["patch", "check", str(show)])
    assert r.exit_code == 2
    assert "line 5: patch[0].address: expected an integer, found 'x'" in r.output
    assert r.output.count("\n") == 1
