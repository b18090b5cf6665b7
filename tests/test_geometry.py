"""warpcatch.geometry (numpy) against scipy's Rotation, and its torch twin against it."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from warpcatch import geometry as G
from warpcatch import geometry_torch as GT

SHAPES = [(), (5,), (4, 3)]
ATOL = 1e-12


def _quats(shape, seed=0):
    """Random unit quaternions (shape + (4,)), about half of them with w < 0."""
    q = np.random.default_rng(seed).normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _rot(q):
    """scipy Rotation of w-first quaternions (any leading shape, flattened)."""
    return Rotation.from_quat(np.asarray(q).reshape(-1, 4)[:, [1, 2, 3, 0]])


def _scipy_quat(r: Rotation, shape):
    """A Rotation's quaternions, w first, reshaped to shape + (4,)."""
    return r.as_quat()[:, [3, 0, 1, 2]].reshape(shape + (4,))


def _same_rotation(a, b, atol=ATOL):
    """Quaternions equal up to sign, elementwise over the leading axes."""
    d = np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1))
    return bool(np.all(d < atol))


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


# --- the convention ---------------------------------------------------------------------------
def test_convention_w_first_and_column_vectors():
    half = np.sqrt(0.5)
    qz90 = np.array([half, 0.0, 0.0, half])  # +90 degrees about z, w first
    R = G.quat_to_mat(qz90)
    np.testing.assert_allclose(R @ [1.0, 0, 0], [0, 1.0, 0], atol=ATOL)  # world = R @ local
    np.testing.assert_allclose(R[:, 0], [0, 1.0, 0], atol=ATOL)  # columns: local axes in world
    np.testing.assert_allclose(G.quat_rotate(qz90, [1.0, 0, 0]), [0, 1.0, 0], atol=ATOL)
    np.testing.assert_allclose(G.quat_to_rotvec(qz90), [0, 0, np.pi / 2], atol=ATOL)
    # Euler: extrinsic x, then y, then z (R = Rz Ry Rx), URDF's rpy
    e = np.array([0.3, -0.7, 1.1])
    np.testing.assert_allclose(G.euler_xyz_to_mat(e), _rz(e[2]) @ _ry(e[1]) @ _rx(e[0]), atol=ATOL)
    np.testing.assert_allclose(G.quat_to_mat(G.euler_xyz_to_quat(e)), _rz(e[2]) @ _ry(e[1]) @ _rx(e[0]), atol=ATOL)
    # a ⊗ b is b then a
    a, b = _quats((), 1), _quats((), 2)
    np.testing.assert_allclose(G.quat_to_mat(G.quat_mul(a, b)), G.quat_to_mat(a) @ G.quat_to_mat(b), atol=ATOL)


def test_no_torch_or_scipy_on_import():
    code = "import sys, warpcatch.geometry; print('torch' in sys.modules, 'scipy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"], out


def test_quat_to_mat_few_quaternions_are_the_batch_form_bit_for_bit():
    """quat_to_mat's form for a few quaternions (a controller tick's) gives the same bits as the
    component-by-component form a batch takes: each few compared with its rows of a batch."""
    rng = np.random.default_rng(3)
    for shape in ((4,), (1, 4), (G._SMALL_QUATS, 4), (3, 5, 4)):
        q = rng.normal(size=shape)
        flat = q.reshape(-1, 4)
        batch = np.concatenate([flat, rng.normal(size=(4 * G._SMALL_QUATS, 4))])  # past the threshold
        np.testing.assert_array_equal(G.quat_to_mat(q).reshape(-1, 3, 3), G.quat_to_mat(batch)[:len(flat)])
    edge = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 0, 0], [0.5, -0.5, 0.5, -0.5]])  # zero: floored norm
    np.testing.assert_array_equal(G.quat_to_mat(edge), G.quat_to_mat(np.concatenate([edge, batch]))[:4])


