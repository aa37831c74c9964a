"""Conformance sweep: every fixture of the OFL and QLC+ libraries and every file of gdtf-more/.

Each file loads (or is refused with the reason in ``REFUSED``) and every mode
passes :func:`library_sweep.check_mode` and the footprint/channel-order check,
except the (file, mode, problem) entries of ``library_expected.EXPECTED``: each
of those must still fail exactly so, so the table shrinks as readers are fixed
(the ``gdtf`` entries belong to the GDTF reader). Counts are in
docs/fixtures.md, "Conformance sweep".

Marked ``slow``; the whole sweep runs in CI (about 4 CPU minutes on the shared
2-core machine; every file loads, one mode per file gets 300 random frames,
the others 12).
"""

from __future__ import annotations

import zlib
from pathlib import Path

import pytest

from tests.formats.library_expected import EXPECTED, REFUSED
from tests.formats.library_sweep import sweep_file

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "data"
LIBRARIES = {
    "ofl": (SHARED / "libraries" / "ofl" / "fixtures", "**/*.json"),
    "qlcplus": (SHARED / "libraries" / "qlcplus", "**/*.qxf"),
    "gdtf": (SHARED / "gdtf-more", "*.gdtf"),
}
CHUNKS = 8  # files per library in this many test items: failures name the file, items stay few

pytestmark = pytest.mark.slow


def _files(library: str) -> list[str]:
    base, pattern = LIBRARIES[library]
    return sorted(str(p.relative_to(base)) for p in base.glob(pattern)) if base.is_dir() else []


def _items():
    for library in LIBRARIES:
        files = _files(library)
        for k in range(CHUNKS if library != "gdtf" else 1):
            chunk = [f for f in files if library == "gdtf" or zlib.crc32(f.encode()) % CHUNKS == k]
            if chunk:
                yield pytest.param(library, chunk, id=f"{library}-{k}")


@pytest.mark.parametrize("library,files", list(_items()))
def test_library_sweep(library, files):
    base, _ = LIBRARIES[library]
    unexpected, fixed = [], []
    for rel in files:
        key = f"{library}/{rel}"
        prof, problems = sweep_file(base / rel, library, rel)
        if isinstance(prof, str):  # refused: the reason must be the right one
            want = REFUSED.get(key)
            if want is None or want not in prof:
                unexpected.append(f"{key}: refused: {prof}")
            continue
        if key in REFUSED:
            unexpected.append(f"{key}: loads, but the table says it is refused ({REFUSED[key]})")
        expected = {m: e for (k, m), e in EXPECTED.items() if k == key}
        for mode, found in problems.items():
            want = expected.pop(mode, None)
            if want is None:
                unexpected += [f"{key} [{mode}]: {p}" for p in found]
            elif not any(want[0] in p for p in found):
                unexpected.append(f"{key} [{mode}]: fails otherwise than the table says ({want[0]!r}): {found}")
        fixed += [f"{key} [{m}]: passes now; remove it from library_expected.EXPECTED ({e[0]!r})"
                  for m, e in expected.items()]
    assert not unexpected and not fixed, "\n".join(unexpected + fixed)


def test_the_tables_name_real_files():
    for key in list(REFUSED) + [k for k, _ in EXPECTED]:
        library, rel = key.split("/", 1)
        base, _ = LIBRARIES[library]
        if base.is_dir():
            assert (base / rel).is_file(), key
    for (key, mode), (problem, reason) in EXPECTED.items():
        assert problem and reason, (key, mode)
