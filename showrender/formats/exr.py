"""OpenEXR images: reading passes (through OpenImageIO) and writing renders (OpenEXR).

OpenImageIO reads any EXR flavour (scanline or tiled, any compression,
half or float); the OpenEXR bindings write ours with exact control of the
pixel type, compression and header attributes.
"""

from __future__ import annotations

import functools
import os
import sys
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from showrender.errors import FormatError
from showrender.formats import limits
from showrender.formats.atomic import remove_quietly, temp_path
from showrender.formats.registry import Format, registry

if TYPE_CHECKING:
    import torch

MAX_CHANNELS = 1024  # a multi-layer EXR of many AOVs has tens; the header's count is read before pixels
COMPRESSIONS = ("zip", "zips", "piz", "dwaa", "dwab", "none")
_COMPRESSION_NAMES = {"none": "NO"}
ZIP_LEVELS = range(1, 10)  # deflate's levels; every one is standard ZIP that any EXR reader inflates
# The compressions whose bytes the ZIP level changes: ZIP's blocks, and DWA's DC and RLE parts,
# which OpenEXR deflates at the same library default (measured: a DWAA file at level 1 differs
# from one at 4). PIZ (wavelet + Huffman) and none deflate nothing.
DEFLATING = ("zip", "zips", "dwaa", "dwab")


def open_image(path: Path, kind: str = "image"):
    """An OpenImageIO ImageInput for ``path`` (the caller closes it), or one clear error.

    The size in the header is checked against ``max_image_pixels`` before any
    pixel is decoded: a 1.5 MB PNG can claim 40,000 x 40,000 (6.4 GB as float).
    """
    import OpenImageIO as oiio

    if not path.is_file():
        raise FormatError(path, None, f"no such {kind} file")
    with quiet_stderr() as leaked:
        inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise FormatError(path, None, f"cannot read image: {_oiio_error(oiio.geterror, leaked)}")
    spec = inp.spec()
    pixels = max(spec.width, 0) * max(spec.height, 0) * max(spec.depth, 1)
    if pixels > limits.limit("max_image_pixels") or spec.nchannels > MAX_CHANNELS:
        inp.close()
        if spec.nchannels > MAX_CHANNELS:
            raise FormatError(path, None, f"the header claims {spec.nchannels} channels (at most {MAX_CHANNELS} read)")
        raise FormatError(path, None, limits.over("max_image_pixels", f"the header claims {spec.width} x {spec.height}"
                                                  + (f" x {spec.depth}" if spec.depth > 1 else "") + " pixels"))
    return inp


def read_exr(path: str | Path) -> tuple[np.ndarray, list[str]]:
    """Read an image as float32.

    Returns:
        (H, W, C) float32 pixels, row 0 at the top, and the channel names.
    """
    path = Path(path)
    inp = open_image(path)
    try:
        spec = inp.spec()
        with quiet_stderr() as leaked:
            pixels = inp.read_image(0, 0, 0, spec.nchannels, "float")
        if pixels is None:
            raise FormatError(path, None, f"cannot read pixels: {_oiio_error(inp.geterror, leaked, 'truncated file?')}")
        names = list(spec.channelnames)
    finally:
        inp.close()
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    return pixels.reshape(spec.height, spec.width, spec.nchannels), names


def to_half(pixels) -> torch.Tensor:
    """Linear pixels (numpy or torch) as a float16 tensor, beyond the half range clamped to +-65504.

    In torch because it is multi-threaded: 5 ms for 1280x720x3 on a 2-core
    CPU against 22 ms in numpy.
    """
    import torch

    t = torch.from_numpy(np.ascontiguousarray(pixels)) if isinstance(pixels, np.ndarray) else pixels
    if t.dtype == torch.float16:
        return t
    return t.to(torch.float32).clamp(-65504.0, 65504.0).to(torch.float16)


def set_threads(count: int | None = None) -> None:
    """Size OpenEXR's thread pool, which compresses an image's line blocks in parallel
    (0: in the writing thread; None: one per core). Process-wide."""
    import OpenEXR

    global _THREADS_SET
    count = os.cpu_count() or 1 if count is None else count
    if not _THREADS_SET or OpenEXR.global_thread_count() != count:  # the writer asks per frame
        OpenEXR.set_global_thread_count(count)
    _THREADS_SET = True


def _use_threads() -> None:
    """OpenEXR's pool is off until sized: one thread per core unless :func:`set_threads`
    chose (ZIP at 1280x720, idle 2-core CPU: 62 ms on one thread, 32 ms on two)."""
    if not _THREADS_SET:
        set_threads()


