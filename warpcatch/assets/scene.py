"""The catching scene: the converted arm-hand at the origin, one free object, a floor.

One function, :func:`build_scene`, makes it. The object body carries the geoms of every object
named in ``objects`` (its *variants*); the simulator picks one variant per world by shrinking
the others' geoms to a point at the body origin, inside the active object (``geom_pos``,
``geom_size``, ``geom_rbound`` and the inertial fields are batched per world in MuJoCo Warp), so
one compiled model serves a batch that mixes objects. Geom sizes do not scale meshes: an
inactive mesh geom instead points at a tiny tetrahedron (``object_inactive_mesh``, batched
``geom_dataid``), so mesh and primitive objects mix in one batch too (its cost:
docs/meshes.md).

Contacts are limited to the pairs that matter for catching (hand/arm–object, object–floor):

====================  =======  ===========
geom                  contype  conaffinity
====================  =======  ===========
robot (collision)     1        0
object                3        1
floor                 0        2
====================  =======  ===========

so robot–robot and robot–floor pairs are never even tested. With ``object_contacts=False``
(the reaching task, paper III-C) the object collides with nothing.

Physics step 2 ms, contact time constant 4 ms (``solref = 2·dt``, MuJoCo's stiffest stable
choice) on every colliding geom (both ours). What lets a fast object pass through a thin finger
is not the step but the contact's softness: a contact that penetrates deeper than the object's
radius plus half the finger's thickness flips its normal and pushes the object through
(``tests/test_scene.py`` checks that the fastest throw stops at a 1 cm plate; the
measurements behind both numbers are in ``docs/architecture.md``).
"""

from __future__ import annotations

import dataclasses
import functools
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from warpcatch import config as C
from warpcatch.errors import WarpcatchError

REPO = Path(__file__).resolve().parents[2]
ROBOT_URDF = REPO / "robots" / "panda_allegro" / "panda_allegro.urdf"
ROBOT_SPEC = REPO / "robots" / "panda_allegro" / "panda_allegro.toml"

ROBOT_CONTYPE, ROBOT_CONAFFINITY = 1, 0
OBJECT_CONTYPE, OBJECT_CONAFFINITY = 3, 1
FLOOR_CONTYPE, FLOOR_CONAFFINITY = 0, 2
INACTIVE_MESH = "object_inactive_mesh"
INACTIVE_MESH_SIZE = 1e-4  # m, the edge of the tetrahedron an inactive mesh geom shows
SELF_BIT = 4  # robot self-collision: hand with hand and forearm (SceneConfig.self_collision)


@dataclasses.dataclass(frozen=True)
class SceneConfig:
    objects: tuple = ("cylinder0",)
    robot: bool = True
    object_contacts: bool = True
    timestep: float = C.PHYSICS_DT
    gravity: tuple = C.GRAVITY  # m/s^2 (tests tilt it to check friction)
    linear_damping_rate: float = C.LINEAR_DAMPING_RATE
    angular_damping_rate: float = C.ANGULAR_DAMPING_RATE
    urdf: str = str(ROBOT_URDF)
    spec: str = str(ROBOT_SPEC)
    solver: str = "CG"  # measured faster than Newton on the cpu device (warpcatch bench sim)
    solver_iterations: int = 8
    ls_iterations: int = 8
    integrator: str = "Euler"
    # Euler's implicit damping (a copy of M, a second factorisation and solve every step) is
    # off: the servos' D terms are actuator gains and the object's drag is tiny, both stable
    # when integrated explicitly at 2 ms (step responses of every joint within 2-8 ms of the
    # implicit ones: docs/simulator.md)
    euler_damping: bool = False
    jacobian: str = "auto"
    visual: bool = False  # keep the robot's visual-only geoms (rendering); off for speed
    # Contact friction of every colliding geom (robot, object, floor): sliding, torsional,
    # rolling. 1.0 sliding, MuJoCo's default, also the value of MuJoCo Menagerie's Allegro hand
    # (its rubber-padded phalanges and palm); the paper (PyBullet) gives none. Measured: a
    # still hand facing a thrown ball catches 0.81-0.83 of 64 throws at 1.0 against 0.53-0.55
    # at 0.5 (PyBullet's default lateral friction, used before; tools/static_catch.py,
    # docs/simulator.md). Torsional and rolling stay MuJoCo's defaults (condim 4: the object
    # also resists spinning in a grasp). Ours.
    friction: tuple = (1.0, 0.005, 0.0001)
    # Self-collision where the robot can really touch itself during a catch: the hand's geoms
    # (palm and fingers) with each other and with the forearm's (SELF_BIT): the links the spec's
    # [contacts] forearm names (None) or these; other robot pairs stay untested. Adjacent links
    # and the spec's [contacts] exclude list never collide.
    self_collision: bool = True
    forearm_links: tuple | None = None


