"""Profiles recognised by content whatever their extension (issue 12), as timelines already are."""

from __future__ import annotations

import shutil

import pytest

from showrender.formats import load_all
from showrender.formats.registry import registry
from showrender.profiles import builtin_path, load_profile


@pytest.fixture(scope="module", autouse=True)
def _formats():
    load_all()


def _qxf(shared):
    return next(iter(sorted((shared / "libraries" / "qlcplus" / "Litecraft").glob("*.qxf"))))


def test_a_qxf_named_json_reads_as_qlc(shared, tmp_path):
    wrong = shutil.copy(_qxf(shared), tmp_path / "fixture.json")
    prof = registry("profile").read(wrong)
    assert prof.format == load_profile(str(_qxf(shared))).format
    assert prof.name == load_profile(str(_qxf(shared))).name


def test_an_ofl_file_named_qxf_reads_as_ofl(tmp_path):
    wrong = shutil.copy(builtin_path("generic/dimmer"), tmp_path / "dimmer.qxf")
    assert registry("profile").read(wrong).modes


def test_a_gdtf_named_json_reads_as_gdtf(shared, tmp_path):
    src = shared / "gdtf-more" / "MomentFactory-resources-test.gdtf"
    wrong = shutil.copy(src, tmp_path / "fixture.json")
    assert registry("profile").read(wrong).name == registry("profile").read(src).name


def test_junk_named_json_still_names_what_it_tried(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("not json, not xml")
    with pytest.raises(Exception, match="invalid JSON|tried"):
        registry("profile").read(p)
