"""The object state vector X^o (paper III-A) and its finite differences, shared by the flight
recorder, the predictor network and the running system (no trainer imported).

The state (19 numbers, ``STATE_*`` slices)::

    position (3) | quaternion w,x,y,z (4) | linear vel (3) | angular vel (3, world frame)
    | linear acc (3) | angular acc (3, world frame)

Velocities and accelerations are *numerical differentials of the 100 Hz poses*, as the paper
says, and causal (the current and the two previous poses, so the running system computes the
same state online): the stencils are in :func:`finite_difference_states` and in
:mod:`warpcatch.learn.flights`' docstring.
"""

from __future__ import annotations

import numpy as np

from warpcatch import config as C
from warpcatch.errors import WarpcatchError
from warpcatch.geometry import make_quat_continuous, quat_conj, quat_mul, quat_to_rotvec

STATE_DIM = 19
STATE_POS = slice(0, 3)
STATE_QUAT = slice(3, 7)
STATE_LINVEL = slice(7, 10)
STATE_ANGVEL = slice(10, 13)
STATE_LINACC = slice(13, 16)
STATE_ANGACC = slice(16, 19)
DT = 1.0 / C.ESTIMATOR_HZ


def finite_difference_states(pos, quat, dt: float = DT, continuous: bool = False) -> np.ndarray:
    """Poses (..., T, 3) and (..., T, 4) at interval ``dt`` -> states (..., T-2, 19).

    State k is at pose k+2 (see the module docstring for the stencils). Works for one flight
    or a batch of pose histories (the online system passes its last 3 poses). The quaternions
    are made continuous in time first (:func:`make_quat_continuous`), unless ``continuous``
    says they already are (the tail of a longer continuous history keeps its signs)."""
    p = np.asarray(pos, float)
    q = np.asarray(quat, float) if continuous else make_quat_continuous(np.asarray(quat, float), axis=-2)
    if p.shape[-2] < 3:
        raise WarpcatchError("finite_difference_states: needs at least 3 poses")
    p0, p1, p2 = p[..., :-2, :], p[..., 1:-1, :], p[..., 2:, :]
    v = (3.0 * p2 - 4.0 * p1 + p0) / (2.0 * dt)
    a = (p2 - 2.0 * p1 + p0) / dt**2
    q0, q1, q2 = q[..., :-2, :], q[..., 1:-1, :], q[..., 2:, :]
    r21 = quat_to_rotvec(quat_mul(q2, quat_conj(q1)))  # world-frame increment t-1 -> t
    r20 = quat_to_rotvec(quat_mul(q2, quat_conj(q0)))
    r10 = quat_to_rotvec(quat_mul(q1, quat_conj(q0)))
    w = (4.0 * r21 - r20) / (2.0 * dt)
    al = (r21 - r10) / dt**2
    return np.concatenate([p2, q2, v, w, a, al], axis=-1)
