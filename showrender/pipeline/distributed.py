"""A show's render units on Dask distributed: a local cluster of worker processes, or a farm.

The render is cut into independent units (``show_render.plan_units``); this
module runs them as Dask tasks, on a :class:`distributed.LocalCluster` of
``--workers N`` one-thread processes or on the cluster of ``--scheduler
tcp://HOST:8786`` (``dask scheduler`` and ``dask worker`` on each node, or
dask-jobqueue). Dask schedules, moves tasks off a worker that died and
retries them; we write no scheduler of our own.

What travels: a :class:`UnitTask` is the show file's path and stamp, the
venue's stamp, the render options and the unit's index and frames (about a
kilobyte, ``bench/bench_show.py``), never frames or tensors. Every worker
reads the show and loads the venue once (:func:`_context`, a per-process
cache keyed by the show's and the venue's stamps and the options) and keeps
them for all its units; it runs torch on one thread. For each unit the worker
computes the fingerprint itself (so the client does not spend a pass over
the whole show before the first frame), judges ``--resume``'s status, renders
and writes the unit's EXR/PNG files and its movie segment into the shared
output folder, and reports each image as an event on :data:`TOPIC`; the
client's one progress bar counts them. The client joins the segments into
the movie (``show_render.Movie.join``) and writes the contact sheet and
the manifest.

Before any task: every worker is asked (:func:`check_workers`) for its
showrender version (it must equal this one) and whether it sees the show,
the venue and the output folder (a file this process wrote there, so a
worker's own local folder of the same name does not pass). A worker that
joins the cluster later asks the same of itself before its first unit
(:func:`check_this_worker`, the folder judged by the render's lock file). A unit whose
worker died (SIGKILL, out of memory) runs again elsewhere, up to Dask's
``distributed.scheduler.allowed-failures`` (3) re-runs (a fourth lost run ends the
render); a unit that raised
``MemoryError`` is retried twice. Errors are one line each; every file
already written is complete (atomic writes), so ``--resume`` goes on.

Dask cannot stop a task that runs: after the client has stopped (an error,
Ctrl-C) and released the folder's lock, its workers would go on writing
their units into the folder, beside the next render there. A worker looks
at the lock every :data:`LOCK_CHECK_S` seconds while it renders and stops
at the next image once the lock is gone or another render's.
"""

from __future__ import annotations

import errno
import logging
import os
import resource
import secrets
import threading
import time
from collections import OrderedDict
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from showrender.errors import ShowrenderError
from showrender.pipeline.playback import TimelineSampler, open_timeline
from showrender.pipeline.provenance import file_stamp, venue_stamp
from showrender.pipeline.show_render import (
    Chunk, Movie, Prepared, Progress, Renderer, RenderOptions, UnitResult, keep_freed_memory, plan_chunks,
    plan_units, prepare, progress_where, render_unit, unit_frames, unit_images,
)

TOPIC = "showrender-progress"
TASK_RETRIES = 2  # for a task that raised MemoryError; a dead worker's tasks are Dask's allowed-failures
# A worker's storage errors: the user's to fix (free space, mount read-write, grant the worker's
# user the folder), so one line like any user error; other OSErrors stay the traceback they are.
STORAGE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM})
# How often (seconds) a worker rendering a unit looks at the render's lock file (one small read):
# a task Dask cancelled goes on running, so after the client has stopped (an error, Ctrl-C) and
# released the folder, a worker would go on writing into it, beside the next render there.
LOCK_CHECK_S = 5.0


class DistributedError(ShowrenderError):
    """The cluster cannot run this render: unreachable, no workers, another version, no shared folder."""


@dataclass(frozen=True)
class Job:
    """What every task of one render shares: where the show is and how to render it."""

    token: str                 # this render's id: progress events and task keys carry it
    show: str                  # the show file, absolute (the same path on every node)
    show_stamp: tuple          # its (name, size, mtime_ns): a worker that sees another file refuses
    venue_stamp: str           # provenance.venue_stamp of the venue the client loaded
    opts: RenderOptions        # with ``out`` absolute
    compiled: bool             # the fog march through torch.compile (decided once, for every worker)
    movie: dict | None         # Movie.settings(), or None for --no-video
    version: str
    lock: str = ""             # the output folder's lock file, held by the client for the whole render
    holder: str | None = None  # its content as the client wrote it (None: no lock, no check)


