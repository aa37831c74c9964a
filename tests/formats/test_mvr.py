"""MVR reading (formats/mvr.py) and the GDTF beam lens (formats/gdtf.mode_geometry).

Exact answers first: the matrix layout and mm, nested groups, symbols,
address arithmetic, the GDTF lens offset read from the file's own numbers;
then the public samples; then hostile archives, each one line.
"""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pymvr
import pytest

from mvr_files import (
    BMFL, BMFL_LENS_M, BMFL_MODE, PAR, box_3ds, fixture, gdtf_bytes, geometries, matrix, rot_x, rot_z, uid,
    write_mvr,
)
from showrender.dmx.mounting import euler_xyz_deg as euler_to_matrix
from showrender.errors import FormatError, UnknownMode
from showrender.formats.gdtf import mode_geometry
from showrender.formats.mvr import address_of, euler_xyz_deg, read_model, read_mvr


def _layer(name, n, children=(), fixtures=(), groups=(), trusses=(), objects=(), focus=(), m=None):
    return pymvr.Layer(name=name, uuid=uid(n), matrix=m if m is not None else pymvr.Matrix(0),
                       child_list=pymvr.ChildList(fixtures=list(fixtures), group_objects=list(groups),
                                                  trusses=list(trusses), scene_objects=list(objects),
                                                  focus_points=list(focus)))


@pytest.fixture
def par_bytes(shared):
    return gdtf_bytes(PAR)


# -- matrices ------------------------------------------------------------------


def test_matrix_rows_are_the_local_axes_and_the_offset_is_millimetres(tmp_path, par_bytes):
    r = rot_z(90) @ rot_x(30)
    fx = fixture(1, "A", "par.gdtf", "Default", rotation=r, offset_mm=(1500, -2500, 7000))
    path = write_mvr(tmp_path / "one.mvr", [_layer("L", 100, fixtures=[fx])], {"par.gdtf": par_bytes})
    got = read_mvr(path).fixtures[0].to_world
    np.testing.assert_allclose(got[:3, :3], r, atol=1e-6)
    np.testing.assert_allclose(got[:3, 3], [1.5, -2.5, 7.0], atol=1e-9)


def test_nested_groups_and_the_layer_elevation_compose(tmp_path, par_bytes):
    inner = pymvr.GroupObject(name="inner", uuid=uid(3), matrix=matrix(offset_mm=(0, 500, 0)),
                              child_list=pymvr.ChildList(fixtures=[fixture(1, "A", "par.gdtf", "Default",
                                                                           offset_mm=(100, 0, 0))]))
    outer = pymvr.GroupObject(name="outer", uuid=uid(2), matrix=matrix(rot_z(90), (1000, 0, 0)),
                              child_list=pymvr.ChildList(group_objects=[inner]))
    path = write_mvr(tmp_path / "nested.mvr", [_layer("L", 100, groups=[outer], m=matrix(offset_mm=(0, 0, 1000)))],
                     {"par.gdtf": par_bytes})
    fx = read_mvr(path).fixtures[0]
    # inner offset (0, 0.5, 0) and fixture (0.1, 0, 0), turned 90 deg about Z: (-0.5, 0.1, 0); + outer, + layer
    np.testing.assert_allclose(fx.to_world[:3, 3], [0.5, 0.1, 1.0], atol=1e-9)
    np.testing.assert_allclose(fx.to_world[:3, :3], rot_z(90), atol=1e-9)


def test_symbols_instance_their_symdefs_with_their_own_matrices(tmp_path, shared):
    inner = pymvr.Symdef(name="B", uuid=uid(21), child_list=pymvr.SymdefChildList(
        geometry3d=[pymvr.Geometry3D(file_name="box.3ds", matrix=matrix(offset_mm=(300, 0, 0)))]))
    outer = pymvr.Symdef(name="A", uuid=uid(20), child_list=pymvr.SymdefChildList(
        geometry3d=[pymvr.Geometry3D(file_name="box.3ds", matrix=matrix(offset_mm=(0, 0, 500)))],
        symbol=[pymvr.Symbol(uuid=uid(22), symdef=uid(21), matrix=matrix(rot_z(90)))]))
    obj = pymvr.SceneObject(name="Speaker", uuid=uid(10), matrix=matrix(offset_mm=(1000, 0, 0)),
                            geometries=pymvr.Geometries(symbol=[pymvr.Symbol(uuid=uid(11), symdef=uid(20),
                                                                             matrix=matrix(offset_mm=(0, 2000, 0)))]))
    path = write_mvr(tmp_path / "sym.mvr", [_layer("Set", 100, objects=[obj])],
                     {"box.3ds": box_3ds((1000, 2000, 3000))}, symdefs=[outer, inner])
    scene = read_mvr(path)
    geoms = scene.objects[0].geometries
    origins = sorted(tuple(np.round(g.to_world[:3, 3], 9)) for g in geoms)
    # A's box at (1, 2, 0.5); B's at (1, 2, 0) + rot_z(90) (0.3, 0, 0) = (1, 2.3, 0)
    assert origins == [(1.0, 2.0, 0.5), (1.0, 2.3, 0.0)]
    # the 3DS box is in millimetres, Z up: 1 x 2 x 3 m around each origin, B's turned 90 deg about Z
    for g, half in zip(sorted(geoms, key=lambda g: g.to_world[1, 3]), ([0.5, 1.0, 1.5], [1.0, 0.5, 1.5])):
        (mesh,) = read_model(scene, g)
        np.testing.assert_allclose(mesh.positions.min(0), g.to_world[:3, 3] - half, atol=1e-6)
        np.testing.assert_allclose(mesh.positions.max(0), g.to_world[:3, 3] + half, atol=1e-6)
        # the 3DS material's sRGB (200, 30, 30) as linear
        lin = [((c / 255 + 0.055) / 1.055) ** 2.4 for c in (200, 30, 30)]
        assert mesh.color == pytest.approx(tuple(lin), abs=1e-3)


