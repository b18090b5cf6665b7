"""From object pose measurements to the catching target, batched over worlds (paper III-A, III-B).

:class:`TargetSelector` holds, per world, the trajectory the object state predictor last
predicted and the target pose the quality network chose on it:

1. ``update(...)`` takes the last ``window + 2`` object poses at 100 Hz (two more than the
   predictor's window, for the finite-difference velocities and accelerations of
   :func:`warpcatch.states.finite_difference_states`), the newest one's time, and the
   current hand pose.
2. A world's trajectory is predicted again when ``predict_every`` updates have passed since
   its last prediction, or at once when the newest measured position is more than
   ``repredict_distance`` from where the last prediction put the object at that time (a
   perturbation, or a poor early prediction). Between predictions the cached trajectory is
   used, its past states dropped. With ``predict_every = 1`` (the system's default, and the
   catching task's) every update predicts anew.
3. The quality network scores every predicted pose still ahead (every ``stride``-th) inside
   the catch region (within ``radius`` of ``centre``, x in ``x_range``, z >= ``min_z``: the
   catching task passes the region the reaching policy was trained to reach) for the current
   hand pose, every update: the hand moves even when the trajectory does not. The best
   one is the target: position, orientation, velocity and the time until the object is
   predicted to be there (``arrival``).

The predictor's two modes (``predictor.mode``, :mod:`warpcatch.learn.predictor`):

* ``window`` (the shipped ``checkpoints/predictor``; also any predictor without a ``mode``):
  a prediction reads the ``window`` finite-difference states of the given poses afresh
  (``predictor.predict_trajectory(states, ...)``).
* ``stream`` (``checkpoints/predictor_stream``): the selector keeps one
  :class:`~warpcatch.nets.predictor.PredictorStream` for its ``n`` worlds, and every update
  advances it, whether or not the world predicts then: each world observes, in time order,
  exactly the 100 Hz states it has not read yet (``observed_time`` is the time of the newest
  pose it read; the given poses are 100 Hz apart, so the newest ``round((time -
  observed_time) / 0.01)`` of them are new). A state needs the two poses before it, so the
  given ``window + 2`` poses make ``window`` states: the first update after a reset observes
  all of them (the stream is then ``ready``, count >= window, in the same update in which a
  window model first predicts: the same readiness); later updates observe the new ones
  (two per 50 Hz control step). Where more poses are new than the given ones make states
  for (a gap longer than ``window`` samples: the world was left out of updates), or the
  newest time is older than the last observed one (time restarted without a ``reset``), the
  world's stream is reset and observes the ``window`` states given, as after a reset
  (counted in ``stats["stream_restarts"]``). Predictions roll out from the carried state (one
  LSTM step per predicted state) and only from ready streams; ``predict_every`` and
  ``repredict_distance`` decide when, as for the window mode. ``timings["predictor_s"]``
  counts the observing too. The states observed are those the window mode would build from
  the same poses (their quaternions' sign made continuous over the given poses, as there), so
  the newest state, from which a rollout starts, is the window mode's newest state.
  ``reset(mask)`` resets the masked worlds' streams.

The hand pose given to the quality network is the grasp centre and the palm orientation (as in
its training data, :mod:`warpcatch.quality`).
"""

from __future__ import annotations

from time import perf_counter

import numpy as np

from warpcatch.errors import WarpcatchError

DT = 0.01  # s between the 100 Hz samples the predictor works on


