"""Flight datasets: finite-difference states, the file format, and a tiny real recording."""

from __future__ import annotations

import json

import numpy as np
import pytest

from warpcatch import geometry as GM
from warpcatch.errors import WarpcatchError
from warpcatch.learn import flights as F

DT = F.DT


def _synthetic(T=30, seed=0):
    """Analytic flight: parabola with damping-free gravity, spin about a fixed axis with
    constant angular acceleration (angle quadratic in t)."""
    t = np.arange(T) * DT
    p0, v0, a = np.array([2.7, -0.5, 0.8]), np.array([-4.5, 0.1, 3.0]), np.array([0.3, 0.0, -9.81])
    pos = p0 + v0 * t[:, None] + 0.5 * a * t[:, None] ** 2
    axis = np.array([0.3, 0.9, -0.2])
    axis /= np.linalg.norm(axis)
    w0, al = 6.0, 4.0
    ang = w0 * t + 0.5 * al * t**2
    q0 = GM.rotvec_to_quat(np.array([0.4, -1.0, 0.3]))
    quat = GM.quat_mul(GM.rotvec_to_quat(ang[:, None] * axis), q0)
    return t, pos, quat, v0, a, axis, w0, al


def test_finite_differences_exact_on_parabola_and_uniform_spin_up():
    t, pos, quat, v0, a, axis, w0, al = _synthetic()
    # random sign flips must not matter
    flips = np.where(np.random.default_rng(0).random(len(quat)) < 0.5, -1.0, 1.0)[:, None]
    S = F.finite_difference_states(pos, quat * flips, DT)
    assert S.shape == (len(t) - 2, 19)
    tt = t[2:, None]
    np.testing.assert_allclose(S[:, 0:3], pos[2:], atol=1e-12)
    np.testing.assert_allclose(S[:, 7:10], v0 + a * tt, atol=1e-9)
    np.testing.assert_allclose(S[:, 13:16], np.broadcast_to(a, (len(tt), 3)), atol=1e-7)
    np.testing.assert_allclose(S[:, 10:13], (w0 + al * tt) * axis, atol=1e-8)
    np.testing.assert_allclose(S[:, 16:19], np.broadcast_to(al * axis, (len(tt), 3)), atol=1e-6)
    # quaternion continuous along the flight, same orientation as the input
    q = S[:, 3:7]
    assert (np.sum(q[1:] * q[:-1], axis=1) > 0).all()
    assert GM.quat_angle_deg(q, quat[2:]).max() < 1e-5


def test_finite_differences_second_order_on_smooth_curve():
    t = np.arange(40) * DT
    pos = np.stack([np.sin(3 * t), np.cos(2 * t), t**3], axis=1)
    quat = np.tile([1.0, 0, 0, 0], (len(t), 1))
    S = F.finite_difference_states(pos, quat, DT)
    tt = t[2:]
    v = np.stack([3 * np.cos(3 * tt), -2 * np.sin(2 * tt), 3 * tt**2], axis=1)
    assert np.abs(S[:, 7:10] - v).max() < 1e-3  # O(dt^2)


def test_finite_differences_of_a_continuous_tail_equal_the_whole_windows():
    """The stream's target selector differences only the poses its predictor has not read:
    the tail of the window, its quaternions made continuous over the whole window first. Its
    states are the whole window's, bit for bit, with random signs and rotations in the input."""
    rng = np.random.default_rng(0)
    for _ in range(50):
        pos = rng.normal(size=(5, 12, 3))
        q = rng.normal(size=(5, 12, 4))
        q /= np.linalg.norm(q, axis=-1, keepdims=True)
        full = F.finite_difference_states(pos, q)
        qc = GM.make_quat_continuous(q, axis=-2)
        for t in (1, 2, 3, 10):
            tail = F.finite_difference_states(pos[:, 10 - t:], qc[:, 10 - t:], continuous=True)
            assert np.array_equal(tail, full[:, 10 - t:])
    # without the flag the tail's first quaternion is made canonical again: where its w < 0 the
    # tail's quaternions change sign (the same rotations, other numbers)
    flip = qc[:, 9, 0] < 0
    assert flip.any() and (~flip).any()
    tail = F.finite_difference_states(pos[:, 9:], qc[:, 9:])
    np.testing.assert_array_equal(tail[flip][..., 3:7], -full[flip][:, 9:, 3:7])
    np.testing.assert_array_equal(tail[~flip], full[~flip][:, 9:])


def _tiny_arrays(nflights=5, seed=0):
    rng = np.random.default_rng(seed)
    rows, idx, off = [], [], 0
    for f in range(nflights):
        T = 20 + f
        t, pos, quat, *_ = _synthetic(T + 2, seed)
        S = F.finite_difference_states(pos + rng.normal(0, 1e-3, 3), quat, DT)
        r = np.concatenate([t[2:, None], S, S[:, 7:10], S[:, 10:13]], axis=1)
        rows.append(r)
        idx.append([off, len(r), f % 2, int(f == 0)])
        off += len(r)
    return np.concatenate(rows).astype(np.float32), np.asarray(idx, np.int64)


