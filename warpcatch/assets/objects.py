"""The catalog of catchable objects (paper IV-B, Table I, Fig. objects).

The shipped catalog ``objects/catalog.toml`` holds the 4 training objects (3 cylinders and a
ball) and the 14 household test objects after the YCB set; it is read-only. A *user catalog*
outside the package (:func:`default_user_catalog_path`: ``$WARPCATCH_CATALOG``, else
``catalog.toml`` in the per-user data folder), when it exists, extends it with meshes added by
``warpcatch objects import`` or ``eval catch --mesh``. Every object is a rigid body of uniform
density at the catalog mass (0.3 kg in the paper). Importing arbitrary meshes (formats, the
non-watertight rule, the major-axis rule, the content-hash cache): ``docs/meshes.md``.

An object is a list of *parts*, each a MuJoCo collision geom placed in the object frame:
primitives (sphere, cylinder, box, capsule, ellipsoid; MuJoCo ``size`` semantics, half
lengths) or convex meshes. A mesh object may name a ``solid``: the watertight mesh of the
whole object its convex parts approximate; its mass properties are then those of the solid.
Without a solid, the parts must not overlap (they are summed, as MuJoCo would).

Catalog format (TOML)::

    [[object]]
    name = "red_can"            # [a-z][a-z0-9_]*, unique across merged catalogs
    split = "test"              # "train", "test" or "family" (generated training shapes, never in "all")
    label = "rcan."             # Table I column label
    major_axis = [0.0, 0.0, 1.0]  # unit vector in the object frame; omit when none
    mass = 0.3                  # kg
    solid = "meshes/x_solid.obj"  # optional, relative to the catalog file
    source_sha256 = "..."       # optional: the import's content hash (file bytes + settings)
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

SPLITS = ("train", "test", "family")  # family: generated training shapes (ours), never in "all"
ALL_SPLITS = ("train", "test")  # "all": the paper's Table I objects and user imports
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


USER_CATALOG_ENV = "WARPCATCH_CATALOG"  # the user catalog file (set by --catalog; shards inherit it)
USER_DATA_ENV = "WARPCATCH_DATA"  # the per-user data folder


def user_data_dir() -> Path:
    """The per-user data folder: ``$WARPCATCH_DATA``, else ``$XDG_DATA_HOME/warpcatch``, else
    ``~/.local/share/warpcatch`` (the XDG base-directory default)."""
    env = os.environ.get(USER_DATA_ENV)
    if env:
        return Path(env).expanduser().resolve()
    xdg = os.environ.get("XDG_DATA_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".local" / "share"
    return (base / "warpcatch").resolve()


def default_user_catalog_path() -> Path:
    """The user catalog: ``$WARPCATCH_CATALOG`` (what ``--catalog`` sets), else
    ``<user data folder>/catalog.toml``. Never inside the shipped ``objects/`` folder."""
    env = os.environ.get(USER_CATALOG_ENV)
    if env:
        return Path(env).expanduser().resolve()
    return user_data_dir() / "catalog.toml"


def use_user_catalog(path) -> Path | None:
    """Make ``path`` the user catalog of this process and of the processes it starts (shards,
    local Ray workers inherit the environment); ``None`` keeps the default. Returns the path."""
    if path is None:
        return None
    p = Path(path).expanduser().resolve()
    if p.suffix.lower() != ".toml":
        raise fail(path, "a catalog must be a .toml file")
    if p.exists() and not p.is_file():
        raise fail(path, "catalog is not a file")
    os.environ[USER_CATALOG_ENV] = str(p)
    return p


def add_catalog_argument(parser, help_extra: str = "") -> None:
    """The ``--catalog PATH`` flag every command that takes objects shares."""
    parser.add_argument("--catalog", default=None,
                        help="user catalog (.toml) merged after the shipped one (default $WARPCATCH_CATALOG or "
                             "the per-user data folder's catalog.toml)" + help_extra)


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
    source_sha256: str = ""  # an imported object's content hash (file bytes + import settings)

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
        """The objects a user named: a split (``train``, ``test``, ``family``), ``all``, or a
        comma-separated list of names (checked: an unknown name is one line naming ``flag``).
        ``all`` is the ``train`` and ``test`` splits (the paper's Table I objects and user
        imports), never the generated training ``family``."""
        if spec == "all":
            return [n for n, o in self._objects.items() if o.split in ALL_SPLITS]
        if spec in SPLITS:
            return self.names(spec)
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

    def axis_spans(self, names) -> np.ndarray:
        """(len(names), 2) where each object's geometry begins and ends along its unit major axis
        from its frame's origin (its centre of mass), m; a zero row where an object has none."""
        axes = self.unit_axes(names)
        out = np.zeros((len(names), 2))
        for i, name in enumerate(names):
            if np.any(axes[i]):
                proj = self[name].points() @ axes[i]
                out[i] = proj.min(), proj.max()
        return out

    def check_names(self, names, flag: str) -> tuple:
        """``names`` (a sequence or a comma-separated string) if all are in the catalog, else one line."""
        if isinstance(names, str):
            names = [n.strip() for n in names.split(",")]
        names = tuple(n for n in names if n)
        if not names:
            raise WarpcatchError(f"{flag}: name at least one object")
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise WarpcatchError(f"{flag}: {', '.join(twice)} named twice (each object runs once)")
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
    ``user``: an extension catalog merged after it; by default the user catalog
    (:func:`default_user_catalog_path`) when ``path`` is the default and that file exists;
    ``False`` for none. A name may appear once across the merged files.
    """
    main = Path(path) if path is not None else default_catalog_path()
    files = [main]
    if user is None:
        u = default_user_catalog_path()
        if path is None and u.exists():
            files.append(u)
        elif path is None and os.environ.get(USER_CATALOG_ENV):
            raise fail(u, "catalog file not found (named by --catalog or $WARPCATCH_CATALOG)")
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


CATALOG_VERSION = 1
CATALOG_KEYS = {"version", "object"}
ENTRY_KEYS = {"name", "split", "label", "mass", "major_axis", "note", "part", "rgba", "solid", "source_sha256"}
PART_KEYS = {"type", "size", "file", "pos", "quat"}


def _unknown(keys, known, where: str, path: Path) -> None:
    bad = sorted(set(keys) - known)
    if bad:
        raise fail(path, f"{where}: unknown key(s) {', '.join(bad)} (known: {', '.join(sorted(known))})")


def parse_catalog(data: dict, path: Path) -> list[ObjectSpec]:
    """Validate a parsed catalog; mesh paths resolve against ``path``'s folder. An unknown key
    (a typo would otherwise be ignored) or another format version is one line."""
    _unknown(data, CATALOG_KEYS, "catalog", path)
    version = data.get("version", CATALOG_VERSION)
    if version != CATALOG_VERSION:
        raise fail(path, f"catalog version {version!r}: this warpcatch reads version {CATALOG_VERSION}")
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
    _unknown(e, ENTRY_KEYS, where, path)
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
    sha = e.get("source_sha256", "")
    if not isinstance(sha, str) or not re.fullmatch(r"[0-9a-f]{0,64}", sha):
        raise fail(path, f"{where}: source_sha256 must be a hex string")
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
        _unknown(p, PART_KEYS, pw, path)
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
        source_sha256=sha,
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


def primitive_unit_props(t: str, s: tuple) -> tuple[float, np.ndarray]:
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
                v, inertia = primitive_unit_props(p.type, p.size)
                c = np.zeros(3)
            items.append((v, np.asarray(p.pos) + R @ c, R @ inertia @ R.T))
    vol, com, tensor = _combine_unit_props(items)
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
    closed: bool = True,
) -> list:
    """Convex parts (trimeshes, each <= ``max_vertices``) approximating ``mesh``.

    A closed, nearly convex mesh is one part (its hull); otherwise CoACD (seeded,
    deterministic) with at most ``max_parts`` hulls; CoACD makes a surface that is not closed
    (``closed=False``) manifold first. ``fast`` lowers CoACD's search effort (for import).
    """
    if closed and is_nearly_convex(mesh):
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
# import: any household mesh (or a URDF object) as a catchable object (docs/meshes.md)


IMPORT_EXTENSIONS = (".obj", ".stl", ".dae", ".ply")
OBJECT_FILE_EXTENSIONS = IMPORT_EXTENSIONS + (".urdf",)
MAX_OBJECT_EXTENT = 1.0  # m; larger is almost surely a unit mistake (mm or cm meshes)
MIN_OBJECT_EXTENT = 0.005  # m
# Our bounds on a catchable object's mass (the paper's objects are all 0.3 kg): a 1e30 kg
# object falls through the floor, a milligram one makes the solver stiff; both are mistakes.
MIN_OBJECT_MASS = 0.001  # kg
MAX_OBJECT_MASS = 10.0  # kg
# The major-axis rule (ours; the paper gives the training objects' axes and is silent on how to
# find one): the principal axis of the smallest moment of inertia when the middle moment is at
# least this many times the smallest, i.e. the body is clearly longer along one axis; otherwise
# none, and the approach is the velocity direction (paper III-C). 1.5 reproduces every axis of
# the shipped catalog but the mug's (1.09: handle and body balance; its z axis was given by
# hand) — blue_can, the stubbiest object with an axis, is 1.74; lemon, the most elongated one
# without, 1.29.
MAJOR_AXIS_RATIO = 1.5
IMPORT_FORMAT = 2  # part of the content hash: bump when the import's output changes


def check_mass(mass, where: str) -> float:
    """``mass`` in kg within our bounds, else a one-line error naming ``where``."""
    if not isinstance(mass, (int, float)) or isinstance(mass, bool) or not math.isfinite(mass) or \
            not (MIN_OBJECT_MASS <= mass <= MAX_OBJECT_MASS):
        raise WarpcatchError(f"{where}: mass must be a number of kg in [{MIN_OBJECT_MASS:g}, {MAX_OBJECT_MASS:g}], "
                             f"got {mass!r}")
    return float(mass)


def estimate_major_axis(tensor, ratio: float = MAJOR_AXIS_RATIO) -> tuple | None:
    """The major axis (unit, object frame) of a body with inertia ``tensor``, or None (see
    :data:`MAJOR_AXIS_RATIO`). Sign: the largest component positive (an axis has no direction)."""
    t = 0.5 * (np.asarray(tensor, float) + np.asarray(tensor, float).T)
    w, V = np.linalg.eigh(t)
    if not (w[0] > 0 and w[1] >= ratio * w[0]):
        return None
    a = V[:, 0]
    a = a if a[np.abs(a).argmax()] > 0 else -a
    a = np.where(np.abs(a) < 1e-9, 0.0, a)
    return tuple(float(x) for x in a / np.linalg.norm(a))


def _positive(v, what: str, where) -> float:
    if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
        raise fail(where, f"{what} must be a positive number, got {v!r}")
    return float(v)


def _read_raw_mesh(path: Path):
    """One mesh file, unprocessed (so NaN vertices are reported, not silently dropped)."""
    import trimesh

    if not path.exists():
        raise fail(path, "file not found")
    if not path.is_file():
        raise fail(path, "not a file")
    ext = path.suffix.lower()
    if ext not in IMPORT_EXTENSIONS:
        raise fail(path, f"unsupported mesh format '{path.suffix}'; use {', '.join(OBJECT_FILE_EXTENSIONS)}")
    try:
        mesh = trimesh.load(str(path), file_type=ext[1:], force="mesh", process=False)
    except Exception as e:  # trimesh raises many types on bad files
        raise fail(path, f"cannot read mesh ({type(e).__name__}: {e})".replace("\n", " ")) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or len(mesh.vertices) < 4:
        raise fail(path, "mesh is empty (no triangles)")
    if not np.isfinite(mesh.vertices).all():
        raise fail(path, "mesh has non-finite (NaN or infinite) vertex coordinates")
    return mesh


def _urdf_meshes(path: Path, root: Path | None) -> tuple[list, list[Path]]:
    """The raw meshes of a one-body URDF object (links welded by fixed joints), placed in the
    root link's frame, and the files read. Collision geometry, else visual; mesh files must lie
    inside ``root`` (default: the URDF's folder)."""
    import trimesh
    from lxml import etree

    root = (root or path.parent).resolve()
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False)
    try:
        tree = etree.parse(str(path), parser)
    except (OSError, etree.XMLSyntaxError) as e:
        raise fail(path, f"cannot read URDF ({e})".replace("\n", " ")) from None
    robot = tree.getroot()
    if robot.tag != "robot":
        raise fail(path, "not a URDF (no <robot>)")
    links = {ln.get("name"): ln for ln in robot.findall("link")}
    if not links:
        raise fail(path, "URDF has no <link>")

    def origin(el) -> np.ndarray:
        o = el.find("origin") if el is not None else None
        if o is None:
            return np.eye(4)
        try:
            xyz = [float(x) for x in (o.get("xyz") or "0 0 0").split()]
            rpy = [float(x) for x in (o.get("rpy") or "0 0 0").split()]
        except ValueError:
            raise fail(path, "an <origin> has non-numeric xyz/rpy") from None
        if len(xyz) != 3 or len(rpy) != 3 or not np.isfinite(xyz + rpy).all():
            raise fail(path, "an <origin> needs three finite xyz and rpy values")
        T = trimesh.transformations.euler_matrix(*rpy, axes="sxyz")
        T[:3, 3] = xyz
        return T

    child_of = {}
    for j in robot.findall("joint"):
        if j.get("type") != "fixed":
            raise fail(path, f"joint '{j.get('name')}' is {j.get('type')}: an object must be one rigid body")
        par, ch = j.find("parent"), j.find("child")
        if par is None or ch is None or par.get("link") not in links or ch.get("link") not in links:
            raise fail(path, f"joint '{j.get('name')}' names a link that does not exist")
        child_of[ch.get("link")] = (par.get("link"), origin(j))
    poses: dict[str, np.ndarray] = {}

    def pose(name, depth=0):
        if name not in poses:
            if depth > len(links):
                raise fail(path, "the joints form a loop")
            par = child_of.get(name)
            poses[name] = np.eye(4) if par is None else pose(par[0], depth + 1) @ par[1]
        return poses[name]

    meshes, files = [], []
    for name, link in links.items():
        elems = link.findall("collision") or link.findall("visual")
        for el in elems:
            g = el.find("geometry")
            if g is None or len(g) == 0:
                continue
            shape = g[0]
            T = pose(name) @ origin(el)
            if shape.tag == "mesh":
                fn = shape.get("filename") or ""
                rel = fn.split("://", 1)[1] if "://" in fn else fn
                if fn.startswith("package://"):  # no ROS package path here: package/rest under root
                    rel = rel.split("/", 1)[1] if "/" in rel else rel
                target = (path.parent / rel).resolve() if not Path(rel).is_absolute() else Path(rel).resolve()
                if root not in target.parents:
                    raise fail(path, f"mesh '{fn}' lies outside {root}")
                m = _read_raw_mesh(target)
                files.append(target)
                try:
                    sc = [float(x) for x in (shape.get("scale") or "1 1 1").split()]
                except ValueError:
                    raise fail(path, f"mesh '{fn}': scale is not numeric") from None
                if len(sc) != 3 or not all(math.isfinite(x) and x > 0 for x in sc):
                    raise fail(path, f"mesh '{fn}': scale needs three positive numbers")
                m = m.copy()
                m.apply_transform(np.diag([*sc, 1.0]))
            elif shape.tag in ("box", "sphere", "cylinder"):
                try:
                    if shape.tag == "box":
                        m = trimesh.creation.box([float(x) for x in shape.get("size", "").split()])
                    elif shape.tag == "sphere":
                        m = trimesh.creation.icosphere(3, float(shape.get("radius")))
                    else:
                        m = trimesh.creation.cylinder(float(shape.get("radius")), float(shape.get("length")), 32)
                except (TypeError, ValueError):
                    raise fail(path, f"link '{name}': bad <{shape.tag}> size") from None
            else:
                raise fail(path, f"link '{name}': unsupported geometry <{shape.tag}>")
            m.apply_transform(T)
            meshes.append(m)
    if not meshes:
        raise fail(path, "URDF has no collision or visual geometry")
    return meshes, files


