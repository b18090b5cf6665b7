"""Pieces every catching task shares: reward buffers over the simulator's state views."""

from __future__ import annotations

import warp as wp

from warpcatch.sim import kernels as RK


class RewardBuffers:
    """Per-world reward and term arrays on the simulator's device, allocated once."""

    def __init__(self, nworld: int, device):
        self.reward = wp.zeros(nworld, dtype=wp.float32, device=device)
        self.terms = wp.zeros((nworld, 3), dtype=wp.float32, device=device)


def grasp_reward_batch(sim, buf: RewardBuffers, weights=(1.0, 1.0, 1.0), active=None) -> wp.array:
    """Eq. (3)-(4) over all worlds against the live object, into ``buf``; returns ``buf.reward``."""
    RK.launch_grasp_reward(
        keypoints=sim.kp_pos, p_object=sim.obj_pos, contact=sim.kp_contact, p_hand=sim.palm_pos,
        v_hand=sim.palm_linvel, v_object=sim.obj_linvel,
        reward=buf.reward, terms=buf.terms, weights=weights, active=active,
    )
    return buf.reward
