"""What a person sees in the output folder: captions on previews, the per-cue summary."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from showfiles import make_project
from showrender.errors import ShowrenderError
from showrender.formats.display_image import read_image
from showrender.formats.exr import read_exr
from showrender.formats.show_yaml import read_show
from showrender.pipeline.display import to_display
from showrender.pipeline.show_render import RenderOptions, prepare, render_show, write_cue_split

ROOT = Path(__file__).resolve().parents[2]
CUES = """  - {cue: 1, label: Dark, fade: 0, hold: 1, levels: {dim1: {intensity: 0.5}, spot1: {intensity: 0.3, aim: C}}}
  - {cue: 2, label: Up, fade: 1, hold: 1, levels: {dim1: {intensity: 1}}}
"""


def render(show_file, out, **kw):
    return render_show(read_show(show_file), RenderOptions(out=out, progress=False, **kw), echo=lambda s: None)


def png8(path: Path) -> np.ndarray:
    return np.round(read_image(path)[:, :, :3] * 255).astype(np.uint8)


def decoded(movie: Path) -> np.ndarray:
    import av

    with av.open(str(movie)) as c:
        return np.stack([f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])])


def test_caption_on_previews_and_not_in_the_movie(tmp_path):
    plain = render(make_project(tmp_path / "a", CUES, width=96, height=64, extra="render: {caption: none, previews: all}\n"),
                   tmp_path / "plain")
    shown = render(make_project(tmp_path / "b", CUES, width=96, height=64, extra="render: {caption: previews, previews: all}\n"),
                   tmp_path / "shown")
    for name in ("frames/f000015", "holds/cue_2_f000020"):
        exr, _ = read_exr(shown.out / f"{name}.exr")
        clean = to_display(exr[:, :, :3], 0.0)
        got = png8(shown.out / f"{name}.png")
        differs = np.any(got != clean, axis=2)
        assert differs[-16:, :48].mean() > 0.1          # the caption box at the bottom left
        assert not differs[:-24].any()                  # nothing else touched
        assert np.array_equal(png8(plain.out / f"{name}.png"), clean)
    # the movie stays clean, as a resume rebuilds it from files too
    assert np.array_equal(decoded(shown.movie), decoded(plain.movie))
    both = render(make_project(tmp_path / "c", CUES, width=96, height=64, extra="render: {caption: both, previews: all}\n"),
                  tmp_path / "both")
    assert not np.array_equal(decoded(both.movie), decoded(plain.movie))
    assert np.array_equal(png8(both.out / "frames/f000015.png"), png8(shown.out / "frames/f000015.png"))


def test_caption_mode_and_the_older_video_caption_must_agree(tmp_path):
    assert read_show(make_project(tmp_path / "a", CUES, extra="render: {video: {caption: true}}\n")).render.caption \
        == "movie"
    assert read_show(make_project(tmp_path / "b", CUES)).render.caption == "none"
    with pytest.raises(ShowrenderError, match="render.caption is 'previews' but render.video.caption is true"):
        read_show(make_project(tmp_path / "c", CUES, extra="render: {caption: previews, video: {caption: true}}\n"))
    with pytest.raises(ShowrenderError, match="render.caption"):
        read_show(make_project(tmp_path / "d", CUES, extra="render: {caption: always}\n"))


def test_cue_summary_of_the_demo_show(tmp_path):
    """cues.txt / cues.json say, per cue, which fixtures are on, their level, colour and aim."""
    show = read_show(ROOT / "cues" / "demo.yaml")
    prep = prepare(show, RenderOptions(scale=0.25))
    write_cue_split(prep, tmp_path)
    doc = json.loads((tmp_path / "cues.json").read_text())
    cues = {c["cue"]: c for c in doc["cues"]}
    assert list(cues) == ["1", "2", "3", "3.5", "4", "5"]
    assert cues["1"]["on"] == []                                        # the preset is in black
    on3 = {f["fixture"]: f for f in cues["3"]["on"]}
    assert set(on3) == {"spot2", "spot3", "canL", "canR"}
    spot2 = on3["spot2"]
    assert spot2["level"] == pytest.approx(1.0) and spot2["color_hex"] == "#ff8000" and spot2["gobo"] == "breakup"
    assert spot2["aim"]["marks"][0] == "DSC"                            # programmed `aim: DSC`
    assert on3["canL"]["level"] == pytest.approx(0.2, abs=0.01)         # RGBW par: its emitters are its level
    on4 = {f["fixture"]: f for f in cues["4"]["on"]}
    assert len(on4) == 10 and on4["spot2"]["aim"]["marks"][0] == "SR"  # cue 4 moves spot2 to stage right
    assert on4["front1"]["aim"]["marks"][0] == "DSC"
    text = (tmp_path / "cues.txt").read_text()
    assert "cue 3 Verse (hold at 00:00:05:15): 4 on" in text
    assert any(line.split()[:3] == ["spot2", "100", "%"] and "#ff8000" in line and "on DSC" in line
               for line in text.splitlines())
    assert "transition cue 2" in text                                   # the cue split stays
