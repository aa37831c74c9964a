"""Every real GDTF file: loads (or is refused in one line), and every mode evaluates and lights.

The files: ``../shared/data/gdtf``, ``gdtf-more`` (several authors, GDTF 1.0
to 1.2) and the GDTFs inside ``../shared/data/mvr/*.mvr``. For every mode with
channels: the model evaluates the defaults, all-zero, all-255 and seeded
random frames into a finite physical state; ``intensity: 1`` lights the
fixture; ``#ff0000`` makes red where the mode can mix or pick red. The
modes that cannot pass are listed below with the reason, each asserted as
such (a row that starts passing fails the test, so the table only shrinks).
"""

from __future__ import annotations

import math
import random
import re
import zipfile
from pathlib import Path

import pytest

from showrender.dmx.model import BeamTarget, FixtureModel
from showrender.errors import ShowrenderError
from showrender.formats import gdtf

RANDOM_FRAMES = 25

#: (file name, mode name pattern) -> why the check fails; "intensity" or "red" says which check.
CANNOT = {
    # user-made files with Dimmer, Pan, Tilt, Zoom and no colour channel at all
    ("Custom@Roxx_Cluster_B4_FC.gdtf", r"DMX Mode"): ("red", "no colour channel in the file"),
    ("MomentFactory-resources-test.gdtf", r"DMX Mode"): ("red", "no colour channel in the file"),
    ("Custom@Light Instr Robe ColorWash 2500 AT.gdtf", r"DMX Mode"): ("red", "no colour channel in the file"),
    # Astera effect modes: colour from ColorMacro programs / virtual wheels of effects
    ("Astera LED Technology@AX2-100 PixelBar.gdtf", r"15: Effect Mode Fix"): ("red", "colour only as effect programs"),
}

#: Failures awaiting the physical model (showrender/dmx/model.py), not the reader: allowed to pass (none left).
PENDING: dict = {}


def _files(shared: Path, tmp: Path) -> list[Path]:
    files = sorted([*shared.glob("gdtf/*.gdtf"), *shared.glob("gdtf-more/*.gdtf")])
    for mvr in sorted(shared.glob("mvr/*.mvr")):
        with zipfile.ZipFile(mvr) as zf:
            for name in zf.namelist():
                if name.lower().endswith(".gdtf"):
                    out = tmp / mvr.stem / Path(name).name
                    out.parent.mkdir(exist_ok=True)
                    out.write_bytes(zf.read(name))
                    files.append(out)
    return files


def _listed(table, file: str, mode: str):
    for (f, pattern), value in table.items():
        if f == file and re.fullmatch(pattern, mode):
            return value
    return None


def _finite(state) -> bool:
    values = [state.intensity, state.pan_deg, state.tilt_deg, state.zoom_deg, state.field_angle_deg,
              state.output_cd, *state.color]
    return all(math.isfinite(v) for v in values) and 0.0 <= state.intensity <= 1.0 + 1e-9 and state.zoom_deg > 0


def _lit(state) -> bool:
    return state.intensity * state.shutter_factor() * max(state.color) > 0.05


def _red(state) -> bool:
    r, g, b = state.color
    return _lit(state) and r > 0 and g <= 0.2 * r and b <= 0.2 * r


def _can_make_colour(model: FixtureModel) -> bool:
    types = {cap.type for ch in model._channels_in_mode() for cap in ch.capabilities}
    return bool(types & {"ColorIntensity", "ColorHue", "ColorPreset"}) or any(
        s.type == "Color" for w in model.profile.wheels.values() for s in w.slots) and "WheelSlot" in types


@pytest.mark.slow
def test_every_gdtf_mode_evaluates_lights_and_makes_red(shared, tmp_path):
    files = _files(shared, tmp_path)
    assert len(files) >= 13
    rnd = random.Random(15800)
    failures: dict[tuple[str, str], str] = {}
    counts = {"files": 0, "modes": 0, "empty": 0}
    for path in files:
        try:
            prof = gdtf.read(path)
        except ShowrenderError as err:  # a refusal is one line naming the file
            assert "\n" not in str(err) and path.name in str(err)
            failures[(path.name, "*")] = "refused"
            continue
        counts["files"] += 1
        for mode in prof.modes:
            if mode.footprint == 0:
                counts["empty"] += 1
                assert any(mode.name in w for w in prof.warnings)
                continue
            counts["modes"] += 1
            model = FixtureModel(prof, mode.name)
            n = mode.footprint
            frames = [bytes(model.defaults()), bytes(n), bytes([255] * n)]
            frames += [bytes(rnd.randrange(256) for _ in range(n)) for _ in range(RANDOM_FRAMES)]
            for frame in frames:
                assert _finite(model.evaluate(frame)), (path.name, mode.name, frame)
            if not _lit(model.evaluate(bytes(model.encode(BeamTarget(intensity=1.0))[0]))):
                failures[(path.name, mode.name)] = "intensity"
            dmx, warnings = model.encode(BeamTarget(intensity=1.0, color="#ff0000"))
            if not _red(model.evaluate(bytes(dmx))) and (path.name, mode.name) not in failures:
                failures[(path.name, mode.name)] = "red"
                if not _can_make_colour(model):  # then the encoder says so
                    assert any("cannot make colours" in w for w in warnings), (path.name, mode.name, warnings)
    unexpected = {k: v for k, v in failures.items()
                  if (_listed(CANNOT, *k) or _listed(PENDING, *k) or (None,))[0] != v}
    assert not unexpected, unexpected
    for (file, pattern), (check, reason) in CANNOT.items():
        hits = [k for k in failures if k[0] == file and re.fullmatch(pattern, k[1])]
        # every "cannot" row still fails (or lists no mode that passes): the table only shrinks
        modes = [m for p in files if p.name == file for m in gdtf.read(p).modes if re.fullmatch(pattern, m.name)]
        assert modes and len(hits) == len(modes), (file, pattern, reason)
    assert counts["files"] == len(files) and counts["modes"] >= 200, counts
