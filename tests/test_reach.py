"""The reaching task (paper III-C) and its training / evaluation commands.

One small task (default objects, the same scene as training) is shared by the module, so
Warp compiles few kernels; the training tests run the CLI in-process on a few hundred steps.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from warpcatch import config as C
from warpcatch import equations as eq
from warpcatch import geometry as GM
from warpcatch.errors import WarpcatchError
from warpcatch.tasks import reach as R
from warpcatch.tasks.registry import make_task

N = 16


@pytest.fixture(scope="module")
def task():
    return make_task("reach", N, seed=11)


def test_defaults_follow_the_paper(task):
    cfg = task.cfg
    assert cfg.objects == ("cylinder0", "cylinder1", "cylinder2", "ball")
    assert task.sim.cfg.object_contacts is False
    assert task.max_episode_steps == 75 and task.success_steps == 50
    assert (cfg.max_linear_speed, cfg.max_angular_speed) == (1.7, 2.5)
    assert cfg.reward_weights == (1.0, 1.0, 1.0)
    assert task.obs_dim == 19 and task.act_dim == 6


def test_targets_on_reachable_throw_points(task):
    task.reset(seed=2)
    p = task.target_pos
    cfg = task.cfg
    assert ((p[:, 0] >= cfg.target_x[0]) & (p[:, 0] <= cfg.target_x[1])).all()
    assert (p[:, 2] >= cfg.target_min_z).all()
    assert (np.linalg.norm(p - task.shoulder, axis=1) <= cfg.reach_radius + 1e-9).all()
    # the object is held at the target pose with its flight velocity kept for v_a
    for _ in range(3):
        task.step(np.zeros((N, 6)))
    assert np.allclose(task.sim.views["obj_pos"], p, atol=1e-4)
    assert (task.target_vel[:, 0] < 0).all()


def test_targets_inside_the_arm_workspace(task):
    from warpcatch.sim.arm_kinematics import ArmKinematics

    cfg = task.cfg
    task.reset(seed=7)
    first = task.target_pos.copy()
    # every target's ideal pre-catch pose solves from the start configuration within the margins
    va = eq.approach_vector(task.target_vel, task.target_axis, task.target_has_axis)
    axis = np.where(task.target_has_axis[:, None], task.target_axis, 0.0)
    sol = ArmKinematics(task.sim.scene).solve(task.sim.scene.arm_start, task.keypoint_median_local, task.target_pos,
                                              -va, axis, iters=cfg.workspace_iters,
                                              limit_margin=cfg.workspace_limit_margin)
    assert (sol.position_error < cfg.workspace_position_tol).all()
    assert (sol.normal_dot > cfg.workspace_orientation).all() and (sol.axis_dot > cfg.workspace_orientation).all()
    assert (sol.manipulability > cfg.workspace_manipulability).all()
    # in time: the slowest joint's travel within its speed and acceleration limits fits the limit
    from warpcatch.sim.arm_kinematics import travel_time

    sim = task.sim
    t = travel_time(np.abs(sol.q - sim.scene.arm_start), sim.arm_vel_limit * sim.cfg.arm_speed_share,
                    sim.arm_acc_limit).max(axis=1)
    assert (t <= cfg.workspace_travel_time + 1e-6).all()
    # the check rejects part of the throw points (it does something) and keeps a fair share
    for variant in (0, 3):  # a cylinder, the ball
        tg = task.sampler.candidates(np.random.default_rng(variant), 256, variant)
        assert 0.1 < tg["ok"].mean() < 0.9
        assert (tg["travel_time"][tg["ok"]] <= cfg.workspace_travel_time).all()
        assert (tg["travel_time"] > cfg.workspace_travel_time).any()
    # the same seed gives the same targets
    task.reset(seed=7)
    assert np.array_equal(first, task.target_pos)


def test_travel_time_is_the_bang_coast_bang_profile():
    from warpcatch.sim.arm_kinematics import travel_time

    v, a = np.array([2.0, 2.0, 2.0]), np.array([10.0, 10.0, np.inf])
    d = np.array([0.1, 1.0, 1.0])
    t = travel_time(d, v, a)
    # short move: a triangle (never reaches 2 rad/s); long: accelerate 0.2 s, coast, brake 0.2 s
    assert t[0] == pytest.approx(2 * np.sqrt(0.1 / 10.0))
    assert t[1] == pytest.approx(1.0 / 2.0 + 2.0 / 10.0)
    assert t[2] == pytest.approx(0.5)
    # the same by integrating the profile numerically
    dt, x, vel, steps = 1e-5, 0.0, 0.0, 0
    while x < 1.0 - 1e-9:
        brake = vel * vel / (2 * 10.0) >= 1.0 - x
        vel = max(vel - 10.0 * dt, 1e-3) if brake else min(vel + 10.0 * dt, 2.0)
        x += vel * dt
        steps += 1
    assert steps * dt == pytest.approx(t[1], rel=2e-3)


def test_ballistic_closed_form_matches_integration():
    p0 = np.array([[2.75, -0.5, 0.8]])
    v0 = np.array([[-4.5, 0.0, 3.0]])
    pos, vel = R.ballistic_state(p0, v0, np.array([0.5]))
    p, v, dt = p0[0].copy(), v0[0].copy(), 1e-5
    g = np.array(C.GRAVITY)
    for _ in range(50_000):
        v += (g - C.LINEAR_DAMPING_RATE * v) * dt
        p += v * dt
    assert np.allclose(pos[0], p, atol=1e-4) and np.allclose(vel[0], v, atol=1e-4)


def test_sampled_target_lies_on_a_throw_flight():
    cfg = R.ReachConfig()
    tg = R.sample_targets(np.random.default_rng(4), 32, cfg, shoulder=(0.0, 0.0, 0.333))
    assert tg["pos"].shape == (32, 3) and tg["quat"].shape == (32, 4)
    assert np.allclose(np.linalg.norm(tg["quat"], axis=1), 1.0)
    assert (tg["t"] > 0).all()
    # flying back for t from the target lands in the paper's throw ranges
    p0, v0 = R.ballistic_state(tg["pos"], tg["linvel"], -tg["t"])
    tc = cfg.throw
    assert (np.abs(p0 - tc.pos_center) <= np.asarray(tc.pos_half) + 1e-6).all()
    assert (np.abs(v0 - tc.linvel_center) <= np.asarray(tc.linvel_half) + 1e-6).all()


def test_reward_is_equation_2(task):
    task.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(4):
        r = task.step(rng.uniform(-1, 1, (N, 6)))
        live = ~r.done  # finished worlds were reset after their reward was computed
        v = task.sim.views
        ref, terms = eq.reach_reward(v["kp_pos"], task.target_pos, v["palm_normal"], task.v_approach.numpy(),
                                     v["palm_major"], task.target_axis, task.target_has_axis)
        assert np.allclose(r.reward[live], ref[live], atol=1e-5)
        assert np.allclose(r.info["reward_terms"][live], terms[live], atol=1e-5)
    # objects without a major axis get no alignment term
    ball = task.target_has_axis == 0
    assert (ball & live).any()
    assert np.all(r.info["reward_terms"][ball & live, 2] == 0.0)


def test_weighted_reward_and_termination_penalty():
    t = make_task("reach", 8, seed=4, reward_weights=(10.0, 1.0, 2.0), termination_penalty=50.0)
    t.reset(seed=4)
    r = t.step(np.zeros((8, 6)))
    v = t.sim.views
    _, terms = eq.reach_reward(v["kp_pos"], t.target_pos, v["palm_normal"], t.v_approach.numpy(), v["palm_major"],
                               t.target_axis, t.target_has_axis)
    live = ~r.done
    assert np.allclose(r.reward[live], (terms @ np.array([10.0, 1.0, 2.0]))[live], atol=1e-4)
    assert np.allclose(r.info["reward_terms"][live], terms[live], atol=1e-5)  # the terms stay eq. 2's
    t.close()
    # a terminating step pays the penalty on top of its weighted terms
    t = make_task("reach", 4, seed=0, manipulability_min=10.0, termination_penalty=50.0)  # every pose "singular"
    r = t.step(np.zeros((4, 6)))
    assert r.terminated.all()
    assert np.allclose(r.reward, r.info["reward_terms"].sum(axis=1) - 50.0, atol=1e-4)
    t.close()


def test_approach_vector_in_observations(task):
    obs = task.reset(seed=5)
    va = task.v_approach.numpy().astype(np.float64)
    vel, axis, has = task.target_vel, task.target_axis, task.target_has_axis
    assert np.allclose(np.linalg.norm(va, axis=1), 1.0, atol=1e-5)
    assert np.allclose(va, eq.approach_vector(vel, axis, has), atol=1e-5)
    g = np.asarray(C.GRAVITY)
    cyl = has.astype(bool)
    assert cyl.any() and (~cyl).any()
    assert np.allclose(np.einsum("ij,ij->i", va[cyl], axis[cyl]), 0.0, atol=1e-5)  # orthogonal to the axis
    coplanar = np.einsum("ij,ij->i", va, np.cross(np.broadcast_to(g, vel.shape), vel))
    assert np.allclose(coplanar[cyl] / np.linalg.norm(vel[cyl], axis=1), 0.0, atol=1e-4)
    assert (np.einsum("ij,ij->i", va[cyl], vel[cyl]) > 0).all()  # points along the flight
    assert np.allclose(va[~cyl], vel[~cyl] / np.linalg.norm(vel[~cyl], axis=1, keepdims=True), atol=1e-5)
    # observation: palm-frame target position, canonical quaternion, palm-frame v_a
    rot = GM.quat_to_mat(task.sim.views["palm_quat"])
    assert np.allclose(np.einsum("nji,nj->ni", rot, va), obs[:, 7:10], atol=1e-5)
    assert np.allclose(np.einsum("nji,nj->ni", rot, task.target_pos - task.sim.views["palm_pos"]), obs[:, :3],
                       atol=1e-5)
    assert (obs[:, 3] >= 0).all() and np.allclose(np.linalg.norm(obs[:, 3:7], axis=1), 1.0, atol=1e-5)


def test_rotation_matrix_observation():
    t = make_task("reach", 4, seed=3, observe_rotation_matrix=True)
    obs = t.reset(seed=1)
    assert obs.shape == (4, 19) and t.obs_dim == 19 and t.obs_low.shape == (19,)
    rot = obs[:, 10:19].reshape(4, 3, 3).astype(np.float64)
    q = obs[:, 3:7].astype(np.float64)
    assert np.allclose(rot, GM.quat_to_mat(q), atol=1e-5)
    assert np.allclose(rot @ rot.transpose(0, 2, 1), np.eye(3), atol=1e-5)
    # it is the target's rotation in the palm frame: palm rotation times it gives the target's
    palm = GM.quat_to_mat(t.sim.views["palm_quat"])
    assert np.allclose(palm @ rot, GM.quat_to_mat(t.target_quat), atol=1e-4)
    t.close()


def test_actions_scaled_to_franka_limits_in_palm_frame(task):
    twist = task.twist_from_action(np.ones((N, 6)))
    assert np.allclose(np.linalg.norm(twist[:, :3], axis=1), 1.7, atol=1e-5)
    assert np.allclose(np.linalg.norm(twist[:, 3:], axis=1), 2.5, atol=1e-5)
    a = np.zeros((N, 6))
    a[:, 2] = 0.5  # along the palm's local z (its normal)
    tw = task.twist_from_action(a)
    assert np.allclose(tw[:, :3], 0.85 * task.sim.views["palm_normal"], atol=1e-4)
    with pytest.raises(WarpcatchError, match="NaN"):
        task.step(np.full((N, 6), np.nan))


def test_keypoint_floor_and_success_criterion(task):
    # Weiszfeld: for the vertices of a regular tetrahedron the geometric median is the centre
    tet = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    assert R.keypoint_distance_floor(tet) == pytest.approx(np.sqrt(3.0), rel=1e-6)
    assert 0.06 < task.keypoint_floor < 0.11  # the open hand's 16 key-points: ~8.6 cm
    assert task.success_threshold == pytest.approx(task.keypoint_floor + 0.03)
    task.target_has_axis[:] = [True, False] * (N // 2)
    terms = np.tile([[-0.02, 0.95, 0.95]], (N, 1))
    assert task.success_now(terms, 0.03).all()
    terms[0] = [-0.04, 0.95, 0.95]  # too far (literal)
    terms[2] = [-0.02, 0.85, 0.95]  # palm not facing the approach direction
    terms[4] = [-0.02, 0.95, 0.5]  # cylinder not aligned
    terms[5] = [-0.02, 0.95, 0.0]  # ball: alignment does not count
    ok = task.success_now(terms, 0.03)
    assert not ok[0] and not ok[2] and not ok[4] and ok[5] and ok[1]
    assert task.success_now(terms, task.success_threshold)[0]  # within 3 cm of the floor
    task.reset()


def test_scripted_reference_meets_the_floor_criterion():
    from warpcatch.learn.reach import ScriptedReach, evaluate_reach

    res = evaluate_reach(ScriptedReach, episodes=8, num_envs=8)
    assert res["success_rate"] >= 0.75  # the criterion is attainable for the task's targets with this arm and IK
    assert res["success_rate_literal"] == 0.0  # the literal 3 cm never is


def test_singularity_terminates():
    t = make_task("reach", 4, seed=0, manipulability_min=10.0)  # every pose "singular"
    r = t.step(np.zeros((4, 6)))
    assert r.terminated.all() and not r.truncated.any()
    assert (r.episode_length == 1).all()
    assert r.info["terminated_singular"].all()


# --- training and evaluation commands ------------------------------------------------------------
TINY = ["--num-envs", "16", "--shards", "1", "--n-steps", "16", "--batch-size", "128", "--epochs", "1",
        "--checkpoint-every", "256", "--no-progress"]


def test_train_interrupt_resume_and_eval_json(tmp_path, capsys):
    from warpcatch.cli import main
    from warpcatch.policies import load_policy

    out = tmp_path / "reach"
    # 1 s episodes (50 steps, the shortest the evaluation accepts), so episodes finish within the
    # resumed part of the tiny run (112 steps per world) and the curve has rows
    cfg = tmp_path / "short.toml"
    cfg.write_text("[task]\nepisode_time = 1.0\n")
    tiny = [*TINY, "--config", str(cfg)]
    # a run interrupted at 256 steps leaves a resumable checkpoint and no final model
    assert main(["train", "reach", "--steps", "2048", "--stop-after", "256", "--out", str(out),
                 "--eval-episodes", "4", *tiny]) == 0
    assert (out / "last.pt").is_file() and not (out / "model.pt").exists()
    assert json.loads((out / "last.json").read_text())["steps"] == 256
    assert (out / "config.json").is_file()
    capsys.readouterr()
    # run again: resumes from 256 and continues the step count to 2048
    assert main(["train", "reach", "--steps", "2048", "--out", str(out), "--eval-episodes", "4", *tiny]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["resumed_from"] == 256 and summary["steps"] == 2048 and summary["finished"]
    man = json.loads((out / "model.json").read_text())
    assert man["steps"] == 2048
    for key in ("command", "config", "seed", "commit", "wall_time_s", "evaluation"):
        assert key in man
    assert {"success_rate", "success_rate_literal", "keypoint_distance_floor_m"} <= set(man["evaluation"])
    assert (out / "learning_curve.png").stat().st_size > 0 and (out / "curve.csv").is_file()
    assert any(Path(out, "tb").iterdir())
    steps = [int(line.split(",")[0]) for line in (out / "curve.csv").read_text().splitlines()[1:]]
    assert steps == sorted(steps) and steps[-1] == 2048
    pol = load_policy(out)
    act = pol(np.zeros((3, 19), np.float32))
    assert act.shape == (3, 6) and (np.abs(act) <= 1).all()
    # eval --json on the tiny checkpoint
    assert main(["eval", "reach", "--episodes", "6", "--checkpoint", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["episodes"] == 6
    for key in ("success_rate", "success_rate_literal", "keypoint_distance_floor_m", "criterion"):
        assert key in res
    assert 0.0 <= res["success_rate"] <= 1.0 and res["success_rate_literal"] <= res["success_rate"]


def test_checkpoint_that_does_not_fit_is_a_clear_error(tmp_path, capsys):
    from warpcatch.cli import main
    from warpcatch.learn.reach import DEFAULT_CHECKPOINT
    from warpcatch.nets import checkpoint as CK

    # the shipped policy's weights, but a manifest that names twice its layer widths
    shipped = CK.load_checkpoint(DEFAULT_CHECKPOINT)
    extra = dict(shipped.extra, net_arch=[2 * int(w) for w in shipped.extra["net_arch"]])
    (tmp_path / "bad").mkdir()
    bad = CK.save_checkpoint(tmp_path / "bad" / "model.pt", shipped.state_dict, shipped.manifest, extra=extra)
    capsys.readouterr()
    assert main(["eval", "reach", "--checkpoint", str(bad), "--episodes", "4", "--json"]) == 2
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and "does not fit the network" in err[0] and str(bad) in err[0], cap.err
    assert cap.out == ""
    # and one that is not there at all
    assert main(["eval", "reach", "--checkpoint", str(tmp_path / "nothing"), "--json"]) == 2
    assert "no such checkpoint" in capsys.readouterr().err


@pytest.mark.parametrize("weights", ["[1,2]", '["a","b","c"]', "[-1,1,1]", "[0,0,0]", "[nan,1,1]"])
def test_bad_reward_weights_are_a_clear_error(tmp_path, capsys, weights):
    from warpcatch.cli import main

    out = tmp_path / "r"
    assert main(["train", "reach", "--task", f"reward_weights={weights}", "--out", str(out), *TINY]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--task reward_weights=" in err[0]
    assert not out.exists()


def test_eval_task_settings(capsys):
    from warpcatch.cli import main

    assert main(["eval", "reach", "--scripted", "--episodes", "4", "--json",
                 "--task", "workspace_travel_time=inf"]) == 0
    res = json.loads(capsys.readouterr().out)
    # strict JSON: infinity is written as the string "inf", as configs read it back
    assert res["task_settings"] == {"workspace_travel_time": "inf"} and res["episodes"] == 4
    assert main(["eval", "reach", "--scripted", "--task", "no_such_option=1"]) == 2
    assert "unknown ReachConfig option(s) no_such_option" in capsys.readouterr().err


def test_train_reach_without_flags_is_the_shipped_recipe():
    """`warpcatch train reach` with no flags resolves to exactly the config the shipped policy was trained with."""
    from warpcatch import cli, configs
    from warpcatch.learn.reach import DEFAULT_CHECKPOINT, add_train_arguments
    from warpcatch.learn.recipes import get_recipe, resolve_training

    p = cli.Parser(prog="t")
    add_train_arguments(p)
    tr = resolve_training(get_recipe("reach"), p.parse_args([]))
    shipped = json.loads((DEFAULT_CHECKPOINT / "model.json").read_text())["config"]
    got = configs.to_dict(tr.ppo)
    # keys added after the shipped run must sit at the value that behaves as before it
    later = {"mask_unused_actions": False}  # added 2026-12-15; off: every action is in the policy loss
    for key in set(got) - set(shipped["ppo"]):
        assert key in later and got.pop(key) == later[key], key
    assert got == shipped["ppo"]
    task = configs.to_dict(tr.task_config)
    later_task = {"robot": "panda_allegro"}  # added 2026-12-22; the only robot there was
    for key in set(task) - set(shipped["task_config"]):
        assert key in later_task and task.pop(key) == later_task[key], key
    assert task == shipped["task_config"]
    assert (tr.run.num_envs, tr.run.shards, tr.run.seed) == (shipped["num_envs"], shipped["shards"], shipped["seed"])
    # and the task's own defaults stay the paper's eq. 2 and plain IK
    from warpcatch.tasks.reach import ReachConfig

    d = ReachConfig()
    assert d.reward_weights == (1.0, 1.0, 1.0) and d.termination_penalty == 0.0 and d.ik_nullspace_gain == 0.0


def test_servo_reach_action_moves_the_tool_to_the_target_and_keeps_the_rotation():
    """CatchConfig.reach_servo_gain's servo, against plain numpy: the twist's linear part is
    gain x (target - tool), its norm capped at the speed limit, in either action frame; the
    angular part is the policy's."""
    from warpcatch.geometry import quat_to_mat
    from warpcatch.tasks.reach import action_to_twist, servo_reach_action

    rng = np.random.default_rng(4)
    n = 64
    q = rng.normal(size=(n, 4))
    rot = quat_to_mat(q / np.linalg.norm(q, axis=1, keepdims=True))
    act = rng.uniform(-1, 1, (n, 6))
    tool = rng.uniform(-1, 1, (n, 3))
    target = tool + rng.normal(0.0, 0.15, (n, 3))
    want = 8.0 * (target - tool)
    speed = np.linalg.norm(want, axis=1)
    want[speed > 1.7] *= (1.7 / speed[speed > 1.7])[:, None]
    assert (speed > 1.7).any() and (speed < 1.7).any()  # both sides of the cap
    for frame in ("palm", "world"):
        a = servo_reach_action(act, target, tool, rot, 8.0, 1.7, frame)
        tw = action_to_twist(a, rot, 1.7, 2.5, frame)
        np.testing.assert_allclose(tw[:, :3], want, atol=1e-5)
        np.testing.assert_allclose(tw[:, 3:], action_to_twist(act, rot, 1.7, 2.5, frame)[:, 3:], atol=1e-6)
        assert np.abs(a).max() <= 1.0 + 1e-12


