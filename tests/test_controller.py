"""The catching system as a controller (warpcatch.system.controller): stand-in modules, the
real robot's kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from stand_ins import Ballistic, closest_scorer

from warpcatch.errors import WarpcatchError
from warpcatch.system.controller import CatchingSystem, dls_joint_velocity, measure_latency
from warpcatch.system.targets import DT
from warpcatch.tasks.reach import action_to_twist


class Linear:
    """A stand-in policy acting on each row alone: tanh(obs W + b), recording its inputs."""

    def __init__(self, obs_dim, act_dim, seed, scale=0.05, bias=0.0):
        rng = np.random.default_rng(seed)
        self.w = rng.normal(0.0, scale, (obs_dim, act_dim))
        self.b = np.full(act_dim, bias) if np.ndim(bias) == 0 else np.asarray(bias, float)
        self.seen = []

    def __call__(self, obs):
        obs = np.asarray(obs, np.float64)
        self.seen.append(obs.copy())
        return np.tanh(obs @ self.w + self.b)


@pytest.fixture(scope="module")
def scene():
    from warpcatch.assets.scene import build_scene

    return build_scene(("cylinder0", "cylinder1", "cylinder2", "ball"), object_contacts=True)


def make(scene, n=1, mode="switch", gate_bias=0.0, gate_prior=None, **kw):
    reach = Linear(19, 6, 1, bias=0.3)
    grasp = Linear(39, 22, 2, bias=0.2)
    gate = Linear(58 + (gate_prior == "switch"), 1, 3, scale=0.0, bias=gate_bias) if mode == "gate" else None
    if gate_prior is not None:  # as a trained gate's config says it
        gate.extra = {"task_config": {"gate_prior": gate_prior}}
    kw.setdefault("catch_region", "all")
    return CatchingSystem(reach, closest_scorer, Ballistic(), grasp, gate, n=n, mode=mode, scene=scene, **kw)


def flight(n, t, x0=2.0, vx=-4.5, z=0.9, y=0.0):
    """Objects flying along -x at height z: positions (n, 3) at times t (n,)."""
    t = np.broadcast_to(np.asarray(t, float), (n,))
    pos = np.zeros((n, 3))
    pos[:, 0] = np.broadcast_to(x0, (n,)) + np.broadcast_to(vx, (n,)) * t
    pos[:, 1] = y
    pos[:, 2] = z
    return pos


def start(system):
    n = system.n
    return np.tile(system.scene.arm_start, (n, 1)), np.zeros((n, 7)), np.tile(system.hand_open, (n, 1))


def run(system, ticks, start_tick=0, **flight_kw):
    """Feed two measurements then one act per tick, the arm following its targets; outputs."""
    n = system.n
    q, qd, fq = start(system)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    outs = []
    for i in range(start_tick, start_tick + ticks):
        for s in (2 * i, 2 * i + 1):
            system.observe_object(flight(n, s * DT, **flight_kw), quat, np.full(n, s * DT))
        r = system.act(q, qd, fq, np.full(n, (2 * i + 1) * DT))
        outs.append(r)
        qd = (r["arm_q_target"] - q) / system.dt
        q, fq = r["arm_q_target"], r["finger_target"]
    return outs


def test_no_target_until_window_plus_two_samples_then_the_hand_moves(scene):
    s = make(scene, n=2)
    k = s.selector.samples_needed
    assert k == Ballistic.window + 2
    q, qd, fq = start(s)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (2, 1))
    for i in range(k - 1):
        s.observe_object(flight(2, i * DT), quat, np.full(2, i * DT))
        r = s.act(q, qd, fq, i * DT)
        assert not r["have_target"].any() and r["hold"].all()
        np.testing.assert_array_equal(r["arm_q_target"], q)
        np.testing.assert_array_equal(r["twist"], 0.0)
        np.testing.assert_allclose(r["finger_target"], fq)
    assert not s.reach.seen  # the reaching policy never ran without a target
    s.observe_object(flight(2, (k - 1) * DT), quat, np.full(2, (k - 1) * DT))
    r = s.act(q, qd, fq, (k - 1) * DT)
    assert r["have_target"].all() and not r["hold"].any()
    assert np.all(np.linalg.norm(r["twist"], axis=1) > 0.1)
    assert np.all(np.abs(r["arm_q_target"] - q).max(axis=1) > 1e-4)
    assert np.isfinite(r["arrival"]).all()
    # only world 1 starts over: it holds again, world 0 keeps its target
    s.reset(np.array([False, True]))
    r = s.act(q, qd, fq, (k - 1) * DT)
    assert r["have_target"].tolist() == [True, False]
    np.testing.assert_array_equal(r["arm_q_target"][1], q[1])


def test_hard_switch_when_arrival_drops_below_switch_time_and_sticks(scene):
    s = make(scene, n=1, switch_time=0.15)
    outs = run(s, 40)
    phase = np.array([r["phase"][0] for r in outs])
    arrival = np.array([r["arrival"][0] for r in outs])
    first = int(np.argmax(phase == 1))
    assert phase[first] == 1 and first > 6
    assert np.all(phase[first:] == 1)  # sticky, also once the object has passed the robot
    assert flight(1, (2 * 39 + 1) * DT)[0, 0] < -1.0
    # after the switch the target stays; its arrival counts down from the last update
    np.testing.assert_allclose(np.diff(arrival[first:]), -s.dt, atol=1e-9)
    assert arrival[-1] < 0.0
    assert arrival[first] <= 0.15 and np.all(arrival[:first][np.isfinite(arrival[:first])] > 0.15)
    # before the switch: the open hand and the reaching twist; after it the grasping policy's action
    for r in outs[:first]:
        np.testing.assert_allclose(r["finger_target"][0], s.hand_open)
    assert len(s.grasp.seen) == len(outs) - first
    assert len(s.reach.seen) == sum(int(r["have_target"][0]) for r in outs[:first])  # not after the switch
    sg = s.grasp.seen[0]
    assert sg.shape == (1, 39) and sg[0, -1] == 1.0
    a_g = s.grasp(sg)
    np.testing.assert_allclose(outs[first]["finger_target"][0], s.fingers_from_action(a_g[0, 6:22]))
    # S_g's first three: the object relative to the palm, in the palm frame
    from warpcatch.geometry import quat_to_mat

    r = outs[first]
    obj = flight(1, (2 * first + 1) * DT)
    rel = quat_to_mat(r["palm_quat"])[0].T @ (obj[0] - r["palm_pos"][0])
    np.testing.assert_allclose(sg[0, 0:3], rel, atol=1e-5)
    np.testing.assert_allclose(sg[0, 16:19], [*(quat_to_mat(r["palm_quat"])[0].T @ [-4.5, 0.0, 0.0])], atol=1e-4)


def test_gate_blends_the_two_policies_with_w_g_from_the_gate(scene):
    s = make(scene, n=1, mode="gate", gate_bias=np.arctanh(0.2))  # gate output 0.2 -> w_g 0.6
    outs = run(s, 10)
    r = outs[-1]
    assert r["have_target"][0]
    np.testing.assert_allclose(r["w_g"], 0.6)
    assert r["phase"][0] == 1  # w_g > 0.5
    a_r6 = np.tanh(s.reach.seen[-1] @ s.reach.w + s.reach.b)
    a_g = np.tanh(s.grasp.seen[-1] @ s.grasp.w + s.grasp.b)
    a = 0.6 * a_g + 0.4 * np.concatenate([a_r6, s.open_action[None]], axis=1)
    from warpcatch.geometry import quat_to_mat

    rot = quat_to_mat(r["palm_quat"])
    np.testing.assert_allclose(r["twist"], action_to_twist(a[:, :6], rot, 1.7, 2.5, "palm"), atol=1e-5)
    np.testing.assert_allclose(r["finger_target"], s.fingers_from_action(a[:, 6:22]))
    # the gate saw S_r ++ S_g of this tick
    g = s.gate.seen[-1]
    assert g.shape == (1, 58)
    np.testing.assert_allclose(g[:, :19], s.reach.seen[-1])
    np.testing.assert_allclose(g[:, 19:], s.grasp.seen[-1])
    # a gate saying -1 leaves the reaching policy in control (w_g = 0): fingers open
    s0 = make(scene, n=1, mode="gate", gate_bias=-50.0)
    r0 = run(s0, 10)[-1]
    assert r0["w_g"][0] == 0.0 and r0["phase"][0] == 0
    np.testing.assert_allclose(r0["finger_target"][0], s0.hand_open, atol=1e-9)


def test_gate_with_the_switch_prior_and_a_zero_output_is_the_hard_switch(scene):
    """A gate trained with gate_prior "switch" that outputs 0: w_g is the hard switch's phase
    tick by tick (T = 0.15 s, as the switch mode's), the same joint targets after the switch,
    and the gate sees the switch state of the tick before as its 59th input."""
    sw = run(make(scene, n=1, switch_time=0.15), 40)
    g = make(scene, n=1, mode="gate", gate_prior="switch")
    gt = run(g, 40)
    phase = np.array([r["phase"][0] for r in sw])
    assert 6 < int(np.argmax(phase == 1)) < 39
    np.testing.assert_array_equal([r["w_g"][0] for r in gt], phase.astype(float))
    np.testing.assert_array_equal([r["phase"][0] for r in gt], phase)
    first = int(np.argmax(phase == 1))
    np.testing.assert_allclose(gt[first]["finger_target"], sw[first]["finger_target"], atol=1e-9)
    flags = np.array([o[0, -1] for o in g.gate.seen])
    assert g.gate.seen[0].shape == (1, 59)
    assert 0 < len(flags) < len(phase)  # called on the ticks with a full measurement window: the last ones
    np.testing.assert_array_equal(flags, phase[len(phase) - len(flags) - 1:-1])
    with pytest.raises(WarpcatchError, match="gate_prior"):
        make(scene, n=1, mode="gate", gate_prior="soft")


def jt(s, q, jac, twist):
    """(arm target at the tick's end, its velocity) of ``joint_targets``' reference."""
    r = s.joint_targets(q, jac, twist)
    return r["arm_q_target"], r["arm_qd_target"]


def test_host_ik_reproduces_the_twist_at_a_well_conditioned_pose(scene):
    s = make(scene, nullspace_gain=0.0, accel_limits=False)  # the IK alone: the velocity steps to the command
    q = scene.arm_start[None].astype(float)
    _, _, jac = s.kin.fk(q)
    twist = np.array([[0.2, -0.1, 0.15, 0.3, -0.2, 0.1]])
    target, vel = jt(s, q, jac, twist)
    np.testing.assert_allclose(vel, (target - q) / s.dt, atol=1e-12)
    got = (jac @ ((target - q) / s.dt)[:, :, None])[:, :, 0]
    # damped least squares: J dq = J J^T (J J^T + lambda^2 I)^-1 twist, within 5 % of the twist here
    a = jac @ jac.transpose(0, 2, 1)
    np.testing.assert_allclose(got[0], a[0] @ np.linalg.solve(a[0] + s.damping**2 * np.eye(6), twist[0]), atol=1e-9)
    assert s.damping == 0.05  # SimConfig.ik_damping
    assert np.linalg.norm(got - twist) < 0.05 * np.linalg.norm(twist)
    # with the null-space posture term, away from the posture: the hand's twist is kept
    s2 = make(scene, nullspace_gain=2.0, accel_limits=False)
    q2 = q + np.array([[0.2, -0.1, 0.15, 0.1, -0.2, 0.1, 0.3]])
    _, _, jac2 = s2.kin.fk(q2)
    t2, _ = jt(s2, q2, jac2, twist)
    got2 = (jac2 @ ((t2 - q2) / s2.dt)[:, :, None])[:, :, 0]
    assert np.linalg.norm(got2 - twist) < 0.05 * np.linalg.norm(twist)
    plain = dls_joint_velocity(jac2, twist, s2.damping)
    assert np.abs((t2 - q2) / s2.dt - plain).max() > 1e-3  # the posture term did something


def test_host_ik_keeps_joint_speed_and_range_limits(scene):
    s = make(scene, nullspace_gain=0.0, accel_limits=False)
    q = scene.arm_start[None].astype(float)
    _, _, jac = s.kin.fk(q)
    fast = np.array([[5.0, -3.0, 4.0, 6.0, -5.0, 4.0]])
    target, _ = jt(s, q, jac, fast)
    step = np.abs(target - q)[0]
    assert np.all(step <= s.vel_limit * s.dt + 1e-12)
    assert np.isclose((step / (s.vel_limit * s.dt)).max(), 1.0)  # scaled down to the limit, not clipped
    dq = dls_joint_velocity(jac, fast, s.damping)
    np.testing.assert_allclose((target - q) / np.linalg.norm(target - q), dq / np.linalg.norm(dq), atol=1e-9)
    # a joint a hair from its upper limit, driven up: the target stops at the limit
    j = 3
    q2 = q.copy()
    q2[0, j] = s.q_hi[j] - 1e-3
    _, _, jac2 = s.kin.fk(q2)
    e = np.zeros((1, 7))
    e[0, j] = 2.0
    s.reset()
    t2, _ = jt(s, q2, jac2, (jac2 @ e[:, :, None])[:, :, 0])
    assert t2[0, j] == s.q_hi[j]
    assert np.all((t2 >= s.q_lo) & (t2 <= s.q_hi))
    # with the acceleration limits, a command from rest changes by at most acc_limit * dt
    s3 = make(scene, nullspace_gain=0.0, accel_limits=True)
    t3, v3 = jt(s3, q, jac, fast)
    assert np.all(np.abs(v3[0]) <= s3.acc_limit * s3.dt + 1e-9)
    assert np.abs(v3[0]).max() > 0.5 * s3.acc_limit.min() * s3.dt


@pytest.mark.parametrize("mode", ["switch", "gate"])
def test_batched_equals_one_by_one(scene, mode):
    kw = {"x0": np.array([2.0, 2.2, 1.9]), "vx": np.array([-4.5, -4.2, -4.8]), "z": np.array([0.9, 1.0, 0.8])}
    objects = ("cylinder0", "ball", "cylinder2")
    bias = np.arctanh(0.3)
    b = make(scene, n=3, mode=mode, gate_bias=bias, objects=objects, switch_time=(0.15, 0.2, 0.1),
             catch_region="reach")
    outs = run(b, 30, **kw)
    for w in range(3):
        one = make(scene, n=1, mode=mode, gate_bias=bias, objects=objects[w], switch_time=(0.15, 0.2, 0.1)[w],
                   catch_region="reach")
        ref = run(one, 30, **{k: v[w] for k, v in kw.items()})
        for rb, r1 in zip(outs, ref):
            for key in ("arm_q_target", "finger_target", "twist", "phase", "w_g", "have_target", "arrival",
                        "target_pos"):
                np.testing.assert_allclose(rb[key][w], r1[key][0], atol=1e-9, err_msg=f"{key}, world {w}")
    if mode == "switch":
        assert outs[-1]["phase"].all()  # every world switched within the run
    assert np.any([r["have_target"].all() for r in outs])


def test_bad_arguments_raise(scene):
    with pytest.raises(WarpcatchError):
        make(scene, mode="blend")
    with pytest.raises(WarpcatchError):
        CatchingSystem(Linear(19, 6, 1), closest_scorer, Ballistic(), Linear(39, 22, 2), None, mode="gate",
                       scene=scene)
    with pytest.raises(WarpcatchError):
        make(scene, objects="no_such_object")
    s = make(scene, n=2)
    with pytest.raises(WarpcatchError):
        s.observe_object(np.zeros((3, 3)), np.zeros((3, 4)), 0.0)


def test_measure_latency_reports_median_and_p99(scene):
    s = make(scene, mode="gate")
    res = measure_latency(s, ticks=20, warmup=2)
    assert res["ticks"] == 20 and 0.0 < res["median_ms"] <= res["p99_ms"] <= res["max_ms"]
    assert 0.0 < res["target_share"] <= 1.0


def test_host_ik_matches_the_simulators_kernel(scene):
    """dls_joint_velocity + limit_joint_velocity against ``state_kernels.ik_twist_to_targets``
    on the same arm state: two steps, so the acceleration and jerk limits act on a history."""
    import mujoco
    import warp as wp

    import warpcatch.sim  # noqa: F401 - Warp set up as the simulator does
    from warpcatch.sim import state_kernels as SK
    from warpcatch.system.controller import limit_joint_velocity

    s = make(scene, nullspace_gain=2.0, accel_limits=True)
    m, d = scene.mjm, mujoco.MjData(scene.mjm)
    d.qpos[:] = scene.start_qpos()
    q = scene.arm_start + np.array([0.1, -0.1, 0.05, 0.1, -0.1, 0.1, 0.2])
    d.qpos[scene.arm_qpos] = q
    mujoco.mj_forward(m, d)
    f32 = lambda a: wp.array(np.asarray(a, np.float32), dtype=wp.float32, device="cpu")  # noqa: E731
    v3 = lambda a: wp.array(np.asarray(a, np.float32)[None], dtype=wp.vec3, device="cpu")  # noqa: E731
    i32 = lambda a: wp.array(np.asarray(a, np.int32), dtype=wp.int32, device="cpu")  # noqa: E731
    z = lambda *shape: wp.zeros(shape, dtype=wp.float32, device="cpu")  # noqa: E731
    jac, dq, cv, ca = z(1, 6, 7), z(1, 7), z(1, 7), z(1, 7)
    _, _, J = s.kin.fk(q[None])
    prev_v, prev_a = np.zeros((1, 7)), np.zeros((1, 7))
    for twist in (np.array([[0.3, -0.2, 0.1, 0.5, -0.3, 0.2]]), np.array([[1.5, 0.4, -0.6, 1.0, 2.0, -1.0]])):
        SK.launch_ik_twist_to_targets(
            twist_in=f32(twist), joint_vel_in=z(1, 7), mode_in=i32([0]), active_in=i32([1]), damping=s.damping,
            dt=s.dt, palm_site=int(scene.palm_site), arm_jnt_in=i32(scene.arm_joints), arm_qadr_in=i32(scene.arm_qpos),
            vel_limit_in=f32(s.vel_limit), acc_limit_in=f32(s.acc_limit), jerk_limit_in=f32(s.jerk_limit),
            posture_in=f32(s.posture), nullspace_gain=s.nullspace_gain, site_xpos_in=v3(d.site_xpos),
            xaxis_in=v3(d.xaxis), xanchor_in=v3(d.xanchor), qpos_in=f32(d.qpos[None]), jac_out=jac, dq_out=dq,
            cmd_vel_out=cv, cmd_acc_out=ca)
        np.testing.assert_allclose(J, jac.numpy(), atol=1e-6)
        want = dls_joint_velocity(J, twist, s.damping, q[None], s.posture, s.nullspace_gain)
        np.testing.assert_allclose(limit_joint_velocity(want, s.vel_limit)[0], dq.numpy(), atol=1e-5)
        vel, acc = limit_joint_velocity(want, s.vel_limit, prev_v, prev_a, s.acc_limit, s.jerk_limit, s.dt)
        prev_v, prev_a = vel, acc
        scale = np.abs(dq.numpy()).max()
        np.testing.assert_allclose(vel, cv.numpy(), atol=1e-5 * max(scale, 1.0))
        np.testing.assert_allclose(acc, ca.numpy(), atol=1e-4 * np.abs(acc).max())
    assert np.abs(prev_a).max() > 1.0  # the limits were exercised on a history


def test_numpy_actor_gives_the_policy_runners_actions():
    import torch

    from warpcatch.system.controller import NumpyActor, standin_policy

    for act in ("tanh", "relu", "elu"):
        runner = standin_policy(39, 22, net_arch=(64, 32), activation=act, seed=4)
        with torch.no_grad():  # a non-trivial head and normalisation: the stand-in's are ~0 and identity
            runner.policy.action_net.weight.mul_(300.0)
        runner.obs_mean[:] = np.linspace(-1.0, 1.0, 39)
        runner.obs_var[:] = np.linspace(0.5, 2.0, 39)
        fast = NumpyActor.wrap(runner)
        assert isinstance(fast, NumpyActor)
        obs = np.random.default_rng(0).normal(0.0, 3.0, (50, 39)).astype(np.float32)
        want = runner(obs)
        assert np.abs(want).max() > 0.5 and (np.abs(want) == 1.0).any()  # the clip is exercised
        np.testing.assert_allclose(fast(obs), want, atol=2e-5)
    assert NumpyActor.wrap(closest_scorer) is closest_scorer  # not a PolicyRunner: left as it is


def test_numpy_actor_of_the_shipped_reaching_policy():
    from warpcatch.paths import shipped_checkpoint
    from warpcatch.policies import load_policy
    from warpcatch.system.controller import NumpyActor

    runner = load_policy(shipped_checkpoint("reach"))
    fast = NumpyActor.wrap(runner)
    assert isinstance(fast, NumpyActor) and fast.extra is runner.extra
    obs = np.random.default_rng(1).uniform(-3.0, 3.0, (64, 19)).astype(np.float32)
    np.testing.assert_allclose(fast(obs), runner(obs), atol=2e-5)


def test_palm_kinematics_equals_arm_kinematics(scene):
    from warpcatch.system import fk_compiled
    from warpcatch.system.controller import PalmKinematics

    s = make(scene)
    rng = np.random.default_rng(2)
    q = rng.uniform(s.q_lo, s.q_hi, (20, 7))
    walks = [PalmKinematics(s.kin, compiled=False).fk]
    if fk_compiled.available():  # the compiled walk (a dependency: so it runs wherever the tests do)
        walks.append(PalmKinematics(s.kin, compiled=True).fk)
    assert len(walks) == 2
    for fk in walks:
        for got, want in zip(fk(q), s.kin.fk(q)):
            np.testing.assert_allclose(got, want, atol=1e-12)
        for got, want in zip(fk(q[:1]), s.kin.fk(q[:1])):  # one world, as a controller's tick
            np.testing.assert_allclose(got, want, atol=1e-12)
    # the palm quaternion of the compiled walk against scipy's (mat_to_quat), every branch of
    # Shepperd's method: the trace and each diagonal element the largest
    from warpcatch.geometry import mat_to_quat, quat_to_mat

    kin = PalmKinematics(s.kin, compiled=True)
    qs = rng.uniform(s.q_lo, s.q_hi, (400, 7))
    p, r, jac, quat = kin.fk_quat(qs)
    np.testing.assert_allclose(quat, mat_to_quat(r), atol=1e-12)
    branch = np.argmax(np.c_[np.einsum("nii->n", r), r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], axis=1)
    assert set(branch.tolist()) == {0, 1, 2, 3}
    np.testing.assert_allclose(quat_to_mat(quat), r, atol=1e-12)
    for got, want in zip(PalmKinematics(s.kin, compiled=False).fk_quat(qs), (p, r, jac, quat)):
        np.testing.assert_allclose(got, want, atol=1e-12)
    for bad in (qs[:, :6], np.c_[qs, qs[:, :1]]):  # the compiled loop checks no bounds: the wrapper does
        with pytest.raises(WarpcatchError, match=r"palm kinematics: joints of shape .*expected \(n, 7\)"):
            kin.fk(bad)


def test_the_compiled_states_are_the_numpy_finite_differences():
    """The controller's compiled twin of ``finite_difference_states`` gives the numpy function's
    states (its stencils, the same operations): smooth and tumbling flights, a still object (the
    zero-angle branch), one world and several, a longer window."""
    from warpcatch.geometry import make_quat_continuous, rotvec_to_quat
    from warpcatch.states import finite_difference_states
    from warpcatch.system import states_compiled

    assert states_compiled.available()  # numba is a dependency
    rng = np.random.default_rng(8)
    for b, t, spin in ((1, 3, 0.05), (1, 4, 2.0), (5, 12, 0.3), (2, 6, 0.0), (2, 5, 1e-13)):  # 1e-13: the w branch
        p = rng.normal(size=(b, t, 3))
        rv = np.cumsum(rng.normal(scale=spin, size=(b, t, 3)), axis=1) if spin else np.zeros((b, t, 3))
        q = make_quat_continuous(rotvec_to_quat(rv) * rng.choice([-1.0, 1.0], size=(b, 1, 1)), axis=-2)
        want = finite_difference_states(p, q, continuous=True)
        got = states_compiled.finite_difference_states(p, q)
        assert got.shape == want.shape == (b, t - 2, 19)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-12)
    # a CatchingSystem installs it (and freezes its stream); a selector of the batched tasks keeps numpy
    from warpcatch.system.controller import shipped_system
    from warpcatch.system.targets import TargetSelector

    system, _ = shipped_system("gate")
    assert system.selector.finite_differences is states_compiled.finite_difference_states
    assert system.selector.stream.frozen and system.selector.scorer.backend == "auto"
    plain = TargetSelector(system.predictor, system.selector.scorer, 4)
    assert plain.finite_differences is finite_difference_states and not plain.stream.frozen
    with pytest.raises(WarpcatchError, match="continuous"):
        states_compiled.finite_difference_states(p, q, continuous=False)
    with pytest.raises(WarpcatchError, match="poses"):
        states_compiled.finite_difference_states(p[:, :2], q[:, :2])


def test_the_latency_command_takes_the_loops_and_an_estimator(capsys):
    """``python -m warpcatch.system.controller``: ``--loop torch`` times the uncompiled tick,
    ``--estimator`` a noise row's estimator; each prints its figures as JSON."""
    import json

    from warpcatch.system import controller

    for argv, est in ((["--loop", "torch"], "none"), (["--estimator", "noise-5"], "noise-5")):
        controller.main(["--ticks", "3", *argv])
        out = json.loads(capsys.readouterr().out)
        assert out["estimator"] == est and out["ticks"] == 3 and out["median_ms"] > 0
        assert (out["estimator_ms"] > 0.02) == (est != "none")  # without one, the stage is a check (~0.3 us)


def test_set_loops_switches_every_loop_and_the_ticks_agree():
    """``CatchingSystem.set_loops``: ``torch`` puts back every uncompiled reference (the
    stream's torch rollout, the numpy chain walk, numpy's finite differences, the torch scorer),
    returns what it replaced, and takes that back; over synthetic throws the two ticks' outputs
    agree to float32 rounding; a bad name is an error."""
    from warpcatch.states import finite_difference_states
    from warpcatch.system.controller import measure_latency, shipped_system

    system, _ = shipped_system("gate")
    auto = system.loops()
    assert auto["fk_compiled"] and auto["scorer"] == "auto" and auto["stream"] == "auto"
    fast, ref = [], []
    measure_latency(system, 40, warmup=0, outputs=fast)
    before = system.set_loops("torch")
    assert before == auto
    now = system.loops()
    assert now["stream"] == "torch" and not now["fk_compiled"] and now["scorer"] == "torch"
    assert now["finite_differences"] is finite_difference_states
    measure_latency(system, 40, warmup=0, outputs=ref)
    assert sum(bool(r["have_target"][0]) for r in ref) > 10  # the throws give targets
    for a, b in zip(fast, ref):
        for key in ("arm_q_target", "arm_qd_target", "finger_target"):
            np.testing.assert_allclose(a[key], b[key], rtol=1e-4, atol=1e-5, err_msg=key)
    system.set_loops(before)
    assert system.loops() == auto
    with pytest.raises(WarpcatchError, match="loops must be one of"):
        system.set_loops("jax")


def sim_tick(system, sim, first: bool) -> dict:
    """One controller tick on the simulator's state: its two newest 100 Hz samples (at the
    first tick only the reset pose) and its joint states."""
    v = sim.views
    hs = sim.estimator_samples(2)
    for j in range(1 if first else 0, 2):
        system.observe_object(hs["pos"][:, j], hs["quat"][:, j], hs["time"][:, j])
    q, fq = v["arm_q"].astype(np.float64), v["finger_q"].astype(np.float64)
    qd = sim.d.qvel.numpy()[:, sim.scene.arm_dof].astype(np.float64)
    return system.act(q, qd, fq, hs["time"][:, -1])


def step_with(sim, res) -> None:
    """One simulator control step on the controller's twist and finger targets."""
    sim.set_twist(res["twist"].astype(np.float32))
    sim.set_fingers(res["finger_target"].astype(np.float32))
    sim.step()


@pytest.mark.slow
@pytest.mark.parametrize("predictor,target_tol,obs_tol,episode", [
    ("predictor", 1e-9, 1e-5, {}), ("predictor_stream", 1e-5, 1e-2, {}),
    # the grasp recipe's catch region, approach vector and reaching servo, read from the grasping policy's config
    ("predictor_stream", 1e-5, 1e-2, {"catch_x": (0.0, 0.7), "catch_radius": 0.95, "approach": "velocity",
                                      "reach_servo_gain": 8.0})])
def test_controller_matches_the_catching_task_on_the_same_state(predictor, target_tol, obs_tol, episode):
    """Fed the simulator's 100 Hz samples and joint states, the controller computes the
    catching task's palm pose, grasp centre, palm velocity, target, S_r and S_g (all but the
    object's velocity: exact in the task, a backward difference here); ~7 s. The window model
    recomputes the same float32 products in both, so their targets agree exactly; the stream
    model's carried state is built by differently shaped batches (the controller's observations
    arrive one at a time), so float32 rounding leaves ~1e-6 m between their target positions and
    up to ~5e-3 in S_r's orientation terms (the predicted rotation, carried over ~30 steps)."""
    import torch

    from warpcatch.geometry import mat_to_quat
    from warpcatch.paths import shipped_checkpoint
    from warpcatch.tasks.catch import CatchConfig, CatchTask
    from warpcatch.tasks.reach import reach_observation

    torch.set_num_threads(1)
    class Grasp:  # acts nothing; its config says which episode it was trained in
        extra = {"task_config": dict(episode)}

        def __call__(self, o):
            return np.zeros((len(o), 22))

    cfg = CatchConfig(graph=False, predictor_checkpoint=str(shipped_checkpoint(predictor)), **episode)
    task = CatchTask(num_envs=2, config=cfg)
    sim = task.sim
    objects = [task.cfg.objects[v] for v in task.variant]
    if episode.get("approach") == "velocity":
        assert any(o.startswith("cylinder") for o in objects)  # v_a differs from the paper's
    s = CatchingSystem(task.reach, task.scorer, task.predictor, Grasp(), n=2,
                       scene=sim.scene, objects=objects, switch_time=0.0)
    assert s.selector.x_range == tuple(episode.get("catch_x", task.selector.x_range))
    assert s.selector.radius == task.selector.radius == episode.get("catch_radius", 0.85)
    assert (s.selector.min_z, s.selector.centre.tolist()) == (task.selector.min_z, task.selector.centre.tolist())
    np.testing.assert_allclose(s.grasp_local, task.grasp_local, atol=1e-6)
    np.testing.assert_allclose(s.shoulder, task.shoulder, atol=1e-9)
    for step in range(14):
        step_with(sim, sim_tick(s, sim, first=step == 0))
    v = sim.views
    hs = sim.estimator_samples(2)
    for j in range(2):
        s.observe_object(hs["pos"][:, j], hs["quat"][:, j], hs["time"][:, j])
    q, fq = v["arm_q"].astype(np.float64), v["finger_q"].astype(np.float64)
    qd = sim.d.qvel.numpy()[:, sim.scene.arm_dof].astype(np.float64)
    p, r, jac = s.fk(q)
    pq = mat_to_quat(r)
    np.testing.assert_allclose(p, v["palm_pos"], atol=1e-5)
    np.testing.assert_allclose(p + np.einsum("nij,j->ni", r, s.grasp_local), task.grasp_centre(), atol=1e-5)
    lv = np.einsum("nij,nj->ni", jac[:, :3], qd)
    np.testing.assert_allclose(lv, v["palm_linvel"], atol=1e-4)
    assert np.abs(lv).max() > 0.05  # the arm is moving
    sg = s.grasp_observation(p, r, pq, lv, fq, s.object_state(s.samples()))
    tg = task.grasp_observation(np.ones(2))
    np.testing.assert_allclose(np.delete(sg, [16, 17, 18], axis=1), np.delete(tg, [16, 17, 18], axis=1), atol=1e-4)
    np.testing.assert_allclose(sg[:, 16:19], tg[:, 16:19], atol=0.05)
    res = s.act(q, qd, fq, hs["time"][:, -1])
    act, obs, have = task._reach_actions(np.ones(2, bool))
    assert have.all() and res["have_target"].all()
    np.testing.assert_allclose(res["target_pos"], task.selector.target_pos, atol=target_tol)
    np.testing.assert_allclose(np.clip(reach_observation(p, pq, res["target_pos"], res["target_quat"],
                                                         res["v_approach"]), -3.0, 3.0), obs, atol=obs_tol)
    if episode.get("approach") == "velocity":  # v_a is the unit velocity, whatever the object's axis
        tv = res["target_vel"]
        np.testing.assert_allclose(res["v_approach"], tv / np.linalg.norm(tv, axis=1, keepdims=True), atol=1e-9)
    gain = episode.get("reach_servo_gain", 0.0)
    assert s.reach_servo_gain == task.cfg.reach_servo_gain == gain
    if gain:  # the same servo in both: the hand's linear velocity towards the target (the rotation is the policy's)
        assert (res["phase"] == 0).all()
        lin = gain * (res["target_pos"] - task.grasp_centre())
        lin *= np.minimum(1.0, 1.7 / np.linalg.norm(lin, axis=1, keepdims=True))
        np.testing.assert_allclose(task.reach_twist(act)[:, :3], lin, atol=1e-4)
        np.testing.assert_allclose(res["twist"][:, :3], lin, atol=1e-4)


@pytest.mark.slow
def test_controller_estimator_matches_the_noisy_catching_task():
    """With Table I's noise-15 estimator (obs_near widened to 1 m so that the hand model, and
    with it the grasp centre handed to it at each sample, takes over within the test's 0.64 s:
    the throws start ~2.5 m away), the controller fed the simulator's exact samples and joint
    states, adding the noise itself (``add_noise``, the task's seed), estimates what the task
    estimates: every sample, the newest pose and velocity, and the target chosen from them at
    every tick; ~12 s."""
    import torch

    from warpcatch.paths import shipped_checkpoint
    from warpcatch.system.observer import ESTIMATOR_KEYS
    from warpcatch.tasks.catch import CatchConfig, CatchTask

    torch.set_num_threads(1)

    class Grasp:  # acts nothing
        extra = {"task_config": {}}

        def __call__(self, o):
            return np.zeros((len(o), 22))

    est = {"obs_noise": (0.15, 15.0), "obs_fit": 30, "obs_break": 10, "obs_hold": 10, "obs_near": 1.0}
    assert set(est) == set(ESTIMATOR_KEYS)
    cfg = CatchConfig(graph=False, predictor_checkpoint=str(shipped_checkpoint("predictor_stream")), **est)
    task = CatchTask(num_envs=2, seed=4, config=cfg)
    sim = task.sim
    objects = [task.cfg.objects[v] for v in task.variant]
    s = CatchingSystem(task.reach, task.scorer, task.predictor, Grasp(), n=2, scene=sim.scene, objects=objects,
                       switch_time=0.0, estimator=est, add_noise=True, seed=4)
    k = s.k
    for step in range(32):
        res = sim_tick(s, sim, first=step == 0)
        mine, theirs = s.samples(k), task.object_samples(k)
        # the same to float64 rounding in flight; once the hand model holds, to the ~1e-7 m between
        # the controller's grasp centre (host FK in float64) and the task's (the simulator's float32
        # site), ~1e-5 m/s in its velocity (a difference of those over 0.02 s)
        tol = {"pos": 1e-6, "quat": 1e-9, "time": 1e-9, "linvel": 2e-5}
        for key in ("pos", "quat", "time"):
            np.testing.assert_allclose(mine[key], theirs[key], atol=tol[key], err_msg=f"step {step} {key}")
        np.testing.assert_array_equal(mine["valid"], theirs["valid"])
        a, b = s.object_state(mine), task.object_state()
        for key in ("pos", "quat", "linvel"):
            np.testing.assert_allclose(a[key], b[key], atol=tol[key], err_msg=f"step {step} {key}")
        # the target from the same estimates, updated at every tick as the task's step does (the
        # stream predictor reads each sample once, as the fit had it then)
        _, _, have = task._reach_actions(np.ones(2, bool))
        np.testing.assert_array_equal(res["have_target"], have)
        np.testing.assert_allclose(res["target_pos"], task.selector.target_pos, atol=1e-5, err_msg=f"step {step}")
        step_with(sim, res)
        task._measure()
    assert s.observer.broken.all() and task.observer.broken.all()  # the hand model took over
    # the noise was there: the estimate is off the exact pose
    assert np.abs(s.observer.samples(k)["pos"] - sim.estimator_samples(k)["pos"]).max() > 1e-3


def test_controller_estimator_settings_are_checked(scene):
    with pytest.raises(WarpcatchError, match="unknown estimator setting"):
        make(scene, estimator={"obs_noise": (0.05, 5.0), "fit": 30})
    with pytest.raises(WarpcatchError, match="needs obs_noise"):
        make(scene, estimator={"obs_fit": 30})
    with pytest.raises(WarpcatchError, match="obs_hold"):
        make(scene, estimator={"obs_noise": (0.05, 5.0), "obs_hold": 10})  # the hand model needs obs_break
    with pytest.raises(WarpcatchError, match="obs_fit"):
        make(scene, estimator={"obs_noise": (0.05, 5.0), "obs_fit": -1})


def test_controller_estimator_without_noise_on_an_exact_flight(scene):
    """add_noise off (a real sensor brings its own noise): exact measurements of a ballistic
    flight pass the filter (which lags them) and the ballistic fit with the lag taken out, which
    gives back the flight: the newest position within 1 mm, the velocity within 1 cm/s."""
    s = make(scene, estimator={"obs_noise": (0.05, 5.0), "obs_fit": 30})
    assert not s.observer.add_noise and not s.observer.filter.sigma.numpy().any()
    g = np.array([0.0, 0.0, -9.81])
    p0, v0 = np.array([2.0, -0.5, 0.8]), np.array([-4.0, 0.0, 2.5])
    q, qd, fq = start(s)
    quat = np.array([[1.0, 0.0, 0.0, 0.0]])
    for i in range(20):
        for k in (2 * i, 2 * i + 1):
            t = k * DT
            s.observe_object((p0 + v0 * t + 0.5 * g * t * t)[None], quat, np.array([t]))
        s.act(q, qd, fq)
    t = 39 * DT
    est = s.object_state(s.samples())
    np.testing.assert_allclose(est["pos"][0], p0 + v0 * t + 0.5 * g * t * t, atol=1e-3)
    np.testing.assert_allclose(est["linvel"][0], v0 + g * t, atol=1e-2)
    raw = s._raw_samples(1)["pos"][0, 0]  # the measurement itself ...
    lagged = s.observer._raw(1)["pos"][0, 0]  # ... and the filter's output, ~1.4 samples behind it
    assert np.linalg.norm(lagged - raw) > 0.03


def test_controller_estimator_resets_one_world_alone(scene):
    """reset(mask) with an estimator: the reset world's estimator starts again (no samples, its
    flight not ended, nothing handed on yet) while the other world's estimates go on exactly as
    those of a system that was never reset; the reset world then fills up again."""
    est = {"obs_noise": (0.05, 5.0), "obs_fit": 30, "obs_break": 10}
    s, ref = make(scene, n=2, estimator=est), make(scene, n=2, estimator=est)
    run(s, 8)
    run(ref, 8)
    s.reset(np.array([True, False]))
    assert s.observer.count[0] == 0 and s.seen[0] == 0 and not s.observer.broken[0]
    assert s.observer.count[1] == ref.observer.count[1] > 0
    assert not s.samples()["valid"][0].any() and s.samples()["valid"][1].all()
    run(s, 8, start_tick=8)
    run(ref, 8, start_tick=8)
    a, b = s.samples(), ref.samples()
    np.testing.assert_array_equal(a["pos"][1], b["pos"][1])
    np.testing.assert_array_equal(s.object_state(a)["linvel"][1], ref.object_state(b)["linvel"][1])
    assert s.observer.count[0] == 16 and a["valid"][0].all()  # 8 ticks x 2 measurements since the reset


def test_the_package_exports_the_controller_lazily():
    import subprocess
    import sys

    import warpcatch

    assert warpcatch.CatchingSystem is CatchingSystem
    code = "import sys, warpcatch; print('torch' in sys.modules, 'warp' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.split() == ["False",
                                                                                                          "False"]


def test_from_checkpoints_checks_what_it_loads(tmp_path):
    from warpcatch.paths import shipped_checkpoint

    with pytest.raises(WarpcatchError, match="not a grasping policy"):
        CatchingSystem.from_checkpoints(grasp=shipped_checkpoint("reach"))
    with pytest.raises(WarpcatchError, match="no such checkpoint"):
        CatchingSystem.from_checkpoints(grasp=tmp_path / "missing")


def test_controller_with_the_stream_predictor_reads_each_measurement_once(scene):
    """The shipped stream predictor in the controller: two measurements then one act per tick;
    the target appears with the 12th measurement (as with a window model), and the carried
    LSTM state is a fresh stream's after every measured state; a reset world starts afresh."""
    import torch

    from warpcatch.learn.predictor import Predictor
    from warpcatch.paths import shipped_checkpoint
    from warpcatch.states import finite_difference_states

    model = Predictor.load(shipped_checkpoint("predictor_stream"))
    s = CatchingSystem(Linear(19, 6, 1, bias=0.3), closest_scorer, model, Linear(39, 22, 2, bias=0.2), n=2,
                       scene=scene, catch_region="all")
    assert s.selector.mode == "stream" and s.k == model.window + 2
    outs = run(s, 10, vx=np.array([-4.5, -4.0]))
    have = np.array([r["have_target"] for r in outs])
    assert not have[:5].any() and have[5:].all()  # the 12th measurement is tick 5's second
    st = s.selector.stream
    assert st.count.tolist() == [2 * 10 - 2] * 2 and s.selector.stats["stream_restarts"] == 0
    np.testing.assert_allclose(s.selector.observed_time, 19 * DT)
    ts = np.arange(20) * DT
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (20, 1))
    for w, vx in enumerate((-4.5, -4.0)):
        pos = np.stack([flight(1, t, vx=vx)[0] for t in ts])
        S = torch.as_tensor(finite_difference_states(pos[None], quat[None]), dtype=torch.float32)
        with torch.no_grad():
            _, (h, c) = model.sequence(S)
        torch.testing.assert_close(st.h[w], h[0, 0], atol=1e-4, rtol=0)
    s.reset(np.array([False, True]))
    assert st.count.tolist() == [18, 0]
    outs = run(s, 1, start_tick=10, vx=np.array([-4.5, -4.0]))
    assert st.count.tolist() == [20, 0] and outs[0]["have_target"].tolist() == [True, False]


