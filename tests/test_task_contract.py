"""The contract every registered task keeps, whatever it is: the SB3 VecEnv API through
``warpcatch.make_vec_env``, gymnasium's env checker on the one-world view
(:mod:`warpcatch.gym_env`), and determinism (same seed, same actions: same steps).

Parametrised over :func:`warpcatch.tasks.registry.task_names`, so a newly registered task is
checked without touching this file. Each task runs with its config defaults (the scene it
trains on, so Warp compiles no model variant the task's own tests do not) and, where its
config has one, a short ``episode_time`` so that episodes end within a few steps.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

import warpcatch
from warpcatch.tasks.registry import config_class, make_task, task_names

NUM_ENVS = 4
EPISODE_TIME = 0.2  # s: 10 control steps at 50 Hz
DETERMINISM_STEPS = 50

TASKS = pytest.mark.parametrize("name", task_names())


def short_episodes(name: str) -> dict:
    fields = {f.name for f in dataclasses.fields(config_class(name))}
    return {"episode_time": EPISODE_TIME} if "episode_time" in fields else {}


def check_obs_batch(obs, space, n: int) -> None:
    assert isinstance(obs, np.ndarray) and obs.shape == (n, *space.shape) and obs.dtype == np.float32
    assert np.isfinite(obs).all()
    assert all(space.contains(o) for o in obs), "observation outside the declared observation space"


def test_registry_lists_the_tasks():
    assert "reach" in task_names() and task_names() == sorted(task_names())


@TASKS
def test_vec_env_contract(name):
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnv

    venv = warpcatch.make_vec_env(name, num_envs=NUM_ENVS, seed=0, **short_episodes(name))
    try:
        assert isinstance(venv, VecEnv) and venv.num_envs == NUM_ENVS
        obs_space, act_space = venv.observation_space, venv.action_space
        assert isinstance(obs_space, spaces.Box) and isinstance(act_space, spaces.Box)
        assert obs_space.dtype == np.float32 and act_space.dtype == np.float32 and len(act_space.shape) == 1
        assert np.isfinite(act_space.low).all() and np.isfinite(act_space.high).all()  # SB3 scales actions into it
        assert (act_space.low < act_space.high).all()
        check_obs_batch(venv.reset(), obs_space, NUM_ENVS)
        limit = venv.get_attr("max_episode_steps")[0]
        assert isinstance(limit, int) and limit >= 1

        act_space.seed(0)
        ret, length, ended = np.zeros(NUM_ENVS), np.zeros(NUM_ENVS, int), np.zeros(NUM_ENVS, int)
        for _ in range(2 * limit + 1):  # the time limit ends every world's episode at least once
            actions = np.stack([act_space.sample() for _ in range(NUM_ENVS)])
            obs, rew, dones, infos = venv.step(actions)
            check_obs_batch(obs, obs_space, NUM_ENVS)
            assert isinstance(rew, np.ndarray) and rew.shape == (NUM_ENVS,) and rew.dtype == np.float32
            assert np.isfinite(rew).all()
            assert isinstance(dones, np.ndarray) and dones.shape == (NUM_ENVS,) and dones.dtype == bool
            assert isinstance(infos, list) and len(infos) == NUM_ENVS and all(isinstance(i, dict) for i in infos)
            ret += rew
            length += 1
            for i, info in enumerate(infos):
                if not dones[i]:
                    assert "terminal_observation" not in info and "episode" not in info, info
                    continue
                term = info["terminal_observation"]
                assert isinstance(term, np.ndarray) and term.shape == obs_space.shape and term.dtype == np.float32
                assert obs_space.contains(term)
                ep = info["episode"]  # what VecMonitor would write
                assert {"r", "l", "t"} <= set(ep)
                assert ep["l"] == length[i] and ep["r"] == pytest.approx(ret[i], rel=1e-4, abs=1e-4)
                assert ep["t"] >= 0.0
                assert isinstance(info["TimeLimit.truncated"], bool)
                assert length[i] == limit or not info["TimeLimit.truncated"]  # truncated only at the limit
                assert isinstance(info["is_success"], bool)
                ended[i] += 1
                ret[i], length[i] = 0.0, 0
            assert (length < limit).all(), "a world ran past max_episode_steps"
        assert (ended >= 1).all()
    finally:
        venv.close()


@TASKS
def test_gym_view_passes_gymnasiums_env_checker(name, gl_error):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from warpcatch.gym_env import GYM_IDS, TaskGymEnv

    can_render = gl_error is None  # the render check needs an OpenGL backend (see test_vec_env's render test)
    ids = {task: env_id for env_id, task in GYM_IDS.items()}
    kw = {"render_mode": "rgb_array" if can_render else None, **short_episodes(name)}
    # a registered task through gym.make (so the checker can remake it in other render modes)
    env = gym.make(ids[name], **kw).unwrapped if name in ids else TaskGymEnv(name, seed=0, **kw)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=not can_render)
    env.close()
    # The checker's soft findings are warnings ("WARN: ..."); the contract is to have none (an
    # unregistered task has no spec, so the checker cannot remake it in other render modes)
    exempt = "Not able to test alternative render modes due to the environment not having a spec"
    complaints = [str(w.message) for w in caught if "WARN" in str(w.message)
                  and (exempt not in str(w.message) or name in ids)]
    assert not complaints, complaints


@TASKS
def test_same_seed_same_first_steps(name):
    """Two fresh tasks of one seed, the same actions: identical observations, rewards and ends
    over the first 50 steps (auto-resets included)."""
    a, b = (make_task(name, NUM_ENVS, seed=5, **short_episodes(name)) for _ in range(2))
    try:
        rng = np.random.default_rng(0)
        actions = rng.uniform(a.action_low, a.action_high, size=(DETERMINISM_STEPS, NUM_ENVS, a.act_dim))
        oa, ob = a.reset(), b.reset()
        assert np.array_equal(oa, ob)
        for t, act in enumerate(actions.astype(np.float32)):
            ra, rb = a.step(act), b.step(act)
            for field in ("obs", "reward", "terminated", "truncated", "terminal_obs"):
                assert np.array_equal(getattr(ra, field), getattr(rb, field)), (t, field)
        assert a.episodes == b.episodes
        # and the seed matters: another one gives other observations
        assert not np.array_equal(a.reset(seed=6), b.reset(seed=5))
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("env_id", ["warpcatch/Reach-v0", "warpcatch/Catch-v0", "warpcatch/Gate-v0"])
def test_registered_ids_make_the_tasks_and_render_the_robot(env_id, gl):
    """``gymnasium.make`` on the ids ``import warpcatch`` registers, with task options as keyword
    arguments; ``render()`` draws the robot (its geoms are in group 3, which MuJoCo hides by
    default: with that group hidden the frame changes in many pixels) and the object."""
    import gymnasium as gym
    import mujoco

    from warpcatch.gym_env import GYM_IDS
    from warpcatch.render import camera

    task = GYM_IDS[env_id]
    env = gym.make(env_id, render_mode="rgb_array", **short_episodes(task))
    try:
        base = env.unwrapped
        assert base.task.num_envs == 1 and type(base.task).__name__.lower().startswith(task)
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
        frame = env.render()
        assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 5
        mjm, mjd = base.task.sim.to_mujoco(0)
        opt = mujoco.MjvOption()  # MuJoCo's defaults: group 3 (the robot's geoms) hidden
        with mujoco.Renderer(mjm, height=240, width=320) as r:
            r.update_scene(mjd, camera=camera("overview"), scene_option=opt)
            without_robot = r.render()
        changed = np.abs(frame.astype(int) - without_robot.astype(int)).sum(axis=2) > 30
        assert changed.mean() > 0.05, changed.mean()  # the arm covers a good part of the view
    finally:
        env.close()
