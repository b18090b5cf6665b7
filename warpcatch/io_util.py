"""Files out and in: outputs checked before work starts, written atomically, removed on failure.

* :func:`prepare_dir` / :func:`prepare_file` check an output path *before* a command does its
  work (an existing file where a folder is meant, a folder that cannot be created or
  written) and create the folder. Inside :func:`command_outputs` (the CLI wraps every
  command in it) whatever they created is removed again if the command fails, unless the
  command has called :func:`keep_outputs` (e.g. a training run once it has trained).
* :func:`atomic_path` writes a file beside its destination and renames it on success, so
  nothing half-written is ever left; temporary files of killed runs are swept by the next.
* :func:`load_toml` / :func:`read_input_bytes`: a user's input file, or a one-line error.
* Locks (``flock`` on the folder itself, no lock file): an output folder a command prepared is
  its own until it ends (a second command into it is one line); :func:`folder_lock` serialises
  read-modify-writes of shared files (a user catalog).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from warpcatch.errors import WarpcatchError, fail


# --- output paths: checked first, removed again when the command fails ------------------------
class _Outputs:
    """What one command created: new folders and files, and new entries in existing folders;
    and the output folders it holds locked (:func:`prepare_dir`), released when it ends."""

    def __init__(self):
        self.created: list[Path] = []  # removed (newest first) on rollback
        self.kept = False
        self.locks: dict[Path, int] = {}  # folder -> the open fd holding its flock

    def add(self, path: Path) -> None:
        if path not in self.created:
            self.created.append(path)

    def rollback(self) -> None:
        if self.kept:
            return
        for p in reversed(self.created):
            with contextlib.suppress(OSError):
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p)
                elif p.exists() or p.is_symlink():
                    p.unlink()


_STACK: list[_Outputs] = []


@contextlib.contextmanager
def command_outputs():
    """Scope of one command: outputs prepared inside it go again if it raises before :func:`keep_outputs`."""
    tx = _Outputs()
    _STACK.append(tx)
    try:
        yield tx
    except BaseException:
        tx.rollback()
        raise
    finally:
        _STACK.pop()
        for fd in tx.locks.values():
            os.close(fd)  # the folders are free for the next command


# --- locks: one mechanism for shared files and output folders ---------------------------------
def _busy(folder, what: str):
    return fail(folder, f"another warpcatch command is writing into this {what}; wait for it or choose another")


def _flock_folder(folder: Path, blocking: bool) -> int | None:
    """An exclusive ``flock`` on the folder itself (its open fd; no lock file is left behind);
    the fd, or None when another process holds it and ``blocking`` is False."""
    import fcntl

    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
    except BlockingIOError:
        os.close(fd)
        return None
    except BaseException:
        os.close(fd)
        raise
    return fd


@contextlib.contextmanager
def folder_lock(folder, what: str = "folder", blocking: bool = True, busy: str | None = None):
    """Hold an exclusive lock on ``folder`` (or, while it does not exist yet, its nearest
    existing parent) for the block: around every read-modify-write of a shared file in it (a user
    catalog: concurrent imports wait for each other), or (``blocking=False``) to refuse a second
    writer in one line (``busy``, if given, is that line)."""
    folder = _first_existing(Path(folder).absolute())
    if _held(folder):  # this command holds it already (prepare_dir)
        yield
        return
    fd = _flock_folder(folder, blocking)
    if fd is None:
        raise WarpcatchError(busy) if busy else _busy(folder, what)
    try:
        yield
    finally:
        os.close(fd)


def _held(folder: Path) -> bool:
    key = Path(folder).absolute().resolve()
    return any(key in tx.locks for tx in _STACK)


def _lock_output(p: Path, what: str) -> None:
    """Inside a command: hold ``p`` for the command's life; a second command into it is one line."""
    if not _STACK:
        return
    key = p.absolute().resolve()
    if _held(key):
        return
    fd = _flock_folder(key, blocking=False)
    if fd is None:
        raise _busy(p, what)
    _STACK[-1].locks[key] = fd