# --- the robot-facing reference (module docstring, "What a robot does with the outputs") ----------
def _drive(s, ticks, twist_fn, q=None, track=True):
    """Ticks of ``joint_targets`` with the twist ``twist_fn(i)``, the arm at the reference's end
    (``track``) or held where it is; the outputs."""
    q = s.scene.arm_start[None].astype(float) if q is None else q
    outs = []
    for i in range(ticks):
        _, _, jac = s.kin.fk(q)
        r = s.joint_targets(q, jac, twist_fn(i))
        outs.append(r)
        if track:
            q = r["arm_q_target"]
    return outs


def test_reference_is_continuous_and_keeps_speed_acceleration_jerk_and_range(scene):
    s = make(scene, nullspace_gain=0.0)
    assert s.accel_limits  # on by default
    rng = np.random.default_rng(5)
    twists = rng.uniform(-2.0, 2.0, (80, 1, 6))
    twists[40:] *= 3.0  # beyond what the joints can follow: the limits act
    outs = _drive(s, 80, lambda i: twists[i])
    tol = 1e-9
    prev = None
    for r in outs:
        assert np.all(np.abs(r["arm_qd_target"]) <= s.vel_limit + tol)
        assert np.all(np.abs(r["arm_qdd_target"]) <= s.acc_limit * (1 + tol))
        assert np.all((r["arm_q_target"] >= s.q_lo) & (r["arm_q_target"] <= s.q_hi))
        if prev is not None:
            np.testing.assert_allclose(r["arm_q_ref"], prev["arm_q_target"], atol=1e-12)  # continuous position
            np.testing.assert_allclose(r["arm_qd_ref"], prev["arm_qd_target"], atol=1e-12)  # and velocity
            jerk = np.abs(r["arm_qdd_target"] - prev["arm_qdd_target"]) / s.dt
            assert np.all(jerk <= s.jerk_limit * (1 + 1e-6)), (jerk / s.jerk_limit).max()
        # the segment: constant acceleration from the start to the end
        np.testing.assert_allclose(r["arm_qd_ref"] + r["arm_qdd_target"] * s.dt, r["arm_qd_target"], atol=1e-9)
        prev = r
    assert max(np.abs(r["arm_qd_target"] / s.vel_limit).max() for r in outs) > 0.5  # it moved