@dataclasses.dataclass
class Scene:
    """A compiled scene and the indices the simulator and tasks need."""

    mjm: mujoco.MjModel
    xml: str
    config: SceneConfig
    objects: tuple  # ObjectSpec per variant
    object_body: int
    object_qpos: int  # qpos address of the free joint (7)
    object_dof: int  # dof address of the free joint (6)
    variant_geoms: tuple  # per variant: tuple of geom ids
    variant_inertial: np.ndarray  # (nvariant, 10): ipos(3) iquat(4) inertia(3)
    floor_geom: int
    inactive_mesh: int = -1  # mesh id of the tiny tetrahedron of inactive mesh geoms (mixed batches)
    # robot (empty when robot=False)
    arm_qpos: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    arm_dof: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    arm_joints: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    hand_joints: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    hand_qpos: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    hand_dof: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    arm_act: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    hand_act: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    arm_start: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    hand_open: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    palm_site: int = -1
    palm_body: int = -1
    kp_sites: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    kp_bodies: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    kp_side: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    palm_normal: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))  # in palm frame
    palm_major: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    robot_geoms: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    arm_vel_limit: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))  # rad/s, from the URDF
    arm_acc_limit: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))  # rad/s^2, the spec's
    arm_jerk_limit: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))  # rad/s^3, the spec's
    hand_vel_limit: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))  # rad/s, from the URDF

    @property
    def nvariant(self) -> int:
        return len(self.objects)

    def start_qpos(self) -> np.ndarray:
        """qpos with the arm at its start configuration, fingers open, object at the mean throw."""
        q = self.mjm.qpos0.copy()
        q[self.arm_qpos] = self.arm_start
        q[self.hand_qpos] = self.hand_open
        mean = C.ThrowConfig().mean()
        q[self.object_qpos : self.object_qpos + 3] = mean["pos"][0]
        q[self.object_qpos + 3 : self.object_qpos + 7] = mean["quat"][0]
        return q


@functools.lru_cache(maxsize=4)
def _robot_xml(urdf: str, spec: str) -> str:
    from warpcatch.assets.urdf import convert_urdf

    return convert_urdf(urdf, spec_path=spec, fuse_fixed=True)  # one body per rigid group: faster steps


