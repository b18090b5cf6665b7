"""``warpcatch bench sim``: simulator speed, as ratios against references measured in the same run;
``warpcatch bench catch``: the catching task's control step by part (:func:`run_catch_bench`);
``warpcatch bench catchability``: the catchability ceiling (:mod:`warpcatch.analysis.catchability`).

Everything runs on the project's own catching scene (arm-hand + training cylinder + floor),
with the same timestep and contact settings:

* MuJoCo Warp on Warp's cpu device, one shard (physics only, and the full task step:
  IK, physics, state kernels, reward kernels, masked resets), and one shard per core;
* MuJoCo C through ``mujoco.rollout`` on 1 and 2 threads (physics only);
* PyBullet on the same URDF and object, when pybullet is installed (physics only).

Throughput is world-steps/s (physics steps × worlds per second); the task figure is also
given as control-steps/s (50 Hz steps × worlds per second).
"""

from __future__ import annotations

import dataclasses
import os
import time

import numpy as np

from warpcatch import config as C
from warpcatch.configs import Config, add_flags, flag_layer, resolve, spec


@dataclasses.dataclass(frozen=True)
class BenchConfig(Config):
    nworld: int = spec(256, lo=1, hi=65536, help="worlds per shard")
    seconds: float = spec(5.0, lo=0.0, lo_open=True, hi=3600.0, help="measuring time per figure, s")
    shards: int = spec(os.cpu_count() or 1, lo=1, hi=64, help="processes for the sharded figure")
    object: str = spec("cylinder0", help="catalog object thrown in the benchmark scene")


FLAGS = ("nworld", "seconds", "shards", "object")


CATCH_FLAGS = ("throws", "seed", "robot", "start", "objects", "ik_seeds", "reaction_time", "min_x")


def add_arguments(p) -> None:
    from warpcatch.assets.objects import add_catalog_argument

    sub = p.add_subparsers(dest="what", required=True, metavar="WHAT",
                           help="sim (simulator speed), predictor (rollout time) or catchability (the share of "
                           "throws the arm could catch)")
    s = sub.add_parser("sim", help="simulator speed, as ratios against references measured in the same run")
    add_flags(s, BenchConfig, FLAGS, prefix="bench")
    s.add_argument("--no-pybullet", action="store_true")
    s.add_argument("--profile", action="store_true",
                   help="also report ms per physics step by stage and ms per control step by part")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    add_catalog_argument(s)
    from warpcatch.assets.robots import add_robot_argument

    add_robot_argument(s)
    from pathlib import Path

    from warpcatch.analysis.catchability import CatchabilityConfig

    k = sub.add_parser("catch", help="the catching task's control step split into simulator, predictor, quality "
                       "network and policies, and control-steps/s over the shards")
    k.add_argument("--nworld", type=_int_flag(), default=512, help="worlds (default 512)")
    k.add_argument("--steps", type=_int_flag(), default=40, help="control steps measured (default 40)")
    k.add_argument("--shards", type=_int_flag(), default=os.cpu_count() or 1, help="processes for the sharded figure")
    k.add_argument("--seconds", type=float, default=10.0, help="measuring time of the sharded figure, s")
    k.add_argument("--checkpoint", default=None, help="grasping policy (default the shipped one; random actions "
                   "when there is none)")
    k.add_argument("--predictor", type=Path, default=None,
                   help="object state predictor checkpoint, window or stream mode (default the task's, the shipped "
                   "window model checkpoints/predictor; the stream model: checkpoints/predictor_stream)")
    k.add_argument("--predict-every", type=_int_flag(), default=None,
                   help="control steps between a world's predictions (default the grasp recipe's or policy's)")
    k.add_argument("--no-sharded", action="store_true", help="skip the sharded control-steps/s figure")
    k.add_argument("--profile", action="store_true",
                   help="also time one physics step by MuJoCo Warp stage after the measured steps (the objects in "
                        "flight or in the hand: contacts, the solver's real load), as bench sim --profile")
    k.add_argument("--latency", type=_int_flag(0), default=0, metavar="TICKS",
                   help="also time TICKS ticks of the one-world CatchingSystem (gate mode, the same predictor, "
                   "--predict-every or else 1: python -m warpcatch.system.controller); default 0: not")
    k.add_argument("--objects", default=None,
                   help="thrown objects: train, test, family, all or names (default the policy's training objects)")
    k.add_argument("--json", action="store_true", help="print one JSON object")
    add_predictor_arguments(sub.add_parser("predictor", help="rollout time of a (stream) predictor against the "
                                           "shipped window predictor, same run, one thread"))
    c = sub.add_parser("catchability", help="per object, the share of the paper's throws that some point of the "
                       "flight admits a pre-catch pose the arm reaches in time (docs/catchability.md)")
    add_flags(c, CatchabilityConfig, CATCH_FLAGS, prefix="catch")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    add_catalog_argument(c)


