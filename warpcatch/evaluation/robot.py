"""``warpcatch eval robot``: the catching system in a closed loop on plain MuJoCo C, through
its robot-facing outputs only.

This is what a robot would run, outside the simulator that trained the policies:

* **The controller.** :class:`~warpcatch.system.controller.CatchingSystem`, one world, gets
  exactly what a robot's sensors give. It receives the object's pose at 100 Hz and the measured
  joint positions and velocities at 50 Hz, and returns its joint references.
* **The robot.** A generic joint servo follows those references at the servo rate (1 kHz by
  default). It samples each tick's segment (:func:`~warpcatch.system.controller.reference_at`)
  and drives the model's position actuators with a PD law plus velocity feed-forward, as a robot
  with a position interface would: ``ctrl = q_ref + (kv / kp) qd_ref``, that is
  ``tau = kp (q_ref - q) + kv (qd_ref - qd)`` inside the actuators' force ranges. There is no
  inertial feed-forward and no lead bound of its own; the fingers' position servos follow
  their reference. Gravity is compensated on the robot's bodies (MuJoCo's ``gravcomp``), as
  Franka's and Allegro's controllers do.
* **The physics.** ``mujoco.mj_step`` on the project's scene model for one object. The model's
  joint damping on the object is replaced by this module's own Stokes drag: the paper's linear
  damping, applied as a force at the centre of mass and a torque about each principal axis,
  with the object's own mass and inertia.
* **The throws.** The paper's ranges (``ThrowConfig``), drawn from this command's own seed.
* **The rule.** Success and the failure reasons are the catching task's
  (:func:`~warpcatch.tasks.catch.hold_condition`, :func:`~warpcatch.tasks.catch.failure_reason`),
  evaluated at every 50 Hz tick from MuJoCo C's own contacts. The episode lasts as long as the
  gate's training episode (1.3 s), and the last 0.2 s must be held.

``latency_ticks`` applies each tick's output that many ticks late, as a robot whose command
path is slow would. Until then the arm holds its start pose. ``latency_ms`` adds a delay of a
fraction of a tick: the servo follows the reference shifted that much later in time (the end
of the previous tick's segment for the first milliseconds of a tick, then the rest of this
tick's; positions and velocities stay continuous, since each segment starts where the last
ended). A robot's latency budget is read off the two.

Figures: ``docs/robot.md``.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import time
import zlib

import numpy as np

from warpcatch import config as C
from warpcatch.configs import Config, spec
from warpcatch.errors import WarpcatchError

EVAL_SEED = 700_001  # the throws of `eval robot` (not a training or Table I seed)


@dataclasses.dataclass(frozen=True)
class RobotLoopConfig(Config):
    """The closed loop on MuJoCo C: the robot's servo, its latency, the episode."""

    servo_dt: float = spec(0.001, lo=1e-4, hi=0.01, help="s: the robot's servo period and the physics step")
    latency_ticks: int = spec(0, lo=0, hi=10, help="control ticks between a tick's output and its use")
    latency_ms: float = spec(0.0, lo=0.0, hi=20.0, hi_open=True,
                             help="ms more: the reference followed this much later (a fraction of a 20 ms tick)")
    feedforward: bool = spec(True, help="velocity feed-forward (ctrl = q_ref + kv / kp qd_ref)")
    gain_scale: float = spec(1.0, lo=0.1, hi=10.0,
                             help="the arm servos' kp and kv times this (a robot whose gains are not the assumed ones)")
    dropout: float = spec(0.0, lo=0.0, hi=1.0, help="share of 100 Hz object measurements lost (passed as NaN)")
    episode_time: float = spec(1.3, lo=0.1, hi=10.0, help="s after the release (the gate's training episode)")
    hold_time: float = spec(0.2, lo=0.0, hi=5.0, help="s the grasp must hold at the end (the task's rule)")
    grasp_radius: float = spec(0.10, lo=0.0, lo_open=True, hi=1.0, help="m (the task's rule)")
    hold_speed: float = spec(0.3, lo=0.0, lo_open=True, hi=10.0, help="m/s (the task's rule)")

    def check(self):
        ratio = (1.0 / C.CONTROL_HZ) / self.servo_dt
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) % 2:
            return "servo_dt", "must divide the 10 ms between two 100 Hz samples (0.001, 0.002, 0.005, 0.01 s)"
        steps = self.latency_ms * 1e-3 / self.servo_dt
        if abs(steps - round(steps)) > 1e-6:
            return "latency_ms", f"must be a whole number of servo periods ({self.servo_dt * 1e3:g} ms)"
        return None


