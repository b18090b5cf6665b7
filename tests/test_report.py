"""The `train all` report read from a run folder's files (no training: the files are written here)."""

from __future__ import annotations

import json

from warpcatch.paths import shipped_checkpoint
from warpcatch.pipeline import STAGE_FILE
from warpcatch.pipeline.report import build_report, report_markdown


def _write(path, doc):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc))


def test_resumed_stage_counts_all_its_training_and_other_throws_are_not_compared(tmp_path):
    run = tmp_path / "run"
    _write(run / "run.json", {"budget": "full", "recipe": "ours"})
    # the gate: resumed once, so its record holds the second attempt's 100 s of its 500 s of training
    _write(run / "gate" / STAGE_FILE, {"attempts": [{"pid": 1}, {"pid": 2, "wall_time_s": 100.0}],
                                       "wall_time_s": 100.0, "commands": ["warpcatch train gate"]})
    _write(run / "gate" / "out" / "model.json",
           {"steps": 10, "wall_time_s": 500.0,
            "evaluation": {"eval_seed": 1, "episodes_per_object": 50, "success_rate": 0.5}})
    # the grasp: one attempt, evaluated on the shipped policy's own throws
    shipped_grasp = json.loads((shipped_checkpoint("grasp") / "model.json").read_text())
    _write(run / "grasp" / STAGE_FILE, {"attempts": [{"pid": 3, "wall_time_s": 60.0}], "wall_time_s": 60.0})
    _write(run / "grasp" / "out" / "model.json",
           {"steps": 10, "wall_time_s": 55.0, "evaluation": shipped_grasp["evaluation"]})
    rep = build_report(run)
    stages = {s["stage"]: s for s in rep["stages"]}
    assert stages["gate"]["attempts"] == 2 and stages["gate"]["training_wall_time_s"] == 500.0
    assert stages["grasp"]["attempts"] == 1
    assert rep["total_stage_time_s"] == 560.0  # the gate's 500 s of training, not its last attempt's 100
    md = report_markdown(rep)
    assert "1m40s (its last of 2 attempts; training 8m20s over all)" in md
    row = {line.split("|")[1].strip(): line for line in md.splitlines() if line.startswith("| g")}
    assert "not comparable" in row["gate_success_rate"]  # the shipped gate was evaluated on other throws
    assert "not comparable" not in row["grasp_success_rate"]


def _table1(path, avg: dict, seed=7, trials=100, objects=("ball", "mug")):
    table = {k: {"avg": v, "per_object": {o: v + i for i, o in enumerate(objects)},
                 "failures_per_object": {o: {"floor": 10 + i, "slip": 2} for i, o in enumerate(objects)}}
             for k, v in avg.items()}
    _write(path / "table1" / "out" / "table1.json", {"objects": list(objects), "trials": trials, "seed": seed,
                                                     "table": table})


def test_a_reuse_run_is_set_beside_the_run_it_reuses_with_the_difference_and_its_error(tmp_path):
    base, lever = tmp_path / "base", tmp_path / "lever"
    _table1(base, {"integrated": 70.0, "noise-5": 50.0})
    _table1(lever, {"integrated": 75.0, "noise-5": 50.0})
    _write(lever / "run.json", {"budget": "full", "recipe": "candidate",
                                "reused": {"run": str(base), "commit": "abc", "stages": ["flights"]}})
    evaluation = {"eval_seed": 5, "episodes_per_object": 50, "success_rate": 0.6}
    _write(base / "grasp" / "out" / "model.json", {"steps": 12, "evaluation": evaluation})
    _write(lever / "grasp" / "out" / "model.json", {"steps": 12, "evaluation": {**evaluation, "success_rate": 0.7}})
    rows = build_report(lever)["table1"]["rows"]
    assert rows["integrated"]["reused_run_percent"] == 70.0
    assert rows["integrated"]["minus_reused_run_percent"] == 5.0
    # two rates over 200 throws each: sqrt((0.75 0.25 + 0.7 0.3) / 200)
    assert abs(rows["integrated"]["difference_standard_error_percent"] - 100 * (0.3975 / 200) ** 0.5) < 1e-9
    md = report_markdown(build_report(lever))
    assert "| integrated | 75.0 | 70.0 | +5.0 ± 4.5 |" in md
    # each object's integrated success beside the reused run's, with its failure counts
    assert "| mug | 76 | 71 | 11 | 2 |" in md
    # the modules beside the reused run's, on the same throws (then the shipped ones, on others)
    assert "| grasp_success_rate | 0.7 | 0.6 | 0.745 (other throws: not comparable) |" in md
    assert "| grasp PPO steps | 12 | 12 |" in md
    # a base run that threw other throws (another seed) is no baseline
    _table1(base, {"integrated": 70.0, "noise-5": 50.0}, seed=8)
    assert "reused_run_percent" not in build_report(lever)["table1"]["rows"]["integrated"]
    assert "| scenario | this run | shipped | paper |" in report_markdown(build_report(lever))
