"""The catalog of catchable objects (paper IV-B, Table I, Fig. objects).

The shipped catalog ``objects/catalog.toml`` holds the 4 training objects (3 cylinders and a
ball) and the 14 household test objects after the YCB set; ``objects/user.toml``, when it
exists, extends it with meshes added by ``warpcatch objects import``. Every object is a rigid
body of uniform density at the catalog mass (0.3 kg in the paper).

An object is a list of *parts*, each a MuJoCo collision geom placed in the object frame:
primitives (sphere, cylinder, box, capsule, ellipsoid; MuJoCo ``size`` semantics, half
lengths) or convex meshes. A mesh object may name a ``solid``: the watertight mesh of the
whole object its convex parts approximate; its mass properties are then those of the solid.
Without a solid, the parts must not overlap (they are summed, as MuJoCo would).

Catalog format (TOML)::

    [[object]]
    name = "red_can"            # [a-z][a-z0-9_]*, unique across merged catalogs
    split = "test"              # "train" or "test"
    label = "rcan."             # Table I column label
    major_axis = [0.0, 0.0, 1.0]  # unit vector in the object frame; omit when none
    mass = 0.3                  # kg
    solid = "meshes/x_solid.obj"  # optional, relative to the catalog file
    rgba = [0.8, 0.1, 0.1, 1.0]   # optional display colour
    note = "..."                # optional provenance (dimensions and their source)
    [[object.part]]
    type = "cylinder"           # sphere|cylinder|box|capsule|ellipsoid|mesh
    size = [0.033, 0.0505]      # primitives only
    file = "meshes/x_part0.obj" # mesh only, relative to the catalog file
    pos = [0.0, 0.0, 0.0]       # optional
    quat = [1.0, 0.0, 0.0, 0.0] # optional (w, x, y, z)

The object frame's origin is the centre of mass of every shipped object (the throw sets the
body origin); a major axis, where there is one, is the object frame's z axis.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import re
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from warpcatch.errors import WarpcatchError, fail
from warpcatch.geometry import mat_to_quat, quat_to_mat
from warpcatch.io_util import command_outputs, prepare_dir

SPLITS = ("train", "test")
PRIMITIVES = {"sphere": 1, "cylinder": 2, "box": 3, "capsule": 2, "ellipsoid": 3}  # size arity
PART_TYPES = tuple(PRIMITIVES) + ("mesh",)
NAME_RE = re.compile(r"^[a-z][a-z0-9_]{0,47}$")
MAX_PARTS = 8  # convex parts per object (contact cost grows with the pair count)
MAX_HULL_VERTICES = 64  # vertices per convex part (GJK/EPA cost grows with them)


# --------------------------------------------------------------------------------------------
# locating the catalog


def objects_dir() -> Path:
    """The folder holding the shipped catalog: ``$WARPCATCH_OBJECTS`` or ``<repo>/objects``."""
    env = os.environ.get("WARPCATCH_OBJECTS")
    if env:
        return Path(env).resolve()
    return (Path(__file__).resolve().parents[2] / "objects").resolve()


def default_catalog_path() -> Path:
    return objects_dir() / "catalog.toml"


def default_user_catalog_path() -> Path:
    return objects_dir() / "user.toml"


# --------------------------------------------------------------------------------------------
# data types


@dataclasses.dataclass(frozen=True)
class Part:
    """One collision geom of an object, in the object frame."""

    type: str
    size: tuple = ()  # MuJoCo geom size (half lengths); empty for meshes
    pos: tuple = (0.0, 0.0, 0.0)
    quat: tuple = (1.0, 0.0, 0.0, 0.0)  # w, x, y, z
    file: Path | None = None  # absolute path of a mesh part


@dataclasses.dataclass(frozen=True)
class ObjectSpec:
    """A catchable object: a rigid body of uniform density at ``mass``."""

    name: str
    split: str
    label: str
    major_axis: tuple | None
    mass: float
    parts: tuple
    solid: Path | None = None
    rgba: tuple | None = None
    note: str = ""
    catalog: Path | None = None  # the file the entry came from

    def inertial(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(com (3,), principal inertia (3,), iquat (4,) w x y z) at uniform density, kg m^2."""
        com, diag, quat = _inertial(self)
        return com.copy(), diag.copy(), quat.copy()

    def inertia_tensor(self) -> tuple[np.ndarray, np.ndarray]:
        """(com (3,), full 3x3 inertia about the com in the object frame), kg m^2."""
        com, tensor, _ = _mass_properties(self)
        return com.copy(), tensor.copy()

    def volume(self) -> float:
        return float(_mass_properties(self)[2])

    def density(self) -> float:
        return self.mass / self.volume()

    def points(self) -> np.ndarray:
        """Points whose convex hull bounds the geometry (exact for meshes and boxes)."""
        return _points(self)

    def extents(self) -> np.ndarray:
        """Axis-aligned bounding box size (3,) in the object frame, m."""
        lo, hi = self.bounds()
        return hi - lo

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        p = _points(self)
        return p.min(axis=0), p.max(axis=0)

    def bounding_radius(self) -> float:
        """Largest distance from the object frame origin to the geometry, m."""
        return float(np.linalg.norm(_points(self), axis=1).max())

    def shape(self) -> str:
        """One word for listings: the primitive type, or ``mesh(N)`` / ``compound(N)``."""
        types = {p.type for p in self.parts}
        if len(self.parts) == 1:
            return self.parts[0].type
        if types == {"mesh"}:
            return f"mesh({len(self.parts)})"
        return f"compound({len(self.parts)})"