def test_a_joint_driven_into_its_range_brakes_within_its_acceleration_limit(scene):
    s = make(scene, nullspace_gain=0.0)
    j = 1  # the shoulder: driven down until its lower edge
    e = np.zeros((1, 7))
    e[0, j] = -3.0
    outs = []
    q = s.scene.arm_start[None].astype(float)
    for _ in range(80):
        _, _, jac = s.kin.fk(q)
        r = s.joint_targets(q, jac, (jac @ e[:, :, None])[:, :, 0])
        outs.append(r)
        q = r["arm_q_target"]
    qs = np.array([r["arm_q_target"][0, j] for r in outs])
    acc = np.array([r["arm_qdd_target"][0, j] for r in outs])
    assert qs.min() >= s.q_lo[j] and qs[-1] - s.q_lo[j] < 0.05  # it went there and stays inside
    assert np.all(np.abs(acc) <= s.acc_limit[j] * (1 + 1e-9)), np.abs(acc).max() / s.acc_limit[j]
    assert abs(outs[-1]["arm_qd_target"][0, j]) < 1e-6  # and stopped


def test_reference_never_leads_a_lagging_robot_by_more_than_max_lead(scene):
    s = make(scene, nullspace_gain=0.0)
    q = s.scene.arm_start[None].astype(float)
    outs = _drive(s, 60, lambda i: np.array([[1.0, 0.5, -0.5, 0.0, 0.0, 1.0]]), q=q, track=False)
    lead = np.array([np.abs(r["arm_q_ref"] - q)[0] for r in outs])
    assert np.all(lead <= s.max_lead + 1e-12)
    assert np.isclose(lead.max(axis=0), s.max_lead).any()  # the bound was reached
    assert np.all(s.max_lead <= 0.25 + 1e-12)


