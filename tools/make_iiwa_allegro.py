#!/usr/bin/env python
"""Write the second robot, a KUKA LBR iiwa 14 + Allegro hand: ``robots/iiwa_allegro/``.

Usage::

    .venv/bin/python tools/make_iiwa_allegro.py            # (re)write the robot's files
    .venv/bin/python tools/make_iiwa_allegro.py --check    # fail if the shipped files are stale

Made from public files by the project's own tools, as a user would make their own robot
(docs/robots.md):

* the arm: the public LBR iiwa 14 R820 URDF that ships with PyBullet (``pybullet_data/kuka_iiwa/
  model.urdf`` and its meshes; generated from https://github.com/rtkg/lbr_iiwa, BSD licence,
  kept in the output's header), with its joint velocity and torque limits replaced by KUKA's
  data sheet values (the file has 10 rad/s and 300 N m on every joint);
* the hand: ``robots/parts/allegro_hand_right.urdf`` (tools/make_robot.py: the same Allegro as
  the Panda's, on its adapter plate);
* mounted with ``warpcatch assemble`` (:func:`warpcatch.assets.assemble.assemble_urdf`) on the
  arm's flange, then given its sidecar spec here: the hand's joints, palm frame and key-points
  as the Panda's (the same hand), the arm's servo gains, and a start pose.

The start pose (ours): the catchability search's best (``ARM_START``, found by
tools/search_start.py from the first pose, the palm at the Panda start pose's palm position,
normal towards the throws (+x), fingers up, solved by the arm's own damped least squares:
``--solve-start`` writes that one). Servo gains (ours): kp so that the data sheet
torque saturates at 0.15 rad of error (as the Panda's do at 0.15-0.17 rad on its big joints),
kv critical damping at the start pose as tools/make_robot.py computes it. KUKA publishes no
joint acceleration or jerk limits, so the spec gives none (the controller then has none).
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

import make_robot as MR  # noqa: E402

NAME = "iiwa_allegro"
OUT_DIR = ROOT / "robots" / NAME
ARM_JOINTS = [f"lbr_iiwa_joint_{i + 1}" for i in range(7)]
# KUKA LBR iiwa 14 R820 data sheet (KUKA Roboter GmbH, "LBR iiwa 7 R800, LBR iiwa 14 R820
# Specification", axis data): maximum speed per axis, deg/s, and maximum torque, N m
IIWA14_DQ_MAX_DEG = [85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0]
IIWA14_TAU_MAX = [320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0]
# the flange face: 45 mm along link 7's z (the top of the public link_7 collision mesh, ours)
FLANGE_Z = 0.045
SATURATION_ERROR = 0.15  # rad: kp = torque limit / this (ours; module docstring)
ARM_ARMATURE = [0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05]  # as the Panda's (tools/make_robot.py)
START_PALM = (0.13, -0.51, 0.72)  # m: the Panda start pose's palm position (robots/panda_allegro)
# The start configuration (ours): the catchability search's best (tools/search_start.py --robot
# iiwa_allegro, search seed 0, 174 candidates, 679 s; its final ceiling on 1,000 throws of seed 7,
# training objects: 0.864 (cylinders 0.820-0.833, ball 0.977), against 0.819 for the first pose,
# the palm at START_PALM solved by ArmKinematics.solve, which --solve-start writes instead).
# At it the palm site is at (0.12, -0.55, 0.77) m, its normal . x = 0.991, every joint >= 0.449 rad
# from its limits, manipulability 0.135, no self-contact (docs/robots.md)
ARM_START = [-0.687, 1.133, 1.5617, 1.3044, 1.3256, 1.6452, -1.2254]
START_NOTE = ("the catchability search's best start (tools/search_start.py --robot iiwa_allegro): ceiling 0.864 "
              "on the training objects; palm site ~(0.12, -0.55, 0.77) m, normal to +x (toward the throws)")
SOLVE_NOTE = ("palm at (0.13, -0.51, 0.72) m as the Panda's start, normal to +x (toward the throws), fingers "
              "up: solved by ArmKinematics.solve (tools/make_iiwa_allegro.py --solve-start)")


def source_arm() -> Path:
    import pybullet_data

    p = Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"
    if not p.is_file():
        raise SystemExit(f"make_iiwa_allegro: the public iiwa URDF is missing: {p} (pip install pybullet)")
    return p


def datasheet_arm(tmp: Path) -> Path:
    """The public arm URDF with the data sheet's velocity and torque limits, beside its meshes."""
    from lxml import etree

    src = source_arm()
    shutil.copytree(src.parent / "meshes", tmp / "meshes")
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, remove_comments=False)
    tree = etree.parse(str(src), parser)
    for j in tree.getroot().iter("joint"):
        if j.get("name") in ARM_JOINTS:
            i = ARM_JOINTS.index(j.get("name"))
            lim = j.find("limit")
            lim.set("velocity", repr(round(math.radians(IIWA14_DQ_MAX_DEG[i]), 6)))
            lim.set("effort", repr(IIWA14_TAU_MAX[i]))
    out = tmp / "lbr_iiwa14.urdf"
    tree.write(str(out), xml_declaration=True, encoding="utf-8")
    return out


