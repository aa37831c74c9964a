"""--resume knows what changed: fingerprints per unit, one render per folder, drafts apart."""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from showfiles import make_project
from showrender.cli.main import cli
from showrender.formats.exr import read_exr_header
from showrender.formats.show_yaml import read_show
from showrender.pipeline.provenance import RenderFolderError
from showrender.pipeline.show_render import Progress, RenderOptions, render_show

FOG = "fog: {density: 0.05, albedo: 0.9, anisotropy: 0.2}\nrender: {fog_steps: 2, chunk_frames: 8}\n"
CUES = """  - {cue: 1, label: Dark, fade: 0, hold: 1, levels: {dim1: {intensity: 0}, spot1: {intensity: 0.3, aim: C}}}
  - {cue: 2, label: Up, fade: 2, hold: 1, levels: {dim1: {intensity: 1}}}
"""


def render(show_file, out, said=None, **kw):
    opts = RenderOptions(out=out, progress=False, video=kw.pop("video", False), **kw)
    return render_show(read_show(show_file), opts, echo=(said.append if said is not None else lambda s: None))


def digests(out: Path) -> dict[str, str]:
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*.exr")) + sorted(out.rglob("*.png")) if p.parent != out}


def test_a_full_render_refuses_a_folder_holding_a_draft(tmp_path):
    """The issue's case: a 0.25 draft, then the full size with --resume into the same folder."""
    show = make_project(tmp_path / "p", CUES, fog=FOG)
    out = tmp_path / "D"
    render(show, out, scale=0.5)
    before = digests(out)
    for resume in (True, False):
        with pytest.raises(RenderFolderError) as err:
            render(show, out, resume=resume)
        msg = str(err.value)
        assert "24x16 (scale 0.5" in msg and "48x32 (scale 1" in msg and "never share a folder" in msg
        assert "\n" not in msg
    assert digests(out) == before                      # nothing the draft wrote is touched
    result = CliRunner().invoke(cli, ["render", str(show), "--out", str(out), "--resume", "--no-progress",
                                      "--no-video"])
    assert result.exit_code == 2 and len(result.output.strip().splitlines()) == 1
    assert "never share a folder" in result.output


def test_drafts_default_to_their_own_folder(tmp_path, monkeypatch):
    show = make_project(tmp_path / "p", CUES, fog=FOG)
    monkeypatch.chdir(tmp_path)
    draft = render(show, None, scale=0.5)
    assert draft.out == Path("renders") / "test-draft"
    full = render(show, None, cues=(1, 1))
    assert full.out == Path("renders") / "test"
    assert read_exr_header(tmp_path / "renders/test/holds/cue_1_f000000.exr")["dataWindow"][1][0] == 47
    assert read_exr_header(tmp_path / "renders/test-draft/holds/cue_1_f000000.exr")["dataWindow"][1][0] == 23
    assert json.loads((tmp_path / "renders/test-draft/render.json").read_text())["scale"] == 0.5


def test_resume_re_renders_the_units_a_cue_edit_changes_and_reuses_the_rest(tmp_path):
    show = make_project(tmp_path / "p", CUES, fog=FOG)
    out = tmp_path / "out"
    first = render(show, out)
    assert first.skipped_chunks == 0
    edited = CUES.replace("dim1: {intensity: 1}", "dim1: {intensity: 0.6}")
    show.write_text(show.read_text().replace(CUES, edited))
    said = []
    s = render(show, out, said, resume=True)
    # units: cue 1's hold | 3 chunks of cue 2's fade, the last with cue 2's hold: the edit reaches cue 2 only
    assert s.skipped_chunks == 1 and s.rendered == {"changed": 3}
    assert s.images_written == 21
    assert any("resume: 1 of 4 unit(s) already complete" in line and "3 re-rendered (3 changed)" in line
               for line in said)
    clean = render(show, tmp_path / "clean")
    assert digests(out) == digests(clean.out)          # byte for byte what a fresh render of the edit gives
    again = render(show, out, resume=True)
    assert again.skipped_chunks == 4 and again.images_written == 0


