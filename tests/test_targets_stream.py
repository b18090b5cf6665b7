"""The target selector with the stream-mode predictor (the shipped ``checkpoints/predictor_stream``):
the carried LSTM state fed one 50 Hz control step (two 100 Hz samples) at a time, resets, gaps,
repeated samples; and the window mode's path."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stand_ins import closest_scorer

from warpcatch.errors import WarpcatchError
from warpcatch.geometry import quat_mul, rotvec_to_quat
from warpcatch.learn.predictor import Predictor
from warpcatch.paths import shipped_checkpoint
from warpcatch.states import finite_difference_states
from warpcatch.system.targets import DT, TargetSelector
from warpcatch.tasks.reach import ballistic_state

HQ = np.array([1.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def stream_model():
    m = Predictor.load(shipped_checkpoint("predictor_stream"))
    assert m.mode == "stream"
    return m


def throws(n, T, seed=0):
    """Poses (n, T, 3), (n, T, 4) of drag-damped spinning throws towards the robot at 100 Hz,
    and the sample times (T,) from the release."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) * DT
    p0 = np.array([2.7, -0.5, 0.9]) + rng.uniform(-0.2, 0.2, (n, 3))
    v0 = np.array([-4.4, 0.3, 2.8]) + rng.uniform(-0.3, 0.3, (n, 3))
    pos, _ = ballistic_state(p0, v0, np.broadcast_to(t, (n, T)))
    spin = rng.uniform(-8.0, 8.0, (n, 1, 3))
    quat = quat_mul(rotvec_to_quat(spin * t[:, None]), rotvec_to_quat(rng.uniform(-1.0, 1.0, (n, 1, 3))))
    return pos, quat, t


def window_of(sel, pos, quat, t, j):
    """The last ``samples_needed`` poses up to sample j of every world, and sample j's time."""
    k = sel.samples_needed
    n = len(pos)
    return pos[:, j - k + 1 : j + 1], quat[:, j - k + 1 : j + 1], np.full(n, t[j])


def feed(sel, pos, quat, t, j, mask=None):
    n = len(pos)
    return sel.update(*window_of(sel, pos, quat, t, j), np.tile([0.5, 0.0, 0.8], (n, 1)), np.tile(HQ, (n, 1)),
                      mask=mask)


def encoded(model, pos, quat):
    """(h, c) of a fresh stream after reading every state the poses (T, .) make, in one call."""
    S = torch.as_tensor(finite_difference_states(pos[None], quat[None]), dtype=torch.float32)
    with torch.no_grad():
        _, (h, c) = model.sequence(S)
    return h[0, 0].numpy(), c[0, 0].numpy()


def assert_state(sel, w, model, pos, quat):
    """World w's carried (h, c) is a fresh stream's after the poses' states. Float32 apart: a
    one-state observe runs the folded weights (up to ~2e-5 off the LSTM's own arithmetic);
    reading one state more or less moves h by far more (checked below)."""
    h, c = encoded(model, pos, quat)
    np.testing.assert_allclose(sel.stream.h[w].numpy(), h, atol=1e-4)
    np.testing.assert_allclose(sel.stream.c[w].numpy(), c, atol=1e-4)


def assert_same_trajectory(traj, valid, ref, ref_valid, pos_atol=1e-5):
    H = ref.shape[0]
    assert valid[:H].tolist() == ref_valid.tolist() and not valid[H:].any() and ref_valid.sum() > 20
    a, b = traj[:H][ref_valid], ref[ref_valid]
    np.testing.assert_allclose(a[:, 0:3], b[:, 0:3], atol=pos_atol)
    np.testing.assert_allclose(a[:, 7:19], b[:, 7:19], atol=1e-3)
    dots = np.abs(np.sum(a[:, 3:7] * b[:, 3:7], axis=-1))  # orientations, sign-blind
    assert dots.min() > 1.0 - 1e-6


