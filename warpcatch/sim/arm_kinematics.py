"""Batched forward kinematics and pose IK of the arm in numpy, on the host.

The simulator's own IK (``state_kernels.ik_twist_to_targets``) turns twists into joint targets inside
the step; this module answers a different question, before any step: *is a hand pose
reachable at all?* It walks the scene's kinematic chain from the world to the palm body
(the arm's hinge joints; the fingers do not move the palm), so ``fk`` reproduces MuJoCo's
``mj_kinematics`` for the palm site (tested against it), and ``solve`` runs damped least
squares on many poses at once from a start configuration, with the joints kept inside
their ranges. Tasks use it to keep their targets inside the arm's workspace.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from warpcatch.errors import WarpcatchError
from warpcatch.geometry import axis_angle_to_mat, quat_to_mat


@dataclasses.dataclass
class _Link:
    pos: np.ndarray  # body position in the parent frame
    rot: np.ndarray  # body rotation in the parent frame
    joints: list  # (column in q, joint axis, joint anchor in the body frame, qpos0)


@dataclasses.dataclass
class PoseSolution:
    q: np.ndarray  # (B, narm) joint positions
    position_error: np.ndarray  # (B,) m, tool point to its target
    normal_dot: np.ndarray  # (B,) palm normal . desired normal
    axis_dot: np.ndarray  # (B,) |palm major axis . desired axis| (1 where there is no axis)
    manipulability: np.ndarray  # (B,) sqrt(det(J J^T)) of the palm site's 6 x narm Jacobian
    limit_distance: np.ndarray  # (B,) rad, smallest distance of a joint to its range's ends


class ArmKinematics:
    """FK, Jacobian and batched pose IK of the palm site over the arm joints of ``scene``."""

    def __init__(self, scene):
        m: mujoco.MjModel = scene.mjm
        arm = [int(j) for j in scene.arm_joints]
        if not arm or scene.palm_site < 0:
            raise WarpcatchError("arm kinematics: the scene has no robot arm or palm site")
        col = {j: i for i, j in enumerate(arm)}
        chain = []
        b = int(scene.palm_body)
        while b != 0:
            chain.append(b)
            b = int(m.body_parentid[b])
        links = []
        for b in reversed(chain):
            joints = []
            for j in range(int(m.body_jntadr[b]), int(m.body_jntadr[b] + m.body_jntnum[b])):
                if j not in col or m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                    raise WarpcatchError(f"arm kinematics: joint {j} on the palm's chain is not an arm hinge")
                joints.append((col[j], m.jnt_axis[j].astype(np.float64), m.jnt_pos[j].astype(np.float64),
                               float(m.qpos0[m.jnt_qposadr[j]])))
            links.append(_Link(m.body_pos[b].astype(np.float64), quat_to_mat(m.body_quat[b]), joints))
        if sorted(c for lk in links for c, *_ in lk.joints) != list(range(len(arm))):
            raise WarpcatchError("arm kinematics: not every arm joint moves the palm")
        self.links = links
        self.narm = len(arm)
        self.site_pos = m.site_pos[scene.palm_site].astype(np.float64)
        self.site_rot = quat_to_mat(m.site_quat[scene.palm_site])
        self.palm_normal = np.asarray(scene.palm_normal, np.float64)
        self.palm_major = np.asarray(scene.palm_major, np.float64)
        rng = m.jnt_range[arm].astype(np.float64)
        self.q_lo, self.q_hi = rng[:, 0], rng[:, 1]

    def fk(self, q: np.ndarray, tool: np.ndarray | None = None):
        """Palm site pose and the 6 x narm Jacobian (linear rows first) at the site, or at
        ``tool`` (a point given in the site frame) when given.

        q (B, narm) -> position (B, 3), rotation (B, 3, 3), jacobian (B, 6, narm).
        """
        q = np.atleast_2d(np.asarray(q, np.float64))
        nb = q.shape[0]
        pos = np.zeros((nb, 3))
        rot = np.broadcast_to(np.eye(3), (nb, 3, 3)).copy()
        axes = np.zeros((nb, self.narm, 3))
        anchors = np.zeros((nb, self.narm, 3))
        for lk in self.links:
            pos = pos + rot @ lk.pos
            rot = rot @ lk.rot
            for c, axis, anchor, q0 in lk.joints:
                xa = pos + rot @ anchor
                axes[:, c] = rot @ axis
                anchors[:, c] = xa
                rot = rot @ axis_angle_to_mat(axis, q[:, c] - q0)
                pos = xa - rot @ anchor
        p = pos + rot @ self.site_pos
        r = rot @ self.site_rot
        point = p if tool is None else p + r @ np.asarray(tool, np.float64)
        jac = np.concatenate([np.cross(axes, point[:, None, :] - anchors), axes], axis=2).transpose(0, 2, 1)
        return p, r, jac

    def solve(self, q0, tool, pos, normal, axis=None, iters: int = 60, damping: float = 0.05,
              max_step: float = 0.2, limit_margin: float = 0.05, signed_axis: bool = False) -> PoseSolution:
        """Damped least squares from ``q0`` towards the hand pose that puts ``tool`` (a point in
        the palm-site frame) on ``pos``, the palm normal along ``normal`` and, where ``axis``
        has a non-zero row, the palm's major axis along that axis (either sign; with
        ``signed_axis`` that sign).

        q0 (narm,) or (B, narm); pos, normal, axis (B, 3). Joints stay ``limit_margin`` inside
        their ranges; each iteration moves the tool at most ``max_step`` m / rad.
        """
        pos = np.asarray(pos, np.float64)
        nb = pos.shape[0]
        normal = np.asarray(normal, np.float64)
        axis = np.zeros((nb, 3)) if axis is None else np.asarray(axis, np.float64)
        has_axis = np.linalg.norm(axis, axis=1) > 0.5
        lo, hi = self.q_lo + limit_margin, self.q_hi - limit_margin
        q = np.clip(np.broadcast_to(np.asarray(q0, np.float64), (nb, self.narm)).copy(), lo, hi)
        eye = damping * damping * np.eye(6)

        def errors(q):
            p, r, jac = self.fk(q, tool)
            c = p + r @ np.asarray(tool, np.float64)
            n = r @ self.palm_normal
            mj = r @ self.palm_major
            s = np.where((np.einsum("ij,ij->i", mj, axis) < 0.0) & (not signed_axis), -1.0, 1.0)[:, None]
            e_w = np.cross(n, normal) + np.where(has_axis[:, None], np.cross(mj, s * axis), 0.0)
            return pos - c, e_w, n, mj, jac

        for _ in range(int(iters)):
            e_p, e_w, _, _, jac = errors(q)
            for e in (e_p, e_w):
                nrm = np.linalg.norm(e, axis=1, keepdims=True)
                e *= np.minimum(1.0, max_step / np.maximum(nrm, 1e-12))
            e = np.concatenate([e_p, e_w], axis=1)
            y = np.linalg.solve(jac @ jac.transpose(0, 2, 1) + eye, e[:, :, None])
            q = np.clip(q + (jac.transpose(0, 2, 1) @ y)[:, :, 0], lo, hi)
        e_p, _, n, mj, _ = errors(q)
        _, _, jac = self.fk(q)
        man = np.sqrt(np.maximum(np.linalg.det(jac @ jac.transpose(0, 2, 1)), 0.0))
        return PoseSolution(
            q=q,
            position_error=np.linalg.norm(e_p, axis=1),
            normal_dot=np.einsum("ij,ij->i", n, normal),
            axis_dot=np.where(has_axis, np.abs(np.einsum("ij,ij->i", mj, axis)), 1.0),
            manipulability=man,
            limit_distance=np.minimum(q - self.q_lo, self.q_hi - q).min(axis=1),
        )


def travel_time(distance, vmax, amax) -> np.ndarray:
    """Shortest time to move each joint ``distance`` (>= 0), at rest at both ends, with speed
    at most ``vmax`` and acceleration at most ``amax`` (broadcast over leading axes).

    The bang-coast-bang profile: a triangle 2 sqrt(d / a) while d <= v^2 / a, else
    d / v + v / a. ``amax = inf`` gives d / v.
    """
    d = np.abs(np.asarray(distance, np.float64))
    v = np.asarray(vmax, np.float64)
    a = np.asarray(amax, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        short = d <= v * v / a
        tri = 2.0 * np.sqrt(d / a)
        trap = d / v + v / a
    return np.where(np.isinf(a), d / v, np.where(short, tri, trap))
