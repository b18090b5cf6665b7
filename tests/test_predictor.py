"""Object state predictor: baselines, LSTM shapes/rollout/training, checkpoints, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from warpcatch import cli
from warpcatch import geometry as GM
from warpcatch.errors import WarpcatchError
from warpcatch.learn import baselines as B
from warpcatch.learn import flights as F
from warpcatch.learn import predictor as P
from warpcatch.nets import checkpoint as CK

torch.set_num_threads(1)
DT = F.DT
G = np.array([0.0, 0.0, -9.81])


def _damped_flight(lam, T=40, spin=(0.0, 6.0, 1.0)):
    """Analytic damped flight (closed form written out here, not via baselines) -> states."""
    t = np.arange(T) * DT
    p0, v0 = np.array([2.7, -0.45, 0.8]), np.array([-4.4, 0.0, 3.1])
    if lam == 0:
        pos = p0 + v0 * t[:, None] + 0.5 * G * t[:, None] ** 2
    else:
        vinf = G / lam
        pos = p0 + vinf * t[:, None] + (v0 - vinf) * (1 - np.exp(-lam * t[:, None])) / lam
    quat = GM.quat_mul(GM.rotvec_to_quat(np.asarray(spin) * t[:, None]), GM.rotvec_to_quat(np.array([0.3, 0.2, -0.1])))
    return F.finite_difference_states(pos, quat, DT), pos, t


def test_projectile_exact_on_drag_free_parabola():
    S, pos, _ = _damped_flight(0.0)
    n, H = 8, 20
    pred = B.projectile_rollout(S[None, :n], H)
    truth = S[n : n + H]
    np.testing.assert_allclose(pred[0, :, 0:3], truth[:, 0:3], atol=1e-9)
    np.testing.assert_allclose(pred[0, :, 7:10], truth[:, 7:10], atol=1e-8)
    assert GM.quat_angle_deg(pred[0, :, 3:7], truth[:, 3:7]).max() < 1e-4  # constant spin: exact


def test_damped_fit_recovers_lambda_and_matches_analytic_solution():
    lam = 0.8
    S, pos, t = _damped_flight(lam)
    n, H = 10, 25
    est = B.fit_damping(S[None, :n])
    assert est[0] == pytest.approx(lam, rel=2e-3)
    # from the finite-difference state: off only by the O(dt^2) velocity stencil error
    pred = B.damped_rollout(S[None, :n], H)
    assert np.abs(pred[0, :, 0:3] - S[n : n + H, 0:3]).max() < 1e-4
    # from the exact last velocity: the analytic trajectory itself
    vinf = G / lam
    v_exact = vinf + (np.array([-4.4, 0.0, 3.1]) - vinf) * np.exp(-lam * t[n + 1])  # state n-1 is pose n+1
    h = S[None, :n].copy()
    h[0, -1, 7:10] = v_exact
    pred = B.damped_rollout(h, H, lam=lam)
    np.testing.assert_allclose(pred[0, :, 0:3], S[n : n + H, 0:3], atol=1e-10)
    # closed form with the true lambda against the ODE integrated finely (independent check)
    p, v = S[n - 1, 0:3].copy(), S[n - 1, 7:10].copy()
    ref = []
    h = DT / 200
    for _ in range(H):
        for _ in range(200):  # RK2 of dv = g - lam v
            vm = v + 0.5 * h * (G - lam * v)
            p, v = p + h * vm, v + h * (G - lam * vm)
        ref.append(p.copy())
    pp, vv, aa = B.damped_solution(S[None, n - 1, 0:3], S[None, n - 1, 7:10], np.array([lam]), DT * np.arange(1, H + 1))
    np.testing.assert_allclose(pp[0], np.asarray(ref), atol=1e-8)
    # lambda -> 0 is the projectile
    p0, _, _ = B.damped_solution(S[None, 0, 0:3], S[None, 0, 7:10], np.array([0.0]), np.array([0.3]))
    np.testing.assert_allclose(p0[0, 0], S[0, 0:3] + S[0, 7:10] * 0.3 + 0.5 * G * 0.09, atol=1e-12)


def _tiny_dataset(path, nflights=12, seed=0):
    rng = np.random.default_rng(seed)
    rows, idx, off = [], [], 0
    for f in range(nflights):
        lam = 0.04 + 0.02 * rng.random()
        S, _, t = _damped_flight(lam, T=58 + f % 3, spin=rng.uniform(-5, 5, 3))
        r = np.concatenate([t[2:, None], S, S[:, 7:10], S[:, 10:13]], axis=1)
        rows.append(r)
        idx.append([off, len(r), 0, int(f % 4 == 0)])
        off += len(r)
    return F.write_dataset(path, np.concatenate(rows).astype(np.float32), np.asarray(idx), ["synthetic"])


def test_lstm_shapes_and_rollout():
    m = P.Predictor(P.PredictorConfig(window=4, hidden=8, fc=8))
    S, _, _ = _damped_flight(0.04)
    hist = torch.as_tensor(np.stack([S[:6], S[2:8], S[4:10]]), dtype=torch.float32)
    assert m(hist[:, -4:]).shape == (3, P.N_OUT)
    traj = m.rollout(hist, 7)
    assert traj.shape == (3, 7, 19) and torch.isfinite(traj).all()
    assert torch.allclose(traj[..., 3:7].norm(dim=-1), torch.ones(3, 7), atol=1e-5)
    out = m.rollout(S[None, :4], 5)  # numpy in, numpy out
    assert isinstance(out, np.ndarray) and out.shape == (1, 5, 19)
    # with the learned residual scaled to ~0 the rollout is the constant-acceleration step, which
    # surely carries the object past stop_x (an untrained net's random residual might not)
    m.set_normalization(m.in_mean.clone(), m.in_std.clone(), torch.zeros_like(m.out_mean),
                        torch.full_like(m.out_std, 1e-6))
    tr, ok = m.predict_trajectory(hist, max_horizon=400, stop_x=2.5)
    assert tr.shape[1] < 400 and ok.shape == tr.shape[:2] and bool(ok[:, 0].all())
    with pytest.raises(WarpcatchError, match="past states"):
        m.rollout(hist[:, :2], 3)
    # encode/decode are inverse; the 'residual' base is exact on constant acceleration
    last, nxt = hist[:, -1], hist[:, -1] * 0 + torch.as_tensor(S[6], dtype=torch.float32)
    d = m.encode(last, nxt)
    assert torch.allclose(m.decode(last, d)[:, :3], nxt[:, :3], atol=1e-5)


def test_tiny_training_reduces_loss_and_checkpoint_round_trip(tmp_path):
    data = _tiny_dataset(tmp_path / "flights")
    cfg = P.PredictorConfig(window=4, hidden=16, fc=16, epochs=6, batch_size=32, lr=3e-3, patience=10)
    model, summary = P.train(cfg, data, tmp_path / "ck", logdir=tmp_path / "tb", show_progress=False,
                             command="test", evaluate_flights=3)
    ev = summary["evaluation"]
    assert ev["test_loss"] < ev["initial_test_loss"]
    assert summary["history"][-1]["train_loss"] < summary["history"][0]["train_loss"]
    ck = tmp_path / "ck" / P.CHECKPOINT_NAME
    man = json.loads(ck.with_suffix(".json").read_text())
    for key in ("command", "config", "seed", "commit", "steps", "wall_time_s", "evaluation"):
        assert key in man
    assert man["steps"] == summary["steps"] and man["config"]["window"] == 4
    assert list((tmp_path / "tb").iterdir())  # TensorBoard events
    loaded = P.Predictor.load(tmp_path / "ck")
    S, _, _ = _damped_flight(0.05)
    np.testing.assert_allclose(loaded.rollout(S[None, :4], 5), model.rollout(S[None, :4], 5), atol=1e-6)


def test_checkpoint_generic_and_mismatch(tmp_path):
    net = torch.nn.Sequential(torch.nn.Linear(3, 5), torch.nn.Tanh(), torch.nn.Linear(5, 2))
    path = CK.save_checkpoint(tmp_path / "m.pt", net, CK.make_manifest(command="x", config={"a": 1}, seed=2,
                                                                       steps=7, wall_time_s=1.5, evaluation={"r": 0.5}))
    ck = CK.load_checkpoint(path)
    assert ck.manifest["steps"] == 7 and ck.manifest["seed"] == 2
    # the physics libraries' versions travel with the weights
    from importlib import metadata

    assert ck.manifest["libraries"]["mujoco-warp"] == metadata.version("mujoco-warp")
    assert CK.library_versions(("no-such-distribution-xyz",)) == {"no-such-distribution-xyz": None}
    other = torch.nn.Sequential(torch.nn.Linear(3, 5), torch.nn.Tanh(), torch.nn.Linear(5, 2))
    CK.load_state_into(other, ck.state_dict, path)
    assert torch.equal(other[0].weight, net[0].weight)
    wrong = torch.nn.Sequential(torch.nn.Linear(3, 6), torch.nn.Tanh(), torch.nn.Linear(6, 2))
    with pytest.raises(WarpcatchError, match="does not fit the network"):
        CK.load_state_into(wrong, ck.state_dict, path)
    CK.update_manifest(path, evaluation={"r": 0.9})
    assert CK.load_checkpoint(path).manifest["evaluation"] == {"r": 0.9}
    with pytest.raises(WarpcatchError, match="no such checkpoint"):
        CK.load_checkpoint(tmp_path / "nope.pt")
    (tmp_path / "bad.pt").write_bytes(b"garbage")
    with pytest.raises(WarpcatchError, match="not a readable checkpoint"):
        CK.load_checkpoint(tmp_path / "bad.pt")
    # a predictor checkpoint of other sizes does not fit
    small = P.Predictor(P.PredictorConfig(window=3, hidden=4, fc=4))
    small.save(tmp_path / "p" / P.CHECKPOINT_NAME, CK.make_manifest(command="t"))
    ck = CK.load_checkpoint(tmp_path / "p", default_name=P.CHECKPOINT_NAME)
    with pytest.raises(WarpcatchError, match="does not fit the network"):
        CK.load_state_into(P.Predictor(P.PredictorConfig(window=3, hidden=8, fc=4)), ck.state_dict, ck.path)
    assert P.Predictor.load(tmp_path / "p").cfg.hidden == 4
    with pytest.raises(WarpcatchError, match="not a predictor"):
        P.Predictor.load(path)


def test_cli_train_and_eval_json(tmp_path, capsys):
    data = _tiny_dataset(tmp_path / "flights", nflights=10)
    ck = tmp_path / "ck"
    rc = cli.main(["train", "predictor", "--data", str(data), "--epochs", "1", "--out", str(ck), "--window", "3",
                   "--hidden", "8", "--fc", "8", "--batch-size", "64", "--quiet", "--logdir", str(tmp_path / "tb")])
    assert rc == 0
    capsys.readouterr()
    rc = cli.main(["eval", "predictor", "--objects", "train", "--checkpoint", str(ck), "--data", str(data), "--json",
                   "--out", str(tmp_path / "ev")])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert len(res["remaining_time_s"]) == len(P.REMAINING_STEPS)
    for key in ("position_error_m", "orientation_error_deg"):
        assert set(res[key]) >= {"lstm", "projectile", "damped_fit"}
        for v in res[key].values():
            assert len(v) == len(res["remaining_time_s"])
    assert "latency" in res and set(res["latency"]) == {"1", "256"}
    assert (tmp_path / "ev" / "predictor_train.png").stat().st_size > 1000
    # a missing checkpoint is one clear error, exit 2
    rc = cli.main(["eval", "predictor", "--checkpoint", str(tmp_path / "none"), "--data", str(data), "--json"])
    assert rc == 2
    assert "no such checkpoint" in capsys.readouterr().err


# --- the stream mode: carried LSTM state --------------------------------------------------
def _stream_model(seed=0, hidden=8, fc=8, window=4, out_scale=0.02):
    """A small untrained stream model whose residual visibly moves the rollout (``out_scale``
    of the normalised output) without throwing the object off a plausible path."""
    torch.manual_seed(seed)
    m = P.Predictor(P.PredictorConfig(mode="stream", window=window, hidden=hidden, fc=fc)).eval()
    g = torch.Generator().manual_seed(seed)
    m.set_normalization(0.01 * torch.randn(P.N_IN, generator=g), 0.5 + torch.rand(P.N_IN, generator=g),
                        1e-3 * torch.randn(P.N_OUT, generator=g), torch.full((P.N_OUT,), out_scale))
    return m


def _histories(T=9, n=3, seed=0):
    rng = np.random.default_rng(seed)
    hs = [_damped_flight(0.03 + 0.02 * k, T=T + 2, spin=rng.uniform(-6, 6, 3))[0] for k in range(n)]
    return torch.as_tensor(np.stack(hs), dtype=torch.float32)


def _from_scratch_rollout(m, hist, horizon):
    """Re-run the whole LSTM over the growing history for every prediction (no carried state)."""
    h, out = hist.clone(), []
    with torch.no_grad():
        for _ in range(horizon):
            nxt = m.step(h)
            out.append(nxt)
            h = torch.cat([h, nxt[:, None]], 1)
    return torch.stack(out, 1)


def test_stream_rollout_equals_from_scratch_recompute():
    m = _stream_model()
    hist = _histories()
    st = m.stream(3)
    st.observe(hist)
    traj = st.rollout(8)
    ref = _from_scratch_rollout(m, hist, 8)
    assert traj.shape == (3, 8, 19)
    torch.testing.assert_close(traj, ref, atol=2e-5, rtol=1e-5)
    assert torch.allclose(traj[..., 3:7].norm(dim=-1), torch.ones(3, 8), atol=1e-5)
    # the network matters here: another network's rollout is far outside that tolerance
    other = _stream_model(seed=1).stream(3)
    other.observe(hist)
    assert (other.rollout(8) - traj).abs().max() > 1e-3
    # Predictor.rollout takes the same path (numpy in, numpy out) and one state at a time is the same
    np.testing.assert_allclose(m.rollout(hist.numpy(), 8), traj.double().numpy(), atol=1e-6)
    one = m.stream(3)
    for t in range(hist.shape[1]):
        one.observe(hist[:, t])
    torch.testing.assert_close(one.h, st.h, atol=1e-6, rtol=1e-6)
    torch.testing.assert_close(one.rollout(8), traj, atol=1e-5, rtol=1e-6)
    assert one.count.tolist() == [hist.shape[1]] * 3 and bool(one.ready.all())


def test_stream_features_displacement_and_first_step():
    from warpcatch import geometry_torch as GT

    m = _stream_model()
    hist = _histories()
    f = m.features(hist)
    torch.testing.assert_close(f[:, 1:, 0:3], hist[:, 1:, 0:3] - hist[:, :-1, 0:3])
    torch.testing.assert_close(f[..., 3:], torch.cat([GT.quat_to_r6(hist[..., 3:7]), hist[..., 7:19]], -1))
    # a stream's first state has no previous position: v dt - a dt^2/2 is the displacement of
    # finite-difference states, so starting one state later gives the same features
    later = m.features(hist[:, 1:])
    torch.testing.assert_close(later[:, 0, 0:3], f[:, 1, 0:3], atol=2e-6, rtol=0)
    torch.testing.assert_close(m.features(hist[:, 1:], prev_pos=hist[:, 0, 0:3]), f[:, 1:])
    # and a stream fed from the second state on predicts what one fed from the first does,
    # up to what one more LSTM step of memory changes (here: nothing of the features)
    st = m.stream(3)
    st.observe(hist[:, 1:2])
    ref = m.sequence(hist[:, 1:2])[1]
    torch.testing.assert_close(st.h, ref[0][0])


def test_stream_rollout_does_not_change_the_carried_state():
    m = _stream_model()
    hist = _histories()
    st = m.stream(3)
    st.observe(hist[:, :-1])
    before = [t.clone() for t in (st.h, st.c, st.last, st.count)]
    a = st.rollout(6)
    tr, ok = st.predict_trajectory(max_horizon=30, stop_x=1.8)
    for x, y in zip(before, (st.h, st.c, st.last, st.count)):
        assert torch.equal(x, y)
    assert torch.equal(st.rollout(6), a)  # and a rollout reused buffers without leaking into the next
    # observing the last state afterwards gives what observing all of them at once gives
    st.observe(hist[:, -1])
    full = m.stream(3)
    full.observe(hist)
    torch.testing.assert_close(st.rollout(6), full.rollout(6), atol=1e-5, rtol=1e-6)
    # a changed model is refolded: the stream then predicts what the changed model predicts
    unchanged = st.rollout(6)
    with torch.no_grad():
        m.out.bias.add_(0.5)
    moved = st.rollout(6)
    assert (moved - unchanged).abs().max() > 1e-4
    torch.testing.assert_close(moved, _from_scratch_rollout(m, hist, 6), atol=2e-5, rtol=1e-5)
    with torch.no_grad():
        m.out.bias.sub_(0.5)
    # predict_trajectory: stops once every object is past stop_x; valid through the first state past it
    assert tr.shape[1] < 30 and ok.shape == tr.shape[:2]
    for w in range(3):
        past = np.flatnonzero(tr[w, :, 0].numpy() < 1.8)
        assert len(past) and ok[w, : past[0] + 1].all() and not ok[w, past[0] + 1 :].any()
    torch.testing.assert_close(tr[:, :6], _from_scratch_rollout(m, hist[:, :-1], 6), atol=2e-5, rtol=1e-5)


def test_stream_masks_and_resets_are_per_world():
    m = _stream_model()
    hist = _histories(T=8, n=3)
    st = m.stream(3)
    st.observe(hist[:, :4])
    keep = [t.clone() for t in (st.h[1], st.c[1], st.last[1])]
    mask = torch.tensor([True, False, True])
    st.observe(hist[:, 4:], mask)  # world 1 ignores these
    assert st.count.tolist() == [8, 4, 8]
    for x, y in zip(keep, (st.h[1], st.c[1], st.last[1])):
        assert torch.equal(x, y)
    # each world equals a stream that saw only its own states
    for w, T in ((0, 8), (1, 4), (2, 8)):
        solo = m.stream(1)
        solo.observe(hist[w : w + 1, :T])
        torch.testing.assert_close(st.rollout(5)[w], solo.rollout(5)[0], atol=1e-5, rtol=1e-6)
    # a masked rollout: the same rows, NaN elsewhere
    part = st.rollout(5, mask=torch.tensor([False, True, False]))
    assert torch.isnan(part[[0, 2]]).all()
    torch.testing.assert_close(part[1], st.rollout(5)[1])
    tr, ok = st.predict_trajectory(max_horizon=20, stop_x=1.8, mask=torch.tensor([True, False, True]))
    assert not ok[1].any() and ok[[0, 2], 0].all()
    # reset world 0: it starts over like a new stream; the others keep their history
    other = st.rollout(5)[2].clone()
    st.reset(torch.tensor([True, False, False]))
    assert st.count.tolist() == [0, 4, 8] and not bool(st.ready[0])
    st.observe(hist[:, 2:6], torch.tensor([True, False, False]))
    fresh = m.stream(1)
    fresh.observe(hist[:1, 2:6])
    torch.testing.assert_close(st.rollout(5)[0], fresh.rollout(5)[0], atol=1e-5, rtol=1e-6)
    torch.testing.assert_close(st.rollout(5)[2], other)
    st.reset()
    assert st.count.tolist() == [0, 0, 0] and float(st.h.abs().sum()) == 0.0
    with pytest.raises(WarpcatchError, match="mask"):
        st.observe(hist[:, 0], torch.tensor([1, 0, 1]))
    with pytest.raises(WarpcatchError, match="stream states"):
        st.observe(hist[:2, 0])


def test_window_checkpoint_still_loads_and_runs():
    m = P.Predictor.load(P.DEFAULT_CHECKPOINT)
    assert m.mode == "window" and "mode" not in m.manifest["config"]  # written before the stream mode
    hist = _histories(T=12, n=2)
    traj = m.rollout(hist, 4)
    # a sliding window of the last n states, re-read for every prediction
    h, ref = hist[:, -m.window :], []
    with torch.no_grad():
        for _ in range(4):
            nxt = m.step(h)
            ref.append(nxt)
            h = torch.cat([h[:, 1:], nxt[:, None]], 1)
    torch.testing.assert_close(traj, torch.stack(ref, 1))
    # and it still predicts: a flight under the simulator's drag (no spin), 10 records ahead
    from warpcatch import config as C

    S, _, _ = _damped_flight(C.LINEAR_DAMPING_RATE, T=30, spin=(0.0, 0.0, 0.0))
    pred = m.rollout(S[None, :12], 10)
    assert np.abs(pred[0, :, 0:3] - S[12:22, 0:3]).max() < 2e-6  # the shipped model: 4e-7 m
    with pytest.raises(WarpcatchError, match="stream-mode"):
        m.stream(2)


def test_stream_training_and_checkpoint_round_trip(tmp_path, capsys):
    data = _tiny_dataset(tmp_path / "flights")
    cfg = P.PredictorConfig(mode="stream", window=4, seq_len=20, hidden=16, fc=16, epochs=5, batch_size=8, lr=3e-3,
                            patience=10)
    model, summary = P.train(cfg, data, tmp_path / "ck", show_progress=False, command="test", evaluate_flights=2)
    ev = summary["evaluation"]
    assert ev["test_loss"] < ev["initial_test_loss"]
    assert "position_error_m" in ev  # the evaluation ran through the stream path
    man = json.loads((tmp_path / "ck" / P.CHECKPOINT_NAME).with_suffix(".json").read_text())
    assert man["config"]["mode"] == "stream" and man["config"]["seq_len"] == 20
    loaded = P.Predictor.load(tmp_path / "ck")
    assert loaded.mode == "stream"
    hist = _histories(T=6, n=2)
    torch.testing.assert_close(loaded.rollout(hist, 5), model.rollout(hist, 5))
    # the commands: train in stream mode, then time it against the window model
    rc = cli.main(["train", "predictor", "--mode", "stream", "--seq-len", "12", "--data", str(data), "--epochs", "1",
                   "--out", str(tmp_path / "ck2"), "--window", "3", "--hidden", "8", "--fc", "8", "--batch-size", "8",
                   "--quiet", "--logdir", str(tmp_path / "tb")])
    assert rc == 0 and P.Predictor.load(tmp_path / "ck2").cfg.seq_len == 12
    capsys.readouterr()
    rc = cli.main(["bench", "predictor", "--checkpoint", str(tmp_path / "ck2"), "--reference",
                   str(P.DEFAULT_CHECKPOINT), "--nworld", "4", "--horizon", "3", "--rounds", "1", "--json"])
    res = json.loads(capsys.readouterr().out)
    assert rc == 0 and res["mode"] == "stream" and res["reference_mode"] == "window"
    from warpcatch.nets import rollout_compiled

    loops = {"stream_rollout_torch", "stream_rollout_compiled"} if rollout_compiled.available() else set()
    assert set(res["speedup_median"]) == {"rollout", "stream_rollout", *loops}
    assert res["median_ms"]["stream_observe"] > 0


def test_sequence_loss_scores_only_after_the_warm_up_and_inside_the_flight(tmp_path):
    data = _tiny_dataset(tmp_path / "flights", nflights=3)
    ds = F.FlightDataset(data)
    S = torch.from_numpy(ds.states())
    m = _stream_model(window=4)
    m.cfg = P.PredictorConfig(mode="stream", window=4, seq_len=10, hidden=8, fc=8)
    ends = ds.row_ends()
    off, ln = ds.index[1, 0], ds.index[1, 1]
    starts = np.array([off, off + ln - 7])  # a full sequence; one running past its flight's end
    x, nxt, scored = P._sequence_batch(m, S, ends, starts)
    assert scored[0].tolist() == [False] * 3 + [True] * 7
    assert scored[1].tolist() == [False] * 3 + [True] * 3 + [False] * 4  # 6 states left after the start
    torch.testing.assert_close(nxt[0, :-1], x[0, 1:])
    # the scored error is what one-step predictions after each history give
    with torch.no_grad():
        err, count = P.sequence_loss(m, S, ends, starts[:1], reduce=False)
        seq = x[:1]
        ref = []
        for t in range(3, 10):
            d = m(seq[:, : t + 1])
            tgt = (m.encode(seq[:, t], nxt[:1, t]) - m.out_mean) / m.out_std
            ref.append(((d - tgt) ** 2).mean())
    assert count == 7
    assert float(err) == pytest.approx(float(torch.stack(ref).sum()), rel=1e-4)


def test_evaluate_with_the_flight_history(tmp_path):
    ds = F.FlightDataset(_tiny_dataset(tmp_path / "flights", nflights=4))
    win = P.Predictor(P.PredictorConfig(window=4, hidden=8, fc=8)).eval()
    a, b = (P.evaluate(win, ds, max_flights=2, history=h) for h in ("window", "flight"))
    # a window model reads its last n states either way (batched differently: float32 rounding apart)
    np.testing.assert_allclose(a["position_error_m"]["lstm"], b["position_error_m"]["lstm"], rtol=1e-5)
    st = _stream_model(window=4)
    a, b = (P.evaluate(st, ds, max_flights=2, history=h) for h in ("window", "flight"))
    assert a["n_predictions"] == b["n_predictions"] and a["position_error_m"]["lstm"] != b["position_error_m"]["lstm"]
    assert a["position_error_m"]["damped_fit"] == b["position_error_m"]["damped_fit"]
    with pytest.raises(WarpcatchError, match="history"):
        P.evaluate(st, ds, history="all")


def test_shipped_stream_checkpoint_loads_and_predicts():
    m = P.Predictor.load(P.shipped_checkpoint("predictor_stream"))
    assert m.mode == "stream" and m.manifest["config"]["mode"] == "stream"
    from warpcatch import config as C

    # a drag-damped throw (isotropic drag: close to, not exactly, the simulator's per-axis drag)
    S, _, _ = _damped_flight(C.LINEAR_DAMPING_RATE, T=64, spin=(0.0, 0.0, 0.0))
    st = m.stream(1)
    st.observe(S[None, :12])
    traj = st.rollout(50)
    err = np.abs(traj[0, :, 0:3].double().numpy() - S[12:62, 0:3]).max(1)
    assert err[9] < 2e-5 and err[49] < 3e-4  # 0.1 s and 0.5 s ahead (measured: 3.6e-6, 5.6e-5 m)
    np.testing.assert_allclose(m.rollout(S[None, :12], 50), traj.double().numpy(), atol=1e-6)


@pytest.mark.parametrize("shipped", [False, True])
def test_compiled_and_torch_rollouts_agree_to_float32_rounding(shipped):
    """The stream's two rollout loops (torch; numba, ``rollout_compiled``) on the same carried
    state: the same steps, the same stop masks, the states within float32 rounding: against the
    same folded weights rolled out in float64, the compiled loop's error is no larger than the
    torch loop's (measured on the shipped model over 40 steps: 2e-4 against 8e-4, in its angular
    accelerations of up to 35 rad/s^2), and the positions agree to 1e-5 m."""
    from warpcatch.nets import rollout_compiled

    if not rollout_compiled.available():
        pytest.skip("numba is not installed")
    m = P.Predictor.load(P.shipped_checkpoint("predictor_stream")) if shipped else _stream_model()
    hist = _histories(T=16, n=5)
    a, b = m.stream(5, backend="torch"), m.stream(5, backend="compiled")
    a.observe(hist)
    b.observe(hist[:, :9].numpy())  # numpy input takes the compiled stream's numpy path
    b.observe(hist[:, 9:].numpy(), mask=np.ones(5, bool))
    assert b.count.tolist() == a.count.tolist() and torch.equal(b.last, a.last)
    assert a._uses_compiled(5) is False and b._uses_compiled(5) is True
    torch.testing.assert_close(b.h, a.h, atol=1e-5, rtol=1e-5)  # the observed history, read by each loop
    torch.testing.assert_close(b.c, a.c, atol=1e-5, rtol=1e-5)
    W64 = {k: v.double() for k, v in a._w.items()}
    from warpcatch.nets.predictor import _stream_rollout

    exact, _ = _stream_rollout(W64, {}, a.h.double(), a.c.double(), a.last.double(), 40, 0.0, False)
    ra, rb = a.rollout(40), b.rollout(40)
    err_a, err_b = (ra.double() - exact).abs().max(), (rb.double() - exact).abs().max()
    assert err_b <= 1.5 * err_a + 1e-6, (err_b, err_a)
    torch.testing.assert_close(rb[..., 0:3], ra[..., 0:3], atol=1e-5, rtol=0)
    mask = np.array([True, False, True, True, False])
    ta, oka = a.predict_trajectory(max_horizon=60, stop_x=float(hist[:, -1, 0].mean()) - 0.3, mask=mask)
    tb, okb = b.predict_trajectory(max_horizon=60, stop_x=float(hist[:, -1, 0].mean()) - 0.3, mask=mask)
    assert ta.shape == tb.shape and torch.equal(oka, okb) and not oka[~mask].any()
    torch.testing.assert_close(tb[mask][..., 0:3], ta[mask][..., 0:3], atol=1e-5, rtol=0)
    assert torch.isnan(tb[~mask]).all()
    # another network's rollout is far outside that tolerance
    other = _stream_model(seed=3).stream(5, backend="compiled")
    other.observe(hist)
    assert (other.rollout(40) - a.rollout(40)).abs().max() > 1e-3
    # auto: compiled for a few worlds, torch for a batch
    auto = m.stream(5)
    assert auto._uses_compiled(5) and not auto._uses_compiled(rollout_compiled.MAX_WORLDS + 1)


def test_a_frozen_stream_takes_the_weights_once():
    """A running controller's stream is frozen: its compiled loops read the weights taken at
    their first use (no walk over the parameters each tick); an unfrozen stream sees a weight
    changed in place (as training does) at its next rollout."""
    from warpcatch.nets import rollout_compiled

    if not rollout_compiled.available():
        pytest.skip("numba is not installed")
    m = _stream_model()
    hist = _histories(T=12, n=2).numpy()
    frozen, live = m.stream(2, backend="compiled"), m.stream(2, backend="compiled")
    frozen.frozen = True
    for st in (frozen, live):
        st.observe(hist)
    before = frozen.rollout(10).clone()
    torch.testing.assert_close(live.rollout(10), before)
    import copy

    untouched = copy.deepcopy(m).stream(2, backend="compiled")
    untouched.observe(hist)
    with torch.no_grad():
        next(m.parameters()).mul_(1.5)
        m.in_std.mul_(2.0)  # a buffer the observe loop's weights are built from
    torch.testing.assert_close(frozen.rollout(10), before)
    assert (live.rollout(10) - before).abs().max() > 1e-4
    more = _histories(T=6, n=2, seed=5).numpy()
    for st in (frozen, untouched, live):
        st.observe(more)
    torch.testing.assert_close(frozen.h, untouched.h)  # the observe loop's weights are frozen too
    assert (live.h - untouched.h).abs().max() > 1e-4


def test_an_unknown_stream_backend_is_refused():
    with pytest.raises(WarpcatchError, match="backend 'gpu': expected one of auto, torch, compiled"):
        _stream_model().stream(2, backend="gpu")
    st = _stream_model().stream(2)
    with pytest.raises(WarpcatchError, match="backend 'fast': expected one of"):
        st.backend = "fast"  # a later change is checked too
    assert st.backend == "auto"