def add_predictor_arguments(p) -> None:
    """``warpcatch bench predictor`` (:func:`warpcatch.learn.predictor.bench_main`; torch is
    imported only when it runs)."""
    from pathlib import Path

    from warpcatch.configs import int_flag
    from warpcatch.paths import shipped_checkpoint

    p.add_argument("--checkpoint", type=Path, default=shipped_checkpoint("predictor_stream"),
                   help="the model timed (default checkpoints/predictor_stream)")
    p.add_argument("--reference", type=Path, default=shipped_checkpoint("predictor"),
                   help="the model it is compared with (default checkpoints/predictor)")
    p.add_argument("--nworld", type=int_flag(1, 65536), default=256)
    p.add_argument("--horizon", type=int_flag(1, 10_000), default=50, help="records rolled out (default 50)")
    p.add_argument("--rounds", type=int_flag(1, 10_000), default=15, help="timed rounds (default 15)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


class BenchWorker:
    """One simulator shard running the benchmark loops (also used in-process)."""

    def __init__(self, nworld: int, obj: str, seed: int = 0, self_collision: bool = True, robot: str | None = None):
        from warpcatch.assets.robots import robot_scene_config
        from warpcatch.sim.simulator import SimConfig, Simulator

        self.robot = robot
        self.sim = Simulator(SimConfig(nworld=nworld, objects=(obj,), seed=seed, on_overflow="reset",
                                       scene=robot_scene_config(robot, self_collision=self_collision)))
        self.rng = np.random.default_rng(seed)
        self._reward = None

    def _physics(self):
        """Physics only: CONTROL_DECIMATION mujoco_warp steps, captured."""
        self.sim.physics_step()

    def _task_step(self, t: np.ndarray, parts: dict | None = None):
        """The full task step as an RL loop runs it: action in, reward and resets out.

        ``parts`` accumulates seconds spent in the captured control step (``graph``: IK,
        physics, state kernels, fault check), the masked reset (``reset``) and the rest on
        the host (``host``: actions, reward kernel and read-back, done logic).
        """
        sim = self.sim
        c0 = time.perf_counter()
        twist = self.rng.normal(0.0, 0.3, size=(sim.nworld, 6)).astype(np.float32)
        sim.set_twist(twist)
        c1 = time.perf_counter()
        sim.step()
        c2 = time.perf_counter()
        from warpcatch.tasks.common import RewardBuffers, grasp_reward_batch

        if self._reward is None:
            self._reward = RewardBuffers(sim.nworld, sim.device)
        r = grasp_reward_batch(sim, self._reward).numpy()
        v = sim.views
        t += sim.control_dt
        done = (v["floor_contact"] != 0) | (t > 1.0) | (v["obj_pos"][:, 0] < -0.5)
        c3 = time.perf_counter()
        if done.any():
            sim.reset(done)
            t[done] = 0.0
        c4 = time.perf_counter()
        if parts is not None:
            parts["host"] += (c1 - c0) + (c3 - c2)
            parts["graph"] += c2 - c1
            parts["reset"] += c4 - c3
        return r

    def warmup(self) -> None:
        self.sim.reset()
        self._physics()
        t = np.zeros(self.sim.nworld)
        self._task_step(t)
        self.sim.reset()

    def run_physics(self, seconds: float) -> dict:
        self.sim.reset()
        n = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            self._physics()
            n += 1
            if n % 25 == 0:  # keep throws in flight (reset outside the timed graph is rare)
                self.sim.reset()
        dt = time.perf_counter() - t0
        steps = n * self.sim.cfg.decimation
        return {"world_steps_per_s": steps * self.sim.nworld / dt, "seconds": dt}

    def run_task(self, seconds: float) -> dict:
        self.sim.reset()
        t = np.zeros(self.sim.nworld)
        n = 0
        parts = {"graph": 0.0, "reset": 0.0, "host": 0.0}
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            self._task_step(t, parts)
            n += 1
        dt = time.perf_counter() - t0
        nw = self.sim.nworld
        return {
            "control_steps_per_s": n * nw / dt,
            "world_steps_per_s": n * self.sim.cfg.decimation * nw / dt,
            "seconds": dt,
            "ms_per_control_step": {k: v / n * 1e3 for k, v in parts.items()},
            # share of worlds whose constraint solver stopped at its iteration limit, per control step
            "solver_limit_world_share": self.sim.stats["solver_limit_worlds"] / max(self.sim.stats["steps"] * nw, 1),
        }

    def profile(self, reps: int = 50) -> dict:
        from warpcatch.sim.profile import physics_stage_profile

        self.sim.reset()
        return physics_stage_profile(self.sim, reps)

    def joint_speed(self) -> dict:
        """The peak speed each arm joint reaches under a full joint-velocity command (one world
        per joint, towards its farther range end, 0.6 s), as a fraction of its published limit."""
        from warpcatch.sim.simulator import SimConfig, Simulator

        narm = len(self.sim.scene.arm_joints)
        sim = Simulator(SimConfig(nworld=narm, objects=self.sim.cfg.objects, object_contacts=False,
                                  scene=self.sim.cfg.scene))
        lo, hi, q0, lim = sim.arm_lo, sim.arm_hi, sim.scene.arm_start, sim.arm_vel_limit
        sign = np.where(hi - q0 > q0 - lo, 1.0, -1.0)
        cmd = np.diag(sign * lim * 2.0).astype(np.float32)  # more than the limit: the limits must cut it
        sim.reset(hold=True)
        sim.set_joint_velocity(cmd)
        for _ in range(int(round(0.6 / sim.control_dt))):
            sim.step()
        peak = sim.views["arm_peak_qd"][np.arange(narm), np.arange(narm)]
        return {"joint_speed_fraction": (peak / lim).tolist(), "velocity_limit": lim.tolist(),
                "commanded_share": sim.cfg.arm_speed_share}


def mujoco_c_rollout(scene, nworld: int, nthread: int, seconds: float, seed: int = 0) -> dict:
    """MuJoCo C physics through mujoco.rollout (threads over worlds)."""
    import mujoco
    from mujoco import rollout

    from warpcatch.sim.simulator import start_state_batch

    init = start_state_batch(scene, nworld, seed)
    mjm = scene.mjm
    nstep = 50
    datas = [mujoco.MjData(mjm) for _ in range(max(1, nthread))]
    ctrl = np.tile(datas[0].ctrl, (nworld, nstep, 1))
    mujoco.mj_forward(mjm, datas[0])
    with rollout.Rollout(nthread=nthread if nthread > 1 else 0) as r:
        r.rollout(mjm, datas, init, ctrl, nstep=nstep)  # warm
        n = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            r.rollout(mjm, datas, init, ctrl, nstep=nstep)
            n += 1
        dt = time.perf_counter() - t0
    return {"world_steps_per_s": n * nstep * nworld / dt, "seconds": dt, "threads": nthread}


def pybullet_physics(obj: str, seconds: float, robot: str | None = None) -> dict:
    """PyBullet on the same URDF and a cylinder of the same size, 2 ms step, one world."""
    import pybullet as pb

    from warpcatch.assets.objects import load_catalog
    from warpcatch.assets.robots import resolve_robot
    from warpcatch.assets.spec import load_spec

    rob = resolve_robot(robot)
    spec = load_spec(rob.spec)
    cid = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(*C.GRAVITY, physicsClientId=cid)
        pb.setTimeStep(C.PHYSICS_DT, physicsClientId=cid)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
        pb.createMultiBody(0, plane, physicsClientId=cid)
        robot = pb.loadURDF(str(rob.urdf), useFixedBase=True, physicsClientId=cid)
        ospec = load_catalog()[obj]
        r = ospec.bounding_radius()
        part = ospec.parts[0]
        if part.type == "cylinder":
            shape = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=part.size[0], height=2 * part.size[1],
                                            physicsClientId=cid)
        else:
            shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=r, physicsClientId=cid)
        body = pb.createMultiBody(C.OBJECT_MASS, shape, basePosition=[2.75, -0.5, 0.8], physicsClientId=cid)
        pb.changeDynamics(body, -1, linearDamping=0.04, angularDamping=0.04, physicsClientId=cid)
        name2j = {pb.getJointInfo(robot, j, physicsClientId=cid)[1].decode(): j
                  for j in range(pb.getNumJoints(robot, physicsClientId=cid))}
        joints = [name2j[n] for n in (*spec.arm.joints, *spec.hand.joints)]
        targets = [*spec.arm.pose, *spec.hand.pose]
        for j, q in zip(joints, targets):
            pb.resetJointState(robot, j, q, physicsClientId=cid)
        pb.setJointMotorControlArray(robot, joints, pb.POSITION_CONTROL, targetPositions=targets, physicsClientId=cid)
        n = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            if n % 500 == 0:
                pb.resetBasePositionAndOrientation(body, [2.75, -0.5, 0.8], [0, 0, 0, 1], physicsClientId=cid)
                pb.resetBaseVelocity(body, [-4.5, 0, 3.0], [0, 5, 0], physicsClientId=cid)
            pb.stepSimulation(physicsClientId=cid)
            n += 1
        dt = time.perf_counter() - t0
    finally:
        pb.disconnect(cid)
    return {"world_steps_per_s": n / dt, "seconds": dt, "worlds": 1}