@dataclass(frozen=True)
class UnitTask:
    """One unit to render: the job and the unit's index and frames as the client planned them."""

    job: Job
    index: int
    frames: tuple[int, int]   # [start, stop) of the unit


# ---- the worker side ------------------------------------------------------------

class _Context:
    """A worker's loaded show: prepared venue and rig, the units, the renderer."""

    def __init__(self, job: Job):
        import torch

        from showrender.formats.show_yaml import read_show

        torch.set_num_threads(1)  # one process per core; intra-op threads only fight each other
        keep_freed_memory()  # before the venue's and the kernel's first large blocks (Dask's nanny trims)
        # the client has read this same file (same stamp) with the user's --allow-outside
        show = read_show(Path(job.show), allow_outside=True)
        self.prep: Prepared = prepare(show, job.opts)
        chunks, _, _ = plan_chunks(self.prep, job.opts)
        self.units = plan_units(chunks)
        self.renderer = Renderer(self.prep, job.opts.out, job.opts)
        # the fingerprint reads the unit's DMX once before the render reads it again; a
        # streamed recording only goes forward (back means from the start), so the
        # fingerprints get a reader of their own and each stays in time order
        self.fingerprinter = self.renderer
        if isinstance(self.prep.source, TimelineSampler):
            from dataclasses import replace

            sampler = TimelineSampler(open_timeline(show.timeline), self.prep.source.universes)
            self.fingerprinter = Renderer(replace(self.prep, state_at=sampler.state_at, source=sampler),
                                          job.opts.out, job.opts)
        self.warnings: tuple[str, ...] = ()
        if job.compiled:
            from dataclasses import replace

            self.renderer.opts = replace(job.opts, compile=True)
            note = self.renderer.choose_march(0)
            self.warnings = (f"worker {os.uname().nodename} pid {os.getpid()}: {note}",) if note else ()
        self.movie = None
        if job.movie is not None:
            m = job.movie
            self.movie = Movie(self.prep, job.opts.out, m["codec"], m["crf"], m["caption"], m["png_clean"])
        self.venue_stamp = venue_stamp(self.prep.venue.spec)
        self.lock = threading.Lock()  # a worker with several threads renders one unit at a time per context


_CONTEXTS: OrderedDict = OrderedDict()
_CONTEXTS_LOCK = threading.Lock()
LOADS = {"count": 0}  # how many times this process loaded a show (tests: once per worker and render)


def _context(job: Job) -> _Context:
    key = (job.show, job.show_stamp, job.venue_stamp, repr(job.opts), job.compiled, repr(job.movie))
    with _CONTEXTS_LOCK:
        ctx = _CONTEXTS.get(key)
        if ctx is None:
            ctx = _Context(job)
            LOADS["count"] += 1
            _CONTEXTS[key] = ctx
            while len(_CONTEXTS) > 2:  # a venue is large: keep this render's and one more
                _CONTEXTS.popitem(last=False)
        _CONTEXTS.move_to_end(key)
    return ctx


def _is_out_of_memory(err: BaseException) -> bool:
    return isinstance(err, MemoryError) or (isinstance(err, RuntimeError) and "can't allocate memory" in str(err))


_CHECKED: set[str] = set()  # the renders (job tokens) this process has checked itself for


