"""The paper's equations as plain numpy, batched over a leading world axis.

These are the reference twins of the Warp kernels in :mod:`warpcatch.sim.kernels`; the
kernels are tested against them. Every function is named after its equation and gives the
paper's equation number in its docstring; ``docs/architecture.md`` states each equation and
where its kernel and tests are.

Shapes: ``n`` worlds, ``k`` hand key-points. Vectors are ``(n, 3)``, key-points
``(n, k, 3)``, joint vectors ``(n, J)``. Everything is computed in float64.

Conventions shared with the kernels
-----------------------------------
* ``u_n`` (palm normal) points out of the palm, i.e. away from the hand towards the object
  it should catch. All direction vectors given as inputs (``u_n``, ``v_a``, ``u_x``,
  ``v_x``) are expected to be unit vectors and are used as given.
* ``v_a`` (approach vector, paper III-C) points from the object outwards, towards the side
  the hand should be on; see :func:`approach_vector` for the formula.
* Degenerate zero velocity: in eq. 1 a velocity of norm <= ``EPS`` contributes a unit
  vector of 0, so the orientation factor is 1 (neutral).
"""

from __future__ import annotations

import math

import numpy as np

EPS = 1.0e-6  # below this a norm counts as zero (also used by the kernels)
SIGN_EPS = 1.0e-5  # |v_a . v_hat| below this is a sign tie for the approach vector
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)


def _f64(x):
    return np.asarray(x, dtype=np.float64)


def _norm(x):
    return np.linalg.norm(x, axis=-1)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _mean_keypoint_distance(keypoints, p_object):
    """(1/k) sum_i ||p^{k_i} - p^o||, keypoints (n, k, 3), p_object (n, 3) -> (n,)."""
    kp = _f64(keypoints)
    po = _f64(p_object)
    return np.mean(np.linalg.norm(kp - po[:, None, :], axis=-1), axis=-1)


# --- eq. 1 -----------------------------------------------------------------------------------
def catch_pose_score(j_desired, j_now, p_hand_desired, p_object, palm_normal, v_object,
                     return_factors=False):
    """Catching pose score, eq. (1) of the paper.

    ``s = exp(-||J_d - J_now||) * exp(-||p_d^h - p^o||) * (1 - u_n . v / ||v||)``

    j_desired, j_now: (n, J) arm joint positions of the desired pre-catch pose and now;
    p_hand_desired, p_object: (n, 3); palm_normal: (n, 3) unit, pointing out of the palm;
    v_object: (n, 3) object velocity (a zero velocity gives an orientation factor of 1).
    Returns s (n,), and with ``return_factors`` also the factors (n, 3):
    [joint factor, distance factor, orientation factor] whose product is s.
    """
    jd, jn = _f64(j_desired), _f64(j_now)
    f_joint = np.exp(-_norm(jd - jn))
    f_dist = np.exp(-_norm(_f64(p_hand_desired) - _f64(p_object)))
    v = _f64(v_object)
    vn = _norm(v)
    vhat = np.where((vn > EPS)[:, None], v / np.maximum(vn, EPS)[:, None], 0.0)
    f_orient = 1.0 - _dot(_f64(palm_normal), vhat)
    s = f_joint * f_dist * f_orient
    if return_factors:
        return s, np.stack([f_joint, f_dist, f_orient], axis=-1)
    return s


