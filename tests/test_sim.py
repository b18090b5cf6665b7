"""The batched simulator: resets, holding, perturbation, IK, state views, fault detection.

All tests share one or two small simulators (module-scoped) so Warp compiles few variants.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from stand_ins import assert_contacts_only_where_active

from warpcatch import config as C
from warpcatch.errors import WarpcatchError
from warpcatch.sim.simulator import PerturbConfig, SimConfig, Simulator, start_state_batch

N = 8


@pytest.fixture(scope="module")
def sim():
    return Simulator(SimConfig(nworld=N, objects=("cylinder0", "ball"), seed=3, on_overflow="reset"))


def test_views_have_batched_shapes(sim):
    v = sim.views
    assert v["obj_pos"].shape == (N, 3)
    assert v["obj_quat"].shape == (N, 4)
    assert v["kp_pos"].shape == (N, sim.k, 3)
    assert v["finger_q"].shape == (N, 16)
    assert v["arm_q"].shape == (N, 7)
    assert np.allclose(np.linalg.norm(v["palm_normal"], axis=1), 1.0, atol=1e-5)


def _euler_in_ranges(quat, center, half, tol):
    """Extrinsic x-y-z Euler angles (n, 3) of w-first quaternions, each row the triple within
    ``center`` +- ``half`` (+ ``tol``) where one exists, and whether one does. A rotation has
    two such triples, (a, b, c) and (a + pi, pi - b, c + pi); scipy returns the one with
    |b| <= pi/2, and the ranges let the pitch run over +-pi."""
    from scipy.spatial.transform import Rotation

    e = Rotation.from_quat(np.asarray(quat, float)[:, [1, 2, 3, 0]]).as_euler("xyz")
    alt = np.stack([e[:, 0] + np.pi, np.pi - e[:, 1], e[:, 2] + np.pi], axis=1)
    c, h = np.asarray(center, float), np.asarray(half, float)

    def inside(E):
        return (np.abs((E - c + np.pi) % (2 * np.pi) - np.pi) <= h + tol).all(axis=1)

    ok_e, ok_alt = inside(e), inside(alt)
    out = np.where(ok_e[:, None], e, alt)
    return c + (out - c + np.pi) % (2 * np.pi) - np.pi, ok_e | ok_alt


def test_reset_samples_throws_in_paper_ranges(sim):
    """Every sampled quantity of a reset (position, Euler orientation, linear and angular
    velocity, all three axes each) lies in the paper's centre +- half and spreads over it."""
    tc = C.ThrowConfig()
    got = {k: [] for k in ("pos", "euler", "linvel", "angvel")}
    for _ in range(25):  # 200 throws
        sim.reset()
        v = sim.views
        assert np.allclose(v["arm_q"], sim.scene.arm_start, atol=1e-5)  # arm at the start configuration
        assert np.allclose(np.linalg.norm(v["obj_quat"], axis=1), 1.0, atol=1e-5)
        # float32 quaternions: within 1e-4 rad even a few milliradians from gimbal lock
        euler, ok = _euler_in_ranges(v["obj_quat"], tc.euler_center, tc.euler_half, tol=1e-4)
        assert ok.all(), v["obj_quat"][~ok]
        got["pos"].append(v["obj_pos"].copy())
        got["euler"].append(euler)
        got["linvel"].append(v["obj_linvel"].copy())
        got["angvel"].append(v["obj_angvel"].copy())
    ranges = {"pos": (tc.pos_center, tc.pos_half, 1e-5), "euler": (tc.euler_center, tc.euler_half, 1e-4),
              "linvel": (tc.linvel_center, tc.linvel_half, 1e-4), "angvel": (tc.angvel_center, tc.angvel_half, 1e-4)}
    for key, (center, half, tol) in ranges.items():
        x = np.concatenate(got[key])
        c, h = np.asarray(center, float), np.asarray(half, float)
        assert (np.abs(x - c) <= h + tol).all(), (key, x.min(0), x.max(0))
        for axis in range(3):
            if h[axis] == 0.0:  # a fixed component (linvel y, angvel z): exactly the centre
                assert np.allclose(x[:, axis], c[axis], atol=tol), (key, axis)
            else:  # uniform over the range: both outer fifths are reached (200 draws)
                assert x[:, axis].min() < c[axis] - 0.6 * h[axis], (key, axis)
                assert x[:, axis].max() > c[axis] + 0.6 * h[axis], (key, axis)