def check_this_worker(job: Job) -> None:
    """What :func:`check_workers` asked of the workers at the start, asked again by each
    worker of itself before its first unit of a render: a worker that joined the cluster
    later (a farm's nodes come up one by one) was not there to be asked. The output folder
    is judged by the render's lock file, whose content only this render's client wrote."""
    if job.token in _CHECKED:
        return
    from showrender.version import __version__

    where = f"worker on {os.uname().nodename} (pid {os.getpid()})"
    shared = "every worker needs the show, the venue and --out on shared storage at the same paths"
    if __version__ != job.version:
        raise ShowrenderError(f"{where} runs showrender {__version__}, this render {job.version}: install the same "
                              "version on every worker")
    if not os.path.isfile(job.show):
        raise ShowrenderError(f"{where}: cannot see the show file {job.show}; {shared}")
    lock = _lock_problem(job)
    if lock is not None:
        raise ShowrenderError(f"{where}: cannot see the output folder {job.opts.out} (its {lock}); {shared}")
    _CHECKED.add(job.token)


def _lock_problem(job: Job, strict: bool = True) -> str | None:
    """None while the output folder's lock is the one this render's client wrote (or the job
    has none), else what it is: ``render.lock is missing`` or ``... is another render's``.
    Not ``strict`` (a check while rendering): a lock that cannot be read now (a storage
    hiccup) counts as held; only one gone or rewritten stops the unit."""
    if job.holder is None:
        return None
    try:
        seen = (Path(job.opts.out) / job.lock).read_text()
    except FileNotFoundError:
        seen = None
    except OSError:
        if not strict:
            return None
        seen = None
    if seen == job.holder:
        return None
    return f"{job.lock} is " + ("missing" if seen is None else "another render's")


def run_unit(task: UnitTask) -> UnitResult:
    """Render (or, with ``--resume``, reuse) one unit on a worker; runs inside a Dask task."""
    job = task.job
    try:
        check_this_worker(job)
        if tuple(file_stamp(Path(job.show))) != tuple(job.show_stamp):
            raise ShowrenderError(f"{job.show}: this worker ({os.uname().nodename}) sees another show file than the "
                                  "render began with (edited since, or another copy): render again with --resume")
        ctx = _context(job)
        if ctx.venue_stamp != job.venue_stamp:
            raise ShowrenderError(f"{ctx.prep.venue.spec.path}: the venue this worker ({os.uname().nodename}) sees "
                                  "is not the one the render began with (re-baked since?): render again with --resume")
        if not 0 <= task.index < len(ctx.units) or (ctx.units[task.index][0].start,
                                                     ctx.units[task.index][-1].stop) != tuple(task.frames):
            raise ShowrenderError(f"{job.show}: this worker ({os.uname().nodename}) plans the show's units otherwise "
                                  f"than the client (unit {task.index + 1}, frames {task.frames[0]}-"
                                  f"{task.frames[1] - 1}): the same showrender and show file on every node")
        with ctx.lock:
            return _render_unit(ctx, task)
    except ShowrenderError as err:
        # a user error is not retried and travels as text (its one line), whatever its class
        return UnitResult(task.index, "", "error", error=str(err))
    except OSError as err:
        # raised as itself, the client would take it for the scheduler lost (its OSError)
        if err.errno not in STORAGE_ERRNOS:
            raise
        where = err.filename if err.filename is not None else job.opts.out
        return UnitResult(task.index, "", "error", error=(
            f"{where}: {err.strerror} (on {os.uname().nodename}, pid {os.getpid()}); every file already "
            "written is complete: rerun with --resume"))
    except BaseException as err:
        if _is_out_of_memory(err):
            raise MemoryError(f"unit {task.index + 1}: out of memory on {os.uname().nodename}: {err}") from None
        raise


