"""``warpcatch train all``: the whole system rebuilt by one command, killed and resumed.

One smoke-budget run (every stage on tiny sizes) is killed with SIGKILL once the reaching
policy has written its first checkpoint, then resumed; the tests read that one run: each stage
done with its manifest, the killed stage continued from its checkpoint (not restarted), a second
call skipping every stage, and a changed upstream output marking exactly its dependants stale.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from warpcatch import pipeline as P
from warpcatch.nets.checkpoint import load_checkpoint

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}


def _train_all(run: Path, *extra, env=None):
    return subprocess.Popen([sys.executable, "-P", "-m", "warpcatch.cli", "train", "all", "--budget", "smoke",
                             "--out", str(run), *extra], env=env or ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _processes_naming(text: str) -> list[int]:
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if text in cmd and int(d.name) != os.getpid():
                pids.append(int(d.name))
    return pids


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory):
    """The smoke run, SIGKILLed inside the reach stage after its first checkpoint, then resumed."""
    run = tmp_path_factory.mktemp("pipeline") / "run"
    proc = _train_all(run)
    last = run / "reach" / "out" / "last.pt"
    deadline = time.time() + 900
    while not last.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.time() < deadline, "no reach checkpoint within 15 min"
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    killed = {"reach_done_at_kill": (run / "reach" / P.STAGE_FILE).exists(),
              "mtimes": {s: (run / s / P.STAGE_FILE).stat().st_mtime for s in ("flights", "predictor")},
              # the .pt is the checkpoint (its manifest inside); the .json beside it is written
              # after it, so a kill can fall between the two
              "last_steps": load_checkpoint(last).manifest["steps"]}
    for _ in range(100):  # the stage's process dies with train all (its parent-death signal)
        if not _processes_naming(str(run)):
            break
        time.sleep(0.1)
    killed["orphans"] = _processes_naming(str(run))
    refused = _train_all(run)
    r_out, r_err = refused.communicate(timeout=300)
    # the resume runs from a repository whose code changed since the run started (as across
    # sessions): it continues under the run's own snapshot, not the new code
    changed = tmp_path_factory.mktemp("changed_repo")
    for sub in ("warpcatch", "robots", "objects", "checkpoints"):
        shutil.copytree(ROOT / sub, changed / sub, ignore=shutil.ignore_patterns("__pycache__"))
    with open(changed / "warpcatch" / "config.py", "a") as f:
        f.write("\n# an edit made after the run started\n")
    resumed = _train_all(run, "--resume", env={**ENV, "PYTHONPATH": str(changed)})
    out, err = resumed.communicate(timeout=1800)
    assert resumed.returncode == 0, err[-3000:]
    return {"run": run, "killed": killed, "refused": (refused.returncode, r_err), "stdout": out, "stderr": err}


def test_killed_run_leaves_no_process_and_is_not_continued_by_accident(killed_and_resumed):
    k = killed_and_resumed["killed"]
    assert not k["reach_done_at_kill"], "the kill came after the stage finished: nothing was tested"
    assert k["orphans"] == [], "a stage's process outlived train all"
    rc, err = killed_and_resumed["refused"]
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and "stage reach was started and did not finish; --resume" in lines[0], err


def test_resume_continues_the_killed_stage_from_its_checkpoint(killed_and_resumed):
    run, k = killed_and_resumed["run"], killed_and_resumed["killed"]
    out = killed_and_resumed["stdout"]
    assert "resuming under the run's own code" in out  # the repository's code changed meanwhile
    doc = json.loads((run / P.RUN_FILE).read_text())
    assert doc["code"] == P.code_hash(run / "code") and len(doc["resumes"]) == 1
    assert "train all [1/8] flights: inputs unchanged, skipped" in out
    assert "train all [2/8] predictor: inputs unchanged, skipped" in out
    assert "train all [3/8] reach: resuming" in out
    for s in ("flights", "predictor"):  # untouched by the resume
        assert (run / s / P.STAGE_FILE).stat().st_mtime == k["mtimes"][s]
    log = (run / "reach" / "log.txt").read_text()
    summary = json.loads(log[log.rindex("\n{\n") + 1:])  # the command's last output: its summary
    assert summary["resumed_from"] == k["last_steps"] > 0  # continued, not restarted
    doc = json.loads((run / "reach" / P.STAGE_FILE).read_text())
    assert len(doc["attempts"]) == 2


def test_every_stage_is_done_with_its_manifest_and_the_report(killed_and_resumed):
    run = killed_and_resumed["run"]
    pipe = P.Pipeline(run, budget="smoke")
    for s in P.STAGES:
        assert pipe.state(s) == "done", s.name
        doc = json.loads((run / s.name / P.STAGE_FILE).read_text())
        assert doc["inputs"]["code"] == P.code_hash() and set(doc["outputs"]) == set(s.outputs)
        assert all(c.startswith("warpcatch ") for c in doc["commands"])
    for name in ("reach", "grasp", "gate"):  # the policies' manifests: one lineage, no --init-from
        man = json.loads((run / name / "out" / "model.json").read_text())
        assert "init_from" not in man["config"] and man["steps"] >= 256
    grasp = json.loads((run / "grasp" / "out" / "model.json").read_text())["config"]["task_config"]
    assert grasp["reach_checkpoint"] == str(run / "reach" / "out" / "model.pt")  # the run's own modules
    assert grasp["predictor_checkpoint"] == str(run / "predictor" / "out")
    gate = json.loads((run / "gate" / "out" / "model.json").read_text())["config"]["task_config"]
    assert gate["grasp_checkpoint"] == str(run / "grasp" / "out" / "model.pt")
    rep = json.loads((run / "report.json").read_text())
    assert [s["stage"] for s in rep["stages"]] == list(P.STAGE_NAMES) and all(s["done"] for s in rep["stages"])
    assert set(rep["table1"]["rows"]) == {"integrated", "switch-random", "switch-0.15", "noise-5", "noise-15",
                                          "perturbation"}
    assert rep["table1"]["rows"]["integrated"]["paper_same_objects_percent"] == 97.0  # the paper's ball, not its mean
    assert rep["units"]["*_percent"].startswith("percent") and rep["units"]["*_rate"].startswith("fraction")
    assert "| integrated |" in (run / "report.md").read_text()
    assert "train all: 6 stage(s) ran, 2 skipped" in killed_and_resumed["stdout"]


def test_a_second_call_skips_every_stage(killed_and_resumed):
    run = killed_and_resumed["run"]
    r = _train_all(run)
    out, err = r.communicate(timeout=600)
    assert r.returncode == 0, err
    assert out.count("inputs unchanged, skipped") == 8
    assert "train all: 0 stage(s) ran, 8 skipped" in out


def test_a_changed_output_makes_exactly_its_dependants_stale(killed_and_resumed, tmp_path):

    run = tmp_path / "copy"
    shutil.copytree(killed_and_resumed["run"], run, ignore=shutil.ignore_patterns(".lock"))
    pipe = P.Pipeline(run, budget="smoke")
    by = {s.name: s for s in P.STAGES}
    # a different quality network on disk: that stage is no longer done
    with open(run / "quality" / "out" / "model.pt", "ab") as f:
        f.write(b"\0")
    assert pipe.state(by["quality"]) == "stale"
    assert pipe.state(by["grasp"]) == "done"  # its input is quality's recorded output, until quality reruns
    # ... and once quality has rerun (its stage.json records new outputs) grasp's inputs differ
    doc = json.loads((run / "quality" / P.STAGE_FILE).read_text())
    doc["outputs"]["model.pt"] = "0" * 64
    (run / "quality" / P.STAGE_FILE).write_text(json.dumps(doc))
    states = {s.name: pipe.state(s) for s in P.STAGES}
    assert states["grasp"] == "stale"
    assert all(states[s] == "done" for s in ("flights", "predictor", "reach", "quality_data", "gate", "table1"))
    # another budget or recipe is another set of inputs for every stage
    assert all(P.Pipeline(run, budget="full").state(s) != "done" for s in P.STAGES)
    assert all(P.Pipeline(run, budget="smoke", recipe="paper").state(s) != "done" for s in P.STAGES)
    # ... and so is another robot for the stages that simulate it and those downstream of them
    other = {s.name: P.Pipeline(run, budget="smoke", robot="iiwa_allegro").state(s) for s in P.STAGES}
    assert other["flights"] == other["predictor"] == "done"  # the object's own stages: shared
    assert all(other[s] != "done" for s in ("reach", "grasp", "gate", "table1"))


def test_the_robot_goes_to_the_stages_that_simulate_it(tmp_path):
    by = {s.name: s for s in P.STAGES}
    pipe = P.Pipeline(tmp_path / "r", budget="smoke", robot="iiwa_allegro")
    for name in ("reach", "grasp", "gate", "table1"):
        cmd = pipe.commands(by[name])[0]
        assert cmd[-2:] == ["--robot", "iiwa_allegro"], cmd
    for name in ("flights", "predictor", "quality_data", "quality"):  # no robot, or the reaching policy's
        assert all("--robot" not in c for c in pipe.commands(by[name]))
    assert "robot" in pipe.inputs(by["reach"]) and "robot" not in P.Pipeline(tmp_path / "r").inputs(by["reach"])


def test_the_training_family_goes_to_the_policies_only(tmp_path):
    """--train-objects family (issue 30, ours): the grasping policy and the gate train on the
    catalog's 16 generated shapes; the other stages, their inputs and so their outputs, are the
    paper-object run's."""
    from warpcatch.assets.objects import load_catalog
    from warpcatch.configs import parse_assignments
    from warpcatch.errors import WarpcatchError

    by = {s.name: s for s in P.STAGES}
    paper = P.Pipeline(tmp_path / "r", budget="smoke")
    fam = P.Pipeline(tmp_path / "r", budget="smoke", train_objects="family")
    family = load_catalog(user=False).names("family")
    assert len(family) == 16
    for name in ("grasp", "gate"):
        (cmd,) = fam.commands(by[name])
        tasks = [cmd[i + 1] for i, a in enumerate(cmd) if a == "--task"]
        assert parse_assignments(tasks, "--task")["objects"] == family
        assert P._digest(fam.inputs(by[name])) != P._digest(paper.inputs(by[name]))
    for name in ("flights", "predictor", "reach", "quality_data", "quality", "table1"):
        assert fam.commands(by[name]) == paper.commands(by[name])
        assert P._digest(fam.inputs(by[name])) == P._digest(paper.inputs(by[name]))
    with pytest.raises(WarpcatchError, match="--train-objects 'shapes'"):
        P.Pipeline(tmp_path / "r", train_objects="shapes")


