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

from warpcatch.errors import WarpcatchError
from warpcatch.geometry import euler_xyz_to_quat, make_quat_continuous, quat_to_euler_xyz

DT = 0.01
# the first samples after a reset, which no fit reads: the filter's state starts at the first sample
# at rest, so it lags a thrown object by less than its DC delay at first (up to 1 sample, ~4.5 cm at
# 4.5 m/s); with poles of radius ~0.45 the transient is under 2 % after 5 samples
FIT_SKIP = 5
# fitted samples before a flight can count as ended
BREAK_MIN_SAMPLES = 5


def lowpass_delay(coeffs) -> float:
    """DC group delay in samples of the biquad (b0, b1, b2, a1, a2) (a0 = 1): the lag of a ramp
    through it in steady state, sum(k b_k) / sum(b_k) - sum(k a_k) / sum(a_k)."""
    b0, b1, b2, a1, a2 = (float(c) for c in coeffs)
    return (b1 + 2.0 * b2) / (b0 + b1 + b2) - (a1 + 2.0 * a2) / (1.0 + a1 + a2)


def lowpass_noise_gain(coeffs, n: int = 400) -> float:
    """White-noise gain of the biquad (b0, b1, b2, a1, a2): sqrt of the sum of its squared
    impulse response, the output's rms per unit rms of white input."""
    b0, b1, b2, a1, a2 = (float(c) for c in coeffs)
    x, y = np.zeros(n + 2), np.zeros(n + 2)  # two zeros of past before the impulse
    x[2] = 1.0
    for k in range(2, n + 2):
        y[k] = b0 * x[k] + b1 * x[k - 1] + b2 * x[k - 2] - a1 * y[k - 1] - a2 * y[k - 2]
    return float(np.sqrt(np.sum(y * y)))


# the catching task's names of the estimator's settings (CatchConfig: obs_noise as (m, deg))
ESTIMATOR_KEYS = ("obs_noise", "obs_fit", "obs_break", "obs_hold", "obs_near")


def estimator_from_settings(n: int, obs_noise, obs_fit: int = 0, obs_break: int = 0, obs_hold: int = 0,
                            obs_near: float = 0.0, *, history: int = 0, seed: int = 0, device=None,
                            add_noise: bool = True) -> NoisyObserver:
    """The system's estimator as the catching task's settings name it (:data:`ESTIMATOR_KEYS`,
    ``CatchConfig``): noise (``add_noise``) and the filter, the ballistic fit with gravity known,
    the flight's end and the hand model; keeping at least ``history`` samples. One constructor for
    the task and :class:`~warpcatch.system.controller.CatchingSystem`, so both estimate alike."""
    from warpcatch import config as C

    return NoisyObserver(n, float(obs_noise[0]), float(np.deg2rad(obs_noise[1])), seed=seed, device=device,
                         history=max(int(history), obs_fit, obs_break, obs_hold + 1), fit_window=obs_fit,
                         fit_acceleration=C.GRAVITY if obs_fit else None, break_window=obs_break,
                         hold_window=obs_hold, break_near=obs_near, add_noise=add_noise)


def fit_times(m: int, delay: float) -> np.ndarray:
    """Times (s, relative to the newest sample's stamp) the m samples 0.01 s apart (oldest
    first) stand for, each ``delay`` samples earlier than its stamp (a filter's lag)."""
    return (np.arange(m) - (m - 1) - float(delay)) * DT


def quadratic_at(coef, t) -> np.ndarray:
    """(n, k, 3) values at times ``t`` (k,) of the per-axis quadratics ``coef`` (n, 3, 3):
    (c0, c1, c2) rows, c0 + c1 t + c2 t^2."""
    t = np.asarray(t, np.float64)
    return np.einsum("ck,ncd->nkd", np.stack([np.ones_like(t), t, t * t]), coef)


