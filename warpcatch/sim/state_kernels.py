"""Warp kernels the simulator runs over all worlds: resets, holding, perturbation, IK, state.

This module holds the kernels that read and write the simulator's state (resets, key-points,
palm frame, contacts, flags) and none of the paper's equations, whose kernels (rewards,
approach vector, noisy filtered observations) live in :mod:`warpcatch.sim.kernels`.

These know the scene's layout (indices passed in as arrays) and nothing of tasks. Every kernel
takes a per-world mask or runs over every world; none loops over worlds on the host.

Signatures follow :mod:`warpcatch.sim.kernels`' convention (after mujoco_warp's): ``# In:``
then ``# Out:`` groups, ``_in`` on arrays only read, ``_out`` on arrays written (or read and
written), no suffix on scalars. Each kernel has a ``launch_<kernel>`` wrapper whose keyword-only
arguments are the kernel's parameters by name, passed on as ``inputs=[...]`` and
``outputs=[...]`` in the signature's order; the launch dimension follows from the arrays.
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
    # In:
    mask_in: wp.array(dtype=wp.int32),
    #   per-world reset values (host-sampled, uploaded)
    obj_pos_in: wp.array(dtype=wp.vec3),
    obj_quat_in: wp.array(dtype=wp.vec4),  # w x y z
    obj_linvel_in: wp.array(dtype=wp.vec3),
    obj_angvel_in: wp.array(dtype=wp.vec3),  # world frame
    hold_in: wp.array(dtype=wp.int32),
    #   robot layout: arm joints first (NARM), then the hand's; values per world
    robot_qpos_adr_in: wp.array(dtype=wp.int32),
    robot_dof_adr_in: wp.array(dtype=wp.int32),
    robot_act_in: wp.array(dtype=wp.int32),
    robot_q_in: wp.array2d(dtype=wp.float32),  # (nworld, nrobot) joint positions
    robot_qd_in: wp.array2d(dtype=wp.float32),  # (nworld, nrobot) joint velocities
    obj_qadr: int,
    obj_dadr: int,
    nv: int,
    #   gravity on the object alone (SimConfig.gravity_compensation): mass of each world's variant
    variant_in: wp.array(dtype=wp.int32),
    variant_mass_in: wp.array(dtype=wp.float32),
    obj_body: int,
    object_gravity: wp.vec3,  # zero when the model keeps its own gravity
    # Out:
    xfrc_applied_out: wp.array2d(dtype=wp.spatial_vector),
    qpos_out: wp.array2d(dtype=wp.float32),
    qvel_out: wp.array2d(dtype=wp.float32),
    ctrl_out: wp.array2d(dtype=wp.float32),
    qacc_warmstart_out: wp.array2d(dtype=wp.float32),
    time_out: wp.array(dtype=wp.float32),
    hold_out: wp.array(dtype=wp.int32),
    hold_pos_out: wp.array(dtype=wp.vec3),
    hold_quat_out: wp.array(dtype=wp.vec4),
    #   the servo's state and the commands: held at the reset configuration
    servo_target_out: wp.array2d(dtype=wp.float32),  # (nworld, NARM)
    servo_vel_out: wp.array2d(dtype=wp.float32),
    cmd_vel_out: wp.array2d(dtype=wp.float32),
    cmd_acc_out: wp.array2d(dtype=wp.float32),
    finger_pos_out: wp.array2d(dtype=wp.float32),  # (nworld, nhand)
    finger_targets_out: wp.array2d(dtype=wp.float32),
    twist_out: wp.array2d(dtype=wp.float32),
    peak_qd_out: wp.array2d(dtype=wp.float32),
    pose_count_out: wp.array(dtype=wp.int32),  # the estimator's ring buffer starts again ...
    pose_hist_pos_out: wp.array2d(dtype=wp.vec3),  # ... with the reset pose as its first sample
    pose_hist_quat_out: wp.array2d(dtype=wp.vec4),
    pose_hist_time_out: wp.array2d(dtype=wp.float32),
):
    w = wp.tid()
    if mask_in[w] == 0:
        return
    pose_count_out[w] = 1
    pose_hist_pos_out[w, 0] = obj_pos_in[w]
    pose_hist_quat_out[w, 0] = obj_quat_in[w]
    pose_hist_time_out[w, 0] = 0.0
    for i in range(nv):
        qvel_out[w, i] = 0.0
        qacc_warmstart_out[w, i] = 0.0
    for i in range(robot_qpos_adr_in.shape[0]):
        rq = robot_q_in[w, i]
        rqd = robot_qd_in[w, i]
        qpos_out[w, robot_qpos_adr_in[i]] = rq
        qvel_out[w, robot_dof_adr_in[i]] = rqd
        ctrl_out[w, robot_act_in[i]] = rq
        if i < NARM:
            servo_target_out[w, i] = rq
            servo_vel_out[w, i] = rqd
            cmd_vel_out[w, i] = rqd
            cmd_acc_out[w, i] = 0.0
            peak_qd_out[w, i] = wp.abs(rqd)
        else:
            finger_pos_out[w, i - NARM] = rq
            finger_targets_out[w, i - NARM] = rq
    for i in range(6):
        twist_out[w, i] = 0.0
    p = obj_pos_in[w]
    q = obj_quat_in[w]
    for i in range(3):
        qpos_out[w, obj_qadr + i] = p[i]
    for i in range(4):
        qpos_out[w, obj_qadr + 3 + i] = q[i]
    f = variant_mass_in[variant_in[w]] * object_gravity
    xfrc_applied_out[w, obj_body] = wp.spatial_vector(f[0], f[1], f[2], 0.0, 0.0, 0.0)
    held = hold_in[w]
    hold_out[w] = held
    hold_pos_out[w] = p
    hold_quat_out[w] = q
    if held == 0:
        v = obj_linvel_in[w]
        # free-joint angular velocity is in the body frame: w_local = R^T w_world
        rot = wp.quat(q[1], q[2], q[3], q[0])
        wl = wp.quat_rotate_inv(rot, obj_angvel_in[w])
        for i in range(3):
            qvel_out[w, obj_dadr + i] = v[i]
            qvel_out[w, obj_dadr + 3 + i] = wl[i]
    time_out[w] = 0.0


@wp.kernel
def set_variants(
    # In:
    mask_in: wp.array(dtype=wp.int32),
    variant_in: wp.array(dtype=wp.int32),
    geom_ids_in: wp.array(dtype=wp.int32),
    geom_variant_in: wp.array(dtype=wp.int32),
    geom_base_pos_in: wp.array(dtype=wp.vec3),
    geom_base_size_in: wp.array(dtype=wp.vec3),
    geom_base_rbound_in: wp.array(dtype=wp.float32),
    inactive_size: float,
    inertial_in: wp.array2d(dtype=wp.float32),  # (nvariant, 10): ipos iquat inertia
    mass_in: wp.array(dtype=wp.float32),  # (nvariant,)
    body: int,
    geom_base_dataid_in: wp.array(dtype=wp.int32),  # -1: not a mesh
    geom_base_aabb_in: wp.array2d(dtype=wp.vec3),  # (ngeom_var, 2): centre, half size
    inactive_mesh: int,  # mesh id of the tiny tetrahedron; -1: no mesh variants
    # Out:
    #   mujoco_warp Model
    geom_pos_out: wp.array2d(dtype=wp.vec3),
    geom_size_out: wp.array2d(dtype=wp.vec3),
    geom_rbound_out: wp.array2d(dtype=wp.float32),
    geom_dataid_out: wp.array2d(dtype=wp.int32),
    geom_aabb_out: wp.array3d(dtype=wp.vec3),
    body_mass_out: wp.array2d(dtype=wp.float32),
    body_ipos_out: wp.array2d(dtype=wp.vec3),
    body_iquat_out: wp.array2d(dtype=wp.quat),
    body_inertia_out: wp.array2d(dtype=wp.vec3),
):
    """Pick each reset world's object: its geoms at full size, the other variants' geoms
    shrunk to a point at the body origin (inside the active object, so they never touch
    anything), and the body's inertial frame set to the active object's. A mesh geom (sizes do
    not scale meshes) shows its own mesh when active and the tiny ``inactive_mesh`` otherwise."""
    w, j = wp.tid()
    if mask_in[w] == 0:
        return
    v = variant_in[w]
    g = geom_ids_in[j]
    mesh = inactive_mesh >= 0 and geom_base_dataid_in[j] >= 0
    if geom_variant_in[j] == v:
        geom_pos_out[w, g] = geom_base_pos_in[j]
        geom_size_out[w, g] = geom_base_size_in[j]
        geom_rbound_out[w, g] = geom_base_rbound_in[j]
        if mesh:
            geom_dataid_out[w, g] = geom_base_dataid_in[j]
            geom_aabb_out[w, g, 0] = geom_base_aabb_in[j, 0]
            geom_aabb_out[w, g, 1] = geom_base_aabb_in[j, 1]
    else:
        geom_pos_out[w, g] = wp.vec3(0.0)
        geom_size_out[w, g] = wp.vec3(inactive_size)
        geom_rbound_out[w, g] = inactive_size
        if mesh:
            geom_dataid_out[w, g] = inactive_mesh
            geom_aabb_out[w, g, 0] = wp.vec3(0.0)
            geom_aabb_out[w, g, 1] = wp.vec3(inactive_size)
    if j == 0:
        body_mass_out[w, body] = mass_in[v]
        body_ipos_out[w, body] = wp.vec3(inertial_in[v, 0], inertial_in[v, 1], inertial_in[v, 2])
        # mujoco_warp keeps MuJoCo's w-first order inside wp.quat
        body_iquat_out[w, body] = wp.quat(inertial_in[v, 3], inertial_in[v, 4], inertial_in[v, 5], inertial_in[v, 6])
        body_inertia_out[w, body] = wp.vec3(inertial_in[v, 7], inertial_in[v, 8], inertial_in[v, 9])


@wp.kernel
def object_forces(
    # In:
    variant_in: wp.array(dtype=wp.int32),
    variant_mass_in: wp.array(dtype=wp.float32),
    variant_inertial_in: wp.array2d(dtype=wp.float32),  # (nvariant, 10): ipos(3) iquat(4) inertia(3)
    obj_body: int,
    obj_qadr: int,
    obj_dadr: int,
    object_gravity: wp.vec3,  # zero when the model keeps its own gravity
    linear_rate: float,  # 1/s
    angular_rate: float,  # 1/s
    qpos_in: wp.array2d(dtype=wp.float32),
    qvel_in: wp.array2d(dtype=wp.float32),
    # Out:
    xfrc_applied_out: wp.array2d(dtype=wp.spatial_vector),
):
    """Gravity (where the model has none) and Stokes drag on each world's object, every step.

    Drag (paper III-A) as rates, the same for every object whatever its mass or shape:
    dv/dt = -linear_rate v and, about each principal axis k, dw_k/dt = -angular_rate w_k,
    i.e. the force -m linear_rate v and the torque -angular_rate I_world w with the object's
    own mass and inertia (per variant). The world angular momentum then decays as
    exp(-angular_rate t) with a fixed direction, whatever the axis of the spin.
    """
    w = wp.tid()
    v = variant_in[w]
    m = variant_mass_in[v]
    q = wp.quat(qpos_in[w, obj_qadr + 4], qpos_in[w, obj_qadr + 5], qpos_in[w, obj_qadr + 6],
                qpos_in[w, obj_qadr + 3])
    qi = wp.quat(variant_inertial_in[v, 4], variant_inertial_in[v, 5], variant_inertial_in[v, 6],
                 variant_inertial_in[v, 3])
    lin = wp.vec3(qvel_in[w, obj_dadr], qvel_in[w, obj_dadr + 1], qvel_in[w, obj_dadr + 2])
    ang_local = wp.vec3(qvel_in[w, obj_dadr + 3], qvel_in[w, obj_dadr + 4], qvel_in[w, obj_dadr + 5])
    # angular velocity in the principal frame: body -> principal is conj(iquat)
    ang_p = wp.quat_rotate_inv(qi, ang_local)
    inertia = wp.vec3(variant_inertial_in[v, 7], variant_inertial_in[v, 8], variant_inertial_in[v, 9])
    tau_p = wp.vec3(-angular_rate * inertia[0] * ang_p[0], -angular_rate * inertia[1] * ang_p[1],
                    -angular_rate * inertia[2] * ang_p[2])
    tau = wp.quat_rotate(q, wp.quat_rotate(qi, tau_p))  # principal -> body -> world
    f = m * object_gravity - (m * linear_rate) * lin
    xfrc_applied_out[w, obj_body] = wp.spatial_vector(f[0], f[1], f[2], tau[0], tau[1], tau[2])


@wp.kernel
def hold_and_perturb(
    # In:
    hold_in: wp.array(dtype=wp.int32),
    hold_pos_in: wp.array(dtype=wp.vec3),
    hold_quat_in: wp.array(dtype=wp.vec4),
    perturb_time_in: wp.array(dtype=wp.float32),  # < 0: none
    perturb_dv_in: wp.array(dtype=wp.vec3),
    time_in: wp.array(dtype=wp.float32),
    obj_qadr: int,
    obj_dadr: int,
    # Out:
    perturb_done_out: wp.array(dtype=wp.int32),  # read and written
    qpos_out: wp.array2d(dtype=wp.float32),
    qvel_out: wp.array2d(dtype=wp.float32),  # read and written
):
    """Runs after every physics step: pins held objects, applies due velocity perturbations."""
    w = wp.tid()
    if hold_in[w] != 0:
        p = hold_pos_in[w]
        q = hold_quat_in[w]
        for i in range(3):
            qpos_out[w, obj_qadr + i] = p[i]
        for i in range(4):
            qpos_out[w, obj_qadr + 3 + i] = q[i]
        for i in range(6):
            qvel_out[w, obj_dadr + i] = 0.0
        return
    t = perturb_time_in[w]
    if t >= 0.0 and perturb_done_out[w] == 0 and time_in[w] >= t:
        dv = perturb_dv_in[w]
        for i in range(3):
            qvel_out[w, obj_dadr + i] = qvel_out[w, obj_dadr + i] + dv[i]
        perturb_done_out[w] = 1


@wp.func
def palm_jacobian(
    w: int,
    p: wp.vec3,
    # In:
    arm_jnt_in: wp.array(dtype=wp.int32),
    xaxis_in: wp.array2d(dtype=wp.vec3),
    xanchor_in: wp.array2d(dtype=wp.vec3),
    # Out:
    jac_out: wp.array3d(dtype=wp.float32),
):
    """Write the 6x7 Jacobian (rows: linear xyz, angular xyz) of point p into jac_out[w]."""
    for j in range(NARM):
        jid = arm_jnt_in[j]
        a = xaxis_in[w, jid]
        lin = wp.cross(a, p - xanchor_in[w, jid])
        for r in range(3):
            jac_out[w, r, j] = lin[r]
            jac_out[w, 3 + r, j] = a[r]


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
    # In:
    twist_in: wp.array2d(dtype=wp.float32),  # (nworld, 6): linear xyz, angular xyz (world frame)
    joint_vel_in: wp.array2d(dtype=wp.float32),  # (nworld, NARM): direct joint velocity command
    mode_in: wp.array(dtype=wp.int32),  # per world: 0 twist through the IK, 1 joint velocity
    active_in: wp.array(dtype=wp.int32),
    damping: float,
    dt: float,
    palm_site: int,
    arm_jnt_in: wp.array(dtype=wp.int32),
    arm_qadr_in: wp.array(dtype=wp.int32),
    vel_limit_in: wp.array(dtype=wp.float32),  # the commanded speed's limit per arm joint
    acc_limit_in: wp.array(dtype=wp.float32),
    jerk_limit_in: wp.array(dtype=wp.float32),
    posture_in: wp.array(dtype=wp.float32),  # per arm joint: the null-space term pulls towards it
    nullspace_gain: float,
    site_xpos_in: wp.array2d(dtype=wp.vec3),
    xaxis_in: wp.array2d(dtype=wp.vec3),
    xanchor_in: wp.array2d(dtype=wp.vec3),
    qpos_in: wp.array2d(dtype=wp.float32),
    # Out:
    jac_out: wp.array3d(dtype=wp.float32),  # scratch: written, then read
    dq_out: wp.array2d(dtype=wp.float32),  # the desired joint velocity, before the rate limits
    cmd_vel_out: wp.array2d(dtype=wp.float32),  # read (previous command) and written
    cmd_acc_out: wp.array2d(dtype=wp.float32),  # read (previous command) and written
):
    """Batched damped-least-squares IK and the commanded joint trajectory's limits.

    dq = J^T (J J^T + lambda^2 I)^-1 twist + (I - J^+ J) k (posture - q), with J^+ the damped
    pseudo-inverse and k = ``nullspace_gain`` (1/s; 0: no null-space term): the arm's
    redundant joint motion is pulled towards ``posture_in`` without moving the hand (up to the
    damping). Worlds in joint mode take ``joint_vel_in`` as dq instead. dq is scaled down
    uniformly so that no joint exceeds its velocity limit; the change from the previous
    command is then scaled down uniformly so that no joint exceeds its acceleration limit,
    and the change of that acceleration so that none exceeds its jerk limit (uniform scaling
    keeps the hand's direction of motion). The result, velocity and acceleration over the
    next control step, is what :func:`servo_substep` follows at every physics step.
    """
    w = wp.tid()
    if active_in[w] == 0:
        return
    dq = vec7()
    if mode_in[w] == 1:
        for j in range(NARM):
            dq[j] = joint_vel_in[w, j]
    else:
        p = site_xpos_in[w, palm_site]
        palm_jacobian(w, p, arm_jnt_in, xaxis_in, xanchor_in, jac_out)
        a = mat66()
        for r in range(6):
            for c in range(6):
                s = float(0.0)
                for j in range(NARM):
                    s = s + jac_out[w, r, j] * jac_out[w, c, j]
                if r == c:
                    s = s + damping * damping
                a[r, c] = s
        b = vec6()
        for r in range(6):
            b[r] = twist_in[w, r]
        y = solve66_spd(a, b)
        # null space: (I - J^T A^-1 J) r with r = k (posture - q), one more solve
        rn = vec7()
        jr = vec6()
        if nullspace_gain > 0.0:
            for j in range(NARM):
                rn[j] = nullspace_gain * (posture_in[j] - qpos_in[w, arm_qadr_in[j]])
            for r in range(6):
                s = float(0.0)
                for j in range(NARM):
                    s = s + jac_out[w, r, j] * rn[j]
                jr[r] = s
            jr = solve66_spd(a, jr)
        for j in range(NARM):
            s = float(0.0)
            for r in range(6):
                s = s + jac_out[w, r, j] * (y[r] - jr[r])
            dq[j] = s + rn[j]
    scale = float(1.0)
    for j in range(NARM):
        lim = vel_limit_in[j]
        if wp.abs(dq[j]) > lim:
            scale = wp.min(scale, lim / wp.abs(dq[j]))
    acc_scale = float(1.0)
    for j in range(NARM):
        dq[j] = dq[j] * scale
        dq_out[w, j] = dq[j]
        need = wp.abs(dq[j] - cmd_vel_out[w, j]) / dt
        if need > acc_limit_in[j]:
            acc_scale = wp.min(acc_scale, acc_limit_in[j] / need)
    jerk_scale = float(1.0)
    for j in range(NARM):
        acc = (dq[j] - cmd_vel_out[w, j]) / dt * acc_scale
        need = wp.abs(acc - cmd_acc_out[w, j]) / dt
        if need > jerk_limit_in[j]:
            jerk_scale = wp.min(jerk_scale, jerk_limit_in[j] / need)
    for j in range(NARM):
        acc = (dq[j] - cmd_vel_out[w, j]) / dt * acc_scale
        acc = cmd_acc_out[w, j] + (acc - cmd_acc_out[w, j]) * jerk_scale
        cmd_acc_out[w, j] = acc
        cmd_vel_out[w, j] = cmd_vel_out[w, j] + acc * dt


@wp.kernel
def servo_substep(
    # In:
    active_in: wp.array(dtype=wp.int32),
    h: float,  # physics step
    cmd_vel_in: wp.array2d(dtype=wp.float32),  # (nworld, NARM): velocity at the control step's end
    cmd_acc_in: wp.array2d(dtype=wp.float32),  # its acceleration over the control step
    arm_qadr_in: wp.array(dtype=wp.int32),
    arm_act_in: wp.array(dtype=wp.int32),
    max_lead_in: wp.array(dtype=wp.float32),
    q_lo_in: wp.array(dtype=wp.float32),
    q_hi_in: wp.array(dtype=wp.float32),
    vel_ff_in: wp.array(dtype=wp.float32),  # kv / kp per arm joint
    acc_ff_in: wp.array(dtype=wp.float32),  # I / kp per arm joint (the servo's design inertia)
    finger_targets_in: wp.array2d(dtype=wp.float32),  # (nworld, nhand): commanded finger positions
    hand_act_in: wp.array(dtype=wp.int32),
    hand_lo_in: wp.array(dtype=wp.float32),
    hand_hi_in: wp.array(dtype=wp.float32),
    hand_vel_limit_in: wp.array(dtype=wp.float32),
    arm_dadr_in: wp.array(dtype=wp.int32),
    qpos_in: wp.array2d(dtype=wp.float32),
    qvel_in: wp.array2d(dtype=wp.float32),
    # Out:
    servo_vel_out: wp.array2d(dtype=wp.float32),  # read and written: the reference velocity now
    servo_target_out: wp.array2d(dtype=wp.float32),  # read and written: the reference position now
    finger_pos_out: wp.array2d(dtype=wp.float32),  # read and written: the rate-limited finger reference
    ctrl_out: wp.array2d(dtype=wp.float32),
    peak_qd_out: wp.array2d(dtype=wp.float32),  # read and written: largest |arm joint speed| since reset
):
    """One physics step of every joint servo's reference trajectory.

    Arm: the reference velocity moves by the commanded acceleration towards the commanded
    velocity, the reference position integrates it (kept within ``max_lead_in`` of the
    measured joint and inside its range, where the velocity stops), and the position actuator
    gets ctrl = target + (kv / kp) v + (I / kp) a: with the actuator's force kp (ctrl - q) -
    kv qdot, that is a PD servo on the reference's position and velocity error with an
    inertial feed-forward, inside the actuator's force range. Fingers: the reference moves
    towards the commanded target at most at the joint's velocity limit. ``peak_qd_out`` keeps
    the largest arm joint speed seen at a physics step since the world's reset.
    """
    w = wp.tid()
    if active_in[w] == 0:
        return
    for j in range(NARM):
        peak_qd_out[w, j] = wp.max(peak_qd_out[w, j], wp.abs(qvel_in[w, arm_dadr_in[j]]))
        a = cmd_acc_in[w, j]
        v_end = cmd_vel_in[w, j]
        v = servo_vel_out[w, j] + a * h
        if a > 0.0:
            v = wp.min(v, v_end)
        elif a < 0.0:
            v = wp.max(v, v_end)
        else:
            v = v_end
        q = qpos_in[w, arm_qadr_in[j]]
        t = servo_target_out[w, j] + v * h
        t = wp.clamp(t, q - max_lead_in[j], q + max_lead_in[j])
        if t <= q_lo_in[j] or t >= q_hi_in[j]:
            t = wp.clamp(t, q_lo_in[j], q_hi_in[j])
            v = 0.0
            a = 0.0
        servo_target_out[w, j] = t
        servo_vel_out[w, j] = v
        ctrl_out[w, arm_act_in[j]] = t + vel_ff_in[j] * v + acc_ff_in[j] * a
    for j in range(hand_act_in.shape[0]):
        goal = wp.clamp(finger_targets_in[w, j], hand_lo_in[j], hand_hi_in[j])
        pos = finger_pos_out[w, j]
        step = hand_vel_limit_in[j] * h
        pos = pos + wp.clamp(goal - pos, -step, step)
        finger_pos_out[w, j] = pos
        ctrl_out[w, hand_act_in[j]] = pos


@wp.kernel
def record_pose_sample(
    # In:
    obj_qadr: int,
    qpos_in: wp.array2d(dtype=wp.float32),
    time_in: wp.array(dtype=wp.float32),
    # Out:
    count_out: wp.array(dtype=wp.int32),  # read and written: samples taken since the world's reset
    hist_pos_out: wp.array2d(dtype=wp.vec3),  # (nworld, L) ring buffer
    hist_quat_out: wp.array2d(dtype=wp.vec4),  # (nworld, L), w x y z
    hist_time_out: wp.array2d(dtype=wp.float32),  # (nworld, L), simulated time of the sample
):
    """One estimator tick: the object's pose into each world's ring buffer (slot count % L)."""
    w = wp.tid()
    c = count_out[w]
    k = c % hist_pos_out.shape[1]
    hist_pos_out[w, k] = wp.vec3(qpos_in[w, obj_qadr], qpos_in[w, obj_qadr + 1], qpos_in[w, obj_qadr + 2])
    hist_quat_out[w, k] = wp.vec4(qpos_in[w, obj_qadr + 3], qpos_in[w, obj_qadr + 4], qpos_in[w, obj_qadr + 5],
                                  qpos_in[w, obj_qadr + 6])
    hist_time_out[w, k] = time_in[w]
    count_out[w] = c + 1


@wp.kernel
def observe(
    # In:
    #   scene layout
    obj_body: int,
    obj_qadr: int,
    obj_dadr: int,
    palm_site: int,
    palm_body: int,  # the palm site's body
    palm_site_quat: wp.quat,  # the site's rotation in that body's frame (warp's x, y, z, w)
    kp_sites_in: wp.array(dtype=wp.int32),
    arm_jnt_in: wp.array(dtype=wp.int32),
    arm_qadr_in: wp.array(dtype=wp.int32),
    arm_dadr_in: wp.array(dtype=wp.int32),
    arm_act_in: wp.array(dtype=wp.int32),
    hand_qadr_in: wp.array(dtype=wp.int32),
    q_lo_in: wp.array(dtype=wp.float32),
    q_hi_in: wp.array(dtype=wp.float32),
    vel_limit_in: wp.array(dtype=wp.float32),
    torque_limit_in: wp.array(dtype=wp.float32),
    pos_margin: float,
    diverge_speed: float,
    palm_normal_local: wp.vec3,
    palm_major_local: wp.vec3,
    nq: int,
    nv: int,
    #   mujoco_warp Data
    qpos_in: wp.array2d(dtype=wp.float32),
    qvel_in: wp.array2d(dtype=wp.float32),
    qacc_in: wp.array2d(dtype=wp.float32),
    xquat_in: wp.array2d(dtype=wp.quat),
    site_xpos_in: wp.array2d(dtype=wp.vec3),
    xaxis_in: wp.array2d(dtype=wp.vec3),
    xanchor_in: wp.array2d(dtype=wp.vec3),
    actuator_force_in: wp.array2d(dtype=wp.float32),
    # Out:
    jac_out: wp.array3d(dtype=wp.float32),  # written, then read
    obj_pos_out: wp.array(dtype=wp.vec3),
    obj_quat_out: wp.array(dtype=wp.vec4),
    obj_linvel_out: wp.array(dtype=wp.vec3),
    obj_angvel_out: wp.array(dtype=wp.vec3),
    obj_linacc_out: wp.array(dtype=wp.vec3),
    obj_angacc_out: wp.array(dtype=wp.vec3),
    palm_pos_out: wp.array(dtype=wp.vec3),
    palm_quat_out: wp.array(dtype=wp.vec4),
    palm_linvel_out: wp.array(dtype=wp.vec3),
    palm_angvel_out: wp.array(dtype=wp.vec3),
    palm_normal_out: wp.array(dtype=wp.vec3),
    palm_major_out: wp.array(dtype=wp.vec3),
    kp_pos_out: wp.array2d(dtype=wp.vec3),
    finger_q_out: wp.array2d(dtype=wp.float32),
    arm_q_out: wp.array2d(dtype=wp.float32),
    manipulability_out: wp.array(dtype=wp.float32),
    flags_out: wp.array(dtype=wp.int32),
):
    w = wp.tid()
    # object state (free joint: linear in world frame, angular in body frame)
    xq = xquat_in[w, obj_body]  # w-first (mujoco_warp convention)
    oq = wp.quat(xq[1], xq[2], xq[3], xq[0])  # warp's x, y, z, w
    obj_pos_out[w] = wp.vec3(qpos_in[w, obj_qadr], qpos_in[w, obj_qadr + 1], qpos_in[w, obj_qadr + 2])
    obj_quat_out[w] = wp.vec4(qpos_in[w, obj_qadr + 3], qpos_in[w, obj_qadr + 4], qpos_in[w, obj_qadr + 5],
                              qpos_in[w, obj_qadr + 6])
    obj_linvel_out[w] = wp.vec3(qvel_in[w, obj_dadr], qvel_in[w, obj_dadr + 1], qvel_in[w, obj_dadr + 2])
    obj_angvel_out[w] = wp.quat_rotate(oq, wp.vec3(qvel_in[w, obj_dadr + 3], qvel_in[w, obj_dadr + 4],
                                                   qvel_in[w, obj_dadr + 5]))
    obj_linacc_out[w] = wp.vec3(qacc_in[w, obj_dadr], qacc_in[w, obj_dadr + 1], qacc_in[w, obj_dadr + 2])
    obj_angacc_out[w] = wp.quat_rotate(oq, wp.vec3(qacc_in[w, obj_dadr + 3], qacc_in[w, obj_dadr + 4],
                                                   qacc_in[w, obj_dadr + 5]))

    flag = int(0)
    for i in range(nq):
        if not wp.isfinite(qpos_in[w, i]):
            flag = flag | 8
    for i in range(nv):
        v = qvel_in[w, i]
        if not wp.isfinite(v):
            flag = flag | 8
        elif wp.abs(v) > diverge_speed:
            flag = flag | 16

    nk = kp_sites_in.shape[0]
    for i in range(nk):
        kp_pos_out[w, i] = site_xpos_in[w, kp_sites_in[i]]
    for i in range(hand_qadr_in.shape[0]):
        finger_q_out[w, i] = qpos_in[w, hand_qadr_in[i]]

    if arm_jnt_in.shape[0] > 0:
        p = site_xpos_in[w, palm_site]
        # the palm frame from its body's rotation (MuJoCo's own site_xmat is the same product;
        # mujoco_warp 4.2 keeps site_xquat in its place, 4.0 site_xmat: this reads neither)
        bq = xquat_in[w, palm_body]  # w-first
        rm = wp.quat_to_matrix(wp.quat(bq[1], bq[2], bq[3], bq[0]) * palm_site_quat)
        palm_pos_out[w] = p
        pq = wp.quat_from_matrix(rm)
        palm_quat_out[w] = wp.vec4(pq[3], pq[0], pq[1], pq[2])
        palm_normal_out[w] = rm * palm_normal_local
        palm_major_out[w] = rm * palm_major_local
        palm_jacobian(w, p, arm_jnt_in, xaxis_in, xanchor_in, jac_out)
        lv = wp.vec3(0.0)
        av = wp.vec3(0.0)
        for j in range(NARM):
            qd = qvel_in[w, arm_dadr_in[j]]
            q = qpos_in[w, arm_qadr_in[j]]
            arm_q_out[w, j] = q
            for r in range(3):
                lv[r] = lv[r] + jac_out[w, r, j] * qd
                av[r] = av[r] + jac_out[w, 3 + r, j] * qd
            if q < q_lo_in[j] + pos_margin or q > q_hi_in[j] - pos_margin:
                flag = flag | 1
            if wp.abs(qd) > vel_limit_in[j]:
                flag = flag | 2
            if wp.abs(actuator_force_in[w, arm_act_in[j]]) >= 0.999 * torque_limit_in[j]:
                flag = flag | 4
        palm_linvel_out[w] = lv
        palm_angvel_out[w] = av
        # manipulability sqrt(det(J J^T)) of the 6x7 Jacobian, via Cholesky of J J^T
        a = mat66()
        for r in range(6):
            for c in range(6):
                s = float(0.0)
                for j in range(NARM):
                    s = s + jac_out[w, r, j] * jac_out[w, c, j]
                a[r, c] = s
        # sqrt(det(J J^T)) = product of the Cholesky factor's diagonal
        l = cholesky66(a)
        m = float(1.0)
        for i in range(6):
            m = m * l[i, i]
        manipulability_out[w] = m
    flags_out[w] = flag


@wp.kernel
def clear_contacts(
    # In:
    mask_in: wp.array(dtype=wp.int32),
    use_mask: int,
    # Out:
    kp_contact_out: wp.array2d(dtype=wp.int32),
    kp_link_contact_out: wp.array2d(dtype=wp.int32),
    floor_contact_out: wp.array(dtype=wp.int32),
    robot_contact_out: wp.array(dtype=wp.int32),
):
    w, i = wp.tid()
    if use_mask != 0 and mask_in[w] == 0:
        return
    kp_contact_out[w, i] = 0
    kp_link_contact_out[w, i] = 0
    if i == 0:
        floor_contact_out[w] = 0
        robot_contact_out[w] = 0


@wp.kernel
def contact_flags(
    # In:
    #   mujoco_warp Data / Model
    nacon_in: wp.array(dtype=wp.int32),
    contact_geom_in: wp.array(dtype=wp.vec2i),
    contact_worldid_in: wp.array(dtype=wp.int32),
    contact_pos_in: wp.array(dtype=wp.vec3),
    contact_dist_in: wp.array(dtype=wp.float32),
    geom_bodyid_in: wp.array(dtype=wp.int32),
    #   scene layout
    obj_body: int,
    floor_geom: int,
    kp_sites_in: wp.array(dtype=wp.int32),
    kp_bodies_in: wp.array(dtype=wp.int32),
    kp_radius: float,
    site_xpos_in: wp.array2d(dtype=wp.vec3),
    # Out:
    kp_contact_out: wp.array2d(dtype=wp.int32),
    kp_link_contact_out: wp.array2d(dtype=wp.int32),
    floor_contact_out: wp.array(dtype=wp.int32),
    robot_contact_out: wp.array(dtype=wp.int32),
):
    """Per contact: object–floor, object–robot, and which key-points it touches (n_c).

    A key-point touches the object when a contact between the object and the key-point's own
    link lies within ``kp_radius`` of the key-point; ``kp_link_contact_out`` marks the
    key-points whose link touches the object anywhere.
    """
    c = wp.tid()
    if c >= nacon_in[0]:
        return
    if contact_dist_in[c] > 0.0:
        return
    g0 = contact_geom_in[c][0]
    g1 = contact_geom_in[c][1]
    if g0 < 0 or g1 < 0:
        return
    b0 = geom_bodyid_in[g0]
    b1 = geom_bodyid_in[g1]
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
    w = contact_worldid_in[c]
    if og == floor_geom:
        floor_contact_out[w] = 1
        return
    robot_contact_out[w] = 1
    p = contact_pos_in[c]
    for i in range(kp_sites_in.shape[0]):
        if kp_bodies_in[i] == other:
            kp_link_contact_out[w, i] = 1
            if wp.length(site_xpos_in[w, kp_sites_in[i]] - p) < kp_radius:
                kp_contact_out[w, i] = 1


# --- launch wrappers -----------------------------------------------------------------------
# Keyword-only, named as the kernels' parameters; launched on the current (scoped) device.
def launch_reset_worlds(
    *,
    # In:
    mask_in, obj_pos_in, obj_quat_in, obj_linvel_in, obj_angvel_in, hold_in,
    robot_qpos_adr_in, robot_dof_adr_in, robot_act_in, robot_q_in, robot_qd_in, obj_qadr, obj_dadr, nv,
    variant_in, variant_mass_in, obj_body, object_gravity,
    # Out:
    xfrc_applied_out, qpos_out, qvel_out, ctrl_out, qacc_warmstart_out, time_out,
    hold_out, hold_pos_out, hold_quat_out,
    servo_target_out, servo_vel_out, cmd_vel_out, cmd_acc_out, finger_pos_out, finger_targets_out, twist_out,
    peak_qd_out, pose_count_out, pose_hist_pos_out, pose_hist_quat_out, pose_hist_time_out,
):
    """One thread per world (``mask_in``'s length)."""
    wp.launch(
        reset_worlds, dim=mask_in.shape[0],
        inputs=[mask_in, obj_pos_in, obj_quat_in, obj_linvel_in, obj_angvel_in, hold_in,
                robot_qpos_adr_in, robot_dof_adr_in, robot_act_in, robot_q_in, robot_qd_in, obj_qadr, obj_dadr, nv,
                variant_in, variant_mass_in, obj_body, object_gravity],
        outputs=[xfrc_applied_out, qpos_out, qvel_out, ctrl_out, qacc_warmstart_out, time_out,
                 hold_out, hold_pos_out, hold_quat_out,
                 servo_target_out, servo_vel_out, cmd_vel_out, cmd_acc_out, finger_pos_out, finger_targets_out,
                 twist_out, peak_qd_out, pose_count_out, pose_hist_pos_out, pose_hist_quat_out,
                 pose_hist_time_out],
    )


def launch_set_variants(
    *,
    # In:
    mask_in, variant_in, geom_ids_in, geom_variant_in, geom_base_pos_in, geom_base_size_in,
    geom_base_rbound_in, inactive_size, inertial_in, mass_in, body, geom_base_dataid_in, geom_base_aabb_in,
    inactive_mesh,
    # Out:
    geom_pos_out, geom_size_out, geom_rbound_out, geom_dataid_out, geom_aabb_out, body_mass_out, body_ipos_out,
    body_iquat_out, body_inertia_out,
):
    """One thread per (world, variant geom)."""
    wp.launch(
        set_variants, dim=(mask_in.shape[0], geom_ids_in.shape[0]),
        inputs=[mask_in, variant_in, geom_ids_in, geom_variant_in, geom_base_pos_in, geom_base_size_in,
                geom_base_rbound_in, inactive_size, inertial_in, mass_in, body, geom_base_dataid_in,
                geom_base_aabb_in, inactive_mesh],
        outputs=[geom_pos_out, geom_size_out, geom_rbound_out, geom_dataid_out, geom_aabb_out, body_mass_out,
                 body_ipos_out, body_iquat_out, body_inertia_out],
    )


def launch_object_forces(
    *,
    # In:
    variant_in, variant_mass_in, variant_inertial_in, obj_body, obj_qadr, obj_dadr, object_gravity,
    linear_rate, angular_rate, qpos_in, qvel_in,
    # Out:
    xfrc_applied_out,
):
    """One thread per world (``variant_in``'s length)."""
    wp.launch(
        object_forces, dim=variant_in.shape[0],
        inputs=[variant_in, variant_mass_in, variant_inertial_in, obj_body, obj_qadr, obj_dadr, object_gravity,
                linear_rate, angular_rate, qpos_in, qvel_in],
        outputs=[xfrc_applied_out],
    )


def launch_hold_and_perturb(
    *,
    # In:
    hold_in, hold_pos_in, hold_quat_in, perturb_time_in, perturb_dv_in, time_in, obj_qadr, obj_dadr,
    # Out:
    perturb_done_out, qpos_out, qvel_out,
):
    """One thread per world (``hold_in``'s length)."""
    wp.launch(
        hold_and_perturb, dim=hold_in.shape[0],
        inputs=[hold_in, hold_pos_in, hold_quat_in, perturb_time_in, perturb_dv_in, time_in, obj_qadr, obj_dadr],
        outputs=[perturb_done_out, qpos_out, qvel_out],
    )


def launch_ik_twist_to_targets(
    *,
    # In:
    twist_in, joint_vel_in, mode_in, active_in, damping, dt, palm_site, arm_jnt_in, arm_qadr_in,
    vel_limit_in, acc_limit_in, jerk_limit_in, posture_in, nullspace_gain,
    site_xpos_in, xaxis_in, xanchor_in, qpos_in,
    # Out:
    jac_out, dq_out, cmd_vel_out, cmd_acc_out,
):
    """One thread per world (``active_in``'s length)."""
    wp.launch(
        ik_twist_to_targets, dim=active_in.shape[0],
        inputs=[twist_in, joint_vel_in, mode_in, active_in, damping, dt, palm_site, arm_jnt_in, arm_qadr_in,
                vel_limit_in, acc_limit_in, jerk_limit_in, posture_in, nullspace_gain,
                site_xpos_in, xaxis_in, xanchor_in, qpos_in],
        outputs=[jac_out, dq_out, cmd_vel_out, cmd_acc_out],
    )


def launch_servo_substep(
    *,
    # In:
    active_in, h, cmd_vel_in, cmd_acc_in, arm_qadr_in, arm_act_in, max_lead_in, q_lo_in, q_hi_in,
    vel_ff_in, acc_ff_in, finger_targets_in, hand_act_in, hand_lo_in, hand_hi_in, hand_vel_limit_in,
    arm_dadr_in, qpos_in, qvel_in,
    # Out:
    servo_vel_out, servo_target_out, finger_pos_out, ctrl_out, peak_qd_out,
):
    """One thread per world (``active_in``'s length)."""
    wp.launch(
        servo_substep, dim=active_in.shape[0],
        inputs=[active_in, h, cmd_vel_in, cmd_acc_in, arm_qadr_in, arm_act_in, max_lead_in, q_lo_in, q_hi_in,
                vel_ff_in, acc_ff_in, finger_targets_in, hand_act_in, hand_lo_in, hand_hi_in, hand_vel_limit_in,
                arm_dadr_in, qpos_in, qvel_in],
        outputs=[servo_vel_out, servo_target_out, finger_pos_out, ctrl_out, peak_qd_out],
    )


def launch_record_pose_sample(*, obj_qadr, qpos_in, time_in, count_out, hist_pos_out, hist_quat_out, hist_time_out):
    """One thread per world (``count_out``'s length)."""
    wp.launch(
        record_pose_sample, dim=count_out.shape[0],
        inputs=[obj_qadr, qpos_in, time_in],
        outputs=[count_out, hist_pos_out, hist_quat_out, hist_time_out],
    )


def launch_observe(
    *,
    # In:
    #   scene layout
    obj_body, obj_qadr, obj_dadr, palm_site, palm_body, palm_site_quat, kp_sites_in, arm_jnt_in, arm_qadr_in,
    arm_dadr_in, arm_act_in, hand_qadr_in, q_lo_in, q_hi_in, vel_limit_in, torque_limit_in, pos_margin,
    diverge_speed, palm_normal_local, palm_major_local, nq, nv,
    #   mujoco_warp Data
    qpos_in, qvel_in, qacc_in, xquat_in, site_xpos_in, xaxis_in, xanchor_in,
    actuator_force_in,
    # Out:
    jac_out, obj_pos_out, obj_quat_out, obj_linvel_out, obj_angvel_out, obj_linacc_out, obj_angacc_out,
    palm_pos_out, palm_quat_out, palm_linvel_out, palm_angvel_out, palm_normal_out, palm_major_out,
    kp_pos_out, finger_q_out, arm_q_out, manipulability_out, flags_out,
):
    """One thread per world (``flags_out``'s length)."""
    wp.launch(
        observe, dim=flags_out.shape[0],
        inputs=[
            # scene layout
            obj_body, obj_qadr, obj_dadr, palm_site, palm_body, palm_site_quat, kp_sites_in, arm_jnt_in,
            arm_qadr_in, arm_dadr_in, arm_act_in, hand_qadr_in, q_lo_in, q_hi_in, vel_limit_in, torque_limit_in,
            pos_margin, diverge_speed, palm_normal_local, palm_major_local, nq, nv,
            # mujoco_warp Data
            qpos_in, qvel_in, qacc_in, xquat_in, site_xpos_in, xaxis_in, xanchor_in,
            actuator_force_in,
        ],
        outputs=[jac_out, obj_pos_out, obj_quat_out, obj_linvel_out, obj_angvel_out, obj_linacc_out, obj_angacc_out,
                 palm_pos_out, palm_quat_out, palm_linvel_out, palm_angvel_out, palm_normal_out, palm_major_out,
                 kp_pos_out, finger_q_out, arm_q_out, manipulability_out, flags_out],
    )


def launch_clear_contacts(*, mask_in, use_mask, kp_contact_out, kp_link_contact_out, floor_contact_out,
                          robot_contact_out):
    """One thread per (world, key-point): ``kp_contact_out``'s shape. With ``use_mask`` (int)
    non-zero only the worlds whose ``mask_in`` (nworld,) int32 entry is non-zero are cleared (a
    masked reset must not wipe the contacts of the worlds it leaves alone); else all."""
    wp.launch(
        clear_contacts, dim=kp_contact_out.shape,
        inputs=[mask_in, use_mask],
        outputs=[kp_contact_out, kp_link_contact_out, floor_contact_out, robot_contact_out],
    )


def launch_contact_flags(
    *,
    naconmax,
    # In:
    nacon_in, contact_geom_in, contact_worldid_in, contact_pos_in, contact_dist_in, geom_bodyid_in,
    obj_body, floor_geom, kp_sites_in, kp_bodies_in, kp_radius, site_xpos_in,
    # Out:
    kp_contact_out, kp_link_contact_out, floor_contact_out, robot_contact_out,
):
    """One thread per contact slot (``naconmax``, mujoco_warp's contact buffer size)."""
    wp.launch(
        contact_flags, dim=naconmax,
        inputs=[nacon_in, contact_geom_in, contact_worldid_in, contact_pos_in, contact_dist_in, geom_bodyid_in,
                obj_body, floor_geom, kp_sites_in, kp_bodies_in, kp_radius, site_xpos_in],
        outputs=[kp_contact_out, kp_link_contact_out, floor_contact_out, robot_contact_out],
    )
