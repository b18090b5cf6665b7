"""The shared PPO training loop over SB3 (reaching now; grasping and gating reuse it).

:func:`train_ppo` runs SB3's PPO on a :class:`~warpcatch.vec_env.TaskVecEnv` (batched, no
DummyVecEnv) under ``VecNormalize``, and around it does what every training run here must:

* a progress bar (tqdm) over environment steps;
* TensorBoard logs under ``OUT/tb`` (SB3's own scalars plus ``episode/success_rate``,
  ``episode/success_literal``, ``episode/return``, ``episode/length`` and, per reward term of
  the task, ``reward/<term>``: its mean episode sum over the rollout);
* ``OUT/config.json`` (the task + PPO config, seed, command) written before training;
* periodic checkpoints ``OUT/last.pt`` (+ ``last.json``): policy, optimizer, normalisation
  statistics, step count and the learning curve, written atomically every
  ``checkpoint_every`` steps, at the end, and on Ctrl-C;
* resume: when ``OUT/last.pt`` exists (or ``resume=True``) training continues from it,
  counting steps on from where it stopped;
* ``OUT/curve.csv`` and ``OUT/learning_curve.png`` (success and return against steps);
* at the end ``OUT/model.pt`` + ``OUT/model.json``: the deployable policy (weights and
  observation normalisation) with the manifest (command, config, seed, commit, steps, wall
  time, evaluation).

:func:`warpcatch.policies.load_policy` reads ``model.pt`` (or ``last.pt``) back into a
callable ``obs (n, obs_dim) -> actions (n, act_dim)`` without this trainer.
"""

from __future__ import annotations

import collections
import csv
import dataclasses
import io
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from warpcatch.configs import Config, spec
from warpcatch.errors import WarpcatchError
from warpcatch.io_util import atomic_path, write_json_atomic, write_text_atomic
from warpcatch.policies import LAST_NAME, MODEL_NAME, PolicyRunner, activation_class, load_policy

CURVE_FIELDS = ("steps", "wall_time_s", "episodes", "return_mean", "length_mean", "success_rate",
                "success_literal", "steps_per_s")


@dataclasses.dataclass(frozen=True)
class PPOConfig(Config):
    """PPO hyperparameters; network 2x256 and 4 M steps are the paper's (III-C).

    The other values are ours, chosen for the reaching policy on a 2-core machine (the
    reasons: :mod:`warpcatch.learn.recipes` and ``docs/reach.md``).
    """

    total_steps: int = spec(4_000_000, lo=1, help="total environment steps (paper: 4M)")
    n_steps: int = spec(32, lo=1, help="rollout steps per world")  # 512 worlds -> 16 384 samples a rollout
    batch_size: int = spec(2048, lo=2, help="minibatch size")
    n_epochs: int = spec(10, lo=1, help="epochs per rollout")
    learning_rate: float = spec(3e-4, lo=0.0, lo_open=True, hi=1.0, help="initial learning rate")
    lr_schedule: str = spec("linear", choices=("linear", "constant", "phases"),
                            help="linear: decays to 0 at total_steps (across resumes); phases: decays to 0 at "
                                 "the end of each curriculum phase (as linear without a curriculum)")
    gamma: float = spec(0.99, lo=0.0, hi=1.0)
    gae_lambda: float = spec(0.95, lo=0.0, hi=1.0)
    clip_range: float = spec(0.2, lo=0.0, lo_open=True)
    ent_coef: float = spec(0.0, lo=0.0)
    vf_coef: float = spec(0.5, lo=0.0)
    max_grad_norm: float = spec(0.5, lo=0.0, lo_open=True)
    target_kl: float | None = spec(None, lo=0.0, lo_open=True)
    net_arch: tuple = spec((256, 256), lo=1, hi=65536, help="hidden layer sizes (paper: 256,256)")
    activation: str = spec("tanh", choices=("tanh", "relu", "elu"))
    log_std_init: float = spec(-0.5, lo=-20.0, hi=5.0, help="initial log std of the action noise")  # std 0.6
    normalize_obs: bool = True
    normalize_reward: bool = True
    clip_obs: float = spec(10.0, lo=0.0, lo_open=True)
    checkpoint_every: int = spec(200_000, lo=1, help="steps between checkpoints")
    # during rollouts: 2 threads next to two busy simulator shards on 2 cores is 4x slower
    torch_threads: int = spec(1, lo=1, hi=1024, help="torch threads while the simulator steps")
    torch_threads_update: int = spec(2, lo=0, hi=1024, help="torch threads in the update (0: as torch_threads)")
    curve_window: int = spec(2048, lo=1, help="episodes in the moving success / return averages")
    # ours: a sample whose action the task did not execute (the catching task before the switch,
    # VecEnv.last_acted) gets advantage 0, so only executed actions move the policy; the others'
    # advantages are noise to the policy gradient. The advantages of the executed ones are
    # normalised over the whole rollout (SB3's per-minibatch normalisation is then off).
    # The value function still learns from every sample
    mask_unused_actions: bool = spec(False, help="leave actions the task did not execute out of the policy loss")


