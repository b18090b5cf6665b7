"""Noisy, filtered object measurements between the simulator and every module (paper IV-B).

The paper's noise scenarios add to the observed object position and Euler angles a noise
vector of random direction and N(0, sigma) norm, then filter with a 2nd-order Butterworth
low-pass at 20 Hz. :class:`NoisyObserver` does that on the 100 Hz pose samples of N worlds with
the Warp kernel (:class:`warpcatch.sim.kernels.NoisyLowpassFilter`) and keeps a history of the
filtered poses shaped like :meth:`warpcatch.sim.simulator.Simulator.estimator_samples`, so the
predictor reads it unchanged; the object's velocity for the grasping and gating policies is the
same backward difference of the filtered positions that the predictor's state uses.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from warpcatch.geometry import euler_xyz_to_quat, make_quat_continuous, quat_to_euler_xyz

DT = 0.01


class NoisyObserver:
    def __init__(self, n: int, sigma_pos: float, sigma_rot: float, seed: int = 0, device=None, history: int = 32):
        from warpcatch.sim.kernels import NoisyLowpassFilter

        self.n, self.L = int(n), int(history)
        self.filter = NoisyLowpassFilter(self.n, 6, sigma=(float(sigma_pos), float(sigma_rot)), seed=seed,
                                         device=device)
        self.device = self.filter.device
        self._in = wp.zeros((self.n, 6), dtype=float, device=self.device)
        self._out = wp.zeros((self.n, 6), dtype=float, device=self.device)
        self.pos = np.zeros((self.n, self.L, 3))
        self.quat = np.tile([1.0, 0.0, 0.0, 0.0], (self.n, self.L, 1))
        self.time = np.zeros((self.n, self.L))
        self.count = np.zeros(self.n, np.int64)

    def reset(self, mask) -> None:
        m = np.asarray(mask, bool)
        self.count[m] = 0
        self.filter.reset(wp.array(m.astype(np.int32), dtype=wp.int32, device=self.device))

    def push(self, pos, quat, time, mask) -> None:
        """One new sample (pos (n, 3), quat (n, 4), time (n,)) for the worlds in ``mask``."""
        m = np.asarray(mask, bool)
        if not m.any():
            return
        x = np.concatenate([pos, quat_to_euler_xyz(quat)], axis=1).astype(np.float32)
        self._in.assign(x)
        self.filter.step(self._in, self._out, active=wp.array(m.astype(np.int32), dtype=wp.int32,
                                                              device=self.device))
        y = self._out.numpy().astype(np.float64)
        idx = np.flatnonzero(m)
        slot = self.count[idx] % self.L
        self.pos[idx, slot] = y[idx, :3]
        self.quat[idx, slot] = euler_xyz_to_quat(y[idx, 3:6])
        self.time[idx, slot] = time[idx]
        self.count[idx] += 1

    def samples(self, k: int) -> dict:
        """The last ``k`` filtered samples, oldest first (as ``Simulator.estimator_samples``)."""
        idx = self.count[:, None] - k + np.arange(k)[None, :]
        valid = idx >= 0
        slot = np.maximum(idx, 0) % self.L
        rows = np.arange(self.n)[:, None]
        return {"pos": self.pos[rows, slot], "quat": make_quat_continuous(self.quat[rows, slot], axis=-2),
                "time": self.time[rows, slot], "valid": valid}

    def latest(self) -> dict:
        """The newest filtered pose and the backward-difference velocity of every world."""
        s = self.samples(3)
        p = s["pos"]
        v = (3.0 * p[:, 2] - 4.0 * p[:, 1] + p[:, 0]) / (2.0 * DT)
        v[~s["valid"].all(axis=1)] = 0.0
        return {"pos": p[:, 2], "quat": s["quat"][:, 2], "linvel": v}
