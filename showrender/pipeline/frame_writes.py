"""A show's frame files written beside the kernel: one writer thread behind a bounded queue.

The kernel (torch, the main thread) renders frame ``n + 1`` while the writer
thread turns frame ``n`` into its files (PNG, EXR) and hands it on to the
movie's encoder thread (``show_render.MovieEncoder``, a second
:class:`WriteAhead`: the display transform and the H.264 frame). Every step
of the writers releases the GIL (OpenImageIO's PNG, OpenEXR's compression,
PyAV's encoder and numpy's table lookup), and none of them starts torch's
intra-op threads, so they cost the kernel no second OpenMP team
(docs/show.md, "Frame writes", has the measured split).

The guarantees of the serial loop hold: the frames' files are written in
order by one thread, so the EXRs and PNGs on disk are always a prefix of the
serial render's, byte for byte, and a movie segment appears whole (renamed
into place when its encoder closes it, which may be while the next unit's
frames are written); a write error stops the writer at that frame, the frames
after it are not written, and the error is raised in the caller's thread
at its next :meth:`WriteAhead.put` or at :meth:`WriteAhead.finish`; on any
other way out (Ctrl-C, a kernel error) :meth:`WriteAhead.abort` lets the
writer finish the frame it is on and stops it before the caller goes on,
so nothing is written after the caller has moved on (the movie's encoder is
stopped after the writer, and its open segments aborted).
"""

from __future__ import annotations

import os
import queue
import threading
import time
from contextlib import contextmanager
from typing import Callable, Generic, TypeVar

Item = TypeVar("Item")

# Frames in flight between the kernel and the writer: 2 lets the kernel run a
# frame ahead while one is written and one waits; a longer queue only holds
# more memory (a 1920x1080 half frame is 12 MB), since writing keeps pace or
# the kernel waits either way. 0 writes in the caller's thread (the serial loop).
WRITE_AHEAD = 2
# Frames in flight between the files' writer and the movie's encoder thread (show_render.MovieEncoder):
# enough for the encoder to lag a unit's end by a hold's repeats (about 0.7 s of x264 at 1280x720,
# 11 fade frames of the files' writer) without holding up the writer, hence the kernel; each is the
# half frame (5.5 MB at 1280x720, 12 MB at 1920x1080).
MOVIE_AHEAD = 12
# OpenEXR's pool while the writer thread writes: the writer's core compresses (one pool
# thread measured no slower than the writer compressing itself, and a larger pool takes
# the kernel's cores); the serial loop keeps one pool thread per core, as before. While
# the kernel waits on the writer (WriteAhead.behind: once the kernel outruns the writes)
# the pool grows to the cores the kernel had (Renderer.exr_threads_behind).
EXR_THREADS_AHEAD = 1
# The deflate level of a frame's EXR (ZIP): 1 instead of OpenEXR's 4 costs a third less
# CPU per 1280x720 fade frame for 1.8 % more bytes (docs/show.md, "Frame writes"); the file
# is the same lossless, standard ZIP EXR, the pixels bit for bit the same.
EXR_ZIP_LEVEL = 1

_STOP = object()


def usable_cores() -> int:
    """The cores this process may run on (its affinity mask, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def kernel_threads(cores: int | None = None) -> int:
    """torch intra-op threads for the kernel while the writer thread runs beside it: one core
    is the writer's, the rest the kernel's (at least one).

    Measured on the 2-core machine (docs/show.md, "Frame writes"): with torch on both cores
    beside the writer, its OpenMP team waits at every barrier for a thread the writer (or
    another process) holds, and a fade frame costs 5-7x the CPU and wall time of the kernel
    on one thread with the writer on the other."""
    return max(1, (usable_cores() if cores is None else cores) - 1)


@contextmanager
def split_threads(torch_threads: int, exr_threads: int):
    """torch's intra-op threads and OpenEXR's pool for the block; torch's count is put back
    after it (OpenEXR's stays: it is only used to write)."""
    import torch

    from showrender.formats.exr import set_threads

    before = torch.get_num_threads()
    if torch_threads != before:
        torch.set_num_threads(torch_threads)
    set_threads(exr_threads)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)