def test_a_resume_keeps_the_runs_training_objects(tmp_path, capsys):
    """``--resume`` without ``--train-objects`` continues the run's own setting (run.json), so a
    family run is not retrained on the paper's objects by a resume typed without the flag."""
    import json

    from warpcatch import cli

    run = tmp_path / "r"
    run.mkdir()
    (run / P.RUN_FILE).write_text(json.dumps({"budget": "smoke", "recipe": "ours", "train_objects": "family"}))
    for argv, family in ((["--resume"], True), ([], False), (["--resume", "--train-objects", "paper"], False)):
        assert cli.main(["train", "all", "--out", str(run), "--budget", "smoke", "--dry-run", *argv]) == 0
        grasp = [ln for ln in capsys.readouterr().out.splitlines() if "train grasp" in ln]
        assert len(grasp) == 1 and ('"family00"' in grasp[0]) == family, (argv, grasp)


def test_a_resume_under_the_runs_snapshot_passes_its_settings_on(tmp_path, monkeypatch):
    """The child that continues a run under its own code gets the run's budget, recipe, robot and
    training objects (so its stages' inputs, and their hashes, are the run's)."""
    import argparse

    seen = {}

    class Child:
        def __init__(self, argv, env, preexec_fn=None):
            seen["argv"], seen["env"] = argv, env

        def wait(self):
            return 0

    monkeypatch.setattr(P, "imported_package", lambda env: (tmp_path / "r" / "code" / "warpcatch").resolve())
    monkeypatch.setattr(P.subprocess, "Popen", Child)
    pipe = P.Pipeline(tmp_path / "r", budget="smoke", recipe="candidate", robot="iiwa_allegro", train_objects="family")
    args = argparse.Namespace(stages=None, ray=None)
    assert P._resume_from_snapshot(pipe, {"code": "x", "commit": "abc"}, args) == 0
    argv = seen["argv"][seen["argv"].index("train"):]
    assert argv == ["train", "all", "--out", str(pipe.run), "--budget", "smoke", "--recipe", "candidate", "--resume",
                    "--robot", "iiwa_allegro", "--train-objects", "family"]
    assert seen["env"]["PYTHONPATH"] == str(pipe.run / "code") and seen["env"]["WARPCATCH_COMMIT"] == "abc"


