"""Frozen policies for acting: load a trained PPO policy and run it, without the trainer.

:func:`load_policy` reads a checkpoint written by :mod:`warpcatch.learn.ppo` (``model.pt``,
or ``last.pt`` of a run that has not finished) into a :class:`PolicyRunner`, a plain callable
``actions = runner(obs)`` for a batch of worlds: observation normalisation as in training,
SB3's deterministic action, clipped to the action space. Tasks, the evaluation and the
catching controller import this module; it imports SB3's public policy API only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warpcatch.errors import WarpcatchError

MODEL_NAME = "model.pt"
LAST_NAME = "last.pt"


def activation_class(name: str):
    import torch.nn as nn

    acts = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU}
    if name not in acts:
        raise WarpcatchError(f"PPO activation must be one of {', '.join(acts)}, not {name!r}")
    return acts[name]



class PolicyRunner:
    """A trained policy as a plain callable: ``actions = runner(obs)`` (deterministic)."""

    def __init__(self, policy, obs_mean, obs_var, normalize: bool, clip_obs: float, eps: float, manifest: dict,
                 extra: dict, path: Path):
        self.policy = policy
        self.obs_mean = np.asarray(obs_mean, np.float32)
        self.obs_var = np.asarray(obs_var, np.float32)
        self.normalize = normalize
        self.clip_obs = clip_obs
        self.eps = eps
        self.manifest = manifest
        self.extra = extra
        self.path = path

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        if not self.normalize:
            return obs
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.eps), -self.clip_obs, self.clip_obs)

    def __call__(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        act, _ = self.policy.predict(self.normalize_obs(obs), deterministic=deterministic)  # SB3's public API
        low = np.asarray(self.extra["act_low"], np.float32)
        high = np.asarray(self.extra["act_high"], np.float32)
        return np.clip(act, low, high)


def load_policy(path, default_name: str = MODEL_NAME) -> PolicyRunner:
    """Load a PPO policy checkpoint (``model.pt`` or ``last.pt``, or a folder holding one)."""
    import gymnasium as gym
    from stable_baselines3.common.policies import ActorCriticPolicy

    from warpcatch.nets.checkpoint import load_checkpoint, load_state_into, resolve_path

    p = resolve_path(path, default_name)
    if not p.is_file() and p.name == MODEL_NAME and (p.parent / LAST_NAME).is_file():
        p = p.parent / LAST_NAME  # a run that has not finished yet: its last checkpoint
    ck = load_checkpoint(p, default_name)
    ex = ck.extra
    if ex.get("kind") != "ppo-policy":
        raise WarpcatchError(f"{ck.path}: not a PPO policy checkpoint")
    obs_space = gym.spaces.Box(np.asarray(ex["obs_low"], np.float32), np.asarray(ex["obs_high"], np.float32),
                               dtype=np.float32)
    act_space = gym.spaces.Box(np.asarray(ex["act_low"], np.float32), np.asarray(ex["act_high"], np.float32),
                               dtype=np.float32)
    arch = list(ex["net_arch"])
    policy = ActorCriticPolicy(obs_space, act_space, lambda _: 0.0, net_arch={"pi": arch, "vf": list(arch)},
                               activation_fn=activation_class(ex["activation"]), log_std_init=ex["log_std_init"])
    sd = {k[len("policy."):]: v for k, v in ck.state_dict.items() if k.startswith("policy.")}
    load_state_into(policy, sd, ck.path)
    policy.eval()
    mean = ck.state_dict["obs_rms.mean"].numpy() if "obs_rms.mean" in ck.state_dict else np.zeros(ex["obs_dim"])
    var = ck.state_dict["obs_rms.var"].numpy() if "obs_rms.var" in ck.state_dict else np.ones(ex["obs_dim"])
    return PolicyRunner(policy, mean, var, bool(ex.get("normalize_obs", True)), float(ex.get("clip_obs", 10.0)),
                        float(ex.get("norm_epsilon", 1e-8)), ck.manifest, ex, ck.path)