# --- approach vector (paper III-C, used by eq. 2) ----------------------------------------------
def approach_vector(v_object, object_axis, has_axis, gravity=DEFAULT_GRAVITY):
    """Approach vector v_a of paper III-C (the input of eq. 2's second term), (n, 3) unit.

    Sign convention: v_a points from the object outwards, to the side the hand should be on,
    which is the side the object is flying towards. For an object without major axis
    (``has_axis == 0``) v_a is the unit linear velocity ``v / ||v||`` (paper: "the unit
    linear velocity vector"); a ball flying towards -x has v_a = -x, and eq. 2's term
    ``-u_n . v_a`` is maximal (= 1) for a palm facing +x, i.e. facing the incoming ball.

    With a major axis ``a`` (unit, sign irrelevant) v_a is the unit vector orthogonal to
    ``a`` in the plane spanned by gravity and velocity (paper: "always orthogonal with the
    object's major axis ... coplanar with the gravity vector and the object velocity"):

        d = (g_hat . a) v_hat - (v_hat . a) g_hat,      v_a = +-d / ||d||

    (``d = a x (v_hat x g_hat)``; ``d . a = 0`` and d lies in span(v, g)). The sign makes
    ``v_a . v_hat > 0``, so v_a is the direction of flight with its component along the
    axis removed within that plane; on a tie (``|v_a . v_hat| < SIGN_EPS``, e.g. the axis
    parallel to the velocity, where d is the part of gravity orthogonal to v) the sign
    makes ``v_a . g >= 0``: the object falls towards the hand.

    Degenerate cases, in order:
      * ``||v|| <= EPS`` (object at rest): v_hat := g_hat (a released object moves along g);
      * ``||d|| <= EPS`` (velocity parallel to gravity, or the axis normal to the
        velocity-gravity plane so every vector of that plane is orthogonal to it):
        d := v_hat - (v_hat . a) a, the velocity projected orthogonal to the axis;
      * still ``<= EPS`` (axis, velocity and gravity all parallel): d := e - (e . a) a with
        e the world axis least aligned with a (any vector orthogonal to the axis);
      * ``||a|| <= EPS`` is treated as no axis; a zero gravity as (0, 0, -1).

    v_object, object_axis: (n, 3); has_axis: (n,) int/bool; gravity: (3,).
    """
    v = _f64(v_object)
    n = v.shape[0]
    g = _f64(gravity).reshape(3)
    gn = np.linalg.norm(g)
    ghat = g / gn if gn > EPS else np.array([0.0, 0.0, -1.0])
    ghat = np.broadcast_to(ghat, (n, 3))

    vn = _norm(v)
    vhat = np.where((vn > EPS)[:, None], v / np.maximum(vn, EPS)[:, None], ghat)

    a = _f64(object_axis)
    an = _norm(a)
    use_axis = (np.asarray(has_axis).reshape(n) != 0) & (an > EPS)
    if not use_axis.any():  # no world uses its axis (every object axis-free, or ours: CatchConfig.approach)
        return vhat
    a = a / np.maximum(an, EPS)[:, None]

    d = _dot(ghat, a)[:, None] * vhat - _dot(vhat, a)[:, None] * ghat
    d2 = vhat - _dot(vhat, a)[:, None] * a
    e_idx = np.argmin(np.abs(a), axis=-1)
    e = np.eye(3)[e_idx]
    d3 = e - _dot(e, a)[:, None] * a
    d = np.where((_norm(d) > EPS)[:, None], d, np.where((_norm(d2) > EPS)[:, None], d2, d3))
    d = d / np.maximum(_norm(d), EPS)[:, None]
    s = _dot(d, vhat)
    s_tie = _dot(d, ghat)
    flip = np.where(np.abs(s) >= SIGN_EPS, s < 0.0, s_tie < 0.0)
    d = np.where(flip[:, None], -d, d)
    return np.where(use_axis[:, None], d, vhat)


# --- eq. 2 -----------------------------------------------------------------------------------
def reach_reward(keypoints, p_object, palm_normal, v_approach, hand_axis, object_axis,
                 has_axis, weights=(1.0, 1.0, 1.0)):
    """Reaching reward, eq. (2) of the paper.

    ``R_r = -(1/k) sum_i ||p^{k_i} - p^o|| + (-u_n . v_a) + |u_x . v_x|``

    keypoints (n, k, 3); p_object (n, 3) the target object position; palm_normal u_n,
    v_approach v_a, hand_axis u_x, object_axis v_x: (n, 3) unit; has_axis (n,): where 0
    the third term is 0 (objects without major axis). ``weights`` scale the three terms
    (1, 1, 1 is the paper's plain sum). Returns ``(total (n,), terms (n, 3))`` with the
    unweighted terms [distance, orientation, alignment]; total = terms @ weights.
    """
    t_dist = -_mean_keypoint_distance(keypoints, p_object)
    t_orient = -_dot(_f64(palm_normal), _f64(v_approach))
    n = t_dist.shape[0]
    ax = np.asarray(has_axis).reshape(n) != 0
    t_align = np.where(ax, np.abs(_dot(_f64(hand_axis), _f64(object_axis))), 0.0)
    terms = np.stack([t_dist, t_orient, t_align], axis=-1)
    return terms @ _f64(weights), terms