def test_a_run_reuses_the_stages_it_does_not_train(killed_and_resumed, tmp_path):
    """``--recipe candidate --stages grasp,gate,table1 --reuse RUN`` (the next lever's run, end
    to end at the smoke budget): the five earlier stages are copied from the finished run, each
    naming it, the candidate's grasping policy and gate train on the copied modules (with its
    touch and robustness settings) and Table I runs; the report names the reuse; a second call
    skips every stage; what cannot be reused is refused, before anything is written."""
    from warpcatch.errors import WarpcatchError

    src = killed_and_resumed["run"]
    run = tmp_path / "branch"
    r = _train_all(run, "--recipe", "candidate", "--stages", "grasp,gate,table1", "--reuse", str(src))
    out, err = r.communicate(timeout=900)
    assert r.returncode == 0, err[-3000:]
    early = ["flights", "predictor", "reach", "quality_data", "quality"]
    assert f"train all: stages {', '.join(early)} reused from {src}" in out
    doc = json.loads((run / P.RUN_FILE).read_text())
    assert doc["reused"]["run"] == str(src) and doc["reused"]["stages"] == early
    src_commit = json.loads((src / P.RUN_FILE).read_text())["commit"]
    for name in early:
        mine, theirs = (json.loads((d / name / P.STAGE_FILE).read_text()) for d in (run, src))
        assert mine["reused_from"]["run"] == str(src) and mine["reused_from"]["commit"] == src_commit
        assert mine["outputs"] == theirs["outputs"] and mine["inputs_hash"] == theirs["inputs_hash"]
    g = json.loads((run / "grasp" / P.STAGE_FILE).read_text())
    assert g["inputs"]["upstream"]["reach"] == json.loads((src / "reach" / P.STAGE_FILE).read_text())["outputs"]
    assert "reused_from" not in g and g["inputs"]["code"] == P.code_hash()
    for name in ("grasp", "gate"):  # the candidate's settings, on the copied modules
        task = json.loads((run / name / "out" / "model.json").read_text())["config"]["task_config"]
        assert task["observe_touch"] is True and tuple(task["action_latency"]) == (0, 2)
        assert task["reach_checkpoint"] == str(run / "reach" / "out" / "model.pt")
    rep = json.loads((run / "report.json").read_text())
    assert rep["reused"]["stages"] == early and rep["recipe"] == "candidate"
    assert [s["reused_from"] for s in rep["stages"]] == [str(src)] * 5 + [None] * 3
    md = (run / "report.md").read_text()
    assert f"{', '.join(early)} reused from `{src}`" in md and "reused) |" in md and "| integrated |" in md
    # a second call (a resume without --stages keeps the run's own) skips every stage
    again = _train_all(run, "--recipe", "candidate", "--stages", "grasp,gate,table1")
    assert again.communicate(timeout=300)[0].count("inputs unchanged, skipped") == 3
    assert json.loads((run / P.RUN_FILE).read_text())["reused"] == doc["reused"]  # still on record
    # refused: another budget, a policy of another recipe, the policies' other objects, all stages
    for kw, msg in (({"budget": "full", "only": {"grasp"}}, "its budget is 'smoke'"),
                    ({"budget": "smoke", "only": {"grasp"}, "recipe": "paper"}, "recipe 'ours', which differs"),
                    ({"budget": "smoke", "only": {"table1"}, "train_objects": "family"}, "--train-objects paper"),
                    ({"budget": "smoke"}, "name the stages this run trains"),
                    ({"budget": "smoke", "only": {"flights"}}, "need none of its stages"),
                    ({"budget": "smoke", "only": {"grasp"}, "robot": "iiwa_allegro"},
                     "stage reach simulates the robot")):
        with pytest.raises(WarpcatchError, match=msg):
            P.Pipeline(tmp_path / "other", reuse=src, **kw)
    # another robot's run lends only the objects' stages (flights, predictor)
    later = set(P.STAGE_NAMES) - {"flights", "predictor"}
    assert P.Pipeline(tmp_path / "other", budget="smoke", robot="iiwa_allegro", only=later, reuse=src).reused == [
        "flights", "predictor"]
    assert not (tmp_path / "other").exists()  # checks write nothing


