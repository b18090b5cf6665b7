"""Atomic file output: nothing half-written is ever left behind."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path next to ``path``; rename it onto ``path`` only on success.

    On any exception the temporary file is removed and ``path`` is left untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        yield Path(tmp)
        if os.path.exists(tmp):
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text_atomic(path, text: str) -> None:
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)


def write_json_atomic(path, obj) -> None:
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n")


def load_toml(path) -> dict:
    """Read a TOML file; a missing/unreadable file or bad TOML is a one-line WarpcatchError."""
    import tomllib

    from warpcatch.errors import fail

    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise fail(path, f"cannot read ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise fail(path, f"invalid TOML ({e})") from None


def read_input_bytes(path, what: str) -> bytes:
    """The bytes of a user's input file; a missing/unreadable one is a one-line error naming it."""
    from warpcatch.errors import fail

    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise fail(path, f"{what} file not found") from None
    except OSError as e:
        raise fail(path, f"cannot read {what}: {e.strerror or e}") from None
