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
from warpcatch.paths import shipped_checkpoint

DEFAULT_CHECKPOINT = shipped_checkpoint("gate")


def evaluate_gate(policy, episodes: int = 50, objects=None, seed: int = 900_001, progress: bool = False,
                  **task_options) -> dict:
    from warpcatch.evaluation.table1 import run_episodes, summarise
    from warpcatch.tasks.reach import TRAINING_OBJECTS

    per = {}
    for name in list(objects or TRAINING_OBJECTS):
        res = run_episodes("gate", policy, episodes, seed=seed, progress=progress, **{**task_options,
                                                                                      "objects": (name,)})
        per[name] = summarise(res)
    return {"success_rate": sum(p["success_rate"] for p in per.values()) / len(per), "per_object": per,
            "episodes_per_object": int(episodes)}


def add_train_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.learn.recipes import add_training_flags, get_recipe

    p.description = "Train the gating network with its recipe (warpcatch/learn/recipes.py)."
    add_training_flags(p, get_recipe("gate"))
    p.add_argument("--out", default="runs/gate", help="output folder (default runs/gate)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true", default=None, help="resume from OUT/last.pt")
    g.add_argument("--no-resume", dest="resume", action="store_false", help="start afresh")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def train_main(args) -> int:
    from warpcatch.io_util import json_text
    from warpcatch.learn.ppo import train_ppo
    from warpcatch.learn.recipes import get_recipe, resolve_training
    from warpcatch.vec_env import make_vec_env

    recipe = get_recipe("gate")
    tr = resolve_training(recipe, args)
    run = tr.run

    def make_env():
        return make_vec_env("gate", run.num_envs, seed=run.seed, shards=run.shards, **tr.task_options)

    def evaluate(policy):
        return evaluate_gate(policy, episodes=run.eval_episodes,
                             **{k: v for k, v in tr.task_options.items() if k != "objects"})

    summary = train_ppo(make_env=make_env, cfg=tr.ppo, out_dir=args.out, task="gate", task_config=tr.task_config,
                        seed=run.seed, resume=args.resume, evaluate=evaluate if run.eval_episodes > 0 else None,
                        progress=not args.no_progress,
                        run_info={"num_envs": run.num_envs, "shards": run.shards, "run": run,
                                  "recipe": recipe.describe()})
    print(json_text(summary))
    return 0


def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.configs import int_flag

    p.add_argument("--checkpoint", default=None, help=f"gating network (default {DEFAULT_CHECKPOINT})")
    p.add_argument("--objects", default="train", help="train, test, all, or a comma-separated list of names")
    p.add_argument("--episodes", type=int_flag(1, 100_000), default=50, help="throws per object (default 50)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def eval_main(args) -> int:
    from warpcatch.io_util import json_text
    from warpcatch.learn.grasp import object_list
    from warpcatch.policies import load_policy

    objects = object_list(args.objects)
    policy = load_policy(args.checkpoint or DEFAULT_CHECKPOINT)
    if policy.extra.get("task") != "gate":
        raise WarpcatchError(f"{policy.path}: a policy for task {policy.extra.get('task')!r}, not the gate task")
    opts = {k: v for k, v in (policy.extra.get("task_config") or {}).items() if k != "objects"}
    res = evaluate_gate(policy, episodes=args.episodes, objects=objects, progress=not args.json, **opts)
    res["checkpoint"] = str(policy.path)
    if args.json:
        print(json_text(res, indent=None))
        return 0
    print(f"gating network {policy.path}: success {res['success_rate']:.3f}")
    for name, r in res["per_object"].items():
        print(f"  {name:14s} {r['success_rate']:.3f}  {r['failures']}")
    return 0
