"""Where the files that ship with warpcatch live, found from the package, not the current folder.

The shipped robot, object catalog and trained checkpoints sit beside the package in the
repository (an editable install, as ``make setup`` makes, keeps them there), so every
command finds them from any folder.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINTS = ROOT / "checkpoints"
# the modules that model the object alone (its flight), shared by every robot
ROBOT_FREE_MODULES = ("predictor", "predictor_stream")


def shipped_checkpoint(module: str, robot: str | None = None) -> Path:
    """The folder of a shipped checkpoint: ``checkpoints/<module>`` for the default robot and for
    the object's own modules (:data:`ROBOT_FREE_MODULES`), ``checkpoints/<robot>/<module>`` for a
    robot other than the default (``robot``: a ``--robot`` value, see
    :mod:`warpcatch.assets.robots`)."""
    if not robot or module in ROBOT_FREE_MODULES:
        return CHECKPOINTS / module
    from warpcatch.assets.robots import DEFAULT_ROBOT, robot_key

    name = robot_key(robot)
    if name == DEFAULT_ROBOT:
        return CHECKPOINTS / module
    path = CHECKPOINTS / name / module
    if not path.exists():
        from warpcatch.errors import WarpcatchError

        raise WarpcatchError(f"{path}: robot {name!r} has no {module} checkpoint; train its system with "
                             f"`warpcatch train all --robot {robot}` (docs/robots.md), or give the command that "
                             f"checkpoint's path (e.g. --{module} PATH where it takes one)")
    return path
