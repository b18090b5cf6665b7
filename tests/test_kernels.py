"""The Warp kernels of warpcatch.sim.kernels against their numpy twins (warpcatch.equations),
on Warp's CPU device."""

import math

import numpy as np
import pytest
import scipy.signal
import warp as wp

from warpcatch import equations as eq
from warpcatch.sim import kernels as K

NW, NK = 9, 5
SENTINEL = 123.0
RTOL = ATOL = 1e-5
G = (0.0, 0.0, -9.81)


@pytest.fixture(autouse=True)
def cpu():
    with wp.ScopedDevice("cpu"):
        yield


def _v3(x):
    return wp.array(np.asarray(x, np.float32), dtype=wp.vec3)


def _f(x):
    return wp.array(np.asarray(x, np.float32), dtype=float)


def _i(x):
    return wp.array(np.asarray(x, np.int32), dtype=wp.int32)


def _full(shape, value=SENTINEL):
    return wp.array(np.full(shape, value, np.float32), dtype=float)


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _mask():
    m = np.ones(NW, np.int32)
    m[[1, 4, 8]] = 0
    return m


def _check_masked(got, want, mask):
    on = mask != 0
    np.testing.assert_allclose(got[on], want[on], rtol=RTOL, atol=ATOL)
    assert np.all(got[~on] == SENTINEL), "inactive worlds were written"


@pytest.fixture
def inputs():
    rng = np.random.default_rng(42)
    d = {
        "kp": rng.normal(size=(NW, NK, 3)),
        "po": rng.normal(size=(NW, 3)),
        "un": _unit(rng.normal(size=(NW, 3))),
        "va": _unit(rng.normal(size=(NW, 3))),
        "ux": _unit(rng.normal(size=(NW, 3))),
        "vx": _unit(rng.normal(size=(NW, 3))),
        "has_axis": rng.integers(0, 2, NW),
        "contact": (rng.random((NW, NK)) < 0.3).astype(np.int32),
        "ph": rng.normal(size=(NW, 3)),
        "vh": rng.normal(size=(NW, 3)),
        "vo": rng.normal(size=(NW, 3)) * 3.0,
        "jd": rng.normal(size=(NW, 7)) * 0.3,
        "jn": rng.normal(size=(NW, 7)) * 0.3,
    }
    d["has_axis"][:2] = [0, 1]
    d["contact"][0] = 0  # make sure both branches of eq. 4 are covered
    d["contact"][2] = 1
    return d