def run_sim_bench(nworld: int, seconds: float, shards: int, obj: str, pybullet: bool = True, log=print,
                  profile: bool = False, robot: str | None = None) -> dict:
    from warpcatch.sim.shards import ShardPool

    res: dict = {"nworld_per_shard": nworld, "shards": shards, "object": obj, "seconds_per_figure": seconds,
                 "cpu_count": os.cpu_count(), "timestep_s": C.PHYSICS_DT, "decimation": C.CONTROL_DECIMATION}
    log("building one shard (first run compiles Warp kernels) ...")
    w = BenchWorker(nworld, obj, robot=robot)
    w.warmup()
    res["warp_1shard_physics"] = w.run_physics(seconds)
    log(f"  warp cpu, 1 shard, physics   {res['warp_1shard_physics']['world_steps_per_s']:10.0f} world-steps/s")
    res["warp_1shard_task"] = w.run_task(seconds)
    log(f"  warp cpu, 1 shard, task step {res['warp_1shard_task']['world_steps_per_s']:10.0f} world-steps/s "
        f"({res['warp_1shard_task']['control_steps_per_s']:.0f} control-steps/s)")
    res.update(w.joint_speed())
    # what the robot's self-collision pairs cost: the same physics without them
    w_ns = BenchWorker(nworld, obj, self_collision=False, robot=robot)
    w_ns.warmup()
    res["warp_1shard_physics_no_self_collision"] = w_ns.run_physics(seconds)
    del w_ns
    res["self_collision_cost_fraction"] = (res["warp_1shard_physics_no_self_collision"]["world_steps_per_s"]
                                           / res["warp_1shard_physics"]["world_steps_per_s"] - 1.0)
    log(f"  self-collision costs {100 * res['self_collision_cost_fraction']:.1f} % of the physics")
    log("  peak arm joint speed / limit under a full command: "
        + " ".join(f"{x:.3f}" for x in res["joint_speed_fraction"]))
    if profile:
        res["profile"] = w.profile()
        res["profile"]["ms_per_control_step"] = res["warp_1shard_task"]["ms_per_control_step"]
    scene = w.sim.scene
    del w
    log(f"starting {shards} shard process(es) ...")
    with ShardPool("warpcatch.bench:BenchWorker",
                   [{"nworld": nworld, "obj": obj, "seed": i, "robot": robot} for i in range(shards)]) as pool:
        pool.call("warmup")
        phys = pool.call("run_physics", seconds)
        task = pool.call("run_task", seconds)
    res["warp_sharded_physics"] = {"world_steps_per_s": sum(r["world_steps_per_s"] for r in phys)}
    res["warp_sharded_task"] = {
        "world_steps_per_s": sum(r["world_steps_per_s"] for r in task),
        "control_steps_per_s": sum(r["control_steps_per_s"] for r in task),
    }
    log(f"  warp cpu, {shards} shards, physics   "
        f"{res['warp_sharded_physics']['world_steps_per_s']:10.0f} world-steps/s")
    log(f"  warp cpu, {shards} shards, task step {res['warp_sharded_task']['world_steps_per_s']:10.0f} world-steps/s")
    for nt in (1, 2):
        r = mujoco_c_rollout(scene, nworld, nt, seconds)
        res[f"mujoco_c_{nt}thread"] = r
        log(f"  mujoco C rollout, {nt} thread(s) {r['world_steps_per_s']:10.0f} world-steps/s")
    if pybullet:
        try:
            r = pybullet_physics(obj, seconds, robot)
            res["pybullet"] = r
            log(f"  pybullet, 1 world            {r['world_steps_per_s']:10.0f} world-steps/s")
        except ImportError as e:
            res["pybullet"] = {"skipped": f"pybullet not installed ({e})"}
    p1 = res["warp_1shard_physics"]["world_steps_per_s"]
    t1 = res["warp_1shard_task"]["world_steps_per_s"]
    ts = res["warp_sharded_task"]["world_steps_per_s"]
    res["task_overhead_fraction"] = p1 / t1 - 1.0  # extra time of the task's own work, relative to physics
    res["ratio_sharded_to_one_shard"] = ts / t1
    res["ratio_sharded_physics_to_one_shard"] = res["warp_sharded_physics"]["world_steps_per_s"] / p1
    res["ratio_warp_to_mujoco_c_2threads"] = ts / res["mujoco_c_2thread"]["world_steps_per_s"]
    res["ratio_warp_to_mujoco_c_1thread"] = ts / res["mujoco_c_1thread"]["world_steps_per_s"]
    if "world_steps_per_s" in res.get("pybullet", {}):
        res["ratio_warp_to_pybullet"] = ts / res["pybullet"]["world_steps_per_s"]
    return res


