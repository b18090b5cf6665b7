"""The catchability ceiling: the share of throws the arm could catch at all, from its start pose.

For one object and the paper's throw distribution (:class:`warpcatch.config.ThrowConfig`), a
throw counts as *catchable* when some point of its flight admits a pre-catch hand pose that
the arm reaches in time from its start configuration. No policy is involved: this is an upper
bound on what any reaching or catching policy can score with that start pose and these
limits, and the number to compare a trained policy against.

How it is computed (``docs/catchability.md`` gives the figures):

* **Flights.** The throws are drawn once per run (the same throws for every object). Their
  centre follows :func:`warpcatch.tasks.reach.ballistic_state` (gravity and the simulator's
  linear drag, closed form). The object's orientation along the flight, which the
  approach vector and the palm's axis depend on, comes from MuJoCo C: the object alone in its
  own scene (:func:`~warpcatch.assets.scene.build_scene` with ``robot=False``; the
  simulator's model, angular damping included) is flown with ``mujoco.rollout`` from the
  throw's pose and angular velocity. Objects without a major axis need no orientation.
* **Candidate points.** Every ``step`` (10 ms) of the first ``horizon`` seconds, where the
  object's centre is within ``reach_radius`` of the shoulder (joint 2's anchor, as the
  reaching task measures it), at least ``min_height`` above the floor and, optionally, at
  least ``min_x`` in front of the base (default anywhere: the throws pass 0.5 m beside the
  base, and a point beside or behind it can be caught too).
* **Pre-catch pose.** The reaching task's ideal pose: the open hand's key-point median (a
  fixed point of the palm frame, computed the way ``ReachTask`` does) on the object, the palm
  normal along -v_a (:func:`warpcatch.equations.approach_vector` with the object's axis in
  the world at that instant) and, for objects with a major axis, the palm's major axis along
  it (either sign). It is solved by :meth:`ArmKinematics.solve
  <warpcatch.sim.arm_kinematics.ArmKinematics.solve>` (damped least squares from the start
  configuration, joints ``limit_margin`` inside their ranges), batched over points.
  With ``ik_seeds > 1`` the pose is also solved from perturbed starts and the fastest valid
  solution counts (the travel time is always measured from the start configuration).
* **Valid.** Position within ``position_tol`` (1 cm), palm normal . (-v_a) and
  |palm axis . object axis| above ``orientation`` (0.9, the reaching task's success
  thresholds), manipulability above ``manipulability`` (0.005, the reaching task's
  termination threshold), joints inside their ranges by ``limit_margin``.
* **In time.** ``reaction_time`` + the slowest joint's travel time from the start
  configuration + ``grasp_time`` (0.1 s left to close the hand) at most the flight time to
  that point. The travel time is the simulator's (``Simulator.arm_travel_time``): each joint
  at rest at both ends within ``SimConfig.arm_speed_share`` of its velocity limit and its
  acceleration limit (:func:`warpcatch.sim.arm_kinematics.travel_time`).

Everything is batched numpy: the only Python loops run over objects, over chunks of poses and
over a few passes (points 50 ms apart first; later passes solve only the throws not yet found
catchable, which gives exactly the result of solving every point, for less work).

:func:`start_pose_checks` and :func:`search_start` serve the choice of the start
configuration itself (the paper's "same configuration" is not given): the first measures a
candidate's manipulability, joint margins, hand height, palm direction and self-collision;
the second searches for the pose with the best mean ceiling over the training objects.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time

import mujoco
import numpy as np

from warpcatch import config as C
from warpcatch.assets.robots import DEFAULT_ROBOT
from warpcatch.configs import SEED_MAX, Config, spec
from warpcatch.errors import WarpcatchError

TRAINING_OBJECTS = ("cylinder0", "cylinder1", "cylinder2", "ball")


@functools.lru_cache(maxsize=8)
def shipped_start(robot: str | None = None) -> tuple:
    """The arm start configuration of a robot's spec (``[arm] start``; None: the default robot)."""
    from warpcatch.assets.robots import resolve_robot
    from warpcatch.assets.spec import load_spec

    return tuple(float(x) for x in load_spec(resolve_robot(robot).spec).arm.pose)


