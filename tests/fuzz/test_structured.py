"""Hypothesis-driven fuzzing of the structured readers (issue 12).

The mutation harness (``harness.py``) flips bytes of real files; most of its
inputs are refused by the first parser. These strategies build inputs that
*parse* and are wrong one level down: the real show file, venue and looks
of the demo with one field (or several) replaced, removed or wrapped by a
value of another type, an out-of-range number, hostile text or deep
nesting; and ``.showrec`` files written from generated timelines, read back
whole, summarised, and then damaged one byte or one length at a time.

Every input must read or be refused with the project's own error
(``ShowrenderError``; ``NotMine`` where the registry asks); a valid
``.showrec`` must read back exactly what was written, and its summary (the
records walked without building frames) must equal the summary of its
decoded frames.

CI runs the ``showrender-ci`` profile (derandomized: the same examples on
every run, a few seconds per test); ``SHOWRENDER_HYPOTHESIS=showrender-long``
(``python scripts/fuzz.py --structured``) runs thousands, randomized.
"""

from __future__ import annotations

import copy
import json
import os
import shutil
import struct
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from showrender.errors import NotMine, ShowrenderError

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "venues" / "demo"

settings.register_profile("showrender-ci", max_examples=60, derandomize=True, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
settings.register_profile("showrender-long", max_examples=3000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
PROFILE = settings.get_profile(os.environ.get("SHOWRENDER_HYPOTHESIS", "showrender-ci"))

# -- values a stranger's file may hold where another was expected --------------------

HOSTILE_TEXT = st.sampled_from([
    "", " ", "\x00", "NaN", "-inf", "1e999", "9" * 5000, "../../etc/passwd", "/dev/zero", "a" * 5000,
    "\ud800".encode("utf-8", "surrogatepass").decode("utf-8", "replace"), "DSC@floor", "@", "#ff", "#zzzzzz",
    "open", "dots", "L99", "spot9", "C:\\\\x", "~", "*", "&x", "<<", "\n\n", "é", "🎭",
])
NUMBERS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70), st.sampled_from([0, -1, 1, 255, 256, 512, 513, 65535, 2**31, 2**63]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e308, -1e308, 5e-324, 1e9, -0.0]),
)
LEAVES = st.one_of(st.none(), st.booleans(), NUMBERS, HOSTILE_TEXT, st.text(max_size=20))
VALUES = st.recursive(LEAVES, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                      st.dictionaries(st.text(max_size=8), inner, max_size=4)),
                      max_leaves=12)


def deep(levels: int):
    out: object = 1
    for _ in range(levels):
        out = [out]
    return out


def paths(doc, prefix=()):
    """Every path (tuple of keys and indexes) into a JSON-like document."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from paths(v, prefix + (i,))


@st.composite
def edited(draw, base):
    """``base`` with 1 to 3 edits at drawn paths: a new value, a deletion, a wrap in a list,
    or nesting 70 levels deep (past max_depth)."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(sorted(set(paths(doc)) - {()}, key=repr)))
        parent = doc
        for k in where[:-1]:
            parent = parent[k]
        key = where[-1]
        how = draw(st.sampled_from(["value", "value", "value", "delete", "wrap", "deep"]))
        if how == "delete":
            del parent[key]
        elif how == "wrap":
            parent[key] = [parent[key]]
        elif how == "deep":
            parent[key] = deep(70)
        else:
            parent[key] = draw(VALUES)
        if not isinstance(doc, (dict, list)) or not doc:
            break
    return doc


def read_or_refuse(read, path: Path):
    """The reader's contract on any input: a result, or the project's own error."""
    try:
        return read(path)
    except (ShowrenderError, NotMine):
        return None


def dump_json(doc, path: Path) -> Path:
    path.write_text(json.dumps(doc, allow_nan=True))
    return path


# -- show files, venues, looks ------------------------------------------------------


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    """The demo show beside a copy of the demo venue, as a user's project lays out."""
    root = tmp_path_factory.mktemp("structured")
    shutil.copytree(DEMO, root / "venues" / "demo")
    (root / "cues").mkdir()
    return root


SHOW = yaml.safe_load((ROOT / "cues" / "demo.yaml").read_text())
VENUE = json.loads((DEMO / "venue.json").read_text())
LOOK = json.loads((DEMO / "looks" / "fog-gobo.json").read_text())


@PROFILE
@given(doc=edited(SHOW))
def test_show_files_with_wrong_fields_read_or_are_refused(project, doc):
    from showrender.formats.show_yaml import read_show

    path = project / "cues" / "fuzz.yaml"
    try:
        path.write_text(yaml.safe_dump(doc, allow_unicode=True))
    except (UnicodeEncodeError, yaml.YAMLError):
        assume(False)
    read_or_refuse(read_show, path)


@PROFILE
@given(doc=edited(VENUE))
def test_venue_json_with_wrong_fields_reads_or_is_refused(project, doc):
    from showrender.formats.venue_json import read_venue_json

    folder = project / "venues" / "fuzz"
    if not folder.is_dir():
        shutil.copytree(project / "venues" / "demo", folder)
    dump_json(doc, folder / "venue.json")
    read_or_refuse(read_venue_json, folder)