def _int_flag(lo: int = 1):
    from warpcatch.configs import int_flag

    return int_flag(lo, 1_000_000)


def run_catch_bench(nworld: int, steps: int, shards: int, seconds: float, checkpoint=None, log=print,
                    predictor=None, predict_every: int | None = None, sharded: bool = True,
                    latency_ticks: int = 0, profile: bool = False, objects=None) -> dict:
    """ms per control step of the catching task by part (one process, one thread), then
    control-steps/s of the sharded VecEnv with the policy acting (world-steps at 50 Hz).

    ``predictor``: the predictor checkpoint (window or stream mode; None: the task's, the shipped
    window model); ``predict_every``: overrides the recipe's (or the policy's) value;
    ``sharded=False`` skips the sharded figure; ``latency_ticks`` > 0 also times that many
    ticks of the one-world :class:`~warpcatch.system.controller.CatchingSystem` (gate mode,
    the same predictor, ``predict_every`` or else 1). ``profile``: after the measured steps (by
    then the objects are near or in the hands, so contacts load the solver), one physics step
    timed by stage (:func:`warpcatch.sim.profile.physics_stage_profile`)."""
    import torch

    from warpcatch.learn.recipes import get_recipe
    from warpcatch.paths import shipped_checkpoint
    from warpcatch.tasks.registry import make_task

    torch.set_num_threads(1)
    from warpcatch.evaluation.table1 import without_scenario

    opts = without_scenario(get_recipe("grasp").task_options(), ("switch_time",))  # exact observations
    path = checkpoint or shipped_checkpoint("grasp")
    policy = None
    from pathlib import Path

    if checkpoint or (Path(path) / "model.pt").is_file():
        from warpcatch.policies import load_policy

        policy = load_policy(path)
        # the policy's episode with exact observations (a noise its training mixed in is Table I's to measure)
        opts = without_scenario(policy.extra.get("task_config") or opts, ("switch_time",))
    if predictor is not None:
        from warpcatch.nets.predictor import Predictor

        Predictor.load(predictor)  # a missing or broken checkpoint fails now, in one line
        opts["predictor_checkpoint"] = str(predictor)
    if predict_every is not None:
        opts["predict_every"] = int(predict_every)
    if objects is not None:  # e.g. the generated family: what more object variants cost
        opts["objects"] = tuple(objects)
    rng = np.random.default_rng(0)
    log(f"catch bench: {nworld} worlds in one process, {steps} control steps, "
        f"{'policy ' + str(policy.path) if policy else 'random actions (no grasping policy)'}")
    task = make_task("catch", nworld, seed=0, **opts)
    act = (lambda o: policy(o)) if policy is not None else (
        lambda o: rng.uniform(-1, 1, (len(o), task.act_dim)).astype(np.float32))
    log(f"  predictor {task.predictor.checkpoint_path} ({task.predictor.mode} mode), predict_every "
        f"{task.cfg.predict_every}")
    obs = task.reset()
    for _ in range(5):
        obs = task.step(act(obs)).obs
    if task.selector.stream is not None:  # TorchScript compiles the rollout loop in its first calls: not a step's cost
        st = task.predictor.stream(nworld)
        for _ in range(3):
            st.predict_trajectory(task.cfg.horizon, task.cfg.stop_x)
    for d in (task.timings, task.selector.timings):
        for key in d:
            d[key] = 0.0
    t_pol = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        a = time.perf_counter()
        u = act(obs)
        t_pol += time.perf_counter() - a
        obs = task.step(u).obs
    total = time.perf_counter() - t0
    per = lambda x: 1e3 * x / steps  # noqa: E731
    parts = {"simulator": per(task.timings["sim_s"]), "predictor": per(task.selector.timings["predictor_s"]),
             "quality_network": per(task.selector.timings["quality_s"]),
             "policies": per(task.timings["reach_policy_s"] + t_pol)}
    parts["other_host"] = per(total) - sum(parts.values())
    stage_profile = None
    if profile:
        from warpcatch.sim.profile import physics_stage_profile

        contacts = int(task.sim.d.nacon.numpy()[0])
        stage_profile = physics_stage_profile(task.sim, reps=20) | {"contacts": contacts}
        log(f"  one physics step by stage ({contacts} contacts in {nworld} worlds): "
            + ", ".join(f"{k} {v:.2f}" for k, v in stage_profile["stages_ms"].items()) + " ms")
    task.close()
    res = {"nworld": nworld, "steps": steps, "policy": str(policy.path) if policy else None, "task_options": opts,
           "predictor": str(task.predictor.checkpoint_path), "predictor_mode": task.predictor.mode,
           "predict_every": task.cfg.predict_every,
           "ms_per_control_step": per(total), "ms_per_control_step_parts": parts,
           "predictor_quality_share": (parts["predictor"] + parts["quality_network"]) / per(total)}
    if stage_profile is not None:
        res["physics_stage_profile"] = stage_profile
    log(f"  {res['ms_per_control_step']:.1f} ms per control step: " +
        ", ".join(f"{k} {v:.1f}" for k, v in parts.items()))
    if latency_ticks:
        from warpcatch.system.controller import measure_latency, shipped_system

        pe = 1 if predict_every is None else int(predict_every)
        system, standins = shipped_system("gate", predictor=predictor, predict_every=pe)
        lat = measure_latency(system, int(latency_ticks))
        res["controller_latency"] = lat | {"mode": "gate", "predict_every": pe, "standins": standins,
                                           "predictor_mode": system.selector.mode}
        log(f"  CatchingSystem, one world, gate mode, predict_every {pe}: median {lat['median_ms']:.2f} ms, "
            f"p99 {lat['p99_ms']:.2f} ms per tick (predictor {lat['predictor_ms']:.2f} ms)")
        stream = getattr(system.selector, "stream", None)
        kin = system.palm_kinematics
        if (stream is not None and stream._uses_compiled(1)) or kin.compiled:
            # the reference, same run: the predictor's torch loop, the numpy chain walk, the torch scorer
            before = system.set_loops("torch")
            try:
                ref = measure_latency(system, int(latency_ticks))
            finally:
                system.set_loops(before)
            res["controller_latency_torch_loop"] = ref
            res["controller_latency"]["torch_loop_over_this_median"] = ref["median_ms"] / lat["median_ms"]
            log(f"  ... with the predictor's torch loop, the numpy kinematics and the torch scorer instead: median "
                f"{ref['median_ms']:.2f} ms, p99 {ref['p99_ms']:.2f} ms (predictor {ref['predictor_ms']:.2f} ms, fk "
                f"{ref['fk_ms']:.2f} ms): {ref['median_ms'] / lat['median_ms']:.2f}x the compiled loops' median")
        # the same with Table I's noise-15 estimator on the measurements (adding the noise itself)
        from warpcatch.evaluation.table1 import SCENARIOS
        from warpcatch.system.observer import ESTIMATOR_KEYS

        est = {k: v for k, v in SCENARIOS["noise-15"][1].items() if k in ESTIMATOR_KEYS}
        system, _ = shipped_system("gate", predictor=predictor, predict_every=pe, estimator=est, add_noise=True)
        lat = measure_latency(system, int(latency_ticks))
        res["controller_latency_estimator"] = lat | {"estimator": est}
        log(f"  ... with the noise-15 estimator: median {lat['median_ms']:.2f} ms, p99 {lat['p99_ms']:.2f} ms "
            f"(estimator {lat['estimator_ms']:.2f} ms)")
    if not sharded:
        return res
    from warpcatch.vec_env import make_vec_env

    venv = make_vec_env("catch", nworld, seed=0, shards=shards, **opts)
    try:
        obs = venv.reset()
        for _ in range(3):
            obs, *_ = venv.step(act(obs))
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            obs, *_ = venv.step(act(obs))
            n += 1
        dt = time.perf_counter() - t0
    finally:
        venv.close()
    res["sharded"] = {"shards": shards, "control_steps_per_s": n * nworld / dt, "seconds": dt}
    log(f"  sharded over {shards}: {res['sharded']['control_steps_per_s']:.0f} control-steps/s")
    return res