@dataclasses.dataclass(frozen=True)
class CatchabilityConfig(Config):
    """Settings of the ceiling (``warpcatch bench catchability``); thresholds as the reaching task's."""

    throws: int = spec(1000, lo=1, hi=1_000_000, help="throws per object")
    seed: int = spec(0, lo=0, hi=SEED_MAX, help="random seed of the throws")
    objects: tuple = spec((), help="catalog objects, comma-separated; empty: the whole catalog")
    # the arm and hand (warpcatch.assets.robots: a shipped robot's name, a folder or a spec .toml)
    robot: str = spec(DEFAULT_ROBOT, help="robot: name, folder or spec .toml (docs/robots.md)")
    start: tuple[float, ...] = spec((), lo=-2 * math.pi, hi=2 * math.pi,
                        help="arm start configuration, one angle per arm joint in rad, comma-separated "
                             "(empty: the robot's [arm] start)")
    step: float = spec(0.01, lo=0.001, hi=0.1, help="s between candidate points of a flight")
    horizon: float = spec(1.5, lo=0.0, lo_open=True, hi=10.0, help="s of flight searched")
    reach_radius: float = spec(1.0, lo=0.0, lo_open=True, hi=5.0, help="m: points within this of the shoulder")
    min_height: float = spec(0.25, lo=0.0, hi=5.0, help="m: candidate points at least this high")
    min_x: float = spec(-math.inf, hi=10.0, allow_inf=True,
                        help="m: candidate points at least this far in front of the base (-inf: anywhere)")
    position_tol: float = spec(0.01, lo=0.0, lo_open=True, hi=1.0, help="m, key-point median to the object")
    orientation: float = spec(0.9, lo=-1.0, hi=1.0, help="-u_n.v_a and |u_x.v_x| at least")
    manipulability: float = spec(0.005, lo=0.0, help="at least, at the pre-catch pose")
    limit_margin: float = spec(0.05, lo=0.0, hi=1.0, help="rad inside the joint ranges")
    grasp_time: float = spec(0.1, lo=0.0, hi=10.0, help="s left to close the hand")
    reaction_time: float = spec(0.0, lo=0.0, hi=10.0, help="s after release before the arm may move")
    ik_iters: int = spec(60, lo=1, hi=10_000)
    ik_seeds: int = spec(1, lo=1, hi=64, help="IK solves per point (the start pose and perturbed starts)")
    ik_seed_spread: float = spec(0.5, lo=0.0, hi=math.pi, help="rad, uniform perturbation of the extra IK starts")
    chunk: int = spec(8192, lo=1, hi=1_000_000, help="IK poses per batch")
    throw: C.ThrowConfig = C.ThrowConfig()


@dataclasses.dataclass
class Flights:
    """One object's candidate points over a batch of throws."""

    name: str
    t: np.ndarray  # (K,) s after release
    pos: np.ndarray  # (n, K, 3) object centre
    vel: np.ndarray  # (n, K, 3)
    axis: np.ndarray  # (n, K, 3) the object's major axis in the world (zeros without one)
    has_axis: bool
    valid: np.ndarray  # (n, K) candidate points (in reach, above min_height)

    @property
    def n(self) -> int:
        return self.pos.shape[0]