def test_a_shipped_reused_module_names_the_run_that_trained_it(killed_and_resumed, tmp_path):
    """tools/ship_run.py on a run whose reach stage was reused: the reach manifest's lineage is
    the run that trained it, with the reusing run beside it."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("ship_run", ROOT / "tools" / "ship_run.py")
    ship_run = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ship_run)
    run = tmp_path / "branch"
    shutil.copytree(killed_and_resumed["run"], run, ignore=shutil.ignore_patterns(".lock", "code"))
    doc = json.loads((run / "reach" / P.STAGE_FILE).read_text())
    doc["reused_from"] = {"run": "/somewhere/first", "commit": "c0ffee", "code": "h", "command": "warpcatch train all",
                          "started": "then", "recipe": "ours"}
    (run / "reach" / P.STAGE_FILE).write_text(json.dumps(doc))
    dest = tmp_path / "checkpoints"
    dest.mkdir()
    ship_run.ship(run, checkpoints=dest)
    reach = json.loads((dest / "reach" / "model.json").read_text())["train_all"]
    assert (reach["run"], reach["commit"], reach["reused_by"]) == ("first", "c0ffee", "branch")
    grasp = json.loads((dest / "grasp" / "model.json").read_text())["train_all"]
    assert grasp["run"] == "branch" and "reused_by" not in grasp


def test_a_resume_keeps_the_runs_stages(tmp_path, capsys):
    """A run started with ``--stages`` (as a ``--reuse`` run is) resumes those stages only, so a
    resume typed without the flag does not retrain the reused ones."""
    from warpcatch import cli

    run = tmp_path / "r"
    run.mkdir()
    (run / P.RUN_FILE).write_text(json.dumps({"budget": "smoke", "recipe": "ours", "stages": ["gate", "table1"]}))
    assert cli.main(["train", "all", "--out", str(run), "--budget", "smoke", "--dry-run", "--resume"]) == 0
    assert [ln.split(":")[0] for ln in capsys.readouterr().out.splitlines() if not ln.startswith(" ")] == [
        "gate", "table1"]


def test_a_stage_started_under_other_inputs_is_refused_not_thrown_away(tmp_path):
    """A stage that was started (inputs.json) and did not finish (no stage.json), under inputs
    that have changed since (the code edited, usually): without --resume the call is refused in
    one line, rather than the stage trained again from its start, its checkpoint deleted."""
    from warpcatch.errors import WarpcatchError

    pipe = P.Pipeline(tmp_path / "r", budget="smoke")
    stage = next(s for s in P.STAGES if s.name == "flights")
    folder = tmp_path / "r" / "flights"
    folder.mkdir(parents=True)
    (folder / P.INPUTS_FILE).write_text(json.dumps({"inputs_hash": "not these inputs", "attempts": []}))
    (folder / "keep.txt").write_text("a checkpoint")
    assert pipe.state(stage) == "stale"
    with pytest.raises(WarpcatchError, match="stage flights was started under other inputs .* --resume continues it"):
        pipe.check_start(resume=False)
    pipe.check_start(resume=True)  # a resume decides under the run's own code
    assert (folder / "keep.txt").exists()
    # a finished stage whose inputs changed is simply trained again: no refusal
    (folder / P.STAGE_FILE).write_text(json.dumps({"inputs_hash": "not these inputs"}))
    pipe.check_start(resume=False)


def test_two_runs_into_one_folder_the_second_is_refused(tmp_path):
    from warpcatch.errors import WarpcatchError

    with P.run_lock(tmp_path):
        with pytest.raises(WarpcatchError, match="another `warpcatch train all` is running into this folder"):
            with P.run_lock(tmp_path):
                pass


def test_the_paper_recipe_is_the_task_defaults():
    from warpcatch.learn.recipes import get_recipe
    from warpcatch.tasks.registry import config_class

    for name in ("reach", "grasp", "gate"):
        ours, paper = get_recipe(name), get_recipe(name, "paper")
        assert {o.key for o in paper.task_overrides} <= {"catch_x", "catch_radius", "episode_time"}
        assert ours.task_overrides != paper.task_overrides
        assert not paper.ppo.mask_unused_actions
    cfg = config_class("gate")()
    assert cfg.grasp_prior == "none" and cfg.gate_prior == "none" and cfg.soft_catch == "paper"
    assert cfg.reach_servo_gain == 0.0 and cfg.hold_reward == 0.0 and cfg.approach == "paper"


def test_the_candidate_recipe_is_ours_plus_robustness_and_touch():
    """--recipe candidate: our recipe unchanged, plus the robustness and touch settings on trial."""
    from warpcatch.learn.recipes import get_recipe

    assert get_recipe("reach", "candidate") == get_recipe("reach")
    for name in ("grasp", "gate"):
        ours, cand = get_recipe(name), get_recipe(name, "candidate")
        assert cand.ppo == ours.ppo and cand.run == ours.run
        assert cand.task_overrides[:len(ours.task_overrides)] == ours.task_overrides
        extra = cand.task_options()
        assert extra["action_latency"] == (0, 2) and extra["arm_gain_scale"] == (0.7, 1.3)
        assert extra["observe_touch"] is True


def test_shipping_a_run_copies_each_module_with_its_lineage(killed_and_resumed, tmp_path):
    """tools/ship_run.py: every module of the finished smoke run, its manifest naming the run and
    stage, the gate's with the run's Table I; the resume state stays behind."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("ship_run", Path(__file__).resolve().parents[1] / "tools" /
                                                  "ship_run.py")
    ship_run = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ship_run)
    run = killed_and_resumed["run"]
    dest = tmp_path / "checkpoints"
    dest.mkdir()
    (dest / "grasp").mkdir()
    (dest / "grasp" / "old.txt").write_text("the module before")
    ship_run.ship(run, checkpoints=dest)
    assert sorted(p.name for p in dest.iterdir()) == ["gate", "grasp", "predictor_stream", "quality", "reach"]
    assert not (dest / "grasp" / "old.txt").exists() and not (dest / "reach" / "last.pt").exists()
    for folder, manifest in (("reach", "model.json"), ("predictor_stream", "predictor.json")):
        m = json.loads((dest / folder / manifest).read_text())
        assert m["train_all"]["run"] == run.name and m["train_all"]["budget"] == "smoke"
        assert m["train_all"]["stage_inputs_hash"] == json.loads((run / folder.split("_")[0] / P.STAGE_FILE)
                                                                 .read_text())["inputs_hash"]
    t1 = json.loads((run / "table1" / "out" / "table1.json").read_text())
    gate = json.loads((dest / "gate" / "model.json").read_text())
    assert gate["evaluation_table1"]["mean_success_percent"]["integrated"] == t1["table"]["integrated"]["avg"]
    from warpcatch.policies import load_policy

    load_policy(dest / "grasp")  # what was shipped loads


def test_an_unfinished_run_is_not_shipped(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("ship_run", Path(__file__).resolve().parents[1] / "tools" /
                                                  "ship_run.py")
    ship_run = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ship_run)
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / P.RUN_FILE).write_text(json.dumps({"format": "warpcatch-train-all"}))
    with pytest.raises(SystemExit, match="not done: flights"):
        ship_run.ship(tmp_path / "r", checkpoints=tmp_path / "c")
