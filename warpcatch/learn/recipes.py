"""Training recipes: how each trainable module is trained, as registered objects.

A task's config holds the paper's defaults (``make_task("reach")`` is eq. 2 exactly); a
recipe says what ``warpcatch train TASK`` changes and why: the PPO settings, the run (worlds,
shards, seed, final evaluation) and each task override with the reason it was measured to be
needed. The checkpoint's manifest records the recipe in full beside the resolved configs.

Values are layered, each layer winning over the one before: the config defaults, the recipe,
the ``--config`` TOML file (tables ``[ppo]``, ``[run]``, ``[task]``), then the flags typed on
the command line (:func:`resolve_training`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from warpcatch.configs import (
    SEED_MAX,
    Config,
    flag_layer,
    from_dict,
    parse_assignments,
    resolve,
    spec,
    to_dict,
    toml_tables,
)
from warpcatch.errors import WarpcatchError
from warpcatch.learn.ppo import PPOConfig


@dataclasses.dataclass(frozen=True)
class RunConfig(Config):
    """What a training run needs besides PPO and the task: worlds, shards, seed, evaluation."""

    num_envs: int = spec(512, lo=1, hi=65536, help="worlds in all")
    shards: int = spec(2, lo=1, hi=64, help="simulator processes the worlds are split over")
    seed: int = spec(0, lo=0, hi=SEED_MAX, help="training seed")
    eval_episodes: int = spec(200, lo=0, hi=100_000, help="final evaluation episodes (0: none)")

    def check(self):
        if self.num_envs % self.shards:
            return "num_envs", f"must split evenly over {self.shards} shards"
        return None


@dataclasses.dataclass(frozen=True)
class Override:
    """One task setting a recipe changes from the paper's default, and why."""

    key: str
    value: Any
    reason: str


@dataclasses.dataclass(frozen=True)
class Phase:
    """One early phase of a training curriculum: until ``until`` x the run's total steps the task
    runs with ``overrides`` instead of the recipe's values of those settings (only settings a task
    reads afresh at each reset: its ``curriculum_keys``). After the last phase the task is the
    recipe's, which is what the policy's manifest records and what its evaluations run."""

    until: float
    overrides: tuple[Override, ...]
    reason: str

    def settings(self) -> dict:
        return {o.key: o.value for o in self.overrides}


@dataclasses.dataclass(frozen=True)
class PPORecipe:
    """PPO settings + run + task overrides of one trainable task, and its curriculum."""

    task: str
    ppo: PPOConfig
    run: RunConfig
    task_overrides: tuple[Override, ...]
    notes: str  # where the history of the choices lives
    curriculum: tuple[Phase, ...] = ()

    def task_options(self) -> dict:
        return {o.key: o.value for o in self.task_overrides}

    def describe(self) -> dict:
        """The recipe as plain data, for the manifest."""
        return {"task": self.task, "ppo": to_dict(self.ppo), "run": to_dict(self.run),
                "task_overrides": [{"key": o.key, "value": to_dict_value(o.value), "reason": o.reason}
                                   for o in self.task_overrides],
                "curriculum": [{"until": ph.until, "settings": {k: to_dict_value(v) for k, v in ph.settings().items()},
                                "reason": ph.reason} for ph in self.curriculum],
                "notes": self.notes}

    def curriculum_steps(self, total_steps: int) -> list[dict]:
        """The curriculum for a run of ``total_steps``: each phase's last step and settings, in
        order (what :func:`warpcatch.learn.ppo.train_ppo` takes)."""
        out, prev = [], 0.0
        for ph in self.curriculum:
            if not prev < ph.until < 1.0:
                raise WarpcatchError(f"recipe {self.task!r}: curriculum phases must end in order inside the run "
                                     f"(0 < until < 1), got {ph.until}")
            prev = ph.until
            out.append({"until_step": int(round(ph.until * total_steps)),
                        "task": {k: to_dict_value(v) for k, v in ph.settings().items()}})
        return out


def to_dict_value(v):
    return list(v) if isinstance(v, tuple) else v


