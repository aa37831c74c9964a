"""The tests' image comparison (tests/image_compare.py): exact answers on small images."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from image_compare import TOLERANCES, assert_images_close, compare_images, tolerance


def test_equal_images():
    a = np.full((4, 5, 3), 0.5, np.float32)
    c = compare_images(a, a.copy())
    assert c.psnr_db == math.inf and c.energy == 1.0 and c.worst == 0.0 and c.fraction_over == 0.0


def test_one_pixel_off_is_found_and_counted():
    ref = np.ones((4, 5, 3))
    ours = ref.copy()
    ours[2, 3, 1] = 3.0                              # tone-mapped: 0.75 against 0.5
    c = compare_images(ours, ref, threshold=0.1)
    assert c.worst == pytest.approx(0.25) and c.worst_pixel == (2, 3)
    assert c.fraction_over == pytest.approx(1 / 20)
    assert c.psnr_db == pytest.approx(10 * math.log10(60 / 0.25 ** 2))
    assert c.energy == pytest.approx(62 / 60)
    assert "worst 0.25 at (2, 3)" in str(c) and "5.000 % of pixels" in str(c)
    # OIIO's rule: a fraction of pixels over the threshold, and a hard limit for any one pixel
    assert c.passes(max_fraction=0.05, hard_limit=0.3)
    assert not c.passes(max_fraction=0.04, hard_limit=0.3) and not c.passes(max_fraction=0.05, hard_limit=0.2)


def test_peak_space_is_relative_to_the_reference_peak():
    ref = np.zeros((2, 2))
    ref[0, 0] = 200.0
    ours = ref.copy()
    ours[1, 1] = 4.0
    c = compare_images(torch.tensor(ours), ref, space="peak")
    assert c.worst == pytest.approx(0.02) and c.worst_pixel == (1, 1) and c.space == "peak"


def test_shapes_must_match():
    with pytest.raises(ValueError, match="different shapes"):
        compare_images(np.zeros((2, 2, 3)), np.zeros((2, 3, 3)))


def test_one_table_of_tolerances_per_dtype():
    assert tolerance(torch.float16) is TOLERANCES["float16"] is tolerance(np.float16)
    assert tolerance(torch.float32) is tolerance(np.dtype("float32")) is tolerance("float32")
    assert tolerance(torch.bfloat16).rtol > tolerance(torch.float16).rtol > tolerance(torch.float32).rtol
    ref = np.linspace(0, 10, 30, dtype=np.float32).reshape(2, 5, 3)
    assert_images_close(ref * (1 + 5e-6), ref)
    with pytest.raises(AssertionError, match="PSNR"):
        assert_images_close(ref * (1 + 5e-5), ref)                # float32: off by more than rounding
    assert_images_close((ref * (1 + 1e-3)).astype(np.float16), ref)  # float16 is coarser