# --- against scipy, batched -------------------------------------------------------------------
@pytest.mark.parametrize("shape", SHAPES)
def test_quat_to_mat_and_back(shape):
    q = _quats(shape)
    R = G.quat_to_mat(q)
    assert R.shape == shape + (3, 3)
    np.testing.assert_allclose(R.reshape(-1, 3, 3), _rot(q).as_matrix(), atol=ATOL)
    np.testing.assert_allclose(G.quat_to_mat(3.0 * q), R, atol=ATOL)  # normalises its input
    back = G.mat_to_quat(R)
    assert back.shape == shape + (4,)
    assert np.all(back[..., 0] >= 0)
    np.testing.assert_allclose(back, G.quat_canonical(q), atol=ATOL)
    np.testing.assert_allclose(np.linalg.norm(back, axis=-1), 1.0, atol=1e-15)


@pytest.mark.parametrize("shape", SHAPES)
def test_quat_mul_conj_rotate(shape):
    a, b = _quats(shape, 1), _quats(shape, 2)
    ab = G.quat_mul(a, b)
    assert ab.shape == shape + (4,)
    assert _same_rotation(ab, _scipy_quat(_rot(a) * _rot(b), shape))
    np.testing.assert_array_equal(G.quat_conj(a), a * [1.0, -1.0, -1.0, -1.0])
    assert _same_rotation(G.quat_conj(a), _scipy_quat(_rot(a).inv(), shape))
    ident = np.broadcast_to([1.0, 0, 0, 0], shape + (4,))
    np.testing.assert_allclose(G.quat_mul(a, G.quat_conj(a)), ident, atol=ATOL)
    v = np.random.default_rng(3).normal(size=shape + (3,))
    rv = G.quat_rotate(a, v)
    np.testing.assert_allclose(rv.reshape(-1, 3), _rot(a).apply(v.reshape(-1, 3)), atol=ATOL)
    np.testing.assert_allclose(rv, np.einsum("...ij,...j->...i", G.quat_to_mat(a), v), atol=ATOL)
    np.testing.assert_allclose(G.quat_rotate(-a, v), rv, atol=ATOL)  # q and -q rotate alike


def test_quat_mul_broadcasts():
    a, b = _quats((5,), 1), _quats((), 2)
    np.testing.assert_allclose(G.quat_mul(a, b), np.stack([G.quat_mul(x, b) for x in a]), atol=0)
    assert G.quat_mul(a[:, None], _quats((3,), 4)).shape == (5, 3, 4)


@pytest.mark.parametrize("shape", SHAPES)
def test_rotvec(shape):
    q = _quats(shape)
    r = G.quat_to_rotvec(q)
    assert r.shape == shape + (3,)
    np.testing.assert_allclose(r.reshape(-1, 3), _rot(q).as_rotvec(), atol=1e-10)
    assert np.all(np.linalg.norm(r, axis=-1) <= np.pi + 1e-12)
    np.testing.assert_allclose(G.quat_to_rotvec(-q), r, atol=0)  # sign-blind
    rv = np.random.default_rng(5).normal(size=shape + (3,))
    qr = G.rotvec_to_quat(rv)
    assert qr.shape == shape + (4,)
    assert _same_rotation(qr, _scipy_quat(Rotation.from_rotvec(rv.reshape(-1, 3)), shape))
    np.testing.assert_allclose(G.rotvec_to_quat(r), G.quat_canonical(q), atol=1e-12)
    m = G.quat_to_mat(q)
    np.testing.assert_allclose(G.mat_to_rotvec(m), r, atol=1e-10)


