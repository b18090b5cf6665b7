"""Rotations in numpy: quaternions, rotation matrices, Euler angles and rotation vectors.

The one home of the project's rotation helpers (the torch twins the predictor trains with are
in :mod:`warpcatch.geometry_torch`). A leaf module: it depends on numpy and scipy only.

Conventions, for every function here:

* **Quaternions** are (w, x, y, z), scalar first (MuJoCo's order; scipy's ``as_quat`` is
  x, y, z, w and is reordered here). q and -q are the same rotation; a function that picks a
  sign says so, and "canonical" means w >= 0.
* **Rotation matrices** act on column vectors: ``world = R @ local``; the columns of R are the
  local axes in world coordinates. A flattened matrix (``reshape(..., 9)``) is row-major.
* **Euler angles** are extrinsic x-y-z (roll about the fixed x, then pitch about the fixed y,
  then yaw about the fixed z: R = Rz @ Ry @ Rx), scipy's lowercase ``"xyz"`` and URDF's rpy.
* **Rotation vectors** are axis * angle (radians).
* **Products**: ``quat_mul(a, b)`` is the Hamilton product a ⊗ b, the rotation b followed by a
  (``quat_to_mat(quat_mul(a, b)) == quat_to_mat(a) @ quat_to_mat(b)``).

Every function is batched over any leading axes: quaternions (..., 4), vectors (..., 3),
matrices (..., 3, 3), Euler angles (..., 3), broadcasting where two arguments meet. The
functions called every control step for every world (:func:`quat_mul`, :func:`quat_to_mat`,
:func:`relative_quat`, :func:`quat_rotate`) are plain vectorised numpy; the conversions from
matrices and Euler angles go through ``scipy.spatial.transform.Rotation`` (imported on first
use: importing scipy takes a quarter of a second, and this module is imported everywhere).
"""

from __future__ import annotations

import numpy as np


# --- quaternion algebra -----------------------------------------------------------------------
def quat_mul(a, b) -> np.ndarray:
    """Hamilton product a ⊗ b (..., 4): the rotation ``b`` followed by ``a``.

    Written into one output array component by component (no ``moveaxis``/``stack``: at one
    world their dispatch cost more than the arithmetic; the same operations, so the same bits)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape[-1:] != (4,) or b.shape[-1:] != (4,):
        raise ValueError(f"quat_mul: quaternions (..., 4), got {a.shape} and {b.shape}")
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), np.result_type(a, b))
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def quat_conj(q) -> np.ndarray:
    """Conjugate (w, -x, -y, -z): the inverse of a unit quaternion."""
    q = np.asarray(q)
    return np.concatenate([q[..., :1], -q[..., 1:]], axis=-1)


def quat_normalize(q, eps: float = 1e-12) -> np.ndarray:
    """q / |q| (float64), with |q| floored at ``eps``."""
    q = np.asarray(q, np.float64)
    return q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), eps)


def quat_canonical(q) -> np.ndarray:
    """The sign with w >= 0 (q where w >= 0, else -q); the same rotation."""
    q = np.asarray(q)
    return np.where(q[..., :1] < 0, -q, q)


def relative_quat(a, b) -> np.ndarray:
    """conj(a) ⊗ b, normalised, canonical (w >= 0), float64: ``b`` in the frame of ``a``."""
    r = quat_mul(quat_conj(np.asarray(a, np.float64)), np.asarray(b, np.float64))
    return quat_canonical(quat_normalize(r))


def make_quat_continuous(q, axis: int = -2) -> np.ndarray:
    """Flip signs along ``axis`` (time) so consecutive quaternions have a non-negative dot
    product; the first is canonical (w >= 0). float64."""
    q = np.array(q, float, copy=True)
    q = np.moveaxis(q, axis, 0)
    if q.shape[0] == 0:
        return np.moveaxis(q, 0, axis)
    # Each sign is the previous one times the sign of the unflipped neighbours' dot product, so
    # the signs are a running product (negation is exact: the same bits as flipping one at a time).
    # A zero or non-finite dot product restarts the sign at +1 there: the loop below does that.
    d = np.sum(q[1:] * q[:-1], axis=-1, keepdims=True)
    if np.isfinite(d).all() and (d != 0).all():
        s0 = np.where(q[0][..., :1] < 0, -1.0, 1.0)
        sign = np.concatenate([s0[None], s0[None] * np.cumprod(np.where(d < 0, -1.0, 1.0), axis=0)], axis=0)
        return np.moveaxis(q * sign, 0, axis)
    q[0] = np.where(q[0][..., :1] < 0, -q[0], q[0])
    for k in range(1, q.shape[0]):
        d = np.sum(q[k] * q[k - 1], axis=-1, keepdims=True)
        q[k] = np.where(d < 0, -q[k], q[k])
    return np.moveaxis(q, 0, axis)


def quat_angle_deg(a, b) -> np.ndarray:
    """Angle between the orientations ``a`` and ``b`` in **degrees**, in [0, 180], sign-agnostic
    (both are normalised first)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    d = np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0)
    return np.degrees(2.0 * np.arccos(d))


