"""Warp kernels the simulator runs over all worlds: resets, holding, perturbation, IK, state.

These know the scene's layout (indices passed in as arrays) and nothing of tasks. Every kernel
takes a per-world mask or runs over every world; none loops over worlds on the host.
"""

from __future__ import annotations

import warp as wp

NARM = 7  # arm joints (the IK is written for a 7-DoF arm)

mat66 = wp.types.matrix(shape=(6, 6), dtype=wp.float32)
vec6 = wp.types.vector(length=6, dtype=wp.float32)
vec7 = wp.types.vector(length=7, dtype=wp.float32)

# state flag bits written by `observe`
FLAG_POS_LIMIT = 1
FLAG_VEL_LIMIT = 2
FLAG_TORQUE_LIMIT = 4
FLAG_NONFINITE = 8
FLAG_DIVERGED = 16


@wp.kernel
def reset_worlds(
    mask: wp.array(dtype=wp.int32),
    # per-world reset values (host-sampled, uploaded)
    obj_pos: wp.array(dtype=wp.vec3),
    obj_quat: wp.array(dtype=wp.vec4),  # w x y z
    obj_linvel: wp.array(dtype=wp.vec3),
    obj_angvel: wp.array(dtype=wp.vec3),  # world frame
    hold: wp.array(dtype=wp.int32),
    # robot layout
    robot_qpos_adr: wp.array(dtype=wp.int32),
    robot_qpos_val: wp.array(dtype=wp.float32),
    robot_act: wp.array(dtype=wp.int32),
    robot_act_val: wp.array(dtype=wp.float32),
    obj_qadr: int,
    obj_dadr: int,
    nv: int,
    # gravity on the object alone (SimConfig.gravity_compensation): mass of each world's variant
    variant: wp.array(dtype=wp.int32),
    variant_mass: wp.array(dtype=wp.float32),
    obj_body: int,
    object_gravity: wp.vec3,  # zero when the model keeps its own gravity
    # outputs
    xfrc_applied: wp.array2d(dtype=wp.spatial_vector),
    qpos: wp.array2d(dtype=wp.float32),
    qvel: wp.array2d(dtype=wp.float32),
    ctrl: wp.array2d(dtype=wp.float32),
    qacc_warmstart: wp.array2d(dtype=wp.float32),
    time: wp.array(dtype=wp.float32),
    hold_out: wp.array(dtype=wp.int32),
    hold_pos: wp.array(dtype=wp.vec3),
    hold_quat: wp.array(dtype=wp.vec4),
):
    w = wp.tid()
    if mask[w] == 0:
        return
    for i in range(robot_qpos_adr.shape[0]):
        qpos[w, robot_qpos_adr[i]] = robot_qpos_val[i]
    for i in range(robot_act.shape[0]):
        ctrl[w, robot_act[i]] = robot_act_val[i]
    for i in range(nv):
        qvel[w, i] = 0.0
        qacc_warmstart[w, i] = 0.0
    p = obj_pos[w]
    q = obj_quat[w]
    for i in range(3):
        qpos[w, obj_qadr + i] = p[i]
    for i in range(4):
        qpos[w, obj_qadr + 3 + i] = q[i]
    f = variant_mass[variant[w]] * object_gravity
    xfrc_applied[w, obj_body] = wp.spatial_vector(f[0], f[1], f[2], 0.0, 0.0, 0.0)
    held = hold[w]
    hold_out[w] = held
    hold_pos[w] = p
    hold_quat[w] = q
    if held == 0:
        v = obj_linvel[w]
        # free-joint angular velocity is in the body frame: w_local = R^T w_world
        rot = wp.quat(q[1], q[2], q[3], q[0])
        wl = wp.quat_rotate_inv(rot, obj_angvel[w])
        for i in range(3):
            qvel[w, obj_dadr + i] = v[i]
            qvel[w, obj_dadr + 3 + i] = wl[i]
    time[w] = 0.0


