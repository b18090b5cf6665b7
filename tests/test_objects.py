"""The object catalog: Table I's 18 objects, their mass properties, MJCF, and mesh import."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from warpcatch.assets import objects as O
from warpcatch.assets.objects import load_catalog, object_mjcf, object_model_xml
from warpcatch.config import OBJECT_MASS
from warpcatch.errors import WarpcatchError
from warpcatch.geometry import quat_to_mat

TRAIN = ["cylinder0", "cylinder1", "cylinder2", "ball"]
TEST = ["yellow_bottle", "blue_can", "red_can", "banana", "white_bottle", "wood_block",
        "chips_can", "mug", "rubiks_cube", "orange", "peach", "pear", "lemon", "apple"]
LABELS = ["cld0", "cld1", "cld2", "ball", "ybot.", "bcan.", "rcan.", "bana.", "wbot.", "wood.",
          "chip.", "mug", "cube", "org.", "peac.", "pear", "lemn.", "app."]  # Table I order


@pytest.fixture(scope="module")
def cat():
    return load_catalog(O.default_catalog_path(), user=False)


FAMILY = [f"family{i:02d}" for i in range(16)]


def test_names_splits_labels(cat):
    assert len(cat) == 18 + 16
    assert cat.select("all") == TRAIN + TEST  # Table I's objects: never the generated family
    assert cat.names("train") == TRAIN
    assert cat.names("test") == TEST
    assert [cat[n].label for n in TRAIN + TEST] == LABELS


def test_training_family(cat):
    """The generated family (ours, issue 30): 16 shapes of 5 kinds at the paper's 0.3 kg, sized to
    what the hand closes on, apart from Table I's objects, and drawn the same on every build."""
    assert cat.names("family") == cat.select("family") == FAMILY
    kinds = [cat[n].shape() for n in FAMILY]
    assert {"box", "cylinder", "capsule", "ellipsoid", "mesh"} <= set(kinds)
    for n in FAMILY:
        s = cat[n]
        assert s.mass == pytest.approx(0.3) and s.split == "family"
        ext = np.sort(s.extents())
        assert 0.035 <= ext[0] <= 0.095 and ext[2] <= 0.23, (n, ext)  # across the grasp, and length
        com, _, _ = s.inertial()
        assert np.allclose(com, 0.0, atol=1e-6)  # the frame's origin is the centre of mass
        if s.major_axis is not None:
            assert np.linalg.norm(s.major_axis) == pytest.approx(1.0, abs=1e-5)
    # rebuilt from its seed, the family is the one in the catalog (tools/make_objects.py)
    import importlib.util

    tool = Path(O.__file__).parents[2] / "tools" / "make_objects.py"
    spec = importlib.util.spec_from_file_location("make_objects", tool)
    mk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mk)
    rows = mk.family_objects()
    assert [r[0] for r in rows] == FAMILY
    for name, _, _, _, _, note, geom in rows:
        assert cat[name].note == note
        if isinstance(geom, list):
            assert np.allclose(cat[name].parts[0].size, geom[0]["size"], atol=1e-6)


def test_unknown_name_lists_valid(cat):
    with pytest.raises(WarpcatchError, match="unknown object 'teapot'.*cylinder0.*apple"):
        cat["teapot"]


@pytest.mark.parametrize("name", TRAIN + TEST)
def test_mass_properties(cat, name):
    s = cat[name]
    assert s.mass == OBJECT_MASS == 0.3
    com, diag, quat = s.inertial()
    assert np.all(np.isfinite(com)) and np.linalg.norm(com) < 1e-4  # origin at the com
    assert np.all(diag > 0)
    a, b, c = diag
    tol = 1e-9
    assert a <= b + c + tol and b <= a + c + tol and c <= a + b + tol
    assert np.isclose(np.linalg.norm(quat), 1.0)
    # diag and iquat reproduce the full tensor
    _, tensor = s.inertia_tensor()
    R = quat_to_mat(quat)
    assert np.allclose(R @ np.diag(diag) @ R.T, tensor, atol=1e-12)


