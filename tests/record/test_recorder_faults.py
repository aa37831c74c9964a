"""The recorder's faults (issues 11 and 12): bad outputs, an existing
recording, a shared port, a UDP flood, a late loop, a full disk, SIGTERM
and SIGHUP. Loopback UDP only (127.0.0.1)."""

from __future__ import annotations

import os
import resource
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from showrender.cli.main import cli
from showrender.formats.showrec import ShowrecReader, ShowrecWriter, read_showrec, write_showrec
from showrender.model.timeline import Frame, Timeline
from showrender.protocols.artnet import build_artdmx
from showrender.record import recorder as recorder_module
from showrender.record.recorder import Recorder
from showrender.record import udp_source
from showrender.record.udp_source import ArtnetSource
from loopback import free_udp_port

REPO = Path(__file__).resolve().parents[2]


def record_cli(*args) -> object:
    return CliRunner().invoke(cli, ["record", "--artnet", "--bind", "127.0.0.1", "--artnet-port",
                                    str(free_udp_port()), "--duration", "0.2", "--no-fsync", *map(str, args)])


def one_line_error(result) -> str:
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in result.output, result.output
    return lines[0]


def forty_frames(path: Path) -> Path:
    write_showrec(Timeline(frames=[Frame(i * 25_000, 1, bytes([i])) for i in range(40)]), path)
    return path


# --- outputs -----------------------------------------------------------------------------

def test_output_in_a_missing_folder(tmp_path):
    line = one_line_error(record_cli("-o", tmp_path / "nope" / "show.showrec"))
    assert "does not exist" in line


def test_output_that_is_a_folder(tmp_path):
    line = one_line_error(record_cli("-o", tmp_path))
    assert "is a folder" in line


def test_output_that_cannot_be_written(tmp_path):
    if os.geteuid() == 0:  # root writes anywhere a mode allows nothing: /sys refuses even root
        target = Path("/sys/showrender-test.showrec")
        if not Path("/sys").is_dir():
            pytest.skip("no /sys to refuse a root write")
    else:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        target = locked / "show.showrec"
    line = one_line_error(record_cli("-o", target))
    assert "not writable" in line or "cannot write" in line


def test_disk_full_at_the_start(tmp_path):
    line = one_line_error(record_cli("-o", "/dev/full", "--force"))
    assert "No space left on device" in line


def test_sacn_universe_past_63999(tmp_path):
    result = CliRunner().invoke(cli, ["record", "--sacn", "--bind", "127.0.0.1", "--sacn-port", str(free_udp_port()),
                                      "--universe", "64000", "-o", tmp_path / "s.showrec"])
    line = one_line_error(result)
    assert "sACN (E1.31) universes are 1..63999, found 64000" in line
    assert not (tmp_path / "s.showrec").exists()


def test_an_existing_recording_is_never_replaced_without_force(tmp_path):
    path = forty_frames(tmp_path / "show.showrec")
    line = one_line_error(record_cli("-o", path))  # was: replaced by an empty recording
    assert "already exists" in line and "--force" in line
    assert len(read_showrec(path).frames) == 40
    result = record_cli("-o", path, "--force")
    assert result.exit_code == 0, result.output
    assert read_showrec(path).frames == []


# --- the network -------------------------------------------------------------------------

def test_a_second_recorder_cannot_take_the_port():
    first = ArtnetSource("127.0.0.1", 0)
    try:
        with pytest.raises(udp_source.PortInUse, match="already in use"):  # was: bound, and took every packet
            ArtnetSource("127.0.0.1", first.port)
        result = CliRunner().invoke(cli, ["record", "--artnet", "--bind", "127.0.0.1", "--artnet-port",
                                          str(first.port), "-o", "/tmp/never-written.showrec", "--duration", "1"])
        line = one_line_error(result)
        assert f"UDP port {first.port}" in line and "already in use" in line
    finally:
        first.close()
    assert not Path("/tmp/never-written.showrec").exists()