# --- eq. 4 -----------------------------------------------------------------------------------
def keypoint_contacts(contact_world, contact_body, contact_pos, contact_dist, kp_pos, kp_body, radius):
    """n_c of eq. 3 made precise (ours: the paper says "key-points in contact with the object").

    Key-point i of world w is in contact when some contact of the object in world w with
    the key-point's own link (``contact_body``: the link the object touches) lies within
    ``radius`` of the key-point and penetrates (dist <= 0). Contacts: (c,) arrays and
    ``contact_pos`` (c, 3); ``kp_pos`` (n, k, 3); ``kp_body`` (k,). Returns (n, k) bool;
    ``n_c`` is its row sum.
    """
    kp = _f64(kp_pos)
    n, k = kp.shape[:2]
    out = np.zeros((n, k), bool)
    for c in range(len(contact_world)):
        if contact_dist[c] > 0.0:
            continue
        w = int(contact_world[c])
        near = np.linalg.norm(kp[w] - np.asarray(contact_pos[c], np.float64), axis=1) < radius
        out[w] |= near & (np.asarray(kp_body) == contact_body[c])
    return out


def soft_catch_term(n_contacts, p_hand, p_object, v_hand, v_object):
    """Soft-catch term r_p, eq. (4) of the paper.

    ``r_p = exp(-||p^h - p^o||) * (v_h . v_o)`` where n_c = 0, ``exp(-||v_h||)`` where
    n_c > 0. n_contacts (n,) ints; positions and velocities (n, 3). Returns (n,).
    """
    nc = np.asarray(n_contacts).reshape(-1)
    vh = _f64(v_hand)
    free = np.exp(-_norm(_f64(p_hand) - _f64(p_object))) * _dot(vh, _f64(v_object))
    held = np.exp(-_norm(vh))
    return np.where(nc > 0, held, free)


# --- eq. 3 -----------------------------------------------------------------------------------
def grasp_reward(keypoints, p_object, contact, p_hand, v_hand, v_object,
                 weights=(1.0, 1.0, 1.0)):
    """Grasping reward, eq. (3) of the paper.

    ``R_g = -(1/k) sum_i ||p^{k_i} - p^o|| + n_c / k + r_p``   (r_p: eq. 4)

    keypoints (n, k, 3); p_object (n, 3) the real-time object position; contact (n, k)
    mask (non-zero = key-point i touches the object), n_c is its row count; p_hand,
    v_hand, v_object (n, 3). Returns ``(total (n,), terms (n, 3))`` with the unweighted
    terms [distance, contact n_c/k, soft catch r_p]; total = terms @ weights.
    """
    kp = _f64(keypoints)
    k = kp.shape[1]
    nc = np.count_nonzero(np.asarray(contact).reshape(kp.shape[0], k), axis=-1)
    t_dist = -_mean_keypoint_distance(kp, p_object)
    t_contact = nc / float(k)
    t_soft = soft_catch_term(nc, p_hand, p_object, v_hand, v_object)
    terms = np.stack([t_dist, t_contact, t_soft], axis=-1)
    return terms @ _f64(weights), terms


