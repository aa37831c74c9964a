"""EXR writes: ZIP at each deflate level stays the standard, lossless ZIP every reader decodes."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from full_disk import files_at_most
from showrender.errors import FormatError
from showrender.formats.exr import COMPRESSIONS, ZIP_LEVELS, read_exr, read_exr_header, write_exr, zip_level_settable


def _image(h: int = 128, w: int = 256, channels: int = 3) -> np.ndarray:
    """(h, w, channels) float32, a lit-stage-like mix of smooth gradients, highlights and noise."""
    rng = np.random.default_rng(7)
    y, x = np.mgrid[0:h, 0:w]
    base = [np.exp(np.sin(x / 9.0) * 3), np.exp(np.cos(y / 6.0) * 2), 0.05 + x * y / (h * w), 1.0 + 0 * x]
    img = np.stack(base[:channels], -1).astype(np.float32)
    return img + rng.random(img.shape).astype(np.float32) * 0.02


def test_every_zip_level_is_standard_zip_and_bit_exact(tmp_path):
    import OpenEXR

    assert zip_level_settable()  # the binding in ci/constraints.txt exports OpenEXR's C call for it
    img = _image()
    half = img.astype(np.float16)
    sizes = {}
    for level in (*ZIP_LEVELS, None):
        path = write_exr(tmp_path / f"l{level}.exr", img, header={"showrender:x": "y"}, zip_level=level)
        back, names = read_exr(path)  # OpenImageIO's own OpenEXR
        assert names == ["R", "G", "B"] and np.array_equal(back, half.astype(np.float32))
        with OpenEXR.File(str(path), separate_channels=True) as f:  # and the binding's
            assert f.header()["compression"] == OpenEXR.ZIP_COMPRESSION
            assert np.array_equal(f.channels()["R"].pixels.view(np.uint16), half[:, :, 0].view(np.uint16))
        assert read_exr_header(path)["showrender:x"] == "y"
        sizes[level] = path.stat().st_size
    # None is OpenEXR's own default, 4; the level changes the bytes (1 is faster and larger)
    assert (tmp_path / "lNone.exr").read_bytes() == (tmp_path / "l4.exr").read_bytes()
    assert sizes[1] > sizes[4] >= sizes[9]
    # a level is only for its file: OpenEXR's default is back after it, for its other writers too
    write_exr(tmp_path / "a.exr", img, zip_level=9)
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
                       "showrender:x": "y"}, {"RGB": half}) as f:
        f.write(str(tmp_path / "direct.exr"))
    assert (tmp_path / "direct.exr").read_bytes() == (tmp_path / "l4.exr").read_bytes()


def test_zips_takes_the_level_too_and_other_compressions_ignore_it(tmp_path):
    img = _image()
    one = write_exr(tmp_path / "s1.exr", img, compression="zips", zip_level=1).read_bytes()
    four = write_exr(tmp_path / "s4.exr", img, compression="zips").read_bytes()
    assert len(one) > len(four)
    piz = [write_exr(tmp_path / f"p{lv}.exr", img, compression="piz", zip_level=lv).read_bytes() for lv in (1, 9)]
    assert piz[0] == piz[1]


def test_the_zip_level_and_its_lock_only_for_the_compressions_that_deflate(tmp_path):
    """The ZIP level changes ZIP's and DWA's bytes (DWA deflates its DC and RLE parts), not
    PIZ's or none's; a levelled write of those two neither waits on the level's lock (held
    here by another levelled write) nor sets the process-wide level, while a ZIP one waits."""
    import showrender.formats.exr as exr

    if not exr.zip_level_settable():
        pytest.skip("this OpenEXR build does not export the ZIP level call")
    y, x = np.mgrid[0:48, 0:80]
    img = np.stack([np.exp(np.sin(x / 7.0) * 3), np.exp(np.cos(y / 5.0) * 2), 0.1 + 0 * x], -1).astype(np.float32)

    def level_changes_bytes(comp):
        a = write_exr(tmp_path / f"{comp}-1.exr", img, compression=comp, zip_level=1).read_bytes()
        return a != write_exr(tmp_path / f"{comp}-4.exr", img, compression=comp).read_bytes()

    assert {c for c in COMPRESSIONS if level_changes_bytes(c)} == set(exr.DEFLATING) == {"zip", "zips", "dwaa", "dwab"}

    def write_while_locked(comp):
        done = threading.Event()
        thread = threading.Thread(target=lambda: (write_exr(tmp_path / f"{comp}-w.exr", img, compression=comp,
                                                            zip_level=9), done.set()))
        with exr._ZIP_LEVEL_LOCK:
            thread.start()
            finished = done.wait(2)
        thread.join(10)
        return finished

    assert write_while_locked("piz") and write_while_locked("none")
    assert not write_while_locked("zip")


def test_a_zip_level_outside_deflates_is_one_line(tmp_path):
    for bad in (0, 10, -1):
        with pytest.raises(FormatError, match=rf"zip_level: expected 1 to 9, found {bad}"):
            write_exr(tmp_path / "x.exr", _image(4, 4), zip_level=bad)
    assert not (tmp_path / "x.exr").exists()


def test_interleaved_pixels_give_the_same_file_as_channel_planes(tmp_path):
    """RGB and RGBA go to OpenEXR as the (H, W, C) array itself, without a copy into
    planes: the file is byte for byte the one channel planes give, from any layout."""
    import OpenEXR

    for channels in ("RGB", "RGBA"):
        img = _image(channels=len(channels))
        half = img.astype(np.float16)
        with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, "n": 3},
                          dict(zip(channels, np.ascontiguousarray(half.transpose(2, 0, 1))))) as f:
            f.write(str(tmp_path / "planes.exr"))
        wide = np.zeros((img.shape[0], img.shape[1] * 2, len(channels)), np.float32)
        wide[:, ::2] = img  # a strided view, not contiguous
        for pixels in (img, half, wide[:, ::2]):
            path = write_exr(tmp_path / "w.exr", pixels, header={"n": 3}, channels=channels)
            assert path.read_bytes() == (tmp_path / "planes.exr").read_bytes(), channels
    # one channel (a distance map's Z) still goes as its plane
    z = write_exr(tmp_path / "z.exr", _image()[:, :, :1], channels="Z", half=False)
    back, names = read_exr(z)
    assert names == ["Z"] and np.array_equal(back[:, :, 0], _image()[:, :, 0])


def test_ctrl_c_mid_write_leaves_no_temp_file(tmp_path, monkeypatch):
    """A KeyboardInterrupt lands once the binding's write has returned, before the rename:
    the temp file goes and an older file at the path stays as it was."""
    import OpenEXR

    old = write_exr(tmp_path / "a.exr", _image(4, 4)).read_bytes()
    real = OpenEXR.File

    class Interrupted:
        def __init__(self, *args):
            self.file = real(*args)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self.file.__exit__(*exc)

        def write(self, name):
            self.file.write(name)
            raise KeyboardInterrupt

    monkeypatch.setattr(OpenEXR, "File", Interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_exr(tmp_path / "a.exr", _image(8, 8))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.exr"]
    assert (tmp_path / "a.exr").read_bytes() == old


@pytest.mark.parametrize("short", [1, 40, 300])
def test_a_file_cut_short_by_a_full_disk_is_an_error_not_a_frame(tmp_path, short):
    """OpenEXR does not report the loss of a file's last bytes (its chunk table, written
    last, and the tail): on a disk that fills there, its write returned as if the file were
    whole and the cut file was renamed into place with its header (a render's fingerprint
    and all), which --resume then trusted. A small file is all tail."""
    img = np.full((32, 48, 3), 0.5, np.float32)
    whole = write_exr(tmp_path / "whole.exr", img).stat().st_size
    with files_at_most(whole - short), pytest.raises(FormatError, match=r"cut.exr: cannot write EXR: .*cut short"):
        write_exr(tmp_path / "cut.exr", img)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["whole.exr"]