def test_same_seed_same_throws():
    a = C.ThrowConfig().sample(np.random.default_rng(7), 5)
    b = C.ThrowConfig().sample(np.random.default_rng(7), 5)
    c = C.ThrowConfig().sample(np.random.default_rng(8), 5)
    for k in a:
        assert np.array_equal(a[k], b[k])
    for k in ("pos", "quat"):  # the seed does drive the sampling
        assert not np.allclose(a[k], c[k])


def test_masked_reset_leaves_other_worlds_untouched(sim):
    sim.reset()
    for _ in range(3):
        sim.step()
    before_q = sim.d.qpos.numpy().copy()
    before_v = sim.d.qvel.numpy().copy()
    mask = np.zeros(N, bool)
    mask[[1, 4]] = True
    sim.reset(mask)
    after_q = sim.d.qpos.numpy()
    after_v = sim.d.qvel.numpy()
    keep = ~mask
    assert np.array_equal(after_q[keep], before_q[keep])
    assert np.array_equal(after_v[keep], before_v[keep])
    assert not np.allclose(after_q[mask], before_q[mask])
    # derived state of the reset worlds is consistent with their new qpos
    v = sim.views
    assert np.allclose(v["obj_pos"][mask], after_q[mask][:, sim.scene.object_qpos : sim.scene.object_qpos + 3])


