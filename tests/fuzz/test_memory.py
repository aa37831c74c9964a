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


def _showrec_bombs(folder: Path, seeds: list[Path]) -> list[Path]:
    """A seed's header, then one block whose payload inflates to 60 MiB of zeros (under the
    64 MiB block limit: inflated, then refused as records), and one whose header claims
    3 GiB (refused before inflating); no index, so the reader scans the block headers."""
    import zlib

    from showrender.formats.showrec import BLOCK_HEAD, BLOCK_MAGIC, CRC, ShowrecReader

    with ShowrecReader(seeds[0]) as r:
        start = r.blocks[0].offset
    head = seeds[0].read_bytes()[:start]
    out = []
    for name, raw_len, payload in (("inflate", 60 << 20, zlib.compress(bytes(60 << 20), 9)),
                                   ("claim", 3 << 30, zlib.compress(b"\x00" * 1000))):
        block = BLOCK_HEAD.pack(BLOCK_MAGIC, 0, 0, 0, 1, len(payload), raw_len, zlib.crc32(payload), 1, 0)
        block += struct.pack("<I", 1)
        block += CRC.pack(zlib.crc32(block)) + payload
        p = folder / f"worst-{name}.showrec"
        p.write_bytes(head + block)
        out.append(p)
    return out


def _pcap_claims(folder: Path, seeds: list[Path]) -> list[Path]:
    """A pcap whose first record claims 4 GiB, and a pcapng whose first block does."""
    pcap = folder / "worst.pcap"
    pcap.write_bytes(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1)
                     + struct.pack("<IIII", 0, 0, 0xFFFFFFF0, 0xFFFFFFF0) + b"\x00" * 64)
    ng = folder / "worst.pcapng"
    ng.write_bytes(struct.pack("<II", 0x0A0D0D0A, 0xFFFFFFF0) + struct.pack("<IHHq", 0x1A2B3C4D, 1, 0, -1)
                   + b"\x00" * 64)
    return [pcap, ng]


def _long_lines(folder: Path, seeds: list[Path]) -> list[Path]:
    """CSV and OLA lines of millions of values (8-12 MB on disk)."""
    csv = folder / "worst.csv"
    csv.write_text("time_s,universe,channel,value\n0,1,1," + "9" * 8_000_000 + "\n")
    ola = folder / "worst.show"
    ola.write_text("1 " + ",".join(["255"] * 3_000_000) + "\n25\n")
    return [csv, ola]


def _movie_claims(folder: Path, seeds: list[Path]) -> list[Path]:
    """The seed movie with its sample table claiming 2**31 samples, and its media box 4 GiB."""
    out = []
    for i, seed in enumerate(seeds[:1]):
        data = bytearray(seed.read_bytes())
        for box, at in ((b"stsz", 12), (b"stco", 8), (b"stts", 8)):
            k = data.find(box)
            if k > 0:
                data[k + at:k + at + 4] = struct.pack(">I", 0x7FFFFFFF)
        k = data.find(b"mdat")
        if k > 4:
            data[k - 4:k] = struct.pack(">I", 0xFFFFFFF0)
        p = folder / f"worst{i}{seed.suffix}"
        p.write_bytes(bytes(data))
        out.append(p)
    return out


_BUILDERS = {"timeline:showrec": _showrec_bombs, "timeline:dmx-pcap": _pcap_claims,
             "timeline:dmx-csv": lambda f, s: _long_lines(f, s)[:1],
             "timeline:ola-show": lambda f, s: _long_lines(f, s)[1:],
             "video:mp4": _movie_claims, "video:mov": _movie_claims, "video:mkv": _movie_claims}


def _worst(target: str, folder: Path, seeds: list[Path] = ()) -> list[Path]:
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
    if target in _BUILDERS:
        return _BUILDERS[target](folder, seeds)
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
        worst = _worst(t.id, tmp_path / t.id.replace(":", "-"), t.seeds)
        if not worst:
            continue
        if t.id == "show:show-yaml":  # beside a venue, as a show lives
            harness._layout(t, tmp_path / "show")
            worst = [Path(shutil_copy(p, tmp_path / "show" / "cues")) for p in worst]
        results = harness.run_target(t, list(enumerate(worst)), timeout=60)
        for r in results:
            measured[f"{t.id} {r.path.name}"] = (r.outcome, r.peak_mb)
    bad = {k: v for k, v in measured.items() if v[0] in harness.FAILURES or v[1] > PEAK_MB}
    assert len(measured) >= 20 and not bad, (bad, measured)
    # the timeline and movie readers are among them
    assert {k.split()[0] for k in measured} >= {"timeline:showrec", "timeline:dmx-pcap", "timeline:dmx-csv",
                                                "timeline:ola-show", "video:mp4", "video:mov", "video:mkv"}


def shutil_copy(src: Path, folder: Path) -> Path:
    import shutil

    folder.mkdir(parents=True, exist_ok=True)
    return Path(shutil.copy(src, folder / src.name))
