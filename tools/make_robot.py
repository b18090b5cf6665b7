#!/usr/bin/env python
"""Write the Panda + Allegro arm-hand model: ``robots/panda_allegro/panda_allegro.{urdf,toml}``.

Usage::

    .venv/bin/python tools/make_robot.py            # (re)write both files
    .venv/bin/python tools/make_robot.py --check    # fail if the shipped files are stale

Everything here is written by this project. Only published *facts* are used, and each is
named where it is used:

* Franka Emika Panda -- Franka Control Interface documentation, "Robot and interface
  specifications" (Craig / modified DH table, joint position, velocity and torque limits)
  and the link masses Franka publishes with its dynamic model (identified by Gaz et al.,
  "Dynamic Identification of the Franka Emika Panda Robot...", IEEE RA-L 2019).
* Allegro Hand v4, right -- link lengths, finger-base offsets, joint limits and link
  masses as published in Wonik/SimLab's open Allegro hand description; 0.7 N m joint
  torque (Allegro Hand datasheet).

Collision geometry is primitives only (box, cylinder, sphere) sized after the real links;
visual geometry equals collision geometry. Link inertias are computed from those
primitives with the link's (published) mass spread over their volume, so every tensor is
physical: positive definite and satisfying the triangle inequality.

The servo D gain ``kv`` in the spec is set to critical damping of the position servo about
the start / open pose: ``kv = 2 sqrt(kp (M_ii + armature))`` with ``M_ii`` the joint-space
inertia diagonal that MuJoCo computes from the URDF written here.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from warpcatch.geometry import euler_xyz_to_mat  # noqa: E402

OUT_DIR = ROOT / "robots" / "panda_allegro"
URDF_NAME = "panda_allegro.urdf"
SPEC_NAME = "panda_allegro.toml"
PI = math.pi

# Limits of the commanded joint trajectory (Franka Control Interface documentation, "Robot and
# interface specifications", limits for Panda: q_dot_max is in the URDF; these are q_ddot_max
# and q_dddot_max per joint)
PANDA_ACC_LIMIT = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]  # rad/s^2
PANDA_JERK_LIMIT = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]  # rad/s^3

# ---------------------------------------------------------------------------------------
# Franka Emika Panda (source: Franka Control Interface docs, robot specifications)

# Craig (modified) DH, joint i: T = RotX(alpha) TransX(a) RotZ(q_i) TransZ(d); flange d=0.107
PANDA_DH = [  # (a, d, alpha)
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -PI / 2),
    (0.0, 0.316, PI / 2),
    (0.0825, 0.0, PI / 2),
    (-0.0825, 0.384, -PI / 2),
    (0.0, 0.0, PI / 2),
    (0.088, 0.0, PI / 2),
]
PANDA_FLANGE_D = 0.107
PANDA_Q_MIN = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
PANDA_Q_MAX = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
PANDA_DQ_MAX = [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100]
PANDA_TAU_MAX = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
# link masses, kg (Franka's published dynamic model / Gaz et al. 2019); link0 is the fixed
# base, its mass is nominal and does not enter the dynamics.
PANDA_MASS = [0.629769, 4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522]

# ---------------------------------------------------------------------------------------
# Allegro Hand v4, right (source: Wonik/SimLab open Allegro hand description)

ALLEGRO_PALM_BOX = ((0.0408, 0.1130, 0.0950), (-0.0093, 0.0, -0.0475))  # size, centre
ALLEGRO_PALM_DEPTH = 0.0950  # wrist face to finger-base plane (palm frame at finger bases)
# finger bases in the palm frame: (xyz, rpy)
ALLEGRO_FINGER_BASE = {
    "index": ((0.0, 0.0435, -0.001542), (-0.08726646, 0.0, 0.0)),
    "middle": ((0.0, 0.0, 0.0007), (0.0, 0.0, 0.0)),
    "ring": ((0.0, -0.0435, -0.001542), (0.08726646, 0.0, 0.0)),
}
ALLEGRO_THUMB_BASE = ((-0.0182, 0.019333, -0.045987), (0.0, -1.65806278, -1.5707963259))
ALLEGRO_LINK_LEN = [0.0164, 0.0540, 0.0384, 0.0267]  # finger link0..link3 (joint to joint)
ALLEGRO_THUMB_LEN = [None, 0.0177, 0.0514, 0.0423]  # thumb link1..3; link0 is the rotator
ALLEGRO_THUMB_J1_OFFSET = (-0.027, 0.005, 0.0399)  # thumb joint1 in thumb link0
ALLEGRO_LINK_W = (0.0196, 0.0275)  # finger link cross-section (x: pad-to-back, y: side)
ALLEGRO_THUMB0_BOX = ((0.0358, 0.0340, 0.0455), (-0.0179, 0.009, 0.0145))
ALLEGRO_TIP_R = 0.012
ALLEGRO_FINGER_LIMITS = [(-0.47, 0.47), (-0.196, 1.61), (-0.174, 1.709), (-0.227, 1.618)]
ALLEGRO_THUMB_LIMITS = [(0.263, 1.396), (-0.105, 1.163), (-0.189, 1.644), (-0.162, 1.719)]
ALLEGRO_FINGER_AXES = [(0, 0, 1), (0, 1, 0), (0, 1, 0), (0, 1, 0)]
ALLEGRO_THUMB_AXES = [(-1, 0, 0), (0, 0, 1), (0, 1, 0), (0, 1, 0)]
ALLEGRO_EFFORT = 0.7  # N m, Allegro datasheet
# rad/s: nominal. No published joint-speed figure was found: Wonik's datasheet gives none and
# SimLab's allegro_hand_description URDF leaves velocity at 0; 7 rad/s is our choice.
ALLEGRO_VELOCITY = 7.0
# link masses, kg (open description); the palm is raised from the description's 0.4154 kg
# so the hand (palm + fingers, without the adapter) weighs ~1.1 kg like the real hand.
ALLEGRO_FINGER_MASS = [0.0119, 0.0650, 0.0355, 0.0096]
ALLEGRO_THUMB_MASS = [0.0176, 0.0119, 0.0380, 0.0388]
ALLEGRO_TIP_MASS = 0.0168
ALLEGRO_PALM_MASS = 0.56

# adapter plate between the Panda flange and the Allegro wrist (ours)
MOUNT_R, MOUNT_T, MOUNT_MASS = 0.045, 0.012, 0.10
# the hand is mounted in line with the flange (fingers along the flange z axis), turned
# -pi/4 about it like Franka's own hand, so joint 7's range stays centred at the start pose
MOUNT_YAW = -PI / 4

FINGERS = ["index", "middle", "ring", "thumb"]

# ---------------------------------------------------------------------------------------
# tuning and poses (ours; see the module docstring and the spec's comments)

# The start configuration: found once by a least-squares solve (palm normal -> world +x,
# fingers -> world +z, palm site -> (0.45, -0.25, 0.85), with a pull toward mid-range and a
# barrier at the limits); fixed here so the model does not move when a solver would. At it the
# palm site is at (0.458, -0.268, 0.869), u_n = (1.00, -0.01, 0.01), the fingers lean 14 deg
# toward +y (u_x = (0.00, 0.25, 0.97)), every joint keeps >= 1/3 of its half-range to its limits.
# The paper starts every trial "from the same configuration" without saying which: ours, the
# pose that maximises the catchability ceiling over the training objects (warpcatch bench
# catchability, tools/search_start.py; docs/catchability.md): 0.48 -> 0.80 on the paper's throws.
ARM_START_NOTE = ("hand waiting in the throws' lateral plane beside the base (palm ~(0.13, -0.51, 0.72) m), "
                  "palm normal to +x (toward the throws); the catchability ceiling's best (docs/catchability.md)")
ARM_START = [0.5307, -1.2699, -1.2615, -1.9523, 1.8672, 1.6058, 1.5981]
ARM_KP = [600.0, 600.0, 500.0, 500.0, 200.0, 150.0, 80.0]
ARM_ARMATURE = [0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05]
HAND_OPEN_FINGER = [0.0, 0.15, 0.15, 0.15]
HAND_OPEN_THUMB = [1.0, 0.3, 0.15, 0.15]
HAND_KP_FINGER = [3.0, 3.0, 2.0, 1.5]
HAND_KP_THUMB = [3.0, 3.0, 2.0, 1.5]
HAND_ARMATURE = 1e-4  # reflected motor inertia of the geared finger drives, kg m^2

# ---------------------------------------------------------------------------------------
# geometry helpers


ALONG_X = (0.0, PI / 2, 0.0)  # rpy turning a cylinder (local z) onto x
ALONG_Y = (PI / 2, 0.0, 0.0)  # ... onto y
ALONG_Z = (0.0, 0.0, 0.0)


def box(size, xyz, rpy=ALONG_Z):
    return {"type": "box", "size": tuple(size), "xyz": tuple(xyz), "rpy": tuple(rpy)}


def cyl(radius, length, xyz, rpy=ALONG_Z):
    return {"type": "cylinder", "radius": radius, "length": length, "xyz": tuple(xyz), "rpy": tuple(rpy)}


def sphere(radius, xyz=(0.0, 0.0, 0.0)):
    return {"type": "sphere", "radius": radius, "xyz": tuple(xyz), "rpy": ALONG_Z}


def _volume_and_inertia(g):
    """Volume and unit-density inertia tensor about the primitive's own centre and axes."""
    if g["type"] == "box":
        x, y, z = g["size"]
        v = x * y * z
        i = np.diag([y * y + z * z, x * x + z * z, x * x + y * y]) * v / 12.0
    elif g["type"] == "cylinder":
        r, h = g["radius"], g["length"]
        v = PI * r * r * h
        ixx = v * (3 * r * r + h * h) / 12.0
        i = np.diag([ixx, ixx, v * r * r / 2.0])
    else:
        r = g["radius"]
        v = 4.0 / 3.0 * PI * r**3
        i = np.eye(3) * 0.4 * v * r * r
    return v, i