REACH = PPORecipe(
    task="reach",
    ppo=PPOConfig(total_steps=4_000_000, n_steps=32, batch_size=2048, n_epochs=10, learning_rate=3e-4,
                  lr_schedule="linear", net_arch=(256, 256), log_std_init=-0.5, torch_threads=1,
                  torch_threads_update=2),
    run=RunConfig(num_envs=512, shards=2, seed=0, eval_episodes=200),
    task_overrides=(
        Override("reward_weights", (10.0, 1.0, 2.0),
                 "eq. 2's plain sum let PPO turn the palm and stop ~0.1 m short (success 0.00 after 0.65M "
                 "steps): the distance in metres is small beside the two unit-range orientation terms; "
                 "distance x10 made success rise from 0.2M steps, alignment x2 fixed cylinders aligned to "
                 "only 0.8-0.9"),
        Override("termination_penalty", 50.0,
                 "with the distance weighted a step's reward is negative until the hand is near, so ending "
                 "the episode at a singularity paid (19 % of episodes, success falling from 0.95 to 0.89); "
                 "the penalty makes a termination cost more than any remaining episode could lose"),
        Override("ik_nullspace_gain", 2.0,
                 "the arm's redundant joint, which the policy cannot observe, drifted towards singularities "
                 "while the hand hovered; the null-space posture term halves those terminations "
                 "(19 % -> 10.5 %)"),
    ),
    notes="docs/reach.md: what was tried, measured and kept (shipped: success 0.995 on 1,000 held-out poses)",
)

# each episode exact, noise-5 or noise-15 (Table I's sensor noise, drawn per world at its reset),
# seen through the estimator Table I's noise rows use (filter, ballistic fit, flight's end, hand
# model: docs/catch.md); evaluations set their scenario's own observations. Recipe step 13 of the
# fine-tune chain this replaces: Table I's noise rows 58.5 / 14.9 -> 62.3 / 31.9 % with the other rows
# unchanged within a point (docs/catch.md); here in the recipe from the start (``warpcatch train all``)
_MIX_REASON = ("trained on exact observations only, the policies met Table I's noise rows untrained: each "
               "episode drawn exact, noise-5 or noise-15 through Table I's estimator took noise-5 / noise-15 "
               "from 58.5 / 14.9 to 62.3 / 31.9 % with the exact rows unchanged within a point (docs/catch.md, "
               "recipe step 13)")
NOISE_MIX = (
    Override("obs_noise", (0.15, 15.0), _MIX_REASON),
    Override("obs_noise_levels", (0.0, 0.3333333, 1.0), "the mix: exact, noise-5 (1/3 of 15 cm, 15 deg), noise-15"),
    Override("obs_fit", 30, "Table I's noise estimator: a ballistic fit over 30 filtered samples"),
    Override("obs_break", 10, "Table I's noise estimator: the flight's end"),
    Override("obs_hold", 10, "Table I's noise estimator: the hand model"),
    Override("obs_near", 0.12, "Table I's noise estimator: the flight ends within 0.12 m of the grasp centre"),
)

