"""The batch render: frame counts, a fade's midpoint, resume after a kill or a full disk, the movie."""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from showfiles import make_project
from showrender.cli.main import cli
from showrender.errors import ShowrenderError
from showrender.formats.exr import read_exr, read_exr_header
from showrender.formats.show_yaml import read_show
from showrender.kernel.fused_fog import fused_fog_problem
from showrender.formats.video import probe_video
from showrender.pipeline.show_render import RenderOptions, render_show

FOG = "fog: {density: 0.05, albedo: 0.9, anisotropy: 0.2}\nrender: {fog_steps: 4, chunk_frames: 8}\n"
FADE = """  - {cue: 1, label: Dark, fade: 0, hold: 1, levels: {dim1: {intensity: 0}, spot1: {intensity: 0.3, aim: C}}}
  - {cue: 2, label: Up, fade: 2, hold: 1, levels: {dim1: {intensity: 1}}}
"""
HALF = "  - {cue: 1, label: Half, fade: 0, hold: 1, levels: {dim1: {intensity: 0.5}, spot1: {intensity: 0.3, aim: C}}}\n"


def render(show_file, out, **kw):
    opts = RenderOptions(out=out, progress=False, **kw)
    return render_show(read_show(show_file), opts, echo=lambda s: None)


@contextlib.contextmanager
def full_disk_after(monkeypatch, renames: int):
    """The disk fills up after ``renames`` atomic renames: every later EXR fails to land."""
    import showrender.formats.exr as exr

    real, calls = os.replace, {"n": 0}

    def full_disk(src, dst):
        calls["n"] += 1
        if calls["n"] > renames and str(dst).endswith(".exr"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(exr.os, "replace", full_disk)
    try:
        yield
    finally:
        monkeypatch.setattr(exr.os, "replace", real)


def digests(out: Path) -> dict[str, str]:
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*.exr"))}


def test_frame_counts_outputs_and_headers(tmp_path):
    show = make_project(tmp_path / "p", FADE, fog=FOG)
    out = tmp_path / "out"
    s = render(show, out)
    assert s.frames == 40 and s.stills == 2 and s.transition_frames == 20
    assert len(list((out / "frames").glob("*.exr"))) == 20 and len(list((out / "holds").glob("*.exr"))) == 2
    # previews of the hold stills only (render.previews: holds, the default): the movie shows the fades
    assert len(list((out / "frames").glob("*.png"))) == 0 and len(list((out / "holds").glob("*.png"))) == 2
    m = json.loads((out / "manifest.json").read_text())
    assert [f["path"] for f in m["files"] if f["kind"] == "hold"][:1] == ["holds/cue_1_f000000.exr"]
    assert {f["frame"] for f in m["files"] if f["kind"] == "transition"} == set(range(10, 30))
    assert all((out / f["path"]).is_file() for f in m["files"])
    h = read_exr_header(out / "frames" / "f000015.exr")
    assert h["showrender:show"] == "test" and h["showrender:cue"] == "2"
    assert h["showrender:timecode"] == "00:00:01:05" and h["showrender:time_s"] == pytest.approx(1.5)
    assert (h["timeCode"].seconds, h["timeCode"].frame) == (1, 5)
    assert "transition cue 2" in (out / "cues.txt").read_text()
    assert (out / "contact_sheet.png").is_file()


def test_half_way_through_a_linear_fade_equals_the_half_level_still(tmp_path):
    fade = render(make_project(tmp_path / "a", FADE, fog=FOG), tmp_path / "fa", video=False)
    half = render(make_project(tmp_path / "b", HALF, fog=FOG), tmp_path / "ha", video=False)
    mid, _ = read_exr(fade.out / "frames" / "f000020.exr")          # t = 2 s: 1 s into the 2 s fade
    still, _ = read_exr(half.out / "holds" / "cue_1_f000000.exr")
    assert still.max() > 0
    np.testing.assert_allclose(mid, still, rtol=1e-3, atol=1e-6 * still.max())
    before, _ = read_exr(fade.out / "frames" / "f000019.exr")
    assert not np.allclose(before, still, rtol=1e-3)


def test_movie_decodes_with_the_right_count_rate_and_duration(tmp_path):
    show = make_project(tmp_path / "p", FADE, fog=FOG)
    s = render(show, tmp_path / "out", caption=True)
    info = probe_video(s.movie)
    assert info["frames"] == 40 and info["fps"] == 10 and info["duration_s"] == pytest.approx(4.0)
    assert info["pix_fmt"] == "yuv420p" and info["codec"] == "h264"
    assert (info["color_primaries"], info["color_trc"], info["colorspace"]) == (1, 1, 1)


def test_resume_after_a_full_disk_is_byte_identical(tmp_path, monkeypatch):
    show = make_project(tmp_path / "p", FADE, fog=FOG)
    clean = render(show, tmp_path / "clean", video=False)
    with pytest.raises(ShowrenderError) as err, full_disk_after(monkeypatch, 11):
        render(show, tmp_path / "broken", video=False)
    assert "No space left on device" in str(err.value) and "--resume" in str(err.value)
    assert "\n" not in str(err.value)
    left = list((tmp_path / "broken").rglob(".*tmp*"))
    assert left == []                                   # no half-written frame anywhere
    partial = digests(tmp_path / "broken")
    assert 0 < len(partial) < len(digests(clean.out))
    render(show, tmp_path / "broken", video=False, resume=True)
    assert digests(tmp_path / "broken") == digests(clean.out)


def decoded(movie: Path) -> np.ndarray:
    import av

    with av.open(str(movie)) as c:
        return np.stack([f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])])


