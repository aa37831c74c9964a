"""Memory stays bounded on each reader's worst input (issue 12): measured as the peak RSS a
child process gains over its imports (``ru_maxrss``), with an address-space limit as well."""

from __future__ import annotations

import io
import struct
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import harness

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from hostile import BIG_INT, billion_laughs, deep_json, huge_png, merge_bomb  # noqa: E402

PEAK_MB = 400  # far below the 2-3 GB the small hostile inputs took before the limits


def _exr_claiming(path: Path, side: int) -> Path:
    from showrender.formats.exr import write_exr

    write_exr(path, np.zeros((4, 4, 3), np.float32), compression="none")
    data = bytearray(path.read_bytes())
    at = data.find(b"dataWindow\0box2i\0") + len(b"dataWindow\0box2i\0") + 4
    data[at:at + 16] = struct.pack("<iiii", 0, 0, side - 1, side - 1)
    path.write_bytes(data)
    return path


def _xml_bomb(root: str) -> str:
    ents = "".join(f'<!ENTITY e{i} "{"&e%d;" % (i - 1) * 10 if i else "lol" * 10}">' for i in range(10))
    return f'<?xml version="1.0"?><!DOCTYPE {root} [{ents}]><{root}>&e9;</{root}>'


def _zip_bomb(path: Path) -> Path:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("description.xml", b"<" + b" " * (200 << 20) + b"/>")
    path.write_bytes(buf.getvalue())
    return path


def _worst(target: str, folder: Path) -> list[Path]:
    """The worst inputs known for one reader, built here (each small on disk)."""
    folder.mkdir(parents=True, exist_ok=True)
    text = {
        "look:look-json": ['{"lights": ' + deep_json(200_000) + "}", '{"lights": {"a": ' + BIG_INT * 10 + "}}"],
        "profile:ofl-json": ['{"availableChannels": ' + deep_json(200_000) + "}"],
        "venue:showrender-venue": ['{"format": "showrender-venue/1", "x": ' + deep_json(200_000) + "}"],
        "show:show-yaml": ["showrender: 1\nnotes:\n" + "".join(f"  {l}\n" for l in billion_laughs().splitlines()),
                           "showrender: 1\nnotes:\n" + "".join(f"  {l}\n" for l in merge_bomb().splitlines())],
        "profile:qlc-qxf": [_xml_bomb("FixtureDefinition")],
        "workspace:qlc-qxw": [_xml_bomb("Workspace")],
    }
    suffix = {"look:look-json": ".json", "profile:ofl-json": ".json", "venue:showrender-venue": ".json",
              "show:show-yaml": ".yaml", "profile:qlc-qxf": ".qxf", "workspace:qlc-qxw": ".qxw"}
    if target in text:
        out = []
        for i, t in enumerate(text[target]):
            p = folder / f"worst{i}{suffix[target]}"
            p.write_text(t)
            out.append(p)
        return out
    if target == "image:png":
        return [huge_png(folder / "worst.png")]
    if target == "image:exr":
        return [_exr_claiming(folder / "worst.exr", 40_000)]
    if target == "profile:gdtf":
        return [_zip_bomb(folder / "worst.gdtf")]
    return []


@pytest.fixture(scope="module")
def targets(tmp_path_factory):
    if not harness.SHARED.is_dir():
        pytest.skip(f"shared sample data not found at {harness.SHARED}")
    return harness.discover(tmp_path_factory.mktemp("mem"))


def test_memory_on_the_worst_inputs(targets, tmp_path):
    measured = {}
    for t in targets:
        worst = _worst(t.id, tmp_path / t.id.replace(":", "-"))
        if not worst:
            continue
        if t.id == "show:show-yaml":  # beside a venue, as a show lives
            harness._layout(t, tmp_path / "show")
            worst = [Path(shutil_copy(p, tmp_path / "show" / "cues")) for p in worst]
        results = harness.run_target(t, list(enumerate(worst)), timeout=60)
        for r in results:
            measured[f"{t.id} {r.path.name}"] = (r.outcome, r.peak_mb)
    bad = {k: v for k, v in measured.items() if v[0] in harness.FAILURES or v[1] > PEAK_MB}
    assert len(measured) >= 9 and not bad, (bad, measured)


def shutil_copy(src: Path, folder: Path) -> Path:
    import shutil

    folder.mkdir(parents=True, exist_ok=True)
    return Path(shutil.copy(src, folder / src.name))