def keep_outputs() -> None:
    """The command's outputs are worth keeping from now on, even if it fails later."""
    if _STACK:
        _STACK[-1].kept = True


def _track(path: Path) -> None:
    if _STACK:
        _STACK[-1].add(path)


def _first_existing(p: Path) -> Path:
    q = p
    while not q.exists() and q != q.parent:
        q = q.parent
    return q


def refuse_shipped(path, what: str) -> None:
    """Shipped files are read-only to commands: an output inside ``checkpoints/`` is one line.
    (Shipping a checkpoint is a copy made on purpose, with its manifest: docs/pipeline.md.)"""
    from warpcatch.paths import CHECKPOINTS

    p = Path(path).absolute().resolve()
    ship = CHECKPOINTS.resolve()
    if p == ship or ship in p.parents:
        raise fail(path, f"{what} inside the shipped checkpoints/ (read-only to commands; write elsewhere, "
                         "e.g. runs/, and copy on purpose)")


def prepare_dir(path, what: str = "output folder", lock: bool = True) -> Path:
    """Make sure ``path`` is a folder this command can write into, creating it (and its parents).
    Never one inside the shipped ``checkpoints/`` (:func:`refuse_shipped`).

    A one-line error names the path when it is a file, lies under a file, or cannot be
    created or written. Folders it creates (and files written into them through
    :func:`atomic_path`) are removed again if the command fails (see :func:`command_outputs`).
    """
    p = Path(path)
    refuse_shipped(p, what)
    if p.exists() and not p.is_dir():
        raise fail(p, f"{what} exists and is not a folder")
    anchor = _first_existing(p.absolute())
    if not anchor.is_dir():
        raise fail(p, f"cannot create the {what}: {anchor} is not a folder")
    if not os.access(anchor, os.W_OK | os.X_OK):
        raise fail(p, f"cannot write the {what}: {anchor} is not writable")
    if not p.exists():
        top = p.absolute()
        while not top.parent.exists():
            top = top.parent
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise fail(p, f"cannot create the {what} ({e.strerror or e})") from None
        _track(top)
    if lock:
        _lock_output(p, what)
    return p


def prepare_file(path, what: str = "output file") -> Path:
    """Make sure ``path`` can be written as a file (its folder is prepared); see :func:`prepare_dir`."""
    p = Path(path)
    if p.is_dir():
        raise fail(p, f"{what} is a folder")
    prepare_dir(p.parent if str(p.parent) else Path("."), f"folder of the {what}", lock=False)
    if p.exists() and not os.access(p, os.W_OK):
        raise fail(p, f"cannot overwrite the {what}: not writable")
    if not p.exists():
        _track(p.absolute())
    return p


def check_folder_out(out, marker: str, kind: str) -> Path:
    """Before the work: ``out`` can become a ``kind`` folder (one holding ``marker``): it is not a
    file nor another kind of non-empty folder, and its parent can be written."""
    out = Path(out)
    refuse_shipped(out, f"the {kind}")
    if out.exists() and not out.is_dir():
        raise fail(out, "exists and is not a folder")
    if out.is_dir() and not (out / marker).is_file() and any(out.iterdir()):
        raise fail(out, f"exists and is not a {kind}; refusing to replace it")
    prepare_dir(out.parent if str(out.parent) else Path("."), f"folder of the {kind}", lock=False)
    return out


