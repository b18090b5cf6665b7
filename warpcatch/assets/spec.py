"""The robot sidecar spec (TOML): palm frame, key-points, joint groups, gains, start pose.

The format is documented in ``docs/robot-spec.md``. :func:`load_spec` reads and validates a
spec on its own (types, lengths, unknown keys); :meth:`RobotSpec.check_against` checks the
names it uses against a URDF's links and joints. Every fault is a :class:`WarpcatchError`
naming the spec file.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from warpcatch.errors import WarpcatchError, fail
from warpcatch.io_util import read_input_bytes

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class JointGroup:
    """An ordered group of joints (``[arm]`` or ``[hand]``) and their tuning.

    ``pose`` is the arm's ``start`` or the hand's ``open``; every per-joint list is either
    ``None`` (not given) or as long as ``joints``.
    """

    joints: tuple[str, ...]
    pose: tuple[float, ...] | None = None
    kp: tuple[float, ...] | None = None
    kv: tuple[float, ...] | None = None
    armature: tuple[float, ...] | None = None
    # limits of the commanded joint trajectory beyond the URDF's velocity limit (rad/s^2, rad/s^3)
    acc_limit: tuple[float, ...] | None = None
    jerk_limit: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Palm:
    link: str
    pos: Vec3 = (0.0, 0.0, 0.0)
    quat: Quat = (1.0, 0.0, 0.0, 0.0)  # unit, [w, x, y, z]
    normal: Vec3 = (0.0, 0.0, 1.0)  # unit, palm frame
    major_axis: Vec3 = (1.0, 0.0, 0.0)  # unit, palm frame


@dataclass(frozen=True)
class Keypoint:
    link: str
    pos: Vec3
    # which side of the hand the key-point is on (KEYPOINT_SIDES); the catching task's success rule
    # counts the sides that touch the object. None: not given (such a robot converts, cannot catch)
    side: str | None = None


KEYPOINT_SIDES = ("palm", "finger", "thumb")


@dataclass(frozen=True)
class RobotSpec:
    path: Path | None = None
    name: str | None = None
    urdf: Path | None = None  # resolved against the spec's folder
    arm: JointGroup | None = None
    hand: JointGroup | None = None
    palm: Palm | None = None
    keypoints: tuple[Keypoint, ...] = ()
    exclude: tuple[tuple[str, str], ...] = ()
    forearm: tuple[str, ...] = ()  # links the hand can strike during a catch (self-collision)

    @property
    def groups(self) -> tuple[JointGroup, ...]:
        return tuple(g for g in (self.arm, self.hand) if g is not None)

    def joint_settings(self) -> dict[str, dict[str, float]]:
        """joint name -> {'kp', 'kv', 'armature', 'pose'} (only the keys the spec gives)."""
        out: dict[str, dict[str, float]] = {}
        for g in self.groups:
            for i, j in enumerate(g.joints):
                d = out.setdefault(j, {})
                for key in ("kp", "kv", "armature", "pose"):
                    vals = getattr(g, key)
                    if vals is not None:
                        d[key] = vals[i]
        return out

    def check_against(self, links, joints, movable_joints, urdf_path=None, mimics=None) -> None:
        """Fail if the spec names a link or joint the URDF lacks, a fixed joint, or a mimic joint
        (``mimics``: joint -> the joint it follows; it has no actuator, so no gains or pose)."""
        links, joints, movable = set(links), set(joints), set(movable_joints)
        mimics = dict(mimics or {})
        where = f" (URDF {urdf_path})" if urdf_path else ""
        for section, g in (("arm", self.arm), ("hand", self.hand)):
            if g is None:
                continue
            for j in g.joints:
                if j not in joints:
                    raise fail(self.path, f"[{section}] names joint '{j}', which the URDF lacks{where}")
                if j not in movable:
                    raise fail(self.path, f"[{section}] names joint '{j}', which is not a movable joint{where}")
                if j in mimics:
                    raise fail(self.path, f"[{section}] names joint '{j}', which mimics '{mimics[j]}' in the URDF"
                                          f"{where}: a mimic joint follows that joint and has no actuator (no gains, "
                                          f"no pose of its own); list '{mimics[j]}' instead")
        used = []
        if self.palm is not None:
            used.append(("[palm]", self.palm.link))
        used += [(f"[[keypoints]] #{i}", k.link) for i, k in enumerate(self.keypoints)]
        used += [("[contacts] exclude", n) for pair in self.exclude for n in pair]
        used += [("[contacts] forearm", n) for n in self.forearm]
        for section, name in used:
            if name not in links:
                raise fail(self.path, f"{section} names link '{name}', which the URDF lacks{where}")


# ---------------------------------------------------------------------------------------------
# parsing helpers

_SECTIONS = {"robot", "arm", "hand", "palm", "keypoints", "contacts"}


class _Ctx:
    def __init__(self, path):
        self.path = path

    def err(self, msg) -> WarpcatchError:
        return fail(self.path, msg)

    def table(self, data, key, required=False):
        v = data.get(key)
        if v is None:
            if required:
                raise self.err(f"missing [{key}] section")
            return None
        if not isinstance(v, dict):
            raise self.err(f"[{key}] must be a table")
        return v

    def unknown(self, table, allowed, where):
        extra = sorted(set(table) - set(allowed))
        if extra:
            raise self.err(f"unknown key '{extra[0]}' in {where} (allowed: {', '.join(sorted(allowed))})")

    def number(self, v, where) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.err(f"{where} must be a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise self.err(f"{where} must be finite, got {v!r}")
        return v

    def numbers(self, v, where, n=None) -> tuple[float, ...]:
        if not isinstance(v, list):
            raise self.err(f"{where} must be a list of numbers, got {v!r}")
        if n is not None and len(v) != n:
            raise self.err(f"{where} must have {n} numbers, got {len(v)}")
        return tuple(self.number(x, f"{where}[{i}]") for i, x in enumerate(v))

    def string(self, v, where) -> str:
        if not isinstance(v, str) or not v:
            raise self.err(f"{where} must be a non-empty string, got {v!r}")
        return v

    def strings(self, v, where) -> tuple[str, ...]:
        if not isinstance(v, list):
            raise self.err(f"{where} must be a list of strings, got {v!r}")
        out = tuple(self.string(x, f"{where}[{i}]") for i, x in enumerate(v))
        dup = {x for x in out if out.count(x) > 1}
        if dup:
            raise self.err(f"{where} lists '{sorted(dup)[0]}' more than once")
        return out

    def unit(self, v, where, n) -> tuple[float, ...]:
        vals = self.numbers(v, where, n)
        norm = math.sqrt(sum(x * x for x in vals))
        if norm < 1e-9:
            raise self.err(f"{where} must not be zero")
        return tuple(x / norm for x in vals)


def _group(ctx: _Ctx, data, section, pose_key) -> JointGroup | None:
    t = ctx.table(data, section)
    if t is None:
        return None
    ctx.unknown(t, {"joints", pose_key, "kp", "kv", "armature", "acc_limit", "jerk_limit"}, f"[{section}]")
    if "joints" not in t:
        raise ctx.err(f"[{section}] needs 'joints'")
    joints = ctx.strings(t["joints"], f"[{section}] joints")
    if not joints:
        raise ctx.err(f"[{section}] joints must not be empty")
    n = len(joints)

    def opt(key, nonneg):
        if key not in t:
            return None
        vals = ctx.numbers(t[key], f"[{section}] {key}", n)
        if nonneg and any(x < 0 for x in vals):
            raise ctx.err(f"[{section}] {key} must not be negative")
        return vals

    return JointGroup(
        joints=joints,
        pose=opt(pose_key, False),
        kp=opt("kp", True),
        kv=opt("kv", True),
        armature=opt("armature", True),
        acc_limit=_positive(ctx, opt("acc_limit", True), f"[{section}] acc_limit"),
        jerk_limit=_positive(ctx, opt("jerk_limit", True), f"[{section}] jerk_limit"),
    )


def _positive(ctx: _Ctx, vals, where: str):
    if vals is not None and not all(x > 0 for x in vals):
        raise ctx.err(f"{where} must be positive")
    return vals


def parse_spec(data: dict, path=None) -> RobotSpec:
    """Validate an already-parsed TOML document (``path`` is used in messages only)."""
    ctx = _Ctx(path)
    ctx.unknown(data, _SECTIONS, "the spec")

    name = urdf = None
    robot = ctx.table(data, "robot")
    if robot is not None:
        ctx.unknown(robot, {"name", "urdf"}, "[robot]")
        if "name" in robot:
            name = ctx.string(robot["name"], "[robot] name")
        if "urdf" in robot:
            u = Path(ctx.string(robot["urdf"], "[robot] urdf"))
            base = Path(path).parent if path is not None else Path.cwd()
            urdf = u if u.is_absolute() else base / u

    arm = _group(ctx, data, "arm", "start")
    hand = _group(ctx, data, "hand", "open")
    if arm is not None and hand is not None:
        both = set(arm.joints) & set(hand.joints)
        if both:
            raise ctx.err(f"joint '{sorted(both)[0]}' is listed in both [arm] and [hand]")

    palm = None
    p = ctx.table(data, "palm")
    if p is not None:
        ctx.unknown(p, {"link", "pos", "quat", "normal", "major_axis"}, "[palm]")
        if "link" not in p:
            raise ctx.err("[palm] needs 'link'")
        normal = ctx.unit(p.get("normal", [0, 0, 1]), "[palm] normal", 3)
        major = ctx.unit(p.get("major_axis", [1, 0, 0]), "[palm] major_axis", 3)
        if abs(sum(a * b for a, b in zip(normal, major))) > 1e-3:
            raise ctx.err("[palm] normal and major_axis must be perpendicular")
        palm = Palm(
            link=ctx.string(p["link"], "[palm] link"),
            pos=ctx.numbers(p.get("pos", [0, 0, 0]), "[palm] pos", 3),
            quat=ctx.unit(p.get("quat", [1, 0, 0, 0]), "[palm] quat", 4),
            normal=normal,
            major_axis=major,
        )

    keypoints = []
    kps = data.get("keypoints", [])
    if not isinstance(kps, list):
        raise ctx.err("keypoints must be an array of tables ([[keypoints]])")
    for i, k in enumerate(kps):
        where = f"[[keypoints]] #{i}"
        if not isinstance(k, dict):
            raise ctx.err(f"{where} must be a table")
        ctx.unknown(k, {"link", "pos", "side"}, where)
        if "link" not in k or "pos" not in k:
            raise ctx.err(f"{where} needs 'link' and 'pos'")
        side = None
        if "side" in k:
            side = ctx.string(k["side"], f"{where} side")
            if side not in KEYPOINT_SIDES:
                raise ctx.err(f"{where} side must be one of {', '.join(KEYPOINT_SIDES)}, not {side!r}")
        keypoints.append(Keypoint(ctx.string(k["link"], f"{where} link"), ctx.numbers(k["pos"], f"{where} pos", 3),
                                  side))

    exclude = []
    forearm: tuple[str, ...] = ()
    c = ctx.table(data, "contacts")
    if c is not None:
        ctx.unknown(c, {"exclude", "forearm"}, "[contacts]")
        if "forearm" in c:
            forearm = ctx.strings(c["forearm"], "[contacts] forearm")
        ex = c.get("exclude", [])
        if not isinstance(ex, list):
            raise ctx.err("[contacts] exclude must be a list of [link_a, link_b] pairs")
        for i, pair in enumerate(ex):
            where = f"[contacts] exclude[{i}]"
            if not isinstance(pair, list) or len(pair) != 2:
                raise ctx.err(f"{where} must be a pair [link_a, link_b], got {pair!r}")
            a, b = (ctx.string(x, where) for x in pair)
            if a == b:
                raise ctx.err(f"{where} pairs link '{a}' with itself")
            exclude.append((a, b))

    return RobotSpec(
        path=Path(path) if path is not None else None,
        name=name,
        urdf=urdf,
        arm=arm,
        hand=hand,
        palm=palm,
        keypoints=tuple(keypoints),
        exclude=tuple(exclude),
        forearm=tuple(forearm),
    )


def load_spec(path) -> RobotSpec:
    """Read and validate a sidecar spec TOML file."""
    path = Path(path)
    raw = read_input_bytes(path, "spec")
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise fail(path, "spec is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise fail(path, f"malformed TOML: {e}") from None
    return parse_spec(data, path)
