"""The arm and finger servos: published speed limits reached and never exceeded, acceleration
limits held, fingers rate-limited, arbitrary start states (docs/simulator.md)."""

from __future__ import annotations

import numpy as np
import pytest

from warpcatch.errors import WarpcatchError
from warpcatch.sim.simulator import SimConfig, Simulator

NARM = 7


@pytest.fixture(scope="module")
def sim():
    return Simulator(SimConfig(nworld=NARM, objects=("cylinder0", "ball"), object_contacts=False))


def _away_from_limits(sim):
    lo, hi, q0 = sim.arm_lo, sim.arm_hi, sim.scene.arm_start
    return np.where(hi - q0 > q0 - lo, 1.0, -1.0)


def test_full_command_reaches_the_velocity_limit_and_never_exceeds_it(sim):
    """World j commands joint j at twice its limit: it gets >= 95 % and never more than 100 %."""
    lim = sim.arm_vel_limit
    sim.reset(hold=True)
    sim.set_joint_velocity(np.diag(_away_from_limits(sim) * lim * 2.0).astype(np.float32))
    dof = sim.scene.arm_dof
    speeds = []
    for _ in range(int(round(0.6 / sim.control_dt))):
        sim.step()
        speeds.append(np.abs(sim.d.qvel.numpy()[np.arange(NARM), dof[np.arange(NARM)]]))
    peak = sim.views["arm_peak_qd"][np.arange(NARM), np.arange(NARM)]  # over every physics step
    assert (peak >= 0.95 * lim).all(), peak / lim
    assert (peak <= lim).all(), peak / lim
    assert (np.max(speeds, axis=0) <= peak + 1e-6).all()  # the peak view really covers the control steps
    assert not (sim.views["flags"] & 4).any()  # no torque limit hit on the way


def test_commanded_acceleration_respects_franka_limits(sim):
    lim_a = sim.arm_acc_limit
    sim.reset(hold=True)
    sim.set_joint_velocity(np.diag(_away_from_limits(sim) * sim.arm_vel_limit * 2.0).astype(np.float32))
    prev_cmd = sim.cmd_vel.numpy().copy()
    prev_qd = sim.d.qvel.numpy()[:, sim.scene.arm_dof].copy()
    measured = []
    for _ in range(15):
        sim.step()
        cmd = sim.cmd_vel.numpy().copy()
        acc_cmd = np.abs(cmd - prev_cmd) / sim.control_dt
        assert (acc_cmd <= lim_a * (1 + 1e-5)).all()
        assert (np.abs(sim.cmd_acc.numpy()) <= lim_a * (1 + 1e-5)).all()
        qd = sim.d.qvel.numpy()[:, sim.scene.arm_dof]
        measured.append(np.abs(qd - prev_qd) / sim.control_dt)
        prev_cmd, prev_qd = cmd, qd.copy()
    # The joints themselves follow the commanded acceleration, but in the first control step a
    # joint accelerates faster than commanded: its servo's inertial feed-forward uses M_ii, while
    # the instant response is 1 / (M^-1)_ii (its neighbours not yet braced). Measured: up to 1.43 x
    # the limit over that step (docs/simulator.md); bounded here at 1.5 x, and it does use the limit.
    measured = np.max(measured, axis=0)[np.arange(NARM), np.arange(NARM)]
    assert (measured <= 1.5 * lim_a).all(), measured / lim_a
    assert (measured >= 0.8 * lim_a).all(), measured / lim_a


def test_fingers_move_at_most_at_their_velocity_limit(sim):
    sim.reset(hold=True)
    sim.set_joint_velocity(np.zeros((NARM, NARM), np.float32))
    # curl every finger's flexion joints at once, far (80 % of their range) but not into each
    # other (the hand collides with itself: a fully closed hand stops on its own fingers)
    lo, hi = sim.hand_lo, sim.hand_hi
    goal = lo + 0.8 * (hi - lo)
    keep = (np.arange(len(lo)) % 4 == 0) | (np.arange(len(lo)) >= 12)  # spreads and the thumb stay open
    goal[keep] = sim.scene.hand_open[keep]
    targets = np.tile(goal, (NARM, 1)).astype(np.float32)
    sim.set_fingers(targets)
    hand_dof = sim.scene.hand_dof
    peak = np.zeros(len(hand_dof))
    q_prev = sim.views["finger_q"].copy()
    for _ in range(25):  # 0.5 s: 1.9 rad at most at 6.3 rad/s, and settling
        sim.step()
        qd = np.abs(sim.d.qvel.numpy()[:, hand_dof]).max(axis=0)
        peak = np.maximum(peak, qd)
        q = sim.views["finger_q"].copy()
        # displacement per control step within the joints' limit
        assert (np.abs(q - q_prev) <= sim.hand_vel_limit * sim.control_dt).all()
        q_prev = q
    assert (peak <= sim.hand_vel_limit).all(), peak / sim.hand_vel_limit  # sampled at control steps
    moved = ~keep
    assert (peak[moved] >= 0.6 * sim.hand_vel_limit[moved]).all()  # they did move fast
    # and they got there
    np.testing.assert_allclose(sim.views["finger_q"], targets, atol=0.12)


def test_reset_to_given_joint_states(sim):
    rng = np.random.default_rng(1)
    q = rng.uniform(sim.arm_lo + 0.3, sim.arm_hi - 0.3, size=(NARM, NARM))
    qd = rng.uniform(-0.5, 0.5, size=(NARM, NARM))
    hand = rng.uniform(sim.hand_lo, sim.hand_hi, size=(NARM, len(sim.hand_lo)))
    mask = np.zeros(NARM, bool)
    mask[2:5] = True
    sim.reset()
    before = sim.views["arm_q"].copy()
    sim.reset(mask, arm_q=q[mask], arm_qd=qd[mask], hand_q=hand[mask], hold=True)
    np.testing.assert_allclose(sim.views["arm_q"][mask], q[mask], atol=1e-5)
    np.testing.assert_allclose(sim.views["finger_q"][mask], hand[mask], atol=1e-5)
    np.testing.assert_allclose(sim.d.qvel.numpy()[mask][:, sim.scene.arm_dof], qd[mask], atol=1e-5)
    np.testing.assert_allclose(sim.views["arm_q"][~mask], before[~mask])  # the others untouched
    # the servo holds the new configuration (starting from the given velocity, then braking)
    sim.set_joint_velocity(np.zeros((NARM, NARM), np.float32))
    for _ in range(40):
        sim.step()
    drift = np.abs(sim.views["arm_q"][mask] - q[mask] - 0.0)
    assert (drift < 0.15).all()  # braking from <= 0.5 rad/s at >= 7.5 rad/s^2 travels < 0.02 rad + lag
    assert (np.abs(sim.d.qvel.numpy()[mask][:, sim.scene.arm_dof]) < 0.05).all()


@pytest.mark.parametrize("kw,fault", [
    ({"arm_q": np.zeros((1, 6))}, "shape"),
    ({"arm_q": np.full((1, 7), np.nan)}, "NaN"),
    ({"arm_q": np.full((1, 7), 10.0)}, "limits"),
    ({"hand_q": np.zeros((1, 3))}, "shape"),
])
def test_bad_start_states_are_clear_errors(sim, kw, fault):
    mask = np.zeros(NARM, bool)
    mask[0] = True
    with pytest.raises(WarpcatchError, match=fault):
        sim.reset(mask, **kw)
