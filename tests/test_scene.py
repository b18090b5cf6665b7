"""The catching scene: contact filtering, the mean throw meets the workspace, no tunnelling."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from warpcatch import config as C
from warpcatch.assets.scene import (
    FLOOR_CONAFFINITY,
    FLOOR_CONTYPE,
    OBJECT_CONAFFINITY,
    OBJECT_CONTYPE,
    ROBOT_CONAFFINITY,
    ROBOT_CONTYPE,
    SELF_BIT,
    build_scene,
)


@pytest.fixture(scope="module")
def scene():
    return build_scene(("cylinder0", "ball"))


def _collides(ct1, ca1, ct2, ca2):
    return bool((ct1 & ca2) or (ct2 & ca1))


def test_only_the_pairs_that_matter_collide():
    assert not _collides(ROBOT_CONTYPE, ROBOT_CONAFFINITY, ROBOT_CONTYPE, ROBOT_CONAFFINITY)
    hand = (ROBOT_CONTYPE | SELF_BIT, ROBOT_CONAFFINITY | SELF_BIT)
    forearm = (ROBOT_CONTYPE, ROBOT_CONAFFINITY | SELF_BIT)
    assert _collides(*hand, *hand) and _collides(*hand, *forearm) and not _collides(*forearm, *forearm)
    assert not _collides(*hand, FLOOR_CONTYPE, FLOOR_CONAFFINITY)
    assert _collides(*hand, OBJECT_CONTYPE, OBJECT_CONAFFINITY)
    assert not _collides(ROBOT_CONTYPE, ROBOT_CONAFFINITY, FLOOR_CONTYPE, FLOOR_CONAFFINITY)
    assert _collides(ROBOT_CONTYPE, ROBOT_CONAFFINITY, OBJECT_CONTYPE, OBJECT_CONAFFINITY)
    assert _collides(OBJECT_CONTYPE, OBJECT_CONAFFINITY, FLOOR_CONTYPE, FLOOR_CONAFFINITY)


def test_scene_layout(scene):
    m = scene.mjm
    assert m.opt.timestep == pytest.approx(C.PHYSICS_DT)
    assert m.nu == 23 and len(scene.arm_qpos) == 7 and len(scene.hand_qpos) == 16
    assert len(scene.kp_sites) == 16 and scene.palm_site >= 0
    # every robot geom is a collision geom with the robot's contact bits; no visual duplicates
    assert len(scene.robot_geoms) > 0
    body_of = m.geom_bodyid
    for g in range(m.ngeom):
        if g == scene.floor_geom or body_of[g] == scene.object_body:
            continue
        # the robot's bits, plus the self-collision bit on hand (both) and forearm (conaffinity) geoms
        assert (m.geom_contype[g] & ~SELF_BIT, m.geom_conaffinity[g] & ~SELF_BIT) == (ROBOT_CONTYPE, ROBOT_CONAFFINITY)
    # Stokes drag on the object's free joint
    dof = scene.object_dof
    assert np.allclose(m.dof_damping[dof : dof + 3], C.OBJECT_MASS * C.LINEAR_DAMPING_RATE)
    assert (m.dof_damping[dof + 3 : dof + 6] > 0).all()
    # no contact at the start pose
    d = mujoco.MjData(m)
    d.qpos[:] = scene.start_qpos()
    mujoco.mj_forward(m, d)
    assert d.ncon == 0


def test_reach_scene_object_collides_with_nothing():
    """The reaching task's scene (its four objects, object_contacts=False): no object geom has
    contact bits, and an object put into the hand or into the floor makes no contact."""
    from warpcatch.tasks.reach import TRAINING_OBJECTS

    s = build_scene(TRAINING_OBJECTS, object_contacts=False)
    m = s.mjm
    geoms = [g for ids in s.variant_geoms for g in ids]
    assert len(geoms) >= len(TRAINING_OBJECTS)
    assert all(m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0 for g in geoms)
    d = mujoco.MjData(m)
    d.qpos[:] = s.start_qpos()
    mujoco.mj_kinematics(m, d)
    a = s.object_qpos
    for where in (d.site_xpos[s.palm_site].copy(), np.array([1.5, 0.0, 0.0])):  # the palm; the floor
        d.qpos[a : a + 3] = where
        mujoco.mj_forward(m, d)
        assert d.ncon == 0, where
    # the same placements in the catching scene do make contacts (the check can fail)
    c = build_scene(TRAINING_OBJECTS)
    dc = mujoco.MjData(c.mjm)
    dc.qpos[:] = c.start_qpos()
    for where in (d.site_xpos[s.palm_site].copy(), np.array([1.5, 0.0, 0.0])):
        dc.qpos[c.object_qpos : c.object_qpos + 3] = where
        mujoco.mj_forward(c.mjm, dc)
        assert dc.ncon > 0, where


def test_mesh_and_primitive_objects_share_a_scene():
    """A mixed scene carries the tiny mesh inactive mesh geoms show (tests/test_mixed_meshes.py
    runs it); a primitive-only scene does not."""
    sc = build_scene(("cylinder0", "mug"))
    assert sc.inactive_mesh >= 0 and sc.mjm.mesh_vertnum[sc.inactive_mesh] == 4
    assert build_scene(("cylinder0", "ball")).inactive_mesh == -1


def _palm_ik(scene, target, iters=300):
    """Plain DLS IK on the palm position in MuJoCo C, joint limits respected (test oracle)."""
    m = scene.mjm
    d = mujoco.MjData(m)
    d.qpos[:] = scene.start_qpos()
    lo, hi = m.jnt_range[scene.arm_joints].T
    jacp = np.zeros((3, m.nv))
    for _ in range(iters):
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        err = target - d.site_xpos[scene.palm_site]
        if np.linalg.norm(err) < 1e-3:
            break
        mujoco.mj_jacSite(m, d, jacp, None, scene.palm_site)
        J = jacp[:, scene.arm_dof]
        dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), err)
        d.qpos[scene.arm_qpos] = np.clip(d.qpos[scene.arm_qpos] + np.clip(dq, -0.2, 0.2), lo, hi)
    mujoco.mj_kinematics(m, d)
    return float(np.linalg.norm(target - d.site_xpos[scene.palm_site]))


def test_mean_throw_passes_through_the_hands_workspace(scene):
    """Fly the paper's mean throw (MuJoCo C, no contacts), then reach points of its path."""
    s = build_scene(("cylinder0",), object_contacts=False)
    m = s.mjm
    d = mujoco.MjData(m)
    d.qpos[:] = s.start_qpos()
    mean = C.ThrowConfig().mean()
    a, dof = s.object_qpos, s.object_dof
    d.qpos[a : a + 3] = mean["pos"][0]
    d.qpos[a + 3 : a + 7] = mean["quat"][0]
    d.qvel[dof : dof + 3] = mean["linvel"][0]
    path = []
    for _ in range(int(1.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
        path.append(d.qpos[a : a + 3].copy())
    path = np.asarray(path)
    near = path[(path[:, 0] > 0.2) & (path[:, 0] < 0.9)]
    assert len(near) > 10, "the mean throw never comes in front of the robot"
    errors = [_palm_ik(s, p) for p in near[:: max(1, len(near) // 8)]]
    assert min(errors) < 0.01, errors


def _plate_penetration(dt, solref_tc, speed=5.5):
    xml = (f"""
    <mujoco><option timestep="{dt}" gravity="0 0 0"/>
      <worldbody>
        <geom name="finger" type="box" size="0.005 0.05 0.05" pos="0 0 1" solref="{solref_tc} 1"/>
        <body name="o" pos="0.2 0 1"><freejoint/>
          <geom type="cylinder" size="0.025 0.1" quat="0.7071068 0.7071068 0 0" mass="0.3" """
           f"""solref="{solref_tc} 1"/></body>
      </worldbody></mujoco>""")
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qvel[0] = -speed
    xs = []
    for _ in range(int(0.3 / dt)):
        mujoco.mj_step(m, d)
        xs.append(d.qpos[0])
    return 0.025 + 0.005 - min(xs), min(xs) < 0.0


def test_fast_object_does_not_tunnel_through_a_finger(scene):
    """The thinnest training cylinder at 5.5 m/s stops at a 1 cm plate with the scene's settings."""
    dt = scene.mjm.opt.timestep
    g = scene.variant_geoms[0][0]
    tc = float(scene.mjm.geom_solref[g][0])
    assert tc == pytest.approx(2 * dt)
    assert np.allclose(scene.mjm.geom_solref[scene.robot_geoms, 0], tc)
    pen, through = _plate_penetration(dt, tc)
    assert not through and pen < 0.025, pen
    # and MuJoCo's default contact time constant would let it through (why solref is set)
    _, through_default = _plate_penetration(dt, 0.02)
    assert through_default


def test_shipped_mjcf_is_what_the_converter_makes():
    from warpcatch.assets import scene as S
    from warpcatch.assets.urdf import convert_urdf

    shipped = (S.ROBOT_URDF.parent / "panda_allegro.xml").read_text()
    assert convert_urdf(S.ROBOT_URDF, spec_path=S.ROBOT_SPEC) == shipped, (
        "robots/panda_allegro/panda_allegro.xml is stale: rerun `warpcatch convert`"
    )


@pytest.mark.parametrize("tilt_deg,slides", [(20.0, False), (35.0, True)])
def test_friction_holds_below_and_slips_above_its_angle(tilt_deg, slides):
    """A cube resting on the floor under gravity tilted by theta: it stays while tan(theta) < mu
    (0.5: 26.6 deg) and slides beyond, with a = g (sin - mu cos). mu is set to 0.5, not the
    scene's 1.0: beyond 45 deg a cube also tips over."""
    from warpcatch.assets.scene import SceneConfig
    from warpcatch.sim.simulator import SimConfig, Simulator

    mu = 0.5
    th = np.radians(tilt_deg)
    g = 9.81 * np.array([np.sin(th), 0.0, -np.cos(th)])
    s = Simulator(SimConfig(nworld=1, objects=("rubiks_cube",), robot=False, seed=0,
                            scene=SceneConfig(gravity=tuple(g), friction=(mu, *SceneConfig().friction[1:]))))
    half = 0.057 / 2
    s.reset(throws={"pos": np.array([[0.0, 0.0, half]]), "quat": np.array([[1.0, 0.0, 0.0, 0.0]]),
                    "linvel": np.zeros((1, 3)), "angvel": np.zeros((1, 3))})
    steps = int(round(0.5 / s.control_dt))
    for _ in range(steps):
        s.step()
    dx = float(s.views["obj_pos"][0, 0])
    if slides:
        expect = 0.5 * 9.81 * (np.sin(th) - mu * np.cos(th)) * 0.5 ** 2
        assert dx == pytest.approx(expect, rel=0.15), (dx, expect)
    else:
        assert abs(dx) < 0.003, dx
    assert abs(float(s.views["obj_pos"][0, 2]) - half) < 0.005  # on the floor, not tipped or sunk


def test_self_collision_only_where_the_hand_can_touch_itself(scene):
    """No robot contact at the start pose or the open hand; the thumb curled into the palm side
    touches another hand geom; arm links never collide with each other."""
    m = scene.mjm
    d = mujoco.MjData(m)
    d.qpos[:] = scene.start_qpos()
    mujoco.mj_forward(m, d)
    assert d.ncon == 0
    robot = set(int(g) for g in scene.robot_geoms)
    hand_bodies = {int(m.geom_bodyid[g]) for g in robot if m.geom_contype[g] & SELF_BIT}
    assert int(scene.palm_body) in hand_bodies and len(hand_bodies) >= 13  # palm + 4 x 3 phalanges at least
    # every finger closed as far as it goes: fingers press on each other and the palm side
    d.qpos[scene.hand_qpos] = m.jnt_range[scene.hand_joints, 1]
    mujoco.mj_forward(m, d)
    pairs = [(int(d.contact.geom1[i]), int(d.contact.geom2[i])) for i in range(d.ncon)]
    self_pairs = [p for p in pairs if p[0] in robot and p[1] in robot]
    assert self_pairs, "a fully closed hand touches itself"
    for g1, g2 in self_pairs:
        assert (m.geom_contype[g1] | m.geom_contype[g2]) & SELF_BIT  # a hand geom in every pair
    # an arm folded on itself makes no contact: arm links are not in the self-collision set
    d.qpos[:] = scene.start_qpos()
    d.qpos[scene.arm_qpos[3]] = m.jnt_range[scene.arm_joints[3], 0]
    mujoco.mj_forward(m, d)
    arm_bodies = {int(m.geom_bodyid[g]) for g in robot} - hand_bodies
    for i in range(d.ncon):
        b1, b2 = int(m.geom_bodyid[d.contact.geom1[i]]), int(m.geom_bodyid[d.contact.geom2[i]])
        assert not (b1 in arm_bodies and b2 in arm_bodies)
