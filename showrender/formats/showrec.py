"""showrec: showrender's native DMX recording (``.showrec``), version 1.0.

Append-only blocks, each self-contained, zlib-compressed and checksummed,
so that a recorder killed at any instant leaves a file that reads back up
to its last complete block; an index of the blocks closes a cleanly
finished file, and a file without one (a crash) is indexed by walking the
block headers alone. docs/timeline.md gives the layout byte by byte;
the constants below are that layout.

All integers are little-endian. ``uv`` is an unsigned LEB128 varint,
``sv`` a zigzag-encoded signed one.
"""

from __future__ import annotations

import heapq
import json
import os
import re
import struct
import time
import zlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable, Iterator

from showrender.errors import FormatError, NotMine
from showrender.formats.atomic import remove_quietly, temp_path
from showrender.formats.registry import Format, registry
from showrender.formats.limits import limit, over
from showrender.model.timeline import (
    MAX_SLOTS,
    SACN_SOURCE_TIMEOUT_US,
    Count,
    DmxState,
    Frame,
    Gap,
    Timeline,
    TimelineSummary,
    merge_state,
    sacn_source_names,
)

MAGIC = b"SHOWREC\0"
VERSION = (1, 0)
COMPRESSION_ZLIB = 1
# magic, major, minor, compression, start_unix_us, meta length
FILE_HEAD = struct.Struct("<8sHHIqI")
BLOCK_MAGIC = b"SRBK"
# magic, block number, first t, last t, records, stored len, raw len,
# payload crc, universe count, reserved
BLOCK_HEAD = struct.Struct("<4sIqqIIIIHH")
INDEX_MAGIC = b"SRIX"
INDEX_HEAD = struct.Struct("<4sIII")  # magic, entries, payload len, payload crc
INDEX_ENTRY = struct.Struct("<QqqIH")  # offset, first t, last t, records, universes
TRAILER = struct.Struct("<QI4s")  # index offset, crc of the offset, magic
TRAILER_MAGIC = b"SREN"
# The summary section (version 1.0 readers skip it: it lies between the last block and the
# index): magic, payload length, payload CRC; the payload (UTF-8 JSON, the summary's
# accumulators); then the payload length again and an end magic, so a reader finds its
# start from the index offset.
SUMMARY_MAGIC, SUMMARY_END = b"SRSM", b"SRSE"
SUMMARY_HEAD = struct.Struct("<4sII")
SUMMARY_FOOT = struct.Struct("<I4s")
CRC = struct.Struct("<I")

REC_STREAM, REC_FULL, REC_DELTA, REC_GAP, REC_COUNT = 1, 2, 3, 4, 5
HAS_PRIORITY, HAS_SEQUENCE = 0x01, 0x02
# A run of fewer unchanged slots than this is stored inside the delta run:
# a new run costs two varints.
_JOIN_BELOW = 3
_CHANGED = re.compile(rb"[^\x00]+")
_UINT32_MAX = 2**32 - 1
_INT64 = (-(2**63), 2**63 - 1)


# --- varints ---------------------------------------------------------------

def _uv(out: bytearray, v: int) -> None:
    while v >= 0x80:
        out.append((v & 0x7F) | 0x80)
        v >>= 7
    out.append(v)


def _sv(out: bytearray, v: int) -> None:
    _uv(out, (v << 1) if v >= 0 else ((-v) << 1) - 1)


# --- writing ---------------------------------------------------------------