class Catalog:
    """An ordered set of :class:`ObjectSpec` by name."""

    def __init__(self, objects: list[ObjectSpec], paths: list[Path]):
        self._objects = {o.name: o for o in objects}
        self.paths = list(paths)

    def names(self, split: str | None = None) -> list[str]:
        if split is not None and split not in SPLITS:
            raise WarpcatchError(f"unknown split '{split}'; valid: {', '.join(SPLITS)}")
        return [n for n, o in self._objects.items() if split is None or o.split == split]

    def __getitem__(self, name: str) -> ObjectSpec:
        try:
            return self._objects[name]
        except KeyError:
            raise WarpcatchError(
                f"unknown object '{name}'; valid: {', '.join(self._objects)}"
            ) from None

    def select(self, spec: str, flag: str = "--objects") -> list[str]:
        """The objects a user named: a split (``train``, ``test``), ``all``, or a comma-separated
        list of names (checked: an unknown name is one line naming ``flag``)."""
        if spec in (*SPLITS, "all"):
            return self.names(None if spec == "all" else spec)
        return list(self.check_names(spec, flag))

    def unit_axes(self, names) -> np.ndarray:
        """(len(names), 3) the objects' major axes as unit vectors in the object frame; a zero
        row where an object has none."""
        out = np.zeros((len(names), 3))
        for i, name in enumerate(names):
            ax = self[name].major_axis
            if ax is not None:
                out[i] = np.asarray(ax, np.float64) / np.linalg.norm(ax)
        return out

    def check_names(self, names, flag: str) -> tuple:
        """``names`` (a sequence or a comma-separated string) if all are in the catalog, else one line."""
        if isinstance(names, str):
            names = [n.strip() for n in names.split(",")]
        names = tuple(n for n in names if n)
        if not names:
            raise WarpcatchError(f"{flag}: name at least one object")
        bad = [n for n in names if n not in self._objects]
        if bad:
            raise WarpcatchError(f"{flag}: unknown object(s) {', '.join(bad)}; valid: {', '.join(self._objects)}")
        return names

    def __contains__(self, name) -> bool:
        return name in self._objects

    def __iter__(self):
        return iter(self._objects.values())

    def __len__(self) -> int:
        return len(self._objects)

    def __repr__(self) -> str:
        return f"Catalog({len(self)} objects from {', '.join(str(p) for p in self.paths)})"


# --------------------------------------------------------------------------------------------
# loading


