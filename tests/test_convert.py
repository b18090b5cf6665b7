"""`warpcatch convert`: URDF (+ spec) -> MJCF.

The fixture URDF (tests/data/urdf/fixture_arm.urdf) is copied into a temporary ROS-style
package and its meshes are generated there with trimesh; nothing binary is committed.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest

from warpcatch import cli
from warpcatch.assets import urdf as U
from warpcatch.assets.spec import load_spec
from warpcatch.errors import WarpcatchError

DATA = Path(__file__).parent / "data" / "urdf"
REPO = Path(__file__).resolve().parents[1]
PANDA_URDF = REPO / "robots" / "panda_allegro" / "panda_allegro.urdf"
PANDA_SPEC = PANDA_URDF.with_suffix(".toml")


def make_package(root: Path, package_xml: bool = True) -> Path:
    """root/fixture_pkg/{package.xml, urdf/fixture_arm.{urdf,toml}, meshes/...}; returns the URDF."""
    import trimesh

    pkg = root / "fixture_pkg"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    if package_xml:
        (pkg / "package.xml").write_text("<package><name>fixture_pkg</name></package>\n")
    shutil.copy(DATA / "fixture_arm.urdf", pkg / "urdf")
    shutil.copy(DATA / "fixture_arm.toml", pkg / "urdf")
    trimesh.creation.box((0.05, 0.05, 0.3)).export(pkg / "meshes" / "link1.stl")
    trimesh.creation.box((0.04, 0.03, 0.02)).export(pkg / "meshes" / "slider.obj")
    trimesh.creation.icosphere(subdivisions=1, radius=0.01).export(pkg / "meshes" / "finger.dae")
    return pkg / "urdf" / "fixture_arm.urdf"


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    """The fixture converted once, with its spec, through the CLI."""
    root = tmp_path_factory.mktemp("conv")
    urdf = make_package(root)
    out = root / "out" / "arm.xml"
    rc = cli.main(["convert", str(urdf), "--spec", str(urdf.with_suffix(".toml")), "-o", str(out)])
    assert rc == 0
    return urdf, out, mujoco.MjModel.from_xml_path(str(out))


def listing(d: Path) -> list[str]:
    return sorted(p.name for p in d.rglob("*")) if d.exists() else []


# ---------------------------------------------------------------------------------------------
# forward kinematics


def fk_agree(urdf_path: Path, model: mujoco.MjModel, n: int = 100, seed: int = 0) -> None:
    """yourdfpy and MuJoCo place every link alike at n random configurations."""
    u = U.load_urdf(urdf_path, build_scene_graph=True)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    joints = [u.joint_map[name] for name in u.actuated_joint_names]
    assert joints, "nothing to move"
    links = [l.name for l in u.robot.links]
    for _ in range(n):
        cfg = {}
        for j in joints:
            if j.type == "continuous":
                lo, hi = -np.pi, np.pi
            else:
                lo, hi = j.limit.lower, j.limit.upper
            cfg[j.name] = float(rng.uniform(lo, hi))
        u.update_cfg(cfg)
        data.qpos[:] = model.qpos0
        for name, v in cfg.items():
            data.qpos[model.joint(name).qposadr[0]] = v
        for j in u.robot.joints:  # the MJCF holds mimic joints by an equality; place them as yourdfpy does
            if j.mimic is not None:
                q = j.mimic.multiplier * cfg[j.mimic.joint] + j.mimic.offset
                data.qpos[model.joint(j.name).qposadr[0]] = q
        mujoco.mj_kinematics(model, data)
        for link in links:
            T = u.get_transform(frame_to=link, frame_from=u.base_link)
            b = model.body(link).id
            np.testing.assert_allclose(data.xpos[b], T[:3, 3], atol=1e-6, err_msg=f"position of {link}")
            np.testing.assert_allclose(data.xmat[b].reshape(3, 3), T[:3, :3], atol=1e-6,
                                       err_msg=f"orientation of {link}")
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, data.xquat[b])
            np.testing.assert_allclose(R.reshape(3, 3), T[:3, :3], atol=1e-6, err_msg=f"xquat of {link}")


def test_fk_fixture(converted):
    urdf, _, model = converted
    fk_agree(urdf, model)


def test_fk_shipped_robot(tmp_path):
    out = tmp_path / "panda_allegro.xml"
    U.convert_urdf(PANDA_URDF, PANDA_SPEC, out)
    model = mujoco.MjModel.from_xml_path(str(out))
    fk_agree(PANDA_URDF, model)
    spec = load_spec(PANDA_SPEC)
    assert model.site("palm") is not None
    assert all(model.site(f"kp{i}") is not None for i in range(len(spec.keypoints)))
    for g in spec.groups:
        for j in g.joints:
            assert model.actuator(f"act_{j}") is not None
    put_model_cpu(model)


# ---------------------------------------------------------------------------------------------
# what survives the conversion


def test_limits_masses_inertias(converted):
    urdf, _, m = converted
    u = U.load_urdf(urdf)
    for j in u.robot.joints:
        if j.type == "fixed":
            continue
        mj = m.joint(j.name)
        if j.type == "continuous":
            assert mj.limited[0] == 0
            assert m.actuator(f"act_{j.name}").ctrllimited[0] == 0
        else:
            assert mj.limited[0] == 1
            np.testing.assert_allclose(mj.range, [j.limit.lower, j.limit.upper])
            np.testing.assert_allclose(m.actuator(f"act_{j.name}").ctrlrange, [j.limit.lower, j.limit.upper])
        assert mj.type[0] == (mujoco.mjtJoint.mjJNT_SLIDE if j.type == "prismatic" else mujoco.mjtJoint.mjJNT_HINGE)
        a = m.actuator(f"act_{j.name}")
        assert a.forcelimited[0] == 1
        np.testing.assert_allclose(a.forcerange, [-j.limit.effort, j.limit.effort])
        axis = np.asarray(j.axis) / np.linalg.norm(j.axis)
        np.testing.assert_allclose(mj.axis, axis, atol=1e-12)
    for link in u.robot.links:
        b = m.body(link.name)
        if link.inertial is None:
            assert b.mass[0] == 0
            continue
        assert b.mass[0] == pytest.approx(link.inertial.mass, rel=1e-12)
        T = link.inertial.origin if link.inertial.origin is not None else np.eye(4)
        np.testing.assert_allclose(b.ipos, T[:3, 3], atol=1e-12)
        want = T[:3, :3] @ link.inertial.inertia @ T[:3, :3].T
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, b.iquat)
        R = R.reshape(3, 3)
        got = R @ np.diag(b.inertia) @ R.T
        np.testing.assert_allclose(got, want, atol=1e-10, rtol=1e-8, err_msg=link.name)


def test_gains_sites_keyframe(converted):
    urdf, _, m = converted
    spec = load_spec(urdf.with_suffix(".toml"))
    for g in spec.groups:
        for i, j in enumerate(g.joints):
            a = m.actuator(f"act_{j}")
            assert a.gainprm[0] == pytest.approx(g.kp[i])
            assert a.biasprm[1] == pytest.approx(-g.kp[i])
            assert a.biasprm[2] == pytest.approx(-g.kv[i])  # the servo's D term, inside its force range
            # passive damping only where the URDF gives <dynamics damping> (the fixture's joint1: 0.5)
            assert m.dof_damping[m.joint(j).dofadr[0]] == pytest.approx(0.5 if j == "joint1" else 0.0)
            if g.armature is not None:
                assert m.dof_armature[m.joint(j).dofadr[0]] == pytest.approx(g.armature[i])
    # a joint the spec does not name: default kp and kv, no passive damping without URDF <dynamics>
    assert m.actuator("act_side_joint").gainprm[0] == pytest.approx(U.DEFAULT_KP)
    assert m.actuator("act_side_joint").biasprm[2] == pytest.approx(-U.DEFAULT_KV)
    assert m.dof_damping[m.joint("side_joint").dofadr[0]] == 0.0
    # palm and key-points
    palm = m.site("palm")
    assert m.body(palm.bodyid[0]).name == spec.palm.link
    np.testing.assert_allclose(palm.pos, spec.palm.pos)
    np.testing.assert_allclose(palm.quat, spec.palm.quat, atol=1e-12)
    for i, k in enumerate(spec.keypoints):
        s = m.site(f"kp{i}")
        assert m.body(s.bodyid[0]).name == k.link
        np.testing.assert_allclose(s.pos, k.pos)
    np.testing.assert_allclose(m.numeric(U.PALM_AXES_NUMERIC).data, [0, 0, 1, 1, 0, 0])
    # keyframe: arm start + hand open, ctrl holding it
    key = m.key(U.START_KEY)
    pose = dict(zip(spec.arm.joints, spec.arm.pose)) | dict(zip(spec.hand.joints, spec.hand.pose))
    for j, v in pose.items():
        assert key.qpos[m.joint(j).qposadr[0]] == pytest.approx(v)
        assert key.ctrl[m.actuator(f"act_{j}").id] == pytest.approx(v)


def test_geoms_and_excludes(converted):
    _, out, m = converted
    groups = {}
    for g in range(m.ngeom):
        name = m.geom(g).name
        kind = "col" if "_col" in name else "vis"
        groups.setdefault(kind, set()).add((int(m.geom_group[g]), int(m.geom_contype[g]), int(m.geom_conaffinity[g])))
    assert groups["col"] == {(U.COLLISION_GROUP, 1, 1)}
    assert groups["vis"] == {(U.VISUAL_GROUP, 0, 0)}
    assert m.geom("link1_col0").type[0] == mujoco.mjtGeom.mjGEOM_MESH
    assert m.geom("link2_col0").type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
    np.testing.assert_allclose(m.geom("link2_col0").size[:2], [0.04, 0.1])
    # collision mesh scaled 1 1 1.5 -> a 0.05 x 0.05 x 0.45 box
    mid = m.geom("link1_col0").dataid[0]
    v = m.mesh_vert[m.mesh_vertadr[mid]: m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    np.testing.assert_allclose(v.max(0) - v.min(0), [0.05, 0.05, 0.45], atol=1e-6)
    # the .dae was converted next to the output; paths are relative
    assert (out.parent / "arm_meshes" / "finger.stl").is_file()
    text = out.read_text()
    assert 'file="arm_meshes/finger.stl"' in text and 'file="../fixture_pkg/meshes/link1.stl"' in text
    # excludes: adjacent pairs, across the fixed link2->link2_tip, plus the spec's
    sig = {int(s) for s in m.exclude_signature}

    def pair(a, b):
        ia, ib = sorted((m.body(a).id, m.body(b).id))
        return (ia << 16) + ib

    for a, b in [("base", "link1"), ("link1", "link2"), ("link2", "link2_tip"), ("link2_tip", "slider"),
                 ("link2", "slider"), ("link1", "link2_tip"), ("slider", "finger"), ("base", "side"),
                 ("base", "finger")]:
        assert pair(a, b) in sig, (a, b)
    assert pair("link1", "slider") not in sig


def test_output_compiles_from_elsewhere(converted, tmp_path, monkeypatch):
    _, out, _ = converted
    monkeypatch.chdir(tmp_path)
    mujoco.MjModel.from_xml_path(str(out))


def put_model_cpu(model):
    import mujoco_warp
    import warp as wp

    wp.config.quiet = True
    with wp.ScopedDevice("cpu"):
        mujoco_warp.put_model(model)


def test_mujoco_warp_put_model(converted):
    put_model_cpu(converted[2])


def test_no_spec_defaults_and_text_api(tmp_path):
    urdf = make_package(tmp_path)
    before = listing(tmp_path)
    text = U.convert_urdf(urdf)  # no spec, no output file: absolute paths, the .dae inlined
    assert listing(tmp_path) == before
    assert str(urdf.parents[1] / "meshes" / "link1.stl") in text
    m = mujoco.MjModel.from_xml_string(text)
    assert m.nkey == 0 and m.nsite == 0 and m.nnumeric == 0
    for j in ("joint1", "joint2", "slide", "finger_joint", "side_joint"):
        assert m.actuator(f"act_{j}").gainprm[0] == pytest.approx(U.DEFAULT_KP)
    assert m.dof_damping[m.joint("joint1").dofadr[0]] == pytest.approx(0.5)  # URDF <dynamics>
    assert m.actuator("act_joint1").biasprm[2] == pytest.approx(-U.DEFAULT_KV)
    assert m.dof_frictionloss[m.joint("joint1").dofadr[0]] == pytest.approx(0.1)
    assert m.nu == 5 and m.nq == 5
    fk_agree(urdf, m, n=10)


def test_package_dir_option(tmp_path):
    urdf = make_package(tmp_path / "a")
    urdf = variant(urdf, "../meshes/slider.obj", "package://fixture_pkg/meshes/slider.obj", "pkg.urdf")
    store = tmp_path / "b" / "store"
    store.mkdir(parents=True)
    shutil.move(str(urdf.parents[1] / "meshes"), str(store / "meshes"))
    with pytest.raises(WarpcatchError, match="mesh file not found"):  # found fixture_pkg/, no meshes there
        U.convert_urdf(urdf)
    out = tmp_path / "out.xml"
    rc = cli.main(["convert", str(urdf), "-o", str(out), "--package-dir", f"fixture_pkg={store}"])
    assert rc == 0
    assert 'file="b/store/meshes/link1.stl"' in out.read_text()


def test_root_link_not_world(tmp_path):
    urdf = make_package(tmp_path)
    text = urdf.read_text()
    start, end = text.index('<link name="world"/>'), text.index('<link name="base">')
    bad = urdf.parent / "noworld.urdf"
    bad.write_text(text[:start] + text[end:])
    m = mujoco.MjModel.from_xml_string(U.convert_urdf(bad))
    assert m.body("base").parentid[0] == 0 and m.body("base").jntnum[0] == 0
    fk_agree(bad, m, n=20, seed=1)


def test_mimic_joint(tmp_path):
    urdf = make_package(tmp_path)
    bad = variant(urdf, '<limit lower="-1" upper="1" effort="10" velocity="1"/>',
                  '<limit lower="-1" upper="1" effort="10" velocity="1"/>'
                  '<mimic joint="joint1" multiplier="-0.5" offset="0.1"/>',
                  "mimic.urdf")
    m = mujoco.MjModel.from_xml_string(U.convert_urdf(bad))
    assert m.neq == 1 and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "act_side_joint") == -1
    np.testing.assert_allclose(m.eq_data[0, :2], [0.1, -0.5])
    fk_agree(bad, m, n=10)


def test_floating_world_joint(tmp_path):
    (tmp_path / "f.urdf").write_text(
        """<robot name="f"><link name="world"/>
        <joint name="free" type="floating"><parent link="world"/><child link="b"/><origin xyz="0 0 1"/></joint>
        <link name="b"><inertial><mass value="1"/>"""
        """<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
        </robot>"""
    )
    m = mujoco.MjModel.from_xml_string(U.convert_urdf(tmp_path / "f.urdf"))
    assert m.njnt == 1 and m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.nu == 0
    np.testing.assert_allclose(m.qpos0[:3], [0, 0, 1])


# ---------------------------------------------------------------------------------------------
# bad input: one line naming the file and the fault, exit 2, nothing written


def variant(urdf: Path, old: str, new: str, name: str = "bad.urdf") -> Path:
    text = urdf.read_text()
    assert old in text, old
    p = urdf.parent / name
    p.write_text(text.replace(old, new, 1))
    return p


BAD_URDF = {
    "malformed xml": ("<link name=\"side\">", "<link name=\"side\"", "malformed XML"),
    "missing parent": ('<parent link="link1"/><child link="link2"/>', '<parent link="nolink"/><child link="link2"/>',
                       "parent link 'nolink', which does not exist"),
    "missing child": ('<child link="side"/>', '<child link="ghost"/>', "child link 'ghost', which does not exist"),
    "missing mesh": ("meshes/link1.stl\"/>", "meshes/nothere.stl\"/>", "mesh file not found"),
    "escape relative": ("../meshes/slider.obj", "../../../../../../../../etc/x.stl", "leaves the model's folder"),
    "escape absolute": ("../meshes/slider.obj", "/etc/passwd.stl", "leaves the model's folder"),
    "escape package": ("package://fixture_pkg/meshes/finger.dae", "package://fixture_pkg/../../x.stl",
                       "leaves package"),
    "bad joint type": ('type="prismatic"', 'type="wobbly"', "has type 'wobbly'"),
    "massless moving link": ('<link name="side">\n    <inertial><mass value="0.4"/>'
                             '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>',
                             '<link name="side">',
                             "does not compile in MuJoCo: Error: mass and inertia of moving bodies"),
    "bad number": ('<mass value="0.3"/>', '<mass value="heavy"/>', "malformed URDF"),
}

BAD_SPEC = {
    "unknown link": ('link = "slider"\npos  = [0.03', 'link = "palm_link"\npos  = [0.03',
                     "link 'palm_link', which the URDF lacks"),
    "unknown joint": ('"finger_joint"]', '"thumb_joint"]', "joint 'thumb_joint', which the URDF lacks"),
    "fixed joint": ('"finger_joint"]', '"tip_fixed"]', "not a movable joint"),
    "malformed toml": ("[hand]", "[hand", "malformed TOML"),
    "wrong length": ("open   = [0.25]", "open   = [0.25, 0.1]", "must have 1 numbers"),
    "unknown key": ("[hand]", "[hand]\nspeed = 3", "unknown key 'speed'"),
    "not perpendicular": ("major_axis = [1, 0, 0]", "major_axis = [1, 0, 1]", "perpendicular"),
    "bad exclude": ('exclude = [["base", "finger"]]', 'exclude = [["base", "nowhere"]]', "link 'nowhere'"),
}


def expect_failure(tmp_path, capsys, urdf: Path, spec: Path | None, fragment: str, culprit: Path):
    out_dir = tmp_path / "out"
    out = out_dir / "robot.xml"
    argv = ["convert", str(urdf), "-o", str(out)] + (["--spec", str(spec)] if spec else [])
    capsys.readouterr()
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(culprit) in err, err
    assert fragment in err, err
    assert not out_dir.exists(), f"something was written: {listing(out_dir)}"
    return err


@pytest.mark.parametrize("case", sorted(BAD_URDF))
def test_bad_urdf(tmp_path, capsys, case):
    urdf = make_package(tmp_path)
    old, new, fragment = BAD_URDF[case]
    bad = variant(urdf, old, new)
    expect_failure(tmp_path, capsys, bad, None, fragment, bad)


@pytest.mark.parametrize("case", sorted(BAD_SPEC))
def test_bad_spec(tmp_path, capsys, case):
    urdf = make_package(tmp_path)
    old, new, fragment = BAD_SPEC[case]
    spec = variant(urdf.with_suffix(".toml"), old, new, "bad.toml")
    expect_failure(tmp_path, capsys, urdf, spec, fragment, spec)


def test_relative_escape_without_package_xml(tmp_path, capsys):
    urdf = make_package(tmp_path, package_xml=False)  # ../meshes leaves urdf/ when no package.xml
    expect_failure(tmp_path, capsys, urdf, None, "leaves the model's folder", urdf)


def test_missing_files(tmp_path, capsys):
    expect_failure(tmp_path, capsys, tmp_path / "none.urdf", None, "not found", tmp_path / "none.urdf")
    urdf = make_package(tmp_path)
    expect_failure(tmp_path, capsys, urdf, tmp_path / "none.toml", "not found", tmp_path / "none.toml")


@pytest.mark.parametrize("where", ["link name", "mesh path", "element text"])
def test_external_entity_is_refused(tmp_path, capsys, where):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOPSECRET-42")
    urdf = make_package(tmp_path)
    text = urdf.read_text().replace(
        "<robot name=", f'<!DOCTYPE robot [<!ENTITY xxe SYSTEM "file://{secret}">]>\n<robot name=', 1
    )
    if where == "link name":
        text = (text.replace('<link name="side">', '<link name="&xxe;">')
                .replace('<child link="side"/>', '<child link="&xxe;"/>'))
    elif where == "mesh path":
        text = text.replace("package://fixture_pkg/meshes/link1.stl", "&xxe;")
    else:
        text = text.replace('<link name="side">', '<link name="side">&xxe;')
    bad = urdf.parent / "xxe.urdf"
    bad.write_text(text)
    err = expect_failure(tmp_path, capsys, bad, None, "entit", bad)
    assert "TOPSECRET" not in err
    with pytest.raises(WarpcatchError) as e:
        U.convert_urdf(bad)
    assert "TOPSECRET" not in str(e.value)


def test_bad_package_dir_flag(tmp_path, capsys):
    urdf = make_package(tmp_path)
    assert cli.main(["convert", str(urdf), "-o", str(tmp_path / "o.xml"), "--package-dir", "nopath"]) == 2
    assert "PKG=PATH" in capsys.readouterr().err
    assert not (tmp_path / "o.xml").exists()


# ---------------------------------------------------------------------------------------------
# the spec on its own


def test_load_spec_fixture():
    s = load_spec(DATA / "fixture_arm.toml")
    assert s.name == "fixture_arm" and s.urdf == DATA / "fixture_arm.urdf"
    assert s.arm.joints == ("joint1", "joint2", "slide") and s.arm.pose == (0.3, -0.7, 0.02)
    assert s.hand.pose == (0.25,) and s.hand.armature is None
    assert s.palm.link == "slider" and s.palm.normal == (0.0, 0.0, 1.0)
    assert [k.link for k in s.keypoints] == ["slider", "finger"]
    assert s.exclude == (("base", "finger"),)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.name = "x"  # frozen


def test_fuse_fixed_keeps_kinematics_dynamics_and_exclusions():
    """fuse_fixed compiles welded links into one body: fewer bodies, same sites, same M, same exclusions."""
    from warpcatch.assets import scene as S

    plain = mujoco.MjModel.from_xml_string(U.convert_urdf(S.ROBOT_URDF, S.ROBOT_SPEC))
    fused = mujoco.MjModel.from_xml_string(U.convert_urdf(S.ROBOT_URDF, S.ROBOT_SPEC, fuse_fixed=True))
    assert fused.nbody < plain.nbody and fused.nv == plain.nv and fused.ngeom == plain.ngeom
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = rng.uniform(plain.jnt_range[:, 0], plain.jnt_range[:, 1])
        out = []
        for m in (plain, fused):
            d = mujoco.MjData(m)
            d.qpos[:] = q
            mujoco.mj_forward(m, d)
            M = np.zeros((m.nv, m.nv))
            mujoco.mj_fullM(m, d, M)
            sites = {m.site(i).name: d.site_xpos[i].copy() for i in range(m.nsite)}
            out.append((M, sites))
        np.testing.assert_allclose(out[0][0], out[1][0], rtol=1e-9, atol=1e-10)
        for name, p in out[0][1].items():
            np.testing.assert_allclose(out[1][1][name], p, atol=1e-12, err_msg=name)

    # a geom pair excluded in the plain model (welded link next to a jointed one) stays excluded;
    # geoms of one body never collide in MuJoCo
    def excluded(m):
        pairs = set()
        for e in range(m.nexclude):
            b1, b2 = divmod(int(m.exclude_signature[e]), 1 << 16)
            pairs.add((min(b1, b2), max(b1, b2)))
        body = m.geom_bodyid
        return {(m.geom(g1).name, m.geom(g2).name) for g1 in range(m.ngeom) for g2 in range(m.ngeom)
                if g1 < g2 and (body[g1] == body[g2]
                                or (min(body[g1], body[g2]), max(body[g1], body[g2])) in pairs)}

    assert excluded(plain) <= excluded(fused)


def test_a_spec_naming_a_mimic_joint_is_refused(tmp_path, capsys):
    """A mimic joint follows its leader and gets no actuator: a spec giving it gains (here as a
    hand joint) would have them silently dropped, so the spec is refused, naming the leader."""
    urdf = make_package(tmp_path)
    mimic = variant(urdf, '<limit lower="-1" upper="1" effort="10" velocity="1"/>',
                    '<limit lower="-1" upper="1" effort="10" velocity="1"/>'
                    '<mimic joint="joint1" multiplier="-0.5" offset="0.1"/>', "mimic.urdf")
    spec = variant(urdf.with_suffix(".toml"), 'joints = ["finger_joint"]\nopen   = [0.25]\nkp     = [5.0]\n'
                   'kv     = [0.2]', 'joints = ["finger_joint", "side_joint"]\nopen   = [0.25, 0.0]\n'
                   'kp     = [5.0, 5.0]\nkv     = [0.2, 0.2]', "mimic.toml")
    spec.write_text(spec.read_text().replace('urdf = "fixture_arm.urdf"', 'urdf = "mimic.urdf"'))
    err = expect_failure(tmp_path, capsys, mimic, spec, "names joint 'side_joint', which mimics 'joint1'", spec)
    assert "list 'joint1' instead" in err


def test_an_arm_only_spec_converts_and_the_catching_scene_says_what_it_lacks(tmp_path):
    """A robot without a hand has a spec ([arm] alone): it converts; the catching scene, which
    needs the fingers, the palm and the key-points, refuses it in one line naming what is missing."""
    from warpcatch.assets.scene import SceneConfig, build_scene

    urdf = make_package(tmp_path)
    text = (urdf.with_suffix(".toml")).read_text()
    arm_only = urdf.parent / "arm_only.toml"
    arm_only.write_text(text[: text.index("[hand]")])
    m = mujoco.MjModel.from_xml_string(U.convert_urdf(urdf, spec_path=arm_only))
    assert m.nu >= 3
    with pytest.raises(WarpcatchError, match=r"it has no \[hand\], \[palm\], \[\[keypoints\]\]"):
        build_scene(config=SceneConfig(urdf=str(urdf), spec=str(arm_only)))


def test_the_forearm_of_self_collision_comes_from_the_spec(tmp_path):
    """[contacts] forearm names the links the hand may strike; an unknown one is refused."""
    spec = load_spec(Path(__file__).resolve().parents[1] / "robots" / "panda_allegro" / "panda_allegro.toml")
    assert spec.forearm == ("panda_link5",)
    urdf = make_package(tmp_path)
    bad = variant(urdf.with_suffix(".toml"), 'exclude = [["base", "finger"]]',
                  'exclude = [["base", "finger"]]\nforearm = ["elbow"]', "forearm.toml")
    with pytest.raises(WarpcatchError, match="forearm names link 'elbow', which the URDF lacks"):
        U.convert_urdf(urdf, spec_path=bad)
