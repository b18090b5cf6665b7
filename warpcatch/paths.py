"""Where the files that ship with warpcatch live, found from the package, not the current folder.

The shipped robot, object catalog and trained checkpoints sit beside the package in the
repository (an editable install, as ``make setup`` makes, keeps them there), so every
command finds them from any folder.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINTS = ROOT / "checkpoints"


def shipped_checkpoint(module: str) -> Path:
    """The folder of a shipped checkpoint (``checkpoints/<module>``)."""
    return CHECKPOINTS / module
