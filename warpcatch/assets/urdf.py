"""URDF -> MJCF conversion (``warpcatch convert``).

Loading is hardened: the URDF is parsed by lxml with entity resolution and network access
off, a DOCTYPE that declares entities is refused, and the tree is checked (links, joints,
one root, no cycles, geometry) before yourdfpy sees it; yourdfpy never loads meshes. Meshes
are resolved here: ``package://pkg/...`` (``package_dirs`` first, then a folder named ``pkg``
found upward from the URDF), ``file://``, relative and absolute paths. A relative or absolute
mesh path must stay inside the model's folder tree: the URDF's folder, or, when the URDF sits
in a ROS package (a ``package.xml`` at most three folders up), that package's folder.

The MJCF written (see ``docs/robot-spec.md`` for the names):

* one body per URDF link, named after the link, nested as the URDF tree; a fixed joint gives
  a body without a joint (nothing is merged, so every link is a body). A root link named
  ``world`` becomes MuJoCo's world body; a ``floating`` joint out of it becomes a freejoint.
* ``revolute`` -> limited hinge, ``continuous`` -> unlimited hinge, ``prismatic`` -> limited
  slide; ``planar`` (and ``floating`` below the root) is refused. A ``<mimic>`` joint gets a
  joint equality constraint and no actuator.
* inertials from ``<inertial>`` only (``inertiafromgeom="false"``): the inertia tensor is
  rotated into the link frame and written as ``diaginertia`` + ``quat`` (its eigenframe).
* a position actuator ``act_<joint>`` per actuated joint, the joint's servo: ``kp`` from the
  spec (default :data:`DEFAULT_KP`), the spec's ``kv`` as the actuator's ``kv`` (default
  :data:`DEFAULT_KV`), so the servo's D term acts inside its force range like the P term
  (a drive's damping is its controller's, not the joint's: as passive damping it would cap
  the joint's speed at torque / kv); ``forcerange`` = +-effort; ``ctrlrange`` = joint range
  (none for continuous joints). Joint damping is the URDF's ``<dynamics damping>`` (the
  joint's physical viscous friction), else 0; ``armature`` from the spec.
* geoms: ``<collision>`` -> class ``collision`` (group 3, contype=conaffinity=1),
  ``<visual>`` -> class ``visual`` (group 1, contype=conaffinity=0), named
  ``<link>_col<i>`` / ``<link>_vis<i>``.
* meshes: .stl/.obj are referenced in place; other formats are converted with trimesh to
  .stl in ``<OUT stem>_meshes/`` next to the output (inlined as vertex/face data when no
  output file is given). Paths are written relative to the output's folder.
* contact ``<exclude>`` for every pair of links joined by a joint, where each side stands
  for its whole rigid group (links welded by fixed joints), plus the spec's list. With
  ``fuse_fixed`` (the simulator's scene uses it) a rigid group compiles into one body
  (``fusestatic``: fewer bodies for every kinematics pass) and the exclusions name each
  group's root link, the body its welded links end up in.
* the spec's palm site ``palm``, key-point sites ``kp0..``, the numeric
  ``warpcatch_palm_axes`` and a keyframe ``start`` (arm start + hand open; ``ctrl`` holds it).

The result is compiled with MuJoCo before it is written; the file is written atomically.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from warpcatch.errors import WarpcatchError, fail
from warpcatch.geometry import mat_to_quat
from warpcatch.io_util import atomic_path, read_input_bytes

DEFAULT_KP = 100.0  # position actuator gain without a spec (N m/rad or N/m)
DEFAULT_KV = 10.0  # servo D gain without a spec (N m s/rad or N s/m)
PALM_AXES_NUMERIC = "warpcatch_palm_axes"
START_KEY = "start"
COLLISION_CLASS, VISUAL_CLASS = "collision", "visual"
COLLISION_GROUP, VISUAL_GROUP = 3, 1
NATIVE_MESH_EXT = {".stl", ".obj"}
JOINT_TYPES = {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}
_GEOM_TAGS = {"box", "cylinder", "sphere", "mesh"}
_PACKAGE_XML_LEVELS = 3


# ---------------------------------------------------------------------------------------------
# safe parsing


def _safe_parser() -> etree.XMLParser:
    return etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        dtd_validation=False,
        huge_tree=False,
        remove_comments=True,
        remove_pis=True,
        remove_blank_text=True,
    )


def parse_urdf_xml(path) -> etree._Element:
    """Parse ``path`` without resolving entities or touching the network; return the root."""
    path = Path(path)
    data = read_input_bytes(path, "URDF")
    try:
        tree = etree.parse(io.BytesIO(data), _safe_parser())
    except etree.XMLSyntaxError as e:
        raise fail(path, f"malformed XML: {e}") from None
    dtd = tree.docinfo.internalDTD
    if dtd is not None and (list(dtd.iterentities()) or list(dtd.iterelements())):
        raise fail(path, "the DOCTYPE declares entities or elements; refused (external entities are never resolved)")
    root = tree.getroot()
    for el in root.iter():
        if isinstance(el, etree._Entity):
            raise fail(path, f"unresolved entity reference &{el.name}; refused")
    return root


def _check_tree(root, path) -> None:
    """Structural checks yourdfpy does not do (or does with a traceback)."""
    if not isinstance(root.tag, str) or etree.QName(root).localname != "robot":
        raise fail(path, f"root element is <{root.tag}>, not <robot>")
    for el in root.iter():
        if isinstance(el.tag, str) and "xacro" in (etree.QName(el).namespace or ""):
            raise fail(path, "contains xacro macros; expand it with xacro first")
    if not root.get("name"):
        raise fail(path, "<robot> has no name attribute")
    links = []
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise fail(path, f"a <link> (line {el.sourceline}) has no name")
        if name in links:
            raise fail(path, f"link '{name}' is defined twice")
        links.append(name)
        for kind in ("visual", "collision"):
            for i, v in enumerate(el.findall(kind)):
                g = v.find("geometry")
                shapes = [c for c in g] if g is not None else []
                if len(shapes) != 1 or shapes[0].tag not in _GEOM_TAGS:
                    raise fail(path, f"link '{name}' <{kind}> #{i} needs a <geometry> "
                                     "with one of box, cylinder, sphere, mesh")
                s = shapes[0]
                need = {"box": ["size"], "cylinder": ["radius", "length"], "sphere": ["radius"],
                        "mesh": ["filename"]}[s.tag]
                for a in need:
                    if not s.get(a):
                        raise fail(path, f"link '{name}' <{kind}> #{i}: <{s.tag}> has no '{a}'")
    if not links:
        raise fail(path, "the URDF has no links")
    joints, parent_of = [], {}
    for el in root.findall("joint"):
        name = el.get("name")
        if not name:
            raise fail(path, f"a <joint> (line {el.sourceline}) has no name")
        if name in joints:
            raise fail(path, f"joint '{name}' is defined twice")
        joints.append(name)
        jtype = el.get("type")
        if jtype not in JOINT_TYPES:
            raise fail(path, f"joint '{name}' has type {jtype!r}, not one of {', '.join(sorted(JOINT_TYPES))}")
        ends = {}
        for end in ("parent", "child"):
            e = el.find(end)
            link = e.get("link") if e is not None else None
            if not link:
                raise fail(path, f"joint '{name}' has no <{end} link=...>")
            if link not in links:
                raise fail(path, f"joint '{name}' names {end} link '{link}', which does not exist")
            ends[end] = link
        if ends["parent"] == ends["child"]:
            raise fail(path, f"joint '{name}' joins link '{ends['child']}' to itself")
        if ends["child"] in parent_of:
            raise fail(path, f"link '{ends['child']}' is the child of two joints "
                             f"('{parent_of[ends['child']][0]}' and '{name}')")
        parent_of[ends["child"]] = (name, ends["parent"])
        if jtype in ("revolute", "prismatic") and el.find("limit") is None:
            raise fail(path, f"{jtype} joint '{name}' has no <limit>")
    roots = [l for l in links if l not in parent_of]
    if len(roots) != 1:
        if not roots:
            raise fail(path, "the joints form a cycle (no root link)")
        raise fail(path, f"several root links ({', '.join(roots)}); the links must form one tree")
    for l in links:  # every link reaches the root without a cycle
        seen, cur = set(), l
        while cur in parent_of:
            if cur in seen:
                raise fail(path, f"the joints form a cycle through link '{cur}'")
            seen.add(cur)
            cur = parent_of[cur][1]


def load_urdf(path, build_scene_graph: bool = False):
    """Parse a URDF safely and return a :class:`yourdfpy.URDF` (meshes are never loaded)."""
    import yourdfpy

    path = Path(path)
    root = parse_urdf_xml(path)
    _check_tree(root, path)
    try:
        model = yourdfpy.URDF.load(
            io.BytesIO(etree.tostring(root)),
            build_scene_graph=build_scene_graph,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as e:  # yourdfpy reports malformed values as assorted exceptions
        raise fail(path, f"malformed URDF: {type(e).__name__}: {e}") from None
    _check_values(model.robot, path)
    return model


def _finite(a) -> bool:
    return a is not None and bool(np.all(np.isfinite(np.asarray(a, dtype=float))))


def _check_values(robot, path) -> None:
    for link in robot.links:
        inr = link.inertial
        if inr is not None:
            if inr.mass is None or not _finite(inr.mass) or inr.mass < 0:
                raise fail(path, f"link '{link.name}' has an invalid mass {inr.mass!r}")
            if inr.inertia is not None and not _finite(inr.inertia):
                raise fail(path, f"link '{link.name}' has a non-finite inertia")
            if inr.origin is not None and not _finite(inr.origin):
                raise fail(path, f"link '{link.name}' has a non-finite inertial origin")
        for kind, items in (("visual", link.visuals), ("collision", link.collisions)):
            for i, v in enumerate(items):
                if v.origin is not None and not _finite(v.origin):
                    raise fail(path, f"link '{link.name}' <{kind}> #{i} has a non-finite origin")
                g = v.geometry
                sizes = []
                if g.box is not None:
                    sizes = list(np.ravel(g.box.size))
                    if len(sizes) != 3:
                        raise fail(path, f"link '{link.name}' <{kind}> #{i}: box size needs 3 numbers")
                elif g.sphere is not None:
                    sizes = [g.sphere.radius]
                elif g.cylinder is not None:
                    sizes = [g.cylinder.radius, g.cylinder.length]
                elif g.mesh is not None and g.mesh.scale is not None:
                    s = np.ravel(np.asarray(g.mesh.scale, dtype=float))
                    if s.size not in (1, 3) or not _finite(s) or np.any(s == 0):
                        raise fail(path, f"link '{link.name}' <{kind}> #{i}: invalid mesh scale")
                if sizes and (not _finite(sizes) or min(sizes) <= 0):
                    raise fail(path, f"link '{link.name}' <{kind}> #{i}: geometry sizes must be positive")
    names = {j.name for j in robot.joints}
    for j in robot.joints:
        if j.origin is not None and not _finite(j.origin):
            raise fail(path, f"joint '{j.name}' has a non-finite origin")
        if j.type in ("revolute", "continuous", "prismatic"):
            if not _finite(j.axis) or np.asarray(j.axis).size != 3 or np.linalg.norm(j.axis) < 1e-9:
                raise fail(path, f"joint '{j.name}' has an invalid axis {j.axis!r}")
        lim = j.limit
        if lim is not None:
            for attr in ("effort", "velocity", "lower", "upper"):
                v = getattr(lim, attr)
                if v is not None and not math.isfinite(v):
                    raise fail(path, f"joint '{j.name}' limit {attr} is not finite")
            if lim.effort is not None and lim.effort < 0:
                raise fail(path, f"joint '{j.name}' has a negative effort limit")
        if j.type in ("revolute", "prismatic"):
            lo, hi = _range(j)
            if not lo < hi:
                raise fail(path, f"joint '{j.name}' has an empty range [{lo}, {hi}]")
        if j.mimic is not None and j.mimic.joint not in names:
            raise fail(path, f"joint '{j.name}' mimics joint '{j.mimic.joint}', which does not exist")


def _range(joint) -> tuple[float, float]:
    lim = joint.limit
    lo = lim.lower if lim is not None and lim.lower is not None else 0.0
    hi = lim.upper if lim is not None and lim.upper is not None else 0.0
    return float(lo), float(hi)


# ---------------------------------------------------------------------------------------------
# meshes


def _within(p: Path, root: Path) -> bool:
    try:
        p.relative_to(root)
        return True
    except ValueError:
        return False


class MeshResolver:
    """Map URDF mesh filenames to real files, refusing paths that leave the model's tree."""

    def __init__(self, urdf_path, package_dirs=None):
        self.urdf_path = Path(urdf_path)
        self.urdf_dir = self.urdf_path.resolve().parent
        self.package_dirs = {k: Path(v).resolve() for k, v in (package_dirs or {}).items()}
        self.root = self.urdf_dir
        for d in [self.urdf_dir, *self.urdf_dir.parents][: _PACKAGE_XML_LEVELS + 1]:
            if (d / "package.xml").is_file():
                self.root = d
                break

    def _package(self, pkg: str, where: str) -> Path:
        if pkg in self.package_dirs:
            d = self.package_dirs[pkg]
            if not d.is_dir():
                raise fail(self.urdf_path, f"{where}: package dir for '{pkg}' ({d}) is not a folder")
            return d
        for d in [self.urdf_dir, *self.urdf_dir.parents]:
            if d.name == pkg:
                return d
            if (d / pkg).is_dir():
                return (d / pkg).resolve()
        raise fail(
            self.urdf_path,
            f"{where}: package '{pkg}' not found (searched upward from {self.urdf_dir}; pass --package-dir {pkg}=PATH)",
        )

    def resolve(self, filename: str, where: str) -> Path:
        fn = filename.strip()
        if fn.startswith("package://"):
            rest = fn[len("package://"):]
            pkg, _, sub = rest.partition("/")
            if not pkg or not sub:
                raise fail(self.urdf_path, f"{where}: malformed package URI '{filename}'")
            base = self._package(pkg, where)
            p = (base / sub).resolve()
            if not _within(p, base):
                raise fail(self.urdf_path, f"{where}: mesh path '{filename}' leaves package '{pkg}' ({base})")
        else:
            if fn.startswith("file://"):
                fn = fn[len("file://"):]
            elif re.match(r"^[A-Za-z][A-Za-z0-9+.-]*://", fn):
                raise fail(self.urdf_path, f"{where}: unsupported mesh URI '{filename}'")
            q = Path(fn)
            p = (q if q.is_absolute() else self.urdf_dir / q).resolve()
            if not _within(p, self.root):
                raise fail(self.urdf_path, f"{where}: mesh path '{filename}' leaves the model's folder {self.root}")
        if not p.is_file():
            raise fail(self.urdf_path, f"{where}: mesh file not found: '{filename}' ({p})")
        return p