class ShowrecWriter:
    """Appends a recording to ``path`` block by block.

    Records are buffered and written as one block when the buffer holds
    ``block_span_us`` of show time or ``block_bytes`` of records, or when
    its oldest record has waited ``flush_interval_s`` of wall-clock time
    (checked on every add and on :meth:`tick`, which a live recorder calls
    while idle; :meth:`flush_due` says when that will be). The age of the
    oldest record, not the time since the last flush, is what a kill loses. With ``fsync`` each block also reaches the disk,
    for power cuts; without it a killed process still loses nothing that
    was flushed. :meth:`close` writes the index.
    """

    def __init__(
        self,
        path: str | Path,
        meta: dict[str, str] | None = None,
        start_unix_us: int = 0,
        flush_interval_s: float | None = 0.5,
        block_span_us: int = 2_000_000,
        block_bytes: int = 256 * 1024,
        fsync: bool = False,
        clock=time.monotonic,
        exclusive: bool = False,
    ):
        self.path = Path(path)
        self.flush_interval_s = flush_interval_s
        self.block_span_us = block_span_us
        self.block_bytes = block_bytes
        self.fsync = fsync
        self._clock = clock
        # exclusive: refuse to replace a file already there (a recording)
        self._file = open(self.path, "xb" if exclusive else "wb")
        meta_bytes = json.dumps(meta or {}, sort_keys=True).encode()
        head = FILE_HEAD.pack(MAGIC, *VERSION, COMPRESSION_ZLIB, start_unix_us, len(meta_bytes)) + meta_bytes
        try:
            self._file.write(head + CRC.pack(zlib.crc32(head)))
            self._sync()
        except BaseException:
            self._file.close()
            raise
        self._index: list[tuple[int, int, int, int, tuple[int, ...]]] = []
        # what `timeline info` reports, gathered as frames are written (close() stores it)
        self._summary = TimelineSummary()
        self._new_block()
        self.closed = False

    # a block's state: its records, stream table and per-stream last frame
    def _new_block(self) -> None:
        self._raw = bytearray()
        self._records = 0
        self._first_t: int | None = None
        self._last_t = 0
        self._prev_t = 0
        self._streams: dict[tuple[int, int, str], int] = {}
        self._prev_slots: dict[int, bytes] = {}
        self._universes: set[int] = set()
        self._oldest: float | None = None  # wall clock of the first buffered record

    @property
    def bytes_written(self) -> int:
        return self._file.tell()

    def _stamp(self, t_us: int) -> int:
        if not _INT64[0] <= t_us <= _INT64[1]:
            raise ValueError(f"time {t_us} us does not fit the format's 64 bits")
        if self._oldest is None:
            self._oldest = self._clock()
        if self._first_t is None:
            # the first record of a block carries its absolute time
            self._first_t = self._last_t = t_us
            self._prev_t = 0
        dt = t_us - self._prev_t
        self._prev_t = t_us
        self._first_t = min(self._first_t, t_us)
        self._last_t = max(self._last_t, t_us)
        self._records += 1
        return dt

    def add_frame(self, f: Frame) -> None:
        if len(f.slots) > MAX_SLOTS:
            raise ValueError(f"frame has {len(f.slots)} slots, at most {MAX_SLOTS}")
        if not 0 <= f.universe <= _UINT32_MAX:
            raise ValueError(f"universe {f.universe} does not fit the format's 32 bits")
        raw = self._raw
        key = (f.universe, f.start_code, f.source)
        sid = self._streams.get(key)
        if sid is None:
            sid = self._streams[key] = len(self._streams)
            src = f.source.encode()
            raw.append(REC_STREAM)
            _uv(raw, sid)
            _uv(raw, f.universe)
            raw.append(f.start_code & 0xFF)
            _uv(raw, len(src))
            raw += src
            self._universes.add(f.universe)
        prev = self._prev_slots.get(sid)
        dt = self._stamp(f.t_us)
        flags = (HAS_PRIORITY if f.priority is not None else 0) | (HAS_SEQUENCE if f.sequence is not None else 0)
        slots = f.slots
        full = prev is None or len(prev) != len(slots)
        # Both record kinds start alike: kind, time step, stream, flags, then
        # the optional sACN priority and sequence.
        raw.append(REC_FULL if full else REC_DELTA)
        _sv(raw, dt)
        _uv(raw, sid)
        raw.append(flags)
        if f.priority is not None:
            raw.append(f.priority)
        if f.sequence is not None:
            raw.append(f.sequence)
        if full:
            _uv(raw, len(slots))
            raw += slots
        else:
            if prev == slots:
                raw.append(0)
            else:
                n = len(slots)
                xor = (int.from_bytes(prev, "big") ^ int.from_bytes(slots, "big")).to_bytes(n, "big")
                runs: list[list[int]] = []
                for m in _CHANGED.finditer(xor):
                    s, e = m.span()
                    if runs and s - runs[-1][1] < _JOIN_BELOW:
                        runs[-1][1] = e
                    else:
                        runs.append([s, e])
                _uv(raw, len(runs))
                pos = 0
                for s, e in runs:
                    _uv(raw, s - pos)
                    _uv(raw, e - s)
                    raw += slots[s:e]
                    pos = e
        self._prev_slots[sid] = slots
        # the frame as a reader will decode it (the START code is stored in one byte)
        self._summary.add_frame(f if 0 <= f.start_code <= 0xFF else replace(f, start_code=f.start_code & 0xFF))
        self._after_add()

    def add_gap(self, g: Gap) -> None:
        raw = self._raw
        raw.append(REC_GAP)
        _sv(raw, self._stamp(g.start_us))
        _uv(raw, max(0, g.end_us - g.start_us))
        _uv(raw, 0 if g.universe is None else g.universe + 1)
        reason = g.reason.encode()
        _uv(raw, len(reason))
        raw += reason
        self._summary.add_gap(Gap(g.start_us, g.start_us + max(0, g.end_us - g.start_us), g.universe, g.reason))
        self._after_add()

    def add_count(self, c: Count) -> None:
        raw = self._raw
        raw.append(REC_COUNT)
        _sv(raw, self._stamp(c.t_us))
        _uv(raw, 0 if c.universe is None else c.universe + 1)
        _uv(raw, c.n)
        name = c.name.encode()
        _uv(raw, len(name))
        raw += name
        self._summary.add_count(c)
        self._after_add()

    def _after_add(self) -> None:
        if (len(self._raw) >= self.block_bytes
                or self._last_t - (self._first_t or 0) >= self.block_span_us):
            self.flush()
        else:
            self.tick()

    def flush_due(self) -> float | None:
        """Seconds until the buffered records must be flushed (0 if now), None if nothing waits."""
        if self.flush_interval_s is None or self._oldest is None:
            return None
        return max(0.0, self._oldest + self.flush_interval_s - self._clock())

    def tick(self) -> None:
        """Flush if the oldest buffered record has waited ``flush_interval_s``."""
        if self.flush_due() == 0.0:
            self.flush()

    def flush(self) -> None:
        """Write the buffered records as one block (nothing if empty)."""
        if not self._records:
            return
        stored = zlib.compress(bytes(self._raw), 6)
        universes = tuple(sorted(self._universes))
        offset = self._file.tell()
        head = BLOCK_HEAD.pack(
            BLOCK_MAGIC, len(self._index), self._first_t, self._last_t, self._records,
            len(stored), len(self._raw), zlib.crc32(stored), len(universes), 0,
        ) + struct.pack(f"<{len(universes)}I", *universes)
        # One write per block: a kill leaves either the block or a torn tail.
        self._file.write(head + CRC.pack(zlib.crc32(head)) + stored)
        self._sync()
        self._index.append((offset, self._first_t, self._last_t, self._records, universes))
        self._new_block()

    def _sync(self) -> None:
        self._file.flush()
        if self.fsync:
            os.fsync(self._file.fileno())

    def close(self) -> None:
        """Flush, write the index and close; on a write error (a full disk)
        the file is closed all the same, holding every block written before,
        and the error is raised."""
        if self.closed:
            return
        try:
            self._write_index()
        finally:
            self.closed = True
            try:
                self._file.close()
            except OSError:
                pass  # the error that matters was raised by the write

    def _write_summary(self) -> None:
        """The summary section (module constants), when the frames came in time order per
        universe (else a reader summarises the decoded frames) and it is small enough."""
        if not self._summary.ordered:
            return
        payload = json.dumps(self._summary.to_state(), separators=(",", ":")).encode()
        if len(payload) > limit("max_showrec_meta_bytes"):
            return  # a recording of a great many silences: the readers count them instead
        self._file.write(SUMMARY_HEAD.pack(SUMMARY_MAGIC, len(payload), zlib.crc32(payload)) + payload
                         + SUMMARY_FOOT.pack(len(payload), SUMMARY_END))

    def _write_index(self) -> None:
        self.flush()
        self._write_summary()
        payload = bytearray()
        for offset, first, last, records, universes in self._index:
            payload += INDEX_ENTRY.pack(offset, first, last, records, len(universes))
            payload += struct.pack(f"<{len(universes)}I", *universes)
        offset = self._file.tell()
        self._file.write(INDEX_HEAD.pack(INDEX_MAGIC, len(self._index), len(payload), zlib.crc32(payload)) + payload)
        off = struct.pack("<Q", offset)
        self._file.write(TRAILER.pack(offset, zlib.crc32(off), TRAILER_MAGIC))
        self._sync()

    def __enter__(self) -> "ShowrecWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# --- reading ---------------------------------------------------------------

