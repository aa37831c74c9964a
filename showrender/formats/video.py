"""Movies through PyAV (FFmpeg): the show's MP4/MOV out, projector media in.

Out: H.264 yuv420p (default), HEVC 10-bit yuv420p10le, or ProRes 422 HQ
10-bit (``.mov``), tagged BT.709 primaries, transfer and matrix, limited
range. The display pixels (already exposed, tone mapped and sRGB encoded,
see ``pipeline/display.py``) are converted to Y'CbCr with the BT.709
matrix by FFmpeg's swscale. Frames carry ``pts = frame index`` in a
``1 / fps`` time base, so duration is exact. Written to a temp file and
renamed.

A show's movie is encoded in segments, one per render unit, each by its own
:class:`VideoWriter` (so each starts on a key frame, with the same encoder
settings), and :func:`join_segments` joins them by copying their packets
into one file with shifted timestamps: no frame is decoded or encoded again.

In: :class:`MediaGobo` decodes a movie (or reads a still) as a gobo image,
frame chosen by show time, looped or held on its last frame.
"""

from __future__ import annotations

import math
import os
from contextlib import contextmanager
from fractions import Fraction
from pathlib import Path

import numpy as np

from showrender.errors import FormatError
from showrender.formats import limits
from showrender.formats.atomic import remove_quietly, temp_path
from showrender.formats.registry import Format, registry

CODECS = {
    # name: (FFmpeg encoder, pixel format, container suffix)
    "h264": ("libx264", "yuv420p", ".mp4"),
    "hevc10": ("libx265", "yuv420p10le", ".mp4"),
    "prores": ("prores_ks", "yuv422p10le", ".mov"),
}
_BT709 = 1  # AVCOL_PRI_BT709 = AVCOL_TRC_BT709 = AVCOL_SPC_BT709
# x265's SIMD code (as bundled with PyAV 18.1) overruns its heap buffers on
# frames 34 to 48 pixels wide, at any height: the process later dies in
# malloc ("corrupted size vs. prev_size"). Narrower than this, its plain C
# code encodes instead; at such sizes the speed does not matter.
X265_SIMD_MIN_WIDTH = 64


def fps_fraction(fps: float) -> Fraction:
    """30 -> 30/1; the NTSC rates 23.976, 29.97, 59.94 -> 24000/1001, 30000/1001, 60000/1001."""
    if abs(fps - round(fps)) > 1e-6 and abs(fps * 1.001 - round(fps * 1.001)) < 2e-3:
        return Fraction(round(fps * 1.001) * 1000, 1001)
    return Fraction(fps).limit_denominator(1001)


def encoder_options(codec: str, crf: int, width: int) -> dict[str, str]:
    """The encoder's options for ``codec`` at constant rate factor ``crf`` and a picture
    ``width`` pixels wide (even): what every segment of a movie must share.

    x264 runs on one thread: its output depends on its thread count, which by default
    follows the machine's cores, so a segment encoded by a Dask worker on another machine
    would not be the in-process render's bytes; one thread is also the least CPU per frame
    (frame threads cost x264 7 % or more CPU here, and 2-12 % more bytes at the same CRF:
    docs/show.md, "Frame writes"), and the render's writer thread is where it runs.
    """
    if codec == "h264":
        return {"crf": str(crf), "preset": "veryfast", "threads": "1"}
    if codec == "hevc10":
        params = "log-level=error:colorprim=bt709:transfer=bt709:colormatrix=bt709"
        if width < X265_SIMD_MIN_WIDTH:
            params += ":asm=0"
        return {"crf": str(crf), "preset": "veryfast", "x265-params": params}
    return {"profile": "3"}  # ProRes 422 HQ