@PROFILE
@given(doc=edited(LOOK))
def test_looks_with_wrong_fields_read_or_are_refused(tmp_path, doc):
    from showrender.formats.look_json import read_look_json

    read_or_refuse(read_look_json, dump_json(doc, tmp_path / "look.json"))


# -- .showrec byte layouts ----------------------------------------------------------


@st.composite
def timelines(draw):
    """A recording: up to 4 universes, each with up to 3 sources (Art-Net, sACN with priority
    and sequence, USB), frames of 0-512 slots changing a few channels at a time (so the writer
    uses delta frames), non-level START codes, gap markers and counts."""
    from showrender.model.timeline import Count, Frame, Gap, Timeline

    frames = []
    t = draw(st.integers(0, 10**7))
    last: dict[tuple[int, str], bytearray] = {}
    for _ in range(draw(st.integers(1, 120))):
        t += draw(st.sampled_from([0, 1, 22_727, 25_000, 1_500_000]))
        u = draw(st.integers(1, 4))
        source = draw(st.sampled_from(["artnet:10.0.0.1", "sacn:0123abcd|Desk", "usb:/dev/ttyUSB0"]))
        start = draw(st.sampled_from([0, 0, 0, 0, 0xCC, 0x17]))
        slots = last.get((u, source))
        if slots is None or draw(st.integers(0, 9)) == 0:
            slots = bytearray(draw(st.binary(min_size=0, max_size=512)))
        else:
            slots = bytearray(slots)
            for _ in range(draw(st.integers(0, 4))):
                if slots:
                    slots[draw(st.integers(0, len(slots) - 1))] = draw(st.integers(0, 255))
        last[(u, source)] = slots
        sacn = source.startswith("sacn")
        frames.append(Frame(t, u, bytes(slots), start_code=start, source=source,
                            priority=draw(st.integers(0, 200)) if sacn else None,
                            sequence=draw(st.integers(0, 255)) if sacn else None))
    gaps = [Gap(g, g + draw(st.integers(1, 5_000_000)), draw(st.sampled_from([None, 1, 2])), draw(st.text(max_size=12)))
            for g in draw(st.lists(st.integers(0, t + 1), max_size=3))]
    counts = [Count(c, draw(st.sampled_from(["overflow", "corrupt", "sequence_lost"])), draw(st.integers(1, 1000)),
                    draw(st.sampled_from([None, 1, 3]))) for c in draw(st.lists(st.integers(0, t + 1), max_size=3))]
    return Timeline(frames=frames, gaps=gaps, counts=counts)


def _written(tmp_path: Path, tl, span_us: int) -> Path:
    from showrender.formats.showrec import ShowrecWriter

    path = tmp_path / "fuzz.showrec"
    with ShowrecWriter(path, flush_interval_s=None, block_span_us=span_us) as w:
        for f in tl.frames:  # in arrival order, as a recorder writes
            w.add_frame(f)
        for g in tl.gaps:
            w.add_gap(g)
        for c in tl.counts:
            w.add_count(c)
    return path


@PROFILE
@given(tl=timelines(), span=st.sampled_from([200_000, 2_000_000]))
def test_a_written_recording_reads_back_and_summarises_alike(tmp_path, tl, span):
    from showrender.formats.showrec import ShowrecReader

    from tests.formats.test_showrec_summary import ordered_summary

    path = _written(tmp_path, tl, span)
    with ShowrecReader(path) as r:
        back = r.timeline()
        fast = r.summary()
    key = lambda f: (f.t_us, f.universe, f.source, f.start_code, f.slots, f.priority, f.sequence)  # noqa: E731
    assert sorted(map(key, back.frames)) == sorted(map(key, tl.frames))
    # a gap of every universe (None) beside one of universe 1 at the same times: None sorts first
    gap = lambda g: (g.start_us, g.end_us, g.universe is not None, g.universe or 0, g.reason)  # noqa: E731
    assert sorted(map(gap, back.gaps)) == sorted(map(gap, tl.gaps))
    assert fast == ordered_summary(path)


@PROFILE
@given(tl=timelines(), at=st.floats(0, 1), how=st.sampled_from(["flip", "zero", "ff", "cut", "length"]),
       value=st.integers(0, 255))
def test_a_damaged_recording_reads_or_is_refused(tmp_path, tl, at, how, value):
    from showrender.formats.showrec import ShowrecReader

    path = _written(tmp_path, tl, 200_000)
    data = bytearray(path.read_bytes())
    i = min(len(data) - 1, int(at * len(data)))
    if how == "flip":
        data[i] ^= 1 << (value % 8)
    elif how == "zero":
        data[i] = 0
    elif how == "ff":
        data[i:i + 4] = b"\xff\xff\xff\xff"
    elif how == "cut":
        del data[i:]
    else:  # a length field made huge: every 4-byte word from here that looks small
        for k in range(i, max(i, len(data) - 4), 4):
            if struct.unpack_from("<I", data, k)[0] < 4096:
                struct.pack_into("<I", data, k, 0xFFFFFFF0 - value)
                break
    path.write_bytes(bytes(data))

    def read_all(p):
        with ShowrecReader(p) as r:
            r.summary()
            r.timeline()
            r.state_at(r.blocks[-1].last_us if r.blocks else 0)

    read_or_refuse(read_all, path)
