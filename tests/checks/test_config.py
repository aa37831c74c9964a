"""The checks section: defaults, overrides, and one-line errors naming the field."""

from __future__ import annotations

import pytest

from showrender.checks.config import ChecksConfig, parse_checks
from showrender.errors import FormatError


def test_defaults_and_the_formats_md_example():
    assert parse_checks(None) == ChecksConfig()
    cfg = parse_checks({"marks": [{"mark": "DSC", "min_lux": 300, "cues": [2, 2.5]}],
                        "overexposure": {"max_clipped_fraction": 0.05}, "flash": False})
    assert cfg.marks.requirements[0].cues == ("2", "2.5") and cfg.marks.requirements[0].measure == "both"
    assert cfg.overexposure.max_clipped_fraction == 0.05 and cfg.overexposure.max_face_stops == 3.0
    assert not cfg.flash.enabled and cfg.live_moves.min_level == 0.05


@pytest.mark.parametrize("doc, field", [
    ({"flash": {"max_flashs": 2}}, "checks.flash.max_flashs"),
    ({"overexposure": {"max_clipped_fraction": 2}}, "checks.overexposure.max_clipped_fraction"),
    ({"dmx": {"severity": "fatal"}}, "checks.dmx.severity"),
    ({"marks": [{"mark": "NOPE", "min_lux": 1}]}, "checks.marks[0].mark"),
    ({"marks": [{"mark": "DSC", "min_lux": 1, "times": [[5, 2]]}]}, "checks.marks[0].times[0]"),
    ({"bogus": {}}, "checks.bogus"),
])
def test_bad_settings_name_the_field(doc, field):
    with pytest.raises(FormatError) as err:
        parse_checks(doc, "show.yaml", marks={"DSC"})
    assert err.value.field == field


def test_a_mark_named_off_unquoted_says_yaml_read_a_boolean(tmp_path):
    """`mark: OFF` (a venue mark named OFF, as an MVR focus point may be) is false in YAML 1.1: the
    error said only "expected a venue mark name", not what was found nor why."""
    import yaml

    doc = yaml.safe_load("marks:\n  - {mark: OFF, min_lux: 100}\n")
    with pytest.raises(FormatError) as err:
        parse_checks(doc, "show.yaml", marks={"OFF"})
    assert err.value.field == "checks.marks[0].mark"
    assert "found False" in str(err.value) and "quote the mark's name" in str(err.value)
    with pytest.raises(FormatError, match="found 12"):
        parse_checks({"marks": [{"mark": 12, "min_lux": 1}]}, "show.yaml")
