"""The ``showrender`` command line.

Commands are thin (parse, call the pipeline, print) and live one per file
as ``showrender/cli/cmd_<name>.py``, each defining ``cli``. They are found
and imported lazily, so ``showrender --help`` does not import torch.
Underscores in a file name become dashes in the command name.
"""

from __future__ import annotations

import contextlib
import errno
import importlib
import os
import signal
import sys
import threading
from pathlib import Path

import click

from showrender.version import __version__
from showrender.errors import ShowrenderError, one_line

_HERE = Path(__file__).parent

# OS errors that are the environment's, not a bug: a missing or unwritable
# path, a full disk. They get one line; any other OSError keeps its traceback.
_ENVIRONMENT_ERRNOS = {
    errno.ENOENT, errno.EACCES, errno.EPERM, errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EISDIR,
    errno.ENOTDIR, errno.ENAMETOOLONG, errno.ELOOP, errno.EEXIST, errno.ENXIO, errno.EBUSY, errno.EMFILE,
}

# Signals that end a command the way Ctrl-C does (`timeout`, a farm's scheduler, systemd, a
# closed terminal): raised where the command is, so the same clean-up runs.
_STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised like Ctrl-C's KeyboardInterrupt so that every clean-up
    written for Ctrl-C runs for it too: temp files removed, the render's lock released,
    the frames written so far kept for ``--resume``. Without it the signal's default
    action ends the process on the spot, and those temps and the lock stay behind."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def stop_signals():
    """While the command runs, SIGTERM and SIGHUP raise :class:`Terminated` once; a
    second one ends the process at once, as before. A signal already ignored (SIGHUP
    under ``nohup``) or handled by someone else stays so. Main thread only."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, _frame):
        signal.signal(signum, signal.SIG_DFL)
        raise Terminated(signum)

    previous = {}
    for sig in _STOP_SIGNALS:
        if signal.getsignal(sig) is signal.SIG_DFL:
            previous[sig] = signal.signal(sig, stop)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _fail(message: str) -> None:
    click.echo(f"error: {one_line(message)}", err=True)
    sys.exit(2)


class CheckedPath(click.Path):
    """A click.Path that first refuses what no file system takes: a NUL byte, a name
    longer than the file system's NAME_MAX or a path longer than PATH_MAX (one line,
    exit 2, instead of ValueError or OSError from deep inside a reader)."""

    @classmethod
    def of(cls, inner: click.Path) -> CheckedPath:
        checked = cls.__new__(cls)
        checked.__dict__.update(inner.__dict__)  # the same settings (exists, dir_okay, path_type...)
        return checked

    def convert(self, value, param, ctx):
        if isinstance(value, (str, bytes, os.PathLike)):
            problem = path_problem(os.fspath(value))
            if problem:
                self.fail(problem, param, ctx)
        return super().convert(value, param, ctx)


def path_problem(text: str | bytes) -> str | None:
    """Why ``text`` cannot be a path on this system, or None."""
    raw = os.fsencode(text)
    if b"\0" in raw:
        return "the path contains a NUL byte"
    try:
        name_max, path_max = os.pathconf(".", "PC_NAME_MAX"), os.pathconf(".", "PC_PATH_MAX")
    except (OSError, ValueError, AttributeError):
        name_max, path_max = 255, 4096
    if len(raw) >= path_max:
        return f"the path is {len(raw)} bytes long (this system takes fewer than {path_max})"
    longest = max((len(part) for part in raw.split(b"/")), default=0)
    if longest > name_max:
        return f"a name in the path is {longest} bytes long (this system takes at most {name_max})"
    return None


def check_paths(command: click.Command) -> click.Command:
    """Wrap every path parameter of ``command`` (and of its subcommands) in CheckedPath."""
    for param in command.params:
        if isinstance(param.type, click.Path) and not isinstance(param.type, CheckedPath):
            param.type = CheckedPath.of(param.type)
    if isinstance(command, click.Group):
        for sub in command.commands.values():
            check_paths(sub)
    return command


class LazyGroup(click.Group):
    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        """click's own main, but every error it reports (a bad option, a missing
        argument) is one line on stderr, exit 2, like the commands' own errors."""
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, False, **extra)
        try:
            with stop_signals():
                rv = super().main(args, prog_name, complete_var, False, **extra)
        except click.UsageError as err:
            command = err.ctx.command_path if err.ctx is not None else "showrender"
            click.echo(f"error: {one_line(f'{command}: {err.format_message()} (see {command} --help)')}", err=True)
            sys.exit(err.exit_code)
        except click.ClickException as err:
            click.echo(f"error: {one_line(err.format_message())}", err=True)
            sys.exit(err.exit_code)
        except click.Abort:
            click.echo("aborted", err=True)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)

    def list_commands(self, ctx: click.Context) -> list[str]:
        names = [p.stem[4:].replace("_", "-") for p in _HERE.glob("cmd_*.py")]
        return sorted(names)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if not (_HERE / f"cmd_{name.replace('-', '_')}.py").exists():
            return None
        module = importlib.import_module(f"showrender.cli.cmd_{name.replace('-', '_')}")
        return check_paths(module.cli)

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except ShowrenderError as err:
            _fail(str(err))
        except OSError as err:
            if err.errno not in _ENVIRONMENT_ERRNOS:
                raise
            where = err.filename if err.filename is not None else "<input>"
            _fail(f"{where}: {err.strerror or err}")
        except Terminated as err:
            click.echo(f"terminated ({err})", err=True)
            sys.exit(128 + err.signum)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="showrender")
def cli() -> None:
    """showrender: render and check concert lighting shows without the rig.

    A venue is a fixed camera on a stage with one pre-rendered illumination
    pass per fixture position; showrender re-masks those passes by beam,
    gobo, colour and fog to render looks, cue lists and recorded DMX.
    """


def main() -> None:  # pragma: no cover - console entry point
    cli()