def test_format_round_trip_and_windows(tmp_path):
    rec, idx = _tiny_arrays()
    out = F.write_dataset(tmp_path / "ds", rec, idx, ["a", "b"], meta={"seed": 3})
    ds = F.FlightDataset(out)
    assert len(ds) == 5 and ds.header["format_version"] == F.FORMAT_VERSION and ds.header["seed"] == 3
    np.testing.assert_array_equal(ds[2], rec[idx[2, 0] : idx[2, 0] + idx[2, 1], 1:20])
    assert ds.object_name(1) == "b" and isinstance(ds.records, np.memmap)
    assert len(F.FlightDataset(out, "test")) == 1 and len(F.FlightDataset(out, "train")) == 4
    starts = ds.window_starts(10, 3)
    assert len(starts) == sum(int(L) - 12 for L in idx[:, 1])
    n = 0
    for h, fut in ds.windows(10, 3, batch_size=16):
        assert h.shape[1:] == (10, 19) and fut.shape[1:] == (3, 19)
        n += len(h)
    assert n == len(starts)
    # a window and its future are consecutive rows of one flight
    h, fut = next(ds.windows(10, 3, batch_size=1))
    np.testing.assert_array_equal(np.concatenate([h[0], fut[0]]), ds[0][:13])
    # rewriting replaces atomically, no temp folders left
    F.write_dataset(tmp_path / "ds", rec[: idx[0, 1]], idx[:1], ["a", "b"])
    assert len(F.FlightDataset(out)) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]


def test_format_rejects_bad_version_and_corrupt_files(tmp_path):
    rec, idx = _tiny_arrays()
    out = F.write_dataset(tmp_path / "ds", rec, idx, ["a", "b"])
    hp = out / "header.json"
    h = json.loads(hp.read_text())
    hp.write_text(json.dumps(h | {"format_version": 99}))
    with pytest.raises(WarpcatchError, match="format_version 99"):
        F.FlightDataset(out)
    hp.write_text("{not json")
    with pytest.raises(WarpcatchError, match="corrupt header"):
        F.FlightDataset(out)
    hp.write_text(json.dumps(h))
    (out / "records.npy").write_bytes((out / "records.npy").read_bytes()[:200])
    with pytest.raises(WarpcatchError, match="records|corrupt|match"):
        F.FlightDataset(out)
    with pytest.raises(WarpcatchError, match="no such flights dataset"):
        F.FlightDataset(tmp_path / "missing")
    bad = idx.copy()
    bad[1, 0] += 1
    with pytest.raises(WarpcatchError, match="tile"):
        F.write_dataset(tmp_path / "ds2", rec, bad, ["a", "b"])
    assert not (tmp_path / "ds2").exists()


def _record(model_factory, names, n=3, nworld=2):
    cfg = F.FlightsConfig(n=n, nworld=nworld, seed=4, max_time=0.15)
    return cfg, F.record_flights(cfg, model_factory=model_factory, names=names, show_progress=False)


def _check_recording(cfg, data):
    rec, idx = data["records"], data["index"]
    assert len(idx) == cfg.n and rec.shape[1] == F.NCOL
    assert (idx[:, 1] == round(cfg.max_time * 100) + 1 - 2).all()  # 1.5 s cut, minus the 2 FD poses
    S = rec[:, 1:20].astype(float)
    # finite-difference velocity against the simulator's (semi-implicit Euler: offset g dt/2)
    assert np.abs(S[:, 7:10] - rec[:, 20:23]).max() < 0.02
    # acceleration: gravity plus a little drag
    assert np.abs(S[:, 15] + 9.81).max() < 0.3
    # reproducible: same seed, same throws
    rng = np.random.default_rng(cfg.seed)
    th = cfg.throw.sample(rng, cfg.n)
    first = rec[idx[:, 0]]
    exp = th["pos"] + th["linvel"] * 0.02 + 0.5 * np.array([0, 0, -9.81]) * 0.02**2
    np.testing.assert_allclose(first[:, 1:4], exp, atol=5e-3)


def test_tiny_recording_dev_model():
    cfg, data = _record(F.dev_flight_model, ["dev_ball"])
    _check_recording(cfg, data)


def test_tiny_recording_real_scene():
    names = F.object_names("train")[:1]  # the shipped catalog: a fault in it fails here, it is no skip
    assert names == ["cylinder0"]
    cfg, data = _record(F.scene_flight_model, names)
    _check_recording(cfg, data)


def test_flights_end_before_the_object_can_touch_the_floor():
    """A long object thrown low: every record is free flight (clear of the floor)."""
    mjm, qadr = F.scene_flight_model("cylinder2")[:2]
    n = 4
    throws = {
        "pos": np.tile([2.75, -0.5, 0.6], (n, 1)),
        "quat": np.tile([0.7071068, 0.7071068, 0.0, 0.0], (n, 1)),  # lying: axis horizontal
        "linvel": np.tile([-1.0, 0.0, 0.0], (n, 1)),  # falls to the floor well before the robot
        "angvel": np.zeros((n, 3)),
    }
    cfg = F.FlightsConfig(nworld=n)
    flights = F.simulate_flights(mjm, qadr, throws, cfg)
    rbound = max(mjm.geom_rbound[g] for g in range(mjm.ngeom) if mjm.geom_type[g] != 0)
    for f in flights:
        assert len(f) > 10
        z = f[:, 3]  # column 0 is time, then position
        assert (z - rbound > 0.0).all()
        # and the flight really ended at the floor, not at the robot
        assert z[-1] - rbound < 0.1
