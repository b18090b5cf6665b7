"""``warpcatch objects``: list the catchable objects, or import a mesh as a new one.

    warpcatch objects list [--json] [--split train|test|family] [--catalog PATH]
    warpcatch objects import FILE.(obj|stl|dae|ply|urdf) [--name NAME] [--scale S | --fit-size M]
                             [--mass KG] [--major-axis auto|none|X,Y,Z] [--split test] [--label L]
                             [--catalog PATH]

``--catalog`` is the user catalog (default ``$WARPCATCH_CATALOG``, else ``catalog.toml`` in the
per-user data folder), merged after the shipped one; ``import`` appends to it, meshes go to the
``meshes/`` folder beside it. The shipped catalog stays read-only (docs/meshes.md).
"""

from __future__ import annotations

import argparse
import json
import math

from warpcatch.errors import WarpcatchError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from warpcatch.assets.objects import SPLITS, add_catalog_argument

    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    lp = sub.add_parser("list", help="print the catalog")
    lp.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    lp.add_argument("--split", choices=SPLITS, help="only this split")
    add_catalog_argument(lp)
    ip = sub.add_parser("import", help="add a mesh (OBJ, STL, DAE, PLY) or a URDF object as a catchable object")
    ip.add_argument("mesh", help="object file: .obj, .stl, .dae, .ply, or .urdf with its meshes")
    ip.add_argument("--name", default=None, help="object name: [a-z][a-z0-9_]*, new (default: from the file name)")
    g = ip.add_mutually_exclusive_group()
    g.add_argument("--scale", type=_number, default=None, help="scale to metres (default 1)")
    g.add_argument("--fit-size", type=_number, default=None, metavar="METRES",
                   help="scale so the longest side is this long")
    ip.add_argument("--mass", type=_number, default=None, help="kg (default 0.3, the paper's)")
    ip.add_argument("--major-axis", default="auto", help="auto (principal axes of inertia), none, or X,Y,Z")
    ip.add_argument("--split", default="test", choices=("train", "test"),
                    help="train or test (default test; the family split is generated, not imported)")
    ip.add_argument("--label", help="short label for tables (default: the name)")
    add_catalog_argument(ip, "; the import is appended to it")


def parse_axis(text: str):
    """``--major-axis``: auto, none, or three numbers."""
    if text in ("auto", "none"):
        return text
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        raise WarpcatchError(f"--major-axis {text!r}: use auto, none or X,Y,Z") from None
    if len(v) != 3:
        raise WarpcatchError(f"--major-axis {text!r}: use auto, none or X,Y,Z")
    return v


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

    cat = load_catalog(user=args.catalog) if args.catalog else load_catalog()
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
    from warpcatch.assets.objects import import_object

    for flag, v in (("--scale", args.scale), ("--fit-size", args.fit_size)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise WarpcatchError(f"{flag} must be a positive number, got {v:g}")
    res = import_object(
        args.mesh,
        args.name,
        scale=args.scale,
        fit_size=args.fit_size,
        mass=args.mass,
        split=args.split,
        label=args.label,
        major_axis=parse_axis(args.major_axis),
        catalog=args.catalog,
    )
    spec = res.spec
    ext = " x ".join(f"{x * 100:.1f}" for x in spec.extents())
    verb = "already imported (same content and settings):" if res.cached else "added"
    print(
        f"{verb} '{spec.name}' ({spec.split}, {spec.mass:g} kg, {ext} cm, "
        f"{len(spec.parts)} convex part{'s' if len(spec.parts) != 1 else ''}, major axis "
        f"{_fmt_vec(spec.major_axis)}) in {spec.catalog}"
    )
    return 0


def main(args) -> int:
    if args.action == "list":
        return _list(args)
    return _import(args)