def test_reach_reward_kernel(inputs):
    d = inputs
    w = (0.7, 1.3, 2.0)
    total, terms = eq.reach_reward(d["kp"], d["po"], d["un"], d["va"], d["ux"], d["vx"],
                                   d["has_axis"], weights=w)
    args = [wp.array(d["kp"].astype(np.float32), dtype=wp.vec3), _v3(d["po"]), _v3(d["un"]),
            _v3(d["va"]), _v3(d["ux"]), _v3(d["vx"]), _i(d["has_axis"])]
    reward, t = _full(NW), _full((NW, 3))
    K.launch_reach_reward(*args, reward, terms=t, weights=w)
    np.testing.assert_allclose(reward.numpy(), total, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(t.numpy(), terms, rtol=RTOL, atol=ATOL)
    m = _mask()
    reward, t = _full(NW), _full((NW, 3))
    K.launch_reach_reward(*args, reward, terms=t, weights=w, active=_i(m))
    _check_masked(reward.numpy(), total, m)
    _check_masked(t.numpy(), terms, m)
    reward = _full(NW)
    K.launch_reach_reward(*args, reward)  # default weights: the paper's plain sum
    np.testing.assert_allclose(reward.numpy(), terms.sum(-1), rtol=RTOL, atol=ATOL)


def test_grasp_reward_kernel(inputs):
    d = inputs
    w = (1.5, 0.5, 3.0)
    total, terms = eq.grasp_reward(d["kp"], d["po"], d["contact"], d["ph"], d["vh"], d["vo"],
                                   weights=w)
    args = [wp.array(d["kp"].astype(np.float32), dtype=wp.vec3), _v3(d["po"]),
            wp.array(d["contact"], dtype=wp.int32), _v3(d["ph"]), _v3(d["vh"]), _v3(d["vo"])]
    reward, t = _full(NW), _full((NW, 3))
    K.launch_grasp_reward(*args, reward, terms=t, weights=w)
    np.testing.assert_allclose(reward.numpy(), total, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(t.numpy(), terms, rtol=RTOL, atol=ATOL)
    m = _mask()
    reward, t = _full(NW), _full((NW, 3))
    K.launch_grasp_reward(*args, reward, terms=t, weights=w, active=_i(m))
    _check_masked(reward.numpy(), total, m)
    _check_masked(t.numpy(), terms, m)
    # the soft catch term column is eq. 4
    nc = d["contact"].sum(-1)
    np.testing.assert_allclose(t.numpy()[m != 0, 2],
                               eq.soft_catch_term(nc, d["ph"], d["po"], d["vh"], d["vo"])[m != 0],
                               rtol=RTOL, atol=ATOL)


def test_catch_pose_score_kernel(inputs):
    d = inputs
    vo = d["vo"].copy()
    vo[3] = 0.0  # zero velocity: orientation factor 1
    s, f = eq.catch_pose_score(d["jd"], d["jn"], d["ph"], d["po"], d["un"], vo,
                               return_factors=True)
    args = [_f(d["jd"]), _f(d["jn"]), _v3(d["ph"]), _v3(d["po"]), _v3(d["un"]), _v3(vo)]
    score, fac = _full(NW), _full((NW, 3))
    K.launch_catch_pose_score(*args, score, factors=fac)
    np.testing.assert_allclose(score.numpy(), s, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(fac.numpy(), f, rtol=RTOL, atol=ATOL)
    m = _mask()
    score = _full(NW)
    K.launch_catch_pose_score(*args, score, active=_i(m))
    _check_masked(score.numpy(), s, m)


def test_approach_vector_kernel():
    rng = np.random.default_rng(3)
    n = 64
    v = rng.normal(size=(n, 3)) * 3.0
    a = _unit(rng.normal(size=(n, 3)))
    has = rng.integers(0, 2, n)
    # degenerate rows (see test_equations)
    v[:6] = [[0, 0, 0], [-1, 0, 0], [0, 0, -2], [0, 0, -2], [-4.5, 0, 3], [-3, 0, 4]]
    a[:6] = [[1, 0, 0], [1, 0, 0], [0, 0, 1], _unit(np.array([1.0, 0, 1])), [0, 1, 0],
             _unit(np.array([-3.0, 0, 4]))]
    has[:6] = 1
    want = eq.approach_vector(v, a, has, G)
    out = wp.array(np.full((n, 3), SENTINEL, np.float32), dtype=wp.vec3)
    K.launch_approach_vector(_v3(v), _v3(a), _i(has), out, gravity=G)
    np.testing.assert_allclose(out.numpy(), want, rtol=RTOL, atol=ATOL)
    m = np.ones(n, np.int32)
    m[::3] = 0
    out = wp.array(np.full((n, 3), SENTINEL, np.float32), dtype=wp.vec3)
    K.launch_approach_vector(_v3(v), _v3(a), _i(has), out, gravity=G, active=_i(m))
    got = out.numpy()
    np.testing.assert_allclose(got[m != 0], want[m != 0], rtol=RTOL, atol=ATOL)
    assert np.all(got[m == 0] == SENTINEL)


def test_active_mask_must_be_int32(inputs):
    d = inputs
    with pytest.raises(TypeError):
        K.launch_approach_vector(_v3(d["vo"]), _v3(d["vx"]), _i(d["has_axis"]), _v3(d["va"]),
                                 active=wp.zeros(NW, dtype=wp.float32))


# --- noise + Butterworth filter --------------------------------------------------------------
def _run(filt, xs, active=None, noisy=False):
    """Step the filter over xs (T, nworld, C); returns outputs (and noisy inputs)."""
    out = _full(xs.shape[1:])
    nz = _full(xs.shape[1:]) if noisy else None
    ys, ns = [], []
    for x in xs:
        filt.step(_f(x), out, active=active, noisy=nz)
        ys.append(out.numpy().copy())
        if noisy:
            ns.append(nz.numpy().copy())
    return (np.array(ys), np.array(ns)) if noisy else np.array(ys)


def test_filter_zero_init_matches_scipy():
    rng = np.random.default_rng(7)
    T, n, C = 60, 4, 6
    xs = rng.normal(size=(T, n, C)).astype(np.float32)
    f = K.NoisyLowpassFilter(n, channels=C, sigma=(0.0, 0.0), angle_start=None)
    f.reset(mode="zero")
    ys = _run(f, xs)
    b, a = scipy.signal.butter(2, 20, fs=100)
    ref = scipy.signal.lfilter(b, a, xs.astype(np.float64), axis=0)
    np.testing.assert_allclose(ys, ref, rtol=1e-5, atol=1e-5)


def test_filter_steady_init_and_angles_match_numpy_twin():
    rng = np.random.default_rng(8)
    T, n, C = 50, 3, 6
    t = np.arange(T)[:, None] * 0.01
    xs = rng.normal(size=(T, n, C)) * 0.05 + np.linspace(0.5, 1.5, C)
    spin = 3.0 + 10.0 * t + rng.normal(size=(T, n)) * 0.05  # crosses +pi
    xs[:, :, 4] = eq.wrap_angle(spin)
    xs = xs.astype(np.float32)
    f = K.NoisyLowpassFilter(n, channels=C, sigma=(0.0, 0.0), angle_start=3)
    ys = _run(f, xs)  # a fresh filter starts in steady state at its first sample
    b, a = eq.butterworth_lowpass_coeffs(20, 100, 2)
    ref = eq.butterworth_filter_sequence(xs.astype(np.float64), b, a, init="steady",
                                         angle_start=3)
    d = ys - ref
    d[..., 3:] = eq.wrap_angle(d[..., 3:])
    np.testing.assert_allclose(d, 0.0, atol=1e-5)
    np.testing.assert_allclose(ys[0], xs[0], atol=1e-6)  # no transient from zero
    assert np.all(np.abs(ys[..., 3:]) <= np.pi + 1e-6)
    assert np.all(np.abs(f.state.numpy()[:, :, 3:]) < 2 * np.pi)  # state kept bounded


def test_filter_active_mask_and_reset():
    rng = np.random.default_rng(9)
    n, C = 5, 6
    f = K.NoisyLowpassFilter(n, channels=C, sigma=(0.05, 0.1), seed=3)
    out = _full((n, C))
    for _ in range(5):
        f.step(_f(rng.normal(size=(n, C))), out)
    # .numpy() of a CPU array is a view: copy before stepping again
    state0, count0, out0 = (a.numpy().copy() for a in (f.state, f.counter, out))
    m = np.array([1, 0, 1, 0, 0], np.int32)
    x = rng.normal(size=(n, C)).astype(np.float32)
    f.step(_f(x), out, active=_i(m))
    state1, count1, out1 = (a.numpy().copy() for a in (f.state, f.counter, out))
    off = m == 0
    np.testing.assert_array_equal(state1[off], state0[off])
    np.testing.assert_array_equal(out1[off], out0[off])
    np.testing.assert_array_equal(count1, count0 + m)
    assert not np.allclose(state1[~off], state0[~off])
    # masked steady reset: the reset worlds' next output is their (noisy) sample itself
    r = np.array([0, 1, 1, 0, 0], np.int32)
    f.reset(mask=_i(r))
    nz = _full((n, C))
    f.step(_f(x), out, noisy=nz)
    got, noisy = out.numpy(), nz.numpy()
    np.testing.assert_allclose(got[r != 0], noisy[r != 0], atol=1e-6)
    assert not np.allclose(got[r == 0], noisy[r == 0], atol=1e-4)
    np.testing.assert_allclose(f.state.numpy()[1, :2], np.stack([noisy[1]] * 2), atol=1e-6)
    # masked zero reset
    f.reset(mask=_i(r), mode="zero")
    st = f.state.numpy()
    assert np.all(st[r != 0] == 0.0) and not np.all(st[r == 0] == 0.0)
    with pytest.raises(ValueError):
        f.reset(mode="bogus")
    with pytest.raises(ValueError):
        f.step(_f(np.zeros((n, 3))), out)


def test_noise_statistics():
    n, T = 2000, 6
    s_pos, s_rot = 0.05, math.radians(15.0)
    f = K.NoisyLowpassFilter(n, channels=6, sigma=(s_pos, s_rot), seed=11, angle_start=None)
    _, noisy = _run(f, np.zeros((T, n, 6), np.float32), noisy=True)
    for sl, sigma in ((slice(0, 3), s_pos), (slice(3, 6), s_rot)):
        v = noisy[..., sl].reshape(-1, 3).astype(np.float64)
        r = np.linalg.norm(v, axis=-1)
        m = len(r)  # 12000 samples
        assert abs(r.mean() / (sigma * math.sqrt(2 / math.pi)) - 1.0) < 0.03
        assert abs(np.mean(r**2) / sigma**2 - 1.0) < 0.05
        assert abs(np.mean(r < sigma) - 0.6827) < 0.025
        u = v / r[:, None]
        assert np.linalg.norm(u.mean(axis=0)) < 0.04
        np.testing.assert_allclose(u.T @ u / m, np.eye(3) / 3.0, atol=0.025)
    # position and rotation noise are independent draws
    c = np.corrcoef(noisy[..., 0].ravel(), noisy[..., 3].ravel())[0, 1]
    assert abs(c) < 0.05


def test_noise_reproducible_and_per_world():
    n, T, C = 6, 4, 6
    xs = np.zeros((T, n, C), np.float32)

    def noise(seed, active=None):
        f = K.NoisyLowpassFilter(n, channels=C, sigma=(0.05, 0.1), seed=seed)
        return _run(f, xs, active=active, noisy=True)[1]

    a, b, c = noise(1), noise(1), noise(2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert not np.allclose(a[0, 0], a[1, 0])  # new noise each step
    assert not np.allclose(a[0, 0], a[0, 1])  # and each world
    # a world's noise depends only on its own seed and step count, not on the others
    m = np.array([1, 0, 1, 1, 0, 1], np.int32)
    masked = noise(1, active=_i(m))
    np.testing.assert_array_equal(masked[:, m != 0], a[:, m != 0])


def test_contact_flags_kernel_counts_keypoints_as_the_numpy_definition():
    """n_c: the kernel against equations.keypoint_contacts on synthetic contacts: a penetrating
    contact on the key-point's own link within the radius counts; too far, not penetrating or on
    another link does not."""
    import warp as wp

    from warpcatch import equations as eq
    from warpcatch.sim import state_kernels as K

    rng = np.random.default_rng(4)
    n, k, obj, radius = 4, 5, 9, 0.022
    kp_body = np.array([1, 1, 2, 3, 4], np.int32)  # key-points 0 and 1 share link 1, like the palm's
    kp_pos = np.zeros((n, k, 3))
    kp_pos[:, :, 0] = np.arange(k) * 0.1  # 10 cm apart: a contact is near one key-point at most
    geom_body = np.array([0, 1, 2, 3, 4, obj], np.int32)  # geom g on body g; geom 5 is the object's
    kinds = rng.integers(0, 4, size=(n, k))  # 0 counts; 1 too far; 2 not penetrating; 3 wrong link
    kinds[0] = [0, 1, 2, 3, 0]
    rows = []  # (world, robot geom, position, dist)
    for w in range(n):
        for i in range(k):
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            kind = kinds[w, i]
            off = 0.035 if kind == 1 else 0.015
            link = int(kp_body[i]) if kind != 3 else int(kp_body[(i + 2) % k])
            rows.append((w, link, kp_pos[w, i] + off * d, 0.002 if kind == 2 else -0.001))
    c = len(rows)
    world = np.array([r[0] for r in rows], np.int32)
    link = np.array([r[1] for r in rows], np.int32)
    gpair = np.array([[5, g] if j % 2 else [g, 5] for j, g in enumerate(link)], np.int32)  # object either side
    pos = np.array([r[2] for r in rows], np.float32)
    dist = np.array([r[3] for r in rows], np.float32)
    kpc, kplc = wp.zeros((n, k), dtype=wp.int32), wp.zeros((n, k), dtype=wp.int32)
    fc, rc = wp.zeros(n, dtype=wp.int32), wp.zeros(n, dtype=wp.int32)
    K.launch_contact_flags(
        naconmax=c, nacon_in=wp.array([c], dtype=wp.int32), contact_geom_in=wp.array(gpair, dtype=wp.vec2i),
        contact_worldid_in=wp.array(world, dtype=wp.int32), contact_pos_in=wp.array(pos, dtype=wp.vec3),
        contact_dist_in=wp.array(dist, dtype=wp.float32), geom_bodyid_in=wp.array(geom_body, dtype=wp.int32),
        obj_body=obj, floor_geom=0, kp_sites_in=wp.array(np.arange(k, dtype=np.int32), dtype=wp.int32),
        kp_bodies_in=wp.array(kp_body, dtype=wp.int32), kp_radius=radius,
        site_xpos_in=wp.array(kp_pos.astype(np.float32), dtype=wp.vec3),
        kp_contact_out=kpc, kp_link_contact_out=kplc, floor_contact_out=fc, robot_contact_out=rc,
    )
    # a key-point's link touches the object wherever a penetrating contact lies on that link
    link_want = np.zeros((n, k), bool)
    for w_, l_, d_ in zip(world, link, dist):
        if d_ <= 0:
            link_want[w_] |= kp_body == l_
    np.testing.assert_array_equal(kplc.numpy().astype(bool), link_want)
    assert (link_want >= (kinds == 0)).all()
    want = eq.keypoint_contacts(world, geom_body[link], pos, dist, kp_pos, kp_body, radius)
    np.testing.assert_array_equal(want, kinds == 0)  # the definition does what it says
    np.testing.assert_array_equal(kpc.numpy().astype(bool), want)  # and the kernel is the definition
    assert rc.numpy().all() and not fc.numpy().any()
