"""The catching system as one controller (paper III): measurements in, joint targets out.

:class:`CatchingSystem` holds the five frozen modules (object state predictor, quality
network, reaching, grasping and gating policies) for ``n`` worlds (``n = 1`` for a robot) and
no simulator. Its caller feeds it

* ``observe_object(pos, quat, t)``: one object pose measurement per world at 100 Hz; the
  controller keeps the last ``window + 2`` (``TargetSelector.samples_needed``), all the
  predictor reads (with an ``estimator``: those not yet handed to it, at most that many:
  more between two ticks and the older ones are dropped);
* ``act(arm_q, arm_qd, finger_q, t)``: the robot's joint state at 50 Hz; it returns the arm
  joint targets, the finger targets and what led to them.

One ``act`` tick, batched over the worlds (no Python loop over them):

1. Forward kinematics on the host (:class:`~warpcatch.sim.arm_kinematics.ArmKinematics`): the
   palm site's pose, its 6 x 7 Jacobian, the palm's linear velocity J_v qd, and the grasp
   centre, the open hand's key-point median (a fixed point of the palm frame, computed once at
   the start configuration as the catching task does).
1b. With an ``estimator`` (``CatchConfig``'s ``obs_*`` settings, as the noisy task's): the
   measurements since the last tick pass the 20 Hz Butterworth, the ballistic fit and the hand
   model (:class:`~warpcatch.system.observer.NoisyObserver`, its reference the grasp centre
   just computed), and every later step reads its estimates instead of the measurements
   (``samples()`` and ``object_state()``: so between an ``observe_object`` and the next
   ``act`` they still give the last tick's). The estimator takes its samples as 0.01 s apart
   and does not read ``t`` for its fits: a sensor that drops frames biases them.
2. The target (:class:`~warpcatch.system.targets.TargetSelector`, every tick: the
   predictor's trajectory from the last ``window + 2`` samples, the quality network's best pose
   on it inside the reaching policy's catch region, for the current grasp centre and palm
   orientation; a stream-mode predictor reads each sample's state once, carrying its LSTM
   state from tick to tick, and rolls out from it). ``arrival`` is counted from ``t`` (from
   the newest sample when ``t`` is None); after the hard switch the target is no longer
   updated and ``arrival`` counts down from the last update (negative once the predicted time
   has passed).
3. The reaching policy's S_r (:func:`~warpcatch.tasks.reach.reach_observation`, clipped to
   +-3 as in the catching task) and action (its linear part replaced by the grasp centre's servo
   towards the target where the episode's ``reach_servo_gain`` is set:
   :func:`~warpcatch.tasks.reach.servo_reach_action`); the grasping policy's S_g
   (:meth:`CatchTask.grasp_observation`'s layout, phase flag 1, the object's velocity the
   backward difference of its last three positions, as :class:`NoisyObserver` gives it
   without a fit; with an ``estimator``, its velocity).
4. ``mode="switch"``: the paper's hard switch, sticky per world, once the target is predicted
   to be reached within ``switch_time``: before it the reaching policy moves the open hand,
   after it the grasping policy moves hand and fingers. ``mode="gate"``: the gating network
   sees S_r ++ S_g (as ``GateTask._observe``: S_r of the current hand pose against the newest
   target; zero until a world has a target) and w_g = (a + 1) / 2 blends the two
   policies' normalised actions, a = w_g a_g + (1 - w_g) a_r (a_r's fingers the open hand).
   A gate trained with ``gate_prior = "switch"`` (its task config says so) also sees the
   hand-coded switch's state s of the tick before, and w_g = clip(s + a, 0, 1)
   (:func:`~warpcatch.tasks.gate.gate_weight`).
   ``phase`` turns 1 at the first tick with w_g > 0.5 (as the gate task's failure reasons).
   S_r is zero in worlds without a target (the reaching policy does not run there).
5. The hand twist -> arm joint targets on the host, as the simulator's IK kernel does it
   (:func:`dls_joint_velocity`): damped least squares with the simulator's lambda
   (``SimConfig.ik_damping``), the null-space posture term towards the start configuration
   with the reaching policy's gain (``ik_nullspace_gain`` of its task config), the joint
   velocity scaled down uniformly within ``speed_share`` of the URDF velocity limits (with
   ``accel_limits`` also within the spec's acceleration and jerk limits, against the previous
   tick's command), then q_target = q + dq dt clamped to the joint ranges, the step within
   the velocity limits. Finger targets from the action (or the open hand).

Worlds without ``window + 2`` measurements since their reset (with an ``estimator``: handed
to it by a tick), and (switch mode) worlds still
reaching with no target, hold still: arm targets = the measured joints, fingers open.

Measurements are expected at 100 Hz (the predictor's 0.01 s); ``t`` in seconds on one clock
for measurements and ticks. A missing measurement (NaN, infinite, a zero quaternion) is a dropout:
the world carries its last two samples on (ballistic) in its place and counts it
(``dropouts``); a non-finite joint reading is a one-line error (:class:`WarpcatchError`), so
no reference is ever computed from it and none is ever non-finite.

What a robot does with the outputs
----------------------------------
Each ``act`` returns the next 20 ms of a joint reference, for the robot's own joint servos
(position + velocity, at its servo rate, e.g. 1 kHz):

* **arm**: a constant-acceleration segment from ``arm_q_ref``, ``arm_qd_ref`` (where the last
  segment ended, so position and velocity are continuous from tick to tick) with acceleration
  ``arm_qdd_target`` to ``arm_q_target``, ``arm_qd_target`` at the tick's end;
  :func:`reference_at` samples it at any time inside the tick (q, qd, qdd). Its velocity stays
  within ``speed_share`` (0.97) of the URDF's velocity limits, its acceleration within the
  spec's and the change of acceleration between ticks within the spec's jerk limits
  (``accel_limits``, on by default; off, the velocity steps at each tick's start and the
  acceleration is 0). The reference never leads the measured joints by more than ``max_lead``
  (0.25 rad, less where the torque limit over the position gain is smaller): a robot that
  falls behind is waited for. A robot follows it with its joint servo, e.g.
  ``tau = kp (q_ref - q) + kd (qd_ref - qd)`` (plus, optionally, the inertia times qdd_ref);
  with a position-only interface, feed the velocity forward (``ctrl = q_ref + kd / kp qd_ref``).
  Commanding ``arm_q_target`` alone once per tick, without the velocity, lags: a servo that
  brakes on the measured velocity runs the joints at a fraction of the commanded speed.
* **fingers**: ``finger_q_ref`` to ``finger_q_target`` at constant velocity
  ``finger_qd_target`` (within ``hand_speed_share`` of the URDF's limits, towards the goal
  ``finger_target``), for the hand's position servos.
* **start pose and gravity**: a throw starts with the arm at rest in the scene's start
  configuration (``scene.arm_start``, the robot spec's, chosen by the catchability search) and
  the fingers open (``scene.hand_open``); the policies were trained with the robot's gravity
  compensated by its own controller (Franka's and Allegro's do), so the servo above adds
  gravity compensation.
* **timing and the latency budget**: a tick's output is meant for the 20 ms after its
  measurements. The policies were trained with none of that time lost, so the budget is the
  tick's own compute (about 2.6 ms for one world here: ``measure_latency``) plus the robot's
  transport. In ``warpcatch eval robot`` 5 ms of latency cost 2.0 points, 10 ms 7.0 and one
  whole tick (20 ms) 12.8 (``--latency-ms``, ``--latency-ticks``; ``docs/robot.md``): keep it
  within about 5 ms.

``warpcatch eval robot`` (:mod:`warpcatch.evaluation.robot`) closes this loop on plain MuJoCo C
through these outputs only, with a generic PD + velocity feed-forward servo.
"""

from __future__ import annotations

import time

import numpy as np

from warpcatch import config as C
from warpcatch.errors import WarpcatchError
from warpcatch.geometry import mat_to_quat, quat_to_mat, relative_quat
from warpcatch.tasks.reach import (
    FRANKA_MAX_ANGULAR_SPEED,
    FRANKA_MAX_LINEAR_SPEED,
    action_to_twist,
    geometric_median,
    reach_observation,
    servo_reach_action,
)

