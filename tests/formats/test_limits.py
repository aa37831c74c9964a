"""Bounded JSON/YAML parsing (formats/limits.py) and the readers that use it: every
hostile case of issue 12 gives one FormatError naming the limit, never a traceback,
a hang or gigabytes. Each input is built here, small."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from hostile import BIG_INT, billion_laughs, deep_json, deep_yaml, merge_bomb
from showfiles import make_project
from showrender.errors import FormatError
from showrender.formats import limits
from showrender.formats.look_json import read_look_json
from showrender.formats.ofl_json import read as read_ofl
from showrender.formats.show_yaml import read_show
from showrender.formats.venue_json import read_venue_json
from showrender.profiles import builtin_path

# -- the parsers ----------------------------------------------------------------------


def test_json_depth_counts_brackets_outside_strings():
    assert limits.json_depth('{"a": [[1], "[[[[["], {"b": "\\"[["}]}') == 3
    assert limits.json_depth("[]") == 1 and limits.json_depth('"x"') == 0


def test_deep_json_is_refused_before_parsing():
    with pytest.raises(FormatError, match=r"nested 100000 levels deep: beyond the limit max_depth = 64"):
        limits.parse_json(deep_json(), "x.json")


def test_json_integer_of_5000_digits_is_one_error():
    with pytest.raises(FormatError, match="an integer of 5000 digits: beyond the limit max_int_digits"):
        limits.parse_json('{"a": -' + BIG_INT + "}", "x.json")
    assert limits.parse_json('{"a": 12, "b": 1.5e400}') == {"a": 12, "b": float("inf")}


def test_json_syntax_errors_stay_the_callers_to_word():
    with pytest.raises(json.JSONDecodeError):
        limits.parse_json("{", "x.json")


@pytest.mark.parametrize("text, found", [
    (billion_laughs(), "YAML expanding to"),
    (merge_bomb(), "YAML expanding to"),
    (deep_yaml(), "YAML nested 65 levels deep"),
    ("a: " + BIG_INT + "\n", "an integer of 5000 digits"),
    ("a: 0x" + "f" * 5000 + "\n", "an integer of 5002 digits"),
])
def test_hostile_yaml_is_refused_at_once(text, found):
    started = time.perf_counter()
    with pytest.raises(FormatError, match=found) as err:
        limits.parse_yaml(text, "x.yaml")
    assert time.perf_counter() - started < 5
    assert "SHOWRENDER_" in str(err.value) and "\n" not in str(err.value)


def test_yaml_that_is_fine_keeps_its_aliases_and_long_strings():
    data = limits.parse_yaml("base: &b {x: 1}\nuse: {<<: *b, y: 2}\ntext: '" + BIG_INT + "'\n")
    assert data["use"] == {"x": 1, "y": 2} and data["text"] == BIG_INT


def test_a_yaml_value_its_constructor_cannot_build_is_one_error():
    with pytest.raises(FormatError, match="invalid YAML value"):
        limits.parse_yaml("when: 2026-13-45\n", "x.yaml")


def test_a_limit_is_raised_by_its_environment_variable(monkeypatch):
    with pytest.raises(FormatError):
        limits.parse_yaml(billion_laughs(6), "x.yaml") if limits.limit("max_yaml_nodes") < 1_111_111 else None
    monkeypatch.setenv("SHOWRENDER_MAX_YAML_NODES", "2000000")
    assert len(limits.parse_yaml(billion_laughs(6))["l5"]) == 10
    monkeypatch.setenv("SHOWRENDER_MAX_YAML_NODES", "lots")
    with pytest.raises(FormatError, match="SHOWRENDER_MAX_YAML_NODES: expected a whole number"):
        limits.limit("max_yaml_nodes")


def test_the_size_is_read_before_the_file(tmp_path, monkeypatch):
    p = tmp_path / "big.json"
    p.write_text("[" + "0," * 600 + "0]")
    monkeypatch.setenv("SHOWRENDER_MAX_JSON_BYTES", "1000")
    with pytest.raises(FormatError, match="file of 1203 bytes: beyond the limit max_json_bytes = 1000"):
        limits.load_json_file(p)


# -- the readers ----------------------------------------------------------------------


def test_look_with_a_huge_integer(tmp_path):
    p = tmp_path / "look.json"
    p.write_text('{"lights": {"L1": {"intensity": ' + BIG_INT + "}}}")
    with pytest.raises(FormatError, match="max_int_digits"):
        read_look_json(p)


def test_look_nested_deeply(tmp_path):
    p = tmp_path / "look.json"
    p.write_text('{"lights": ' + deep_json(50_000) + "}")
    with pytest.raises(FormatError, match="max_depth"):
        read_look_json(p)


def test_venue_with_a_huge_integer(floor_venue):
    path = floor_venue / "venue.json" if Path(floor_venue).is_dir() else Path(floor_venue)
    text = path.read_text()
    path.write_text(text.replace('"width": ', '"width": ' + BIG_INT + ", \"_w\": ", 1))
    with pytest.raises(FormatError, match="max_int_digits"):
        read_venue_json(path)


def test_ofl_profile_with_a_huge_integer(tmp_path):
    doc = json.loads(builtin_path("generic/dimmer").read_text())
    text = json.dumps(doc).replace('"name"', '"x": ' + BIG_INT + ', "name"', 1)
    p = tmp_path / "dimmer.json"
    p.write_text(text)
    with pytest.raises(FormatError, match="max_int_digits"):
        read_ofl(p)


def test_ofl_profile_nested_deeply(tmp_path):
    p = tmp_path / "deep.json"
    p.write_text('{"availableChannels": ' + deep_json(20_000) + "}")
    with pytest.raises(FormatError, match="max_depth"):
        read_ofl(p)


@pytest.mark.parametrize("extra, found", [
    ("notes: " + BIG_INT + "\n", "max_int_digits"),
    ("notes: " + deep_yaml()[3:], "max_depth"),
    ("notes:\n" + "".join("  " + line + "\n" for line in billion_laughs().splitlines()), "max_yaml_nodes"),
])
def test_show_files(tmp_path, extra, found):
    show = make_project(tmp_path, "  - {cue: 1, hold: 1, levels: {dim1: {intensity: 1}}}\n", extra=extra)
    with pytest.raises(FormatError, match=found) as err:
        read_show(show)
    assert str(show) in str(err.value)


def test_a_schema_valid_show_of_1e9_seconds_at_240_fps_is_refused(tmp_path):
    show = make_project(tmp_path, "  - {cue: 1, hold: 1000000000, levels: {dim1: {intensity: 1}}}\n", fps=240)
    with pytest.raises(FormatError, match=r"line \d+: cues: a cue list of 1e\+09 s: beyond the limit max_show_seconds"):
        read_show(show)


def test_a_show_of_2_hours_at_240_fps_is_within_the_limits(tmp_path):
    cues = "".join(f"  - {{cue: {i}, fade: 2, hold: 70, levels: {{dim1: {{intensity: {i % 2}}}}}}}\n"
                   for i in range(1, 101))
    show = read_show(make_project(tmp_path, cues, fps=240))
    assert len(show.cues) == 100


@pytest.mark.parametrize("field, value", [("address", 10**23), ("address", 0), ("universe", 0), ("universe", 64000)])
def test_patch_numbers_out_of_range(tmp_path, field, value):
    show = make_project(tmp_path, "  - {cue: 1, hold: 1, levels: {dim1: {intensity: 1}}}\n")
    text = show.read_text().replace(f"dim1, profile: generic/dimmer, universe: 1, address: 40",
                                    f"dim1, profile: generic/dimmer, universe: {value if field == 'universe' else 1}, "
                                    f"address: {value if field == 'address' else 40}")
    show.write_text(text)
    with pytest.raises(FormatError, match=rf"patch\[2\]\.{field}: expected 1\.\.\d+ .*found {value}"):
        read_show(show)


def test_a_show_path_with_a_nul_byte(tmp_path):
    show = make_project(tmp_path, "  - {cue: 1, hold: 1, levels: {dim1: {intensity: 1}}}\n")
    show.write_text(show.read_text().replace("venue: ../venues/floor", 'venue: "../venues/fl\\0oor"'))
    with pytest.raises(FormatError, match=r"line 3: venue: expected a path, found .*NUL byte"):
        read_show(show)
