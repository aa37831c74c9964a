"""``showrender timeline`` through click's CliRunner."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from showrender.cli.main import cli
from showrender.formats.showrec import ShowrecReader, read_showrec, write_showrec
from showrender.model.timeline import Frame, Gap, Timeline

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"


def run(*args: str):
    return CliRunner().invoke(cli, ["timeline", *map(str, args)])


@pytest.fixture
def recording(tmp_path) -> Path:
    frames = []
    for i in range(44 * 5):  # 5 s at 44 Hz on universes 1 and 2, then 3 s of silence on 2
        t = round(i * 1e6 / 44)
        frames.append(Frame(t, 1, bytes([i % 256, 255 - i % 256]) + bytes(510), source="a"))
        if i < 44 * 2:
            frames.append(Frame(t, 2, bytes([7]) * 512, source="b"))
    frames.append(Frame(5_100_000, 2, bytes([8]) * 512, source="b"))
    path = tmp_path / "rec.showrec"
    write_showrec(Timeline(frames=frames, gaps=[Gap(6_000_000, 6_500_000, None, "unplugged")]), path)
    return path


def test_info_json_has_the_documented_fields(recording):
    result = run("info", recording, "--json")
    assert result.exit_code == 0, result.output
    info = json.loads(result.output)
    assert info["duration_s"] == pytest.approx(6.5)
    u1, u2 = info["universes"]
    assert (u1["universe"], u1["frames"], u1["first_s"]) == (1, 220, 0.0)
    assert u1["last_s"] == pytest.approx(219 / 44, abs=1e-6)
    assert u1["rate_hz"] == pytest.approx(44, abs=0.01)
    assert u1["changing_channels"] == [1, 2]
    assert (u2["frames"], u2["changing_channels"]) == (89, list(range(1, 513)))
    assert [(g["start_s"], g["end_s"], g["universe"]) for g in info["gaps"]] == [
        (pytest.approx(87 / 44, abs=1e-6), 5.1, 2),
        (6.0, 6.5, None),
    ]


def test_info_text(recording):
    result = run("info", recording)
    assert result.exit_code == 0
    assert "universe 1: 220 frames" in result.output
    assert "2 channels change (1-2)" in result.output
    assert "gap 6.000-6.500 s (0.500 s, all universes, unplugged)" in result.output


def test_import_export_round_trip(tmp_path, recording):
    csv_path = tmp_path / "rec.csv"
    result = run("export", recording, "-o", csv_path)
    assert result.exit_code == 0, result.output
    assert "gap markers left out" in result.output
    back = tmp_path / "back.showrec"
    result = run("import", csv_path, "-o", back)
    assert result.exit_code == 0, result.output
    assert [(f.t_us, f.universe, f.slots) for f in read_showrec(back).frames] == \
           [(f.t_us, f.universe, f.slots) for f in read_showrec(recording).frames]
    ola = tmp_path / "rec.txt"
    assert run("export", recording, "-o", ola, "--format", "ola-show").exit_code == 0
    assert ola.read_text().startswith("OLA Show\n1 0,255,")


def test_import_sample_capture(tmp_path):
    capture = DATA / "captures" / "Network_A2R_Swisson_DMXW_02.pcapng"
    if not capture.is_file():
        pytest.skip(f"sample capture not found at {capture}")
    out = tmp_path / "cap.showrec"
    result = run("import", capture, "-o", out)
    assert result.exit_code == 0, result.output
    assert "433 frames, 1 universes (pcapng)" in result.output
    assert "warning:" in result.output and "ArtPollReply 672" in result.output
    info = json.loads(run("info", out, "--json").output)
    assert info["format"] == "showrec"
    assert [(u["universe"], u["frames"]) for u in info["universes"]] == [(2, 433)]


def test_user_errors_are_one_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,universe,1\n0.1,1,300\n")
    result = run("info", bad)
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        f"error: {bad}: line 2, column 3 (channel 1): expected a level 0..255, found '300'"]
    unknown = tmp_path / "notes.txt"
    unknown.write_text("hello\n")
    result = run("import", unknown, "-o", tmp_path / "x.showrec")
    assert result.exit_code == 2
    assert "not a timeline file this version reads (tried: " in result.output
    result = run("export", tmp_path / "missing.showrec", "-o", tmp_path / "x.xyz")
    assert result.exit_code == 2 and "give --format" in result.output


def test_plot_writes_a_png(tmp_path, recording):
    out = tmp_path / "p.png"
    result = run("plot", recording, "--channels", "1/1-2,2/1", "-o", out)
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out.stat().st_size > 10_000
    assert run("plot", recording, "--channels", "1/0-3", "-o", out).exit_code == 2
    result = run("plot", recording, "--channels", "9/1", "-o", out)
    assert result.exit_code == 2 and "universe 9 is not in the recording" in result.output


# --- issue 12: bad files, atomic writes, unclosed recordings -----------------------------

def one_line_error(result) -> str:
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in result.output, result.output
    assert "\0" not in result.output
    return lines[0]


def test_empty_showrec_is_an_error_not_0_frames(tmp_path):
    empty = tmp_path / "empty.showrec"
    empty.write_bytes(b"")
    for cmd in (["info", empty], ["import", empty, "-o", tmp_path / "x.showrec"],
                ["export", empty, "-o", tmp_path / "x.csv"]):
        line = one_line_error(run(*cmd))  # was: "dmx-csv, 0.000 s, 0 frames", exit 0
        assert "file is empty (0 bytes)" in line
    assert not (tmp_path / "x.showrec").exists()


def test_csv_universe_past_32_bits_leaves_no_showrec(tmp_path):
    src = tmp_path / "u.csv"
    src.write_text("time_s,universe,1\n0.0,4294967297,5\n")
    out = tmp_path / "u.showrec"
    line = one_line_error(run("import", src, "-o", out))  # was: struct.error and a 60-byte file
    assert "column 2 (universe)" in line and "4294967295" in line
    assert not out.exists()


def test_import_killed_midway_leaves_the_previous_file(tmp_path, recording, monkeypatch):
    from showrender.formats import showrec

    out = tmp_path / "out.showrec"
    out.write_bytes(recording.read_bytes())
    before = out.read_bytes()
    src = tmp_path / "long.csv"
    src.write_text("time_s,universe,1\n" + "".join(f"{i / 44:.6f},1,{i % 256}\n" for i in range(44 * 60)))
    added = {"n": 0}
    real = showrec.ShowrecWriter.add_frame

    def dies_midway(self, frame):
        added["n"] += 1
        if added["n"] == 2000:  # several blocks are on disk by now
            raise KeyboardInterrupt
        real(self, frame)

    monkeypatch.setattr(showrec.ShowrecWriter, "add_frame", dies_midway)
    run("import", src, "-o", out)
    assert out.read_bytes() == before  # was: a shorter recording that reads as clean
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["out.showrec", "long.csv", "rec.showrec"])


def test_import_sigkilled_never_leaves_a_partial_recording(tmp_path):
    import subprocess
    import sys
    import time

    src = tmp_path / "long.csv"
    rows = "".join(f"{i / 44:.6f},{1 + i % 4}," + ",".join([str(i % 256)] * 64) + "\n" for i in range(44 * 300))
    src.write_text("time_s,universe\n" + rows)
    out = tmp_path / "out.showrec"
    proc = subprocess.Popen([sys.executable, "-c", "from showrender.cli.main import cli; cli()",
                             "timeline", "import", str(src), "-o", str(out)],
                            cwd=Path(__file__).resolve().parents[2], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if any(p.name != src.name and p.stat().st_size > 0 for p in tmp_path.iterdir()):
                break  # writing has begun
            time.sleep(0.002)
    finally:
        proc.kill()
        proc.wait(10)
        proc.stderr.close()
    if out.exists():  # the import finished before the kill: then it is whole
        with ShowrecReader(out) as r:
            assert r.closed_cleanly and sum(b.records for b in r.blocks) == 44 * 300
    leftovers = [p.name for p in tmp_path.iterdir() if p.name not in (src.name, out.name)]
    assert all(p.endswith(".tmp") for p in leftovers), leftovers  # only the temp of a writer killed


def test_info_says_when_a_recording_was_not_closed_cleanly(tmp_path, recording):
    data = recording.read_bytes()
    cut = data.rindex(b"SRIX")  # the recorder died before writing its index
    killed = tmp_path / "killed.showrec"
    killed.write_bytes(data[:cut])
    result = run("info", killed)
    assert result.exit_code == 0, result.output
    assert "NOT CLOSED CLEANLY" in result.output.splitlines()[0]
    assert "not closed cleanly" in result.output and "complete blocks" in result.output
    info = json.loads(run("info", killed, "--json").output)
    assert info["closed_cleanly"] is False and info["frames"] == 309
    assert json.loads(run("info", recording, "--json").output)["closed_cleanly"] is True


def test_info_streams_a_showrec(tmp_path, monkeypatch):
    from showrender.formats import showrec

    frames = [Frame(i * 22_727, 1 + i % 4, bytes([i % 256]) * 64) for i in range(20_000)]
    path = tmp_path / "long.showrec"
    write_showrec(Timeline(frames=frames), path)

    def whole(*_a, **_k):
        raise AssertionError("timeline info read the whole recording into memory")

    monkeypatch.setattr(showrec.ShowrecReader, "timeline", whole)
    result = run("info", path, "--json")
    assert result.exit_code == 0, result.output
    info = json.loads(result.output)
    assert info["frames"] == 20_000 and [u["frames"] for u in info["universes"]] == [5000] * 4


# --- issue 18: one time convention, sACN names, plot colours -------------------------------

def late_recording(tmp_path) -> Path:
    """A live recording whose first frame came 4.96 s after the recorder started."""
    frames = [Frame(4_960_000 + i * 25_000, 1, bytes([i % 256, 3]), source="a") for i in range(80)]
    path = tmp_path / "late.showrec"
    write_showrec(Timeline(frames=frames, gaps=[Gap(5_960_000, 6_000_000, 1, "unplugged")]), path)
    return path


def test_info_csv_and_plot_share_one_time_origin(tmp_path):
    from showrender.plot.timeline import plot_channels

    path = late_recording(tmp_path)
    info = json.loads(run("info", path, "--json").output)
    u = info["universes"][0]
    assert u["first_s"] == 0.0 and u["last_s"] == pytest.approx(79 * 0.025)  # was 4.96 .. 6.935
    assert info["time_origin"] == "first frame" and info["first_frame_after_start_s"] == pytest.approx(4.96)
    assert info["gaps"][0]["start_s"] == pytest.approx(1.0)
    text = run("info", path).output
    assert "times in seconds from the first frame, which came 4.960 s after the recording started" in text
    csv_path = tmp_path / "late.csv"
    assert run("export", path, "-o", csv_path).exit_code == 0
    assert csv_path.read_text().splitlines()[1].startswith("0.000000,1,")  # was 4.960000
    tl = read_showrec(path)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    captured = {}
    real_savefig = plt.Figure.savefig

    def keep(fig, *a, **k):
        captured["x0"] = min(line.get_xdata()[0] for ax in fig.axes for line in ax.get_lines())
        captured["label"] = fig.axes[-1].get_xlabel()
        return real_savefig(fig, *a, **k)

    plt.Figure.savefig = keep
    try:
        plot_channels(tl, [(1, 1)], tmp_path / "p.png")
    finally:
        plt.Figure.savefig = real_savefig
    assert captured["x0"] == 0.0 and "first frame" in captured["label"]


def test_sacn_sources_are_listed_by_name(tmp_path):
    import io

    import dpkt

    from showrender.protocols.sacn import build_sacn

    out = io.BytesIO()
    w = dpkt.pcap.Writer(out, linktype=101)
    for i in range(3):
        payload = build_sacn(1, bytes([i]) * 4, sequence=i, cid=b"C" * 16, source_name="FOH Desk A")
        u = dpkt.udp.UDP(sport=5568, dport=5568, data=payload)
        u.ulen = len(u)
        w.writepkt(bytes(dpkt.ip.IP(src=b"\x0a\0\0\x05", dst=b"\xef\xff\0\x01", p=17, data=u)), ts=i * 0.025)
    cap = tmp_path / "s.pcap"
    cap.write_bytes(out.getvalue())
    rec = tmp_path / "s.showrec"
    assert run("import", cap, "-o", rec).exit_code == 0
    info = json.loads(run("info", rec, "--json").output)
    assert info["universes"][0]["sources"] == [f"sacn:FOH Desk A (cid {(b'C' * 16).hex()})"]  # was the bare CID
    assert "from sacn:FOH Desk A (cid " in run("info", rec).output


def test_plot_past_ten_channels_never_repeats_a_colour_in_one_axes(tmp_path, recording):
    from showrender.plot.timeline import plot_channels

    tl = read_showrec(recording)
    for n in (10, 16, 40):
        layout = plot_channels(tl, [(1, c) for c in range(1, n + 1)], tmp_path / f"p{n}.png")
        assert [x["label"] for x in layout] == [f"1/{c}" for c in range(1, n + 1)]
        pairs = {(x["axes"], x["color"]) for x in layout}
        assert len(pairs) == n  # each channel distinguishable: its own colour or its own strip
        assert (tmp_path / f"p{n}.png").read_bytes()[:4] == b"\x89PNG"


def test_import_of_a_cut_ola_recording_warns_once_and_drops_the_cut_frame(tmp_path):
    """OLA's single_uni cut in the middle of its last frame, as a killed recorder leaves it."""
    src = DATA / "ola" / "examples" / "testdata" / "single_uni"
    if not src.is_file():
        pytest.skip(f"OLA sample not found at {src}")
    whole = src.read_bytes()
    cut = tmp_path / "cut.show"
    cut.write_bytes(whole[:len(whole) - 400])
    out = tmp_path / "cut.showrec"
    result = CliRunner().invoke(cli, ["timeline", "import", str(cut), "-o", str(out)])
    assert result.exit_code == 0, result.output
    warned = [line for line in result.output.splitlines() if line.startswith("warning:")]
    assert warned == [f"warning: {cut}: line 48: the file ends in the middle of this line (a recording cut "
                      f"while it was written?); its frame '1 208,0,228,0,0,238,0,0,0,0,0,0,0,0,0,0,...' is left out"]
    frames = read_showrec(out).frames
    assert len(frames) == 23 and all(len(f.slots) == 512 for f in frames)