SR_DIM = 19  # S_r (reach_observation with its rotation matrix); S_g's width is the hand's (catch_obs_dim)


def dls_joint_velocity(jac, twist, damping: float, q=None, posture=None, nullspace_gain: float = 0.0) -> np.ndarray:
    """Joint velocities (n, 7) for world-frame twists (n, 6) by damped least squares:
    dq = J^T (J J^T + lambda^2 I)^-1 twist + (I - J^+ J) k (posture - q), J^+ the damped
    pseudo-inverse (the simulator's ``ik_twist_to_targets``, in float64)."""
    jac = np.asarray(jac, np.float64)
    jt = jac.transpose(0, 2, 1)
    a = jac @ jt + (damping * damping) * np.eye(jac.shape[1])
    rhs = np.asarray(twist, np.float64)[:, :, None]
    r = None
    if nullspace_gain > 0.0:
        r = nullspace_gain * (np.asarray(posture, np.float64) - np.asarray(q, np.float64))
        rhs = np.concatenate([rhs, (jac @ r[:, :, None])], axis=2)
    y = np.linalg.solve(a, rhs)
    dq = (jt @ y[:, :, :1])[:, :, 0]
    if r is not None:
        dq += r - (jt @ y[:, :, 1:2])[:, :, 0]
    return dq


def limit_joint_velocity(dq, vel_limit, prev_vel=None, prev_acc=None, acc_limit=None, jerk_limit=None, dt=0.02):
    """The simulator's rate limits on desired joint velocities ``dq`` (n, 7): scaled down
    uniformly so no joint exceeds ``vel_limit``; with ``prev_vel`` (the previous command) the
    change scaled down uniformly within ``acc_limit`` and, with ``prev_acc``, the change of
    acceleration within ``jerk_limit``. Returns (velocity command, its acceleration)."""
    dq = np.asarray(dq, np.float64)
    with np.errstate(divide="ignore"):
        scale = np.minimum(1.0, np.min(vel_limit / np.abs(dq), axis=1, initial=np.inf))
    dq = dq * scale[:, None]
    if prev_vel is None:
        return dq, np.zeros_like(dq)
    acc = (dq - prev_vel) / dt
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.minimum(1.0, np.min(np.where(np.abs(acc) > 0, acc_limit / np.abs(acc), np.inf), axis=1))
    acc = acc * s[:, None]
    if prev_acc is not None:
        jerk = (acc - prev_acc) / dt
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.minimum(1.0, np.min(np.where(np.abs(jerk) > 0, jerk_limit / np.abs(jerk), np.inf), axis=1))
        acc = prev_acc + (acc - prev_acc) * s[:, None]
    return prev_vel + acc * dt, acc


class PalmKinematics:
    """:meth:`ArmKinematics.fk <warpcatch.sim.arm_kinematics.ArmKinematics.fk>` (palm site
    pose and 6 x narm Jacobian) with each joint's Rodrigues matrices precomputed: the same
    chain walk, several times faster for one world."""

    def __init__(self, kin, compiled: bool | None = None):
        """``compiled``: walk the chain in the compiled loop (:mod:`warpcatch.system.fk_compiled`,
        the same results to float64 rounding); None: where numba is installed."""
        from warpcatch.system import fk_compiled

        self.kin = kin
        self.steps = []
        for lk in kin.links:
            joints = []
            for c, axis, anchor, q0 in lk.joints:
                k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
                joints.append((c, axis, anchor, q0, k, k @ k))
            self.steps.append((lk.pos, lk.rot, joints))
        self._chain = None
        self.compiled = fk_compiled.available() if compiled is None else compiled

    @property
    def compiled(self) -> bool:
        """Whether :meth:`fk` walks the chain in the compiled loop (settable)."""
        return self._use_chain

    @compiled.setter
    def compiled(self, on: bool) -> None:
        from warpcatch.system import fk_compiled

        if on and self._chain is None:
            if not fk_compiled.available():
                raise WarpcatchError("PalmKinematics: the compiled walk needs numba (pip install numba)")
            self._chain = fk_compiled.CompiledChain(self.kin, self.steps)
        self._use_chain = bool(on)

    def fk(self, q):
        """(palm position (n, 3), rotation (n, 3, 3), Jacobian (n, 6, narm)) at joints q (n, narm)."""
        return self._chain.fk(q) if self._use_chain else self.fk_numpy(q)

    def fk_quat(self, q):
        """:meth:`fk` and the palm's unit quaternion (n, 4), w first, w >= 0 (``mat_to_quat``)."""
        if self._use_chain:
            p, r, jac = self._chain.fk(q)
            return p, r, jac, self._chain.last_quat
        p, r, jac = self.fk_numpy(q)
        return p, r, jac, mat_to_quat(r)

    def fk_numpy(self, q):
        q = np.atleast_2d(np.asarray(q, np.float64))
        nb, na = q.shape[0], self.kin.narm
        pos = np.zeros((nb, 3))
        rot = np.broadcast_to(np.eye(3), (nb, 3, 3))
        axes = np.empty((nb, na, 3))
        anchors = np.empty((nb, na, 3))
        eye = np.eye(3)
        for lpos, lrot, joints in self.steps:
            pos = pos + rot @ lpos
            rot = rot @ lrot
            for c, axis, anchor, q0, k, k2 in joints:
                a = q[:, c] - q0
                xa = pos + rot @ anchor
                axes[:, c] = rot @ axis
                anchors[:, c] = xa
                rot = rot @ (eye + np.sin(a)[:, None, None] * k + (1.0 - np.cos(a))[:, None, None] * k2)
                pos = xa - rot @ anchor
        p = pos + rot @ self.kin.site_pos
        r = rot @ self.kin.site_rot
        jac = np.concatenate([np.cross(axes, p[:, None, :] - anchors), axes], axis=2).transpose(0, 2, 1)
        return p, r, jac


class NumpyActor:
    """A :class:`~warpcatch.policies.PolicyRunner`'s deterministic action in float64 numpy:
    observation normalisation, the actor MLP, the mean action, the clip. The same actions as
    the runner (SB3's ``predict``, up to float32 rounding) without torch's per-call overhead,
    which dominates at one world. :meth:`wrap` returns the runner itself where its network is
    not a plain MLP with a Gaussian head."""

    _ACTS = {"Tanh": np.tanh, "ReLU": lambda x: np.maximum(x, 0.0),
             "ELU": lambda x: np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0)))}

    def __init__(self, runner, layers):
        self.runner = runner
        self.extra = runner.extra
        self.layers = layers  # (W (in, out), b (out,), activation or None)
        self.mean = runner.obs_mean.astype(np.float64)
        self.std = np.sqrt(runner.obs_var.astype(np.float64) + runner.eps)
        self.low = np.asarray(runner.extra["act_low"], np.float64)
        self.high = np.asarray(runner.extra["act_high"], np.float64)

    @classmethod
    def wrap(cls, runner):
        from stable_baselines3.common.distributions import DiagGaussianDistribution

        from warpcatch.policies import PolicyRunner

        if not isinstance(runner, PolicyRunner):
            return runner
        pol = runner.policy
        if (not isinstance(pol.action_dist, DiagGaussianDistribution) or pol.squash_output
                or type(pol.pi_features_extractor).__name__ != "FlattenExtractor"):
            return runner
        layers, mods = [], list(pol.mlp_extractor.policy_net) + [pol.action_net]
        for m in mods:
            kind = type(m).__name__
            if kind == "Linear":
                layers.append([m.weight.detach().double().numpy().T.copy(), m.bias.detach().double().numpy(), None])
            elif kind in cls._ACTS and layers and layers[-1][2] is None:
                layers[-1][2] = cls._ACTS[kind]
            else:
                return runner
        return cls(runner, [tuple(x) for x in layers])

    def __call__(self, obs) -> np.ndarray:
        x = np.asarray(obs, np.float32).astype(np.float64)
        if self.runner.normalize:  # np.minimum / np.maximum: np.clip's values, without its wrapper's cost
            c = self.runner.clip_obs
            x = np.minimum(np.maximum((x - self.mean) / self.std, -c), c)
        for w, b, act in self.layers:
            x = x @ w + b
            if act is not None:
                x = act(x)
        return np.minimum(np.maximum(x, self.low), self.high)


