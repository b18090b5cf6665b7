"""PPO training details of ours (``warpcatch.learn.ppo``), on a toy VecEnv: no simulator."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from warpcatch.learn.ppo import PPOConfig, mask_advantages, train_ppo


def test_mask_advantages_normalises_the_executed_samples_and_zeroes_the_rest():
    rng = np.random.default_rng(0)
    adv = rng.normal(3.0, 2.0, (16, 8))
    acted = rng.random((16, 8)) < 0.3
    want = adv.copy()
    sel = want[acted]
    want[acted] = (sel - sel.mean()) / (sel.std() + 1e-8)
    want[~acted] = 0.0
    out = mask_advantages(adv, acted)
    assert out is adv  # in place: SB3's buffer is what its update reads
    np.testing.assert_allclose(adv, want)
    assert adv[acted].mean() == pytest.approx(0.0, abs=1e-12) and adv[acted].std() == pytest.approx(1.0)
    none = rng.normal(size=(4, 2))
    np.testing.assert_array_equal(mask_advantages(none, np.zeros((4, 2), bool)), 0.0)
    one = np.zeros((4, 2), bool)
    one[1, 1] = True
    np.testing.assert_array_equal(mask_advantages(rng.normal(size=(4, 2)), one), 0.0)  # one sample: 0


class ToyVecEnv(VecEnv):
    """Random observations and rewards that depend on the action; ``last_acted`` as given."""

    render_mode = None

    def __init__(self, n=4, acted=False):
        super().__init__(n, spaces.Box(-1, 1, (3,), np.float32), spaces.Box(-1, 1, (2,), np.float32))
        self.obs_dim, self.act_dim = 3, 2
        self.rng = np.random.default_rng(0)
        self.last_acted = np.full(n, acted)
        self.t = 0

    def reset(self):
        self.t = 0
        return self.rng.uniform(-1, 1, (self.num_envs, 3)).astype(np.float32)

    def step_async(self, actions):
        self.actions = np.asarray(actions)

    def step_wait(self):
        self.t += 1
        reward = (self.actions[:, 0] + 0.1 * self.rng.normal(size=self.num_envs)).astype(np.float32)
        done = np.full(self.num_envs, self.t % 5 == 0)
        infos = [{"terminal_observation": np.zeros(3, np.float32), "episode": {"r": 0.0, "l": 5, "t": 0.0}}
                 if d else {} for d in done]
        return self.reset() if done[0] else self.rng.uniform(-1, 1, (self.num_envs, 3)).astype(np.float32), \
            reward, done, infos

    def close(self):
        pass

    def get_attr(self, name, indices=None):
        return [getattr(self, name)] * self.num_envs

    def set_attr(self, name, value, indices=None):
        setattr(self, name, value)

    def env_method(self, name, *args, indices=None, **kw):
        return [getattr(self, name)(*args, **kw)] * self.num_envs

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * self.num_envs


@pytest.mark.parametrize("mask", [False, True])
def test_actions_the_task_did_not_execute_do_not_move_the_policy(tmp_path, mask):
    """Every action unexecuted (``last_acted`` all False): with ``mask_unused_actions`` the actor
    (mean and exploration noise) stays exactly as it started while the critic learns; without it
    the actor moves too."""
    import torch

    from warpcatch.nets.checkpoint import load_checkpoint

    cfg = PPOConfig(total_steps=128, n_steps=16, batch_size=32, n_epochs=2, net_arch=(8, 8), checkpoint_every=10**6,
                    mask_unused_actions=mask, curve_window=4)
    torch.manual_seed(0)
    train_ppo(make_env=lambda: ToyVecEnv(acted=False), cfg=cfg, out_dir=tmp_path / "run", task="toy",
              task_config={}, seed=0, progress=False)
    sd = load_checkpoint(tmp_path / "run" / "model.pt").state_dict
    # the same seed's untrained policy (stopped before its first rollout), for comparison
    train_ppo(make_env=lambda: ToyVecEnv(acted=False), cfg=cfg, out_dir=tmp_path / "init", task="toy",
              task_config={}, seed=0, progress=False, stop_after_steps=0)
    sd0 = load_checkpoint(tmp_path / "init" / "last.pt").state_dict
    actor = [k for k in sd if k.startswith(("policy.mlp_extractor.policy_net", "policy.action_net", "policy.log_std"))]
    critic = [k for k in sd if k.startswith(("policy.mlp_extractor.value_net", "policy.value_net"))]
    assert actor and critic
    actor_moved = any(not torch.equal(sd[k], sd0[k]) for k in actor)
    assert actor_moved != mask
    assert any(not torch.equal(sd[k], sd0[k]) for k in critic)
