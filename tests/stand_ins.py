"""Stand-in modules for the tests of the catching system's pieces (no trained network needed), and
assertions several test files share."""

from __future__ import annotations

import numpy as np

from warpcatch.system.targets import DT


class Ballistic:
    """A stand-in predictor: constant velocity from the newest state, counting its calls."""

    window = 10

    def __init__(self):
        self.calls = 0

    def predict_trajectory(self, states, max_horizon, stop_x):
        self.calls += 1
        last = states[:, -1]
        t = (np.arange(max_horizon) + 1) * DT
        traj = np.repeat(last[:, None], max_horizon, axis=1)
        traj[:, :, 0:3] = last[:, None, 0:3] + last[:, None, 7:10] * t[None, :, None]
        return traj, traj[:, :, 0] >= stop_x


def closest_scorer(obj_pos, obj_quat, obj_vel, hand_pos, hand_quat):
    """A stand-in quality network: the closer a candidate to the hand, the better."""
    hp = np.asarray(hand_pos)[:, None] if np.ndim(hand_pos) == 2 else hand_pos
    return -np.linalg.norm(np.asarray(obj_pos) - hp, axis=-1)


def assert_contacts_only_where_active(sim, throws, variants, touches, steps: int = 2) -> None:
    """Pin the objects at ``throws`` (held), step, and check that a world has floor contacts, and
    contacts at all, exactly where ``touches`` says its active variant reaches the floor."""
    sim.reset(throws=throws, hold=True, variants=variants)
    for _ in range(steps):
        info = sim.step()
        assert info["reset_overflow"] == 0 and info["reset_nonfinite"] == 0
        assert np.array_equal(sim.views["floor_contact"] != 0, touches)
        nacon = int(sim.d.nacon.numpy()[0])
        assert set(sim.d.contact.worldid.numpy()[:nacon].tolist()) == set(np.flatnonzero(touches).tolist())