def _task_config(policy) -> dict:
    return dict((getattr(policy, "extra", None) or {}).get("task_config") or {})


def _speeds(policy) -> tuple[float, float]:
    tc = _task_config(policy)
    return (float(tc.get("max_linear_speed", FRANKA_MAX_LINEAR_SPEED)),
            float(tc.get("max_angular_speed", FRANKA_MAX_ANGULAR_SPEED)))


def object_axes(objects, n: int) -> np.ndarray:
    """Unit major axes (n, 3) in the object frame (zero rows: no axis) from one catalog name,
    ``n`` names, or an (n, 3) / (3,) array of axes."""
    if isinstance(objects, str):
        objects = [objects] * n
    if len(objects) and isinstance(objects[0], str):
        from warpcatch.assets.objects import load_catalog

        cat = load_catalog()
        unknown = [o for o in objects if o not in cat]
        if unknown:
            raise WarpcatchError(f"CatchingSystem: unknown objects {unknown}")
        ax = cat.unit_axes(objects)
    else:
        ax = objects
    ax = np.broadcast_to(np.asarray(ax, np.float64), (n, 3)).copy()
    nrm = np.linalg.norm(ax, axis=1, keepdims=True)
    return np.where(nrm > 1e-9, ax / np.maximum(nrm, 1e-12), 0.0)