class VideoWriter:
    """Append (H, W, 3) uint8 sRGB frames; ``close`` finishes the file and renames it."""

    def __init__(self, path: str | Path, width: int, height: int, fps: float, codec: str = "h264", crf: int = 18,
                 metadata: dict[str, str] | None = None):
        import av

        if codec not in CODECS:
            raise FormatError(path, "codec", f"expected one of {', '.join(CODECS)}, found {codec!r}")
        encoder, self.pix_fmt, _ = CODECS[codec]
        self.path = Path(path)
        self.tmp = temp_path(self.path, keep_suffix=True)
        # 4:2:0 and 4:2:2 need even sizes: pad the last row/column by repeating it
        self.width, self.height = width + width % 2, height + height % 2
        self.count = 0
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.container = av.open(str(self.tmp), "w")
            rate = fps_fraction(fps)
            self.stream = self.container.add_stream(encoder, rate=rate)
            self.stream.width, self.stream.height = self.width, self.height
            self.stream.pix_fmt = self.pix_fmt
            self.stream.time_base = 1 / rate
            ctx = self.stream.codec_context
            ctx.color_primaries = ctx.color_trc = ctx.colorspace = _BT709
            ctx.color_range = 1  # MPEG (limited)
            self.stream.options = encoder_options(codec, crf, self.width)
            for k, v in (metadata or {}).items():
                self.container.metadata[k] = v
        except (OSError, av.FFmpegError) as err:
            remove_quietly(self.tmp)  # the folder may not be one (ENOTDIR)
            raise FormatError(self.path, None, f"cannot open video for writing: {err}") from None

    def write(self, rgb8: np.ndarray, repeat: int = 1) -> None:
        """Append the picture ``repeat`` times (a hold), converted to Y'CbCr once."""
        import av
        from av.video.reformatter import ColorRange, Colorspace

        img = np.ascontiguousarray(rgb8, dtype=np.uint8)
        if img.shape[0] != self.height or img.shape[1] != self.width:
            img = np.pad(img, ((0, self.height - img.shape[0]), (0, self.width - img.shape[1]), (0, 0)), mode="edge")
        frame = av.VideoFrame.from_ndarray(img, format="rgb24")
        frame = frame.reformat(format=self.pix_fmt, src_colorspace=Colorspace.ITU709,
                               dst_colorspace=Colorspace.ITU709, dst_color_range=ColorRange.MPEG)
        # some encoders (ProRes) take the tags from each frame rather than the stream
        frame.color_primaries = frame.color_trc = frame.colorspace = _BT709
        try:
            for _ in range(repeat):
                frame.pts = self.count  # the encoder takes its own reference at each send
                self.count += 1
                for packet in self.stream.encode(frame):
                    self.container.mux(packet)
        except (OSError, av.FFmpegError) as err:
            self.abort()
            raise FormatError(self.path, None, f"cannot write video: {err}") from None
        except BaseException:  # Ctrl-C: a movie cut off mid-frame is no use; its temp goes
            self.abort()
            raise

    def close(self) -> Path:
        """Flush the encoder and rename the file into place; on any failure (Ctrl-C
        included) the temp file is removed."""
        import av

        try:
            for packet in self.stream.encode(None):
                self.container.mux(packet)
            self.container.close()
            os.replace(self.tmp, self.path)
        except (OSError, av.FFmpegError) as err:
            self.abort()
            raise FormatError(self.path, None, f"cannot write video: {err}") from None
        except BaseException:
            self.abort()
            raise
        return self.path

    def abort(self) -> None:
        try:
            self.container.close()
        except Exception:  # noqa: BLE001 - closing a broken file; the temp goes anyway
            pass
        self.tmp.unlink(missing_ok=True)


def _stream_params(s) -> tuple:
    """What must be equal for segments' packets to play as one stream."""
    ctx = s.codec_context
    return (ctx.name, ctx.width, ctx.height, ctx.pix_fmt, bytes(ctx.extradata or b""))


def join_segments(segments: list[tuple[Path, int]], path: str | Path, fps: float,
                  metadata: dict[str, str] | None = None) -> Path:
    """One movie from ``segments`` ((file, frames) in play order, each from a
    :class:`VideoWriter` with the same codec, size and settings) by remuxing their
    packets: segment k's timestamps shifted by the frames before it, so frame i of the
    result has ``pts = i`` frames in a ``1 / fps`` time base, as one writer would give.
    Nothing is decoded or re-encoded (a 150-frame hold stays its key frame and 149 tiny
    repeats). Written to a temp file and renamed; a segment whose packet count is not its
    frame count, or that another encoder setting made, is a :class:`FormatError`."""
    import av

    path = Path(path)
    if not segments:
        raise FormatError(path, None, "no segments to join")
    rate = fps_fraction(fps)
    tmp = temp_path(path, keep_suffix=True)
    out = None
    try:
        with reading_movie(Path(segments[0][0])), av.open(str(segments[0][0])) as first:
            template = _video_stream(first, Path(segments[0][0]))
            params = _stream_params(template)
            out = av.open(str(tmp), "w")
            stream = out.add_stream_from_template(template)
        stream.time_base = 1 / rate
        for k, v in (metadata or {}).items():
            out.metadata[k] = v
        done = 0
        for seg, frames in segments:
            seg = Path(seg)
            with reading_movie(seg), av.open(str(seg)) as c:
                s = _video_stream(c, seg)
                if _stream_params(s) != params:
                    raise FormatError(seg, None, f"encoded with other settings than {segments[0][0]} "
                                                 f"({_stream_params(s)[:4]} against {params[:4]}): render it again")
                shift = Fraction(done) / rate / s.time_base  # the frames before, in this file's ticks
                if shift.denominator != 1:
                    raise FormatError(seg, None, f"time base {s.time_base} does not hold frames of 1/{rate} s")
                count = 0
                for packet in c.demux(s):
                    if packet.size == 0 and packet.pts is None:  # the demuxer's flush packet
                        continue
                    packet.pts += int(shift)
                    packet.dts += int(shift)
                    packet.stream = stream
                    out.mux(packet)
                    count += 1
            if count != frames:
                raise FormatError(seg, None, f"expected {frames} frames, found {count} packets: render it again")
            done += frames
        out.close()
        out = None
        os.replace(tmp, path)
    except (OSError, av.FFmpegError) as err:
        raise FormatError(path, None, f"cannot write video: {getattr(err, 'strerror', None) or err}") from None
    finally:
        if out is not None:
            try:
                out.close()
            except Exception:  # noqa: BLE001 - closing a broken file; the temp goes anyway
                pass
        if tmp.exists():
            tmp.unlink(missing_ok=True)
    return path


