"""Choosing the robot (``--robot``), the second robot (KUKA iiwa 14 + Allegro) and ``warpcatch assemble``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from warpcatch.assets.robots import DEFAULT_ROBOT, ROBOTS_DIR, resolve_robot, shipped_robots
from warpcatch.errors import WarpcatchError

ROOT = Path(__file__).resolve().parents[1]


def test_both_robots_ship_and_resolve_by_name_folder_and_spec():
    assert {"panda_allegro", "iiwa_allegro"} <= set(shipped_robots())
    by_name = resolve_robot("iiwa_allegro")
    assert by_name.name == "iiwa_allegro" and by_name.shipped
    assert by_name.urdf == ROBOTS_DIR / "iiwa_allegro" / "iiwa_allegro.urdf"
    assert resolve_robot(str(ROBOTS_DIR / "iiwa_allegro")) == by_name
    assert resolve_robot(str(by_name.spec)) == by_name
    assert resolve_robot(None).name == resolve_robot("").name == DEFAULT_ROBOT


def _user_copy(tmp_path, name="mine"):
    """The Panda's files in a user folder, its spec named ``name``."""
    import shutil

    shutil.copytree(ROBOTS_DIR / "panda_allegro", tmp_path / "mine")
    spec = tmp_path / "mine" / "spec.toml"
    (tmp_path / "mine" / "panda_allegro.toml").rename(spec)
    spec.write_text(spec.read_text().replace('name = "panda_allegro"', f'name = "{name}"'))
    return tmp_path / "mine"


def test_a_user_robot_folder_is_a_robot(tmp_path):
    folder = _user_copy(tmp_path)
    r = resolve_robot(str(folder))
    assert r.name == "mine" and not r.shipped and r.urdf == folder / "panda_allegro.urdf"


def test_a_user_robot_may_not_take_a_shipped_robots_name(tmp_path):
    """Checkpoints are filed by the robot's name: a copy named panda_allegro would take the Panda's."""
    with pytest.raises(WarpcatchError, match="is a shipped robot's; give your robot its own name"):
        resolve_robot(str(_user_copy(tmp_path, name="panda_allegro")))


def test_a_joint_in_neither_arm_nor_hand_is_refused(tmp_path):
    """A gripper left on the arm: its joint would get a servo no module drives."""
    from warpcatch.assets.robots import robot_scene_config
    from warpcatch.assets.scene import build_scene

    folder = _user_copy(tmp_path)
    spec = folder / "spec.toml"
    spec.write_text(spec.read_text().replace(', "thumb_joint3"]', ']', 1)
                    .replace("0.15, 0.15]\nkp", "0.15]\nkp", 1))
    text = spec.read_text()
    for key in ("kp", "kv", "armature"):  # the hand's lists lose their last entry (the arm's come first)
        i = text.index(f"\n{key} = [", text.index("[hand]"))
        j = text.index("]", i)
        text = text[:i] + text[i:j].rsplit(",", 1)[0] + text[j:]
    spec.write_text(text)
    with pytest.raises(WarpcatchError, match="joint 'thumb_joint3' moves but is in neither"):
        build_scene(("ball",), object_contacts=False, config=robot_scene_config(str(folder)))


def test_both_robots_kv_damp_their_servos_critically():
    """The specs' kv are warpcatch.assets.tuning.critical_kv (what `convert --print-kv` prints)."""
    from warpcatch.assets.spec import load_spec
    from warpcatch.assets.tuning import critical_kv

    for name in ("panda_allegro", "iiwa_allegro"):
        r = resolve_robot(name)
        rs = load_spec(r.spec)
        kv = critical_kv(r.urdf, r.spec)
        assert [kv[j] for j in rs.arm.joints] == list(rs.arm.kv), name
        assert [kv[j] for j in rs.hand.joints] == list(rs.hand.kv), name


@pytest.mark.parametrize("bad, needle", [("nope", "no robot 'nope'"), ("robots", "expected one robot spec")])
def test_a_bad_robot_is_one_line(bad, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "robots").mkdir()
    with pytest.raises(WarpcatchError, match=needle):
        resolve_robot(bad)


def test_a_robot_without_checkpoints_says_how_to_train_them():
    from warpcatch.paths import CHECKPOINTS, shipped_checkpoint

    assert shipped_checkpoint("grasp") == shipped_checkpoint("grasp", "panda_allegro") == CHECKPOINTS / "grasp"
    assert shipped_checkpoint("predictor_stream", "iiwa_allegro") == CHECKPOINTS / "predictor_stream"  # the object's
    with pytest.raises(WarpcatchError, match="train all --robot iiwa_allegro"):
        shipped_checkpoint("reach", "iiwa_allegro")