def test_variants_mix_objects_and_inertia(sim):
    sim.reset(variants=np.array([0, 1] * (N // 2)))
    assert list(sim.views["variant"]) == [0, 1] * (N // 2)
    ine = sim.m.body_inertia.numpy()[:, sim.scene.object_body]
    assert not np.allclose(ine[0], ine[1])  # cylinder vs ball
    gs = sim.m.geom_size.numpy()
    g_cyl = sim.scene.variant_geoms[0][0]
    assert np.allclose(gs[1, g_cyl], 1e-4)  # shrunk to a point in the ball's world
    assert np.allclose(gs[0, g_cyl], sim.mjm.geom_size[g_cyl])


def test_inactive_variants_make_no_contacts(sim):
    """Objects pinned where one variant's geoms touch the floor and the other's do not: a
    world has floor contacts exactly when its *active* variant touches; the inactive
    (shrunk) variant's geoms, though they would reach into the floor, make none."""
    upright = [1.0, 0.0, 0.0, 0.0]  # cylinder axis vertical: its end 4 cm into the floor, the ball clear
    lying = [0.7071068, 0.7071068, 0.0, 0.0]  # axis horizontal: the cylinder 5 mm clear, the ball 5 mm in
    pose = np.array([0, 0, 1, 1] * (N // 4))  # 0 upright at z = 0.06, 1 lying at z = 0.03
    variants = np.array([0, 1] * (N // 2))  # 0 cylinder0, 1 ball
    th = {
        "pos": np.array([[1.5, -0.3 + 0.1 * i, 0.06 if pose[i] == 0 else 0.03] for i in range(N)]),
        "quat": np.array([upright if p == 0 else lying for p in pose]),
        "linvel": np.zeros((N, 3)),
        "angvel": np.zeros((N, 3)),
    }
    touches = (pose == 0) & (variants == 0) | (pose == 1) & (variants == 1)
    assert touches.any() and (~touches).any()
    # and no contact of any geom at all in the worlds where only an inactive variant would touch
    assert_contacts_only_where_active(sim, th, variants, touches)
    assert np.allclose(sim.views["obj_pos"], th["pos"], atol=1e-6)  # held in place throughout


def test_hold_keeps_object_fixed(sim):
    sim.reset(hold=True)
    p0 = sim.views["obj_pos"].copy()
    for _ in range(5):
        sim.step()
    assert np.allclose(sim.views["obj_pos"], p0, atol=1e-6)
    assert np.allclose(sim.views["obj_linvel"], 0.0, atol=1e-6)


def test_ik_moves_palm_along_commanded_twist(sim):
    sim.reset(hold=True)
    p0 = sim.views["palm_pos"].copy()
    twist = np.zeros((N, 6), np.float32)
    twist[:, 2] = 0.2  # up at 0.2 m/s
    for _ in range(10):
        sim.set_twist(twist)
        sim.step()
    dp = sim.views["palm_pos"] - p0
    assert (dp[:, 2] > 0.02).all(), dp
    assert (np.abs(dp[:, :2]) < 0.5 * dp[:, 2:3]).all()
    sim.set_twist(np.zeros((N, 6)))


def test_ik_nullspace_term_is_the_damped_projection():
    s = Simulator(SimConfig(nworld=4, objects=("cylinder0", "ball"), seed=3, ik_nullspace_gain=2.0))
    s.reset(hold=True)
    rng = np.random.default_rng(0)
    for _ in range(5):  # away from the start posture
        s.set_twist(rng.uniform(-0.4, 0.4, (4, 6)).astype(np.float32))
        s.step()
    q = s.views["arm_q"].astype(np.float64)
    # the palm Jacobian at this state, from MuJoCo C (the IK's own comes from the state kernels)
    jac = np.zeros((4, 6, len(s.scene.arm_dof)))
    for w in range(4):
        mjm, mjd = s.to_mujoco(w)
        jp, jr = np.zeros((3, mjm.nv)), np.zeros((3, mjm.nv))
        mujoco.mj_jacSite(mjm, mjd, jp, jr, s.scene.palm_site)
        jac[w] = np.vstack([jp, jr])[:, s.scene.arm_dof]
    twist = rng.uniform(-0.3, 0.3, (4, 6))
    s.set_twist(twist.astype(np.float32))
    s.step()
    lam, k = s.cfg.ik_damping, s.cfg.ik_nullspace_gain
    r = k * (s.scene.arm_start - q)
    a = jac @ jac.transpose(0, 2, 1) + lam * lam * np.eye(6)
    rhs = twist - np.einsum("nij,nj->ni", jac, r)
    dq = np.einsum("nji,nj->ni", jac, np.linalg.solve(a, rhs[:, :, None])[:, :, 0]) + r
    scale = np.minimum(1.0, (s.arm_vel_limit / np.maximum(np.abs(dq), 1e-12)).min(axis=1))
    assert np.allclose(s.ik_dq.numpy(), dq * scale[:, None], atol=2e-4 * np.abs(dq).max())
    # the null-space part does not move the hand: J (I - J^+ J) r is ~0 (up to the damping)
    jn = np.einsum("nij,nj->ni", jac, r - np.einsum(
        "nji,nj->ni", jac, np.linalg.solve(a, np.einsum("nij,nj->ni", jac, r)[:, :, None])[:, :, 0]))
    assert (np.linalg.norm(jn, axis=1) < 0.05 * np.linalg.norm(r, axis=1)).all()


def test_physics_step_advances_the_physics_alone(sim):
    sim.reset()
    t0 = sim.d.time.numpy().copy()
    q0 = sim.d.qpos.numpy().copy()
    v0 = sim.d.qvel.numpy().copy()
    views0 = {k: np.array(sim.views[k], copy=True) for k in ("obj_pos", "palm_pos")}
    sim.physics_step(3)
    dt = sim.mjm.opt.timestep
    assert np.allclose(sim.d.time.numpy(), t0 + 3 * dt, atol=1e-6)
    a, dof = sim.scene.object_qpos, sim.scene.object_dof
    # the objects fly: position moved along their velocity, gravity (applied to them alone) slowed z
    dp = sim.d.qpos.numpy()[:, a : a + 3] - q0[:, a : a + 3]
    assert np.allclose(dp, v0[:, dof : dof + 3] * 3 * dt, atol=5e-4)
    dvz = sim.d.qvel.numpy()[:, dof + 2] - v0[:, dof + 2]
    assert np.allclose(dvz, -9.81 * 3 * dt, atol=2e-3)
    # nothing but the physics: the state views still show the reset
    for k, v in views0.items():
        assert np.array_equal(sim.views[k], v), k
    sim.physics_step()  # one control step's decimation, its own captured graph
    assert np.allclose(sim.d.time.numpy(), t0 + (3 + sim.cfg.decimation) * dt, atol=1e-6)
    with pytest.raises(WarpcatchError, match="nstep"):
        sim.physics_step(0)


def test_bad_actions_are_rejected(sim):
    with pytest.raises(WarpcatchError, match="NaN"):
        sim.set_twist(np.full((N, 6), np.nan))
    with pytest.raises(WarpcatchError, match="shape"):
        sim.set_twist(np.zeros((N, 5)))


def test_nonfinite_world_is_reset_and_counted(sim):
    sim.reset()
    q = sim.d.qvel.numpy()
    q[2, 0] = np.nan
    sim.d.qvel.assign(q)
    info = sim.step()
    assert info["reset_nonfinite"] >= 1
    assert 2 in list(info["reset_worlds"])
    assert np.isfinite(sim.d.qpos.numpy()).all()


def test_perturbation_changes_velocity_along_101():
    s = Simulator(SimConfig(nworld=2, objects=("cylinder0", "ball"), robot=True, seed=1,
                            perturb=PerturbConfig(speed=(1.0, 1.0), time=(0.05, 0.05))))
    s.reset(variants=[1, 1])
    v0 = s.views["obj_linvel"].copy()
    for _ in range(4):  # 0.08 s
        s.step()
    dv = s.views["obj_linvel"] - v0
    # gravity adds -9.81 * 0.08 in z; the perturbation adds +1/sqrt(2) in x and z
    expect_x = 1 / np.sqrt(2)
    assert np.allclose(dv[:, 0], expect_x, atol=0.05)
    assert np.allclose(dv[:, 1], 0.0, atol=1e-4)  # nothing across the [1, 0, 1] direction
    assert np.allclose(dv[:, 2], expect_x - 9.81 * 0.08, atol=0.08)


def test_contactless_throw_matches_mujoco_c():
    """One throw without contacts, MuJoCo C and MuJoCo Warp from the same state: within 1 mm at 0.5 s."""
    s = Simulator(SimConfig(nworld=1, objects=("cylinder0", "ball"), object_contacts=False, seed=5))
    init = start_state_batch(s.scene, 1, seed=5)
    mjm = s.scene.mjm
    mjd = mujoco.MjData(mjm)
    mujoco.mj_setState(mjm, mjd, init[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    a = s.scene.object_qpos
    dof = s.scene.object_dof
    th = {
        "pos": mjd.qpos[None, a : a + 3].copy(),
        "quat": mjd.qpos[None, a + 3 : a + 7].copy(),
        "linvel": mjd.qvel[None, dof : dof + 3].copy(),
        "angvel": (lambda R: (R @ mjd.qvel[dof + 3 : dof + 6])[None])(_mat(mjd.qpos[a + 3 : a + 7])),
    }
    s.reset(throws=th, variants=[0])
    steps = int(round(0.5 / s.control_dt))
    for _ in range(steps):
        s.step()
    for _ in range(steps * s.cfg.decimation):
        mujoco.mj_step(mjm, mjd)
    err = np.linalg.norm(s.views["obj_pos"][0] - mjd.qpos[a : a + 3])
    assert err < 1e-3, err
    # and the object really flew (not held)
    assert np.linalg.norm(mjd.qpos[a : a + 3] - th["pos"][0]) > 1.0


def _mat(q):
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, q)
    return m.reshape(3, 3)


def test_overflow_raises_naming_the_world():
    s = Simulator(SimConfig(nworld=2, objects=("cylinder0",), seed=0, nconmax=1, njmax=4))
    # the cylinder lying on the floor in world 1 (several contacts), in the air in world 0
    th = {
        "pos": np.array([[1.5, 0.0, 1.0], [1.5, 0.5, 0.02]]),
        "quat": np.array([[0.7071068, 0.7071068, 0, 0]] * 2),
        "linvel": np.zeros((2, 3)),
        "angvel": np.zeros((2, 3)),
    }
    s.reset(throws=th)
    with pytest.raises(WarpcatchError, match=r"overflow .* in world\(s\) \[1\]:"):
        for _ in range(5):
            s.step()


def test_palm_velocity_and_manipulability_match_mujoco_c(sim):
    """The kernels' palm Jacobian products against MuJoCo C's mj_jacSite on the same state."""
    sim.reset(hold=True)
    twist = np.zeros((N, 6), np.float32)
    twist[:, 0] = 0.3
    twist[:, 4] = 0.5
    sim.set_twist(twist)
    sim.step()
    mjm, mjd = sim.to_mujoco(0)
    jacp, jacr = np.zeros((3, mjm.nv)), np.zeros((3, mjm.nv))
    mujoco.mj_jacSite(mjm, mjd, jacp, jacr, sim.scene.palm_site)
    J = np.vstack([jacp, jacr])[:, sim.scene.arm_dof]
    qd = mjd.qvel[sim.scene.arm_dof]
    v = sim.views
    assert np.allclose(v["palm_linvel"][0], jacp[:, sim.scene.arm_dof] @ qd, atol=1e-3)
    assert np.allclose(v["palm_angvel"][0], jacr[:, sim.scene.arm_dof] @ qd, atol=1e-3)
    manip = np.sqrt(np.linalg.det(J @ J.T))
    assert v["manipulability"][0] == pytest.approx(manip, rel=1e-3)
    assert np.allclose(v["palm_pos"][0], mjd.site_xpos[sim.scene.palm_site], atol=1e-5)
    sim.set_twist(np.zeros((N, 6)))


def test_estimator_samples_at_100_hz_inside_the_control_step(sim):
    """Two 100 Hz pose samples per 50 Hz control step, the last one the step's final pose."""
    sim.reset()
    first = sim.views["obj_pos"].copy()
    s0 = sim.estimator_samples(3)
    assert s0["valid"][:, -1].all() and not s0["valid"][:, :-1].any()  # only the reset pose so far
    np.testing.assert_allclose(s0["pos"][:, -1], first, atol=1e-6)
    steps = 5
    path = [first]
    for _ in range(steps):
        sim.step()
        path.append(sim.views["obj_pos"].copy())
    s = sim.estimator_samples(2 * steps + 1)
    assert s["valid"].all()
    np.testing.assert_allclose(np.diff(s["time"], axis=1), 0.01, atol=1e-5)  # 100 Hz
    np.testing.assert_allclose(s["time"][:, -1], steps * sim.control_dt, atol=1e-5)
    # every other sample is a control step's end pose; the ones between lie on the flight between them
    np.testing.assert_allclose(s["pos"][:, ::2], np.stack(path, axis=1), atol=1e-5)
    mid = s["pos"][:, 1::2]
    ends = np.stack(path, axis=1)
    assert (np.linalg.norm(mid - 0.5 * (ends[:, :-1] + ends[:, 1:]), axis=-1) < 0.01).all()
    np.testing.assert_allclose(np.linalg.norm(s["quat"], axis=-1), 1.0, atol=1e-5)
    # the ring buffer wraps: more samples than it holds still come back in order
    for _ in range(20):
        sim.step()
    s = sim.estimator_samples(sim.cfg.estimator_history)
    assert s["valid"].all() and (np.diff(s["time"], axis=1) > 0).all()
    np.testing.assert_allclose(s["pos"][:, -1], sim.views["obj_pos"], atol=1e-6)


def test_drag_per_object_and_principal_axis_matches_the_closed_form():
    """A ball and a long cylinder fly with drag rates of 2/s: the velocity follows the damped
    ballistic solution and the world angular momentum decays as exp(-rate t) along a fixed
    direction, for a spin about no principal axis (the drag acts per principal axis)."""
    from warpcatch.assets.scene import SceneConfig
    from warpcatch.geometry import quat_to_mat
    from warpcatch.tasks.reach import ballistic_state

    rate = 2.0
    s = Simulator(SimConfig(nworld=2, objects=("cylinder0", "ball"), object_contacts=False, robot=False, seed=2,
                            scene=SceneConfig(linear_damping_rate=rate, angular_damping_rate=rate)))
    w0 = np.array([[3.0, 7.0, -4.0], [3.0, 7.0, -4.0]])  # world frame, about no principal axis
    th = {"pos": np.array([[2.5, -0.5, 1.5], [2.5, -0.5, 1.5]]),
          "quat": np.array([[0.9, 0.3, -0.2, 0.25], [1.0, 0.0, 0.0, 0.0]]) / np.array([[1.0], [1.0]]),
          "linvel": np.array([[-4.5, 0.3, 3.0], [-4.0, 0.0, 3.5]]), "angvel": w0}
    th["quat"] = th["quat"] / np.linalg.norm(th["quat"], axis=1, keepdims=True)
    s.reset(throws=th, variants=[0, 1])
    inertial = s.scene.variant_inertial

    def momentum():
        out = []
        for w, v in enumerate((0, 1)):
            rb = quat_to_mat(s.views["obj_quat"][w])
            ri = quat_to_mat(inertial[v][3:7])
            i_world = rb @ ri @ np.diag(inertial[v][7:]) @ ri.T @ rb.T
            out.append(i_world @ s.views["obj_angvel"][w])
        return np.array(out)

    L0 = momentum()
    steps = int(round(0.5 / s.control_dt))
    for _ in range(steps):
        s.step()
    t = steps * s.control_dt
    _, v_ref = ballistic_state(th["pos"], th["linvel"], np.full(2, t), rate=rate)
    # within 1 % of the speed: explicit first-order integration of the drag errs by ~h rate / 2
    # (0.2 %) per unit of speed; without drag v_x would be -4.5, with it -4.5 / e
    np.testing.assert_allclose(s.views["obj_linvel"], v_ref, rtol=0, atol=1e-2 * np.abs(v_ref).max())
    L = momentum()
    np.testing.assert_allclose(np.linalg.norm(L, axis=1), np.exp(-rate * t) * np.linalg.norm(L0, axis=1), rtol=0.02)
    cos = np.einsum("ij,ij->i", L, L0) / np.linalg.norm(L, axis=1) / np.linalg.norm(L0, axis=1)
    assert (cos > 0.999).all()  # the direction stays
    # and without the per-axis model (isotropic damping) the cylinder's momentum would turn:
    # its spin is not about a principal axis, so this test would fail on joint damping alone
    assert abs(inertial[0][7] - inertial[0][9]) / inertial[0][7] > 0.5


def test_keypoint_contacts_fingertip_and_closed_hand(sim):
    """n_c on the real hand: a ball pressed on the index fingertip pad counts that key-point
    alone; a cylinder held in the palm with the fingers closed around it counts several, on
    the palm and the fingers."""
    from warpcatch.geometry import quat_to_mat

    n = sim.nworld
    sim.reset(hold=True)
    kp = sim.views["kp_pos"].copy()
    normal = sim.views["palm_normal"].copy()
    tip = 6  # kp6: the index fingertip pad (docs/robot-spec.md order)
    r = 0.035  # the ball's radius
    pos = kp[:, tip] + (r - 0.004) * normal
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    zero = np.zeros((n, 3))
    sim.reset(throws={"pos": pos, "quat": quat, "linvel": zero, "angvel": zero}, hold=True,
              variants=np.ones(n, int))  # the ball
    sim.set_joint_velocity(np.zeros((n, 7), np.float32))
    sim.step()
    kc = sim.views["kp_contact"].astype(bool)
    assert kc[:, tip].all(), kc
    assert kc.sum(axis=1).max() == 1  # that pad alone
    # a cylinder along the palm's major axis, at the key-points' median, fingers closed on it
    med = kp.mean(axis=1) + 0.03 * normal
    axis_q = np.zeros((n, 4))
    rot = quat_to_mat(sim.views["palm_quat"])
    x = rot[:, :, 0]  # the palm's major axis (fingers' direction) in the world
    # rotate the object's +z onto the palm's y axis (across the fingers, so they wrap it)
    y = rot[:, :, 1]
    z = np.array([0.0, 0.0, 1.0])
    for w in range(n):
        v = np.cross(z, y[w])
        c = float(z @ y[w])
        axis_q[w] = [1.0 + c, *v] if c > -0.999 else [0.0, 1.0, 0.0, 0.0]
    axis_q /= np.linalg.norm(axis_q, axis=1, keepdims=True)
    sim.reset(throws={"pos": med, "quat": axis_q, "linvel": zero, "angvel": zero}, hold=True,
              variants=np.zeros(n, int))
    assert np.isfinite(x).all()
    sim.set_joint_velocity(np.zeros((n, 7), np.float32))
    lo, hi = sim.hand_lo, sim.hand_hi
    close = lo + 0.9 * (hi - lo)
    close[np.arange(16) % 4 == 0] = sim.scene.hand_open[np.arange(16) % 4 == 0]
    sim.set_fingers(np.tile(close, (n, 1)).astype(np.float32))
    for _ in range(25):
        sim.step()
    kc = sim.views["kp_contact"].astype(bool)
    nc = kc.sum(axis=1)
    assert (nc >= 3).all(), nc
    assert kc[:, 4:].any(axis=1).all()  # finger key-points among them
    assert sim.views["robot_contact"].all()


def test_a_masked_reset_keeps_the_other_worlds_contacts():
    """Resetting some worlds (a fault reset mid-episode, or one episode ending) clears their
    contact flags only: another world's object resting on the floor still touches it. Before,
    every world's flags were cleared, and a hold running in another world counted as broken."""
    from warpcatch.sim.simulator import SimConfig, Simulator

    s = Simulator(SimConfig(nworld=2, objects=("rubiks_cube",), robot=False, seed=0))
    half = 0.057 / 2
    rest = {"pos": np.array([[0.0, 0.0, half], [1.0, 0.0, half]]), "quat": np.tile([1.0, 0.0, 0.0, 0.0], (2, 1)),
            "linvel": np.zeros((2, 3)), "angvel": np.zeros((2, 3))}
    s.reset(throws=rest)
    for _ in range(3):
        s.step()
    assert (s.views["floor_contact"] != 0).all()
    s.reset(np.array([False, True]), throws={k: v[1:] + (np.array([[0.0, 0.0, 1.0]]) if k == "pos" else 0.0)
                                             for k, v in rest.items()})
    f = s.views["floor_contact"]
    assert f[0] != 0 and f[1] == 0  # world 0 untouched; world 1 now 1 m up


def test_the_palm_frame_is_mujocos_site_frame(sim):
    """The observe kernel builds the palm frame from its body's rotation (so it reads neither
    mujoco_warp 4.0's site_xmat nor 4.2's site_xquat): it is MuJoCo C's palm site, pose for pose."""
    from warpcatch.geometry import quat_to_mat

    sim.reset()
    n = sim.nworld
    qd = np.random.default_rng(4).uniform(-1.0, 1.0, (n, len(sim.scene.arm_joints))).astype(np.float32)
    sim.set_joint_velocity(qd)
    for _ in range(10):
        sim.step()
    v = sim.views
    site = sim.scene.palm_site
    for w in range(min(n, 4)):
        _, mjd = sim.to_mujoco(w)
        np.testing.assert_allclose(v["palm_pos"][w], mjd.site_xpos[site], atol=1e-5)
        np.testing.assert_allclose(quat_to_mat(v["palm_quat"][w:w + 1].astype(np.float64))[0],
                                   mjd.site_xmat[site].reshape(3, 3), atol=1e-5)
        np.testing.assert_allclose(v["palm_normal"][w], mjd.site_xmat[site].reshape(3, 3) @ sim.scene.palm_normal,
                                   atol=1e-5)
