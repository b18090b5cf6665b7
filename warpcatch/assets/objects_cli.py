"""``warpcatch objects``: list the catchable objects, or import a mesh as a new one.

    warpcatch objects list [--json] [--split train|test] [--catalog PATH]
    warpcatch objects import MESH.(obj|stl) --name NAME [--scale S] [--mass KG]
                             [--split test] [--label L] [--catalog PATH]

``import`` writes to ``objects/user.toml`` (merged after the shipped catalog) unless
``--catalog`` names another file; meshes go to the ``meshes/`` folder beside that file.
"""

from __future__ import annotations

import argparse
import json
import math

from warpcatch.errors import WarpcatchError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    lp = sub.add_parser("list", help="print the catalog")
    lp.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    lp.add_argument("--split", choices=("train", "test"), help="only this split")
    lp.add_argument("--catalog", help="catalog file (default: shipped catalog + objects/user.toml)")
    ip = sub.add_parser("import", help="add a mesh (OBJ or STL) as a catchable object")
    ip.add_argument("mesh", help="mesh file, .obj or .stl")
    ip.add_argument("--name", required=True, help="object name: [a-z][a-z0-9_]*, new")
    ip.add_argument("--scale", type=_number, default=1.0, help="scale to metres (default 1)")
    ip.add_argument("--mass", type=_number, default=None, help="kg (default 0.3, the paper's)")
    ip.add_argument("--split", default="test", help="train or test (default test)")
    ip.add_argument("--label", help="short label for tables (default: the name)")
    ip.add_argument("--catalog", help="catalog file to append to (default objects/user.toml)")


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def _fmt_vec(v) -> str:
    return "-" if v is None else "[" + ", ".join(f"{x:.3g}" for x in v) + "]"


def describe(spec) -> dict:
    """A JSON-able summary of one object."""
    com, diag, quat = spec.inertial()
    return {
        "name": spec.name,
        "label": spec.label,
        "split": spec.split,
        "mass": spec.mass,
        "shape": spec.shape(),
        "extents_m": [round(float(x), 6) for x in spec.extents()],
        "bounding_radius_m": round(spec.bounding_radius(), 6),
        "major_axis": None if spec.major_axis is None else list(spec.major_axis),
        "com": [round(float(x), 9) for x in com],
        "inertia_diag": [float(f"{x:.6g}") for x in diag],
        "iquat": [round(float(x), 9) for x in quat],
        "parts": [
            {"type": p.type, **({"file": str(p.file)} if p.file else {"size": list(p.size)})}
            for p in spec.parts
        ],
        "catalog": str(spec.catalog),
        "note": spec.note,
    }


def _list(args) -> int:
    from warpcatch.assets.objects import load_catalog

    cat = load_catalog(args.catalog) if args.catalog else load_catalog()
    names = cat.names(args.split)
    if args.json:
        print(json.dumps([describe(cat[n]) for n in names], indent=2))
        return 0
    rows = [("name", "label", "split", "shape", "size (cm)", "major axis")]
    for n in names:
        s = cat[n]
        size = " x ".join(f"{x * 100:.1f}" for x in s.extents())
        rows.append((s.name, s.label, s.split, s.shape(), size, _fmt_vec(s.major_axis)))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for k, r in enumerate(rows):
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
        if k == 0:
            print("  ".join("-" * w for w in widths))
    print(f"{len(names)} objects ({', '.join(str(p) for p in cat.paths)})")
    return 0


def _import(args) -> int:
    from warpcatch.assets.objects import import_mesh

    if not (math.isfinite(args.scale) and args.scale > 0):
        raise WarpcatchError(f"--scale must be a positive number, got {args.scale:g}")
    spec = import_mesh(
        args.mesh,
        args.name,
        scale=args.scale,
        mass=args.mass,
        split=args.split,
        label=args.label,
        catalog=args.catalog,
    )
    ext = " x ".join(f"{x * 100:.1f}" for x in spec.extents())
    print(
        f"added '{spec.name}' ({spec.split}, {spec.mass:g} kg, {ext} cm, "
        f"{len(spec.parts)} convex part{'s' if len(spec.parts) != 1 else ''}) to {spec.catalog}"
    )
    return 0


def main(args) -> int:
    if args.action == "list":
        return _list(args)
    return _import(args)
