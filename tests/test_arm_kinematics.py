"""Host-side batched arm kinematics (warpcatch.sim.arm_kinematics) against MuJoCo's own."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from warpcatch.assets.scene import build_scene
from warpcatch.errors import WarpcatchError
from warpcatch.sim.arm_kinematics import ArmKinematics


@pytest.fixture(scope="module")
def scene():
    return build_scene(("ball",), object_contacts=False)


def test_fk_and_jacobian_match_mujoco(scene):
    kin = ArmKinematics(scene)
    m, d = scene.mjm, mujoco.MjData(scene.mjm)
    rng = np.random.default_rng(0)
    q = rng.uniform(kin.q_lo, kin.q_hi, size=(12, kin.narm))
    tool = np.array([0.02, -0.01, 0.05])
    p, r, jac = kin.fk(q)
    _, _, jac_tool = kin.fk(q, tool)
    for i in range(len(q)):
        d.qpos[:] = scene.start_qpos()
        d.qpos[scene.arm_qpos] = q[i]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        assert np.allclose(d.site_xpos[scene.palm_site], p[i], atol=1e-12)
        assert np.allclose(d.site_xmat[scene.palm_site].reshape(3, 3), r[i], atol=1e-12)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, scene.palm_site)
        assert np.allclose(np.concatenate([jp, jr])[:, scene.arm_dof], jac[i], atol=1e-12)
        point = d.site_xpos[scene.palm_site] + d.site_xmat[scene.palm_site].reshape(3, 3) @ tool
        mujoco.mj_jac(m, d, jp, jr, point, scene.palm_body)
        assert np.allclose(np.concatenate([jp, jr])[:, scene.arm_dof], jac_tool[i], atol=1e-12)


def test_solve_reaches_poses_the_arm_can_take(scene):
    kin = ArmKinematics(scene)
    rng = np.random.default_rng(1)
    q0 = np.asarray(scene.arm_start, float)
    # poses of configurations not far from the start, inside the ranges: reachable by construction
    q_true = np.clip(q0 + rng.uniform(-0.5, 0.5, size=(64, kin.narm)), kin.q_lo + 0.15, kin.q_hi - 0.15)
    tool = np.array([0.0, 0.0, 0.04])
    p, r, _ = kin.fk(q_true)
    pos = p + r @ tool
    normal, axis = r @ kin.palm_normal, r @ kin.palm_major
    axis[::2] = 0.0  # every other pose: no axis to align (a ball)
    sol = kin.solve(q0, tool, pos, normal, axis, iters=100)
    assert np.median(sol.position_error) < 1e-4 and np.quantile(sol.position_error, 0.9) < 2e-3
    assert np.quantile(sol.normal_dot, 0.1) > 0.999 and np.quantile(sol.axis_dot, 0.1) > 0.999
    assert (sol.axis_dot[::2] == 1.0).all()
    assert (sol.q >= kin.q_lo + 0.05 - 1e-12).all() and (sol.q <= kin.q_hi - 0.05 + 1e-12).all()
    assert (sol.manipulability > 0).all()
    # a point 3 m away is not reachable: the solution reports a large error
    far = kin.solve(q0, tool, pos[:4] + [3.0, 0.0, 0.0], normal[:4], iters=40)
    assert (far.position_error > 1.0).all()


def test_no_robot_is_a_clear_error():
    with pytest.raises(WarpcatchError, match="no robot arm"):
        ArmKinematics(build_scene(("ball",), robot=False))
