"""Which robot: a shipped one by name (``robots/NAME/``) or a user's folder or spec file.

A robot is a URDF and its sidecar spec (``docs/robot-spec.md``); everything a command needs
to simulate it (joints, palm frame, key-points, gains, start pose, limits) comes from those
two files, so adding a robot is adding a folder (``docs/robots.md``). ``--robot`` takes:

* ``NAME``: the shipped robot ``robots/NAME/NAME.toml`` (``warpcatch robots`` lists them);
* ``DIR``: a folder holding one spec ``*.toml`` (or ``DIR/<folder name>.toml``);
* ``FILE.toml``: the spec itself.

The URDF is the spec's ``[robot] urdf`` (relative to the spec), else ``<spec stem>.urdf``
beside it. Checkpoints trained for a robot other than the default live in
``checkpoints/NAME/<module>`` (:func:`warpcatch.paths.shipped_checkpoint`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from warpcatch.errors import WarpcatchError

REPO = Path(__file__).resolve().parents[2]
ROBOTS_DIR = REPO / "robots"
DEFAULT_ROBOT = "panda_allegro"


@dataclasses.dataclass(frozen=True)
class Robot:
    """A robot's files: ``name`` is the spec's ``[robot] name`` (else the spec's stem)."""

    name: str
    spec: Path
    urdf: Path

    @property
    def folder(self) -> Path:
        return self.spec.parent

    @property
    def shipped(self) -> bool:
        """Whether it is one of the repository's ``robots/NAME`` (its checkpoints ship too)."""
        return self.spec.parent.parent == ROBOTS_DIR and self.spec.stem == self.spec.parent.name


def shipped_robots() -> list[str]:
    """The names of the robots under ``robots/`` (each ``robots/NAME/NAME.toml``)."""
    if not ROBOTS_DIR.is_dir():
        return []
    return sorted(p.name for p in ROBOTS_DIR.iterdir() if (p / f"{p.name}.toml").is_file())


def _spec_in(folder: Path) -> Path:
    own = folder / f"{folder.name}.toml"
    if own.is_file():
        return own
    specs = sorted(folder.glob("*.toml"))
    if len(specs) != 1:
        raise WarpcatchError(f"robot folder {folder}: expected one robot spec (.toml), found "
                             f"{len(specs) or 'none'} (docs/robots.md)")
    return specs[0]


def resolve_robot(robot: str | None = None) -> Robot:
    """The robot ``robot`` names (module docstring; None or "": the default, ``panda_allegro``)."""
    from warpcatch.assets.spec import load_spec

    robot = robot or DEFAULT_ROBOT
    p = Path(robot).expanduser()
    if (ROBOTS_DIR / robot / f"{robot}.toml").is_file() and "/" not in robot:
        spec = ROBOTS_DIR / robot / f"{robot}.toml"
    elif p.is_dir():
        spec = _spec_in(p)
    elif p.suffix == ".toml" and p.is_file():
        spec = p
    else:
        raise WarpcatchError(f"no robot {robot!r}: give a shipped robot ({', '.join(shipped_robots())}), a folder "
                             "holding a robot spec, or a spec file (.toml) (docs/robots.md)")
    spec = spec.resolve()
    rs = load_spec(spec)
    urdf = Path(rs.urdf) if rs.urdf is not None else spec.with_suffix(".urdf")
    if not urdf.is_file():
        raise WarpcatchError(f"{spec}: its URDF {urdf} does not exist (set [robot] urdf in the spec)")
    out = Robot(name=rs.name or spec.stem, spec=spec, urdf=urdf.resolve())
    if not out.shipped and out.name in shipped_robots():
        # checkpoints are filed by the robot's name: a copy keeping a shipped name would take its modules
        raise WarpcatchError(f"{spec}: [robot] name {out.name!r} is a shipped robot's; give your robot its own "
                             "name (its checkpoints are filed under it: checkpoints/NAME)")
    return out


def robot_scene_config(robot: str | None = None, **kw):
    """A :class:`~warpcatch.assets.scene.SceneConfig` for ``robot`` (other fields: ``kw``)."""
    from warpcatch.assets.scene import SceneConfig

    r = resolve_robot(robot)
    return SceneConfig(urdf=str(r.urdf), spec=str(r.spec), **kw)


def robot_key(robot: str | None) -> str:
    """The name checkpoints are filed under for ``robot`` (the spec's name)."""
    return resolve_robot(robot).name


def robot_flag(text: str) -> str:
    """``--robot``'s argparse type: the value as given, once it names a robot (else a one-line
    usage error, exit 2, before the command does any work)."""
    import argparse

    try:
        resolve_robot(text)
    except WarpcatchError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


def add_robot_argument(parser, what: str = "the robot to simulate") -> None:
    """The ``--robot NAME|DIR|SPEC.toml`` flag every command that simulates shares (checked as it
    is parsed: :func:`robot_flag`)."""
    parser.add_argument("--robot", default=None, metavar="NAME|DIR", type=robot_flag,
                        help=f"{what}: a shipped robot ({', '.join(shipped_robots()) or DEFAULT_ROBOT}), a folder "
                             f"with a robot spec, or a spec .toml (default {DEFAULT_ROBOT}; docs/robots.md)")
