"""The catchability ceiling (warpcatch.analysis.catchability): the time check, a throw into an
easy pose, a throw out of reach, and the command's JSON."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from warpcatch import cli
from warpcatch.analysis import catchability as K
from warpcatch.tasks.reach import ballistic_state


@pytest.fixture(scope="module")
def model():
    return K.CatchModel()


def _start(model):
    return np.asarray(K.shipped_start())


def _start_pose(model, q):
    """World key-point median, palm normal and palm major axis at configuration q."""
    p, r, _ = model.kin.fk(np.asarray(q)[None])
    return p[0] + r[0] @ model.tool, r[0] @ model.kin.palm_normal, r[0] @ model.kin.palm_major


def _one_point(name, pos, vel, axis, t, has_axis):
    """Flights holding one throw with one candidate point."""
    return K.Flights(name, np.array([t]), pos[None, None], vel[None, None], axis[None, None], has_axis,
                     np.ones((1, 1), bool))


def test_a_point_reachable_only_with_more_time_is_rejected(model):
    cfg = K.CatchabilityConfig(throws=1)
    q0 = _start(model)
    q_goal = q0 + np.array([0.4, -0.3, 0.2, 0.3, -0.2, 0.2, 0.0])
    pos, normal, _ = _start_pose(model, q_goal)
    vel = -4.0 * normal  # a ball flying into the palm: v_a = v / |v|, -v_a = the palm normal
    sol = model.kin.solve(q0, model.tool, pos[None], normal[None], None, iters=cfg.ik_iters,
                          limit_margin=cfg.limit_margin)
    assert K.pose_valid(sol, cfg)[0]
    need = float(model.travel_time(q0, sol.q[0])) + cfg.grasp_time
    assert need > 0.3  # the pose is a real move away from the start
    late = _one_point("ball", pos, vel, np.zeros(3), need + 0.02, False)
    early = _one_point("ball", pos, vel, np.zeros(3), need - 0.02, False)
    r = model.evaluate(q0, [late, dataclasses.replace(early, name="early")], cfg)
    assert r["ball"]["share"] == 1.0
    assert r["early"]["share"] == 0.0 and r["early"]["pose_share"] == 1.0  # the pose is fine, the time is not
    # a reaction delay takes the same point out of time
    slow = dataclasses.replace(cfg, reaction_time=0.05)
    assert model.evaluate(q0, [late], slow)["ball"]["share"] == 0.0


def test_the_travel_time_is_the_simulators_formula(model):
    q0 = _start(model)
    q1 = q0.copy()
    q1[1] += 0.1  # joint 2: triangle profile, 2 sqrt(d / a), a = 7.5 rad/s^2
    assert model.travel_time(q0, q1) == pytest.approx(2.0 * np.sqrt(0.1 / 7.5))
    q1[1] += 1.0  # 1.1 rad: trapezoid d / v + v / a, v = 0.97 * 2.175
    v = 0.97 * 2.175
    assert model.travel_time(q0, q1) == pytest.approx(1.1 / v + v / 7.5)


@pytest.mark.parametrize("name", ["ball", "cylinder0"])
def test_a_throw_aimed_into_the_start_pose_is_catchable(model, name):
    """The object's flight passes through the open hand's key-point median at the start pose,
    flying into the palm, with its axis (if any) along the palm's: no move is needed."""
    cfg = K.CatchabilityConfig(throws=1, objects=(name,))
    q0 = _start(model)
    pos, normal, major = _start_pose(model, q0)
    t_hit = 0.6  # on the 10 ms grid
    vel_hit = -5.0 * normal
    p0, v0 = ballistic_state(pos[None], vel_hit[None], np.array([-t_hit]))  # back to the release
    # the object's body z axis (the cylinder's axis) along the palm's major axis, no spin
    z = major / np.linalg.norm(major)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    rot = np.stack([x, np.cross(z, x), z], axis=1)
    from warpcatch.geometry import mat_to_quat

    throws = {"pos": p0.reshape(1, 3), "linvel": v0.reshape(1, 3), "quat": mat_to_quat(rot[None]),
              "angvel": np.zeros((1, 3))}
    fl = model.flights(cfg, (name,), throws=throws)
    assert fl[0].valid.any()
    k = int(round(t_hit / cfg.step)) - 1
    assert np.allclose(fl[0].pos[0, k], pos, atol=1e-9)
    if fl[0].has_axis:
        assert abs(fl[0].axis[0, k] @ major) > 0.999
    r = model.evaluate(q0, fl, cfg)[name]
    assert r["share"] == 1.0


