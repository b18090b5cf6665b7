"""The SB3 VecEnv adapter and the single-world Gymnasium view over the reaching task.

Every test uses the reaching task with its default objects (one scene, so Warp compiles its
kernels once) and a short episode (0.2 s = 10 control steps) so that episodes end quickly.
"""

from __future__ import annotations

import numpy as np
import pytest

import warpcatch
from warpcatch.errors import WarpcatchError

N = 8
EPISODE_TIME = 0.2  # 10 control steps


@pytest.fixture(scope="module")
def venv():
    v = warpcatch.make_vec_env("reach", N, seed=0, episode_time=EPISODE_TIME)
    yield v
    v.close()


def test_is_an_sb3_vecenv_with_boxes(venv):
    from stable_baselines3.common.vec_env import VecEnv

    assert isinstance(venv, VecEnv)
    assert venv.num_envs == N
    assert venv.observation_space.shape == (19,)
    assert venv.action_space.shape == (6,)
    assert np.all(venv.action_space.low == -1) and np.all(venv.action_space.high == 1)
    obs = venv.reset()
    assert obs.shape == (N, 19) and obs.dtype == np.float32
    assert all(venv.observation_space.contains(o) for o in obs)


def test_auto_reset_terminal_observation_and_episode_info(venv):
    venv.reset()
    steps = venv.get_attr("max_episode_steps")[0]
    assert steps == 10
    total = np.zeros(N)
    ended = np.zeros(N, int)
    rng = np.random.default_rng(0)
    for t in range(steps):
        obs, rew, dones, infos = venv.step(rng.uniform(-0.3, 0.3, (N, 6)).astype(np.float32))
        assert rew.shape == (N,) and rew.dtype == np.float32
        total += rew
        ended += dones
        for i in np.flatnonzero(dones):
            info = infos[i]
            assert info["terminal_observation"].shape == (19,)
            assert not np.array_equal(info["terminal_observation"], obs[i])  # obs is the next episode's
            assert set(info["episode"]) == {"r", "l", "t"}
            assert info["episode"]["l"] == t + 1
            assert info["episode"]["r"] == pytest.approx(total[i], rel=1e-4, abs=1e-4)
            if t + 1 < steps:  # ended before the time limit: terminated, not truncated
                assert info["TimeLimit.truncated"] is False
            assert "is_success" in info
            total[i] = 0.0
        for i in np.flatnonzero(~dones):
            assert infos[i] == {}
    # at the time limit every world ended (and was reset): no world is left mid-episode
    assert dones.all() and (ended >= 1).all()


def test_truncation_at_time_limit(venv):
    venv.reset()
    for _ in range(10):
        obs, rew, dones, infos = venv.step(np.zeros((N, 6), np.float32))
    assert dones.all()  # zero twist: the arm stays put, nothing terminates; all time out
    assert all(info["TimeLimit.truncated"] for info in infos)


def test_nan_actions_raise(venv):
    venv.reset()
    a = np.zeros((N, 6), np.float32)
    a[3, 2] = np.nan
    with pytest.raises(WarpcatchError, match="NaN"):
        venv.step(a)
    with pytest.raises(WarpcatchError, match="shape"):
        venv.step(np.zeros((N, 5), np.float32))


def test_seed_makes_reset_reproducible(venv):
    venv.seed(5)
    a = venv.reset()
    venv.seed(5)
    b = venv.reset()
    venv.seed(6)
    c = venv.reset()
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_attrs_methods_and_wrapped(venv):
    import gymnasium as gym

    assert venv.get_attr("obs_dim") == [19] * N
    assert venv.get_attr("num_envs", indices=[0, 1]) == [N, N]
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * N
    venv.set_attr("success_steps", 50)
    assert venv.get_attr("success_steps", indices=0) == [50]
    assert len(venv.env_method("ping")) == N
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")


def test_render_rgb_array_is_a_frame_of_the_world(venv, gl):
    venv.reset()
    frame = venv.render("rgb_array")
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.shape == (240, 320, 3)
    assert frame.std() > 1.0  # a picture, not a blank
    other = venv.render_world(1)
    assert other.shape == frame.shape and not np.array_equal(other, frame)  # each world shows its own state


def test_render_other_modes_are_refused(venv):
    with pytest.raises(WarpcatchError, match="rgb_array"):
        venv.render("human")


def test_works_under_sb3_wrappers(venv):
    from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor, VecNormalize

    w = VecCheckNan(VecNormalize(VecMonitor(venv)), raise_exception=True)
    obs = w.reset()
    assert obs.shape == (N, 19)
    seen_episode = False
    for _ in range(12):
        obs, rew, dones, infos = w.step(np.zeros((N, 6), np.float32))
        seen_episode |= any("episode" in i for i in infos)
        assert np.isfinite(obs).all() and np.isfinite(rew).all()
    assert seen_episode


def test_ppo_trains_through_it_without_dummyvecenv(venv):
    import torch
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, device="cpu", seed=0,
                policy_kwargs={"net_arch": [32, 32]})
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    # the rollouts it collected were used: gradient updates changed the policy
    assert any(not torch.equal(a, b) for a, b in zip(before, model.policy.parameters()))


def test_shards_split_worlds_over_processes():
    v = warpcatch.make_vec_env("reach", 4, seed=1, shards=2, episode_time=EPISODE_TIME)
    try:
        assert v.nshard == 2
        obs = v.reset()
        assert obs.shape == (4, 19)
        assert not np.array_equal(obs[:2], obs[2:])  # each shard has its own seed
        for _ in range(10):
            obs, rew, dones, infos = v.step(np.zeros((4, 6), np.float32))
        assert dones.all() and all("terminal_observation" in i for i in infos)
        assert v.get_attr("num_envs") == [2, 2, 2, 2]
        with pytest.raises(WarpcatchError, match="NaN"):
            v.step(np.full((4, 6), np.nan, np.float32))
    finally:
        v.close()


def test_gym_view_hides_the_auto_reset():
    """The step that ends an episode returns that episode's last observation and its totals;
    the next reset starts a new one. (gymnasium's env checker runs in test_task_contract.)"""
    from warpcatch.gym_env import TaskGymEnv

    env = TaskGymEnv("reach", seed=0, episode_time=EPISODE_TIME)
    obs, _ = env.reset(seed=3)
    prev, total = obs, 0.0
    for t in range(10):
        obs, r, term, trunc, info = env.step(np.zeros(6, np.float32))
        total += r
        assert (term or trunc) == (t == 9)
        if t < 9:
            prev = obs
    assert trunc and not term
    assert info["episode"]["l"] == 10 and info["episode"]["r"] == pytest.approx(total, rel=1e-5, abs=1e-5)
    assert isinstance(info["is_success"], bool)
    # zero twist: the hand hardly moves, so the last observation continues the episode ...
    assert np.allclose(obs, prev, atol=1e-2)
    # ... while the auto-reset world already holds the next episode's target
    nxt, _ = env.reset()
    assert not np.allclose(nxt, obs, atol=1e-2)
    env.close()


def test_unknown_task_and_option_are_clear_errors():
    with pytest.raises(WarpcatchError, match="unknown task"):
        warpcatch.make_vec_env("juggle", 2)
    with pytest.raises(WarpcatchError, match=r"unknown ReachConfig option\(s\) colour"):
        warpcatch.make_task("reach", 2, colour="red")