def composite_inertia(mass, geoms):
    """(com, 3x3 inertia about com) of ``mass`` spread over ``geoms`` by volume."""
    parts = [(g, *_volume_and_inertia(g)) for g in geoms]
    vtot = sum(v for _, v, _ in parts)
    com = sum(np.array(g["xyz"]) * v for g, v, _ in parts) / vtot
    inertia = np.zeros((3, 3))
    for g, v, i_unit in parts:
        m = mass * v / vtot
        r = euler_xyz_to_mat(g["rpy"])  # URDF rpy: extrinsic x-y-z
        d = np.array(g["xyz"]) - com
        inertia += r @ (i_unit * (m / v)) @ r.T + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return com, inertia


# ---------------------------------------------------------------------------------------
# the model: links (name, mass, geoms) and joints


def panda_links():
    """Panda link primitives, each in its own (DH) link frame."""
    return [
        ("panda_link0", [cyl(0.090, 0.140, (0.0, 0, 0.070)), box((0.12, 0.14, 0.10), (-0.10, 0, 0.050))]),
        ("panda_link1", [cyl(0.060, 0.140, (0, 0, -0.115)), cyl(0.060, 0.120, (0, 0, 0), ALONG_Y)]),
        ("panda_link2", [cyl(0.060, 0.120, (0, 0, 0)), cyl(0.060, 0.200, (0, -0.100, 0), ALONG_Y)]),
        ("panda_link3", [cyl(0.060, 0.140, (0, 0, -0.080)), cyl(0.055, 0.120, (0.0825, 0, 0), ALONG_Y)]),
        ("panda_link4", [cyl(0.055, 0.120, (0, 0, 0)), box((0.11, 0.11, 0.10), (-0.045, 0.060, 0)),
                         cyl(0.055, 0.100, (-0.0825, 0.110, 0), ALONG_Y)]),
        ("panda_link5", [cyl(0.055, 0.200, (0, 0, -0.150)), cyl(0.050, 0.100, (0, 0.08, -0.170)),
                         cyl(0.050, 0.100, (0, 0, 0), ALONG_Y)]),
        ("panda_link6", [cyl(0.050, 0.100, (0, 0, -0.010)), box((0.08, 0.09, 0.09), (0.050, 0, -0.010))]),
        ("panda_link7", [cyl(0.045, 0.125, (0, 0, 0.0445))]),
    ]