def test_reference_at_samples_the_segment(scene):
    from warpcatch.system.controller import reference_at

    s = make(scene, nullspace_gain=0.0)
    outs = _drive(s, 5, lambda i: np.array([[0.5, -0.3, 0.2, 0.4, 0.0, -0.2]]))
    r = outs[-1]
    r.update(s.finger_reference(np.tile(s.hand_open, (1, 1)), np.tile(s.hand_lo, (1, 1)), np.zeros(1, bool)))
    a, b = reference_at(r, 0.0), reference_at(r, s.dt)
    np.testing.assert_allclose(a["arm_q"], r["arm_q_ref"])
    np.testing.assert_allclose(b["arm_q"], r["arm_q_target"], atol=1e-12)
    np.testing.assert_allclose(b["arm_qd"], r["arm_qd_target"], atol=1e-12)
    np.testing.assert_allclose(b["finger_q"], r["finger_q_target"], atol=1e-12)
    h, tau = 1e-6, 0.007
    num = (reference_at(r, tau + h)["arm_q"] - reference_at(r, tau - h)["arm_q"]) / (2 * h)
    np.testing.assert_allclose(num, reference_at(r, tau)["arm_qd"], atol=1e-6)
    # the fingers move towards their goal within their speed limit
    step = np.abs(r["finger_q_target"] - r["finger_q_ref"])
    assert np.all(step <= s.finger_vel_limit * s.dt + 1e-12) and step.max() > 0


