"""warpcatch: learning in-flight object catching with a robot hand-arm system on MuJoCo Warp."""

__version__ = "0.1.0"

from warpcatch.errors import WarpcatchError  # noqa: F401
