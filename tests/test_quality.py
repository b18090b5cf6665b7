"""The catching pose quality network (paper III-B): data, format, features, metrics, training."""

from __future__ import annotations

import json

import numpy as np
import pytest

from warpcatch.errors import WarpcatchError
from warpcatch.learn import quality as Q


# --- metrics against plain numpy / scipy ------------------------------------------------------
def test_spearman_rows_matches_scipy_with_ties():
    from scipy.stats import spearmanr

    rng = np.random.default_rng(0)
    a = rng.normal(size=(50, 12))
    b = a + rng.normal(scale=0.7, size=a.shape)
    b[:, :3] = np.round(b[:, :3])  # ties
    got = Q.spearman_rows(a, b)
    want = np.array([spearmanr(x, y).statistic for x, y in zip(a, b)])
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.isnan(Q.spearman_rows(np.ones((1, 5)), np.arange(5.0)[None]))[0]


def test_plane_crossing_rule_picks_the_pose_lead_before_the_crossing():
    # object flying along -x at 5 m/s through x = 1..0, the hand at x = 0.5: crossing at t = 0.1
    t = np.arange(11)[None] * 0.02
    pos = np.stack([1.0 - 5.0 * t, np.zeros_like(t), np.ones_like(t)], axis=-1)
    vel = np.broadcast_to([-5.0, 0.0, 0.0], pos.shape)
    hand = np.array([[0.5, 0.3, 1.0]])
    assert Q.plane_crossing_choice(pos, vel, t, hand, lead=0.0)[0] == 5
    assert Q.plane_crossing_choice(pos, vel, t, hand, lead=0.04)[0] == 3


def test_features_ignore_the_quaternion_sign_and_have_the_stated_sizes():
    import torch

    from warpcatch.quality import FEATURE_SETS, features

    rng = np.random.default_rng(1)
    po, vo = torch.tensor(rng.normal(size=(4, 6, 3))), torch.tensor(rng.normal(size=(4, 6, 3)))
    qo = torch.tensor(rng.normal(size=(4, 6, 4)))
    ph, qh = torch.tensor(rng.normal(size=(4, 1, 3))), torch.tensor(rng.normal(size=(4, 1, 4)))
    for kind, dim in FEATURE_SETS.items():
        f = features(po, qo, vo, ph, qh, kind)
        assert f.shape == (4, 6, dim)
        torch.testing.assert_close(f, features(po, -qo, vo, ph, -qh, kind))
    with pytest.raises(WarpcatchError):
        features(po, qo, vo, ph, qh, "fancy")


