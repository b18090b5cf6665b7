"""Train and evaluate the reaching policy (paper III-C): ``warpcatch train|eval reach``.

Training: PPO (:mod:`warpcatch.learn.ppo`, 2x256 policy and value networks, 4 M steps, as in
the paper) over ``warpcatch.make_vec_env("reach", ...)`` with the reach recipe
(:data:`warpcatch.learn.recipes.REACH`: 512 worlds in 2 shards, eq. 2's terms weighted
(10, 1, 2), 50 subtracted on a terminating step, the IK's null-space term on): our training
recipe, not the paper's (``--task reward_weights=[1,1,1] --task termination_penalty=0 --task
ik_nullspace_gain=0`` is eq. 2 and the plain IK exactly).

Evaluation: success rate over N fixed object poses drawn with :data:`EVAL_SEED` (training tasks
are seeded from the training seed, 0 by default, plus per-shard offsets, so evaluation poses
are not training poses). An episode succeeds when, at some control step within 1.0 s, the
distance criterion below, -u_n.v_a > 0.9 and (with a major axis) |u_x.v_x| > 0.9 all hold at
once (our criterion; the paper gives none). The distance part is reported two ways, because the
hand's 16 key-points cannot all be within 3 cm of one point: ``success_rate`` counts mean
distance < floor + 3 cm (``keypoint_distance_floor_m``, ~8.6 cm: the open hand's smallest mean
distance to any one point), ``success_rate_literal`` mean distance < 3 cm (it stays 0).

:class:`ScriptedReach` (``warpcatch eval reach --scripted``) is the feasibility reference: a
proportional controller on the task's privileged state, not a policy.

What was tried, measured and kept, and why (the weights, the penalty, the null-space IK term,
the learning-rate schedule, the rotation-matrix observation, the PPO batch sizes):
``docs/reach.md``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from warpcatch.errors import WarpcatchError
from warpcatch.geometry import mat_to_rotvec, quat_to_mat
from warpcatch.paths import shipped_checkpoint

EVAL_SEED = 900_001
DEFAULT_CHECKPOINT = shipped_checkpoint("reach")
CRITERION_NOTE = (
    "success_rate counts mean key-point distance < keypoint_distance_floor_m + 0.03 m (the 16 key-points "
    "spread over palm and fingers, so no pose brings their mean distance to one point below the floor); "
    "success_rate_literal applies the literal < 0.03 m, which this hand cannot meet"
)


def evaluate_reach(policy, episodes: int = 100, seed: int = EVAL_SEED, num_envs: int | None = None,
                   device: str = "cpu", progress: bool = False, **task_options) -> dict:
    """Success rates of ``policy`` (obs -> actions) over ``episodes`` fixed reaching poses.

    ``policy`` may also be a callable ``task -> policy`` marked ``needs_task = True`` (the
    scripted reference), built once the evaluation task exists.
    """
    from tqdm import tqdm

    from warpcatch.tasks.registry import make_task

    episodes = int(episodes)
    if episodes < 1:
        raise WarpcatchError("eval: --episodes must be >= 1")
    n = int(num_envs or min(episodes, 256))
    task = make_task("reach", n, device=device, seed=seed, **task_options)
    cfg = task.cfg
    if getattr(policy, "needs_task", False):
        policy = policy(task)
    want = (getattr(policy, "extra", None) or {}).get("obs_dim")
    if want is not None and int(want) != task.obs_dim:
        raise WarpcatchError(f"eval: the policy takes {want} observations, the reach task gives {task.obs_dim} "
                             "(trained with other task settings)")
    steps = task.success_steps
    if task.max_episode_steps < steps:
        raise WarpcatchError("eval: episode_time must be at least success_time")
    names = list(cfg.objects)
    rec = {k: [] for k in ("floor", "literal", "variant", "min_dist", "orient", "align", "terminated")}
    batches = math.ceil(episodes / n)
    bar = tqdm(total=episodes, desc="eval reach", unit="ep", disable=not progress)
    for b in range(batches):
        obs = task.reset(seed=seed + b)
        variant = task.variant.copy()
        alive = np.ones(n, bool)
        s_floor = np.zeros(n, bool)
        s_lit = np.zeros(n, bool)
        min_dist = np.full(n, np.inf)
        best_orient = np.full(n, -np.inf)
        best_align = np.full(n, -np.inf)
        term = np.zeros(n, bool)
        for _ in range(steps):
            r = task.step(policy(obs))
            terms = r.info["reward_terms"]
            s_floor |= alive & task.success_now(terms, task.success_threshold)
            s_lit |= alive & task.success_now(terms, cfg.success_distance)
            min_dist = np.where(alive, np.minimum(min_dist, -terms[:, 0]), min_dist)
            best_orient = np.where(alive, np.maximum(best_orient, terms[:, 1]), best_orient)
            best_align = np.where(alive, np.maximum(best_align, terms[:, 2]), best_align)
            term |= alive & r.terminated
            alive &= ~r.done
            obs = r.obs
        take = min(n, episodes - b * n)
        for k, v in (("floor", s_floor), ("literal", s_lit), ("variant", variant), ("min_dist", min_dist),
                     ("orient", best_orient), ("align", best_align), ("terminated", term)):
            rec[k].append(v[:take])
        bar.update(take)
    bar.close()
    R = {k: np.concatenate(v) for k, v in rec.items()}
    per_object = {}
    for i, name in enumerate(names):
        m = R["variant"] == i
        if m.any():
            per_object[name] = {"episodes": int(m.sum()), "success_rate": float(R["floor"][m].mean()),
                                "success_rate_literal": float(R["literal"][m].mean())}
    out = {
        "episodes": episodes,
        "success_rate": float(R["floor"].mean()),
        "success_rate_literal": float(R["literal"].mean()),
        "keypoint_distance_floor_m": float(task.keypoint_floor),
        "success_distance_m": float(cfg.success_distance),
        "success_threshold_m": float(task.success_threshold),
        "success_time_s": float(cfg.success_time),
        "criterion": CRITERION_NOTE,
        "eval_seed": int(seed),
        "mean_min_keypoint_distance_m": float(R["min_dist"].mean()),
        "terminated_rate": float(R["terminated"].mean()),
        "per_object": per_object,
    }
    task.close()
    return out


class ScriptedReach:
    """Reference controller: proportional twist towards the ideal pre-catch pose.

    The ideal pose puts the open hand's key-point median on the target, the palm normal
    along -v_a and (objects with a major axis) the palm's major axis along the object's axis
    (the sign nearer the current one). It reads the task's state directly, so it is a
    feasibility reference for the success criterion, not a policy over S_r.
    """

    needs_task = True  # evaluate_reach builds it from the evaluation task

    def __init__(self, task, gain: float = 6.0):
        self.task, self.gain = task, float(gain)
        self.median_local = task.keypoint_median_local

    def __call__(self, obs) -> np.ndarray:
        t = self.task
        v = t.sim.views
        rp = quat_to_mat(v["palm_quat"])
        z = -t.v_approach.numpy().astype(np.float64)
        ax = t.target_axis.copy()
        cur_x = rp[:, :, 0]
        ax[~t.target_has_axis] = cur_x[~t.target_has_axis]
        s = np.where(np.einsum("ij,ij->i", ax, cur_x) < 0, -1.0, 1.0)
        ax = ax * s[:, None]
        x = ax - np.einsum("ij,ij->i", ax, z)[:, None] * z
        x /= np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-9)
        rd = np.stack([x, np.cross(z, x), z], axis=2)
        p_des = t.target_pos - np.einsum("nij,j->ni", rd, self.median_local)
        lin = self.gain * (p_des - v["palm_pos"])
        ang = self.gain * mat_to_rotvec(np.einsum("nij,nkj->nik", rd, rp))
        a = np.concatenate([np.einsum("nji,nj->ni", rp, lin) / t.cfg.max_linear_speed,
                            np.einsum("nji,nj->ni", rp, ang) / t.cfg.max_angular_speed], axis=1)
        return np.clip(a, -1.0, 1.0).astype(np.float32)


# --- CLI: train ---------------------------------------------------------------------------
def add_train_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.learn.recipes import add_train_command_arguments

    add_train_command_arguments(p, "reach", "the reaching policy")


def train_main(args) -> int:
    from warpcatch.learn.recipes import train_command

    return train_command(args, "reach", lambda policy, tr: evaluate_reach(policy, episodes=tr.run.eval_episodes,
                                                                          **tr.task_options))


# --- CLI: eval ----------------------------------------------------------------------------
def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.configs import SEED_MAX, int_flag

    p.add_argument("--episodes", type=int_flag(1, 1_000_000), default=100, help="fixed object poses (default 100)")
    p.add_argument("--checkpoint", default=None, help=f"policy checkpoint or folder (default {DEFAULT_CHECKPOINT})")
    p.add_argument("--seed", type=int_flag(0, SEED_MAX), default=EVAL_SEED,
                   help=f"evaluation seed (default {EVAL_SEED}, not a training seed)")
    p.add_argument("--num-envs", type=int_flag(1, 1_000_000), default=None,
                   help="worlds evaluated at once (default min(episodes, 256))")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--scripted", action="store_true",
                   help="evaluate the scripted reference controller (privileged state) instead of a checkpoint")
    p.add_argument("--task", action="append", default=[], metavar="KEY=VALUE",
                   help="a reach task setting for this evaluation, VALUE in TOML syntax "
                        "(e.g. --task workspace_travel_time=inf); repeatable")


def _task_settings(items) -> dict:
    from warpcatch.configs import from_dict, parse_assignments
    from warpcatch.tasks.registry import config_class

    out = parse_assignments(items, "--task")
    # unknown keys and values the task does not accept: one clear error now, naming the flag
    from_dict(config_class("reach"), out, source=lambda k: f"--task {k}=")
    return out


def eval_main(args) -> int:
    from warpcatch.io_util import json_text
    from warpcatch.policies import load_policy

    settings = _task_settings(args.task)
    if args.scripted:
        res = evaluate_reach(ScriptedReach, episodes=args.episodes, seed=args.seed, num_envs=args.num_envs,
                             progress=not args.json, **settings)
        res["checkpoint"], res["checkpoint_steps"] = None, None
        res["policy"] = "scripted reference (privileged state)"
        label = "scripted reference controller"
    else:
        path = args.checkpoint or DEFAULT_CHECKPOINT
        policy = load_policy(path)
        if policy.extra.get("task") != "reach":
            raise WarpcatchError(f"{policy.path}: a policy for task {policy.extra.get('task')!r}, not 'reach'")
        # evaluate under the task settings the policy was trained with (its manifest's, in full)
        opts = dict(policy.extra.get("task_config") or {})
        opts.update(settings)
        res = evaluate_reach(policy, episodes=args.episodes, seed=args.seed, num_envs=args.num_envs,
                             progress=not args.json, **opts)
        res["checkpoint"] = str(policy.path)
        res["checkpoint_steps"] = policy.manifest.get("steps")
        label = f"reach policy {policy.path} ({res['checkpoint_steps']} steps)"
    res["task_settings"] = settings
    if args.json:
        print(json_text(res, indent=None))
        return 0
    print(f"{label}, {res['episodes']} fixed poses, seed {res['eval_seed']}")
    print(f"  success rate (mean key-point distance < floor {res['keypoint_distance_floor_m'] * 100:.1f} cm + 3 cm, "
          f"-u_n.v_a > 0.9, |u_x.v_x| > 0.9, within {res['success_time_s']:.1f} s): {res['success_rate']:.3f}")
    print("  success rate, literal criterion (< 3 cm; impossible for this hand's key-points): "
          f"{res['success_rate_literal']:.3f}")
    for name, r in res["per_object"].items():
        print(f"    {name:10s} {r['episodes']:4d} episodes  success {r['success_rate']:.3f}  "
              f"literal {r['success_rate_literal']:.3f}")
    print(f"  mean closest key-point distance {res['mean_min_keypoint_distance_m'] * 100:.1f} cm; "
          f"terminated early {res['terminated_rate']:.3f}")
    print(f"  note: {CRITERION_NOTE}")
    return 0