def _policy_kwargs(cfg: PPOConfig) -> dict:
    arch = [int(x) for x in cfg.net_arch]
    return {"net_arch": {"pi": arch, "vf": list(arch)}, "activation_fn": activation_class(cfg.activation),
            "log_std_init": float(cfg.log_std_init)}


# --- checkpoint payloads --------------------------------------------------------------------
def _rms_tensors(prefix: str, rms) -> dict:
    import torch

    return {f"{prefix}.mean": torch.as_tensor(np.asarray(rms.mean, np.float64)),
            f"{prefix}.var": torch.as_tensor(np.asarray(rms.var, np.float64)),
            f"{prefix}.count": torch.as_tensor(float(rms.count), dtype=torch.float64)}


def _load_rms(rms, sd: dict, prefix: str) -> None:
    rms.mean = sd[f"{prefix}.mean"].numpy().astype(np.float64).reshape(np.shape(rms.mean))
    rms.var = sd[f"{prefix}.var"].numpy().astype(np.float64).reshape(np.shape(rms.var))
    rms.count = float(sd[f"{prefix}.count"])


def _policy_extra(cfg: PPOConfig, venv, obs_dim: int, act_dim: int, task: str, task_config) -> dict:
    from warpcatch.nets.checkpoint import _plain

    space = venv.observation_space
    aspace = venv.action_space
    return {
        "kind": "ppo-policy",
        "task": task,
        "task_config": _plain(task_config),
        "obs_dim": int(obs_dim),
        "act_dim": int(act_dim),
        "obs_low": np.asarray(space.low).tolist(),
        "obs_high": np.asarray(space.high).tolist(),
        "act_low": np.asarray(aspace.low).tolist(),
        "act_high": np.asarray(aspace.high).tolist(),
        "net_arch": [int(x) for x in cfg.net_arch],
        "activation": cfg.activation,
        "log_std_init": float(cfg.log_std_init),
        "normalize_obs": bool(cfg.normalize_obs),
        "clip_obs": float(cfg.clip_obs),
        "norm_epsilon": 1e-8,
    }


# what may differ when a run resumes: how it is shown and how fast it runs, not what it learns
RESUME_FREE = {"command", "resumes", "backend", "checkpoint_every", "torch_threads", "torch_threads_update"}