def test_the_second_robot_is_up_to_date_with_its_tool():
    """robots/iiwa_allegro is what tools/make_iiwa_allegro.py writes from the public iiwa URDF."""
    pytest.importorskip("pybullet_data")
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "make_iiwa_allegro.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_second_robot_converts_to_its_shipped_mjcf():
    from warpcatch.assets.urdf import convert_urdf

    r = resolve_robot("iiwa_allegro")
    shipped = (r.folder / "iiwa_allegro.xml").read_text()
    # without an output path the converter gives the meshes' absolute paths
    want = shipped.replace('file="iiwa_allegro_meshes/', f'file="{r.folder}/iiwa_allegro_meshes/')
    assert convert_urdf(r.urdf, spec_path=r.spec) == want


def test_the_second_robot_keeps_the_arms_public_geometry_with_the_data_sheets_limits():
    from warpcatch.assets.scene import urdf_velocity_limits

    r = resolve_robot("iiwa_allegro")
    text = r.urdf.read_text()
    assert "Robert Krug & Todor Stoyanov" in text  # the public URDF's licence header travels with it
    vel = urdf_velocity_limits(r.urdf)
    deg = [85, 85, 100, 75, 130, 135, 135]  # KUKA LBR iiwa 14 R820 data sheet
    np.testing.assert_allclose([vel[f"lbr_iiwa_joint_{i + 1}"] for i in range(7)], np.radians(deg), atol=1e-6)
    assert '<mesh filename="iiwa_allegro_meshes/arm/meshes/link_5.stl"/>' in text


def test_the_second_robot_steps_holds_its_start_and_faces_the_throws():
    from warpcatch.assets.robots import robot_scene_config
    from warpcatch.sim.simulator import SimConfig, Simulator

    sim = Simulator(SimConfig(nworld=2, objects=("ball",), object_contacts=True, seed=0,
                              scene=robot_scene_config("iiwa_allegro")))
    assert len(sim.scene.arm_joints) == 7 and len(sim.scene.hand_act) == 16 and len(sim.scene.kp_sites) == 16
    assert sim.scene.kp_side.tolist() == [0] * 4 + [1] * 9 + [2] * 3
    sim.reset()
    for _ in range(25):  # 0.5 s, nothing commanded
        sim.step()
    v = sim.views
    np.testing.assert_allclose(v["arm_q"][0], sim.scene.arm_start, atol=0.05)
    # the palm where the spec's note says the searched start pose puts it: beside the base, facing the throws
    np.testing.assert_allclose(v["palm_pos"][0], [0.12, -0.55, 0.77], atol=0.01)
    assert v["palm_normal"][0][0] > 0.95  # towards the throws (+x)
    assert not v["robot_contact"].any()


def test_the_reaching_task_runs_on_the_second_robot():
    from warpcatch.tasks.registry import make_task

    task = make_task("reach", 4, seed=0, robot="iiwa_allegro")
    obs = task.reset(seed=0)
    assert obs.shape == (4, 19)
    res = task.step(np.zeros((4, 6), np.float32))
    assert np.isfinite(res.obs).all()
    assert task.sim.scene.config.spec.endswith("iiwa_allegro.toml")


def test_a_policy_of_one_robot_is_refused_for_another():
    from warpcatch.paths import shipped_checkpoint
    from warpcatch.policies import load_policy
    from warpcatch.system.targets import check_robot, policy_robot

    reach = load_policy(shipped_checkpoint("reach"))
    assert policy_robot(reach) == DEFAULT_ROBOT
    check_robot(reach, "panda_allegro")
    with pytest.raises(WarpcatchError, match="trained for robot 'panda_allegro', not 'iiwa_allegro'"):
        check_robot(reach, "iiwa_allegro")