def load_catalog(path=None, *, user=None) -> Catalog:
    """Load a catalog.

    ``path``: the main catalog file (default: the shipped ``objects/catalog.toml``).
    ``user``: an extension catalog merged after it; by default ``objects/user.toml`` when
    ``path`` is the default and that file exists; ``False`` for none. A name may appear once
    across the merged files.
    """
    main = Path(path) if path is not None else default_catalog_path()
    files = [main]
    if user is None:
        u = default_user_catalog_path()
        if path is None and u.exists():
            files.append(u)
    elif user is not False:
        u = Path(user)
        if u.resolve() != main.resolve():
            if not u.exists():
                raise fail(u, "catalog file not found")
            files.append(u)
    objects: list[ObjectSpec] = []
    seen: dict[str, Path] = {}
    for f in files:
        for spec in parse_catalog_file(f):
            if spec.name in seen:
                raise fail(f, f"object '{spec.name}' is already defined in {seen[spec.name]}")
            seen[spec.name] = f
            objects.append(spec)
    return Catalog(objects, files)


def parse_catalog_file(path) -> list[ObjectSpec]:
    path = Path(path)
    if not path.exists():
        raise fail(path, "catalog file not found")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise fail(path, f"not valid TOML ({e})") from None
    return parse_catalog(data, path)


def parse_catalog(data: dict, path: Path) -> list[ObjectSpec]:
    """Validate a parsed catalog; mesh paths resolve against ``path``'s folder."""
    entries = data.get("object", [])
    if not isinstance(entries, list):
        raise fail(path, "'object' must be an array of tables ([[object]])")
    out, names = [], set()
    for k, e in enumerate(entries):
        spec = _parse_entry(e, path, k)
        if spec.name in names:
            raise fail(path, f"object '{spec.name}' is defined twice")
        names.add(spec.name)
        out.append(spec)
    return out


def _floats(v, n, what, path) -> tuple:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise fail(path, f"{what} must be a list of {n} numbers")
    try:
        t = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise fail(path, f"{what} must be a list of {n} numbers") from None
    if not all(math.isfinite(x) for x in t):
        raise fail(path, f"{what} must be finite")
    return t


def _resolve_inside(rel, base: Path, what: str, path: Path) -> Path:
    if not isinstance(rel, str) or not rel:
        raise fail(path, f"{what} must be a file path")
    p = (base / rel).resolve()
    if base.resolve() not in p.parents:
        raise fail(path, f"{what} '{rel}' leaves the catalog's folder")
    if not p.is_file():
        raise fail(path, f"{what} '{rel}' not found")
    return p


def _parse_entry(e, path: Path, k: int) -> ObjectSpec:
    if not isinstance(e, dict):
        raise fail(path, f"object #{k} is not a table")
    name = e.get("name")
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise fail(path, f"object #{k}: name {name!r} must match {NAME_RE.pattern}")
    where = f"object '{name}'"
    split = e.get("split", "test")
    if split not in SPLITS:
        raise fail(path, f"{where}: split {split!r} must be one of {', '.join(SPLITS)}")
    label = e.get("label", name)
    if not isinstance(label, str) or not label:
        raise fail(path, f"{where}: label must be a non-empty string")
    mass = check_mass(e.get("mass"), f"{path}: {where}")
    axis = e.get("major_axis")
    if axis is not None:
        a = np.asarray(_floats(axis, 3, f"{where}: major_axis", path))
        n = float(np.linalg.norm(a))
        if n < 1e-9:
            raise fail(path, f"{where}: major_axis must be non-zero")
        axis = tuple(float(x) for x in a / n)
    base = path.parent
    solid = e.get("solid")
    if solid is not None:
        solid = _resolve_inside(solid, base, f"{where}: solid", path)
    rgba = e.get("rgba")
    if rgba is not None:
        rgba = _floats(rgba, 4, f"{where}: rgba", path)
    note = e.get("note", "")
    parts_raw = e.get("part")
    if not isinstance(parts_raw, list) or not parts_raw:
        raise fail(path, f"{where}: needs at least one [[object.part]]")
    if len(parts_raw) > MAX_PARTS:
        raise fail(path, f"{where}: {len(parts_raw)} parts, at most {MAX_PARTS}")
    parts = []
    for i, p in enumerate(parts_raw):
        pw = f"{where} part {i}"
        if not isinstance(p, dict):
            raise fail(path, f"{pw} is not a table")
        t = p.get("type")
        if t not in PART_TYPES:
            raise fail(path, f"{pw}: type {t!r} must be one of {', '.join(PART_TYPES)}")
        pos = _floats(p.get("pos", [0, 0, 0]), 3, f"{pw}: pos", path)
        q = np.asarray(_floats(p.get("quat", [1, 0, 0, 0]), 4, f"{pw}: quat", path))
        if np.linalg.norm(q) < 1e-9:
            raise fail(path, f"{pw}: quat must be non-zero")
        quat = tuple(float(x) for x in q / np.linalg.norm(q))
        if t == "mesh":
            f = _resolve_inside(p.get("file"), base, f"{pw}: file", path)
            parts.append(Part("mesh", (), pos, quat, f))
        else:
            size = _floats(p.get("size"), PRIMITIVES[t], f"{pw}: size ({t})", path)
            if min(size) <= 0:
                raise fail(path, f"{pw}: size must be positive")
            if 2 * max(size) > MAX_OBJECT_EXTENT:
                raise fail(path, f"{pw}: size {max(size):.3g} m (half length) is more than an object of "
                                 f"{MAX_OBJECT_EXTENT:g} m across")
            parts.append(Part(t, size, pos, quat, None))
    return ObjectSpec(
        name=name,
        split=split,
        label=label,
        major_axis=axis,
        mass=float(mass),
        parts=tuple(parts),
        solid=solid,
        rgba=rgba,
        note=str(note),
        catalog=path.resolve(),
    )