def _render_unit(ctx: _Context, task: UnitTask) -> UnitResult:
    from distributed import get_worker

    job, renderer, unit = task.job, ctx.renderer, ctx.units[task.index]
    worker = get_worker()
    fingerprint = ctx.fingerprinter.fingerprints([unit])[0]
    status = renderer.status(unit, fingerprint) if job.opts.resume else "render"
    done = {"images": 0, "frames": 0, "lock_checked": time.monotonic()}

    def report(chunk: Chunk, frame: int) -> None:
        now = time.monotonic()
        if now - done["lock_checked"] >= LOCK_CHECK_S:
            done["lock_checked"] = now
            lock = _lock_problem(job, strict=False)
            if lock is not None:  # the client has stopped, or the folder was taken over: write no more
                raise ShowrenderError(f"{job.opts.out}: unit {task.index + 1} stopped on {os.uname().nodename}: "
                                      f"{lock} (the render that began it has ended or lost the folder); every "
                                      "file already written is complete")
        done["images"] += 1
        done["frames"] += chunk.stop - chunk.start if chunk.still else 1
        worker.log_event(TOPIC, {"job": job.token, "unit": task.index, "images": done["images"],
                                 "frames": done["frames"], "where": progress_where(chunk, frame, ctx.prep.fps)})

    rss = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # noqa: E731
    if status == "complete":
        if ctx.movie is not None:
            ctx.movie.ensure_segment(unit, fingerprint)
        return UnitResult(task.index, fingerprint, status, peak_rss_mb=rss(), warnings=ctx.warnings)
    written, light_frames = render_unit(renderer, ctx.movie, unit, fingerprint, report)
    return UnitResult(task.index, fingerprint, status, written, light_frames, renderer.cache_bytes,
                      rss(), warnings=ctx.warnings)


# ---- the client side ------------------------------------------------------------

def _probe_function():
    """The check every worker runs before any task. Defined inside a function so that
    cloudpickle sends its code by value: it runs on a worker that has no showrender."""

    def probe(package: str, show: str, venue: str, out: str, token_file: str) -> dict:
        import importlib
        import os
        import socket

        info = {"host": socket.gethostname(), "pid": os.getpid(), "version": None, "problem": None}
        try:
            info["version"] = importlib.import_module(f"{package}.version").__version__
        except Exception as err:  # noqa: BLE001 - whatever the import does, the answer is "not usable"
            info["problem"] = f"no {package} package ({type(err).__name__}: {err})"
            return info
        if not os.path.isfile(show):
            info["problem"] = f"cannot see the show file {show}"
        elif not os.path.isdir(venue):
            info["problem"] = f"cannot see the venue folder {venue}"
        elif not os.path.isfile(os.path.join(out, token_file)):
            info["problem"] = (f"cannot see the output folder {out} (not the same shared storage as this "
                               "command's: a file written there is missing)")
        else:
            probe_path = os.path.join(out, f".{token_file}.{os.getpid()}.tmp")
            try:
                with open(probe_path, "w") as fh:
                    fh.write("probe")
                os.unlink(probe_path)
            except OSError as err:
                info["problem"] = f"cannot write into the output folder {out} ({err.strerror or err})"
        return info

    return probe


def check_workers(client, show: Path, venue: Path, out: Path, version: str, package: str = "showrender") -> int:
    """Ask every worker for its showrender version and whether it sees ``show``,
    ``venue`` and ``out`` (see the module docstring); returns the number of workers.
    Raises :class:`DistributedError` naming the first worker that cannot take part."""
    token = f".showrender-probe-{secrets.token_hex(6)}"
    marker = out / token
    try:
        marker.write_text("written by the render's client: every worker must see it\n")
    except OSError as err:
        raise ShowrenderError(f"{out}: cannot write: {err.strerror or err}") from None
    try:
        found = client.run(_probe_function(), package, str(show), str(venue), str(out), token)
    finally:
        marker.unlink(missing_ok=True)
    for address, info in sorted(found.items()):
        where = f"worker {address} (host {info['host']}, pid {info['pid']})"
        if info["problem"]:
            raise DistributedError(f"{where}: {info['problem']}; every worker needs showrender {version} and the "
                                   "show, the venue and --out on shared storage at the same paths")
        if info["version"] != version:
            raise DistributedError(f"{where} runs showrender {info['version']}, this command {version}: "
                                   "install the same version on every worker")
    return len(found)


def _has_bokeh():
    """A check run on the scheduler (by value, like the probe): can it serve its dashboard?"""

    def has_bokeh() -> bool:
        import importlib.util

        return importlib.util.find_spec("bokeh") is not None

    return has_bokeh


