"""Physics baselines for the object state predictor, on the same windows as the LSTM.

Both take a window of states ``history`` (B, n, 19) (layout in :mod:`warpcatch.learn.flights`)
and return the predicted states (B, horizon, 19) at 100 Hz after the window's last state.

* :func:`projectile_rollout`: no drag, a = g, from the last state's position and velocity.
* :func:`damped_rollout`: a = g - lambda v, the simulator's Stokes drag (paper III-A), with
  lambda fitted to the window by least squares (:func:`fit_damping`) and the ODE's
  closed-form solution (:func:`damped_solution`).

Orientation, both: constant angular velocity (the last state's), q(tau) = exp(w tau) ⊗ q0.
"""

from __future__ import annotations

import numpy as np

from warpcatch import config as C
from warpcatch.geometry import quat_mul, rotvec_to_quat
from warpcatch.states import (
    DT,
    STATE_ANGVEL,
    STATE_DIM,
    STATE_LINACC,
    STATE_LINVEL,
    STATE_POS,
    STATE_QUAT,
)

G = np.asarray(C.GRAVITY, float)
LAMBDA_MAX = 10.0  # 1/s: clamp for a fit on a degenerate window


def _taus(horizon: int, dt: float) -> np.ndarray:
    return dt * np.arange(1, horizon + 1, dtype=float)


def constant_spin(quat, angvel, tau) -> np.ndarray:
    """Orientations (B, H, 4) after spinning at world-frame ``angvel`` (B, 3) for ``tau`` (H,)."""
    r = np.asarray(angvel, float)[:, None, :] * np.asarray(tau, float)[None, :, None]
    q = quat_mul(rotvec_to_quat(r), np.asarray(quat, float)[:, None, :])
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _assemble(p, q, v, w, a, al) -> np.ndarray:
    out = np.zeros(p.shape[:2] + (STATE_DIM,))
    out[..., STATE_POS] = p
    out[..., STATE_QUAT] = q
    out[..., STATE_LINVEL] = v
    out[..., STATE_ANGVEL] = w
    out[..., 13:16] = a
    out[..., 16:19] = al
    return out


def projectile_rollout(history, horizon: int, dt: float = DT, gravity=G) -> np.ndarray:
    """Drag-free projectile from the last state's position and velocity: (B, horizon, 19)."""
    h = np.asarray(history, float)
    last = h[:, -1]
    tau = _taus(horizon, dt)[None, :, None]
    g = np.asarray(gravity, float)
    p0, v0 = last[:, None, STATE_POS], last[:, None, STATE_LINVEL]
    p = p0 + v0 * tau + 0.5 * g * tau**2
    v = v0 + g * tau
    a = np.broadcast_to(g, p.shape)
    w = np.broadcast_to(last[:, None, STATE_ANGVEL], p.shape)
    q = constant_spin(last[:, STATE_QUAT], last[:, STATE_ANGVEL], tau[0, :, 0])
    return _assemble(p, q, v, w, a, np.zeros_like(p))


def fit_damping(history, gravity=G) -> np.ndarray:
    """Least-squares lambda (B,) of a = g - lambda v over the window.

    The state's acceleration (second difference of positions) is centred one record before
    its velocity, so state k's acceleration is paired with state k-1's velocity; a window
    of one state uses its own pair. Clamped to [0, LAMBDA_MAX]."""
    h = np.asarray(history, float)
    g = np.asarray(gravity, float)
    if h.shape[1] >= 2:
        a, v = h[:, 1:, STATE_LINACC], h[:, :-1, STATE_LINVEL]
    else:
        a, v = h[:, :, STATE_LINACC], h[:, :, STATE_LINVEL]
    num = -np.sum((a - g) * v, axis=(1, 2))
    den = np.sum(v * v, axis=(1, 2))
    lam = np.where(den > 1e-12, num / np.maximum(den, 1e-12), 0.0)
    return np.clip(lam, 0.0, LAMBDA_MAX)


def damped_solution(p0, v0, lam, tau, gravity=G):
    """Closed form of dv/dt = g - lam v: positions, velocities, accelerations (B, H, 3).

    v = v0 E + g f1,  p = p0 + v0 f1 + g f2,  E = exp(-lam tau), f1 = (1 - E)/lam,
    f2 = (tau - f1)/lam (series for small lam tau, so lam = 0 is the projectile)."""
    p0 = np.asarray(p0, float)[:, None, :]
    v0 = np.asarray(v0, float)[:, None, :]
    lam = np.asarray(lam, float).reshape(-1, 1, 1)
    tau = np.asarray(tau, float)[None, :, None]
    g = np.asarray(gravity, float)
    x = lam * tau
    small = x < 1e-4
    safe = np.where(small, 1.0, lam)
    f1 = np.where(small, tau * (1 - x / 2 + x**2 / 6), -np.expm1(-x) / safe)
    f2 = np.where(small, tau**2 * (0.5 - x / 6 + x**2 / 24), (x + np.expm1(-x)) / safe**2)
    E = np.exp(-x)
    v = v0 * E + g * f1
    p = p0 + v0 * f1 + g * f2
    a = g - lam * v
    return p, v, a


def damped_rollout(history, horizon: int, dt: float = DT, gravity=G, lam=None) -> np.ndarray:
    """Damped ballistic model fitted to the window, rolled out in closed form: (B, horizon, 19)."""
    h = np.asarray(history, float)
    last = h[:, -1]
    lam = fit_damping(h, gravity) if lam is None else np.broadcast_to(np.asarray(lam, float), (len(h),))
    tau = _taus(horizon, dt)
    p, v, a = damped_solution(last[:, STATE_POS], last[:, STATE_LINVEL], lam, tau, gravity)
    w = np.broadcast_to(last[:, None, STATE_ANGVEL], p.shape)
    q = constant_spin(last[:, STATE_QUAT], last[:, STATE_ANGVEL], tau)
    return _assemble(p, q, v, w, a, np.zeros_like(p))


BASELINES = {"projectile": projectile_rollout, "damped_fit": damped_rollout}