def finger_chain(finger):
    """(links, joints) of one Allegro finger; link frames sit at their joint, z along the finger."""
    links, joints = [], []
    w_x, w_y = ALLEGRO_LINK_W
    thumb = finger == "thumb"
    masses = ALLEGRO_THUMB_MASS if thumb else ALLEGRO_FINGER_MASS
    limits = ALLEGRO_THUMB_LIMITS if thumb else ALLEGRO_FINGER_LIMITS
    axes = ALLEGRO_THUMB_AXES if thumb else ALLEGRO_FINGER_AXES
    lengths = ALLEGRO_THUMB_LEN if thumb else ALLEGRO_LINK_LEN
    parent = "allegro_palm"
    for k in range(4):
        name = f"{finger}_link{k}"
        if thumb and k == 0:
            size, centre = ALLEGRO_THUMB0_BOX
            geoms = [box(size, centre)]
            xyz, rpy = ALLEGRO_THUMB_BASE
        else:
            L = lengths[k]
            geoms = [box((w_x, w_y, L), (0, 0, L / 2))]
            if k == 0:
                xyz, rpy = ALLEGRO_FINGER_BASE[finger]
            elif thumb and k == 1:
                xyz, rpy = ALLEGRO_THUMB_J1_OFFSET, (0.0, 0.0, 0.0)
            else:
                xyz, rpy = (0.0, 0.0, lengths[k - 1]), (0.0, 0.0, 0.0)
        links.append((name, masses[k], geoms))
        joints.append({"name": f"{finger}_joint{k}", "type": "revolute", "parent": parent, "child": name,
                       "xyz": xyz, "rpy": rpy, "axis": axes[k],
                       "limit": (*limits[k], ALLEGRO_EFFORT, ALLEGRO_VELOCITY)})
        parent = name
    tip = f"{finger}_tip"
    links.append((tip, ALLEGRO_TIP_MASS, [sphere(ALLEGRO_TIP_R)]))
    joints.append({"name": f"{finger}_tip_joint", "type": "fixed", "parent": parent, "child": tip,
                   "xyz": (0.0, 0.0, lengths[3]), "rpy": (0.0, 0.0, 0.0)})
    return links, joints