@wp.kernel
def set_variants(
    mask: wp.array(dtype=wp.int32),
    variant: wp.array(dtype=wp.int32),
    geom_ids: wp.array(dtype=wp.int32),
    geom_variant: wp.array(dtype=wp.int32),
    geom_base_pos: wp.array(dtype=wp.vec3),
    geom_base_size: wp.array(dtype=wp.vec3),
    geom_base_rbound: wp.array(dtype=wp.float32),
    inactive_size: float,
    inertial: wp.array2d(dtype=wp.float32),  # (nvariant, 10): ipos iquat inertia
    mass: wp.array(dtype=wp.float32),  # (nvariant,)
    body: int,
    geom_pos: wp.array2d(dtype=wp.vec3),
    geom_size: wp.array2d(dtype=wp.vec3),
    geom_rbound: wp.array2d(dtype=wp.float32),
    body_mass: wp.array2d(dtype=wp.float32),
    body_ipos: wp.array2d(dtype=wp.vec3),
    body_iquat: wp.array2d(dtype=wp.quat),
    body_inertia: wp.array2d(dtype=wp.vec3),
):
    """Pick each reset world's object: its geoms at full size, the other variants' geoms
    shrunk to a point at the body origin (inside the active object, so they never touch
    anything), and the body's inertial frame set to the active object's."""
    w, j = wp.tid()
    if mask[w] == 0:
        return
    v = variant[w]
    g = geom_ids[j]
    if geom_variant[j] == v:
        geom_pos[w, g] = geom_base_pos[j]
        geom_size[w, g] = geom_base_size[j]
        geom_rbound[w, g] = geom_base_rbound[j]
    else:
        geom_pos[w, g] = wp.vec3(0.0)
        geom_size[w, g] = wp.vec3(inactive_size)
        geom_rbound[w, g] = inactive_size
    if j == 0:
        body_mass[w, body] = mass[v]
        body_ipos[w, body] = wp.vec3(inertial[v, 0], inertial[v, 1], inertial[v, 2])
        # mujoco_warp keeps MuJoCo's w-first order inside wp.quat
        body_iquat[w, body] = wp.quat(inertial[v, 3], inertial[v, 4], inertial[v, 5], inertial[v, 6])
        body_inertia[w, body] = wp.vec3(inertial[v, 7], inertial[v, 8], inertial[v, 9])


@wp.kernel
def hold_and_perturb(
    hold: wp.array(dtype=wp.int32),
    hold_pos: wp.array(dtype=wp.vec3),
    hold_quat: wp.array(dtype=wp.vec4),
    perturb_time: wp.array(dtype=wp.float32),  # < 0: none
    perturb_dv: wp.array(dtype=wp.vec3),
    perturb_done: wp.array(dtype=wp.int32),
    time: wp.array(dtype=wp.float32),
    obj_qadr: int,
    obj_dadr: int,
    qpos: wp.array2d(dtype=wp.float32),
    qvel: wp.array2d(dtype=wp.float32),
):
    """Runs after every physics step: pins held objects, applies due velocity perturbations."""
    w = wp.tid()
    if hold[w] != 0:
        p = hold_pos[w]
        q = hold_quat[w]
        for i in range(3):
            qpos[w, obj_qadr + i] = p[i]
        for i in range(4):
            qpos[w, obj_qadr + 3 + i] = q[i]
        for i in range(6):
            qvel[w, obj_dadr + i] = 0.0
        return
    t = perturb_time[w]
    if t >= 0.0 and perturb_done[w] == 0 and time[w] >= t:
        dv = perturb_dv[w]
        for i in range(3):
            qvel[w, obj_dadr + i] = qvel[w, obj_dadr + i] + dv[i]
        perturb_done[w] = 1


@wp.func
def palm_jacobian(
    w: int,
    p: wp.vec3,
    arm_jnt: wp.array(dtype=wp.int32),
    xaxis: wp.array2d(dtype=wp.vec3),
    xanchor: wp.array2d(dtype=wp.vec3),
    jac: wp.array3d(dtype=wp.float32),
):
    """Write the 6x7 Jacobian (rows: linear xyz, angular xyz) of point p into jac[w]."""
    for j in range(NARM):
        jid = arm_jnt[j]
        a = xaxis[w, jid]
        lin = wp.cross(a, p - xanchor[w, jid])
        for r in range(3):
            jac[w, r, j] = lin[r]
            jac[w, 3 + r, j] = a[r]


@wp.func
def cholesky66(a: mat66) -> mat66:
    """Lower Cholesky factor of a symmetric positive (semi)definite 6x6; tiny pivots floored."""
    l = mat66()
    for i in range(6):
        for j in range(i + 1):
            s = a[i, j]
            for k in range(j):
                s = s - l[i, k] * l[j, k]
            if i == j:
                l[i, i] = wp.sqrt(wp.max(s, 1.0e-12))
            else:
                l[i, j] = s / l[j, j]
    return l