GRASP = PPORecipe(
    task="catch",
    # log_std_init -1.6 (std 0.2; the reach recipe's -0.5 is std 0.6): the policy is a residual on
    # the soft-catch prior, and with std 0.6 the exploration noise alone took the prior's 5 % catches
    # to 0.1-0.3 % over the first 560k steps
    # mask_unused_actions: before the switch (40-55 % of an episode's steps) the agent's action is
    # not executed, so its advantage there is noise to the policy gradient; only the executed
    # samples move the policy (docs/catch.md, recipe step 8)
    # lr_schedule phases: the learning rate decays linearly to 0 within each curriculum phase (below)
    ppo=PPOConfig(total_steps=4_000_000, n_steps=64, batch_size=4096, n_epochs=10, learning_rate=3e-4,
                  lr_schedule="phases", net_arch=(256, 256), log_std_init=-1.6, torch_threads=1,
                  torch_threads_update=2, mask_unused_actions=True),
    run=RunConfig(num_envs=512, shards=2, seed=0, eval_episodes=50),
    task_overrides=(
        Override("soft_catch", "unit",
                 "with eq. 4's velocities as given, r_p = exp(-d) v_h.v_o reached ~7 a step (object 4.5 m/s, "
                 "hand 1.7 m/s) while eq. 3's other terms stay within 1, and it drops to exp(-|v_h|) <= 1 at the "
                 "first contact: PPO learned to sweep the hand along the flight without touching (after 557k "
                 "steps: r_p 5.5 per episode, contact 0.15, success 0.00); as unit vectors r_p is a cosine in "
                 "[-1, 1]"),
        Override("hold_reward", 2.0,
                 "with r_p on unit velocities the contact term stayed flat (0.13 per episode) over 400k steps and "
                 "success at 0.00-0.01: a touch usually sends the object away, and the distance term then costs "
                 "more than flying alongside; a reward for each step the hand holds the object (the success rule's "
                 "instant part) pays for the catch itself; the hand's sides count any contact on a key-point's "
                 "link (a ball pressed into the palm touches it between the palm's key-points)"),
        Override("grasp_prior", "soft_catch",
                 "with the hold reward too, after 1.5M steps success stayed 0.00 (hold 0.15-0.19 a episode) while "
                 "the policy kept flying alongside; a scripted soft catch on S_g's own quantities (move to and "
                 "with the object, close the fingers within 12 cm) catches 11 % of 64 throws, so the policy "
                 "learns a residual on it"),
        Override("catch_x", (0.0, 0.7),
                 "the reaching policy's own targets start at x = 0.25 m, where the catchability ceiling of the "
                 "start pose is ~0.25 (docs/catchability.md): 45 % of the throws had no candidate pose at all; the "
                 "shipped reaching policy reaches 0.88 of targets from x = -0.3 m (eval reach, 256 poses), and with "
                 "candidates from x = 0 the prior alone caught 0.055 of 256 throws against 0.027 (x from 0.25) and "
                 "0.035 (x from -0.3, beside the base, where the forearm is in the way)"),
        Override("catch_radius", 0.95,
                 "with the reaching policy's 0.85 m from the shoulder 15 % of Table I's throws never had a candidate "
                 "pose, so never switched; with 0.95 m 5 % (1.0 m: 2 %, no more catches): measured with the "
                 "previous modules unchanged, 4 objects x 100 throws, switch-0.15 0.453 -> 0.480, integrated "
                 "0.458 -> 0.513 (docs/catch.md, recipe step 9)"),
        Override("episode_time", 1.3,
                 "a throw arrives after ~0.65 s and success needs the last 0.2 s held, so at 1.0 s a late arrival "
                 "(a perturbed throw, slowed and lifted; a catch at the region's far edge) ends as a timeout: "
                 "327 of Table I's 1,800 perturbed throws did; with 1.3 s 11 (the previous modules, unchanged: "
                 "perturbation 15.6 -> 33.1 %, integrated 35.1 -> 37.5 %; docs/catch.md)"),
        Override("prior_close", 1.0,
                 "the prior's fingers close to their full range (the object stops them; the servo's force then "
                 "grows with the remaining error): 0.074 of 256 throws with prior_close_distance 0.2 against 0.055 "
                 "at 0.7 and 0.12 (x from 0)"),
        Override("prior_close_distance", 0.2,
                 "close earlier: the fingers need 0.1-0.2 s to wrap, the object covers 12 cm in ~30 ms (with "
                 "prior_close 1.0, above)"),
        Override("approach", "velocity",
                 "the reaching policy is given the unit velocity as v_a for every object (it learned that input "
                 "on the ball), so the palm faces the arriving object: a still hand facing the arrival velocity "
                 "catches cylinder0 0.27-0.34 (tools/static_catch.py), and with the previous grasping policy and "
                 "gate, unchanged, 18 objects x 50 throws: switch-0.15 0.121 -> 0.169, integrated 0.156 -> 0.192 "
                 "(balls and fruit, which have no axis, unchanged)"),
        Override("reach_servo_gain", 8.0,
                 "before the switch the grasp centre goes to the target by a proportional servo (1/s), the reaching "
                 "policy keeps the rotation: the policy left the grasp centre a median 10-13 cm from the target at "
                 "the switch in the throws that fell, 5 cm in those caught; the recipe-step-10 modules unchanged, "
                 "ball, cylinder0 and mug, 128 throws each, hard switch T = 0.15 s: 0.516 -> 0.664 (gain 3: 0.516, "
                 "5: 0.646, 12: 0.641); integrated, 4 objects x 100: 0.44 -> 0.52 (docs/catch.md, recipe step 11)"),
    *NOISE_MIX,
    ),
    notes="docs/catch.md: the catching episode, the success rule and what the grasp recipe changes",
    curriculum=(
        Phase(2 / 3, (Override("obs_noise_levels", (0.0,), "exact observations only"),),
              "the fine-tune chain this recipe replaces trained 25 M steps on exact observations before its last "
              "3 M on the noise mix (recipe step 13: training success 0.64-0.66 exact, then 0.50-0.52 over the mix; "
              "own evaluation 0.745), while one 12 M-step run on the mix from the start (train all's first full "
              "run, runs/all) trained at 0.43 and scored 0.655 on the same throws; so the chain's order inside one "
              "run: two thirds exact, then the mix, each phase with its own linear learning-rate decay as each of "
              "the chain's runs had (lr_schedule phases; measured by train all's second full run, docs/pipeline.md)"),
    ),
)