class CatchingSystem:
    """The five modules over ``n`` worlds at 100 / 50 Hz (module docstring).

    ``reach``, ``grasp``, ``gate``: callables obs (b, d) -> actions (b, k) in [-1, 1] (a
    :class:`~warpcatch.policies.PolicyRunner` or a stand-in; their ``extra["task_config"]``,
    where present, gives action speeds, the catch region and the IK's null-space gain; the
    gate's, else the grasping policy's, the catch region's x range and radius, the approach vector
    given to the reaching policy and the reaching phase's translation servo: ``CatchConfig.catch_x``,
    ``catch_radius``, ``approach`` and ``reach_servo_gain``; the gate's whether
    it is a residual on the hand-coded switch, and that switch's T: ``GateConfig.gate_prior``
    and ``gate_prior_time``, which ``switch_time`` does not change);
    ``quality``: a scorer as :class:`~warpcatch.quality.QualityScorer`; ``predictor``: with
    ``window`` and ``predict_trajectory`` (:class:`~warpcatch.nets.predictor.Predictor`), or a
    stream-mode ``Predictor`` (``mode == "stream"``, its ``stream(n)``: see
    :mod:`warpcatch.system.targets`).
    ``mode``: "switch" or "gate" (default: "gate" when a gate is given). ``objects``: the
    object's catalog name (one, or one per world) or its major axis per world (zero: none).
    ``scene``: the robot's scene (:func:`~warpcatch.assets.scene.build_scene`, built when None).
    ``numpy_policies``: PolicyRunners run as :class:`NumpyActor` (same actions, faster at n = 1),
    and a scorer whose ``backend`` is ``torch`` set to ``auto`` (its few candidates a tick in
    numpy, to float32 rounding: :attr:`~warpcatch.quality.QualityScorer.backend`).
    ``estimator``: None (the measurements are taken as exact), or the object pose estimator's
    settings by the catching task's names (``CatchConfig``'s ``obs_noise`` (m, deg: the sensor's
    noise, which sets the test for the flight's end), ``obs_fit``, ``obs_break``, ``obs_hold``,
    ``obs_near``; Table I's noise scenarios give them): the measurements then pass the 20 Hz
    Butterworth, the ballistic fit and the hand model (:mod:`warpcatch.system.observer`), fed the
    grasp centre from the joint states, exactly as in the task. ``add_noise``: the estimator also
    adds the noise itself (a simulation's exact poses in; off for a real sensor, whose poses
    bring their own), seeded by ``seed``.
    """

    def __init__(self, reach, quality, predictor, grasp, gate=None, *, n: int = 1, mode: str | None = None,
                 switch_time=0.15, objects="cylinder0", scene=None, horizon: int = 60, stride: int = 1,
                 predict_every: int = 1, repredict_distance: float = 0.02, stop_x: float = -0.3,
                 catch_region: str = "reach", ik_damping: float | None = None, nullspace_gain: float | None = None,
                 speed_share: float | None = None, accel_limits: bool = True, numpy_policies: bool = True,
                 estimator: dict | None = None, add_noise: bool = False, seed: int = 0,
                 dt: float = 1.0 / C.CONTROL_HZ):
        import mujoco

        from warpcatch.sim.arm_kinematics import ArmKinematics
        from warpcatch.sim.simulator import SimConfig, arm_max_lead
        from warpcatch.system.targets import TargetSelector
        from warpcatch.system.targets import catch_region as targets_catch_region  # the argument is named catch_region

        mode = mode or ("gate" if gate is not None else "switch")
        if mode not in ("switch", "gate"):
            raise WarpcatchError(f"CatchingSystem: mode must be 'switch' or 'gate', not {mode!r}")
        if mode == "gate" and gate is None:
            raise WarpcatchError("CatchingSystem: gate mode needs a gating policy")
        if catch_region not in ("reach", "all"):
            raise WarpcatchError(f"CatchingSystem: catch_region must be 'reach' or 'all', not {catch_region!r}")
        self.n = n = int(n)
        self.mode = mode
        if numpy_policies:  # the same actions, less overhead per call (NumpyActor)
            reach, grasp = NumpyActor.wrap(reach), NumpyActor.wrap(grasp)
            gate = None if gate is None else NumpyActor.wrap(gate)
            if getattr(quality, "backend", None) == "torch":
                quality.backend = "auto"
        self.reach, self.quality, self.predictor, self.grasp, self.gate = reach, quality, predictor, grasp, gate
        self.dt = float(dt)
        from warpcatch.system.targets import check_robot, policy_robot

        # the robot: the one the reaching policy was trained for (the others must agree)
        self.robot = policy_robot(reach)
        for pol in (grasp, gate):
            if pol is not None and getattr(pol, "extra", None):
                check_robot(pol, self.robot)
        if scene is None:
            from warpcatch.assets.robots import robot_scene_config
            from warpcatch.assets.scene import build_scene
            from warpcatch.tasks.reach import TRAINING_OBJECTS

            scene = build_scene(TRAINING_OBJECTS, object_contacts=True, config=robot_scene_config(self.robot))
        self.scene = sc = scene
        self.kin = ArmKinematics(sc)
        self.palm_kinematics = PalmKinematics(self.kin)
        self.fk = self.palm_kinematics.fk
        simcfg = SimConfig()
        rcfg = _task_config(reach)
        self.reach_frame = rcfg.get("action_frame", "palm")
        self.reach_rotmat = bool(rcfg.get("observe_rotation_matrix", True))
        self.reach_speeds = _speeds(reach)
        self.grasp_speeds = _speeds(grasp)
        self.gate_speeds = _speeds(gate) if gate is not None else self.grasp_speeds
        self.damping = float(simcfg.ik_damping if ik_damping is None else ik_damping)
        self.nullspace_gain = float(rcfg.get("ik_nullspace_gain", 0.0) if nullspace_gain is None else nullspace_gain)
        share = float(simcfg.arm_speed_share if speed_share is None else speed_share)
        self.vel_limit = np.asarray(sc.arm_vel_limit, np.float64) * share
        self.acc_limit = np.asarray(sc.arm_acc_limit, np.float64)
        self.jerk_limit = np.asarray(sc.arm_jerk_limit, np.float64)
        self.accel_limits = bool(accel_limits)
        # how far the reference may lead the measured joints: the simulator's servo bound
        self.max_lead = arm_max_lead(sc.mjm, sc.arm_act, simcfg)
        self.finger_vel_limit = np.asarray(sc.hand_vel_limit, np.float64) * float(simcfg.hand_speed_share)
        self.posture = np.asarray(sc.arm_start, np.float64)
        self.q_lo, self.q_hi = self.kin.q_lo, self.kin.q_hi
        m = sc.mjm
        hr = m.actuator_ctrlrange[sc.hand_act].astype(np.float64)
        self.hand_lo, self.hand_hi = hr[:, 0], hr[:, 1]
        self.hand_open = np.asarray(sc.hand_open, np.float64)
        self.open_action = 2.0 * (self.hand_open - self.hand_lo) / np.maximum(self.hand_hi - self.hand_lo, 1e-6) - 1.0
        # the grasping policy acts as it was trained: a residual on the scripted soft catch when
        # its task had one (CatchConfig.grasp_prior)
        from warpcatch.tasks.catch import APPROACHES, CatchConfig, prior_settings

        gcfg, d0 = prior_settings(_task_config(grasp)), CatchConfig()
        self.grasp_prior = gcfg.get("grasp_prior", "none")
        self.prior_params = tuple(float(gcfg.get(k, getattr(d0, k))) for k in (
            "prior_close_distance", "prior_gain", "prior_follow"))
        closed = self.hand_lo + float(gcfg.get("prior_close", d0.prior_close)) * (self.hand_hi - self.hand_lo)
        self.closed_action = 2.0 * (closed - self.hand_lo) / np.maximum(self.hand_hi - self.hand_lo, 1e-6) - 1.0
        # the start configuration: grasp centre in the palm frame, the shoulder (joint 2's anchor)
        d = mujoco.MjData(m)
        d.qpos[:] = sc.start_qpos()
        mujoco.mj_forward(m, d)
        palm_pos = d.site_xpos[sc.palm_site].astype(np.float64)
        palm_rot = d.site_xmat[sc.palm_site].reshape(3, 3).astype(np.float64)
        self.grasp_local = palm_rot.T @ (geometric_median(d.site_xpos[sc.kp_sites].astype(np.float64)) - palm_pos)
        self.shoulder = np.array(d.xanchor[sc.arm_joints[1]], np.float64)
        # the catching episode the module that acts after the reaching was trained in (the gate,
        # else the grasping policy): its catch region's x range and radius and the approach vector it
        # gave the reaching policy (CatchConfig.catch_x, catch_radius, approach), and the reaching phase's
        # translation (reach_servo_gain)
        ecfg = _task_config(gate if mode == "gate" else grasp)
        self.approach = str(ecfg.get("approach", d0.approach))
        self.reach_servo_gain = float(ecfg.get("reach_servo_gain", d0.reach_servo_gain))
        if self.approach not in APPROACHES:
            raise WarpcatchError(f"CatchingSystem: the policies' approach must be one of {APPROACHES}, "
                                 f"not {self.approach!r}")
        # ... and whether the gate acts as a residual on the hand-coded switch (GateConfig.gate_prior)
        from warpcatch.tasks.gate import GATE_PRIORS, GateConfig, gate_obs_dim

        gd = GateConfig()
        self.gate_prior = str(ecfg.get("gate_prior", gd.gate_prior)) if mode == "gate" else "none"
        self.gate_prior_time = float(ecfg.get("gate_prior_time", gd.gate_prior_time))
        if self.gate_prior not in GATE_PRIORS:
            raise WarpcatchError(f"CatchingSystem: the gate's gate_prior must be one of {GATE_PRIORS}, "
                                 f"not {self.gate_prior!r}")
        want = (getattr(gate, "extra", None) or {}).get("obs_dim") if mode == "gate" else None
        from warpcatch.tasks.catch import catch_obs_dim

        self.nhand = len(sc.hand_act)
        # whether the policies sense touch (CatchConfig.observe_touch): act() then needs ``touch``
        self.needs_touch = bool(_task_config(grasp).get("observe_touch", False))
        self.sg_dim = catch_obs_dim(self.nhand, self.needs_touch)
        if want is not None and int(want) != gate_obs_dim(self.gate_prior, self.sg_dim):
            raise WarpcatchError(f"CatchingSystem: the gate takes {want} observations, its config (gate_prior "
                                 f"{self.gate_prior!r}) gives {gate_obs_dim(self.gate_prior, self.sg_dim)}")
        region = {}
        if catch_region == "reach":
            region = targets_catch_region(self.shoulder, rcfg, ecfg)
            # the throws fly towards -x: no state past the region's near edge can be a candidate,
            # so the rollout stops there (a shorter rollout late in the flight)
            stop_x = max(stop_x, region["x_range"][0])
        self.selector = TargetSelector(predictor, quality, n, horizon=horizon, stride=stride,
                                       predict_every=predict_every, repredict_distance=repredict_distance,
                                       stop_x=stop_x, **region)
        from warpcatch.system import states_compiled

        if states_compiled.available():  # the stream's states in one compiled loop (the same to float64 rounding)
            self.selector.finite_differences = states_compiled.finite_difference_states
        if self.selector.stream is not None:  # acting: the predictor's weights are frozen
            self.selector.stream.frozen = True
        self._warm_up()
        self.k = k = self.selector.samples_needed
        self.observer = None
        if estimator is not None:
            from warpcatch.configs import from_dict
            from warpcatch.system.observer import ESTIMATOR_KEYS, estimator_from_settings

            bad = sorted(set(estimator) - set(ESTIMATOR_KEYS))
            if bad:
                raise WarpcatchError(f"CatchingSystem: unknown estimator setting(s) {', '.join(bad)}; "
                                     f"settings are {', '.join(ESTIMATOR_KEYS)}")
            ec = from_dict(CatchConfig, dict(estimator), source="CatchingSystem estimator")
            if not any(ec.obs_noise):
                raise WarpcatchError("CatchingSystem: the estimator needs obs_noise, the sensor's noise (m, deg)")
            self.observer = estimator_from_settings(n, **{key: getattr(ec, key) for key in ESTIMATOR_KEYS},
                                                    history=k, seed=seed, device="cpu", add_noise=add_noise)
        self.seen = np.zeros(n, np.int64)  # measurements handed to the estimator
        self.axes_local = object_axes(objects, n)
        self.switch_time = np.broadcast_to(np.asarray(switch_time, np.float64), (n,)).copy()
        # per-world state
        self.hist_pos = np.zeros((n, k, 3))
        self.hist_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, k, 1))
        self.hist_time = np.zeros((n, k))
        self.count = np.zeros(n, np.int64)
        self.dropouts = np.zeros(n, np.int64)  # measurements missing since the reset (observe_object)
        self.arrival_ref = np.zeros(n)  # newest sample's time at each world's last target update
        self.phase = np.zeros(n, np.int8)
        self.w_g = np.zeros(n)
        self.prior_on = np.zeros(n, bool)  # the gate prior's hand-coded switch state s
        self.prev_sr = np.zeros((n, SR_DIM), np.float32)
        self.cmd_vel = np.zeros((n, self.kin.narm))
        self.cmd_acc = np.zeros((n, self.kin.narm))
        # the robot-facing reference (module docstring, "What a robot does with the outputs"): its
        # arm position at the start of the next tick (velocity: cmd_vel), and the finger reference
        self.ref_q = np.zeros((n, self.kin.narm))
        self.ref_on = np.zeros(n, bool)  # False: the next tick starts the reference at the measured joints
        self.finger_ref = np.tile(self.hand_open, (n, 1))
        self.finger_on = np.zeros(n, bool)
        self.timings = {"fk_s": 0.0, "estimator_s": 0.0, "targets_s": 0.0, "policies_s": 0.0, "ik_s": 0.0}

    # ------------------------------------------------------------------------------------
    LOOPS = ("auto", "compiled", "torch")

    def _warm_up(self) -> None:
        """Load the compiled loops from numba's disk cache (about 0.5 s at their first call): at
        construction, not in the first tick of a throw."""
        from warpcatch.system import states_compiled

        self.palm_kinematics.fk_quat(self.posture[None])
        if self.selector.finite_differences is states_compiled.finite_difference_states:
            still = np.tile([1.0, 0.0, 0.0, 0.0], (1, 3, 1))
            states_compiled.finite_difference_states(np.zeros((1, 3, 3)), still)

    def loops(self) -> dict:
        """The tick's per-world loops as now set (the settings :meth:`set_loops` takes back)."""
        stream, scorer = self.selector.stream, self.selector.scorer
        return {"stream": None if stream is None else stream.backend, "fk_compiled": self.palm_kinematics.compiled,
                "scorer": getattr(scorer, "backend", None), "finite_differences": self.selector.finite_differences}

    def set_loops(self, loop) -> dict:
        """Choose the tick's per-world loops and return the previous ones (a dict this takes back).

        ``loop``: ``auto`` (what construction installs: each compiled loop where numba is there,
        the scorer in numpy for a tick's few candidates), ``compiled`` (each compiled loop, an
        error without numba; the scorer in numpy), ``torch`` (the reference the compiled loops are
        tested against: the predictor's torch rollout, the numpy chain walk, the torch scorer and
        numpy's finite differences), or a dict from :meth:`loops`. The outputs agree to float32
        rounding whichever is set (tests/test_controller.py)."""
        from warpcatch.states import finite_difference_states
        from warpcatch.system import fk_compiled, states_compiled

        before = self.loops()
        if isinstance(loop, dict):
            want = loop
        elif loop in self.LOOPS:
            compiled = {"auto": None, "compiled": True, "torch": False}[loop]
            have = states_compiled.available()
            if compiled and not (have and fk_compiled.available()):
                raise WarpcatchError("CatchingSystem: the compiled loops need numba (pip install numba)")
            fd = states_compiled.finite_difference_states if (have if compiled is None else compiled) \
                else finite_difference_states
            want = {"stream": loop, "fk_compiled": fk_compiled.available() if compiled is None else compiled,
                    "scorer": {"auto": "auto", "compiled": "numpy", "torch": "torch"}[loop], "finite_differences": fd}
        else:
            raise WarpcatchError(f"CatchingSystem: loops must be one of {', '.join(self.LOOPS)}, not {loop!r}")
        if self.selector.stream is not None and want["stream"] is not None:
            self.selector.stream.backend = want["stream"]
        self.palm_kinematics.compiled = bool(want["fk_compiled"])
        if want["scorer"] is not None and hasattr(self.selector.scorer, "backend"):
            self.selector.scorer.backend = want["scorer"]
        self.selector.finite_differences = want["finite_differences"]
        self._warm_up()
        return before

    @classmethod
    def from_checkpoints(cls, reach=None, quality=None, predictor=None, grasp=None, gate=None, *,
                         mode: str | None = None, quality_dtype: str = "float32", robot: str | None = None,
                         **kwargs) -> CatchingSystem:
        """From checkpoint paths (None: the shipped ``checkpoints/<module>``, or ``robot``'s:
        :func:`warpcatch.paths.shipped_checkpoint`; the gate is loaded only for ``mode="gate"``,
        the default when a gate path is given)."""
        from warpcatch.errors import fail
        from warpcatch.paths import shipped_checkpoint
        from warpcatch.policies import load_policy
        from warpcatch.system.targets import load_modules

        mode = mode or ("gate" if gate is not None else "switch")
        r, q, p = load_modules(reach, quality, predictor, quality_dtype, robot=robot)
        g = load_policy(grasp or shipped_checkpoint("grasp", robot))
        if g.extra.get("task") != "catch":
            raise fail(g.path, "not a grasping policy (trained on the catching task)")
        gt = None
        if mode == "gate":
            gt = load_policy(gate or shipped_checkpoint("gate", robot))
            if gt.extra.get("task") != "gate":
                raise fail(gt.path, "not a gating policy (trained on the gate task)")
        return cls(r, q, p, g, gt, mode=mode, **kwargs)

    # ------------------------------------------------------------------------------------
    def _mask(self, mask) -> np.ndarray:
        return np.ones(self.n, bool) if mask is None else np.asarray(mask, bool)

    def _per_world(self, x, width=None) -> np.ndarray:
        shape = (self.n,) if width is None else (self.n, width)
        a = np.asarray(x, np.float64)
        if a.shape == shape:  # the usual case: no view to build (nothing writes into what this returns)
            return a
        if a.size != 1:
            raise WarpcatchError(f"CatchingSystem: expected shape {shape}, got {a.shape}")
        return np.broadcast_to(a, shape)

    def reset(self, mask=None, objects=None, switch_time=None) -> None:
        """A new throw in the worlds of ``mask`` (default all): measurements, target, phase and
        the rate limits' memory cleared; optionally new objects or switch times for them."""
        m = self._mask(mask)
        self.count[m] = 0
        self.dropouts[m] = 0
        self.seen[m] = 0
        if self.observer is not None:
            self.observer.reset(m)
        self.selector.reset(m)
        self.phase[m] = 0
        self.w_g[m] = 0.0
        self.prior_on[m] = False
        self.prev_sr[m] = 0.0
        self.cmd_vel[m] = 0.0
        self.cmd_acc[m] = 0.0
        self.ref_on[m] = False
        self.finger_on[m] = False
        if objects is not None:
            self.axes_local[m] = object_axes(objects, self.n)[m]
        if switch_time is not None:
            self.switch_time[m] = np.broadcast_to(np.asarray(switch_time, np.float64), (self.n,))[m]

    def observe_object(self, pos, quat, t, mask=None) -> None:
        """One 100 Hz object pose measurement: pos (n, 3), quat (n, 4) w-first, t (n,) or a
        scalar, seconds; only the worlds in ``mask`` (default all) take it.

        A world whose measurement is missing (NaN or infinite, or a quaternion of norm < 0.5: a
        motion-capture dropout) gets the pose its last two samples carry on to instead
        (:meth:`carry_on`: ballistic position, constant rotation rate), so the predictor's 100 Hz
        history keeps its spacing; before two samples there is nothing to carry on and the
        measurement is skipped. ``dropouts`` counts them per world. A non-finite ``t`` is an error."""
        m = self._mask(mask)
        p = np.array(self._per_world(pos, 3), np.float64)
        qt = np.array(self._per_world(quat, 4), np.float64)
        tt = self._per_world(t)
        if not np.isfinite(tt[m]).all():
            raise WarpcatchError("CatchingSystem.observe_object: non-finite time t (the measurements' clock)")
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(p).all(1) & np.isfinite(qt).all(1) & (np.linalg.norm(qt, axis=1) >= 0.5)
        lost = m & ~ok
        if lost.any():
            self.dropouts[lost] += 1
            can = lost & (self.count >= 2)
            if can.any():
                p[can], qt[can] = self.carry_on(np.flatnonzero(can))
            m = m & (ok | can)
        idx = np.flatnonzero(m)
        slot = self.count[idx] % self.k
        self.hist_pos[idx, slot] = p[idx]
        self.hist_quat[idx, slot] = qt[idx]
        self.hist_time[idx, slot] = tt[idx]
        self.count[idx] += 1

    def carry_on(self, idx) -> tuple[np.ndarray, np.ndarray]:
        """The next 100 Hz pose of worlds ``idx`` from their last two samples: the position on its
        ballistic arc (constant velocity plus gravity over the samples' spacing), the rotation
        turning on at the same rate."""
        from warpcatch.geometry import quat_conj, quat_mul

        last, prev = (self.count[idx] - 1) % self.k, (self.count[idx] - 2) % self.k
        p1, p0 = self.hist_pos[idx, last], self.hist_pos[idx, prev]
        dt = np.maximum(self.hist_time[idx, last] - self.hist_time[idx, prev], 1e-3)[:, None]
        g = np.asarray(C.GRAVITY, np.float64)
        pos = p1 + (p1 - p0) + g * dt * dt
        q1, q0 = self.hist_quat[idx, last], self.hist_quat[idx, prev]
        quat = quat_mul(quat_mul(q1, quat_conj(q0)), q1)
        return pos, quat / np.linalg.norm(quat, axis=1, keepdims=True)

    def _raw_samples(self, k: int) -> dict:
        i = self.count[:, None] - k + np.arange(k)[None, :]
        slot = np.maximum(i, 0) % self.k
        rows = np.arange(self.n)[:, None]
        return {"pos": self.hist_pos[rows, slot], "quat": self.hist_quat[rows, slot],
                "time": self.hist_time[rows, slot], "valid": i >= 0}

    def _estimate(self, centre) -> None:
        """Hand the measurements taken since the last tick to the estimator, with the grasp
        centre now (the hand model's reference)."""
        new = np.minimum(self.count - self.seen, self.k)
        m = int(new.max(initial=0))
        if m:
            raw = self._raw_samples(m)
            self.observer.push_recent(raw["pos"], raw["quat"], raw["time"], new, ref=centre)
        self.seen[:] = self.count

    def samples(self, k: int | None = None) -> dict:
        """The last ``k`` (default ``window + 2``) measurements, oldest first, and ``valid``
        (with an ``estimator``: its estimates, as of the last tick)."""
        k = self.k if k is None else int(k)
        if self.observer is not None:
            return self.observer.samples(k)
        return self._raw_samples(k)

    def object_state(self, hs: dict) -> dict:
        """Newest measured pose and the backward-difference velocity (zero with < 3 samples);
        with an ``estimator``, its newest estimate (``hs`` unread)."""
        from warpcatch.system.targets import DT

        if self.observer is not None:
            return self.observer.latest()

        p = hs["pos"][:, -3:]
        v = (3.0 * p[:, 2] - 4.0 * p[:, 1] + p[:, 0]) / (2.0 * DT)
        v[~hs["valid"][:, -3:].all(axis=1)] = 0.0
        return {"pos": p[:, 2], "quat": hs["quat"][:, -1], "linvel": v}

    # ------------------------------------------------------------------------------------
    def grasp_observation(self, palm_pos, palm_rot, palm_quat, palm_linvel, finger_q, obj: dict,
                          touch_sides=None) -> np.ndarray:
        """S_g (:meth:`CatchTask.grasp_observation`'s layout: 39 for the Allegro) with the phase flag
        1, then ``touch_sides`` (n, 3) when the policies sense touch."""
        rt = np.transpose(palm_rot, (0, 2, 1))
        q_rel = relative_quat(palm_quat, obj["quat"])
        parts = [np.einsum("nij,nj->ni", rt, obj["pos"] - palm_pos), q_rel, quat_to_mat(q_rel).reshape(-1, 9),
                 np.einsum("nij,nj->ni", rt, obj["linvel"]), np.einsum("nij,nj->ni", rt, palm_linvel),
                 2.0 * (np.asarray(finger_q, np.float64) - self.hand_lo) / np.maximum(self.hand_hi - self.hand_lo,
                                                                                      1e-6) - 1.0,
                 np.ones((self.n, 1))]
        if self.needs_touch:
            parts.append(np.asarray(touch_sides, np.float64))
        return np.clip(np.concatenate(parts, axis=1).astype(np.float32), -5.0, 5.0)

    def grasp_action(self, sg) -> np.ndarray:
        """The grasping policy's action on S_g rows, plus its soft-catch prior if trained with one."""
        a = np.asarray(self.grasp(sg), np.float64)
        if self.grasp_prior == "soft_catch":
            from warpcatch.tasks.catch import soft_catch_prior

            sg = np.asarray(sg, np.float64)
            prior = soft_catch_prior(sg[:, 0:3] - self.grasp_local, sg[:, 16:19], *self.prior_params,
                                     self.grasp_speeds[0], self.open_action, self.closed_action)
            a = np.clip(a + prior, -1.0, 1.0)
        return a

    def fingers_from_action(self, a) -> np.ndarray:
        """[-1, 1]^16 -> finger joint targets over each joint's range."""
        return self.hand_lo + 0.5 * (np.asarray(a, np.float64) + 1.0) * (self.hand_hi - self.hand_lo)

    def joint_targets(self, arm_q, jac, twist, hold=None) -> dict:
        """World twists (n, 6) -> the arm's reference over the next tick (module docstring, "What
        a robot does with the outputs"): DLS with the null-space term, the rate limits against the
        previous tick's command, then the reference's segment: from ``arm_q_ref`` / ``arm_qd_ref``
        (where the last segment ended, kept within ``max_lead`` of the measured joints) at constant
        acceleration ``arm_qdd_target`` to ``arm_q_target`` / ``arm_qd_target`` at the tick's end,
        inside the joint ranges (a joint that would leave its range stops at its edge). ``hold``
        worlds stop: the reference is the measured joints at rest, and the limits' memory is cleared."""
        q = np.asarray(arm_q, np.float64)
        hold = np.zeros(self.n, bool) if hold is None else np.asarray(hold, bool)
        fresh = ~self.ref_on | hold  # the reference starts at the measured joints, at rest
        self.cmd_vel[fresh] = 0.0
        self.cmd_acc[fresh] = 0.0
        q0 = np.where(fresh[:, None], q, np.clip(self.ref_q, q - self.max_lead, q + self.max_lead))
        v0 = self.cmd_vel.copy()
        dq = dls_joint_velocity(jac, twist, self.damping, q, self.posture, self.nullspace_gain)
        if self.accel_limits:
            vel, acc = limit_joint_velocity(dq, self.vel_limit, self.cmd_vel, self.cmd_acc, self.acc_limit,
                                            self.jerk_limit, self.dt)
            vel, acc = self._brake_for_range(q0, v0, vel)
        else:  # the velocity steps to the command at the tick's start (no acceleration limit)
            vel, _ = limit_joint_velocity(dq, self.vel_limit)
            acc = np.zeros_like(vel)
            v0 = vel.copy()
        vel[hold] = 0.0
        acc[hold] = 0.0
        v0[hold] = 0.0
        dt = self.dt
        q1 = q0 + v0 * dt + 0.5 * acc * dt * dt
        out = (q1 < self.q_lo) | (q1 > self.q_hi)  # stop at the range's edge
        q1 = np.clip(q1, self.q_lo, self.q_hi)
        vel[out] = 0.0
        acc[out] = ((q1 - q0 - v0 * dt) * 2.0 / (dt * dt))[out]
        self.cmd_vel, self.cmd_acc = vel, acc
        self.ref_q = q1
        self.ref_on = ~hold
        return {"arm_q_target": q1, "arm_qd_target": vel, "arm_qdd_target": acc, "arm_q_ref": q0, "arm_qd_ref": v0}

    def _brake_for_range(self, q0, v0, vel):
        """Per joint: the speed towards an edge of its range at the tick's end no more than what
        stops it there at its acceleration limit (ours; the simulator stops a joint at the edge,
        which a real arm refuses). The uniform limits scale all joints together (the hand keeps its
        direction), so one joint near its edge could not brake in time under them alone."""
        dt, a = self.dt, self.acc_limit
        up = vel > 0
        dist = np.where(up, self.q_hi - q0, q0 - self.q_lo)
        s0 = np.where(up, v0, -v0)  # speeds towards that edge
        # v1 with v1^2 <= 2 a (dist - (s0 + v1) dt / 2): the stop fits in what this tick leaves
        room = np.maximum(dist - 0.5 * s0 * dt, 0.0)
        vmax = 0.5 * (-a * dt + np.sqrt(a * a * dt * dt + 8.0 * a * room))
        s1 = np.minimum(np.abs(vel), np.maximum(vmax, 0.0))
        s1 = np.maximum(s1, s0 - a * dt)  # no harder than the limit (what is left: the edge stops it)
        vel = np.where(np.abs(vel) > s1, np.where(up, s1, -s1), vel)
        return vel, (vel - v0) / dt

    def finger_reference(self, finger_q, goal, hold) -> dict:
        """The fingers' reference over the next tick: from where the last tick's ended (the
        measured fingers after a reset or a hold) towards ``goal`` at most at each joint's speed
        limit (``hand_speed_share`` of the URDF's, as the simulator's finger servo moves them),
        at constant velocity."""
        start = np.where((~self.finger_on | hold)[:, None], np.asarray(finger_q, np.float64), self.finger_ref)
        step = self.finger_vel_limit * self.dt
        end = np.clip(start + np.clip(np.asarray(goal, np.float64) - start, -step, step), self.hand_lo, self.hand_hi)
        self.finger_ref = end
        self.finger_on = ~np.asarray(hold, bool)
        return {"finger_q_target": end, "finger_qd_target": (end - start) / self.dt, "finger_q_ref": start}

    def act(self, arm_q, arm_qd, finger_q, t=None, touch=None) -> dict:
        """One 50 Hz tick (module docstring): arm_q, arm_qd (n, 7), finger_q (n, 16), t (n,)
        or a scalar (s, the measurements' clock; None: the newest measurement's time); ``touch``
        (n, k) bool: per key-point of the spec, whether its link touches the object now
        (fingertip or joint-torque sensing), needed by (only by) policies trained to sense it
        (``CatchConfig.observe_touch``; :attr:`needs_touch`).

        Returns the references a robot follows (module docstring, "What a robot does with the
        outputs"): arm_q_ref, arm_qd_ref (n, 7: the arm reference at this tick's start),
        arm_qdd_target (its constant acceleration over the tick), arm_q_target, arm_qd_target (at
        the tick's end), finger_q_ref, finger_q_target, finger_qd_target (n, 16); and finger_target
        (the fingers' goal, which the reference moves towards at their speed limit), twist (n, 6,
        world frame), phase (n,) int8, w_g (n,), have_target, hold (n,) bool, target_pos,
        target_quat, target_vel, arrival (s from t), v_approach (the v_a S_r was given), palm_pos,
        palm_quat, grasp_centre."""
        from warpcatch.tasks.catch import reach_approach_vector
        from warpcatch.tasks.gate import gate_observation, gate_weight

        n, sel = self.n, self.selector
        q = self._per_world(arm_q, self.kin.narm)
        qd = self._per_world(arm_qd, self.kin.narm)
        fq = self._per_world(finger_q, len(self.hand_lo))
        sides = None
        if self.needs_touch:
            from warpcatch.tasks.catch import touch_sides

            if touch is None:
                raise WarpcatchError("CatchingSystem.act: the grasping policy was trained to sense touch "
                                     "(observe_touch): give touch, (n, k) per key-point contact")
            sides = touch_sides(np.asarray(self._per_world(touch, len(self.scene.kp_side))) > 0.5,
                                self.scene.kp_side)
        for name, x in (("arm_q", q), ("arm_qd", qd), ("finger_q", fq)):
            if not np.isfinite(x).all():  # no command may come from a broken joint reading
                bad = np.flatnonzero(~np.isfinite(x).all(axis=1)).tolist()
                raise WarpcatchError(f"CatchingSystem.act: non-finite {name} in world(s) {bad}: the joint reading "
                                     "is broken; the robot must hold on its own (no reference is given)")
        t0 = time.perf_counter()
        palm_pos, palm_rot, jac, palm_quat = self.palm_kinematics.fk_quat(q)
        centre = palm_pos + np.einsum("nij,j->ni", palm_rot, self.grasp_local)
        palm_linvel = np.einsum("nij,nj->ni", jac[:, :3], qd)
        te = time.perf_counter()
        if self.observer is not None:
            self._estimate(centre)
        t1 = time.perf_counter()
        # the target
        hs = self.samples()
        ready = hs["valid"].all(axis=1)
        live = ready & (self.phase == 0) if self.mode == "switch" else ready
        newest = hs["time"][:, -1]
        if live.any():
            sel.update(hs["pos"], hs["quat"], newest, centre, palm_quat, mask=live)
            self.arrival_ref[live] = newest[live]
        have = sel.have & ready
        now = newest if t is None else self._per_world(t)
        arrival = sel.arrival - (now - self.arrival_ref)
        rot = quat_to_mat(sel.target_quat)
        axis = np.einsum("nij,nj->ni", rot, self.axes_local)
        v_a = reach_approach_vector(sel.target_vel, axis, np.linalg.norm(self.axes_local, axis=1) > 0.5,
                                    self.approach)
        t2 = time.perf_counter()
        # the policies
        sr = np.clip(reach_observation(palm_pos, palm_quat, sel.target_pos, sel.target_quat, v_a, self.reach_rotmat),
                     -3.0, 3.0)
        sr[~have] = 0.0
        if self.mode == "switch":  # the hard switch, sticky
            self.phase[(self.phase == 0) & have & (arrival <= self.switch_time)] = 1
            reaching = have & (self.phase == 0)
        else:
            reaching = have
        a_r6 = np.zeros((n, 6))
        if reaching.any():
            a_r6[reaching] = np.asarray(self.reach(sr[reaching]), np.float64)
            if self.reach_servo_gain > 0:
                a_r6[reaching] = servo_reach_action(a_r6[reaching], sel.target_pos[reaching], centre[reaching],
                                                    palm_rot[reaching], self.reach_servo_gain, self.reach_speeds[0],
                                                    self.reach_frame)
        fingers = np.tile(self.hand_open, (n, 1))
        obj = self.object_state(hs)
        if self.mode == "switch":
            twist = action_to_twist(a_r6, palm_rot, *self.reach_speeds, self.reach_frame).astype(np.float64)
            after = (self.phase == 1) & ready
            if after.any():
                sg = self.grasp_observation(palm_pos, palm_rot, palm_quat, palm_linvel, fq, obj, sides)
                a_g = self.grasp_action(sg[after])
                twist[after] = action_to_twist(a_g[:, :6], palm_rot[after], *self.grasp_speeds, "palm")
                fingers[after] = self.fingers_from_action(a_g[:, 6:])
            self.w_g = self.phase.astype(np.float64)
            hold = ~ready | ((self.phase == 0) & ~have)
        else:
            sg = self.grasp_observation(palm_pos, palm_rot, palm_quat, palm_linvel, fq, obj, sides)
            # S_r of this tick's hand pose against the newest target (the gate task observes S_r
            # after each step for the hand pose then)
            self.prev_sr = np.where(ready[:, None], sr, self.prev_sr)
            # s as of the tick before (the gate task observes it after a step), then this tick's
            gate_obs = gate_observation(self.prev_sr, sg, self.prior_on, self.gate_prior)
            if self.gate_prior == "switch":
                self.prior_on |= have & (arrival <= self.gate_prior_time)
            hold = ~ready
            w = np.zeros(n)
            if ready.any():
                w[ready] = gate_weight(np.asarray(self.gate(gate_obs[ready]), np.float64)[:, 0], self.prior_on[ready],
                                       self.gate_prior)
                a_g = np.zeros((n, 6 + self.nhand))
                a_g[ready] = self.grasp_action(sg[ready])
            else:
                a_g = np.zeros((n, 6 + self.nhand))
            self.w_g = w
            a_r = np.concatenate([a_r6, np.tile(self.open_action, (n, 1))], axis=1)
            a = w[:, None] * a_g + (1.0 - w[:, None]) * a_r
            twist = action_to_twist(a[:, :6], palm_rot, *self.gate_speeds, "palm").astype(np.float64)
            fingers[ready] = self.fingers_from_action(a[ready, 6:])
            self.phase[ready & (w > 0.5)] = 1
        twist[hold] = 0.0
        fingers[hold] = self.hand_open
        t3 = time.perf_counter()
        ref = self.joint_targets(q, jac, twist, hold)
        ref.update(self.finger_reference(fq, fingers, hold))
        t4 = time.perf_counter()
        for key, dt in (("fk_s", te - t0), ("estimator_s", t1 - te), ("targets_s", t2 - t1), ("policies_s", t3 - t2),
                        ("ik_s", t4 - t3)):
            self.timings[key] += dt
        return {**ref, "finger_target": fingers, "twist": twist,
                "phase": self.phase.copy(), "w_g": self.w_g.copy(), "have_target": have, "hold": hold,
                "target_pos": sel.target_pos.copy(), "target_quat": sel.target_quat.copy(),
                "target_vel": sel.target_vel.copy(), "arrival": np.where(have, arrival, np.inf),
                "v_approach": v_a, "palm_pos": palm_pos, "palm_quat": palm_quat, "grasp_centre": centre}


