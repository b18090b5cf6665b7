"""The paper's evaluation scenarios (IV-B) and Table I: ``warpcatch eval catch`` and ``eval table1``.

A scenario is a named configuration of the catching episode (:data:`SCENARIOS`):

| scenario | what changes (paper IV-B) |
|---|---|
| ``integrated`` | all five modules (the gating network blends reaching and grasping), exact observations |
| ``switch-random`` | the hand-coded switch, T uniform in [0.05, 0.20] s, no gating network |
| ``switch-0.15`` | the hand-coded switch, T = 0.15 s |
| ``noise-5`` | the integrated system; noise sigma = [5 cm, 5 deg] on the observed object position and |
| | Euler angles, then the 20 Hz Butterworth, before every module |
| ``noise-15`` | the same with sigma = [15 cm, 15 deg] |
| ``perturbation`` | the integrated system; a velocity change along [1, 0, 1] of 0.5-1.5 m/s after 0.1-0.2 s of flight |

Each object runs in its own batch of worlds (so a cell's throws do not depend on which other
objects run; mesh and primitive objects could share one batch, docs/meshes.md), ``trials``
throws each, seeded per (scenario, object) from ``seed`` so any cell can be rerun alone. The
work is spread over process shards, one (scenario, object) cell at a time. Without a gating
network checkpoint, ``--without-gate`` runs the rows that use the integrated system with the
hand-coded switch at T = 0.15 s instead, and every output says so.

Success and failure reasons are the catching task's (:mod:`warpcatch.tasks.catch`).
"""

from __future__ import annotations

import argparse
import math
import time
import zlib
from pathlib import Path

import numpy as np

from warpcatch.errors import WarpcatchError, fail
from warpcatch.paths import shipped_checkpoint

EVAL_SEED = 900_001
# Table I of the paper (success rates, %, 100 trials per cell): published numbers
PAPER_OBJECTS = ("cylinder0", "cylinder1", "cylinder2", "ball", "yellow_bottle", "blue_can", "red_can", "banana",
                 "white_bottle", "wood_block", "chips_can", "mug", "rubiks_cube", "orange", "peach", "pear", "lemon",
                 "apple")
PAPER_TABLE1 = {
    "integrated": (80, [75, 73, 72, 97, 81, 74, 78, 66, 71, 81, 72, 83, 90, 85, 86, 82, 86, 85]),
    "switch-random": (69, [67, 73, 75, 75, 62, 68, 57, 45, 76, 68, 66, 64, 76, 80, 72, 78, 70, 78]),
    "switch-0.15": (72, [60, 72, 66, 90, 63, 61, 62, 69, 78, 64, 64, 58, 73, 84, 89, 80, 79, 86]),
    "noise-5": (64, [60, 63, 63, 73, 48, 56, 52, 38, 54, 59, 56, 64, 77, 75, 72, 77, 77, 84]),
    "noise-15": (37, [29, 40, 42, 38, 31, 35, 29, 23, 39, 31, 29, 27, 50, 47, 43, 44, 43, 48]),
    "perturbation": (62, [41, 60, 61, 73, 55, 60, 56, 50, 66, 38, 51, 52, 73, 74, 77, 76, 75, 81]),
}
# name -> (uses the integrated system, task options on top of the policies' own)
SCENARIOS = {
    "integrated": (True, {}),
    "switch-random": (False, {"switch_time": (0.05, 0.20)}),
    "switch-0.15": (False, {"switch_time": (0.15, 0.15)}),
    # the paper's noise and 20 Hz Butterworth; then the system's own estimator (ours): a ballistic
    # fit over the last 0.3 s of filtered poses with the filter's lag removed (CatchConfig.obs_fit;
    # docs/catch.md: the filtered poses alone put a 0.3 s prediction ~1 m off at 5 cm noise), and
    # once the object leaves that arc (it met the hand) a constant-velocity fit over the last 0.1 s
    # (CatchConfig.obs_break: the ballistic fit lags a caught object by its whole window); the
    # flight also ends once the fit is within 0.12 m of the grasp centre, and from then on the
    # object moves with the hand: the grasp centre plus the mean offset over the last 0.1 s
    # (CatchConfig.obs_hold, obs_near; docs/catch.md, "the hand model")
    "noise-5": (True, {"obs_noise": (0.05, 5.0), "obs_fit": 30, "obs_break": 10, "obs_hold": 10, "obs_near": 0.12}),
    "noise-15": (True, {"obs_noise": (0.15, 15.0), "obs_fit": 30, "obs_break": 10, "obs_hold": 10,
                        "obs_near": 0.12}),
    "perturbation": (True, {"perturb": True}),
}
WITHOUT_GATE_SWITCH = (0.15, 0.15)
# what the scenarios set: a module trained with noise on (or perturbed throws) is evaluated in
# each scenario's observations and throws, not in those of its training config
SCENARIO_KEYS = ("obs_noise", "obs_fit", "obs_break", "obs_hold", "obs_near", "perturb")
# what only training sets, never an evaluation's: a mix of noise levels, and the robustness
# randomisation (each episode's command latency and arm servo gains, ``--recipe candidate``).
# Ours (the paper evaluates no such settings): the simulator's evaluations run the nominal robot,
# so Table I stays the paper's episode, and ``eval robot --latency-ticks`` / ``--gain-scale``
# measure those effects on purpose (docs/pipeline.md, "Recipes")
TRAINING_KEYS = ("obs_noise_levels", "action_latency", "arm_gain_scale")


