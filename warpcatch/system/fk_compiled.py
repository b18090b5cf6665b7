"""The palm's forward kinematics and Jacobian for a few worlds as one compiled loop (numba).

:class:`~warpcatch.system.controller.PalmKinematics` walks the arm's chain with numpy: about
15 small array operations per joint, whose dispatch costs more than their arithmetic at one
world (0.4 ms of a 3.7 ms controller tick, docs/robot.md). This module walks the same chain,
with the same precomputed Rodrigues matrices, as plain loops that numba compiles once (cached
on disk). Its results equal the numpy walk's to float64 rounding (``tests/test_controller.py``).

It is ours, and optional: without numba the numpy walk runs.
"""

from __future__ import annotations

import numpy as np

from warpcatch.compiled import available, jit  # noqa: F401 (available: this module's, for its callers)
from warpcatch.errors import WarpcatchError


def _walk(q, link_pos, link_rot, link_j0, j_col, j_axis, j_anchor, j_q0, j_k, j_k2, site_pos, site_rot,
          p_out, r_out, jac_out, quat_out):  # pragma: no cover - compiled by :func:`compiled`
    """q (B, na); per link l: link_pos[l], link_rot[l] and its joints link_j0[l]:link_j0[l + 1];
    per joint: its column, axis, anchor, zero, K and K @ K. Writes p (B, 3), r (B, 3, 3),
    jac (B, 6, na) (rows: linear, then angular) and r's unit quaternion (B, 4), w first, w >= 0
    (as :func:`warpcatch.geometry.mat_to_quat`: the largest of the trace and the diagonal picks
    the formula, S. W. Shepperd, "Quaternion from rotation matrix", J. Guidance and Control 1(3),
    1978)."""
    nb = q.shape[0]
    nl = link_pos.shape[0]
    na = q.shape[1]
    axes = np.empty((na, 3))
    anchors = np.empty((na, 3))
    rot = np.empty((3, 3))
    tmp = np.empty((3, 3))
    step = np.empty((3, 3))
    pos = np.empty(3)
    for b in range(nb):
        for i in range(3):
            pos[i] = 0.0
            for j in range(3):
                rot[i, j] = 1.0 if i == j else 0.0
        for lk in range(nl):
            for i in range(3):  # pos += rot @ lpos
                pos[i] += rot[i, 0] * link_pos[lk, 0] + rot[i, 1] * link_pos[lk, 1] + rot[i, 2] * link_pos[lk, 2]
            for i in range(3):  # rot = rot @ lrot
                for j in range(3):
                    tmp[i, j] = rot[i, 0] * link_rot[lk, 0, j] + rot[i, 1] * link_rot[lk, 1, j] \
                        + rot[i, 2] * link_rot[lk, 2, j]
            rot[:, :] = tmp
            for jj in range(link_j0[lk], link_j0[lk + 1]):
                c = j_col[jj]
                a = q[b, c] - j_q0[jj]
                sa, ca = np.sin(a), 1.0 - np.cos(a)
                for i in range(3):  # the joint's anchor and axis in the world
                    xa = pos[i]
                    ax = 0.0
                    for k in range(3):
                        xa += rot[i, k] * j_anchor[jj, k]
                        ax += rot[i, k] * j_axis[jj, k]
                    anchors[c, i] = xa
                    axes[c, i] = ax
                for i in range(3):  # Rodrigues: I + sin(a) K + (1 - cos(a)) K^2
                    for j in range(3):
                        step[i, j] = (1.0 if i == j else 0.0) + sa * j_k[jj, i, j] + ca * j_k2[jj, i, j]
                for i in range(3):
                    for j in range(3):
                        tmp[i, j] = rot[i, 0] * step[0, j] + rot[i, 1] * step[1, j] + rot[i, 2] * step[2, j]
                rot[:, :] = tmp
                for i in range(3):  # pos = xa - rot @ anchor
                    pos[i] = anchors[c, i] - (rot[i, 0] * j_anchor[jj, 0] + rot[i, 1] * j_anchor[jj, 1]
                                              + rot[i, 2] * j_anchor[jj, 2])
        for i in range(3):
            p_out[b, i] = pos[i] + rot[i, 0] * site_pos[0] + rot[i, 1] * site_pos[1] + rot[i, 2] * site_pos[2]
            for j in range(3):
                r_out[b, i, j] = rot[i, 0] * site_rot[0, j] + rot[i, 1] * site_rot[1, j] + rot[i, 2] * site_rot[2, j]
        _quat_of(r_out[b], quat_out[b])
        for c in range(na):  # columns: (axis x (p - anchor), axis)
            dx = p_out[b, 0] - anchors[c, 0]
            dy = p_out[b, 1] - anchors[c, 1]
            dz = p_out[b, 2] - anchors[c, 2]
            jac_out[b, 0, c] = axes[c, 1] * dz - axes[c, 2] * dy
            jac_out[b, 1, c] = axes[c, 2] * dx - axes[c, 0] * dz
            jac_out[b, 2, c] = axes[c, 0] * dy - axes[c, 1] * dx
            jac_out[b, 3, c] = axes[c, 0]
            jac_out[b, 4, c] = axes[c, 1]
            jac_out[b, 5, c] = axes[c, 2]


