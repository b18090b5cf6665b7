"""``warpcatch train all``: the whole catching system rebuilt from nothing, stage by stage.

The stages, in dependency order (paper III: predictor and reaching first, then the quality
network from reaching rollouts, then grasping, then gating), each one folder of the run::

    DIR/flights        warpcatch data flights            10,000 flights of the training objects
    DIR/predictor      warpcatch train predictor         the system's (stream) LSTM predictor
    DIR/reach          warpcatch train reach             PPO, the reaching policy
    DIR/quality_data   warpcatch data quality (x2)       N x M x K reaching rollouts + the evaluation set
    DIR/quality        warpcatch train quality           the catching pose quality network
    DIR/grasp          warpcatch train grasp             PPO, the predictor, quality and reach frozen in the loop
    DIR/gate           warpcatch train gate              PPO, all four frozen in the loop
    DIR/table1         warpcatch eval table1             6 scenarios x 18 objects
    DIR/report.md, report.json                           the run beside the shipped system

Every stage is one or more ordinary ``warpcatch`` commands (run as child processes, so each is
exactly what a person could type; ``DIR/NAME/stage.json`` records the command lines), writing
into ``DIR/NAME/out``, their output in ``DIR/NAME/log.txt``.

**Like a build system** (Make, DVC): a stage's inputs are its command lines (with the run's
folder written as ``{run}``: a moved run keeps its hashes), the code (every file of the
``warpcatch`` package, the robot and the object catalog: conservative, any edit reruns), the
installed physics and learning libraries' versions, and the content hashes of the upstream
stages' outputs. ``stage.json`` is written last, atomically, with the hash of those inputs and of
the stage's outputs; a stage whose ``stage.json`` matches (inputs and output files) is skipped.

**Resume.** Each stage writes ``DIR/NAME/inputs.json`` before it starts. A killed run leaves a
stage with ``inputs.json`` and no ``stage.json``; ``--resume`` reruns that stage where the
commands allow it: the PPO stages continue from their last checkpoint (``OUT/last.pt``, every
``--checkpoint-every`` steps), losing at most one checkpoint interval; the other stages start
again (each is minutes; they have no checkpoints of their own). Without ``--resume`` a folder
holding an unfinished stage is refused, so a run is never continued by accident, nor its
unfinished stage's checkpoint thrown away when its inputs (the code, usually) changed since it
started; a finished stage whose inputs changed is trained again. A resume continues the run
under the code it started with (its snapshot ``DIR/code``: the package, robots, objects and
checkpoints copied when the run started, which the stages import through ``PYTHONPATH``), even
when the repository changed meanwhile: ``train all --resume`` itself reruns as a child process
from the snapshot, so the stages' commands and budgets are the run's too. A run longer than a working session resumes in
the next one, one lineage.

**Reuse** (``--reuse RUN --stages ...``): a run that changes only its later stages (a grasp or
gate recipe, the policies' training objects) takes the earlier ones from a finished run
instead of training them again: the stages it does not run are copied from ``RUN`` (after
checking that each is done there, its outputs intact, and that ``RUN`` has this run's budget and
robot, the same recipe for a reused policy and the same training objects for a reused grasp or
gate), each copied ``stage.json`` gets a ``reused_from`` entry naming ``RUN``'s folder, commit,
code hash and command, and ``run.json`` a ``reused`` entry. The run's own stages then take those
outputs as their inputs, like any upstream stage's. The lineage stays one: each module is trained
once from scratch, by the run whose record it carries; nothing is fine-tuned. The copied stages
are not this run's inputs-hash (they ran under ``RUN``'s code): a later ``train all`` into the
folder without ``--stages`` trains them again under its own.

**Budgets** (:data:`BUDGETS`): ``full`` is the paper's sizes (10,000 flights, 4 M steps per
policy, N x M x K = 1000 x 20 x 10, Table I at 100 trials), with the grasp stage at 12 M steps
(ours: the measurement at :data:`BUDGETS`); ``smoke`` is every stage on tiny
sizes (a minute or two), run by the test suite so the whole pipeline stays runnable.

**Recipes** (``--recipe``): ``ours`` trains each PPO module with its recipe in
:mod:`warpcatch.learn.recipes`; ``paper`` with the paper's modules as written (the recipes'
``paper`` variants), so the report can put the two systems side by side.

A run lock (:func:`warpcatch.io_util.folder_lock`: ``flock`` on the run folder itself) keeps a
second ``train all`` out of the same folder.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import datetime
import hashlib
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from warpcatch.errors import WarpcatchError
from warpcatch.io_util import sha256_file
from warpcatch.learn.recipes import VARIANTS as RECIPE_VARIANTS

RUN = "{run}"  # the run's folder in command lines (substituted when a command runs)
STAGE_FILE = "stage.json"
INPUTS_FILE = "inputs.json"
RUN_FILE = "run.json"
PIPELINE_VERSION = 1


# --- budgets --------------------------------------------------------------------------------
# flags per stage; the PPO stages' keys are `warpcatch train NAME` flags. ``expected_s``: the
# stage's measured wall time on the 2-core reference machine (docs/pipeline.md), for the estimate
# of the time left; a run's own finished stages rescale it.
BUDGETS: dict[str, dict[str, dict]] = {
    "full": {
        "flights": {"args": ["--n", "10000"], "expected_s": 160},
        # the system's stream model as shipped (checkpoints/predictor_stream, docs/predictor.md)
        "predictor": {"args": ["--mode", "stream", "--seq-len", "60", "--batch-size", "128", "--hidden", "64",
                               "--fc", "64", "--epochs", "220", "--patience", "30", "--threads", "1"],
                      "expected_s": 570},
        "reach": {"args": [], "expected_s": 1230},
        "quality_data": {"args": [], "eval_args": ["--n", "100"], "expected_s": 1030},
        "quality": {"args": ["--torch-threads", "1"], "expected_s": 35},
        # 12 M steps, three times the recipe's 4 M: one 4 M-step run from scratch scored 0.61 on the
        # training objects against the fine-tune chain's 0.745 (28 M steps in all), its training
        # success still rising (docs/pipeline.md, "Status"); ours, not the paper's
        "grasp": {"args": ["--steps", "12000000"], "expected_s": 6000},
        "gate": {"args": [], "expected_s": 2650},
        "table1": {"args": ["--trials", "100"], "expected_s": 380},
    },
    "smoke": {
        "flights": {"args": ["--n", "16", "--nworld", "8"], "expected_s": 25},
        "predictor": {"args": ["--mode", "stream", "--seq-len", "20", "--batch-size", "8", "--hidden", "8",
                               "--fc", "8", "--epochs", "1", "--patience", "1", "--max-batches-per-epoch", "2",
                               "--threads", "1"], "expected_s": 15},
        "reach": {"args": ["--steps", "384", "--num-envs", "8", "--shards", "1", "--n-steps", "16",
                           "--batch-size", "64", "--epochs", "1", "--checkpoint-every", "128",
                           "--eval-episodes", "2"], "expected_s": 30},
        "quality_data": {"args": ["--n", "2", "--m", "2", "--k", "2", "--nworld", "8", "--shards", "1"],
                         "eval_args": ["--n", "2", "--m", "2", "--k", "2", "--nworld", "8", "--shards", "1"],
                         "expected_s": 40},
        "quality": {"args": ["--epochs", "1", "--batch-size", "4", "--torch-threads", "1"], "expected_s": 10},
        "grasp": {"args": ["--steps", "256", "--num-envs", "8", "--shards", "1", "--n-steps", "16",
                           "--batch-size", "64", "--epochs", "1", "--checkpoint-every", "128",
                           "--eval-episodes", "1"], "expected_s": 60},
        "gate": {"args": ["--steps", "256", "--num-envs", "8", "--shards", "1", "--n-steps", "16",
                          "--batch-size", "64", "--epochs", "1", "--checkpoint-every", "128",
                          "--eval-episodes", "1"], "expected_s": 60},
        "table1": {"args": ["--trials", "1", "--objects", "ball", "--shards", "1", "--num-envs", "1"],
                   "expected_s": 60},
    },
}


# --- stages ---------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Stage:
    """One stage: the ``warpcatch`` command lines it runs, what it needs, what it gives.

    ``outputs`` are files under the stage's ``out`` folder whose content hashes the downstream
    stages take as inputs (and which must still be there for the stage to count as done).
    ``resumable``: a killed stage continues from its own checkpoint (PPO's ``last.pt``)."""

    name: str
    needs: tuple[str, ...]
    commands: Callable[[dict, str], list[list[str]]]  # (budget entry, recipe) -> argv lists
    outputs: tuple[str, ...]
    resumable: bool = False
    what: str = ""


def _out(name: str, *rest: str) -> str:
    return "/".join([RUN, name, "out", *rest])


def _ppo_modules() -> list[str]:
    """``--task`` flags pointing a catching task at the run's own frozen modules."""
    return ["--task", f'reach_checkpoint="{_out("reach", "model.pt")}"',
            "--task", f'quality_checkpoint="{_out("quality", "model.pt")}"',
            "--task", f'predictor_checkpoint="{_out("predictor")}"']


def _ppo(name: str, b: dict, recipe: str, extra=()) -> list[list[str]]:
    return [["train", name, "--recipe", recipe, "--no-progress", "--out", _out(name), *extra, *b["args"]]]


STAGES: tuple[Stage, ...] = (
    Stage("flights", (), lambda b, r: [["data", "flights", "--objects", "train", "--seed", "0", "--quiet",
                                        "--out", _out("flights"), *b["args"]]],
          ("header.json",), what="flights of the training objects"),
    Stage("predictor", ("flights",), lambda b, r: [["train", "predictor", "--data", _out("flights"), "--quiet",
                                                    "--logdir", "/".join([RUN, "predictor", "tb"]),
                                                    "--out", _out("predictor"), *b["args"]]],
          ("predictor.pt",), what="object state predictor (stream LSTM)"),
    Stage("reach", (), lambda b, r: _ppo("reach", b, r), ("model.pt",), resumable=True, what="reaching policy"),
    Stage("quality_data", ("reach",), lambda b, r: [
        ["data", "quality", "--reach", _out("reach", "model.pt"), "--seed", "0", "--quiet",
         "--out", _out("quality_data", "train"), *b["args"]],
        ["data", "quality", "--reach", _out("reach", "model.pt"), "--seed", "900001", "--quiet",
         "--out", _out("quality_data", "eval"), *b["eval_args"]]],
          ("train/header.json", "eval/header.json"), what="quality network data (reaching rollouts, eq. 1)"),
    Stage("quality", ("quality_data",), lambda b, r: [
        ["train", "quality", "--features", "paper", "--quiet", "--data", _out("quality_data", "train"),
         "--eval-data", _out("quality_data", "eval"), "--out", _out("quality"), *b["args"]]],
          ("model.pt",), what="catching pose quality network"),
    Stage("grasp", ("predictor", "reach", "quality"), lambda b, r: _ppo("grasp", b, r, _ppo_modules()),
          ("model.pt",), resumable=True, what="grasping policy"),
    Stage("gate", ("grasp",), lambda b, r: _ppo("gate", b, r, [
        *_ppo_modules(), "--task", f'grasp_checkpoint="{_out("grasp", "model.pt")}"']),
          ("model.pt",), resumable=True, what="gating network"),
    Stage("table1", ("grasp", "gate"), lambda b, r: [
        ["eval", "table1", "--grasp", _out("grasp", "model.pt"), "--gate", _out("gate", "model.pt"),
         "--out", _out("table1"), *b["args"]]],
          ("table1.json",), what="Table I"),
)
STAGE_NAMES = tuple(s.name for s in STAGES)
# the commands that simulate the robot, given the run's --robot (data quality and the policies'
# evaluations take it from the reaching policy they are given)
ROBOT_COMMANDS = {("train", "reach"), ("train", "grasp"), ("train", "gate"), ("eval", "table1")}
# the commands whose episodes throw the run's --train-objects (the predictor's flights, the
# quality data and Table I keep theirs)
OBJECT_COMMANDS = {("train", "grasp"), ("train", "gate")}
# --train-objects: paper keeps the recipes' objects (the paper's four); family trains the
# policies on the catalog's generated family (ours: tools/make_objects.py, family_objects)
TRAIN_OBJECT_SETS = {"paper": None, "family": "family"}


def training_objects(kind: str) -> tuple[str, ...] | None:
    """The catalog objects a ``--train-objects`` set names (None: the recipes' own)."""
    split = TRAIN_OBJECT_SETS[kind]
    if split is None:
        return None
    from warpcatch.assets.objects import load_catalog

    names = tuple(load_catalog(user=False).names(split))
    if not names:
        raise WarpcatchError(f"--train-objects {kind}: the shipped catalog has no '{split}' objects")
    return names


# the commands that take --ray (their results equal the local run's: tests/test_ray.py)
RAY_COMMANDS = {("data", "flights"), ("data", "quality"), ("train", "reach"), ("train", "grasp"),
                ("train", "gate"), ("eval", "table1")}


def stage_takes(name: str, commands) -> bool:
    """Whether a stage runs one of ``commands`` (ROBOT_COMMANDS, OBJECT_COMMANDS) or takes a
    module from a stage that did (``--reuse``: the robot's stages, reach and after it, cannot be
    lent by another robot's run; flights and the predictor are the objects' alone)."""
    stage = next(s for s in STAGES if s.name == name)
    cmds = stage.commands(BUDGETS["smoke"][name], "ours")
    return any(tuple(c[:2]) in commands for c in cmds) or any(stage_takes(d, commands) for d in stage.needs)


# --- hashing --------------------------------------------------------------------------------
def _tree_files(root: Path, patterns=("*",)) -> list[Path]:
    out = []
    for pat in patterns:
        out += [p for p in root.rglob(pat) if p.is_file() and "__pycache__" not in p.parts]
    return sorted(set(out))


# what the stages run: the package's Python files, the robot and the object catalog (hashed:
# conservative, an edit anywhere reruns every stage), and the shipped checkpoints (copied into the
# snapshot for the defaults a command falls back on; the stages name the run's own modules)
CODE_TREES = (("warpcatch", ("*.py",)), ("robots", ("*",)), ("objects", ("*",)))
SNAPSHOT_TREES = (*CODE_TREES, ("checkpoints", ("*",)))


def code_files(root: Path | None = None, trees=CODE_TREES) -> list[tuple[str, Path]]:
    from warpcatch.paths import ROOT

    root = Path(root or ROOT)
    return [(str(p.relative_to(root)), p) for sub, pats in trees for p in _tree_files(root / sub, pats)]


def code_hash(root: Path | None = None) -> str:
    """One hash of the code and assets every stage runs (:data:`CODE_TREES`) under ``root``
    (default: this package's repository)."""
    return _files_hash(code_files(root))


def _files_hash(files) -> str:
    """One hash of ``(relative name, path)`` pairs: each name and its file's content hash, in order."""
    h = hashlib.sha256()
    for rel, p in files:
        h.update(str(rel).encode())
        h.update(sha256_file(p).encode())
    return h.hexdigest()


def robot_files_hash(robot: str) -> str:
    """One hash of the files in a robot's folder (its spec, URDF and meshes)."""
    from warpcatch.assets.robots import resolve_robot

    folder = resolve_robot(robot).folder
    return _files_hash((f.relative_to(folder), f) for f in _tree_files(folder))


def snapshot_code(dest: Path) -> str:
    """Copy the code the stages run into ``dest`` (replacing an older snapshot) and return its hash.

    The stages import warpcatch from there (``PYTHONPATH``), so edits to the repository while a
    long run trains do not change what its later stages run, nor make its manifests lie."""
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    for rel, p in code_files(trees=SNAPSHOT_TREES):
        q = tmp / rel
        q.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(p, q)
    shutil.rmtree(dest, ignore_errors=True)
    os.replace(tmp, dest)
    return code_hash(dest)


def environment() -> dict:
    """The libraries a stage's numbers depend on (a different physics version retrains): the
    manifests' libraries and torch."""
    import platform

    from warpcatch.nets.checkpoint import MANIFEST_LIBRARIES, library_versions

    return {"python": platform.python_version(), **library_versions((*MANIFEST_LIBRARIES, "torch"))}


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def output_hashes(run: Path, stage: Stage) -> dict | None:
    """Content hashes of the stage's declared outputs (None when one is missing)."""
    out = {}
    for rel in stage.outputs:
        p = run / stage.name / "out" / rel
        if not p.is_file():
            return None
        out[rel] = sha256_file(p)
    return out


# --- the run ----------------------------------------------------------------------------------
def _fmt_s(s: float) -> str:
    s = int(round(s))
    h, m = divmod(s, 3600)
    m, sec = divmod(m, 60)
    return f"{h}h{m:02d}m{sec:02d}s" if h else f"{m}m{sec:02d}s"


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


@contextlib.contextmanager
def run_lock(run: Path):
    """An exclusive lock on the run folder (:func:`warpcatch.io_util.folder_lock`, the one
    mechanism); a second run into it is one clear line."""
    from warpcatch.io_util import folder_lock

    run.mkdir(parents=True, exist_ok=True)
    with folder_lock(run, blocking=False, busy=f"{run}: another `warpcatch train all` is running into this folder"):
        yield


def _parent_death_signal() -> None:  # pragma: no cover - runs in the child before exec
    """The child process ends when its parent does (SIGKILL included: Linux's parent-death signal)."""
    with contextlib.suppress(OSError):
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """A stage's process ends when ``train all`` does, in its own process group (a Ctrl-C is
    forwarded once, by train all)."""
    _parent_death_signal()
    os.setpgrp()


def imported_package(env: dict) -> Path:
    """The folder of the ``warpcatch`` package a stage's process imports under ``env`` (found,
    not executed)."""
    out = subprocess.run([sys.executable, "-P", "-c", "import importlib.util as u; "
                          "print(u.find_spec('warpcatch').origin)"], env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise WarpcatchError(f"train all: the stages cannot import warpcatch: {out.stderr.strip()[-300:]}")
    return Path(out.stdout.strip()).resolve().parent


def run_stage_command(argv: list[str], log, env: dict) -> int:
    """One ``warpcatch`` command as a child process, its output appended to ``log``."""
    # -P: the working folder is not put first on sys.path, so PYTHONPATH's snapshot is what runs
    # even when train all is started from the repository's root
    proc = subprocess.Popen([sys.executable, "-P", "-m", "warpcatch.cli", *argv], stdout=log, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, env=env, preexec_fn=_die_with_parent)
    try:
        return proc.wait()
    except BaseException:  # Ctrl-C / SIGTERM: the stage stops as an interrupted command would (PPO saves last.pt)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        raise


class Pipeline:
    """The stages of one run folder, for one budget and recipe (module docstring)."""

    def __init__(self, run, budget: str = "full", recipe: str = "ours", only=None, echo=print,
                 ray: str | None = None, robot: str | None = None, train_objects: str = "paper", reuse=None):
        if budget not in BUDGETS:
            raise WarpcatchError(f"--budget {budget!r}: expected one of {', '.join(BUDGETS)}")
        if recipe not in RECIPE_VARIANTS:
            raise WarpcatchError(f"--recipe {recipe!r}: expected one of {', '.join(RECIPE_VARIANTS)}")
        self.run = Path(run).absolute()
        if any(c in str(self.run) for c in '"\\\n'):  # the path goes into TOML strings of --task flags
            raise WarpcatchError(f"--out {run}: the run folder's path may not hold quotes, backslashes or newlines")
        self.budget, self.recipe = budget, recipe
        if train_objects not in TRAIN_OBJECT_SETS:
            raise WarpcatchError(f"--train-objects {train_objects!r}: expected one of {', '.join(TRAIN_OBJECT_SETS)}")
        self.train_objects = train_objects
        # the robot (None: the default; a --robot value): an input of the stages that simulate it
        self.robot = robot or None
        if self.robot:
            from warpcatch.assets.robots import resolve_robot

            resolve_robot(self.robot)  # one line, before anything starts
        self.ray = ray  # where the stages that can run on Ray run; not an input (the same results)
        self.echo = echo
        self.stages = [s for s in STAGES if only is None or s.name in only]
        self.reuse = None if reuse is None else Path(reuse).absolute()
        self.reused = self._check_reuse() if self.reuse is not None else []
        self._code = None
        self.code_root: Path | None = None  # the snapshot the stages run (execute), else the repository

    # --reuse: the earlier stages from a finished run (module docstring)
    def _check_reuse(self) -> list[str]:
        """The stages to copy from ``self.reuse``, checked (one-line errors); none is copied yet."""
        from warpcatch.learn.recipes import get_recipe

        src, selected = self.reuse, {s.name for s in self.stages}
        if len(selected) == len(STAGES):
            raise WarpcatchError("--reuse: name the stages this run trains with --stages (the others are reused)")
        doc = _read_json(src / RUN_FILE)
        if not isinstance(doc, dict) or doc.get("format") != "warpcatch-train-all":
            raise WarpcatchError(f"--reuse {src}: not a train all run (no {RUN_FILE})")
        if src == self.run:
            raise WarpcatchError(f"--reuse {src}: the run folder itself")
        if doc.get("budget") != self.budget:
            raise WarpcatchError(f"--reuse {src}: its budget is {doc.get('budget')!r}, this run's {self.budget!r}")
        by = {s.name: s for s in STAGES}
        needed, todo = set(), [d for s in self.stages for d in s.needs]
        while todo:  # every stage upstream of the selected ones that this run does not run
            name = todo.pop()
            if name not in selected and name not in needed:
                needed.add(name)
                todo += list(by[name].needs)
        reused = [s.name for s in STAGES if s.name in needed]
        if not reused:
            raise WarpcatchError(f"--reuse {src}: the stages {', '.join(s.name for s in self.stages)} need none "
                                 "of its stages")
        from warpcatch.assets.robots import robot_key

        theirs, mine = robot_key(doc.get("robot")), robot_key(self.robot)
        for name in reused:
            if theirs != mine and stage_takes(name, ROBOT_COMMANDS):
                raise WarpcatchError(f"--reuse {src}: its robot is {theirs}, this run's {mine}, and stage {name} "
                                     "simulates the robot")
            sdoc = _read_json(src / name / STAGE_FILE)
            if sdoc is None or output_hashes(src, by[name]) != sdoc.get("outputs"):
                raise WarpcatchError(f"--reuse {src}: its stage {name} is not done (or its outputs changed)")
            if name in ("reach", "grasp", "gate") and doc.get("recipe") != self.recipe and (
                    get_recipe(name, doc.get("recipe", "ours")).describe() != get_recipe(name, self.recipe).describe()):
                raise WarpcatchError(f"--reuse {src}: its {name} policy was trained with recipe "
                                     f"{doc.get('recipe')!r}, which differs from {self.recipe!r} for {name}")
            if doc.get("train_objects", "paper") != self.train_objects and stage_takes(name, OBJECT_COMMANDS):
                raise WarpcatchError(f"--reuse {src}: its {name} policy trained on --train-objects "
                                     f"{doc.get('train_objects', 'paper')}, this run's is {self.train_objects}")
        return reused

    def _copy_reused(self) -> dict:
        """Copy the checked stages from ``self.reuse`` (each whole, through a temporary folder)
        and return the run record's ``reused`` entry."""
        from warpcatch.io_util import write_json_atomic

        src = self.reuse
        doc = _read_json(src / RUN_FILE)
        origin = {"run": str(src), "commit": doc.get("commit"), "code": doc.get("code"),
                  "command": doc.get("command"), "started": doc.get("started"), "recipe": doc.get("recipe")}
        for name in self.reused:
            tmp, dest = self.run / f".{name}.reuse", self.run / name
            shutil.rmtree(tmp, ignore_errors=True)
            shutil.copytree(src / name, tmp, ignore=shutil.ignore_patterns(".lock"))
            sdoc = _read_json(tmp / STAGE_FILE)
            sdoc["reused_from"] = sdoc.get("reused_from") or origin  # a reuse of a reuse names the first run
            write_json_atomic(tmp / STAGE_FILE, sdoc)
            shutil.rmtree(dest, ignore_errors=True)
            tmp.rename(dest)
        return {**origin, "stages": list(self.reused)}

    # what a stage would run, and its inputs
    def commands(self, stage: Stage) -> list[list[str]]:
        cmds = stage.commands(BUDGETS[self.budget][stage.name], self.recipe)
        names = training_objects(self.train_objects)
        if names is not None:  # the policies' episodes throw these instead of their recipe's objects
            task = "objects=[" + ", ".join(f'"{n}"' for n in names) + "]"
            cmds = [[*c, "--task", task] if tuple(c[:2]) in OBJECT_COMMANDS else c for c in cmds]
        if self.robot:
            cmds = [[*c, "--robot", self.robot] if tuple(c[:2]) in ROBOT_COMMANDS else c for c in cmds]
        return cmds

    def concrete(self, argv: list[str]) -> list[str]:
        """``argv`` with the run's folder, and ``--ray`` where the command takes it (the data
        stages, the PPO stages' environment shards, Table I's cells)."""
        real = [a.replace(RUN, str(self.run)) for a in argv]
        if self.ray is not None and tuple(real[:2]) in RAY_COMMANDS:
            real += ["--ray", self.ray]
        return real

    def inputs(self, stage: Stage) -> dict:
        if self._code is None:
            self._code = {"code": code_hash(self.code_root), "environment": environment()}
        upstream = {}
        for dep in stage.needs:
            doc = _read_json(self.run / dep / STAGE_FILE)
            upstream[dep] = None if doc is None else doc.get("outputs")
        out = {"stage": stage.name, "pipeline_version": PIPELINE_VERSION, "budget": self.budget,
               "recipe": self.recipe, "commands": self.commands(stage), **self._code, "upstream": upstream}
        if self.robot and any("--robot" in c for c in out["commands"]):
            out["robot"] = robot_files_hash(self.robot)  # a robot outside robots/ (the code hash covers those)
        return out

    def state(self, stage: Stage) -> str:
        """done (skippable), partial (started, not finished, same inputs), stale, or new."""
        folder = self.run / stage.name
        want = _digest(self.inputs(stage))
        doc = _read_json(folder / STAGE_FILE)
        if doc is not None and doc.get("inputs_hash") == want and output_hashes(self.run, stage) == doc.get("outputs"):
            return "done"
        started = self._unfinished(stage)
        if started is not None:
            return "partial" if started.get("inputs_hash") == want else "stale"
        return "stale" if folder.exists() else "new"

    def _unfinished(self, stage: Stage) -> dict | None:
        """The stage's ``inputs.json`` when it was started and did not finish (no ``stage.json``)."""
        folder = self.run / stage.name
        if _read_json(folder / STAGE_FILE) is not None:
            return None
        return _read_json(folder / INPUTS_FILE)

    def check_start(self, resume: bool) -> None:
        """Refuse a folder with an unfinished stage unless ``resume`` (module docstring)."""
        for stage in self.stages:
            st = self.state(stage)  # (hashes the code: the caller relies on it)
            if resume:
                continue
            if st == "partial":
                raise WarpcatchError(f"{self.run}: stage {stage.name} was started and did not finish; "
                                     f"--resume continues it (or choose another --out)")
            if st == "stale" and self._unfinished(stage) is not None:
                # started under other inputs (usually code edited since): training it again from its
                # start would silently throw its checkpoint away
                raise WarpcatchError(f"{self.run}: stage {stage.name} was started under other inputs (the code, "
                                     f"its config or an upstream output changed since) and did not finish; "
                                     f"--resume continues it under the run's own code, or delete "
                                     f"{self.run / stage.name} to train it again")

    def execute(self, resume: bool = False) -> dict:
        """Run every stage that is not done, in order; return the run's summary."""
        t_run = time.time()
        budget = BUDGETS[self.budget]
        exp = {s.name: float(budget[s.name]["expected_s"]) for s in self.stages}
        results: dict[str, dict] = {}
        scale_num = scale_den = 0.0  # measured / expected over the stages this run ran
        n = len(self.stages)
        with run_lock(self.run):
            from warpcatch.io_util import write_json_atomic

            kept = self._own_snapshot() if resume else None
            if kept is not None:  # the run continues under the code it started with
                self.code_root, self._code = self.run / "code", None
                commit, snap = kept.get("commit"), kept["code"]
                self.check_start(resume)
                if code_hash() != snap:
                    self.echo(f"train all: resuming under the run's own code ({self.code_root}, commit "
                              f"{(commit or 'unknown')[:12]}); the repository's code has changed since")
            else:
                self.check_start(resume)  # against the repository's code
                commit = _git_commit()
                self.code_root = self.run / "code"
                snap = snapshot_code(self.code_root)
                if snap != self._code["code"]:  # check_start hashed the repository's code just now
                    raise WarpcatchError("train all: the code changed while it was copied; run again")
            env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(self.code_root),
                   "WARPCATCH_COMMIT": commit or ""}
            if not commit:
                env.pop("WARPCATCH_COMMIT")
            pkg = imported_package(env)
            if pkg != (self.code_root / "warpcatch").resolve():
                raise WarpcatchError(f"train all: the stages would import warpcatch from {pkg}, not the run's "
                                     f"snapshot {self.code_root}")

            run_doc = {"format": "warpcatch-train-all", "version": PIPELINE_VERSION, "budget": self.budget,
                       "recipe": self.recipe, **({"robot": self.robot} if self.robot else {}),
                       **({"train_objects": self.train_objects} if self.train_objects != "paper" else {}),
                       "stages": [s.name for s in self.stages], "started": _now(),
                       "commit": commit, "code": snap,
                       "command": " ".join(["warpcatch", *map(shlex.quote, sys.argv[1:])]) if sys.argv else None}
            before = _read_json(self.run / RUN_FILE) or {}
            if kept is None and not self.reused and before.get("reused"):  # a later call into a --reuse run
                run_doc["reused"] = before["reused"]
            if self.reused and kept is None:
                if any((self.run / s.name / INPUTS_FILE).exists() for s in self.stages):
                    raise WarpcatchError(f"{self.run}: --reuse starts a run; this folder has started stages of "
                                         "its own (choose another --out)")
                run_doc["reused"] = self._copy_reused()
                self.echo(f"train all: stages {', '.join(self.reused)} reused from {self.reuse} (commit "
                          f"{(run_doc['reused']['commit'] or 'unknown')[:12]})")
            if kept is not None:  # the run's start stays on record; this call is one of its resumes
                run_doc = dict(kept, resumes=[*kept.get("resumes", []), {"started": run_doc["started"],
                                                                         "command": run_doc["command"]}])
            write_json_atomic(self.run / RUN_FILE, run_doc)
            for i, stage in enumerate(self.stages, 1):
                st = self.state(stage)
                tag = f"train all [{i}/{n}] {stage.name}"
                if st == "done":
                    doc = _read_json(self.run / stage.name / STAGE_FILE)
                    results[stage.name] = {"status": "skipped", "wall_time_s": doc.get("wall_time_s")}
                    self.echo(f"{tag}: inputs unchanged, skipped")
                    continue
                scale = scale_num / scale_den if scale_den else 1.0
                left = sum(exp[s.name] for s in self.stages[i - 1:]) * scale
                how = "resuming" if st == "partial" else "start"
                self.echo(f"{tag}: {how} ({stage.what}; expected ~{_fmt_s(exp[stage.name] * scale)}; "
                          f"elapsed {_fmt_s(time.time() - t_run)}, left ~{_fmt_s(left)})")
                wall = self._run_stage(stage, st, env)
                results[stage.name] = {"status": "resumed" if st == "partial" else "ran", "wall_time_s": wall}
                if st != "partial":  # a resumed stage's time is not the whole stage's
                    scale_num += wall
                    scale_den += exp[stage.name]
                scale = scale_num / scale_den if scale_den else 1.0
                left = sum(exp[s.name] for s in self.stages[i:]) * scale
                self.echo(f"{tag}: done in {_fmt_s(wall)} (elapsed {_fmt_s(time.time() - t_run)}, "
                          f"left ~{_fmt_s(left)})")
            summary = {"run": str(self.run), "budget": self.budget, "recipe": self.recipe,
                       "wall_time_s": round(time.time() - t_run, 1), "stages": results}
            if any(s.name == "table1" for s in self.stages):
                from warpcatch.pipeline.report import write_report

                rep = write_report(self.run)
                summary["report"] = rep["paths"]
            self.echo(f"train all: {sum(r['status'] != 'skipped' for r in results.values())} stage(s) ran, "
                      f"{sum(r['status'] == 'skipped' for r in results.values())} skipped, "
                      f"{_fmt_s(time.time() - t_run)} in all; " + (
                          f"report {summary['report']['md']}" if "report" in summary else f"outputs in {self.run}"))
            return summary

    def _own_snapshot(self) -> dict | None:
        """The run's record when its code snapshot is intact and the run has a stage to continue
        (a resume then runs and hashes that snapshot, whatever the repository holds now), else None."""
        doc = _read_json(self.run / RUN_FILE)
        snap = self.run / "code"
        if not doc or not doc.get("code") or not snap.is_dir() or code_hash(snap) != doc["code"]:
            return None
        if ((doc.get("budget"), doc.get("recipe"), doc.get("robot"), doc.get("train_objects", "paper"))
                != (self.budget, self.recipe, self.robot, self.train_objects)):
            return None  # another run's settings: built afresh from the repository
        return doc if any(self._unfinished(s) is not None for s in self.stages) else None

    def _run_stage(self, stage: Stage, state: str, env: dict) -> float:
        from warpcatch.io_util import write_json_atomic

        folder = self.run / stage.name
        if state != "partial" or not stage.resumable:
            shutil.rmtree(folder, ignore_errors=True)  # stale, new or not resumable: from the start
        folder.mkdir(parents=True, exist_ok=True)
        inputs = self.inputs(stage)
        want = _digest(inputs)
        prior = _read_json(folder / INPUTS_FILE) if state == "partial" else None
        attempts = (prior or {}).get("attempts", []) + [{"started": _now(), "pid": os.getpid()}]
        write_json_atomic(folder / INPUTS_FILE, {"inputs_hash": want, "inputs": inputs, "attempts": attempts})
        t0 = time.time()
        cmds = self.commands(stage)
        with open(folder / "log.txt", "ab") as log:
            for argv in cmds:
                real = self.concrete(argv)
                log.write(f"\n$ warpcatch {shlex.join(real)}\n".encode())
                log.flush()
                rc = run_stage_command(real, log, env)
                if rc != 0:
                    tail = _log_tail(folder / "log.txt")
                    raise WarpcatchError(f"train all: stage {stage.name} failed (exit code {rc}: "
                                         f"`warpcatch {shlex.join(real)}`): {tail} (log: {folder / 'log.txt'})")
        wall = time.time() - t0
        outs = output_hashes(self.run, stage)
        if outs is None:
            raise WarpcatchError(f"train all: stage {stage.name} finished without its outputs "
                                 f"({', '.join(stage.outputs)} in {folder / 'out'})")
        # a killed attempt's time is not known (its PPO checkpoint's wall time is in the model's manifest)
        total = wall + sum(float(a.get("wall_time_s") or 0.0) for a in attempts[:-1])
        attempts[-1]["wall_time_s"] = round(wall, 1)
        write_json_atomic(folder / INPUTS_FILE, {"inputs_hash": want, "inputs": inputs, "attempts": attempts})
        write_json_atomic(folder / STAGE_FILE, {
            "format": "warpcatch-stage", "version": PIPELINE_VERSION, "stage": stage.name,
            "commands": ["warpcatch " + shlex.join(a) for a in cmds], "inputs_hash": want, "inputs": inputs,
            "outputs": outs, "attempts": attempts, "wall_time_s": round(total, 1), "finished": _now(),
            "commit": env.get("WARPCATCH_COMMIT")})
        return wall


def _git_commit():
    from warpcatch.nets.checkpoint import git_commit

    return git_commit()


def _log_tail(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    errs = [ln for ln in lines if ln.startswith("warpcatch: error:")]
    return (errs[-1] if errs else (lines[-1] if lines else "")).strip()[:300]


# --- CLI ------------------------------------------------------------------------------------
def add_train_arguments(p: argparse.ArgumentParser) -> None:
    p.description = ("Rebuild the whole catching system: flights -> predictor -> reach -> quality data -> quality "
                     "-> grasp -> gate -> Table I, each stage a folder of --out with a manifest of its inputs' "
                     "hashes; a stage whose inputs have not changed is skipped (docs/pipeline.md).")
    p.add_argument("--out", default="runs/all", help="run folder (default runs/all)")
    p.add_argument("--budget", default="full", choices=tuple(BUDGETS),
                   help="full: the paper's sizes, the grasp stage 3x longer (about 3.5 h on 2 cores); "
                        "smoke: tiny, every stage (default full)")
    p.add_argument("--recipe", default="ours", choices=RECIPE_VARIANTS,
                   help="ours: warpcatch/learn/recipes.py; paper: the paper's modules as written; candidate: ours "
                        "+ robustness (latency, servo gains) + touch, the next recipe on trial (default ours)")
    p.add_argument("--train-objects", default=None, choices=tuple(TRAIN_OBJECT_SETS),
                   help="what the grasping policy and the gate train on: paper, the paper's four training objects "
                        "(their recipes'); family, the 16 generated shapes of the catalog's family split (ours, "
                        "issue 30; docs/pipeline.md). Table I's household objects are unseen in both (default paper; "
                        "with --resume, the run's own)")
    p.add_argument("--resume", action="store_true", help="continue a killed run (a stage started and not finished)")
    p.add_argument("--stages", default=None, metavar="A,B",
                   help=f"only these stages, in order (default all: {','.join(STAGE_NAMES)}); their inputs must exist")
    p.add_argument("--reuse", default=None, metavar="RUN",
                   help="with --stages: copy the stages this run does not train from the finished run RUN (its "
                        "budget, robot and, for a reused policy, recipe must be this run's; docs/pipeline.md)")
    p.add_argument("--dry-run", action="store_true", help="print each stage's state and commands, run nothing")
    from warpcatch.assets.robots import add_robot_argument

    add_robot_argument(p, "the robot to train the system for (its outputs ship to checkpoints/NAME)")
    from warpcatch.ray_pool import add_ray_argument

    add_ray_argument(p, "data stages, the PPO stages' environment shards and Table I's cells (not an input of "
                        "the stages: the results are the local run's)")


def _stage_list(text: str | None):
    if text is None:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in names if t not in STAGE_NAMES]
    if not names or bad:
        raise WarpcatchError(f"--stages {text!r}: expected names from {', '.join(STAGE_NAMES)}")
    return set(names)


def train_main(args) -> int:
    from warpcatch.io_util import json_text, keep_outputs, prepare_dir, refuse_shipped

    run = Path(args.out)
    refuse_shipped(run, "--out: the run folder")  # the dry run too
    train_objects, stages = args.train_objects, args.stages
    kept = (_read_json(run / RUN_FILE) or {}) if args.resume else {}
    if train_objects is None:  # a resume continues the run's own (run.json names it when not the paper's)
        train_objects = kept.get("train_objects", "paper")
    if stages is None and kept.get("stages") and len(kept["stages"]) < len(STAGES):
        stages = ",".join(kept["stages"])  # ... and its own stages (a run with --reuse trains only some)
        args.stages = stages
    if args.reuse is not None and args.resume:
        raise WarpcatchError("--reuse starts a run; a resume continues one (its reused stages are copied already)")
    pipe = Pipeline(run, budget=args.budget, recipe=args.recipe, only=_stage_list(stages), ray=args.ray,
                    robot=args.robot, train_objects=train_objects, reuse=args.reuse)
    if args.dry_run:
        if pipe.reused:
            print(f"reused from {pipe.reuse} (copied when the run starts): {', '.join(pipe.reused)}")
        for s in pipe.stages:
            print(f"{s.name}: {pipe.state(s)}" if run.exists() else f"{s.name}: new")
            for a in pipe.commands(s):
                print("  warpcatch " + shlex.join(pipe.concrete(a)))
        return 0
    if args.resume:  # before the folder's lock: the child takes it
        kept = pipe._own_snapshot() if run.is_dir() else None
        if kept is not None and (run / "code").resolve() != _package_root():
            return _resume_from_snapshot(pipe, kept, args)
    prepare_dir(run, "run folder")
    keep_outputs()  # a stage's log and outputs stay, whatever happens next (execute checks the folder first)
    summary = pipe.execute(resume=args.resume)
    print(json_text(summary))
    return 0


def _package_root() -> Path:
    from warpcatch.paths import ROOT

    return Path(ROOT).resolve()


def _resume_from_snapshot(pipe: Pipeline, kept: dict, args) -> int:
    """Continue the run with the whole of its own code, ``train all`` included: the same
    command, as a child process importing the snapshot (so a stage's commands and budgets are
    the run's, not an edited repository's, and its inputs still match)."""
    snap = pipe.run / "code"
    if code_hash() != kept["code"]:
        commit = (kept.get("commit") or "unknown")[:12]
        print(f"train all: resuming under the run's own code ({snap}, commit {commit}); the repository's code has "
              "changed since", flush=True)
    argv = ["train", "all", "--out", str(pipe.run), "--budget", pipe.budget, "--recipe", pipe.recipe, "--resume"]
    if args.stages:
        argv += ["--stages", args.stages]
    if pipe.robot:
        argv += ["--robot", pipe.robot]
    if pipe.train_objects != "paper":
        argv += ["--train-objects", pipe.train_objects]
    if args.ray:
        argv += ["--ray", args.ray]
    env = {**os.environ, "PYTHONPATH": str(snap), "PYTHONUNBUFFERED": "1"}
    if kept.get("commit"):
        env["WARPCATCH_COMMIT"] = kept["commit"]
    if imported_package(env) != (snap / "warpcatch").resolve():
        raise WarpcatchError(f"train all: the resume would not import the run's snapshot {snap}")

    # a Ctrl-C reaches the child too (same process group); this process waits for it to stop
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        proc = subprocess.Popen([sys.executable, "-P", "-m", "warpcatch.cli", *argv], env=env,
                                preexec_fn=_parent_death_signal)  # same process group: Ctrl-C reaches it
        return proc.wait()
    finally:
        signal.signal(signal.SIGINT, old)