def build_model():
    links, joints = [], []
    for i, (name, geoms) in enumerate(panda_links()):
        links.append((name, PANDA_MASS[i], geoms))
    for i, (a, d, alpha) in enumerate(PANDA_DH):
        # RotX(alpha) TransX(a) [joint] TransZ(d): the d shift lies along the rotated z axis
        joints.append({"name": f"panda_joint{i + 1}", "type": "revolute", "parent": f"panda_link{i}",
                       "child": f"panda_link{i + 1}", "xyz": (a, -math.sin(alpha) * d, math.cos(alpha) * d),
                       "rpy": (alpha, 0.0, 0.0), "axis": (0, 0, 1),
                       "limit": (PANDA_Q_MIN[i], PANDA_Q_MAX[i], PANDA_TAU_MAX[i], PANDA_DQ_MAX[i])})
    links.append(("panda_hand_mount", MOUNT_MASS, [cyl(MOUNT_R, MOUNT_T, (0, 0, MOUNT_T / 2))]))
    joints.append({"name": "panda_hand_mount_joint", "type": "fixed", "parent": "panda_link7",
                   "child": "panda_hand_mount", "xyz": (0.0, 0.0, PANDA_FLANGE_D), "rpy": (0.0, 0.0, MOUNT_YAW)})
    size, centre = ALLEGRO_PALM_BOX
    links.append(("allegro_palm", ALLEGRO_PALM_MASS, [box(size, centre)]))
    joints.append({"name": "allegro_mount_joint", "type": "fixed", "parent": "panda_hand_mount",
                   "child": "allegro_palm", "xyz": (0.0, 0.0, MOUNT_T + ALLEGRO_PALM_DEPTH), "rpy": (0.0, 0.0, 0.0)})
    for f in FINGERS:
        fl, fj = finger_chain(f)
        links += fl
        joints += fj
    return links, joints