_THREADS_SET = False


def write_exr(
    path: str | Path,
    pixels: np.ndarray,
    header: dict[str, Any] | None = None,
    half: bool = True,
    compression: str = "zip",
    channels: str = "RGB",
    zip_level: int | None = None,
) -> Path:
    """Write linear pixels to an EXR file, atomically (temp file, then rename).

    Args:
        pixels: (H, W, C) float, linear; C == len(channels).
        header: extra string/number attributes (look name, settings...).
        half: store float16 (else float32).
        compression: one of COMPRESSIONS.
        zip_level: deflate level of ``zip``/``zips`` and of the deflated parts of
            ``dwaa``/``dwab`` (one of ZIP_LEVELS; None: OpenEXR's default, 4; ``piz`` and
            ``none`` deflate nothing). Only the writer's effort changes: the file is the
            same standard format, decoded to the same pixels by every reader.
    """
    import OpenEXR

    path = Path(path)
    pixels = np.asarray(pixels)
    if pixels.ndim != 3 or pixels.shape[2] != len(channels):
        raise ValueError(f"expected (H, W, {len(channels)}) pixels, got {pixels.shape}")
    if compression not in COMPRESSIONS:
        raise FormatError(path, "compression", f"expected one of {', '.join(COMPRESSIONS)}, found {compression!r}")
    if zip_level is not None and zip_level not in ZIP_LEVELS:
        raise FormatError(path, "zip_level", f"expected {ZIP_LEVELS.start} to {ZIP_LEVELS.stop - 1}, found {zip_level!r}")
    if half:
        # numpy, one thread: the render's writer thread calls this beside the kernel, and a
        # torch copy here would start a second OpenMP team on its cores
        values = to_half(pixels).numpy()
    else:
        values = np.asarray(pixels, dtype=np.float32)
    if channels in ("RGB", "RGBA"):
        # OpenEXR takes the interleaved (H, W, 3|4) array as it is (a stride per pixel): no
        # copy into channel planes, and the same file byte for byte
        chans = {channels: np.ascontiguousarray(values)}
    else:
        chans = dict(zip(channels, np.ascontiguousarray(np.moveaxis(values, 2, 0))))
    hdr: dict[str, Any] = {
        "compression": getattr(OpenEXR, f"{_COMPRESSION_NAMES.get(compression, compression.upper())}_COMPRESSION"),
        "type": OpenEXR.scanlineimage,
    }
    for key, value in (header or {}).items():
        # numbers and OpenEXR's own attribute types (TimeCode...) go in as they are
        hdr[key] = value if isinstance(value, (int, float)) or type(value).__module__ == "OpenEXR" else str(value)
    tmp = temp_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _use_threads()
        with _zip_level(zip_level if compression in DEFLATING else None), OpenEXR.File(hdr, chans) as f:
            f.write(str(tmp))
        if not chunks_complete(tmp, values.shape[0], compression):
            raise OSError(f"the file was cut short at {tmp.stat().st_size} bytes (a full disk?)")
        os.replace(tmp, path)
    except (OSError, RuntimeError) as err:
        # Nothing is left half-written: the temp file goes, an older file stays.
        remove_quietly(tmp)
        reason = getattr(err, "strerror", None) or str(err).strip().splitlines()[0]
        raise FormatError(path, None, f"cannot write EXR: {reason}") from None
    except BaseException:  # Ctrl-C mid-write (it lands once the binding's write returns): no temp stays
        remove_quietly(tmp)
        raise
    return path


# Scanlines per chunk of each compression (OpenEXR's file layout), for the chunk table's length.
_LINES_PER_CHUNK = {"none": 1, "zips": 1, "zip": 16, "piz": 32, "dwaa": 32, "dwab": 256}
_MAGIC = b"\x76\x2f\x31\x01"