def hand_urdf(tmp: Path) -> Path:
    p = tmp / "allegro_hand_right.urdf"
    p.write_text(MR.urdf_text(*MR.hand_model(), name="allegro_hand_right", notes=MR.HAND_NOTES))
    return p


def spec_text(start, arm_kp, arm_kv, hand_kv, note=START_NOTE) -> str:
    hand_joints = [f"{f}_joint{k}" for f in MR.FINGERS for k in range(4)]
    q = lambda xs: "[" + ", ".join(f'"{x}"' for x in xs) + "]"  # noqa: E731
    out = [
        f"# {NAME} sidecar spec (format: docs/robot-spec.md).",
        "# GENERATED by tools/make_iiwa_allegro.py - edit that script, not this file.",
        "",
        "[robot]",
        f'name = "{NAME}"',
        f'urdf = "{NAME}.urdf"',
        "",
        "[arm]",
        f"joints = {q(ARM_JOINTS)}",
        f"# {note}",
        f"start = {MR._tl(start, lambda x: f'{x:.4f}')}",
        f"# position servo gains (N m/rad): KUKA's data sheet torques saturate at {SATURATION_ERROR} rad of error",
        f"kp = {MR._tl(arm_kp)}",
        "# servo D gain, critical damping at the start pose: 2 sqrt(kp (M_ii + armature))",
        f"kv = {MR._tl(arm_kv)}",
        f"armature = {MR._tl(ARM_ARMATURE)}",
        "# KUKA publishes no joint acceleration or jerk limits (velocity limits: the URDF, from the data sheet)",
        "",
        "[hand]",
        "# the Panda's Allegro hand (robots/panda_allegro): index, middle, ring, thumb",
        f"joints = {q(hand_joints)}",
        f"open = {MR._tl([*MR.HAND_OPEN_FINGER * 3, *MR.HAND_OPEN_THUMB])}",
        f"kp = {MR._tl([*MR.HAND_KP_FINGER * 3, *MR.HAND_KP_THUMB])}",
        f"kv = {MR._tl(hand_kv)}",
        f"armature = {MR._tl([MR.HAND_ARMATURE] * 16)}",
        "",
        "[palm]",
        'link = "allegro_palm"',
        f"pos = {MR._tl(MR.PALM_POS)}",
        f"quat = {MR._tl(MR.PALM_QUAT)}",
        f"normal = {MR._tl(MR.PALM_NORMAL)}",
        f"major_axis = {MR._tl(MR.PALM_MAJOR)}",
        "",
        "# the Panda's 16 key-points (the same hand)",
    ]
    for link, pos, side in MR.keypoints():
        out += ["[[keypoints]]", f'link = "{link}"', f"pos = {MR._tl(pos)}", f'side = "{side}"', ""]
    excludes = [p for p in MR.contact_excludes() if not any(x.startswith("panda_") for x in p)]
    excludes += [("lbr_iiwa_link_7", "allegro_mount"), ("lbr_iiwa_link_7", "allegro_palm"),
                 ("lbr_iiwa_link_6", "allegro_mount"), ("lbr_iiwa_link_6", "allegro_palm"),
                 ("lbr_iiwa_link_5", "lbr_iiwa_link_7")]  # the rigid wrist stack
    out += ["[contacts]", "# pairs that are rigidly close or can never meet (adjacent links are excluded anyway)",
            "exclude = ["]
    out += [f'  ["{a}", "{b}"],' for a, b in excludes]
    out += ["]", "# the links the hand can strike during a catch (self-collision with the hand's geoms)",
            'forearm = ["lbr_iiwa_link_5"]', ""]
    return "\n".join(out)