def test_plot_of_a_universe_the_capture_lacks_names_the_art_net_mapping(tmp_path):
    """The sample capture's ArtDmx carry Port-Address 1 (Wireshark: "Universe: 1"), universe 2
    here: asking for universe 1 said only that it is not there."""
    cap = DATA / "captures" / "Network_A2R_Swisson_DMXW_02.pcapng"
    if not cap.is_file():
        pytest.skip(f"sample capture not found at {cap}")
    result = run("plot", cap, "--channels", "1/1-8", "-o", tmp_path / "p.png")
    assert result.exit_code == 2
    assert result.output.splitlines()[-1] == (
        f"error: {cap}: universe 1 is not in the recording (it has [2]); "
        "Art-Net Port-Address 1 is universe 2 (Port-Address 0 is universe 1)")


def test_import_and_export_never_replace_a_file_without_force(tmp_path):
    """`timeline import capture -o night.showrec` replaced the night's recording without a word
    (`record` refuses to): it now refuses, names the file and keeps it; --force replaces it."""
    src = DATA / "ola" / "examples" / "testdata" / "single_uni"
    if not src.is_file():
        pytest.skip(f"OLA sample not found at {src}")
    night = tmp_path / "night.showrec"
    night.write_bytes(b"the only copy")
    for cmd, out in (("import", night), ("export", night)):
        result = run(cmd, src, "-o", out)
        assert result.exit_code == 2 and night.read_bytes() == b"the only copy"
        assert result.output.splitlines()[-1] == f"error: {night}: already exists; choose another -o, or --force to replace it"
    assert run("import", src, "-o", night, "--force").exit_code == 0
    assert len(read_showrec(night).frames) == 24
    # a file written back onto itself keeps what it holds: allowed
    assert run("export", night, "-o", night).exit_code == 0 and len(read_showrec(night).frames) == 24