@dataclass(frozen=True)
class BlockInfo:
    """Where one block is and what it holds (from the index or its header)."""

    offset: int
    first_us: int
    last_us: int
    records: int
    universes: tuple[int, ...]


class ShowrecReader:
    """Random access to a ``.showrec`` file.

    Opening reads the file header and the index (or, for a file that was
    never closed, every block header, skipping the payloads). Frames are
    decoded block by block on demand; ``decoded_blocks`` counts how many
    were, so seeking can be checked not to read the whole file.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.warnings: list[str] = []
        self.decoded_blocks = 0
        self._file = open(self.path, "rb")
        try:
            self._read_header()
            indexed = self._read_index()
            #: False for a file the recorder never closed (killed, power cut, still recording)
            self.closed_cleanly = indexed is not None
            self.blocks = indexed if indexed is not None else self._scan_blocks()
            if not self.closed_cleanly:
                self.warnings.append(self._not_closed_note())
        except BaseException:
            self._file.close()
            raise

    def close(self) -> None:
        self._file.close()

    def _not_closed_note(self) -> str:
        records = sum(b.records for b in self.blocks)
        span = (max(b.last_us for b in self.blocks) - min(b.first_us for b in self.blocks)) / 1e6 if self.blocks else 0.0
        return (f"{self.path}: not closed cleanly (no index: the recorder was killed, lost power or is still "
                f"recording); it holds {len(self.blocks)} complete blocks, {records} records, {span:.3f} s, "
                f"read from the block headers")

    def __enter__(self) -> "ShowrecReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _error(self, field: str, msg: str) -> FormatError:
        return FormatError(self.path, field, msg)

    def _read_header(self) -> None:
        f = self._file
        head = f.read(FILE_HEAD.size)
        if len(head) < 8 or head[:8] != MAGIC:
            raise NotMine()
        if len(head) < FILE_HEAD.size:
            raise self._error("header", "file ends inside the header")
        _, major, minor, compression, start, meta_len = FILE_HEAD.unpack(head)
        self._size = os.fstat(f.fileno()).st_size
        if major != VERSION[0]:
            raise self._error("header.version", f"version {major}.{minor}; this showrender reads {VERSION[0]}.x")
        if compression != COMPRESSION_ZLIB:
            raise self._error("header.compression", f"expected 1 (zlib), found {compression}")
        if meta_len > self._size - FILE_HEAD.size - CRC.size:
            raise self._error("header.meta", f"metadata of {meta_len:,} bytes runs past the end of the "
                              f"{self._size:,}-byte file")
        if meta_len > limit("max_showrec_meta_bytes"):
            raise self._error("header.meta", over("max_showrec_meta_bytes", f"metadata of {meta_len:,} bytes"))
        meta_bytes = f.read(meta_len)
        crc = f.read(4)
        if len(meta_bytes) < meta_len or len(crc) < 4:
            raise self._error("header", "file ends inside the header")
        if CRC.unpack(crc)[0] != zlib.crc32(head + meta_bytes):
            raise self._error("header.crc", "header checksum does not match")
        try:
            meta = json.loads(meta_bytes.decode())
        except (UnicodeDecodeError, ValueError) as err:
            raise self._error("header.meta", f"expected a JSON object, found invalid JSON ({err})") from None
        if not isinstance(meta, dict):
            raise self._error("header.meta", f"expected a JSON object, found {type(meta).__name__}")
        self.version = (major, minor)
        self.meta = {str(k): str(v) for k, v in meta.items()}
        self.meta["format"] = "showrec"
        if start:
            self.meta["start_unix_us"] = str(start)
        self._data_start = f.tell()

    def _read_index(self) -> list[BlockInfo] | None:
        """The blocks listed by the index of a cleanly closed file; None
        (block headers are read instead) when there is none or it does not
        check out. Every length and offset in it is checked against the
        file's size before it is used."""
        f = self._file
        self._index_offset: int | None = None
        if self._size - self._data_start < TRAILER.size + INDEX_HEAD.size:
            return None
        f.seek(self._size - TRAILER.size)
        offset, crc, magic = TRAILER.unpack(f.read(TRAILER.size))
        if magic != TRAILER_MAGIC or crc != zlib.crc32(struct.pack("<Q", offset)):
            return None
        index_end = self._size - TRAILER.size
        if not self._data_start <= offset <= index_end - INDEX_HEAD.size:
            return None
        f.seek(offset)
        magic, count, length, crc = INDEX_HEAD.unpack(f.read(INDEX_HEAD.size))
        damaged = f"{self.path}: index: damaged, block headers read instead"
        if magic != INDEX_MAGIC or length != index_end - offset - INDEX_HEAD.size:
            self.warnings.append(damaged)
            return None
        payload = f.read(length)
        if zlib.crc32(payload) != crc:
            self.warnings.append(damaged)
            return None
        blocks, pos = [], 0
        prev_end = self._data_start
        try:
            for _ in range(count):
                off, first, last, records, nu = INDEX_ENTRY.unpack_from(payload, pos)
                pos += INDEX_ENTRY.size
                universes = struct.unpack_from(f"<{nu}I", payload, pos)
                pos += 4 * nu
                # blocks lie in file order between the header and the index
                head_end = off + BLOCK_HEAD.size + 4 * nu + 4
                if off < prev_end or head_end > offset or first > last:
                    raise ValueError(f"entry for offset {off} outside the blocks")
                prev_end = head_end
                blocks.append(BlockInfo(off, first, last, records, universes))
            if pos != length:
                raise ValueError("entries do not fill the index")
        except (struct.error, ValueError):
            self.warnings.append(damaged)
            return None
        self._index_offset = offset
        return blocks

    def _scan_blocks(self) -> list[BlockInfo]:
        """Index a file by its block headers; stop at a torn tail."""
        f = self._file
        blocks: list[BlockInfo] = []
        pos = self._data_start
        while pos < self._size:
            f.seek(pos)
            head = f.read(BLOCK_HEAD.size)
            if head[:4] == INDEX_MAGIC:
                break
            info = self._parse_block_head(pos, head)
            if info is None:
                nxt = self._resync(pos + 1)
                what = "truncated block" if nxt is None else "damaged block"
                self.warnings.append(
                    f"{self.path}: offset {pos}: {what} ignored (the recording was not closed cleanly"
                    + (")" if nxt is None else f"; reading resumes at offset {nxt})"))
                if nxt is None:
                    break
                pos = nxt
                continue
            blocks.append(info[0])
            pos = info[1]
        return blocks

    def _parse_block_head(self, pos: int, head: bytes) -> tuple[BlockInfo, int] | None:
        if len(head) < BLOCK_HEAD.size or head[:4] != BLOCK_MAGIC:
            return None
        _, _, first, last, records, stored, _raw, _crc, nu, _ = BLOCK_HEAD.unpack(head)
        rest = self._file.read(4 * nu + 4)
        if len(rest) < 4 * nu + 4:
            return None
        if CRC.unpack(rest[-4:])[0] != zlib.crc32(head + rest[:-4]):
            return None
        end = pos + BLOCK_HEAD.size + len(rest) + stored
        if end > self._size:
            return None
        universes = struct.unpack(f"<{nu}I", rest[:-4])
        return BlockInfo(pos, first, last, records, universes), end

    def _resync(self, pos: int) -> int | None:
        """The offset of the next block header that checks out, if any."""
        f = self._file
        while pos < self._size:
            f.seek(pos)
            chunk = f.read(1 << 16)
            if not chunk:
                return None
            i = chunk.find(BLOCK_MAGIC)
            if i < 0:
                pos += max(1, len(chunk) - 3)
                continue
            cand = pos + i
            f.seek(cand)
            if self._parse_block_head(cand, f.read(BLOCK_HEAD.size)) is not None:
                return cand
            pos = cand + 1
        return None

    def read_block(self, info: BlockInfo) -> tuple[list[Frame], list[Gap], list[Count]]:
        """Decode one block; a damaged one gives a warning and nothing.

        The header is checked (magic, CRC) and its stored length against
        the file's size before the payload is read, and the payload is
        inflated to at most its declared raw length, itself under
        ``max_showrec_block_bytes``: a block cannot make the reader allocate
        more than the limit, whatever its bytes say.
        """
        got = self._payload(info)
        if got is None:
            return [], [], []
        raw, records, where = got
        try:
            return _decode_records(raw, records)
        except (ValueError, UnicodeDecodeError) as err:
            self.warnings.append(f"{self.path}: {where}: {err}; block skipped")
            return [], [], []

    def _stored_block(self, info: BlockInfo) -> tuple[bytes, int, int, str] | None:
        """One block's stored (compressed) payload, its raw length, record count and a name
        for messages, with its header and payload checksums checked and every length
        against the file's size; None (with a warning) for a damaged block."""
        self.decoded_blocks += 1
        f = self._file
        f.seek(info.offset)
        head = f.read(BLOCK_HEAD.size)
        where = f"block at offset {info.offset}"
        if len(head) < BLOCK_HEAD.size or head[:4] != BLOCK_MAGIC:
            self.warnings.append(f"{self.path}: {where}: no block header there, block skipped")
            return None
        (_, number, _, _, records, stored, raw_len, crc, nu, _) = BLOCK_HEAD.unpack(head)
        rest = f.read(4 * nu + 4)
        where = f"block {number} at offset {info.offset}"
        if len(rest) < 4 * nu + 4 or CRC.unpack(rest[-4:])[0] != zlib.crc32(head + rest[:-4]):
            self.warnings.append(f"{self.path}: {where}: header checksum does not match, block skipped")
            return None
        if stored > self._size - f.tell():
            self.warnings.append(f"{self.path}: {where}: payload of {stored:,} bytes runs past the end "
                                 f"of the file, block skipped")
            return None
        if raw_len > limit("max_showrec_block_bytes"):
            raise self._error(where, over("max_showrec_block_bytes", f"a block of {raw_len:,} bytes decompressed"))
        payload = f.read(stored)
        if zlib.crc32(payload) != crc:
            self.warnings.append(f"{self.path}: {where}: checksum does not match, block skipped")
            return None
        return payload, raw_len, records, where

    def _payload(self, info: BlockInfo) -> tuple[bytes, int, str] | None:
        """One block's checked, inflated payload, its record count and a name for messages;
        None (with a warning) for a damaged block (:meth:`read_block`)."""
        got = self._stored_block(info)
        if got is None:
            return None
        payload, raw_len, records, where = got
        try:
            inflate = zlib.decompressobj()
            raw = inflate.decompress(payload, raw_len + 1)
            if len(raw) != raw_len or not inflate.eof:
                raise ValueError(f"does not inflate to the {raw_len} bytes its header says")
        except (zlib.error, ValueError) as err:
            self.warnings.append(f"{self.path}: {where}: {err}; block skipped")
            return None
        return raw, records, where

    def iter_blocks(self, start_us: int | None = None, end_us: int | None = None
                    ) -> Iterator[tuple[list[Frame], list[Gap], list[Count]]]:
        for info in self.blocks:
            if start_us is not None and info.last_us < start_us:
                continue
            if end_us is not None and info.first_us > end_us:
                continue
            yield self.read_block(info)

    def iter_frames(self, start_us: int | None = None, end_us: int | None = None) -> Iterator[Frame]:
        """Frames with ``start_us <= t_us <= end_us``, in recorded order."""
        for frames, _, _ in self.iter_blocks(start_us, end_us):
            for fr in frames:
                if (start_us is None or fr.t_us >= start_us) and (end_us is None or fr.t_us <= end_us):
                    yield fr

    def state_at(self, t_us: int) -> DmxState:
        """The merged output at ``t_us``, reading only the blocks it needs:
        the block holding ``t_us`` and, going back, enough blocks to find
        every universe recorded so far and cover sACN's 2.5 s source
        timeout."""
        k = -1
        for i, info in enumerate(self.blocks):
            if info.first_us <= t_us:
                k = i
        if k < 0:
            return DmxState(t_us, {}, {})
        wanted: set[int] = set()
        for info in self.blocks[: k + 1]:
            wanted.update(info.universes)
        found: set[int] = set()
        picked: list[list[Frame]] = []
        for i in range(k, -1, -1):
            frames = [fr for fr in self.read_block(self.blocks[i])[0] if fr.t_us <= t_us]
            picked.append(frames)
            found.update(fr.universe for fr in frames if fr.is_levels)
            if found >= wanted and self.blocks[i].first_us <= t_us - SACN_SOURCE_TIMEOUT_US:
                break
        ordered = [fr for frames in reversed(picked) for fr in frames]
        return merge_state(ordered, t_us)

    def iter_time_ordered(self, gaps: list[Gap] | None = None, counts: list[Count] | None = None
                          ) -> Iterator[Frame]:
        """Every frame in time order, decoding blocks lazily (their gap
        markers and counts into ``gaps`` and ``counts`` when given).

        Stamps may go back a little (an imported capture's packets out of
        order), even across blocks: a block is decoded once the merge
        reaches its first stamp and frames wait in a heap until no
        undecoded block can hold an earlier one. Memory: the blocks that
        overlap the current time.
        """
        blocks = sorted(self.blocks, key=lambda b: b.first_us)
        if all(a.last_us <= b.first_us for a, b in zip(blocks, blocks[1:])):
            # blocks that do not overlap in time (every file written whole, and a
            # live recording but for ArtSync's held frames): block by block, no heap
            for info in blocks:
                frames, block_gaps, block_counts = self.read_block(info)
                if gaps is not None:
                    gaps.extend(block_gaps)
                if counts is not None:
                    counts.extend(block_counts)
                frames.sort(key=_frame_time)  # stable: arrival order for equal stamps
                yield from frames
            return
        heap: list[tuple[int, int, Frame]] = []
        order = k = 0
        while k < len(blocks) or heap:
            while k < len(blocks) and (not heap or blocks[k].first_us <= heap[0][0]):
                frames, block_gaps, block_counts = self.read_block(blocks[k])
                if gaps is not None:
                    gaps.extend(block_gaps)
                if counts is not None:
                    counts.extend(block_counts)
                for fr in frames:
                    heapq.heappush(heap, (fr.t_us, order, fr))
                    order += 1
                k += 1
            if heap:
                yield heapq.heappop(heap)[2]

    def summary(self) -> dict:
        """``timeline info``'s data (see :class:`~showrender.model.timeline.TimelineSummary`).

        A file the writer closed carries it in its summary section (the accumulators of
        every frame it wrote, docs/timeline.md): read with the index, after every block's
        header and payload checksums are checked (no payload is inflated). Otherwise (a
        file the recorder never closed, one written before the section existed, a damaged
        block, frames that went back in time as they were written) every frame is decoded
        and summarised in time order, streamed block by block: memory does not grow with
        the recording either way, and the result is the same."""
        names = sacn_source_names(self.meta)
        stored = self._stored_summary()
        if stored is not None and self._blocks_intact():
            return {**stored.result(names), "closed_cleanly": self.closed_cleanly}
        acc = TimelineSummary()
        gaps: list[Gap] = []
        counts: list[Count] = []
        for fr in self.iter_time_ordered(gaps, counts):
            acc.add_frame(fr)
        for g in gaps:
            acc.add_gap(g)
        for c in counts:
            acc.add_count(c)
        return {**acc.result(names), "closed_cleanly": self.closed_cleanly}

    def _stored_summary(self) -> TimelineSummary | None:
        """The summary section just before the index (None: absent or damaged; a damaged one
        is said once in the warnings)."""
        end = self._index_offset
        if end is None or end - self._data_start < SUMMARY_HEAD.size + SUMMARY_FOOT.size:
            return None
        f = self._file
        f.seek(end - SUMMARY_FOOT.size)
        length, magic = SUMMARY_FOOT.unpack(f.read(SUMMARY_FOOT.size))
        if magic != SUMMARY_END:
            return None  # written before the section existed
        start = end - SUMMARY_FOOT.size - length - SUMMARY_HEAD.size
        damaged = f"{self.path}: summary section: damaged, every frame read instead"
        if length > limit("max_showrec_meta_bytes") or start < self._data_start:
            self.warnings.append(damaged)
            return None
        f.seek(start)
        magic, size, crc = SUMMARY_HEAD.unpack(f.read(SUMMARY_HEAD.size))
        payload = f.read(length)
        if magic != SUMMARY_MAGIC or size != length or zlib.crc32(payload) != crc:
            self.warnings.append(damaged)
            return None
        try:
            return TimelineSummary.from_state(json.loads(payload.decode()))
        except (ValueError, KeyError, TypeError, AttributeError, OverflowError):
            self.warnings.append(damaged)
            return None

    def _blocks_intact(self) -> bool:
        """Every block's header and payload checksums hold (read, not inflated); the first
        damage found is left to the frame-by-frame pass, which names it."""
        warned = len(self.warnings)
        for info in self.blocks:
            if self._stored_block(info) is None:
                del self.warnings[warned:]
                return False
        return True

    def timeline(self) -> Timeline:
        tl = Timeline(meta=dict(self.meta))
        for frames, gaps, counts in self.iter_blocks():
            tl.frames += frames
            tl.gaps += gaps
            tl.counts += counts
        tl.frames.sort(key=lambda fr: fr.t_us)
        tl.warnings = list(self.warnings)
        return tl


