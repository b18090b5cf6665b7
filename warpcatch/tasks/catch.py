"""The catching episode (paper III-D) and the grasping task on it, batched over worlds.

Task: an object is thrown from the paper's ranges (``ThrowConfig``; the training objects by
default) at the arm in its start configuration, object-robot contact on. Every control step
(50 Hz) the frozen modules run for every world still in its reaching phase
(:class:`warpcatch.system.targets.TargetSelector`): the object state predictor (the shipped
stream LSTM, ``targets.SYSTEM_PREDICTOR``, or the ``predictor_checkpoint`` given: a stream-mode
model carries its LSTM state and reads each new sample once) predicts the trajectory from the
last 100 Hz pose samples, the quality network scores its poses for the current hand pose and
picks the target, and the shipped reaching policy moves the open hand towards the pre-catch
pose for it (with ``reach_servo_gain`` set, the grasp centre's translation is a servo towards the
target and the policy turns the hand: docs/catch.md, recipe step 11). When the object is
predicted to reach the target within the preparation time T (per episode, uniform in
``switch_time``: paper III-D, [0.05, 0.25] s), control switches for the rest of the episode
(the paper's hard switch) to:

* ``after_switch = "agent"``: the caller's action (the grasping policy being trained or run);
* ``"scripted"``: the reaching policy keeps moving the hand and the fingers close towards
  ``scripted_close`` (a share of each joint's range) at their speed limit: a scripted grasp;
* ``"none"``: the reaching policy with the hand kept open: no grasp at all.

Predictions and scores are computed once per control step, for the pose samples the 50 Hz
policies then act on (the system issue runs them at 100 Hz; in this batched task the sample in
between would be superseded before anything used it).

Observation S_g (paper III-D; all in the palm frame): object position relative to the palm (3),
its orientation relative to the palm as quaternion (4, w >= 0) and rotation matrix (9, ours:
the reaching task's finding), object linear velocity (3), hand linear velocity (3), the 16
finger joint positions scaled to [-1, 1] over their ranges, and a phase flag (1 after the
switch, ours: the policy's actions only matter then): 39 floats. The object's pose and velocity
are exact by default; with ``obs_noise`` (the paper's noise scenarios) every module sees them
noisy and filtered (:class:`warpcatch.system.observer.NoisyObserver`), the predictor included,
and then (``obs_fit``, ``obs_break``, ``obs_hold``, ours) through the system's estimator: a
ballistic fit in flight, the object moving with the hand once the flight has ended; the
observer is handed the grasp centre at each sample's time for that.
Action A_g (22 floats in [-1, 1]): hand linear velocity (x 1.7 m/s) and angular velocity
(x 2.5 rad/s) in the palm frame, as the reaching policy's, then the 16 finger joint targets
(-1 .. 1 over each joint's range).

Reward: eq. 3 with r_p of eq. 4 (``tasks.common.grasp_reward_batch``, the Warp kernel) against
the live object, each term times ``reward_weights``, after the switch; 0 before it (the agent
does not act then). Options (ours, off by default, on in the grasp recipe with the reasons
measured): ``soft_catch = "unit"`` (r_p's free-flight branch on unit velocities) and
``hold_reward`` per step on which the hand holds the object; ``action_rate_penalty`` times
the change of the executed arm action (its 6 twist components, the prior's included) from the
step before, after the switch (not at the switch itself).

Episodes run to their time limit ``episode_time`` (1.0 s: the throws reach the robot after
about 0.65 s, leaving the hold time and more); only a simulator fault ends one early. Ending an
episode when the object hits the floor would pay a policy whose step rewards are negative (the
distance term) for dropping it.

Success (ours: the paper gives no rule), at the end of the episode, all of: the object has never
touched the floor; it
touches key-points of at least two of the hand's three sides (palm, thumb, the other fingers:
any contact on a link that carries a key-point, ``kp_link_contact`` of the simulator); its centre
(``hold_reference = "axis"``, the default: for an object with a major axis, the nearest point of
that axis between the ends of its geometry) is within ``grasp_radius`` of the grasp centre (the
open hand's key-point median); it moves with the hand
(speed relative to the palm below ``hold_speed``); and all this has held for the last
``hold_time`` without a break. Failure reasons (``info["failure"]`` at episode end, :data:`FAILURES`): ``floor`` (hit
the floor), ``collision`` (touched the robot before the switch: a collision before the grasp),
``slip`` (was in the hand, on two sides, and lost it), ``imbalance`` (touched the hand after the
switch but never on two sides), ``never_reached`` (the hand never touched it), ``timeout``
(held, but not yet for the hold time when the episode ended).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from warpcatch import config as C
from warpcatch.assets.robots import DEFAULT_ROBOT, robot_scene_config
from warpcatch.assets.spec import KEYPOINT_SIDES
from warpcatch.configs import Config, spec
from warpcatch.errors import WarpcatchError
from warpcatch.geometry import quat_to_mat, relative_quat
from warpcatch.sim.simulator import PerturbConfig, SimConfig, Simulator
from warpcatch.tasks.base import BatchedTask, Transition
from warpcatch.tasks.common import RewardBuffers, grasp_reward_batch
from warpcatch.tasks.reach import (
    FRANKA_MAX_ANGULAR_SPEED,
    FRANKA_MAX_LINEAR_SPEED,
    TRAINING_OBJECTS,
    action_to_twist,
    geometric_median,
    reach_observation,
    servo_reach_action,
)

FAILURES = ("none", "floor", "collision", "slip", "imbalance", "never_reached", "timeout")
# the hand's sides the success rule counts (Scene.kp_side indexes them): the spec's key-point sides
SIDES = KEYPOINT_SIDES


# the approach vectors the reaching policy can be given (CatchConfig.approach, reach_approach_vector)
APPROACHES = ("paper", "velocity")


MAX_ACTION_LATENCY = 10  # control ticks (200 ms)


@dataclasses.dataclass(frozen=True)
class CatchConfig(Config):
    """The catching episode; ranges from the paper where it gives them, the rest ours."""

    # the arm and hand (warpcatch.assets.robots); the frozen modules' defaults ("" below) are this
    # robot's shipped checkpoints (warpcatch.paths.shipped_checkpoint)
    robot: str = spec(DEFAULT_ROBOT, help="robot: name, folder or spec .toml (docs/robots.md)")
    objects: tuple = spec(TRAINING_OBJECTS, help="catalog objects, mixed over the worlds")
    throw: C.ThrowConfig = C.ThrowConfig()
    episode_time: float = spec(1.0, lo=0.1, hi=10.0, help="s after the release")
    switch_time: tuple = spec((0.05, 0.25), lo=0.0, hi=2.0, length=2, help="s, T uniform (paper III-D)")
    after_switch: str = spec("agent", choices=("agent", "scripted", "none"))
    scripted_close: float = spec(0.7, lo=0.0, hi=1.0, help="share of each finger joint's range closed")
    max_linear_speed: float = spec(FRANKA_MAX_LINEAR_SPEED, lo=0.0, lo_open=True, hi=10.0)
    max_angular_speed: float = spec(FRANKA_MAX_ANGULAR_SPEED, lo=0.0, lo_open=True, hi=20.0)
    reward_weights: tuple = spec((1.0, 1.0, 1.0), lo=0.0, hi=1e6, length=3,
                                 help="eq. 3: distance, contact and r_p terms")
    # eq. 4's free-flight term exp(-|p_h - p_o|) v_h . v_o with the velocities as given ("paper"),
    # or as unit vectors ("unit", ours: the cosine, in [-1, 1] like eq. 3's other terms; the grasp
    # recipe says why)
    soft_catch: str = spec("paper", choices=("paper", "unit"))
    # a reward for every step after the switch on which the hand holds the object (the success
    # rule's instant part, hold_condition); 0: eq. 3 alone (the paper). The grasp recipe says why
    hold_reward: float = spec(0.0, lo=0.0, hi=1e3, help="per held step after the switch (ours)")
    # minus this times |a_t - a_(t-1)| of the executed arm action after the switch (ours; 0: off):
    # holds were lost while the palm accelerated at 6-11 m/s^2, caught throws at 1-2 (docs/catch.md)
    action_rate_penalty: float = spec(0.0, lo=0.0, hi=100.0, help="per unit change of the arm action (ours)")
    # the agent's action after the switch is added to a scripted soft-catch prior ("soft_catch",
    # ours: :func:`soft_catch_prior`, from S_g's own quantities) or used alone ("none": the paper)
    grasp_prior: str = spec("none", choices=("none", "soft_catch"))
    prior_close_distance: float = spec(0.12, lo=0.0, hi=1.0, help="m: the prior closes the fingers nearer")
    # ours, as the whole prior: the grasp recipe closes fully (1.0), measured in docs/catch.md
    prior_close: float = spec(0.7, lo=0.0, hi=1.0, help="share of each finger joint's range the prior closes to")
    prior_gain: float = spec(2.0, lo=0.0, hi=100.0, help="1/s: the prior's hand speed per metre to the object")
    prior_follow: float = spec(0.35, lo=0.0, hi=1.0, help="share of the object's velocity the prior's hand follows")
    # the frozen modules ("" = the shipped checkpoints)
    reach_checkpoint: str = ""
    quality_checkpoint: str = ""
    predictor_checkpoint: str = ""
    quality_dtype: str = spec("float32", choices=("float32", "bfloat16"))
    horizon: int = spec(60, lo=1, hi=1000, help="predicted 100 Hz states (0.6 s)")
    candidate_stride: int = spec(1, lo=1, hi=100, help="every n-th predicted pose is a candidate")
    predict_every: int = spec(1, lo=1, hi=1000, help="control steps between predictions of a world")
    repredict_distance: float = spec(0.02, lo=0.0, hi=10.0, help="m off the prediction: predict again now")
    stop_x: float = spec(-0.3, lo=-5.0, hi=5.0, help="m: the object has passed the robot")
    # the catch region: only predicted poses where the reaching policy was trained to reach (its
    # task config's target_x, target_min_z and reach_radius from the shoulder) are candidates;
    # measured: with every pose a candidate the quality network picked poses at x < 0.25 m, which
    # the policy never learned to reach, and the hand stayed ~0.2 m off them (docs/catch.md)
    catch_region: str = spec("reach", choices=("reach", "all"), help="reach: the reaching policy's target region")
    # ... with its x range replaced (ours; m; None: the reaching policy's own target_x). The grasp recipe
    # widens it to where the shipped reaching policy was measured to reach (docs/catch.md)
    catch_x: tuple | None = spec(None, lo=-5.0, hi=5.0, length=2, help="m; None: the reaching policy's target_x")
    # ... and its radius from the shoulder (ours; m; None: the reaching policy's reach_radius, 0.85).
    # The grasp and gate recipes widen it to 0.95 m: with 0.85, 15 % of Table I's throws never had
    # a candidate pose (so never switched); at 0.95 5 %, and beyond it no more catches (docs/catch.md)
    catch_radius: float | None = spec(None, lo=0.0, lo_open=True, hi=5.0,
                                      help="m; None: the reaching policy's reach_radius")
    # the approach vector v_a the reaching policy is given (its observation S_r): the paper's
    # (III-C: orthogonal to a major axis, in the plane of gravity and velocity), or the unit
    # velocity for every object ("velocity", ours: tools/static_catch.py catches a cylinder
    # 0.27-0.34 with the palm facing the arrival velocity, 0.00-0.06 in the task with the paper's)
    approach: str = spec("paper", choices=APPROACHES, help="v_a given to the reaching policy")
    # the hand's translation while the reaching policy acts: its own linear velocity (0: the
    # paper's), or a proportional servo moving the grasp centre to the target at this gain (1/s,
    # ours; the policy keeps the hand's rotation: :func:`~warpcatch.tasks.reach.servo_reach_action`).
    # Measured with the grasping policy of recipe step 10 unchanged, the hard switch at 0.15 s: the
    # policy leaves the grasp centre a median 10-13 cm from the target at the switch in the throws
    # that fall, 5 cm in those caught; gain 8 catches 0.66 of the ball, cylinder0 and mug against
    # 0.52 (docs/catch.md, recipe step 11)
    reach_servo_gain: float = spec(0.0, lo=0.0, hi=100.0, help="1/s; 0: the reaching policy's own translation")
    # success (ours)
    grasp_radius: float = spec(0.10, lo=0.0, lo_open=True, hi=1.0,
                               help="m, object centre (or axis: hold_reference) to grasp centre")
    hold_speed: float = spec(0.3, lo=0.0, lo_open=True, hi=10.0, help="m/s, object relative to the palm")
    hold_time: float = spec(0.2, lo=0.0, hi=5.0, help="s the grasp must hold")
    # what must lie within grasp_radius of the grasp centre: the object's centre ("centre", the
    # rule before), or the nearest point of its major axis between the ends of its geometry
    # ("axis", ours; the same as "centre" for an object without a major axis). Measured with the
    # recipe-step-11 modules: of the 26 cylinder0 and 36 white-bottle throws (of 128) that ended
    # as "slip" under "centre", 23 and 32 were on two or three sides of the hand at the end, none
    # on the floor, moving with it (0.07 m/s median), and 26 and 35 had their centres beyond
    # 0.10 m (median 13 cm): a 200-250 mm object held off its middle (docs/catch.md, step 12)
    hold_reference: str = spec("axis", choices=("centre", "axis"), help="within grasp_radius: centre or axis")
    perturb: bool = False  # the paper's velocity perturbation (IV-B)
    # observation noise (paper IV-B): sigma of the noise on the object's position (m) and Euler
    # angles (deg), then the 20 Hz Butterworth, before every module; (0, 0): exact observations
    obs_noise: tuple = spec((0.0, 0.0), lo=0.0, hi=1000.0, length=2, help="sigma: m, deg")
    # ... and then (ours; 0: the filtered poses go to the modules, as the paper's) the positions of
    # a ballistic fit (gravity known) over the last obs_fit filtered samples with the filter's lag
    # removed (system.observer.NoisyObserver); the noise scenarios of Table I use 30 (docs/catch.md)
    # (at most 100 samples: 1 s, longer than any throw's flight to the robot)
    obs_fit: int = spec(0, lo=0, hi=100, help="samples of the ballistic fit after the filter (0: none)")
    # ... and once the newest samples leave that fit (the object met the hand), a constant-velocity
    # fit over the last obs_break samples instead (ours; 0: the ballistic fit throughout;
    # NoisyObserver's break_window; docs/catch.md, the noise rows)
    obs_break: int = spec(0, lo=0, hi=100, help="samples of the fit after the flight ends (0: none)")
    # ... or, once the flight has ended, the object moving with the hand: the grasp centre (the
    # robot knows it) plus the mean offset of the last obs_hold filtered samples from it (ours;
    # 0: the constant-velocity fit; NoisyObserver's hold_window; docs/catch.md, the noise rows)
    obs_hold: int = spec(0, lo=0, hi=100, help="samples of the hand model after the flight ends (0: none)")
    # ... and with it the flight also ends once the fit puts the object within obs_near of the
    # grasp centre (ours; 0: only when the samples leave the fit)
    obs_near: float = spec(0.0, lo=0.0, hi=1.0, help="m: the flight ends this near the grasp centre (0: off)")
    # for training (ours): each episode's noise is obs_noise times one of these levels, drawn per
    # world at its reset (level 0: the exact observations); () : obs_noise in every episode
    obs_noise_levels: tuple[float, ...] = spec((), lo=0.0, hi=1.0, help="noise levels drawn per episode (x obs_noise)")
    # Robustness training (ours; issue 29, Catch It!'s one-step delay): each episode's commands
    # (the arm twist and the finger targets) reach the robot this many control ticks late, drawn
    # per world at its reset uniformly from the integers in [low, high]; until the first command
    # arrives the robot holds still with the hand open. (0, 0): no latency
    action_latency: tuple[int, int] = spec((0, 0), lo=0, hi=MAX_ACTION_LATENCY,
                                           help="control ticks (low, high): the commands' delay per episode")
    # ... and each episode's arm servo gains (kp and kv) are the spec's times a factor drawn
    # uniformly from [low, high] while the feed-forward assumes the spec's (SimConfig.arm_gain_scale)
    arm_gain_scale: tuple[float, float] = spec((1.0, 1.0), lo=0.1, hi=10.0,
                                               help="(low, high): each episode's arm servo gain factor")
    # What the grasping policy senses (ours; issue 30's first lever, off by default): S_g also holds
    # which of the hand's three sides (palm, fingers, thumb: the spec's key-point sides) touch the
    # object, 3 floats of 0/1 after the phase flag (the simulator's kp_link_contact; on a robot,
    # fingertip or joint-torque sensing: CatchingSystem.act's ``touch``)
    observe_touch: bool = spec(False, help="S_g also gets the 3 sides of the hand touching the object (ours)")
    nconmax: int = spec(48, lo=1, hi=10_000)
    njmax: int = spec(160, lo=1, hi=100_000)
    graph: bool = True

    def check(self):
        if self.switch_time[0] > self.switch_time[1]:
            return "switch_time", "expected (low, high)"
        if self.action_latency[0] > self.action_latency[1]:
            return "action_latency", "expected (low, high)"
        if self.arm_gain_scale[0] > self.arm_gain_scale[1]:
            return "arm_gain_scale", "expected (low, high)"
        if not self.objects:
            return "objects", "at least one object"
        if self.catch_x is not None and self.catch_x[0] > self.catch_x[1]:
            return "catch_x", "expected (low, high)"
        if 0 < self.obs_fit < 3:
            return "obs_fit", "0 (no fit) or at least the 3 samples a fit needs"
        if self.obs_break and not self.obs_fit:
            return "obs_break", "needs obs_fit (it replaces that fit once the flight ends)"
        if self.obs_break == 1:
            return "obs_break", "0 (none) or at least the 2 samples a constant-velocity fit needs"
        if self.obs_hold and not self.obs_break:
            return "obs_hold", "needs obs_break (it replaces that fit once the flight ends)"
        if self.obs_near and not self.obs_hold:
            return "obs_near", "needs obs_hold (the flight then ends near the hand)"
        if self.obs_noise_levels and not any(self.obs_noise):
            return "obs_noise_levels", "needs obs_noise (the levels scale it)"
        return None


def hand_velocity_at(point, palm_pos, palm_vel, palm_angvel=None) -> np.ndarray:
    """(n, 3) velocity of the palm frame's material point at ``point`` (rigid motion: the palm's
    linear velocity plus its angular velocity crossed with the offset; no rotation if
    ``palm_angvel`` is None)."""
    v = np.asarray(palm_vel, np.float64)
    if palm_angvel is None:
        return v
    return v + np.cross(np.asarray(palm_angvel, np.float64), np.asarray(point, np.float64) - palm_pos)


def hold_condition(kp_contact, obj_pos, grasp_centre, obj_vel, palm_vel, floor, grasp_radius: float,
                   hold_speed: float, palm_pos=None, palm_angvel=None, obj_axis=None, axis_span=None, *, kp_side):
    """Per world, whether the hand holds the object now (the success rule's instant part: two
    of the hand's three sides touch it, the object within ``grasp_radius`` of the grasp centre,
    moving with the hand: its speed relative to the hand's material point where it is
    (:func:`hand_velocity_at`) below ``hold_speed``, never on the floor), and the number of
    sides touching.

    ``kp_contact`` (n, k): per key-point, whether its link touches the object (the task passes
    the simulator's ``kp_link_contact``: anywhere on the link, not only near the key-point);
    ``kp_side`` (k,): each key-point's side, an index into :data:`SIDES` (the robot spec's
    ``side``, ``Scene.kp_side``).
    ``palm_pos``/``palm_angvel`` (n, 3): without them the palm's linear velocity alone is the
    reference, and an object held still in a turning hand would count as moving.
    "Within ``grasp_radius``": of the object's centre; or, given ``obj_axis`` (n, 3, world unit
    vectors; zero rows for objects without a major axis) and ``axis_span`` (n, 2: where the
    object's geometry begins and ends along that axis from its centre, m), of the nearest
    point of that segment (:func:`distance_to_axis_segment`; ``CatchConfig.hold_reference``)."""
    sides = touch_sides(kp_contact, kp_side).sum(axis=1).astype(int)
    if obj_axis is None:
        dist = np.linalg.norm(np.asarray(obj_pos) - grasp_centre, axis=1)
    else:
        dist = distance_to_axis_segment(grasp_centre, obj_pos, obj_axis, axis_span)
    near = dist < grasp_radius
    ref = hand_velocity_at(obj_pos, palm_pos, palm_vel, palm_angvel if palm_pos is not None else None)
    slow = np.linalg.norm(np.asarray(obj_vel) - ref, axis=1) < hold_speed
    return (sides >= 2) & near & slow & ~np.asarray(floor, bool), sides


def catch_obs_dim(nhand: int, touch: bool = False) -> int:
    """S_g's width for a hand of ``nhand`` finger joints: 23 + nhand (39 for the Allegro's 16),
    and 3 more with the touch sides (``CatchConfig.observe_touch``)."""
    return 23 + int(nhand) + 3 * bool(touch)


def touch_sides(kp_contact, kp_side) -> np.ndarray:
    """(n, 3) float 0/1: whether any key-point (link) of each of the hand's sides (:data:`SIDES`)
    touches the object; ``kp_contact`` (n, k), ``kp_side`` (k,) as :func:`hold_condition`'s."""
    kc = np.asarray(kp_contact) != 0
    side = np.asarray(kp_side)
    return np.stack([kc[:, side == i].any(1) for i in range(len(SIDES))], axis=1).astype(np.float64)