def reference_at(out: dict, tau, dt: float = 1.0 / C.CONTROL_HZ) -> dict:
    """The reference of one ``act`` output ``out`` ``tau`` seconds into its tick (0 <= tau <= dt):
    arm q, qd, qdd (n, 7) on its constant-acceleration segment, finger q, qd (n, 16) on their
    constant-velocity one (module docstring, "What a robot does with the outputs")."""
    tau = float(np.clip(tau, 0.0, dt))
    a = out["arm_qdd_target"]
    q = out["arm_q_ref"] + out["arm_qd_ref"] * tau + 0.5 * a * tau * tau
    if tau >= dt:
        q = out["arm_q_target"]
    lo, hi = np.minimum(out["arm_q_ref"], out["arm_q_target"]), np.maximum(out["arm_q_ref"], out["arm_q_target"])
    stopped = out["arm_qd_target"] == 0.0  # a joint stopped at its range's edge does not overshoot it
    q = np.where(stopped, np.clip(q, lo, hi), q)
    return {"arm_q": q, "arm_qd": out["arm_qd_ref"] + a * tau, "arm_qdd": a,
            "finger_q": out["finger_q_ref"] + out["finger_qd_target"] * tau, "finger_qd": out["finger_qd_target"]}


# -- latency ------------------------------------------------------------------------------------
def standin_policy(obs_dim: int, act_dim: int, net_arch=(256, 256), activation: str = "tanh", seed: int = 0):
    """An untrained PPO policy of the shipped policies' size (SB3 MLP, ``net_arch``) as a
    :class:`~warpcatch.policies.PolicyRunner`: for timing where a checkpoint is missing."""
    import gymnasium as gym
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    from warpcatch.policies import PolicyRunner, activation_class

    torch.manual_seed(seed)
    obs_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32)
    arch = list(net_arch)
    policy = ActorCriticPolicy(obs_space, act_space, lambda _: 0.0, net_arch={"pi": arch, "vf": arch},
                               activation_fn=activation_class(activation)).eval()
    extra = {"act_low": [-1.0] * act_dim, "act_high": [1.0] * act_dim, "standin": True}
    return PolicyRunner(policy, np.zeros(obs_dim), np.ones(obs_dim), True, 10.0, 1e-8, {}, extra, None)