# --- dropouts: a missing measurement is carried on, a broken joint reading is an error ------------
def _ballistic_run(s, ticks, drop=()):
    """A ballistic flight (gravity, a constant spin), 100 Hz samples ``drop`` passed as NaN."""
    from warpcatch.geometry import quat_mul, rotvec_to_quat

    q, qd, fq = start(s)
    outs = []
    g = np.array([0.0, 0.0, -9.81])
    for i in range(ticks):
        for k in (2 * i, 2 * i + 1):
            t = k * DT
            pos = np.array([[2.4 - 4.5 * t, -0.5, 0.8 + 3.0 * t]]) + 0.5 * g * t * t
            quat = quat_mul(rotvec_to_quat(np.array([[0.0, 6.0 * t, 0.0]])), np.array([[1.0, 0.0, 0.0, 0.0]]))
            if k in drop:
                pos = np.full((1, 3), np.nan) if k % 2 else pos * np.inf
                quat = np.full((1, 4), np.nan)
            s.observe_object(pos, quat, t)
        r = s.act(q, qd, fq, (2 * i + 1) * DT)
        outs.append(r)
        q, qd, fq = r["arm_q_target"], r["arm_qd_target"], r["finger_target"]
    return outs


@pytest.mark.parametrize("mode", ["switch", "gate"])
def test_a_dropped_measurement_is_carried_on_at_every_phase_of_a_throw(scene, mode):
    kw = {"gate_bias": np.arctanh(0.3)} if mode == "gate" else {}  # a stand-in gate that hands over
    exact = _ballistic_run(make(scene, mode=mode, **kw), 40)
    phases = [int(r["phase"][0]) for r in exact]
    assert 0 in phases and 1 in phases  # the throw reaches the grasp
    for drop in ((0,), (5, 6, 7), (30,), (55,), tuple(range(3, 80, 20))):  # before, during and after the switch
        s = make(scene, mode=mode, **kw)
        outs = _ballistic_run(s, 40, drop)
        assert s.dropouts[0] == len(drop)
        for r in outs:
            for key in ("arm_q_target", "arm_qd_target", "arm_qdd_target", "finger_q_target", "twist"):
                assert np.isfinite(r[key]).all(), (drop, key)
        if 0 not in drop:  # a ballistic flight carried on is the flight: the same references
            for r, e in zip(outs, exact):
                np.testing.assert_allclose(r["arm_q_target"], e["arm_q_target"], atol=1e-6)


