"""Torch checkpoints with a JSON manifest, written atomically (docs/architecture.md, Conventions).

A checkpoint is two files side by side::

    NAME.pt     torch.save of {"format", "version", "state_dict", "extra", "manifest"}
    NAME.json   the manifest: command, config, seed, git commit, steps, wall time, evaluation

Both are written through a temporary file and renamed, so a crash leaves the previous pair
(or nothing), never half a file. The ``.pt`` also carries the manifest as it was at save
time, so a copied ``.pt`` still says where it came from; ``NAME.json`` is the one that
:func:`update_manifest` keeps current (e.g. a later evaluation).

Loading gives a clear :class:`~warpcatch.errors.WarpcatchError` naming the file when it is
missing, unreadable, not a warpcatch checkpoint, or when its tensors do not fit the network
(:func:`load_state_into` lists the missing, unexpected and mis-shaped tensors).

The module knows nothing of any particular network: the predictor, the quality network and
the PPO policies all store their weights through it.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path

from warpcatch.errors import WarpcatchError, fail
from warpcatch.io_util import atomic_path, write_json_atomic

CHECKPOINT_FORMAT = "warpcatch-checkpoint"
CHECKPOINT_VERSION = 1


@dataclasses.dataclass
class Checkpoint:
    """A loaded checkpoint: weights, free-form extras and the manifest."""

    path: Path
    state_dict: dict
    extra: dict
    manifest: dict


def resolve_path(path, default_name: str) -> Path:
    """``path`` may be a ``.pt`` file or a folder holding ``default_name``."""
    p = Path(path)
    if p.is_dir() or (not p.suffix and not p.exists()):
        p = p / default_name
    return p


def manifest_path(pt_path) -> Path:
    return Path(pt_path).with_suffix(".json")


def git_commit(cwd=None) -> str | None:
    """The commit of the source tree (``-dirty`` appended if it has local changes), or None.

    ``$WARPCATCH_COMMIT``, when set, is the answer: ``warpcatch train all`` runs its stages from a
    snapshot of the code outside the repository and passes the commit the snapshot was taken at."""
    if cwd is None and os.environ.get("WARPCATCH_COMMIT"):
        return os.environ["WARPCATCH_COMMIT"]
    cwd = cwd or Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True,
                             timeout=10)
        if rev.returncode != 0:
            return None
        commit = rev.stdout.strip()
        st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=cwd,
                            capture_output=True, text=True, timeout=10)
        if st.returncode == 0 and st.stdout.strip():
            commit += "-dirty"
        return commit
    except (OSError, subprocess.SubprocessError):
        return None


def _plain(obj):
    """Config dataclasses / tuples / numpy scalars -> JSON-able plain values."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {k: _plain(v) for k, v in dataclasses.asdict(obj).items()}
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if obj is None:
        return None
    if isinstance(obj, float) and not math.isfinite(obj):  # strict JSON; configs.from_dict reads "inf" back
        return "inf" if obj > 0 else ("-inf" if obj < 0 else None)
    for t in (bool, int, float, str):  # numpy float64 is a float subclass: make it plain
        if isinstance(obj, t):
            return t(obj)
    if hasattr(obj, "item") and callable(obj.item):  # numpy / torch scalar
        try:
            return obj.item()
        except (ValueError, RuntimeError):
            pass
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return str(obj)


def command_line(argv=None) -> str:
    """The command that is running, as a shell-quoted string (for the manifest)."""
    argv = sys.argv if argv is None else argv
    prog = Path(argv[0]).name if argv else "python"
    if prog in ("cli.py", "__main__.py") and Path(argv[0]).parent.name == "warpcatch":
        prog = "warpcatch"  # `python -m warpcatch.cli` (the stages of `warpcatch train all`)
    return " ".join([prog] + [shlex.quote(a) for a in argv[1:]])


# the libraries a checkpoint's numbers depend on (the physics above all: mujoco-warp 4.2 changed its
# Data fields, and any release may change contacts)
MANIFEST_LIBRARIES = ("mujoco", "mujoco-warp", "warp-lang", "numpy", "stable-baselines3")


def library_versions(names=MANIFEST_LIBRARIES) -> dict:
    """Installed version of each distribution in ``names`` (None where it is not installed)."""
    from importlib import metadata

    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def make_manifest(*, command: str | None = None, config=None, seed=None, steps=None,
                  wall_time_s=None, evaluation=None, commit: str | None = None, **extra) -> dict:
    """A manifest dict with the fields docs/architecture.md lists, plus anything in ``extra``.

    ``commit``: the source commit the run started from (take :func:`git_commit` when the run
    starts: edits made while it runs do not change the code it runs); None reads it now.
    """
    import torch

    m = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "command": command if command is not None else command_line(),
        "config": _plain(config),
        "seed": _plain(seed),
        "commit": commit if commit is not None else git_commit(),
        "steps": _plain(steps),
        "wall_time_s": _plain(wall_time_s),
        "evaluation": _plain(evaluation),
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "libraries": library_versions(),
    }
    m.update({k: _plain(v) for k, v in extra.items()})
    return m