def delayed_reference(prev: dict, seg: dict, k: int, shift: int, servo_dt: float, dt: float) -> dict:
    """The reference at servo step ``k`` of a tick, followed ``shift`` servo periods late: this
    tick's segment ``seg`` from step ``shift`` on, the end of the previous tick's ``prev`` before
    (:func:`~warpcatch.system.controller.reference_at` of each)."""
    from warpcatch.system.controller import reference_at

    tau = (k - shift) * servo_dt
    return reference_at(seg, tau, dt) if k >= shift else reference_at(prev, dt + tau, dt)


class RobotLoop:
    """One object's scene on MuJoCo C with a generic servo; :meth:`throw` runs one episode."""

    def __init__(self, system, obj: str, cfg: RobotLoopConfig = RobotLoopConfig(), seed: int = 0):
        import mujoco

        from warpcatch.assets.objects import load_catalog
        from warpcatch.assets.robots import robot_scene_config
        from warpcatch.assets.scene import build_scene
        from warpcatch.tasks.catch import keypoint_sides

        if system.n != 1:
            raise WarpcatchError("eval robot: a CatchingSystem of one world")
        self.system, self.obj, self.cfg = system, obj, cfg
        dt = system.dt
        self.substeps = int(round(dt / cfg.servo_dt))  # RobotLoopConfig.check: a whole number, even
        self.sc = sc = build_scene((obj,), object_contacts=True, config=robot_scene_config(system.robot))
        m = self.m = sc.mjm  # build_scene returns a fresh model: ours to change
        m.opt.timestep = cfg.servo_dt
        # the robot's own gravity compensation on its bodies (the object falls)
        for b in range(1, m.nbody):  # every body but the world (the floor) and the object: the robot's
            if b != sc.object_body:
                m.body_gravcomp[b] = 1.0
        m.dof_damping[sc.object_dof: sc.object_dof + 6] = 0.0  # drag: ours, below
        self.d = mujoco.MjData(m)
        kp = m.actuator_gainprm[sc.arm_act, 0].astype(np.float64)
        kv = -m.actuator_biasprm[sc.arm_act, 2].astype(np.float64)
        self.vel_ff = kv / kp if cfg.feedforward else np.zeros_like(kp)
        # a robot whose servo is stiffer or softer than assumed: kp and kv scaled (position
        # actuators: force = kp ctrl - kp q - kv qd); the feed-forward's kv / kp is unchanged by it
        m.actuator_gainprm[sc.arm_act, 0] *= cfg.gain_scale
        m.actuator_biasprm[sc.arm_act, 1:3] *= cfg.gain_scale
        from warpcatch.geometry import quat_to_mat

        self.mass = float(m.body_mass[sc.object_body])
        self.inertia = m.body_inertia[sc.object_body].astype(np.float64)
        self.principal = quat_to_mat(m.body_iquat[sc.object_body].astype(np.float64)[None])[0]  # in the body frame
        self.obj_geoms = set(int(g) for g in sc.variant_geoms[0])
        self.robot_geoms = set(int(g) for g in sc.robot_geoms)
        self.kp_side = keypoint_sides(sc)
        self.kp_of_body = collections.defaultdict(list)
        for i, b in enumerate(sc.kp_bodies):
            self.kp_of_body[int(b)].append(i)
        cat = load_catalog()
        self.axis_local = cat.unit_axes([obj])[0]
        self.axis_span = cat.axis_spans([obj])[0]
        self.grasp_local = system.grasp_local
        self.hold_steps = int(round(cfg.hold_time / dt))
        self.rng = np.random.default_rng(seed)  # the dropouts
        self.ticks = int(round(cfg.episode_time / dt))

    # the physics ------------------------------------------------------------------------------
    def _drag(self) -> None:
        """Stokes drag on the object (the paper's linear damping on its linear and angular
        velocity: force -c m v at the centre of mass, torque -c I w about each principal axis)."""
        import mujoco

        sc, d = self.sc, self.d
        c_lin, c_ang = C.LINEAR_DAMPING_RATE, C.ANGULAR_DAMPING_RATE
        dof = sc.object_dof
        v = d.qvel[dof: dof + 3]  # world frame, of the body's origin
        w_local = d.qvel[dof + 3: dof + 6]  # body frame (free joint)
        r_i = self.principal
        tau_local = -c_ang * (r_i @ (self.inertia * (r_i.T @ w_local)))
        d.qfrc_applied[:] = 0.0
        force = -c_lin * self.mass * v
        torque = d.xmat[sc.object_body].reshape(3, 3) @ tau_local
        mujoco.mj_applyFT(self.m, d, force, torque, d.xipos[sc.object_body], sc.object_body, d.qfrc_applied)

    def _contacts(self):
        """(key-point links touching the object (16,), robot touching it, object on the floor)."""
        sc, d = self.sc, self.d
        kp = np.zeros(len(sc.kp_bodies), bool)
        robot = floor = False
        for i in range(d.ncon):
            g1, g2 = int(d.contact[i].geom1), int(d.contact[i].geom2)
            if g1 in self.obj_geoms:
                other = g2
            elif g2 in self.obj_geoms:
                other = g1
            else:
                continue
            if other == sc.floor_geom:
                floor = True
                continue
            b = int(self.m.geom_bodyid[other])
            if other in self.robot_geoms or b in self.kp_of_body:
                robot = True
            for k in self.kp_of_body.get(b, ()):
                kp[k] = True
        return kp, robot, floor

    # one episode -------------------------------------------------------------------------------
    def throw(self, throw: dict) -> dict:
        """One throw (``ThrowConfig.sample``'s keys, one row each): success, failure reason,
        when the hand switched, the largest arm joint speed and acceleration the reference asked for."""
        import mujoco

        from warpcatch.geometry import quat_to_mat
        from warpcatch.tasks.catch import FAILURES, failure_reason, hold_condition

        sc, d, m, system, cfg = self.sc, self.d, self.m, self.system, self.cfg
        mujoco.mj_resetData(m, d)
        d.qpos[:] = sc.start_qpos()
        q0 = sc.object_qpos
        d.qpos[q0: q0 + 3] = throw["pos"]
        d.qpos[q0 + 3: q0 + 7] = throw["quat"]
        dof = sc.object_dof
        d.qvel[dof: dof + 3] = throw["linvel"]
        d.qvel[dof + 3: dof + 6] = quat_to_mat(np.asarray(throw["quat"], np.float64)[None])[0].T @ throw["angvel"]
        mujoco.mj_forward(m, d)
        system.reset()
        hold = {"arm_q_ref": d.qpos[sc.arm_qpos].copy()[None], "arm_qd_ref": np.zeros((1, len(sc.arm_qpos))),
                "arm_qdd_target": np.zeros((1, len(sc.arm_qpos))), "arm_q_target": d.qpos[sc.arm_qpos].copy()[None],
                "arm_qd_target": np.zeros((1, len(sc.arm_qpos))), "finger_q_ref": sc.hand_open[None].astype(float),
                "finger_qd_target": np.zeros((1, len(sc.hand_qpos)))}
        queue = collections.deque([hold] * cfg.latency_ticks)
        prev_seg = hold  # the segment the servo followed last tick (its end covers a sub-tick delay)
        shift = int(round(cfg.latency_ms * 1e-3 / cfg.servo_dt))  # servo periods
        sub = self.substeps
        per_sample = int(round(sub / 2))  # 100 Hz samples: two per 50 Hz tick
        floor = touched_before = touched_after = two_sided = False
        hold_count, switch_tick = 0, -1
        peak_v = peak_a = peak_j = 0.0
        prev_acc = None
        t = 0.0
        def measure():  # a 100 Hz object pose, as a motion-capture system gives it
            pos, quat = d.qpos[q0: q0 + 3][None], d.qpos[q0 + 3: q0 + 7][None]
            if cfg.dropout and self.rng.random() < cfg.dropout:  # lost: what a driver passes on
                pos, quat = np.full((1, 3), np.nan), np.full((1, 4), np.nan)
            system.observe_object(pos, quat, t)

        for tick in range(self.ticks):
            # the tick: the newest measurements in (the pose now, as the training simulator's
            # samples end each 10 ms), the references out
            measure()
            # the hand's touch sensing (only for policies trained with it): the key-point links'
            # contacts with the object now
            touch = self._contacts()[0][None] if system.needs_touch else None
            out = system.act(d.qpos[sc.arm_qpos][None], d.qvel[sc.arm_dof][None], d.qpos[sc.hand_qpos][None], t,
                             touch=touch)
            if switch_tick < 0 and out["phase"][0]:
                switch_tick = tick
            peak_v = max(peak_v, float(np.max(np.abs(out["arm_qd_target"]) / system.vel_limit)))
            peak_a = max(peak_a, float(np.max(np.abs(out["arm_qdd_target"]) / system.acc_limit)))
            if prev_acc is not None:
                jerk = np.abs(out["arm_qdd_target"] - prev_acc) / system.dt
                peak_j = max(peak_j, float(np.max(jerk / system.jerk_limit)))
            prev_acc = out["arm_qdd_target"]
            queue.append(out)
            seg = queue.popleft()
            phase = int(out["phase"][0])
            for k in range(sub):
                if k and k % per_sample == 0:  # the sample 10 ms into the tick
                    measure()
                ref = delayed_reference(prev_seg, seg, k, shift, cfg.servo_dt, system.dt)
                d.ctrl[sc.arm_act] = ref["arm_q"][0] + self.vel_ff * ref["arm_qd"][0]
                d.ctrl[sc.hand_act] = ref["finger_q"][0]
                self._drag()
                mujoco.mj_step(m, d)
                t += cfg.servo_dt
            prev_seg = seg
            # the task's rule, once per tick
            kp, robot, on_floor = self._contacts()
            floor |= on_floor
            touched_before |= robot and phase == 0
            touched_after |= robot and phase == 1
            palm = sc.palm_site
            palm_pos = d.site_xpos[palm].copy()
            rot = d.site_xmat[palm].reshape(3, 3)
            vel6 = np.zeros(6)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, palm, vel6, 0)
            centre = palm_pos + rot @ self.grasp_local
            oq = d.qpos[q0 + 3: q0 + 7]
            axis = quat_to_mat(np.asarray(oq, np.float64)[None])[0] @ self.axis_local
            held, sides = hold_condition(kp[None], d.qpos[q0: q0 + 3][None], centre[None], d.qvel[dof: dof + 3][None],
                                         vel6[None, 3:], np.array([floor]), cfg.grasp_radius, cfg.hold_speed,
                                         kp_side=self.kp_side, palm_pos=palm_pos[None], palm_angvel=vel6[None, :3],
                                         obj_axis=axis[None],
                                         axis_span=self.axis_span[None])
            two_sided |= bool(sides[0] >= 2)
            hold_count = hold_count + 1 if held[0] else 0
        success = hold_count >= self.hold_steps
        f = failure_reason(np.array([success]), np.array([floor]), np.array([touched_before]),
                           np.array([hold_count > 0]), np.array([two_sided]), np.array([touched_after]))
        return {"success": bool(success), "failure": FAILURES[int(f[0])], "switch_tick": switch_tick,
                "dropouts": int(system.dropouts[0]),
                "peak_speed_share": peak_v, "peak_acc_share": peak_a, "peak_jerk_share": peak_j}


