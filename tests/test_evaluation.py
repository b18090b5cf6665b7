"""Table I's outputs, the scenarios, and the gating task with a freshly trained grasping policy."""

from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pytest

from warpcatch.evaluation import table1 as T


def _cells():
    out = []
    for sc in ("switch-0.15", "noise-5"):
        for ob, rate in (("cylinder0", 0.5), ("ball", 0.9)):
            out.append({"scenario": sc, "object": ob, "success_rate": rate if sc == "switch-0.15" else rate / 2,
                        "failures": {"floor": 3, "slip": 1}, "system": "hand-coded switch"})
    return out


def test_table_and_its_files(tmp_path):
    tab = T.table(_cells(), ["switch-0.15", "noise-5"], ["cylinder0", "ball"])
    assert tab["switch-0.15"]["avg"] == pytest.approx(70.0)
    assert tab["noise-5"]["per_object"]["ball"] == pytest.approx(45.0)
    assert tab["noise-5"]["failures"] == {"floor": 6, "slip": 2}
    doc = T.write_outputs(tmp_path, tab, ["cylinder0", "ball"], {"trials": 10})
    rows = list(csv.reader((tmp_path / "table1.csv").read_text().splitlines()))
    assert rows[0] == ["scenario", "source", "avg", "cylinder0", "ball"]
    ours, paper, diff = rows[1:4]
    # the paper's figure beside two objects is its mean over those two (60 and 90), not its 18-object 72
    assert ours[:3] == ["switch-0.15", "ours", "70"] and paper[:3] == ["switch-0.15", "paper", "75"]
    assert paper[3:] == ["60", "90"]  # the paper's cylinder0 and ball in its T = 0.15 s row
    assert diff[2:] == ["-5", "-10", "0"]
    assert (tmp_path / "table1.png").stat().st_size > 1000
    assert "| switch-0.15 | ours |" in (tmp_path / "table1.md").read_text()
    assert json.loads((tmp_path / "table1.json").read_text())["table"]["noise-5"]["avg"] == doc["table"]["noise-5"][
        "avg"]


def test_paper_table_is_whole_and_cells_have_their_own_seeds():
    for sc, (avg, per) in T.PAPER_TABLE1.items():
        assert sc in T.SCENARIOS and len(per) == len(T.PAPER_OBJECTS) == 18
        assert abs(np.mean(per) - avg) < 1.0  # the published average is the mean of its row
    seeds = {T.cell_seed(0, sc, ob) for sc in T.SCENARIOS for ob in T.PAPER_OBJECTS}
    assert len(seeds) == len(T.SCENARIOS) * len(T.PAPER_OBJECTS)
    assert T.cell_seed(5, "noise-5", "ball") == T.cell_seed(5, "noise-5", "ball")


def test_scenario_settings_are_not_taken_from_the_modules_configs():
    """What a scenario sets (its observations, its throws) is left out of the grasping policy's
    and the gate's training configs, so a module trained with noise on still sees the exact
    observations of the exact rows; the switch time is the other scenario setting."""
    from warpcatch.tasks.catch import CatchConfig

    set_by_scenarios = {k for _, opts in T.SCENARIOS.values() for k in opts} - {"switch_time"}
    assert set_by_scenarios == set(T.SCENARIO_KEYS)
    assert set(T.SCENARIO_KEYS) | set(T.TRAINING_KEYS) <= {f.name for f in dataclasses.fields(CatchConfig)}
    from warpcatch.learn.gate import own_episode

    # a candidate-recipe module: trained with command latency, other servo gains and touch
    trained = {"obs_noise": (0.15, 15.0), "obs_noise_levels": (0.0, 1.0), "obs_hold": 10, "hold_reward": 2.0,
               "objects": ("ball",), "action_latency": (0, 2), "arm_gain_scale": (0.7, 1.3), "observe_touch": True}
    # the gate's own evaluation: exact, unperturbed, the nominal robot; the policy's own senses kept
    assert own_episode(trained) == {"hold_reward": 2.0, "observe_touch": True}
    assert T.without_scenario(trained, ("objects",)) == own_episode(trained)
    assert T.without_scenario({**trained, "switch_time": (0.1, 0.1)}, ("switch_time",)) == {
        "hold_reward": 2.0, "observe_touch": True, "objects": ("ball",)}