def _quat_of(m, out):  # pragma: no cover - compiled by :func:`compiled`
    """The unit quaternion (w, x, y, z), w >= 0, of the rotation matrix m (3, 3), into out."""
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    i = 0
    if m[1, 1] > m[i, i]:
        i = 1
    if m[2, 2] > m[i, i]:
        i = 2
    v = np.empty(4)  # x, y, z, w
    if tr >= m[i, i]:
        v[0] = m[2, 1] - m[1, 2]
        v[1] = m[0, 2] - m[2, 0]
        v[2] = m[1, 0] - m[0, 1]
        v[3] = 1.0 + tr
    else:
        j = (i + 1) % 3
        k = (j + 1) % 3
        v[i] = 1.0 - tr + 2.0 * m[i, i]
        v[j] = m[j, i] + m[i, j]
        v[k] = m[k, i] + m[i, k]
        v[3] = m[k, j] - m[j, k]
    n = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3])
    sgn = -1.0 if v[3] < 0.0 else 1.0
    out[0] = sgn * v[3] / n
    out[1] = sgn * v[0] / n
    out[2] = sgn * v[1] / n
    out[3] = sgn * v[2] / n


if available():  # lazily compiled at the first call; the walk calls the compiled one
    _quat_of = jit(_quat_of)


class CompiledChain:
    """A :class:`~warpcatch.system.controller.PalmKinematics` chain (its ``steps``) flattened
    into arrays for :func:`_walk`; :meth:`fk` returns what ``PalmKinematics.fk`` returns, and
    :attr:`last_quat` the palm's quaternion of its last call."""

    def __init__(self, kin, steps):
        self.narm = kin.narm
        joints = [j for _, _, js in steps for j in js]
        self.link_pos = np.array([lp for lp, _, _ in steps], np.float64).reshape(-1, 3)
        self.link_rot = np.array([lr for _, lr, _ in steps], np.float64).reshape(-1, 3, 3)
        self.link_j0 = np.cumsum([0] + [len(js) for _, _, js in steps]).astype(np.int64)
        self.j_col = np.array([j[0] for j in joints], np.int64)
        self.j_axis = np.array([j[1] for j in joints], np.float64).reshape(-1, 3)
        self.j_anchor = np.array([j[2] for j in joints], np.float64).reshape(-1, 3)
        self.j_q0 = np.array([j[3] for j in joints], np.float64)
        self.j_k = np.array([j[4] for j in joints], np.float64).reshape(-1, 3, 3)
        self.j_k2 = np.array([j[5] for j in joints], np.float64).reshape(-1, 3, 3)
        self.site_pos = np.asarray(kin.site_pos, np.float64)
        self.site_rot = np.asarray(kin.site_rot, np.float64)
        self._walk = jit(_walk)

    def fk(self, q):
        q = np.ascontiguousarray(np.atleast_2d(np.asarray(q, np.float64)))
        if q.ndim != 2 or q.shape[1] != self.narm:  # the compiled loop checks no bounds
            raise WarpcatchError(f"palm kinematics: joints of shape {q.shape}, expected (n, {self.narm})")
        nb = q.shape[0]
        p, r, jac = np.empty((nb, 3)), np.empty((nb, 3, 3)), np.empty((nb, 6, self.narm))
        self.last_quat = np.empty((nb, 4))
        self._walk(q, self.link_pos, self.link_rot, self.link_j0, self.j_col, self.j_axis, self.j_anchor, self.j_q0,
                   self.j_k, self.j_k2, self.site_pos, self.site_rot, p, r, jac, self.last_quat)
        return p, r, jac