class RobotWorker:
    """One process's loops (``--shards``): the system and scene of each object it is given."""

    def __init__(self, cfg: dict, grasp=None, gate=None, robot=None):
        from warpcatch.configs import from_dict

        self.cfg = from_dict(RobotLoopConfig, cfg, source="eval robot")
        self.grasp, self.gate, self.robot = grasp, gate, robot

    def run(self, obj: str, throws: dict) -> list[dict]:
        from warpcatch.system.controller import CatchingSystem

        system = CatchingSystem.from_checkpoints(grasp=self.grasp, gate=self.gate, mode="gate", objects=obj,
                                                 robot=self.robot)
        loop = RobotLoop(system, obj, self.cfg, seed=zlib.crc32(obj.encode()))  # the dropouts: per object
        n = len(throws["pos"])
        return [loop.throw({key: np.asarray(v)[j] for key, v in throws.items()}) for j in range(n)]


def evaluate_robot(objects, trials: int, seed: int = EVAL_SEED, cfg: RobotLoopConfig = RobotLoopConfig(),
                   grasp=None, gate=None, progress: bool = False, shards: int = 1, robot=None) -> dict:
    """Success per object of the shipped (or given; ``robot``'s) system over ``trials`` throws each, on MuJoCo C;
    the objects spread over ``shards`` processes (the throws are drawn up front from ``seed``: the
    same throws for any number of shards)."""
    from tqdm import tqdm

    rng = np.random.default_rng(seed)
    throws = C.ThrowConfig().sample(rng, trials * len(objects))
    chunks = [(obj, {key: v[i * trials:(i + 1) * trials] for key, v in throws.items()})
              for i, obj in enumerate(objects)]
    per, fails_all = {}, collections.Counter()
    bar = tqdm(total=trials * len(objects), desc="eval robot", unit="throw", disable=not progress)
    t0 = time.time()
    peaks = {"speed": 0.0, "acc": 0.0, "jerk": 0.0}
    kw = {"cfg": dataclasses.asdict(cfg), "grasp": None if grasp is None else str(grasp),
          "gate": None if gate is None else str(gate), "robot": robot}
    results: dict = {}
    if shards <= 1:
        worker = RobotWorker(**kw)
        for obj, th in chunks:
            results[obj] = worker.run(obj, th)
            bar.update(trials)
    else:
        from warpcatch.sim.shards import ShardPool

        with ShardPool("warpcatch.evaluation.robot:RobotWorker", [kw] * min(shards, len(chunks))) as pool:
            for i in range(0, len(chunks), pool.nshard):
                batch = chunks[i:i + pool.nshard]
                outs = pool.call("run", per_shard=batch + [batch[-1]] * (pool.nshard - len(batch)))
                for (obj, _), res in zip(batch, outs):
                    results[obj] = res
                    bar.update(trials)
    for obj in objects:
        res = results[obj]
        for r in res:
            peaks["speed"] = max(peaks["speed"], r["peak_speed_share"])
            peaks["acc"] = max(peaks["acc"], r["peak_acc_share"])
            peaks["jerk"] = max(peaks["jerk"], r["peak_jerk_share"])
        fails = collections.Counter(r["failure"] for r in res if not r["success"])
        fails_all.update(fails)
        per[obj] = {"success_rate": float(np.mean([r["success"] for r in res])), "trials": trials,
                    "failures": dict(fails)}
    bar.close()
    return {"objects": list(objects), "trials_per_object": trials, "seed": seed, "config": dataclasses.asdict(cfg),
            "success_rate": float(np.mean([p["success_rate"] for p in per.values()])), "per_object": per,
            "failures": dict(fails_all), "peak_reference_speed_share": peaks["speed"],
            "peak_reference_acc_share": peaks["acc"], "peak_reference_jerk_share": peaks["jerk"],
            "wall_time_s": round(time.time() - t0, 1)}