def _differences(a, b, path: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k in RESUME_FREE:
                continue
            out += _differences(a.get(k), b.get(k), f"{path}.{k}" if path else k)
        return out
    return [] if a == b else [f"{path} (was {a!r}, now {b!r})"]


def resumed_config(state, config_doc: dict, command: str, allow_changed: bool = False) -> dict:
    """The config record of a resumed run: the run's own (from its checkpoint), with this resume
    appended to ``resumes``; a resume whose settings differ from the run's is refused in one line
    (a changed ``--steps`` would bend the learning-rate schedule mid-run) unless ``allow_changed``,
    which records the new settings and what changed."""
    import datetime

    old = dict((state.manifest or {}).get("config") or {})
    diff = _differences(old, config_doc) if old else []
    if not old:  # a checkpoint without its run's config: nothing to compare; this resume's, marked
        old = dict(config_doc, record="the run's first config was not kept in its checkpoint")
    if diff and not allow_changed:
        raise WarpcatchError(f"{state.path}: resuming with other settings than the run's: {'; '.join(diff[:4])}"
                             f"{' ...' if len(diff) > 4 else ''} (the same flags resume it; --allow-changed "
                             "continues with the new ones, --no-resume starts afresh)")
    entry = {"command": command, "steps": int(state.extra.get("num_timesteps", 0)),
             "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")}
    if diff:
        entry["changed"] = diff
    rec = dict(config_doc, command=old.get("command"), resumes=[*old.get("resumes", []), entry]) if diff else \
        dict(old, resumes=[*old.get("resumes", []), entry])
    return rec


def phase_bounds(curriculum: Sequence[dict], total_steps: int) -> list[int]:
    """The last step of each curriculum phase, the run's end last (one bound without a curriculum)."""
    ends = [int(p["until_step"]) for p in curriculum]
    if any(not 0 < b < total_steps for b in ends) or ends != sorted(set(ends)):
        raise WarpcatchError(f"curriculum phases must end in order inside the run's {total_steps} steps, got {ends}")
    return [*ends, int(total_steps)]


def curriculum_phase(bounds: Sequence[int], steps: int) -> int:
    """The phase (0-based; ``len(bounds) - 1`` is the recipe's own task) that step ``steps`` is in."""
    return next((i for i, b in enumerate(bounds) if steps < b), len(bounds) - 1)


def curriculum_settings(curriculum: Sequence[dict], task_config) -> list[dict]:
    """Each phase's task settings, the last (after the curriculum) ``task_config``'s values of
    every setting a phase changes, so the task returns to its configured episode."""
    if not curriculum:
        return []
    keys = sorted({k for p in curriculum for k in p["task"]})
    final = {k: getattr(task_config, k) for k in keys}
    return [{**final, **p["task"]} for p in curriculum] + [final]


def learning_rate_schedule(cfg: PPOConfig, bounds: Sequence[int], rollout: int = 0):
    """SB3's learning rate: constant, linear to 0 at the run's end, or (``phases``) linear to 0
    at each curriculum phase's end. SB3 passes the remaining progress, 1 - steps / total, the total
    counting resumed steps, so a resumed run continues the same schedule. SB3 updates it after a
    rollout and before training on it, so with ``phases`` a rollout's update takes the phase the
    rollout was collected in, at the rate of the rollout's first step (``rollout`` = n_steps x
    worlds samples before): the last rollout of a phase is trained at its phase's decayed rate,
    not at the next one's restarted rate."""
    lr0 = float(cfg.learning_rate)
    if cfg.lr_schedule == "constant":
        return lr0
    if cfg.lr_schedule == "linear" or len(bounds) == 1:
        return lambda progress: lr0 * max(float(progress), 0.0)
    total = float(bounds[-1])

    def per_phase(progress: float) -> float:
        start = (1.0 - float(progress)) * total - int(rollout)  # the rollout's first step
        i = curriculum_phase(bounds, int(round(start)))
        lo, hi = (bounds[i - 1] if i else 0), bounds[i]
        return lr0 * min(max((hi - start) / (hi - lo), 0.0), 1.0)

    return per_phase


