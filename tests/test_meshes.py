"""Arbitrary meshes as catchable objects (docs/meshes.md): the user catalog and its content-hash
cache, surfaces without an inside, URDF objects, and the major-axis rule."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import trimesh

from warpcatch.assets import objects as O
from warpcatch.errors import WarpcatchError


def box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(hi - lo, trimesh.transformations.translation_matrix((lo + hi) / 2))


def mug_of_hulls() -> tuple[trimesh.Trimesh, list]:
    """A mug as 8 boxes (bottom, 4 walls, a 3-box handle) meeting at shared corners: each box is
    closed, but merging coincident vertices makes edges of 4 faces (non-manifold)."""
    a, t, h, w = 0.04, 0.008, 0.1, 0.008
    pieces = [box((-a, -a, 0), (a, a, t)),
              box((a - w, -a, t), (a, a, h)), box((-a, -a, t), (-a + w, a, h)),
              box((-a + w, -a, t), (a - w, -a + w, h)), box((-a + w, a - w, t), (a - w, a, h)),
              box((a, -0.006, 0.07), (a + 0.03, 0.006, 0.08)), box((a, -0.006, 0.02), (a + 0.03, 0.006, 0.03)),
              box((a + 0.03, -0.006, 0.02), (a + 0.04, 0.006, 0.08))]
    return trimesh.util.concatenate(pieces), pieces


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "warpcatch.cli", "objects", *args], capture_output=True,
                          text=True, cwd=cwd)


# --- the major-axis rule ---------------------------------------------------------------------
@pytest.mark.parametrize("shape, expect", [
    ("cylinder", (0, 0, 1)),       # r 3 cm, 12 cm long: I2/I1 = 2.3
    ("sphere", None),              # all moments equal
    ("box", (1, 0, 0)),            # 12 x 6 x 4 cm: longest side x, I2/I1 = 2.5
    ("cube", None),
    ("disc", None),                # r 5 cm, 2 cm thick: two equal small moments, no single long axis
    ("tilted_cylinder", "tilted"),  # the axis in any direction, not only along a frame axis
])
def test_major_axis_rule(shape, expect):
    R = trimesh.transformations.rotation_matrix(0.7, (1, 1, 0))
    mesh = {"cylinder": lambda: trimesh.creation.cylinder(0.03, 0.12, 64),
            "sphere": lambda: trimesh.creation.icosphere(4, 0.04),
            "box": lambda: trimesh.creation.box((0.12, 0.06, 0.04)),
            "cube": lambda: trimesh.creation.box((0.05, 0.05, 0.05)),
            "disc": lambda: trimesh.creation.cylinder(0.05, 0.02, 64),
            "tilted_cylinder": lambda: trimesh.creation.cylinder(0.03, 0.12, 64, transform=R)}[shape]()
    axis = O.estimate_major_axis(mesh.moment_inertia)
    if expect is None:
        assert axis is None
        return
    if expect == "tilted":
        expect = R[:3, 2]
    expect = np.asarray(expect, float) / np.linalg.norm(expect)
    assert axis is not None and abs(float(np.dot(axis, expect))) == pytest.approx(1.0, abs=1e-6)
    assert np.asarray(axis)[np.abs(axis).argmax()] > 0  # the sign rule


def test_major_axis_rule_against_the_shipped_catalog():
    """The rule reproduces the catalog's hand-given axes, the mug (documented) excepted."""
    cat = O.load_catalog(O.default_catalog_path(), user=False)
    disagree = []
    for s in cat:
        est = O.estimate_major_axis(s.inertia_tensor()[1])
        same = (est is None and s.major_axis is None) or (
            est is not None and s.major_axis is not None and abs(np.dot(est, s.major_axis)) > 0.99)
        if not same:
            disagree.append(s.name)
    assert disagree == ["mug"]


# --- the user catalog ------------------------------------------------------------------------
def test_user_catalog_is_outside_the_package(tmp_path, monkeypatch):
    monkeypatch.setenv("WARPCATCH_DATA", str(tmp_path / "data"))
    monkeypatch.setenv("WARPCATCH_CATALOG", "unset-after-the-test")  # recorded, so undone at the end
    monkeypatch.delenv("WARPCATCH_CATALOG")
    assert O.default_user_catalog_path() == (tmp_path / "data" / "catalog.toml").resolve()
    assert O.objects_dir() not in O.default_user_catalog_path().parents
    src = tmp_path / "cube.obj"
    trimesh.creation.box((0.05, 0.05, 0.05)).export(src)
    for bad in (O.default_catalog_path(), O.objects_dir() / "mine.toml"):
        with pytest.raises(WarpcatchError, match="read-only"):
            O.import_object(src, catalog=bad)
    res = O.import_object(src)  # the default: the per-user data folder
    assert res.spec.catalog == (tmp_path / "data" / "catalog.toml").resolve()
    assert "cube" in O.load_catalog() and O.load_catalog()["cube"].catalog == res.spec.catalog
    # --catalog (use_user_catalog) moves it, for this process and the ones it starts
    other = tmp_path / "elsewhere" / "c.toml"
    O.use_user_catalog(other)
    assert O.default_user_catalog_path() == other.resolve()
    with pytest.raises(WarpcatchError, match="catalog file not found"):  # named, so it must exist
        O.load_catalog()
    other.parent.mkdir()
    other.write_text("version = 1\n")
    assert "cube" not in O.load_catalog() and len(O.load_catalog().select("all")) == 18