def without_scenario(task_config: dict | None, drop: tuple = ()) -> dict:
    """A module's training task config less what an evaluation sets itself: the scenario settings
    (:data:`SCENARIO_KEYS`), the training-only randomisation (:data:`TRAINING_KEYS`: a noise mix,
    command latency, servo gains) and ``drop``."""
    skip = {*SCENARIO_KEYS, *TRAINING_KEYS, *drop}
    return {k: v for k, v in (task_config or {}).items() if k not in skip}


def module_episode(policy, drop: tuple = ()) -> dict:
    """The episode a module was trained in (its task config), less what an evaluation sets
    itself: the objects, the switch time, the scenario settings (:data:`SCENARIO_KEYS`), the
    training-only randomisation (:data:`TRAINING_KEYS`) and ``drop``."""
    return without_scenario(policy.extra.get("task_config"), ("objects", "switch_time", *drop))


def run_episodes(task_name: str, policy, episodes: int, seed: int = EVAL_SEED, num_envs: int | None = None,
                 progress: bool = False, batches: tuple | None = None, record: int = 0, **task_options) -> dict:
    """``episodes`` catching episodes of task ``catch`` or ``gate`` (each world's first episode),
    ``policy`` acting (None: zero actions, for the baselines). Per episode: success, failure
    reason, object, switch step. ``batches`` (first, stop): only those batches of ``num_envs``
    worlds (batch b is seeded ``seed + b``), so a cell split into chunks gives the whole cell's.
    ``record``: the first that many episodes are also kept step by step (``res["records"]``,
    :class:`warpcatch.evaluation.replay.EpisodeRecorder`); recording changes no episode."""
    from tqdm import tqdm

    from warpcatch.tasks.catch import FAILURES
    from warpcatch.tasks.registry import make_task

    episodes = int(episodes)
    if episodes < 1:
        raise WarpcatchError("eval: the number of episodes must be >= 1")
    n = int(num_envs or min(episodes, 128))
    task = make_task(task_name, n, seed=seed, **task_options)
    if policy is not None:
        want = (getattr(policy, "extra", None) or {}).get("obs_dim")
        if want is not None and int(want) != task.obs_dim:
            raise WarpcatchError(f"eval: the policy takes {want} observations, the {task_name} task gives "
                                 f"{task.obs_dim}")
    rec = {k: [] for k in ("success", "failure", "variant", "switch_step")}
    records = []
    bar = tqdm(total=episodes, desc=f"eval {task_name}", unit="ep", disable=not progress)
    zero = np.zeros((n, task.act_dim), np.float32)
    for b in range(*(batches or (0, math.ceil(episodes / n)))):
        obs = task.reset(seed=seed + b)
        variant = task.variant.copy()
        alive = np.ones(n, bool)
        out = {"success": np.zeros(n, bool), "failure": np.zeros(n, np.int64), "switch_step": np.full(n, -1)}
        want = min(n, episodes - b * n, max(0, int(record) - len(records)))
        recorder = None
        if want > 0:
            from warpcatch.evaluation.replay import EpisodeRecorder

            recorder = EpisodeRecorder(task, np.arange(want))
        for _ in range(task.max_episode_steps):
            r = task.step(policy(obs) if policy is not None else zero)
            d = r.done & alive
            out["success"][d] = r.success[d]
            out["failure"][d] = r.info["failure"][d]
            out["switch_step"][d] = r.info["switch_step"][d]
            if recorder is not None:
                recorder.after_step(alive & ~r.done)  # a world's sample after its end is the next throw's
            alive &= ~r.done
            obs = r.obs
            if not alive.any():
                break
        if recorder is not None:
            records += recorder.finish(out, seed=seed + b, task_name=task_name, objects=tuple(task.cfg.objects))
        take = min(n, episodes - b * n)
        for k, v in (("variant", variant), *out.items()):
            rec[k].append(v[:take])
        bar.update(take)
    bar.close()
    R = {k: np.concatenate(v) for k, v in rec.items()}
    names = list(task.cfg.objects)
    dt = task.dt
    task.close()
    return {"R": R, "objects": names, "failures": FAILURES, "dt": dt, "records": records}