@pytest.mark.parametrize("shape", SHAPES)
def test_euler(shape):
    rng = np.random.default_rng(6)
    e = rng.uniform(-np.pi, np.pi, size=shape + (3,))
    e[..., 1] *= 0.45  # pitch inside (-pi/2, pi/2): one answer for the inverse
    q = G.euler_xyz_to_quat(e)
    assert q.shape == shape + (4,)
    np.testing.assert_array_equal(q, _scipy_quat(Rotation.from_euler("xyz", e.reshape(-1, 3)), shape))  # scipy's sign
    np.testing.assert_allclose(G.euler_xyz_to_mat(e).reshape(-1, 3, 3),
                               Rotation.from_euler("xyz", e.reshape(-1, 3)).as_matrix(), atol=ATOL)
    back = G.quat_to_euler_xyz(q)
    assert back.shape == shape + (3,)
    np.testing.assert_allclose(back, e, atol=1e-10)
    np.testing.assert_allclose(back.reshape(-1, 3), _rot(q).as_euler("xyz"), atol=1e-12)
    np.testing.assert_allclose(G.quat_to_euler_xyz(-q), back, atol=1e-12)


@pytest.mark.parametrize("shape", SHAPES)
def test_axis_angle_to_mat(shape):
    rng = np.random.default_rng(7)
    axis = rng.normal(size=shape + (3,))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = rng.uniform(-4.0, 4.0, size=shape)
    R = G.axis_angle_to_mat(axis, angle)
    assert R.shape == shape + (3, 3)
    np.testing.assert_allclose(R.reshape(-1, 3, 3),
                               Rotation.from_rotvec((axis * angle[..., None]).reshape(-1, 3)).as_matrix(), atol=ATOL)


def test_axis_angle_one_axis_many_angles():
    axis, angle = np.array([0.0, 0.6, 0.8]), np.linspace(-3.0, 3.0, 7)
    R = G.axis_angle_to_mat(axis, angle)
    assert R.shape == (7, 3, 3)
    np.testing.assert_allclose(R, Rotation.from_rotvec(angle[:, None] * axis).as_matrix(), atol=ATOL)


@pytest.mark.parametrize("shape", SHAPES)
def test_relative_quat(shape):
    a, b = _quats(shape, 8), _quats(shape, 9)
    r = G.relative_quat(a, b)
    assert r.shape == shape + (4,) and r.dtype == np.float64
    assert np.all(r[..., 0] >= 0)
    np.testing.assert_allclose(r, G.quat_canonical(G.quat_mul(G.quat_conj(a), b)), atol=ATOL)
    assert _same_rotation(r, _scipy_quat(_rot(a).inv() * _rot(b), shape))
    np.testing.assert_allclose(G.quat_to_mat(a) @ G.quat_to_mat(r), G.quat_to_mat(b), atol=ATOL)
    np.testing.assert_allclose(G.relative_quat(-a, b), r, atol=0)  # blind to either sign
    np.testing.assert_allclose(G.relative_quat(a, -b), r, atol=0)
    np.testing.assert_allclose(G.relative_quat(2.0 * a, b), r, atol=ATOL)  # normalised
    r32 = G.relative_quat(a.astype(np.float32), b)
    assert r32.dtype == np.float64
    np.testing.assert_allclose(r32, r, atol=1e-6)


@pytest.mark.parametrize("shape", SHAPES)
def test_quat_angle_deg(shape):
    a, b = _quats(shape, 10), _quats(shape, 11)
    d = G.quat_angle_deg(a, b)
    assert np.shape(d) == shape
    np.testing.assert_allclose(np.ravel(d), np.degrees((_rot(a).inv() * _rot(b)).magnitude()), atol=1e-9)
    np.testing.assert_allclose(G.quat_angle_deg(a, -b), d, atol=0)
    np.testing.assert_allclose(G.quat_angle_deg(a, a), 0.0, atol=1e-5)  # arccos near 1: ~1e-6 degrees


def test_make_quat_continuous():
    rng = np.random.default_rng(12)
    rv = np.cumsum(rng.normal(scale=0.05, size=(3, 40, 3)), axis=1)  # 3 smooth tracks of 40 poses
    q = G.rotvec_to_quat(rv)
    q = G.quat_mul(q, _quats((), 13))
    q = q * np.where(q[:, :1, :1] < 0, -1.0, 1.0)  # a canonical first pose, continuous after
    assert np.all(np.sum(q[:, 1:] * q[:, :-1], axis=-1) > 0)
    flips = np.where(rng.random((3, 40, 1)) < 0.5, -1.0, 1.0)
    np.testing.assert_array_equal(G.make_quat_continuous(q * flips), q)
    np.testing.assert_array_equal(G.make_quat_continuous(np.moveaxis(q * flips, 1, 0), axis=0), np.moveaxis(q, 1, 0))
    assert not np.array_equal(q * flips, q)  # the test did flip some