class TargetSelector:
    """Predicted trajectories and chosen targets of ``n`` worlds (see the module docstring)."""

    def __init__(self, predictor, scorer, n: int, horizon: int = 60, stride: int = 1, predict_every: int = 1,
                 repredict_distance: float = 0.02, stop_x: float = -0.3, centre=None, radius: float = np.inf,
                 x_range=(-np.inf, np.inf), min_z: float = -np.inf):
        self.predictor, self.scorer, self.n = predictor, scorer, int(n)
        self.window = int(predictor.window)
        self.horizon, self.stride = int(horizon), max(1, int(stride))
        self.predict_every = max(1, int(predict_every))
        self.repredict_distance = float(repredict_distance)
        self.stop_x = float(stop_x)
        # the catch region: candidates outside it are not considered
        self.centre = np.zeros(3) if centre is None else np.asarray(centre, np.float64)
        self.radius = float(radius)
        self.x_range = (float(x_range[0]), float(x_range[1]))
        self.min_z = float(min_z)
        n = self.n
        self.traj = np.zeros((n, self.horizon, 19))
        self.traj_valid = np.zeros((n, self.horizon), bool)
        self.traj_time = np.zeros(n)  # time of the newest sample the trajectory was predicted from
        self.since = np.full(n, 10**9)  # updates since the last prediction
        self.have = np.zeros(n, bool)  # a target exists
        self.target_pos = np.zeros((n, 3))
        self.target_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self.target_vel = np.zeros((n, 3))
        self.target_score = np.zeros(n)
        self.arrival = np.full(n, np.inf)  # s from the newest sample until the object is at the target
        self.stats = {"predictions": 0, "updates": 0, "repredict_deviation": 0}
        self.timings = {"predictor_s": 0.0, "quality_s": 0.0}
        self.mode = getattr(predictor, "mode", "window")
        if self.mode not in ("window", "stream"):
            raise WarpcatchError(f"TargetSelector: unknown predictor mode {self.mode!r} (window or stream)")
        self.stream = None
        # the stream's states from its poses: warpcatch.states' numpy function (a CatchingSystem
        # sets the compiled twin, warpcatch/system/states_compiled.py, for its one world)
        from warpcatch.states import finite_difference_states

        self.finite_differences = finite_difference_states
        if self.mode == "stream":  # the carried LSTM state (module docstring)
            self.stream = predictor.stream(n)
            self.observed_time = np.full(n, np.nan)  # newest pose each world's stream has read; NaN: none
            self.stats.update(observed_states=0, stream_restarts=0)

    @property
    def samples_needed(self) -> int:
        return self.window + 2

    def reset(self, mask) -> None:
        m = np.asarray(mask, bool)
        self.have[m] = False
        self.traj_valid[m] = False
        self.since[m] = 10**9
        self.arrival[m] = np.inf
        if self.stream is not None:
            m = np.broadcast_to(m, (self.n,)).copy()
            self.stream.reset(m)
            self.observed_time[m] = np.nan

    def _observe(self, pos, quat, time, m) -> None:
        """Stream mode: the masked worlds' streams read the states of the given poses they have
        not read yet, in time order (module docstring)."""
        from warpcatch.geometry import make_quat_continuous

        n, k = self.n, self.window  # the given poses make ``window`` states
        with np.errstate(invalid="ignore"):
            new = np.rint((time - self.observed_time) / DT)
        inside = np.isfinite(new) & (new >= 0) & (new <= k)
        fresh = m & ~inside  # nothing read since the reset, a gap longer than the window, or time went back
        self.stats["stream_restarts"] += int((fresh & np.isfinite(self.observed_time)).sum())
        new = np.where(fresh, k, np.where(m & inside, new, 0)).astype(np.int64)
        if fresh.any():
            self.stream.reset(fresh)
        idx = np.flatnonzero(new > 0)
        if idx.size == 0:
            return
        counts = new[idx]
        # only the states not read yet (usually 2 of the window's): the quaternions made continuous
        # over the whole window first, so their signs are those the whole window's states have
        tmax = int(counts.max())
        q = make_quat_continuous(quat[idx], axis=-2)[:, k - tmax:]
        states = self.finite_differences(pos[idx, k - tmax:], q, continuous=True).astype(np.float32)  # (b, tmax, 19)
        for t in np.unique(counts):  # usually one group: every world has the same new samples
            sel = counts == t
            x = np.zeros((n, int(t), states.shape[2]), np.float32)
            x[idx[sel]] = states[sel, tmax - t:]
            mask = np.zeros(n, bool)
            mask[idx[sel]] = True
            self.stream.observe(x, mask)
        self.observed_time[idx] = time[idx]
        self.stats["observed_states"] += int(counts.sum())

    def update(self, pos, quat, time, hand_pos, hand_quat, mask=None) -> np.ndarray:
        """Update the worlds in ``mask`` (default all) from their last ``window + 2`` poses
        ``pos`` (n, k, 3), ``quat`` (n, k, 4), ``time`` (n,) of the newest; returns the bool mask
        of worlds that have a target now."""
        from warpcatch.states import finite_difference_states

        n = self.n
        m = np.ones(n, bool) if mask is None else np.asarray(mask, bool).copy()
        k = self.samples_needed
        if pos.shape[:2] != (n, k):
            raise WarpcatchError(f"TargetSelector.update: expected {k} samples of {n} worlds, got {pos.shape[:2]}")
        if self.stream is not None:
            time = np.asarray(time, np.float64)
            if time.shape != (n,) or quat.shape[:2] != (n, k) or m.shape != (n,):
                raise WarpcatchError(f"TargetSelector.update: expected times ({n},), quaternions ({n}, {k}, 4) and a "
                                     f"mask ({n},), got {time.shape}, {quat.shape}, {m.shape}")
            if not np.isfinite(time[m]).all():
                raise WarpcatchError("TargetSelector.update: a world's newest sample time is not finite")
            t0 = perf_counter()
            self._observe(pos, quat, time, m)
            self.timings["predictor_s"] += perf_counter() - t0
        self.stats["updates"] += int(m.sum())
        self.since[m] += 1
        # cached trajectory's state at the newest sample's time: deviation check
        lag = np.rint((time - self.traj_time) / DT).astype(np.int64)  # samples since the prediction
        i = np.clip(lag - 1, 0, self.horizon - 1)
        expect = self.traj[np.arange(n), i, 0:3]
        dev = np.linalg.norm(expect - pos[:, -1], axis=1)
        usable = self.traj_valid[np.arange(n), i] & (lag >= 1) & (lag <= self.horizon)
        deviates = usable & (dev > self.repredict_distance)
        redo = m & (~usable | (self.since >= self.predict_every) | deviates)
        self.stats["repredict_deviation"] += int((m & deviates & (self.since < self.predict_every)).sum())
        if self.stream is not None:
            redo &= self.stream.ready_numpy()  # always true here (module docstring); a guard
        if redo.any():
            idx = np.flatnonzero(redo)
            t0 = perf_counter()
            if self.stream is None:
                states = finite_difference_states(pos[idx], quat[idx])  # (b, window, 19)
                traj, valid = self.predictor.predict_trajectory(states, max_horizon=self.horizon, stop_x=self.stop_x)
            else:  # from the carried state
                traj, valid = self.stream.predict_trajectory(self.horizon, self.stop_x, mask=redo)
                traj, valid = traj[idx].cpu().double().numpy(), valid[idx].cpu().numpy()
            self.timings["predictor_s"] += perf_counter() - t0
            h = traj.shape[1]
            self.traj[idx] = 0.0
            self.traj[idx, :h] = traj
            self.traj_valid[idx] = False
            self.traj_valid[idx, :h] = valid
            self.traj_time[idx] = time[idx]
            self.since[idx] = 0
            self.stats["predictions"] += int(idx.size)
        # score the poses still ahead for the current hand pose
        idx = np.flatnonzero(m)
        if idx.size == 0:
            return self.have.copy()
        cols = np.arange(0, self.horizon, self.stride)
        lag = np.rint((time[idx] - self.traj_time[idx]) / DT).astype(np.int64)
        t0 = perf_counter()
        tr = self.traj[idx][:, cols]
        ahead = (cols[None, :] >= lag[:, None]) & self.traj_valid[idx][:, cols]
        p = tr[:, :, 0:3]
        ahead &= ((np.linalg.norm(p - self.centre, axis=2) <= self.radius) & (p[:, :, 0] >= self.x_range[0])
                  & (p[:, :, 0] <= self.x_range[1]) & (p[:, :, 2] >= self.min_z))
        # score only the candidates that count, as one flat batch
        wi, ci = np.nonzero(ahead)
        score = np.full(ahead.shape, -np.inf)
        if wi.size:
            c = tr[wi, ci][:, None]
            score[wi, ci] = self.scorer(c[..., 0:3], c[..., 3:7], c[..., 7:10], hand_pos[idx][wi],
                                        hand_quat[idx][wi])[:, 0]
        self.timings["quality_s"] += perf_counter() - t0
        best = np.argmax(score, axis=1)
        ok = ahead.any(axis=1)
        r = np.arange(idx.size)
        sel = tr[r, best]
        w = idx[ok]
        self.target_pos[w] = sel[ok, 0:3]
        self.target_quat[w] = sel[ok, 3:7]
        self.target_vel[w] = sel[ok, 7:10]
        self.target_score[w] = score[r, best][ok]
        self.arrival[w] = (cols[best][ok] + 1 - lag[ok]) * DT
        self.have[idx] = ok
        self.arrival[idx[~ok]] = np.inf
        return self.have.copy()