# ---------------------------------------------------------------------------------------------
# numbers and frames


def _f(x) -> str:
    x = float(x)
    if x == 0.0:
        return "0"
    s = format(x, ".15g")
    return s


def _fs(xs) -> str:
    return " ".join(_f(x) for x in np.ravel(xs))


def _set_frame(el, T) -> None:
    """Set pos/quat on ``el`` from a 4x4 transform (omitted when zero/identity)."""
    if T is None:
        return
    T = np.asarray(T, dtype=float)
    p = T[:3, 3]
    if np.any(p != 0):
        el.set("pos", _fs(p))
    if not np.allclose(T[:3, :3], np.eye(3), rtol=0, atol=1e-15):
        el.set("quat", _fs(mat_to_quat(T[:3, :3])))


# ---------------------------------------------------------------------------------------------
# conversion


@dataclass
class _Mesh:
    name: str
    src: Path
    scale: tuple[float, float, float] | None
    native: bool


class _Converter:
    def __init__(self, model, urdf_path, spec, resolver, out_path, fuse_fixed: bool = False):
        self.fuse_fixed = bool(fuse_fixed)
        self.model = model
        self.robot = model.robot
        self.path = Path(urdf_path)
        self.spec = spec
        self.resolver = resolver
        self.out_path = Path(out_path).resolve() if out_path is not None else None
        self.links = {l.name: l for l in self.robot.links}
        self.joints = {j.name: j for j in self.robot.joints}
        self.children: dict[str, list] = {l: [] for l in self.links}
        self.parent_joint: dict[str, object] = {}
        for j in self.robot.joints:
            self.children[j.parent].append(j)
            self.parent_joint[j.child] = j
        self.root_link = next(l.name for l in self.robot.links if l.name not in self.parent_joint)
        self.meshes: dict[tuple, _Mesh] = {}
        self.mesh_names: set[str] = set()
        self.joint_order: list = []  # joints as they appear in the MJCF (qpos order)
        self.settings = spec.joint_settings() if spec is not None else {}
        self.sites: dict[str, list] = {}
        if spec is not None:
            if spec.palm is not None:
                self.sites.setdefault(spec.palm.link, []).append(("palm", spec.palm.pos, spec.palm.quat, 0.01))
            for i, k in enumerate(spec.keypoints):
                self.sites.setdefault(k.link, []).append((f"kp{i}", k.pos, None, 0.005))

    # -- meshes ---------------------------------------------------------------------------
    def _mesh_asset(self, mesh, where) -> str:
        src = self.resolver.resolve(mesh.filename, where)
        scale = None
        if mesh.scale is not None:
            s = np.ravel(np.asarray(mesh.scale, dtype=float))
            s = np.repeat(s, 3) if s.size == 1 else s
            if not np.allclose(s, 1.0):
                scale = tuple(float(x) for x in s)
        key = (str(src), scale)
        if key not in self.meshes:
            base = re.sub(r"[^A-Za-z0-9_]", "_", src.stem) or "mesh"
            name, i = base, 1
            while name in self.mesh_names:
                name, i = f"{base}_{i}", i + 1
            self.mesh_names.add(name)
            self.meshes[key] = _Mesh(name, src, scale, src.suffix.lower() in NATIVE_MESH_EXT)
        return self.meshes[key].name

    def _load_foreign(self, m: _Mesh):
        import trimesh

        try:
            tm = trimesh.load(str(m.src), force="mesh", process=False)
        except Exception as e:
            raise fail(self.path, f"cannot read mesh {m.src}: {type(e).__name__}: {e}") from None
        if not isinstance(tm, trimesh.Trimesh) or len(tm.faces) == 0:
            raise fail(self.path, f"mesh {m.src} has no triangles")
        return tm

    def _mesh_dir(self) -> Path:
        return self.out_path.parent / f"{self.out_path.stem}_meshes"

    def _file_ref(self, p: Path) -> str:
        if self.out_path is None:
            return p.as_posix()
        return Path(os.path.relpath(p, self.out_path.parent)).as_posix()

    # -- elements -------------------------------------------------------------------------
    def _geoms(self, body, link):
        for kind, items, cls in (
            ("col", link.collisions, COLLISION_CLASS),
            ("vis", link.visuals, VISUAL_CLASS),
        ):
            for i, v in enumerate(items):
                g = etree.SubElement(body, "geom", name=f"{link.name}_{kind}{i}")
                g.set("class", cls)
                geo = v.geometry
                if geo.box is not None:
                    g.set("type", "box")
                    g.set("size", _fs(np.asarray(geo.box.size, dtype=float) / 2))
                elif geo.sphere is not None:
                    g.set("type", "sphere")
                    g.set("size", _f(geo.sphere.radius))
                elif geo.cylinder is not None:
                    g.set("type", "cylinder")
                    g.set("size", f"{_f(geo.cylinder.radius)} {_f(geo.cylinder.length / 2)}")
                else:
                    where = f"link '{link.name}' <{'collision' if kind == 'col' else 'visual'}> #{i}"
                    g.set("type", "mesh")
                    g.set("mesh", self._mesh_asset(geo.mesh, where))
                _set_frame(g, v.origin)
                if kind == "vis":
                    rgba = self._rgba(v)
                    if rgba is not None:
                        g.set("rgba", _fs(rgba))

    def _rgba(self, visual):
        mat = visual.material
        if mat is None:
            return None
        if mat.color is not None and mat.color.rgba is not None:
            return np.asarray(mat.color.rgba, dtype=float)
        for m in self.robot.materials:
            if m.name == mat.name and m.color is not None and m.color.rgba is not None:
                return np.asarray(m.color.rgba, dtype=float)
        return None

    def _inertial(self, body, link):
        inr = link.inertial
        if inr is None or inr.mass is None:
            return
        T = inr.origin if inr.origin is not None else np.eye(4)
        I = inr.inertia if inr.inertia is not None else np.zeros((3, 3))
        if inr.mass == 0 and not np.any(I):
            return  # massless, as if no <inertial>
        R = T[:3, :3]
        Il = R @ I @ R.T
        Il = (Il + Il.T) / 2
        d, V = np.linalg.eigh(Il)
        if np.linalg.det(V) < 0:
            V[:, 2] = -V[:, 2]
        d = np.clip(d, 0.0, None)
        el = etree.SubElement(body, "inertial", pos=_fs(T[:3, 3]), mass=_f(inr.mass))
        el.set("diaginertia", _fs(d))
        q = mat_to_quat(V)
        if not np.allclose(q, [1, 0, 0, 0], rtol=0, atol=1e-15):
            el.set("quat", _fs(q))

    def _joint(self, body, j):
        if j.type == "fixed":
            return
        if j.type == "floating":
            if not (j.parent == self.root_link == "world"):
                raise fail(self.path, f"floating joint '{j.name}' is only supported out of a root link named 'world'")
            etree.SubElement(body, "freejoint", name=j.name)
            self.joint_order.append(j)
            return
        if j.type == "planar":
            raise fail(self.path, f"planar joint '{j.name}' is not supported")
        el = etree.SubElement(body, "joint", name=j.name)
        el.set("type", "slide" if j.type == "prismatic" else "hinge")
        axis = np.asarray(j.axis, dtype=float)
        el.set("axis", _fs(axis / np.linalg.norm(axis)))
        if j.type in ("revolute", "prismatic"):
            el.set("limited", "true")
            el.set("range", _fs(_range(j)))
        else:
            el.set("limited", "false")
        s = self.settings.get(j.name, {})
        if j.dynamics is not None and j.dynamics.damping is not None and float(j.dynamics.damping) > 0:
            el.set("damping", _f(float(j.dynamics.damping)))
        if "armature" in s:
            el.set("armature", _f(s["armature"]))
        if j.dynamics is not None and j.dynamics.friction is not None and float(j.dynamics.friction) > 0:
            el.set("frictionloss", _f(float(j.dynamics.friction)))
        self.joint_order.append(j)

    def _sites(self, body, link_name):
        for name, pos, quat, size in self.sites.get(link_name, []):
            s = etree.SubElement(body, "site", name=name, pos=_fs(pos), size=_f(size))
            if quat is not None and not np.allclose(quat, [1, 0, 0, 0]):
                s.set("quat", _fs(quat))
            s.set("group", "4")

    def _body(self, parent_el, link_name, joint):
        link = self.links[link_name]
        if joint is None and link_name == "world":
            body = parent_el  # the URDF's world link is MuJoCo's world body
        else:
            body = etree.SubElement(parent_el, "body", name=link_name)
            if joint is not None:
                _set_frame(body, joint.origin)
                self._joint(body, joint)
            self._inertial(body, link)
        self._geoms(body, link)
        self._sites(body, link_name)
        for cj in self.children[link_name]:
            self._body(body, cj.child, cj)

    def _excludes(self) -> list[tuple[str, str]]:
        group = {l: l for l in self.links}

        def find(a):
            while group[a] != a:
                group[a] = group[group[a]]
                a = group[a]
            return a

        for j in self.robot.joints:
            if j.type == "fixed":
                group[find(j.child)] = find(j.parent)
        members: dict[str, list[str]] = {}
        for l in self.links:  # URDF order
            members.setdefault(find(l), []).append(l)
        order = {l: i for i, l in enumerate(self.links)}
        pairs, seen = [], set()

        def add(a, b):
            if a == b:
                return
            a, b = sorted((a, b), key=order.__getitem__)
            if (a, b) not in seen:
                seen.add((a, b))
                pairs.append((a, b))

        if self.fuse_fixed:
            # a rigid group compiles into one body (compiler fusestatic): exclude by its root
            # link, the body its welded links' geoms end up in (a name on a fused link would
            # stop MuJoCo from fusing it)
            for j in self.robot.joints:
                add(find(j.parent), find(j.child))
            if self.spec is not None:
                for a, b in self.spec.exclude:
                    add(find(a), find(b))
            return pairs
        for j in self.robot.joints:
            for a in members[find(j.parent)]:
                for b in members[find(j.child)]:
                    add(a, b)
        if self.spec is not None:
            for a, b in self.spec.exclude:
                add(a, b)
        return pairs

    def build(self) -> tuple[etree._Element, list[_Mesh]]:
        spec = self.spec
        name = (spec.name if spec is not None and spec.name else None) or self.robot.name
        root = etree.Element("mujoco", model=name)
        etree.SubElement(
            root, "compiler", angle="radian", autolimits="true", inertiafromgeom="false", balanceinertia="true",
            fusestatic="true" if self.fuse_fixed else "false",
        )
        default = etree.SubElement(root, "default")
        dc = etree.SubElement(default, "default")
        dc.set("class", COLLISION_CLASS)
        etree.SubElement(dc, "geom", group=str(COLLISION_GROUP), contype="1", conaffinity="1")
        dv = etree.SubElement(default, "default")
        dv.set("class", VISUAL_CLASS)
        etree.SubElement(dv, "geom", group=str(VISUAL_GROUP), contype="0", conaffinity="0")
        asset = etree.SubElement(root, "asset")
        world = etree.SubElement(root, "worldbody")
        self._body(world, self.root_link, None)

        meshes = list(self.meshes.values())
        for m in meshes:
            el = etree.SubElement(asset, "mesh", name=m.name)
            if m.scale is not None:
                el.set("scale", _fs(m.scale))
        if not len(asset):
            root.remove(asset)

        excl = self._excludes()
        if excl:
            contact = etree.SubElement(root, "contact")
            for a, b in excl:
                etree.SubElement(contact, "exclude", name=f"x_{a}__{b}", body1=a, body2=b)

        mimics = [j for j in self.joint_order if getattr(j, "mimic", None) is not None and j.type != "floating"]
        if mimics:
            eq = etree.SubElement(root, "equality")
            for j in mimics:
                etree.SubElement(
                    eq, "joint", name=f"mimic_{j.name}", joint1=j.name, joint2=j.mimic.joint,
                    polycoef=_fs([j.mimic.offset or 0.0,
                                  j.mimic.multiplier if j.mimic.multiplier is not None else 1.0, 0, 0, 0]),
                )

        actuated = [j for j in self.joint_order if j.type != "floating" and j.mimic is None]
        if actuated:
            act = etree.SubElement(root, "actuator")
            for j in actuated:
                s = self.settings.get(j.name, {})
                a = etree.SubElement(act, "position", name=f"act_{j.name}", joint=j.name,
                                     kp=_f(s.get("kp", DEFAULT_KP)), kv=_f(s.get("kv", DEFAULT_KV)))
                if j.type in ("revolute", "prismatic"):
                    a.set("ctrllimited", "true")
                    a.set("ctrlrange", _fs(_range(j)))
                else:
                    a.set("ctrllimited", "false")
                if j.limit is not None and j.limit.effort is not None and j.limit.effort > 0:
                    a.set("forcelimited", "true")
                    a.set("forcerange", _fs([-j.limit.effort, j.limit.effort]))

        if spec is not None and spec.palm is not None:
            custom = etree.SubElement(root, "custom")
            etree.SubElement(
                custom, "numeric", name=PALM_AXES_NUMERIC, size="6",
                data=_fs(list(spec.palm.normal) + list(spec.palm.major_axis)),
            )

        if spec is not None and any(g.pose is not None for g in spec.groups):
            qpos, ctrl = [], []
            for j in self.joint_order:
                if j.type == "floating":
                    T = j.origin if j.origin is not None else np.eye(4)
                    qpos += list(T[:3, 3]) + list(mat_to_quat(T[:3, :3]))
                    continue
                v = self.settings.get(j.name, {}).get("pose")
                if v is None:
                    v = 0.0
                    if j.type in ("revolute", "prismatic"):
                        lo, hi = _range(j)
                        v = min(max(v, lo), hi)
                elif j.type in ("revolute", "prismatic"):
                    lo, hi = _range(j)
                    if not lo - 1e-9 <= v <= hi + 1e-9:
                        raise fail(spec.path, f"pose value {v} for joint '{j.name}' is outside its range [{lo}, {hi}]")
                qpos.append(v)
                if j in actuated:
                    ctrl.append(v)
            kf = etree.SubElement(root, "keyframe")
            key = etree.SubElement(kf, "key", name=START_KEY, qpos=_fs(qpos))
            if ctrl:
                key.set("ctrl", _fs(ctrl))
        return root, meshes


