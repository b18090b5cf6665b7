"""Concurrent commands on shared files and folders (docs/architecture.md, "Bad input"): one
mechanism, ``flock`` on the folder (:mod:`warpcatch.io_util`).

* Four ``warpcatch objects import`` into one ``--catalog`` at once: every entry lands, each
  command says "added", and the catalog parses.
* A second command into an output folder another command is writing: one line, exit code 2,
  and the first one finishes untouched.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _default_sigint() -> None:  # in the child, before exec
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _cli(*args, cwd):
    # the command starts with SIGINT's default disposition, as one typed at a terminal does,
    # whatever this process inherited: a job that a non-interactive shell starts in the
    # background ignores SIGINT, its children inherit that, and a Ctrl-C would then never land
    return subprocess.Popen([sys.executable, "-m", "warpcatch.cli", *args], cwd=cwd, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)


def test_concurrent_imports_into_one_catalog_lose_nothing(tmp_path):
    import tomllib

    import trimesh

    for i in range(4):
        trimesh.creation.box(extents=(0.05 + 0.01 * i, 0.06, 0.07)).export(tmp_path / f"box{i}.obj")
    procs = [_cli("objects", "import", f"box{i}.obj", "--catalog", "cat.toml", cwd=tmp_path) for i in range(4)]
    outs = [p.communicate(timeout=600) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err
        assert "added" in out, out
    doc = tomllib.loads((tmp_path / "cat.toml").read_text())
    names = sorted(o["name"] for o in doc["object"])
    assert names == [f"box{i}" for i in range(4)], names


def test_a_second_command_into_a_folder_being_written_is_refused(tmp_path):
    tiny = ["--num-envs", "4", "--shards", "1", "--n-steps", "16", "--batch-size", "64", "--epochs", "1",
            "--eval-episodes", "0", "--no-progress"]
    first = _cli("train", "reach", "--steps", "4096", "--out", "r", *tiny, cwd=tmp_path)
    deadline = time.time() + 300
    while not (tmp_path / "r" / "config.json").exists():  # it has prepared its folder and started
        assert first.poll() is None, first.communicate()
        assert time.time() < deadline
        time.sleep(0.05)
    second = _cli("train", "reach", "--steps", "4096", "--out", "r", *tiny, cwd=tmp_path)
    out, err = second.communicate(timeout=300)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert second.returncode == 2 and len(lines) == 1, err
    assert "another warpcatch command is writing into this training output folder" in lines[0], lines[0]
    out, err = first.communicate(timeout=900)
    assert first.returncode == 0, err
    assert (tmp_path / "r" / "model.pt").is_file()


def test_an_interrupted_table_keeps_its_cells_and_resumes_to_the_same_table(tmp_path):
    import json
    import signal

    args = ["eval", "table1", "--trials", "1", "--objects", "ball", "--shards", "1", "--num-envs", "1",
            "--json"]
    first = _cli(*args, "--out", "t", cwd=tmp_path)
    cells = tmp_path / "t" / "cells"
    deadline = time.time() + 600
    while len(list(cells.glob("*.json")) if cells.is_dir() else []) < 2:
        assert first.poll() is None, first.communicate()
        assert time.time() < deadline
        time.sleep(0.05)
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=300)
    assert first.returncode == 130
    kept = sorted(p.name for p in cells.glob("*.json"))
    assert 2 <= len(kept) < 6 and not (tmp_path / "t" / "table1.json").exists()
    again = _cli(*args, "--out", "t", cwd=tmp_path)
    _, err = again.communicate(timeout=300)
    assert again.returncode == 2 and "finished cell(s) of an earlier table; --resume continues it" in err, err
    resumed = _cli(*args, "--out", "t", "--resume", cwd=tmp_path)
    out, err = resumed.communicate(timeout=900)
    assert resumed.returncode == 0, err
    doc = json.loads(out)
    assert doc["resumed_cells"] == len(kept) and len(doc["cells"]) == 6
    fresh = _cli(*args, "--out", "f", cwd=tmp_path)
    out, err = fresh.communicate(timeout=900)
    assert fresh.returncode == 0, err
    ref = json.loads(out)
    assert doc["table"] == ref["table"]  # the resumed table is the uninterrupted one, cell for cell
