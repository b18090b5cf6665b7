"""The Ray backend (``--ray``, :mod:`warpcatch.ray_pool`): identical results to the local run
with the same seed, on a local Ray cluster of 2 CPUs started here, for ``eval catch|table1``
and ``data flights|quality``; a worker that dies mid-task is retried and counted once.
Skipped without Ray (an optional extra, ``warpcatch[ray]``)."""

from __future__ import annotations

import os

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from warpcatch.errors import WarpcatchError  # noqa: E402
from warpcatch.evaluation.table1 import run_cells  # noqa: E402
from warpcatch.learn import flights as F  # noqa: E402
from warpcatch.paths import shipped_checkpoint  # noqa: E402
from warpcatch.ray_pool import RayPool, ray_session  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    """A local cluster of 2 CPUs; the code under test joins it (``--ray auto``)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert ray.available_resources().get("CPU") == 2
        yield
    finally:
        ray.shutdown()


def _need(name):
    path = shipped_checkpoint(name)
    if not (path / "model.pt").is_file():
        pytest.skip(f"no shipped {name} policy")
    return path


def test_ray_matches_the_local_run(cluster):
    grasp = _need("grasp")
    cells = [("switch-0.15", "ball"), ("switch-0.15", "cylinder0", "scripted")]
    kw = dict(trials=4, seed=123, grasp=grasp, gate=None, without_gate=True, progress=False, num_envs=2)
    local = run_cells(cells, shards=1, **kw)
    remote = run_cells(cells, ray="auto", **kw)  # 2 cells x 2 seed chunks on 2 actors
    assert remote == local
    assert [c["episodes"] for c in remote] == [4, 4]
    assert remote[1]["system"].endswith("scripted grasp")


# --- data flights ------------------------------------------------------------------------
FLIGHTS = F.FlightsConfig(n=8, nworld=3, seed=5, max_time=0.3)  # blocks of 3 worlds, a padded last one


def _dev_flights(**kw):
    return F.record_flights(FLIGHTS, model_factory=F.dev_flight_model, names=list(F.DEV_OBJECTS),
                            show_progress=False, **kw)


def _same_flights(a, b):
    assert a["objects"] == b["objects"]
    for k in ("records", "index"):
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape
        assert a[k].tobytes() == b[k].tobytes(), k
    assert a["solver_limit_records"] == b["solver_limit_records"]


@pytest.fixture(scope="module")
def local_flights():
    return _dev_flights()


def test_flight_chunks_are_the_local_batches(local_flights):
    obj = local_flights["index"][:, 2]
    chunks = F.flight_chunks(obj, len(F.DEV_OBJECTS), FLIGHTS.nworld)
    got = np.sort(np.concatenate([sel for _, sel, _ in chunks]))
    assert got.tolist() == list(range(FLIGHTS.n))  # every flight in exactly one chunk
    assert len(chunks) >= 3 and all(len(sel) <= nw <= FLIGHTS.nworld for _, sel, nw in chunks)
    assert any(len(sel) < nw for _, sel, nw in chunks)  # a padded block, as a local run has
    assert all((obj[sel] == oid).all() for oid, sel, _ in chunks)


def test_flights_on_ray_equal_the_local_run(cluster, local_flights):
    _same_flights(_dev_flights(ray="auto"), local_flights)


def test_data_flights_cli_on_ray_writes_the_local_dataset(cluster, tmp_path):
    """The real scene, end to end: the same records.npy and index.npy, byte for byte."""
    import json

    from warpcatch import cli

    base = ["data", "flights", "--n", "6", "--nworld", "4", "--seed", "3", "--quiet"]
    assert cli.main([*base, "--out", str(tmp_path / "local")]) == 0
    assert cli.main([*base, "--ray", "auto", "--out", str(tmp_path / "ray")]) == 0
    for f in ("records.npy", "index.npy"):
        assert (tmp_path / "local" / f).read_bytes() == (tmp_path / "ray" / f).read_bytes(), f
    h = json.loads((tmp_path / "ray" / "header.json").read_text())
    assert h["backend"] == "ray (auto)" and h["n_flights"] == 6
    assert sorted(p.name for p in tmp_path.iterdir()) == ["local", "ray"]  # no temporaries left


# --- data quality -------------------------------------------------------------------------
def test_quality_data_on_ray_equal_the_local_run(cluster):
    from warpcatch.learn import quality as Q

    _need("reach")
    # 4 start hand poses (one hand_starts chunk) and 8 rollouts in 2 chunks of 4 worlds
    cfg = Q.QualityDataConfig(n=2, m=2, k=2, nworld=4, shards=1, reach_time=0.1)
    local = Q.generate(cfg, progress=False)
    remote = Q.generate(cfg, progress=False, ray="auto")
    for k in ("rows", "index"):
        assert local[k].shape == remote[k].shape and local[k].tobytes() == remote[k].tobytes(), k
    assert local["rows"].shape == (cfg.n * cfg.m * cfg.k, Q.NCOL)
    assert remote["objects"] == local["objects"] and remote["faulted"] == local["faulted"]


# --- a worker that dies --------------------------------------------------------------------
def test_a_worker_that_dies_mid_task_is_retried_and_counted_once(cluster, tmp_path, local_flights):
    marker, log = tmp_path / "died", tmp_path / "calls"

    class DiesOnce(F.FlightWorker):
        """Kills its own process in the first task any worker starts (a crashed simulator)."""

        def fly(self, cfg, name, throws, nworld):
            with open(log, "a") as f:
                f.write(f"{name} {throws['pos'][0, 0]!r} {len(throws['pos'])}\n")
            try:  # atomically: of two workers starting at once, only one dies
                os.close(os.open(marker, os.O_CREAT | os.O_EXCL))
            except FileExistsError:
                pass
            else:
                os._exit(9)
            return F.FlightWorker.fly(self, cfg, name, throws, nworld)

    nchunks = len(F.flight_chunks(local_flights["index"][:, 2], len(F.DEV_OBJECTS), FLIGHTS.nworld))
    with ray_session("auto") as env, RayPool(DiesOnce, {"model_factory": F.dev_flight_model},
                                             runtime_env=env) as pool:
        remote = _dev_flights(pool=pool)
    calls = log.read_text().splitlines()
    assert marker.exists()
    assert len(calls) == nchunks + 1 and len(set(calls)) == nchunks  # one chunk ran twice ...
    _same_flights(remote, local_flights)  # ... and its flights are in the dataset once


def test_a_worker_that_keeps_dying_is_one_error(cluster):
    class AlwaysDies:
        def work(self, x):
            os._exit(9)

    with RayPool(AlwaysDies, {}, max_task_retries=1) as pool:
        with pytest.raises(WarpcatchError, match=r"Ray worker AlwaysDies died in work\(\) of task 0") as e:
            pool.run("work", [(0, (1,))])
    assert "\n" not in str(e.value)


def test_vec_env_shards_on_ray_step_the_same_worlds(cluster):
    """The PPO commands' environment shards as Ray actors (``--ray``): the same observations,
    rewards and episode ends as the local shard processes, step for step."""
    from warpcatch.vec_env import make_vec_env

    runs = []
    for backend in (None, "auto"):
        venv = make_vec_env("reach", 4, seed=3, shards=2, ray=backend)
        try:
            rng = np.random.default_rng(0)
            obs = [venv.reset()]
            rew, done = [], []
            for _ in range(3):
                venv.step_async(rng.uniform(-1, 1, (4, venv.act_dim)).astype(np.float32))
                o, r, d, _ = venv.step_wait()
                obs.append(o)
                rew.append(r)
                done.append(d)
        finally:
            venv.close()
        runs.append((np.array(obs), np.array(rew), np.array(done)))
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)
    assert ray.available_resources().get("CPU") == 2  # the actors gave their CPUs back


def test_train_reach_on_ray(cluster, tmp_path):
    import json

    from warpcatch import cli

    out = tmp_path / "reach"
    rc = cli.main(["train", "reach", "--ray", "auto", "--steps", "128", "--num-envs", "4", "--shards", "2",
                   "--n-steps", "32", "--batch-size", "64", "--epochs", "1", "--eval-episodes", "0",
                   "--no-progress", "--out", str(out)])
    assert rc == 0
    man = json.loads((out / "model.json").read_text())
    assert man["config"]["backend"] == "ray (auto)" and man["steps"] == 128