# --- section IV-B: noise and Butterworth filter ------------------------------------------------
def butterworth_lowpass_coeffs(cutoff_hz=20.0, fs_hz=100.0, order=2):
    """Digital Butterworth low-pass (paper IV-B: 2nd order, 20 Hz; 100 Hz samples: ours).

    Bilinear transform with pre-warping: the analog prototype of cutoff
    ``w_c = 2 fs tan(pi fc / fs)`` has poles ``w_c exp(i pi (2m + order - 1) / (2 order))``,
    m = 1..order, and no finite zeros; ``s -> 2 fs (z - 1)/(z + 1)`` maps each pole p to
    ``(2 fs + p) / (2 fs - p)`` and the zeros at infinity to z = -1. The gain is set to a
    unit response at DC (z = 1). Returns ``(b, a)`` with ``a[0] == 1``, for
    ``y[t] = sum b[i] x[t-i] - sum_{i>=1} a[i] y[t-i]`` (the scipy.signal.lfilter form).
    """
    fc, fs, order = float(cutoff_hz), float(fs_hz), int(order)
    if order < 1 or not 0.0 < fc < fs / 2.0:
        raise ValueError(f"need order >= 1 and 0 < cutoff < fs/2, got order={order}, "
                         f"cutoff={fc}, fs={fs}")
    wc = 2.0 * fs * math.tan(math.pi * fc / fs)
    m = np.arange(1, order + 1)
    poles_s = wc * np.exp(1j * np.pi * (2 * m + order - 1) / (2 * order))
    poles_z = (2.0 * fs + poles_s) / (2.0 * fs - poles_s)
    a = np.real(np.poly(poles_z))
    b = np.real(np.poly(-np.ones(order)))
    b = b * (np.sum(a) / np.sum(b))
    return b, a


def noise_vectors(rng, n, sigma):
    """Pose noise of paper IV-B: ``n`` 3-D vectors, (n, 3).

    Each has a uniformly random direction (a normalised standard normal 3-vector) and a norm
    drawn from N(0, sigma) (a negative draw flips the direction, which keeps it uniform), so
    the expected length is ``sigma * sqrt(2 / pi)``.
    """
    direction = rng.standard_normal((n, 3))
    direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-12)
    return rng.normal(0.0, 1.0, size=n)[:, None] * float(sigma) * direction


def wrap_angle(x):
    """Map angles to [-pi, pi)."""
    return (np.asarray(x, np.float64) + np.pi) % (2.0 * np.pi) - np.pi


def butterworth_filter_sequence(x, b, a, init="zero", angle_start=None):
    """Numpy twin of the kernels' 2nd-order low-pass over time, direct form I.

    x: (T, ..., C) samples; b, a: from :func:`butterworth_lowpass_coeffs` (order 2).
    ``init="zero"``: zero past inputs and outputs (scipy.signal.lfilter's default);
    ``init="steady"``: past inputs and outputs all equal to the first sample, the steady
    state of a constant signal (DC gain 1), so a fresh world shows no start transient.
    Channels ``c >= angle_start`` are angles: each input is unwrapped to within pi of the
    previous input before filtering, and the output is wrapped to [-pi, pi).
    Returns y of x's shape.
    """
    x = _f64(x)
    b = _f64(b)
    a = _f64(a)
    if len(b) != 3 or len(a) != 3:
        raise ValueError("butterworth_filter_sequence needs 2nd-order coefficients")
    b = b / a[0]
    a = a / a[0]
    C = x.shape[-1]
    ang = np.zeros(C, bool)
    if angle_start is not None:
        ang[angle_start:] = True
    y = np.empty_like(x)
    if init == "zero":
        x1 = np.zeros(x.shape[1:])
    elif init == "steady":
        x1 = x[0].copy()
    else:
        raise ValueError(f"init must be 'zero' or 'steady', got {init!r}")
    x2, y1, y2 = x1.copy(), x1.copy(), x1.copy()
    for t in range(x.shape[0]):
        xt = x[t].copy()
        xt = np.where(ang, x1 + wrap_angle(xt - x1), xt)
        yt = b[0] * xt + b[1] * x1 + b[2] * x2 - a[1] * y1 - a[2] * y2
        x2, x1, y2, y1 = x1, xt, y1, yt
        y[t] = np.where(ang, wrap_angle(yt), yt)
    return y
