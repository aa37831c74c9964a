"""The README's Python example runs as written, and the public surface is visible."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

import showrender

ROOT = Path(__file__).resolve().parents[1]


def _python_example() -> str:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has no Python example"
    return blocks[0]


def test_readme_python_example_runs(tmp_path, capsys):
    code = _python_example()
    cwd = os.getcwd()
    os.chdir(tmp_path)
    # The example names repository paths; run it with them under tmp_path.
    (tmp_path / "venues").symlink_to(ROOT / "venues")
    try:
        exec(compile(code, "README.md", "exec"), {})
    finally:
        os.chdir(cwd)
    assert (tmp_path / "fog-gobo.exr").stat().st_size > 0
    png = tmp_path / "fog-gobo.png"
    from showrender.formats.display_image import read_image

    preview = read_image(png)
    assert preview.ndim == 3 and preview.shape[2] >= 3 and np.asarray(preview).max() > 0
    assert "(2, " in capsys.readouterr().out


def test_dir_and_help_list_the_public_functions():
    names = dir(showrender)
    for name in ("load_venue", "render_look", "render_looks", "save_exr", "save_preview", "ShowrenderError"):
        assert name in names
        assert name in (showrender.__doc__ or "")


def test_missing_gpu_error_speaks_python_to_a_python_caller(monkeypatch):
    import torch

    from showrender.pipeline.device import resolve_device

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(showrender.ShowrenderError, match=r'device="cpu"') as err:
        resolve_device("cuda")
    assert "--device" not in str(err.value)
    with pytest.raises(showrender.ShowrenderError, match="--device cpu"):
        resolve_device("cuda", advice="--device cpu")