def summarise(res: dict) -> dict:
    """Success rate, failure counts and switch time of :func:`run_episodes`' episodes."""
    R, fails = res["R"], res["failures"]
    sw = R["switch_step"] >= 0
    return {"episodes": int(len(R["success"])), "success_rate": float(R["success"].mean()),
            "failures": {f: int((R["failure"] == j).sum()) for j, f in enumerate(fails) if j},
            "switched_share": float(sw.mean()),
            "mean_switch_time_s": float(R["switch_step"][sw].mean() * res["dt"]) if sw.any() else None}


def cell_seed(seed: int, scenario: str, obj: str) -> int:
    """The seed of one (scenario, object) cell: reproducible alone, different between cells."""
    return int(seed) + zlib.crc32(f"{scenario}/{obj}".encode()) % 1_000_000


class CellWorker:
    """Evaluates (scenario, object) cells; one per shard process (plain constructor arguments)."""

    def __init__(self, grasp: str, gate: str | None, without_gate: bool = False):
        from warpcatch.policies import load_policy

        self.grasp_path, self.gate_path = grasp, gate
        self.grasp = load_policy(grasp)
        if self.grasp.extra.get("task") != "catch":
            raise fail(self.grasp.path, "not a grasping policy (trained on the catching task)")
        self.gate = None
        if gate is not None:
            self.gate = load_policy(gate)
            if self.gate.extra.get("task") != "gate":
                raise fail(self.gate.path, "not a gating network (trained on the gate task)")
        self.without_gate = without_gate

    def cell(self, scenario: str, obj: str, trials: int, seed: int, num_envs: int | None = None,
             after_switch: str = "agent", switch_time=None, batches: tuple | None = None, record: int = 0) -> dict:
        """One (scenario, object) cell; ``after_switch`` "scripted" / "none" (hand-coded switch
        rows only) runs a baseline instead of the grasping policy, ``switch_time`` overrides T;
        ``record``: the cell's first that many throws step by step (``out["records"]``)."""
        integrated, opts = SCENARIOS[scenario]
        if switch_time is not None:
            opts = {**opts, "switch_time": tuple(switch_time)}
        base = module_episode(self.grasp, ("after_switch",))
        s = cell_seed(seed, scenario, obj)
        if integrated and not self.without_gate:
            gate_opts = module_episode(self.gate)
            res = run_episodes("gate", self.gate, trials, seed=s, num_envs=num_envs, batches=batches, record=record,
                               **{**gate_opts, "objects": (obj,), "grasp_checkpoint": str(self.grasp_path), **opts})
            system = "integrated (gating network)"
        else:
            extra = {"switch_time": WITHOUT_GATE_SWITCH} if integrated else {}
            res = run_episodes("catch", self.grasp if after_switch == "agent" else None, trials, seed=s,
                               num_envs=num_envs, batches=batches, record=record,
                               **{**base, "objects": (obj,), "after_switch": after_switch, **extra, **opts})
            system = (f"hand-coded switch T={WITHOUT_GATE_SWITCH[0]} s (no gating network)" if integrated
                      else "hand-coded switch")
            if after_switch != "agent":
                system += f", {after_switch} grasp"
        if batches is not None:  # a chunk: the raw episodes, merged by merge_chunks
            return {"R": {k: v.tolist() for k, v in res["R"].items()}, "failures": res["failures"], "dt": res["dt"],
                    "scenario": scenario, "object": obj, "seed": s, "system": system}
        out = summarise(res)
        out.update({"scenario": scenario, "object": obj, "seed": s, "system": system})
        if res["records"]:
            out["records"] = [dict(r, scenario=scenario, system=system) for r in res["records"]]
        return out