def test_a_symdef_that_instances_itself_is_refused(tmp_path):
    loop = pymvr.Symdef(name="Loop", uuid=uid(20), child_list=pymvr.SymdefChildList(
        symbol=[pymvr.Symbol(uuid=uid(22), symdef=uid(20))]))
    obj = pymvr.SceneObject(name="X", uuid=uid(10), geometries=pymvr.Geometries(
        symbol=[pymvr.Symbol(uuid=uid(11), symdef=uid(20))]))
    path = write_mvr(tmp_path / "loop.mvr", [_layer("Set", 100, objects=[obj])], {}, symdefs=[loop])
    with pytest.raises(FormatError, match="nested deeper than 64"):
        read_mvr(path)


def test_euler_angles_invert_the_mounting_rotation():
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        w, x, y, z = q
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(np.array(euler_to_matrix(*euler_xyz_deg(r))), r, atol=1e-9)
    for r in (np.identity(3), rot_x(180), rot_z(90) @ rot_x(-90)):
        np.testing.assert_allclose(np.array(euler_to_matrix(*euler_xyz_deg(r))), r, atol=1e-9)


# -- addresses -------------------------------------------------------------------


@pytest.mark.parametrize("text, universe, address", [
    ("1", 1, 1), ("512", 1, 512), ("513", 2, 1), ("1024", 2, 512), ("1025", 3, 1), ("2959", 6, 399),
    ("3.17", 3, 17), ("1.512", 1, 512), (" 45 ", 1, 45),
])
def test_absolute_and_universe_dot_address(text, universe, address, tmp_path):
    a = address_of(text, "Address", tmp_path)
    assert (a.universe, a.address) == (universe, address)


@pytest.mark.parametrize("text", ["0", "0.0"])
def test_address_zero_is_unpatched(text, tmp_path):
    assert address_of(text, "Address", tmp_path) is None


@pytest.mark.parametrize("text", ["", "abc", "1.513", "0.5", "-3", "1.2.3"])
def test_bad_addresses_are_one_line(text, tmp_path):
    with pytest.raises(FormatError, match="Address"):
        address_of(text, "Fixture 'A' Address", tmp_path)


def test_breaks_keep_their_addresses(tmp_path, par_bytes):
    fx = fixture(1, "A", "par.gdtf", "Default", address=513, breaks={1: 1030})
    path = write_mvr(tmp_path / "b.mvr", [_layer("L", 100, fixtures=[fx])], {"par.gdtf": par_bytes})
    got = [(a.dmx_break, a.universe, a.address) for a in read_mvr(path).fixtures[0].addresses]
    assert got == [(0, 2, 1), (1, 3, 6)]


# -- the GDTF beam lens --------------------------------------------------------------


def test_bmfl_lens_is_the_sum_of_its_axis_and_beam_offsets(shared):
    for mode in ("Mode 1 - Standard 16 bit", BMFL_MODE):
        g = mode_geometry(shared / BMFL, mode)
        assert g.beam_offset == pytest.approx((0.0, 0.0, BMFL_LENS_M), abs=1e-9)
        assert g.mode == mode
    # one break, as wide as the profile reader makes the mode
    assert mode_geometry(shared / BMFL, BMFL_MODE).breaks == {1: 33}


def test_a_mode_the_gdtf_lacks_names_the_modes(shared):
    with pytest.raises(UnknownMode, match="Mode 2 - Reduced 8 bit"):
        mode_geometry(shared / BMFL, "Mode 9")


def test_several_beams_average_their_lenses(shared):
    g = mode_geometry(shared / "gdtf-more/SGM_Light@P-6@Rev_B.gdtf")
    assert len(g.lenses) == 7
    assert g.beam_offset == pytest.approx(tuple(np.mean(g.lenses, axis=0)))


# -- the public samples ---------------------------------------------------------------