def polynomial_fit_matrix(m: int, delay: float, degree: int) -> np.ndarray:
    """(degree + 1, m) least-squares map from m samples (:func:`fit_times`) to (c0, .., c_degree)
    of c0 + c1 t + ... + c_degree t^degree."""
    t = fit_times(m, delay)
    return np.linalg.pinv(np.stack([t**k for k in range(degree + 1)], axis=1))


class NoisyObserver:
    """Noise + 20 Hz Butterworth on N worlds' 100 Hz object poses (the module docstring).

    ``fit_window`` > 0 (ours, off by default: the paper feeds the filtered poses to the modules):
    the positions handed on are those of a constant-acceleration fit (least squares, per axis)
    over the last ``fit_window`` filtered samples with the filter's lag taken out
    (:func:`lowpass_delay`), and the velocity its derivative at the newest sample; orientations
    stay the filtered ones. A flight is a parabola to within the drag, so the fit averages the
    noise the finite differences of the predictor's states and the policies' velocity would
    otherwise amplify.

    ``break_window`` > 0 (ours, with ``fit_window``): a flight ends where the object meets
    something (the hand), and a fit that still assumes it then lags the object by its whole
    window. A world's flight counts as over, until its reset, from the first fit (of at least
    ``BREAK_MIN_SAMPLES``) whose newest
    three samples lie off it by more than ``break_sigmas`` times the rms of the filtered noise
    (``sigma_pos`` times the filter's white-noise gain, :func:`lowpass_noise_gain`; at least
    ``break_floor``); from then on its positions come from a constant-velocity fit (no gravity:
    the object is no longer falling freely) over its last ``break_window`` samples.

    ``hold_window`` > 0 (ours, with ``break_window``; needs ``ref`` with every sample: the
    hand's grasp centre, which the robot knows exactly): once the flight has ended, the object
    moves with the hand: its position is the reference plus the mean offset of its filtered
    samples from the (lagged) reference over the samples since the break (at most
    ``hold_window``), and its velocity the reference's. ``break_near`` > 0 (with
    ``hold_window``): the flight also counts as over once the fit puts the object within
    ``break_near`` of the reference (it cannot fly through the hand).

    ``add_noise`` False: no noise is added (measurements that bring their own, a real
    sensor's); the sigmas then only set the break test's distance."""

    def __init__(self, n: int, sigma_pos: float, sigma_rot: float, seed: int = 0, device=None, history: int = 32,
                 fit_window: int = 0, fit_acceleration=None, break_window: int = 0, break_sigmas: float = 3.0,
                 break_floor: float = 0.005, hold_window: int = 0, break_near: float = 0.0, add_noise: bool = True):
        from warpcatch.sim.kernels import NoisyLowpassFilter

        self.n, self.L = int(n), int(history)
        # add_noise False: the measurements bring their own noise (a real sensor); sigma_pos then
        # only sets the break test's distance
        self.add_noise = bool(add_noise)
        self.filter = NoisyLowpassFilter(self.n, 6, sigma=(float(sigma_pos), float(sigma_rot)) if self.add_noise
                                         else (0.0, 0.0), seed=seed, device=device)
        self.fit_window = min(int(fit_window), self.L)
        self.delay = lowpass_delay(self.filter.coeffs)
        # the acceleration known (gravity: drag changes it by ~2 % here) or fitted as well
        self.accel = None if fit_acceleration is None else np.asarray(fit_acceleration, np.float64).reshape(3)
        # with the acceleration known, c0 + c1 t is fitted to the samples less 0.5 a t^2
        degree = 2 if self.accel is None else 1
        self._fit = {m: polynomial_fit_matrix(m, self.delay, degree) for m in range(3, self.fit_window + 1)}
        self.break_window = min(int(break_window), self.L) if self.fit_window >= 3 else 0
        self._break_fit = {m: polynomial_fit_matrix(m, self.delay, 1) for m in range(2, self.break_window + 1)}
        self._sigma0 = (float(sigma_pos), float(sigma_rot))
        self.sigma = np.tile(self._sigma0, (self.n, 1))
        self._break_sigmas, self._break_floor = float(break_sigmas), float(break_floor)
        self._noise_gain = lowpass_noise_gain(self.filter.coeffs)
        self.break_distance = np.zeros(self.n)
        self._set_break_distance()
        self.broken = np.zeros(self.n, bool)  # the world's flight has ended (break_window)
        # the offsets read one sample more than the window (the reference's lag)
        self.hold_window = min(int(hold_window), self.L - 1) if self.break_window else 0
        self.break_near = float(break_near) if self.hold_window else 0.0
        self.break_count = np.zeros(self.n, np.int64)  # count at the break
        self.ref = np.zeros((self.n, self.L, 3))  # the reference (grasp centre) at each sample
        # push_recent: the reference and the newest sample's time at its last call (none yet since the reset)
        self._ref_prev = np.zeros((self.n, 3))
        self._ref_time = np.zeros(self.n)
        self._ref_unset = np.ones(self.n, bool)
        # the fit and the hand model's offsets of the samples pushed so far, computed once between pushes
        self._coef = self._hold = None
        self.device = self.filter.device
        self._in = wp.zeros((self.n, 6), dtype=float, device=self.device)
        self._out = wp.zeros((self.n, 6), dtype=float, device=self.device)
        self._active = wp.zeros(self.n, dtype=wp.int32, device=self.device)  # the worlds a push steps
        self.pos = np.zeros((self.n, self.L, 3))
        self.quat = np.tile([1.0, 0.0, 0.0, 0.0], (self.n, self.L, 1))
        self.time = np.zeros((self.n, self.L))
        self.count = np.zeros(self.n, np.int64)

    def _set_break_distance(self) -> None:
        self.break_distance = np.maximum(self._break_floor, self._break_sigmas * self.sigma[:, 0] * self._noise_gain)

    def set_noise_scale(self, mask, scale) -> None:
        """Scale the sigmas of the worlds in ``mask`` to ``scale`` (per world, or one value) times
        the constructor's, from their next sample on: the noise added (with ``add_noise``) and
        the break distance."""
        m = np.asarray(mask, bool)
        sc = np.broadcast_to(np.asarray(scale, np.float64), (self.n,))
        self.sigma[m] = sc[m, None] * np.asarray(self._sigma0)
        if self.add_noise:
            self.filter.sigma.assign(self.sigma.astype(np.float32))
        self._set_break_distance()

    def reset(self, mask) -> None:
        """A new flight in the worlds of ``mask``."""
        m = np.asarray(mask, bool)
        self.count[m] = 0
        self._ref_unset[m] = True
        self.broken[m] = False
        self.break_count[m] = 0
        self._coef = self._hold = None
        self.filter.reset(wp.array(m.astype(np.int32), dtype=wp.int32, device=self.device))

    def push(self, pos, quat, time, mask, ref=None) -> None:
        """One new sample (pos (n, 3), quat (n, 4), time (n,)) for the worlds in ``mask``;
        ``ref`` (n, 3): the reference point (the grasp centre) at the sample's time."""
        m = np.asarray(mask, bool)
        if not m.any():
            return
        x = np.concatenate([pos, quat_to_euler_xyz(quat)], axis=1).astype(np.float32)
        self._in.assign(x)
        self._active.assign(m.astype(np.int32))
        self.filter.step(self._in, self._out, active=self._active)
        y = self._out.numpy().astype(np.float64)
        idx = np.flatnonzero(m)
        slot = self.count[idx] % self.L
        self.pos[idx, slot] = y[idx, :3]
        self.quat[idx, slot] = euler_xyz_to_quat(y[idx, 3:6])
        self.time[idx, slot] = time[idx]
        if ref is not None:
            self.ref[idx, slot] = np.asarray(ref, np.float64)[idx]
        elif self.hold_window:
            raise WarpcatchError("NoisyObserver.push: the hand model (hold_window) needs ref, the grasp centre")
        self.count[idx] += 1
        self._coef = self._hold = None

    def push_recent(self, pos, quat, time, new, ref=None) -> None:
        """The newest ``new`` (n,) of each world's ``m`` samples pos (n, m, 3), quat (n, m, 4),
        time (n, m), oldest first (as ``Simulator.estimator_samples(m)`` after a control step).
        ``ref`` (n, 3): the reference (the grasp centre) now, at the newest sample; each sample's
        reference is interpolated in time between the one at the last call and this one (the
        first call that brings a world a sample after its reset takes this one for all of
        them); only the hand model (``hold_window``) needs it and reads it."""
        t = np.asarray(time, np.float64)
        new = np.asarray(new, np.int64)
        m = t.shape[1]
        refs = [None] * m
        if self.hold_window:
            if ref is None:
                raise WarpcatchError("NoisyObserver.push_recent: the hand model (hold_window) needs ref, "
                                     "the grasp centre")
            g = np.asarray(ref, np.float64)
            first = self._ref_unset & (new > 0)
            self._ref_prev[first] = g[first]
            self._ref_unset[first] = False
            span = np.maximum(t[:, -1:] - self._ref_time[:, None], 1e-9)
            a = np.clip((t - self._ref_time[:, None]) / span, 0.0, 1.0)[:, :, None]  # (n, m, 1)
            refs = list((self._ref_prev[:, None] + a * (g - self._ref_prev)[:, None]).transpose(1, 0, 2))
            fresh = new > 0
            self._ref_prev[fresh], self._ref_time[fresh] = g[fresh], t[fresh, -1]
        pos, quat = np.asarray(pos, np.float64), np.asarray(quat, np.float64)
        for j in range(m):  # oldest first
            self.push(pos[:, j], quat[:, j], t[:, j], new >= m - j, ref=refs[j])

    def _raw(self, k: int, quat: bool = True) -> dict:
        """The last ``k`` filtered samples, oldest first; ``quat`` False leaves the orientations
        out (making them continuous is a loop over the samples, and the fits read positions only)."""
        idx = self.count[:, None] - k + np.arange(k)[None, :]
        valid = idx >= 0
        slot = np.maximum(idx, 0) % self.L
        rows = np.arange(self.n)[:, None]
        out = {"pos": self.pos[rows, slot], "time": self.time[rows, slot], "valid": valid, "ref": self.ref[rows, slot]}
        if quat:
            out["quat"] = make_quat_continuous(self.quat[rows, slot], axis=-2)
        return out

    def fit_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3, 3) coefficients (c0, c1, c2 per axis, t relative to the newest sample) of the
        constant-acceleration fit over each world's last min(count - FIT_SKIP, fit_window) samples, and
        (n,) whether a world has the 3 samples a fit needs; computed once per pushed sample (the
        modules read it several times a control step)."""
        if self._coef is None:
            self._coef = self._fit_coefficients()
        return self._coef

    def _fit_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        w = self.fit_window
        span = max(w, self.break_window)  # the samples either fit reads, newest last
        pos = self._raw(span, quat=False)["pos"]
        coef = np.zeros((self.n, 3, 3))
        m = np.clip(self.count - FIT_SKIP, 0, w)
        for k in np.unique(m[m >= 3]).tolist():  # the fit lengths in use (one for all worlds, mostly)
            mat = self._fit[k]
            rows = np.flatnonzero(m == k)
            y = pos[rows, span - k:]
            if self.accel is None:
                coef[rows] = np.einsum("cj,njd->ncd", mat, y)
            else:
                t = fit_times(k, self.delay)
                y = y - 0.5 * (t * t)[None, :, None] * self.accel
                coef[rows, :2] = np.einsum("cj,njd->ncd", mat, y)
                coef[rows, 2] = 0.5 * self.accel
        if self.break_window:
            # the newest three samples against the flight's fit
            res = pos[:, span - 3:] - quadratic_at(coef, fit_times(3, self.delay))
            rms = np.sqrt(np.mean(np.sum(res * res, axis=2), axis=1))
            ended = (m >= BREAK_MIN_SAMPLES) & (rms > self.break_distance)
            if self.break_near > 0.0:
                near = np.linalg.norm(coef[:, 0] - self._raw(1, quat=False)["ref"][:, 0], axis=1) < self.break_near
                ended |= (m >= BREAK_MIN_SAMPLES) & near
            self.end_flight(ended)
        if self.break_window and self.broken.any():
            mb = np.minimum(self.count, self.break_window)
            for k in np.unique(mb[self.broken & (mb >= 2)]).tolist():
                rows = np.flatnonzero(self.broken & (mb == k))
                coef[rows, :2] = np.einsum("cj,njd->ncd", self._break_fit[k], pos[rows, span - k:])
                coef[rows, 2] = 0.0
        return coef, m >= 3

    def end_flight(self, ended) -> None:
        """Count the flights of the worlds in ``ended`` as over from the newest sample on."""
        new = np.asarray(ended, bool) & ~self.broken & (self.count > 0)
        if new.any():
            self.broken |= new
            self.break_count[new] = self.count[new] - 1
            self._coef = self._hold = None  # the positions of these worlds now come from the other model

    def hold_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """(n,) whether a world's positions come from the hand model (``hold_window``), and (n, 3)
        its offset from the reference: the mean over the samples since the break (at most
        ``hold_window``) of the filtered position less the reference ``delay`` samples earlier;
        computed once per pushed sample, after the fit (which decides the breaks)."""
        self.fit_coefficients()
        if self._hold is None:
            self._hold = self._hold_offsets()
        return self._hold

    def _hold_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        on = self.broken & (self.hold_window > 0)
        off = np.zeros((self.n, 3))
        if not on.any():
            return on, off
        w = self.hold_window
        s = self._raw(w + 1, quat=False)
        ref = s["ref"]
        lagged = ref[:, 1:] - self.delay * (ref[:, 1:] - ref[:, :-1])  # the reference as the filter lags it
        d = s["pos"][:, 1:] - lagged
        k = np.clip(self.count - self.break_count, 1, w)  # samples since the break, the newest last
        use = np.arange(w)[None, :] >= (w - k)[:, None]
        off[on] = (np.sum(d * use[:, :, None], axis=1) / k[:, None])[on]
        return on, off

    def samples(self, k: int) -> dict:
        """The last ``k`` samples, oldest first (as ``Simulator.estimator_samples``): filtered,
        or with ``fit_window`` their positions from the fit (class docstring)."""
        s = self._raw(k)
        if self.fit_window >= 3:
            coef, ok = self.fit_coefficients()
            fitted = quadratic_at(coef, fit_times(k, 0.0))  # at the samples' own times
            s["pos"] = np.where(ok[:, None, None], fitted, s["pos"])
            if self.hold_window:
                on, off = self.hold_offsets()
                s["pos"] = np.where(on[:, None, None], s["ref"] + off[:, None, :], s["pos"])
        return s

    def latest(self) -> dict:
        """The newest pose and velocity of every world: the filtered pose and the backward
        difference of the filtered positions, or with ``fit_window`` the fit's value and slope."""
        s = self._raw(3)
        p = s["pos"]
        v = (3.0 * p[:, 2] - 4.0 * p[:, 1] + p[:, 0]) / (2.0 * DT)
        v[~s["valid"].all(axis=1)] = 0.0
        pos = p[:, 2]
        if self.fit_window >= 3:
            coef, ok = self.fit_coefficients()
            pos = np.where(ok[:, None], coef[:, 0], pos)
            v = np.where(ok[:, None], coef[:, 1], v)
            if self.hold_window:
                on, off = self.hold_offsets()
                r = s["ref"]
                pos = np.where(on[:, None], r[:, 2] + off, pos)
                v = np.where(on[:, None], (3.0 * r[:, 2] - 4.0 * r[:, 1] + r[:, 0]) / (2.0 * DT), v)
        return {"pos": pos, "quat": s["quat"][:, 2], "linvel": v}