def test_fed_a_control_step_at_a_time_the_stream_holds_the_whole_history(stream_model):
    """Two samples per update (world 1 left out of every third update, so it reads four the next
    time): after every update each world's carried state is a fresh stream's after its whole
    flight, each state read once, and the trajectory is Predictor.predict_trajectory's on it."""
    n, T = 2, 48
    pos, quat, t = throws(n, T)
    sel = TargetSelector(stream_model, closest_scorer, n, horizon=60)
    k = sel.samples_needed
    assert k == stream_model.window + 2 and sel.mode == "stream"
    last = np.full(n, -1)
    observed = 0
    for step, j in enumerate(range(k - 1, T, 2)):
        mask = np.array([True, step % 3 != 1])
        have = feed(sel, pos, quat, t, j, mask)
        observed += int(np.where(last < 0, stream_model.window, j - last)[mask].sum())
        last[mask] = j
        assert have.all()  # ready, and predicted, from the first update on (the window mode's readiness)
        for w in range(n):
            assert int(sel.stream.count[w]) == last[w] - 1  # the states of poses 2 .. last, each once
            assert sel.observed_time[w] == t[last[w]]
            assert_state(sel, w, stream_model, pos[w, : last[w] + 1], quat[w, : last[w] + 1])
    assert last.tolist() == [T - 1, T - 1]
    # the tolerance tells the states apart: one state more or less is far outside it
    for stop in (T - 1, T + 1):
        h_off, _ = encoded(stream_model, pos[0, :stop], quat[0, :stop] if stop < T else quat[0, :T])
        if stop > T:  # the next pose: extrapolated along the flight
            nxt, _ = ballistic_state(pos[0, -1:], (pos[0, -1:] - pos[0, -2:-1]) / DT, np.array([[DT]]))
            h_off, _ = encoded(stream_model, np.concatenate([pos[0], nxt[0]]), np.concatenate([quat[0], quat[0, -1:]]))
        assert np.abs(h_off - sel.stream.h[0].numpy()).max() > 1e-3
    assert sel.stats["observed_states"] == observed and sel.stats["stream_restarts"] == 0
    assert sel.stats["predictions"] == sel.stats["updates"]  # predict_every = 1
    ref, ref_valid = stream_model.predict_trajectory(finite_difference_states(pos, quat), 60, sel.stop_x)
    for w in range(n):
        assert_same_trajectory(sel.traj[w], sel.traj_valid[w], ref[w], ref_valid[w])
    # the rollout starts from the newest state: the window mode's newest state of the same poses
    np.testing.assert_allclose(sel.stream.last.numpy(), finite_difference_states(
        *window_of(sel, pos, quat, t, T - 1)[:2])[:, -1].astype(np.float32), atol=1e-6)


def test_reset_worlds_start_afresh_and_the_others_are_untouched(stream_model):
    n, T = 3, 40
    pos, quat, t = throws(n, T, seed=1)
    pos2, quat2, _ = throws(n, T, seed=2)  # the next throws, their clock from the release again
    sel = TargetSelector(stream_model, closest_scorer, n, horizon=60)
    k = sel.samples_needed
    for j in range(k - 1, 24, 2):
        feed(sel, pos, quat, t, j)
    j0 = j
    h, c, count = sel.stream.h.clone(), sel.stream.c.clone(), sel.stream.count.clone()
    traj = sel.traj.copy()
    reset = np.array([True, False, True])
    sel.reset(reset)
    assert not sel.have[reset].any() and sel.have[1]
    assert (sel.stream.count.numpy() == np.where(reset, 0, count.numpy())).all()
    assert np.isnan(sel.observed_time[reset]).all() and sel.observed_time[1] == t[j0]
    torch.testing.assert_close(sel.stream.h[1], h[1], rtol=0, atol=0)
    torch.testing.assert_close(sel.stream.c[1], c[1], rtol=0, atol=0)
    assert (sel.stream.h[reset] == 0).all()
    # the next update: the reset worlds' first window + 2 poses of their new throws, world 1 goes on
    wp, wq, wt = window_of(sel, pos, quat, t, j0 + 2)
    np_, nq, nt = window_of(sel, pos2, quat2, t, k - 1)
    p_in = np.where(reset[:, None, None], np_, wp)
    q_in = np.where(reset[:, None, None], nq, wq)
    t_in = np.where(reset, nt, wt)
    hand, hq = np.tile([0.5, 0.0, 0.8], (n, 1)), np.tile(HQ, (n, 1))
    sel.update(p_in, q_in, t_in, hand, hq)
    assert sel.stats["stream_restarts"] == 0  # a reset is not a restart
    assert sel.stream.count.tolist() == [stream_model.window, j0 + 1, stream_model.window]
    assert_state(sel, 1, stream_model, pos[1, : j0 + 3], quat[1, : j0 + 3])
    for w in (0, 2):  # as a fresh selector's
        fresh = TargetSelector(stream_model, closest_scorer, 1, horizon=60)
        fresh.update(p_in[w : w + 1], q_in[w : w + 1], t_in[w : w + 1], hand[:1], hq[:1])
        torch.testing.assert_close(sel.stream.h[w], fresh.stream.h[0], rtol=0, atol=1e-6)
        assert_state(sel, w, stream_model, pos2[w, :k], quat2[w, :k])
        assert_same_trajectory(sel.traj[w], sel.traj_valid[w], fresh.traj[0], fresh.traj_valid[0])
    assert np.abs(sel.traj[0, :10, 0:3] - traj[0, :10, 0:3]).max() > 0.1  # a new throw, a new trajectory