def hand_joint_count(robot) -> int:
    """The number of finger joints of ``robot`` (its spec's ``[hand]``; a ``--robot`` value)."""
    from warpcatch.assets.robots import resolve_robot
    from warpcatch.assets.spec import load_spec

    r = resolve_robot(robot)
    rs = load_spec(r.spec)
    if rs.hand is None:
        raise WarpcatchError(f"{r.spec}: the catching task needs the spec's [hand] (the fingers' joints)")
    return len(rs.hand.joints)


def keypoint_sides(scene) -> np.ndarray:
    """The scene's key-point sides (index into :data:`SIDES`), refusing (one line) a robot whose
    spec does not give every key-point a side: the success rule counts the sides that touch."""
    side = np.asarray(scene.kp_side)
    if len(side) == 0 or (side < 0).any():
        raise WarpcatchError(f"{scene.config.spec}: the catching task needs side = "
                             f"{' | '.join(repr(x) for x in SIDES)} on every [[keypoints]] (docs/robot-spec.md)")
    return side


def distance_to_axis_segment(point, centre, axis, span) -> np.ndarray:
    """(n,) distance from ``point`` (n, 3) to the segment ``centre + s axis``, s in ``span``
    (n, 2) (``axis`` (n, 3) unit; a zero axis or span gives the distance to ``centre``)."""
    d = np.asarray(point, np.float64) - np.asarray(centre, np.float64)
    u = np.asarray(axis, np.float64)
    span = np.asarray(span, np.float64)
    t = np.clip((d * u).sum(1), span[:, 0], span[:, 1])
    return np.linalg.norm(d - t[:, None] * u, axis=1)