@wp.func
def solve66_spd(a: mat66, b: vec6) -> vec6:
    """Solve a x = b for a symmetric positive definite 6x6 (Cholesky)."""
    l = cholesky66(a)
    y = vec6()
    for i in range(6):
        s = b[i]
        for k in range(i):
            s = s - l[i, k] * y[k]
        y[i] = s / l[i, i]
    x = vec6()
    for ii in range(6):
        i = 5 - ii
        s = y[i]
        for k in range(i + 1, 6):
            s = s - l[k, i] * x[k]
        x[i] = s / l[i, i]
    return x


@wp.kernel
def ik_twist_to_targets(
    twist: wp.array2d(dtype=wp.float32),  # (nworld, 6): linear xyz, angular xyz (world frame)
    active: wp.array(dtype=wp.int32),
    damping: float,
    dt: float,
    max_lead: wp.array(dtype=wp.float32),  # per arm joint
    palm_site: int,
    arm_jnt: wp.array(dtype=wp.int32),
    arm_qadr: wp.array(dtype=wp.int32),
    arm_act: wp.array(dtype=wp.int32),
    vel_limit: wp.array(dtype=wp.float32),
    q_lo: wp.array(dtype=wp.float32),
    q_hi: wp.array(dtype=wp.float32),
    posture: wp.array(dtype=wp.float32),  # per arm joint: the null-space term pulls towards it
    nullspace_gain: float,
    site_xpos: wp.array2d(dtype=wp.vec3),
    xaxis: wp.array2d(dtype=wp.vec3),
    xanchor: wp.array2d(dtype=wp.vec3),
    qpos: wp.array2d(dtype=wp.float32),
    jac: wp.array3d(dtype=wp.float32),
    ctrl: wp.array2d(dtype=wp.float32),
    dq_out: wp.array2d(dtype=wp.float32),
):
    """Batched damped-least-squares IK: hand twist -> arm joint position targets.

    dq = J^T (J J^T + lambda^2 I)^-1 twist + (I - J^+ J) k (posture - q), with J^+ the damped
    pseudo-inverse and k = ``nullspace_gain`` (1/s; 0: no null-space term): the arm's
    redundant joint motion is pulled towards ``posture`` without moving the hand (up to the
    damping), so it cannot drift towards singularities and limits. dq is scaled down
    uniformly so that no joint exceeds its velocity limit; target = previous target + dq * dt,
    within ``max_lead[j]`` of the measured joint position and clipped to the joint range.
    """
    w = wp.tid()
    if active[w] == 0:
        return
    p = site_xpos[w, palm_site]
    palm_jacobian(w, p, arm_jnt, xaxis, xanchor, jac)
    a = mat66()
    for r in range(6):
        for c in range(6):
            s = float(0.0)
            for j in range(NARM):
                s = s + jac[w, r, j] * jac[w, c, j]
            if r == c:
                s = s + damping * damping
            a[r, c] = s
    b = vec6()
    for r in range(6):
        b[r] = twist[w, r]
    y = solve66_spd(a, b)
    # null space: (I - J^T A^-1 J) r with r = k (posture - q), one more solve
    rn = vec7()
    jr = vec6()
    if nullspace_gain > 0.0:
        for j in range(NARM):
            rn[j] = nullspace_gain * (posture[j] - qpos[w, arm_qadr[j]])
        for r in range(6):
            s = float(0.0)
            for j in range(NARM):
                s = s + jac[w, r, j] * rn[j]
            jr[r] = s
        jr = solve66_spd(a, jr)
    scale = float(1.0)
    dq = vec7()
    for j in range(NARM):
        s = float(0.0)
        for r in range(6):
            s = s + jac[w, r, j] * (y[r] - jr[r])
        s = s + rn[j]
        dq[j] = s
        lim = vel_limit[j]
        if wp.abs(s) > lim:
            scale = wp.min(scale, lim / wp.abs(s))
    for j in range(NARM):
        v = dq[j] * scale
        dq_out[w, j] = v
        # integrate the previous target (not the measured q, whose tracking error would
        # compound), kept within max_lead of the measured q so it cannot wind up
        q = qpos[w, arm_qadr[j]]
        target = wp.clamp(ctrl[w, arm_act[j]] + v * dt, q - max_lead[j], q + max_lead[j])
        ctrl[w, arm_act[j]] = wp.clamp(target, q_lo[j], q_hi[j])