def merge_chunks(chunks: list[dict]) -> dict:
    """One cell's summary from its chunks (in batch order): the same as the cell run whole."""
    R = {k: np.concatenate([np.asarray(c["R"][k]) for c in chunks]) for k in chunks[0]["R"]}
    out = summarise({"R": R, "failures": chunks[0]["failures"], "dt": chunks[0]["dt"]})
    out.update({k: chunks[0][k] for k in ("scenario", "object", "seed", "system")})
    return out


def run_cells_ray(cells, trials: int, seed: int, kw: dict, num_envs: int | None, address: str,
                  progress: bool = True, desc: str = "cells") -> list[dict]:
    """The cells as Ray tasks of (scenario, object, seed chunk): a chunk is one batch of
    ``num_envs`` worlds (seeded as in a local run), run by one of a pool of CellWorker actors
    (one per CPU Ray offers; :class:`~warpcatch.ray_pool.RayPool`). Results are keyed by
    (cell, chunk), so a task Ray retries after its worker died is counted once. ``address``:
    "auto" (a running cluster, else a local one started here) or a cluster address
    (``ray://host:10001`` or ``host:6379``)."""
    from tqdm import tqdm

    from warpcatch.ray_pool import RayPool, ray_session

    n = int(num_envs or min(trials, 128))
    nb = math.ceil(trials / n)
    tasks = []
    for i, c in enumerate(cells):
        extra = (list(c[2:4]) + [None, None])[:2] if len(c) > 2 else ["agent", None]
        tasks += [((i, b), (c[0], c[1], trials, seed, n, *extra, (b, b + 1))) for b in range(nb)]
    with ray_session(address) as runtime_env, RayPool(CellWorker, kw, ntasks=len(tasks),
                                                      runtime_env=runtime_env) as pool:
        bar = tqdm(total=len(tasks), desc=f"{desc} (ray)", unit="chunk", disable=not progress)
        got = pool.run("cell", tasks, progress=lambda key, res: bar.update(1))
        bar.close()
    return [merge_chunks([got[(i, b)] for b in range(nb)]) for i in range(len(cells))]


def run_cells(cells, trials: int, seed: int, grasp, gate, without_gate: bool, shards: int = 1, progress=True,
              num_envs: int | None = None, ray: str | None = None, done: dict | None = None,
              on_cell=None, desc: str = "cells", record: int = 0) -> list[dict]:
    """Evaluate ``cells`` over ``shards`` processes (in order): (scenario, object) tuples, optionally
    with ``after_switch`` and ``switch_time`` for :meth:`CellWorker.cell`; with ``ray`` (an
    address or "auto") as Ray tasks instead (:func:`run_cells_ray`), with the same results.
    ``done``: results already at hand by cell (a resumed run's), not run again; ``on_cell(cell,
    result)`` is called as each cell ends (``eval table1`` writes it then). ``desc``: the
    progress bar's name (the command's). ``record``: each cell's first that many throws are
    kept step by step (its result's ``records``; local and shard runs only)."""
    from tqdm import tqdm

    done = dict(done or {})
    todo = [c for c in cells if tuple(c) not in done]
    kw = {"grasp": str(grasp), "gate": None if gate is None else str(gate), "without_gate": without_gate}
    got: dict = {}

    def finish(c, r):
        got[tuple(c)] = r
        if on_cell is not None:
            on_cell(tuple(c), r)

    if record and ray is not None:
        raise WarpcatchError("--record keeps the throws of a local run: leave out --ray")

    def args_of(c):  # CellWorker.cell's arguments for cell c
        full = (list(c[2:]) + ["agent", None])[:2]
        return (c[0], c[1], trials, seed, num_envs, *full, None, record)

    if ray is not None and todo:
        for c, r in zip(todo, run_cells_ray(todo, trials, seed, kw, num_envs, ray, progress, desc)):
            finish(c, r)
        todo = []
    bar = tqdm(total=len(cells), initial=len(cells) - len(todo), desc=desc, unit="cell", disable=not progress)
    if todo and shards <= 1:
        w = CellWorker(**kw)
        for c in todo:
            finish(c, w.cell(*args_of(c)))
            bar.update(1)
    elif todo:
        from warpcatch.sim.shards import ShardPool

        with ShardPool("warpcatch.evaluation.table1:CellWorker", [kw] * min(shards, len(todo))) as pool:
            n = pool.nshard
            for i in range(0, len(todo), n):
                part = list(todo[i:i + n])
                pad = part + [part[-1]] * (n - len(part))
                res = pool.call("cell", per_shard=[args_of(c) for c in pad])
                for c, r in zip(part, res):
                    finish(c, r)
                bar.update(len(part))
    bar.close()
    return [done[tuple(c)] if tuple(c) in done else got[tuple(c)] for c in cells]