def test_a_resume_keeps_the_runs_record_and_refuses_changed_settings(tmp_path, capsys):
    from warpcatch.cli import main

    out = tmp_path / "reach"
    assert main(["train", "reach", "--steps", "1024", "--stop-after", "256", "--out", str(out),
                 "--eval-episodes", "0", *TINY]) == 0
    first = json.loads((out / "last.json").read_text())["config"]
    capsys.readouterr()
    # another --steps would bend the learning-rate schedule mid-run: one line, nothing trained
    assert main(["train", "reach", "--steps", "4096", "--out", str(out), "--eval-episodes", "0", *TINY]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "resuming with other settings than the run's: ppo.total_steps (was 1024, now 4096)" \
        in err[0], err
    assert json.loads((out / "last.json").read_text())["steps"] == 256
    # the same flags resume it: the original command is kept, the resume appended
    assert main(["train", "reach", "--steps", "1024", "--stop-after", "512", "--out", str(out),
                 "--eval-episodes", "0", *TINY]) == 0
    rec = json.loads((out / "last.json").read_text())["config"]
    assert rec["command"] == first["command"]
    assert [r["steps"] for r in rec["resumes"]] == [256]
    # --allow-changed continues with the new settings and records what changed
    assert main(["train", "reach", "--steps", "768", "--out", str(out), "--eval-episodes", "0", "--allow-changed",
                 *TINY]) == 0
    man = json.loads((out / "model.json").read_text())
    assert man["steps"] == 768 and man["config"]["ppo"]["total_steps"] == 768
    assert man["config"]["command"] == first["command"]
    assert man["config"]["resumes"][-1]["changed"] == ["ppo.total_steps (was 1024, now 768)"]
