"""Art-Net and sACN listeners on 127.0.0.1, bounded, and a recorder killed
with SIGKILL mid-stream."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from showrender.formats.showrec import ShowrecWriter, read_showrec
from showrender.protocols.artnet import build_artdmx, build_artpoll, build_artsync
from showrender.protocols.sacn import build_sacn, multicast_group
from showrender.record.recorder import Recorder
from showrender.record.udp_source import ArtnetSource, SacnSource
from loopback import free_udp_port

REPO = Path(__file__).resolve().parents[2]


def record(tmp_path, source, packets, settle: float = 0.3):
    """Send packets to the source's port, then record until they are in."""
    path = tmp_path / "udp.showrec"
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent = iter(packets)
    state = {"until": None}

    def stop() -> bool:
        nxt = next(sent, None)
        if nxt is not None:
            out.sendto(nxt, ("127.0.0.1", source.port))
            return False
        if state["until"] is None:
            state["until"] = time.monotonic() + settle
        return time.monotonic() >= state["until"]

    Recorder(ShowrecWriter(path), [source]).run(duration_s=10, stop=stop)
    out.close()
    return read_showrec(path)


def test_artnet_frames_sync_and_filter(tmp_path):
    source = ArtnetSource("127.0.0.1", 0, universes={1, 2})
    packets = [
        build_artdmx(0, bytes([1, 2]), sequence=1),
        build_artdmx(1, bytes([3]), sequence=1),
        build_artdmx(5, bytes([9]), sequence=1),       # universe 6: filtered out
        build_artpoll(),
        build_artdmx(0, bytes([4, 5]), sequence=3),    # 1 lost (2)
        build_artsync(),
        build_artdmx(0, bytes([6, 7]), sequence=4),    # held until the next ArtSync
        build_artdmx(1, bytes([8]), sequence=2),
        build_artsync(),
    ]
    tl = record(tmp_path, source, packets)
    assert [(f.universe, f.slots) for f in tl.frames] == [
        (1, b"\x01\x02"), (2, b"\x03"), (1, b"\x04\x05"), (1, b"\x06\x07"), (2, b"\x08")]
    assert tl.frames[3].t_us == tl.frames[4].t_us  # stamped at the ArtSync
    assert all(f.source == "artnet:127.0.0.1" for f in tl.frames)
    totals = tl.totals()
    assert totals == {"sequence_lost": 1, "artsync": 2, "skipped ArtPoll": 1}


def test_sacn_priority_sequence_and_multicast_groups(tmp_path):
    source = SacnSource("127.0.0.1", 0, universes={1, 260})
    for u in (1, 260):
        group = multicast_group(u)
        assert group in source.joined or any(group in w for w in source.warnings)
    assert multicast_group(260) == "239.255.1.4"
    a, b = b"A" * 16, b"B" * 16
    packets = [
        build_sacn(1, bytes([10]), sequence=5, priority=100, cid=a),
        build_sacn(1, bytes([20]), sequence=9, priority=150, cid=b),
        build_sacn(1, bytes([11]), sequence=3, priority=100, cid=a),   # behind: dropped
        build_sacn(1, bytes([12]), sequence=7, priority=100, cid=a),   # 1 lost
        build_sacn(1, bytes([13]), sequence=8, priority=100, cid=a, options=0x80),  # preview
        build_sacn(2, bytes([1]), sequence=0, cid=a),                  # filtered out
        build_sacn(260, bytes([5]), sequence=0, priority=0, cid=a),
    ]
    tl = record(tmp_path, source, packets)
    assert [(f.universe, f.slots, f.priority, f.sequence) for f in tl.frames] == [
        (1, b"\x0a", 100, 5), (1, b"\x14", 150, 9), (1, b"\x0c", 100, 7), (260, b"\x05", 0, 0)]
    assert tl.totals() == {"out_of_order": 1, "sequence_lost": 1, "sacn_preview": 1}
    state = tl.state_at(tl.frames[-1].t_us)
    assert state.levels[1] == b"\x14" and state.winner[1] == "sacn:" + b.hex() + "|showrender"  # priority 150 wins, named


def test_sigkill_mid_stream_keeps_all_but_the_last_half_second(tmp_path):
    port = free_udp_port()
    path = tmp_path / "killed.showrec"
    proc = subprocess.Popen(
        [sys.executable, "-c", "from showrender.cli.main import cli; cli()", "record", "--artnet",
         "--bind", "127.0.0.1", "--artnet-port", str(port), "-o", str(path), "--no-fsync", "--duration", "30"],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 20
        while not (path.exists() and path.stat().st_size > 0) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.05)
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sent = 0
        t_end = time.monotonic() + 1.5
        while time.monotonic() < t_end:  # ~100 Hz for 1.5 s
            out.sendto(build_artdmx(0, bytes([sent % 256]) * 512, sequence=sent % 255 + 1), ("127.0.0.1", port))
            sent += 1
            time.sleep(0.01)
        out.close()
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        proc.stderr.close()
    tl = read_showrec(path)
    got = [f.slots[0] for f in tl.frames]
    assert got == [i % 256 for i in range(len(got))]  # a clean prefix of what was sent
    assert sent - len(got) <= 80  # at most ~0.5 s at 100 Hz, plus scheduling slack
    assert len(got) >= 50


def test_ctrl_c_stops_cleanly_with_a_summary(tmp_path):
    port = free_udp_port()
    path = tmp_path / "int.showrec"
    proc = subprocess.Popen(
        [sys.executable, "-c", "from showrender.cli.main import cli; cli()", "record", "--artnet",
         "--bind", "127.0.0.1", "--artnet-port", str(port), "-o", str(path), "--no-fsync", "--duration", "30"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # A test run from a background job inherits SIGINT ignored, and
        # Python then keeps it ignored: give the recorder a terminal's default.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 20
    while not (path.exists() and path.stat().st_size > 0) and time.monotonic() < deadline:
        time.sleep(0.05)
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for i in range(10):
        out.sendto(build_artdmx(0, bytes([i]) * 4, sequence=i + 1), ("127.0.0.1", port))
        time.sleep(0.01)
    out.close()
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=10)
    assert proc.returncode == 0, stderr
    assert "stopped by interrupted" in stdout and "universe 1: 10 frames" in stdout
    assert path.read_bytes()[-4:] == b"SREN"  # closed with its index
    assert len(read_showrec(path).frames) == 10


def test_status_line():
    from showrender.record.recorder import RecorderStats, UniverseStats, status_line

    u = UniverseStats(frames=3, last_change_us=1_500_000)
    u.recent.extend([1_200_000, 1_600_000, 1_900_000])
    stats = RecorderStats(now_us=2_000_000, universes={1: u}, counts={"overrun": 2, "malformed": 1})
    assert status_line(stats, 2_500_000) == "00:00:02 | u1 3/s chg 0.5s | dropped 2 corrupt 1 | 2.5 MB"