def test_reimport_is_cached_by_content_hash(tmp_path):
    cat = tmp_path / "c.toml"
    src = tmp_path / "block.stl"
    trimesh.creation.box((0.1, 0.05, 0.03)).export(src)
    first = O.import_object(src, catalog=cat)
    assert not first.cached and first.spec.name == "block" and len(first.spec.source_sha256) == 64
    text, files = cat.read_text(), sorted((tmp_path / "meshes").iterdir())
    again = O.import_object(src, catalog=cat)
    assert again.cached and again.spec.name == "block"
    assert cat.read_text() == text and sorted((tmp_path / "meshes").iterdir()) == files
    # another setting is another object, under a name with the hash's first digits
    scaled = O.import_object(src, catalog=cat, scale=0.5)
    assert not scaled.cached and scaled.spec.name == f"block_{scaled.spec.source_sha256[:6]}"
    assert scaled.spec.extents().max() == pytest.approx(0.05, abs=1e-6)
    # the same file name with other content too
    trimesh.creation.box((0.08, 0.05, 0.03)).export(src)
    changed = O.import_object(src, catalog=cat)
    assert not changed.cached and changed.spec.source_sha256 != first.spec.source_sha256
    assert len(O.load_catalog(user=cat).select("all")) == 18 + 3


def test_fit_size_and_major_axis(tmp_path):
    src = tmp_path / "rod.ply"
    trimesh.creation.cylinder(0.5, 4.0, 32).export(src)  # a model in decimetres, say
    s = O.import_object(src, catalog=tmp_path / "c.toml", fit_size=0.2).spec
    assert s.extents().max() == pytest.approx(0.2, abs=1e-6)
    assert s.major_axis is not None and abs(s.major_axis[2]) == pytest.approx(1.0, abs=1e-6)
    com, _, _ = s.inertial()
    assert np.abs(com).max() < 1e-6  # the origin is the centre of mass
    s2 = O.import_object(src, "rod_noaxis", catalog=tmp_path / "c.toml", fit_size=0.2, major_axis="none").spec
    assert s2.major_axis is None


# --- surfaces without an inside ---------------------------------------------------------------
def test_mug_of_hulls_imports_with_a_warning(tmp_path):
    mug, pieces = mug_of_hulls()
    src = tmp_path / "mug_hulls.obj"
    mug.export(src)
    merged = trimesh.load(src, force="mesh")  # what the old importer did: merge, then refuse
    assert not merged.is_watertight
    r = run_cli("import", str(src), "--catalog", str(tmp_path / "c.toml"))
    assert r.returncode == 0, r.stderr
    warn = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(warn) == 1 and warn[0].startswith("warpcatch: warning:") and "mug_hulls.obj" in warn[0]
    assert "not watertight" in warn[0] and "mass properties from" in warn[0]
    s = O.load_catalog(user=tmp_path / "c.toml")["mug_hulls"]
    assert s.solid is None and len(s.parts) == len(pieces)
    # mass properties are the pieces' (they only touch here, so exactly the union's)
    vol = sum(p.volume for p in pieces)
    assert s.volume() == pytest.approx(vol, rel=1e-6)
    true_com = sum(p.volume * p.center_mass for p in pieces) / vol
    assert s.extents() == pytest.approx(mug.extents, abs=1e-6)
    lo, _ = s.bounds()
    assert -lo == pytest.approx(true_com - mug.bounds[0], abs=1e-6)  # the origin is the union's com


def test_open_surface_imports_from_its_decomposition(tmp_path):
    cup = trimesh.creation.box((0.06, 0.06, 0.08))
    cup.update_faces(np.arange(len(cup.faces)) > 1)
    cup.update_faces(np.arange(len(cup.faces)) > 3)  # 6 of 12 triangles gone: fill_holes cannot close it
    src = tmp_path / "open_box.obj"
    cup.export(src)
    seen = []
    res = O.import_object(src, catalog=tmp_path / "c.toml", warn=seen.append)
    assert len(seen) == 1 and "open or non-manifold" in seen[0] and str(src) in seen[0]
    s = res.spec
    assert s.solid is None and 1 <= len(s.parts) <= O.MAX_PARTS and s.mass == 0.3
    assert 0 < s.volume() < 0.06 * 0.06 * 0.08  # walls, no inside
    assert s.extents().max() == pytest.approx(0.08, rel=0.1)
    assert np.isfinite(s.inertial()[1]).all() and (s.inertial()[1] > 0).all()