def catchability_main(args) -> int:
    from warpcatch.analysis.catchability import CatchabilityConfig, catchability, shipped_start
    from warpcatch.assets.objects import load_catalog
    from warpcatch.io_util import json_text

    cc = resolve(CatchabilityConfig, layers=[flag_layer(args, CatchabilityConfig, CATCH_FLAGS, prefix="catch")])
    if cc.objects:
        load_catalog().check_names(cc.objects, "--objects")
    log = (lambda *a, **k: None) if args.json else print
    if not args.json:
        print(f"catchability ceiling: {cc.throws} throws per object, seed {cc.seed}, robot {cc.robot}, start "
              + ",".join(f"{x:.4f}" for x in (cc.start or shipped_start(cc.robot))))
    res = catchability(cc, log=log)
    if args.json:
        print(json_text(res, indent=None))
        return 0
    ch = res["start_checks"]
    print(f"start pose: manipulability {ch['manipulability']:.3f}, joint margin {ch['joint_margin']:.3f} rad, "
          f"hand {ch['hand_height']:.3f} m high, palm x {ch['palm_x']:.3f} m, palm normal . x "
          f"{ch['palm_normal_x']:.3f}, self-contacts {ch['self_contacts']}")
    if res["training_mean"] is not None:
        print(f"mean over the training objects ({', '.join(res['training_objects'])}): {res['training_mean']:.3f}")
    print(f"{res['seconds']:.1f} s")
    return 0