def test_movie_from_memory_equals_the_movie_resumed_from_files(tmp_path, monkeypatch):
    """The movie is encoded as frames are rendered; a resumed render reads the skipped units back from their PNGs."""
    show = make_project(tmp_path / "p", FADE, fog=FOG)
    clean = render(show, tmp_path / "clean")
    with pytest.raises(ShowrenderError), full_disk_after(monkeypatch, 11):
        render(show, tmp_path / "broken")
    assert not list((tmp_path / "broken").glob("*.mp4")) and not list((tmp_path / "broken").glob(".*tmp*"))
    resumed = render(show, tmp_path / "broken", resume=True)
    assert resumed.skipped_chunks > 0
    assert np.array_equal(decoded(resumed.movie), decoded(clean.movie))
    assert len(decoded(clean.movie)) == 40


# a 12 s pan in fog: long enough to stop a render part way through
PAN = ("  - {cue: 1, fade: 0, hold: 0.5, levels: {spot1: {intensity: 1, pan_deg: -40}, dim1: {intensity: 1}}}\n"
       "  - {cue: 2, fade: 12, hold: 0.5, levels: {spot1: {pan_deg: 40}, spot2: {intensity: 1, tilt_deg: 30}}}\n")


def cli_render(show: Path, out: Path) -> tuple[list[str], dict]:
    """The command line of a render in a process of its own (to be stopped), and its environment."""
    cmd = [sys.executable, "-c", "from showrender.cli.main import cli; cli()", "render", str(show), "--out", str(out),
           "--no-video", "--no-progress"]
    return cmd, dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))


def test_resume_after_a_kill_is_byte_identical(tmp_path):
    show = make_project(tmp_path / "p", PAN, fog=FOG, width=96, height=64)
    clean = render(show, tmp_path / "clean", video=False)
    out = tmp_path / "killed"
    cmd, env = cli_render(show, out)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(out.glob("frames/*.exr"))) < 10:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(list(out.glob("frames/*.exr")))
    assert proc.returncode == -signal.SIGKILL and 10 <= done < 120, done
    rc = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True)
    assert rc.returncode == 0, rc.stderr
    assert "already complete" in rc.stdout
    assert digests(out) == digests(clean.out)
    assert not list(out.rglob(".*tmp*"))  # whatever the kill left half-written was swept


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_or_sighup_stops_a_render_as_ctrl_c_does(tmp_path, sig):
    """`timeout 8h showrender render ...`, a farm's scheduler or systemd end a render with SIGTERM,
    a closed terminal with SIGHUP: the signal's default action ended the process on the spot and
    left the render's lock and its half-written temps behind. Now the clean-up written for Ctrl-C
    runs: one line, exit 128 + the signal, the lock gone, no temp, and --resume finishes the
    render with the same bytes."""
    show = make_project(tmp_path / "p", PAN, fog=FOG, width=96, height=64)
    out = tmp_path / "stopped"
    cmd, env = cli_render(show, out)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: signal.signal(sig, signal.SIG_DFL))  # as a shell would start it
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(out.glob("frames/*.exr"))) < 10:
        time.sleep(0.01)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    done = len(list(out.glob("frames/*.exr")))
    assert proc.returncode == 128 + sig and 10 <= done < 120, (proc.returncode, done, err)
    assert err.splitlines()[-1] == f"terminated ({signal.Signals(sig).name})"
    assert not (out / "render.lock").exists()
    assert not list(out.rglob(".*tmp*"))
    rc = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True)
    assert rc.returncode == 0, rc.stderr
    assert digests(out) == digests(render(show, tmp_path / "clean", video=False).out)