def test_a_robot_whose_arm_is_not_7_dof_is_refused_in_one_line(tmp_path):
    """The simulator's kernels are written for 7 arm joints (state_kernels.NARM): a 6-DoF arm is
    refused by name, not indexed out of range."""
    import shutil

    from warpcatch.assets.scene import SceneConfig
    from warpcatch.sim.simulator import SimConfig, Simulator

    shutil.copytree(ROBOTS_DIR / "panda_allegro", tmp_path / "six")
    spec = tmp_path / "six" / "panda_allegro.toml"
    text = spec.read_text()
    text = text.replace('"panda_joint6", "panda_joint7"]', '"panda_joint6"]', 1)
    for key in ("start", "kp", "kv", "armature", "acc_limit", "jerk_limit"):
        head, sep, rest = text.partition(f"\n{key} = [")
        vals, end, tail = rest.partition("]")
        text = head + sep + ", ".join(vals.split(", ")[:6]) + end + tail  # the first (the arm's) list of each
    spec.write_text(text)
    urdf = tmp_path / "six" / "panda_allegro.urdf"  # joint 7 welded: a 6-DoF arm
    urdf.write_text(urdf.read_text().replace('<joint name="panda_joint7" type="revolute">',
                                             '<joint name="panda_joint7" type="fixed">'))
    with pytest.raises(WarpcatchError, match="arm has 6 joints; the simulator's kernels are written for 7"):
        Simulator(SimConfig(nworld=1, objects=("ball",), scene=SceneConfig(urdf=str(tmp_path / "six" /
                                                                                "panda_allegro.urdf"),
                                                                        spec=str(spec))))


# --- warpcatch assemble ---------------------------------------------------------------------
INERTIAL = ('<inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/>'
            '</inertial>')
ARM = ('<?xml version="1.0"?>\n<!-- the arm: licence note -->\n<robot name="arm"><material name="m">'
       '<color rgba="1 0 0 1"/></material>'
       '<link name="base"><visual><geometry><mesh filename="meshes/b.obj"/></geometry></visual></link>'
       '<link name="flange">' + INERTIAL + '</link>'
       '<joint name="j1" type="revolute"><parent link="base"/><child link="flange"/>'
       '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="2"/></joint></robot>')
HAND = ('<robot name="hand"><link name="palm">' + INERTIAL
        + '<collision><geometry><box size="0.1 0.1 0.02"/></geometry></collision></link>'
        '<link name="finger">' + INERTIAL + '</link>'
        '<joint name="f1" type="revolute"><parent link="palm"/>'
        '<child link="finger"/><axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="1" velocity="5"/></joint>'
        '</robot>')
OBJ = "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


def _parts(tmp_path):
    (tmp_path / "arm" / "meshes").mkdir(parents=True)
    (tmp_path / "arm" / "arm.urdf").write_text(ARM)
    (tmp_path / "arm" / "meshes" / "b.obj").write_text(OBJ)
    (tmp_path / "hand.urdf").write_text(HAND)
    return tmp_path / "arm" / "arm.urdf", tmp_path / "hand.urdf"


def test_assemble_mounts_the_hand_on_the_flange_and_copies_the_meshes(tmp_path):
    import mujoco

    from warpcatch.assets.assemble import assemble_urdf
    from warpcatch.assets.urdf import load_urdf

    arm, hand = _parts(tmp_path)
    out = tmp_path / "robot" / "both.urdf"
    out.parent.mkdir()
    text = assemble_urdf(arm, hand, "flange", out, xyz=(0.0, 0.0, 0.05), rpy=(0.0, 0.0, 0.5), name="both")
    assert "the arm: licence note" in text
    assert (tmp_path / "robot" / "both_meshes" / "arm" / "meshes" / "b.obj").read_text() == OBJ
    u = load_urdf(out)
    assert u.robot.name == "both" and set(u.joint_map) == {"j1", "f1", "palm_mount"}
    mount = u.joint_map["palm_mount"]
    assert (mount.parent, mount.child, mount.type) == ("flange", "palm", "fixed")
    m = mujoco.MjModel.from_xml_string(__import__("warpcatch.assets.urdf", fromlist=["x"]).convert_urdf(out))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.xpos[m.body("palm").id], [0.0, 0.0, 0.05], atol=1e-9)


def test_assemble_refuses_a_name_both_use_and_leaves_nothing(tmp_path):
    from warpcatch.assets.assemble import assemble_urdf

    arm, _ = _parts(tmp_path)
    out = tmp_path / "o.urdf"
    with pytest.raises(WarpcatchError, match="is also the arm's"):
        assemble_urdf(arm, arm, "flange", out)
    assert not out.exists() and not (tmp_path / "o_meshes").exists()


def test_naming_the_default_robot_changes_nothing():
    """``--robot panda_allegro`` is the default robot: the same episodes, step for step."""
    from warpcatch.tasks.registry import make_task

    out = []
    for kw in ({}, {"robot": str(ROBOTS_DIR / "panda_allegro")}):
        task = make_task("catch", 4, seed=5, after_switch="scripted", switch_time=(0.15, 0.15), **kw)
        obs = [task.reset(seed=5)]
        for _ in range(40):
            obs.append(task.step(np.zeros((4, task.act_dim), np.float32)).obs)
        out.append(np.stack(obs))
    np.testing.assert_array_equal(out[0], out[1])