def main(args) -> int:
    from warpcatch.assets.objects import load_catalog
    from warpcatch.io_util import json_text

    if args.what == "catchability":
        return catchability_main(args)
    if args.what == "catch":
        log = (lambda *a, **k: None) if args.json else print
        res = run_catch_bench(args.nworld, args.steps, args.shards, args.seconds, args.checkpoint, log=log,
                              predictor=args.predictor, predict_every=args.predict_every,
                              sharded=not args.no_sharded, latency_ticks=args.latency,
                              profile=args.profile,
                              objects=None if args.objects is None else load_catalog().select(args.objects))
        if args.json:
            print(json_text(res, indent=None))
        return 0
    if args.what == "predictor":
        from warpcatch.learn.predictor import bench_main

        return bench_main(args)
    bc = resolve(BenchConfig, layers=[flag_layer(args, BenchConfig, FLAGS, prefix="bench")])
    load_catalog().check_names([bc.object], "--object")
    log = (lambda *a, **k: None) if args.json else print
    res = run_sim_bench(bc.nworld, bc.seconds, bc.shards, bc.object, pybullet=not args.no_pybullet, log=log,
                        profile=args.profile, robot=args.robot)
    from warpcatch.assets.robots import DEFAULT_ROBOT

    res["robot"] = args.robot or DEFAULT_ROBOT
    if args.json:
        print(json_text(res, indent=None))
        return 0
    print("ratios (same run):")
    for k in ("task_overhead_fraction", "self_collision_cost_fraction", "ratio_sharded_to_one_shard",
              "ratio_sharded_physics_to_one_shard",
              "ratio_warp_to_mujoco_c_2threads", "ratio_warp_to_mujoco_c_1thread", "ratio_warp_to_pybullet"):
        if k in res:
            print(f"  {k:38s} {res[k]:.3f}")
    if "profile" in res:
        pr = res["profile"]
        print(f"profile, {pr['nworld']} worlds: {pr['ms_per_physics_step']:.2f} ms per captured physics step "
              f"(stages one by one: {pr['stages_sum_ms']:.2f} ms)")
        for k, v in pr["stages_ms"].items():
            print(f"  {k:14s} {v:6.3f} ms  {100 * pr['stages_share'][k]:5.1f} %")
        print("  per control step: " + ", ".join(f"{k} {v:.2f} ms" for k, v in pr["ms_per_control_step"].items()))
    return 0