def test_a_render_under_nohup_keeps_its_sighup_ignored(tmp_path):
    """`nohup showrender render ...`: SIGHUP ignored before the command starts stays ignored."""
    show = make_project(tmp_path / "p", "  - {cue: 1, fade: 2, hold: 0, levels: {dim1: {intensity: 1}}}\n", fog=FOG)
    out = tmp_path / "out"
    cmd, env = cli_render(show, out)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_IGN))
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(out.glob("frames/*.exr")):
        time.sleep(0.01)
    proc.send_signal(signal.SIGHUP)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert len(list(out.glob("frames/*.exr"))) == 20


def test_stale_temps_of_dead_renders_are_swept_and_live_ones_kept(tmp_path):
    from showrender.pipeline.show_render import sweep_stale_temps

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / "frames").mkdir()
    stale = [tmp_path / "frames" / f".f000007.exr.{dead.pid}.tmp", tmp_path / f".show.{dead.pid}.tmp.mp4",
             tmp_path / "frames" / f".f000007.{dead.pid}.tmp.png"]
    live = tmp_path / "frames" / f".f000008.exr.{os.getpid()}.tmp"
    other = tmp_path / ".notes.tmp"   # not one of ours: no pid
    for p in stale + [live, other]:
        p.write_bytes(b"x")
    assert sweep_stale_temps(tmp_path) == 3
    assert not any(p.exists() for p in stale) and live.exists() and other.exists()


def test_fog_march_compiled_on_request_or_eager_with_a_warning(tmp_path, monkeypatch):
    relight = sys.modules["showrender.kernel.relight"]  # the package exports the function of that name
    show = make_project(tmp_path / "p", FADE, fog=FOG)
    eager = render(show, tmp_path / "eager", video=False)
    assert read_exr_header(eager.out / "frames" / "f000015.exr")["showrender:fog_march"] == "eager"
    compiled = render(show, tmp_path / "compiled", video=False, compile=True)
    fast = "fused" if fused_fog_problem() is None else "compiled"  # the C++ kernel where it builds
    assert read_exr_header(compiled.out / "frames" / "f000015.exr")["showrender:fog_march"] == fast
    for name in ("frames/f000015.exr", "holds/cue_2_f000030.exr"):
        ref, _ = read_exr(eager.out / name)
        np.testing.assert_allclose(read_exr(compiled.out / name)[0], ref, rtol=2e-3, atol=1e-5 * ref.max())

    monkeypatch.setenv("SHOWRENDER_NO_FUSED_FOG", "1")
    monkeypatch.setattr(relight, "compiled_march_problem",
                        lambda steps, device, shadows=False: "InvalidCxxCompiler: no g++")
    said = []
    s = render_show(read_show(show), RenderOptions(out=tmp_path / "fallback", progress=False, video=False,
                                                   compile=True), echo=said.append)
    assert any(line.startswith("warning: torch.compile is not available (InvalidCxxCompiler") and
               line.endswith("(the fused fog kernel: SHOWRENDER_NO_FUSED_FOG is set)") for line in said), said
    assert read_exr_header(s.out / "frames" / "f000015.exr")["showrender:fog_march"] == "eager"


def test_cli_bad_show_is_one_line(tmp_path):
    show = make_project(tmp_path / "p", FADE + "  - {cue: 3, levels: {nobody: {intensity: 1}}}\n")
    result = CliRunner().invoke(cli, ["render", str(show), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "cues[2].levels.nobody: no fixture 'nobody' in the patch" in lines[0]


def test_cli_ranges_and_scale(tmp_path):
    show = make_project(tmp_path / "p", FADE, fog=FOG)
    out = tmp_path / "o"
    result = CliRunner().invoke(cli, ["render", str(show), "--out", str(out), "--cues", "2", "--from", "00:00:01:05",
                                      "--scale", "0.5", "--no-progress", "--no-video"])
    assert result.exit_code == 0, result.output
    frames = sorted(p.name for p in (out / "frames").glob("*.exr"))
    assert frames[0] == "f000015.exr" and frames[-1] == "f000029.exr"
    img, _ = read_exr(out / "frames" / "f000020.exr")
    assert img.shape == (16, 24, 3)
    assert "rendered test" in result.output