def test_make_quat_continuous_is_the_one_at_a_time_flip_bit_for_bit():
    """The running-product signs equal flipping each quaternion against its flipped neighbour,
    one at a time (plain numpy, below), bit for bit: random jumps, a zero dot product and a NaN
    (which restart the sign at +1) included."""

    def one_at_a_time(q):
        q = np.array(q, float, copy=True)
        q[:, 0] = np.where(q[:, 0, :1] < 0, -q[:, 0], q[:, 0])
        for k in range(1, q.shape[1]):
            d = np.sum(q[:, k] * q[:, k - 1], axis=-1, keepdims=True)
            q[:, k] = np.where(d < 0, -q[:, k], q[:, k])
        return q

    rng = np.random.default_rng(21)
    q = rng.normal(size=(6, 30, 4))  # unrelated neighbours: every sign pattern
    np.testing.assert_array_equal(G.make_quat_continuous(q), one_at_a_time(q))
    q[1, 7] = [0.0, 0.0, 0.0, 1.0]
    q[1, 6] = [1.0, 0.0, 0.0, 0.0]  # a zero dot product
    q[2, 9, 2] = np.nan
    np.testing.assert_array_equal(G.make_quat_continuous(q), one_at_a_time(q))
    np.testing.assert_array_equal(G.make_quat_continuous(q[:, :1]), one_at_a_time(q[:, :1]))
    assert G.make_quat_continuous(np.zeros((0, 4)), axis=0).shape == (0, 4)


def test_quaternion_functions_refuse_other_widths():
    with pytest.raises(ValueError, match="quat_mul"):
        G.quat_mul(np.ones((2, 5)), np.ones((2, 4)))
    with pytest.raises(ValueError, match="quat_to_mat"):
        G.quat_to_mat(np.ones((2, 3)))