GATE = PPORecipe(
    task="gate",
    # the gate's action acts at every step; no curriculum, so one linear decay
    ppo=dataclasses.replace(GRASP.ppo, mask_unused_actions=False, lr_schedule="linear"),
    run=RunConfig(num_envs=512, shards=2, seed=0, eval_episodes=50),
    task_overrides=(
        Override("catch_x", (0.0, 0.7), "as the grasp recipe: the catch region the grasping policy was trained on"),
        Override("catch_radius", 0.95, "as the grasp recipe: the catch region the grasping policy was trained on"),
        Override("episode_time", 1.3, "as the grasp recipe: the episode the grasping policy was trained in"),
        Override("soft_catch", "unit", "as the grasp recipe: R_g the grasping policy was trained on"),
        Override("hold_reward", 2.0, "as the grasp recipe"),
        Override("approach", "velocity", "as the grasp recipe: the reaching the grasping policy was trained with"),
        Override("reach_servo_gain", 8.0, "as the grasp recipe: the reaching the grasping policy was trained with"),
        *NOISE_MIX,
        Override("gate_prior", "switch",
                 "the gate trained from scratch (w_g = (a + 1) / 2) caught 15.4 % of Table I's throws against "
                 "16.2-16.8 % for the hand-coded switch it should improve on, its w_g 0.2-0.5 far from the object "
                 "(Fig. 10: a blend, never a switch); as a residual on the hand-coded switch (w_g = clip(s + a, 0, 1), "
                 "T = 0.15 s) a zero action is that switch, and PPO learns where to leave it"),
    ),
    notes="docs/catch.md: the gating network",
)

RECIPES: dict[str, PPORecipe] = {"reach": REACH, "grasp": GRASP, "gate": GATE}

# --- the paper's modules as written (``--recipe paper``; ``warpcatch train all --recipe paper``) --
# The task configs' defaults are the paper's (eq. 2, eq. 3/4 with the velocities as given, the
# reaching policy moving the hand itself, no grasp prior, the gate blending from scratch); these
# recipes keep only what the paper leaves open and the episode needs: the catch region and the
# episode's length (the same as ours, so the two systems are compared on one episode), and PPO
# settings of a policy trained from scratch (the reach recipe's: std 0.6, every action in the loss,
# one linear decay; no curriculum: the paper trains on exact states)
_PAPER_EPISODE = tuple(o for o in GRASP.task_overrides if o.key in ("catch_x", "catch_radius", "episode_time"))
_PAPER_PPO = dataclasses.replace(GRASP.ppo, log_std_init=REACH.ppo.log_std_init, mask_unused_actions=False,
                                 lr_schedule="linear")
PAPER_RECIPES: dict[str, PPORecipe] = {
    "reach": dataclasses.replace(REACH, task_overrides=(),
                                 notes="the paper's reaching policy: eq. 2 exactly, plain IK"),
    "grasp": dataclasses.replace(GRASP, ppo=_PAPER_PPO, task_overrides=_PAPER_EPISODE, curriculum=(),
                                 notes="the paper's grasping policy: eq. 3/4 as given, no prior, the reaching "
                                       "policy moving the hand itself, the paper's approach vector"),
    "gate": dataclasses.replace(GATE, ppo=_PAPER_PPO, task_overrides=_PAPER_EPISODE,
                                notes="the paper's gating network: w_g = (a + 1) / 2 from scratch, "
                                      "R = w_r R_r + w_g R_g"),
}
# --- the candidate for the next shipped recipe (``--recipe candidate``) -------------------------
# ours plus what the open issues ask of the policies, none of it measured in a full run yet: the
# shipped checkpoints stay ours until a `train all --recipe candidate` run beats them on Table I
# (docs/pipeline.md, "Recipes"); then these overrides move into GRASP and GATE with their figures
_ROBUST = (
    Override("action_latency", (0, 2),
             "issue 29: a robot's commands arrive 0-2 control ticks late (Catch It! trains with a one-step "
             "delay); measured on the shipped system through its robot-facing outputs, one tick of latency costs "
             "12.8 points (eval robot --latency-ticks 1, docs/robot.md); the goal is at most 3"),
    Override("arm_gain_scale", (0.7, 1.3),
             "issue 29: a real arm's servo gains are not the ones assumed (the feed-forward keeps the nominal "
             "kv / kp): each episode's kp and kv times a factor in [0.7, 1.3]"),
)
_TOUCH = (
    Override("observe_touch", True,
             "issue 30: 301 of 522 integrated failures lost a hold (held on two sides, then dropped or slipped); "
             "S_g gets the hand's touching sides, as fingertip or joint-torque sensing gives them"),
)
CANDIDATE_RECIPES: dict[str, PPORecipe] = {
    "reach": REACH,
    "grasp": dataclasses.replace(GRASP, task_overrides=(*GRASP.task_overrides, *_ROBUST, *_TOUCH),
                                 notes=GRASP.notes + "; candidate: + robustness (issue 29) + touch (issue 30)"),
    "gate": dataclasses.replace(GATE, task_overrides=(
        *GATE.task_overrides, *_ROBUST,
        Override("observe_touch", True, "as the grasp recipe: S_g as the grasping policy senses it (GateTask takes "
                                        "it from the grasping policy in any case)")),
        notes=GATE.notes + "; candidate: + robustness (issue 29), touch as the grasping policy"),
}
VARIANTS = {"ours": RECIPES, "paper": PAPER_RECIPES, "candidate": CANDIDATE_RECIPES}