def test_a_broken_joint_reading_is_an_error_and_a_bad_clock_too(scene):
    s = make(scene)
    q, qd, fq = start(s)
    for name in ("arm_q", "arm_qd", "finger_q"):
        args = {"arm_q": q.copy(), "arm_qd": qd.copy(), "finger_q": fq.copy()}
        args[name][0, 2] = np.nan
        with pytest.raises(WarpcatchError, match=f"non-finite {name} in world"):
            s.act(args["arm_q"], args["arm_qd"], args["finger_q"], 0.0)
    with pytest.raises(WarpcatchError, match="non-finite time"):
        s.observe_object(np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]), np.nan)


def test_policies_that_sense_touch_get_the_hands_touching_sides_and_need_them(scene):
    """CatchConfig.observe_touch: S_g ends with the 3 sides touching (palm, fingers, thumb), from
    the key-point contacts the robot gives act(); without them act() refuses in one line."""
    reach = Linear(19, 6, 1, bias=0.3)
    grasp = Linear(42, 22, 2, bias=0.2)
    grasp.extra = {"task_config": {"observe_touch": True}}
    s = CatchingSystem(reach, closest_scorer, Ballistic(), grasp, None, n=1, mode="switch", scene=scene,
                       catch_region="all", switch_time=10.0)  # the switch at once: S_g goes to the policy
    assert s.needs_touch and s.sg_dim == 42
    q, qd, fq = start(s)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (1, 1))
    touch = np.zeros((1, 16))
    touch[0, [2, 14]] = 1  # a palm key-point and a thumb one
    for i in range(8):
        for k in (2 * i, 2 * i + 1):
            s.observe_object(flight(1, k * DT), quat, np.full(1, k * DT))
        if i == 0:
            with pytest.raises(WarpcatchError, match="trained to sense touch"):
                s.act(q, qd, fq, np.full(1, (2 * i + 1) * DT))
        s.act(q, qd, fq, np.full(1, (2 * i + 1) * DT), touch=touch)
    assert grasp.seen, "the grasping policy never acted"
    assert grasp.seen[-1].shape[1] == 42
    np.testing.assert_array_equal(grasp.seen[-1][0, -3:], [1.0, 0.0, 1.0])