class CatchModel:
    """The arm's side of the ceiling: kinematics, the tool point, the shoulder, joint limits."""

    def __init__(self, scene=None, robot: str | None = None):
        from warpcatch.assets.robots import robot_scene_config
        from warpcatch.assets.scene import build_scene
        from warpcatch.sim.arm_kinematics import ArmKinematics
        from warpcatch.sim.simulator import SimConfig
        from warpcatch.tasks.reach import geometric_median

        self.scene = sc = scene if scene is not None else build_scene(TRAINING_OBJECTS, object_contacts=False,
                                                                      config=robot_scene_config(robot))
        self.kin = ArmKinematics(sc)
        m = sc.mjm
        d = mujoco.MjData(m)
        d.qpos[:] = sc.start_qpos()
        mujoco.mj_forward(m, d)
        # as ReachTask: the shoulder is joint 2's anchor; the tool the open hand's key-point
        # median in the palm-site frame (the fingers stay open, so a fixed point of the palm)
        self.shoulder = np.array(d.xanchor[sc.arm_joints[1]], np.float64)
        kp = d.site_xpos[sc.kp_sites].astype(np.float64)
        palm_pos = d.site_xpos[sc.palm_site].astype(np.float64)
        palm_rot = d.site_xmat[sc.palm_site].reshape(3, 3).astype(np.float64)
        self.tool = palm_rot.T @ (geometric_median(kp) - palm_pos)
        self.kp_local = (kp - palm_pos) @ palm_rot  # key-points in the palm-site frame
        # Simulator.arm_travel_time's limits: the commanded share of the velocity limits
        self.vel_limit = np.asarray(sc.arm_vel_limit, np.float64) * SimConfig().arm_speed_share
        self.acc_limit = np.asarray(sc.arm_acc_limit, np.float64)
        self.q_lo, self.q_hi = self.kin.q_lo, self.kin.q_hi

    def travel_time(self, q_from, q_to) -> np.ndarray:
        """(…,) s: the slowest joint's time from ``q_from`` to ``q_to``, as ``Simulator.arm_travel_time``."""
        from warpcatch.sim.arm_kinematics import travel_time

        dist = np.abs(np.asarray(q_to, np.float64) - np.asarray(q_from, np.float64))
        return travel_time(dist, self.vel_limit, self.acc_limit).max(axis=-1)

    # ------------------------------------------------------------------------------------
    def flights(self, cfg: CatchabilityConfig, objects, throws: dict | None = None) -> list[Flights]:
        """Candidate points of ``cfg.throws`` throws (or the given ``throws``) for each object."""
        from warpcatch.assets.objects import load_catalog
        from warpcatch.tasks.reach import ballistic_state

        if throws is None:
            throws = cfg.throw.sample(np.random.default_rng(cfg.seed), cfg.throws)
        cat = load_catalog()
        kmax = int(math.floor(cfg.horizon / cfg.step + 1e-9))
        if kmax < 1:
            raise WarpcatchError("catchability: horizon shorter than one step")
        t = cfg.step * np.arange(1, kmax + 1)
        n = throws["pos"].shape[0]
        pos, vel = ballistic_state(throws["pos"], throws["linvel"], np.broadcast_to(t, (n, kmax)))
        valid = ((np.linalg.norm(pos - self.shoulder, axis=-1) <= cfg.reach_radius)
                 & (pos[..., 2] >= cfg.min_height) & (pos[..., 0] >= cfg.min_x))
        out = []
        for name in objects:
            ax = cat[name].major_axis
            if ax is None:
                axis = np.zeros_like(pos)
            else:
                ax = np.asarray(ax, np.float64) / np.linalg.norm(ax)
                rot = flight_rotations(name, throws, t, valid)
                axis = rot @ ax
            out.append(Flights(name, t, pos, vel, axis, ax is not None, valid))
        return out

    # ------------------------------------------------------------------------------------
    def evaluate(self, q_start, flights: list[Flights], cfg: CatchabilityConfig) -> dict:
        """Per object: the catchable share of the throws, with what it rests on."""
        q_start = np.asarray(q_start, np.float64)
        seeds = ik_starts(q_start, cfg, self.q_lo, self.q_hi)
        out = {}
        for fl in flights:
            out[fl.name] = self._evaluate_one(seeds, q_start, fl, cfg)
        return out

    def _evaluate_one(self, seeds, q_start, fl: Flights, cfg: CatchabilityConfig) -> dict:
        from warpcatch.equations import approach_vector

        n = fl.n
        caught = np.zeros(n, bool)
        pose_ok = np.zeros(n, bool)  # some point admits the pose, in time or not
        ti, ki = np.nonzero(fl.valid)
        solved = 0
        passes = max(1, int(round(0.05 / cfg.step)))
        for r in range(passes):
            sel = (ki % passes == r) & ~caught[ti]
            pi, pk = ti[sel], ki[sel]
            for c0 in range(0, pi.size, cfg.chunk):
                a, k = pi[c0:c0 + cfg.chunk], pk[c0:c0 + cfg.chunk]
                pos, vel, axis = fl.pos[a, k], fl.vel[a, k], fl.axis[a, k]
                has = np.full(a.size, fl.has_axis)
                va = approach_vector(vel, axis, has.astype(np.int32), gravity=C.GRAVITY)
                ok_any = np.zeros(a.size, bool)
                need = np.full(a.size, np.inf)
                for q0 in seeds:
                    sol = self.kin.solve(q0, self.tool, pos, -va, axis if fl.has_axis else None,
                                         iters=cfg.ik_iters, limit_margin=cfg.limit_margin)
                    ok = pose_valid(sol, cfg)
                    tt = cfg.reaction_time + self.travel_time(q_start, sol.q) + cfg.grasp_time
                    need = np.where(ok & (tt < need), tt, need)
                    ok_any |= ok
                solved += a.size * len(seeds)
                have = fl.t[k] - need  # >= 0: in time
                pose_ok[a[ok_any]] = True
                caught[a[have >= 0.0]] = True
        in_reach = fl.valid.any(axis=1)
        return {
            "share": float(caught.mean()),
            "pose_share": float(pose_ok.mean()),  # ignoring time
            "in_reach_share": float(in_reach.mean()),  # some point within reach_radius and above min_height
            "points": int(ti.size),
            "solved": int(solved),
            "caught": caught,
        }


