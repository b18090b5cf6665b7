#!/usr/bin/env python
"""Static-hand catch probe: how much of catching is the hand's pose at arrival?

No policy moves the arm. The arm is held at a pose; each object is thrown so that it arrives
at the open hand's grasp centre (the key-point median) after ``--flight`` seconds with the
velocity of a typical throw of the paper's ranges at the robot (``--arrival-velocity``), give
or take ``--offset`` per axis in position and 0.3 m/s per axis in velocity, spinning up to
5 rad/s; the fingers close to the end of their range once the object is within 0.2 m of the
grasp centre (the grasp recipe's prior). A throw counts as caught by the catching task's rule
(:func:`warpcatch.tasks.catch.hold_condition` for the last 0.2 s of ``--time``).

Poses compared: the start configuration (as the reaching policy starts and often still is),
and poses whose palm normal faces the arrival velocity, tilted up by ``--tilts`` (the normal
is -v_hat + k z, normalised), fingers pointing as far up, down or sideways as that allows
(``--fingers``), solved by the arm's DLS IK at the start pose's grasp centre.

    python tools/static_catch.py --objects ball,cylinder0 --throws 64

Measured with it (docs/catch.md): a ball facing the arrival velocity is caught 0.81-0.83 of 64
throws (0.53-0.55 with the scene's earlier friction 0.5) against 0.11 at the start pose (palm
normal horizontal), cylinder0 0.28-0.39 against 0.13; the catching task's reaching policy
leaves the palm a median 11 deg (ball) and 30 deg (cylinders, whose approach vector is
orthogonal to their axis, paper III-C) off the incoming direction.
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", default="ball,cylinder0", help="comma-separated catalog names")
    ap.add_argument("--throws", type=int, default=64, help="throws per pose and object (worlds)")
    ap.add_argument("--tilts", default="0,0.3,0.6", help="upward tilts k of the palm normal (comma-separated)")
    ap.add_argument("--arrival-velocity", default="-4.5,0,-2.9", help="m/s at the hand (vx,vy,vz)")
    ap.add_argument("--flight", type=float, default=0.3, help="s from release to arrival")
    ap.add_argument("--offset", type=float, default=0.03, help="m, uniform per axis around the grasp centre")
    ap.add_argument("--time", type=float, default=0.8, help="s simulated")
    ap.add_argument("--fingers", default="up", help="where the fingers point, comma-separated: up, down, side "
                    "(as far as the palm normal allows)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    pointing = {"up": (0.0, 0.0, 1.0), "down": (0.0, 0.0, -1.0), "side": (0.0, 1.0, 0.0)}
    if not set(a.fingers.split(",")) <= set(pointing):
        ap.error(f"--fingers: comma-separated {', '.join(pointing)}, not {a.fingers!r}")

    from warpcatch.geometry import quat_to_mat
    from warpcatch.sim.arm_kinematics import ArmKinematics
    from warpcatch.sim.simulator import SimConfig, Simulator
    from warpcatch.tasks.catch import hold_condition
    from warpcatch.tasks.reach import geometric_median

    def unit(x):
        return x / np.linalg.norm(x)

    v_arr = np.array([float(x) for x in a.arrival_velocity.split(",")])
    g = np.array([0.0, 0.0, -9.81])
    n = int(a.throws)
    print(f"{'object':12s} {'pose':32s} {'palm normal':22s} {'fingers':22s} caught  floor")
    for obj in a.objects.split(","):
        sim = Simulator(SimConfig(nworld=n, objects=(obj,), object_contacts=True, seed=a.seed, nconmax=48,
                                  njmax=160, on_overflow="reset"))
        v = sim.views
        rot0 = quat_to_mat(v["palm_quat"][:1])[0]
        tool = rot0.T @ (geometric_median(v["kp_pos"][0].astype(np.float64)) - v["palm_pos"][0])
        kin = ArmKinematics(sim.scene)
        q_start = np.asarray(sim.scene.arm_start, float)
        p, r, _ = kin.fk(q_start[None], tool)
        centre = p[0] + r[0] @ tool
        poses = {"start configuration": q_start}
        for k in (float(x) for x in a.tilts.split(",")):
            normal = unit(-unit(v_arr) + k * np.array([0.0, 0.0, 1.0]))
            for f in a.fingers.split(","):
                d = np.array(pointing[f])
                axis = unit(d - (d @ normal) * normal)
                sol = kin.solve(q_start, tool, centre[None], normal[None], axis[None], iters=300, signed_axis=True)
                poses[f"facing, tilt {k:g}, fingers {f}"] = sol.q[0]
        rng = np.random.default_rng(a.seed)
        for name, q in poses.items():
            t = a.flight
            target = centre + rng.uniform(-a.offset, a.offset, (n, 3))
            v0 = v_arr - g * t + rng.uniform(-0.3, 0.3, (n, 3))
            throws = {"pos": target - v0 * t - 0.5 * g * t * t, "quat": np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
                      "linvel": v0, "angvel": rng.uniform(-5.0, 5.0, (n, 3))}
            sim.reset(throws=throws, arm_q=np.tile(q, (n, 1)), variants=np.zeros(n, int))
            open_ = np.asarray(sim.scene.hand_open, float)
            closed = sim.hand_hi.astype(np.float64)
            hold = np.zeros(n, int)
            floor = np.zeros(n, bool)
            closing = np.zeros(n, bool)
            for _ in range(int(round(a.time / sim.control_dt))):
                vv = sim.views
                gc = vv["palm_pos"] + np.einsum("nij,j->ni", quat_to_mat(vv["palm_quat"]), tool)
                closing |= np.linalg.norm(vv["obj_pos"] - gc, axis=1) < 0.2
                sim.set_twist(np.zeros((n, 6), np.float32))
                sim.set_fingers(np.where(closing[:, None], closed, open_).astype(np.float32))
                sim.step()
                vv = sim.views
                floor |= vv["floor_contact"] != 0
                gc = vv["palm_pos"] + np.einsum("nij,j->ni", quat_to_mat(vv["palm_quat"]), tool)
                # the centre rule (hold_reference "centre"), as the figures in docs/catch.md were measured
                held, _ = hold_condition(vv["kp_link_contact"], vv["obj_pos"], gc, vv["obj_linvel"], vv["palm_linvel"],
                                         floor, 0.10, 0.3, kp_side=sim.scene.kp_side, palm_pos=vv["palm_pos"],
                                         palm_angvel=vv["palm_angvel"])
                hold = np.where(held, hold + 1, 0)
            normal_now = np.round(sim.views["palm_normal"][0], 2)
            fingers_now = np.round(quat_to_mat(sim.views["palm_quat"][:1])[0][:, 0], 2)
            caught = np.mean(hold >= int(round(0.2 / sim.control_dt)))
            print(f"{obj:12s} {name:32s} {str(normal_now):22s} {str(fingers_now):22s} {caught:.3f}   "
                  f"{floor.mean():.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
