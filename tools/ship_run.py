#!/usr/bin/env python
"""Ship a finished ``warpcatch train all`` run as the checkpoints: ``checkpoints/`` (or ``checkpoints/NAME/``).

Usage::

    .venv/bin/python tools/ship_run.py runs/all            # replace the shipped modules with the run's
    .venv/bin/python tools/ship_run.py runs/all --dry-run  # say what would be copied

The one way shipped weights change (docs/pipeline.md, "Shipping a run"). It refuses a run
whose eight stages are not all done. Each module's files are copied from its stage's ``out/``
folder; the resume state (``last.pt``, ``last.json``, ``tb/``) stays behind:

* reach, quality, grasp, gate -> ``<dest>/<module>``;
* predictor -> ``<dest>/predictor_stream`` (the system's stream predictor).

Each copied manifest (``model.json``, ``predictor.json``) gets a ``train_all`` entry naming the
run, its command, commit, code hash and start, and the stage with its inputs' hash and wall time
(a stage the run reused, ``train all --reuse``, names the run that trained it, and ``reused_by``).
The gate's manifest also gets ``evaluation_table1``, the run's Table I stage (its command and
per-row means), which ``train all`` reports compare against.

``<dest>`` is ``checkpoints/`` for the default robot, ``checkpoints/<robot>/`` for the run's
``--robot``. Each module folder is swapped whole: a folder is either the old module or the new.
The window predictor (``checkpoints/predictor``) is not a stage of the system and is left alone.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from warpcatch.pipeline import RUN_FILE, STAGE_FILE, STAGE_NAMES  # noqa: E402

MODULES = {"predictor": ("predictor_stream", "predictor.json"), "reach": ("reach", "model.json"),
           "quality": ("quality", "model.json"), "grasp": ("grasp", "model.json"), "gate": ("gate", "model.json")}
LEAVE = {"last.pt", "last.json", "tb"}


def _read(p: Path) -> dict:
    return json.loads(p.read_text())


def plan(run: Path, checkpoints: Path | None = None) -> tuple[Path, dict, list]:
    """(destination, the run's record, [(stage, source folder, module folder name, manifest)])."""
    from warpcatch.assets.robots import DEFAULT_ROBOT, robot_key

    doc = _read(run / RUN_FILE) if (run / RUN_FILE).is_file() else None
    if not doc or doc.get("format") != "warpcatch-train-all":
        raise SystemExit(f"ship_run: {run} is not a train all run (no {RUN_FILE})")
    missing = [s for s in STAGE_NAMES if not (run / s / STAGE_FILE).is_file()]
    if missing:
        raise SystemExit(f"ship_run: {run}: stage(s) not done: {', '.join(missing)}")
    name = robot_key(doc.get("robot"))
    base = checkpoints or ROOT / "checkpoints"
    dest = base if name == DEFAULT_ROBOT else base / name
    items = [(stage, run / stage / "out", folder, manifest) for stage, (folder, manifest) in MODULES.items()]
    return dest, doc, items


def ship(run: Path, dry_run: bool = False, checkpoints: Path | None = None) -> list[str]:
    """Copy the run's modules into ``checkpoints`` (default the repository's; module docstring)."""
    run = run.resolve()
    dest, doc, items = plan(run, checkpoints)
    t1 = _read(run / "table1" / "out" / "table1.json")
    t1_stage = _read(run / "table1" / STAGE_FILE)
    done = []
    for stage, src, folder, manifest in items:
        sdoc = _read(run / stage / STAGE_FILE)
        files = [p for p in sorted(src.iterdir()) if p.name not in LEAVE]
        done.append(f"{stage}: {len(files)} file(s) -> {dest / folder}")
        if dry_run:
            continue
        new, old = dest / f"{folder}.new", dest / f"{folder}.old"
        shutil.rmtree(new, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
        new.mkdir(parents=True)
        for p in files:
            (shutil.copytree if p.is_dir() else shutil.copy2)(p, new / p.name)
        m = _read(new / manifest)
        m["train_all"] = {"run": run.name, "command": doc.get("command"), "commit": doc.get("commit"),
                          "code": doc.get("code"), "started": doc.get("started"), "resumes": doc.get("resumes", []),
                          "budget": doc.get("budget"), "recipe": doc.get("recipe"), "robot": doc.get("robot"),
                          "stage": stage, "stage_inputs_hash": sdoc.get("inputs_hash"),
                          "stage_wall_time_s": sdoc.get("wall_time_s"), "stage_commands": sdoc.get("commands")}
        origin = sdoc.get("reused_from")
        if origin:  # trained by the run it was reused from (train all --reuse): that run is its lineage
            m["train_all"].update({"run": Path(origin["run"]).name, "command": origin.get("command"),
                                   "commit": origin.get("commit"), "code": origin.get("code"),
                                   "started": origin.get("started"), "recipe": origin.get("recipe"), "resumes": [],
                                   "reused_by": run.name})
        if stage == "gate":
            m["evaluation_table1"] = {
                "command": " ".join(["warpcatch", *t1_stage["commands"][0]]) if t1_stage.get("commands") else None,
                "date": (t1_stage.get("finished") or "")[:10], "wall_time_s": t1_stage.get("wall_time_s"),
                "trials": t1.get("trials"), "seed": t1.get("seed"),
                "mean_success_percent": {sc: row.get("avg") for sc, row in (t1.get("table") or {}).items()}}
        (new / manifest).write_text(json.dumps(m, indent=2, sort_keys=True) + "\n")
        if (dest / folder).exists():
            (dest / folder).rename(old)
        new.rename(dest / folder)
        shutil.rmtree(old, ignore_errors=True)
    return done


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="the train all run folder")
    ap.add_argument("--dry-run", action="store_true", help="say what would be copied, copy nothing")
    args = ap.parse_args(argv)
    for line in ship(args.run, args.dry_run):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