@pytest.mark.parametrize("name", TRAIN + TEST)
def test_dimensions_and_axis(cat, name):
    s = cat[name]
    ext = s.extents()
    assert ext.max() <= 0.30 + 1e-9, ext  # fits a 30 cm cube
    assert ext.min() >= 0.03 - 1e-9, ext  # at least 3 cm thick
    assert 0.5 * ext.max() - 1e-9 <= s.bounding_radius() <= 0.5 * np.linalg.norm(ext) + 0.01
    if s.major_axis is not None:
        assert np.isclose(np.linalg.norm(s.major_axis), 1.0)
        assert tuple(s.major_axis) == (0.0, 0.0, 1.0)  # the catalog's convention: z
        if name != "mug":  # the mug's axis is its cup's symmetry axis, not its longest
            assert ext[2] == pytest.approx(ext.max())
    assert len(s.parts) <= O.MAX_PARTS
    for p in s.parts:
        if p.type == "mesh":
            assert len(O.load_mesh(p.file).vertices) <= O.MAX_HULL_VERTICES
            mesh = O.load_mesh(p.file)  # convex up to the files' micrometre rounding
            assert mesh.is_watertight and mesh.volume == pytest.approx(mesh.convex_hull.volume, rel=1e-3)


def test_major_axes_choice(cat):
    none = {n for n in cat.select("all") if cat[n].major_axis is None}
    assert none == {"ball", "rubiks_cube", "orange", "peach", "lemon", "apple"}


def test_known_dimensions(cat):
    # spot checks against the catalog's sources (cm): cylinders, YCB table
    expect = {"cylinder0": (5, 5, 20), "cylinder2": (8, 8, 20), "ball": (7, 7, 7),
              "red_can": (6.6, 6.6, 10.1), "chips_can": (7.5, 7.5, 25), "wood_block": (8.5, 8.5, 20),
              "yellow_bottle": (8.5, 5.0, 17.5), "white_bottle": (9.8, 6.5, 25.0),
              "pear": (6.62, 6.62, 10.0), "banana": (None, 3.6, 19.0)}
    for n, dims in expect.items():
        ext = cat[n].extents() * 100
        for got, want in zip(ext, dims):
            if want is not None:
                assert got == pytest.approx(want, abs=0.25), (n, ext)


def test_analytic_inertia():
    s = load_catalog(user=False)["cylinder1"]
    r, h = 0.0325, 0.2
    _, diag, quat = s.inertial()
    m = 0.3
    assert np.allclose(diag, [m * (3 * r * r + h * h) / 12, m * (3 * r * r + h * h) / 12, m * r * r / 2])
    assert np.allclose(quat, [1, 0, 0, 0])


@pytest.mark.parametrize("name", TRAIN + TEST + FAMILY)
def test_compiles_in_mujoco(cat, name):
    s = cat[name]
    assets, geoms, inertial = object_mjcf(s, prefix="obj")
    assert [g.get("name") for g in geoms] == [f"obj_geom{i}" for i in range(len(s.parts))]
    assert all(g.get("contype") is None and g.get("conaffinity") is None for g in geoms)
    for a in assets:
        assert a.get("name").startswith(f"obj_{name}_mesh") and Path(a.get("file")).is_absolute()
    assert float(inertial.get("mass")) == pytest.approx(0.3)
    m = mujoco.MjModel.from_xml_string(object_model_xml(s, prefix="obj"))
    assert m.body_mass[1] == pytest.approx(0.3)
    _, diag, quat = s.inertial()
    assert np.allclose(m.body_inertia[1], diag, rtol=1e-6, atol=1e-12)
    # MuJoCo's own inertia of the geoms at our density: exact for primitive objects (disjoint
    # parts); for mesh objects the convex parts only approximate the solid (hulls fill
    # concavities; the mug's handle hole and wall chords most of all).
    xml = object_model_xml(s, prefix="obj", with_inertial=False)
    xml = xml.replace("<geom ", f'<geom density="{s.density():.12g}" ')
    mg = mujoco.MjModel.from_xml_string(xml)
    if s.solid is None:
        assert mg.body_mass[1] == pytest.approx(0.3, rel=1e-6)
        assert np.allclose(np.sort(mg.body_inertia[1]), np.sort(diag), rtol=1e-5)
    else:
        limit = 0.6 if name == "mug" else 0.08
        assert abs(mg.body_mass[1] / 0.3 - 1) < limit