def pose_valid(sol, cfg: CatchabilityConfig) -> np.ndarray:
    """(B,) the pre-catch pose criteria of the module docstring on a :class:`PoseSolution`."""
    return ((sol.position_error < cfg.position_tol) & (sol.normal_dot > cfg.orientation)
            & (sol.axis_dot > cfg.orientation) & (sol.manipulability > cfg.manipulability)
            & (sol.limit_distance >= cfg.limit_margin - 1e-9))


def ik_starts(q_start, cfg: CatchabilityConfig, lo, hi) -> list[np.ndarray]:
    """The start configuration, then ``ik_seeds - 1`` fixed perturbations of it (clipped to the ranges)."""
    rng = np.random.default_rng(12345)
    out = [np.asarray(q_start, np.float64)]
    for _ in range(cfg.ik_seeds - 1):
        q = out[0] + rng.uniform(-cfg.ik_seed_spread, cfg.ik_seed_spread, size=out[0].shape)
        out.append(np.clip(q, lo + cfg.limit_margin, hi - cfg.limit_margin))
    return out


@functools.lru_cache(maxsize=32)
def _object_scene(name: str):
    from warpcatch.assets.scene import build_scene

    return build_scene((name,), robot=False, object_contacts=False)


def flight_rotations(name: str, throws: dict, t: np.ndarray, valid: np.ndarray | None = None,
                     chunk: int = 256) -> np.ndarray:
    """(n, K, 3, 3) the object's rotation at the times ``t`` (multiples of the 2 ms step) of its free
    flight in MuJoCo C (the simulator's model of the object alone; ``mujoco.rollout``).

    Only the times up to the last ``valid`` point are flown (identity beyond)."""
    from mujoco import rollout

    from warpcatch.geometry import quat_to_mat

    sc = _object_scene(name)
    m = sc.mjm
    dt = float(m.opt.timestep)
    kstep = np.rint(np.asarray(t) / dt).astype(int)
    if np.any(np.abs(kstep * dt - t) > 1e-9) or kstep.min() < 1:
        raise WarpcatchError(f"catchability: the point step must be a multiple of the physics step {dt} s")
    n, K = throws["pos"].shape[0], t.size
    last = K if valid is None or not valid.any() else int(np.nonzero(valid.any(axis=0))[0].max()) + 1
    rot = np.broadcast_to(np.eye(3), (n, K, 3, 3)).copy()
    if valid is not None and not valid.any():
        return rot
    nstep = int(kstep[last - 1])
    fp = mujoco.mjtState.mjSTATE_FULLPHYSICS
    nstate = mujoco.mj_stateSize(m, fp)
    if nstate != 1 + m.nq + m.nv:
        raise WarpcatchError(f"catchability: unexpected state layout of {name}'s scene")
    qa, da = 1 + sc.object_qpos, 1 + m.nq + sc.object_dof
    r0 = quat_to_mat(throws["quat"])
    data = mujoco.MjData(m)
    with rollout.Rollout(nthread=0) as ro:
        for c0 in range(0, n, chunk):
            sl = slice(c0, min(n, c0 + chunk))
            init = np.zeros((sl.stop - sl.start, nstate))
            init[:, qa:qa + 3] = throws["pos"][sl]
            init[:, qa + 3:qa + 7] = throws["quat"][sl]
            init[:, da:da + 3] = throws["linvel"][sl]
            # the free joint's angular velocity is in the body frame
            init[:, da + 3:da + 6] = np.einsum("nji,nj->ni", r0[sl], throws["angvel"][sl])
            state, _ = ro.rollout(m, [data], init, nstep=nstep)
            # state[:, i] is the state after i + 1 steps
            q = state[:, kstep[:last] - 1, qa + 3:qa + 7]
            rot[sl, :last] = quat_to_mat(q.reshape(-1, 4)).reshape(q.shape[0], last, 3, 3)
    return rot


