from __future__ import annotations

import json

from click.testing import CliRunner

from showrender.cli.main import cli


def test_fixtures_list_names_the_builtins():
    r = CliRunner().invoke(cli, ["fixtures", "list"])
    assert r.exit_code == 0
    assert "vari-lite/vl2500-spot" in r.output and "generic/moving-wash" in r.output


def test_fixtures_show_json_has_offsets_and_attributes():
    r = CliRunner().invoke(cli, ["fixtures", "show", "vari-lite/vl2500-spot", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["name"] == "VL2500 Spot" and doc["manufacturer"] == "Vari-Lite"
    mode = doc["modes"][0]
    assert mode["footprint"] == 22 == len(mode["channels"])
    assert mode["channels"][0] == {"offset": 1, "name": "Intensity", "attribute": "Intensity"}
    assert mode["channels"][2]["attribute"] == "Pan (fine)"


def test_fixtures_show_a_file_and_a_mode(shared):
    path = shared / "ofl/fixtures/martin/mac-viper-performance.json"
    r = CliRunner().invoke(cli, ["fixtures", "show", str(path), "--mode", "Basic 16-bit", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert [m["footprint"] for m in doc["modes"]] == [32]
    switched = [c for c in doc["modes"][0]["channels"] if c["attribute"].startswith("switched by")]
    assert switched
    r = CliRunner().invoke(cli, ["fixtures", "show", str(path), "--mode", "nope"])
    assert r.exit_code == 2 and "unknown mode 'nope'" in r.output and "Basic 16-bit" in r.output


def test_fixtures_show_text_and_errors(tmp_path):
    r = CliRunner().invoke(cli, ["fixtures", "show", "vari-lite/vl2500-wash"])
    assert r.exit_code == 0 and "mode 'Normal' (also 'standard'): 15 DMX address(es)" in r.output
    bad = tmp_path / "x.json"
    bad.write_text("{")
    r = CliRunner().invoke(cli, ["fixtures", "show", str(bad)])
    assert r.exit_code == 2 and r.output.count("\n") == 1 and "invalid JSON" in r.output


def test_list_and_show_name_every_name_a_mode_answers_to():
    """The demo patches `mode: standard`: both listings show that short name beside `Standard`."""
    from click.testing import CliRunner

    from showrender.cli.main import cli

    listing = CliRunner().invoke(cli, ["fixtures", "list"])
    assert listing.exit_code == 0, listing.output
    spot = next(line for line in listing.output.splitlines() if line.startswith("generic/moving-spot"))
    assert "Standard [standard] (19)" in spot
    shown = CliRunner().invoke(cli, ["fixtures", "show", "generic/moving-spot", "--mode", "standard"])
    assert shown.exit_code == 0, shown.output
    assert "mode 'Standard' (also 'standard'): 19 DMX address(es)" in shown.output
    as_json = CliRunner().invoke(cli, ["fixtures", "show", "generic/moving-spot", "--json"])
    assert '"short_name": "standard"' in as_json.output