def shipped_system(mode: str = "gate", predictor=None, robot=None, **kwargs) -> tuple[CatchingSystem, list]:
    """One world with the shipped predictor (or the ``predictor`` checkpoint given, window or
    stream mode), quality network and reaching policy, and the shipped grasping / gating
    policies (``robot``'s: :func:`warpcatch.paths.shipped_checkpoint`), or stand-ins of their
    size where they are missing. Returns (system, names of the stand-ins)."""
    from warpcatch.paths import shipped_checkpoint
    from warpcatch.policies import load_policy
    from warpcatch.system.targets import load_modules
    from warpcatch.tasks.catch import catch_obs_dim, hand_joint_count

    r, q, p = load_modules(predictor=predictor, robot=robot)
    standins = []

    def policy(name, obs_dim, act_dim):
        try:
            return load_policy(shipped_checkpoint(name, robot))
        except (WarpcatchError, OSError):
            standins.append(name)
            return standin_policy(obs_dim, act_dim)

    nhand = hand_joint_count(robot)
    g = policy("grasp", catch_obs_dim(nhand), 6 + nhand)
    gt = policy("gate", SR_DIM + catch_obs_dim(nhand), 1) if mode == "gate" else None
    return CatchingSystem(r, q, p, g, gt, n=1, mode=mode, **kwargs), standins