@pytest.fixture(scope="module")
def tiny_grasp(tmp_path_factory):
    """A grasping policy trained for a few hundred steps by the project's own command."""
    from warpcatch import cli

    out = tmp_path_factory.mktemp("g") / "grasp"
    rc = cli.main(["train", "grasp", "--steps", "256", "--num-envs", "8", "--shards", "1", "--n-steps", "32",
                   "--batch-size", "128", "--eval-episodes", "0", "--no-progress", "--out", str(out)])
    assert rc == 0
    return out


def test_gate_task_blends_the_frozen_policies(tiny_grasp):
    from warpcatch.tasks.registry import make_task

    t = make_task("gate", 4, seed=1, grasp_checkpoint=str(tiny_grasp), episode_time=0.4)
    obs = t.reset()
    assert obs.shape == (4, 58) and t.act_dim == 1
    ret = np.zeros(4)
    for _ in range(t.max_episode_steps):
        a = np.array([[-1.0], [1.0], [0.0], [-1.0]], np.float32)
        r = t.step(a)
        ret += r.reward
        np.testing.assert_allclose(r.info["w_g"], [0.0, 1.0, 0.5, 0.0])
    # the reward is (1 - w_g) R_r + w_g R_g (+ the hold reward): its parts sum to it, and
    # w_g = 0 leaves no R_g, w_g = 1 no R_r
    parts = {k: r.info[f"reward/{k}"] for k in t.reward_term_names}
    assert set(parts) == {"reach", "grasp", "hold"}
    np.testing.assert_allclose(sum(parts.values()), ret, rtol=1e-4, atol=1e-4)
    assert (parts["grasp"][[0, 3]] == 0).all() and parts["reach"][1] == 0
    assert (r.info["phase"] == np.array([0, 1, 0, 0])).all()  # w_g > 0.5 counts as switched
    t.close()


def test_switch_duration_counts_the_hand_over_from_below_low_to_above_high():
    from warpcatch.learn.gate import switch_duration

    w = [0.0, 0.05, 0.2, 0.5, 0.95, 1.0]  # last below 0.1 at step 1, first above 0.9 at step 4
    assert switch_duration(w, 0.02) == pytest.approx(0.06)
    assert switch_duration([0.0, 0.5, 0.6, 0.4], 0.02) is None  # never above 0.9
    assert switch_duration([0.95, 1.0, 0.05, 0.5], 0.02) is None  # above 0.9 only before it was low
    assert switch_duration([0.0, 0.95, 0.0, 0.2, 0.99], 0.02) == pytest.approx(0.02)  # the first hand-over


def test_eval_robot_closes_the_loop_on_mujoco_c_through_the_robot_facing_outputs():
    """The shipped system, one world, plain MuJoCo C, a generic PD + velocity feed-forward servo
    on its joint references: it catches balls (the paper's throws) and its reference keeps the
    arm's speed, acceleration and jerk limits."""
    from warpcatch.evaluation.robot import evaluate_robot
    from warpcatch.paths import shipped_checkpoint

    if not (shipped_checkpoint("gate") / "model.pt").is_file():
        pytest.skip("no shipped gate")
    res = evaluate_robot(["ball"], trials=3)
    assert res["per_object"]["ball"]["trials"] == 3
    assert res["success_rate"] >= 2 / 3, res
    assert res["peak_reference_speed_share"] <= 1.0 + 1e-9
    assert res["peak_reference_acc_share"] <= 1.0 + 1e-6
    assert res["peak_reference_jerk_share"] <= 1.0 + 1e-6