def test_a_non_level_frame_before_the_levels_is_not_time_0(tmp_path):
    """An sACN per-address-priority packet (START code 0xDD) 1.5 s before the first level
    frame: timeline info and plot counted seconds from it, while a render (and check, and the
    CSV export) count from the first level frame, so every time info printed was 1.5 s late."""
    from showrender.plot.timeline import plot_channels

    frames = [Frame(2_000_000, 1, bytes([100] * 4), start_code=0xDD, source="sacn:aa|Desk", priority=100)]
    frames += [Frame(3_500_000 + i * 25_000, 1, bytes([i % 256, 3]), source="sacn:aa|Desk", priority=100)
               for i in range(80)]
    path = tmp_path / "dd.showrec"
    write_showrec(Timeline(frames=frames, gaps=[Gap(4_500_000, 6_000_000, 1, "unplugged")]), path)
    info = json.loads(run("info", path, "--json").output)
    u = info["universes"][0]
    assert u["first_s"] == 0.0 and u["last_s"] == pytest.approx(79 * 0.025)  # was 1.5 .. 3.475
    assert info["first_frame_after_start_s"] == pytest.approx(3.5)
    assert info["gaps"][0]["start_s"] == pytest.approx(1.0)
    csv_path = tmp_path / "dd.csv"
    assert run("export", path, "-o", csv_path).exit_code == 0
    assert csv_path.read_text().splitlines()[1].startswith("0.000000,1,")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    captured = {}
    real_savefig = plt.Figure.savefig

    def keep(fig, *a, **k):
        captured["x0"] = min(line.get_xdata()[0] for ax in fig.axes for line in ax.get_lines())
        return real_savefig(fig, *a, **k)

    plt.Figure.savefig = keep
    try:
        plot_channels(read_showrec(path), [(1, 1)], tmp_path / "p.png")
    finally:
        plt.Figure.savefig = real_savefig
    assert captured["x0"] == 0.0
