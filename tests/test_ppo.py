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


class CurriculumToyVecEnv(ToyVecEnv):
    """The toy env, recording each ``set_curriculum`` call with the steps taken so far."""

    def __init__(self, calls):
        super().__init__(acted=True)
        self.calls, self.steps = calls, 0

    def step_wait(self):
        self.steps += self.num_envs
        return super().step_wait()

    def set_curriculum(self, changes):
        self.calls.append((self.steps, dict(changes)))


def test_a_curriculum_sets_each_phase_at_its_step_and_a_resume_continues_its_phase(tmp_path):
    """Phase 0 before the first reset, the recipe's own value once the phase's last step is past
    (at the next rollout: 64 samples each here), and a run resumed after the phase starts in the
    task's own settings."""
    import dataclasses

    @dataclasses.dataclass(frozen=True)
    class Final:
        obs_noise_levels: tuple = (0.0, 0.5, 1.0)

    cfg = PPOConfig(total_steps=256, n_steps=16, batch_size=32, n_epochs=1, net_arch=(8,), checkpoint_every=64,
                    curve_window=4, lr_schedule="phases")
    cur = [{"until_step": 128, "task": {"obs_noise_levels": (0.0,)}}]
    calls = []
    kw = dict(cfg=cfg, out_dir=tmp_path / "run", task="toy", task_config=Final(), seed=0, progress=False,
              curriculum=cur)
    train_ppo(make_env=lambda: CurriculumToyVecEnv(calls), stop_after_steps=192, **kw)
    assert calls == [(0, {"obs_noise_levels": (0.0,)}), (128, {"obs_noise_levels": (0.0, 0.5, 1.0)})]
    calls.clear()
    train_ppo(make_env=lambda: CurriculumToyVecEnv(calls), resume=True, **kw)
    assert calls == [(0, {"obs_noise_levels": (0.0, 0.5, 1.0)})]  # set once, before the resumed run's reset


def test_phase_learning_rate_decays_to_zero_in_each_phase():
    from warpcatch.errors import WarpcatchError
    from warpcatch.learn.ppo import curriculum_phase, learning_rate_schedule, phase_bounds

    bounds = phase_bounds([{"until_step": 800, "task": {}}], 1200)
    assert bounds == [800, 1200]
    assert [curriculum_phase(bounds, s) for s in (0, 799, 800, 1199, 1200)] == [0, 0, 1, 1, 1]
    lr = learning_rate_schedule(PPOConfig(learning_rate=1e-3, lr_schedule="phases"), bounds)
    steps = np.array([0, 400, 799, 800, 1000, 1200])
    got = [lr(1.0 - s / 1200) for s in steps]  # SB3 passes the remaining progress
    want = [1e-3, 5e-4, 1e-3 / 800, 1e-3, 5e-4, 0.0]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    linear = learning_rate_schedule(PPOConfig(learning_rate=1e-3, lr_schedule="linear"), bounds)
    np.testing.assert_allclose([linear(1.0 - s / 1200) for s in steps], 1e-3 * (1.0 - steps / 1200))
    # SB3 asks after each rollout: the rate is the rollout's first step's, in the phase it was
    # collected in (rollouts of 300 here: 600-900 is phase 0's last, 900-1200 phase 1's first)
    per_rollout = learning_rate_schedule(PPOConfig(learning_rate=1e-3, lr_schedule="phases"), bounds, rollout=300)
    got = [per_rollout(1.0 - end / 1200) for end in (300, 600, 900, 1200)]
    np.testing.assert_allclose(got, [1e-3, 1e-3 * 500 / 800, 1e-3 * 200 / 800, 1e-3 * 300 / 400])
    # without a curriculum, phases is linear
    one = learning_rate_schedule(PPOConfig(learning_rate=1e-3, lr_schedule="phases"), phase_bounds([], 1200))
    assert one(0.25) == pytest.approx(2.5e-4)
    for bad in ([{"until_step": 1200, "task": {}}], [{"until_step": 600, "task": {}}, {"until_step": 300, "task": {}}]):
        with pytest.raises(WarpcatchError, match="in order inside the run"):
            phase_bounds(bad, 1200)


def test_the_grasp_recipe_trains_two_thirds_exact_then_its_noise_mix():
    from warpcatch.learn.recipes import GATE, GRASP, PAPER_RECIPES, get_recipe

    steps = GRASP.curriculum_steps(12_000_000)
    assert steps == [{"until_step": 8_000_000, "task": {"obs_noise_levels": [0.0]}}]
    assert GRASP.task_options()["obs_noise_levels"] == (0.0, 0.3333333, 1.0)  # the final episode: the mix
    assert GRASP.describe()["curriculum"][0]["settings"] == {"obs_noise_levels": [0.0]}
    assert get_recipe("grasp", "candidate").curriculum == GRASP.curriculum
    assert not GATE.curriculum and GATE.ppo.lr_schedule == "linear"
    assert not PAPER_RECIPES["grasp"].curriculum and PAPER_RECIPES["grasp"].ppo.lr_schedule == "linear"