def test_a_sub_tick_latency_follows_the_reference_that_much_later():
    """``latency_ms``: the servo follows the chained reference shifted by the delay (the previous
    segment's end, then this one's start), continuous in position and velocity; 0 is the tick's
    own segment."""
    from warpcatch.configs import resolve
    from warpcatch.errors import WarpcatchError
    from warpcatch.evaluation.robot import RobotLoopConfig, delayed_reference
    from warpcatch.system.controller import reference_at

    dt, servo = 0.02, 0.001
    rng = np.random.default_rng(4)

    def segment(q0, v0):
        a = rng.normal(size=(1, 7))
        return {"arm_q_ref": q0, "arm_qd_ref": v0, "arm_qdd_target": a,
                "arm_q_target": q0 + v0 * dt + 0.5 * a * dt * dt, "arm_qd_target": v0 + a * dt,
                "finger_q_ref": rng.normal(size=(1, 16)),
                "finger_qd_target": rng.normal(size=(1, 16))}

    one = segment(rng.normal(size=(1, 7)), rng.normal(size=(1, 7)))
    two = segment(one["arm_q_target"], one["arm_qd_target"])
    for shift in (0, 3, 10, 19):
        for k in range(20):
            got = delayed_reference(one, two, k, shift, servo, dt)
            t = dt + (k - shift) * servo  # on the chained reference's clock, from one's start
            want = reference_at(one, t, dt) if t < dt else reference_at(two, t - dt, dt)
            for key in ("arm_q", "arm_qd"):
                np.testing.assert_allclose(got[key], want[key], atol=1e-12)
    for k in range(20):
        assert delayed_reference(one, two, k, 0, servo, dt)["arm_q"].tolist() == reference_at(two, k * servo,
                                                                                               dt)["arm_q"].tolist()
    with pytest.raises(WarpcatchError, match="latency_ms"):
        resolve(RobotLoopConfig, layers=[("test", {"latency_ms": 2.5})])
    with pytest.raises(WarpcatchError, match="latency_ms"):
        resolve(RobotLoopConfig, layers=[("test", {"latency_ms": 20.0})])


def test_a_robot_with_other_servo_gains_keeps_the_assumed_feed_forward():
    """``gain_scale``: the arm servos' kp and kv scaled on the MuJoCo C model, the feed-forward's
    kv / kp the assumed one (a real arm whose gains are not the controller's assumption)."""
    from warpcatch.evaluation.robot import RobotLoop, RobotLoopConfig
    from warpcatch.system.controller import shipped_system

    system, _ = shipped_system("gate")
    plain = RobotLoop(system, "ball", RobotLoopConfig())
    soft = RobotLoop(system, "ball", RobotLoopConfig(gain_scale=0.7))
    act = plain.sc.arm_act
    np.testing.assert_allclose(soft.m.actuator_gainprm[act, 0], 0.7 * plain.m.actuator_gainprm[act, 0])
    np.testing.assert_allclose(soft.m.actuator_biasprm[act, 1:3], 0.7 * plain.m.actuator_biasprm[act, 1:3])
    np.testing.assert_array_equal(soft.vel_ff, plain.vel_ff)
    hand = plain.sc.hand_act
    np.testing.assert_array_equal(soft.m.actuator_gainprm[hand], plain.m.actuator_gainprm[hand])


