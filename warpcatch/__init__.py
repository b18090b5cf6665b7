"""warpcatch: learning in-flight object catching with a robot hand-arm system on MuJoCo Warp."""

__version__ = "0.1.0"

from warpcatch.errors import WarpcatchError  # noqa: F401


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
