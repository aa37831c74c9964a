"""The WCAG 2.3.1 flash test on plain frame sequences."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from showrender.checks.flash import FlashAnalyzer, box_max, chromaticity_uv, relative_luminance


def run(frames, fps=30, **kw):
    a = FlashAnalyzer(frames[0].shape[0], frames[0].shape[1], fps, **kw)
    return [a.step(f) for f in frames]


def strobe(hz, seconds=3, fps=30, on=(1.0, 1.0, 1.0), off=(0.0, 0.0, 0.0), size=(12, 16), area=None):
    out = []
    for i in range(seconds * fps):
        lit = (i / fps * hz) % 1.0 < 0.5
        img = torch.tensor(off).expand(*size, 3).clone()
        if lit:
            if area is None:
                img[:] = torch.tensor(on)
            else:
                img[: area[0], : area[1]] = torch.tensor(on)
        out.append(img)
    return out


def test_relative_luminance_and_white_point():
    assert float(relative_luminance(torch.tensor([1.0, 1.0, 1.0]))) == 1.0
    uv = chromaticity_uv(torch.tensor([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]]))
    assert torch.allclose(uv[0], uv[1], atol=1e-3)  # black taken at D65


def test_8_hz_full_frame_fails_and_3_hz_passes():
    assert any(g.failing for g, _ in run(strobe(8)))
    assert not any(g.failing for g, _ in run(strobe(3)))  # three flashes a second are allowed


def test_small_area_passes_wcag_but_a_third_fails():
    small = strobe(8, area=(2, 2))  # 4 of 192 pixels: 4 % of a 4x5 window
    assert not any(g.failing for g, _ in run(small))
    big = strobe(8, area=(4, 6))  # a whole WCAG window (a third by a third)
    assert any(g.failing for g, _ in run(big))
    assert not any(g.failing for g, _ in run(big, window="screen"))  # 12.5 % of the screen: BT.1702 passes


def test_bright_flicker_above_the_dark_limit_is_not_a_flash():
    assert not any(g.failing for g, _ in run(strobe(8, on=(1.0, 1.0, 1.0), off=(0.85, 0.85, 0.85))))


def test_small_steps_do_not_count():
    assert not any(g.failing for g, _ in run(strobe(8, on=(0.3, 0.3, 0.3), off=(0.25, 0.25, 0.25))))


def test_red_strobe_is_a_red_flash():
    res = run(strobe(8, on=(0.3, 0.0, 0.0)))
    assert any(r.failing for _, r in res)
    white = run(strobe(8, on=(0.3, 0.3, 0.3)))
    assert not any(r.failing for _, r in white)


def test_box_max_counts_the_same_windows_as_a_box_filter():
    gen = torch.Generator().manual_seed(7)
    for h, w, kh, kw in ((9, 16, 3, 5), (30, 53, 30, 53), (7, 7, 1, 1), (12, 20, 4, 7)):
        mask = torch.rand((h, w), generator=gen) < 0.4
        pooled = F.avg_pool2d(mask.float()[None, None], (kh, kw), stride=1).max() * (kh * kw)
        assert int(box_max(mask, (kh, kw))) == round(float(pooled))


def test_held_and_red_free_frames_give_the_verdicts_of_fed_frames():
    # The analyzer skips work on held frames (None) and on frames without saturated red;
    # feeding every frame in full must give the same verdicts.
    frames = strobe(8, on=(0.3, 0.0, 0.0), seconds=2) + strobe(5, seconds=2) + [torch.zeros(12, 16, 3)] * 40
    full = run(frames)
    a = FlashAnalyzer(12, 16, 30)
    skipped = [a.step(f if i == 0 or not torch.equal(f, frames[i - 1]) else None) for i, f in enumerate(frames)]
    for (g0, r0), (g1, r1) in zip(full, skipped):
        assert (g0.failing, g0.area, g0.flashes, r0.failing, r0.area, r0.flashes) == \
            (g1.failing, g1.area, g1.flashes, r1.failing, r1.area, r1.flashes)
    assert any(r.failing for _, r in full) and any(g.failing for g, _ in full)