def quat_rotate(q, v) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4) (no normalisation)."""
    q = np.asarray(q, float)
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


# --- matrices ---------------------------------------------------------------------------------
# quat_to_mat for a few quaternions (a controller's tick): the nine entries from the outer product
# q q^T in a handful of array operations (per-call overhead dominates there; the component-by-
# component form is faster for a batch). Entry e is 2 (P[_M_A[e]] + _M_SIGN[e] P[_M_B[e]]), taken
# from 1 on the diagonal: the same products and sums as the form below, so the same bits.
_M_PAIRS = (((2, 2), (3, 3), 1.0), ((1, 2), (0, 3), -1.0), ((1, 3), (0, 2), 1.0),
            ((1, 2), (0, 3), 1.0), ((1, 1), (3, 3), 1.0), ((2, 3), (0, 1), -1.0),
            ((1, 3), (0, 2), -1.0), ((2, 3), (0, 1), 1.0), ((1, 1), (2, 2), 1.0))
_M_A = np.array([4 * i + j for (i, j), _, _ in _M_PAIRS])
_M_B = np.array([4 * i + j for _, (i, j), _ in _M_PAIRS])
_M_SIGN = np.array([sign for _, _, sign in _M_PAIRS])
_M_DIAG = np.eye(3, dtype=bool).reshape(9)
_SMALL_QUATS = 16  # measured: 2.4x faster for one quaternion, slower than the other form from ~50


def quat_to_mat(q) -> np.ndarray:
    """Quaternions (..., 4), normalised here (|q| floored at 1e-12) -> rotation matrices
    (..., 3, 3), float64."""
    q = quat_normalize(q)
    if q.shape[-1:] != (4,):
        raise ValueError(f"quat_to_mat: quaternions (..., 4), got {q.shape}")
    if q.size <= 4 * _SMALL_QUATS:
        outer = (q[..., :, None] * q[..., None, :]).reshape(q.shape[:-1] + (16,))
        t = 2 * (outer[..., _M_A] + _M_SIGN * outer[..., _M_B])
        return np.where(_M_DIAG, 1 - t, t).reshape(q.shape[:-1] + (3, 3))
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))  # component by component, as quat_mul
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - w * z)
    m[..., 0, 2] = 2 * (x * z + w * y)
    m[..., 1, 0] = 2 * (x * y + w * z)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - w * x)
    m[..., 2, 0] = 2 * (x * z - w * y)
    m[..., 2, 1] = 2 * (y * z + w * x)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def _rotation():
    """scipy's ``Rotation`` class (imported on first use)."""
    from scipy.spatial.transform import Rotation

    return Rotation


def _flat(fn, x, inner: int, out_shape: tuple) -> np.ndarray:
    """``fn`` on ``x`` (float64) flattened over its leading axes (the last ``inner`` axes kept),
    its result reshaped back to the leading axes + ``out_shape``."""
    x = np.asarray(x, np.float64)
    lead = x.shape[: x.ndim - inner]
    return fn(x.reshape((-1,) + x.shape[x.ndim - inner :])).reshape(lead + out_shape)