def test_mjcf_in_a_scene(cat):
    """Two objects in one model: element names do not clash."""
    import xml.etree.ElementTree as ET

    root = ET.Element("mujoco")
    asset = ET.SubElement(root, "asset")
    world = ET.SubElement(root, "worldbody")
    for k, n in enumerate(["mug", "banana"]):
        a, g, i = object_mjcf(cat[n], prefix=f"o{k}")
        asset.extend(a)
        body = ET.SubElement(world, "body", name=f"o{k}", pos=f"{k} 0 1")
        ET.SubElement(body, "freejoint")
        body.append(i)
        body.extend(g)
    m = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    assert np.allclose(m.body_mass[1:], 0.3)


# --------------------------------------------------------------------------------------------
# import


def run_cli(*args):
    import os

    env = dict(os.environ)
    return subprocess.run(
        [sys.executable, "-m", "warpcatch.cli", "objects", *args],
        capture_output=True, text=True, env=env, cwd=Path(__file__).resolve().parents[1],
    )


def l_prism() -> trimesh.Trimesh:
    """An L-shaped prism, watertight and non-convex (extruded polygon), in metres."""
    from shapely.geometry import Polygon

    poly = Polygon([(0, 0), (0.12, 0), (0.12, 0.04), (0.04, 0.04), (0.04, 0.14), (0, 0.14)])
    return trimesh.creation.extrude_polygon(poly, 0.04)


def test_import_torus_and_load(tmp_path):
    torus = trimesh.creation.torus(major_radius=0.05, minor_radius=0.018, major_sections=24,
                                   minor_sections=12)
    src = tmp_path / "ring.stl"
    torus.export(src)
    cat_path = tmp_path / "cat" / "mine.toml"
    spec = O.import_mesh(src, "ring", catalog=cat_path)
    assert 2 <= len(spec.parts) <= O.MAX_PARTS
    assert spec.mass == 0.3
    cat = load_catalog(cat_path, user=False)
    s = cat["ring"]
    assert s.split == "test" and s.solid is not None
    assert all(p.file.parent == cat_path.parent / "meshes" for p in s.parts)
    _, diag, _ = s.inertial()
    m = 0.3  # a solid torus: I_axis = m (R^2 + 3/4 a^2), I_diam = m (R^2/2 + 5/8 a^2)
    R, a = 0.05, 0.018
    assert diag[2] == pytest.approx(m * (R * R + 0.75 * a * a), rel=0.03)
    assert diag[0] == pytest.approx(m * (R * R / 2 + 0.625 * a * a), rel=0.03)
    mj = mujoco.MjModel.from_xml_string(object_model_xml(s))
    assert mj.body_mass[1] == pytest.approx(0.3)