def test_seven_fixture_sample_fixtures_all_aim_at_the_origin(shared):
    scene = read_mvr(shared / "mvr/7-fixtures-sample.mvr")
    assert len(scene.fixtures) == 7 and scene.layers[0] == "Design Layer-1"
    for fx in scene.fixtures:
        beam = -fx.to_world[:3, 2]          # GDTF: the beam leaves along local -Z at home
        origin = fx.to_world[:3, 3]
        if np.linalg.norm(origin) > 0:
            np.testing.assert_allclose(beam, -origin / np.linalg.norm(origin), atol=1e-6)
    assert {fx.gdtf for fx in scene.fixtures} == {"Custom@Light Instr Robe ColorWash 2500 AT.gdtf"}


def test_basic_sample_reads_its_four_unpatched_breaks(shared):
    scene = read_mvr(shared / "mvr/basic_fixture.mvr")
    (fx,) = scene.fixtures
    assert fx.addresses == []  # every break at address 0: unpatched
    np.testing.assert_allclose(fx.to_world[:3, 3], [5, 5, 5])


# -- hostile archives ------------------------------------------------------------------


def _zip(path, members: dict[str, bytes]):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


XML = b'<?xml version="1.0"?><GeneralSceneDescription verMajor="1" verMinor="6"><Scene><Layers>%s</Layers></Scene></GeneralSceneDescription>'


def test_broken_zip(tmp_path, shared):
    data = (shared / "mvr/basic_fixture.mvr").read_bytes()
    (tmp_path / "cut.mvr").write_bytes(data[: len(data) // 2])
    with pytest.raises(FormatError, match="corrupt or unreadable zip"):
        read_mvr(tmp_path / "cut.mvr")


def test_zip_slip_member_is_refused(tmp_path):
    path = _zip(tmp_path / "slip.mvr", {"GeneralSceneDescription.xml": XML % b"", "../../evil.3ds": b"x"})
    with pytest.raises(FormatError, match="escapes the archive"):
        read_mvr(path)


def test_zip_bomb_is_refused_before_inflating(tmp_path):
    path = _zip(tmp_path / "bomb.mvr", {"GeneralSceneDescription.xml": XML % b"",
                                        "big.3ds": b"\0" * (33 * 1024 * 1024)})
    assert path.stat().st_size < 1024 * 1024
    with pytest.raises(FormatError, match="inflates to .* more than the limit"):
        read_mvr(path)


def test_entity_expansion_is_refused(tmp_path):
    xml = b'<?xml version="1.0"?><!DOCTYPE x [<!ENTITY a "aaaa">]><GeneralSceneDescription><Scene/></GeneralSceneDescription>'
    with pytest.raises(FormatError, match="refused unsafe XML"):
        read_mvr(_zip(tmp_path / "ent.mvr", {"GeneralSceneDescription.xml": xml}))


def test_duplicate_uuids_name_both_objects(tmp_path):
    body = (b'<Layer name="L" uuid="%s"><ChildList><Truss name="T1" uuid="%s"><Geometries/></Truss>'
            b'<Truss name="T2" uuid="%s"><Geometries/></Truss></ChildList></Layer>')
    path = _zip(tmp_path / "dup.mvr", {"GeneralSceneDescription.xml": XML % (body % (
        uid(1).encode(), uid(2).encode(), uid(2).lower().encode()))})
    with pytest.raises(FormatError, match=r"Truss T2 uuid: duplicate uuid .* \(also on Truss T1\)"):
        read_mvr(path)


def test_malformed_matrix_names_its_object(tmp_path):
    body = (b'<Layer name="L" uuid="%s"><ChildList><Truss name="T1" uuid="%s"><Matrix>{1,0,0}{0,1,0}</Matrix>'
            b'<Geometries/></Truss></ChildList></Layer>')
    path = _zip(tmp_path / "m.mvr", {"GeneralSceneDescription.xml": XML % (body % (uid(1).encode(), uid(2).encode()))})
    with pytest.raises(FormatError, match=r"Truss T1 Matrix: expected \{u1,u2,u3\}"):
        read_mvr(path)


def test_not_an_mvr(tmp_path):
    with pytest.raises(FormatError, match="no GeneralSceneDescription.xml"):
        read_mvr(_zip(tmp_path / "x.mvr", {"description.xml": b"<GDTF/>"}))


def test_unreadable_model_is_one_line(tmp_path, shared):
    obj = pymvr.Truss(name="T", uuid=uid(10), geometries=geometries(("junk.3ds", pymvr.Matrix(0))))
    path = write_mvr(tmp_path / "j.mvr", [_layer("L", 100, trusses=[obj])], {"junk.3ds": b"not a 3ds file" * 10})
    scene = read_mvr(path)
    with pytest.raises(FormatError, match=r"j.mvr: junk.3ds: unreadable model"):
        read_model(scene, scene.objects[0].geometries[0])


def test_angles_are_finite_degrees():
    assert all(math.isfinite(a) for a in euler_xyz_deg(rot_x(90)))