# --- URDF objects -----------------------------------------------------------------------------
URDF = """<robot name="thing"><link name="base"><collision><origin xyz="0 0 0.01" rpy="0 0 0"/>
<geometry><mesh filename="{mesh}" scale="0.5 0.5 0.5"/></geometry></collision></link></robot>"""


def test_urdf_object_and_a_mesh_outside_its_folder(tmp_path):
    obj = tmp_path / "obj"
    (obj / "meshes").mkdir(parents=True)
    trimesh.creation.box((0.2, 0.1, 0.06)).export(obj / "meshes" / "b.stl")
    (obj / "thing.urdf").write_text(URDF.format(mesh="package://thing/meshes/b.stl"))
    s = O.import_object(obj / "thing.urdf", catalog=tmp_path / "c.toml").spec
    assert s.name == "thing" and s.extents() == pytest.approx([0.1, 0.05, 0.03], abs=1e-6)
    assert abs(s.major_axis[0]) == pytest.approx(1.0)
    (tmp_path / "secret.stl").write_bytes((obj / "meshes" / "b.stl").read_bytes())
    (obj / "evil.urdf").write_text(URDF.format(mesh="../secret.stl"))
    with pytest.raises(WarpcatchError, match=r"evil.urdf: mesh '../secret.stl' lies outside"):
        O.import_object(obj / "evil.urdf", catalog=tmp_path / "c.toml")
    (obj / "arm.urdf").write_text('<robot name="a"><link name="l0"/><link name="l1"/><joint name="j" type="revolute">'
                                  '<parent link="l0"/><child link="l1"/></joint></robot>')
    with pytest.raises(WarpcatchError, match="one rigid body"):
        O.import_object(obj / "arm.urdf", catalog=tmp_path / "c.toml")


@pytest.mark.parametrize("ext", ["obj", "stl", "ply", "dae"])
def test_formats(tmp_path, ext):
    src = tmp_path / f"brick.{ext}"
    trimesh.creation.box((0.09, 0.045, 0.03)).export(src)
    s = O.import_object(src, catalog=tmp_path / "c.toml").spec
    assert s.extents() == pytest.approx([0.09, 0.045, 0.03], abs=1e-6) and s.solid is not None
    assert abs(s.major_axis[0]) == pytest.approx(1.0)


# --- eval catch on meshes the project does not ship ------------------------------------------
def test_eval_catch_on_three_new_meshes_and_a_bad_one(tmp_path, capfd):
    """The issue's test: a box, a torus and a long ellipsoid written here, imported and thrown
    (2 throws each, hand-coded switch); a NaN mesh beside them is one line and skipped."""
    import json

    from warpcatch import cli
    from warpcatch.tasks.catch import FAILURES

    trimesh.creation.box((0.1, 0.06, 0.05)).export(tmp_path / "box.obj")
    trimesh.creation.torus(major_radius=0.045, minor_radius=0.018, major_sections=20,
                           minor_sections=10).export(tmp_path / "torus.stl")
    e = trimesh.creation.icosphere(3, 1.0)
    e.apply_scale((0.025, 0.025, 0.07))
    e.export(tmp_path / "ellipsoid.ply")
    (tmp_path / "broken.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 3 2\nf 1 2 4\nf 1 4 3\n"
                                         "f 2 3 4\n")
    cat = tmp_path / "user" / "catalog.toml"
    files = [str(tmp_path / f) for f in ("box.obj", "broken.obj", "torus.stl", "ellipsoid.ply")]
    rc = cli.main(["eval", "catch", "--scenario", "switch-0.15", "--mesh", *files, "--trials", "2",
                   "--num-envs", "2", "--shards", "1", "--json", "--catalog", str(cat), "--out", str(tmp_path / "o")])
    out, err = capfd.readouterr()
    assert rc == 0, err
    errors = [ln for ln in err.splitlines() if ln.startswith("warpcatch: error")]
    assert len(errors) == 1 and "broken.obj" in errors[0] and "non-finite" in errors[0]
    doc = json.loads(out.strip().splitlines()[-1])
    assert list(doc["per_object_percent"]) == ["box", "torus", "ellipsoid"]
    assert [s["file"] for s in doc["skipped"]] == [files[1]]
    for name, fails in doc["failures_per_object"].items():
        assert set(fails) == set(FAILURES[1:])
        succeeded = round(doc["per_object_percent"][name] / 100 * 2)
        assert sum(fails.values()) + succeeded == 2, (name, fails)
    table = (tmp_path / "o" / "eval_switch-0.15.md").read_text()
    assert "| torus |" in table and "broken.obj" in table and "not imported" in table
    c = O.load_catalog(user=cat)
    assert c["box"].major_axis == (1.0, 0.0, 0.0) and c["torus"].major_axis is None
    assert abs(c["ellipsoid"].major_axis[2]) == pytest.approx(1.0)
    assert O.objects_dir() not in c["box"].parts[0].file.parents  # nothing in the shipped folder
