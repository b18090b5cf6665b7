#!/usr/bin/env python
"""Build the object catalog: ``objects/catalog.toml`` and the meshes in ``objects/meshes/``.

Rerunnable and deterministic (CoACD is seeded): ``python tools/make_objects.py``.
Every object weighs 0.3 kg at uniform density (paper IV-B). The training objects (3 cylinders,
a ball) and the simple household objects are MuJoCo primitives; the shaped ones (bottles,
banana, mug, pear) are watertight meshes built here with trimesh, kept as the object's
``solid`` (its mass properties) and decomposed into <= 8 convex parts of <= 64 vertices each
(its collision geoms). The mug's handle is joined to its cup with a boolean union (manifold3d,
trimesh's boolean engine; only this tool needs it).

Dimensions of the household objects are the YCB object set's, from the object table of
B. Calli et al., "Benchmarking in Manipulation Research: The YCB Object and Model Set and
Benchmarking Protocols", IEEE Robotics & Automation Magazine 22(3), 2015 (the paper's
[ycb_dataset]); they are quoted per object below as "YCB <id>: <dims> mm". The shapes are
approximations at those outer dimensions.

Object frame: the origin is the centre of mass; an object with a major axis has it along z.
Major axis rule: the symmetry axis of a cylinder-like body (cylinders, cans, bottles, mug) or
the longest axis of an elongated one (banana, wood block, pear: length/width >= 1.4); none
where no axis stands out: the ball, the round fruits (orange, peach, apple, and the lemon at
68/54 = 1.26) and the cube (three equal axes).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import trimesh

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from warpcatch.assets.objects import (  # noqa: E402
    MAX_HULL_VERTICES,
    MAX_PARTS,
    decompose,
    entry_toml,
    estimate_major_axis,
    load_catalog,
    mesh_obj_text,
    primitive_unit_props,
    write_file_atomic,
)
from warpcatch.config import OBJECT_MASS  # noqa: E402

MM = 1e-3
Z = [0.0, 0.0, 1.0]

# --------------------------------------------------------------------------------------------
# mesh builders (millimetres in, metres out)


def loft(rings: list[np.ndarray]) -> trimesh.Trimesh:
    """Closed solid through a stack of closed rings (each (M, 3), same M), capped at both ends."""
    rings = [np.asarray(r, float) for r in rings]
    m = len(rings[0])
    verts = np.concatenate(rings + [rings[0].mean(0, keepdims=True), rings[-1].mean(0, keepdims=True)])
    b, t = len(verts) - 2, len(verts) - 1
    faces = []
    for k in range(len(rings) - 1):
        o, n = k * m, (k + 1) * m
        for j in range(m):
            j1 = (j + 1) % m
            faces += [[o + j, o + j1, n + j1], [o + j, n + j1, n + j]]
    last = (len(rings) - 1) * m
    for j in range(m):
        j1 = (j + 1) % m
        faces += [[b, j1, j], [t, last + j, last + j1]]
    mesh = trimesh.Trimesh(verts, np.asarray(faces), process=True)
    mesh.fix_normals()
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def superellipse(a: float, b: float, n: float, m: int = 24) -> np.ndarray:
    """(m, 2) points on |x/a|^n + |y/b|^n = 1 (n = 2 an ellipse, larger n a rounded rectangle)."""
    t = np.linspace(0, 2 * np.pi, m, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    return np.stack([a * np.sign(c) * np.abs(c) ** (2 / n), b * np.sign(s) * np.abs(s) ** (2 / n)], 1)


def bottle(table: list[tuple], m: int = 24) -> trimesh.Trimesh:
    """A bottle lofted through superellipse sections: rows (z, a, b, n), mm."""
    rings = [np.c_[superellipse(a, b, n, m), np.full(m, z)] for z, a, b, n in table]
    return loft(rings)


def tube(path: np.ndarray, radii: np.ndarray, m: int = 12, up=(0.0, 1.0, 0.0)) -> trimesh.Trimesh:
    """A closed tube of circular sections (radius ``radii[k]``) along a planar ``path`` (K, 3)."""
    path = np.asarray(path, float)
    tang = np.gradient(path, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    up = np.asarray(up, float)
    th = np.linspace(0, 2 * np.pi, m, endpoint=False)
    rings = []
    for p, tv, r in zip(path, tang, radii):
        n1 = np.cross(up, tv)
        n1 /= np.linalg.norm(n1)
        n2 = np.cross(tv, n1)
        rings.append(p + r * (np.cos(th)[:, None] * n1 + np.sin(th)[:, None] * n2))
    return loft(rings)


def revolve(profile_rz: np.ndarray, sections: int = 24) -> trimesh.Trimesh:
    """Solid of revolution about z of a closed (r, z) profile that starts and ends on the axis."""
    mesh = trimesh.creation.revolve(np.asarray(profile_rz, float), sections=sections)
    mesh.merge_vertices()
    mesh.fix_normals()
    assert mesh.is_watertight and mesh.volume > 0, "revolved profile is not closed"
    return mesh


def make_yellow_bottle() -> trimesh.Trimesh:
    # YCB 006 mustard bottle: 50 x 85 x 175 mm. Flattened body 85 x 50, shoulder, cap, nozzle.
    return bottle(
        [
            (0, 39.5, 22.0, 2.5),
            (3, 42.5, 25.0, 2.5),
            (125, 42.5, 25.0, 2.5),
            (135, 38.0, 23.5, 2.4),
            (143, 24.0, 18.0, 2.1),
            (148, 14.0, 14.0, 2.0),
            (162, 13.0, 13.0, 2.0),
            (168, 8.0, 8.0, 2.0),
            (175, 3.0, 3.0, 2.0),
        ]
    )


def make_white_bottle() -> trimesh.Trimesh:
    # YCB 021 bleach cleanser: 250 x 98 x 65 mm. Rounded-rectangle body 98 x 65, shoulder,
    # neck and cap.
    return bottle(
        [
            (0, 46.0, 29.5, 3.0),
            (4, 49.0, 32.5, 3.0),
            (175, 49.0, 32.5, 3.0),
            (195, 44.0, 30.0, 2.8),
            (210, 30.0, 24.0, 2.3),
            (220, 17.0, 17.0, 2.0),
            (245, 16.0, 16.0, 2.0),
            (250, 13.0, 13.0, 2.0),
        ]
    )


def make_banana() -> trimesh.Trimesh:
    # YCB 011 banana: 36 x 190 mm. A curved tube, 36 mm thick at the middle, tapering to a
    # stem at one end and a blunt tip at the other; its chord is 190 mm long overall.
    k = 25
    s = np.linspace(0, 1, k)
    chord, sag = 184.0, 28.0  # centre-line chord (the end radii add the rest) and bow
    rad = (chord**2 / 4 + sag**2) / (2 * sag)
    half = np.arcsin(chord / 2 / rad)
    a = -half + 2 * half * s
    path = np.stack([rad * np.cos(a) - rad * np.cos(half), np.zeros(k), rad * np.sin(a)], 1)
    r = 18.5 * np.clip(np.sin(np.pi * s), 0, 1) ** 0.55
    r = np.maximum(r, 6.0)
    r[-3:] = [7.0, 5.5, 4.5]  # the stem
    r[0] = 7.0
    return tube(path, r, m=14)


def make_pear() -> trimesh.Trimesh:
    # YCB 016 pear: 66.2 x 100 mm. A 66.2 mm bulb under a narrower top, revolved about z.
    t = np.linspace(0, np.pi, 41)
    z = 50.0 - 50.0 * np.cos(t)  # denser at the poles
    r1 = np.sqrt(np.clip(33.1**2 - (z - 33.1) ** 2, 0, None))
    r2 = np.sqrt(np.clip(22.0**2 - (z - 78.0) ** 2, 0, None))
    k = 0.35
    r = np.log(np.exp(k * r1) + np.exp(k * r2) - 1.0) / k  # smooth max, 0 where both are 0
    r[0] = r[-1] = 0.0
    return revolve(np.stack([r, z], 1), sections=24)


MUG_R, MUG_WALL, MUG_FLOOR, MUG_H = 40.0, 4.0, 6.0, 82.0
MUG_HANDLE = dict(x0=38.0, reach=30.0, zc=42.0, half=24.0, r=5.0)


def mug_handle_path(k: int = 17) -> np.ndarray:
    h = MUG_HANDLE
    t = np.linspace(0, np.pi, k)
    return np.stack(
        [h["x0"] + h["reach"] * np.sin(t), np.zeros_like(t), h["zc"] - h["half"] * np.cos(t)], 1
    )


def mug_parts(sectors: int = 6) -> list[trimesh.Trimesh]:
    """The mug's convex parts, cut by construction (mm): floor, wall sectors, handle.

    CoACD needs ~23 hulls for the hollow cup (threshold 0.05); capped at 8 it fills much of
    the cavity (hull volume 1.8x the solid's). Cutting the wall into 6 sectors keeps the
    cavity open to within 4.8 mm of the wall (the sectors' chords) in 8 parts.
    """
    from warpcatch.assets.objects import limit_hull_vertices

    ri, ro = MUG_R - MUG_WALL, MUG_R
    u = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    ring = np.stack([ro * np.cos(u), ro * np.sin(u)], 1)
    parts = [limit_hull_vertices(np.concatenate([np.c_[ring, np.full(32, z)] for z in (0.0, MUG_FLOOR)]))]
    step = 2 * np.pi / sectors
    for k in range(sectors):
        a = k * step - step / 2 + np.linspace(0, step, 7)
        pts = [np.c_[r * np.cos(a), r * np.sin(a), np.full(7, z)]
               for r in (ri, ro) for z in (MUG_FLOOR, MUG_H)]
        parts.append(limit_hull_vertices(np.concatenate(pts)))
    handle = tube(mug_handle_path(), np.full(17, MUG_HANDLE["r"]), m=10)
    parts.append(limit_hull_vertices(handle.vertices))
    return parts


def make_mug() -> trimesh.Trimesh:
    # YCB 025 mug: 80 x 82 mm (body diameter x height); a 4 mm wall, 6 mm floor, and a
    # handle of 10 mm tube reaching 33 mm out from the body.
    ri, ro, f, h = MUG_R - MUG_WALL, MUG_R, MUG_FLOOR, MUG_H
    cup = revolve(np.array([[0, 0], [ro, 0], [ro, h], [ri, h], [ri, f], [0, f]], float), sections=32)
    handle = tube(mug_handle_path(), np.full(17, MUG_HANDLE["r"]), m=10)
    mug = trimesh.boolean.union([cup, handle], engine="manifold")
    mug.merge_vertices()
    mug.fix_normals()
    assert mug.is_watertight
    return mug


# --------------------------------------------------------------------------------------------
# the catalog

RED = [0.85, 0.12, 0.10, 1.0]


def prim(type_, size_mm, pos_mm=(0, 0, 0)):
    return {"type": type_, "size": [s * MM for s in size_mm], "pos": [p * MM for p in pos_mm]}


# name, split, label, major axis, rgba, note, geometry (list of primitives, or a mesh builder)
OBJECTS = [
    # Training objects (paper IV-B, Fig. objects: red cylinders and a ball). Diameters 5, 6.5
    # and 8 cm span the thicknesses the hand meets in the test set (mustard bottle 5 cm,
    # soup can 6.6, chips can 7.5, wood block 8.5) while staying inside its grasp; 20 cm is
    # the length of the long test objects (banana 19, mustard bottle 17.5, wood block 20).
    ("cylinder0", "train", "cld0", Z, RED, "training cylinder, 50 mm diameter x 200 mm",
     [prim("cylinder", (25.0, 100.0))]),
    ("cylinder1", "train", "cld1", Z, RED, "training cylinder, 65 mm diameter x 200 mm",
     [prim("cylinder", (32.5, 100.0))]),
    ("cylinder2", "train", "cld2", Z, RED, "training cylinder, 80 mm diameter x 200 mm",
     [prim("cylinder", (40.0, 100.0))]),
    # 7 cm: the middle of the round test fruits (lemon 5.4, peach 5.9, orange 7.3, apple 7.5).
    ("ball", "train", "ball", None, RED, "training ball, 70 mm diameter",
     [prim("sphere", (35.0,))]),
    # Household test objects (Table I), YCB dimensions.
    ("yellow_bottle", "test", "ybot.", Z, [0.95, 0.80, 0.10, 1.0],
     "YCB 006 mustard bottle: 50 x 85 x 175 mm", make_yellow_bottle),
    # The blue can is the YCB master chef (coffee) can, the set's blue cylinder; the other
    # blue can, 010 potted meat, is a small rounded box.
    ("blue_can", "test", "bcan.", Z, [0.15, 0.30, 0.75, 1.0],
     "YCB 002 master chef can: 102 x 139 mm (diameter x height)",
     [prim("cylinder", (51.0, 69.5))]),
    ("red_can", "test", "rcan.", Z, [0.80, 0.10, 0.10, 1.0],
     "YCB 005 tomato soup can: 66 x 101 mm (diameter x height)",
     [prim("cylinder", (33.0, 50.5))]),
    ("banana", "test", "bana.", Z, [0.95, 0.85, 0.25, 1.0],
     "YCB 011 banana: 36 x 190 mm", make_banana),
    ("white_bottle", "test", "wbot.", Z, [0.92, 0.92, 0.92, 1.0],
     "YCB 021 bleach cleanser: 250 x 98 x 65 mm", make_white_bottle),
    ("wood_block", "test", "wood.", Z, [0.75, 0.60, 0.40, 1.0],
     "YCB 036 wood block: 85 x 85 x 200 mm", [prim("box", (42.5, 42.5, 100.0))]),
    ("chips_can", "test", "chip.", Z, [0.80, 0.15, 0.10, 1.0],
     "YCB 001 chips can: 75 x 250 mm (diameter x height)", [prim("cylinder", (37.5, 125.0))]),
    ("mug", "test", "mug", Z, [0.80, 0.20, 0.15, 1.0],
     "YCB 025 mug: 80 x 82 mm (body diameter x height), handle added", (make_mug, mug_parts)),
    ("rubiks_cube", "test", "cube", None, [0.20, 0.60, 0.25, 1.0],
     "YCB 077 rubik's cube: 57 x 57 x 57 mm", [prim("box", (28.5, 28.5, 28.5))]),
    ("orange", "test", "org.", None, [0.95, 0.55, 0.10, 1.0],
     "YCB 017 orange: 73 mm diameter", [prim("sphere", (36.5,))]),
    ("peach", "test", "peac.", None, [0.95, 0.65, 0.45, 1.0],
     "YCB 015 peach: 59 mm diameter", [prim("sphere", (29.5,))]),
    ("pear", "test", "pear", Z, [0.65, 0.80, 0.25, 1.0],
     "YCB 016 pear: 66.2 x 100 mm", make_pear),
    ("lemon", "test", "lemn.", None, [0.98, 0.90, 0.20, 1.0],
     "YCB 014 lemon: 54 x 68 mm", [prim("ellipsoid", (27.0, 27.0, 34.0))]),
    ("apple", "test", "app.", None, [0.80, 0.10, 0.15, 1.0],
     "YCB 013 apple: 75 mm diameter", [prim("sphere", (37.5,))]),
]

# --------------------------------------------------------------------------------------------
# the training family (split "family"): procedurally generated primitives and convex meshes
#
# Ours, not the paper's (it trains on its four objects; issue 30 asks for shape randomisation,
# as Catch It! randomises shapes and sizes). A seeded draw, written into the catalog like every
# other object, so a run names exactly what it trained on and the household test objects stay
# unseen. The size ranges span what the Allegro hand can close on and what Table I throws: across
# the grasp 44-90 mm (the test set's mustard bottle is 50 mm thick, the master chef can 102 mm),
# lengths up to 220 mm (the chips can is 250 mm, the wood block 200 mm).

FAMILY_SEED = 20261222
FAMILY_TYPES = ("box", "cylinder", "capsule", "ellipsoid", "convex") * 3 + ("box",)  # 16 members
FAMILY_RGBA = [0.15, 0.55, 0.60, 1.0]


def _family_member(kind: str, rng: np.random.Generator):
    """(note, geometry, "inertia") of one family member: half-sizes in mm, the third (mostly the longest) on z. Its
    major axis is the importer's inertia rule (``estimate_major_axis``), the same for every kind."""
    thick = rng.uniform(22.0, 45.0, size=2)  # half-widths across the grasp
    if kind == "box":
        c = rng.uniform(25.0, 110.0)
        return (f"box {2 * thick[0]:.0f} x {2 * thick[1]:.0f} x {2 * c:.0f} mm",
                [prim("box", (thick[0], thick[1], c))], "inertia")
    if kind == "cylinder":
        h = rng.uniform(30.0, 110.0)
        return (f"cylinder {2 * thick[0]:.0f} mm diameter x {2 * h:.0f} mm", [prim("cylinder", (thick[0], h))],
                "inertia")
    if kind == "capsule":
        r, h = rng.uniform(20.0, 40.0), rng.uniform(10.0, 80.0)
        return (f"capsule {2 * r:.0f} mm diameter x {2 * (h + r):.0f} mm", [prim("capsule", (r, h))], "inertia")
    if kind == "ellipsoid":
        c = rng.uniform(28.0, 90.0)
        return (f"ellipsoid {2 * thick[0]:.0f} x {2 * thick[1]:.0f} x {2 * c:.0f} mm",
                [prim("ellipsoid", (thick[0], thick[1], c))], "inertia")
    # a convex polyhedron: the hull of 24 points on an ellipsoid, each pulled in by up to 25 %
    c = rng.uniform(28.0, 100.0)
    semi = np.array([thick[0], thick[1], c])
    d = rng.normal(size=(24, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = d * semi * rng.uniform(0.75, 1.0, size=(24, 1))
    dims = pts.max(0) - pts.min(0)
    return (f"convex polyhedron, 24 points, {dims[0]:.0f} x {dims[1]:.0f} x {dims[2]:.0f} mm",
            lambda pts=pts: trimesh.convex.convex_hull(pts), "inertia")


def family_objects() -> list[tuple]:
    """The family's rows in the OBJECTS format, drawn from FAMILY_SEED."""
    rng = np.random.default_rng(FAMILY_SEED)
    rows = []
    for i, kind in enumerate(FAMILY_TYPES):
        note, geom, axis = _family_member(kind, rng)
        rows.append((f"family{i:02d}", "family", f"f{i:02d}", axis, FAMILY_RGBA, f"training family: {note}", geom))
    return rows


HEADER = """\
# The object catalog: 4 training objects and the 14 household test objects of the paper's
# Table I (after the YCB set), every one 0.3 kg at uniform density (paper IV-B), and a family
# of 16 generated training shapes (split "family", ours: tools/make_objects.py, family_objects).
# GENERATED by tools/make_objects.py (edit there and rerun); format: warpcatch/assets/objects.py.
# Dimensions: B. Calli et al., "The YCB Object and Model Set", IEEE RAM 2015, object table.
# Object frame: origin at the centre of mass; a major axis, where there is one, is z (the
# family's come from the inertia rule, estimate_major_axis, and may point elsewhere).
# Extend it with `warpcatch objects import` (writes a user catalog outside this folder: docs/meshes.md).

version = 1
"""


def _round(x, nd=7):
    return [round(float(v), nd) for v in x]


def build(out_dir: Path, verbose: bool = True) -> list[dict]:
    mesh_dir = out_dir / "meshes"
    mesh_dir.mkdir(parents=True, exist_ok=True)
    stats, chunks = [], [HEADER]
    for name, split, label, axis, rgba, note, geom in OBJECTS + family_objects():
        entry = {"name": name, "split": split, "label": label}
        if axis is not None and axis != "inertia":
            entry["major_axis"] = [float(a) for a in axis]
        entry["mass"] = OBJECT_MASS
        entry["rgba"] = rgba
        entry["note"] = note
        if callable(geom) or isinstance(geom, tuple):
            make_solid, make_parts = geom if isinstance(geom, tuple) else (geom, None)
            solid = make_solid()
            solid.apply_scale(MM)
            shift = -solid.center_mass
            solid.apply_translation(shift)  # origin at the centre of mass
            if axis == "inertia":  # a generated convex body: its axis, where one stands out
                found = estimate_major_axis(solid.moment_inertia)
                if found is not None:
                    entry = {**entry, "major_axis": [round(float(a), 6) for a in found]}
            if make_parts is None:
                parts = decompose(solid, max_parts=MAX_PARTS, max_vertices=MAX_HULL_VERTICES)
            else:
                parts = [p.apply_scale(MM).apply_translation(shift) for p in make_parts()]
                assert len(parts) <= MAX_PARTS and all(len(p.vertices) <= MAX_HULL_VERTICES for p in parts)
            for old in mesh_dir.glob(f"{name}_*.obj"):
                old.unlink()
            solid_rel = f"meshes/{name}_solid.obj"
            write_file_atomic(out_dir / solid_rel, mesh_obj_text(solid, f"{name}: solid (mass properties)"))
            entry["solid"] = solid_rel
            entry["part"] = []
            for i, p in enumerate(parts):
                rel = f"meshes/{name}_part{i}.obj"
                write_file_atomic(out_dir / rel, mesh_obj_text(p, f"{name}: convex part {i}"))
                entry["part"].append({"type": "mesh", "file": rel})
            union = trimesh.boolean.union(parts, engine="manifold") if len(parts) > 1 else parts[0]
            st = {
                "name": name,
                "parts": len(parts),
                "vertices": [len(p.vertices) for p in parts],
                "solid_faces": len(solid.faces),
                "hulls_over_solid": union.volume / solid.volume,
                "solid_in_hulls": trimesh.boolean.intersection([union, solid], engine="manifold").volume
                / solid.volume,
            }
            stats.append(st)
            if verbose:
                print(
                    f"{name:14s} {st['parts']} parts, vertices {st['vertices']}, "
                    f"hull union / solid volume {st['hulls_over_solid']:.3f}, "
                    f"solid covered {st['solid_in_hulls']:.3f}"
                )
        else:
            if axis == "inertia":  # a generated primitive (one part at the origin): the inertia rule
                (p0,) = geom
                found = estimate_major_axis(primitive_unit_props(p0["type"], tuple(p0["size"]))[1])
                if found is not None:
                    entry = {**entry, "major_axis": [round(float(a), 6) for a in found]}
            entry["part"] = []
            for p in geom:
                q = {"type": p["type"], "size": _round(p["size"])}
                if any(p["pos"]):
                    q["pos"] = _round(p["pos"])
                entry["part"].append(q)
        chunks.append("\n" + entry_toml(entry, f"{name} ({label}): {note}"))
    write_file_atomic(out_dir / "catalog.toml", "".join(chunks))
    return stats


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "objects", help="objects folder")
    args = ap.parse_args(argv)
    build(args.out)
    cat = load_catalog(args.out / "catalog.toml", user=False)
    total = sum(f.stat().st_size for f in (args.out / "meshes").glob("*.obj"))
    print(f"{len(cat)} objects written to {args.out / 'catalog.toml'}; meshes {total / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