def read_object_file(path, root=None) -> tuple:
    """(raw trimesh, files read) of an object file: OBJ/STL/DAE/PLY, or a URDF with its meshes."""
    import trimesh

    path = Path(path)
    if path.suffix.lower() == ".urdf":
        if not path.is_file():
            raise fail(path, "file not found" if not path.exists() else "not a file")
        meshes, files = _urdf_meshes(path, None if root is None else Path(root))
        return trimesh.util.concatenate(meshes), [path.resolve(), *files]
    return _read_raw_mesh(path), [path.resolve()]


def _closed(m) -> bool:
    import trimesh

    if not m.is_watertight:
        return False
    trimesh.repair.fix_normals(m)
    return bool(m.volume > 0)


def prepare_mesh(raw, path, scale: float | None = None, fit_size: float | None = None) -> dict:
    """Check and scale a raw mesh; say what its surface is.

    Returns ``{"mesh", "scale", "closed", "hulls"}``: the cleaned, scaled mesh; the scale applied
    (``fit_size``: the longest side's length in m); ``closed``: it bounds a volume (watertight
    after merging vertices and filling simple holes); ``hulls``: where it is not closed but is a
    union of closed, nearly convex pieces (a mug made of hulls, whose vertex merge joins pieces
    at shared vertices), those pieces, else None. A one-line error naming ``path`` for a fault.
    """
    import trimesh

    if scale is not None and fit_size is not None:
        raise fail(path, "give a scale or a fit size, not both")
    raw = raw.copy()
    raw.remove_unreferenced_vertices()
    ext = raw.extents
    if not (ext.max() > 0):
        raise fail(path, "mesh is degenerate (all vertices in one point)")
    s = _positive(fit_size, "fit size", path) / float(ext.max()) if fit_size is not None else \
        _positive(1.0 if scale is None else scale, "scale", path)
    raw.apply_scale(s)
    ext = raw.extents
    how = f"fit size {fit_size:g} m" if fit_size is not None else f"scale {s:g}"
    if ext.max() > MAX_OBJECT_EXTENT:
        raise fail(path, f"object is {ext.max():.3g} m across after {how}; "
                         f"at most {MAX_OBJECT_EXTENT:g} m (mesh in mm? try --scale 0.001 or --fit-size)")
    mesh = raw.copy()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    mesh.merge_vertices()
    if len(mesh.faces) == 0:
        raise fail(path, "mesh is degenerate (no triangle has an area)")
    hull_volume = 0.0
    if ext.min() >= MIN_OBJECT_EXTENT and len(mesh.vertices) >= 4:
        with np.errstate(all="ignore"):  # a flat set's hull: trimesh divides by its zero volume
            hull_volume = float(mesh.convex_hull.volume)
    if ext.min() < MIN_OBJECT_EXTENT or not hull_volume > MIN_OBJECT_EXTENT ** 3:
        raise fail(path, f"object is only {ext.min():.3g} m thick after {how}; at least {MIN_OBJECT_EXTENT:g} m "
                         "(degenerate: flat or a line)")
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
    closed = _closed(mesh)
    hulls = None
    if not closed:
        pieces = raw.split(only_watertight=False)
        if 1 < len(pieces) <= MAX_PARTS:
            pieces = [p.copy() for p in pieces]
            for p in pieces:
                p.merge_vertices()
            if all(_closed(p) and is_nearly_convex(p) for p in pieces):
                hulls = pieces
    return {"mesh": mesh, "scale": s, "closed": closed, "hulls": hulls}