def test_a_throw_with_a_sub_tick_latency_follows_the_previous_segment_first(monkeypatch):
    """In a throw, each tick's first servo steps follow the segment the servo followed last tick
    (the hold pose at the first tick), then this tick's."""
    from warpcatch import config as C
    from warpcatch.evaluation import robot as R
    from warpcatch.system.controller import shipped_system

    system, _ = shipped_system("gate")
    loop = R.RobotLoop(system, "ball", R.RobotLoopConfig(latency_ms=5.0, episode_time=0.3))
    calls, real = [], R.delayed_reference
    monkeypatch.setattr(R, "delayed_reference", lambda prev, seg, k, shift, *a: calls.append((id(prev), id(seg), k,
                                                                                                shift))
                        or real(prev, seg, k, shift, *a))
    throws = C.ThrowConfig().sample(np.random.default_rng(3), 1)
    res = loop.throw({key: np.asarray(v)[0] for key, v in throws.items()})
    assert set(res) >= {"success", "failure"}
    ticks = [c for c in calls if c[2] == 0]
    assert len(ticks) == loop.ticks and all(c[3] == 5 for c in calls)
    for before, now in zip(ticks, ticks[1:]):
        assert now[0] == before[1]  # this tick's "previous" is what the last tick followed
    assert ticks[1][1] != ticks[0][1]  # and each tick follows its own new segment


def test_eval_gate_gives_the_same_throws_over_any_number_of_shards():
    """eval gate's objects spread over shard processes: the same seeds, the same results."""
    from warpcatch.learn.gate import evaluate_gate, own_episode
    from warpcatch.paths import shipped_checkpoint
    from warpcatch.policies import load_policy

    if not (shipped_checkpoint("gate") / "model.pt").is_file():
        pytest.skip("no shipped gate")
    pol = load_policy(shipped_checkpoint("gate"))
    opts = {**own_episode(pol.extra.get("task_config")), "episode_time": 0.4}
    one = evaluate_gate(pol, episodes=2, objects=["ball", "cylinder0"], num_envs=2, shards=1, **opts)
    two = evaluate_gate(pol.path, episodes=2, objects=["ball", "cylinder0"], num_envs=2, shards=2, **opts)
    assert one == two and set(one["per_object"]) == {"ball", "cylinder0"} and one["eval_seed"] == 900_001
    other = evaluate_gate(pol, episodes=2, objects=["ball"], num_envs=2, seed=5, **opts)
    assert other["eval_seed"] == 5


def test_the_papers_figure_is_its_mean_over_the_same_objects():
    from warpcatch.evaluation.table1 import PAPER_OBJECTS, paper_mean, paper_value

    two = ["ball", "mug"]
    assert paper_mean("integrated", two) == pytest.approx(np.mean([paper_value("integrated", o) for o in two]))
    assert paper_mean("integrated", two) != paper_value("integrated")
    assert paper_mean("integrated", list(PAPER_OBJECTS)) == paper_value("integrated") == 80
    assert paper_mean("integrated", ["ball", "my_scanned_mug"]) is None  # the paper never threw it
    assert paper_mean("integrated", []) is None


def test_demo_writes_captioned_slow_motion_clips_and_the_overview(tmp_path, gl, capsys):
    """`warpcatch demo`: a 640 x 480 clip per throw at 0.25x (12.5 frames a second for 50 Hz
    steps, each clip held at its end), the side-by-side overview in real time, a poster frame."""
    import imageio.v2 as imageio

    from warpcatch import cli
    from warpcatch.demo import HOLD_LAST_S, SLOW_MOTION

    out = tmp_path / "demo"
    assert cli.main(["demo", "--objects", "ball", "--throws", "1", "--out", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert set(rep["files"]) == {"video", "overview_video", "first_frame", "velocity_figure"}
    r = imageio.get_reader(out / "catch.mp4")
    meta = r.get_meta_data()
    frames = [f for f in r]
    r.close()
    assert meta["fps"] == pytest.approx(50 * SLOW_MOTION) and frames[0].shape == (480, 640, 3)
    episode = 65  # 1.3 s of 20 ms steps (the shipped gate's episode)
    assert len(frames) == episode - 1 + round(HOLD_LAST_S * SLOW_MOTION * 50)  # the last step is the reset's
    ov = imageio.get_reader(out / "overview.mp4")
    assert ov.get_meta_data()["fps"] == 50 and next(iter(ov)).shape == (240, 320, 3)
    ov.close()
    assert imageio.imread(out / "first_frame.png").shape == (480, 640, 3)