def chunks_complete(path: Path, height: int, compression: str) -> bool:
    """Whether the scanline EXR at ``path`` (``height`` rows, ``compression``), as
    :func:`write_exr` writes it, holds all its chunks: every entry of its chunk table set and
    the last chunk ending at the file's end (a resume asks it of the files it keeps: a copy
    cut short keeps its header). OpenEXR does not report a failure of the file's last buffered bytes
    (flushed as it closes the file): on a full disk the chunk table, written last over its
    zeros, and the tail are lost and the write returns as if it had succeeded (measured:
    a 9 kB frame short by 1 to 300 bytes). Reads the header and the table, not the pixels."""
    import struct

    try:
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            head = fh.read(16 * 1024)  # a frame's header is about 1.5 kB (a resume reads every frame's)
            if head[:4] != _MAGIC:
                return False
            pos = 8  # the magic number and the version field
            while pos < len(head) and head[pos] != 0:  # attributes: name \0 type \0 int32 size, value
                type_end = head.index(b"\0", head.index(b"\0", pos) + 1)
                pos = type_end + 5 + struct.unpack_from("<i", head, type_end + 1)[0]
            if pos >= len(head):
                return False
            count = -(-height // _LINES_PER_CHUNK[compression])
            if pos + 1 + 8 * count > len(head):  # a long table (ZIPS at 2160 rows: 17 kB)
                fh.seek(pos + 1)
                head, pos = fh.read(8 * count), -1
                if len(head) < 8 * count:
                    return False
            offsets = struct.unpack_from(f"<{count}Q", head, pos + 1)
            if min(offsets) == 0 or max(offsets) + 8 > size:
                return False
            fh.seek(max(offsets))
            last = fh.read(8)  # the last chunk's int32 y and int32 byte count
            return len(last) == 8 and max(offsets) + 8 + struct.unpack("<ii", last)[1] == size
    except (ValueError, struct.error, KeyError):  # an attribute running past what was read; another
        return False                                  # compression than asked: not a whole file of ours


_ZIP_LEVEL_LOCK = threading.Lock()


@functools.cache
def _zip_level_function():
    """OpenEXR's ``exr_set_default_zip_compression_level`` (its C API, exported by the Python
    binding's library, which has no Python call for the level), or None where this build
    does not export it."""
    import ctypes

    import OpenEXR

    try:
        fn = ctypes.CDLL(OpenEXR.__file__).exr_set_default_zip_compression_level
    except (OSError, AttributeError):
        return None
    fn.argtypes, fn.restype = [ctypes.c_int], None
    return fn


def zip_level_settable() -> bool:
    """Whether this OpenEXR build lets :func:`write_exr` choose the ZIP level (else its default, 4)."""
    return _zip_level_function() is not None


@contextmanager
def _zip_level(level: int | None):
    """OpenEXR's ZIP level for the file written in the block (None: the library's default;
    :func:`write_exr` passes None for a compression that deflates nothing). The level is the
    library's process-wide default, read somewhere inside the binding's one write call, so
    it is set under a lock held for that whole call and
    put back after it: without the lock, a second levelled write in another thread could set
    another level, or put the default back, before the first had read its own. A write
    without a level takes no lock: one made in another thread during a levelled write would
    get that level (still standard ZIP, the same pixels), which is cheaper than making every
    EXR write in the process wait on every other. showrender's levelled writes are a render's
    frames, written on one thread per process, and it makes no unlevelled write beside them,
    so the lock is never waited on there. Without the C call: the library's default, the
    same format."""
    fn = _zip_level_function() if level is not None else None
    if fn is None:
        yield
        return
    with _ZIP_LEVEL_LOCK:
        fn(level)
        try:
            yield
        finally:
            fn(-1)  # -1: the library's own default


def read_exr_header(path: str | Path) -> dict[str, Any]:
    """The header attributes of an EXR file (for tests and ``venue info``)."""
    import OpenEXR

    with OpenEXR.File(str(path), header_only=True) as f:
        return dict(f.header())


def _oiio_error(geterror, leaked: list[str] | None = None, default: str = "unknown format") -> str:
    """OpenImageIO's error as one line: its first line, else what the C libraries
    printed (libpng writes its own errors to stderr), else ``default``.

    The text can quote the file's bytes and so need not be UTF-8, which the
    bindings cannot decode (a quarter of fuzzed EXRs): that error is then named.
    """
    try:
        message = geterror() or ""
    except UnicodeDecodeError:
        message = "(OpenImageIO's error text is not UTF-8: a corrupt header?)"
    for text in (message, *(leaked or ())):
        lines = [line.strip() for line in text.splitlines() if line.strip()]
        if lines:
            return lines[0]
    return default


@contextmanager
def quiet_stderr():
    """Capture what C libraries write straight to file descriptor 2 (libpng's
    "libpng error: ..."), so that an error stays one line; yields a list that
    holds the captured text once the block ends."""
    captured: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no usable fd 2 (embedded use): nothing to capture
        yield captured
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.append(sink.read(64 * 1024).decode("utf-8", errors="replace"))


registry("image").register(
    Format("exr", "OpenEXR, half or float (renders, passes)", (".exr",), read=read_exr, write=write_exr)
)
