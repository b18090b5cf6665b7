"""Servo tuning from a robot's own model: the D gains that damp its position servos critically.

``kv = 2 sqrt(kp (M_ii + armature))`` per joint, with ``M_ii`` the joint-space inertia diagonal
MuJoCo computes for the converted model at the spec's arm start and hand open pose (the armature
left out of M, then added). Both shipped robots' spec ``kv`` are this (``tools/make_robot.py``,
``tools/make_iiwa_allegro.py``); ``warpcatch convert --print-kv`` gives it for a new robot.
"""

from __future__ import annotations

import math

import numpy as np


def joint_inertia_diagonal(urdf, spec_path, q_by_joint: dict | None = None) -> dict[str, float]:
    """{joint name: M_ii} of the converted robot at ``q_by_joint`` (default the spec's arm start
    and hand open pose), the armature left out."""
    import mujoco

    from warpcatch.assets.spec import load_spec
    from warpcatch.assets.urdf import convert_urdf

    rs = load_spec(spec_path)
    if q_by_joint is None:
        q_by_joint = {}
        for group in (rs.arm, rs.hand):
            if group is not None and group.pose is not None:
                q_by_joint.update(zip(group.joints, group.pose))
    model = mujoco.MjModel.from_xml_string(convert_urdf(urdf, spec_path))
    model.dof_armature[:] = 0.0
    data = mujoco.MjData(model)
    for name, q in q_by_joint.items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = q
    mujoco.mj_forward(model, data)
    out = {}
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            continue
        e, col = np.zeros(model.nv), np.zeros(model.nv)
        e[model.jnt_dofadr[j]] = 1.0
        mujoco.mj_mulM(model, data, col, e)  # M e_i, column by column
        out[model.joint(j).name] = float(col[model.jnt_dofadr[j]])
    return out


def critical_kv(urdf, spec_path, kp_by_joint: dict | None = None, armature_by_joint: dict | None = None,
                q_by_joint: dict | None = None) -> dict[str, float]:
    """{joint: kv} critically damping each servo at the pose (:func:`joint_inertia_diagonal`),
    for the spec's kp and armature (or the ones given), three significant digits."""
    from warpcatch.assets.spec import load_spec

    rs = load_spec(spec_path)
    kp, arm = dict(kp_by_joint or {}), dict(armature_by_joint or {})
    for group in (rs.arm, rs.hand):
        if group is None:
            continue
        if group.kp is not None:
            kp = {**dict(zip(group.joints, group.kp)), **kp}
        if group.armature is not None:
            arm = {**dict(zip(group.joints, group.armature)), **arm}
    m = joint_inertia_diagonal(urdf, spec_path, q_by_joint)
    return {j: float(f"{2.0 * math.sqrt(k * (m[j] + arm.get(j, 0.0))):.3g}") for j, k in kp.items() if j in m}