# --- outputs ---------------------------------------------------------------------------------
def table(results: list[dict], scenarios, objects) -> dict:
    """{scenario: {"avg": %, "per_object": {obj: %}, "failures": {...}}} from the cells."""
    out = {}
    for sc in scenarios:
        cells = {r["object"]: r for r in results if r["scenario"] == sc}
        per = {ob: 100.0 * cells[ob]["success_rate"] for ob in objects if ob in cells}
        fails: dict = {}
        for r in cells.values():
            for k, v in r["failures"].items():
                fails[k] = fails.get(k, 0) + v
        out[sc] = {"avg": float(np.mean(list(per.values()))) if per else None, "per_object": per,
                   "failures": fails, "system": next(iter(cells.values()))["system"] if cells else None,
                   "failures_per_object": {ob: cells[ob]["failures"] for ob in objects if ob in cells}}
    return out


def paper_value(scenario: str, obj: str | None = None):
    avg, per = PAPER_TABLE1[scenario]
    if obj is None:
        return avg
    return per[PAPER_OBJECTS.index(obj)] if obj in PAPER_OBJECTS else None


def paper_mean(scenario: str, objects) -> float | None:
    """The paper's mean over ``objects`` (its own 18-object figure for all 18), or None for no
    objects or where any of them is one the paper never threw (an imported mesh)."""
    vals = [paper_value(scenario, ob) for ob in objects]
    if not vals or any(v is None for v in vals):
        return None
    if sorted(objects) == sorted(PAPER_OBJECTS):
        return paper_value(scenario)  # the paper's rounded mean, as printed
    return float(np.mean(vals))


def write_outputs(out: Path, tab: dict, objects, meta: dict) -> dict:
    """Table I as CSV and Markdown (ours, the paper's, the difference), a heatmap PNG and a JSON."""
    from warpcatch.io_util import write_json_atomic, write_text_atomic

    cols = ["avg", *objects]
    lines = ["scenario,source," + ",".join(cols)]
    md = ["| scenario | | " + " | ".join(cols) + " |", "|---|---|" + "---|" * len(cols)]
    for sc, row in tab.items():
        ours = [row["avg"]] + [row["per_object"].get(ob) for ob in objects]
        paper = [paper_mean(sc, objects)] + [paper_value(sc, ob) for ob in objects]
        diff = [None if (a is None or b is None) else a - b for a, b in zip(ours, paper)]
        for label, vals in (("ours", ours), ("paper", paper), ("ours - paper", diff)):
            txt = ["" if v is None else f"{v:.0f}" for v in vals]
            lines.append(f"{sc},{label}," + ",".join(txt))
            md.append(f"| {sc if label == 'ours' else ''} | {label} | " + " | ".join(txt) + " |")
    write_text_atomic(out / "table1.csv", "\n".join(lines) + "\n")
    notes = sorted({row["system"] for row in tab.values() if row["system"]})
    write_text_atomic(out / "table1.md", "\n".join(md) + "\n\nSystems: " + "; ".join(notes) + "\n")
    _heatmap(out / "table1.png", tab, objects)
    doc = {"units": {"table": "percent of throws (avg, per_object)", "paper": "percent of throws",
                     "cells": "success_rate: fraction of throws (0-1), as every command's *_rate"},
           "table": tab, "paper": {sc: {"avg": a, "per_object": dict(zip(PAPER_OBJECTS, p))}
                                   for sc, (a, p) in PAPER_TABLE1.items()}, **meta}
    write_json_atomic(out / "table1.json", doc)
    return doc