def soft_catch_prior(p_rel, v_obj, close_distance: float, gain: float, follow: float, max_linear_speed: float,
                     open_action, closed_action) -> np.ndarray:
    """A scripted soft catch in the grasping policy's action space (n, 6 + fingers), from S_g's quantities:
    ``p_rel`` the object relative to the grasp centre and ``v_obj`` its velocity, both in the palm
    frame. The hand moves towards the object (``gain`` per metre) and along with it (``follow``
    of its velocity), no rotation; the fingers close (``closed_action``) while the object is
    within ``close_distance`` of the grasp centre, else stay open. Measured with the exact object
    state on 64 throws of the training objects: 11 % caught (docs/catch.md)."""
    p_rel = np.asarray(p_rel, np.float64)
    lin = gain * p_rel + follow * np.asarray(v_obj, np.float64)
    a = np.zeros((len(p_rel), 6 + np.shape(open_action)[-1]))
    a[:, :3] = lin / max_linear_speed
    near = np.linalg.norm(p_rel, axis=1) < close_distance
    a[:, 6:] = np.where(near[:, None], closed_action, open_action)
    return np.clip(a, -1.0, 1.0)


PRIOR_KEYS = ("grasp_prior", "prior_close_distance", "prior_gain", "prior_follow", "prior_close")