def test_no_sample_is_read_twice_and_a_long_gap_restarts_the_stream(stream_model):
    n, T = 1, 60
    pos, quat, t = throws(n, T, seed=3)
    sel = TargetSelector(stream_model, closest_scorer, n, horizon=60)
    k = sel.samples_needed
    for j in range(k - 1, 22, 2):
        feed(sel, pos, quat, t, j)
    h, count, observed = sel.stream.h.clone(), int(sel.stream.count[0]), sel.stats["observed_states"]
    traj, valid = sel.traj.copy(), sel.traj_valid.copy()
    feed(sel, pos, quat, t, j)  # the same newest sample again: nothing new to read
    assert int(sel.stream.count[0]) == count == j - 1 and sel.stats["observed_states"] == observed
    torch.testing.assert_close(sel.stream.h, h, rtol=0, atol=0)
    assert sel.stats["predictions"] == sel.stats["updates"]  # predicted again, from the same state
    np.testing.assert_array_equal(sel.traj, traj)
    np.testing.assert_array_equal(sel.traj_valid, valid)
    # one sample newer: exactly one state read
    feed(sel, pos, quat, t, j + 1)
    assert int(sel.stream.count[0]) == j and sel.stats["observed_states"] == observed + 1
    assert_state(sel, 0, stream_model, pos[0, : j + 2], quat[0, : j + 2])
    # 20 samples later (more new samples than the given poses make states for): the stream
    # restarts from the window + 2 poses given, as after a reset
    j2 = j + 21
    feed(sel, pos, quat, t, j2)
    assert sel.stats["stream_restarts"] == 1 and int(sel.stream.count[0]) == stream_model.window
    assert_state(sel, 0, stream_model, pos[0, j2 - k + 1 : j2 + 1], quat[0, j2 - k + 1 : j2 + 1])
    # a newest sample older than the last read one (a new throw without a reset): a restart too
    feed(sel, pos, quat, t, k + 1)
    assert sel.stats["stream_restarts"] == 2 and sel.observed_time[0] == t[k + 1]
    assert_state(sel, 0, stream_model, pos[0, 2 : k + 2], quat[0, 2 : k + 2])


def test_stream_selector_rejects_bad_times(stream_model):
    pos, quat, t = throws(2, 20)
    sel = TargetSelector(stream_model, closest_scorer, 2)
    p, q, _ = window_of(sel, pos, quat, t, 15)
    hand, hq = np.zeros((2, 3)), np.tile(HQ, (2, 1))
    with pytest.raises(WarpcatchError, match="expected times"):
        sel.update(p, q, np.zeros((2, 12)), hand, hq)
    with pytest.raises(WarpcatchError, match="not finite"):
        sel.update(p, q, np.array([0.15, np.nan]), hand, hq)
    assert (sel.stream.count == 0).all() and sel.stats["updates"] == 0


def test_window_mode_predicts_from_the_window_states():
    """The window model's path: each prediction is predict_trajectory on the window's states."""
    model = Predictor.load(shipped_checkpoint("predictor"))
    assert model.mode == "window"
    pos, quat, t = throws(2, 30, seed=4)
    sel = TargetSelector(model, closest_scorer, 2, horizon=40, predict_every=3)
    assert sel.stream is None and sel.samples_needed == model.window + 2
    for j in range(sel.samples_needed - 1, 30, 2):
        feed(sel, pos, quat, t, j)
        if sel.since[0] == 0:
            p, q, _ = window_of(sel, pos, quat, t, j)
            ref, ok = model.predict_trajectory(finite_difference_states(p, q), max_horizon=40, stop_x=sel.stop_x)
            np.testing.assert_array_equal(sel.traj[:, : ref.shape[1]], ref)
            np.testing.assert_array_equal(sel.traj_valid[:, : ref.shape[1]], ok)
    assert sel.stats["updates"] == 20 and sel.stats["predictions"] == 8  # every third update, both worlds
