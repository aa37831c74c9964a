"""``showrender formats`` tells the truth about what is written."""

from __future__ import annotations

from click.testing import CliRunner

from showrender.cli.main import cli
from showrender.formats.video import CODECS


def test_formats_lists_the_movie_writers_render_uses():
    result = CliRunner().invoke(cli, ["formats"])
    assert result.exit_code == 0
    rows = {line.split()[0]: line for line in result.output.splitlines() if line.startswith("  ")}
    assert rows["mp4"].split()[1] == "read/write" and ".mp4" in rows["mp4"]
    assert rows["mov"].split()[1] == "read/write" and "prores" in rows["mov"]
    for codec, (_, _, suffix) in CODECS.items():           # every codec render offers is listed as a writer
        assert f"--codec {codec}" in rows[suffix.lstrip(".")]
    assert rows["mkv"].split()[1] == "read"