class WriteAhead(Generic[Item]):
    """Runs ``write(item)`` for each item :meth:`put`, in order, on one background thread,
    at most ``depth`` items behind the caller (``depth`` 0: at once, in the caller's thread).

    :meth:`put` and :meth:`finish` return the items whose writes have finished since the
    last call, in order, so the caller reports progress from its own thread.
    """

    def __init__(self, write: Callable[[Item], None], depth: int = WRITE_AHEAD, name: str = "showrender-writer"):
        self.write = write
        self.depth = depth
        self.waited_s = 0.0  # seconds the caller spent waiting on the writer (a full queue, finish())
        self._waiting = False  # the caller is blocked on the writer now
        self.error: BaseException | None = None
        self._done: list[Item] = []
        self._lock = threading.Lock()
        self._stopping = False
        self._thread: threading.Thread | None = None
        # Set by the thread as it leaves _run. finish() and abort() wait on it, not on
        # Thread.join(): on Python 3.11 a join interrupted by a signal handler's exception
        # (Ctrl-C, SIGTERM) marks a still running thread as stopped (threading's bpo-45274
        # clean-up releases the lock the running thread holds), so abort() then saw no thread
        # and returned while it went on writing an EXR; the interpreter's exit then killed it
        # inside OpenEXR and the process aborted ('terminate called without an active
        # exception') in 5 of 52 stops measured instead of exiting cleanly.
        self._exited = threading.Event()
        if depth > 0:
            self._queue: queue.Queue = queue.Queue(maxsize=depth)
            # a daemon: a second Ctrl-C during abort() must still end the process; what the
            # writer had open then is a temp file, which the next render sweeps
            self._thread = threading.Thread(target=self._run, name=name, daemon=True)
            self._thread.start()

    def _run(self) -> None:
        try:
            while True:
                item = self._queue.get()
                if item is _STOP:
                    return
                if self.error is not None or self._stopping:
                    continue  # after a failure or an abort nothing more is written; drain so put() never blocks
                try:
                    self.write(item)
                except BaseException as err:  # noqa: BLE001 - handed to the caller's thread, raised there
                    self.error = err
                    continue
                with self._lock:
                    self._done.append(item)
        finally:
            self._exited.set()

    def _running(self) -> bool:
        return self._thread is not None and not self._exited.is_set()

    def _finished(self) -> list[Item]:
        with self._lock:
            done, self._done = self._done, []
        return done

    def _raise(self) -> None:
        if self.error is not None:
            err, self.error = self.error, None
            self._stopping = True
            raise err

    def put(self, item: Item) -> list[Item]:
        """Queue ``item`` (waiting while ``depth`` are in flight); raises the writer's error
        if an earlier item failed. Returns the items finished since the last call."""
        if self._thread is None:
            self.write(item)
            return [item]
        self._raise()
        try:
            self._queue.put_nowait(item)
        except queue.Full:  # the kernel is ahead: it waits for the writer
            t0 = time.perf_counter()
            self._waiting = True
            try:
                while True:
                    try:
                        self._queue.put(item, timeout=0.5)
                        break
                    except queue.Full:  # the writer is busy (or stuck on a slow disk): look at it again
                        self._raise()
            finally:
                self._waiting = False
            self.waited_s += time.perf_counter() - t0
        return self._finished()

    def behind(self) -> bool:
        """Whether the caller waits on the writer, or will at its next :meth:`put` (the queue
        is full), or is in :meth:`finish`: the writer may then use the caller's core too."""
        return self._waiting or (self._thread is not None and self._queue.full())

    def finish(self) -> list[Item]:
        """Wait for every queued write; raises the writer's error if one failed. Returns the
        items finished since the last call."""
        if self._running():
            t0 = time.perf_counter()
            self._waiting = True
            try:
                self._queue.put(_STOP)
                self._exited.wait()
                self._thread.join()  # past its last write: only the thread's own end is left
            finally:
                self._waiting = False
            self.waited_s += time.perf_counter() - t0
        self._raise()
        return self._finished()

    def abort(self) -> None:
        """Stop after the item being written (nothing queued is written) and wait for the
        thread; a no-op once :meth:`finish` has returned."""
        if not self._running():
            return
        self._stopping = True
        while True:
            try:
                self._queue.put(_STOP, timeout=0.5)
                break
            except queue.Full:
                if self._exited.is_set():
                    break
        self._exited.wait()
        self._thread.join()
