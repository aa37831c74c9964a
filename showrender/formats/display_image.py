"""Display images (PNG, JPEG, TIFF...) through OpenImageIO: gobos in, previews out."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from showrender.errors import FormatError
from showrender.formats.atomic import remove_quietly, temp_path
from showrender.formats.exr import read_exr
from showrender.formats.registry import Format, registry


def read_image(path: str | Path) -> np.ndarray:
    """Any image OpenImageIO reads, as (H, W, C) float32.

    8/16-bit display files come back in [0, 1] as stored (gobos are masks,
    so no transfer function is removed).
    """
    pixels, _ = read_exr(path)
    return pixels


PNG_FILTER_SUB = 16  # libpng's PNG_FILTER_SUB flag
_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"  # the IEND chunk that closes every whole PNG


def png_complete(path: Path) -> bool:
    """Whether the PNG at ``path`` ends with its IEND chunk (a file cut short does not)."""
    try:
        with open(path, "rb") as fh:
            fh.seek(-len(_PNG_END), os.SEEK_END)
            return fh.read() == _PNG_END
    except OSError:  # shorter than the chunk itself
        return False


def write_png(path: str | Path, rgb8: np.ndarray, color_space: str | None = "sRGB") -> Path:
    """Write (H, W, C) uint8 pixels to a PNG, atomically.

    ``color_space`` labels the file (sRGB for previews; None for data such
    as gobo masks, whose code values are transmission).
    """
    import OpenImageIO as oiio

    path = Path(path)
    rgb8 = np.ascontiguousarray(rgb8, dtype=np.uint8)
    tmp = temp_path(path.with_suffix(".png"), keep_suffix=True)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise FormatError(path, None, f"cannot write PNG: {err.strerror or err}") from None
    out = oiio.ImageOutput.create(str(tmp))
    spec = oiio.ImageSpec(rgb8.shape[1], rgb8.shape[0], rgb8.shape[2], "uint8")
    if color_space:
        spec.attribute("oiio:ColorSpace", color_space)
    # zlib level 3 with every row Sub-filtered: at 1280x720, 34 ms and 8 % more
    # bytes than libpng's default (level 6, filter chosen per row: 112 ms)
    spec.attribute("png:compressionLevel", 3)
    spec.attribute("png:filter", PNG_FILTER_SUB)
    if out is None:
        raise FormatError(path, None, f"cannot write PNG: {oiio.geterror().strip() or 'no PNG writer'}")
    if not out.open(str(tmp), spec):
        reason = out.geterror().strip() or oiio.geterror().strip() or f"cannot create {tmp}"
        raise FormatError(path, None, f"cannot write PNG: {reason.splitlines()[0]}")
    try:
        ok = out.write_image(rgb8)
        # a short write (a full disk) is only in the error text: write_image still says it went well
        error = out.geterror().strip()
        ok = out.close() and ok and not error
        if ok and not png_complete(tmp):  # nor is the loss of the last bytes, flushed as the file closes
            ok, error = False, f"the file was cut short at {tmp.stat().st_size} bytes (a full disk?)"
        if not ok:
            reason = error or out.geterror().strip() or "disk full?"
            raise FormatError(path, None, f"cannot write PNG: {reason.splitlines()[0]}")
        os.replace(tmp, path)
    except OSError as err:
        remove_quietly(tmp)
        raise FormatError(path, None, f"cannot write PNG: {err.strerror or err}") from None
    except BaseException:  # the error above, or Ctrl-C: no temp stays beside the target
        remove_quietly(tmp)
        raise
    return path


registry("image").register(
    Format("png", "PNG previews (sRGB, 8-bit); any OIIO image as a gobo", (".png", ".jpg", ".tif", ".tiff"),
           read=read_image, write=write_png)
)