def measure_latency(system: CatchingSystem, ticks: int = 200, warmup: int = 10, throw_ticks: int = 35,
                    outputs: list | None = None) -> dict:
    """Wall time of one 50 Hz tick of one world (two ``observe_object`` calls and one
    ``act``), on one torch thread, over ``ticks`` ticks of synthetic throws (the paper's
    centre throw, a new one every ``throw_ticks``; the arm follows its targets exactly).
    Returns median_ms, p99_ms, mean_ms, max_ms, ticks, target_share (ticks with a target),
    and the per-stage mean ms per tick (fk, estimator, targets, policies, ik; inside targets:
    predictor, quality). BLAS threads are the process's: run with OMP_NUM_THREADS=1 for one thread.
    ``outputs``: a list that gets each timed tick's ``act`` output."""
    import torch

    from warpcatch.geometry import quat_mul, rotvec_to_quat
    from warpcatch.system.targets import DT
    from warpcatch.tasks.reach import ballistic_state

    if system.n != 1:
        raise WarpcatchError("measure_latency: a system of one world")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        throw = C.ThrowConfig().mean()
        angvel = np.array([[0.0, 5.0, 0.0]])
        q0 = np.asarray(system.scene.arm_start, np.float64)[None]
        fq0 = system.hand_open[None]
        out, have = [], 0
        for key in system.timings:
            system.timings[key] = 0.0
        q, qd, fq = q0.copy(), np.zeros_like(q0), fq0.copy()
        for i in range(warmup + ticks):
            j = i % throw_ticks
            if j == 0:
                system.reset()
                q, qd, fq = q0.copy(), np.zeros_like(q0), fq0.copy()
            if i == warmup:
                for tm in (system.timings, system.selector.timings):
                    for key in tm:
                        tm[key] = 0.0
            ts = np.array([2 * j, 2 * j + 1]) * DT
            pos, _ = ballistic_state(throw["pos"], throw["linvel"], ts[None])
            quat = quat_mul(rotvec_to_quat(angvel * ts[:, None]), throw["quat"])
            t0 = time.perf_counter()
            system.observe_object(pos[:, 0], quat[None, 0], ts[:1])
            system.observe_object(pos[:, 1], quat[None, 1], ts[1:])
            res = system.act(q, qd, fq, ts[1:])
            dt = time.perf_counter() - t0
            if i >= warmup:
                out.append(dt)
                have += int(res["have_target"][0])
                if outputs is not None:
                    outputs.append(res)
            qd = (res["arm_q_target"] - q) / system.dt
            q, fq = res["arm_q_target"], res["finger_target"]
    finally:
        torch.set_num_threads(threads)
    ms = np.asarray(out) * 1e3
    stages = {k[:-2] + "_ms": v * 1e3 / ticks for k, v in (system.timings | system.selector.timings).items()}
    return {"median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99)), "mean_ms": float(ms.mean()),
            "max_ms": float(ms.max()), "ticks": int(ticks), "target_share": have / ticks, **stages}


