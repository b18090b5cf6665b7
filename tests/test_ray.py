"""The Ray backend of ``eval catch`` / ``eval table1`` (``--ray``): identical results to the local
run with the same seed, on a local Ray cluster of 2 workers started here. Skipped without Ray
(an optional extra, ``warpcatch[ray]``)."""

from __future__ import annotations

import pytest

ray = pytest.importorskip("ray")

from warpcatch.evaluation.table1 import run_cells  # noqa: E402
from warpcatch.paths import shipped_checkpoint  # noqa: E402


def test_ray_matches_the_local_run():
    grasp = shipped_checkpoint("grasp")
    if not (grasp / "model.pt").is_file():
        pytest.skip("no shipped grasping policy")
    cells = [("switch-0.15", "ball"), ("switch-0.15", "cylinder0", "scripted")]
    kw = dict(trials=4, seed=123, grasp=grasp, gate=None, without_gate=True, progress=False, num_envs=2)
    local = run_cells(cells, shards=1, **kw)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert ray.available_resources().get("CPU") == 2
        remote = run_cells(cells, ray="auto", **kw)  # 2 cells x 2 seed chunks on 2 actors
    finally:
        ray.shutdown()
    assert remote == local
    assert [c["episodes"] for c in remote] == [4, 4]
    assert remote[1]["system"].endswith("scripted grasp")
