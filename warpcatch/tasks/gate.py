"""The gating task (paper III-E): blend the frozen reaching and grasping policies.

Task: the catching episode of :mod:`warpcatch.tasks.catch` (same throws, frozen predictor and
quality network, same success rule and failure reasons), without the hard switch: at every
control step both frozen policies act, the reaching policy towards the target's pre-catch pose
(fingers open) and the grasping policy on the live object (its phase flag set), and the agent's
gating weight w_g in [0, 1] blends them: a = w_g a_g + (1 - w_g) a_r (paper III-E), in the
policies' common normalised action space (hand twist in the palm frame, then the 16 finger
targets over their ranges; the reaching policy's fingers are the open hand).

Observation: S_r (the reaching policy's 19 floats: target relative to the palm, v_a, rotation
matrix) then S_g (the grasping policy's 39): 58 floats, the paper's S_r U S_g.
Action: one float in [-1, 1], w_g = (action + 1) / 2 (:func:`gate_weight`).

With ``gate_prior = "switch"`` (ours; the gate recipe's, docs/catch.md) the gating network is a
residual on the hand-coded switch: s = 1 from the first step the target is predicted to be
reached within ``gate_prior_time`` (the hard switch of the catching task, sticky), else 0;
w_g = clip(s + action, 0, 1), so a zero action is the hand-coded switch; s as of the step
before is a 59th observation float.
Reward: w_r R_r + w_g R_g with w_r = 1 - w_g (paper III-E); R_r is eq. 2 against the target
(0 while there is none yet), R_g eq. 3 against the live object, each with the paper's plain sum.
For the failure reasons, "the switch" is the first step with w_g > 0.5.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from warpcatch.configs import spec
from warpcatch.errors import WarpcatchError, fail
from warpcatch.sim import kernels as RK
from warpcatch.tasks.catch import CatchConfig, CatchTask, prior_settings
from warpcatch.tasks.common import RewardBuffers

GATE_PRIORS = ("none", "switch")


def gate_weight(action, switched, prior: str = "none") -> np.ndarray:
    """The gating weight w_g in [0, 1] from the gating network's action in [-1, 1] (n,):
    (action + 1) / 2 with ``prior`` "none" (paper III-E), or clip(s + action, 0, 1) with
    "switch" (ours), s (n,) the hand-coded switch's state (``switched``: 0 or 1)."""
    if prior not in GATE_PRIORS:
        raise WarpcatchError(f"gate prior must be one of {GATE_PRIORS}, not {prior!r}")
    a = np.asarray(action, np.float64)
    if prior == "switch":
        return np.clip(np.asarray(switched, np.float64) + a, 0.0, 1.0)
    return np.clip((a + 1.0) / 2.0, 0.0, 1.0)


def gate_obs_dim(prior: str = "none", sg_dim: int = 39) -> int:
    """The gating network's observation width: S_r (19) ++ S_g (``sg_dim``: 39 for the Allegro hand's
    16 finger joints), plus s with the switch prior."""
    return 19 + int(sg_dim) + int(prior == "switch")


def gate_observation(s_r, s_g, switched, prior: str = "none") -> np.ndarray:
    """The gating network's observation (n, :func:`gate_obs_dim`): S_r ++ S_g, then with the
    switch prior the hand-coded switch's state s (``switched``) as a float."""
    parts = [s_r, s_g]
    if prior == "switch":
        parts.append(np.asarray(switched, np.float32)[:, None])
    return np.concatenate(parts, axis=1)


@dataclasses.dataclass(frozen=True)
class GateConfig(CatchConfig):
    grasp_checkpoint: str = spec("", help="the frozen grasping policy (default the shipped one)")
    reach_reward_weights: tuple = spec((1.0, 1.0, 1.0), lo=0.0, hi=1e6, length=3, help="eq. 2's terms in R_r")
    # ours: the gating network as a residual on the hand-coded switch (module docstring; the
    # gate recipe says why)
    gate_prior: str = spec("none", choices=GATE_PRIORS, help="switch: w_g = clip(s + action, 0, 1)")
    # (the prior's T is this, not switch_time: the catching task's T of the hard-switch rows)
    gate_prior_time: float = spec(0.15, lo=0.0, hi=2.0, help="s: the prior's switch time T (Table I's hard switch)")

    def check(self):
        if self.action_rate_penalty:
            return "action_rate_penalty", "the grasping task's (the gate acts through the frozen policies)"
        return super().check()