def main(argv=None) -> None:
    import argparse
    import json

    ap = argparse.ArgumentParser(description="latency of one CatchingSystem tick, one world, one CPU thread")
    ap.add_argument("--mode", choices=("gate", "switch"), default="gate")
    ap.add_argument("--ticks", type=int, default=200)
    ap.add_argument("--predict-every", type=int, default=1)
    ap.add_argument("--predictor", default=None,
                    help="predictor checkpoint, window or stream mode (default the system's, the stream "
                    "model checkpoints/predictor_stream; the window model: checkpoints/predictor)")
    ap.add_argument("--loop", choices=("auto", "torch", "compiled"), default="auto",
                    help="the tick's per-world loops: the stream predictor's rollout (warpcatch/nets/"
                         "rollout_compiled.py), the palm's kinematics (warpcatch/system/fk_compiled.py) and the "
                         "quality network (numpy); torch: the predictor's torch loop, the numpy chain walk and the "
                         "torch quality network, as before they were compiled (default auto)")
    ap.add_argument("--estimator", choices=("none", "noise-5", "noise-15"), default="none",
                    help="a Table I noise row's estimator on the measurements, its noise added (default none)")
    a = ap.parse_args(argv)
    est = None
    if a.estimator != "none":
        from warpcatch.evaluation.table1 import SCENARIOS
        from warpcatch.system.observer import ESTIMATOR_KEYS

        est = {k: v for k, v in SCENARIOS[a.estimator][1].items() if k in ESTIMATOR_KEYS}
    system, standins = shipped_system(a.mode, predictor=a.predictor, predict_every=a.predict_every,
                                      **({"estimator": est, "add_noise": True} if est else {}))
    if a.loop != "auto":
        system.set_loops(a.loop)
    res = measure_latency(system, a.ticks)
    res.update({"mode": a.mode, "predict_every": a.predict_every, "standins": standins, "loop": a.loop,
                "estimator": a.estimator,
                "predictor": str(getattr(system.predictor, "checkpoint_path", a.predictor)),
                "predictor_mode": system.selector.mode})
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
