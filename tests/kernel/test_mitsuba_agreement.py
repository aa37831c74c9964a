"""The kernel against Mitsuba 3 renders of the same scene with a real spot emitter.

The references in tests/reference/mitsuba were made by
scripts/make_reference.py (point-light passes and a position pass baked
by Mitsuba, then the same room lit by Mitsuba's ``spot`` emitter, and by
``volpath`` with max_depth 2 in a homogeneous ``hg`` medium for fog).
Criterion: PSNR of the tone-mapped x / (1 + x) of at least 40 dB, and
total energy within 3%.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import showrender
from image_compare import compare_images
from showrender.formats.exr import read_exr

REF = Path(__file__).resolve().parent.parent / "reference" / "mitsuba"
CASES = json.loads((REF / "cases.json").read_text())["cases"]


@pytest.fixture(scope="module")
def venue():
    return showrender.load_venue(REF / "venue")


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_agrees_with_mitsuba(venue, case):
    reference, _ = read_exr(REF / case["reference"])
    reference = reference[..., :3]
    look = json.loads((REF / case["look"]).read_text())
    if look["lights"]["L1"].get("gobo") and not (REF / "venue" / "gobos").exists():
        pytest.skip("gobo image missing")
    ours = showrender.render_look(venue, look, fog_steps=64)
    c = compare_images(ours, reference)
    assert c.psnr_db >= 40.0, f"{case['name']}: {c}"
    assert c.energy == pytest.approx(1.0, abs=0.03), f"{case['name']}: {c}"


def test_a_wrong_gobo_orientation_would_fail(venue):
    """The criterion is sharp enough to catch a gobo turned the wrong way."""
    case = next(c for c in CASES if c["name"] == "gobo")
    reference, _ = read_exr(REF / case["reference"])
    look = json.loads((REF / case["look"]).read_text())
    look["lights"]["L1"]["gobo_rotation_deg"] = look["lights"]["L1"].get("gobo_rotation_deg", 0) + 180
    assert compare_images(showrender.render_look(venue, look), reference[..., :3]).psnr_db < 40.0


@pytest.mark.parametrize("fog_scale", [1.0, 0.5, 0.25])
def test_fog_at_eight_steps_and_reduced_resolution_agrees_with_mitsuba(venue, fog_scale):
    """The show renderer's fog (8 steps, render.fog_scale) against Mitsuba: at least 45 dB,
    energy within 3 % (measured: 52.7, 53.3, 53.0 dB; 0.9985, 0.9975, 0.9950)."""
    case = next(c for c in CASES if c["name"] == "fog")
    reference, _ = read_exr(REF / case["reference"])
    look = json.loads((REF / case["look"]).read_text())
    ours = showrender.render_look(venue, look, fog_steps=8, fog_scale=fog_scale)
    c = compare_images(ours, reference[..., :3])
    assert c.psnr_db >= 45.0, f"fog at scale {fog_scale}: {c}"
    assert c.energy == pytest.approx(1.0, abs=0.03), f"fog at scale {fog_scale}: {c}"