def test_the_numpy_scorer_is_the_torch_network_to_float32():
    """The scorer's numpy path (a controller's few candidates, without torch's dispatch) gives the
    torch network's scores to float32 rounding, for both feature sets and every activation, the
    shipped network included; ``auto`` takes numpy up to NUMPY_MAX_ROWS and torch above."""
    import torch

    from warpcatch.quality import (
        FEATURE_SETS,
        NUMPY_MAX_ROWS,
        QualityScorer,
        features,
        features_numpy,
        load_quality,
        make_network,
    )

    rng = np.random.default_rng(3)
    k = 70
    args = (rng.normal(size=(k, 1, 3)), rng.normal(size=(k, 1, 4)), rng.normal(size=(k, 1, 3)),
            rng.normal(size=(k, 3)), rng.normal(size=(k, 4)))
    scorers = [load_quality()]
    for i, (kind, act) in enumerate([("ours", "relu"), ("paper", "tanh"), ("ours", "elu")]):
        torch.manual_seed(i)
        net = make_network(FEATURE_SETS[kind], (32, 16), act)
        with torch.no_grad():
            net.in_mean.normal_()
            net.in_std.uniform_(0.5, 2.0)
            net.out_mean.fill_(0.3)
            net.out_std.fill_(1.7)
        scorers.append(QualityScorer(net, kind, {}, None))
    for sc in scorers:
        t = [torch.as_tensor(np.asarray(a, np.float32)) for a in args]
        np.testing.assert_allclose(features_numpy(*args[:3], args[3][:, None], args[4][:, None], sc.kind)[:, 0],
                                   features(t[0], t[1], t[2], t[3][:, None], t[4][:, None], sc.kind).numpy()[:, 0],
                                   atol=2e-6)
        sc.backend = "torch"
        ref = sc(*args)
        sc.backend = "numpy"
        got = sc(*args)
        assert got.shape == ref.shape == (k, 1) and got.dtype == np.float32
        np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-5 * float(np.abs(ref).max()))
        sc.backend = "auto"
        calls = []
        sc.score_numpy = lambda *a, _f=sc.score_numpy, _c=calls: _c.append(1) or _f(*a)
        sc(*args)
        big = tuple(np.repeat(a, NUMPY_MAX_ROWS // k + 1, axis=0) for a in args)
        sc(*big)
        assert calls == [1]  # the small call in numpy, the large one in torch
    with pytest.raises(WarpcatchError, match="backend must be auto, torch or numpy"):
        scorers[0].backend = "jax"


# --- the data generator, end to end on a few rollouts ----------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    cfg = Q.QualityDataConfig(n=3, m=4, k=2, nworld=16, shards=1, reach_time=0.2)
    data = Q.generate(cfg, progress=False)
    out = tmp_path_factory.mktemp("q") / "data"
    Q.write_data(out, data, {"config": {"m": cfg.m}, "seed": 0})
    return cfg, data, out


def test_generated_scores_are_eq1_of_the_recorded_rollouts(tiny):
    from warpcatch.equations import catch_pose_score

    cfg, data, _ = tiny
    rows, sl = data["rows"].astype(np.float64), Q.column_slices()
    assert rows.shape == (cfg.n * cfg.m * cfg.k, Q.NCOL)
    want = catch_pose_score(rows[:, sl["reached_arm_q"]], rows[:, sl["arm_q"]], rows[:, sl["reached_hand_pos"]],
                            rows[:, sl["obj_pos"]], rows[:, sl["reached_palm_normal"]], rows[:, sl["obj_linvel"]])
    np.testing.assert_allclose(rows[:, sl["score"]][:, 0], want, atol=2e-4)
    assert (want > 0).all() and (want < 2).all()
    # groups: M poses of one flight against one start hand pose, the poses pose_interval apart
    g = rows.reshape(cfg.n * cfg.k, cfg.m, -1)
    assert np.ptp(g[:, :, sl["hand_pos"]], axis=1).max() < 1e-6
    np.testing.assert_allclose(np.diff(g[:, :, sl["t"]][..., 0], axis=1), cfg.pose_interval, atol=1e-5)
    # the arm moved during the rollout, and the start poses differ between hand poses
    assert np.linalg.norm(rows[:, sl["reached_arm_q"]] - rows[:, sl["arm_q"]], axis=1).min() > 1e-3
    assert np.ptp(rows[:, sl["arm_q"]], axis=0).max() > 1e-3
    assert data["faulted"] == 0


def test_dataset_round_trip_and_faults_name_the_file(tiny, tmp_path):
    import shutil

    cfg, data, out = tiny
    d = Q.QualityData(out)
    assert len(d) == len(data["rows"]) and d.m == cfg.m and d.ngroups == cfg.n * cfg.k
    # a NaN row
    bad = tmp_path / "nan"
    shutil.copytree(out, bad)
    rows = np.load(bad / "rows.npy")
    rows[3, 0] = np.nan
    np.save(bad / "rows.npy", rows)
    with pytest.raises(WarpcatchError, match=r"rows.npy.*NaN"):
        Q.QualityData(bad)
    # a truncated file
    cut = tmp_path / "cut"
    shutil.copytree(out, cut)
    raw = (cut / "rows.npy").read_bytes()
    (cut / "rows.npy").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(WarpcatchError, match=r"rows.npy"):
        Q.QualityData(cut)
    # other columns
    cols = tmp_path / "cols"
    shutil.copytree(out, cols)
    h = json.loads((cols / "header.json").read_text())
    h["columns"] = {"score": [0, 1]}
    (cols / "header.json").write_text(json.dumps(h))
    with pytest.raises(WarpcatchError, match=r"header.json.*columns"):
        Q.QualityData(cols)


def test_training_writes_a_checkpoint_the_scorer_loads(tiny, tmp_path):
    from warpcatch.quality import load_quality

    _, _, out = tiny
    d = Q.QualityData(out)
    facts = Q.train(Q.QualityConfig(epochs=3, batch_size=8, val_fraction=0.34, torch_threads=1), d,
                    tmp_path / "m", progress=False)
    assert facts["train_rows"] + facts["val_rows"] == len(d)
    scorer = load_quality(tmp_path / "m")
    res = Q.evaluate(scorer, d)
    for key in ("spearman_median", "top1_regret_median", "mae", "baselines"):
        assert key in res
    assert 0.0 < res["top1_regret_median"] <= 1.0
    assert set(res["baselines"]) == {"network", "closest_to_hand", "plane_crossing_minus_0.1s"}
    assert res["_arrays"]["pred"].shape == (d.ngroups, d.m) and np.isfinite(res["_arrays"]["pred"]).all()
    manifest = json.loads((tmp_path / "m" / "model.json").read_text())
    assert manifest["training"]["data_rows"] == len(d) and manifest["command"]
    with pytest.raises(WarpcatchError, match="not a quality network"):
        from warpcatch.paths import shipped_checkpoint

        load_quality(shipped_checkpoint("reach") / "model.pt")