@contextmanager
def reading_movie(path: Path):
    """Every way FFmpeg (through PyAV) fails on a broken or hostile movie, as one FormatError.

    PyAV raises its FFmpeg errors (InvalidDataError, EOFError, MemoryError,
    DecoderNotFoundError...), OSError, and UnicodeDecodeError for metadata
    that is not UTF-8; its ``ValueError`` for a stream it cannot set up.
    """
    import av

    try:
        yield
    except av.FFmpegError as err:
        reason = getattr(err, "strerror", None) or str(err)
        raise FormatError(path, None, f"cannot read movie: {reason}") from None
    except UnicodeDecodeError:
        raise FormatError(path, None, "cannot read movie: its metadata is not UTF-8 text") from None
    except (OSError, ValueError) as err:
        raise FormatError(path, None, f"cannot read movie: {getattr(err, 'strerror', None) or err}") from None


def _video_stream(c, path: Path):
    if not c.streams.video:
        raise FormatError(path, None, "no video stream in the file")
    return c.streams.video[0]


def _rate(s) -> float | None:
    """The stream's frame rate in frames/s, or None where the file gives none that is usable."""
    for rate in (s.average_rate, s.guessed_rate, s.base_rate):
        if rate is not None and rate > 0 and math.isfinite(float(rate)):
            return float(rate)
    return None


def probe_video(path: str | Path) -> dict:
    """Frame count (decoded), rate, duration and stream tags of a video file (for tests and checks)."""
    import av

    path = Path(path)
    with reading_movie(path), av.open(str(path)) as c:
        s = _video_stream(c, path)
        frames = 0
        for _ in c.decode(s):
            frames += 1
            limits.check("max_media_frames", frames, path, None, f"a movie of more than {frames - 1} frames")
        rate = _rate(s)
        if rate is None:
            raise FormatError(path, None, "the video stream gives no frame rate")
        ctx = s.codec_context
        duration = float(s.duration * s.time_base) if s.duration and s.time_base else frames / rate
        return {"frames": frames, "fps": rate, "codec": ctx.name, "duration_s": duration,
                "pix_fmt": ctx.pix_fmt, "width": ctx.width, "height": ctx.height,
                "color_primaries": ctx.color_primaries, "color_trc": ctx.color_trc, "colorspace": ctx.colorspace}


MEDIA_MAX_SIZE = 512