def hand_model():
    """The Allegro hand alone, on its adapter plate (root link ``allegro_mount``, its frame the
    plate's arm-side face, z along the fingers), for mounting on another arm
    (``warpcatch assemble``): the same links, joints and masses as on the Panda."""
    links = [("allegro_mount", MOUNT_MASS, [cyl(MOUNT_R, MOUNT_T, (0, 0, MOUNT_T / 2))])]
    size, centre = ALLEGRO_PALM_BOX
    links.append(("allegro_palm", ALLEGRO_PALM_MASS, [box(size, centre)]))
    joints = [{"name": "allegro_mount_joint", "type": "fixed", "parent": "allegro_mount", "child": "allegro_palm",
               "xyz": (0.0, 0.0, MOUNT_T + ALLEGRO_PALM_DEPTH), "rpy": (0.0, 0.0, 0.0)}]
    for f in FINGERS:
        fl, fj = finger_chain(f)
        links += fl
        joints += fj
    return links, joints


HAND_NOTES = [
    "allegro_hand_right: Allegro Hand v4 right (16 DoF) on a 12 mm adapter plate (root link allegro_mount).",
    "GENERATED by tools/make_robot.py - edit that script, not this file.",
    "Written by the warpcatch project from published facts only: link lengths, finger-base offsets,",
    "  joint limits, link masses from the open Wonik/SimLab Allegro description (palm mass raised to",
    "  0.56 kg so the hand weighs ~1.1 kg); 0.7 N m joint torque (datasheet); 7 rad/s speed is nominal.",
    "Geometry: primitives (box/cylinder/sphere) sized after the real links; inertias computed from",
    "  those primitives with the link mass.",
]
HAND_DIR = ROOT / "robots" / "parts"
HAND_NAME = "allegro_hand_right.urdf"


# ---------------------------------------------------------------------------------------
# palm frame and key-points (in link frames)

PALM_FACE_X = ALLEGRO_PALM_BOX[1][0] + ALLEGRO_PALM_BOX[0][0] / 2  # inner palm face, +x of the palm
PAD_X = ALLEGRO_LINK_W[0] / 2  # inner pad of a finger link: its +x face (flexion curls toward +x)
# palm site: centre of the inner palm face; site z = palm normal (palm +x), site x = along
# the fingers (palm +z): R = [[0,0,1],[0,-1,0],[1,0,0]], a half turn about (1,0,1)/sqrt(2)
PALM_POS = (PALM_FACE_X, 0.0, -0.045)
PALM_QUAT = (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))
PALM_NORMAL = (0.0, 0.0, 1.0)
PALM_MAJOR = (1.0, 0.0, 0.0)


def keypoints():
    kps = []
    # 4 on the palm face, a 2 x 2 grid (kept clear of the thumb base at y>0, z~-0.05)
    for z in (-0.020, -0.065):
        for y in (0.030, -0.030):
            kps.append(("allegro_palm", (PALM_FACE_X, y, z), "palm"))
    # 3 per finger: middle of the proximal and middle phalanx pads, and the distal pad
    for f in FINGERS:
        side = "thumb" if f == "thumb" else "finger"
        lengths = ALLEGRO_THUMB_LEN if f == "thumb" else ALLEGRO_LINK_LEN
        kps.append((f"{f}_link1", (PAD_X, 0.0, lengths[1] / 2), side) if f != "thumb"
                   else (f"{f}_link2", (PAD_X, 0.0, lengths[2] / 2), side))
        if f != "thumb":
            kps.append((f"{f}_link2", (PAD_X, 0.0, lengths[2] / 2), side))
        else:
            kps.append((f"{f}_link3", (PAD_X, 0.0, lengths[3] / 2), side))
        kps.append((f"{f}_tip", (ALLEGRO_TIP_R * math.sqrt(0.5), 0.0, ALLEGRO_TIP_R * math.sqrt(0.5)), side))
    return kps