@contextmanager
def connect(opts: RenderOptions, workers: int, echo: Callable[[str], None]):
    """A Dask client: to ``opts.scheduler``, or to a new local cluster of ``workers``
    one-thread processes, closed (workers and all) on the way out."""
    from distributed import Client, LocalCluster

    cluster = None
    if opts.scheduler:
        try:
            client = Client(opts.scheduler, timeout=opts.connect_timeout_s, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise DistributedError(f"--scheduler {opts.scheduler}: cannot reach the Dask scheduler "
                                   f"({str(err).splitlines()[0] if str(err) else type(err).__name__}); start it with "
                                   "`dask scheduler` and its workers with `dask worker tcp://HOST:8786`") from None
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0",  # a free port: others may run a cluster here too
                               silence_logs=logging.ERROR)
        client = Client(cluster, set_as_default=False)
    try:
        if opts.scheduler:
            try:
                client.wait_for_workers(1, timeout=opts.connect_timeout_s)
            except TimeoutError:
                raise DistributedError(f"--scheduler {opts.scheduler}: the scheduler has no workers "
                                       f"(waited {opts.connect_timeout_s:g} s); start `dask worker "
                                       f"{opts.scheduler}` on the render nodes") from None
        info = client.scheduler_info()
        # without bokeh the scheduler serves a page that says so, not a dashboard
        port = info.get("services", {}).get("dashboard") and client.run_on_scheduler(_has_bokeh())
        where = opts.scheduler or "a local cluster"
        echo(f"dask: {len(info.get('workers', {}))} worker(s) on {where}"
             + (f"; dashboard {client.dashboard_link}" if port else ""))
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


class _EventProgress:
    """Progress from the workers' events: per unit the most images reported (a unit run
    again after its worker died counts once)."""

    def __init__(self, token: str, bar: Progress | None):
        self.token, self.bar = token, bar
        self.seen: dict[int, tuple[int, int]] = {}
        self.lock = threading.Lock()

    def event(self, event) -> None:
        _, msg = event
        if not isinstance(msg, dict) or msg.get("job") != self.token:
            return
        self._to(msg["unit"], msg["images"], msg["frames"], msg.get("where", ""))

    def _to(self, unit: int, images: int, frames: int, where: str) -> None:
        with self.lock:
            had_images, had_frames = self.seen.get(unit, (0, 0))
            if images <= had_images:
                return
            self.seen[unit] = (images, frames)
            if self.bar is not None:
                self.bar.advance(frames - had_frames, images - had_images, where)

    def finished(self, unit: int, chunks: list[Chunk], fps: float) -> None:
        last = chunks[-1]
        self._to(unit, unit_images(chunks), unit_frames(chunks), progress_where(last, last.start, fps))


def make_job(prep: Prepared, renderer: Renderer, movie: Movie | None, opts: RenderOptions,
             compiled: bool) -> Job:
    """The description every task of this render carries (paths absolute)."""
    from dataclasses import replace

    from showrender.pipeline.render_lock import lock_name
    from showrender.version import __version__

    out = Path(renderer.out).absolute()
    show_path = Path(prep.show.path).absolute()
    lock = lock_name(opts.part)
    try:
        holder = (out / lock).read_text()  # held by render_show while the units run
    except OSError:
        holder = None
    return Job(token=secrets.token_hex(8), show=str(show_path), show_stamp=tuple(file_stamp(show_path)),
               venue_stamp=venue_stamp(prep.venue.spec),
               opts=replace(opts, out=out, progress=False, workers=1, scheduler=None),
               compiled=compiled, movie=None if movie is None else movie.settings(), version=__version__,
               lock=lock, holder=holder)