def _heatmap(path, tab: dict, objects) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(tab)
    data = np.array([[tab[sc]["per_object"].get(ob, np.nan) for ob in objects] for sc in rows], float)
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * len(objects), 1.2 + 0.45 * len(rows)))
    im = ax.imshow(data, vmin=0, vmax=100, cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(objects)), objects, rotation=60, ha="right", fontsize=8)
    ax.set_yticks(range(len(rows)), rows, fontsize=8)
    for i in range(len(rows)):
        for j in range(len(objects)):
            if np.isfinite(data[i, j]):
                ax.text(j, i, f"{data[i, j]:.0f}", ha="center", va="center", fontsize=7,
                        color="white" if data[i, j] < 60 else "black")
    fig.colorbar(im, ax=ax, label="success %")
    ax.set_title("Table I, ours: success per scenario and object", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- CLI ----------------------------------------------------------------------------------------
def _common(p: argparse.ArgumentParser, trials_default: int) -> None:
    from warpcatch.assets.objects import add_catalog_argument
    from warpcatch.configs import SEED_MAX, int_flag
    from warpcatch.ray_pool import add_ray_argument

    p.add_argument("--objects", default=None, help="train, test, family, all, or a comma-separated list of names "
                   "(default all, or only the --mesh / --objects-dir objects when there are any)")
    add_catalog_argument(p, "; --mesh imports go to it")
    p.add_argument("--trials", type=int_flag(1, 100_000), default=trials_default, help="throws per object")
    p.add_argument("--seed", type=int_flag(0, SEED_MAX), default=EVAL_SEED, help="evaluation seed")
    p.add_argument("--grasp", default=None, help=f"grasping policy (default {shipped_checkpoint('grasp')}, or "
                                                 "checkpoints/NAME/grasp with --robot NAME)")
    p.add_argument("--gate", default=None, help=f"gating network (default {shipped_checkpoint('gate')}, or "
                                                "checkpoints/NAME/gate with --robot NAME)")
    from warpcatch.assets.robots import add_robot_argument

    add_robot_argument(p, "the robot whose shipped policies are the defaults (checkpoints/NAME for a robot other "
                          "than the default; given policies must be trained for it)")
    p.add_argument("--without-gate", action="store_true",
                   help="run the integrated system's rows with the hand-coded switch at T = 0.15 s")
    p.add_argument("--shards", type=int_flag(1, 64), default=2, help="processes (default 2)")
    add_ray_argument(p, "(scenario, object, seed chunk) tasks")
    p.add_argument("--num-envs", type=int_flag(1, 100_000), default=None, help="worlds per cell at once")
    p.add_argument("--out", type=Path, default=None, help="output folder")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _positive_number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def _mesh_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mesh", nargs="+", default=None, metavar="FILE",
                   help="object files (OBJ, STL, DAE, PLY, or URDF with its meshes) to import and catch")
    p.add_argument("--objects-dir", type=Path, default=None, metavar="DIR",
                   help="a folder of objects (e.g. a YCB or Google Scanned Objects download): one per file or "
                   "subfolder")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scale", type=_positive_number, default=None, help="scale the meshes to metres (default 1)")
    g.add_argument("--fit-size", type=_positive_number, default=None, metavar="METRES",
                   help="scale each mesh so its longest side is this long")
    p.add_argument("--mass", type=_positive_number, default=None, help="kg (default 0.3, the paper's)")


def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    """``warpcatch eval catch``."""
    from warpcatch.configs import int_flag

    p.add_argument("--scenario", required=True, choices=tuple(SCENARIOS), help="a scenario of the paper's Table I")
    _common(p, 100)
    _mesh_arguments(p)
    p.add_argument("--record", type=int_flag(0, 1000), default=0, metavar="N",
                   help="keep each object's first N throws step by step in OUT/records (needs --out; "
                        "`warpcatch replay` shows one)")


def import_objects(args) -> tuple[list[dict], list[dict]]:
    """``--mesh`` / ``--objects-dir``: import each object file into the user catalog (cached by
    content hash). Returns (imported: name, file, cached, warnings; skipped: file, error). A
    bad file is skipped and the others still run; when none imports, the one-line error."""
    from warpcatch.assets.objects import discover_object_files, import_object

    files = [(Path(f), None, None) for f in (getattr(args, "mesh", None) or [])]
    if getattr(args, "objects_dir", None) is not None:
        root = Path(args.objects_dir)
        files += [(f, hint, root) for f, hint in discover_object_files(root)]
    imported, skipped = [], []
    for f, hint, root in files:
        try:
            res = import_object(f, scale=args.scale, fit_size=args.fit_size, mass=args.mass, catalog=args.catalog,
                                root=root, name_hint=hint)
        except WarpcatchError as e:
            skipped.append({"file": str(f), "error": str(e)})
            continue
        imported.append({"name": res.spec.name, "file": str(f), "cached": res.cached, "warnings": list(res.warnings)})
    if files and not imported:
        if len(skipped) == 1:
            raise WarpcatchError(skipped[0]["error"])
        raise WarpcatchError(f"no object could be imported ({len(skipped)} files); first: {skipped[0]['error']}")
    return imported, skipped