def save_checkpoint(path, state_dict, manifest: dict, extra: dict | None = None) -> Path:
    """Write ``path`` (.pt) and its manifest (.json) atomically; return the .pt path.

    Each file is written atomically, the .pt first: the .pt holds the manifest too and is the
    checkpoint; a process killed between the two leaves the .json one save behind (or absent).

    ``state_dict`` is a module (its ``state_dict()`` is taken) or a mapping of tensors.
    ``extra`` holds small plain values the loader needs (e.g. network sizes); it is saved
    with ``weights_only``-safe types only (tensors, numbers, strings, lists, dicts).
    """
    import torch

    path = Path(path)
    if hasattr(state_dict, "state_dict"):
        state_dict = state_dict.state_dict()
    state = {k: v.detach().cpu() if hasattr(v, "detach") else v for k, v in state_dict.items()}
    payload = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "state_dict": state,
        "extra": _plain(extra or {}),
        "manifest": _plain(manifest),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
    write_json_atomic(manifest_path(path), _plain(manifest))
    return path


def _load_fault(p: Path, e: Exception) -> str:
    """What went wrong reading ``p``, in our words (torch's messages speak of its internals:
    weights_only, hasRecord, miniz)."""
    import zipfile

    if not zipfile.is_zipfile(p):
        with open(p, "rb") as f:
            head = f.read(4)
        if head.startswith(b"PK"):
            return "a damaged zip archive (truncated or corrupt; torch checkpoints are zip archives)"
        return "not a torch checkpoint (torch writes zip archives; this file is another format)"
    try:
        names = zipfile.ZipFile(p).namelist()
    except zipfile.BadZipFile:
        return "a damaged zip archive (truncated or corrupt)"
    if not any(n.endswith("/data.pkl") for n in names) or not any(n.endswith("/version") for n in names):
        return "a zip archive, but not one torch wrote (no data.pkl and version records)"
    if type(e).__name__ == "UnpicklingError":
        return "it holds objects other than tensors and plain data (not a warpcatch checkpoint)"
    return f"torch could not read it ({type(e).__name__}; truncated or written by another torch version?)"


def load_checkpoint(path, default_name: str = "model.pt", map_location="cpu") -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint`; WarpcatchError on any fault."""
    import torch

    p = resolve_path(path, default_name)
    if not p.is_file():
        raise fail(p, "no such checkpoint file")
    if p.stat().st_size == 0:
        raise fail(p, "checkpoint file is empty (0 bytes)")
    try:
        payload = torch.load(p, map_location=map_location, weights_only=True)
    except Exception as e:  # torch raises many types for truncated / foreign files, with its internals
        raise fail(p, f"not a readable checkpoint: {_load_fault(p, e)}") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise fail(p, "not a warpcatch checkpoint (no 'format' tag)")
    if payload.get("version") != CHECKPOINT_VERSION:
        raise fail(p, f"checkpoint version {payload.get('version')!r}, this build reads {CHECKPOINT_VERSION}")
    sd = payload.get("state_dict")
    if not isinstance(sd, dict):
        raise fail(p, "checkpoint has no state_dict")
    manifest = payload.get("manifest") or {}
    mp = manifest_path(p)
    if mp.is_file():
        try:
            manifest = json.loads(mp.read_text())
        except (OSError, ValueError) as e:
            raise fail(mp, f"manifest is not valid JSON ({e})") from None
    return Checkpoint(path=p, state_dict=sd, extra=payload.get("extra") or {}, manifest=manifest)


def load_state_into(module, state_dict: Mapping, path=None) -> None:
    """Load ``state_dict`` into ``module`` strictly; a clear error if it does not fit."""
    own = module.state_dict()
    missing = [k for k in own if k not in state_dict]
    unexpected = [k for k in state_dict if k not in own]
    shapes = [
        f"'{k}' is {tuple(state_dict[k].shape)}, the network has {tuple(own[k].shape)}"
        for k in own
        if k in state_dict and hasattr(state_dict[k], "shape") and tuple(state_dict[k].shape) != tuple(own[k].shape)
    ]
    faults = []
    if shapes:
        faults.append("tensor " + "; ".join(shapes[:4]) + (" ..." if len(shapes) > 4 else ""))
    if missing:
        faults.append("missing " + ", ".join(missing[:4]) + (" ..." if len(missing) > 4 else ""))
    if unexpected:
        faults.append("unexpected " + ", ".join(unexpected[:4]) + (" ..." if len(unexpected) > 4 else ""))
    if faults:
        raise fail(path, "checkpoint does not fit the network: " + "; ".join(faults))
    try:
        module.load_state_dict(state_dict, strict=True)
    except (RuntimeError, TypeError) as e:
        raise fail(path, f"checkpoint does not fit the network: {str(e).splitlines()[0]}") from None


def update_manifest(pt_path, **fields) -> dict:
    """Merge ``fields`` into the checkpoint's JSON manifest (atomically) and return it."""
    mp = manifest_path(pt_path)
    try:
        m = json.loads(mp.read_text()) if mp.is_file() else {}
    except (OSError, ValueError) as e:
        raise fail(mp, f"manifest is not valid JSON ({e})") from None
    m.update({k: _plain(v) for k, v in fields.items()})
    write_json_atomic(mp, m)
    return m


__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_VERSION",
    "Checkpoint",
    "WarpcatchError",
    "command_line",
    "git_commit",
    "load_checkpoint",
    "load_state_into",
    "make_manifest",
    "manifest_path",
    "resolve_path",
    "save_checkpoint",
    "update_manifest",
]