def reach_approach_vector(target_vel, axis, has_axis, approach: str) -> np.ndarray:
    """The approach vector v_a (n, 3) the reaching policy is given for targets moving at
    ``target_vel`` (n, 3) whose objects have major axis ``axis`` (n, 3) where ``has_axis`` (n,):
    the paper's (:func:`warpcatch.equations.approach_vector`) with ``approach == "paper"``, the
    unit velocity for every object with ``"velocity"`` (``CatchConfig.approach``, ours)."""
    from warpcatch.equations import approach_vector

    has = np.asarray(has_axis, bool) & (approach == "paper")
    return approach_vector(target_vel, axis, has.astype(np.int32), gravity=C.GRAVITY)


def prior_settings(task_config: dict) -> dict:
    """The soft-catch prior's settings a grasping policy was trained with, from its checkpoint's
    task config (only the keys it has); checkpoints from before ``prior_close`` existed closed
    the prior's fingers to ``scripted_close``."""
    out = {k: task_config[k] for k in PRIOR_KEYS if k in task_config}
    if "prior_close" not in task_config and "scripted_close" in task_config:
        out["prior_close"] = task_config["scripted_close"]
    return out


def failure_reason(success, floor, touched_before, held_at_end, two_sided, touched_after) -> np.ndarray:
    """Index into :data:`FAILURES` per world, first match wins: none (success), floor,
    collision (touched before the switch), timeout (held at the end, not long enough), slip
    (was held on two sides, lost it), imbalance (touched, never on two sides), never_reached."""
    return np.select([success, floor, touched_before, held_at_end, two_sided, touched_after],
                     [0, 1, 2, 6, 3, 4], default=5)