def test_venue_version_and_options_are_in_the_fingerprint(tmp_path, monkeypatch):
    show = make_project(tmp_path / "p", CUES, fog=FOG)
    out = tmp_path / "out"
    render(show, out)
    fp = read_exr_header(out / "holds/cue_1_f000000.exr")["showrender:fingerprint"]
    assert len(fp) == 64
    # a re-baked pass: every unit (all use the venue) is rendered again
    pass_file = tmp_path / "p/venues/floor/lights/L2.exr"
    st = pass_file.stat()
    os.utime(pass_file, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    s = render(show, out, resume=True)
    assert s.skipped_chunks == 0 and s.rendered == {"changed": 4}
    # the exposure (PNG previews) is an option of the render, not of the folder: re-rendered, not refused
    show.write_text(show.read_text().replace("fps: 10\n", "fps: 10\nexposure_ev: 1\n"))
    assert render(show, out, resume=True).rendered == {"changed": 4}
    monkeypatch.setattr("showrender.version.__version__", "999.0")  # where every layer reads it
    assert render(show, out, resume=True).rendered == {"changed": 4}
    assert render(show, out, resume=True).skipped_chunks == 4
    # fog steps make another render: refused with or without --resume
    with pytest.raises(RenderFolderError, match="fog_steps 2.*fog_steps 3.*fog_steps differ"):
        render(show, out, fog_steps=3)


def test_a_re_baked_distance_map_renders_again_on_resume(tmp_path):
    """A light's distance map (``lights[].shadow``) shadows the fog in its beam: a map baked
    again in place (the same venue.json) changes the units' fingerprints as a re-baked pass
    does, so --resume renders them again instead of keeping frames with the old shafts."""
    import json

    import numpy as np

    from showrender.formats.exr import write_exr
    from synthetic import box_distance_map

    show = make_project(tmp_path / "p", CUES, fog=FOG)
    venue = tmp_path / "p/venues/floor"
    doc = json.loads((venue / "venue.json").read_text())
    light = next(entry for entry in doc["lights"] if entry["id"] == "L1")
    light["shadow"] = "lights/L1_shadow.exr"
    (venue / "venue.json").write_text(json.dumps(doc))

    def bake(z):  # a box under L1 at height z, metres
        depth = box_distance_map(np.array(light["position"]), [-0.4, -0.3, z - 0.1], [0.4, 0.3, z + 0.1], rows=64)
        write_exr(venue / "lights/L1_shadow.exr", depth[..., None], channels="Z", half=True)

    bake(3.5)
    out = tmp_path / "out"
    render(show, out)
    assert render(show, out, resume=True).skipped_chunks == 4
    bake(2.0)
    s = render(show, out, resume=True)
    assert s.skipped_chunks == 0 and s.rendered == {"changed": 4}


def test_resume_renders_again_a_unit_whose_file_was_cut_short(tmp_path):
    """A file cut short keeps its header, fingerprint and all (a copy of the folder that was
    interrupted, a full disk under a showrender that did not check its files): its unit is
    rendered again, as for a missing file, and ends whole; the other units are kept."""
    show = make_project(tmp_path / "p", CUES, fog=FOG.replace("chunk_frames: 8}", "chunk_frames: 8, previews: all}"))
    out = tmp_path / "out"
    render(show, out)
    whole = digests(out)
    for name in ("frames/f000012.exr", "holds/cue_1_f000000.png"):   # two units: cue 2's fade, cue 1's hold
        data = (out / name).read_bytes()
        (out / name).write_bytes(data[: len(data) - 100])
    s = render(show, out, resume=True)
    assert s.rendered == {"incomplete": 2} and s.skipped_chunks == 2
    assert digests(out) == whole


def test_resume_does_not_trust_files_it_did_not_make(tmp_path):
    show = make_project(tmp_path / "p", CUES, fog=FOG)
    out = tmp_path / "out"
    render(show, out, previews="all")
    (out / "frames" / "f000012.exr").write_bytes(b"not an exr")      # a damaged or foreign file
    (out / "frames" / "f000020.png").unlink()                          # a missing preview
    s = render(show, out, resume=True, previews="all")
    assert s.skipped_chunks == 2 and s.rendered == {"changed": 1, "incomplete": 1}
    assert read_exr_header(out / "frames" / "f000012.exr")["showrender:fingerprint"]
    assert (out / "frames" / "f000020.png").is_file()


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_progress_counts_show_frames_and_prints_plain_lines_off_a_terminal():
    from showrender.model.show import Segment
    from showrender.pipeline.show_render import Chunk

    clock, stream = FakeClock(), io.StringIO()
    hold, fade = Segment("hold", "1", "Preset", 0, 30), Segment("transition", "2", "Up", 30, 40)
    p = Progress("demo", 10, total_frames=40, done_frames=0, total_images=8, every_s=5, stream=stream, clock=clock)
    assert p.bar is None                               # a StringIO is not a terminal: no carriage returns
    clock.t += 2
    p.image(Chunk(hold, 0, 30), 0)                     # one still: 30 frames of the show
    assert stream.getvalue() == ""                     # not yet 5 s
    for i in range(30, 35):
        clock.t += 1
        p.image(Chunk(fade, 30, 40), i)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1 and "\r" not in stream.getvalue()
    assert lines[0].startswith("demo: 33/40 frames (82.5 %)")
    assert "cue 2 transition 00:00:03:02" in lines[0] and "images/s" in lines[0]
    assert "0:00:05 elapsed" in lines[0] and "0:00:05 left" in lines[0]   # 4 images in 5 s, 5 left after this
    p.close()
    assert stream.getvalue().splitlines()[-1].startswith("demo: 35/40 frames")


def test_cli_progress_lines_in_a_log(tmp_path):
    show = make_project(tmp_path / "p", CUES, fog=FOG)
    result = CliRunner().invoke(cli, ["render", str(show), "--out", str(tmp_path / "o"), "--no-video",
                                      "--progress-every", "0"])
    assert result.exit_code == 0, result.output
    lines = [line for line in result.output.splitlines() if line.startswith("test: ") and " frames (" in line]
    assert len(lines) >= 22                             # one per image, and the last
    assert lines[-1].startswith("test: 40/40 frames (100.0 %)") and "cue 2 hold 00:00:03:00" in lines[-1]
    assert "\r" not in result.output


def test_the_issue_case_on_the_demo_show(tmp_path):
    """`render cues/demo.yaml --cues 1-2 --scale 0.25 --out D`, then full size with --resume."""
    demo = Path(__file__).resolve().parents[2] / "cues" / "demo.yaml"
    out = tmp_path / "D"
    args = ["render", str(demo), "--cues", "1-2", "--out", str(out), "--fog-steps", "1", "--no-video", "--no-progress"]
    draft = CliRunner().invoke(cli, args + ["--scale", "0.25"])
    assert draft.exit_code == 0, draft.output
    before = digests(out)
    assert read_exr_header(out / "holds/cue_1_f000000.exr")["dataWindow"][1][0] == 239
    full = CliRunner().invoke(cli, args + ["--resume"])
    assert full.exit_code == 2
    assert full.output.strip().splitlines() == [
        f"error: {out}: holds a render of show 'demo' at 240x135 (scale 0.25, fog_steps 1, fog_scale 0.5, motion_samples 1); "
        "this render is show 'demo' at 960x540 (scale 1, fog_steps 1, fog_scale 0.5, motion_samples 1) (width, height, scale "
        "differ): a draft and a full render never share a folder; render into another --out (by default "
        f"renders/demo/ for a full render, renders/demo-draft/ for a draft) or remove {out}"]
    assert digests(out) == before


def test_a_shortened_show_leaves_no_frames_of_the_longer_one(tmp_path):
    """Cue 2's fade cut from 2 s to 1 s, rendered again into its folder (with or without
    --resume): frames 25-34 and the hold still under its old frame number stayed among the new
    files, listed in no manifest, and an image-sequence import of frames/ took them as the
    show's end. A whole render now removes the images its manifest does not hold; the user's
    own files stay, and a render of a cue range removes nothing outside it."""
    show = make_project(tmp_path / "p", CUES, fog=FOG)
    out = tmp_path / "out"
    render(show, out)
    (out / "frames" / "notes.txt").write_text("mine")
    render(show, out, cues=(2, 2))  # a range: the rest of the show is the earlier render's
    assert len(list((out / "frames").glob("f*.exr"))) == 20
    make_project(tmp_path / "p", CUES.replace("fade: 2", "fade: 1"), fog=FOG)
    said = []
    render(show, out, said, resume=True)
    listed = {f["path"] for f in json.loads((out / "manifest.json").read_text())["files"]}
    on_disk = {str(p.relative_to(out)) for p in out.glob("*/*.*") if p.parent.name in ("frames", "holds")}
    assert on_disk == {p for p in listed if p.startswith(("frames/", "holds/"))} | {"frames/notes.txt"}
    assert len(list((out / "frames").glob("f*.exr"))) == 10
    assert any(line.startswith("removed 12 image(s) of an earlier render that this show no longer has (frames/f")
               for line in said), said


def test_previews_turned_off_take_the_earlier_previews_away(tmp_path):
    """render.previews all, then none: the earlier render's PNGs stayed beside the new EXRs
    (a preview of a look the frame no longer has, after a cue edit); each frame written now
    removes the preview it does not make, in a cue range too."""
    show = make_project(tmp_path / "p", CUES, fog=FOG.replace("render: {", "render: {previews: all, "))
    out = tmp_path / "out"
    render(show, out)
    assert len(list(out.glob("*/*.png"))) == 22  # cue 2's 20 fade frames and both holds
    make_project(tmp_path / "p", CUES, fog=FOG.replace("render: {", "render: {previews: none, "))
    render(show, out, cues=(2, 2))
    assert [str(p.relative_to(out)) for p in out.glob("*/*.png")] == ["holds/cue_1_f000000.png"]  # not in the range
    render(show, out)
    assert not list(out.glob("*/*.png"))