def build_scene(
    objects: Sequence[str] = ("cylinder0",),
    robot: bool = True,
    object_contacts: bool = True,
    config: SceneConfig | None = None,
) -> Scene:
    """Build the catching scene (see the module docstring for contacts and timestep)."""
    from warpcatch.assets.objects import load_catalog, object_mjcf

    if isinstance(objects, str):
        objects = (objects,)
    cfg = config or SceneConfig()
    cfg = dataclasses.replace(cfg, objects=tuple(objects), robot=robot, object_contacts=object_contacts)
    if not cfg.objects:
        raise WarpcatchError("build_scene: at least one object is needed")
    catalog = load_catalog()
    specs = tuple(catalog[name] for name in cfg.objects)
    mixed_meshes = len(specs) > 1 and any(p.type == "mesh" for s in specs for p in s.parts)

    root = ET.Element("mujoco", model="warpcatch_scene")
    # fusestatic as the converter sets it: links welded by fixed joints are one body
    ET.SubElement(root, "compiler", angle="radian", autolimits="true", fusestatic="true")
    ET.SubElement(
        root,
        "option",
        timestep=repr(cfg.timestep),
        gravity=" ".join(repr(float(x)) for x in cfg.gravity),
        integrator=cfg.integrator,
        solver=cfg.solver,
        jacobian=cfg.jacobian,
        iterations=str(cfg.solver_iterations),
        ls_iterations=str(cfg.ls_iterations),
        cone="pyramidal",
    )
    if not cfg.euler_damping:
        ET.SubElement(root.find("option"), "flag", eulerdamp="disable")
    asset = ET.SubElement(root, "asset")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos="0 0 3", dir="0 0 -1", directional="true")
    solref = f"{2 * cfg.timestep!r} 1"
    friction = " ".join(repr(float(x)) for x in cfg.friction)
    ET.SubElement(
        world, "geom", name="floor", type="plane", size="6 6 0.1", rgba="0.8 0.8 0.8 1",
        contype=str(FLOOR_CONTYPE), conaffinity=str(FLOOR_CONAFFINITY), solref=solref, friction=friction,
    )

    if robot:
        rroot = ET.fromstring(_robot_xml(cfg.urdf, cfg.spec))
        # Keep the robot's own geoms out of robot–robot and robot–floor tests, and drop its
        # visual-only geoms (the simulator would pay for their kinematics every step; the
        # collision geoms are the primitives the visuals duplicate).
        for dflt in rroot.iter("default"):
            if dflt.get("class") == "collision":
                for g in dflt.findall("geom"):
                    g.set("contype", str(ROBOT_CONTYPE))
                    g.set("conaffinity", str(ROBOT_CONAFFINITY))
                    g.set("solref", solref)
                    g.set("friction", friction)
        if not cfg.visual:
            for body in rroot.iter("body"):
                for g in list(body.findall("geom")):
                    if g.get("class") == "visual":
                        body.remove(g)
        for tag in ("default", "custom", "contact", "actuator", "tendon", "equality", "sensor"):
            for el in rroot.findall(tag):
                root.append(el)
        for el in rroot.findall("asset"):
            asset.extend(list(el))
        for el in rroot.findall("worldbody"):
            for child in el:
                world.append(child)

    # the object: one body, all variants' geoms; inertial set per world by the simulator
    ob = ET.SubElement(world, "body", name="object", pos="2.75 -0.5 0.8")
    ET.SubElement(ob, "freejoint", name="object_free")
    ct, ca = (OBJECT_CONTYPE, OBJECT_CONAFFINITY) if object_contacts else (0, 0)
    inertial0 = None
    for v, spec in enumerate(specs):
        assets, geoms, inertial = object_mjcf(spec, prefix=f"object_v{v}")
        asset.extend(assets)
        for g in geoms:
            g.set("contype", str(ct))
            g.set("conaffinity", str(ca))
            g.set("condim", "4")
            g.set("solref", solref)
            g.set("friction", friction)
            ob.append(g)
        if inertial0 is None:
            inertial0 = inertial
    ob.insert(0, inertial0)
    if mixed_meshes:  # what an inactive mesh geom shows (see the module docstring)
        s = repr(INACTIVE_MESH_SIZE)
        ET.SubElement(asset, "mesh", name=INACTIVE_MESH, vertex=f"0 0 0 {s} 0 0 0 {s} 0 0 0 {s}")
    if len(asset) == 0:
        root.remove(asset)
    xml = ET.tostring(root, encoding="unicode")
    try:
        mjm = mujoco.MjModel.from_xml_string(xml)
    except ValueError as e:  # pragma: no cover - a broken asset
        raise WarpcatchError(f"scene does not compile: {e}") from e
    return _index_scene(mjm, xml, cfg, specs)


def _refuse_unlisted_joints(mjm, spec, listed: set) -> None:
    """A robot joint that moves on its own but is in neither ``[arm]`` nor ``[hand]`` (a gripper
    left on the arm, say) would get a servo no module drives and collide unseen: one line naming
    it. Joints that follow another (a URDF mimic: a joint equality) belong to their leader."""
    followers = {int(mjm.eq_obj1id[e]) for e in range(mjm.neq) if mjm.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT}
    for j in range(mjm.njnt):
        if mjm.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE or j in listed or j in followers:
            continue
        name = mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_JOINT, j)
        raise WarpcatchError(f"{spec}: joint '{name}' moves but is in neither [arm] nor [hand] joints: remove it "
                             "from the URDF (a gripper left on the arm?) or list it (docs/robots.md)")