def mask_advantages(advantages: np.ndarray, acted: np.ndarray) -> np.ndarray:
    """Advantages (n_steps, n_envs) with the executed samples (``acted``) normalised to mean 0 and
    std 1 over the rollout and the others 0 (``PPOConfig.mask_unused_actions``). In place."""
    acted = np.asarray(acted, bool)
    sel = advantages[acted]
    advantages[~acted] = 0.0
    if sel.size:  # one sample normalises to 0
        advantages[acted] = (sel - sel.mean()) / (sel.std() + 1e-8)
    return advantages


# --- learning curve -----------------------------------------------------------------------
def write_curve(out: Path, rows: list[dict], title: str = "PPO") -> None:
    """``curve.csv`` and ``learning_curve.png`` (success and return against steps), atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(CURVE_FIELDS))
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k) for k in CURVE_FIELDS})
    write_text_atomic(out / "curve.csv", buf.getvalue())
    if not rows:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = np.array([r["steps"] for r in rows], float)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a1.plot(s, [r["success_rate"] for r in rows], label="success (key-point distance within 3 cm of the floor)")
    a1.plot(s, [r["success_literal"] for r in rows], label="success, literal (< 3 cm)", ls="--")
    a1.set_ylabel("success rate (training episodes)")
    a1.set_ylim(-0.02, 1.02)
    a1.legend(loc="lower right", fontsize=8)
    a1.grid(alpha=0.3)
    a2.plot(s, [r["return_mean"] for r in rows], color="C2")
    a2.set_ylabel("episode return")
    a2.set_xlabel("environment steps")
    a2.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(out / "learning_curve.png") as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)


# --- training -------------------------------------------------------------------------------
def train_ppo(
    *,
    make_env: Callable[[], object],
    cfg: PPOConfig,
    out_dir,
    task: str,
    task_config,
    seed: int = 0,
    resume: bool | None = None,
    stop_after_steps: int | None = None,
    evaluate: Callable[[PolicyRunner], dict] | None = None,
    command: str | None = None,
    progress: bool = True,
    run_info: dict | None = None,
    init_from=None,
    allow_changed: bool = False,
    name: str | None = None,
    curriculum: Sequence[dict] = (),
) -> dict:
    """Train (or resume) a PPO policy; see the module docstring for what lands in ``out_dir``.

    ``resume``: None = resume when ``out_dir/last.pt`` exists; True = require it; False =
    start afresh (overwriting). ``stop_after_steps`` stops (as an interruption would, after a
    checkpoint) once the run's step count reaches it. ``evaluate`` gets the final policy and
    returns the evaluation dict for the manifest. ``init_from``: a policy checkpoint (``model.pt``
    or ``last.pt`` of the same task and network) whose weights (its exploration noise included)
    and observation normalisation a fresh run starts from (fine-tuning, e.g. on a widened task);
    steps, optimizer and curve start at zero. Ignored when the run resumes. A resume keeps the
    run's original record (command, config) and appends itself to ``config["resumes"]``; settings
    that differ from the run's (any PPO, task or run setting, the seed) are refused unless
    ``allow_changed`` (:func:`resumed_config`). ``name``: the module's name in the progress bar
    (``train grasp``; default the task's). ``curriculum``: the early phases of the run, in order,
    each ``{"until_step": N, "task": {setting: value}}`` (:meth:`PPORecipe.curriculum_steps`):
    before step N the task runs with those settings, after the last phase with ``task_config``'s
    (:func:`curriculum_phase`; a resume continues the phase it stopped in). Returns a summary dict.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize
    from tqdm import tqdm

    from warpcatch.io_util import keep_outputs, prepare_dir
    from warpcatch.nets.checkpoint import (
        _plain,
        command_line,
        git_commit,
        load_checkpoint,
        make_manifest,
        save_checkpoint,
        update_manifest,
    )

    out = Path(out_dir)
    last = out / LAST_NAME
    def check_fits(ckpt, what: str) -> None:
        """A checkpoint to start from must be of this task and this network."""
        if ckpt.extra.get("task") != task:
            raise WarpcatchError(f"{ckpt.path}: {what} is for task {ckpt.extra.get('task')!r}, not {task!r}")
        saved_arch = list(ckpt.extra.get("net_arch", []))
        if saved_arch != [int(x) for x in cfg.net_arch]:
            raise WarpcatchError(f"{ckpt.path}: {what} network {saved_arch} does not fit net_arch {list(cfg.net_arch)}")

    if resume is True and not last.is_file():
        raise WarpcatchError(f"{last}: no checkpoint to resume from")
    prepare_dir(out, "training output folder")  # removed again if the run fails before it trains
    command = command or command_line()
    commit = git_commit()  # the code this run runs (edits made while it trains do not change it)
    resuming = last.is_file() and resume is not False
    state = None
    if resuming:
        state = load_checkpoint(last)
        check_fits(state, "checkpoint")
    init = None
    if init_from is not None and not resuming:
        init = load_checkpoint(init_from)
        check_fits(init, "--init-from checkpoint")
    torch.set_num_threads(max(1, int(cfg.torch_threads)))
    torch.manual_seed(seed)

    config_doc = {"task": task, "task_config": _plain(task_config), "ppo": _plain(cfg), "seed": seed,
                  "command": command, **(_plain(run_info or {}))}
    if init is not None:
        config_doc["init_from"] = str(init.path)
    if state is not None:  # a resume keeps the run's record and continues the same run
        config_doc = resumed_config(state, config_doc, command, allow_changed)

    raw = make_env()
    for ck, what in ((state, "checkpoint"), (init, "--init-from checkpoint")):
        want = None if ck is None else ck.extra.get("obs_dim")
        if want is not None and int(want) != int(raw.obs_dim):
            raise WarpcatchError(f"{ck.path}: {what} takes {want} observations, this {task} task gives "
                                 f"{raw.obs_dim} (its task settings differ)")
    write_json_atomic(out / "config.json", config_doc)
    venv = VecNormalize(raw, norm_obs=cfg.normalize_obs, norm_reward=cfg.normalize_reward, clip_obs=cfg.clip_obs,
                        gamma=cfg.gamma)
    n_env = raw.num_envs
    bounds = phase_bounds(curriculum, cfg.total_steps)
    learning_rate = learning_rate_schedule(cfg, bounds, rollout=cfg.n_steps * raw.num_envs)
    phase_settings = curriculum_settings(curriculum, task_config)
    model = PPO("MlpPolicy", venv, n_steps=cfg.n_steps, batch_size=cfg.batch_size, n_epochs=cfg.n_epochs,
                learning_rate=learning_rate, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range,
                ent_coef=cfg.ent_coef, vf_coef=cfg.vf_coef, max_grad_norm=cfg.max_grad_norm, target_kl=cfg.target_kl,
                policy_kwargs=_policy_kwargs(cfg), seed=seed, device="cpu", verbose=0,
                normalize_advantage=not cfg.mask_unused_actions)
    model.set_logger(configure(str(out / "tb"), ["tensorboard"]))

    steps0, wall0, curve = 0, 0.0, []
    if state is not None:
        from warpcatch.nets.checkpoint import load_state_into

        sd = state.state_dict
        load_state_into(model.policy, {k[len("policy."):]: v for k, v in sd.items() if k.startswith("policy.")}, last)
        try:
            model.policy.optimizer.load_state_dict(sd["optimizer"])
        except (KeyError, ValueError, RuntimeError) as e:
            raise WarpcatchError(f"{last}: optimizer state does not fit ({e})") from None
        if cfg.normalize_obs and "obs_rms.mean" in sd:
            _load_rms(venv.obs_rms, sd, "obs_rms")
        if cfg.normalize_reward and "ret_rms.mean" in sd:
            _load_rms(venv.ret_rms, sd, "ret_rms")
        steps0 = int(state.extra.get("num_timesteps", 0))
        wall0 = float(state.extra.get("wall_time_s", 0.0))
        curve = list(state.extra.get("curve", []))
        model.num_timesteps = steps0
    elif init is not None:  # fine-tune: the weights and normalisation, nothing of the old run's progress
        from warpcatch.nets.checkpoint import load_state_into

        sd = init.state_dict
        pol = {k[len("policy."):]: v for k, v in sd.items() if k.startswith("policy.")}
        load_state_into(model.policy, pol, init.path)
        if cfg.normalize_obs and "obs_rms.mean" in sd:
            _load_rms(venv.obs_rms, sd, "obs_rms")

    applied = {"phase": None}

    def enter_phase(steps: int) -> None:
        """Set the task's curriculum settings for the phase ``steps`` lies in, if it changed."""
        i = curriculum_phase(bounds, steps)
        if phase_settings and i != applied["phase"]:
            raw.env_method("set_curriculum", phase_settings[i])
            applied["phase"] = i

    enter_phase(steps0)  # before SB3's first reset, so the first episodes are the phase's
    t_start = time.time()

    def wall() -> float:
        return wall0 + time.time() - t_start

    policy_extra = _policy_extra(cfg, raw, raw.obs_dim, raw.act_dim, task, task_config)

    def save_last(reason: str) -> None:
        sd = {f"policy.{k}": v for k, v in model.policy.state_dict().items()}
        sd["optimizer"] = model.policy.optimizer.state_dict()
        if cfg.normalize_obs:
            sd.update(_rms_tensors("obs_rms", venv.obs_rms))
        if cfg.normalize_reward:
            sd.update(_rms_tensors("ret_rms", venv.ret_rms))
        extra = dict(policy_extra, num_timesteps=int(model.num_timesteps), wall_time_s=wall(), curve=curve,
                     reason=reason,
                     episode_window=[list(map(float, e)) for e in loop.window])
        man = make_manifest(command=command, commit=commit, config=config_doc, seed=seed,
                            steps=int(model.num_timesteps),
                            wall_time_s=wall(), evaluation=None, checkpoint_reason=reason)
        save_checkpoint(last, sd, man, extra=extra)
        write_curve(out, curve, title=f"PPO {task}")

    class _Loop(BaseCallback):
        def __init__(self):
            super().__init__()
            self.window = collections.deque(maxlen=cfg.curve_window)
            if state is not None:  # the moving averages go on where the interrupted run left them
                self.window.extend(tuple(e) for e in state.extra.get("episode_window", []))
            self.last_ckpt = steps0
            self.terms = collections.defaultdict(list)  # reward/<term> -> episode sums this rollout
            self.stopped = False
            self.bar = None
            self.t_roll = time.time()
            self.s_roll = steps0
            self.acted = np.ones((cfg.n_steps, n_env), bool)  # the rollout's executed actions

        def _on_rollout_start(self):
            torch.set_num_threads(max(1, int(cfg.torch_threads)))
            enter_phase(int(self.num_timesteps))
            if phase_settings:
                self.logger.record("train/curriculum_phase", applied["phase"])

        def _on_training_start(self):
            self.bar = tqdm(total=cfg.total_steps, initial=min(steps0, cfg.total_steps), unit="step",
                            unit_scale=True, desc=f"train {name or task}", disable=not progress, dynamic_ncols=True)

        def _on_step(self) -> bool:
            if cfg.mask_unused_actions:  # the sample SB3 adds after this call goes to rollout_buffer.pos
                acted = getattr(raw, "last_acted", None)  # a VecEnv without it executes every action
                self.acted[self.model.rollout_buffer.pos] = True if acted is None else acted
            for info in self.locals["infos"]:
                ep = info.get("episode") if info else None
                if ep is not None:
                    self.window.append((ep["r"], ep["l"], float(info.get("is_success", False)),
                                        float(info.get("success_literal", False))))
                    for k, v in info.items():  # each reward term's episode sum, logged apart
                        if k.startswith("reward/"):
                            self.terms[k].append(float(v))
            self.bar.update(n_env)
            if stop_after_steps is not None and self.num_timesteps >= stop_after_steps:
                self.stopped = True
                return False
            return True

        def _on_rollout_end(self):
            if cfg.mask_unused_actions:  # SB3 has computed the advantages; its train() reads them next
                buf = self.model.rollout_buffer
                mask_advantages(buf.advantages, self.acted)
                self.logger.record("train/acted_share", float(self.acted.mean()))
            now = time.time()
            sps = (self.num_timesteps - self.s_roll) / max(now - self.t_roll, 1e-9)
            self.t_roll, self.s_roll = now, self.num_timesteps
            if self.window:
                w = np.asarray(self.window, float)
                row = {"steps": int(self.num_timesteps), "wall_time_s": round(wall(), 2), "episodes": int(len(w)),
                       "return_mean": float(w[:, 0].mean()), "length_mean": float(w[:, 1].mean()),
                       "success_rate": float(w[:, 2].mean()), "success_literal": float(w[:, 3].mean()),
                       "steps_per_s": round(sps, 1)}
                curve.append(row)
                for k in ("return_mean", "length_mean", "success_rate", "success_literal"):
                    self.logger.record(f"episode/{k}", row[k])
                self.bar.set_postfix(success=f"{row['success_rate']:.2f}", ret=f"{row['return_mean']:.1f}",
                                     sps=f"{sps:.0f}")
            for k, v in self.terms.items():
                if v:
                    self.logger.record(k, float(np.mean(v)))
            self.terms.clear()
            self.logger.record("time/steps_per_s", sps)
            keep_outputs()  # the run has trained: what it wrote stays, whatever happens next
            if self.num_timesteps - self.last_ckpt >= cfg.checkpoint_every:
                save_last("periodic")
                self.last_ckpt = self.num_timesteps
            torch.set_num_threads(max(1, int(cfg.torch_threads_update or cfg.torch_threads)))

        def _on_training_end(self):
            if self.bar is not None:
                self.bar.close()

    loop = _Loop()
    remaining = cfg.total_steps - steps0
    try:
        if remaining > 0 and not (stop_after_steps is not None and steps0 >= stop_after_steps):
            model.learn(total_timesteps=remaining, callback=loop, reset_num_timesteps=False, progress_bar=False)
    except KeyboardInterrupt:
        save_last("interrupted")
        venv.close()
        raise
    venv.close()
    finished = int(model.num_timesteps) >= cfg.total_steps and not loop.stopped
    save_last("final" if finished else "stopped")
    summary = {"steps": int(model.num_timesteps), "wall_time_s": wall(), "finished": finished,
               "resumed_from": steps0 if resuming else None, "out": str(out)}
    trained = [r for r in curve if r.get("steps_per_s")]
    if trained:
        summary["steps_per_s"] = float(np.median([r["steps_per_s"] for r in trained]))
    if not finished:
        return summary
    # the deployable policy: weights + observation normalisation, and the manifest
    sd = {f"policy.{k}": v for k, v in model.policy.state_dict().items()}
    if cfg.normalize_obs:
        sd.update(_rms_tensors("obs_rms", venv.obs_rms))
    man = make_manifest(command=command, commit=commit, config=config_doc, seed=seed, steps=int(model.num_timesteps),
                        wall_time_s=wall(), evaluation=None, steps_per_s=summary.get("steps_per_s"),
                        training_curve_final=curve[-1] if curve else None)
    model_path = save_checkpoint(out / MODEL_NAME, sd, man,
                                 extra=dict(policy_extra, num_timesteps=int(model.num_timesteps)))
    if evaluate is not None:
        ev = evaluate(load_policy(model_path))
        update_manifest(model_path, evaluation=ev)
        summary["evaluation"] = ev
    return summary


__all__ = ["PPOConfig", "PolicyRunner", "load_policy", "train_ppo", "write_curve", "MODEL_NAME", "LAST_NAME"]