@wp.kernel
def set_finger_targets(
    targets: wp.array2d(dtype=wp.float32),  # (nworld, nhand)
    active: wp.array(dtype=wp.int32),
    hand_act: wp.array(dtype=wp.int32),
    lo: wp.array(dtype=wp.float32),
    hi: wp.array(dtype=wp.float32),
    ctrl: wp.array2d(dtype=wp.float32),
):
    w, j = wp.tid()
    if active[w] == 0:
        return
    ctrl[w, hand_act[j]] = wp.clamp(targets[w, j], lo[j], hi[j])


@wp.kernel
def observe(
    # layout
    obj_body: int,
    obj_qadr: int,
    obj_dadr: int,
    palm_site: int,
    kp_sites: wp.array(dtype=wp.int32),
    arm_jnt: wp.array(dtype=wp.int32),
    arm_qadr: wp.array(dtype=wp.int32),
    arm_dadr: wp.array(dtype=wp.int32),
    arm_act: wp.array(dtype=wp.int32),
    hand_qadr: wp.array(dtype=wp.int32),
    q_lo: wp.array(dtype=wp.float32),
    q_hi: wp.array(dtype=wp.float32),
    vel_limit: wp.array(dtype=wp.float32),
    torque_limit: wp.array(dtype=wp.float32),
    pos_margin: float,
    diverge_speed: float,
    palm_normal_local: wp.vec3,
    palm_major_local: wp.vec3,
    nq: int,
    nv: int,
    # mujoco_warp data
    qpos: wp.array2d(dtype=wp.float32),
    qvel: wp.array2d(dtype=wp.float32),
    qacc: wp.array2d(dtype=wp.float32),
    xquat: wp.array2d(dtype=wp.quat),
    site_xpos: wp.array2d(dtype=wp.vec3),
    site_xmat: wp.array2d(dtype=wp.mat33),
    xaxis: wp.array2d(dtype=wp.vec3),
    xanchor: wp.array2d(dtype=wp.vec3),
    actuator_force: wp.array2d(dtype=wp.float32),
    # outputs
    jac: wp.array3d(dtype=wp.float32),
    obj_pos: wp.array(dtype=wp.vec3),
    obj_quat: wp.array(dtype=wp.vec4),
    obj_linvel: wp.array(dtype=wp.vec3),
    obj_angvel: wp.array(dtype=wp.vec3),
    obj_linacc: wp.array(dtype=wp.vec3),
    obj_angacc: wp.array(dtype=wp.vec3),
    palm_pos: wp.array(dtype=wp.vec3),
    palm_quat: wp.array(dtype=wp.vec4),
    palm_linvel: wp.array(dtype=wp.vec3),
    palm_angvel: wp.array(dtype=wp.vec3),
    palm_normal: wp.array(dtype=wp.vec3),
    palm_major: wp.array(dtype=wp.vec3),
    kp_pos: wp.array2d(dtype=wp.vec3),
    finger_q: wp.array2d(dtype=wp.float32),
    arm_q: wp.array2d(dtype=wp.float32),
    manipulability: wp.array(dtype=wp.float32),
    flags: wp.array(dtype=wp.int32),
):
    w = wp.tid()
    # object state (free joint: linear in world frame, angular in body frame)
    xq = xquat[w, obj_body]  # w-first (mujoco_warp convention)
    oq = wp.quat(xq[1], xq[2], xq[3], xq[0])  # warp's x, y, z, w
    obj_pos[w] = wp.vec3(qpos[w, obj_qadr], qpos[w, obj_qadr + 1], qpos[w, obj_qadr + 2])
    obj_quat[w] = wp.vec4(qpos[w, obj_qadr + 3], qpos[w, obj_qadr + 4], qpos[w, obj_qadr + 5], qpos[w, obj_qadr + 6])
    obj_linvel[w] = wp.vec3(qvel[w, obj_dadr], qvel[w, obj_dadr + 1], qvel[w, obj_dadr + 2])
    obj_angvel[w] = wp.quat_rotate(oq, wp.vec3(qvel[w, obj_dadr + 3], qvel[w, obj_dadr + 4], qvel[w, obj_dadr + 5]))
    obj_linacc[w] = wp.vec3(qacc[w, obj_dadr], qacc[w, obj_dadr + 1], qacc[w, obj_dadr + 2])
    obj_angacc[w] = wp.quat_rotate(oq, wp.vec3(qacc[w, obj_dadr + 3], qacc[w, obj_dadr + 4], qacc[w, obj_dadr + 5]))

    flag = int(0)
    for i in range(nq):
        if not wp.isfinite(qpos[w, i]):
            flag = flag | 8
    for i in range(nv):
        v = qvel[w, i]
        if not wp.isfinite(v):
            flag = flag | 8
        elif wp.abs(v) > diverge_speed:
            flag = flag | 16

    nk = kp_sites.shape[0]
    for i in range(nk):
        kp_pos[w, i] = site_xpos[w, kp_sites[i]]
    for i in range(hand_qadr.shape[0]):
        finger_q[w, i] = qpos[w, hand_qadr[i]]

    if arm_jnt.shape[0] > 0:
        p = site_xpos[w, palm_site]
        rm = site_xmat[w, palm_site]
        palm_pos[w] = p
        pq = wp.quat_from_matrix(rm)
        palm_quat[w] = wp.vec4(pq[3], pq[0], pq[1], pq[2])
        palm_normal[w] = rm * palm_normal_local
        palm_major[w] = rm * palm_major_local
        palm_jacobian(w, p, arm_jnt, xaxis, xanchor, jac)
        lv = wp.vec3(0.0)
        av = wp.vec3(0.0)
        for j in range(NARM):
            qd = qvel[w, arm_dadr[j]]
            q = qpos[w, arm_qadr[j]]
            arm_q[w, j] = q
            for r in range(3):
                lv[r] = lv[r] + jac[w, r, j] * qd
                av[r] = av[r] + jac[w, 3 + r, j] * qd
            if q < q_lo[j] + pos_margin or q > q_hi[j] - pos_margin:
                flag = flag | 1
            if wp.abs(qd) > vel_limit[j]:
                flag = flag | 2
            if wp.abs(actuator_force[w, arm_act[j]]) >= 0.999 * torque_limit[j]:
                flag = flag | 4
        palm_linvel[w] = lv
        palm_angvel[w] = av
        # manipulability sqrt(det(J J^T)) of the 6x7 Jacobian, via Cholesky of J J^T
        a = mat66()
        for r in range(6):
            for c in range(6):
                s = float(0.0)
                for j in range(NARM):
                    s = s + jac[w, r, j] * jac[w, c, j]
                a[r, c] = s
        # sqrt(det(J J^T)) = product of the Cholesky factor's diagonal
        l = cholesky66(a)
        m = float(1.0)
        for i in range(6):
            m = m * l[i, i]
        manipulability[w] = m
    flags[w] = flag