def load_user_mesh(path, scale: float = 1.0):
    """Read, check and scale a closed mesh file (a WarpcatchError naming the file for any fault,
    an open surface included); :func:`import_object` takes open ones too."""
    raw, _ = read_object_file(path)
    prep = prepare_mesh(raw, path, scale=scale)
    if not prep["closed"]:
        raise fail(path, "mesh is not watertight (open or non-manifold) and could not be repaired")
    return prep["mesh"]


def _combine_unit_props(items) -> tuple[float, np.ndarray, np.ndarray]:
    """(volume, com, inertia tensor about the com) of pieces given as (volume, com, inertia
    about their own com) per unit density: volumes summed, the parallel-axis theorem."""
    vol = sum(v for v, _, _ in items)
    com = sum(v * c for v, c, _ in items) / vol
    tensor = np.zeros((3, 3))
    for v, c, inertia in items:
        d = c - com
        tensor += inertia + v * (d @ d * np.eye(3) - np.outer(d, d))
    return vol, com, tensor


def _parts_properties(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """(volume, com, inertia tensor about com per unit density) of convex parts, summed."""
    return _combine_unit_props([_mesh_unit_props(p) for p in parts])


def name_from_file(path) -> str:
    """An object name from a file name: lower case, [a-z0-9_], starting with a letter."""
    stem = re.sub(r"[^a-z0-9_]+", "_", Path(path).stem.lower()).strip("_") or "mesh"
    if not stem[0].isalpha():
        stem = "m_" + stem
    return stem[:40]


def _hash(files, settings: dict) -> str:
    import hashlib
    import json

    h = hashlib.sha256(json.dumps({"format": IMPORT_FORMAT, **settings}, sort_keys=True).encode())
    for f in files:
        h.update(b"\0file\0")
        h.update(Path(f).read_bytes())
    return h.hexdigest()


def print_warning(message: str) -> None:
    import sys

    print("warpcatch: warning: " + " ".join(str(message).split()), file=sys.stderr)


@dataclasses.dataclass(frozen=True)
class Imported:
    spec: ObjectSpec
    cached: bool  # the same file with the same settings was imported before: nothing written
    warnings: tuple = ()


def import_object(
    path,
    name: str | None = None,
    *,
    scale: float | None = None,
    fit_size: float | None = None,
    mass: float | None = None,
    split: str = "test",
    label: str | None = None,
    major_axis="auto",
    catalog=None,
    root=None,
    name_hint: str | None = None,
    warn=print_warning,
) -> Imported:
    """Add an object file (OBJ, STL, DAE, PLY, or a URDF with its meshes) to a user catalog.

    The mesh is checked (non-empty, finite, not degenerate, a sane size after ``scale`` or
    ``fit_size``), moved so its centre of mass is the origin, and decomposed into convex parts
    (collision). A closed surface is also written as the object's solid (mass properties); a
    surface without an inside (open, or non-manifold) gets its mass properties from the convex
    parts instead, and ``warn`` says so in one line. ``mass`` defaults to the paper's 0.3 kg,
    uniform density. ``major_axis``: "auto" (:func:`estimate_major_axis`), None / "none", or a
    vector. ``name`` defaults to one made of ``name_hint`` or the file name. ``catalog``: the
    user catalog file (default :func:`default_user_catalog_path`),
    never the shipped one nor inside its folder. Re-importing the same content with the same
    settings returns the earlier entry (content hash, ``source_sha256``). On any fault nothing
    is written.
    """
    from warpcatch.config import OBJECT_MASS

    path = Path(path)
    mass = check_mass(OBJECT_MASS if mass is None else mass, "--mass")
    if name is not None and (not isinstance(name, str) or not NAME_RE.match(name)):
        raise WarpcatchError(f"object name {name!r} must match {NAME_RE.pattern}")
    if split not in ALL_SPLITS:  # the family is generated (tools/make_objects.py), not imported
        raise WarpcatchError(f"split {split!r} must be one of {', '.join(ALL_SPLITS)}")
    if isinstance(major_axis, str) and major_axis not in ("auto", "none"):
        raise WarpcatchError(f"major axis {major_axis!r}: use auto, none or three numbers")
    if major_axis is not None and not isinstance(major_axis, str):
        a = np.asarray(major_axis, float)
        if a.shape != (3,) or not np.isfinite(a).all() or np.linalg.norm(a) < 1e-9:
            raise WarpcatchError(f"major axis {major_axis!r} must be three finite numbers, not all zero")
        major_axis = tuple(float(x) for x in a / np.linalg.norm(a))
    target = (Path(catalog) if catalog is not None else default_user_catalog_path()).expanduser().resolve()
    if target.suffix.lower() != ".toml":
        raise fail(target, "a catalog must be a .toml file")
    shipped_dir = objects_dir()
    if target == default_catalog_path() or shipped_dir in target.parents:
        raise fail(target, f"is in the shipped catalog's folder {shipped_dir}, which stays read-only; "
                           "use a user catalog (--catalog PATH outside it)")
    raw, files = read_object_file(path, root)
    settings = {"scale": scale, "fit_size": fit_size, "mass": mass, "split": split, "label": label,
                "major_axis": major_axis, "max_parts": MAX_PARTS, "max_vertices": MAX_HULL_VERTICES}
    sha = _hash(files, settings)
    from warpcatch.io_util import folder_lock

    # the catalog's read-modify-write under one lock: concurrent imports into one catalog wait
    # for each other, and each sees the entries the others added (none is lost)
    with folder_lock(target.parent, "catalog folder"):
        return _import_locked(path, name, name_hint, raw, sha, target, scale, fit_size, mass, split, label,
                              major_axis, warn)


def _import_locked(path, name, name_hint, raw, sha, target, scale, fit_size, mass, split, label, major_axis,
                   warn) -> Imported:
    """:func:`import_object` from reading the catalog to writing it, under its folder's lock."""
    existing = load_catalog(default_catalog_path(), user=target if target.exists() else False)
    for s in existing:
        if s.source_sha256 == sha and s.catalog == target and (name is None or name == s.name):
            return Imported(s, True)
    if name is None:
        name = name_from_file(name_hint or path)
        if name in existing:
            name = f"{name[:40]}_{sha[:6]}"
    if name in existing:
        raise WarpcatchError(f"object '{name}' already exists in the catalog ({existing[name].catalog})")

    prep = prepare_mesh(raw, path, scale=scale, fit_size=fit_size)
    mesh, warnings = prep["mesh"], []
    if prep["closed"]:
        mesh.apply_translation(-mesh.center_mass)
        parts = decompose(mesh, fast=True)
        tensor = mesh.moment_inertia
        solid = mesh
    else:
        if prep["hulls"] is not None:
            parts = [limit_hull_vertices(p.vertices) for p in prep["hulls"]]
            what = f"a union of {len(parts)} closed convex pieces"
        else:
            parts = decompose(mesh, fast=True, closed=False)
            what = "open or non-manifold"
        if not parts:
            raise fail(path, "convex decomposition produced no parts")
        vol, com, tensor = _parts_properties(parts)
        if not vol > MIN_OBJECT_EXTENT ** 3:
            raise fail(path, "mesh encloses no volume (degenerate)")
        for p in parts:
            p.apply_translation(-com)
        mesh.apply_translation(-com)
        solid = None
        warnings.append(f"{path}: surface is not watertight ({what}); collision from its {len(parts)} convex "
                        f"part(s), mass properties from their volume ({vol * 1e6:.4g} cm^3, overlaps counted twice)")
    if not parts:
        raise fail(path, "convex decomposition produced no parts")
    axis = estimate_major_axis(tensor) if major_axis == "auto" else (None if major_axis in (None, "none")
                                                                       else major_axis)
    base = target.parent
    rels = ([f"meshes/{name}_solid.obj"] if solid is not None else []) + \
        [f"meshes/{name}_part{i}.obj" for i in range(len(parts))]
    for r in rels:
        if (base / r).exists():
            raise fail(base / r, "already exists; choose another name")
    how = f"fit size {fit_size:g} m" if fit_size is not None else f"scale {prep['scale']:g}"
    entry = {"name": name, "split": split, "label": label or name, "mass": float(mass)}
    if axis is not None:
        entry["major_axis"] = [round(x, 9) for x in axis]
    if solid is not None:
        entry["solid"] = rels[0]
    entry.update({"note": f"imported from {path.name}, {how}" + ("" if solid is not None else
                                                                  ", mass properties from the convex parts"),
                  "source_sha256": sha,
                  "part": [{"type": "mesh", "file": r} for r in rels[len(rels) - len(parts):]]})
    old = target.read_text() if target.exists() else (
        "# User objects, added by `warpcatch objects import` or `eval catch --mesh`; merged after the shipped\n"
        "# catalog (objects/catalog.toml in the repository).\nversion = 1\n")
    text = old.rstrip("\n") + "\n\n" + entry_toml(entry, f"{name}: {entry['note']}")
    meshes = ([solid] if solid is not None else []) + list(parts)
    titles = (["solid (mass properties)"] if solid is not None else []) + \
        [f"convex part {i}" for i in range(len(parts))]
    # Every file and folder the import creates is removed again if any step fails (the
    # shipped catalog and an existing user catalog stay as they were).
    with command_outputs():
        prepare_dir(base / "meshes", "catalog mesh folder")
        for r, m, t in zip(rels, meshes, titles):
            write_file_atomic(base / r, mesh_obj_text(m, f"{name}: {t}"))
        specs = parse_catalog(tomllib.loads(text), target)  # validate before replacing
        spec = next(s for s in specs if s.name == name)
        spec.inertial()
        write_file_atomic(target, text)
    for w in warnings:
        warn(w)
    return Imported(spec, False, tuple(warnings))


def import_mesh(mesh_path, name: str, *, scale: float = 1.0, mass: float | None = None, split: str = "test",
                label: str | None = None, catalog=None) -> ObjectSpec:
    """:func:`import_object` with a name, returning the spec (the older entry point)."""
    return import_object(mesh_path, name, scale=scale, mass=mass, split=split, label=label, catalog=catalog).spec


def discover_object_files(folder) -> list[tuple[Path, str]]:
    """The objects of a downloaded folder (a YCB or Google Scanned Objects set): (file, name hint).

    Each file directly in ``folder`` is an object (files of one stem in several formats are
    one: URDF first, then OBJ, PLY, STL, DAE), named after the file; each subfolder is one
    object, named after the subfolder, read from its best file (the same order, then the
    shallowest, then by name): ``ycb/025_mug/google_16k/textured.obj`` is ``025_mug``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise fail(folder, "not a folder" if folder.exists() else "folder not found")
    rank = {e: i for i, e in enumerate((".urdf", ".obj", ".ply", ".stl", ".dae"))}

    def key(f: Path, base: Path):
        return rank[f.suffix.lower()], len(f.relative_to(base).parts), str(f)

    out = []
    top = [f for f in folder.iterdir() if f.is_file() and f.suffix.lower() in rank]
    for stem in sorted({f.stem for f in top}):
        out.append((min((f for f in top if f.stem == stem), key=lambda f: key(f, folder)), stem))
    for sub in sorted(d for d in folder.iterdir() if d.is_dir() and not d.name.startswith(".")):
        files = [f for f in sub.rglob("*") if f.is_file() and f.suffix.lower() in rank]
        if files:
            out.append((min(files, key=lambda f: key(f, sub)), sub.name))
    if not out:
        raise fail(folder, f"holds no object files ({', '.join(OBJECT_FILE_EXTENSIONS)})")
    return out