class GateTask(CatchTask):
    """Batched catching episodes with the gating network in control (module docstring)."""

    name = "gate"
    obs_dim = 58
    act_dim = 1
    reward_term_names = ("reach", "grasp", "hold")

    def __init__(self, num_envs: int = 64, device: str = "cpu", seed: int = 0, config: GateConfig = GateConfig()):
        from warpcatch.paths import shipped_checkpoint
        from warpcatch.policies import load_policy

        self.grasp = load_policy(config.grasp_checkpoint or shipped_checkpoint("grasp", config.robot))
        if self.grasp.extra.get("task") != "catch":
            raise fail(self.grasp.path, "not a grasping policy (trained on the catching task)")
        from warpcatch.system.targets import check_robot

        check_robot(self.grasp, config.robot)
        n = int(num_envs)
        self._gate_prior = config.gate_prior
        self.w_g = np.zeros(n)
        self.prior_on = np.zeros(n, bool)  # the hand-coded switch's state s (gate_prior "switch")
        self._reach_obs = np.zeros((n, 19), np.float32)
        self._have = np.zeros(n, bool)
        # the grasping policy acts as it was trained: with its prior, if it had one
        gcfg = self.grasp.extra.get("task_config") or {}
        prior = prior_settings(gcfg)
        # ... and sensing what it was trained to sense (S_g is its input, and part of the gate's)
        config = dataclasses.replace(config, observe_touch=bool(gcfg.get("observe_touch", False)), **prior)
        super().__init__(num_envs, device, seed, config)
        self.reach_buf = RewardBuffers(self.num_envs, self.device)
        # eq. 2's inputs on the device, allocated once and refilled every step
        z = lambda dt: wp.zeros(self.num_envs, dtype=dt, device=self.device)  # noqa: E731
        self._reach_in = {"target": z(wp.vec3), "v_approach": z(wp.vec3), "axis": z(wp.vec3), "has_axis": z(wp.int32)}

    def _dims(self, nhand: int) -> tuple[int, int]:
        """(obs_dim, act_dim): S_r ++ S_g (++ s), and w_g's one action."""
        from warpcatch.tasks.catch import catch_obs_dim

        return gate_obs_dim(self._gate_prior, catch_obs_dim(nhand, self.cfg.observe_touch)), 1

    def _reset_worlds(self, mask: np.ndarray) -> None:
        super()._reset_worlds(mask)
        self.w_g[mask] = 0.0
        self.prior_on[mask] = False
        self._reach_obs[mask] = 0.0
        self._have[mask] = False

    def _observe(self) -> np.ndarray:
        # S_r of the current hand pose against the latest target (the selector updated it at the
        # start of this step), not the reaching policy's input from before the step
        if hasattr(self, "v_approach"):
            from warpcatch.tasks.reach import reach_observation

            v, sel = self.sim.views, self.selector
            r = np.clip(reach_observation(v["palm_pos"], v["palm_quat"], sel.target_pos, sel.target_quat,
                                          self.v_approach, self.reach_rotmat), -3.0, 3.0)
            self._reach_obs = np.where(self._have[:, None], r, 0.0).astype(np.float32)
        return gate_observation(self._reach_obs, self.grasp_observation(np.ones(self.num_envs)), self.prior_on,
                                self.cfg.gate_prior)

    def _controls(self, action: np.ndarray):
        n = self.num_envs
        a_r6, self._reach_obs, self._have = self._reach_actions(np.ones(n, bool))
        open_a = 2.0 * (self.hand_open - self.hand_lo) / np.maximum(self.hand_hi - self.hand_lo, 1e-6) - 1.0
        a_r = np.concatenate([a_r6, np.tile(open_a, (n, 1))], axis=1)
        a_g = self.with_prior(self.grasp(self.grasp_observation(np.ones(n))))
        cfg = self.cfg
        if cfg.gate_prior == "switch":  # the catching task's hard switch, sticky
            self.prior_on |= self._have & (self.selector.arrival <= cfg.gate_prior_time)
        w = gate_weight(np.asarray(action, np.float64)[:, 0], self.prior_on, cfg.gate_prior)
        self.w_g = w
        a = w[:, None] * a_g + (1.0 - w[:, None]) * a_r
        from warpcatch.tasks.reach import action_to_twist

        twist = action_to_twist(a[:, :6], self._palm_rot(), cfg.max_linear_speed, cfg.max_angular_speed, "palm")
        fingers = self.fingers_from_action(a[:, 6:])
        switch = (self.phase == 0) & (w > 0.5)
        self.phase[switch] = 1
        self.switch_step[switch] = self._ep_length[switch]
        return twist, fingers, self.phase == 1

    def _rewards(self, after: np.ndarray):
        sim, sel, b = self.sim, self.selector, self._reach_in
        b["target"].assign(sel.target_pos.astype(np.float32))
        b["v_approach"].assign(self.v_approach.astype(np.float32))
        b["axis"].assign(self.target_axis.astype(np.float32))
        b["has_axis"].assign(self.object_has_axis[self.variant].astype(np.int32))
        RK.launch_reach_reward(keypoints=sim.kp_pos, p_object=b["target"], palm_normal=sim.palm_normal,
                               v_approach=b["v_approach"], hand_axis=sim.palm_major, object_axis=b["axis"],
                               has_axis=b["has_axis"], reward=self.reach_buf.reward, terms=self.reach_buf.terms,
                               weights=self.cfg.reach_reward_weights)
        r_r = np.where(self._have, self.reach_buf.reward.numpy(), 0.0)
        terms = self.grasp_terms()
        r_g = terms @ np.asarray(self.cfg.reward_weights, np.float64)
        w = self.w_g
        contributions = {"reach": ((1.0 - w) * r_r).astype(np.float32), "grasp": (w * r_g).astype(np.float32)}
        reward = (contributions["reach"] + contributions["grasp"]).astype(np.float32)
        return reward, contributions, terms

    def _apply_and_step(self, action: np.ndarray):
        tr = super()._apply_and_step(action)
        tr.acted = None  # the gate's weight acts at every step
        tr.info["w_g"] = self.w_g.copy()
        tr.info["hand_object_distance"] = np.linalg.norm(self.sim.views["obj_pos"] - self.grasp_centre(), axis=1)
        return tr