# --------------------------------------------------------------------------------------------
# mass properties


@functools.lru_cache(maxsize=256)
def load_mesh(path: Path):
    """A mesh file as a trimesh (cached; callers must not modify it)."""
    import trimesh

    try:
        m = trimesh.load(str(path), force="mesh", process=True)
    except Exception as e:  # trimesh raises many types on bad files
        raise fail(path, f"cannot read mesh ({e})") from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise fail(path, "mesh is empty")
    return m


def _primitive_unit_props(t: str, s: tuple) -> tuple[float, np.ndarray]:
    """(volume, inertia about its centre per unit density, in the geom frame)."""
    if t == "sphere":
        r = s[0]
        v = 4.0 / 3.0 * math.pi * r**3
        return v, np.eye(3) * 0.4 * v * r * r
    if t == "ellipsoid":
        a, b, c = s
        v = 4.0 / 3.0 * math.pi * a * b * c
        return v, np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * v / 5.0
    if t == "box":
        a, b, c = s
        v = 8.0 * a * b * c
        return v, np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * v / 3.0
    if t == "cylinder":
        r, h = s
        v = math.pi * r * r * 2 * h
        ixx = v * (3 * r * r + 4 * h * h) / 12.0
        return v, np.diag([ixx, ixx, v * r * r / 2.0])
    if t == "capsule":
        r, h = s
        vc = math.pi * r * r * 2 * h
        vs = 4.0 / 3.0 * math.pi * r**3
        izz = vc * r * r / 2.0 + vs * 0.4 * r * r
        ixx = vc * (3 * r * r + 4 * h * h) / 12.0 + vs * (0.4 * r * r + h * h + 0.75 * h * r)
        return vc + vs, np.diag([ixx, ixx, izz])
    raise ValueError(t)


def _mesh_unit_props(mesh) -> tuple[float, np.ndarray, np.ndarray]:
    """(volume, centre, inertia about the centre per unit density) of a closed mesh."""
    mp = mesh.mass_properties  # density 1
    v = float(mp["volume"])
    if not v > 0:
        raise WarpcatchError("mesh has no positive volume (not closed, or inside out)")
    return v, np.asarray(mp["center_mass"], float), np.asarray(mp["inertia"], float)


@functools.lru_cache(maxsize=256)
def _mass_properties(spec: ObjectSpec) -> tuple[np.ndarray, np.ndarray, float]:
    """(com, inertia tensor about com in the object frame at the catalog mass, volume)."""
    items = []  # (volume, centre, unit-density inertia about centre), object frame
    if spec.solid is not None:
        try:
            items.append(_mesh_unit_props(load_mesh(spec.solid)))
        except WarpcatchError as e:
            raise fail(spec.solid, str(e)) from None
    else:
        for p in spec.parts:
            R = quat_to_mat(p.quat)
            if p.type == "mesh":
                try:
                    v, c, inertia = _mesh_unit_props(load_mesh(p.file))
                except WarpcatchError as e:
                    raise fail(p.file, str(e)) from None
            else:
                v, inertia = _primitive_unit_props(p.type, p.size)
                c = np.zeros(3)
            items.append((v, np.asarray(p.pos) + R @ c, R @ inertia @ R.T))
    vol = sum(v for v, _, _ in items)
    com = sum(v * c for v, c, _ in items) / vol
    tensor = np.zeros((3, 3))
    for v, c, inertia in items:
        d = c - com
        tensor += inertia + v * (d @ d * np.eye(3) - np.outer(d, d))
    rho = spec.mass / vol
    return com, tensor * rho, vol