class MediaGobo:
    """A projector's picture as a gobo: a movie frame by show time, or a still.

    The picture is letterboxed into a square (the gobo's square spans the
    beam, so the picture keeps its aspect ratio) and scaled to at most
    ``MEDIA_MAX_SIZE``. Frames are decoded forwards; going back re-opens the
    file. A picture is known to the venue by the gobo name
    :meth:`gobo_key` returns, decoded when the kernel asks for that name
    (``venue.gobo_sources``); only the latest few pictures stay decoded.
    """

    def __init__(self, fixture: str, path: Path, venue, loop: bool = True, start_s: float = 0.0):
        import av

        self.fixture, self.path, self.venue, self.loop, self.start_s = fixture, Path(path), venue, loop, start_s
        self.is_movie = False
        self._keys: list[str] = []
        self._cache: dict = {}
        try:
            with av.open(str(self.path)) as c:
                if c.streams.video:
                    s = c.streams.video[0]
                    self.rate = _rate(s) or 25.0
                    self.count = s.frames or self._count_frames(c, s)
                    limits.check("max_media_frames", self.count, self.path, None, f"a movie of {self.count} frames")
                    self.is_movie = self.count > 1
        except (av.FFmpegError, OSError, UnicodeDecodeError, ValueError):
            self.count = 1  # not a movie FFmpeg reads: a still, read by OpenImageIO (or refused there)
        if not self.is_movie:
            self.count, self.rate = 1, 1.0
        self._container = None
        self._decoded = -1
        self._last: np.ndarray | None = None

    def _count_frames(self, c, s) -> int:
        count = 0
        for _ in c.decode(s):
            count += 1
            limits.check("max_media_frames", count, self.path, None, f"a movie of more than {count - 1} frames")
        return count

    def frame_index(self, t: float) -> int:
        if not self.is_movie:
            return 0
        i = math.floor((t - self.start_s) * self.rate + 1e-9)
        if i < 0:
            return 0
        return i % self.count if self.loop else min(i, self.count - 1)

    @property
    def prefix(self) -> str:
        return f"media:{self.fixture}:"

    def gobo_key(self, t: float) -> str:
        """The gobo name of the picture at show time ``t`` (decoded when the kernel asks for it)."""
        self.venue.gobo_sources[self.prefix] = self._load
        return f"{self.prefix}{self.frame_index(t)}"

    def _load(self, name: str):
        """The picture for a gobo name; the last few stay decoded (memory stays bounded)."""
        if name not in self._cache:
            self._cache[name] = self._image(int(name[len(self.prefix):]))
            self._keys.append(name)
            while len(self._keys) > 8:
                self._cache.pop(self._keys.pop(0), None)
        return self._cache[name]

    def _image(self, i: int):
        import torch

        if not self.is_movie:
            from showrender.formats.display_image import read_image

            rgb = read_image(self.path)
            rgb = rgb[:, :, :3] if rgb.shape[2] >= 3 else np.repeat(rgb[:, :, :1], 3, axis=2)
        else:
            rgb = self._decode(i).astype(np.float32) / 255.0
            rgb = _srgb_to_linear(rgb)
        return torch.from_numpy(_letterbox(rgb, MEDIA_MAX_SIZE))

    def _decode(self, i: int) -> np.ndarray:
        import av

        with reading_movie(self.path):
            if self._container is None or i < self._decoded:
                if self._container is not None:
                    self._container.close()
                self._container = av.open(str(self.path))
                self._frames = self._container.decode(_video_stream(self._container, self.path))
                self._decoded = -1
            while self._decoded < i:
                try:
                    frame = next(self._frames)
                except StopIteration:
                    break
                limits.check("max_image_pixels", frame.width * frame.height, self.path, None,
                             f"a {frame.width} x {frame.height} movie frame")
                self._last = frame.to_ndarray(format="rgb24")
                self._decoded += 1
        if self._last is None:
            raise FormatError(self.path, None, "no video frame could be decoded")
        return self._last


def _srgb_to_linear(x: np.ndarray) -> np.ndarray:
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).astype(np.float32)


def _letterbox(rgb: np.ndarray, limit: int) -> np.ndarray:
    import torch

    h, w = rgb.shape[:2]
    side = max(h, w)
    size = min(limit, side)
    t = torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1)[None]
    nh, nw = max(1, round(h * size / side)), max(1, round(w * size / side))
    t = torch.nn.functional.interpolate(t, size=(nh, nw), mode="bilinear", antialias=True, align_corners=False)[0]
    out = np.zeros((size, size, 3), dtype=np.float32)
    y, x = (size - nh) // 2, (size - nw) // 2
    out[y:y + nh, x:x + nw] = t.permute(1, 2, 0).numpy()
    return out


def _writers(suffix: str) -> str:
    return ", ".join(f"render --codec {name}" for name, (_, _, ext) in CODECS.items() if ext == suffix)


# The writers listed are the ones `render` uses (CODECS, by container); every
# container here is also read, as a projector's media.
registry("video").register(Format(
    "mp4", f"show movies out: H.264 yuv420p / HEVC 10-bit, BT.709 ({_writers('.mp4')}); projector media in",
    (".mp4",), read=probe_video, write=VideoWriter))
registry("video").register(Format(
    "mov", f"show movies out: ProRes 422 HQ 10-bit, BT.709 ({_writers('.mov')}); projector media in",
    (".mov",), read=probe_video, write=VideoWriter))
registry("video").register(Format("mkv", "projector media in (any video FFmpeg decodes)", (".mkv",), read=probe_video))