def test_import_cli_l_shape_then_merged(tmp_path):
    src = tmp_path / "ell.obj"
    l_prism().export(src)
    cat_path = tmp_path / "user.toml"
    r = run_cli("import", str(src), "--name", "ell", "--scale", "1.5", "--mass", "0.25",
                "--catalog", str(cat_path))
    assert r.returncode == 0, r.stderr
    assert "added 'ell'" in r.stdout
    cat = load_catalog(user=cat_path)  # shipped + this one
    assert len(cat) == 18 + 16 + 1 and cat["ell"].mass == 0.25 and "ell" in cat.select("all")
    assert len(cat["ell"].parts) >= 2
    assert cat["ell"].extents().max() == pytest.approx(0.21, abs=0.003)
    r = run_cli("list", "--json", "--catalog", str(cat_path))
    assert r.returncode == 0 and '"ell"' in r.stdout
    # the same name again: refused, nothing changes
    before = cat_path.read_text()
    files = sorted(p.name for p in (tmp_path / "meshes").iterdir())
    r = run_cli("import", str(src), "--name", "ell", "--catalog", str(cat_path))
    assert r.returncode != 0 and "already exists" in r.stderr
    assert cat_path.read_text() == before
    assert sorted(p.name for p in (tmp_path / "meshes").iterdir()) == files
    # and a name of the shipped catalog
    r = run_cli("import", str(src), "--name", "banana", "--catalog", str(cat_path))
    assert r.returncode != 0 and "already exists" in r.stderr


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "case, message",
    [
        ("missing", "file not found"),
        ("extension", "unsupported mesh format"),  # (open surfaces import: tests/test_meshes.py)
        ("garbage", "cannot read mesh|empty"),
        ("flat", "no volume|not watertight|thick"),
        ("scale", "scale must be a positive"),
        ("mass", r"mass must be a number of kg in \[0.001, 10\]"),
        ("name", "must match"),
        ("huge", "try --scale 0.001"),
    ],
)
def test_import_errors(tmp_path, case, message):
    good = tmp_path / "box.obj"
    trimesh.creation.box((0.05, 0.05, 0.05)).export(good)
    args = {"name": "thing", "scale": "1", "mass": "0.3"}
    if case == "missing":
        src = tmp_path / "nope.obj"
    elif case == "extension":
        src = _write(tmp_path / "box.3ds", "3ds\n")
    elif case == "garbage":
        src = _write(tmp_path / "bad.stl", "this is not a mesh\n")
    elif case == "flat":
        src = _write(tmp_path / "flat.obj", "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nf 1 2 3\nf 2 4 3\n")
    elif case == "huge":
        big = tmp_path / "big.obj"
        trimesh.creation.box((50, 50, 50)).export(big)
        src = big
    else:
        src = good
        if case == "scale":
            args["scale"] = "-2"
        elif case == "mass":
            args["mass"] = "0"
        elif case == "name":
            args["name"] = "Bad Name"
    out = tmp_path / "out"
    r = run_cli("import", str(src), "--name", args["name"], "--scale", args["scale"],
                "--mass", args["mass"], "--catalog", str(out / "user.toml"))
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warpcatch: error:"), r.stderr
    import re

    assert re.search(message, lines[0]), lines[0]
    assert not out.exists() or not any(out.rglob("*")), list(out.rglob("*"))


def test_list_table():
    r = run_cli("list")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].split()[:4] == ["name", "label", "split", "shape"]
    for n in TRAIN + TEST:
        assert any(line.startswith(n + " ") for line in lines), n
    r = run_cli("list", "--json", "--split", "train")
    import json

    data = json.loads(r.stdout)
    assert [d["name"] for d in data] == TRAIN and all(d["mass"] == 0.3 for d in data)


def test_catalog_validation_errors(tmp_path):
    p = _write(tmp_path / "c.toml",
               '[[object]]\nname = "x"\nmass = -1\n[[object.part]]\ntype = "sphere"\nsize = [0.03]\n')
    with pytest.raises(WarpcatchError, match="c.toml: object 'x': mass"):
        load_catalog(p)
    p = _write(tmp_path / "d.toml",
               '[[object]]\nname = "x"\nmass = 0.3\n[[object.part]]\ntype = "mesh"\nfile = "../../etc/passwd"\n')
    with pytest.raises(WarpcatchError, match="leaves the catalog's folder"):
        load_catalog(p)
    p = _write(tmp_path / "e.toml", "[[object]\n")
    with pytest.raises(WarpcatchError, match="not valid TOML"):
        load_catalog(p)