def _frame_time(f: Frame) -> int:
    return f.t_us


def _uv_at(buf: bytes, pos: int) -> tuple[int, int]:
    """A varint of more than one byte at ``pos``: (value, next position)."""
    shift = v = 0
    while True:
        b = buf[pos]  # IndexError past the end: the caller names it
        pos += 1
        v |= (b & 0x7F) << shift
        if b < 0x80:
            return v, pos
        shift += 7
        if shift > 63:
            raise ValueError("varint longer than 64 bits")


def _text_at(buf: bytes, pos: int, end: int) -> tuple[str, int]:
    """A varint length and that many bytes of UTF-8 at ``pos``: (text, next position).

    IndexError when the text would run past ``end`` (the block's records), as
    :func:`_uv_at` past the buffer: the caller names it.
    """
    size, pos = _uv_at(buf, pos)
    if pos + size > end:
        raise IndexError
    return buf[pos : pos + size].decode(), pos + size


def _decode_records(raw: bytes, records: int) -> tuple[list[Frame], list[Gap], list[Count]]:
    """The records of one decompressed block payload.

    The hot loop of every pass over a recording (the render, the check,
    ``timeline info``): varints of one byte, nearly all of them, are read
    inline and longer ones by :func:`_uv_at`, since a method call per field
    cost half the decode time. Anything that runs past the end of the
    payload is a ValueError.
    """
    buf = raw
    end = len(buf)
    streams: dict[int, tuple[int, int, str]] = {}
    prev: dict[int, bytes] = {}
    frames: list[Frame] = []
    gaps: list[Gap] = []
    counts: list[Count] = []
    append = frames.append
    n = t = pos = 0
    try:
        while pos < end:
            kind = buf[pos]
            pos += 1
            if kind == REC_STREAM:
                sid, pos = _uv_at(buf, pos)
                universe, pos = _uv_at(buf, pos)
                start_code = buf[pos]
                source, pos = _text_at(buf, pos + 1, end)
                streams[sid] = (universe, start_code, source)
                continue
            n += 1
            b = buf[pos]
            if b < 0x80:
                v = b
                pos += 1
            else:
                v, pos = _uv_at(buf, pos)
            t += (v >> 1) if not v & 1 else -((v + 1) >> 1)
            if kind == REC_FULL or kind == REC_DELTA:
                sid = buf[pos]
                if sid < 0x80:
                    pos += 1
                else:
                    sid, pos = _uv_at(buf, pos)
                stream = streams.get(sid)
                if stream is None:
                    raise ValueError(f"frame of undeclared stream {sid}")
                flags = buf[pos]
                pos += 1
                priority = sequence = None
                if flags & HAS_PRIORITY:
                    priority = buf[pos]
                    pos += 1
                if flags & HAS_SEQUENCE:
                    sequence = buf[pos]
                    pos += 1
                if kind == REC_FULL:
                    length, pos = _uv_at(buf, pos)
                    if length > MAX_SLOTS:
                        raise ValueError(f"frame of {length} slots, at most {MAX_SLOTS}")
                    if pos + length > end:
                        raise IndexError
                    slots = buf[pos : pos + length]
                    pos += length
                else:
                    last = prev.get(sid)
                    if last is None:
                        raise ValueError(f"delta frame of stream {sid} before its first full frame")
                    runs = buf[pos]
                    if runs < 0x80:
                        pos += 1
                    else:
                        runs, pos = _uv_at(buf, pos)
                    if runs == 0:
                        slots = last
                    else:
                        out = bytearray(last)
                        size = len(out)
                        at = 0
                        for _ in range(runs):
                            skip = buf[pos]
                            if skip < 0x80:
                                pos += 1
                            else:
                                skip, pos = _uv_at(buf, pos)
                            length = buf[pos]
                            if length < 0x80:
                                pos += 1
                            else:
                                length, pos = _uv_at(buf, pos)
                            at += skip
                            if at + length > size:
                                raise ValueError("delta run past the end of the frame")
                            if pos + length > end:
                                raise IndexError
                            out[at : at + length] = buf[pos : pos + length]
                            pos += length
                            at += length
                        slots = bytes(out)
                prev[sid] = slots
                append(Frame(t, stream[0], slots, stream[1], stream[2], priority, sequence))
            elif kind == REC_GAP:
                length, pos = _uv_at(buf, pos)
                u, pos = _uv_at(buf, pos)
                reason, pos = _text_at(buf, pos, end)
                gaps.append(Gap(t, t + length, None if u == 0 else u - 1, reason))
            elif kind == REC_COUNT:
                u, pos = _uv_at(buf, pos)
                k, pos = _uv_at(buf, pos)
                name, pos = _text_at(buf, pos, end)
                counts.append(Count(t, name, k, None if u == 0 else u - 1))
            else:
                raise ValueError(f"unknown record kind {kind}")
    except IndexError:
        raise ValueError("record runs past the end of the block") from None
    if n != records:
        raise ValueError(f"header says {records} records, found {n}")
    return frames, gaps, counts


