"""The batched task protocol every catching task implements (reach, grasp, gate, catch).

A task owns ``num_envs`` worlds of one :class:`~warpcatch.sim.simulator.Simulator` and steps
them all with one action array. It knows nothing of any RL library: the SB3 adapter
(:mod:`warpcatch.vec_env`) and the Gymnasium view (:mod:`warpcatch.gym_env`) sit on top.

Contract of :meth:`BatchedTask.step` (all arrays batched over worlds, nothing loops over
worlds in Python):

* ``action`` (num_envs, act_dim) float, in ``[action_low, action_high]`` (values outside are
  clipped; a NaN or infinity raises :class:`~warpcatch.errors.WarpcatchError`).
* Returns a :class:`StepResult`. Worlds whose episode ended (``terminated | truncated``) have
  already been reset by the task (a masked reset of just those worlds): ``obs`` holds their
  first observation of the next episode, ``terminal_obs`` their last observation of the
  episode that ended (rows of other worlds are copies of ``obs``).
* ``terminated``: the episode ended by the task's own rule (failure or success condition).
  ``truncated``: it ran out of time (``max_episode_steps``) and was not terminated.
* ``episode_return`` / ``episode_length`` / ``success``: the finished episode's undiscounted
  return, length in control steps and success flag; meaningful where ``done``.
* ``info``: extra per-world arrays (e.g. reward terms), each (num_envs, ...). At episode end
  ``info["reward/<term>"]`` holds the finished episode's sum of each reward term (the task's
  :attr:`BatchedTask.reward_term_names`), which the trainer logs one by one.

A task implements three methods (:class:`BatchedTask`): ``_reset_worlds(mask)``,
``_observe()`` and ``_apply_and_step(action) -> Transition``. Its module docstring states,
as ManiSkill's task files do, the task, its randomisations and its success condition.
"""

from __future__ import annotations

import abc
import dataclasses
import time
from typing import Any

import numpy as np

from warpcatch.errors import WarpcatchError


@dataclasses.dataclass
class StepResult:
    obs: np.ndarray  # (n, obs_dim) float32, after the automatic reset of finished worlds
    reward: np.ndarray  # (n,) float32
    terminated: np.ndarray  # (n,) bool
    truncated: np.ndarray  # (n,) bool
    terminal_obs: np.ndarray  # (n, obs_dim) float32: last observation where done
    episode_return: np.ndarray  # (n,) float32, where done
    episode_length: np.ndarray  # (n,) int32, where done
    success: np.ndarray  # (n,) bool, where done
    info: dict = dataclasses.field(default_factory=dict)
    # (n,) bool: whether this step's action was executed in each world (None: in every world).
    # The catching task ignores the agent's action before the switch; PPO can then leave those
    # samples out of its policy loss (``PPOConfig.mask_unused_actions``)
    acted: np.ndarray | None = None

    @property
    def done(self) -> np.ndarray:
        return self.terminated | self.truncated


@dataclasses.dataclass
class Transition:
    """What a task's :meth:`BatchedTask._apply_and_step` returns for one control step."""

    reward: np.ndarray  # (n,) the total reward
    terminated: np.ndarray  # (n,) bool: the episode ends by the task's rule
    success: np.ndarray  # (n,) bool: the success condition holds now (success is sticky per episode)
    reward_terms: dict  # name -> (n,) each term's contribution to ``reward`` (they sum to it)
    info: dict = dataclasses.field(default_factory=dict)  # extra per-world arrays
    acted: np.ndarray | None = None  # (n,) bool: the action was executed (StepResult.acted); None: everywhere