# ----------------------------------------------------------------------------------------
def catchability(cfg: CatchabilityConfig, model: CatchModel | None = None, log=None) -> dict:
    """The ceiling per object for ``cfg`` (see the module docstring): a JSON-ready report."""
    from warpcatch.assets.objects import load_catalog
    from warpcatch.configs import to_dict

    t0 = time.perf_counter()
    cat = load_catalog()
    objects = cat.check_names(cfg.objects, "--objects") if cfg.objects else tuple(cat.select("all"))
    model = model or CatchModel(robot=cfg.robot)
    q = np.asarray(cfg.start or model.scene.arm_start, np.float64)
    if len(q) != model.kin.narm:
        raise WarpcatchError(f"--start: {len(q)} joint angle(s) given; the robot's arm has {model.kin.narm} joints")
    out = np.flatnonzero((q < model.q_lo) | (q > model.q_hi))
    if out.size:
        j = int(out[0])
        raise WarpcatchError(f"--start: joint {j + 1} = {q[j]:g} is outside its range "
                             f"[{model.q_lo[j]:g}, {model.q_hi[j]:g}]")
    checks = start_pose_checks(model, q[None])
    res, seconds = {}, {}
    for name in objects:
        t1 = time.perf_counter()
        fl = model.flights(cfg, (name,))
        r = model.evaluate(q, fl, cfg)[name]
        seconds[name] = time.perf_counter() - t1
        res[name] = {k: v for k, v in r.items() if k != "caught"}
        if log:
            log(f"  {name:14s} ceiling {r['share']:.3f}  (pose alone {r['pose_share']:.3f}, in reach "
                f"{r['in_reach_share']:.3f}; {r['solved']} IK solves, {seconds[name]:.1f} s)")
    train = [n for n in TRAINING_OBJECTS if n in res]
    return {
        "config": to_dict(cfg),
        "start": [float(x) for x in q],
        "start_checks": {k: (v[0].item() if isinstance(v, np.ndarray) else v) for k, v in checks.items()},
        "shares": {n: r["share"] for n, r in res.items()},
        "training_objects": train,
        "training_mean": float(np.mean([res[n]["share"] for n in train])) if train else None,
        "objects": res,
        "seconds": time.perf_counter() - t0,
    }


# --- the start configuration ------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class StartLimits:
    """What a start configuration must meet (the issue's constraints)."""

    manipulability: float = 0.05
    joint_margin: float = 0.3  # rad inside every range
    hand_height: float = 0.3  # m, the lowest key-point and the palm above the floor
    hand_x: float = 0.0  # m, the palm site in front of the base
    palm_normal_x: float = 0.5  # palm normal . (1, 0, 0) at least: facing the throws
    self_clearance: float = 0.0  # m, robot geoms of bodies that may touch at least this far apart


def start_pose_checks(model: CatchModel, q: np.ndarray, limits: StartLimits = StartLimits(),
                      collisions: bool = True) -> dict:
    """Batched checks of start configurations ``q`` (B, 7); ``ok`` says whether all hold.

    Self-collision: MuJoCo C on the scene model with every robot geom made to collide with
    every other (parent-child pairs and the model's excluded pairs, the converter's adjacent
    links, stay filtered); a contact between two robot geoms closer than ``self_clearance`` counts.
    It runs per configuration, so only on those that pass the cheap checks first.
    """
    q = np.atleast_2d(np.asarray(q, np.float64))
    kin = model.kin
    p, r, jac = kin.fk(q)
    man = np.sqrt(np.maximum(np.linalg.det(jac @ jac.transpose(0, 2, 1)), 0.0))
    margin = np.minimum(q - kin.q_lo, kin.q_hi - q).min(axis=1)
    kp = p[:, None, :] + np.einsum("bij,kj->bki", r, model.kp_local)
    height = np.minimum(kp[..., 2].min(axis=1), p[:, 2])
    normal_x = (r @ kin.palm_normal)[:, 0]
    ok = ((man >= limits.manipulability) & (margin >= limits.joint_margin) & (height >= limits.hand_height)
          & (p[:, 0] >= limits.hand_x) & (normal_x >= limits.palm_normal_x))
    contacts = np.full(q.shape[0], -1)
    if collisions:
        for i in np.flatnonzero(ok):
            contacts[i] = self_contacts(model.scene, q[i], limits.self_clearance)
        ok &= contacts == 0
    return {"ok": ok, "manipulability": man, "joint_margin": margin, "hand_height": height, "palm_x": p[:, 0],
            "palm_normal_x": normal_x, "self_contacts": contacts}