def read_showrec(path: str | Path, **_: object) -> Timeline:
    with ShowrecReader(path) as reader:
        return reader.timeline()


def write_showrec(timeline: Timeline, path: str | Path, **_: object) -> None:
    """Write a whole timeline (imports, conversions): block boundaries by
    show time and size only, so the same timeline gives the same bytes.

    Written whole or not at all: to a temp file beside ``path``, renamed
    over it once closed with its index, so a killed import never leaves a
    shorter file that reads as a clean recording.
    """
    path = Path(path)
    meta = {k: v for k, v in timeline.meta.items() if k not in ("start_unix_us", "format")}
    if timeline.meta.get("format", "showrec") != "showrec":
        meta["source_format"] = timeline.meta["format"]
    start = int(timeline.meta.get("start_unix_us", 0) or 0)
    tmp = temp_path(path)
    try:
        with ShowrecWriter(tmp, meta=meta, start_unix_us=start, flush_interval_s=None) as w:
            for _, _, item in sorted(_records(timeline), key=lambda r: (r[0], r[1])):
                if isinstance(item, Frame):
                    w.add_frame(item)
                elif isinstance(item, Gap):
                    w.add_gap(item)
                else:
                    w.add_count(item)
        os.replace(tmp, path)
    except OSError as err:
        remove_quietly(tmp)
        raise FormatError(path, None, f"cannot write: {err.strerror or err}") from None
    except BaseException:
        remove_quietly(tmp)
        raise


def _records(tl: Timeline) -> Iterable[tuple[int, int, Frame | Gap | Count]]:
    n = 0
    for f in tl.frames:
        yield f.t_us, n, f
        n += 1
    for g in tl.gaps:
        yield g.start_us, n, g
        n += 1
    for c in tl.counts:
        yield c.t_us, n, c
        n += 1


FORMAT = registry("timeline").register(Format(
    name="showrec",
    description="showrender native recording (versioned, crash-safe blocks, indexed)",
    extensions=(".showrec",),
    read=read_showrec,
    write=write_showrec,
))