def test_a_udp_flood_counts_what_the_socket_dropped():
    if not sys.platform.startswith("linux"):
        pytest.skip("SO_RXQ_OVFL is Linux's")
    source = ArtnetSource("127.0.0.1", 0)
    try:
        source.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # a tiny buffer overflows at once
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sent = 3000
        for i in range(sent):
            out.sendto(build_artdmx(0, bytes([i % 256]) * 512), ("127.0.0.1", source.port))
        items = source.read(0)  # what the buffer held
        # the kernel reports its running drop count with the next datagram queued
        out.sendto(build_artdmx(0, bytes(512)), ("127.0.0.1", source.port))
        sent += 1
        out.close()
        time.sleep(0.05)
        items += source.read(0)
    finally:
        source.close()
    frames = sum(1 for it in items if isinstance(it, Frame))
    dropped = sum(it.n for it in items if getattr(it, "name", "") == "socket_overflow")
    assert frames < sent and dropped > 0  # was: no count at all
    assert frames + dropped == sent


def test_flushes_in_time_even_when_the_loop_wakes_late(monkeypatch):
    """A kill loses at most 0.5 s: with every wake-up 80 ms late (a loaded
    machine), no record waits longer than that before it is written."""

    class Ticker:
        def fileno(self):
            return None

        def poll(self, now_us):
            return [Frame(now_us, 1, bytes([now_us // 10_000 % 256]))]

        def close(self):
            pass

    real_sleep = time.sleep
    monkeypatch.setattr(recorder_module.time, "sleep", lambda s: real_sleep(s + 0.08))

    class Log(ShowrecWriter):
        ages: list[float] = []

        def flush(self):
            if self._records:
                Log.ages.append((rec.now() - self._first_t) / 1e6)
            super().flush()

    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"late-{os.getpid()}.showrec"
    try:
        w = Log(path, flush_interval_s=recorder_module_flush())
        rec = Recorder(w, [Ticker()])
        rec.run(duration_s=3.0)
    finally:
        path.unlink(missing_ok=True)
    assert len(Log.ages) >= 4
    assert max(Log.ages[:-1]) <= 0.5, Log.ages  # was up to 0.63 s (0.5 s after the last flush, then a late wake)


def recorder_module_flush() -> float:
    from showrender.cli import cmd_record

    return getattr(cmd_record, "FLUSH_S", 0.5)  # the interval the CLI gives the writer


# --- a full disk mid-recording, SIGTERM, SIGHUP (subprocesses) --------------------------------

def start_recorder(path: Path, port: int, preexec=None, extra=()) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", "from showrender.cli.main import cli; cli()", "record", "--artnet",
         "--bind", "127.0.0.1", "--artnet-port", str(port), "-o", str(path), "--no-fsync", "--duration", "30", *extra],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=preexec)


def wait_for_file(path: Path, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + 20
    while not (path.exists() and path.stat().st_size > 0) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_close_the_file_with_a_summary(tmp_path, sig):
    port = free_udp_port()
    path = tmp_path / "sig.showrec"
    proc = start_recorder(path, port)
    wait_for_file(path, proc)
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for i in range(10):
        out.sendto(build_artdmx(0, bytes([i]) * 4, sequence=i + 1), ("127.0.0.1", port))
        time.sleep(0.01)
    out.close()
    time.sleep(0.3)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=10)
    assert proc.returncode == 0, (proc.returncode, stderr)  # was: 143 / 129, the file left without its index
    assert f"stopped by {sig.name}" in stdout and "universe 1: 10 frames" in stdout
    assert path.read_bytes()[-4:] == b"SREN"
    with ShowrecReader(path) as r:
        assert r.closed_cleanly and len(list(r.iter_frames())) == 10


def test_full_disk_mid_recording_keeps_what_was_written(tmp_path):
    port = free_udp_port()
    path = tmp_path / "full.showrec"
    limit = 400 * 1024

    def small_disk():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = start_recorder(path, port, preexec=small_disk)
    wait_for_file(path, proc)
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for i in range(3000):  # incompressible-ish frames: the limit is hit within seconds
            if proc.poll() is not None:
                break
            out.sendto(build_artdmx(0, os.urandom(512), sequence=i % 255 + 1), ("127.0.0.1", port))
            time.sleep(0.002)
    finally:
        out.close()
    stdout, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 2, (stdout, stderr)
    err_lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(err_lines) == 1 and err_lines[0].startswith("error: ") and "cannot write" in err_lines[0], stderr
    assert "stopped by write error" in stdout
    with ShowrecReader(path) as r:  # every block written before the disk filled reads back
        frames = list(r.iter_frames())
        assert not r.closed_cleanly
    assert len(frames) > 10 and path.stat().st_size <= limit