def get_recipe(name: str, variant: str = "ours") -> PPORecipe:
    if variant not in VARIANTS:
        raise WarpcatchError(f"no recipe variant {variant!r}; variants: {', '.join(VARIANTS)}")
    table = VARIANTS[variant]
    if name not in table:
        raise WarpcatchError(f"no training recipe for {name!r}; recipes: {', '.join(sorted(table))}")
    return table[name]


# --- flags and layering, shared by every PPO training command --------------------------------
PPO_FLAGS = {"total_steps": "steps", "n_steps": "n-steps", "batch_size": "batch-size", "n_epochs": "epochs",
             "learning_rate": "lr", "checkpoint_every": "checkpoint-every", "torch_threads": "torch-threads"}
RUN_FLAGS = ("num_envs", "shards", "seed", "eval_episodes")
CONFIG_TABLES = ("ppo", "run", "task")


def add_training_flags(p, recipe: PPORecipe) -> None:
    """The flags of ``warpcatch train TASK``: PPO, run, ``--task KEY=VALUE`` and ``--config``."""
    from warpcatch.configs import add_flags

    add_flags(p, PPOConfig, PPO_FLAGS, prefix="ppo", defaults=recipe.ppo)
    add_flags(p, RunConfig, RUN_FLAGS, prefix="run", defaults=recipe.run)
    p.add_argument("--task", action="append", default=[], metavar="KEY=VALUE",
                   help=f"a {recipe.task} task setting, VALUE in TOML syntax (repeatable; recipe: "
                        + ", ".join(f"{o.key}={to_dict_value(o.value)}" for o in recipe.task_overrides) + ")")
    p.add_argument("--config", help="TOML file with [ppo], [run] and [task] tables (over the recipe, under flags)")
    from warpcatch.assets.robots import add_robot_argument

    add_robot_argument(p, "the robot to train for (the task's robot setting; the frozen modules' defaults are its "
                          "shipped ones, checkpoints/NAME)")


@dataclasses.dataclass(frozen=True)
class Training:
    """A resolved training set-up: what the run uses, and the task options that make its config."""

    ppo: PPOConfig
    run: RunConfig
    task_config: Any
    task_options: dict


def resolve_training(recipe: PPORecipe, args) -> Training:
    """Recipe < ``--config`` TOML < flags, for PPO, run and task settings (one-line errors)."""
    from warpcatch.tasks.registry import config_class

    doc = toml_tables(args.config, CONFIG_TABLES) if getattr(args, "config", None) else {}
    src = f"{args.config}: " if getattr(args, "config", None) else ""
    ppo = resolve(PPOConfig, base=recipe.ppo, layers=[(f"{src}[ppo]", doc.get("ppo")),
                                                      flag_layer(args, PPOConfig, PPO_FLAGS, prefix="ppo")])
    run = resolve(RunConfig, base=recipe.run, layers=[(f"{src}[run]", doc.get("run")),
                                                      flag_layer(args, RunConfig, RUN_FLAGS, prefix="run")])
    flags = parse_assignments(getattr(args, "task", []), "--task")
    if getattr(args, "robot", None):  # --robot NAME (checked by the flag) is --task robot=NAME
        flags["robot"] = args.robot
    cls = config_class(recipe.task)
    task_cfg = resolve(cls, base=from_dict(cls, recipe.task_options(), source=f"recipe {recipe.task!r}"),
                       layers=[(f"{src}[task]", doc.get("task")), (lambda k: f"--task {k}=", flags)])
    rollout = ppo.n_steps * run.num_envs
    if ppo.batch_size > rollout:
        raise WarpcatchError(f"--batch-size {ppo.batch_size} is larger than a rollout of {rollout} samples "
                             f"(--n-steps {ppo.n_steps} x --num-envs {run.num_envs})")
    # plain data (crosses the shard processes' boundary; make_config reads it back exactly)
    return Training(ppo=ppo, run=run, task_config=task_cfg, task_options=to_dict(task_cfg))


