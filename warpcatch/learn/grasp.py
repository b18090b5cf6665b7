"""Train and evaluate the grasping policy (paper III-D): ``warpcatch train|eval grasp``.

Training: PPO (:mod:`warpcatch.learn.ppo`, 2 x 256, 4 M steps, as in the paper) on the catching
task (:mod:`warpcatch.tasks.catch`, ``after_switch = "agent"``) with the grasp recipe
(:data:`warpcatch.learn.recipes.GRASP`), the shipped predictor, quality network and reaching
policy frozen in the loop.

Evaluation: success rate with the hard switch over ``--episodes`` throws per object (seeded
with :data:`EVAL_SEED`, not a training seed), per object and on average, with the failure
reasons of :data:`warpcatch.tasks.catch.FAILURES`; the preparation time T fixed
(``--switch-time``) or uniform in a range (``--switch-time-range``, default the paper's
[0.05, 0.20] s of its Table I). Beside the policy, two baselines on the same throws: the
reaching policy with the fingers closing on a fixed schedule at the switch (``scripted``) and
no grasp at all (``none``).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from warpcatch.errors import WarpcatchError
from warpcatch.paths import shipped_checkpoint

EVAL_SEED = 900_001
DEFAULT_CHECKPOINT = shipped_checkpoint("grasp")
MODES = ("agent", "scripted", "none")


def evaluate_grasp(policy_path, episodes: int = 50, objects=None, switch_time=None, seed: int = EVAL_SEED,
                   num_envs: int | None = None, baselines: bool = True, progress: bool = False,
                   shards: int = 1) -> dict:
    """Success of the grasping policy at ``policy_path`` after the hard switch, per object (each
    in its own batch of worlds: a mesh object needs a scene of its own), beside the
    scripted-grasp and no-grasp baselines on the same throws; cells spread over ``shards``."""
    from warpcatch.evaluation.table1 import run_cells
    from warpcatch.tasks.reach import TRAINING_OBJECTS

    objects = list(objects or TRAINING_OBJECTS)
    st = (0.05, 0.20) if switch_time is None else switch_time
    st = (float(st), float(st)) if np.ndim(st) == 0 else tuple(float(x) for x in st)
    modes = [("policy", "agent")] + ([("scripted", "scripted"), ("none", "none")] if baselines else [])
    t0 = time.time()
    cells = [("switch-random", ob, mode, st) for _, mode in modes for ob in objects]
    res = run_cells(cells, episodes, seed, policy_path, None, False, shards=shards, progress=progress,
                    num_envs=num_envs, desc="eval grasp")
    out = {"switch_time_s": list(st), "episodes_per_object": int(episodes), "eval_seed": int(seed),
           "objects": objects}
    for label, mode in modes:
        rows = [r for r, c in zip(res, cells) if c[2] == mode]
        per = {r["object"]: {"success_rate": r["success_rate"], "failures": r["failures"],
                             "mean_switch_time_s": r["mean_switch_time_s"]} for r in rows}
        fails: dict = {}
        for r in rows:
            for k, v in r["failures"].items():
                fails[k] = fails.get(k, 0) + v
        block = {"success_rate": float(np.mean([p["success_rate"] for p in per.values()])), "per_object": per,
                 "failures": fails}
        if label == "policy":
            out.update(block)
        else:
            out.setdefault("baselines", {})[label] = block
    out["wall_time_s"] = round(time.time() - t0, 1)
    return out


# --- CLI ----------------------------------------------------------------------------------------
def add_train_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.learn.recipes import add_train_command_arguments

    add_train_command_arguments(p, "grasp", "the grasping policy")


def train_main(args) -> int:
    from warpcatch.learn.recipes import train_command

    return train_command(args, "grasp", lambda policy, tr: evaluate_grasp(
        policy.path, episodes=tr.run.eval_episodes, baselines=False, shards=tr.run.shards))


def _switch_range(text: str):
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A,B in seconds, got {text!r}") from None
    if not (0.0 <= a <= b <= 2.0) or not all(map(math.isfinite, (a, b))):
        raise argparse.ArgumentTypeError(f"expected 0 <= A <= B <= 2 s, got {text!r}")
    return (a, b)


def _switch_time(text: str) -> float:
    try:
        t = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not (math.isfinite(t) and 0.0 <= t <= 2.0):
        raise argparse.ArgumentTypeError(f"expected 0 <= T <= 2 s, got {text!r}")
    return t


def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.configs import SEED_MAX, int_flag

    p.add_argument("--checkpoint", default=None, help=f"grasping policy (default {DEFAULT_CHECKPOINT})")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--switch-time", type=_switch_time, default=None, help="T in seconds (fixed)")
    g.add_argument("--switch-time-range", type=_switch_range, default=None,
                   help="A,B: T uniform in [A, B] s (default 0.05,0.20, the paper's Table I)")
    p.add_argument("--objects", default="train",
                   help="train, test, family, all (train + test), or a comma-separated list of names")
    from warpcatch.assets.objects import add_catalog_argument

    add_catalog_argument(p)
    p.add_argument("--episodes", type=int_flag(1, 100_000), default=50, help="throws per object (default 50)")
    p.add_argument("--seed", type=int_flag(0, SEED_MAX), default=EVAL_SEED,
                   help=f"evaluation seed (default {EVAL_SEED})")
    p.add_argument("--num-envs", type=int_flag(1, 100_000), default=None, help="worlds at once")
    p.add_argument("--no-baselines", action="store_true", help="skip the scripted-grasp and no-grasp baselines")
    p.add_argument("--shards", type=int_flag(1, 64), default=2, help="processes (default 2)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def eval_main(args) -> int:
    from warpcatch.assets.objects import load_catalog
    from warpcatch.io_util import json_text
    from warpcatch.policies import load_policy

    objects = load_catalog().select(args.objects)
    policy = load_policy(args.checkpoint or DEFAULT_CHECKPOINT)
    if policy.extra.get("task") != "catch":
        raise WarpcatchError(f"{policy.path}: a policy for task {policy.extra.get('task')!r}, not the catching task")
    st = args.switch_time if args.switch_time is not None else args.switch_time_range
    res = evaluate_grasp(policy.path, episodes=args.episodes, objects=objects, switch_time=st, seed=args.seed,
                         num_envs=args.num_envs, baselines=not args.no_baselines, progress=not args.json,
                         shards=args.shards)
    res["checkpoint"] = str(policy.path)
    if args.json:
        print(json_text(res, indent=None))
        return 0
    print(f"grasping policy {policy.path}: T in {res['switch_time_s']} s, {args.episodes} throws per object")
    rows = [("policy", res)] + list(res.get("baselines", {}).items())
    for label, r in rows:
        print(f"  {label:9s} success {r['success_rate']:.3f}  failures {r['failures']}")
    for name, r in res["per_object"].items():
        print(f"    {name:14s} {r['success_rate']:.3f}")
    return 0