def replace_folder_atomic(out, build, marker: str, kind: str) -> Path:
    """Write a folder atomically: ``build(tmp)`` fills a temporary folder beside ``out``, which
    is then renamed onto ``out`` (an older ``kind`` folder there is replaced; a crash leaves the
    old one, never half a new one)."""
    out = Path(out)
    check_folder_out(out, marker, kind)
    out.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale_temporaries(out.parent, out.name)  # folders of killed runs
    tmp = Path(tempfile.mkdtemp(prefix=temp_prefix(out), suffix=".tmp", dir=out.parent))
    old = None
    try:
        build(tmp)
        if out.exists():
            old = out.with_name(f".{out.name}.old.{os.getpid()}")
            os.replace(out, old)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and not out.exists():
            os.replace(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return out


# --- atomic writes --------------------------------------------------------------------------
def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def sweep_stale_temporaries(folder, name: str) -> None:
    """Remove ``.NAME.PID.*.tmp`` files/folders in ``folder`` left by killed processes."""
    folder = Path(folder)
    if not folder.is_dir():
        return
    for q in folder.glob(f".{name}.*.tmp"):
        parts = q.name[len(name) + 2:].split(".")
        if parts and parts[0].isdigit() and not _pid_alive(int(parts[0])):
            with contextlib.suppress(OSError):
                shutil.rmtree(q) if q.is_dir() else q.unlink()


def temp_prefix(path: Path) -> str:
    """The prefix of this process's temporary files for ``path`` (swept when the process is gone)."""
    return f".{path.name}.{os.getpid()}."


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path next to ``path``; rename it onto ``path`` only on success.

    On any exception the temporary file is removed and ``path`` is left untouched.
    """
    path = Path(path)
    prepare_dir(path.parent if str(path.parent) else Path("."), "output folder", lock=False)
    sweep_stale_temporaries(path.parent, path.name)
    if not path.exists():
        _track(path.absolute())
    fd, tmp = tempfile.mkstemp(prefix=temp_prefix(path), suffix=".tmp", dir=path.parent)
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


@contextlib.contextmanager
def json_stdout():
    """For a ``--json`` command: stdout carries the one JSON document and nothing else.

    Native code writes its messages to file descriptor 1 (MuJoCo Warp's kernels print buffer
    overflow warnings with ``printf``), which would land in front of the document. Inside this
    block descriptor 1 is the process's stderr (so are the shard processes started inside it,
    which inherit it), and ``sys.stdout`` writes to the original stdout. Only where
    ``sys.stdout`` is descriptor 1 itself; under a test's captured stdout nothing changes."""
    import sys

    try:
        plain = sys.stdout.fileno() == 1
    except (AttributeError, OSError, ValueError):
        plain = False
    if not plain:
        yield
        return
    import ctypes

    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    libc.fflush(None)
    saved = os.dup(1)
    old = sys.stdout
    sys.stdout = os.fdopen(saved, "w", buffering=1, encoding=old.encoding, errors=old.errors, closefd=False)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        libc.fflush(None)  # native text still buffered goes to stderr, where it was written
        os.dup2(saved, 1)
        sys.stdout = old
        os.close(saved)


def json_text(obj, indent: int | None = 2) -> str:
    """Strict JSON: no NaN/Infinity tokens (infinity becomes the string "inf" as in configs, NaN null)."""
    return json.dumps(_finite(obj), indent=indent, sort_keys=indent is not None, default=str, allow_nan=False)


def _finite(obj):
    import math

    if isinstance(obj, float):
        if math.isfinite(obj):
            return obj
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    try:
        import numpy as np

        if isinstance(obj, np.generic):
            return _finite(obj.item())
        if isinstance(obj, np.ndarray):
            return _finite(obj.tolist())
    except ImportError:  # pragma: no cover
        pass
    return obj


def write_text_atomic(path, text: str) -> None:
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)


def write_bytes_atomic(path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data)


def sha256_file(path) -> str:
    """The SHA-256 of a file's content (hex), read in 1 MiB chunks."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_json_atomic(path, obj) -> None:
    write_text_atomic(path, json_text(obj) + "\n")


def load_toml(path) -> dict:
    """Read a TOML file; a missing/unreadable file or bad TOML is a one-line WarpcatchError."""
    import tomllib

    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise fail(path, f"cannot read ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise fail(path, f"invalid TOML ({e})") from None


def read_input_bytes(path, what: str) -> bytes:
    """The bytes of a user's input file; a missing/unreadable one is a one-line error naming it."""
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise fail(path, f"{what} file not found") from None
    except OSError as e:
        raise fail(path, f"cannot read {what}: {e.strerror or e}") from None
