"""``warpcatch assemble ARM.urdf HAND.urdf --parent LINK -o OUT.urdf``: mount a hand on an arm.

Two public URDFs, an arm and a hand, become one arm-hand URDF: the hand's links and joints
join the arm's tree under ``--parent`` (the arm's flange link) by one fixed joint
``<hand root>_mount`` at ``--xyz`` / ``--rpy`` (metres, radians: the hand's root frame in the
parent's). Both inputs are read with the converter's safe parser and checked as the converter
checks a URDF (one root, no cycles, valid numbers); a link or joint name the two share is an
error (rename it in one of them). Every mesh either file references is copied into
``<OUT stem>_meshes/arm/`` or ``.../hand/`` beside the output (keeping its path below its
URDF's folder) and the references rewritten to those copies, so the output folder is a
self-contained robot; materials are merged by name. The arm's ``<robot name>`` is kept unless
``--name`` is given. The result then takes a sidecar spec (``docs/robot-spec.md``) and is
converted by ``warpcatch convert``; ``docs/robots.md`` walks through a whole robot.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from lxml import etree

from warpcatch.errors import WarpcatchError, fail


def _triple(text: str | None, flag: str) -> tuple[float, float, float]:
    if text is None:
        return (0.0, 0.0, 0.0)
    parts = [t.strip() for t in str(text).split(",")]
    try:
        vals = tuple(float(t) for t in parts)
    except ValueError:
        vals = ()
    import math

    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise WarpcatchError(f"{flag} {text!r}: expected three comma-separated numbers")
    return vals  # type: ignore[return-value]


def _header_notes(path: Path) -> list[str]:
    """The comments before a URDF's ``<robot>`` (its sources and licence), as text (the file has
    passed :func:`~warpcatch.assets.urdf.parse_urdf_xml`'s checks: no entities, no network)."""
    import io

    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, remove_comments=False,
                             remove_pis=True)
    root = etree.parse(io.BytesIO(path.read_bytes()), parser).getroot()
    notes = [c for c in root.itersiblings(preceding=True) if isinstance(c, etree._Comment)]
    return [etree.tostring(c, encoding="unicode") for c in reversed(notes)]


def _root_link(root, path) -> str:
    links = [ln.get("name") for ln in root.findall("link")]
    children = {j.find("child").get("link") for j in root.findall("joint")}
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise fail(path, f"expected one root link, found {len(roots)}")
    return roots[0]


def _copy_meshes(root, urdf_path: Path, dest: Path, rel_to: Path, copied: dict) -> None:
    """Copy every mesh ``root`` references into ``dest`` and point the references there (relative
    to ``rel_to``, the output's folder)."""
    import os

    from warpcatch.assets.urdf import MeshResolver

    resolver = MeshResolver(urdf_path)
    for link in root.findall("link"):
        for i, mesh in enumerate(link.iter("mesh")):
            src = resolver.resolve(mesh.get("filename"), f"link '{link.get('name')}' mesh #{i}")
            try:
                sub = src.relative_to(resolver.root)
            except ValueError:
                sub = Path(src.name)
            target = dest / sub
            if target not in copied:
                copied[target] = src
            elif copied[target] != src:
                raise fail(urdf_path, f"two meshes would be copied to {target}")
            mesh.set("filename", Path(os.path.relpath(target, rel_to)).as_posix())