def principal_axes(tensor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(principal moments (3,), quat (4,) of the principal frame) of a symmetric tensor.

    A tensor that is already diagonal keeps its axes (identity quaternion), so symmetric
    objects report their inertia along the object frame's axes.
    """
    t = 0.5 * (tensor + tensor.T)
    scale = max(np.trace(t), 1e-300)
    off = t - np.diag(np.diag(t))
    if np.abs(off).max() <= 1e-9 * scale:
        return np.diag(t).copy(), np.array([1.0, 0.0, 0.0, 0.0])
    w, V = np.linalg.eigh(t)
    # order and sign the principal axes to lie closest to the object frame's axes, so a
    # nearly aligned body gets a nearly identity iquat (and diag follows x, y, z)
    import itertools

    perm = max(itertools.permutations(range(3)), key=lambda p: np.abs(V[:, p]).trace())
    w, V = w[list(perm)], V[:, list(perm)]
    V = V * np.where(np.diag(V) < 0, -1.0, 1.0)
    if np.linalg.det(V) < 0:
        k = int(np.abs(np.diag(V)).argmin())
        V[:, k] = -V[:, k]
    return w, mat_to_quat(V)


@functools.lru_cache(maxsize=256)
def _inertial(spec: ObjectSpec):
    com, tensor, _ = _mass_properties(spec)
    diag, quat = principal_axes(tensor)
    return com, diag, quat


def _primitive_points(p: Part) -> np.ndarray:
    """Surface samples of a primitive (dense enough for bounds to ~0.1 %), geom frame."""
    t, s = p.type, p.size
    u = np.linspace(0, 2 * np.pi, 73)[:-1]
    if t in ("sphere", "ellipsoid"):
        a, b, c = (s[0],) * 3 if t == "sphere" else s
        th = np.linspace(0, np.pi, 37)
        uu, tt = np.meshgrid(u, th)
        return np.stack(
            [a * np.sin(tt) * np.cos(uu), b * np.sin(tt) * np.sin(uu), c * np.cos(tt)], -1
        ).reshape(-1, 3)
    if t == "box":
        a, b, c = s
        return np.array([[x, y, z] for x in (-a, a) for y in (-b, b) for z in (-c, c)])
    r, h = s
    ring = np.stack([r * np.cos(u), r * np.sin(u)], -1)
    if t == "cylinder":
        return np.concatenate([np.c_[ring, np.full(len(u), z)] for z in (-h, h)])
    pts = [np.c_[ring, np.full(len(u), z)] for z in (-h, h)]
    th = np.linspace(0, np.pi / 2, 19)
    for sign in (-1, 1):
        for a in th:
            pts.append(np.c_[ring * np.cos(a), np.full(len(u), sign * (h + r * np.sin(a)))])
    return np.concatenate(pts)


@functools.lru_cache(maxsize=256)
def _points_cached(spec: ObjectSpec) -> np.ndarray:
    pts = []
    for p in spec.parts:
        local = np.asarray(load_mesh(p.file).vertices) if p.type == "mesh" else _primitive_points(p)
        pts.append(local @ quat_to_mat(p.quat).T + np.asarray(p.pos))
    return np.concatenate(pts)


def _points(spec: ObjectSpec) -> np.ndarray:
    return _points_cached(spec).copy()


# --------------------------------------------------------------------------------------------
# MJCF


def _fmt(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in np.atleast_1d(v))


def object_mjcf(spec: ObjectSpec, prefix: str = "object"):
    """MJCF for ``spec``, to put inside a ``<body>`` with a ``<freejoint/>``.

    Returns ``(assets, geoms, inertial)``: ``<mesh>`` elements for the ``<asset>`` section
    (named ``{prefix}_{name}_mesh{i}``, ``i`` the part index, absolute file paths), the
    ``<geom>`` elements (named ``{prefix}_geom{i}``; contype/conaffinity left to the scene),
    and an ``<inertial>`` with the catalog mass and the uniform-density inertia.
    """
    assets, geoms = [], []
    for i, p in enumerate(spec.parts):
        g = ET.Element("geom", name=f"{prefix}_geom{i}", type=p.type)
        if p.type == "mesh":
            mname = f"{prefix}_{spec.name}_mesh{i}"
            assets.append(ET.Element("mesh", name=mname, file=str(Path(p.file).resolve())))
            g.set("mesh", mname)
        else:
            g.set("size", _fmt(p.size))
        if any(abs(x) > 0 for x in p.pos):
            g.set("pos", _fmt(p.pos))
        if tuple(p.quat) != (1.0, 0.0, 0.0, 0.0):
            g.set("quat", _fmt(p.quat))
        if spec.rgba is not None:
            g.set("rgba", _fmt(spec.rgba))
        geoms.append(g)
    com, diag, quat = spec.inertial()
    inertial = ET.Element(
        "inertial", pos=_fmt(com), mass=f"{spec.mass:.9g}", diaginertia=_fmt(diag), quat=_fmt(quat)
    )
    return assets, geoms, inertial


def object_model_xml(spec: ObjectSpec, prefix: str = "object", with_inertial: bool = True) -> str:
    """A minimal stand-alone MJCF: the object on a free joint (for checks and tools)."""
    assets, geoms, inertial = object_mjcf(spec, prefix)
    root = ET.Element("mujoco", model=f"{prefix}_{spec.name}")
    asset = ET.SubElement(root, "asset")
    asset.extend(assets)
    world = ET.SubElement(root, "worldbody")
    body = ET.SubElement(world, "body", name=prefix)
    ET.SubElement(body, "freejoint", name=f"{prefix}_joint")
    if with_inertial:
        body.append(inertial)
    body.extend(geoms)
    return ET.tostring(root, encoding="unicode")


# --------------------------------------------------------------------------------------------
# meshes: checking and convex decomposition (used by tools/make_objects.py and import)


def limit_hull_vertices(points: np.ndarray, max_vertices: int = MAX_HULL_VERTICES):
    """Convex hull of ``points`` with at most ``max_vertices`` vertices (a trimesh).

    Keeps the hull's vertices chosen by farthest-point sampling (deterministic), so the
    reduced hull lies inside the full one and keeps its extremes.
    """
    import trimesh

    hull = trimesh.convex.convex_hull(np.asarray(points, float))
    v = np.asarray(hull.vertices)
    if len(v) <= max_vertices:
        return hull
    # start from the extremes along the axes so the bounding box is kept
    chosen = sorted({int(i) for ax in range(3) for i in (v[:, ax].argmin(), v[:, ax].argmax())})
    d = np.min(np.linalg.norm(v[:, None, :] - v[chosen][None], axis=2), axis=1)
    while len(chosen) < max_vertices:
        i = int(d.argmax())
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(v - v[i], axis=1))
    return trimesh.convex.convex_hull(v[chosen])


def is_nearly_convex(mesh, tol: float = 0.02) -> bool:
    """True when the mesh fills its convex hull to within ``tol`` of the hull's volume."""
    hv = mesh.convex_hull.volume
    return hv > 0 and mesh.volume >= (1.0 - tol) * hv


def decompose(
    mesh,
    max_parts: int = MAX_PARTS,
    max_vertices: int = MAX_HULL_VERTICES,
    threshold: float = 0.04,
    seed: int = 0,
    fast: bool = False,
) -> list:
    """Convex parts (trimeshes, each <= ``max_vertices``) approximating a closed ``mesh``.

    A nearly convex mesh is one part (its hull); otherwise CoACD (seeded, deterministic)
    with at most ``max_parts`` hulls. ``fast`` lowers CoACD's search effort (for import).
    """
    if is_nearly_convex(mesh):
        return [limit_hull_vertices(mesh.vertices, max_vertices)]
    import coacd

    coacd.set_log_level("error")
    kw = dict(
        threshold=threshold,
        max_convex_hull=max_parts,
        preprocess_mode="auto",
        max_ch_vertex=max_vertices,
        seed=seed,
    )
    if fast:
        kw.update(preprocess_resolution=30, resolution=1000, mcts_nodes=10, mcts_iterations=60)
    result = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)), **kw)
    parts = [limit_hull_vertices(v, max_vertices) for v, _ in result]
    parts = [p for p in parts if p.volume > 1e-12]
    return parts[:max_parts]