# The system's object state predictor: the stream-mode LSTM (docs/predictor.md: 14x faster
# rollouts than the window model and more accurate on the same flights), which lets every world
# predict at every control step; the grasping policy and the gate are trained with it. The window
# model (checkpoints/predictor, the paper's n = 10 window) stays shipped and selectable.
SYSTEM_PREDICTOR = "predictor_stream"


def policy_robot(policy) -> str:
    """The robot a policy was trained for (its task config's ``robot``; checkpoints from before
    there was a choice: the default robot)."""
    from warpcatch.assets.robots import DEFAULT_ROBOT

    extra = getattr(policy, "extra", None) or {}  # a plain callable (tests, stand-ins): the default
    return (extra.get("task_config") or {}).get("robot") or DEFAULT_ROBOT


def check_robot(policy, robot) -> None:
    """Refuse (one line) a policy trained for a robot other than ``robot`` (None: any)."""
    if robot is None:
        return
    from warpcatch.assets.robots import robot_key
    from warpcatch.errors import fail

    theirs = policy_robot(policy)
    if robot_key(theirs) != robot_key(robot):
        raise fail(getattr(policy, "path", None), f"trained for robot {theirs!r}, not {robot!r}")


def load_modules(reach=None, quality=None, predictor=None, quality_dtype: str = "float32", robot=None):
    """The shipped (or given) reaching policy, quality network and predictor
    (:data:`SYSTEM_PREDICTOR` by default), frozen; the shipped ones of ``robot`` (a ``--robot``
    value; None: the default robot). A reaching policy trained for another robot is refused."""
    from warpcatch.errors import fail
    from warpcatch.nets.predictor import Predictor
    from warpcatch.paths import shipped_checkpoint
    from warpcatch.policies import load_policy
    from warpcatch.quality import load_quality

    pol = load_policy(reach or shipped_checkpoint("reach", robot))
    if pol.extra.get("task") != "reach":
        raise fail(pol.path, "not a reaching policy")
    check_robot(pol, robot)
    q = load_quality(quality or shipped_checkpoint("quality", robot), dtype=quality_dtype)
    p = Predictor.load(predictor or shipped_checkpoint(SYSTEM_PREDICTOR))
    return pol, q, p


def catch_region(shoulder, reach_config: dict, episode_config: dict) -> dict:
    """The catch region's arguments of :class:`TargetSelector` (``centre``, ``radius``,
    ``x_range``, ``min_z``): the region the reaching policy was trained to reach (its task
    config's ``reach_radius`` from the shoulder, ``target_x``, ``target_min_z``), with the
    catching episode's ``catch_x`` and ``catch_radius`` (:class:`~warpcatch.tasks.catch.CatchConfig`)
    in place of the first two where set. The catching task and the controller both build it
    here, so they are the same episode."""
    from warpcatch.tasks.reach import ReachConfig

    d = ReachConfig()
    x_range = episode_config.get("catch_x") or reach_config.get("target_x", d.target_x)
    radius = episode_config.get("catch_radius") or reach_config.get("reach_radius", d.reach_radius)
    return {"centre": np.asarray(shoulder, np.float64), "radius": float(radius),
            "x_range": tuple(float(x) for x in x_range),
            "min_z": float(reach_config.get("target_min_z", d.target_min_z))}