def contact_excludes():
    ex = []
    for f in ("index", "middle", "ring"):
        ex.append(("allegro_palm", f"{f}_link1"))  # share the finger-base housing
    ex += [("allegro_palm", "thumb_link1"), ("allegro_palm", "thumb_link2")]  # thumb rotator sits in the palm
    ex += [("index_link0", "middle_link0"), ("middle_link0", "ring_link0")]  # neighbouring bases
    ex += [("panda_link7", "allegro_palm"), ("panda_link6", "panda_hand_mount"),
           ("panda_link6", "allegro_palm"), ("panda_link5", "panda_link7")]  # rigid wrist stack
    return ex


# ---------------------------------------------------------------------------------------
# writers


def _f(x):
    s = f"{x:.8g}"
    return "0" if s in ("-0", "0") else s


def _v(xs):
    return " ".join(_f(x) for x in xs)


def _geom_xml(g):
    if g["type"] == "box":
        return f'<box size="{_v(g["size"])}"/>'
    if g["type"] == "cylinder":
        return f'<cylinder radius="{_f(g["radius"])}" length="{_f(g["length"])}"/>'
    return f'<sphere radius="{_f(g["radius"])}"/>'


def urdf_text(links, joints, name="panda_allegro", notes=None):
    """The URDF of ``links`` and ``joints``; ``notes``: the header comment's lines (default the
    Panda + Allegro's)."""
    head = ['<?xml version="1.0"?>']
    if notes is not None:
        return _urdf_body(head + ["<!-- " + "\n     ".join(notes) + " -->", f'<robot name="{name}">'], links, joints)
    out = head + [
        "<!-- panda_allegro: Franka Emika Panda (7 DoF) + Allegro Hand v4 right (16 DoF).",
        "     GENERATED by tools/make_robot.py - edit that script, not this file.",
        "     Written by the warpcatch project from published facts only:",
        "     Panda: Franka Control Interface docs (modified DH a, d, alpha; flange d=0.107;",
        "       joint position/velocity/torque limits); link masses from Franka's published",
        "       dynamic model (Gaz et al., IEEE RA-L 2019).",
        "     Allegro: link lengths, finger-base offsets, joint limits, link masses from the",
        "       open Wonik/SimLab Allegro description (palm mass raised to 0.56 kg so the hand",
        "       weighs ~1.1 kg); 0.7 N m joint torque (datasheet); 7 rad/s speed is nominal.",
        "     Geometry: primitives (box/cylinder/sphere) sized after the real links; inertias",
        "       computed from those primitives with the link mass. -->",
        '<robot name="panda_allegro">',
    ]
    return _urdf_body(out, links, joints)


