"""warpcatch: learning in-flight object catching with a robot hand-arm system on MuJoCo Warp."""

__version__ = "0.1.0"

import os as _os

# MuJoCo picks its OpenGL platform when it is first imported: without a display, software EGL,
# so render() and the demo's video work headless (a user's own MUJOCO_GL wins; import warpcatch
# before mujoco for this to apply)
if not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")

from warpcatch.errors import WarpcatchError  # noqa: F401


def _register_gym_ids() -> None:
    """``gymnasium.make("warpcatch/Reach-v0")`` and its siblings once warpcatch is imported
    (:mod:`warpcatch.gym_env`); the environments themselves load when made."""
    try:
        from warpcatch.gym_env import register_gym_ids
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return
    register_gym_ids()


_register_gym_ids()


def __getattr__(name):  # lazy: importing warpcatch does not import SB3, torch or Warp
    if name in ("make_vec_env", "TaskVecEnv"):
        from warpcatch import vec_env

        return getattr(vec_env, name)
    if name == "make_task":
        from warpcatch.tasks.registry import make_task

        return make_task
    if name == "CatchingSystem":  # the five modules as one controller (warpcatch.system.controller)
        from warpcatch.system.controller import CatchingSystem

        return CatchingSystem
    raise AttributeError(f"module 'warpcatch' has no attribute {name!r}")
