"""Reaching task (paper III-C): move the open hand to the pre-catch pose of a fixed object.

Task: every world holds one object pinned (``hold=True``) at a target pose, one of the four
training objects; robot-object contacts are off (``SimConfig(object_contacts=False)``, as in
the paper). The policy commands the hand's linear and angular velocity; the simulator's
batched damped-least-squares IK turns it into arm joint targets (with a null-space posture
term, ``ik_nullspace_gain``, so the redundant joint, which the policy cannot observe, stays
near its start configuration); the fingers stay open.

Randomisation (:func:`sample_targets`, :class:`WorkspaceSampler`): a throw is drawn from the
paper's ranges (``ThrowConfig.sample``), its flight with the simulator's linear damping is
integrated in closed form, and a point of it in front of the robot (``x in target_x``) is
picked at random among those at least ``target_min_z`` high and at most ``reach_radius`` from
the shoulder (joint 2's anchor); throws with no such point are redrawn. With
``workspace_check`` (default) a point is kept only when the arm can take the ideal pre-catch
pose there (key-point median on the target, palm normal -v_a, palm axis along the object's
axis; damped least squares from the start pose with margins to joint limits and singularities)
and its slowest joint gets there within ``workspace_travel_time`` at the speed its servo
sustains: our reading of the paper's "random pose within the workspace of the robot". The
target orientation is the throw's; the flight velocity at the point gives the approach vector
v_a (:func:`warpcatch.equations.approach_vector`, computed by the Warp kernel). Why these
ranges and checks, with what they accept: ``docs/reach.md``.

Observation S_r (all in the palm frame): target position relative to the palm (3, m),
target quaternion relative to the palm (4, w >= 0), approach vector v_a (3): 10 floats; with
``observe_rotation_matrix`` (default, ours) the same relative rotation follows as its 3 x 3
matrix, row-major (9 more, 19 in all), which is continuous where the quaternion's sign flips.
Action (6 floats in [-1, 1]): hand linear velocity (x 1.7 m/s) then angular velocity
(x 2.5 rad/s), Franka's published Cartesian limits; each 3-vector's norm is clipped to its
limit. ``action_frame="palm"`` (default) reads the action in the palm frame, the frame of the
observation (so the policy does not have to learn the hand's rotation); it is rotated to the
world frame for ``Simulator.set_twist``.

Reward: eq. 2 (``launch_reach_reward``), against the target position, each term scaled by
``reward_weights``, less ``termination_penalty`` on a step that terminates; the defaults
(1, 1, 1) and 0 are eq. 2 exactly. ``warpcatch train reach`` trains with other values
(:mod:`warpcatch.learn.reach`; why: ``docs/reach.md``).
Termination: manipulability below ``manipulability_min`` (near a singularity), an arm joint
at its position limit or a joint torque at its limit (simulator flags), or a world the
simulator had to reset (non-finite). Time limit ``episode_time`` (1.5 s = 75 control steps)
-> truncation.

Success (ours: the paper gives no criterion for reaching), checked at every step within
``success_time`` = 1.0 s: mean key-point distance < ``success_distance`` (3 cm),
-u_n.v_a > 0.9 and, with a major axis, |u_x.v_x| > 0.9. The 16 key-points of this hand spread
over palm and fingers: the smallest possible mean distance of the open hand's key-points to
any single point is :attr:`ReachTask.keypoint_floor` (~8.6 cm, computed at construction by
Weiszfeld's algorithm), so the literal 3 cm criterion can never hold. The task reports both:
``success`` uses "mean key-point distance within ``success_distance`` of that floor"
(``success_relative_to_floor=True``), ``info["success_literal"]`` the literal criterion.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from warpcatch import config as C
from warpcatch.assets.objects import load_catalog
from warpcatch.assets.robots import DEFAULT_ROBOT, robot_scene_config
from warpcatch.configs import Config, spec
from warpcatch.errors import WarpcatchError
from warpcatch.geometry import quat_to_mat, relative_quat
from warpcatch.sim import kernels as RK
from warpcatch.sim import state_kernels as SK
from warpcatch.sim.simulator import SimConfig, Simulator
from warpcatch.tasks.base import BatchedTask, Transition
from warpcatch.tasks.common import RewardBuffers

TRAINING_OBJECTS = ("cylinder0", "cylinder1", "cylinder2", "ball")
FRANKA_MAX_LINEAR_SPEED = 1.7  # m/s, Franka Emika's published Cartesian limit
FRANKA_MAX_ANGULAR_SPEED = 2.5  # rad/s


@dataclasses.dataclass(frozen=True)
class ReachConfig(Config):
    """The reaching task's settings; the defaults are eq. 2 exactly, ranges and thresholds ours.

    ``warpcatch train reach`` trains with the overrides of its recipe
    (:mod:`warpcatch.learn.recipes`).
    """

    # the arm and hand (warpcatch.assets.robots: a shipped robot's name, a folder or a spec .toml)
    robot: str = spec(DEFAULT_ROBOT, help="robot: name, folder or spec .toml (docs/robots.md)")
    objects: tuple = spec(TRAINING_OBJECTS, help="catalog objects, mixed over the worlds")
    episode_time: float = spec(1.5, lo=0.0, lo_open=True, hi=60.0, help="s; time limit -> truncation")
    max_linear_speed: float = spec(FRANKA_MAX_LINEAR_SPEED, lo=0.0, lo_open=True, hi=10.0)
    max_angular_speed: float = spec(FRANKA_MAX_ANGULAR_SPEED, lo=0.0, lo_open=True, hi=20.0)
    action_frame: str = spec("palm", choices=("palm", "world"))
    # S_r's relative target rotation also as its rotation matrix (9 more floats, row-major):
    # the same information, continuous where the quaternion's canonical sign flips (w = 0)
    observe_rotation_matrix: bool = True
    # target sampling on throw trajectories (see module docstring)
    # m: where along x the target may lie, in front of the robot. Widening it to -0.3 m (where the
    # new start pose catches half of its catchable points) was tried: training fell to 0.585
    # (docs/reach.md), so the range stays the one the shipped policy was trained on.
    target_x: tuple = spec((0.25, 0.70), lo=-5.0, hi=5.0, length=2, help="m, in front of the robot")
    target_min_z: float = 0.25  # m
    reach_radius: float = spec(0.85, lo=0.0, lo_open=True, hi=5.0, help="m from the shoulder")
    target_tries: int = spec(16, lo=1, hi=10_000, help="candidate points per throw")
    throw: C.ThrowConfig = C.ThrowConfig()
    # workspace check (see WorkspaceSampler): keep only targets whose pre-catch hand pose the
    # arm reaches by damped least squares from its start configuration, with these margins
    workspace_check: bool = True
    workspace_position_tol: float = spec(0.01, lo=0.0, lo_open=True, help="m, key-point median to the target")
    # -u_n.v_a and |u_x.v_x| at least (success needs 0.9)
    workspace_orientation: float = spec(0.95, lo=-1.0, hi=1.0)
    workspace_manipulability: float = spec(0.01, lo=0.0)  # at least twice the termination threshold
    # rad; solutions stay this far inside the joint ranges (0.3 helped the scripted reference on the
    # widened target range, 0.94 -> 0.977; with the front range 0.1 is what the policy was trained on)
    workspace_limit_margin: float = spec(0.1, lo=0.0, hi=1.0)
    workspace_iters: int = spec(60, lo=1, hi=10_000)
    # ... and that the arm gets there in time: the slowest joint's travel from the start pose
    # within its speed and acceleration limits (Simulator.arm_travel_time) at most this many seconds,
    # leaving the rest of success_time to accelerate and settle (inf: no time check)
    workspace_travel_time: float = spec(0.7, lo=0.0, lo_open=True, allow_inf=True, help="s (inf: no time check)")
    # termination
    # Manipulability sqrt(det(J J^T)) of the arm's 6x7 palm Jacobian: 0.109 at the start (0.093 at the old one)
    # pose; over 20 000 uniformly random joint configurations its 5th / 10th / 25th
    # percentiles are 0.0024 / 0.0049 / 0.014. Below 0.005 (about 5 % of the start value,
    # where DLS with lambda = 0.05 is damping several directions) counts as near-singular.
    manipulability_min: float = spec(0.005, lo=0.0)
    terminate_flags: int = spec(SK.FLAG_POS_LIMIT | SK.FLAG_TORQUE_LIMIT, lo=0)
    # reward: eq. 2's term weights (the paper's plain sum) and a penalty subtracted from the
    # reward of a step that terminates (0: eq. 2 exactly; see warpcatch.learn.reach for the
    # training values and why)
    reward_weights: tuple = spec((1.0, 1.0, 1.0), lo=0.0, hi=1e6, length=3,
                                 help="weights of eq. 2's distance, orientation and alignment terms")
    termination_penalty: float = spec(0.0, lo=0.0, hi=1e6, help="subtracted on a terminating step")
    # success (our thresholds: the paper gives none; docs/architecture.md)
    success_time: float = spec(1.0, lo=0.0, lo_open=True, hi=60.0, help="s")
    success_distance: float = spec(0.03, lo=0.0, lo_open=True, help="m")
    success_orientation: float = spec(0.9, lo=-1.0, hi=1.0)  # -u_n . v_a >
    success_alignment: float = spec(0.9, lo=-1.0, hi=1.0)  # |u_x . v_x| >, objects with a major axis
    success_relative_to_floor: bool = True
    # simulator: the IK's null-space posture term (1/s, SimConfig.ik_nullspace_gain); 0 = the
    # paper's plain IK. The training recipe turns it on (learn/recipes.py says why).
    ik_nullspace_gain: float = spec(0.0, lo=0.0, hi=100.0)
    graph: bool = True
    nconmax: int = spec(24, lo=1, hi=10_000)
    njmax: int = spec(96, lo=1, hi=100_000)

    def check(self):
        if not any(self.reward_weights):
            return "reward_weights", "at least one weight must be > 0"
        if self.target_x[0] > self.target_x[1]:
            return "target_x", "expected (low, high)"
        if not self.objects:
            return "objects", "at least one object"
        return None


def geometric_median(points: np.ndarray, iters: int = 500, tol: float = 1e-10) -> np.ndarray:
    """The point c minimising sum_i |p_i - c| (Weiszfeld's algorithm), points (k, 3)."""
    p = np.asarray(points, np.float64)
    c = p.mean(axis=0)
    for _ in range(iters):
        d = np.maximum(np.linalg.norm(p - c, axis=1), 1e-12)
        w = 1.0 / d
        c_new = (p * w[:, None]).sum(0) / w.sum()
        if np.linalg.norm(c_new - c) < tol:
            return c_new
        c = c_new
    return c


def keypoint_distance_floor(keypoints: np.ndarray) -> float:
    """min over c of mean_i |kp_i - c|: the best mean key-point distance to one point."""
    c = geometric_median(keypoints)
    return float(np.linalg.norm(np.asarray(keypoints, np.float64) - c, axis=1).mean())


def ballistic_state(p0, v0, t, gravity=C.GRAVITY, rate=C.LINEAR_DAMPING_RATE):
    """Closed-form flight with linear damping dv/dt = g - rate * v: position, velocity at t.

    p0, v0 (n, 3); t (n,) or (n, m) -> arrays (n, [m,] 3).
    """
    g = np.asarray(gravity, np.float64)
    t = np.asarray(t, np.float64)
    tt = t[..., None]
    p0 = np.asarray(p0, np.float64).reshape((-1,) + (1,) * (t.ndim - 1) + (3,))
    v0 = np.asarray(v0, np.float64).reshape(p0.shape)
    vinf = g / rate
    e = np.exp(-rate * tt)
    pos = p0 + vinf * tt + (v0 - vinf) * (1.0 - e) / rate
    vel = vinf + (v0 - vinf) * e
    return pos, vel


def sample_targets(rng: np.random.Generator, n: int, cfg: ReachConfig, shoulder) -> dict:
    """``n`` reachable target poses on throw trajectories (see the module docstring).

    Returns pos (n, 3), quat (n, 4) w-first, linvel (n, 3) the flight velocity there, and
    t (n,) the flight time to the target. Loops only over rejection rounds, not worlds.
    """
    rate = C.LINEAR_DAMPING_RATE
    shoulder = np.asarray(shoulder, np.float64)
    out = {k: [] for k in ("pos", "quat", "linvel", "t")}
    have = 0
    for _ in range(1000):
        if have >= n:
            break
        m = max(2 * (n - have), 8)
        th = cfg.throw.sample(rng, m)
        p0, v0 = th["pos"], th["linvel"]
        x = rng.uniform(cfg.target_x[0], cfg.target_x[1], size=(m, cfg.target_tries))
        # x(t) = x0 + v0x (1 - e^{-rate t}) / rate  (no gravity along x)
        s = 1.0 - rate * (x - p0[:, :1]) / v0[:, :1]
        ok = (s > 0.0) & (v0[:, :1] < 0.0)
        t = np.where(ok, -np.log(np.where(ok, s, 1.0)) / rate, 0.0)
        pos, vel = ballistic_state(p0, v0, t)
        r = np.linalg.norm(pos - shoulder, axis=-1)
        ok &= (pos[..., 2] >= cfg.target_min_z) & (r <= cfg.reach_radius) & (t > 0.0)
        good = ok.any(axis=1)
        pick = np.argmax(ok, axis=1)  # first valid candidate (candidates are random)
        rows = np.flatnonzero(good)[: n - have]
        if rows.size == 0:
            continue
        out["pos"].append(pos[rows, pick[rows]])
        out["linvel"].append(vel[rows, pick[rows]])
        out["t"].append(t[rows, pick[rows]])
        out["quat"].append(th["quat"][rows])
        have += rows.size
    if have < n:
        raise WarpcatchError("reach: could not sample reachable targets; check target_x, reach_radius, target_min_z")
    return {k: np.concatenate(v)[:n] for k, v in out.items()}


def reach_observation(palm_pos, palm_quat, target_pos, target_quat, v_approach, rotation_matrix: bool = True):
    """S_r (see the module docstring) for n worlds: the target relative to the palm, in the palm
    frame; ``v_approach`` (n, 3) in the world frame. (n, 10 or 19) float32, unclipped."""
    rt = np.transpose(quat_to_mat(palm_quat), (0, 2, 1))  # world -> palm
    p_rel = np.einsum("nij,nj->ni", rt, np.asarray(target_pos, np.float64) - palm_pos)
    q_rel = relative_quat(palm_quat, target_quat)
    va = np.einsum("nij,nj->ni", rt, v_approach)
    parts = [p_rel, q_rel, va]
    if rotation_matrix:
        parts.append(quat_to_mat(q_rel).reshape(-1, 9))
    return np.concatenate(parts, axis=1).astype(np.float32)


def action_to_twist(action, palm_rot, max_linear_speed: float, max_angular_speed: float,
                    frame: str = "palm") -> np.ndarray:
    """[-1, 1]^6 hand velocity actions -> (n, 6) world-frame twists: linear x ``max_linear_speed``
    then angular x ``max_angular_speed``, each 3-vector's norm clipped to its limit; read in the
    palm frame (``palm_rot`` (n, 3, 3)) or the world frame."""
    a = np.asarray(action, np.float64)
    lin = a[:, :3] * max_linear_speed
    ang = a[:, 3:6] * max_angular_speed
    for vec, lim in ((lin, max_linear_speed), (ang, max_angular_speed)):
        nrm = np.linalg.norm(vec, axis=1, keepdims=True)
        vec *= np.minimum(1.0, lim / np.maximum(nrm, 1e-12))
    if frame == "palm":
        lin = np.einsum("nij,nj->ni", palm_rot, lin)
        ang = np.einsum("nij,nj->ni", palm_rot, ang)
    return np.concatenate([lin, ang], axis=1).astype(np.float32)


def servo_reach_action(action, target_pos, tool_pos, palm_rot, gain: float, max_linear_speed: float,
                       frame: str = "palm") -> np.ndarray:
    """The reaching action (n, 6, [-1, 1]) with its linear part replaced by a proportional servo
    (ours, not the paper's; ``CatchConfig.reach_servo_gain``, docs/catch.md recipe step 11): the
    hand's linear velocity ``gain`` (1/s) times the offset from ``tool_pos`` (the grasp centre)
    to ``target_pos``, its norm capped at ``max_linear_speed``, expressed in the action's frame
    (``palm``: through ``palm_rot`` (n, 3, 3); else the world frame) and normalised as
    :func:`action_to_twist` reads it. The angular part stays the policy's."""
    a = np.array(action, np.float64, copy=True)
    v = float(gain) * (np.asarray(target_pos, np.float64) - np.asarray(tool_pos, np.float64))
    nrm = np.linalg.norm(v, axis=1, keepdims=True)
    v *= np.minimum(1.0, max_linear_speed / np.maximum(nrm, 1e-12))
    if frame == "palm":
        v = np.einsum("nji,nj->ni", palm_rot, v)  # world -> palm
    a[:, :3] = v / max_linear_speed
    return a


class WorkspaceSampler:
    """Target poses inside the arm's workspace: the paper's "object fixed at a random pose
    within the workspace of the robot" (III-C, IV-A), made precise.

    Candidates come from :func:`sample_targets` (points of the paper's throws within
    ``reach_radius`` of the shoulder). For each, the ideal pre-catch hand pose is solved by
    :class:`~warpcatch.sim.arm_kinematics.ArmKinematics` (damped least squares from the start
    configuration, joints ``workspace_limit_margin`` inside their ranges): the open hand's
    key-point median on the target, the palm normal along -v_a and, for objects with a major
    axis, the palm's major axis along it. A candidate is kept when that pose is met within
    ``workspace_position_tol`` and ``workspace_orientation`` at a manipulability of at least
    ``workspace_manipulability``, and the slowest joint's travel there from the start pose
    (``travel_time(q_start, q)``: the simulator's, within the joints' speed and acceleration
    limits) takes at most ``workspace_travel_time``.
    Accepted targets are pooled per object and drawn in order,
    refilled ``chunk`` candidates at a time, so a reset costs no IK solve of its own.
    """

    def __init__(self, cfg: ReachConfig, kinematics, q_start, tool, shoulder, axes_local, has_axis, travel_time,
                 chunk: int = 512):
        self.cfg, self.kin, self.chunk = cfg, kinematics, int(chunk)
        self.travel_time = travel_time
        self.q_start = np.asarray(q_start, np.float64)
        self.tool = np.asarray(tool, np.float64)
        self.shoulder = np.asarray(shoulder, np.float64)
        self.axes_local = np.asarray(axes_local, np.float64)
        self.has_axis = np.asarray(has_axis, bool)
        self.clear()

    def clear(self) -> None:
        self.pool = [None] * len(self.axes_local)

    def candidates(self, rng: np.random.Generator, n: int, variant: int) -> dict:
        """``n`` candidates for object ``variant`` with their approach vectors and IK check."""
        from warpcatch.equations import approach_vector

        tg = sample_targets(rng, n, self.cfg, self.shoulder)
        axis = np.einsum("nij,j->ni", quat_to_mat(tg["quat"]), self.axes_local[variant])
        has = np.full(n, self.has_axis[variant])
        va = approach_vector(tg["linvel"], axis, has.astype(np.int32), gravity=C.GRAVITY)
        cfg = self.cfg
        sol = self.kin.solve(self.q_start, self.tool, tg["pos"], -va, np.where(has[:, None], axis, 0.0),
                             iters=cfg.workspace_iters, limit_margin=cfg.workspace_limit_margin)
        tg["travel_time"] = self.travel_time(self.q_start, sol.q)
        tg["ok"] = ((sol.position_error < cfg.workspace_position_tol) & (sol.normal_dot > cfg.workspace_orientation)
                    & (sol.axis_dot > cfg.workspace_orientation) & (sol.manipulability > cfg.workspace_manipulability)
                    & (tg["travel_time"] <= cfg.workspace_travel_time))
        return tg

    def sample(self, rng: np.random.Generator, variants: np.ndarray) -> dict:
        variants = np.asarray(variants)
        out = {k: np.zeros((variants.size,) + s)
               for k, s in (("pos", (3,)), ("quat", (4,)), ("linvel", (3,)), ("t", ()))}
        for v in np.unique(variants):
            rows = np.flatnonzero(variants == v)
            need = rows.size
            for _ in range(200):
                pool = self.pool[v]
                if pool is not None and len(pool["t"]) >= need:
                    break
                tg = self.candidates(rng, self.chunk, int(v))
                new = {k: tg[k][tg["ok"]] for k in out}
                self.pool[v] = new if pool is None else {k: np.concatenate([pool[k], new[k]]) for k in out}
            else:
                raise WarpcatchError("reach: too few targets pass the workspace check; loosen the workspace_* options")
            pool = self.pool[v]
            for k in out:
                out[k][rows] = pool[k][:need]
            self.pool[v] = {k: pool[k][need:] for k in out}
        return out


class ReachTask(BatchedTask):
    """Batched reaching task over one simulator (see the module docstring)."""

    name = "reach"
    obs_dim = 10
    act_dim = 6
    # eq. 2's three terms as weighted by reward_weights, and the termination penalty
    reward_term_names = ("distance", "orientation", "alignment", "termination_penalty")

    def __init__(self, num_envs: int = 64, device: str = "cpu", seed: int = 0, config: ReachConfig = ReachConfig()):
        self.cfg = cfg = config
        if cfg.action_frame not in ("palm", "world"):
            raise WarpcatchError(f"reach: action_frame must be 'palm' or 'world', not {cfg.action_frame!r}")
        self.obs_dim = 19 if cfg.observe_rotation_matrix else 10
        super().__init__(num_envs, seed)
        n = self.num_envs
        self.sim = sim = Simulator(SimConfig(
            nworld=n, device=device, objects=tuple(cfg.objects), object_contacts=False, seed=seed,
            graph=cfg.graph, nconmax=cfg.nconmax, njmax=cfg.njmax, on_overflow="reset",
            ik_nullspace_gain=cfg.ik_nullspace_gain, scene=robot_scene_config(cfg.robot)))
        self.device = sim.device
        self.max_episode_steps = max(1, int(round(cfg.episode_time / sim.control_dt)))
        self.success_steps = int(round(cfg.success_time / sim.control_dt))
        self.object_axes_local = load_catalog().unit_axes(cfg.objects)  # (nvariant, 3)
        self.object_has_axis = np.linalg.norm(self.object_axes_local, axis=1) > 0.5
        mjm, mjd = sim.to_mujoco(0)
        self.shoulder = np.array(mjd.xanchor[sim.scene.arm_joints[1]], np.float64)
        kp0 = sim.views["kp_pos"][0].astype(np.float64)
        self.keypoint_floor = keypoint_distance_floor(kp0)
        # the key-point median in the palm frame (the fingers stay open: a fixed point of the hand)
        palm_rot0 = quat_to_mat(sim.views["palm_quat"][:1])[0]
        self.keypoint_median_local = palm_rot0.T @ (geometric_median(kp0) - sim.views["palm_pos"][0])
        self.sampler = None
        if cfg.workspace_check:
            from warpcatch.sim.arm_kinematics import ArmKinematics

            self.sampler = WorkspaceSampler(cfg, ArmKinematics(sim.scene), sim.scene.arm_start,
                                            self.keypoint_median_local,
                                            self.shoulder, self.object_axes_local, self.object_has_axis,
                                            sim.arm_travel_time)
        self.success_threshold = cfg.success_distance + (self.keypoint_floor if cfg.success_relative_to_floor else 0.0)
        # per-world task state (host copies and device arrays for the kernels)
        self.target_pos = np.zeros((n, 3))
        self.target_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self.target_vel = np.zeros((n, 3))
        self.target_axis = np.zeros((n, 3))
        self.target_has_axis = np.zeros(n, bool)
        self.variant = np.zeros(n, np.int64)
        d = self.device
        self._wp_target = wp.zeros(n, dtype=wp.vec3, device=d)
        self._wp_vel = wp.zeros(n, dtype=wp.vec3, device=d)
        self._wp_axis = wp.zeros(n, dtype=wp.vec3, device=d)
        self._wp_has_axis = wp.zeros(n, dtype=wp.int32, device=d)
        self.v_approach = wp.zeros(n, dtype=wp.vec3, device=d)
        self.buf = RewardBuffers(n, d)
        self._succ_literal = np.zeros(n, bool)
        self._min_dist = np.full(n, np.inf)
        self.obs_low = np.array([-3.0] * 3 + [-1.0] * (self.obs_dim - 3), np.float32)
        self.obs_high = -self.obs_low
        self.reset()

    def seed(self, seed: int) -> None:
        super().seed(seed)
        if getattr(self, "sampler", None) is not None:
            self.sampler.clear()  # the same seed gives the same targets

    # ------------------------------------------------------------------------------------
    def _reset_worlds(self, mask: np.ndarray) -> None:
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return
        var = self.rng.integers(0, len(self.cfg.objects), size=idx.size)
        if self.sampler is not None:
            tg = self.sampler.sample(self.rng, var)
        else:
            tg = sample_targets(self.rng, idx.size, self.cfg, self.shoulder)
        self._install_targets(mask, tg, var)

    def reset_to(self, targets: dict, variants, arm_q=None, mask=None) -> np.ndarray:
        """Start new episodes at given targets instead of sampled ones; returns all observations.

        ``targets``: pos (k, 3), quat (k, 4) w-first, linvel (k, 3) (the flight velocity there,
        which sets v_a) for the k worlds of ``mask`` (all when None); ``variants`` (k,) their
        objects (index into ``objects``); ``arm_q`` (k, 7) start joint positions (default the start
        configuration), at rest. The quality network's data (paper III-B) starts its rollouts so.
        """
        m = self.world_mask(mask)
        k = int(m.sum())
        var = np.broadcast_to(np.asarray(variants, np.int64), (k,))
        if (var < 0).any() or (var >= len(self.cfg.objects)).any():
            raise WarpcatchError(f"reach: variants must be in [0, {len(self.cfg.objects)})")
        tg = {}
        for key, width in (("pos", 3), ("quat", 4), ("linvel", 3)):
            a = np.asarray(targets[key], np.float64)
            if a.shape != (k, width) or not np.isfinite(a).all():
                raise WarpcatchError(f"reach: targets[{key!r}] must be finite with shape ({k}, {width})")
            tg[key] = a
        self._install_targets(m, tg, var, arm_q=arm_q)
        self._begin_episodes(m)
        return self._observe()

    def _install_targets(self, mask: np.ndarray, tg: dict, var: np.ndarray, arm_q=None) -> None:
        idx = np.flatnonzero(mask)
        self.target_pos[idx] = tg["pos"]
        self.target_quat[idx] = tg["quat"]
        self.target_vel[idx] = tg["linvel"]
        self.variant[idx] = var
        rot = quat_to_mat(tg["quat"])
        self.target_axis[idx] = np.einsum("nij,nj->ni", rot, self.object_axes_local[var])
        self.target_has_axis[idx] = self.object_has_axis[var]
        self._succ_literal[idx] = False
        self._min_dist[idx] = np.inf
        throws = {"pos": tg["pos"], "quat": tg["quat"], "linvel": np.zeros((idx.size, 3)),
                  "angvel": np.zeros((idx.size, 3))}
        self.sim.reset(mask, throws=throws, hold=True, variants=var, arm_q=arm_q)
        self._wp_target.assign(self.target_pos.astype(np.float32))
        self._wp_vel.assign(self.target_vel.astype(np.float32))
        self._wp_axis.assign(self.target_axis.astype(np.float32))
        self._wp_has_axis.assign(self.target_has_axis.astype(np.int32))
        RK.launch_approach_vector(v_object=self._wp_vel, object_axis=self._wp_axis, has_axis=self._wp_has_axis,
                                  v_approach=self.v_approach, gravity=C.GRAVITY)

    def grasp_centre(self) -> np.ndarray:
        """(n, 3) the open hand's key-point median in the world: the point the reaching
        policy brings to the target (a fixed point of the palm while the fingers are open)."""
        v = self.sim.views
        return v["palm_pos"] + np.einsum("nij,j->ni", self._palm_rot(), self.keypoint_median_local)

    def _palm_rot(self) -> np.ndarray:
        return quat_to_mat(self.sim.views["palm_quat"])

    def _observe(self) -> np.ndarray:
        v = self.sim.views
        obs = reach_observation(v["palm_pos"], v["palm_quat"], self.target_pos, self.target_quat,
                                self.v_approach.numpy(), self.cfg.observe_rotation_matrix)
        return np.clip(obs, self.obs_low, self.obs_high)

    def twist_from_action(self, action: np.ndarray) -> np.ndarray:
        """Scale [-1, 1]^6 actions to a (n, 6) world-frame twist within Franka's limits."""
        cfg = self.cfg
        return action_to_twist(action, self._palm_rot(), cfg.max_linear_speed, cfg.max_angular_speed,
                               cfg.action_frame)

    def compute_reward(self) -> np.ndarray:
        """Eq. 2 over all worlds on the device; returns the (n,) reward (terms in self.buf)."""
        s = self.sim
        RK.launch_reach_reward(keypoints=s.kp_pos, p_object=self._wp_target, palm_normal=s.palm_normal,
                               v_approach=self.v_approach, hand_axis=s.palm_major, object_axis=self._wp_axis,
                               has_axis=self._wp_has_axis, reward=self.buf.reward, terms=self.buf.terms,
                               weights=self.cfg.reward_weights)
        return self.buf.reward.numpy().copy()

    def success_now(self, terms: np.ndarray, threshold: float) -> np.ndarray:
        """The success criterion on eq. 2's unweighted terms (n, 3) at one instant."""
        cfg = self.cfg
        dist = -terms[:, 0]
        ok = (dist < threshold) & (terms[:, 1] > cfg.success_orientation)
        return ok & ((terms[:, 2] > cfg.success_alignment) | ~self.target_has_axis)

    def _apply_and_step(self, action: np.ndarray):
        cfg = self.cfg
        self.sim.set_twist(self.twist_from_action(action))
        fault = self.sim.step()
        reward = self.compute_reward()
        terms = self.buf.terms.numpy()
        v = self.sim.views
        flags = v["flags"]
        terminated = ((flags & int(cfg.terminate_flags)) != 0) | (v["manipulability"] < cfg.manipulability_min)
        if "reset_worlds" in fault:  # the simulator reset these (non-finite): end their episode
            terminated[fault["reset_worlds"]] = True
        w = np.asarray(cfg.reward_weights, np.float32)
        penalty = -np.float32(cfg.termination_penalty) * terminated
        if cfg.termination_penalty:
            reward = reward + penalty
        in_time = (self._ep_length + 1) <= self.success_steps
        succ = self.success_now(terms, self.success_threshold) & in_time
        self._succ_literal |= self.success_now(terms, cfg.success_distance) & in_time
        dist = -terms[:, 0]
        self._min_dist = np.minimum(self._min_dist, dist)
        info = {
            "reward_terms": terms.copy(),
            "success_literal": self._succ_literal.copy(),
            "min_keypoint_distance": self._min_dist.copy(),
            "terminated_singular": v["manipulability"] < cfg.manipulability_min,
            "terminated_flags": (flags & int(cfg.terminate_flags)).copy(),
        }
        contributions = {name: w[i] * terms[:, i] for i, name in enumerate(self.reward_term_names[:3])}
        contributions["termination_penalty"] = penalty.astype(np.float32)
        return Transition(reward=reward, terminated=terminated, success=succ, reward_terms=contributions, info=info)

    # ------------------------------------------------------------------------------------
    def render(self, world: int = 0, width: int = 320, height: int = 240):
        """World ``world`` seen by the demo's overview camera, every geom group drawn (the robot
        included: :mod:`warpcatch.render`); None where no OpenGL context can be made."""
        from warpcatch.render import FrameRenderer

        r = self.__dict__.get("_frame_renderer")
        if r is None or (r.width, r.height) != (int(width), int(height)):
            if r is not None:
                r.close()
            r = self.__dict__["_frame_renderer"] = FrameRenderer(width, height)
        mjm, mjd = self.sim.to_mujoco(world)
        return r.frame(mjm, mjd)