def _checkpoints(args, scenarios, extra=()):
    from warpcatch.assets.objects import load_catalog

    if args.objects is None and extra:
        objects = []
    else:
        objects = load_catalog().select("all" if args.objects is None else args.objects)
    objects += [n for n in extra if n not in objects]
    robot = getattr(args, "robot", None)
    grasp = Path(args.grasp or shipped_checkpoint("grasp", robot))
    need_gate = any(SCENARIOS[s][0] for s in scenarios) and not args.without_gate
    gate = Path(args.gate) if args.gate else shipped_checkpoint("gate", robot if need_gate else None)
    if not (grasp / "model.pt").is_file() and not grasp.is_file():
        raise fail(grasp, "no grasping policy: train one with `warpcatch train grasp`")
    if need_gate and not (gate / "model.pt").is_file() and not gate.is_file():
        raise fail(gate, "no gating network: train one with `warpcatch train gate`, or pass --without-gate")
    if robot:  # the policies given must be the robot's (the default ones are)
        from warpcatch.policies import load_policy
        from warpcatch.system.targets import check_robot

        for path in (grasp, gate) if need_gate else (grasp,):
            check_robot(load_policy(path), robot)
    return objects, grasp, (gate if need_gate else None)


def eval_main(args) -> int:
    import sys

    from warpcatch.io_util import json_text, prepare_dir, write_json_atomic, write_text_atomic

    imported, skipped = import_objects(args)
    for sk in skipped:  # one line each; the other objects still run
        print(f"warpcatch: error: {' '.join(sk['error'].split())} (skipped; the other objects run)", file=sys.stderr)
    objects, grasp, gate = _checkpoints(args, [args.scenario], [m["name"] for m in imported])
    if args.record and args.out is None:
        raise WarpcatchError("--record needs --out (the records go to OUT/records)")
    if args.record and args.ray is not None:
        raise WarpcatchError("--record keeps the throws of a local run: leave out --ray")
    out = prepare_dir(args.out) if args.out else None
    t0 = time.time()
    res = run_cells([(args.scenario, ob) for ob in objects], args.trials, args.seed, grasp, gate, args.without_gate,
                    shards=args.shards, progress=not args.json, num_envs=args.num_envs, ray=args.ray,
                    desc="eval catch", record=min(args.record, args.trials))
    records = []
    if out is not None and args.record:
        from warpcatch.evaluation.replay import write_records

        records = write_records(out, res)
    for r in res:
        r.pop("records", None)
    tab = table(res, [args.scenario], objects)[args.scenario]
    # units (every command's JSON): *_rate is a fraction of episodes (0-1), *_percent a percentage
    doc = {"scenario": args.scenario, "trials": args.trials, "seed": args.seed,
           "success_rate": None if tab["avg"] is None else tab["avg"] / 100.0, "success_percent": tab["avg"],
           "per_object_percent": tab["per_object"], "failures": tab["failures"], "failures_per_object":
           tab["failures_per_object"], "system": tab["system"], "paper_percent": paper_mean(args.scenario, objects),
           "wall_time_s": round(time.time() - t0, 1), "imported": imported, "skipped": skipped,
           **({"records": records} if records else {})}
    if out is not None:
        write_json_atomic(out / f"eval_{args.scenario}.json", doc)
        write_text_atomic(out / f"eval_{args.scenario}.md", object_table_md(doc) + "\n")
    if args.json:
        print(json_text(doc, indent=None))
        return 0
    pm = doc["paper_percent"]
    print(f"{args.scenario} ({tab['system']}), {args.trials} throws per object: success {tab['avg']:.1f} % "
          + (f"(paper {pm:.1f} % over the same objects)" if pm is not None else "(no paper figure for these objects)"))
    print(object_table_md(doc))
    return 0