def render_distributed(prep: Prepared, renderer: Renderer, movie: Movie | None, units: list[list[Chunk]],
                       mine: list[int], opts: RenderOptions, workers: int, compiled: bool,
                       progress: Callable[[int], Progress | None], echo: Callable[[str], None]) -> list[UnitResult]:
    """Run units ``mine`` as Dask tasks (see the module docstring); returns their results."""
    from distributed import as_completed
    from distributed.client import FutureCancelledError
    from distributed.scheduler import KilledWorker

    job = make_job(prep, renderer, movie, opts, compiled)
    out = Path(job.opts.out)
    with connect(opts, workers, echo) as client:
        check_workers(client, Path(job.show), Path(prep.venue.spec.path).absolute(), out, job.version)
        limits = _worker_limits(client)  # now, while the workers are up: a killed one is not listed
        bar = progress(0)
        events = _EventProgress(job.token, bar)
        client.subscribe_topic(TOPIC, events.event)
        futures = {}
        for k in mine:
            unit = units[k]
            task = UnitTask(job, k, (unit[0].start, unit[-1].stop))
            futures[client.submit(run_unit, task, key=f"showrender-unit-{job.token}-{k}", retries=TASK_RETRIES,
                                  pure=False)] = k
        results: list[UnitResult] = []
        warned: set[str] = set()
        try:
            for fut in as_completed(list(futures), loop=client.loop):
                k = futures[fut]
                unit = units[k]
                what = f"unit {k + 1} (frames {unit[0].start}-{unit[-1].stop - 1}, cue {unit[0].segment.cue})"
                try:
                    result = fut.result()
                except KilledWorker as err:
                    # Dask gives up on a task after allowed-failures + 1 lost runs
                    raise DistributedError(
                        f"{what} was lost with its worker {_lost_runs(err)} times (killed, or out of memory: "
                        f"{_memory_limit(client, limits)}); every file already written is complete: rerun with --resume, "
                        "with fewer --workers or a smaller --scale") from None
                except MemoryError as err:
                    raise DistributedError(f"{what}: {err}; every file already written is complete: rerun with "
                                           "--resume, with fewer --workers or a smaller --scale") from None
                except ImportError as err:  # a worker that joined after check_workers, without the package
                    raise DistributedError(f"{what}: a worker cannot load showrender ({type(err).__name__}: {err}); "
                                           f"install showrender {job.version} on every worker") from None
                except (FutureCancelledError, OSError) as err:
                    raise DistributedError(f"{what}: lost the Dask scheduler ({type(err).__name__}: {err}); every "
                                           "file already written is complete: rerun with --resume") from None
                if result.error is not None:
                    raise ShowrenderError(result.error)
                for w in result.warnings:
                    if w not in warned:
                        warned.add(w)
                        echo(f"warning: {w}")
                events.finished(k, unit, prep.fps)
                results.append(result)
        except BaseException:
            client.cancel(list(futures))
            raise
        finally:
            client.unsubscribe_topic(TOPIC)
            if bar is not None:
                bar.close()
    return results


def _lost_runs(err) -> int:
    """How many runs of the task died with their worker, from Dask's KilledWorker."""
    import dask

    allowed = getattr(err, "allowed_failures", None)
    if not isinstance(allowed, int):
        allowed = int(dask.config.get("distributed.scheduler.allowed-failures"))
    return allowed + 1


def _worker_limits(client) -> set | None:
    """The workers' memory limits in bytes (0: none), or None when the scheduler cannot say."""
    try:
        return {w.get("memory_limit") or 0 for w in client.scheduler_info().get("workers", {}).values()}
    except Exception:  # noqa: BLE001 - only a message depends on it
        return None


def _memory_limit(client, before: set | None = None) -> str:
    """The workers' memory limits, in words: those up now and those seen at the start (when a
    worker has just been killed the scheduler may list none)."""
    limits = (_worker_limits(client) or set()) | (before or set())
    if not limits:
        return "the workers' memory limit is unknown"
    if limits == {0}:
        return "the workers have no memory limit"
    return "each worker may use " + " / ".join("no limit" if v == 0 else f"{v / 2**30:.2f} GiB" for v in sorted(limits))


__all__ = ["Job", "UnitTask", "run_unit", "check_workers", "connect", "render_distributed", "TOPIC",
           "DistributedError", "LOADS", "unit_frames", "keep_freed_memory"]