def _index_scene(mjm: mujoco.MjModel, xml: str, cfg: SceneConfig, specs) -> Scene:
    name2id = lambda kind, n: mujoco.mj_name2id(mjm, kind, n)  # noqa: E731
    obody = name2id(mujoco.mjtObj.mjOBJ_BODY, "object")
    ojnt = name2id(mujoco.mjtObj.mjOBJ_JOINT, "object_free")
    variant_geoms = []
    variant_inertial = []
    for v, spec in enumerate(specs):
        ids = tuple(
            g for g in range(mjm.ngeom)
            if (mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith(f"object_v{v}_")
        )
        variant_geoms.append(ids)
        com, inertia, iquat = spec.inertial()
        variant_inertial.append(np.concatenate([com, iquat, inertia]))
    dof = int(mjm.jnt_dofadr[ojnt])
    # Stokes drag (paper III-A). MuJoCo Warp runs it exactly, per object and principal axis, in
    # the simulator's object_forces kernel (and the model's joint damping is zeroed there). The
    # MuJoCo C model, used for references and rendering, carries it as joint damping on the
    # free joint for the first variant: exact for the linear dofs (m rate), isotropic for the
    # angular ones (mean(I) rate: the dofs are in the body frame, not the principal one).
    mjm.dof_damping[dof : dof + 3] = specs[0].mass * cfg.linear_damping_rate
    mjm.dof_damping[dof + 3 : dof + 6] = float(np.mean(variant_inertial[0][7:])) * cfg.angular_damping_rate
    scene = Scene(
        mjm=mjm,
        xml=xml,
        config=cfg,
        objects=specs,
        object_body=obody,
        object_qpos=int(mjm.jnt_qposadr[ojnt]),
        object_dof=dof,
        variant_geoms=tuple(variant_geoms),
        variant_inertial=np.asarray(variant_inertial),
        floor_geom=name2id(mujoco.mjtObj.mjOBJ_GEOM, "floor"),
        inactive_mesh=name2id(mujoco.mjtObj.mjOBJ_MESH, INACTIVE_MESH),
    )
    if cfg.robot:
        from warpcatch.assets.spec import KEYPOINT_SIDES, load_spec

        rs = load_spec(cfg.spec)
        missing = [s for s, v in (("[arm]", rs.arm), ("[hand]", rs.hand), ("[palm]", rs.palm),
                                  ("[[keypoints]]", rs.keypoints)) if not v]
        if missing:
            raise WarpcatchError(f"{cfg.spec}: the catching scene needs the spec's [arm], [hand] (the fingers' "
                                 f"joints), [palm] and [[keypoints]]; it has no {', '.join(missing)} (such a robot "
                                 "converts with `warpcatch convert` but cannot catch: docs/robot-spec.md)")
        jid = lambda n: name2id(mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        aid = lambda n: name2id(mujoco.mjtObj.mjOBJ_ACTUATOR, f"act_{n}")  # noqa: E731
        arm = [jid(n) for n in rs.arm.joints]
        hand = [jid(n) for n in rs.hand.joints]
        _refuse_unlisted_joints(mjm, cfg.spec, set(arm) | set(hand))
        scene.arm_joints = np.asarray(arm)
        scene.hand_joints = np.asarray(hand)
        scene.arm_qpos = mjm.jnt_qposadr[arm].copy()
        scene.arm_dof = mjm.jnt_dofadr[arm].copy()
        scene.hand_qpos = mjm.jnt_qposadr[hand].copy()
        scene.hand_dof = mjm.jnt_dofadr[hand].copy()
        scene.arm_act = np.asarray([aid(n) for n in rs.arm.joints])
        scene.hand_act = np.asarray([aid(n) for n in rs.hand.joints])
        scene.arm_start = np.asarray(rs.arm.pose, float)
        scene.hand_open = np.asarray(rs.hand.pose, float)
        scene.palm_site = name2id(mujoco.mjtObj.mjOBJ_SITE, "palm")
        scene.palm_body = int(mjm.site_bodyid[scene.palm_site])
        k = len(rs.keypoints)
        scene.kp_sites = np.asarray([name2id(mujoco.mjtObj.mjOBJ_SITE, f"kp{i}") for i in range(k)])
        scene.kp_bodies = mjm.site_bodyid[scene.kp_sites].copy()
        # each key-point's side of the hand (index into KEYPOINT_SIDES; -1: the spec gives none)
        scene.kp_side = np.asarray([KEYPOINT_SIDES.index(kp.side) if kp.side else -1 for kp in rs.keypoints], int)
        vel = urdf_velocity_limits(cfg.urdf)
        scene.arm_vel_limit = np.asarray([vel[n] for n in rs.arm.joints], float)
        scene.hand_vel_limit = np.asarray([vel[n] for n in rs.hand.joints], float)
        # a spec without trajectory limits: unbounded acceleration and jerk
        narm = len(rs.arm.joints)
        scene.arm_acc_limit = np.asarray(rs.arm.acc_limit or [np.inf] * narm, float)
        scene.arm_jerk_limit = np.asarray(rs.arm.jerk_limit or [np.inf] * narm, float)
        scene.palm_normal = np.asarray(rs.palm.normal, float)
        scene.palm_major = np.asarray(rs.palm.major_axis, float)
        scene.robot_geoms = np.asarray(
            [g for g in range(mjm.ngeom) if mjm.geom_contype[g] == ROBOT_CONTYPE
             and mjm.geom_conaffinity[g] == ROBOT_CONAFFINITY
             and mjm.geom_bodyid[g] != obody]
        )
        if cfg.self_collision:
            _enable_self_collision(mjm, scene, cfg.forearm_links if cfg.forearm_links is not None else rs.forearm)
        for ids in (scene.arm_act, scene.hand_act, scene.kp_sites, scene.arm_joints):
            if (np.asarray(ids) < 0).any():
                raise WarpcatchError(f"{cfg.spec}: converted robot lacks a named joint, actuator or site")
    return scene


def _enable_self_collision(mjm, scene: Scene, forearm_links) -> None:
    """Hand geoms collide with each other and with the forearm's (see SceneConfig.self_collision).

    A hand geom gets SELF_BIT in contype and conaffinity, a forearm geom in conaffinity only, so
    hand-hand and hand-forearm pairs are tested and forearm-forearm ones are not; the robot's
    own bits (object contacts) are untouched. Set before the device model is made: MuJoCo Warp
    derives its candidate pairs from these bits.
    """
    parent = mjm.body_parentid
    hand = {int(scene.palm_body)}
    for b in range(mjm.nbody):  # bodies are ordered parents first
        if int(parent[b]) in hand:
            hand.add(b)
    forearm = set()
    for name in forearm_links:
        b = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, name)
        if b < 0:
            raise WarpcatchError(f"the forearm link {name!r} ([contacts] forearm) is not a body of the robot's model "
                                 "(a link fused into its parent by the converter has no body of its own)")
        forearm.add(b)
    for g in scene.robot_geoms:
        b = int(mjm.geom_bodyid[g])
        if b in hand:
            mjm.geom_contype[g] |= SELF_BIT
            mjm.geom_conaffinity[g] |= SELF_BIT
        elif b in forearm:
            mjm.geom_conaffinity[g] |= SELF_BIT
        # the broadphase filters bodies first, on the OR of their geoms' bits (set at compile)
        mjm.body_contype[b] |= mjm.geom_contype[g]
        mjm.body_conaffinity[b] |= mjm.geom_conaffinity[g]


def urdf_velocity_limits(urdf: str | Path) -> dict[str, float]:
    """Joint velocity limits from a URDF (MJCF has no field for them): {joint name: rad/s}."""
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False)
    try:
        tree = etree.parse(str(urdf), parser)
    except (OSError, etree.XMLSyntaxError) as e:
        raise WarpcatchError(f"{urdf}: cannot read URDF: {e}") from e
    out = {}
    for j in tree.getroot().iter("joint"):
        lim = j.find("limit")
        if lim is not None and lim.get("velocity") is not None:
            out[j.get("name")] = float(lim.get("velocity"))
    return out