@wp.kernel
def clear_contacts(kp_contact: wp.array2d(dtype=wp.int32), floor_contact: wp.array(dtype=wp.int32),
                   robot_contact: wp.array(dtype=wp.int32)):
    w, i = wp.tid()
    kp_contact[w, i] = 0
    if i == 0:
        floor_contact[w] = 0
        robot_contact[w] = 0


@wp.kernel
def contact_flags(
    nacon: wp.array(dtype=wp.int32),
    con_geom: wp.array(dtype=wp.vec2i),
    con_world: wp.array(dtype=wp.int32),
    con_pos: wp.array(dtype=wp.vec3),
    con_dist: wp.array(dtype=wp.float32),
    geom_bodyid: wp.array(dtype=wp.int32),
    obj_body: int,
    floor_geom: int,
    kp_sites: wp.array(dtype=wp.int32),
    kp_bodies: wp.array(dtype=wp.int32),
    kp_radius: float,
    site_xpos: wp.array2d(dtype=wp.vec3),
    kp_contact: wp.array2d(dtype=wp.int32),
    floor_contact: wp.array(dtype=wp.int32),
    robot_contact: wp.array(dtype=wp.int32),
):
    """Per contact: object–floor, object–robot, and which key-points it touches (n_c).

    A key-point touches the object when a contact between the object and the key-point's own
    link lies within ``kp_radius`` of the key-point.
    """
    c = wp.tid()
    if c >= nacon[0]:
        return
    if con_dist[c] > 0.0:
        return
    g0 = con_geom[c][0]
    g1 = con_geom[c][1]
    if g0 < 0 or g1 < 0:
        return
    b0 = geom_bodyid[g0]
    b1 = geom_bodyid[g1]
    other = int(-1)
    og = int(-1)
    if b0 == obj_body:
        other = b1
        og = g1
    elif b1 == obj_body:
        other = b0
        og = g0
    else:
        return
    w = con_world[c]
    if og == floor_geom:
        floor_contact[w] = 1
        return
    robot_contact[w] = 1
    p = con_pos[c]
    for i in range(kp_sites.shape[0]):
        if kp_bodies[i] == other:
            if wp.length(site_xpos[w, kp_sites[i]] - p) < kp_radius:
                kp_contact[w, i] = 1
