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
    from warpcatch.learn.recipes import add_train_command_arguments

    add_train_command_arguments(p, "gate", "the gating network")


def train_main(args) -> int:
    from warpcatch.learn.recipes import train_command

    return train_command(args, "gate", lambda policy, tr: evaluate_gate(
        policy, episodes=tr.run.eval_episodes, **{k: v for k, v in tr.task_options.items() if k != "objects"}))


def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.configs import int_flag

    p.add_argument("--checkpoint", default=None, help=f"gating network (default {DEFAULT_CHECKPOINT})")
    p.add_argument("--objects", default="train", help="train, test, all, or a comma-separated list of names")
    from warpcatch.assets.objects import add_catalog_argument

    add_catalog_argument(p)
    p.add_argument("--episodes", type=int_flag(1, 100_000), default=50, help="throws per object (default 50)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def eval_main(args) -> int:
    from warpcatch.assets.objects import load_catalog
    from warpcatch.io_util import json_text
    from warpcatch.policies import load_policy

    objects = load_catalog().select(args.objects)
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
