"""A single-world Gymnasium view of a batched task (for checks, debugging and demos).

Training uses :func:`warpcatch.make_vec_env` (all worlds batched); this view runs a task of
one world behind the ordinary ``gymnasium.Env`` API so tools written for one environment
(``gymnasium.utils.env_checker.check_env``, a manual rollout) work on it::

    env = warpcatch.gym_env.TaskGymEnv("reach")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

The batched task resets a world by itself when its episode ends; this view hides that: the
``step`` that ends an episode returns the episode's last observation, and the next
``reset`` starts a new one.

Registered with Gymnasium when ``warpcatch`` is imported (:data:`GYM_IDS`), task options as
keyword arguments::

    import gymnasium as gym
    import warpcatch  # noqa: F401  (registers the ids; or gym.make("warpcatch:warpcatch/Reach-v0"))

    env = gym.make("warpcatch/Catch-v0", objects=("ball",), render_mode="rgb_array")

``warpcatch/Reach-v0`` is the reaching task (paper III-C), ``warpcatch/Catch-v0`` the catching
task with the grasping policy acting after the hand-coded switch (III-D), ``warpcatch/Gate-v0``
the gating task (III-E: the shipped grasping policy in the loop). The episode's length is the
task's own (``episode_time``), so no TimeLimit wrapper is added.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from warpcatch.errors import WarpcatchError

GYM_IDS = {"warpcatch/Reach-v0": "reach", "warpcatch/Catch-v0": "catch", "warpcatch/Gate-v0": "gate"}


def register_gym_ids() -> None:
    """Register :data:`GYM_IDS` with Gymnasium (again: nothing)."""
    for env_id, task in GYM_IDS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="warpcatch.gym_env:TaskGymEnv", kwargs={"task": task},
                         disable_env_checker=False)


class TaskGymEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, task: str = "reach", device: str = "cpu", seed: int = 0, render_mode: str | None = None,
                 **task_options):
        from warpcatch.tasks.registry import make_task

        if render_mode not in (None, "rgb_array"):
            raise WarpcatchError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self.task = make_task(task, 1, device=device, seed=seed, **task_options)
        t = self.task
        self.observation_space = gym.spaces.Box(t.obs_low, t.obs_high, dtype=np.float32)
        self.action_space = gym.spaces.Box(t.action_low, t.action_high, dtype=np.float32)
        self.render_mode = render_mode
        self._needs_reset = True
        self._closed = False

    def _check_open(self) -> None:
        if self._closed:
            raise WarpcatchError("this environment is closed; make a new one")

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._check_open()
        super().reset(seed=seed)
        obs = self.task.reset(seed=seed)
        self._needs_reset = False
        return obs[0].copy(), {}

    def step(self, action):
        self._check_open()
        a = np.asarray(action, dtype=np.float32).reshape(1, -1)
        r = self.task.step(a)
        term, trunc = bool(r.terminated[0]), bool(r.truncated[0])
        info = {k: np.asarray(v)[0] for k, v in r.info.items()}
        obs = r.obs[0]
        if term or trunc:
            obs = r.terminal_obs[0]
            info["is_success"] = bool(r.success[0])
            info["episode"] = {"r": float(r.episode_return[0]), "l": int(r.episode_length[0])}
            self._needs_reset = True
        return obs.astype(np.float32).copy(), float(r.reward[0]), term, trunc, info

    def render(self):
        """An RGB frame (240, 320, 3) of the world for ``render_mode="rgb_array"`` (the robot and
        the object, :mod:`warpcatch.render`); None without a render mode or an OpenGL context."""
        if self.render_mode != "rgb_array":
            return None
        return self.task.render(0)

    def close(self):
        if not self._closed:
            self.task.close()
            self._closed = True
