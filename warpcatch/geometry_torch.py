"""Torch twins of :mod:`warpcatch.geometry`: the rotation helpers the predictor trains with.

Same conventions as :mod:`warpcatch.geometry` (quaternions (w, x, y, z) scalar first, matrices
acting on column vectors, rotation vectors axis * angle), batched over any leading axes,
differentiable, on any device and dtype. They do not normalise their inputs: pass unit
quaternions. The small-angle branches switch at 1e-6 (not 1e-12 as in the numpy module) so
they stay accurate in float32, the dtype the predictor runs in.
"""

from __future__ import annotations

import torch


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product a ⊗ b (..., 4): the rotation ``b`` followed by ``a``."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    """Conjugate (w, -x, -y, -z): the inverse of a unit quaternion."""
    return torch.cat([q[..., :1], -q[..., 1:]], -1)


def rotvec_to_quat(r: torch.Tensor) -> torch.Tensor:
    """Rotation vectors (..., 3) -> unit quaternions (..., 4)."""
    ang = r.norm(dim=-1, keepdim=True)
    k = torch.where(ang > 1e-6, torch.sin(0.5 * ang) / ang.clamp_min(1e-12), 0.5 - ang**2 / 48.0)
    return torch.cat([torch.cos(0.5 * ang), r * k], -1)


def quat_to_rotvec(q: torch.Tensor) -> torch.Tensor:
    """Rotation vectors (angle in [0, pi]) of unit quaternions (..., 4); the sign of q does not
    matter."""
    q = torch.where(q[..., :1] < 0, -q, q)
    v, w = q[..., 1:], q[..., :1]
    s = v.norm(dim=-1, keepdim=True)
    ang = 2.0 * torch.atan2(s, w)
    scale = torch.where(s > 1e-6, ang / s.clamp_min(1e-12), 2.0 / w.clamp_min(1e-6))
    return v * scale


def quat_to_mat(q: torch.Tensor) -> torch.Tensor:
    """Unit quaternions (..., 4) -> rotation matrices (..., 3, 3)."""
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        [
            torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def quat_to_r6(q: torch.Tensor) -> torch.Tensor:
    """The first two columns of the rotation matrix, (..., 6): column 0 then column 1.
    Continuous in the rotation and blind to the quaternion's sign."""
    m = quat_to_mat(q)
    return torch.cat([m[..., :, 0], m[..., :, 1]], -1)