# --------------------------------------------------------------------------------------------
# writing catalogs and meshes


def _toml_value(v) -> str:
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(type(v))


def entry_toml(entry: dict, comment: str | None = None) -> str:
    """One ``[[object]]`` entry (with its ``[[object.part]]`` tables) as TOML text."""
    lines = [f"# {comment}"] if comment else []
    lines.append("[[object]]")
    for k, v in entry.items():
        if k != "part":
            lines.append(f"{k} = {_toml_value(v)}")
    for p in entry.get("part", []):
        lines.append("[[object.part]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in p.items()]
    return "\n".join(lines) + "\n"


def write_file_atomic(path, data: str | bytes) -> None:
    """Write ``path`` via temp file + rename, readable by all (0644)."""
    from warpcatch.io_util import atomic_path

    with atomic_path(path) as tmp:
        tmp = Path(tmp)
        tmp.write_bytes(data.encode() if isinstance(data, str) else data)
        os.chmod(tmp, 0o644)


def mesh_obj_text(mesh, title: str) -> str:
    """A mesh as OBJ text (micrometre precision), headed by ``title``."""
    body = mesh.export(file_type="obj", digits=6, include_normals=False)
    body = "\n".join(line for line in body.splitlines() if not line.startswith("#"))
    return f"# {title}\n{body}\n"


# --------------------------------------------------------------------------------------------
# import: any closed mesh as a catchable object


IMPORT_EXTENSIONS = (".obj", ".stl")
MAX_OBJECT_EXTENT = 1.0  # m; larger is almost surely a unit mistake (mm or cm meshes)
MIN_OBJECT_EXTENT = 0.005  # m
# Our bounds on a catchable object's mass (the paper's objects are all 0.3 kg): a 1e30 kg
# object falls through the floor, a milligram one makes the solver stiff; both are mistakes.
MIN_OBJECT_MASS = 0.001  # kg
MAX_OBJECT_MASS = 10.0  # kg


def check_mass(mass, where: str) -> float:
    """``mass`` in kg within our bounds, else a one-line error naming ``where``."""
    if not isinstance(mass, (int, float)) or isinstance(mass, bool) or not math.isfinite(mass) or \
            not (MIN_OBJECT_MASS <= mass <= MAX_OBJECT_MASS):
        raise WarpcatchError(f"{where}: mass must be a number of kg in [{MIN_OBJECT_MASS:g}, {MAX_OBJECT_MASS:g}], "
                             f"got {mass!r}")
    return float(mass)


def load_user_mesh(path, scale: float = 1.0):
    """Read, check and scale a mesh file; a WarpcatchError naming the file for any fault."""
    import trimesh

    path = Path(path)
    if not path.exists():
        raise fail(path, "file not found")
    if not path.is_file():
        raise fail(path, "not a file")
    if path.suffix.lower() not in IMPORT_EXTENSIONS:
        raise fail(path, f"unsupported mesh format '{path.suffix}'; use {' or '.join(IMPORT_EXTENSIONS)}")
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise fail(path, f"scale must be a positive number, got {scale!r}")
    try:  # unprocessed first: processing drops NaN vertices, and the fault would read "empty"
        mesh = trimesh.load(str(path), file_type=path.suffix[1:].lower(), force="mesh", process=False)
    except Exception as e:  # trimesh raises many types on bad files
        raise fail(path, f"cannot read mesh ({type(e).__name__}: {e})".replace("\n", " ")) from None
    if isinstance(mesh, trimesh.Trimesh) and len(mesh.vertices) and not np.isfinite(mesh.vertices).all():
        raise fail(path, "mesh has non-finite (NaN or infinite) vertex coordinates")
    if isinstance(mesh, trimesh.Trimesh):
        mesh.process()
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or len(mesh.vertices) < 4:
        raise fail(path, "mesh is empty (no triangles)")
    mesh = mesh.copy()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    mesh.merge_vertices()
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
    if not mesh.is_watertight:
        raise fail(path, "mesh is not watertight (open or non-manifold) and could not be repaired")
    trimesh.repair.fix_normals(mesh)
    if not mesh.volume > 0:
        raise fail(path, "mesh encloses no volume (degenerate)")
    mesh.apply_scale(float(scale))
    ext = mesh.extents
    if ext.max() > MAX_OBJECT_EXTENT:
        raise fail(path, f"object is {ext.max():.3g} m across after scale {scale:g}; "
                   f"at most {MAX_OBJECT_EXTENT:g} m (mesh in mm? try --scale 0.001)")
    if ext.min() < MIN_OBJECT_EXTENT:
        raise fail(path, f"object is only {ext.min():.3g} m thick after scale {scale:g}; "
                   f"at least {MIN_OBJECT_EXTENT:g} m")
    return mesh


def import_mesh(
    mesh_path,
    name: str,
    *,
    scale: float = 1.0,
    mass: float | None = None,
    split: str = "test",
    label: str | None = None,
    catalog=None,
) -> ObjectSpec:
    """Add a mesh file to a catalog as a catchable object; returns its spec.

    The mesh is checked (non-empty, finite, watertight or repairable), scaled, moved so its
    centre of mass is the origin, decomposed into convex parts where non-convex, and written
    (solid + parts) to ``<catalog folder>/meshes/``; the entry is appended to ``catalog``
    (default ``objects/user.toml``, merged by :func:`load_catalog`; the shipped catalog stays
    untouched). Names must be new across the shipped and the target catalog. On any fault
    nothing is written (files already written by this call are removed).
    """
    from warpcatch.config import OBJECT_MASS

    mass = OBJECT_MASS if mass is None else mass
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise WarpcatchError(f"object name {name!r} must match {NAME_RE.pattern}")
    if split not in SPLITS:
        raise WarpcatchError(f"split {split!r} must be one of {', '.join(SPLITS)}")
    mass = check_mass(mass, "--mass")
    target = Path(catalog) if catalog is not None else default_user_catalog_path()
    if target.suffix.lower() != ".toml":
        raise fail(target, "a catalog must be a .toml file")
    shipped = default_catalog_path()
    existing = load_catalog(shipped, user=target if target.exists() else False)
    if name in existing:
        raise WarpcatchError(f"object '{name}' already exists in the catalog ({existing[name].catalog})")
    mesh = load_user_mesh(mesh_path, scale)
    mesh.apply_translation(-mesh.center_mass)
    parts = decompose(mesh, fast=True)
    if not parts:
        raise fail(mesh_path, "convex decomposition produced no parts")
    base = target.parent
    mesh_dir = base / "meshes"
    rels = [f"meshes/{name}_solid.obj"] + [f"meshes/{name}_part{i}.obj" for i in range(len(parts))]
    for r in rels:
        if (base / r).exists():
            raise fail(base / r, "already exists; choose another name")
    entry = {"name": name, "split": split, "label": label or name, "mass": float(mass),
             "solid": rels[0], "note": f"imported from {Path(mesh_path).name}, scale {scale:g}",
             "part": [{"type": "mesh", "file": r} for r in rels[1:]]}
    old = target.read_text() if target.exists() else (
        "# User objects, added by `warpcatch objects import`; merged after objects/catalog.toml.\n"
        "version = 1\n")
    text = old.rstrip("\n") + "\n\n" + entry_toml(entry, f"{name}: {entry['note']}")
    # Every file and folder the import creates is removed again if any step fails (the
    # shipped catalog and an existing user catalog stay as they were).
    with command_outputs():
        prepare_dir(mesh_dir, "catalog mesh folder")
        for i, r in enumerate(rels):
            write_file_atomic(base / r, mesh_obj_text(mesh if i == 0 else parts[i - 1],
                                                     f"{name}: solid (mass properties)" if i == 0
                                                     else f"{name}: convex part {i - 1}"))
        specs = parse_catalog(tomllib.loads(text), target)  # validate before replacing
        spec = next(s for s in specs if s.name == name)
        spec.inertial()
        write_file_atomic(target, text)
    return spec
