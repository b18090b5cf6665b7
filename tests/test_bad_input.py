"""Bad input, tried as a hostile new user would, on every command (docs/architecture.md, "Bad input").

Each case of :data:`CASES` runs ``warpcatch ARGS`` in an empty folder (after writing the
files the case needs) and asserts: exit code 2, exactly one line on stderr that names the
fault, no traceback, and nothing new on disk. A new command joins by adding its cases here.
The layering of config values (a ``--config`` file beats a default and loses to a flag) is
tested for every command that takes ``--config`` below the table.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from warpcatch import cli


def _quality_files() -> dict:
    """A quality dataset (header, rows, index) of 4 rows, and its faulty twins."""
    import io
    import json

    import numpy as np

    from warpcatch.learn import quality as Q

    def npy(a):
        buf = io.BytesIO()
        np.save(buf, a)
        return buf.getvalue()

    header = json.dumps({"format": Q.FORMAT, "format_version": Q.FORMAT_VERSION, "n_rows": 4, "config": {"m": 2},
                         "columns": {k: [s.start, s.stop] for k, s in Q.column_slices().items()}})
    rows = np.ones((4, Q.NCOL), np.float32)
    index = np.zeros((4, len(Q.INDEX_COLUMNS)), np.int64)
    index[2:, 4] = 1
    nan_rows = rows.copy()
    nan_rows[1, 2] = np.nan
    out = {}
    for name, r in (("qcut", npy(rows)[:100]), ("qnan", npy(nan_rows))):
        out.update({f"{name}/header.json": header, f"{name}/rows.npy": r, f"{name}/index.npy": npy(index)})
    return out


MESH_OK = "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
# files a case can ask for: name -> content (bytes or text)
FILES = {
    "afile": "not a folder\n",
    # a train all run whose flights stage was started under other inputs and did not finish
    "stale/flights/inputs.json": '{"inputs_hash": "other inputs", "attempts": []}\n',
    "empty.pt": b"",
    "random.pt": bytes(range(256)) * 8,  # not a zip: torch's own message speaks of weights_only
    "damaged.pt": b"PK\x03\x04" + b"\0" * 64,  # a zip's start, nothing after: torch's message speaks of miniz
    "nan.obj": MESH_OK.replace("v 0.05 0 0", "v nan 0 0"),
    "huge_sphere.toml": 'version = 1\n[[object]]\nname = "big"\nsplit = "test"\nlabel = "big"\nmass = 0.3\n'
                        '[[object.part]]\ntype = "sphere"\nsize = [1e300]\n',
    "typo_key.toml": 'version = 1\n[[object]]\nname = "b"\nsplit = "test"\nmas = 0.3\n'
                     '[[object.part]]\ntype = "sphere"\nsize = [0.03]\n',
    "version_2.toml": 'version = 2\n',
    "empty.obj": "",
    "garbage.stl": "this is not a mesh\n",
    "flat.obj": "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nf 1 2 3\nf 2 4 3\n",
    "ok.obj": MESH_OK,
    "objs/evil/evil.urdf": '<robot name="e"><link name="b"><collision><geometry><mesh filename="../../ok.obj"/>'
                           '</geometry></collision></link></robot>',
    "arm.urdf": '<robot name="a"><link name="base"/><link name="tool"/><joint name="j" type="revolute">'
                '<parent link="base"/><child link="tool"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" '
                'effort="1" velocity="1"/></joint></robot>',
    "hand.urdf": '<robot name="h"><link name="palm"/><link name="finger"/><joint name="f" type="revolute">'
                 '<parent link="palm"/><child link="finger"/><axis xyz="0 1 0"/><limit lower="0" upper="1" '
                 'effort="1" velocity="1"/></joint></robot>',
    "emptydir/.keep": "",
    "n_nan.toml": "n = nan\n",
    "n_text.toml": 'n = "ten"\n',
    "n_huge.toml": "n = 1e30\n",
    "fraction.toml": "test_fraction = 5\n",
    "flights_unknown.toml": "colour = 1\n",
    "ppo_text.toml": '[ppo]\nn_steps = "ten"\n',
    "ppo_nan.toml": "[ppo]\nlearning_rate = nan\n",
    "mask_text.toml": '[ppo]\nmask_unused_actions = "yes"\n',
    "task_inf.toml": "[task]\ntermination_penalty = inf\n",
    "unknown_table.toml": "[optimizer]\nlr = 1\n",
    "predictor_zero.toml": "hidden = 0\n",
    **_quality_files(),
}
QCUT = [k for k in FILES if k.startswith("qcut/")]
QNAN = [k for k in FILES if k.startswith("qnan/")]

# tiny runs; --steps bounds a case that would wrongly start training (it then ends in seconds and fails)
R = ["--num-envs", "16", "--shards", "1", "--n-steps", "16", "--batch-size", "128", "--no-progress", "--steps", "64"]

# (id, files, argv, text the one error line must contain)

HAVE_RAY = importlib.util.find_spec("ray") is not None
CASES = [
    # convert
    ("convert-output-is-a-folder", ["afile"], ["convert", "robots/x.urdf", "-o", "."], "is a folder"),
    ("convert-output-under-a-file", ["afile"], ["convert", "X.urdf", "-o", "afile/out.xml"], "is not a folder"),
    ("convert-output-unwritable", [], ["convert", "X.urdf", "-o", "/sys/warpcatch-test/out.xml"], "cannot"),
    ("convert-print-kv-without-spec", [], ["convert", "X.urdf", "--print-kv", "-o", "out.xml"], "needs --spec"),
    # assemble
    ("assemble-arm-missing", [], ["assemble", "nothere.urdf", "hand.urdf", "--parent", "l", "-o", "o.urdf"],
     "nothere.urdf"),
    ("assemble-parent-unknown", ["arm.urdf", "hand.urdf"], ["assemble", "arm.urdf", "hand.urdf", "--parent", "nope",
                                                             "-o", "o.urdf"], "no link 'nope'"),
    ("assemble-name-clash", ["arm.urdf"], ["assemble", "arm.urdf", "arm.urdf", "--parent", "tool", "-o", "o.urdf"],
     "is also the arm's"),
    ("assemble-xyz-two-numbers", ["arm.urdf", "hand.urdf"], ["assemble", "arm.urdf", "hand.urdf", "--parent", "tool",
                                                             "--xyz", "0,1", "-o", "o.urdf"], "--xyz"),
    ("assemble-output-is-a-folder", ["arm.urdf", "hand.urdf"], ["assemble", "arm.urdf", "hand.urdf", "--parent",
                                                                "tool", "-o", "."], "is a folder"),
    # --robot, on the commands that simulate
    ("train-reach-robot-unknown", [], ["train", "reach", "--robot", "nope", "--out", "r", *R], "no robot 'nope'"),
    ("train-grasp-robot-folder-empty", ["emptydir/.keep"], ["train", "grasp", "--robot", "emptydir", "--out", "r",
                                                            *R], "expected one robot spec"),
    ("train-all-robot-unknown", [], ["train", "all", "--robot", "nope", "--out", "r"], "no robot 'nope'"),
    ("eval-catch-robot-unknown", [], ["eval", "catch", "--scenario", "integrated", "--robot", "nope"],
     "no robot 'nope'"),
    ("eval-table1-robot-untrained", [], ["eval", "table1", "--robot", "iiwa_allegro"], "has no grasp checkpoint"),
    ("eval-robot-robot-unknown", [], ["eval", "robot", "--robot", "nope"], "no robot 'nope'"),
    ("demo-robot-unknown", [], ["demo", "--robot", "nope", "--out", "d"], "no robot 'nope'"),
    ("bench-sim-robot-unknown", [], ["bench", "sim", "--robot", "nope"], "no robot 'nope'"),
    ("bench-catchability-robot-unknown", [], ["bench", "catchability", "--robot", "nope", "--throws", "2"],
     "no robot 'nope'"),
    # objects
    ("import-mass-huge", [], ["objects", "import", "nan.obj", "--name", "o", "--mass", "1e30", "--catalog", "c/u.toml"],
     "mass must be"),
    ("import-mass-nan", [], ["objects", "import", "nan.obj", "--name", "o", "--mass", "nan", "--catalog", "c/u.toml"],
     "mass must be"),
    ("import-nan-vertex", ["nan.obj"], ["objects", "import", "nan.obj", "--name", "o", "--catalog", "c/d/u.toml"],
     "non-finite"),
    ("import-scale-zero", ["nan.obj"], ["objects", "import", "nan.obj", "--name", "o", "--scale", "0"], "--scale"),
    ("import-split-family", ["nan.obj"], ["objects", "import", "nan.obj", "--name", "o", "--split", "family"],
     "invalid choice"),
    ("catalog-unknown-key", ["typo_key.toml"], ["objects", "list", "--catalog", "typo_key.toml"],
     "unknown key(s) mas"),
    ("catalog-other-version", ["version_2.toml"], ["objects", "list", "--catalog", "version_2.toml"],
     "catalog version 2"),
    ("catalog-huge-sphere", ["huge_sphere.toml"], ["objects", "list", "--catalog", "huge_sphere.toml"], "size"),
    # demo
    ("demo-throws-0", [], ["demo", "--throws", "0"], "--throws 0: must be >= 1"),
    ("demo-throws-text", [], ["demo", "--throws", "many"], "--throws"),
    ("demo-throws-huge", [], ["demo", "--throws", "1e30"], "--throws"),
    ("demo-unknown-device", [], ["demo", "--device", "gpu9"], "no such Warp device"),
    ("demo-unknown-object", [], ["demo", "--objects", "cylinder0,teapot"], "teapot"),
    ("demo-out-is-a-file", ["afile"], ["demo", "--out", "afile"], "is not a folder"),
    ("demo-throws-text", [], ["demo", "--throws", "four"], "expected an integer"),
    # bench
    ("bench-nworld-0", [], ["bench", "sim", "--nworld", "0"], "--nworld 0"),
    ("bench-seconds-0", [], ["bench", "sim", "--seconds", "0"], "--seconds 0"),
    ("bench-shards-0", [], ["bench", "sim", "--shards", "0"], "--shards 0"),
    ("bench-unknown-object", [], ["bench", "sim", "--object", "teapot"], "teapot"),
    ("bench-what-unknown", [], ["bench", "speed"], "invalid choice"),
    ("catchability-throws-0", [], ["bench", "catchability", "--throws", "0"], "--throws 0: must be >= 1"),
    ("catchability-throws-text", [], ["bench", "catchability", "--throws", "many"], "expected an integer"),
    ("catchability-start-short", [], ["bench", "catchability", "--start", "1,2,3"], "the robot's arm has 7 joints"),
    ("catchability-start-nan", [], ["bench", "catchability", "--start", "0,0,0,-1,0,1,nan"], "not NaN"),
    ("catchability-start-outside-range", [], ["bench", "catchability", "--throws", "1", "--start", "0,0,0,0,0,1,0"],
     "joint 4 = 0 is outside its range"),
    ("catchability-unknown-object", [], ["bench", "catchability", "--objects", "cylinder0,teapot"], "teapot"),
    ("catchability-ik-seeds-0", [], ["bench", "catchability", "--ik-seeds", "0"], "--ik-seeds 0"),
    ("catchability-sim-flag", [], ["bench", "catchability", "--nworld", "4"], "unrecognized arguments"),
    # data flights
    ("flights-n-0", [], ["data", "flights", "--n", "0"], "--n 0"),
    ("flights-n-1e12-text", [], ["data", "flights", "--n", "1e12"], "expected an integer"),
    ("flights-n-too-many", [], ["data", "flights", "--n", "1000000000000"], "must be <= 1e+06"),
    ("flights-config-nan", ["n_nan.toml"], ["data", "flights", "--config", "n_nan.toml"], "n_nan.toml"),
    ("flights-config-text", ["n_text.toml"], ["data", "flights", "--config", "n_text.toml"], "expected an integer"),
    ("flights-config-1e30", ["n_huge.toml"], ["data", "flights", "--config", "n_huge.toml"], "expected an integer"),
    ("flights-test-fraction-5", ["fraction.toml"], ["data", "flights", "--config", "fraction.toml"], "test_fraction"),
    ("flights-config-unknown", ["flights_unknown.toml"], ["data", "flights", "--config", "flights_unknown.toml"],
     "unknown FlightsConfig option"),
    ("flights-out-is-a-file", ["afile"], ["data", "flights", "--n", "4", "--out", "afile"], "is not a folder"),
    ("flights-unknown-device", [], ["data", "flights", "--n", "4", "--device", "gpu9", "--out", "f"],
     "no such Warp device"),
    ("flights-config-missing", [], ["data", "flights", "--config", "nothere.toml"], "nothere.toml"),
    ("flights-ray-bad-address", [], ["data", "flights", "--n", "4", "--ray", "nohost", "--out", "f"],
     "argument --ray: expected auto, HOST:PORT or ray://HOST:PORT, got 'nohost'"),
    ("flights-ray-nothing-there", [], ["data", "flights", "--n", "4", "--ray", "127.0.0.1:1", "--out", "f"],
     # without Ray installed (CI installs .[test,bench]) the same flag is refused for that reason
     "--ray 127.0.0.1:1: no Ray cluster there" if HAVE_RAY else "--ray needs Ray: pip install"),
    # train reach
    ("reach-steps-0", [], ["train", "reach", "--out", "r", *R, "--steps", "0"], "--steps 0"),
    ("reach-lr-nan", [], ["train", "reach", "--lr", "nan", "--out", "r", *R], "--lr nan"),
    ("reach-batch-size-0", [], ["train", "reach", *R, "--batch-size", "0", "--out", "r"], "--batch-size 0"),
    ("reach-batch-over-rollout", [], ["train", "reach", *R, "--batch-size", "4096", "--out", "r"],
     "larger than a rollout"),
    ("reach-num-envs-0", [], ["train", "reach", *R, "--num-envs", "0", "--out", "r"], "--num-envs 0"),
    ("reach-task-nan-weights", [], ["train", "reach", *R, "--task", "reward_weights=[nan,1,1]", "--out", "r"],
     "reward_weights"),
    ("reach-task-text", [], ["train", "reach", *R, "--task", 'episode_time="long"', "--out", "r"], "expected a number"),
    ("reach-task-unknown", [], ["train", "reach", *R, "--task", "colour=1", "--out", "r"], "colour"),
    ("reach-config-ppo-text", ["ppo_text.toml"], ["train", "reach", *R, "--config", "ppo_text.toml", "--out", "r"],
     "[ppo] n_steps"),
    ("reach-config-ppo-nan", ["ppo_nan.toml"], ["train", "reach", *R, "--config", "ppo_nan.toml", "--out", "r"],
     "learning_rate"),
    ("reach-config-task-inf", ["task_inf.toml"], ["train", "reach", *R, "--config", "task_inf.toml", "--out", "r"],
     "termination_penalty"),
    ("reach-config-unknown-table", ["unknown_table.toml"],
     ["train", "reach", *R, "--config", "unknown_table.toml", "--out", "r"], "unknown table"),
    ("reach-out-is-a-file", ["afile"], ["train", "reach", *R, "--out", "afile"], "is not a folder"),
    ("reach-resume-nothing", [], ["train", "reach", *R, "--out", "r", "--resume"], "no checkpoint to resume"),
    ("reach-init-from-missing", [], ["train", "reach", *R, "--init-from", "nothere.pt", "--out", "r"], "nothere.pt"),
    ("reach-init-from-empty", ["empty.pt"], ["train", "reach", *R, "--init-from", "empty.pt", "--out", "r"],
     "empty.pt"),
    ("reach-init-from-gate", [], ["train", "reach", *R, "--out", "r", "--init-from",
                                  str(Path(__file__).resolve().parents[1] / "checkpoints/gate/model.pt")],
     "--init-from checkpoint is for task 'gate'"),
    # eval reach
    ("eval-reach-empty-checkpoint", ["empty.pt"], ["eval", "reach", "--checkpoint", "empty.pt"], "empty.pt"),
    ("eval-reach-random-checkpoint", ["random.pt"], ["eval", "reach", "--checkpoint", "random.pt"],
     "random.pt: not a readable checkpoint: not a torch checkpoint"),
    ("eval-grasp-damaged-checkpoint", ["damaged.pt"], ["eval", "grasp", "--checkpoint", "damaged.pt"],
     "damaged.pt: not a readable checkpoint: a damaged zip archive"),
    ("eval-reach-episodes-0", [], ["eval", "reach", "--episodes", "0"], "--episodes"),
    ("eval-reach-num-envs-0", [], ["eval", "reach", "--num-envs", "0"], "--num-envs"),
    ("eval-reach-task-text", [], ["eval", "reach", "--scripted", "--task", 'success_time="soon"'],
     "expected a number"),
    # train / eval predictor
    ("predictor-hidden-0", [], ["train", "predictor", "--hidden", "0", "--out", "p"], "--hidden 0"),
    ("predictor-epochs-0", [], ["train", "predictor", "--epochs", "0", "--out", "p"], "--epochs 0"),
    ("predictor-lr-nan", [], ["train", "predictor", "--lr", "nan", "--out", "p"], "--lr nan"),
    ("predictor-config-zero", ["predictor_zero.toml"], ["train", "predictor", "--config", "predictor_zero.toml"],
     "hidden"),
    ("predictor-no-data", [], ["train", "predictor", "--data", "nothere", "--out", "p"], "nothere"),
    ("eval-predictor-max-flights-negative", [], ["eval", "predictor", "--max-flights", "-3"], "--max-flights"),
    ("eval-predictor-max-flights-0", [], ["eval", "predictor", "--max-flights", "0"], "--max-flights"),
    ("eval-predictor-empty-checkpoint", ["empty.pt"], ["eval", "predictor", "--checkpoint", "empty.pt"], "empty.pt"),
    # train / eval grasp, bench catch
    ("grasp-num-envs-0", [], ["train", "grasp", *R, "--num-envs", "0", "--out", "g"], "--num-envs 0"),
    ("grasp-config-mask-text", ["mask_text.toml"], ["train", "grasp", *R, "--config", "mask_text.toml", "--out", "g"],
     "mask_unused_actions"),
    ("grasp-task-unknown", [], ["train", "grasp", *R, "--task", "colour=1", "--out", "g"], "colour"),
    ("grasp-task-switch-nan", [], ["train", "grasp", *R, "--task", "switch_time=[nan,0.2]", "--out", "g"],
     "switch_time"),
    ("grasp-task-catch-x-reversed", [], ["train", "grasp", *R, "--task", "catch_x=[0.7,0.0]", "--out", "g"],
     "catch_x"),
    ("grasp-task-catch-radius-0", [], ["train", "grasp", *R, "--task", "catch_radius=0", "--out", "g"],
     "catch_radius"),
    ("grasp-task-hold-reference-unknown", [], ["train", "grasp", *R, "--task", "hold_reference=tips", "--out", "g"],
     "hold_reference"),
    ("grasp-task-reach-servo-gain-negative", [], ["train", "grasp", *R, "--task", "reach_servo_gain=-1", "--out", "g"],
     "reach_servo_gain"),
    ("grasp-task-obs-fit-2", [], ["train", "grasp", *R, "--task", "obs_fit=2", "--out", "g"], "obs_fit"),
    ("grasp-task-obs-fit-over-100", [], ["train", "grasp", *R, "--task", "obs_fit=101", "--out", "g"], "obs_fit"),
    ("grasp-task-prior-close-over-1", [], ["train", "grasp", *R, "--task", "prior_close=1.5", "--out", "g"],
     "prior_close"),
    ("grasp-task-obs-break-without-fit", [], ["train", "grasp", *R, "--task", "obs_fit=0", "--task", "obs_break=10",
                                                     "--out", "g"],
     "obs_break"),
    ("grasp-task-obs-break-1", [], ["train", "grasp", *R, "--task", "obs_fit=30", "--task", "obs_break=1", "--out",
                                    "g"], "obs_break"),
    ("grasp-task-obs-hold-without-break", [], ["train", "grasp", *R, "--task", "obs_fit=30", "--task", "obs_break=0",
                                               "--task", "obs_hold=10", "--out", "g"], "obs_hold"),
    ("grasp-task-obs-noise-levels-without-noise", [], ["train", "grasp", *R, "--task", "obs_noise=[0.0, 0.0]",
                                                       "--task", "obs_noise_levels=[0.0, 1.0]", "--out", "g"],
     "obs_noise_levels"),
    ("grasp-task-obs-noise-levels-over-1", [], ["train", "grasp", *R, "--task", "obs_noise=[0.05, 5.0]", "--task",
                                                "obs_noise_levels=[0.0, 2.0]", "--out", "g"], "obs_noise_levels"),
    ("grasp-task-obs-near-without-hold", [], ["train", "grasp", *R, "--task", "obs_fit=30", "--task", "obs_break=10",
                                              "--task", "obs_hold=0", "--task", "obs_near=0.1", "--out", "g"],
     "obs_near"),
    ("grasp-task-approach-unknown", [], ["train", "grasp", *R, "--task", "approach='sideways'", "--out", "g"],
     "approach"),
    ("eval-grasp-empty-checkpoint", ["empty.pt"], ["eval", "grasp", "--checkpoint", "empty.pt"], "empty.pt"),
    ("eval-grasp-switch-range-reversed", [], ["eval", "grasp", "--switch-time-range", "0.3,0.1"],
     "--switch-time-range"),
    ("eval-grasp-switch-time-nan", [], ["eval", "grasp", "--switch-time", "nan"], "--switch-time"),
    ("eval-grasp-unknown-object", [], ["eval", "grasp", "--objects", "teapot"], "teapot"),
    ("eval-grasp-reach-policy", [], ["eval", "grasp", "--checkpoint",
                                     str(Path(__file__).resolve().parents[1] / "checkpoints/reach/model.pt")],
     "not the catching task"),
    ("bench-catch-nworld-0", [], ["bench", "catch", "--nworld", "0"], "--nworld"),
    ("bench-catch-predict-every-0", [], ["bench", "catch", "--predict-every", "0"], "--predict-every"),
    ("bench-catch-latency-text", [], ["bench", "catch", "--latency", "some"], "--latency"),
    ("bench-catch-objects-unknown", [], ["bench", "catch", "--objects", "teapot"], "unknown object"),
    ("bench-catch-no-predictor", [], ["bench", "catch", "--predictor", "nothere"], "nothere"),
    ("bench-catch-empty-predictor", ["empty.pt"], ["bench", "catch", "--predictor", "empty.pt"], "empty.pt"),
    # train / eval gate, eval catch / table1
    ("gate-epochs-0", [], ["train", "gate", *R, "--epochs", "0", "--out", "g"], "--epochs 0"),
    ("gate-task-unknown", [], ["train", "gate", *R, "--task", "colour=1", "--out", "g"], "colour"),
    ("gate-prior-unknown", [], ["train", "gate", *R, "--task", "gate_prior='soft'", "--out", "g"], "gate_prior"),
    ("grasp-task-arm-gain-scale-reversed", [], ["train", "grasp", *R, "--task", "arm_gain_scale=[1.5,0.5]",
                                                "--out", "g"], "arm_gain_scale"),
    ("grasp-task-action-latency-reversed", [], ["train", "grasp", *R, "--task", "action_latency=[2,1]", "--out", "g"],
     "action_latency"),
    ("grasp-task-action-latency-too-long", [], ["train", "grasp", *R, "--task", "action_latency=[0,50]",
                                                "--out", "g"], "action_latency"),
    ("gate-task-action-rate-penalty", [], ["train", "gate", *R, "--task", "action_rate_penalty=0.5", "--out", "g"],
     "action_rate_penalty"),
    ("grasp-task-action-rate-penalty-negative", [], ["train", "grasp", *R, "--task", "action_rate_penalty=-1",
                                                     "--out", "g"], "action_rate_penalty"),
    ("eval-gate-empty-checkpoint", ["empty.pt"], ["eval", "gate", "--checkpoint", "empty.pt"], "empty.pt"),
    ("eval-gate-figure-trials-0", [], ["eval", "gate", "--figure-trials", "0"], "--figure-trials"),
    ("eval-gate-seed-negative", [], ["eval", "gate", "--seed", "-1"], "--seed"),
    ("eval-gate-shards-0", [], ["eval", "gate", "--shards", "0"], "--shards"),
    ("eval-gate-num-envs-0", [], ["eval", "gate", "--num-envs", "0"], "--num-envs"),
    ("eval-gate-out-is-a-file", ["afile"], ["eval", "gate", "--episodes", "1", "--out", "afile"], "is not a folder"),
    ("eval-catch-unknown-scenario", [], ["eval", "catch", "--scenario", "windy"], "--scenario"),
    ("eval-catch-record-without-out", [], ["eval", "catch", "--scenario", "integrated", "--record", "1"], "--out"),
    ("eval-catch-record-negative", [], ["eval", "catch", "--scenario", "integrated", "--record", "-1"], "--record"),
    # replay
    ("replay-missing-record", [], ["replay", "nothere.npz"], "nothere.npz"),
    ("replay-not-a-record", ["afile"], ["replay", "afile"], "not a throw record"),
    ("eval-catch-trials-0", [], ["eval", "catch", "--scenario", "switch-0.15", "--trials", "0"], "--trials"),
    ("eval-catch-no-grasp", [], ["eval", "catch", "--scenario", "switch-0.15", "--grasp", "nothere"], "nothere"),
    ("eval-catch-unknown-object", [], ["eval", "catch", "--scenario", "switch-0.15", "--objects", "teapot"],
     "teapot"),
    # eval catch on meshes: each bad file is one line naming it (tests/test_meshes.py: with good ones beside it)
    *[(f"eval-catch-mesh-{k}", fs, ["eval", "catch", "--scenario", "switch-0.15", "--catalog", "c/u.toml", *a], t)
      for k, fs, a, t in [
          ("nan", ["nan.obj"], ["--mesh", "nan.obj"], "nan.obj: mesh has non-finite"),
          ("empty", ["empty.obj"], ["--mesh", "empty.obj"], "empty.obj"),
          ("not-a-mesh", ["garbage.stl"], ["--mesh", "garbage.stl"], "garbage.stl"),
          ("degenerate", ["flat.obj"], ["--mesh", "flat.obj"], "flat.obj: object is only 0 m thick"),
          ("absurd-size", ["ok.obj"], ["--mesh", "ok.obj", "--scale", "1000"], "ok.obj: object is 50 m across"),
          ("absurd-mass", ["ok.obj"], ["--mesh", "ok.obj", "--mass", "1e30"], "mass must be a number of kg"),
          ("missing", [], ["--mesh", "nothere.stl"], "nothere.stl: file not found"),
          ("format", ["afile"], ["--mesh", "afile"], "unsupported mesh format"),
          ("urdf-outside", ["ok.obj", "objs/evil/evil.urdf"], ["--objects-dir", "objs"], "lies outside"),
          ("dir-missing", [], ["--objects-dir", "nodir"], "nodir: folder not found"),
          ("scale-and-fit", ["ok.obj"], ["--mesh", "ok.obj", "--scale", "2", "--fit-size", "0.1"], "not allowed with"),
          ("fit-size-nan", ["ok.obj"], ["--mesh", "ok.obj", "--fit-size", "nan"], "--fit-size"),
      ]],
    ("demo-catalog-missing", [], ["demo", "--catalog", "nothere.toml"], "nothere.toml: catalog file not found"),
    ("eval-table1-no-gate", [], ["eval", "table1", "--gate", "nogate", "--grasp",
                                 str(Path(__file__).resolve().parents[1] / "checkpoints/reach")], "nogate"),
    ("eval-table1-shards-0", [], ["eval", "table1", "--shards", "0"], "--shards"),
    ("eval-table1-ray-bad-port", [], ["eval", "table1", "--ray", "head:99999"], "argument --ray"),
    # data / train / eval quality
    ("data-quality-n-0", [], ["data", "quality", "--n", "0", "--out", "q"], "--n 0"),
    ("data-quality-reach-time-nan", [], ["data", "quality", "--reach-time", "nan", "--out", "q"], "--reach-time nan"),
    ("data-quality-out-is-a-file", ["afile"], ["data", "quality", "--out", "afile"], "is not a folder"),
    ("data-quality-ray-no-port", [], ["data", "quality", "--ray", "ray://head", "--out", "q"], "argument --ray"),
    ("data-quality-empty-reach", ["empty.pt"], ["data", "quality", "--n", "1", "--m", "2", "--k", "1", "--nworld", "4",
                                                "--shards", "1", "--reach", "empty.pt", "--out", "q", "--quiet"],
     "empty.pt"),
    ("eval-robot-unknown-object", [], ["eval", "robot", "--objects", "nope"], "nope"),
    ("eval-robot-servo-dt", [], ["eval", "robot", "--servo-dt", "0.003"], "--servo-dt"),
    ("eval-robot-latency", [], ["eval", "robot", "--latency-ticks", "-1"], "--latency-ticks"),
    ("eval-robot-latency-ms-tick", [], ["eval", "robot", "--latency-ms", "20"], "--latency-ms"),
    ("eval-robot-latency-ms-fraction", [], ["eval", "robot", "--latency-ms", "2.5"], "--latency-ms"),
    ("eval-robot-gain-scale-0", [], ["eval", "robot", "--gain-scale", "0"], "--gain-scale"),
    ("eval-robot-trials-0", [], ["eval", "robot", "--trials", "0"], "--trials"),
    ("eval-robot-dropout", [], ["eval", "robot", "--dropout", "1.5"], "--dropout"),
    ("eval-reach-seed-negative", [], ["eval", "reach", "--seed", "-5"], "--seed"),
    ("train-reach-seed-huge", [], ["train", "reach", "--seed", "99999999999999999999", "--out", "r"], "--seed"),
    ("eval-grasp-seed-negative", [], ["eval", "grasp", "--seed", "-1"], "--seed"),
    ("train-reach-into-checkpoints", [], ["train", "reach", "--out", str(Path(cli.__file__).parents[1] / "checkpoints"
                                                                         / "reach")], "shipped checkpoints/"),
    ("eval-quality-data-missing", [], ["eval", "quality", "--data", "nothere/eval"], "no quality dataset there"),
    ("eval-catch-objects-empty", [], ["eval", "catch", "--scenario", "integrated", "--objects", ""],
     "name at least one object"),
    ("eval-table1-objects-twice", [], ["eval", "table1", "--objects", "ball,ball"], "ball named twice"),
    ("train-all-stages-unknown", [], ["train", "all", "--stages", "nope", "--out", "r"], "--stages 'nope'"),
    ("train-all-budget-unknown", [], ["train", "all", "--budget", "huge", "--out", "r"], "invalid choice"),
    ("train-all-train-objects-unknown", [], ["train", "all", "--train-objects", "shapes", "--out", "r"],
     "invalid choice"),
    ("objects-list-split-unknown", [], ["objects", "list", "--split", "shapes"], "invalid choice"),
    ("train-all-into-checkpoints", [], ["train", "all", "--out", str(Path(cli.__file__).parents[1] / "checkpoints"
                                                                     / "x")], "inside the shipped checkpoints/"),
    ("train-all-quote-in-out", [], ["train", "all", "--out", 'a"b'], "may not hold quotes"),
    ("train-all-reuse-no-stages", [], ["train", "all", "--reuse", "afile", "--out", "r"],
     "name the stages this run trains"),
    ("train-all-reuse-not-a-run", [], ["train", "all", "--reuse", "nothere", "--stages", "grasp", "--out", "r"],
     "not a train all run"),
    ("train-all-started-stage-changed", ["stale/flights/inputs.json"],
     ["train", "all", "--budget", "smoke", "--out", "stale"], "stage flights was started under other inputs"),
    ("train-all-reuse-and-resume", [], ["train", "all", "--reuse", "nothere", "--resume", "--out", "r"],
     "--reuse starts a run"),
    ("train-quality-no-data", [], ["train", "quality", "--data", "nothere", "--out", "q"], "nothere"),
    ("train-quality-truncated", QCUT, ["train", "quality", "--data", "qcut", "--out", "q"], "rows.npy"),
    ("train-quality-nan-rows", QNAN, ["train", "quality", "--data", "qnan", "--out", "q"], "NaN"),
    ("train-quality-epochs-0", [], ["train", "quality", "--epochs", "0", "--out", "q"], "--epochs 0"),
    ("eval-quality-empty-checkpoint", ["empty.pt"], ["eval", "quality", "--checkpoint", "empty.pt"], "empty.pt"),
    ("eval-quality-not-a-quality-net", [], ["eval", "quality", "--checkpoint",
                                            str(Path(__file__).resolve().parents[1] / "checkpoints/reach/model.pt")],
     "not a quality network"),
    ("eval-predictor-history-unknown", [], ["eval", "predictor", "--history", "all"], "invalid choice"),
    ("predictor-mode-unknown", [], ["train", "predictor", "--mode", "online", "--out", "p"], "invalid choice"),
    ("predictor-seq-len-1", [], ["train", "predictor", "--mode", "stream", "--seq-len", "1", "--out", "p"],
     "--seq-len 1"),
    ("bench-predictor-no-checkpoint", [], ["bench", "predictor", "--checkpoint", "nothere"], "nothere"),
    ("bench-predictor-nworld-0", [], ["bench", "predictor", "--nworld", "0"], "--nworld"),
]


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(case, tmp_path, monkeypatch, capfd):
    _, files, argv, needle = case
    monkeypatch.chdir(tmp_path)
    for name in set(files) | ({"nan.obj"} if "nan.obj" in argv else set()):
        data = FILES[name]
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(data if isinstance(data, bytes) else data.encode())
    before = _tree(tmp_path)
    rc = cli.main(argv)
    out, err = capfd.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, (rc, err)
    assert len(lines) == 1, err
    assert "Traceback" not in err and lines[0].startswith("warpcatch")
    assert needle in lines[0], lines[0]
    assert _tree(tmp_path) == before, f"left behind: {sorted(_tree(tmp_path) - before)}"
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_the_table_covers_every_command():
    """Every command and learner the CLI offers has at least one bad-input case."""
    covered = {tuple(c[2][:2]) if c[2][0] in ("train", "eval") else (c[2][0],) for c in CASES}
    expected = {(name,) for name in cli.COMMANDS}
    expected |= {(verb, name) for verb in ("train", "eval") for name in cli.LEARNERS}
    expected |= {("eval", name) for name in cli.EVALUATIONS}
    expected |= {("train", name) for name in cli.PIPELINES}
    assert expected <= covered, sorted(expected - covered)


def test_engine_noise_is_not_printed(tmp_path):
    """A command that starts Warp prints only its own line (no CUDA-driver warning, no MuJoCo log file)."""
    r = subprocess.run([sys.executable, "-m", "warpcatch.cli", "demo", "--device", "gpu9"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300,
                       env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])})
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warpcatch: error: --device 'gpu9': no such Warp device"), r.stderr
    assert "Warp CUDA warning" not in r.stderr
    assert list(tmp_path.iterdir()) == []
    # a command that simulates: nothing on stderr (solver-limit prints are counted instead)
    r = subprocess.run([sys.executable, "-m", "warpcatch.cli", "data", "flights", "--n", "8", "--nworld", "8",
                        "--quiet", "--out", "f"], cwd=tmp_path, capture_output=True, text=True, timeout=600,
                       env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])})
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert "solver at its iteration limit in" in r.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]


class Suicidal:
    """A shard object whose method kills its process, as a crashed simulator would."""

    def die(self):
        os._exit(7)


def test_a_shard_that_dies_is_a_clear_error():
    from warpcatch.errors import WarpcatchError
    from warpcatch.sim.shards import ShardPool

    with ShardPool(f"{__name__}:Suicidal", [{}]) as pool:
        with pytest.raises(WarpcatchError, match=r"simulator shard 0 \(pid \d+\) died in die\(\) \(exit code 7\)"):
            pool.call("die")


# --- a config file beats a default and loses to a flag, for every command with --config ---------
def _parse(argv):
    import importlib

    verb = argv[0] if argv[0] in ("train", "eval") else None
    mod = importlib.import_module(cli.LEARNERS[argv[1]] if verb else cli.COMMANDS[argv[0]][0])
    p = cli.Parser(prog="t")
    (getattr(mod, f"add_{verb}_arguments") if verb else mod.add_arguments)(p)
    return mod, p.parse_args(argv[2:] if verb else argv[1:])


def test_config_layering_train_reach(tmp_path):
    from warpcatch.learn.recipes import get_recipe, resolve_training

    cfg = tmp_path / "run.toml"
    cfg.write_text("[ppo]\nn_steps = 8\nbatch_size = 64\nn_epochs = 3\n[run]\nnum_envs = 32\n"
                   "[task]\nepisode_time = 1.2\ntermination_penalty = 7.0\n")
    recipe = get_recipe("reach")
    _, args = _parse(["train", "reach", "--config", str(cfg), "--epochs", "5", "--task", "episode_time=1.1"])
    tr = resolve_training(recipe, args)
    assert tr.ppo.n_steps == 8 and tr.ppo.batch_size == 64  # the file beats the recipe
    assert tr.ppo.n_epochs == 5  # the flag beats the file
    assert tr.ppo.learning_rate == recipe.ppo.learning_rate and tr.run.shards == recipe.run.shards  # untouched
    assert tr.run.num_envs == 32
    assert tr.task_config.termination_penalty == 7.0 and tr.task_config.episode_time == 1.1
    assert tr.task_config.reward_weights == (10.0, 1.0, 2.0)  # the recipe beats the task default
    _, args = _parse(["train", "reach"])
    tr = resolve_training(recipe, args)
    assert tr.ppo == recipe.ppo and tr.run == recipe.run  # no flags: the recipe exactly


def test_config_layering_data_flights(tmp_path):
    cfg = tmp_path / "f.toml"
    cfg.write_text("n = 7\nnworld = 3\n[throw]\npos_half = [0.1, 0.1, 0.1]\n")
    from warpcatch.learn import flights, quality

    _, args = _parse(["data", "flights", "--config", str(cfg), "--nworld", "5"])
    c = flights.config_from_args(args)
    assert c.n == 7 and c.nworld == 5 and c.seed == 0 and c.throw.pos_half == (0.1, 0.1, 0.1)
    q = tmp_path / "q.toml"
    q.write_text("n = 7\nk = 3\n")
    _, args = _parse(["data", "quality", "--config", str(q), "--k", "4"])
    c = quality._data_config(args)
    assert c.n == 7 and c.k == 4 and c.m == 20


def test_config_layering_train_predictor(tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text("hidden = 12\nfc = 9\n")
    mod, args = _parse(["train", "predictor", "--config", str(cfg), "--fc", "11"])
    c = mod.config_from_args(args)
    assert c.hidden == 12 and c.fc == 11 and c.window == mod.PredictorConfig().window


def test_flags_show_the_recipe_defaults():
    _, args = _parse(["train", "reach"])
    assert isinstance(args, argparse.Namespace)
    p = cli.Parser(prog="t")
    from warpcatch.learn.reach import add_train_arguments

    add_train_arguments(p)
    text = p.format_help()
    assert "(default 4e+06)" in text or "(default 4000000)" in text
    assert "reward_weights=[10.0, 1.0, 2.0]" in text


HELP_COMMANDS = [["convert"], ["assemble"], ["objects", "list"], ["objects", "import"], ["demo"], ["replay"],
                 ["data", "flights"],
                 ["data", "quality"], ["bench", "sim"], ["bench", "catch"], ["bench", "predictor"],
                 ["bench", "catchability"],
                 *[[verb, name] for verb in ("train", "eval") for name in cli.LEARNERS],
                 *[["train", name] for name in cli.PIPELINES], *[["eval", name] for name in cli.EVALUATIONS]]


@pytest.mark.parametrize("words", HELP_COMMANDS, ids=lambda w: "-".join(w))
def test_every_command_describes_itself_in_its_help(words, capsys):
    """`warpcatch ... -h`: exit 0, a sentence saying what the command does, no raw markup."""
    assert cli.main([*words, "-h"]) == 0
    text = capsys.readouterr().out
    usage, _, rest = text.partition("\n\n")
    assert usage.startswith("usage: warpcatch " + " ".join(words))
    first = rest.strip().splitlines()[0]
    assert not first.startswith(("options:", "positional arguments:")), f"no description: {text[:300]}"
    assert "``" not in text and ":class:" not in text and ":func:" not in text


def test_the_top_level_help_says_what_warpcatch_is(capsys):
    assert cli.main(["-h"]) == 0
    text = capsys.readouterr().out
    assert "catch objects in flight" in text and "``" not in text
