"""Batched Warp kernels of the paper's equations: the rewards (eqs. 1-4), the approach vector
and the noisy, Butterworth-filtered observations of section IV-B.

This module holds the equations and nothing of the simulator's state; the kernels that read
and write that state (resets, key-points, palm frame, contacts, flags) live in
:mod:`warpcatch.sim.state_kernels`.

Each kernel has a plain-numpy twin in :mod:`warpcatch.equations` (same formulas, same
conventions; see there for the sign of the approach vector and the degenerate cases) and
a thin launch wrapper here. The wrappers take ``wp.array`` s already on a device, launch on
that device and copy nothing to the host; their arguments are named after the quantities
(no suffixes), and callers pass them by keyword.

Common arguments
----------------
* ``active``: optional ``(nworld,)`` int32 mask; where given, only worlds with a non-zero
  entry are written (all other outputs and filter states stay untouched). ``None`` = all.
* ``terms``: optional ``(nworld, 3)`` float32 output of the *unweighted* per-term values
  (column order as in the numpy twin); ``reward`` gets ``sum_i weight_i * term_i``.
  Weights are kernel arguments (default 1.0, the paper's plain sum) so a task can scale
  terms without a new kernel.
* Key-points: ``wp.array2d(dtype=wp.vec3)`` of shape (nworld, k); per-world vectors
  ``wp.array(dtype=wp.vec3)`` (nworld,); flags and masks int32.

Kernel signatures (both kernel modules, after mujoco_warp's): parameters come in two groups
under ``# In:`` and ``# Out:`` comment headers; an array a kernel only reads ends in ``_in``,
an array it writes (or reads and writes) ends in ``_out``; scalars carry no suffix. Every
launch passes ``inputs=[...]`` and ``outputs=[...]`` in the signature's order.

The equation kernels live in this one module, so Warp compiles them together, once.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from warpcatch import equations as eq

_EPS = wp.constant(eq.EPS)
_SIGN_EPS = wp.constant(eq.SIGN_EPS)
_TWO_PI = wp.constant(2.0 * math.pi)
_PI = wp.constant(math.pi)

# filter state slots in the (nworld, 4, C) state array
X1 = wp.constant(0)
X2 = wp.constant(1)
Y1 = wp.constant(2)
Y2 = wp.constant(3)
RESET_ZERO = wp.constant(0)  # reset mode: zero past inputs/outputs (scipy.signal.lfilter's)
RESET_STEADY = wp.constant(1)  # reset mode: steady state at the next (first) sample


# --- functions -----------------------------------------------------------------------------
@wp.func
def _is_active(active_in: wp.array(dtype=wp.int32), use_active: int, w: int):
    if use_active == 0:
        return True
    return active_in[w] != 0


@wp.func
def _mean_keypoint_distance(keypoints_in: wp.array2d(dtype=wp.vec3), w: int, p: wp.vec3):
    k = keypoints_in.shape[1]
    s = float(0.0)
    for i in range(k):
        s += wp.length(keypoints_in[w, i] - p)
    return s / float(k)


@wp.func
def approach_vector(v: wp.vec3, axis: wp.vec3, has_axis: int, gravity: wp.vec3):
    """Approach vector v_a (paper III-C); twin of ``equations.approach_vector``."""
    gn = wp.length(gravity)
    ghat = wp.vec3(0.0, 0.0, -1.0)
    if gn > _EPS:
        ghat = gravity / gn
    vn = wp.length(v)
    vhat = ghat
    if vn > _EPS:
        vhat = v / vn
    an = wp.length(axis)
    if has_axis == 0 or an <= _EPS:
        return vhat
    a = axis / an
    d = wp.dot(ghat, a) * vhat - wp.dot(vhat, a) * ghat
    if wp.length(d) <= _EPS:
        d = vhat - wp.dot(vhat, a) * a
        if wp.length(d) <= _EPS:
            ax = wp.abs(a[0])
            ay = wp.abs(a[1])
            az = wp.abs(a[2])
            e = wp.vec3(0.0, 0.0, 1.0)
            if ax <= ay and ax <= az:
                e = wp.vec3(1.0, 0.0, 0.0)
            elif ay <= az:
                e = wp.vec3(0.0, 1.0, 0.0)
            d = e - wp.dot(e, a) * a
    d = wp.normalize(d)
    s = wp.dot(d, vhat)
    if wp.abs(s) >= _SIGN_EPS:
        if s < 0.0:
            d = -d
    elif wp.dot(d, ghat) < 0.0:
        d = -d
    return d


@wp.func
def _wrap_angle(x: float):
    return x - _TWO_PI * wp.floor((x + _PI) / _TWO_PI)


# --- kernels -------------------------------------------------------------------------------
@wp.kernel
def approach_vector_kernel(
    # In:
    v_object_in: wp.array(dtype=wp.vec3),
    object_axis_in: wp.array(dtype=wp.vec3),
    has_axis_in: wp.array(dtype=wp.int32),
    gravity: wp.vec3,
    active_in: wp.array(dtype=wp.int32),
    use_active: int,
    # Out:
    v_approach_out: wp.array(dtype=wp.vec3),
):
    w = wp.tid()
    if not _is_active(active_in, use_active, w):
        return
    v_approach_out[w] = approach_vector(v_object_in[w], object_axis_in[w], has_axis_in[w], gravity)


@wp.kernel
def catch_pose_score_kernel(
    # In:
    j_desired_in: wp.array2d(dtype=float),
    j_now_in: wp.array2d(dtype=float),
    p_hand_desired_in: wp.array(dtype=wp.vec3),
    p_object_in: wp.array(dtype=wp.vec3),
    palm_normal_in: wp.array(dtype=wp.vec3),
    v_object_in: wp.array(dtype=wp.vec3),
    active_in: wp.array(dtype=wp.int32),
    use_active: int,
    write_factors: int,
    # Out:
    factors_out: wp.array2d(dtype=float),
    score_out: wp.array(dtype=float),
):
    w = wp.tid()
    if not _is_active(active_in, use_active, w):
        return
    sq = float(0.0)
    for j in range(j_desired_in.shape[1]):
        dj = j_desired_in[w, j] - j_now_in[w, j]
        sq += dj * dj
    f_joint = wp.exp(-wp.sqrt(sq))
    f_dist = wp.exp(-wp.length(p_hand_desired_in[w] - p_object_in[w]))
    v = v_object_in[w]
    vn = wp.length(v)
    vhat = wp.vec3(0.0)
    if vn > _EPS:
        vhat = v / vn
    f_orient = 1.0 - wp.dot(palm_normal_in[w], vhat)
    score_out[w] = f_joint * f_dist * f_orient
    if write_factors != 0:
        factors_out[w, 0] = f_joint
        factors_out[w, 1] = f_dist
        factors_out[w, 2] = f_orient


@wp.kernel
def reach_reward_kernel(
    # In:
    keypoints_in: wp.array2d(dtype=wp.vec3),
    p_object_in: wp.array(dtype=wp.vec3),
    palm_normal_in: wp.array(dtype=wp.vec3),
    v_approach_in: wp.array(dtype=wp.vec3),
    hand_axis_in: wp.array(dtype=wp.vec3),
    object_axis_in: wp.array(dtype=wp.vec3),
    has_axis_in: wp.array(dtype=wp.int32),
    w_dist: float,
    w_orient: float,
    w_align: float,
    active_in: wp.array(dtype=wp.int32),
    use_active: int,
    write_terms: int,
    # Out:
    terms_out: wp.array2d(dtype=float),
    reward_out: wp.array(dtype=float),
):
    w = wp.tid()
    if not _is_active(active_in, use_active, w):
        return
    t_dist = -_mean_keypoint_distance(keypoints_in, w, p_object_in[w])
    t_orient = -wp.dot(palm_normal_in[w], v_approach_in[w])
    t_align = float(0.0)
    if has_axis_in[w] != 0:
        t_align = wp.abs(wp.dot(hand_axis_in[w], object_axis_in[w]))
    reward_out[w] = w_dist * t_dist + w_orient * t_orient + w_align * t_align
    if write_terms != 0:
        terms_out[w, 0] = t_dist
        terms_out[w, 1] = t_orient
        terms_out[w, 2] = t_align


@wp.kernel
def grasp_reward_kernel(
    # In:
    keypoints_in: wp.array2d(dtype=wp.vec3),
    p_object_in: wp.array(dtype=wp.vec3),
    contact_in: wp.array2d(dtype=wp.int32),
    p_hand_in: wp.array(dtype=wp.vec3),
    v_hand_in: wp.array(dtype=wp.vec3),
    v_object_in: wp.array(dtype=wp.vec3),
    w_dist: float,
    w_contact: float,
    w_soft: float,
    active_in: wp.array(dtype=wp.int32),
    use_active: int,
    write_terms: int,
    # Out:
    terms_out: wp.array2d(dtype=float),
    reward_out: wp.array(dtype=float),
):
    w = wp.tid()
    if not _is_active(active_in, use_active, w):
        return
    po = p_object_in[w]
    k = keypoints_in.shape[1]
    n_c = int(0)
    for i in range(k):
        if contact_in[w, i] != 0:
            n_c += 1
    t_dist = -_mean_keypoint_distance(keypoints_in, w, po)
    t_contact = float(n_c) / float(k)
    vh = v_hand_in[w]
    t_soft = float(0.0)
    if n_c > 0:
        t_soft = wp.exp(-wp.length(vh))  # eq. 4, in contact: keep still
    else:
        t_soft = wp.exp(-wp.length(p_hand_in[w] - po)) * wp.dot(vh, v_object_in[w])  # eq. 4, free
    reward_out[w] = w_dist * t_dist + w_contact * t_contact + w_soft * t_soft
    if write_terms != 0:
        terms_out[w, 0] = t_dist
        terms_out[w, 1] = t_contact
        terms_out[w, 2] = t_soft


@wp.kernel
def noisy_filter_step_kernel(
    # In:
    obs_in: wp.array2d(dtype=float),
    sigma_in: wp.array2d(dtype=float),
    seed_in: wp.array(dtype=wp.int32),
    angle_start: int,
    b0: float,
    b1: float,
    b2: float,
    a1: float,
    a2: float,
    active_in: wp.array(dtype=wp.int32),
    use_active: int,
    write_noisy: int,
    # Out:
    counter_out: wp.array(dtype=wp.int32),  # read and advanced
    state_out: wp.array3d(dtype=float),  # read and written
    initialized_out: wp.array(dtype=wp.int32),  # read and written
    noisy_out: wp.array2d(dtype=float),
    filtered_out: wp.array2d(dtype=float),
):
    w = wp.tid()
    if not _is_active(active_in, use_active, w):
        return
    C = obs_in.shape[1]
    G = sigma_in.shape[1]
    rng = wp.rand_init(seed_in[w], counter_out[w])
    counter_out[w] = counter_out[w] + 1
    first = initialized_out[w] == 0
    initialized_out[w] = 1
    nv = wp.vec3(0.0)
    for c in range(C):
        g = c // 3
        j = c - 3 * g
        if j == 0:
            nv = wp.vec3(0.0)
            if g < G:
                # paper IV-B: uniform direction, norm ~ N(0, sigma) (its sign flips the
                # direction, which keeps it uniform)
                direction = wp.sample_unit_sphere_surface(rng)
                nv = (wp.randn(rng) * sigma_in[w, g]) * direction
        x = obs_in[w, c] + nv[j]
        if write_noisy != 0:
            noisy_out[w, c] = x
        is_angle = c >= angle_start
        y = x
        if first:
            for s in range(4):
                state_out[w, s, c] = x
        else:
            x1 = state_out[w, X1, c]
            if is_angle:
                x = x1 + _wrap_angle(x - x1)
            y = (b0 * x + b1 * x1 + b2 * state_out[w, X2, c]
                 - a1 * state_out[w, Y1, c] - a2 * state_out[w, Y2, c])
            state_out[w, X2, c] = x1
            state_out[w, X1, c] = x
            state_out[w, Y2, c] = state_out[w, Y1, c]
            state_out[w, Y1, c] = y
        if is_angle:
            # keep the angle state near [-pi, pi): a constant shift of all past inputs and
            # outputs shifts the output by the same amount (unit DC gain)
            shift = _TWO_PI * wp.floor((state_out[w, X1, c] + _PI) / _TWO_PI)
            if shift != 0.0:
                for s in range(4):
                    state_out[w, s, c] = state_out[w, s, c] - shift
            y = _wrap_angle(y)
        filtered_out[w, c] = y


@wp.kernel
def filter_reset_kernel(
    # In:
    mask_in: wp.array(dtype=wp.int32),
    use_mask: int,
    mode: int,
    # Out:
    state_out: wp.array3d(dtype=float),
    initialized_out: wp.array(dtype=wp.int32),
):
    w = wp.tid()
    if not _is_active(mask_in, use_mask, w):
        return
    if mode == RESET_ZERO:
        for s in range(4):
            for c in range(state_out.shape[2]):
                state_out[w, s, c] = 0.0
        initialized_out[w] = 1
    else:
        initialized_out[w] = 0  # the next step sets the state to its (noisy) first sample


# --- launch wrappers -----------------------------------------------------------------------
def _mask(active):
    if active is None:
        return None, 0
    if active.dtype != wp.int32:
        raise TypeError(f"active mask must be an int32 wp.array, got dtype {active.dtype}")
    return active, 1


def _opt(arr):
    return (arr, 1) if arr is not None else (None, 0)


def launch_approach_vector(v_object, object_axis, has_axis, v_approach,
                           gravity=eq.DEFAULT_GRAVITY, active=None):
    """v_approach[w] = approach vector (paper III-C) of each (active) world."""
    act, use = _mask(active)
    wp.launch(approach_vector_kernel, dim=v_object.shape[0],
              inputs=[v_object, object_axis, has_axis, wp.vec3(*gravity),
                      act, use],  # active mask
              outputs=[v_approach], device=v_object.device)


def launch_catch_pose_score(j_desired, j_now, p_hand_desired, p_object, palm_normal, v_object,
                            score, factors=None, active=None):
    """score[w] = eq. (1); optional ``factors`` (nworld, 3): joint, distance, orientation."""
    act, use = _mask(active)
    f, wf = _opt(factors)
    wp.launch(catch_pose_score_kernel, dim=score.shape[0],
              inputs=[j_desired, j_now, p_hand_desired, p_object, palm_normal, v_object,
                      act, use,  # active mask
                      wf],  # write_factors
              outputs=[f, score], device=score.device)


def launch_reach_reward(keypoints, p_object, palm_normal, v_approach, hand_axis, object_axis,
                        has_axis, reward, terms=None, weights=(1.0, 1.0, 1.0), active=None):
    """reward[w] = eq. (2) with weighted terms; optional ``terms`` (nworld, 3) unweighted:
    distance, orientation, alignment."""
    act, use = _mask(active)
    t, wt = _opt(terms)
    wp.launch(reach_reward_kernel, dim=reward.shape[0],
              inputs=[keypoints, p_object, palm_normal, v_approach, hand_axis, object_axis, has_axis,
                      float(weights[0]), float(weights[1]), float(weights[2]),  # w_dist, w_orient, w_align
                      act, use,  # active mask
                      wt],  # write_terms
              outputs=[t, reward], device=reward.device)


def launch_grasp_reward(keypoints, p_object, contact, p_hand, v_hand, v_object, reward,
                        terms=None, weights=(1.0, 1.0, 1.0), active=None):
    """reward[w] = eq. (3) with r_p of eq. (4), weighted terms; ``contact`` (nworld, k) int32
    mask; optional ``terms`` (nworld, 3) unweighted: distance, n_c/k, r_p."""
    act, use = _mask(active)
    t, wt = _opt(terms)
    wp.launch(grasp_reward_kernel, dim=reward.shape[0],
              inputs=[keypoints, p_object, contact, p_hand, v_hand, v_object,
                      float(weights[0]), float(weights[1]), float(weights[2]),  # w_dist, w_contact, w_soft
                      act, use,  # active mask
                      wt],  # write_terms
              outputs=[t, reward], device=reward.device)


class NoisyLowpassFilter:
    """Per-world noisy observation + 2nd-order Butterworth low-pass (paper IV-B), on device.

    Observations are ``(nworld, C)`` float32 rows; channel group g (channels 3g..3g+2) gets a
    noise vector of uniform direction and N(0, sigma[w, g]) norm added before filtering
    (:func:`warpcatch.equations.noise_vectors`). For C = 6 (position, then Euler angles)
    ``sigma = (sigma_pos [m], sigma_rot [rad])``: as in the paper the rotation noise is added
    to the Euler angles. Channels ``>= angle_start`` are angles: each noisy input is unwrapped
    to within pi of the previous one, the filter state is kept near [-pi, pi) and the output
    is wrapped to [-pi, pi), so a spinning object filters without 2*pi jumps.

    Randomness: per world ``wp.rand_init(seed[w], counter[w])``; the per-world step counter
    advances on every active step, so a world's noise depends only on its seed and how many
    steps it has taken (reproducible, and independent of other worlds). Resets do not rewind
    the counter (a new episode gets new noise).

    Initialisation: after construction and after ``reset(mode="steady")`` a world's next
    sample sets all past inputs and outputs to that (noisy) sample, the steady state of a
    constant signal, so its output starts at the first sample with no transient from zero.
    ``reset(mode="zero")`` zeroes the past instead (scipy.signal.lfilter's default).
    """

    def __init__(self, nworld, channels=6, sigma=(0.0, 0.0), seed=0, cutoff_hz=20.0,
                 fs_hz=100.0, angle_start=3, device=None):
        self.nworld, self.channels = int(nworld), int(channels)
        self.device = wp.get_device(device)
        b, a = eq.butterworth_lowpass_coeffs(cutoff_hz, fs_hz, order=2)
        self.coeffs = tuple(float(c) for c in (b[0], b[1], b[2], a[1], a[2]))
        self.angle_start = self.channels if angle_start is None else int(angle_start)
        sig = np.asarray(sigma, np.float32)
        if sig.ndim == 1:
            sig = np.broadcast_to(sig, (self.nworld, sig.shape[0]))
        if sig.shape[0] != self.nworld or sig.shape[1] > self.channels // 3:
            raise ValueError(f"sigma must be (groups,) or (nworld, groups) with groups <= "
                             f"{self.channels // 3}, got shape {np.shape(sigma)}")
        seeds = np.random.default_rng(seed).integers(0, 2**31 - 1, size=self.nworld)
        d = self.device
        self.sigma = wp.array(np.ascontiguousarray(sig), dtype=float, device=d)
        self.seed = wp.array(seeds.astype(np.int32), dtype=wp.int32, device=d)
        self.counter = wp.zeros(self.nworld, dtype=wp.int32, device=d)
        self.state = wp.zeros((self.nworld, 4, self.channels), dtype=float, device=d)
        self.initialized = wp.zeros(self.nworld, dtype=wp.int32, device=d)

    def step(self, obs, out, active=None, noisy=None):
        """Add noise to ``obs`` (nworld, C) and filter it into ``out``; optionally also write
        the unfiltered noisy sample to ``noisy``. Only active worlds are touched."""
        want = (self.nworld, self.channels)
        for name, arr in (("obs", obs), ("out", out), ("noisy", noisy)):
            if arr is not None and tuple(arr.shape) != want:
                raise ValueError(f"{name} must have shape {want}, got {tuple(arr.shape)}")
        act, use = _mask(active)
        nz, wn = _opt(noisy)
        wp.launch(noisy_filter_step_kernel, dim=self.nworld,
                  inputs=[obs, self.sigma, self.seed, self.angle_start,
                          *self.coeffs,  # b0, b1, b2, a1, a2
                          act, use,  # active mask
                          wn],  # write_noisy
                  outputs=[self.counter, self.state, self.initialized, nz, out], device=self.device)

    def reset(self, mask=None, mode="steady"):
        """Re-initialise the filter of the worlds in ``mask`` (int32, None = all)."""
        modes = {"zero": RESET_ZERO, "steady": RESET_STEADY}
        if mode not in modes:
            raise ValueError(f"reset mode must be 'zero' or 'steady', got {mode!r}")
        m, use = _mask(mask)
        wp.launch(filter_reset_kernel, dim=self.nworld,
                  inputs=[m, use, modes[mode]],
                  outputs=[self.state, self.initialized], device=self.device)
