"""Train and evaluate the gating network (paper III-E): ``warpcatch train|eval gate``.

Training: PPO (2 x 256, 4 M steps, as the paper) on the gating task (:mod:`warpcatch.tasks.gate`)
with the gate recipe (:data:`warpcatch.learn.recipes.GATE`), the shipped predictor, quality
network, reaching and grasping policies frozen in the loop.

Evaluation: success rate of the integrated system over ``--episodes`` throws per object (the
``integrated`` scenario of ``warpcatch eval catch``), with the failure reasons.
"""

from __future__ import annotations

import argparse

from warpcatch.errors import WarpcatchError
from warpcatch.learn.grasp import EVAL_SEED
from warpcatch.paths import shipped_checkpoint

DEFAULT_CHECKPOINT = shipped_checkpoint("gate")


class GateEvalWorker:
    """Evaluates the gating network on one object at a time; one per shard process."""

    def __init__(self, policy):
        from warpcatch.policies import load_policy

        self.policy = policy if hasattr(policy, "extra") else load_policy(policy)  # a loaded policy, or its path

    def object(self, name: str, episodes: int, seed: int, num_envs, progress: bool, task_options: dict) -> dict:
        from warpcatch.evaluation.table1 import run_episodes, summarise

        return summarise(run_episodes("gate", self.policy, episodes, seed=seed, num_envs=num_envs, progress=progress,
                                      **{**task_options, "objects": (name,)}))


def evaluate_gate(policy, episodes: int = 50, objects=None, seed: int = EVAL_SEED, progress: bool = False,
                  num_envs: int | None = None, shards: int = 1, **task_options) -> dict:
    """Success of the gating network ``policy`` (a loaded policy, or its path) per object, each
    object its own batch of worlds seeded ``seed`` (the same throws whatever ``shards``: the
    objects are spread over that many processes)."""
    from tqdm import tqdm

    from warpcatch.tasks.reach import TRAINING_OBJECTS

    names = list(objects or TRAINING_OBJECTS)
    path = str(getattr(policy, "path", policy))
    per = {}
    if shards <= 1 or len(names) == 1:
        w = GateEvalWorker(policy)
        for name in names:
            per[name] = w.object(name, episodes, seed, num_envs, progress, task_options)
    else:
        from warpcatch.sim.shards import ShardPool

        bar = tqdm(total=len(names), desc="eval gate", unit="object", disable=not progress)
        with ShardPool("warpcatch.learn.gate:GateEvalWorker", [{"policy": path}] * min(shards, len(names))) as pool:
            n = pool.nshard
            for i in range(0, len(names), n):
                part = names[i:i + n]
                pad = part + [part[-1]] * (n - len(part))
                res = pool.call("object", per_shard=[(nm, episodes, seed, num_envs, False, task_options) for nm in pad])
                per.update(zip(part, res))
                bar.update(len(part))
        bar.close()
    return {"success_rate": sum(p["success_rate"] for p in per.values()) / len(per), "per_object": per,
            "episodes_per_object": int(episodes), "eval_seed": int(seed)}


def switch_duration(w_g, dt: float, low: float = 0.1, high: float = 0.9):
    """Seconds from the last step with ``w_g < low`` before ``w_g`` first exceeds ``high`` to that
    step (the blend's hand-over); None when it never goes from below ``low`` to above ``high``."""
    import numpy as np

    w_g = np.asarray(w_g, np.float64)
    lo = np.flatnonzero(w_g < low)
    if not lo.size:
        return None
    hi = np.flatnonzero((w_g > high) & (np.arange(len(w_g)) > lo[0]))
    if not hi.size:
        return None
    return float((hi[0] - lo[lo < hi[0]][-1]) * dt)


def gating_traces(policy, trials: int = 16, objects=None, seed: int = 900_101, **task_options) -> dict:
    """Fig. 10's data: per trial and control step, the gating weight w_g and the hand-object
    distance (grasp centre to object centre), over ``trials`` throws spread over ``objects``; and
    each trial's switch duration (:func:`switch_duration`: w_g from below 0.1 to above 0.9; ours,
    the paper reports a mean of 0.15 s without saying how it is measured)."""
    import numpy as np

    from warpcatch.tasks.reach import TRAINING_OBJECTS
    from warpcatch.tasks.registry import make_task

    objects = tuple(objects or TRAINING_OBJECTS)
    task = make_task("gate", int(trials), seed=seed, **{**task_options, "objects": objects})
    task.world_objects = np.arange(task.num_envs) % len(objects)
    obs = task.reset(seed=seed)
    w, d = [], []
    success = np.zeros(task.num_envs, bool)
    for _ in range(task.max_episode_steps):
        r = task.step(policy(obs))
        w.append(r.info["w_g"])
        d.append(r.info["hand_object_distance"])
        success |= r.success
        obs = r.obs
        if r.done.all():
            break
    task.close()
    w, d = np.asarray(w).T, np.asarray(d).T  # (trials, steps)
    durations = [switch_duration(row, task.dt) for row in w]
    done = [x for x in durations if x is not None]
    return {"w_g": w, "distance": d, "success": success, "objects": [objects[i % len(objects)] for i in range(len(w))],
            "dt": task.dt, "switch_duration_s": durations,
            "mean_switch_duration_s": float(np.mean(done)) if done else None}