# --- CLI ------------------------------------------------------------------------------------
ROBOT_FLAGS = ("servo_dt", "latency_ticks", "latency_ms", "feedforward", "gain_scale", "dropout", "episode_time")


def add_robot_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.assets.objects import add_catalog_argument
    from warpcatch.configs import SEED_MAX, add_flags, int_flag

    p.description = ("The shipped catching system in a closed loop on plain MuJoCo C through its robot-facing "
                     "outputs only (joint references; a generic PD + velocity feed-forward servo), per object "
                     "with the catching task's success rule (docs/robot.md).")
    p.add_argument("--objects", default="train",
                   help="train, test, family, all, or a comma-separated list (default train)")
    add_catalog_argument(p)
    p.add_argument("--trials", type=int_flag(1, 100_000), default=20, help="throws per object (default 20)")
    p.add_argument("--seed", type=int_flag(0, SEED_MAX), default=EVAL_SEED, help=f"throw seed (default {EVAL_SEED})")
    add_flags(p, RobotLoopConfig, ROBOT_FLAGS, prefix="robot")
    p.add_argument("--shards", type=int_flag(1, 64), default=2, help="processes, objects spread over them (default 2)")
    p.add_argument("--grasp", default=None, help="grasping policy (default the shipped one)")
    p.add_argument("--gate", default=None, help="gating network (default the shipped one)")
    from warpcatch.assets.robots import add_robot_argument

    add_robot_argument(p, "the robot whose shipped system runs (checkpoints/NAME for a robot other than the default)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def robot_main(args) -> int:
    from warpcatch.assets.objects import load_catalog
    from warpcatch.configs import flag_layer, resolve
    from warpcatch.io_util import json_text

    cfg = resolve(RobotLoopConfig, layers=[flag_layer(args, RobotLoopConfig, ROBOT_FLAGS, prefix="robot")])
    objects = load_catalog().select(args.objects)
    res = evaluate_robot(objects, args.trials, args.seed, cfg, grasp=args.grasp, gate=args.gate,
                         progress=not args.json, shards=args.shards, robot=args.robot)
    if args.json:
        print(json_text(res, indent=None))
        return 0
    print(f"eval robot (MuJoCo C, generic servo, latency {cfg.latency_ticks} tick(s) + {cfg.latency_ms:g} ms): success "
          f"{100 * res['success_rate']:.1f} % over {len(objects)} object(s) x {args.trials} throws, "
          f"{res['wall_time_s']:.0f} s; failures {res['failures']}")
    for name, r in res["per_object"].items():
        print(f"  {name:14s} {100 * r['success_rate']:5.1f} %  {r['failures']}")
    print(f"  reference: peak speed {res['peak_reference_speed_share']:.2f} of the limit, peak acceleration "
          f"{res['peak_reference_acc_share']:.2f} and jerk {res['peak_reference_jerk_share']:.2f} of the spec's")
    return 0
