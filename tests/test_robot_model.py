"""The Panda + Allegro arm-hand model: robots/panda_allegro/panda_allegro.{urdf,toml}."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import yourdfpy

from warpcatch.geometry import quat_to_mat

ROOT = Path(__file__).resolve().parents[1]
MODEL_DIR = ROOT / "robots" / "panda_allegro"
URDF_PATH = MODEL_DIR / "panda_allegro.urdf"
SPEC_PATH = MODEL_DIR / "panda_allegro.toml"

# Franka Control Interface docs, robot specifications
PANDA_Q_MIN = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
PANDA_Q_MAX = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
PANDA_DQ_MAX = [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100]
PANDA_TAU_MAX = [87, 87, 87, 87, 12, 12, 12]
FINGERS = ["index", "middle", "ring", "thumb"]


@pytest.fixture(scope="module")
def urdf():
    return yourdfpy.URDF.load(str(URDF_PATH), build_scene_graph=True, build_collision_scene_graph=False,
                              load_meshes=False, load_collision_meshes=False)


@pytest.fixture(scope="module")
def spec():
    with open(SPEC_PATH, "rb") as f:
        return tomllib.load(f)


@pytest.fixture(scope="module")
def start_pose(urdf, spec):
    """World frame of every link, the palm site, u_n, u_x and the key-points at the start pose."""
    cfg = {j: float(q) for j, q in zip(spec["arm"]["joints"], spec["arm"]["start"])}
    cfg.update({j: float(q) for j, q in zip(spec["hand"]["joints"], spec["hand"]["open"])})
    urdf.update_cfg(cfg)
    base = urdf.base_link

    def world(link):
        return urdf.get_transform(frame_to=link, frame_from=base)

    palm = spec["palm"]
    t_link = world(palm["link"])
    rot = t_link[:3, :3] @ quat_to_mat(palm["quat"])
    pos = t_link[:3, :3] @ np.array(palm["pos"]) + t_link[:3, 3]
    kps = []
    for k in spec["keypoints"]:
        t = world(k["link"])
        kps.append(t[:3, :3] @ np.array(k["pos"]) + t[:3, 3])
    return {"pos": pos, "rot": rot, "normal": rot @ np.array(palm["normal"]),
            "major": rot @ np.array(palm["major_axis"]), "keypoints": np.array(kps)}


def test_urdf_parses_with_23_revolute_joints(urdf):
    movable = [j for j in urdf.robot.joints if j.type != "fixed"]
    assert len(movable) == 23
    assert len(urdf.actuated_joint_names) == 23
    for j in movable:
        assert j.type == "revolute", j.name
        lim = j.limit
        assert lim is not None and None not in (lim.lower, lim.upper, lim.effort, lim.velocity), j.name
        assert lim.lower < lim.upper and lim.effort > 0 and lim.velocity > 0, j.name
    names = {j.name for j in movable}
    assert names == {f"panda_joint{i}" for i in range(1, 8)} | {f"{f}_joint{k}" for f in FINGERS for k in range(4)}
    assert urdf.base_link == "panda_link0"


def test_arm_limits_are_the_published_panda_values(urdf):
    joints = {j.name: j for j in urdf.robot.joints}
    for i in range(7):
        lim = joints[f"panda_joint{i + 1}"].limit
        assert lim.lower == pytest.approx(PANDA_Q_MIN[i], abs=1e-6)
        assert lim.upper == pytest.approx(PANDA_Q_MAX[i], abs=1e-6)
        assert lim.velocity == pytest.approx(PANDA_DQ_MAX[i], abs=1e-6)
        assert lim.effort == pytest.approx(PANDA_TAU_MAX[i], abs=1e-6)


def test_arm_kinematics_follow_the_panda_dh(urdf):
    """At q = 0 the flange sits 0.088 m forward of and 0.926 m above the base, facing down."""
    urdf.update_cfg(np.zeros(23))
    t = urdf.get_transform(frame_to="panda_hand_mount", frame_from="panda_link0")
    np.testing.assert_allclose(t[:3, 3], [0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107], atol=1e-6)
    np.testing.assert_allclose(t[:3, 2], [0.0, 0.0, -1.0], atol=1e-6)


def test_finger_limits_present(urdf):
    joints = {j.name: j for j in urdf.robot.joints}
    for f in FINGERS:
        for k in range(4):
            lim = joints[f"{f}_joint{k}"].limit
            assert -0.5 < lim.lower < lim.upper < 1.8
            assert lim.effort == pytest.approx(0.7)
    assert joints["thumb_joint0"].limit.lower == pytest.approx(0.263)  # Allegro thumb rotator


def test_link_inertias_are_physical(urdf):
    for link in urdf.robot.links:
        assert link.inertial is not None, link.name
        assert 0.0 < link.inertial.mass < 6.0, link.name
        inertia = np.asarray(link.inertial.inertia, float)
        np.testing.assert_allclose(inertia, inertia.T, err_msg=link.name)
        ev = np.linalg.eigvalsh(inertia)
        assert ev.min() > 0, link.name
        a, b, c = ev
        assert a + b >= c * (1 - 1e-9), link.name  # triangle inequality on the principal moments


def test_masses_are_plausible(urdf):
    mass = {link.name: link.inertial.mass for link in urdf.robot.links}
    for i in range(1, 8):
        assert 0.5 < mass[f"panda_link{i}"] < 5.0
    hand = sum(m for n, m in mass.items() if n == "allegro_palm" or n.split("_")[0] in FINGERS)
    assert 1.0 <= hand <= 1.5


def test_collision_geometry_is_primitive(urdf):
    for link in urdf.robot.links:
        assert link.collisions, link.name
        for c in link.collisions:
            g = c.geometry
            assert g.mesh is None and (g.box or g.cylinder or g.sphere), link.name


def test_spec_names_only_what_the_urdf_has(urdf, spec):
    links = {link.name for link in urdf.robot.links}
    movable = {j.name for j in urdf.robot.joints if j.type != "fixed"}
    assert len(spec["arm"]["joints"]) == 7 and len(spec["hand"]["joints"]) == 16
    assert set(spec["arm"]["joints"]) | set(spec["hand"]["joints"]) == movable
    for key in ("start", "kp", "kv", "armature"):
        assert len(spec["arm"][key]) == 7, key
    for key in ("open", "kp", "kv"):
        assert len(spec["hand"][key]) == 16, key
    assert spec["palm"]["link"] in links
    assert all(k["link"] in links for k in spec["keypoints"])
    assert all(a in links and b in links for a, b in spec["contacts"]["exclude"])
    assert (MODEL_DIR / spec["robot"]["urdf"]).resolve() == URDF_PATH.resolve()


def test_spec_loads_with_the_project_parser(urdf):
    from warpcatch.assets.spec import load_spec

    s = load_spec(SPEC_PATH)
    s.check_against([link.name for link in urdf.robot.links], [j.name for j in urdf.robot.joints],
                    [j.name for j in urdf.robot.joints if j.type != "fixed"], URDF_PATH)
    assert len(s.keypoints) == 16


def test_start_and_open_poses_are_inside_the_limits(urdf, spec):
    joints = {j.name: j for j in urdf.robot.joints}
    for group, key, margin in (("arm", "start", 0.3), ("hand", "open", 0.0)):
        for name, q in zip(spec[group]["joints"], spec[group][key]):
            lim = joints[name].limit
            assert lim.lower + margin <= q <= lim.upper - margin, name
    for group in ("arm", "hand"):
        for name, kp in zip(spec[group]["joints"], spec[group]["kp"]):
            assert kp > 0 and kp * 0.02 < joints[name].limit.effort, name  # 0.02 rad does not saturate


def test_palm_axes_are_unit_and_orthogonal(spec):
    n, u = np.array(spec["palm"]["normal"]), np.array(spec["palm"]["major_axis"])
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-9)
    assert np.linalg.norm(u) == pytest.approx(1.0, abs=1e-9)
    assert abs(np.dot(n, u)) < 1e-9
    assert np.linalg.norm(spec["palm"]["quat"]) == pytest.approx(1.0, abs=1e-6)


def test_sixteen_keypoints(spec):
    assert len(spec["keypoints"]) == 16
    links = [k["link"] for k in spec["keypoints"]]
    assert links.count("allegro_palm") == 4
    for f in FINGERS:
        assert sum(link.startswith(f + "_") for link in links) == 3, f


def test_palm_at_start_faces_the_throws(start_pose):
    """The start pose (docs/catchability.md): the hand waits in the throws' lateral plane
    (y ~ -0.5 m, where the throws fly) at a height they pass, palm towards them (+x)."""
    p, n, u = start_pose["pos"], start_pose["normal"], start_pose["major"]
    assert 0.0 < p[0] < 0.4 and 0.5 < p[2] < 1.2 and abs(p[1] + 0.5) < 0.1
    assert n[0] > 0.9
    assert abs(np.dot(n, u)) < 1e-6


def test_keypoints_at_start_lie_on_the_grasp_side(start_pose):
    p, n, kps = start_pose["pos"], start_pose["normal"], start_pose["keypoints"]
    heights = (kps - p) @ n
    assert heights.min() > -2e-3, heights
    dist = np.linalg.norm(kps - p, axis=1)
    assert dist.max() < 0.25, dist
    assert len({tuple(np.round(k, 4)) for k in kps}) == 16  # all distinct


def test_shipped_files_match_the_generator():
    gen = ROOT / "tools" / "make_robot.py"  # shipped with the model: missing is a failure, not a skip
    import importlib.util

    mod_spec = importlib.util.spec_from_file_location("make_robot", gen)
    mod = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(mod)
    urdf_text, spec_text = mod.build()
    assert URDF_PATH.read_text() == urdf_text, "robots/panda_allegro/*.urdf is stale: run tools/make_robot.py"
    assert SPEC_PATH.read_text() == spec_text, "robots/panda_allegro/*.toml is stale: run tools/make_robot.py"
