"""``warpcatch convert ROBOT.urdf [--spec SPEC.toml] -o OUT.xml``: URDF (+ sidecar spec) -> MJCF.

See :mod:`warpcatch.assets.urdf` for what the MJCF holds and ``docs/robot-spec.md`` for the spec.
"""

from __future__ import annotations

from pathlib import Path

from warpcatch.errors import fail


def add_arguments(parser) -> None:
    parser.description = ("Convert a URDF arm-hand (with its sidecar spec: palm frame, key-points, start pose, "
                          "limits) to the MJCF the simulator loads (docs/robot-spec.md).")
    parser.add_argument("urdf", metavar="ROBOT.urdf", help="the URDF to convert")
    parser.add_argument("--spec", metavar="SPEC.toml", default=None,
                        help="sidecar spec (palm, key-points, gains, start pose)")
    parser.add_argument("-o", "--output", metavar="OUT.xml", required=True, help="the MJCF file to write")
    parser.add_argument(
        "--package-dir", metavar="PKG=PATH", action="append", default=[],
        help="where package://PKG/ lives (repeatable); otherwise a folder named PKG is searched upward from the URDF",
    )
    parser.add_argument("--fuse-fixed", action="store_true",
                        help="compile links welded by fixed joints into one body (as the simulator's scene does)")
    parser.add_argument("--print-kv", action="store_true",
                        help="also print the servo D gains that damp the spec's kp critically at its start and open "
                             "pose, for the spec's [arm] and [hand] kv (docs/robots.md)")


def parse_package_dirs(items) -> dict[str, Path]:
    out = {}
    for item in items or []:
        pkg, sep, path = item.partition("=")
        if not sep or not pkg.strip() or not path.strip():
            raise fail(None, f"--package-dir expects PKG=PATH, got {item!r}")
        out[pkg.strip()] = Path(path.strip())
    return out


def main(args) -> int:
    from warpcatch.assets.urdf import convert_urdf
    from warpcatch.io_util import prepare_file

    pkgs = parse_package_dirs(args.package_dir)
    if args.print_kv and args.spec is None:
        raise fail(None, "--print-kv needs --spec (its kp, armature and poses)")
    prepare_file(args.output, "MJCF output")  # a folder, or a folder that cannot be written: fail first
    text = convert_urdf(args.urdf, spec_path=args.spec, out_path=args.output, package_dirs=pkgs,
                        fuse_fixed=args.fuse_fixed)
    n_bodies = text.count("<body ")
    n_act = text.count("<position ")
    print(f"wrote {args.output} ({n_bodies} bodies, {n_act} actuators)")
    if args.print_kv:
        from warpcatch.assets.spec import load_spec
        from warpcatch.assets.tuning import critical_kv

        kv = critical_kv(args.urdf, args.spec)
        rs = load_spec(args.spec)
        for section, group in (("arm", rs.arm), ("hand", rs.hand)):
            if group is not None and group.kp is not None:
                print(f"[{section}] kv = [{', '.join(repr(kv[j]) for j in group.joints)}]  # critical damping")
    return 0