def mat_to_quat(m) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4), canonical (w >= 0).

    scipy's quaternion is normalised once more here: the URDF converter writes these with 15
    significant digits, and its output has always been the renormalised one."""

    def f(r):
        xyzw = _rotation().from_matrix(r).as_quat()
        q = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
        return quat_canonical(q / np.linalg.norm(q, axis=1, keepdims=True))

    return _flat(f, m, 2, (4,))


def mat_to_rotvec(m) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> rotation vectors (..., 3), angle in [0, pi]."""
    return _flat(lambda r: _rotation().from_matrix(r).as_rotvec(), m, 2, (3,))


def axis_angle_to_mat(axis, angle) -> np.ndarray:
    """Rodrigues: unit axes (..., 3) and angles (...) -> rotation matrices (..., 3, 3),
    broadcast (one axis (3,) with angles (B,) gives (B, 3, 3))."""
    a = np.asarray(axis, np.float64)
    zero = np.zeros(a.shape[:-1])
    k = np.stack(
        [
            np.stack([zero, -a[..., 2], a[..., 1]], -1),
            np.stack([a[..., 2], zero, -a[..., 0]], -1),
            np.stack([-a[..., 1], a[..., 0], zero], -1),
        ],
        -2,
    )
    angle = np.asarray(angle, np.float64)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


# --- rotation vectors -------------------------------------------------------------------------
def quat_to_rotvec(q) -> np.ndarray:
    """Rotation vectors (axis * angle, angle in [0, pi]) of unit quaternions (..., 4); the sign
    of q does not matter. Exact to first order as the angle goes to zero."""
    q = np.asarray(q, float)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    w = q[..., :1]
    ang = 2.0 * np.arctan2(s, w)
    scale = np.where(s > 1e-12, ang / np.maximum(s, 1e-300), 2.0 / np.maximum(w, 1e-12))
    return v * scale


def rotvec_to_quat(r) -> np.ndarray:
    """Rotation vectors (..., 3) -> unit quaternions (..., 4), w = cos(angle / 2) >= 0 for
    angles up to pi."""
    r = np.asarray(r, float)
    ang = np.linalg.norm(r, axis=-1, keepdims=True)
    half = 0.5 * ang
    k = np.where(ang > 1e-12, np.sin(half) / np.maximum(ang, 1e-300), 0.5 - ang**2 / 48.0)
    return np.concatenate([np.cos(half), r * k], axis=-1)


# --- Euler angles (extrinsic x-y-z) -----------------------------------------------------------
def euler_xyz_to_quat(euler) -> np.ndarray:
    """Extrinsic x-y-z Euler angles (..., 3) -> unit quaternions (..., 4), with scipy's sign
    (not made canonical)."""

    def f(e):
        xyzw = _rotation().from_euler("xyz", e).as_quat()
        return np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)

    return _flat(f, euler, 1, (4,))


def quat_to_euler_xyz(q) -> np.ndarray:
    """Quaternions (..., 4) -> extrinsic x-y-z Euler angles (..., 3): x and z in [-pi, pi],
    y in [-pi/2, pi/2] (scipy's choice at gimbal lock)."""
    return _flat(lambda x: _rotation().from_quat(x[:, [1, 2, 3, 0]]).as_euler("xyz"), q, 1, (3,))


def euler_xyz_to_mat(euler) -> np.ndarray:
    """Extrinsic x-y-z Euler angles (..., 3) (URDF rpy) -> rotation matrices Rz @ Ry @ Rx."""
    e = np.asarray(euler, np.float64)
    cr, cp, cy = np.moveaxis(np.cos(e), -1, 0)
    sr, sp, sy = np.moveaxis(np.sin(e), -1, 0)
    return np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
            np.stack([-sp, cp * sr, cp * cr], -1),
        ],
        -2,
    )
