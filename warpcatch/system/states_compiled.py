"""The object states' finite differences for a few worlds as one compiled loop (numba).

:func:`warpcatch.states.finite_difference_states` computes a running controller's newest
states with about 30 small numpy operations (three quaternion products, three rotation
vectors), 0.13-0.26 ms a tick for one world, more than its arithmetic. This module runs the same
stencils as one loop that numba compiles once (cached on disk). The results equal the numpy
function's to float64 rounding (``tests/test_controller.py``); the running system casts them to
float32 at once.

It is ours, and optional: without numba the numpy function runs. Only a
:class:`~warpcatch.system.controller.CatchingSystem` uses it; the batched tasks keep the numpy
function, so their seeded results stay bit for bit.
"""

from __future__ import annotations

import numpy as np

from warpcatch import config as C
from warpcatch.compiled import available, jit  # noqa: F401 (available: this module's, for its callers)

DT = 1.0 / C.ESTIMATOR_HZ


def _rotvec_of_product(a, b, out):  # pragma: no cover - compiled
    """The rotation vector of a ⊗ conj(b) (a, b: w x y z), as ``quat_to_rotvec(quat_mul(a,
    quat_conj(b)))``: the same operations in the same order."""
    bw, bx, by, bz = b[0], -b[1], -b[2], -b[3]
    w = a[0] * bw - a[1] * bx - a[2] * by - a[3] * bz
    x = a[0] * bx + a[1] * bw + a[2] * bz - a[3] * by
    y = a[0] * by - a[1] * bz + a[2] * bw + a[3] * bx
    z = a[0] * bz + a[1] * by - a[2] * bx + a[3] * bw
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = np.sqrt(x * x + y * y + z * z)
    ang = 2.0 * np.arctan2(s, w)
    scale = ang / max(s, 1e-300) if s > 1e-12 else 2.0 / max(w, 1e-12)
    out[0], out[1], out[2] = x * scale, y * scale, z * scale


def _states(p, q, dt, out):  # pragma: no cover - compiled by :func:`compiled`
    """p (B, T, 3), q (B, T, 4) continuous in time -> out (B, T - 2, 19) (the stencils of
    ``finite_difference_states``)."""
    nb, nt = p.shape[0], p.shape[1]
    r21 = np.empty(3)
    r20 = np.empty(3)
    r10 = np.empty(3)
    for b in range(nb):
        for k in range(nt - 2):
            for i in range(3):
                p0, p1, p2 = p[b, k, i], p[b, k + 1, i], p[b, k + 2, i]
                out[b, k, i] = p2
                out[b, k, 7 + i] = (3.0 * p2 - 4.0 * p1 + p0) / (2.0 * dt)
                out[b, k, 13 + i] = (p2 - 2.0 * p1 + p0) / dt ** 2
            for i in range(4):
                out[b, k, 3 + i] = q[b, k + 2, i]
            _rotvec_of_product(q[b, k + 2], q[b, k + 1], r21)
            _rotvec_of_product(q[b, k + 2], q[b, k], r20)
            _rotvec_of_product(q[b, k + 1], q[b, k], r10)
            for i in range(3):
                out[b, k, 10 + i] = (4.0 * r21[i] - r20[i]) / (2.0 * dt)
                out[b, k, 16 + i] = (r21[i] - r10[i]) / dt ** 2


if available():  # lazily compiled at the first call; _states calls the compiled one
    _rotvec_of_product = jit(_rotvec_of_product)


def finite_difference_states(pos, quat, dt: float = DT, continuous: bool = True) -> np.ndarray:
    """:func:`warpcatch.states.finite_difference_states` for poses (B, T, 3/4) whose
    quaternions are already continuous in time (``continuous`` must be True: the caller made
    them so over its whole window)."""
    from warpcatch.errors import WarpcatchError

    if not continuous:
        raise WarpcatchError("states_compiled.finite_difference_states: give continuous quaternions")
    p = np.ascontiguousarray(pos, np.float64)
    q = np.ascontiguousarray(quat, np.float64)
    if p.ndim != 3 or p.shape[2] != 3 or q.shape != p.shape[:2] + (4,) or p.shape[1] < 3:
        raise WarpcatchError(f"finite_difference_states: poses (B, T >= 3, 3) and (B, T, 4), got {p.shape}, {q.shape}")
    out = np.empty((p.shape[0], p.shape[1] - 2, 19))
    jit(_states)(p, q, float(dt), out)
    return out