class CatchTask(BatchedTask):
    """Batched catching episodes with a hard switch from reaching to grasping (module docstring)."""

    name = "catch"
    obs_dim = 39
    act_dim = 22
    reward_term_names = ("distance", "contact", "soft_catch", "hold", "action_rate")
    # each episode's noise level is drawn at its reset (_reset_worlds)
    curriculum_keys = ("obs_noise_levels",)

    def set_curriculum(self, changes: dict) -> None:
        changes = dict(changes)
        if self.observer is not None and tuple(changes.get("obs_noise_levels", (None,))) == ():
            # no levels is every episode at obs_noise itself: drawn so, since a reset draws only given levels
            changes["obs_noise_levels"] = (1.0,)
        super().set_curriculum(changes)

    def _dims(self, nhand: int) -> tuple[int, int]:
        """(obs_dim, act_dim) for a hand of ``nhand`` finger joints: S_g and A_g."""
        return catch_obs_dim(nhand, self.cfg.observe_touch), 6 + nhand

    def __init__(self, num_envs: int = 64, device: str = "cpu", seed: int = 0, config: CatchConfig = CatchConfig()):
        from warpcatch.assets.objects import load_catalog
        from warpcatch.system.targets import TargetSelector, catch_region, load_modules

        self.cfg = cfg = config
        # S_g and A_g: 23 + one per finger joint, 6 + one per finger joint (39 and 22 for the Allegro)
        self.nhand = nhand = hand_joint_count(cfg.robot)
        self.obs_dim, self.act_dim = self._dims(nhand)
        super().__init__(num_envs, seed)
        n = self.num_envs
        self.reach, self.scorer, self.predictor = load_modules(cfg.reach_checkpoint or None,
                                                               cfg.quality_checkpoint or None,
                                                               cfg.predictor_checkpoint or None, cfg.quality_dtype,
                                                               robot=cfg.robot)
        rcfg = dict(self.reach.extra.get("task_config") or {})
        self.reach_frame = rcfg.get("action_frame", "palm")
        self.reach_rotmat = bool(rcfg.get("observe_rotation_matrix", True))
        self.reach_speeds = (float(rcfg.get("max_linear_speed", FRANKA_MAX_LINEAR_SPEED)),
                             float(rcfg.get("max_angular_speed", FRANKA_MAX_ANGULAR_SPEED)))
        self.sim = sim = Simulator(SimConfig(
            nworld=n, device=device, objects=tuple(cfg.objects), object_contacts=True, seed=seed, graph=cfg.graph,
            throw=cfg.throw, nconmax=cfg.nconmax, njmax=cfg.njmax, on_overflow="reset",
            ik_nullspace_gain=float(rcfg.get("ik_nullspace_gain", 0.0)), arm_gain_scale=tuple(cfg.arm_gain_scale),
            perturb=PerturbConfig() if cfg.perturb else None, scene=robot_scene_config(cfg.robot)))
        self.device = sim.device
        self.kp_side = keypoint_sides(sim.scene)
        self.dt = sim.control_dt
        self.max_episode_steps = max(1, int(round(cfg.episode_time / self.dt)))
        self.hold_steps = max(1, int(round(cfg.hold_time / self.dt)))
        mjm, mjd = sim.to_mujoco(0)
        self.shoulder = np.array(mjd.xanchor[sim.scene.arm_joints[1]], np.float64)
        region = {}
        if cfg.catch_region == "reach":
            region = catch_region(self.shoulder, rcfg, {"catch_x": cfg.catch_x, "catch_radius": cfg.catch_radius})
        self.selector = TargetSelector(self.predictor, self.scorer, n, horizon=cfg.horizon,
                                       stride=cfg.candidate_stride, predict_every=cfg.predict_every,
                                       repredict_distance=cfg.repredict_distance, stop_x=cfg.stop_x, **region)
        self.timings = {"sim_s": 0.0, "reach_policy_s": 0.0}  # seconds, summed (warpcatch bench catch)
        if sim.cfg.estimator_history < self.selector.samples_needed:
            raise WarpcatchError("catch: the simulator keeps fewer pose samples than the predictor needs")
        catalog = load_catalog()
        self.object_axes_local = catalog.unit_axes(cfg.objects)
        self.object_has_axis = np.linalg.norm(self.object_axes_local, axis=1) > 0.5
        self.object_axis_span = catalog.axis_spans(cfg.objects)
        v = sim.views
        kp0 = v["kp_pos"][0].astype(np.float64)
        palm_rot0 = quat_to_mat(v["palm_quat"][:1])[0]
        self.grasp_local = palm_rot0.T @ (geometric_median(kp0) - v["palm_pos"][0])
        self.hand_lo, self.hand_hi = sim.hand_lo.astype(np.float64), sim.hand_hi.astype(np.float64)
        self.hand_open = np.asarray(sim.scene.hand_open, np.float64)
        self.hand_closed = self.hand_lo + cfg.scripted_close * (self.hand_hi - self.hand_lo)
        self.prior_closed = self.hand_lo + cfg.prior_close * (self.hand_hi - self.hand_lo)
        self.buf = RewardBuffers(n, self.device)
        self.world_objects = None  # (n,) object index per world, or random per episode (None)
        self.observer = None
        if any(cfg.obs_noise):
            from warpcatch.system.observer import ESTIMATOR_KEYS, estimator_from_settings

            self.observer = estimator_from_settings(n, **{k: getattr(cfg, k) for k in ESTIMATOR_KEYS},
                                                    history=sim.cfg.estimator_history, seed=seed, device=self.device)
            self._seen = np.zeros(n, np.int64)
            self.noise_level = np.ones(n)  # this episode's noise, x obs_noise (obs_noise_levels)
        self.phase = np.zeros(n, np.int8)  # 0 reaching, 1 after the switch
        self.switch_T = np.zeros(n)
        self.switch_step = np.full(n, -1)
        self.variant = np.zeros(n, np.int64)
        self.touched_before = np.zeros(n, bool)
        self.touched_after = np.zeros(n, bool)
        self.two_sided = np.zeros(n, bool)
        self.hold_count = np.zeros(n, np.int64)
        self.arm_action = np.zeros((n, 6))  # the executed arm action after the switch (action_rate_penalty)
        self.had_action = np.zeros(n, bool)  # ... and whether there was one the step before
        # the commands on their way to the robot (action_latency): [k] was computed k ticks ago
        lat_hi = int(cfg.action_latency[1])
        self.latency = np.zeros(n, np.int64)
        self._sent = np.zeros((lat_hi + 1, n, 6 + len(self.hand_open)), np.float64) if lat_hi else None
        self.floor = np.zeros(n, bool)
        self.obs_low = -np.ones(self.obs_dim, np.float32) * 5.0
        self.obs_high = -self.obs_low
        self.reset()

    # ------------------------------------------------------------------------------------
    def _reset_worlds(self, mask: np.ndarray) -> None:
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return
        var = self.rng.integers(0, len(self.cfg.objects), size=idx.size)
        if self.world_objects is not None:  # a caller fixed each world's object
            var = self.world_objects[idx]
        # throws from the task's generator, so a seeded reset repeats them
        self.sim.reset(mask, throws=self.cfg.throw.sample(self.rng, idx.size), variants=var)
        self.variant[idx] = var
        lo, hi = self.cfg.switch_time
        self.switch_T[idx] = self.rng.uniform(lo, hi, size=idx.size)
        self.phase[idx] = 0
        self.switch_step[idx] = -1
        for a in (self.touched_before, self.touched_after, self.two_sided, self.floor):
            a[idx] = False
        self.hold_count[idx] = 0
        self.had_action[idx] = False
        if self._sent is not None:  # action_latency: this episode's delay; until then, still and open
            lo, hi = self.cfg.action_latency
            self.latency[idx] = self.rng.integers(lo, hi + 1, size=idx.size)
            self._sent[:, idx, :6] = 0.0
            self._sent[:, idx, 6:] = self.hand_open
        self.selector.reset(mask)
        if self.observer is not None:
            if self.cfg.obs_noise_levels:
                levels = np.asarray(self.cfg.obs_noise_levels, np.float64)
                self.noise_level[idx] = levels[self.rng.integers(0, len(levels), size=idx.size)]
                self.observer.set_noise_scale(mask, self.noise_level)
            self.observer.reset(mask)
            self._seen[idx] = 0
            self._measure()

    def seed(self, seed: int) -> None:
        super().seed(seed)
        if hasattr(self, "sim"):  # the simulator draws the perturbations: seeded with the task
            self.sim.rng = np.random.default_rng([int(seed), 1])

    def _palm_rot(self) -> np.ndarray:
        return quat_to_mat(self.sim.views["palm_quat"])

    def grasp_centre(self) -> np.ndarray:
        v = self.sim.views
        return v["palm_pos"] + np.einsum("nij,j->ni", self._palm_rot(), self.grasp_local)

    def _measure(self) -> None:
        """Feed the 100 Hz samples taken since the last call through the noise and the filter
        (and the hand model its reference, the grasp centre, which only it reads)."""
        sim = self.sim
        count = sim.pose_count.numpy().astype(np.int64)
        raw = sim.estimator_samples(3)
        ref = self.grasp_centre() if self.observer.hold_window else None
        self.observer.push_recent(raw["pos"], raw["quat"], raw["time"], np.clip(count - self._seen, 0, 3), ref=ref)
        self._seen = count

    def object_samples(self, k: int) -> dict:
        """The last ``k`` 100 Hz object poses the modules see (exact, or noisy and filtered)."""
        if self.observer is None:
            return self.sim.estimator_samples(k)
        s = self.observer.samples(k)
        exact = self.noise_level == 0.0  # obs_noise_levels: these episodes see the exact poses
        if exact.any():
            e = self.sim.estimator_samples(k)
            for key in ("pos", "quat", "time", "valid"):
                s[key][exact] = e[key][exact]
        return s

    def object_state(self) -> dict:
        """The object's pose and velocity as the policies see them."""
        v = self.sim.views
        true = {"pos": v["obj_pos"], "quat": v["obj_quat"], "linvel": v["obj_linvel"]}
        if self.observer is None:
            return true
        s = self.observer.latest()
        exact = self.noise_level == 0.0  # obs_noise_levels: these episodes see the exact state
        return {k: np.where(exact[:, None], true[k], s[k]) for k in s} if exact.any() else s

    def grasp_observation(self, phase) -> np.ndarray:
        """S_g (module docstring) of every world, with ``phase`` (n,) as its last column."""
        v = self.sim.views
        o = self.object_state()
        rt = np.transpose(self._palm_rot(), (0, 2, 1))
        p_rel = np.einsum("nij,nj->ni", rt, o["pos"] - v["palm_pos"])
        q_rel = relative_quat(v["palm_quat"], o["quat"])
        parts = [p_rel, q_rel, quat_to_mat(q_rel).reshape(-1, 9),
                 np.einsum("nij,nj->ni", rt, o["linvel"]), np.einsum("nij,nj->ni", rt, v["palm_linvel"]),
                 2.0 * (v["finger_q"] - self.hand_lo) / np.maximum(self.hand_hi - self.hand_lo, 1e-6) - 1.0,
                 np.asarray(phase, np.float64)[:, None]]
        if self.cfg.observe_touch:
            parts.append(touch_sides(v["kp_link_contact"], self.kp_side))
        return np.clip(np.concatenate(parts, axis=1).astype(np.float32), -5.0, 5.0)

    def _observe(self) -> np.ndarray:
        return self.grasp_observation(self.phase)

    # -- the reaching phase: frozen modules ---------------------------------------------------
    def _reach_actions(self, live: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Update the targets of the worlds in ``live``; returns the reaching policy's actions
        (n, 6, zero where a world has no target yet: hold still), its observations S_r, and
        which worlds have a target."""
        sim, sel = self.sim, self.selector
        v = sim.views
        k = sel.samples_needed
        hs = self.object_samples(k)
        ready = live & hs["valid"].all(axis=1)
        hand = self.grasp_centre()
        have = sel.update(hs["pos"].astype(np.float64), hs["quat"].astype(np.float64),
                          hs["time"][:, -1].astype(np.float64), hand, v["palm_quat"].astype(np.float64), mask=ready)
        have &= ready | (sel.have & live)
        rot = quat_to_mat(sel.target_quat)
        axis = np.einsum("nij,nj->ni", rot, self.object_axes_local[self.variant])
        self.v_approach = reach_approach_vector(sel.target_vel, axis, self.object_has_axis[self.variant],
                                                self.cfg.approach)
        self.target_axis = axis
        obs = reach_observation(v["palm_pos"], v["palm_quat"], sel.target_pos, sel.target_quat, self.v_approach,
                                self.reach_rotmat)
        obs = np.clip(obs, -3.0, 3.0)
        t0 = time.perf_counter()
        act = np.asarray(self.reach(obs), np.float64)
        self.timings["reach_policy_s"] += time.perf_counter() - t0
        if self.cfg.reach_servo_gain > 0:
            act = servo_reach_action(act, sel.target_pos, hand, self._palm_rot(), self.cfg.reach_servo_gain,
                                     self.reach_speeds[0], self.reach_frame)
        act[~have] = 0.0
        return act, obs, have

    def prior_action(self) -> np.ndarray:
        """:func:`soft_catch_prior` for every world (from the object state the policies see)."""
        cfg, v = self.cfg, self.sim.views
        o = self.object_state()
        rt = np.transpose(self._palm_rot(), (0, 2, 1))
        p_rel = np.einsum("nij,nj->ni", rt, o["pos"] - v["palm_pos"]) - self.grasp_local
        v_obj = np.einsum("nij,nj->ni", rt, o["linvel"])
        span = np.maximum(self.hand_hi - self.hand_lo, 1e-6)
        return soft_catch_prior(p_rel, v_obj, cfg.prior_close_distance, cfg.prior_gain, cfg.prior_follow,
                                cfg.max_linear_speed, 2.0 * (self.hand_open - self.hand_lo) / span - 1.0,
                                2.0 * (self.prior_closed - self.hand_lo) / span - 1.0)

    def with_prior(self, action) -> np.ndarray:
        """The grasping action executed: the agent's, plus the prior when ``grasp_prior`` is on."""
        a = np.asarray(action, np.float64)
        if self.cfg.grasp_prior == "soft_catch":
            a = np.clip(a + self.prior_action(), -1.0, 1.0)
        return a

    def reach_twist(self, act) -> np.ndarray:
        return action_to_twist(act, self._palm_rot(), *self.reach_speeds, self.reach_frame)

    def fingers_from_action(self, a) -> np.ndarray:
        """[-1, 1]^16 -> finger joint targets over each joint's range."""
        return self.hand_lo + 0.5 * (np.asarray(a, np.float64) + 1.0) * (self.hand_hi - self.hand_lo)

    def _controls(self, action: np.ndarray):
        """Twist (n, 6), finger targets (n, 16) and the after-switch mask for this step."""
        cfg, n = self.cfg, self.num_envs
        live = self.phase == 0
        twist = np.zeros((n, 6), np.float32)
        have = np.zeros(n, bool)
        if live.any() or cfg.after_switch != "agent":
            act, _, have = self._reach_actions(np.ones(n, bool) if cfg.after_switch != "agent" else live)
            twist = self.reach_twist(act)
        # the hard switch
        switch = live & have & (self.selector.arrival <= self.switch_T)
        self.phase[switch] = 1
        self.switch_step[switch] = self._ep_length[switch]
        after = self.phase == 1
        fingers = np.tile(self.hand_open, (n, 1))
        if cfg.after_switch == "agent":
            a = self.with_prior(action)
            twist[after] = action_to_twist(a[after, :6], self._palm_rot()[after], cfg.max_linear_speed,
                                           cfg.max_angular_speed, "palm")
            self._exec_arm = a[:, :6]
            fingers[after] = self.fingers_from_action(a[after, 6:])
        elif cfg.after_switch == "scripted":
            fingers[after] = self.hand_closed  # the servo moves them at their speed limit
        return twist, fingers, after

    def grasp_terms(self) -> np.ndarray:
        """Eq. 3's unweighted terms (n, 3) against the live object (the Warp kernel), with r_p's
        free-flight branch on unit velocities when ``soft_catch = "unit"``."""
        grasp_reward_batch(self.sim, self.buf)
        terms = self.buf.terms.numpy().astype(np.float64)
        if self.cfg.soft_catch == "unit":
            v = self.sim.views
            free = terms[:, 1] <= 0.0  # n_c = 0
            speeds = np.linalg.norm(v["palm_linvel"], axis=1) * np.linalg.norm(v["obj_linvel"], axis=1)
            terms[:, 2] = np.where(free, terms[:, 2] / np.maximum(speeds, 1e-6), terms[:, 2])
        return terms

    def _rewards(self, after: np.ndarray):
        """Eq. 3 after the switch, 0 before: (reward, per-term contributions, raw terms)."""
        cfg = self.cfg
        terms = self.grasp_terms()
        w = np.asarray(cfg.reward_weights, np.float32)
        reward = np.where(after, terms @ w, 0.0).astype(np.float32)
        contributions = {name: np.where(after, w[i] * terms[:, i], 0.0).astype(np.float32)
                         for i, name in enumerate(self.reward_term_names[:3])}
        return reward, contributions, terms

    def _apply_and_step(self, action: np.ndarray) -> Transition:
        cfg, sim = self.cfg, self.sim
        n = self.num_envs
        twist, fingers, after = self._controls(action)
        if self._sent is not None:  # action_latency: what reaches the robot now was sent latency ticks ago
            self._sent[1:] = self._sent[:-1].copy()
            self._sent[0, :, :6], self._sent[0, :, 6:] = twist, fingers
            arrived = self._sent[self.latency, np.arange(n)]
            twist, fingers = arrived[:, :6], arrived[:, 6:]
        sim.set_twist(twist)
        sim.set_fingers(fingers.astype(np.float32))
        t0 = time.perf_counter()
        fault = sim.step()
        self.timings["sim_s"] += time.perf_counter() - t0
        if self.observer is not None:
            self._measure()
        reward, contributions, terms = self._rewards(after)
        # contacts, grasp and the success rule
        v = sim.views
        touch = v["robot_contact"] != 0
        self.touched_before |= touch & ~after
        self.touched_after |= touch & after
        self.floor |= v["floor_contact"] != 0
        axis = span = None
        if cfg.hold_reference == "axis":
            axis = np.einsum("nij,nj->ni", quat_to_mat(np.asarray(v["obj_quat"], np.float64)),
                             self.object_axes_local[self.variant])
            span = self.object_axis_span[self.variant]
        held, sides = hold_condition(v["kp_link_contact"], v["obj_pos"], self.grasp_centre(), v["obj_linvel"],
                                     v["palm_linvel"], self.floor, cfg.grasp_radius, cfg.hold_speed,
                                     kp_side=self.kp_side, palm_pos=v["palm_pos"], palm_angvel=v["palm_angvel"],
                                     obj_axis=axis,
                                     axis_span=span)
        self.two_sided |= sides >= 2
        self.hold_count = np.where(held, self.hold_count + 1, 0)
        bonus = np.where(after & held, cfg.hold_reward, 0.0).astype(np.float32)
        reward = (reward + bonus).astype(np.float32)
        contributions["hold"] = bonus
        rate = np.zeros(n, np.float32)
        if cfg.action_rate_penalty > 0.0 and cfg.after_switch == "agent":
            prev = after & self.had_action
            rate = np.where(prev, -cfg.action_rate_penalty * np.linalg.norm(self._exec_arm - self.arm_action, axis=1),
                            0.0).astype(np.float32)
            self.arm_action[after] = self._exec_arm[after]
            self.had_action |= after
            reward = (reward + rate).astype(np.float32)
        if "action_rate" in self.reward_term_names:  # the gate task logs its own terms
            contributions["action_rate"] = rate
        truncating = (self._ep_length + 1) >= self.max_episode_steps
        success = truncating & (self.hold_count >= self.hold_steps)
        # episodes run to their time limit: ending one early (the object on the floor) would pay
        # a policy whose step rewards are negative to drop the object (ours)
        terminated = np.zeros(n, bool)
        if "reset_worlds" in fault:
            terminated[fault["reset_worlds"]] = True
        failure = failure_reason(success, self.floor, self.touched_before, truncating & (self.hold_count > 0),
                                 self.two_sided, self.touched_after)
        info = {"reward_terms": terms.copy(), "failure": failure, "phase": self.phase.copy(),
                "switched": after.copy(), "switch_step": self.switch_step.copy(),
                "arrival": self.selector.arrival.copy(), "variant": self.variant.copy(),
                "hold_count": self.hold_count.copy()}
        # the agent's action is executed after the switch only (and never for the baselines)
        acted = after if cfg.after_switch == "agent" else np.zeros(n, bool)  # step() copies it
        return Transition(reward=reward, terminated=terminated, success=success, reward_terms=contributions,
                          info=info, acted=acted)

    def render(self, world: int = 0, width: int = 320, height: int = 240):
        from warpcatch.tasks.reach import ReachTask

        return ReachTask.render(self, world, width, height)
