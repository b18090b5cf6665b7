"""The Stable-Baselines3 VecEnv adapter over a batched task (``vec_env`` sits on top of tasks).

::

    venv = warpcatch.make_vec_env("reach", num_envs=512, shards=2, seed=0)
    model = PPO("MlpPolicy", venv)        # no DummyVecEnv: the task is already batched

The task (``warpcatch.tasks``) steps all its worlds at once and resets the finished ones
itself; this adapter only turns its batched :class:`~warpcatch.tasks.base.StepResult` into
SB3's ``(obs, rewards, dones, infos)``: ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` for the worlds that finished, ``infos[i]["episode"] =
{"r", "l", "t"}`` (return, length, seconds since the VecEnv started, as ``VecMonitor``
writes it) and ``infos[i]["is_success"]`` at episode end. Only finished worlds get entries
(a loop over those indices only; SB3's list-of-dicts infos are the one per-world structure).
``last_acted`` (n,) says whether the last step executed each world's action (the task's
``StepResult.acted``; the catching task ignores the agent before the switch), for a learner
that leaves the ignored actions out of its policy loss (``PPOConfig.mask_unused_actions``).

With ``shards > 1`` the worlds are split over :class:`~warpcatch.sim.shards.ShardPool`
processes, each holding its own task of ``num_envs / shards`` worlds with its own seed, and
every step runs the shards in parallel (one core each). Actions with NaN or infinity raise a
:class:`~warpcatch.errors.WarpcatchError` before anything is stepped.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from warpcatch.errors import WarpcatchError

SHARD_SEED_STRIDE = 100_003  # shard i of a VecEnv seeded s runs its task with seed s + i * stride


class TaskServer:
    """One task behind a plain-data interface (what crosses a shard's process boundary)."""

    def __init__(self, name: str, num_envs: int, device: str = "cpu", seed: int = 0, options: dict | None = None):
        from warpcatch.tasks.registry import make_task

        self.task = make_task(name, num_envs, device=device, seed=seed, **(options or {}))

    def describe(self) -> dict:
        t = self.task
        return {"obs_dim": t.obs_dim, "act_dim": t.act_dim, "obs_low": t.obs_low, "obs_high": t.obs_high,
                "act_low": t.action_low, "act_high": t.action_high, "num_envs": t.num_envs,
                "max_episode_steps": t.max_episode_steps}

    def reset(self, seed=None):
        return self.task.reset(seed=seed)

    def step(self, actions) -> dict:
        r = self.task.step(actions)
        done = r.done
        out = {"obs": r.obs, "reward": r.reward, "terminated": r.terminated, "truncated": r.truncated,
               "done_idx": np.flatnonzero(done),
               "acted": np.ones(len(done), bool) if r.acted is None else np.asarray(r.acted, bool)}
        idx = out["done_idx"]
        out["terminal_obs"] = r.terminal_obs[idx]
        out["ep_return"] = r.episode_return[idx]
        out["ep_length"] = r.episode_length[idx]
        out["ep_success"] = r.success[idx]
        out["ep_extra"] = {k: np.asarray(v)[idx] for k, v in r.info.items() if np.ndim(v) >= 1 and len(v) == len(done)}
        return out

    def get_attr(self, name):
        return getattr(self.task, name)

    def set_attr(self, name, value):
        setattr(self.task, name, value)

    def call(self, name, *args, **kwargs):
        return getattr(self.task, name)(*args, **kwargs)

    def render(self, world: int = 0, width: int = 320, height: int = 240):
        return self.task.render(world, width, height)

    def close(self):
        self.task.close()


def _merge(parts: list[dict], offsets: Sequence[int]) -> dict:
    out = {k: np.concatenate([p[k] for p in parts]) for k in ("obs", "reward", "terminated", "truncated", "acted")}
    out["done_idx"] = np.concatenate([p["done_idx"] + o for p, o in zip(parts, offsets)])
    for k in ("terminal_obs", "ep_return", "ep_length", "ep_success"):
        out[k] = np.concatenate([p[k] for p in parts])
    keys = set(parts[0]["ep_extra"])
    out["ep_extra"] = {k: np.concatenate([p["ep_extra"][k] for p in parts]) for k in keys}
    return out


class TaskVecEnv(VecEnv):
    """SB3 VecEnv over ``num_envs`` worlds of task ``task`` (split over ``shards`` processes)."""

    def __init__(self, task: str, num_envs: int, device: str = "cpu", seed: int = 0, shards: int = 1,
                 render_mode: str | None = None, ray: str | None = None, **task_options):
        num_envs, shards = int(num_envs), int(shards)
        if shards < 1 or num_envs < shards:
            raise WarpcatchError("make_vec_env: need 1 <= shards <= num_envs, "
                                 f"got shards={shards}, num_envs={num_envs}")
        self.task_name = task
        self.task_options = dict(task_options)
        self.nshard = shards
        sizes = [num_envs // shards + (1 if i < num_envs % shards else 0) for i in range(shards)]
        self._sizes = sizes
        self._offsets = list(np.cumsum([0] + sizes[:-1]))
        self._seed = int(seed)
        self._closed = False
        kwargs = [dict(name=task, num_envs=k, device=device, seed=self._shard_seed(i, seed), options=self.task_options)
                  for i, k in enumerate(sizes)]
        if ray is not None:  # the shards as Ray actors (warpcatch.ray_pool.RayShardPool), same seeds
            from warpcatch.ray_pool import RayShardPool, worker_env

            self._local = None
            self._pool = RayShardPool("warpcatch.vec_env:TaskServer", kwargs, ray, env=worker_env())
        elif shards == 1:
            self._local = TaskServer(**kwargs[0])
            self._pool = None
        else:
            from warpcatch.sim.shards import ShardPool

            self._local = None
            self._pool = ShardPool("warpcatch.vec_env:TaskServer", kwargs)
        d = self._call("describe")[0]
        self.obs_dim, self.act_dim = d["obs_dim"], d["act_dim"]
        self.max_episode_steps = d["max_episode_steps"]
        obs_space = spaces.Box(np.asarray(d["obs_low"], np.float32), np.asarray(d["obs_high"], np.float32),
                               dtype=np.float32)
        act_space = spaces.Box(np.asarray(d["act_low"], np.float32), np.asarray(d["act_high"], np.float32),
                               dtype=np.float32)
        self._render_mode = render_mode
        super().__init__(num_envs, obs_space, act_space)
        self.render_mode = render_mode
        self._actions = None
        self.last_acted = np.ones(num_envs, bool)  # (n,): whether the last step executed each world's action
        self._t0 = time.time()
        self._obs = None

    # -- plumbing -------------------------------------------------------------------------
    @staticmethod
    def _shard_seed(i: int, seed: int) -> int:
        return int(seed) + i * SHARD_SEED_STRIDE

    def _call(self, method: str, *args, per_shard=None, **kw) -> list:
        if self._closed:
            raise WarpcatchError("VecEnv is closed")
        if self._pool is None:
            a = per_shard[0] if per_shard is not None else args
            return [getattr(self._local, method)(*a, **kw)]
        return self._pool.call(method, *args, per_shard=per_shard, **kw)

    def _shard_of(self, i: int) -> tuple[int, int]:
        for s in range(self.nshard - 1, -1, -1):
            if i >= self._offsets[s]:
                return s, i - self._offsets[s]
        raise IndexError(i)

    # -- VecEnv API -----------------------------------------------------------------------
    def reset(self):
        seed = self._seeds[0]
        seeds = [(None,) if seed is None else (self._shard_seed(i, seed),) for i in range(self.nshard)]
        obs = np.concatenate(self._call("reset", per_shard=seeds))
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._obs = obs
        return obs

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the next :meth:`reset` (all worlds; shard i gets ``seed + i * SHARD_SEED_STRIDE``)."""
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._seeds = [int(seed) for _ in range(self.num_envs)]
        return [int(seed) + i for i in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, dtype=np.float32)
        if a.shape != (self.num_envs, self.act_dim):  # not even a flat array of the right size
            raise WarpcatchError(f"actions must have shape ({self.num_envs}, {self.act_dim}), got {a.shape}")
        if not np.isfinite(a).all():
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
            raise WarpcatchError(f"{self.task_name}: NaN or infinity in actions of env(s) {bad[:8].tolist()}"
                                 f"{' ...' if bad.size > 8 else ''}")
        self._actions = a

    def step_wait(self):
        if self._actions is None:
            raise WarpcatchError("step_wait() called without step_async()")
        a, self._actions = self._actions, None
        per = [(a[o:o + k],) for o, k in zip(self._offsets, self._sizes)]
        parts = self._call("step", per_shard=per)
        r = parts[0] if self.nshard == 1 else _merge(parts, self._offsets)
        obs = r["obs"]
        dones = r["terminated"] | r["truncated"]
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        now = round(time.time() - self._t0, 6)
        for j, i in enumerate(r["done_idx"]):  # finished worlds only
            info = infos[i]
            info["terminal_observation"] = r["terminal_obs"][j]
            info["TimeLimit.truncated"] = bool(r["truncated"][i] and not r["terminated"][i])
            info["episode"] = {"r": float(r["ep_return"][j]), "l": int(r["ep_length"][j]), "t": now}
            info["is_success"] = bool(r["ep_success"][j])
            for k, v in r["ep_extra"].items():
                info[k] = v[j]
        self._obs = obs
        self.last_acted = r["acted"]
        return obs, r["reward"].astype(np.float32), dones, infos

    def close(self) -> None:
        if self._closed:
            return
        if self._pool is not None:
            self._pool.close()
        elif self._local is not None:
            self._local.close()
        self._closed = True

    def _indices(self, indices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """A task attribute, once per requested env (each env answers its shard's value)."""
        if attr_name == "render_mode":
            return [self._render_mode for _ in self._indices(indices)]
        vals = self._call("get_attr", attr_name)
        return [vals[self._shard_of(i)[0]] for i in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set a task attribute; tasks are batched, so this applies to whole shards."""
        idx = self._indices(indices)
        if len(idx) != self.num_envs:
            raise WarpcatchError("set_attr on a subset of worlds is not supported by a batched task")
        self._call("set_attr", attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        """Call a task method on every shard; returns one value per requested env."""
        vals = self._call("call", method_name, *method_args, **method_kwargs)
        return [vals[self._shard_of(i)[0]] for i in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> list:
        return [self.render_world(0)]

    def render_world(self, world: int = 0, width: int = 320, height: int = 240):
        s, j = self._shard_of(world)
        if self._pool is None:
            return self._local.render(j, width, height)
        return self._call("render", per_shard=[(j if k == s else 0, width, height) for k in range(self.nshard)])[s]

    def render(self, mode: str | None = None):
        """An RGB frame of world 0 for ``mode="rgb_array"``; None when no renderer is available
        (mujoco.Renderer needs an OpenGL context, often missing headless)."""
        mode = mode or self.render_mode
        if mode != "rgb_array":
            raise WarpcatchError(f"render: only mode 'rgb_array' is supported, not {mode!r}")
        return self.render_world(0)

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass


def make_vec_env(task: str, num_envs: int, device: str = "cpu", seed: int = 0, shards: int = 1,
                 ray: str | None = None, **task_options) -> TaskVecEnv:
    """A :class:`TaskVecEnv` over ``num_envs`` worlds of ``task`` (see the module docstring);
    ``ray`` (``auto`` or a cluster address): the shards are Ray actors on that cluster."""
    return TaskVecEnv(task, num_envs, device=device, seed=seed, shards=shards, ray=ray, **task_options)
