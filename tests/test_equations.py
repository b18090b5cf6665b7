"""The numpy twins of the paper's equations (warpcatch.equations) against hand-computed values."""

import math

import numpy as np
import pytest
import scipy.signal

from warpcatch import equations as eq


def _unit(x):
    x = np.asarray(x, float)
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


# --- eq. 1 -----------------------------------------------------------------------------------
def test_catch_pose_score_hand_computed():
    jd = np.array([[0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 0.0], [0.0] * 7])
    jn = np.array([[0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 3.0, 4.0, 0.0, 0.0, 0.0]])
    ph = np.array([[3.0, 4.0, 1.0], [1.0, 0.0, 0.0]])
    po = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    un = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    v = np.array([[-2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # palm faces the object / at rest
    s, f = eq.catch_pose_score(jd, jn, ph, po, un, v, return_factors=True)
    np.testing.assert_allclose(s, [2.0 * math.exp(-5.0), math.exp(-5.0) * 1.0 * 1.0])
    np.testing.assert_allclose(f, [[1.0, math.exp(-5.0), 2.0], [math.exp(-5.0), 1.0, 1.0]])
    np.testing.assert_allclose(eq.catch_pose_score(jd, jn, ph, po, un, v), s)


# --- eq. 2 -----------------------------------------------------------------------------------
def test_reach_reward_hand_computed():
    kp = np.array([[[1.0, 0.0, 0.0], [0.0, 3.0, 0.0]]] * 2)  # distances 1 and 3 -> mean 2
    po = np.zeros((2, 3))
    un = np.array([[1.0, 0.0, 0.0]] * 2)
    va = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    ux = np.array([[0.0, 0.0, 1.0]] * 2)
    vx = np.array([[0.0, 0.6, -0.8]] * 2)
    total, terms = eq.reach_reward(kp, po, un, va, ux, vx, has_axis=[1, 0])
    np.testing.assert_allclose(terms, [[-2.0, 1.0, 0.8], [-2.0, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(total, [-0.2, -2.0], atol=1e-12)
    total_w, _ = eq.reach_reward(kp, po, un, va, ux, vx, [1, 0], weights=(0.5, 2.0, 10.0))
    np.testing.assert_allclose(total_w, [-1.0 + 2.0 + 8.0, -1.0], atol=1e-12)


# --- eqs. 3-4 --------------------------------------------------------------------------------
def test_soft_catch_term_hand_computed():
    ph = np.array([[1.0, 0.0, 0.0], [5.0, 5.0, 5.0]])
    po = np.zeros((2, 3))
    vh = np.array([[1.0, 2.0, 0.0], [0.0, 3.0, 4.0]])
    vo = np.array([[-4.0, 1.0, 7.0], [9.0, 9.0, 9.0]])
    r = eq.soft_catch_term([0, 2], ph, po, vh, vo)
    np.testing.assert_allclose(r, [math.exp(-1.0) * (-4.0 + 2.0), math.exp(-5.0)])


def test_grasp_reward_hand_computed():
    kp = np.array([[[0.0, 0.0, 2.0]] * 4, [[0.0, 0.0, 2.0]] * 4])  # all 2 m away
    po = np.zeros((2, 3))
    contact = np.array([[1, 0, 1, 0], [0, 0, 0, 0]])
    ph = np.array([[0.0, 1.0, 0.0]] * 2)
    vh = np.array([[0.0, 3.0, 4.0]] * 2)
    vo = np.array([[0.0, 1.0, 1.0]] * 2)
    total, terms = eq.grasp_reward(kp, po, contact, ph, vh, vo)
    e1 = math.exp(-1.0) * 7.0
    np.testing.assert_allclose(terms, [[-2.0, 0.5, math.exp(-5.0)], [-2.0, 0.0, e1]])
    np.testing.assert_allclose(total, [-1.5 + math.exp(-5.0), -2.0 + e1])
    total_w, _ = eq.grasp_reward(kp, po, contact.astype(bool), ph, vh, vo, weights=(1, 2, 0))
    np.testing.assert_allclose(total_w, [-1.0, -2.0])


# --- approach vector -------------------------------------------------------------------------
G = (0.0, 0.0, -9.81)


@pytest.mark.parametrize(
    "v, axis, has_axis, expected",
    [
        ((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0, (-1.0, 0.0, 0.0)),  # ball towards -x
        ((-4.5, 0.0, 3.0), (1.0, 0.0, 0.0), 0, tuple(_unit([-4.5, 0.0, 3.0]))),
        ((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0), 1, (-1.0, 0.0, 0.0)),  # upright cylinder
        ((-1.0, 0.0, 0.0), (0.0, 0.0, -1.0), 1, (-1.0, 0.0, 0.0)),  # axis sign irrelevant
        ((-1.0, 0.0, 0.0), tuple(_unit([1, 0, 1])), 1, tuple(_unit([-1, 0, 1]))),
        # axis normal to the velocity-gravity plane: v_a = v_hat
        ((-4.5, 0.0, 3.0), (0.0, 1.0, 0.0), 1, tuple(_unit([-4.5, 0.0, 3.0]))),
        # axis parallel to velocity: sign tie, v_a along gravity (orthogonal to v)
        ((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0), 1, (0.0, 0.0, -1.0)),
        ((-3.0, 0.0, 4.0), (-3.0, 0.0, 4.0), 1, tuple(_unit([-4.0, 0.0, -3.0]))),
        # at rest: v_hat := g_hat
        ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 1, (0.0, 0.0, -1.0)),
        ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0, (0.0, 0.0, -1.0)),
        # falling straight down with a tilted axis: v projected orthogonal to the axis
        ((0.0, 0.0, -2.0), tuple(_unit([1, 0, 1])), 1, tuple(_unit([1, 0, -1]))),
        # axis, velocity, gravity parallel: any vector orthogonal to the axis (world x)
        ((0.0, 0.0, -2.0), (0.0, 0.0, 1.0), 1, (1.0, 0.0, 0.0)),
        # zero axis counts as no axis
        ((-1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1, (-1.0, 0.0, 0.0)),
    ],
)
def test_approach_vector_cases(v, axis, has_axis, expected):
    va = eq.approach_vector(np.array([v]), np.array([axis]), [has_axis], G)
    np.testing.assert_allclose(va[0], expected, atol=1e-12)


def test_approach_vector_properties_random():
    rng = np.random.default_rng(0)
    n = 500
    v = rng.normal(size=(n, 3)) * 3.0
    a = _unit(rng.normal(size=(n, 3)))
    va = eq.approach_vector(v, a, np.ones(n, int), G)
    g = np.broadcast_to(np.array(G), (n, 3))
    np.testing.assert_allclose(np.linalg.norm(va, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(va * a, axis=-1), 0.0, atol=1e-12)  # orthogonal to axis
    coplanar = np.einsum("ij,ij->i", va, np.cross(v, g)) / np.linalg.norm(np.cross(v, g), axis=-1)
    np.testing.assert_allclose(coplanar, 0.0, atol=1e-12)  # in span(v, g)
    assert np.all(np.sum(va * v, axis=-1) > 0.0)  # towards where the object flies
    np.testing.assert_allclose(eq.approach_vector(v, -a, np.ones(n, int), G), va, atol=1e-12)
    # the no-axis case is the unit velocity
    np.testing.assert_allclose(eq.approach_vector(v, a, np.zeros(n, int), G), _unit(v))


# --- Butterworth -----------------------------------------------------------------------------
def test_butterworth_paper_coeffs_closed_form():
    b, a = eq.butterworth_lowpass_coeffs()  # 2nd order, 20 Hz, 100 Hz
    k = math.tan(math.pi * 20.0 / 100.0)
    norm = 1.0 + math.sqrt(2.0) * k + k * k
    b0 = k * k / norm
    np.testing.assert_allclose(b, [b0, 2 * b0, b0], rtol=1e-12)
    a_want = [1.0, 2 * (k * k - 1) / norm, (1 - math.sqrt(2) * k + k * k) / norm]
    np.testing.assert_allclose(a, a_want, rtol=1e-12)
    assert abs(np.sum(b) / np.sum(a) - 1.0) < 1e-12  # unit DC gain


@pytest.mark.parametrize("order, fc, fs", [(1, 10, 100), (2, 20, 100), (2, 5, 500), (3, 30, 100),
                                           (4, 12, 50)])
def test_butterworth_matches_scipy(order, fc, fs):
    b, a = eq.butterworth_lowpass_coeffs(fc, fs, order)
    bs, as_ = scipy.signal.butter(order, fc, fs=fs)
    np.testing.assert_allclose(b, bs, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(a, as_, rtol=1e-10, atol=1e-14)


def test_butterworth_rejects_bad_args():
    with pytest.raises(ValueError):
        eq.butterworth_lowpass_coeffs(60, 100, 2)
    with pytest.raises(ValueError):
        eq.butterworth_lowpass_coeffs(20, 100, 0)


def test_filter_sequence_zero_init_matches_lfilter():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(80, 3, 6))
    b, a = eq.butterworth_lowpass_coeffs()
    y = eq.butterworth_filter_sequence(x, b, a, init="zero")
    np.testing.assert_allclose(y, scipy.signal.lfilter(b, a, x, axis=0), atol=1e-12)


def test_filter_sequence_steady_init_has_no_transient():
    x = np.full((20, 2, 6), 0.7)
    b, a = eq.butterworth_lowpass_coeffs()
    np.testing.assert_allclose(eq.butterworth_filter_sequence(x, b, a, init="steady"), 0.7,
                               atol=1e-12)
    y0 = eq.butterworth_filter_sequence(x, b, a, init="zero")
    assert abs(y0[0, 0, 0] - 0.7) > 0.3  # zero init does start from 0


def test_filter_sequence_angles_unwrap():
    t = np.arange(60) * 0.01
    ang = 10.0 * t + 3.0  # spins through +-pi several times
    x = np.stack([t, eq.wrap_angle(ang)], axis=-1)
    b, a = eq.butterworth_lowpass_coeffs()
    y = eq.butterworth_filter_sequence(x, b, a, init="steady", angle_start=1)
    ref = scipy.signal.lfilter(b, a, ang - ang[0]) + ang[0]  # steady start of the true angle
    d = eq.wrap_angle(y[:, 1] - ref)
    np.testing.assert_allclose(d, 0.0, atol=1e-9)
    assert np.all((y[:, 1] >= -np.pi) & (y[:, 1] < np.pi))


# --- noise -----------------------------------------------------------------------------------
def test_noise_vectors_statistics():
    rng = np.random.default_rng(2)
    n, sigma = 200_000, 0.05
    nv = eq.noise_vectors(rng, n, sigma)
    assert nv.shape == (n, 3)
    r = np.linalg.norm(nv, axis=-1)
    # |N(0, sigma)|: mean sigma*sqrt(2/pi) (0.0399), E r^2 = sigma^2, P(r < sigma) = 0.683.
    # A per-axis N(0, sigma) vector would give mean 1.596*sigma and fail all three.
    assert abs(r.mean() / (sigma * math.sqrt(2 / math.pi)) - 1.0) < 0.01
    assert abs(np.mean(r**2) / sigma**2 - 1.0) < 0.02
    assert abs(np.mean(r < sigma) - 0.6827) < 0.01
    u = nv / r[:, None]
    assert np.linalg.norm(u.mean(axis=0)) < 0.01  # no preferred direction
    np.testing.assert_allclose(u.T @ u / n, np.eye(3) / 3.0, atol=0.01)  # isotropic
    assert abs(np.mean(np.abs(u[:, 2]) < 0.5) - 0.5) < 0.01  # |cos| uniform on [0, 1]


def test_noise_vectors_reproducible():
    a = eq.noise_vectors(np.random.default_rng(5), 10, 0.1)
    b = eq.noise_vectors(np.random.default_rng(5), 10, 0.1)
    c = eq.noise_vectors(np.random.default_rng(6), 10, 0.1)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