def object_table_md(doc: dict) -> str:
    """The per-object table of ``eval catch`` (Markdown): success, the paper's, failure reasons."""
    from warpcatch.tasks.catch import FAILURES

    reasons = [f for f in FAILURES[1:]]
    src = {m["name"]: Path(m["file"]).name for m in doc.get("imported", [])}
    head = ["object", "success %", "paper %", *reasons, "source"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for ob, v in doc["per_object_percent"].items():
        f = doc["failures_per_object"].get(ob, {})
        paper = paper_value(doc["scenario"], ob)
        rows.append("| " + " | ".join([ob, f"{v:.0f}", "" if paper is None else str(paper),
                                        *[str(f.get(r, 0)) for r in reasons], src.get(ob, "catalog")]) + " |")
    for sk in doc.get("skipped", []):
        rows.append("| " + " | ".join([Path(sk["file"]).name, "-", "", *[""] * len(reasons),
                                        "not imported: " + " ".join(sk["error"].split()).replace("|", "/")]) + " |")
    return "\n".join(rows)


def add_table1_arguments(p: argparse.ArgumentParser) -> None:
    """``warpcatch eval table1``."""
    _common(p, 100)
    _mesh_arguments(p)
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted table in --out: its finished cells (OUT/cells/) are kept")


CELLS = "cells"  # eval table1's finished cells, one file each, written as each ends


def _file_id(path) -> str | None:
    """A checkpoint as a resumed table must find it again: its path and content hash."""
    if path is None:
        return None
    from warpcatch.io_util import sha256_file
    from warpcatch.nets.checkpoint import resolve_path

    p = resolve_path(path, "model.pt")
    return f"{p.resolve()}#{sha256_file(p)[:16]}" if p.is_file() else str(p)


def finished_cells(out: Path, key: dict, cells, resume: bool) -> dict:
    """The cells of an interrupted table in ``out`` (``--resume``), by cell; without ``resume`` a
    folder holding some is refused in one line, and so are cells of another set-up."""
    import json

    folder = out / CELLS
    files = sorted(folder.glob("*.json")) if folder.is_dir() else []
    if not files:
        return {}
    if not resume:
        raise WarpcatchError(f"{out}: holds {len(files)} finished cell(s) of an earlier table; --resume continues "
                             "it (or choose another --out)")
    want, done = {tuple(c) for c in cells}, {}
    for f in files:
        try:
            doc = json.loads(f.read_text())
        except (OSError, ValueError):
            continue  # not a cell (a cell is written atomically): it runs again
        if doc.get("key") != key:
            diff = sorted(k for k in key if (doc.get("key") or {}).get(k) != key[k])
            raise WarpcatchError(f"{f}: a cell of another set-up ({', '.join(diff)} differ); --resume needs the "
                                 "same flags and checkpoints, or choose another --out")
        cell = tuple(doc.get("cell") or ())
        if cell in want:
            done[cell] = doc["result"]
    return done


def table1_main(args) -> int:
    import sys

    from warpcatch.io_util import json_text, prepare_dir

    scenarios = list(SCENARIOS)
    imported, skipped = import_objects(args)
    for sk in skipped:
        print(f"warpcatch: error: {' '.join(sk['error'].split())} (skipped; the other objects run)", file=sys.stderr)
    objects, grasp, gate = _checkpoints(args, scenarios, [m["name"] for m in imported])
    out = prepare_dir(args.out or Path("runs") / "table1")
    cells = [(sc, ob) for sc in scenarios for ob in objects]
    key = {"trials": args.trials, "seed": args.seed, "grasp": _file_id(grasp), "gate": _file_id(gate),
           "without_gate": bool(args.without_gate), "num_envs": args.num_envs}
    done = finished_cells(out, key, cells, args.resume)
    t0 = time.time()

    def keep(cell, result):  # each cell on disk as it ends: an interrupted table keeps it (--resume)
        from warpcatch.io_util import keep_outputs, write_json_atomic

        write_json_atomic(out / CELLS / f"{cell[0]}__{cell[1]}.json", {"key": key, "cell": list(cell),
                                                                       "result": result})
        keep_outputs()

    res = run_cells(cells, args.trials, args.seed, grasp, gate, args.without_gate, shards=args.shards,
                    progress=not args.json, num_envs=args.num_envs, ray=args.ray, done=done, on_cell=keep,
                    desc="eval table1")
    tab = table(res, scenarios, objects)
    meta = {"trials": args.trials, "seed": args.seed, "objects": objects, "grasp": str(grasp),
            "gate": None if gate is None else str(gate), "without_gate": bool(args.without_gate),
            "wall_time_s": round(time.time() - t0, 1), "cells": res, "imported": imported, "skipped": skipped,
            "resumed_cells": len(done)}
    doc = write_outputs(out, tab, objects, meta)
    if args.json:
        print(json_text(doc, indent=None))
        return 0
    print((out / "table1.md").read_text())
    print(f"wrote {out}/table1.csv, table1.md, table1.png, table1.json in {meta['wall_time_s']:.0f} s")
    return 0
