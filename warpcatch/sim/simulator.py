"""Batched catching simulator on MuJoCo Warp (Warp's ``cpu`` device or ``cuda:N``).

All worlds step with one action array; state stays on the device between control steps; a
control step is one captured Warp graph (IK, ``CONTROL_DECIMATION`` physics steps with object
holding and perturbation, then the state kernels). Nothing loops over worlds in Python.

Typical use::

    sim = Simulator(SimConfig(nworld=256, objects=("cylinder0", "ball")))
    sim.reset()                       # every world: a fresh throw, arm at start
    sim.set_twist(twist)              # (nworld, 6) hand linear + angular velocity
    sim.set_fingers(targets)          # (nworld, 16) finger joint targets (optional)
    info = sim.step()                 # one 50 Hz control step
    sim.views["obj_pos"]              # (nworld, 3) numpy view on the cpu device
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import warp as wp
from mujoco_warp import OverflowType as mjw_overflow

from warpcatch import config as C
from warpcatch.assets.scene import Scene, SceneConfig, build_scene
from warpcatch.errors import WarpcatchError
from warpcatch.sim import state_kernels as K


@dataclasses.dataclass(frozen=True)
class PerturbConfig:
    """Velocity perturbation along [1, 0, 1] (paper IV-B), applied once per flight."""

    direction: tuple = (1.0, 0.0, 1.0)
    speed: tuple = (0.5, 1.5)  # m/s, uniform
    time: tuple = (0.1, 0.2)  # s of flight, uniform


@dataclasses.dataclass(frozen=True)
class SimConfig:
    nworld: int = 64
    device: str = "cpu"
    objects: tuple = ("cylinder0",)
    robot: bool = True
    object_contacts: bool = True
    seed: int = 0
    graph: bool = True  # capture the control step as a Warp graph
    throw: C.ThrowConfig = C.ThrowConfig()
    perturb: PerturbConfig | None = None
    decimation: int = C.CONTROL_DECIMATION
    estimator_decimation: int = C.ESTIMATOR_DECIMATION  # physics steps per estimator sample (100 Hz)
    estimator_history: int = 32  # 100 Hz samples kept per world (0.32 s; the predictor reads 10)
    # The robot's own controllers cancel gravity on its joints (as Franka's and Allegro's do).
    # Done exactly and for free: gravity is switched off in the device model and applied to
    # the object alone as a constant force at its centre of mass. (MuJoCo Warp's gravcomp
    # kernel runs nworld x nbody x nv threads even for bodies without gravcomp; it was a fifth
    # of the physics time on the cpu device.)
    gravity_compensation: bool = True
    ik_damping: float = 0.05  # damped least squares lambda
    ik_max_lead: float = 0.25  # rad: how far a joint target may run ahead of the joint ...
    # ... and no further than this share of the joint's torque limit over its position gain,
    # so tracking a commanded twist never saturates an actuator (a torque-limit hit is an
    # early termination in the tasks, paper III-C); 0 disables the torque cap
    ik_lead_torque_share: float = 0.8
    # The commanded arm speed may use this share of each joint's published velocity limit: the
    # servo follows its reference with a small overshoot when an acceleration ends, and the
    # joint must never exceed the limit itself (ours; measured: docs/simulator.md)
    arm_speed_share: float = 0.97
    # ... and the fingers' references move at this share of their limit: a finger's distal joints
    # are dragged along by its proximal ones (up to 8 % over the reference's speed, measured)
    hand_speed_share: float = 0.9
    # null-space posture term of the IK (1/s): redundant joint motion is pulled back towards
    # the arm's start configuration; 0 disables it
    ik_nullspace_gain: float = 0.0
    nconmax: int = 24  # contacts per world (averaged over worlds: naconmax = nworld * nconmax)
    # constraint rows per world: fingers closing on an object with the hand's self-collision
    # overflowed 96 (settled at 78, more while closing); 160 held with no overflow (measured)
    njmax: int = 160
    # n_c (eq. 3): a key-point counts as touching when an object contact on its own link lies
    # within this radius of it (ours, equations.keypoint_contacts). 2.2 cm: just under half the
    # smallest spacing of two key-points on one link (the palm grid's 4.5 cm), so one contact
    # never counts for two key-points, and wide enough to cover a phalanx pad.
    kp_contact_radius: float = 0.022  # m
    joint_limit_margin: float = 0.02  # rad from a limit counts as "at the limit"
    diverge_speed: float = 200.0  # |qvel| beyond this is a diverged world
    on_overflow: str = "raise"  # or "reset": reset the worlds whose contact buffers overflowed
    # Robustness training (ours; issue 29): each reset world's arm servo gains (kp and kv alike)
    # are the spec's times a factor drawn uniformly from [low, high], while the feed-forward
    # keeps the nominal kv / kp (a real arm's gains are not the ones the controller assumes);
    # (1, 1): the spec's gains, the model unbatched
    arm_gain_scale: tuple = (1.0, 1.0)
    scene: SceneConfig = SceneConfig()


def arm_max_lead(mjm, arm_act, cfg: SimConfig, dtype=np.float64) -> np.ndarray:
    """How far a joint servo's reference may lead each arm joint (rad): ``ik_max_lead``, and no
    further than ``ik_lead_torque_share`` of the joint's torque limit over its position gain (0: no
    torque cap), so tracking never saturates an actuator; the torque limit in ``dtype`` (the
    simulator's float32). The simulator's servo and the robot-facing reference of
    :class:`~warpcatch.system.controller.CatchingSystem` share it."""
    lead = np.full(len(arm_act), cfg.ik_max_lead, dtype)
    if len(arm_act) and cfg.ik_lead_torque_share > 0:
        torque = np.abs(mjm.actuator_forcerange[arm_act]).max(axis=1).astype(dtype)
        lead = np.minimum(lead, cfg.ik_lead_torque_share * torque / mjm.actuator_gainprm[arm_act, 0])
    return lead.astype(dtype)


def _i32(x, device):
    return wp.array(np.asarray(x, dtype=np.int32).ravel(), dtype=wp.int32, device=device)


def _f32(x, device):
    return wp.array(np.asarray(x, dtype=np.float32).ravel(), dtype=wp.float32, device=device)


def _buffer_overflow_bits() -> int:
    from mujoco_warp import OverflowType as O

    bits = 0
    for name in ("NEFC", "NJMAX_NNZ", "BROADPHASE", "NARROWPHASE", "CCD", "HFIELD", "NVMAX", "EPA_HORIZON", "TACTILE"):
        bits |= int(getattr(O, name, 0))
    return bits


BUFFER_OVERFLOWS = _buffer_overflow_bits()
SOLVER_LIMITS = int(mjw_overflow.ITERATIONS) | int(mjw_overflow.LS_ITERATIONS)  # counted, not faults
# model fields batched per world when one batch mixes objects (see set_variants)
VARIANT_FIELDS = ("geom_pos", "geom_size", "geom_rbound", "body_mass", "body_ipos", "body_iquat", "body_inertia")
MESH_VARIANT_FIELDS = ("geom_dataid", "geom_aabb")  # and these when the batch mixes in mesh objects
INACTIVE_SIZE = 1e-4  # m: an inactive variant's geoms shrink to this, at the body origin


def drop_object_damping(m, object_dof: int) -> None:
    """Zero the object's free-joint damping in a MuJoCo Warp model (drag runs in object_forces)."""
    damping = m.dof_damping.numpy()
    damping[..., object_dof : object_dof + 6] = 0.0
    m.dof_damping.assign(damping)


class Simulator:
    """``nworld`` catching worlds on one Warp device."""

    def __init__(self, config: SimConfig = SimConfig(), scene: Scene | None = None):
        import mujoco_warp as mjw

        self.cfg = cfg = config
        if cfg.on_overflow not in ("raise", "reset"):
            raise WarpcatchError(f"SimConfig.on_overflow must be 'raise' or 'reset', not {cfg.on_overflow!r}")
        self.scene = scene or build_scene(cfg.objects, robot=cfg.robot, object_contacts=cfg.object_contacts,
                                          config=cfg.scene)
        sc = self.scene
        if sc.config.robot and len(sc.arm_joints) != K.NARM:
            raise WarpcatchError(f"{sc.config.spec}: the robot's arm has {len(sc.arm_joints)} joints; the simulator's "
                                 f"kernels are written for {K.NARM} (warpcatch.sim.state_kernels.NARM; docs/robots.md)")
        self.mjm = sc.mjm
        self.nworld = n = int(cfg.nworld)
        self.device = wp.get_device(cfg.device)
        self.rng = np.random.default_rng(cfg.seed)
        self.control_dt = cfg.decimation * sc.mjm.opt.timestep
        mjm = sc.mjm
        batched = {f: n for f in VARIANT_FIELDS + (MESH_VARIANT_FIELDS if sc.inactive_mesh >= 0 else ())} \
            if sc.nvariant > 1 else {}
        lo, hi = (float(x) for x in cfg.arm_gain_scale)
        if not (0.0 < lo <= hi) or not np.isfinite(hi):
            raise WarpcatchError(f"SimConfig.arm_gain_scale {cfg.arm_gain_scale}: expected 0 < low <= high")
        self.gain_randomized = cfg.robot and (lo, hi) != (1.0, 1.0)
        if self.gain_randomized:
            batched.update(actuator_gainprm=n, actuator_biasprm=n)
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(mjm, batch_sizes=batched)
            # Buffer overflows are faults (a silently wrong trajectory); solver iteration
            # limits are not: they neither print nor count as overflows here.
            self.m.opt.warn_overflow = int(BUFFER_OVERFLOWS)
            self.d = mjw.make_data(mjm, nworld=n, nconmax=cfg.nconmax, njmax=cfg.njmax)
            if cfg.gravity_compensation:
                from mujoco_warp import DisableBit

                self.m.opt.disableflags |= int(DisableBit.GRAVITY)
            # the object's drag runs in the object_forces kernel, per object and principal axis
            drop_object_damping(self.m, sc.object_dof)
        self._mjw = mjw
        dev = self.device
        self.k = len(sc.kp_sites)
        self.nhand = len(sc.hand_qpos)
        robot = cfg.robot

        # layout arrays
        radr = np.concatenate([sc.arm_qpos, sc.hand_qpos]).astype(np.int32) if robot else np.zeros(0, np.int32)
        rdof = np.concatenate([sc.arm_dof, sc.hand_dof]).astype(np.int32) if robot else np.zeros(0, np.int32)
        self._robot_qadr, self._robot_dof = _i32(radr, dev), _i32(rdof, dev)
        ract = np.concatenate([sc.arm_act, sc.hand_act]) if robot else np.zeros(0)
        self._robot_act = _i32(ract, dev)
        self.robot_start = (np.concatenate([sc.arm_start, sc.hand_open]) if robot else np.zeros(0)).astype(np.float32)
        self._arm_jnt = _i32(sc.arm_joints, dev)
        self._arm_qadr = _i32(sc.arm_qpos, dev)
        self._arm_dadr = _i32(sc.arm_dof, dev)
        self._arm_act = _i32(sc.arm_act, dev)
        self._hand_qadr = _i32(sc.hand_qpos, dev)
        self._hand_act = _i32(sc.hand_act, dev)
        self._kp_sites = _i32(sc.kp_sites, dev)
        self._kp_bodies = _i32(sc.kp_bodies, dev)
        # the palm site's body and its rotation there (warp's x, y, z, w): the observe kernel builds
        # the palm frame from the body's xquat (mujoco_warp 4.0's site_xmat, 4.2's site_xquat: neither)
        self._palm_body = max(sc.palm_body, 0)
        sq = mjm.site_quat[sc.palm_site] if sc.palm_site >= 0 else np.array([1.0, 0.0, 0.0, 0.0])
        self._palm_site_quat = wp.quat(float(sq[1]), float(sq[2]), float(sq[3]), float(sq[0]))
        if robot:
            rng_ = mjm.jnt_range[sc.arm_joints]
            self.arm_lo, self.arm_hi = rng_[:, 0].astype(np.float32), rng_[:, 1].astype(np.float32)
            self.arm_vel_limit = sc.arm_vel_limit.astype(np.float32)
            self.arm_acc_limit = sc.arm_acc_limit.astype(np.float32)
            self.arm_jerk_limit = sc.arm_jerk_limit.astype(np.float32)
            self.hand_vel_limit = sc.hand_vel_limit.astype(np.float32)
            kp = mjm.actuator_gainprm[sc.arm_act, 0]
            kv = -mjm.actuator_biasprm[sc.arm_act, 2]
            # feed-forward of the servo: kv / kp on the reference velocity; I / kp on its
            # acceleration, with I the inertia the servo was tuned for (kv = 2 sqrt(kp I))
            self.arm_vel_ff = (kv / kp).astype(np.float32)
            self.arm_acc_ff = (kv * kv / (4.0 * kp * kp)).astype(np.float32)
            self.arm_torque_limit = np.abs(mjm.actuator_forcerange[sc.arm_act]).max(axis=1).astype(np.float32)
            self.arm_gain = np.ones(n)  # each world's arm servo gain factor (arm_gain_scale)
            hr = mjm.actuator_ctrlrange[sc.hand_act]
            self.hand_lo, self.hand_hi = hr[:, 0].astype(np.float32), hr[:, 1].astype(np.float32)
        else:
            self.arm_lo = self.arm_hi = self.arm_vel_limit = self.arm_torque_limit = np.zeros(0, np.float32)
            self.arm_acc_limit = self.arm_jerk_limit = self.arm_vel_ff = self.arm_acc_ff = np.zeros(0, np.float32)
            self.hand_lo = self.hand_hi = self.hand_vel_limit = np.zeros(0, np.float32)
        self._q_lo, self._q_hi = _f32(self.arm_lo, dev), _f32(self.arm_hi, dev)
        self._posture = _f32(sc.arm_start if robot else np.zeros(0), dev)
        self._vel_limit, self._torque_limit = _f32(self.arm_vel_limit, dev), _f32(self.arm_torque_limit, dev)
        self._cmd_vel_limit = _f32(self.arm_vel_limit * np.float32(cfg.arm_speed_share), dev)
        self._acc_limit, self._jerk_limit = _f32(self.arm_acc_limit, dev), _f32(self.arm_jerk_limit, dev)
        self._vel_ff, self._acc_ff = _f32(self.arm_vel_ff, dev), _f32(self.arm_acc_ff, dev)
        self._hand_vel_limit = _f32(self.hand_vel_limit * np.float32(cfg.hand_speed_share), dev)
        lead = arm_max_lead(mjm, sc.arm_act if robot else np.zeros(0, int), cfg, np.float32)
        self.arm_max_lead = lead
        self._max_lead = _f32(lead, dev)
        self._hand_lo, self._hand_hi = _f32(self.hand_lo, dev), _f32(self.hand_hi, dev)

        # variants
        gids = [g for ids in sc.variant_geoms for g in ids]
        gvar = [v for v, ids in enumerate(sc.variant_geoms) for _ in ids]
        vec3s = lambda a: wp.array(np.asarray(a, np.float32).reshape(-1, 3), dtype=wp.vec3, device=dev)  # noqa: E731
        self._var_geoms = _i32(gids, dev)
        self._var_of_geom = _i32(gvar, dev)
        self._var_base = vec3s(mjm.geom_pos[gids])
        self._var_size = vec3s(mjm.geom_size[gids])
        self._var_rbound = _f32(mjm.geom_rbound[gids], dev)
        self._var_dataid = _i32(mjm.geom_dataid[gids], dev)
        self._var_aabb = wp.array(np.asarray(mjm.geom_aabb[gids], np.float32).reshape(-1, 2, 3), dtype=wp.vec3,
                                  device=dev)
        self._var_inertial = wp.array(sc.variant_inertial.astype(np.float32), dtype=wp.float32, device=dev)
        self._var_mass_dev = _f32([o.mass for o in sc.objects], dev)
        # gravity on the object alone (see SimConfig.gravity_compensation), set at each reset
        g = mjm.opt.gravity if cfg.gravity_compensation else np.zeros(3)
        self._object_gravity = wp.vec3(*np.asarray(g, np.float32))

        z = lambda *shape, dtype=wp.float32: wp.zeros(shape, dtype=dtype, device=dev)  # noqa: E731
        # reset staging
        self._mask = z(n, dtype=wp.int32)
        self._r_pos, self._r_lin, self._r_ang = z(n, dtype=wp.vec3), z(n, dtype=wp.vec3), z(n, dtype=wp.vec3)
        self._r_quat = z(n, dtype=wp.vec4)
        self._r_hold = z(n, dtype=wp.int32)
        nrobot = len(self.robot_start)
        self._r_robot_q = wp.array(np.tile(self.robot_start, (n, 1)).reshape(n, nrobot), dtype=wp.float32, device=dev)
        self._r_robot_qd = z(n, nrobot)
        self.variant = z(n, dtype=wp.int32)
        # world state
        self.hold = z(n, dtype=wp.int32)
        self.hold_pos, self.hold_quat = z(n, dtype=wp.vec3), z(n, dtype=wp.vec4)
        self.perturb_time = wp.array(np.full(n, -1.0, np.float32), dtype=wp.float32, device=dev)
        self.perturb_dv = z(n, dtype=wp.vec3)
        self.perturb_done = z(n, dtype=wp.int32)
        self.active = wp.array(np.ones(n, np.int32), dtype=wp.int32, device=dev)
        # actions
        self.twist = z(n, 6)
        self.joint_vel_cmd = z(n, K.NARM)
        self.arm_mode = z(n, dtype=wp.int32)  # 0: twist through the IK, 1: joint velocities
        self.finger_targets = wp.array(
            np.tile(sc.hand_open.astype(np.float32), (n, 1)) if robot else np.zeros((n, 0), np.float32),
            dtype=wp.float32, device=dev,
        )
        self.ik_dq = z(n, K.NARM)
        # the servo: commanded arm velocity/acceleration per control step, the reference it
        # follows at every physics step, the rate-limited finger reference
        self.cmd_vel, self.cmd_acc = z(n, K.NARM), z(n, K.NARM)
        self.servo_vel, self.servo_target = z(n, K.NARM), z(n, K.NARM)
        self.finger_pos = wp.array(self.finger_targets.numpy(), dtype=wp.float32, device=dev)
        self.arm_peak_qd = z(n, K.NARM)
        # the estimator's 100 Hz samples of the object pose, a ring buffer per world written
        # inside the control step's graph (estimator_samples() reads them in order)
        self.estimator_every = int(cfg.estimator_decimation)
        if cfg.decimation % self.estimator_every:
            raise WarpcatchError(f"SimConfig: decimation {cfg.decimation} is not a multiple of "
                                 f"estimator_decimation {self.estimator_every}")
        L = int(cfg.estimator_history)
        self.pose_count = z(n, dtype=wp.int32)
        self.pose_hist_pos, self.pose_hist_quat = z(n, L, dtype=wp.vec3), z(n, L, dtype=wp.vec4)
        self.pose_hist_time = z(n, L)
        self._jac = z(n, 6, K.NARM)
        # outputs
        self.obj_pos, self.obj_linvel, self.obj_angvel = z(n, dtype=wp.vec3), z(n, dtype=wp.vec3), z(n, dtype=wp.vec3)
        self.obj_linacc, self.obj_angacc = z(n, dtype=wp.vec3), z(n, dtype=wp.vec3)
        self.obj_quat = z(n, dtype=wp.vec4)
        self.palm_pos, self.palm_linvel, self.palm_angvel = (z(n, dtype=wp.vec3), z(n, dtype=wp.vec3),
                                                             z(n, dtype=wp.vec3))
        self.palm_quat = z(n, dtype=wp.vec4)
        self.palm_normal, self.palm_major = z(n, dtype=wp.vec3), z(n, dtype=wp.vec3)
        self.kp_pos = z(n, max(self.k, 1), dtype=wp.vec3)
        self.kp_contact = z(n, max(self.k, 1), dtype=wp.int32)
        self.kp_link_contact = z(n, max(self.k, 1), dtype=wp.int32)  # the key-point's link touches it
        self.floor_contact = z(n, dtype=wp.int32)
        self.robot_contact = z(n, dtype=wp.int32)
        self.finger_q = z(n, max(self.nhand, 1))
        self.arm_q = z(n, K.NARM)
        self.manipulability = z(n)
        self.flags = z(n, dtype=wp.int32)
        self._graphs: dict = {}  # captured device work, by what it does (see _run)
        self.views = self._make_views()
        self.stats = {"nonfinite_resets": 0, "overflow_resets": 0, "steps": 0, "solver_limit_worlds": 0}
        self.reset()

    # ------------------------------------------------------------------------------------
    def _make_views(self) -> dict:
        names = [
            "obj_pos", "obj_quat", "obj_linvel", "obj_angvel", "obj_linacc", "obj_angacc",
            "palm_pos", "palm_quat", "palm_linvel", "palm_angvel", "palm_normal", "palm_major",
            "kp_pos", "kp_contact", "kp_link_contact", "floor_contact", "robot_contact", "finger_q", "arm_q",
            "manipulability", "flags", "variant", "hold", "arm_peak_qd",
        ]
        if self.device.is_cpu:
            return {k: getattr(self, k).numpy() for k in names}
        return _LazyViews(self, names)

    # ------------------------------------------------------------------------------------
    def _draw_arm_gains(self, idx) -> None:
        """New arm servo gains for worlds ``idx`` (arm_gain_scale), written to the batched model."""
        mjm, act = self.mjm, self.scene.arm_act
        lo, hi = self.cfg.arm_gain_scale
        self.arm_gain[idx] = self.rng.uniform(lo, hi, size=len(idx))
        gain = np.tile(mjm.actuator_gainprm.astype(np.float32), (self.nworld, 1, 1))
        bias = np.tile(mjm.actuator_biasprm.astype(np.float32), (self.nworld, 1, 1))
        s = self.arm_gain[:, None].astype(np.float32)
        gain[:, act, 0] *= s  # kp
        bias[:, act, 1] *= s  # -kp
        bias[:, act, 2] *= s  # -kv
        self.m.actuator_gainprm.assign(gain)
        self.m.actuator_biasprm.assign(bias)

    def sample_throws(self, count: int) -> dict[str, np.ndarray]:
        return self.cfg.throw.sample(self.rng, count)

    def reset(self, mask=None, *, throws: dict | None = None, hold: np.ndarray | bool = False, variants=None,
              arm_q=None, arm_qd=None, hand_q=None):
        """Reset the worlds where ``mask`` is true (all when None) to fresh throws.

        ``throws`` (pos, quat, linvel, angvel, each (count, ...)) overrides the sampling;
        ``hold`` pins the object at its start pose instead of letting it fly (reaching task);
        ``variants`` picks each reset world's object (index into ``objects``), random otherwise.
        ``arm_q`` / ``arm_qd`` (count, 7) and ``hand_q`` (count, 16) start the robot at those
        joint positions and velocities (default: the start configuration, at rest); the servo
        then holds them. Other worlds are left untouched. The device work is one captured graph.
        """
        n = self.nworld
        mask = np.ones(n, bool) if mask is None else np.asarray(mask, bool).reshape(n)
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return
        th = throws if throws is not None else self.sample_throws(idx.size)
        for key in ("pos", "quat", "linvel", "angvel"):
            if np.asarray(th[key]).shape != (idx.size, 4 if key == "quat" else 3):
                raise WarpcatchError(f"reset: throws[{key!r}] must have shape "
                                     f"({idx.size}, {4 if key == 'quat' else 3})")
        if self.gain_randomized:
            self._draw_arm_gains(idx)
        hold_arr = (np.broadcast_to(np.asarray(hold, bool), (idx.size,)) if np.ndim(hold) == 0
                    else np.asarray(hold, bool).reshape(-1))
        if hold_arr.size == n and idx.size != n:
            hold_arr = hold_arr[idx]
        if variants is None:
            var = self.rng.integers(0, self.scene.nvariant, size=idx.size)
        else:
            var = np.broadcast_to(np.asarray(variants, int), (idx.size,))
            if (var < 0).any() or (var >= self.scene.nvariant).any():
                raise WarpcatchError(f"reset: variant index out of range [0, {self.scene.nvariant})")
        full = lambda a, w: _scatter(idx, a, n, w)  # noqa: E731
        if self.cfg.robot:
            self._stage_robot(idx, arm_q, arm_qd, hand_q)
        elif any(x is not None for x in (arm_q, arm_qd, hand_q)):
            raise WarpcatchError("reset: this simulator has no robot")
        self._r_pos.assign(full(th["pos"], 3))
        self._r_quat.assign(full(th["quat"], 4))
        self._r_lin.assign(full(th["linvel"], 3))
        self._r_ang.assign(full(th["angvel"], 3))
        self._r_hold.assign(full(hold_arr.astype(np.int32), None).astype(np.int32))
        vfull = self.variant.numpy().copy()
        vfull[idx] = var
        self.variant.assign(vfull.astype(np.int32))
        # perturbations
        pt = self.perturb_time.numpy().copy()
        pdv = self.perturb_dv.numpy().copy()
        pdone = self.perturb_done.numpy().copy()
        if self.cfg.perturb is not None:
            pc = self.cfg.perturb
            dirn = np.asarray(pc.direction, float) / np.linalg.norm(pc.direction)
            pt[idx] = self.rng.uniform(*pc.time, size=idx.size)
            pdv[idx] = dirn[None] * self.rng.uniform(*pc.speed, size=(idx.size, 1))
        else:
            pt[idx] = -1.0
        pdone[idx] = 0
        self.perturb_time.assign(pt.astype(np.float32))
        self.perturb_dv.assign(pdv.astype(np.float32))
        self.perturb_done.assign(pdone.astype(np.int32))
        self._mask.assign(mask.astype(np.int32))
        self._apply_reset()

    def _stage_robot(self, idx, arm_q, arm_qd, hand_q) -> None:
        """Per-world robot start values of the worlds ``idx`` (checked: shape, finite, in range)."""
        k = idx.size
        q = np.tile(self.robot_start, (k, 1))
        qd = np.zeros_like(q)
        na = K.NARM
        for name, val, cols, lo, hi in (("arm_q", arm_q, slice(0, na), self.arm_lo, self.arm_hi),
                                        ("arm_qd", arm_qd, slice(0, na), -self.arm_vel_limit, self.arm_vel_limit),
                                        ("hand_q", hand_q, slice(na, None), self.hand_lo, self.hand_hi)):
            if val is None:
                continue
            a = np.asarray(val, np.float64)
            width = na if cols.stop == na else self.nhand
            if a.shape != (k, width):
                raise WarpcatchError(f"reset: {name} must have shape ({k}, {width}), got {a.shape}")
            if not np.isfinite(a).all():
                raise WarpcatchError(f"reset: {name} contains NaN or infinity")
            if ((a < lo - 1e-6) | (a > hi + 1e-6)).any():
                raise WarpcatchError(f"reset: {name} outside the joints' limits")
            (qd if name == "arm_qd" else q)[:, cols] = a
        full_q = self._r_robot_q.numpy()
        full_qd = self._r_robot_qd.numpy()
        full_q[idx], full_qd[idx] = q, qd
        self._r_robot_q.assign(full_q)
        self._r_robot_qd.assign(full_qd)

    def _run(self, key, body) -> None:
        """Run ``body`` on the device: captured once as a Warp graph under ``key`` and replayed
        (``SimConfig.graph``), or launched kernel by kernel."""
        with wp.ScopedDevice(self.device):
            if not self.cfg.graph:
                body()
                return
            graph = self._graphs.get(key)
            if graph is None:
                with wp.ScopedCapture() as cap:
                    body()
                graph = self._graphs[key] = cap.graph
            wp.capture_launch(graph)

    def _apply_reset(self):
        self._run("reset", self._reset_body)

    def _reset_body(self):
        """The device side of a masked reset (captured as one graph): staged values -> state."""
        sc, m, d = self.scene, self.m, self.d
        K.launch_reset_worlds(
            mask_in=self._mask, obj_pos_in=self._r_pos, obj_quat_in=self._r_quat, obj_linvel_in=self._r_lin,
            obj_angvel_in=self._r_ang, hold_in=self._r_hold,
            robot_qpos_adr_in=self._robot_qadr, robot_dof_adr_in=self._robot_dof, robot_act_in=self._robot_act,
            robot_q_in=self._r_robot_q, robot_qd_in=self._r_robot_qd,
            obj_qadr=sc.object_qpos, obj_dadr=sc.object_dof, nv=self.mjm.nv,
            variant_in=self.variant, variant_mass_in=self._var_mass_dev, obj_body=sc.object_body,
            object_gravity=self._object_gravity,
            xfrc_applied_out=d.xfrc_applied, qpos_out=d.qpos, qvel_out=d.qvel, ctrl_out=d.ctrl,
            qacc_warmstart_out=d.qacc_warmstart, time_out=d.time,
            hold_out=self.hold, hold_pos_out=self.hold_pos, hold_quat_out=self.hold_quat,
            servo_target_out=self.servo_target, servo_vel_out=self.servo_vel, cmd_vel_out=self.cmd_vel,
            cmd_acc_out=self.cmd_acc, finger_pos_out=self.finger_pos, finger_targets_out=self.finger_targets,
            twist_out=self.twist, peak_qd_out=self.arm_peak_qd, pose_count_out=self.pose_count,
            pose_hist_pos_out=self.pose_hist_pos, pose_hist_quat_out=self.pose_hist_quat,
            pose_hist_time_out=self.pose_hist_time,
        )
        if sc.nvariant > 1:
            K.launch_set_variants(
                mask_in=self._mask, variant_in=self.variant, geom_ids_in=self._var_geoms,
                geom_variant_in=self._var_of_geom, geom_base_pos_in=self._var_base,
                geom_base_size_in=self._var_size, geom_base_rbound_in=self._var_rbound,
                inactive_size=INACTIVE_SIZE, inertial_in=self._var_inertial, mass_in=self._var_mass_dev,
                body=sc.object_body, geom_base_dataid_in=self._var_dataid, geom_base_aabb_in=self._var_aabb,
                inactive_mesh=sc.inactive_mesh,
                geom_pos_out=m.geom_pos, geom_size_out=m.geom_size, geom_rbound_out=m.geom_rbound,
                geom_dataid_out=m.geom_dataid, geom_aabb_out=m.geom_aabb,
                body_mass_out=m.body_mass, body_ipos_out=m.body_ipos, body_iquat_out=m.body_iquat,
                body_inertia_out=m.body_inertia,
            )
        self._mjw.forward(m, d)
        self._observe()
        self._clear_contacts(masked=True)  # the reset worlds' only: the others keep this step's contacts

    def arm_travel_time(self, q_from, q_to) -> np.ndarray:
        """(n,) s: the slowest arm joint's time from ``q_from`` to ``q_to`` (n, 7), at rest at
        both ends, at the commanded speed limit (``arm_speed_share`` of each joint's published
        limit) and its published acceleration limit (:func:`warpcatch.sim.arm_kinematics.travel_time`)."""
        from warpcatch.sim.arm_kinematics import travel_time

        dist = np.abs(np.asarray(q_to, np.float64) - np.asarray(q_from, np.float64))
        t = travel_time(dist, self.arm_vel_limit * self.cfg.arm_speed_share, self.arm_acc_limit)
        return t.max(axis=-1)

    # ------------------------------------------------------------------------------------
    def set_twist(self, twist) -> None:
        """Commanded hand twist (nworld, 6): linear (m/s) then angular (rad/s), world frame.

        The IK turns it into joint velocities; every world follows twists from now on."""
        _assign(self.twist, twist, (self.nworld, 6), "twist")
        self.arm_mode.zero_()

    def set_joint_velocity(self, qd) -> None:
        """Commanded arm joint velocities (nworld, 7), rad/s, instead of a twist (every world).

        The same limits apply (speed, acceleration, jerk); scripted controllers and the
        catchability analysis drive the arm this way."""
        _assign(self.joint_vel_cmd, qd, (self.nworld, K.NARM), "joint velocities")
        self.arm_mode.fill_(1)

    def set_fingers(self, targets) -> None:
        """Finger joint position targets (nworld, 16), clipped to the joint ranges."""
        _assign(self.finger_targets, targets, (self.nworld, self.nhand), "finger targets")

    # ------------------------------------------------------------------------------------
    def _control_step_body(self):
        sc, m, d, cfg = self.scene, self.m, self.d, self.cfg
        h = float(self.mjm.opt.timestep)
        if cfg.robot:
            K.launch_ik_twist_to_targets(
                twist_in=self.twist, joint_vel_in=self.joint_vel_cmd, mode_in=self.arm_mode, active_in=self.active,
                damping=cfg.ik_damping, dt=self.control_dt, palm_site=sc.palm_site, arm_jnt_in=self._arm_jnt,
                arm_qadr_in=self._arm_qadr, vel_limit_in=self._cmd_vel_limit, acc_limit_in=self._acc_limit,
                jerk_limit_in=self._jerk_limit, posture_in=self._posture,
                nullspace_gain=float(cfg.ik_nullspace_gain),
                site_xpos_in=d.site_xpos, xaxis_in=d.xaxis, xanchor_in=d.xanchor, qpos_in=d.qpos,
                jac_out=self._jac, dq_out=self.ik_dq, cmd_vel_out=self.cmd_vel, cmd_acc_out=self.cmd_acc,
            )
        self._clear_contacts()
        for sub in range(cfg.decimation):
            if cfg.robot:
                K.launch_servo_substep(
                    active_in=self.active, h=h, cmd_vel_in=self.cmd_vel, cmd_acc_in=self.cmd_acc,
                    arm_qadr_in=self._arm_qadr, arm_act_in=self._arm_act, max_lead_in=self._max_lead,
                    q_lo_in=self._q_lo, q_hi_in=self._q_hi, vel_ff_in=self._vel_ff, acc_ff_in=self._acc_ff,
                    finger_targets_in=self.finger_targets, hand_act_in=self._hand_act, hand_lo_in=self._hand_lo,
                    hand_hi_in=self._hand_hi, hand_vel_limit_in=self._hand_vel_limit,
                    arm_dadr_in=self._arm_dadr, qpos_in=d.qpos, qvel_in=d.qvel,
                    servo_vel_out=self.servo_vel, servo_target_out=self.servo_target,
                    finger_pos_out=self.finger_pos, ctrl_out=d.ctrl, peak_qd_out=self.arm_peak_qd,
                )
            K.launch_object_forces(
                variant_in=self.variant, variant_mass_in=self._var_mass_dev, variant_inertial_in=self._var_inertial,
                obj_body=sc.object_body, obj_qadr=sc.object_qpos, obj_dadr=sc.object_dof,
                object_gravity=self._object_gravity, linear_rate=float(sc.config.linear_damping_rate),
                angular_rate=float(sc.config.angular_damping_rate), qpos_in=d.qpos, qvel_in=d.qvel,
                xfrc_applied_out=d.xfrc_applied,
            )
            self._mjw.step(m, d)
            K.launch_hold_and_perturb(
                hold_in=self.hold, hold_pos_in=self.hold_pos, hold_quat_in=self.hold_quat,
                perturb_time_in=self.perturb_time, perturb_dv_in=self.perturb_dv, time_in=d.time,
                obj_qadr=sc.object_qpos, obj_dadr=sc.object_dof,
                perturb_done_out=self.perturb_done, qpos_out=d.qpos, qvel_out=d.qvel,
            )
            self._contacts()
            if (sub + 1) % self.estimator_every == 0:  # an estimator tick (100 Hz): fixed at capture
                K.launch_record_pose_sample(
                    obj_qadr=sc.object_qpos, qpos_in=d.qpos, time_in=d.time, count_out=self.pose_count,
                    hist_pos_out=self.pose_hist_pos, hist_quat_out=self.pose_hist_quat,
                    hist_time_out=self.pose_hist_time,
                )
        # positions after the last integration (mj_step leaves xpos at the pre-step qpos)
        self._mjw.fwd_kinematics(m, d)
        self._observe()

    def _clear_contacts(self, masked: bool = False):
        K.launch_clear_contacts(mask_in=self._mask, use_mask=int(masked), kp_contact_out=self.kp_contact,
                                kp_link_contact_out=self.kp_link_contact, floor_contact_out=self.floor_contact,
                                robot_contact_out=self.robot_contact)

    def _contacts(self):
        sc, d = self.scene, self.d
        K.launch_contact_flags(
            naconmax=d.naconmax,
            nacon_in=d.nacon, contact_geom_in=d.contact.geom, contact_worldid_in=d.contact.worldid,
            contact_pos_in=d.contact.pos, contact_dist_in=d.contact.dist, geom_bodyid_in=self.m.geom_bodyid,
            obj_body=sc.object_body, floor_geom=sc.floor_geom, kp_sites_in=self._kp_sites,
            kp_bodies_in=self._kp_bodies, kp_radius=self.cfg.kp_contact_radius, site_xpos_in=d.site_xpos,
            kp_contact_out=self.kp_contact, kp_link_contact_out=self.kp_link_contact,
            floor_contact_out=self.floor_contact, robot_contact_out=self.robot_contact,
        )

    def _observe(self):
        sc, d = self.scene, self.d
        K.launch_observe(
            # scene layout
            obj_body=sc.object_body, obj_qadr=sc.object_qpos, obj_dadr=sc.object_dof,
            palm_site=max(sc.palm_site, 0), palm_body=self._palm_body, palm_site_quat=self._palm_site_quat,
            kp_sites_in=self._kp_sites, arm_jnt_in=self._arm_jnt,
            arm_qadr_in=self._arm_qadr, arm_dadr_in=self._arm_dadr, arm_act_in=self._arm_act,
            hand_qadr_in=self._hand_qadr, q_lo_in=self._q_lo, q_hi_in=self._q_hi,
            vel_limit_in=self._vel_limit, torque_limit_in=self._torque_limit,
            pos_margin=self.cfg.joint_limit_margin, diverge_speed=self.cfg.diverge_speed,
            palm_normal_local=wp.vec3(*sc.palm_normal), palm_major_local=wp.vec3(*sc.palm_major),
            nq=self.mjm.nq, nv=self.mjm.nv,
            # mujoco_warp Data
            qpos_in=d.qpos, qvel_in=d.qvel, qacc_in=d.qacc, xquat_in=d.xquat, site_xpos_in=d.site_xpos,
            xaxis_in=d.xaxis, xanchor_in=d.xanchor,
            actuator_force_in=d.actuator_force,
            # outputs
            jac_out=self._jac, obj_pos_out=self.obj_pos, obj_quat_out=self.obj_quat,
            obj_linvel_out=self.obj_linvel, obj_angvel_out=self.obj_angvel, obj_linacc_out=self.obj_linacc,
            obj_angacc_out=self.obj_angacc, palm_pos_out=self.palm_pos, palm_quat_out=self.palm_quat,
            palm_linvel_out=self.palm_linvel, palm_angvel_out=self.palm_angvel,
            palm_normal_out=self.palm_normal, palm_major_out=self.palm_major, kp_pos_out=self.kp_pos,
            finger_q_out=self.finger_q, arm_q_out=self.arm_q, manipulability_out=self.manipulability,
            flags_out=self.flags,
        )

    def step(self) -> dict:
        """One control step for every world. Returns counts of detected faults.

        Worlds that went non-finite or diverged are reset to fresh throws (counted in
        ``info['reset_nonfinite']``). A contact-buffer overflow raises (``on_overflow='raise'``)
        naming the worlds, or resets them (``'reset'``).
        """
        self._run("control", self._control_step_body)
        self.stats["steps"] += 1
        return self._check_faults()

    def physics_step(self, nstep: int | None = None) -> None:
        """``nstep`` bare MuJoCo Warp physics steps of every world (default: the
        ``decimation`` of one control step) and nothing else: no IK, object holding,
        perturbation, contact flags, state views or fault checks (``views`` keep their values
        from the last :meth:`step` or :meth:`reset`). Captured as one Warp graph per ``nstep``
        when ``SimConfig.graph``; returns when the device has finished. For measuring the
        physics alone (``warpcatch bench sim``)."""
        n = self.cfg.decimation if nstep is None else int(nstep)
        if n < 1:
            raise WarpcatchError(f"physics_step: nstep must be >= 1, got {nstep}")
        self._run(("physics", n), lambda: self._physics_body(n))
        wp.synchronize_device(self.device)

    def _physics_body(self, n: int) -> None:
        for _ in range(n):
            self._mjw.step(self.m, self.d)

    def _check_faults(self) -> dict:
        raw = self.d.overflow.numpy()
        overflow = raw & BUFFER_OVERFLOWS
        # worlds whose constraint solver stopped at its iteration limit in this control step:
        # tolerated (the solution is approximate, not wrong), counted, not printed
        limited = int(((raw & SOLVER_LIMITS) != 0).sum())
        self.stats["solver_limit_worlds"] += limited
        if raw.any():
            self.d.overflow.zero_()
        flags = self.flags.numpy()
        info = {"reset_nonfinite": 0, "reset_overflow": 0, "solver_limit_worlds": limited}
        bad_over = overflow != 0
        if bad_over.any():
            worlds = np.flatnonzero(bad_over)
            if self.cfg.on_overflow == "raise":
                from mujoco_warp import OverflowType

                kinds = sorted({t.name for w in worlds for t in OverflowType
                                if t.value and overflow[w] & t.value and t.name != "ALL"
                                and t.value & BUFFER_OVERFLOWS})
                raise WarpcatchError(
                    f"contact/constraint buffer overflow ({', '.join(kinds)}) in world(s) {worlds[:8].tolist()}"
                    f"{' ...' if worlds.size > 8 else ''}: raise SimConfig.nconmax (now {self.cfg.nconmax}) "
                    f"or njmax (now {self.cfg.njmax})"
                )
            info["reset_overflow"] = int(worlds.size)
        bad_nan = (flags & (K.FLAG_NONFINITE | K.FLAG_DIVERGED)) != 0
        info["reset_nonfinite"] = int(bad_nan.sum())
        bad = bad_nan | bad_over
        if bad.any():
            self.stats["nonfinite_resets"] += info["reset_nonfinite"]
            self.stats["overflow_resets"] += info["reset_overflow"]
            self.reset(bad, hold=self.hold.numpy()[bad].astype(bool))
            info["reset_worlds"] = np.flatnonzero(bad)
        return info

    # ------------------------------------------------------------------------------------
    def estimator_samples(self, k: int) -> dict[str, np.ndarray]:
        """The last ``k`` 100 Hz object pose samples of every world, oldest first.

        Returns ``pos`` (n, k, 3), ``quat`` (n, k, 4) w-first, ``time`` (n, k) simulated time
        since the world's reset, and ``valid`` (n, k): False where the world has fewer samples
        since its reset (those rows repeat its first sample). The reset pose is sample 0; one
        follows every ``estimator_decimation`` physics steps (two per 50 Hz control step).
        """
        L = self.pose_hist_pos.shape[1]
        k = int(k)
        if not 1 <= k <= L:
            raise WarpcatchError(f"estimator_samples: k must be in [1, {L}] (SimConfig.estimator_history)")
        count = self.pose_count.numpy().astype(np.int64)
        idx = count[:, None] - k + np.arange(k)[None, :]  # sample numbers, oldest first
        valid = idx >= 0
        idx = np.maximum(idx, 0)
        slot = idx % L
        rows = np.arange(self.nworld)[:, None]
        return {"pos": self.pose_hist_pos.numpy()[rows, slot], "quat": self.pose_hist_quat.numpy()[rows, slot],
                "time": self.pose_hist_time.numpy()[rows, slot], "valid": valid}

    def to_mujoco(self, world: int = 0) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """Copy one world into MuJoCo C structures (for rendering, checks, debugging)."""
        mjm = self.mjm
        mjd = mujoco.MjData(mjm)
        mjd.qpos[:] = self.d.qpos.numpy()[world]
        mjd.qvel[:] = self.d.qvel.numpy()[world]
        mjd.ctrl[:] = self.d.ctrl.numpy()[world]
        if self.scene.nvariant > 1:
            mjm = _model_for_variant(self.scene, int(self.variant.numpy()[world]))
        mujoco.mj_forward(mjm, mjd)
        return mjm, mjd


class _LazyViews(dict):
    """On CUDA, views copy to host on access (cpu arrays are zero-copy numpy views)."""

    def __init__(self, sim, names):
        super().__init__()
        self._sim, self._names = sim, set(names)

    def __getitem__(self, k):
        if k not in self._names:
            raise KeyError(k)
        return getattr(self._sim, k).numpy()

    def keys(self):
        return self._names


def _scatter(idx, values, n, width):
    values = np.asarray(values)
    shape = (n,) if width is None else (n, width)
    out = np.zeros(shape, dtype=np.float32 if values.dtype.kind == "f" else values.dtype)
    out[idx] = values
    return out


def _assign(dst: wp.array, src, shape, what: str):
    if isinstance(src, wp.array):
        if tuple(src.shape) != tuple(shape):
            raise WarpcatchError(f"{what}: expected shape {shape}, got {tuple(src.shape)}")
        wp.copy(dst, src)
        return
    a = np.asarray(src, dtype=np.float32)
    if a.shape != tuple(shape):
        raise WarpcatchError(f"{what}: expected shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise WarpcatchError(f"{what}: contains NaN or infinity")
    dst.assign(a)


def _model_for_variant(scene: Scene, v: int) -> mujoco.MjModel:
    """A MuJoCo C model showing variant ``v`` the way set_variants does on the device."""
    import copy

    mjm = copy.copy(scene.mjm)
    for u, ids in enumerate(scene.variant_geoms):
        if u == v:
            continue
        for g in ids:
            mjm.geom_pos[g] = 0.0
            mjm.geom_size[g] = INACTIVE_SIZE
            mjm.geom_rbound[g] = INACTIVE_SIZE
            if scene.mjm.geom_dataid[g] >= 0 and scene.inactive_mesh >= 0:
                mjm.geom_dataid[g] = scene.inactive_mesh
                mjm.geom_aabb[g] = [0, 0, 0, INACTIVE_SIZE, INACTIVE_SIZE, INACTIVE_SIZE]
    iner = scene.variant_inertial[v]
    b = scene.object_body
    mjm.body_ipos[b], mjm.body_iquat[b], mjm.body_inertia[b] = iner[:3], iner[3:7], iner[7:]
    mjm.body_mass[b] = scene.objects[v].mass
    return mjm



def start_state_batch(scene: Scene, nworld: int, seed: int = 0, throw: C.ThrowConfig = C.ThrowConfig()) -> np.ndarray:
    """Full physics states (nworld, nstate) for MuJoCo C: arm at start, fresh throws.

    The same start the Warp simulator's reset produces, for ``mujoco.rollout`` comparisons.
    """
    mjm = scene.mjm
    mjd = mujoco.MjData(mjm)
    th = throw.sample(np.random.default_rng(seed), nworld)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.zeros((nworld, mujoco.mj_stateSize(mjm, spec)))
    base = scene.start_qpos()
    for i in range(nworld):  # host-side setup for the C reference only
        mujoco.mj_resetData(mjm, mjd)
        mjd.qpos[:] = base
        a, dof = scene.object_qpos, scene.object_dof
        mjd.qpos[a : a + 3] = th["pos"][i]
        mjd.qpos[a + 3 : a + 7] = th["quat"][i]
        q = th["quat"][i]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, q)
        mjd.qvel[dof : dof + 3] = th["linvel"][i]
        mjd.qvel[dof + 3 : dof + 6] = rot.reshape(3, 3).T @ th["angvel"][i]
        if len(scene.arm_act):
            mjd.ctrl[scene.arm_act] = scene.arm_start
            mjd.ctrl[scene.hand_act] = scene.hand_open
        mujoco.mj_getState(mjm, mjd, out[i], spec)
    return out