def _urdf_body(out, links, joints):
    mats = {"panda": "0.92 0.92 0.92 1", "allegro": "0.2 0.2 0.2 1", "tip": "0.9 0.9 0.9 1", "mount": "0.5 0.5 0.5 1"}
    out += [f'  <material name="{k}"><color rgba="{v}"/></material>' for k, v in mats.items()]
    for name, mass, geoms in links:
        com, inertia = composite_inertia(mass, geoms)
        mat = ("panda" if name.startswith("panda_link") else "mount" if name == "panda_hand_mount"
               else "tip" if name.endswith("_tip") else "allegro")
        out.append(f'  <link name="{name}">')
        out.append("    <inertial>")
        out.append(f'      <origin xyz="{_v(com)}" rpy="0 0 0"/>')
        out.append(f'      <mass value="{_f(mass)}"/>')
        i = inertia
        out.append(f'      <inertia ixx="{_f(i[0, 0])}" ixy="{_f(i[0, 1])}" ixz="{_f(i[0, 2])}" '
                   f'iyy="{_f(i[1, 1])}" iyz="{_f(i[1, 2])}" izz="{_f(i[2, 2])}"/>')
        out.append("    </inertial>")
        for tag in ("visual", "collision"):
            for g in geoms:
                out.append(f"    <{tag}>")
                out.append(f'      <origin xyz="{_v(g["xyz"])}" rpy="{_v(g["rpy"])}"/>')
                out.append(f"      <geometry>{_geom_xml(g)}</geometry>")
                if tag == "visual":
                    out.append(f'      <material name="{mat}"/>')
                out.append(f"    </{tag}>")
        out.append("  </link>")
    for j in joints:
        out.append(f'  <joint name="{j["name"]}" type="{j["type"]}">')
        out.append(f'    <parent link="{j["parent"]}"/>')
        out.append(f'    <child link="{j["child"]}"/>')
        out.append(f'    <origin xyz="{_v(j["xyz"])}" rpy="{_v(j["rpy"])}"/>')
        if j["type"] != "fixed":
            lo, hi, eff, vel = j["limit"]
            out.append(f'    <axis xyz="{_v(j["axis"])}"/>')
            out.append(f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(eff)}" velocity="{_f(vel)}"/>')
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def joint_inertia_diag(urdf_path, q_by_joint):
    """Diagonal of MuJoCo's joint-space inertia at a configuration, by joint name."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(urdf_path))
    data = mujoco.MjData(model)
    for name, q in q_by_joint.items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = q
    mujoco.mj_forward(model, data)
    out = {}
    for j in range(model.njnt):  # M e_i, column by column (mj_mulM's signature is stable across versions)
        e, col = np.zeros(model.nv), np.zeros(model.nv)
        e[model.jnt_dofadr[j]] = 1.0
        mujoco.mj_mulM(model, data, col, e)
        out[model.joint(j).name] = col[model.jnt_dofadr[j]]
    return out


def _ff(x):
    """A TOML float (always with a point or exponent, so every number reads back as float)."""
    s = _f(x)
    return s if any(c in s for c in ".en") else s + ".0"


def _tl(xs, fmt=_ff):
    return "[" + ", ".join(fmt(x) for x in xs) + "]"


def _sig(x, n=3):
    return float(f"{x:.{n}g}")


def spec_text(arm_kv, hand_kv):
    arm_joints = [f"panda_joint{i + 1}" for i in range(7)]
    hand_joints = [f"{f}_joint{k}" for f in FINGERS for k in range(4)]
    hand_open = [*HAND_OPEN_FINGER * 3, *HAND_OPEN_THUMB]
    hand_kp = [*HAND_KP_FINGER * 3, *HAND_KP_THUMB]
    q = lambda xs: "[" + ", ".join(f'"{x}"' for x in xs) + "]"  # noqa: E731
    out = [
        "# panda_allegro sidecar spec (format: docs/robot-spec.md).",
        "# GENERATED by tools/make_robot.py - edit that script, not this file.",
        "",
        "[robot]",
        'name = "panda_allegro"',
        f'urdf = "{URDF_NAME}"',
        "",
        "[arm]",
        f"joints = {q(arm_joints)}",
        f"# {ARM_START_NOTE}",
        f"start = {_tl(ARM_START, lambda x: f'{x:.4f}')}",
        "# position servo gains (N m/rad): the 87 / 12 N m limits saturate at 0.15-0.17 / 0.06-0.15 rad error;",
        "# without gravity compensation the start pose sags ~0.05 rad on joints 2-3",
        f"kp = {_tl(ARM_KP)}",
        "# servo D gain, critical damping at the start pose: 2 sqrt(kp (M_ii + armature))",
        f"kv = {_tl(arm_kv)}",
        f"armature = {_tl(ARM_ARMATURE)}",
        "# Franka's published limits of the commanded trajectory (velocity limits: the URDF)",
        f"acc_limit = {_tl(PANDA_ACC_LIMIT)}",
        f"jerk_limit = {_tl(PANDA_JERK_LIMIT)}",
        "",
        "[hand]",
        "# index, middle, ring, thumb; joint0 = finger spread (thumb: rotation toward the palm)",
        f"joints = {q(hand_joints)}",
        "# fingers nearly straight and slightly curled, thumb turned part-way in front of the palm",
        f"open = {_tl(hand_open)}",
        f"kp = {_tl(hand_kp)}",
        f"kv = {_tl(hand_kv)}",
        "# reflected inertia of the geared finger motors; keeps the 2 ms servo step stable",
        f"armature = {_tl([HAND_ARMATURE] * 16)}",
        "",
        "[palm]",
        "# centre of the inner palm face; site z = palm normal (palm link +x), site x = fingers (+z)",
        'link = "allegro_palm"',
        f"pos = {_tl(PALM_POS)}",
        f"quat = {_tl(PALM_QUAT)}",
        f"normal = {_tl(PALM_NORMAL)}",
        f"major_axis = {_tl(PALM_MAJOR)}",
        "",
        "# 16 key-points on the grasp side: 4 on the palm face (2 x 2 grid), then for index,",
        "# middle, ring: proximal pad, middle pad, fingertip pad; thumb: its two long phalanges'",
        "# pads and its tip pad; side: which of the hand's three sides the success rule counts",
    ]
    for link, pos, side in keypoints():
        out += ["[[keypoints]]", f'link = "{link}"', f"pos = {_tl(pos)}", f'side = "{side}"', ""]
    out += ["[contacts]", "# pairs that are rigidly close or can never meet (adjacent links are excluded anyway)",
            "exclude = ["]
    out += [f'  ["{a}", "{b}"],' for a, b in contact_excludes()]
    out += ["]", "# the links the hand can strike during a catch (self-collision with the hand's geoms)",
            'forearm = ["panda_link5"]', ""]
    return "\n".join(out)


def build():
    links, joints = build_model()
    urdf = urdf_text(links, joints)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / URDF_NAME
        p.write_text(urdf)
        qs = dict(zip([f"panda_joint{i + 1}" for i in range(7)], ARM_START))
        hand_joints = [f"{f}_joint{k}" for f in FINGERS for k in range(4)]
        qs.update(zip(hand_joints, [*HAND_OPEN_FINGER * 3, *HAND_OPEN_THUMB]))
        m = joint_inertia_diag(p, qs)
    arm_kv = [_sig(2 * math.sqrt(kp * (m[f"panda_joint{i + 1}"] + ARM_ARMATURE[i]))) for i, kp in enumerate(ARM_KP)]
    hand_kp = [*HAND_KP_FINGER * 3, *HAND_KP_THUMB]
    hand_kv = [_sig(2 * math.sqrt(kp * (m[j] + HAND_ARMATURE))) for j, kp in zip(hand_joints, hand_kp)]
    return urdf, spec_text(arm_kv, hand_kv)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="fail if the shipped files differ from what this writes")
    ap.add_argument("--out", type=Path, default=OUT_DIR, help="output folder (default: robots/panda_allegro)")
    args = ap.parse_args(argv)
    urdf, spec = build()
    files = {args.out / URDF_NAME: urdf, args.out / SPEC_NAME: spec,
             HAND_DIR / HAND_NAME: urdf_text(*hand_model(), name="allegro_hand_right", notes=HAND_NOTES)}
    if args.check:
        stale = [str(p) for p, text in files.items() if not p.exists() or p.read_text() != text]
        if stale:
            print("stale: " + ", ".join(stale) + " (run tools/make_robot.py)", file=sys.stderr)
            return 1
        print("up to date")
        return 0
    for p, text in files.items():
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_suffix(p.suffix + ".tmp")
        tmp.write_text(text)
        tmp.replace(p)
        print(f"wrote {p.relative_to(ROOT) if p.is_relative_to(ROOT) else p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