# --- the `warpcatch train NAME` command, shared by every PPO module -----------------------------
def add_train_command_arguments(p, name: str, what: str) -> None:
    """The flags of ``warpcatch train NAME``: the recipe's (:func:`add_training_flags`), the output
    folder (default ``runs/NAME``), resuming, and the progress bar. ``what`` names the module."""
    import argparse

    p.description = f"Train {what} with its recipe (warpcatch/learn/recipes.py); flags and --config override it."
    add_training_flags(p, get_recipe(name))
    p.add_argument("--recipe", default="ours", choices=tuple(VARIANTS),
                   help="ours: the recipe above; paper: the paper's module as written, from the task's "
                        "defaults (warpcatch/learn/recipes.py, PAPER_RECIPES; the flags' defaults shown are ours); "
                        "candidate: ours + robustness + touch, the next recipe on trial (CANDIDATE_RECIPES)")
    p.add_argument("--out", default=f"runs/{name}",
                   help=f"output folder (checkpoints, logs, curve; default runs/{name})")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true", default=None,
                   help="resume from OUT/last.pt (automatic when it exists)")
    g.add_argument("--no-resume", dest="resume", action="store_false", help="start afresh even if OUT has a checkpoint")
    p.add_argument("--no-curriculum", action="store_true",
                   help="train on the recipe's final episode from the start (skip the recipe's curriculum phases)")
    p.add_argument("--allow-changed", action="store_true",
                   help="resume even with settings other than the run's (recorded in its manifest)")
    p.add_argument("--init-from", default=None, metavar="CKPT",
                   help="start from this policy's weights and observation normalisation (fine-tuning; "
                        "ignored when resuming)")
    from warpcatch.ray_pool import add_ray_argument

    add_ray_argument(p, "environment shards (one Ray actor per --shards, the same worlds and seeds as local)")
    p.add_argument("--stop-after", type=int, default=None, help=argparse.SUPPRESS)  # simulate an interruption
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def train_command(args, name: str, evaluate=None) -> int:
    """Run ``warpcatch train NAME``: recipe < ``--config`` < flags, PPO over the recipe's task as
    a sharded VecEnv, the final ``evaluate(policy, training)`` into the manifest (when the run asks
    for evaluation episodes), the summary printed as JSON."""
    from warpcatch.io_util import json_text
    from warpcatch.learn.ppo import train_ppo
    from warpcatch.vec_env import make_vec_env

    recipe = get_recipe(name, getattr(args, "recipe", "ours"))
    tr = resolve_training(recipe, args)
    run = tr.run

    ray = getattr(args, "ray", None)
    curriculum = [] if getattr(args, "no_curriculum", False) else recipe.curriculum_steps(tr.ppo.total_steps)

    def make_env():
        return make_vec_env(recipe.task, run.num_envs, seed=run.seed, shards=run.shards, ray=ray, **tr.task_options)

    summary = train_ppo(make_env=make_env, cfg=tr.ppo, out_dir=args.out, task=recipe.task,
                        task_config=tr.task_config, seed=run.seed, resume=args.resume,
                        stop_after_steps=args.stop_after, init_from=getattr(args, "init_from", None),
                        allow_changed=getattr(args, "allow_changed", False),
                        evaluate=(lambda policy: evaluate(policy, tr)) if evaluate and run.eval_episodes > 0 else None,
                        progress=not args.no_progress, name=name, curriculum=curriculum,
                        run_info={"num_envs": run.num_envs, "shards": run.shards, "run": run, "curriculum": curriculum,
                                  "recipe": recipe.describe(), "backend": f"ray ({ray})" if ray else "local"})
    print(json_text(summary))
    return 0