_COLLISION_MODELS: dict = {}


def self_contacts(scene, q, clearance: float = 0.0) -> int:
    """Robot-robot contacts (MuJoCo C, every robot geom colliding with every other) at arm
    configuration ``q``, counting pairs closer than ``clearance``."""
    key = (id(scene), float(clearance))
    if key not in _COLLISION_MODELS:
        import copy

        m = copy.deepcopy(scene.mjm)
        g = np.asarray(scene.robot_geoms, int)
        m.geom_contype[g] = 1 << 4
        m.geom_conaffinity[g] = 1 << 4
        m.geom_margin[g] = max(clearance, 0.0)
        # MuJoCo's broadphase reads the per-body aggregates, compiled from the geoms
        b = np.unique(m.geom_bodyid[g])
        m.body_contype[b] |= 1 << 4
        m.body_conaffinity[b] |= 1 << 4
        m.body_margin[b] = np.maximum(m.body_margin[b], max(clearance, 0.0))
        _COLLISION_MODELS[key] = (scene, m, mujoco.MjData(m), set(g.tolist()))  # the scene kept alive: ids stay
    _, m, d, robot = _COLLISION_MODELS[key]
    d.qpos[:] = scene.start_qpos()
    d.qpos[scene.arm_qpos] = q
    mujoco.mj_forward(m, d)
    n = 0
    for c in d.contact[: d.ncon]:
        if int(c.geom1) in robot and int(c.geom2) in robot and c.dist < clearance:
            n += 1
    return n