class BatchedTask(abc.ABC):
    """Base class: episode bookkeeping and action checking shared by every task.

    Subclasses set ``obs_dim``, ``act_dim``, ``max_episode_steps``, ``obs_low``/``obs_high``
    (observation bounds, may be infinite), ``reward_term_names`` and implement
    :meth:`_reset_worlds`, :meth:`_observe` and :meth:`_apply_and_step`.
    """

    name = "task"
    obs_dim: int
    act_dim: int
    max_episode_steps: int
    reward_term_names: tuple = ()

    def __init__(self, num_envs: int, seed: int = 0):
        if int(num_envs) < 1:
            raise WarpcatchError(f"num_envs must be >= 1, got {num_envs}")
        self.num_envs = n = int(num_envs)
        self.seed_value = int(seed)
        self.rng = np.random.default_rng(seed)
        self.action_low = -np.ones(self.act_dim, np.float32)
        self.action_high = np.ones(self.act_dim, np.float32)
        self._ep_return = np.zeros(n, np.float64)
        self._ep_length = np.zeros(n, np.int32)
        self._ep_success = np.zeros(n, bool)
        self._ep_terms = {k: np.zeros(n, np.float64) for k in self.reward_term_names}
        self.total_steps = 0
        self.episodes = 0

    # -- to implement ---------------------------------------------------------------------
    @abc.abstractmethod
    def _reset_worlds(self, mask: np.ndarray) -> None:
        """Reset the worlds in ``mask`` (bool (n,)) and their task state."""

    @abc.abstractmethod
    def _observe(self) -> np.ndarray:
        """The observations of all worlds, (n, obs_dim) float32."""

    @abc.abstractmethod
    def _apply_and_step(self, action: np.ndarray) -> Transition:
        """Apply the (checked, clipped) actions, step the simulator, score the step."""

    # -- public ---------------------------------------------------------------------------
    def seed(self, seed: int) -> None:
        self.seed_value = int(seed)
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None, mask=None) -> np.ndarray:
        """Reset all worlds (or those in ``mask``) and return the observations of all worlds."""
        if seed is not None:
            self.seed(seed)
        m = self.world_mask(mask)
        self._reset_worlds(m)
        self._begin_episodes(m)
        return self._observe()

    def world_mask(self, mask=None) -> np.ndarray:
        """``mask`` as a (num_envs,) bool array (None: every world)."""
        return np.ones(self.num_envs, bool) if mask is None else np.asarray(mask, bool).reshape(self.num_envs)

    def _begin_episodes(self, m: np.ndarray) -> None:
        """Clear the episode bookkeeping of the worlds in ``m`` (after their reset)."""
        self._ep_return[m] = 0.0
        self._ep_length[m] = 0
        self._ep_success[m] = False
        for v in self._ep_terms.values():
            v[m] = 0.0

    def check_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=np.float32)
        if a.shape != (self.num_envs, self.act_dim):  # a flat array of the right size is a caller's bug too
            raise WarpcatchError(f"{self.name}: actions must have shape ({self.num_envs}, {self.act_dim}), "
                                 f"got {a.shape}")
        if not np.isfinite(a).all():
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
            raise WarpcatchError(f"{self.name}: NaN or infinity in actions of world(s) {bad[:8].tolist()}"
                                 f"{' ...' if bad.size > 8 else ''}")
        return np.clip(a, self.action_low, self.action_high)

    def step(self, action) -> StepResult:
        a = self.check_action(action)
        tr = self._apply_and_step(a)
        reward = np.asarray(tr.reward, np.float32)
        terminated = np.asarray(tr.terminated, bool)
        info = dict(tr.info)
        self._ep_return += reward
        self._ep_length += 1
        self._ep_success |= np.asarray(tr.success, bool)
        for k, v in tr.reward_terms.items():
            self._ep_terms[k] += v
            info[f"reward/{k}"] = self._ep_terms[k].copy()  # the episode's sum so far (read where done)
        truncated = (self._ep_length >= self.max_episode_steps) & ~terminated
        done = terminated | truncated
        obs = self._observe()
        ep_ret = self._ep_return.astype(np.float32)
        ep_len = self._ep_length.copy()
        succ = self._ep_success.copy()
        terminal = obs.copy()
        if done.any():
            obs = self.reset(mask=done)
            self.episodes += int(done.sum())
        self.total_steps += self.num_envs
        return StepResult(obs=obs, reward=reward, terminated=terminated, truncated=truncated,
                          terminal_obs=terminal, episode_return=ep_ret, episode_length=ep_len,
                          success=succ, info=info,
                          acted=None if tr.acted is None else np.asarray(tr.acted, bool).copy())

    # settings read afresh at each world's reset, which a training curriculum may change between
    # rollouts (warpcatch/learn/recipes.py, Phase); a task names its own
    curriculum_keys: tuple = ()

    def set_curriculum(self, changes: dict) -> None:
        """Change curriculum settings (:attr:`curriculum_keys`) of the task's config; worlds
        meet them at their next reset. Other settings are refused in one line."""
        from warpcatch.configs import from_dict

        bad = sorted(set(changes) - set(self.curriculum_keys))
        if bad:
            raise WarpcatchError(f"{self.name}: {', '.join(bad)} cannot change during training (the curriculum "
                                 f"settings of this task: {', '.join(self.curriculum_keys) or 'none'})")
        self.cfg = from_dict(type(self.cfg), dict(changes), base=self.cfg, source="curriculum")

    def get_attr(self, name: str) -> Any:
        return getattr(self, name)

    def set_attr(self, name: str, value) -> None:
        setattr(self, name, value)

    def render(self, world: int = 0, width: int = 320, height: int = 240):
        """An RGB frame (H, W, 3) uint8 of one world, or None when no renderer is available."""
        return None

    def close(self) -> None:
        """Release the task's resources: its frame renderer, where :meth:`render` made one."""
        r = self.__dict__.pop("_frame_renderer", None)
        if r is not None:
            r.close()

    def ping(self) -> float:
        return time.time()
