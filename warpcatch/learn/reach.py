"""Train and evaluate the reaching policy (paper III-C): ``warpcatch train|eval reach``.

Training: PPO (:mod:`warpcatch.learn.ppo`) on the reaching task over
``warpcatch.make_vec_env("reach", ...)``, 2x256 policy and value networks, 4 M steps.

Evaluation: success rate over N fixed object poses drawn with :data:`EVAL_SEED` (training
tasks are seeded from the training seed, 0 by default, plus per-shard offsets, so the
continuous evaluation poses are not training poses). An episode succeeds when, at some
control step within 1.0 s, the mean key-point distance, -u_n.v_a > 0.9 and (with a major
axis) |u_x.v_x| > 0.9 all hold at once. The distance part is reported two ways, because the
hand's 16 key-points spread over palm and fingers and cannot all be within 3 cm of one point:

* ``success_rate``: mean key-point distance < floor + 3 cm, where the floor
  (``keypoint_distance_floor_m``, ~8.6 cm) is the smallest mean distance of the open hand's
  key-points to any single point (their geometric median, Weiszfeld's algorithm);
* ``success_rate_literal``: the paper's criterion read literally, mean distance < 3 cm,
  which no policy can meet with this hand (it stays 0).

Training set-up and why (measured on the 2-core development machine; the runs named are
in the closing note of issue 4):

* 512 worlds in 2 simulator shards (one process per core); PPO with ``n_steps=32`` (16 384
  samples a rollout), minibatches of 2048 and 10 epochs (80 gradient steps a rollout: with
  5 epochs of 4096, 20 a rollout, 4 M steps are only ~5 000 gradient steps). Torch runs one
  thread while the shards step and two during the update, when the shards wait (two threads
  next to two busy shards made both ~4x slower). ~3.5-4.3 k steps/s overall.
* Reward: eq. 2 with its terms weighted ``REWARD_WEIGHTS`` = (10, 1, 2) and
  ``TERMINATION_PENALTY`` = 50 subtracted on a terminating step (``--reward-weights``,
  ``--termination-penalty``; 1,1,1 and 0 are eq. 2 exactly). Why, in the order found:

  - eq. 2's plain sum: the distance (metres) is small beside the two unit-range orientation
    terms. On the poses before the time check, the scripted reference below scores ~105
    return per episode at gain 6/s (0.86 success) and ~105 at gain 1.5/s (0.48 success), so
    the return hardly tells a reach from a near miss; PPO learnt to turn the palm and stop ~0.1 m short (success 0.00 after
    0.65 M steps, return 87).
  - distance weighted 10: success rose from the first 0.2 M steps; the failures left were
    cylinders aligned to 0.8-0.9 (criterion 0.9) with the key-points within 3 mm of their
    floor. With the alignment weighted 2 it was no longer the main fault (33 % of the
    failures, against 93 %); (10, 3, 3) instead let the ball's distance slip (ball 0.81).
  - With the distance weighted, a step's reward is negative until the hand is near the
    target, so ending the episode early pays: the share of episodes ended by a singularity
    grew during training (to 19 %) and training success fell after its peak (0.95 at 1.5 M
    steps to 0.89 at 1.9 M). The penalty makes a termination cost more than any remaining episode
    could lose. (A constant per-step bonus instead made the value depend on the unobserved
    time left: success 0.2.)
* The IK's null-space posture term (``ik_nullspace_gain`` = 2/s, a task setting): the
  arm's redundant joint motion, which the policy cannot see, drifted towards singularities
  while the hand hovered; the term halves those terminations for a policy trained without
  it (19 % -> 10.5 %). With this term and no penalty (``--termination-penalty 0``) a run
  reached 0.995 on 1,000 held-out poses at 2.1 M steps but 0.978 at 4 M (ball 0.94), against
  0.995 at 4 M for the shipped run with both.
* Learning rate 3e-4 decaying linearly to 0 (``lr_schedule``): at a constant rate the
  training success peaked at 0.93 at 1.4 M steps and fell to 0.87 by 1.9 M.
* Observation: S_r, with the relative target rotation given both as the paper's quaternion
  and as its rotation matrix (``observe_rotation_matrix``, 19 floats). The quaternion's sign
  is canonical (w >= 0), so targets turned ~180 deg from the palm sit on both sides of a jump,
  and the palm axis to align with is quadratic in it; with the matrix the cylinders'
  alignment is linear in the input. At 1.5 M steps training success 0.82 against 0.61 without
  (both before the time check of the targets and with the distance weighted 10 alone).
* Exploration noise: ``log_std_init=-0.5`` (std 0.6).
* A scripted proportional controller towards the geometrically ideal pre-catch pose (key-point
  median on the target, palm normal -v_a, palm axis along the object's axis; gain 6/s)
  is the feasibility reference: ``warpcatch eval reach --scripted`` (:class:`ScriptedReach`,
  which reads the task's privileged state; a reference, not a policy).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from warpcatch.errors import WarpcatchError
from warpcatch.geometry import mat_to_rotvec, quat_to_mat

EVAL_SEED = 900_001
# training weights of eq. 2's distance, orientation and alignment terms (see the module docstring)
REWARD_WEIGHTS = (10.0, 1.0, 2.0)
TERMINATION_PENALTY = 50.0  # on the step that terminates (singularity, joint position/torque limit)
DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[2] / "checkpoints" / "reach"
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
def _toml_overrides(path) -> dict:
    from warpcatch.io_util import load_toml

    p = Path(path)
    doc = load_toml(p)
    bad = sorted(set(doc) - {"ppo", "task"})
    if bad:
        raise WarpcatchError(f"{p}: unknown section(s) {', '.join(bad)}; use [ppo] and [task]")
    return doc


def add_train_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.learn.ppo import PPOConfig

    d = PPOConfig()
    p.add_argument("--steps", type=int, default=d.total_steps, help="total environment steps (default 4M, paper)")
    p.add_argument("--num-envs", type=int, default=512, help="worlds in all (default 512)")
    p.add_argument("--shards", type=int, default=2, help="simulator processes the worlds are split over (default 2)")
    p.add_argument("--out", default="runs/reach", help="output folder (checkpoints, logs, curve)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reward-weights", default=",".join(f"{w:g}" for w in REWARD_WEIGHTS), metavar="D,O,A",
                   help="weights of eq. 2's distance, orientation and alignment terms (default "
                        f"{','.join(f'{w:g}' for w in REWARD_WEIGHTS)}; 1,1,1 = eq. 2 exactly); "
                        "a [task] reward_weights in --config overrides it")
    p.add_argument("--termination-penalty", type=float, default=TERMINATION_PENALTY, metavar="P",
                   help=f"subtracted from the reward of a step that terminates (default {TERMINATION_PENALTY:g}; "
                        "0 = eq. 2 exactly); a [task] termination_penalty in --config overrides it")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true", default=None, help="resume from OUT/last.pt (automatic when it exists)")
    g.add_argument("--no-resume", dest="resume", action="store_false", help="start afresh even if OUT has a checkpoint")
    p.add_argument("--n-steps", type=int, default=d.n_steps, help="rollout steps per world")
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--epochs", type=int, default=d.n_epochs)
    p.add_argument("--lr", type=float, default=d.learning_rate)
    p.add_argument("--checkpoint-every", type=int, default=d.checkpoint_every, help="steps between checkpoints")
    p.add_argument("--torch-threads", type=int, default=d.torch_threads)
    p.add_argument("--eval-episodes", type=int, default=200, help="final evaluation episodes (0: none)")
    p.add_argument("--config", help="TOML file with [ppo] and [task] tables overriding the defaults")
    p.add_argument("--stop-after", type=int, default=None, help=argparse.SUPPRESS)  # simulate an interruption
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _reward_weights(text: str) -> tuple:
    try:
        w = tuple(float(x) for x in str(text).split(","))
    except ValueError:
        w = ()
    if len(w) != 3 or not all(math.isfinite(x) and x >= 0 for x in w) or not any(w):
        raise WarpcatchError(f"--reward-weights {text!r}: expected three non-negative numbers D,O,A, e.g. 10,3,3")
    return w


def train_main(args) -> int:
    from warpcatch.learn.ppo import PPOConfig, train_ppo
    from warpcatch.tasks.registry import make_config
    from warpcatch.vec_env import make_vec_env

    doc = _toml_overrides(args.config) if args.config else {}
    ppo_over = dict(doc.get("ppo", {}))
    task_over = dict(doc.get("task", {}))
    if "reward_weights" not in task_over:
        task_over["reward_weights"] = _reward_weights(args.reward_weights)
    if "termination_penalty" not in task_over:
        if not (math.isfinite(args.termination_penalty) and args.termination_penalty >= 0):
            raise WarpcatchError(f"--termination-penalty must be a finite number >= 0, not {args.termination_penalty}")
        task_over["termination_penalty"] = float(args.termination_penalty)
    ppo_fields = {f.name for f in dataclasses.fields(PPOConfig)}
    bad = sorted(set(ppo_over) - ppo_fields)
    if bad:
        raise WarpcatchError(f"{args.config}: unknown [ppo] option(s) {', '.join(bad)}")
    ppo_over.update(total_steps=args.steps, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=args.epochs,
                    learning_rate=args.lr, checkpoint_every=args.checkpoint_every, torch_threads=args.torch_threads)
    ppo_over = {k: tuple(v) if isinstance(v, list) else v for k, v in ppo_over.items()}
    cfg = dataclasses.replace(PPOConfig(), **ppo_over)
    task_cfg = make_config("reach", **task_over)
    if args.num_envs < 1 or args.shards < 1:
        raise WarpcatchError("--num-envs and --shards must be >= 1")
    if (args.n_steps * args.num_envs) % args.batch_size and args.batch_size > args.n_steps * args.num_envs:
        raise WarpcatchError(f"--batch-size {args.batch_size} is larger than a rollout ({args.n_steps * args.num_envs})")

    def make_env():
        return make_vec_env("reach", args.num_envs, seed=args.seed, shards=args.shards, **task_over)

    def evaluate(policy):
        return evaluate_reach(policy, episodes=args.eval_episodes, **task_over)

    summary = train_ppo(make_env=make_env, cfg=cfg, out_dir=args.out, task="reach", task_config=task_cfg,
                        seed=args.seed, resume=args.resume, stop_after_steps=args.stop_after,
                        evaluate=evaluate if args.eval_episodes > 0 else None, progress=not args.no_progress,
                        run_info={"num_envs": args.num_envs, "shards": args.shards})
    print(json.dumps(summary, indent=2, default=str))
    return 0


# --- CLI: eval ----------------------------------------------------------------------------
def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--episodes", type=int, default=100, help="fixed object poses (default 100)")
    p.add_argument("--checkpoint", default=None, help=f"policy checkpoint or folder (default {DEFAULT_CHECKPOINT})")
    p.add_argument("--seed", type=int, default=EVAL_SEED, help=f"evaluation seed (default {EVAL_SEED}, not a training seed)")
    p.add_argument("--num-envs", type=int, default=None, help="worlds evaluated at once (default min(episodes, 256))")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--scripted", action="store_true",
                   help="evaluate the scripted reference controller (privileged state) instead of a checkpoint")
    p.add_argument("--task", action="append", default=[], metavar="KEY=VALUE",
                   help="a reach task setting for this evaluation, VALUE in TOML syntax "
                        "(e.g. --task workspace_travel_time=inf); repeatable")


def _task_settings(items) -> dict:
    import tomllib

    from warpcatch.tasks.registry import make_config

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise WarpcatchError(f"--task {item!r}: expected KEY=VALUE")
        try:
            out[key.strip()] = tomllib.loads(f"v = {value.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            raise WarpcatchError(f"--task {item!r}: {value!r} is not a TOML value (quote strings)") from None
    make_config("reach", **out)  # unknown keys: one clear error now
    return out


def eval_main(args) -> int:
    from warpcatch.learn.ppo import load_policy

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
        task_cfg = dict(policy.extra.get("task_config") or {})
        from warpcatch.tasks.reach import ReachConfig

        fields = {f.name for f in dataclasses.fields(ReachConfig)}
        # evaluate under the task settings the policy was trained with (not the sampler's throw)
        opts = {k: (tuple(v) if isinstance(v, list) else v) for k, v in task_cfg.items() if k in fields and k != "throw"}
        opts.update(settings)
        res = evaluate_reach(policy, episodes=args.episodes, seed=args.seed, num_envs=args.num_envs,
                             progress=not args.json, **opts)
        res["checkpoint"] = str(policy.path)
        res["checkpoint_steps"] = policy.manifest.get("steps")
        label = f"reach policy {policy.path} ({res['checkpoint_steps']} steps)"
    res["task_settings"] = settings
    if args.json:
        print(json.dumps(res, default=str))
        return 0
    print(f"{label}, {res['episodes']} fixed poses, seed {res['eval_seed']}")
    print(f"  success rate (mean key-point distance < floor {res['keypoint_distance_floor_m'] * 100:.1f} cm + 3 cm, "
          f"-u_n.v_a > 0.9, |u_x.v_x| > 0.9, within {res['success_time_s']:.1f} s): {res['success_rate']:.3f}")
    print(f"  success rate, literal criterion (< 3 cm; impossible for this hand's key-points): {res['success_rate_literal']:.3f}")
    for name, r in res["per_object"].items():
        print(f"    {name:10s} {r['episodes']:4d} episodes  success {r['success_rate']:.3f}  literal {r['success_rate_literal']:.3f}")
    print(f"  mean closest key-point distance {res['mean_min_keypoint_distance_m'] * 100:.1f} cm; "
          f"terminated early {res['terminated_rate']:.3f}")
    print(f"  note: {CRITERION_NOTE}")
    return 0