def _start_pose(urdf: Path, spec0: Path) -> np.ndarray:
    from warpcatch.assets.scene import SceneConfig, build_scene
    from warpcatch.sim.arm_kinematics import ArmKinematics

    sc = build_scene(("ball",), object_contacts=False, config=SceneConfig(urdf=str(urdf), spec=str(spec0)))
    kin = ArmKinematics(sc)
    # 256 starts drawn in the joint ranges (seeded: the same pose every run); of the solutions that
    # meet the pose, the one farthest from its joint limits
    b = 256
    q0 = np.random.default_rng(0).uniform(kin.q_lo, kin.q_hi, (b, kin.narm))
    sol = kin.solve(q0, np.zeros(3), np.tile(START_PALM, (b, 1)), np.tile([1.0, 0.0, 0.0], (b, 1)),
                    np.tile([0.0, 0.0, 1.0], (b, 1)), iters=300, limit_margin=0.3, signed_axis=True)
    ok = (sol.position_error < 0.002) & (sol.normal_dot > 0.999) & (sol.axis_dot > 0.999)
    if not ok.any():
        raise SystemExit(f"make_iiwa_allegro: no start pose solve met the pose (best {sol.position_error.min():.3f} m)")
    margin = np.minimum(sol.q - kin.q_lo, kin.q_hi - sol.q).min(1)
    return np.round(sol.q[np.flatnonzero(ok)[np.argmax(margin[ok])]], 4)


def build(tmp: Path, solve_start: bool = False) -> dict[Path, str]:
    from warpcatch.assets.assemble import assemble_urdf

    arm = datasheet_arm(tmp / "arm")
    hand = hand_urdf(tmp)
    out = tmp / "out" / f"{NAME}.urdf"
    out.parent.mkdir()
    assemble_urdf(arm, hand, "lbr_iiwa_link_7", out, xyz=(0.0, 0.0, FLANGE_Z), name=NAME)
    arm_kp = [round(t / SATURATION_ERROR, -1) for t in IIWA14_TAU_MAX]
    hand_kp = [*MR.HAND_KP_FINGER * 3, *MR.HAND_KP_THUMB]
    # a first spec (start: stretched up; nominal kv) to solve the start pose, then the real one
    spec = out.with_suffix(".toml")
    spec.write_text(spec_text([0.0] * 7, arm_kp, [1.0] * 7, [0.01] * 16))
    start = _start_pose(out, spec) if solve_start else np.asarray(ARM_START)
    from warpcatch.assets.tuning import critical_kv

    hand_joints = [f"{f}_joint{k}" for f in MR.FINGERS for k in range(4)]
    kv = critical_kv(out, spec, {**dict(zip(ARM_JOINTS, arm_kp)), **dict(zip(hand_joints, hand_kp))},
                     {**dict(zip(ARM_JOINTS, ARM_ARMATURE)), **dict.fromkeys(hand_joints, MR.HAND_ARMATURE)},
                     {**dict(zip(ARM_JOINTS, start)),
                      **dict(zip(hand_joints, [*MR.HAND_OPEN_FINGER * 3, *MR.HAND_OPEN_THUMB]))})
    arm_kv, hand_kv = [kv[j] for j in ARM_JOINTS], [kv[j] for j in hand_joints]
    spec.write_text(spec_text(start, arm_kp, arm_kv, hand_kv, SOLVE_NOTE if solve_start else START_NOTE))
    return {p.relative_to(out.parent): p for p in sorted(out.parent.rglob("*")) if p.is_file()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="fail if the shipped files differ from what this writes")
    ap.add_argument("--solve-start", action="store_true",
                    help="the start pose solved for the palm at the Panda's (before the catchability search)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as t:
        files = build(Path(t), args.solve_start)
        if args.check:
            have = {p.relative_to(OUT_DIR) for p in OUT_DIR.rglob("*") if p.is_file()} if OUT_DIR.is_dir() else set()
            stale = sorted(str(r) for r, p in files.items()
                           if not (OUT_DIR / r).is_file() or (OUT_DIR / r).read_bytes() != p.read_bytes())
            stale += sorted(str(r) for r in have - set(files) - {Path(f"{NAME}.xml")})
            if stale:
                print("stale: " + ", ".join(stale) + " (run tools/make_iiwa_allegro.py)", file=sys.stderr)
                return 1
            print("up to date")
            return 0
        tmp_out = OUT_DIR.with_name(OUT_DIR.name + ".tmp")
        shutil.rmtree(tmp_out, ignore_errors=True)
        for rel, p in files.items():
            (tmp_out / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(p, tmp_out / rel)
        from warpcatch.assets.urdf import convert_urdf

        convert_urdf(tmp_out / f"{NAME}.urdf", tmp_out / f"{NAME}.toml", out_path=tmp_out / f"{NAME}.xml")
        shutil.rmtree(OUT_DIR, ignore_errors=True)
        tmp_out.replace(OUT_DIR)
        print(f"wrote {OUT_DIR.relative_to(ROOT)}/ ({len(files) + 1} files)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