def assemble_urdf(arm, hand, parent: str, out, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0),
                  name: str | None = None) -> str:
    """Write ``out``: the hand URDF mounted on the arm URDF's ``parent`` link (module docstring).
    Returns the URDF text; nothing is written when anything is wrong."""
    from warpcatch.assets.urdf import load_urdf, parse_urdf_xml
    from warpcatch.io_util import atomic_path

    arm, hand, out = Path(arm), Path(hand), Path(out)
    docs = {}
    for p in (arm, hand):
        load_urdf(p)  # the converter's checks: one root, no cycles, valid numbers and geometry
        docs[p] = parse_urdf_xml(p)
    a, h = docs[arm], docs[hand]
    arm_links = {ln.get("name") for ln in a.findall("link")}
    if parent not in arm_links:
        raise fail(arm, f"--parent: no link '{parent}' in the arm (links: {', '.join(sorted(arm_links))})")
    hand_root = _root_link(h, hand)
    mount = f"{hand_root}_mount"
    for kind in ("link", "joint"):
        ours = {e.get("name") for e in a.findall(kind)}
        theirs = {e.get("name") for e in h.findall(kind)} | ({mount} if kind == "joint" else set())
        both = sorted(ours & theirs)
        if both:
            raise fail(hand, f"{kind} name '{both[0]}' is also the arm's: rename it in one of the two URDFs")
    meshes = out.parent / f"{out.stem}_meshes"
    copied: dict = {}
    _copy_meshes(a, arm, meshes / "arm", out.parent, copied)
    _copy_meshes(h, hand, meshes / "hand", out.parent, copied)
    # materials by name: the arm's first, then the hand's new ones
    have = {m.get("name") for m in a.findall("material")}
    first_link = a.find("link")
    for m in h.findall("material"):
        if m.get("name") not in have:
            first_link.addprevious(m)
            have.add(m.get("name"))
    for el in h:
        if el.tag in ("link", "joint"):
            a.append(el)
    joint = etree.SubElement(a, "joint", name=mount, type="fixed")
    etree.SubElement(joint, "parent", link=parent)
    etree.SubElement(joint, "child", link=hand_root)
    etree.SubElement(joint, "origin", xyz=" ".join(repr(float(v)) for v in xyz),
                     rpy=" ".join(repr(float(v)) for v in rpy))
    if name:
        a.set("name", name)
    # the inputs' header notes (their sources and licences) travel with the result, then ours
    head = [f"<!-- assembled by `warpcatch assemble` from {arm.name} (arm) and {hand.name} (hand): the hand's "
            f"'{hand_root}' fixed to the arm's '{parent}'; the two inputs' own header notes follow -->"]
    for p in (arm, hand):
        head += _header_notes(p)
    body = etree.tostring(a, pretty_print=True, encoding="unicode")
    text = '<?xml version="1.0" encoding="utf-8"?>\n' + "\n".join(head) + "\n" + body
    for target, src in copied.items():
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, target)
    with atomic_path(out) as tmp:
        Path(tmp).write_text(text)
    load_urdf(out)  # the result passes the same checks
    return text


def add_arguments(parser) -> None:
    parser.description = ("Mount a hand URDF on an arm URDF (one fixed joint), copying their meshes beside the "
                          "output: the arm-hand URDF a robot spec and `warpcatch convert` take (docs/robots.md).")
    parser.add_argument("arm", metavar="ARM.urdf", help="the arm's URDF")
    parser.add_argument("hand", metavar="HAND.urdf", help="the hand's URDF (its root link is mounted)")
    parser.add_argument("--parent", required=True, metavar="LINK", help="the arm's link the hand is fixed to")
    parser.add_argument("--xyz", default=None, metavar="X,Y,Z", help="the hand root's position in LINK's frame, m")
    parser.add_argument("--rpy", default=None, metavar="R,P,Y", help="the hand root's roll, pitch, yaw in LINK's "
                        "frame, rad")
    parser.add_argument("--name", default=None, help="the robot's name (default the arm's)")
    parser.add_argument("-o", "--output", metavar="OUT.urdf", required=True, help="the URDF to write")


def main(args) -> int:
    from warpcatch.io_util import prepare_file

    xyz, rpy = _triple(args.xyz, "--xyz"), _triple(args.rpy, "--rpy")
    prepare_file(args.output, "URDF output")
    text = assemble_urdf(args.arm, args.hand, args.parent, args.output, xyz, rpy, args.name)
    print(f"wrote {args.output} ({text.count('<link ')} links, {text.count('<joint ')} joints)")
    return 0