# --- edge cases -------------------------------------------------------------------------------
def test_identity():
    ident = np.array([1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(G.quat_to_mat(ident), np.eye(3))
    np.testing.assert_array_equal(G.mat_to_quat(np.eye(3)), ident)
    np.testing.assert_array_equal(G.quat_to_rotvec(ident), np.zeros(3))
    np.testing.assert_array_equal(G.quat_to_rotvec(-ident), np.zeros(3))
    np.testing.assert_array_equal(G.rotvec_to_quat(np.zeros(3)), ident)
    np.testing.assert_array_equal(G.euler_xyz_to_quat(np.zeros(3)), ident)
    np.testing.assert_array_equal(G.relative_quat(-ident, ident), ident)
    np.testing.assert_array_equal(G.axis_angle_to_mat(np.array([0.0, 0, 1]), np.zeros(2)), np.stack([np.eye(3)] * 2))
    np.testing.assert_array_equal(G.quat_normalize(np.zeros(4)), np.zeros(4))  # floored, no NaN


@pytest.mark.parametrize("axis", [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0.6, 0, -0.8], [0.48, 0.6, 0.64]])
def test_half_turn(axis):
    axis = np.array(axis)
    q = np.concatenate([[0.0], axis])  # 180 degrees: w = 0, q and -q both canonical
    R = G.quat_to_mat(q)
    np.testing.assert_allclose(R, 2 * np.outer(axis, axis) - np.eye(3), atol=ATOL)
    r = G.quat_to_rotvec(q)
    np.testing.assert_allclose(np.linalg.norm(r), np.pi, atol=1e-12)
    np.testing.assert_allclose(np.abs(r @ axis), np.pi, atol=1e-12)
    back = G.mat_to_quat(R)
    assert _same_rotation(back, q) and back[0] >= 0
    np.testing.assert_allclose(G.quat_to_mat(G.rotvec_to_quat(r)), R, atol=ATOL)
    np.testing.assert_allclose(G.quat_angle_deg(q, [1.0, 0, 0, 0]), 180.0, atol=1e-9)
    np.testing.assert_allclose(G.axis_angle_to_mat(axis, np.pi), R, atol=ATOL)


def test_w_negative_inputs():
    q = _quats((50,), 14)
    q[:, 0] = -np.abs(q[:, 0])
    c = G.quat_canonical(q)
    np.testing.assert_array_equal(c, -q)
    np.testing.assert_allclose(G.quat_to_mat(q), G.quat_to_mat(c), atol=ATOL)
    np.testing.assert_allclose(G.mat_to_quat(G.quat_to_mat(q)), c, atol=ATOL)
    np.testing.assert_allclose(G.quat_to_rotvec(q), _rot(q).as_rotvec(), atol=1e-10)


@pytest.mark.parametrize("scale", [0.0, 1e-15, 1e-13, 1e-11, 1e-8, 1e-4])
def test_small_rotation_vectors(scale):
    r = np.random.default_rng(15).normal(size=(6, 3)) * scale
    q = G.rotvec_to_quat(r)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-15)
    np.testing.assert_allclose(q, Rotation.from_rotvec(r).as_quat()[:, [3, 0, 1, 2]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(G.quat_to_rotvec(q), r, rtol=1e-9, atol=1e-30)  # relative accuracy at any size
    np.testing.assert_allclose(G.quat_to_rotvec(-q), r, rtol=1e-9, atol=1e-30)


# --- the torch twin -------------------------------------------------------------------------
@pytest.mark.parametrize("shape", SHAPES)
def test_torch_twin_matches_numpy(shape):
    a, b = _quats(shape, 16), _quats(shape, 17)
    r = np.random.default_rng(18).normal(size=shape + (3,))
    ta, tb, tr = (torch.tensor(x, dtype=torch.float64) for x in (a, b, r))
    np.testing.assert_allclose(GT.quat_mul(ta, tb).numpy(), G.quat_mul(a, b), atol=1e-15)
    np.testing.assert_array_equal(GT.quat_conj(ta).numpy(), G.quat_conj(a))
    np.testing.assert_allclose(GT.rotvec_to_quat(tr).numpy(), G.rotvec_to_quat(r), atol=1e-15)
    np.testing.assert_allclose(GT.quat_to_rotvec(ta).numpy(), G.quat_to_rotvec(a), atol=1e-14)
    m = G.quat_to_mat(a)
    np.testing.assert_allclose(GT.quat_to_mat(ta).numpy(), m, atol=1e-15)
    r6 = GT.quat_to_r6(ta).numpy()
    assert r6.shape == shape + (6,)
    np.testing.assert_allclose(r6[..., :3], m[..., :, 0], atol=1e-15)  # column 0, then column 1
    np.testing.assert_allclose(r6[..., 3:], m[..., :, 1], atol=1e-15)
    np.testing.assert_allclose(GT.quat_to_r6(-ta).numpy(), r6, atol=0)


@pytest.mark.parametrize("scale", [0.0, 1e-9, 1e-7, 1e-5, 1e-2])
def test_torch_twin_small_angles(scale):
    r = np.random.default_rng(19).normal(size=(6, 3)) * scale
    for dtype, tol in ((torch.float64, 1e-12), (torch.float32, 1e-6)):
        q = GT.rotvec_to_quat(torch.tensor(r, dtype=dtype))
        np.testing.assert_allclose(q.double().numpy(), G.rotvec_to_quat(r), atol=tol)
        back = GT.quat_to_rotvec(torch.tensor(G.rotvec_to_quat(r), dtype=dtype)).double().numpy()
        np.testing.assert_allclose(back, r, rtol=1e-5 if dtype == torch.float32 else 1e-9, atol=1e-30)