def test_a_throw_that_never_comes_within_reach_is_not_catchable(model):
    far = K.CatchabilityConfig(throws=20, objects=("ball",)).throw
    far = dataclasses.replace(far, pos_center=(2.75, -3.0, 0.8))  # 3 m to the side, flying along -x
    cfg = K.CatchabilityConfig(throws=20, objects=("ball", "cylinder0"), throw=far)
    fl = model.flights(cfg, cfg.objects)
    assert not fl[0].valid.any()
    r = model.evaluate(_start(model), fl, cfg)
    for name in cfg.objects:
        assert r[name]["share"] == 0.0 and r[name]["in_reach_share"] == 0.0 and r[name]["solved"] == 0


def test_more_ik_starts_never_lower_the_ceiling(model):
    cfg = K.CatchabilityConfig(throws=12, seed=3, objects=("cylinder0",))
    fl = model.flights(cfg, cfg.objects)
    one = model.evaluate(_start(model), fl, cfg)["cylinder0"]
    three = model.evaluate(_start(model), fl, dataclasses.replace(cfg, ik_seeds=3))["cylinder0"]
    assert np.all(three["caught"] >= one["caught"])
    assert one["points"] > 0 and 0.0 < one["pose_share"] <= 1.0


def test_start_pose_checks(model):
    ok = K.start_pose_checks(model, np.stack([_start(model), [0.0, 0.0, 0.0, -3.0, 0.0, 0.1, 0.0]]))
    assert ok["ok"].tolist() == [True, False]
    assert ok["manipulability"][0] == pytest.approx(0.109, abs=0.002)  # the figure ReachConfig cites
    assert ok["self_contacts"][0] == 0
    # the folded arm (elbow at its limit) puts the hand into the upper arm
    assert K.self_contacts(model.scene, np.array([0.0, 0.0, 0.0, -3.0, 0.0, 0.1, 0.0])) > 0


def test_command_prints_json_shares(capsys):
    rc = cli.main(["bench", "catchability", "--throws", "3", "--objects", "cylinder0,ball", "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    res = json.loads(out)
    assert set(res["shares"]) == {"cylinder0", "ball"}
    assert all(0.0 <= s <= 1.0 for s in res["shares"].values())
    assert res["config"]["throws"] == 3
    assert res["start"] == pytest.approx(list(K.shipped_start()))


def test_flight_rotations_spin_about_the_world_axis():
    """A cylinder turned 90 deg about z, spun at 5 rad/s about world y (its body x, a principal
    axis): its axis (body z, world z at release) turns in the world x-z plane at ~5 rad/s."""
    from warpcatch.geometry import euler_xyz_to_quat

    throws = {"pos": np.array([[2.75, -0.5, 0.8]]), "linvel": np.array([[-4.5, 0.0, 3.0]]),
              "quat": euler_xyz_to_quat(np.array([[0.0, 0.0, np.pi / 2]])), "angvel": np.array([[0.0, 5.0, 0.0]])}
    t = np.array([0.1, 0.3])
    rot = K.flight_rotations("cylinder0", throws, t)
    axis = rot[0] @ np.array([0.0, 0.0, 1.0])
    for a, tt in zip(axis, t):
        assert a == pytest.approx([np.sin(5.0 * tt), 0.0, np.cos(5.0 * tt)], abs=0.02)


def test_sampled_hand_starts_are_valid_and_the_simulator_starts_there(model):
    """Random start hand poses in a region: every one passes the start checks, its palm is in
    the box facing +x, and a simulator reset to it puts the palm there."""
    from warpcatch.sim.simulator import SimConfig, Simulator

    box = ((0.0, 0.5), (-0.7, -0.3), (0.6, 1.1))
    q = K.sample_hand_starts(model, np.random.default_rng(5), 6, box=box, cone=0.5)
    assert q.shape == (6, 7)
    assert K.start_pose_checks(model, q)["ok"].all()
    p, r, _ = model.kin.fk(q)
    for i, (lo, hi) in enumerate(box):
        assert ((p[:, i] >= lo - 0.011) & (p[:, i] <= hi + 0.011)).all()
    assert ((r @ model.kin.palm_normal)[:, 0] > np.cos(0.5) - 0.02).all()
    sim = Simulator(SimConfig(nworld=6, objects=("cylinder0", "ball"), object_contacts=False))
    sim.reset(arm_q=q, hold=True)
    np.testing.assert_allclose(sim.views["palm_pos"], p, atol=1e-4)