def task_space_starts(model: CatchModel, rng: np.random.Generator, n: int, box=((0.2, 0.7), (-0.7, 0.1), (0.5, 1.3)),
                      cone: float = 0.6) -> np.ndarray:
    """(m, 7) arm configurations that put the palm site at random points of ``box`` (m, world)
    with the palm normal within ``cone`` rad of +x (towards the throws) and a random roll, by
    damped least squares from the shipped start pose and from random configurations (those
    that meet the pose within 1 cm and 0.99)."""
    kin = model.kin
    pos = np.stack([rng.uniform(lo, hi, n) for lo, hi in box], axis=1)
    tilt = rng.uniform(0.0, cone, n)
    az = rng.uniform(-np.pi, np.pi, n)
    normal = np.stack([np.cos(tilt), np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az)], axis=1)
    ref = np.where(np.abs(normal[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(normal, ref)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(normal, e1)
    roll = rng.uniform(-np.pi, np.pi, n)[:, None]
    axis = np.cos(roll) * e1 + np.sin(roll) * e2
    q0 = np.where(rng.uniform(size=(n, 1)) < 0.5, np.asarray(model.scene.arm_start, np.float64)[None],
                  rng.uniform(kin.q_lo, kin.q_hi, size=(n, kin.narm)))
    sol = kin.solve(q0, np.zeros(3), pos, normal, axis, iters=100, limit_margin=0.3)
    ok = (sol.position_error < 0.01) & (sol.normal_dot > 0.99) & (sol.axis_dot > 0.99)
    return sol.q[ok]


def sample_hand_starts(model: CatchModel, rng: np.random.Generator, n: int,
                       box=((0.0, 0.6), (-0.8, -0.2), (0.5, 1.2)), cone: float = 0.6,
                       limits: StartLimits = StartLimits(), max_rounds: int = 50) -> np.ndarray:
    """(n, 7) start configurations whose palm lies in ``box`` (m, world) facing within ``cone``
    rad of +x: batched IK to random palm poses there (:func:`task_space_starts`), keeping only
    those reached (1 cm, 0.99) that pass :func:`start_pose_checks` (away from singularities and
    joint limits, above the floor, no self-collision). For random start hand poses, e.g. the
    quality network's data (paper III-B); ``Simulator.reset(arm_q=...)`` starts worlds there.
    """
    out: list[np.ndarray] = []
    have = 0
    for _ in range(int(max_rounds)):
        q = task_space_starts(model, rng, max(2 * (n - have), 16), box=box, cone=cone)
        if len(q):
            q = q[start_pose_checks(model, q, limits)["ok"]]
            out.append(q)
            have += len(q)
        if have >= n:
            return np.concatenate(out)[:n]
    raise WarpcatchError(f"sample_hand_starts: only {have} of {n} valid start poses in {max_rounds} rounds; "
                         "widen the box or the cone")


def search_start(model: CatchModel, cfg: CatchabilityConfig, *, limits: StartLimits = StartLimits(),
                 objects=TRAINING_OBJECTS, random_samples: int = 20000, task_samples: int = 4000,
                 screen: int = 24, task_screen: int = 24, rounds: int = 4, perturb: int = 8, keep: int = 4,
                 sigma: float = 0.15, seed: int = 0, extra=(), log=None) -> dict:
    """Random sampling, then rounds of local perturbation, for the start configuration with the
    highest mean ceiling over ``objects`` (``cfg.throws`` throws each, seed ``cfg.seed``).

    Candidates: ``random_samples`` uniform configurations ``joint_margin`` inside the ranges
    and ``task_samples`` from :func:`task_space_starts`, filtered by
    :func:`start_pose_checks`; ``screen`` and ``task_screen`` of the survivors (and ``extra``,
    e.g. the current start pose) are evaluated; then ``rounds`` times the best ``keep`` get
    ``perturb`` Gaussian perturbations (``sigma`` rad, shrinking by 0.6 a round) each,
    checked and evaluated. Returns every evaluated candidate, best first.
    """
    rng = np.random.default_rng(seed)
    kin = model.kin
    lo, hi = kin.q_lo + limits.joint_margin, kin.q_hi - limits.joint_margin
    fl = model.flights(cfg, objects)
    tried: list[tuple[float, np.ndarray, dict, str]] = []

    def score(qs, origin):
        for q in np.atleast_2d(qs):
            r = model.evaluate(q, fl, cfg)
            s = float(np.mean([r[n]["share"] for n in objects]))
            tried.append((s, q.copy(), {n: r[n]["share"] for n in objects}, origin))
            if log:
                log(f"    {s:.3f}  " + " ".join(f"{n} {r[n]['share']:.3f}" for n in objects)
                    + f"  [{origin}] q " + ",".join(f"{x:.3f}" for x in q))

    def feasible(qs, count=None):
        qs = np.atleast_2d(qs)
        qs = qs[start_pose_checks(model, qs, limits, collisions=False)["ok"]]
        good = []
        for q in qs:  # self-collision (per configuration) only for as many as are wanted
            if count is not None and len(good) >= count:
                break
            if self_contacts(model.scene, q, limits.self_clearance) == 0:
                good.append(q)
        return np.asarray(good).reshape(-1, kin.narm), len(qs)

    if extra:
        score(feasible(np.asarray(extra, np.float64))[0], "given")
    joint, n_joint = feasible(rng.uniform(lo, hi, size=(random_samples, kin.narm)), screen)
    task_q = task_space_starts(model, rng, task_samples)
    task, n_task = feasible(task_q, task_screen)
    if log:
        log(f"  cheap checks passed: {n_joint} of {random_samples} random configurations, {n_task} of "
            f"{len(task_q)} task-space ones; screening {len(joint)} + {len(task)}")
    score(joint, "joint-random")
    score(task, "task-random")
    for rd in range(rounds):
        best = sorted(tried, key=lambda x: -x[0])[:keep]
        new = np.concatenate([b[1] + rng.normal(0.0, sigma, size=(perturb, kin.narm)) for b in best])
        new, _ = feasible(np.clip(new, lo, hi))
        if log:
            log(f"  round {rd + 1}: {len(new)} feasible perturbations of the best {len(best)} (sigma {sigma:.3f})")
        score(new, f"round {rd + 1}")
        sigma *= 0.6
    tried.sort(key=lambda x: -x[0])
    return {"tried": tried, "random_feasible": n_joint / random_samples, "task_feasible": n_task / max(len(task_q), 1)}