def gating_figure(path, traces: dict) -> None:
    """Fig. 10: w_g against the hand-object distance, one line per trial (caught: coloured)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    for wg, dist, ok in zip(traces["w_g"], traces["distance"], traces["success"]):
        ax.plot(dist, wg, color="tab:blue" if ok else "0.6", lw=1.2 if ok else 0.8, alpha=0.9 if ok else 0.6)
    m = traces["mean_switch_duration_s"]
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel("hand-object distance (m)")
    ax.set_ylabel("gating weight $w_g$")
    ax.set_title(f"gating weights, {len(traces['w_g'])} throws (blue: caught); mean switch "
                 + (f"{m:.2f} s" if m is not None else "n/a"), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def add_train_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.learn.recipes import add_train_command_arguments

    add_train_command_arguments(p, "gate", "the gating network")


def train_main(args) -> int:
    from warpcatch.learn.recipes import train_command

    return train_command(args, "gate", lambda policy, tr: evaluate_gate(
        policy, episodes=tr.run.eval_episodes, **own_episode(tr.task_options)))


def own_episode(task_config: dict) -> dict:
    """The gate's evaluation episode: its training task's, less the objects and the scenario
    settings (``table1.SCENARIO_KEYS``: noise, perturbation; ``TRAINING_KEYS``: a noise mix, the
    robustness randomisation),
    as the grasping policy's own evaluation; Table I's scenarios evaluate those."""
    from warpcatch.evaluation.table1 import without_scenario

    return without_scenario(task_config, ("objects",))


def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.configs import SEED_MAX, int_flag

    p.add_argument("--checkpoint", default=None, help=f"gating network (default {DEFAULT_CHECKPOINT})")
    p.add_argument("--objects", default="train",
                   help="train, test, family, all (train + test), or a comma-separated list of names")
    from warpcatch.assets.objects import add_catalog_argument

    add_catalog_argument(p)
    p.add_argument("--episodes", type=int_flag(1, 100_000), default=50, help="throws per object (default 50)")
    # the flags eval grasp has, with its meanings
    p.add_argument("--seed", type=int_flag(0, SEED_MAX), default=EVAL_SEED,
                   help=f"evaluation seed (default {EVAL_SEED})")
    p.add_argument("--num-envs", type=int_flag(1, 100_000), default=None, help="worlds at once")
    p.add_argument("--shards", type=int_flag(1, 64), default=2, help="processes (default 2)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", default=None, help="folder for Fig. 10 (gating_weights.png) and gate_eval.json")
    p.add_argument("--figure-trials", type=int_flag(1, 4096), default=16,
                   help="throws drawn in Fig. 10 (default 16, over the training objects)")


def eval_main(args) -> int:
    from warpcatch.assets.objects import load_catalog
    from warpcatch.io_util import json_text
    from warpcatch.policies import load_policy

    objects = load_catalog().select(args.objects)
    policy = load_policy(args.checkpoint or DEFAULT_CHECKPOINT)
    if policy.extra.get("task") != "gate":
        raise WarpcatchError(f"{policy.path}: a policy for task {policy.extra.get('task')!r}, not the gate task")
    opts = own_episode(policy.extra.get("task_config"))
    out = None
    if args.out:
        from warpcatch.io_util import prepare_dir

        out = prepare_dir(args.out)
    res = evaluate_gate(policy, episodes=args.episodes, objects=objects, seed=args.seed, num_envs=args.num_envs,
                        shards=args.shards, progress=not args.json, **opts)
    res["checkpoint"] = str(policy.path)
    if out is not None:
        from warpcatch.io_util import write_json_atomic

        tr = gating_traces(policy, trials=args.figure_trials, **opts)
        gating_figure(out / "gating_weights.png", tr)
        res["figure"] = {"path": str(out / "gating_weights.png"), "trials": len(tr["w_g"]),
                         "caught": int(tr["success"].sum()), "mean_switch_duration_s": tr["mean_switch_duration_s"],
                         "switch_duration_s": tr["switch_duration_s"],
                         "w_g_range": [float(tr["w_g"].min()), float(tr["w_g"].max())]}
        write_json_atomic(out / "gate_eval.json", res)
    if args.json:
        print(json_text(res, indent=None))
        return 0
    print(f"gating network {policy.path}: success {res['success_rate']:.3f}")
    for name, r in res["per_object"].items():
        print(f"  {name:14s} {r['success_rate']:.3f}  {r['failures']}")
    return 0