def _readable(p) -> None:
    """mkstemp makes 0600 files; outputs get the usual 0644 (less the umask)."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(p, 0o644 & ~mask)


def _compile_error(path, e) -> WarpcatchError:
    msg = " ".join(str(e).split())
    return fail(path, f"converted model does not compile in MuJoCo: {msg}")


def convert_urdf(urdf_path, spec_path=None, out_path=None, package_dirs=None, fuse_fixed: bool = False) -> str:
    """Convert a URDF (+ optional sidecar spec) to MJCF; return the XML text.

    With ``out_path`` the MJCF is written there atomically (and meshes that MuJoCo cannot
    read are converted into ``<stem>_meshes/`` beside it); mesh paths in the text are then
    relative to ``out_path``'s folder. Without it, mesh paths are absolute and converted
    meshes are inlined. ``package_dirs`` maps package names to folders for ``package://``.
    ``fuse_fixed`` fuses links welded by fixed joints into one body (see the module docstring).
    The model is compiled with MuJoCo before anything is written; on any fault a
    :class:`WarpcatchError` is raised and nothing is left behind.
    """
    import mujoco

    from warpcatch.assets.spec import load_spec

    urdf_path = Path(urdf_path)
    spec = load_spec(spec_path) if spec_path is not None else None
    model = load_urdf(urdf_path)
    robot = model.robot
    if spec is not None:
        movable = [j.name for j in robot.joints if j.type != "fixed"]
        mimics = {j.name: j.mimic.joint for j in robot.joints if getattr(j, "mimic", None) is not None}
        spec.check_against([l.name for l in robot.links], [j.name for j in robot.joints], movable, urdf_path, mimics)
    conv = _Converter(model, urdf_path, spec, MeshResolver(urdf_path, package_dirs), out_path, fuse_fixed)
    root, meshes = conv.build()  # resolves (and checks) every mesh; writes nothing

    foreign = {m.name: conv._load_foreign(m) for m in meshes if not m.native}
    asset = root.find("asset")
    created: list[Path] = []
    made_dirs: list[Path] = []  # removed again on failure (innermost first)
    if conv.out_path is not None:
        for d in reversed([conv.out_path.parent, *conv.out_path.parent.parents]):
            if not d.exists():
                made_dirs.insert(0, d)
    try:
        if foreign and conv.out_path is not None:
            mdir = conv._mesh_dir()
            if not mdir.exists():
                mdir.mkdir(parents=True)
                made_dirs.insert(0, mdir)
        for el in asset.findall("mesh") if asset is not None else []:
            m = next(m for m in meshes if m.name == el.get("name"))
            if m.native:
                el.set("file", conv._file_ref(m.src))
            elif conv.out_path is None:
                tm = foreign[m.name]
                el.set("vertex", _fs(tm.vertices))
                el.set("face", " ".join(str(int(i)) for i in np.ravel(tm.faces)))
            else:
                dst = conv._mesh_dir() / f"{m.name}.stl"
                fresh = not dst.exists()
                with atomic_path(dst) as tmp:
                    foreign[m.name].export(str(tmp), file_type="stl")
                    _readable(tmp)
                if fresh:  # an older output's file is replaced, never deleted
                    created.append(dst)
                el.set("file", conv._file_ref(dst))
        etree.indent(root, space="  ")
        text = etree.tostring(root, encoding="unicode") + "\n"
        if conv.out_path is None:
            try:
                mujoco.MjModel.from_xml_string(text)
            except Exception as e:
                raise _compile_error(urdf_path, e) from None
        else:
            with atomic_path(conv.out_path) as tmp:
                Path(tmp).write_text(text)
                _readable(tmp)
                try:
                    mujoco.MjModel.from_xml_path(str(tmp))
                except Exception as e:
                    raise _compile_error(urdf_path, e) from None
        return text
    except BaseException:
        for p in created:
            with contextlib.suppress(OSError):
                p.unlink()
        for d in made_dirs:
            with contextlib.suppress(OSError):
                d.rmdir()
        raise
