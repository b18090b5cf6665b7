"""Catching pose quality network (paper III-B, eq. 1): ``warpcatch data|train|eval quality``.

Data (``warpcatch data quality``), the paper's "N * M * K data points":

* N flights of the training objects from the paper's throw ranges, recorded in the simulator
  at 100 Hz (:func:`warpcatch.learn.flights.record_flights`); of each, M object poses at a
  fixed interval (``pose_interval``, 0.02 s) in the window centred on the record closest to
  the hand's start position (the part of the flight that passes the robot; a flight too short
  for the window is replaced by another).
* K start hand poses per flight (ours: the paper does not say whether the K poses are shared
  by all flights; drawing them per flight gives N * K distinct hand poses instead of K). A
  start hand pose is where the shipped reaching policy has taken the arm, from its start
  configuration, towards a random workspace target after a random time in ``hand_time``
  (0-0.3 s): the poses the catching system actually queries the network from, and poses the
  reaching policy knows how to move from. Poses near a singularity or a joint limit are
  dropped. Each rollout starts there at rest (the network sees no arm velocity).
* For each (object pose i, hand pose j) one rollout: the object pinned at pose i (robot-object
  contact off, as in reaching), the arm at hand pose j, the shipped reaching policy acting for
  ``reach_time`` (0.4 s, ours: the time a throw from the paper's ranges leaves between the
  predictor's first prediction and the object reaching the robot, so the score says what the
  hand achieves *in the time there is*), no early termination; then eq. 1 on the Warp kernel
  (``launch_catch_pose_score``) with J_d the arm joints reached, J_now the start joints, p_d^h
  the grasp centre reached, u_n the palm normal reached and v the object's velocity at pose i.
  The pre-catch hand pose reached is recorded too.
* All rollouts run batched, ``nworld`` worlds per shard process (:class:`QualityWorker` in a
  :class:`~warpcatch.sim.shards.ShardPool`), never a loop over pairs.

Training (``warpcatch train quality``): the MLP of :mod:`warpcatch.quality` (2 x 100, paper)
on MSE to the score, Adam, 10 % of the flights held out for choosing the best epoch.

Evaluation (``warpcatch eval quality``), on a dataset of another seed (flights and hand poses
never trained on): per (flight, hand pose) group of M poses the Spearman rank correlation of
predicted and true scores, the top-1 regret ratio (true score of the predicted best / the best
true score) and the mean absolute error; against two simple rules on the same groups (the pose
closest to the current hand, and the pose ``baseline_lead`` before the object passes the
hand's plane); a figure like the paper's Fig. 7; and the time to score 100 candidates for each
of 256 worlds in one call on one CPU thread.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import time
from pathlib import Path

import numpy as np

from warpcatch import config as C
from warpcatch.configs import SEED_MAX, Config, spec
from warpcatch.errors import WarpcatchError, fail
from warpcatch.io_util import write_json_atomic
from warpcatch.paths import shipped_checkpoint
from warpcatch.quality import DEFAULT_CHECKPOINT, FEATURE_SETS, KIND

FORMAT = "warpcatch-quality-data"
FORMAT_VERSION = 1
EVAL_SEED = 900_001
DEFAULT_DATA = Path("runs") / "quality" / "data"
DEFAULT_EVAL_DATA = Path("runs") / "quality" / "eval_data"
REACH_CHECKPOINT = shipped_checkpoint("reach")
# float columns of rows.npy (name -> width), in order
COLUMNS = (("obj_pos", 3), ("obj_quat", 4), ("obj_linvel", 3), ("hand_pos", 3), ("hand_quat", 4), ("arm_q", 7),
           ("score", 1), ("factors", 3), ("reached_arm_q", 7), ("reached_hand_pos", 3), ("reached_hand_quat", 4),
           ("reached_palm_normal", 3), ("t", 1))
INDEX_COLUMNS = ("flight", "pose", "hand", "object", "group")


def column_slices() -> dict[str, slice]:
    out, c = {}, 0
    for name, w in COLUMNS:
        out[name] = slice(c, c + w)
        c += w
    return out


NCOL = sum(w for _, w in COLUMNS)


@dataclasses.dataclass(frozen=True)
class QualityDataConfig(Config):
    """``warpcatch data quality``: N flights x M poses x K hand poses (paper III-B); sizes ours."""

    n: int = spec(1000, lo=1, hi=1_000_000, help="N: object flights (training objects)")
    m: int = spec(20, lo=2, hi=1000, help="M: object poses per flight, pose_interval apart")
    k: int = spec(10, lo=1, hi=1000, help="K: start hand poses per flight")
    pose_interval: float = spec(0.02, lo=0.01, hi=1.0, help="s between the M poses (a multiple of 0.01 s)")
    reach_time: float = spec(0.4, lo=0.02, hi=5.0, help="s the reaching policy acts before eq. 1 scores the pair")
    hand_time: tuple = spec((0.0, 0.3), lo=0.0, hi=5.0, length=2,
                            help="s: start hand poses are the reaching policy's this long after the start pose")
    seed: int = spec(0, lo=0, hi=SEED_MAX, help="random seed")
    nworld: int = spec(512, lo=1, hi=65536, help="worlds per shard")
    shards: int = spec(2, lo=1, hi=64, help="simulator processes")
    device: str = spec("cpu", help="Warp device")

    def check(self):
        if self.hand_time[0] > self.hand_time[1]:
            return "hand_time", "expected (low, high)"
        steps = self.pose_interval / (1.0 / C.ESTIMATOR_HZ)
        if abs(steps - round(steps)) > 1e-6:
            return "pose_interval", "must be a multiple of the 0.01 s flight records"
        return None


@dataclasses.dataclass(frozen=True)
class QualityConfig(Config):
    """``warpcatch train quality``: network (paper: 2 x 100) and optimiser (ours)."""

    # the paper's input: on 20,000 held-out pairs it ranks as well as ours with 38 features (Spearman
    # median 0.988 both, top-1 regret 0.982 both; docs/quality.md) and costs a third less to score
    features: str = spec("paper", choices=tuple(FEATURE_SETS), help="network input (warpcatch/quality.py)")
    hidden: tuple = spec((100, 100), lo=1, hi=4096, help="hidden layer sizes (paper: 2 x 100)")
    activation: str = spec("relu", choices=("relu", "tanh", "elu"))
    epochs: int = spec(60, lo=1, hi=100_000)
    batch_size: int = spec(1024, lo=2, hi=1_000_000)
    lr: float = spec(1e-3, lo=0.0, lo_open=True, hi=1.0)
    lr_final: float = spec(1e-5, lo=0.0, hi=1.0, help="cosine schedule down to this")
    weight_decay: float = spec(0.0, lo=0.0, hi=1.0)
    val_fraction: float = spec(0.1, lo=0.0, lo_open=True, hi=0.5, help="share of flights held out")
    seed: int = spec(0, lo=0, hi=SEED_MAX)
    torch_threads: int = spec(2, lo=1, hi=256)


# --- data: the rollouts -------------------------------------------------------------------
class QualityWorker:
    """One simulator shard of the data generator: a reaching task and the frozen policy.

    Built from plain arguments (so a :class:`~warpcatch.sim.shards.ShardPool` can build it in
    a process of its own)."""

    def __init__(self, reach: str, nworld: int, seed: int = 0, device: str = "cpu", reach_time: float = 0.4):
        from warpcatch.policies import load_policy
        from warpcatch.tasks.registry import make_task

        self.policy = load_policy(reach)
        if self.policy.extra.get("task") != "reach":
            raise fail(self.policy.path, "not a reaching policy")
        opts = dict(self.policy.extra.get("task_config") or {})
        # the rollouts run their whole period: no early termination, no time limit inside it
        opts.update(terminate_flags=0, manipulability_min=0.0,
                    episode_time=max(float(opts.get("episode_time", 1.5)), reach_time + 1.0))
        self.task = make_task("reach", int(nworld), device=device, seed=seed, **opts)
        self.nworld = int(nworld)
        self.steps = max(1, int(round(reach_time * C.CONTROL_HZ)))
        self.objects = list(self.task.cfg.objects)
        self._flights = None

    def info(self) -> dict:
        t = self.task
        return {"objects": self.objects, "keypoint_median_local": t.keypoint_median_local.tolist(),
                "arm_start": t.sim.scene.arm_start.tolist(), "start_grasp_centre": t.grasp_centre()[0].tolist(),
                "policy": str(self.policy.path), "policy_steps": self.policy.manifest.get("steps")}

    def _hand_state(self) -> dict:
        v = self.task.sim.views
        return {"arm_q": v["arm_q"].astype(np.float64).copy(), "hand_pos": self.task.grasp_centre(),
                "hand_quat": v["palm_quat"].astype(np.float64).copy(),
                "palm_normal": v["palm_normal"].astype(np.float64).copy(),
                "manipulability": v["manipulability"].astype(np.float64).copy(),
                "flags": v["flags"].copy()}

    def hand_starts(self, steps, seed: int) -> dict:
        """Hand states the policy reaches after ``steps[w]`` control steps towards random targets."""
        steps = np.asarray(steps, np.int64)
        k = len(steps)
        if k > self.nworld:
            raise WarpcatchError("hand_starts: more rows than worlds")
        pad = np.concatenate([steps, np.zeros(self.nworld - k, np.int64)])
        obs = self.task.reset(seed=int(seed))
        out = {key: np.zeros((self.nworld,) + val.shape[1:], val.dtype) for key, val in self._hand_state().items()}
        for s in range(int(pad.max()) + 1):
            now = self._hand_state()
            sel = pad == s
            for key in out:
                out[key][sel] = now[key][sel]
            if s < pad.max():
                obs = self.task.step(self.policy(obs)).obs
        return {key: val[:k] for key, val in out.items()}

    def rollouts(self, batch: dict) -> dict:
        """Score ``len(batch["obj_pos"])`` (object pose, start arm configuration) pairs by eq. 1."""
        import warp as wp

        from warpcatch.sim import kernels as RK

        k = len(batch["obj_pos"])
        if not 0 < k <= self.nworld:
            raise WarpcatchError(f"rollouts: {k} rows for {self.nworld} worlds")
        pad = np.concatenate([np.arange(k), np.full(self.nworld - k, k - 1)])
        tg = {"pos": batch["obj_pos"][pad], "quat": batch["obj_quat"][pad], "linvel": batch["obj_linvel"][pad]}
        obs = self.task.reset_to(tg, batch["variant"][pad], arm_q=batch["arm_q"][pad])
        q_now = self._hand_state()["arm_q"]
        faulted = np.zeros(self.nworld, bool)
        for _ in range(self.steps):
            r = self.task.step(self.policy(obs))
            faulted |= r.done  # only a simulator fault ends an episode here
            obs = r.obs
        end = self._hand_state()
        dev = self.task.device
        f32 = lambda a, dt: wp.array(np.ascontiguousarray(a, np.float32), dtype=dt, device=dev)  # noqa: E731
        score = wp.zeros(self.nworld, dtype=wp.float32, device=dev)
        factors = wp.zeros((self.nworld, 3), dtype=wp.float32, device=dev)
        RK.launch_catch_pose_score(j_desired=f32(end["arm_q"], wp.float32), j_now=f32(q_now, wp.float32),
                                   p_hand_desired=f32(end["hand_pos"], wp.vec3), p_object=f32(tg["pos"], wp.vec3),
                                   palm_normal=f32(end["palm_normal"], wp.vec3),
                                   v_object=f32(tg["linvel"], wp.vec3), score=score, factors=factors)
        out = {"score": score.numpy().astype(np.float64), "factors": factors.numpy().astype(np.float64),
               "reached_arm_q": end["arm_q"], "reached_hand_pos": end["hand_pos"],
               "reached_hand_quat": end["hand_quat"], "reached_palm_normal": end["palm_normal"],
               "start_arm_q": q_now, "faulted": faulted}
        return {key: val[:k] for key, val in out.items()}

    def fly(self, cfg, name: str, throws: dict, nworld: int) -> dict:
        """A block of the dataset's flights (:meth:`warpcatch.learn.flights.FlightWorker.fly`),
        so that on Ray the same actors record the flights and run the rollouts."""
        from warpcatch.learn.flights import FlightWorker

        if self._flights is None:
            self._flights = FlightWorker()
        return self._flights.fly(cfg, name, throws, nworld)

    def close(self) -> None:
        self.task.close()


class _Workers:
    """``shards`` QualityWorkers: in this process for one shard, else one process each; with
    ``ray`` (an address or "auto") one Ray actor per CPU Ray offers instead (``n`` of them).

    The data do not depend on ``n``: every chunk of work seeds itself (a ``hand_starts``
    chunk by its number, a ``rollouts`` chunk has its pairs given) and the worlds of a batch
    are independent, so a chunk's result is the same on whichever worker runs it."""

    def __init__(self, cfg: QualityDataConfig, reach: str, ray: str | None = None):
        import contextlib

        kw = [{"reach": str(reach), "nworld": cfg.nworld, "seed": cfg.seed * 1000 + i, "device": cfg.device,
               "reach_time": cfg.reach_time} for i in range(cfg.shards)]
        self.pool = self.ray = None
        self._stack = contextlib.ExitStack()
        if ray is not None:
            from warpcatch.ray_pool import RayPool, ray_session

            try:
                runtime_env = self._stack.enter_context(ray_session(ray))
                self.ray = self._stack.enter_context(RayPool(QualityWorker, kw[0], runtime_env=runtime_env))
            except BaseException:
                self._stack.close()
                raise
            self.n = self.ray.size
        elif cfg.shards == 1:
            self.local = QualityWorker(**kw[0])
            self.n = 1
        else:
            from warpcatch.sim.shards import ShardPool

            self.pool = ShardPool("warpcatch.learn.quality:QualityWorker", kw)
            self.n = cfg.shards
        self.per = cfg.nworld

    def call(self, method: str, chunks: list, progress=None) -> list:
        """``method(*chunk)`` for every chunk, results in order; ``progress(i, result)`` as they come."""
        progress = progress or (lambda i, r: None)
        if self.ray is not None:
            got = self.ray.run(method, list(enumerate(chunks)), progress=progress)
            return [got[i] for i in range(len(chunks))]  # keyed by chunk: a retried one counts once
        if self.pool is None:
            res = []
            for i, c in enumerate(chunks):
                res.append(getattr(self.local, method)(*c))
                progress(i, res[-1])
            return res
        res = []
        for i in range(0, len(chunks), self.n):
            part = chunks[i:i + self.n]
            if len(part) < self.n:  # idle shards get a copy of the last chunk, dropped below
                got = self.pool.call(method, per_shard=part + [part[-1]] * (self.n - len(part)))[:len(part)]
            else:
                got = self.pool.call(method, per_shard=part)
            for j, r in enumerate(got):
                progress(i + j, r)
            res += got
        return res

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
        elif self.ray is None:
            self.local.close()
        self._stack.close()


def _windows(flights, index, m: int, step: int, centre_point, want: int):
    """Per flight: M record indices ``step`` apart centred on the record closest to
    ``centre_point``; flights too short for M poses are skipped. Returns up to ``want``."""
    from warpcatch.states import STATE_POS

    out = []
    span = (m - 1) * step
    for f, (off, ln, obj, _) in enumerate(index):
        if ln - 1 < span:
            continue
        pos = flights[off:off + ln, 1 + STATE_POS.start:1 + STATE_POS.stop]
        c = int(np.argmin(np.linalg.norm(pos - centre_point, axis=1)))
        s0 = int(np.clip(c - span // 2, 0, ln - 1 - span))
        out.append((f, off + s0 + step * np.arange(m), int(obj)))
        if len(out) >= want:
            break
    return out


def generate(cfg: QualityDataConfig, reach=REACH_CHECKPOINT, progress: bool = True, ray: str | None = None) -> dict:
    """The dataset's arrays (``rows`` float32 (N*M*K, NCOL), ``index`` int64 (N*M*K, 5)) and facts.

    ``ray`` (an address or "auto"): the flights, start hand poses and rollouts run as Ray tasks
    on QualityWorker actors (``cfg.shards`` is then unused), with the same arrays."""
    from tqdm import tqdm

    from warpcatch.learn.flights import FlightsConfig, record_flights
    from warpcatch.states import STATE_POS, STATE_QUAT

    rng = np.random.default_rng(cfg.seed)
    t0 = time.time()
    workers = _Workers(cfg, reach, ray=ray)
    try:
        info = workers.call("info", [()])[0]
        # flights: more than N, since some are too short for the window
        fc = FlightsConfig(n=int(cfg.n * 1.25) + 8, objects="train", seed=cfg.seed, nworld=min(cfg.nworld, 512),
                           device=cfg.device, test_fraction=0.0)
        fl = record_flights(fc, show_progress=False, pool=workers.ray)
        names = fl["objects"]
        missing = [nm for nm in names if nm not in info["objects"]]
        if missing:
            raise WarpcatchError(f"the reaching policy was not trained on {', '.join(missing)}")
        variant_of = np.array([info["objects"].index(nm) for nm in names])
        step = int(round(cfg.pose_interval * C.ESTIMATOR_HZ))
        win = _windows(fl["records"], fl["index"], cfg.m, step, np.asarray(info["start_grasp_centre"]), cfg.n)
        if len(win) < cfg.n:
            raise WarpcatchError(f"only {len(win)} of {cfg.n} flights are long enough for {cfg.m} poses "
                                 f"{cfg.pose_interval} s apart")
        recs = fl["records"]
        rows_idx = np.stack([w[1] for w in win])  # (N, M) record rows
        obj = np.array([w[2] for w in win])
        N, M, K = cfg.n, cfg.m, cfg.k
        # start hand poses: N*K states of the policy on its way to random targets
        per_call = cfg.nworld
        lo, hi = (int(round(x * C.CONTROL_HZ)) for x in cfg.hand_time)
        hands = {key: [] for key in ("arm_q", "hand_pos", "hand_quat")}
        have = 0
        total = N * M * K
        bar = tqdm(total=N * K + total, desc="data quality", unit="rollout", disable=not progress)
        call = 0
        while have < N * K:
            # chunk j = call * n + i is seeded by j and draws its steps j-th: the same for any n
            chunks = [(rng.integers(lo, hi + 1, size=per_call), cfg.seed * 7919 + call * workers.n + i)
                      for i in range(workers.n)]
            call += 1
            for res in workers.call("hand_starts", chunks):
                ok = (res["flags"] == 0) & (res["manipulability"] > 0.01)
                take = min(int(ok.sum()), N * K - have)
                for key in hands:
                    hands[key].append(res[key][ok][:take])
                have += take
                bar.update(take)
            if call > 50 + 10 * N * K / max(per_call, 1):
                raise WarpcatchError("could not sample enough start hand poses")
        hands = {key: np.concatenate(v)[:N * K] for key, v in hands.items()}
        # the pairs, group-major: group g = f*K + k holds rows g*M .. g*M+M-1
        f_of = np.repeat(np.arange(N), K * M)
        k_of = np.tile(np.repeat(np.arange(K), M), N)
        m_of = np.tile(np.arange(M), N * K)
        h_of = f_of * K + k_of
        r_of = rows_idx[f_of, m_of]
        state = recs[r_of, 1:20].astype(np.float64)
        from warpcatch.geometry import quat_canonical

        pairs = {"obj_pos": state[:, STATE_POS], "obj_quat": quat_canonical(state[:, STATE_QUAT]),
                 # the simulator's velocity there (the finite difference one is within a mm/s of it)
                 "obj_linvel": recs[r_of, 20:23].astype(np.float64),
                 "arm_q": hands["arm_q"][h_of], "variant": variant_of[obj[f_of]]}
        del state
        results = {}
        B = per_call
        bounds = [(i, min(i + B, total)) for i in range(0, total, B)]

        def store(j, res):
            a, b = bounds[j]
            for key, v in res.items():
                results.setdefault(key, np.zeros((total,) + v.shape[1:], v.dtype))[a:b] = v
            bar.update(b - a)

        workers.call("rollouts", [({key: v[a:b] for key, v in pairs.items()},) for a, b in bounds], progress=store)
        bar.close()
    finally:
        workers.close()
    sl = column_slices()
    rows = np.zeros((total, NCOL), np.float32)
    vals = {"obj_pos": pairs["obj_pos"], "obj_quat": pairs["obj_quat"], "obj_linvel": pairs["obj_linvel"],
            "hand_pos": hands["hand_pos"][h_of], "hand_quat": quat_canonical(hands["hand_quat"][h_of]),
            "arm_q": results["start_arm_q"], "score": results["score"][:, None], "factors": results["factors"],
            "reached_arm_q": results["reached_arm_q"], "reached_hand_pos": results["reached_hand_pos"],
            "reached_hand_quat": results["reached_hand_quat"], "reached_palm_normal": results["reached_palm_normal"],
            "t": recs[r_of, 0:1]}
    for key, s in sl.items():
        rows[:, s] = vals[key]
    index = np.stack([f_of, m_of, k_of, obj[f_of], h_of], axis=1).astype(np.int64)
    return {"rows": rows, "index": index, "objects": names, "faulted": int(results["faulted"].sum()),
            "wall_time_s": time.time() - t0, "reach": info}


# --- data: the file format ------------------------------------------------------------------
def write_data(out, data: dict, meta: dict) -> Path:
    """Write the dataset folder atomically (built beside ``out``, renamed onto it)."""
    from warpcatch.io_util import replace_folder_atomic

    def build(tmp: Path):
        np.save(tmp / "rows.npy", np.ascontiguousarray(data["rows"], np.float32))
        np.save(tmp / "index.npy", np.ascontiguousarray(data["index"], np.int64))
        header = {"format": FORMAT, "format_version": FORMAT_VERSION, "columns": {k: [s.start, s.stop] for k, s in
                                                                                   column_slices().items()},
                  "index_columns": list(INDEX_COLUMNS), "n_rows": int(len(data["rows"])),
                  "objects": list(data["objects"]),
                  "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")}
        header.update(meta)
        write_json_atomic(tmp / "header.json", header)

    return replace_folder_atomic(out, build, marker="header.json", kind="quality dataset")


class QualityData:
    """A dataset written by ``warpcatch data quality``; every fault is one line naming the file."""

    def __init__(self, path):
        self.path = p = Path(path)
        hp = p / "header.json"
        if not hp.is_file():
            raise fail(p, "not a quality dataset (no header.json); make one with `warpcatch data quality`")
        try:
            self.header = h = json.loads(hp.read_text())
        except (OSError, ValueError) as e:
            raise fail(hp, f"not valid JSON ({e})") from None
        if not isinstance(h, dict) or h.get("format") != FORMAT:
            raise fail(hp, "not a quality dataset header")
        if h.get("format_version") != FORMAT_VERSION:
            raise fail(hp, f"format version {h.get('format_version')!r}, this build reads {FORMAT_VERSION}")
        want = {k: [s.start, s.stop] for k, s in column_slices().items()}
        if h.get("columns") != want:
            raise fail(hp, "columns do not match this build's (wrong or older dataset)")
        arrays = {}
        for name, dtype, width in (("rows", np.float32, NCOL), ("index", np.int64, len(INDEX_COLUMNS))):
            f = p / f"{name}.npy"
            try:
                a = np.load(f, mmap_mode="r")
            except FileNotFoundError:
                raise fail(f, "missing") from None
            except (OSError, ValueError, EOFError) as e:
                raise fail(f, f"not a readable array, truncated? ({e})") from None
            if a.dtype != dtype or a.ndim != 2 or a.shape[1] != width:
                raise fail(f, f"has dtype {a.dtype} and shape {a.shape}, expected {np.dtype(dtype)} (n, {width})")
            arrays[name] = np.asarray(a)
        self.rows, self.index = arrays["rows"], arrays["index"]
        if len(self.rows) != len(self.index) or len(self.rows) != h.get("n_rows"):
            raise fail(p / "rows.npy", "row count does not match index.npy and the header")
        if len(self.rows) == 0:
            raise fail(p / "rows.npy", "has no rows")
        bad = ~np.isfinite(self.rows).all(axis=1)
        if bad.any():
            raise fail(p / "rows.npy",
                       f"{int(bad.sum())} row(s) hold NaN or infinity (first: row {int(np.argmax(bad))})")
        self.m = int(h.get("config", {}).get("m", 0))
        g = self.index[:, 4]
        if self.m < 2 or len(g) % self.m or (np.diff(g.reshape(-1, self.m), axis=1) != 0).any():
            raise fail(p / "index.npy", "rows are not whole groups of M poses")
        self.objects = list(h.get("objects", []))

    def __len__(self) -> int:
        return len(self.rows)

    def col(self, name: str) -> np.ndarray:
        return self.rows[:, column_slices()[name]]

    @property
    def ngroups(self) -> int:
        return len(self.rows) // self.m


# --- training ---------------------------------------------------------------------------------
def _tensors(data: QualityData, kind: str, rows=None):
    import torch

    from warpcatch.quality import features

    sel = slice(None) if rows is None else rows
    t = lambda name: torch.as_tensor(np.ascontiguousarray(data.col(name)[sel], np.float32))  # noqa: E731
    x = features(t("obj_pos"), t("obj_quat"), t("obj_linvel"), t("hand_pos"), t("hand_quat"), kind)
    y = t("score")[:, 0]
    return x, y


def train(cfg: QualityConfig, data: QualityData, out, progress: bool = True, log=print) -> dict:
    """Fit the network; write ``out/model.pt`` + manifest (best validation epoch). Returns facts."""
    import torch
    from tqdm import tqdm

    from warpcatch.nets.checkpoint import command_line, git_commit, make_manifest, save_checkpoint
    from warpcatch.quality import make_network

    commit = git_commit()
    t0 = time.time()
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.torch_threads)
    rng = np.random.default_rng(cfg.seed)
    flights = np.unique(data.index[:, 0])
    val_f = rng.choice(flights, size=max(1, int(round(cfg.val_fraction * len(flights)))), replace=False)
    is_val = np.isin(data.index[:, 0], val_f)
    x, y = _tensors(data, cfg.features)
    xt, yt, xv, yv = x[~is_val], y[~is_val], x[is_val], y[is_val]
    if len(xt) < 2:
        raise WarpcatchError("quality: too little training data after the validation split")
    net = make_network(x.shape[1], cfg.hidden, cfg.activation)
    net.in_mean.copy_(xt.mean(0))
    net.in_std.copy_(xt.std(0).clamp_min(1e-6))
    net.out_mean.copy_(yt.mean())
    net.out_std.copy_(yt.std().clamp_min(1e-6))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = math.ceil(len(xt) / cfg.batch_size)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.epochs * steps_per_epoch, eta_min=cfg.lr_final)
    best, best_state, curve = math.inf, None, []
    out = Path(out)
    for ep in tqdm(range(cfg.epochs), desc="train quality", unit="epoch", disable=not progress):
        net.train()
        perm = torch.randperm(len(xt))
        tot = 0.0
        for i in range(0, len(xt), cfg.batch_size):
            b = perm[i:i + cfg.batch_size]
            loss = torch.nn.functional.mse_loss(net(xt[b]), yt[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            tot += float(loss.detach()) * len(b)
        net.eval()
        with torch.no_grad():
            val = float(torch.nn.functional.mse_loss(net(xv), yv))
        curve.append({"epoch": ep + 1, "train_mse": tot / len(xt), "val_mse": val})
        if val < best:
            best = val
            best_state = {k: v.clone() for k, v in net.state_dict().items()}
    net.load_state_dict(best_state)
    wall = time.time() - t0
    facts = {"train_rows": int(len(xt)), "val_rows": int(len(xv)), "best_val_mse": best,
             "best_epoch": int(np.argmin([c["val_mse"] for c in curve]) + 1), "wall_time_s": round(wall, 1),
             "data": str(data.path), "data_rows": len(data), "data_seed": data.header.get("seed"),
             "data_wall_time_s": data.header.get("wall_time_s")}
    manifest = make_manifest(command=command_line(), config=cfg, seed=cfg.seed, steps=cfg.epochs * steps_per_epoch,
                             wall_time_s=round(wall, 1), commit=commit, training=facts,
                             data_header={k: data.header.get(k) for k in ("config", "seed", "commit", "command",
                                                                          "wall_time_s", "reach")})
    out.mkdir(parents=True, exist_ok=True)
    save_checkpoint(out / "model.pt", net, manifest,
                    extra={"kind": KIND, "features": cfg.features, "hidden": list(cfg.hidden),
                           "activation": cfg.activation})
    from warpcatch.io_util import write_text_atomic

    write_text_atomic(out / "curve.csv", "epoch,train_mse,val_mse\n" + "".join(
        f"{c['epoch']},{c['train_mse']:.6g},{c['val_mse']:.6g}\n" for c in curve))
    return facts


# --- evaluation -------------------------------------------------------------------------------
def _ranks(a: np.ndarray) -> np.ndarray:
    """Average ranks along the last axis (ties share their mean rank), as Spearman needs."""
    from scipy.stats import rankdata

    return rankdata(a, axis=-1)


def spearman_rows(pred: np.ndarray, true: np.ndarray) -> np.ndarray:
    """Spearman's rank correlation per row of (G, M) arrays (NaN where a row is constant)."""
    rp, rt = _ranks(pred), _ranks(true)
    rp = rp - rp.mean(-1, keepdims=True)
    rt = rt - rt.mean(-1, keepdims=True)
    den = np.sqrt((rp * rp).sum(-1) * (rt * rt).sum(-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (rp * rt).sum(-1) / np.where(den > 0, den, 1.0), np.nan)


def plane_crossing_choice(obj_pos, obj_vel, t, hand_pos, lead: float) -> np.ndarray:
    """Baseline rule: per group (G, M), the pose ``lead`` s before the object crosses the
    hand's plane (through the hand, normal to the flight's horizontal direction); the last
    pose when it never crosses within the window, the first when it crossed before it."""
    d = obj_vel[:, :, :2].mean(1)
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    s = np.einsum("gmi,gi->gm", obj_pos[:, :, :2] - hand_pos[:, None, :2], d)  # < 0 before the plane
    crossed = s >= 0
    first = np.where(crossed.any(1), np.argmax(crossed, axis=1), s.shape[1] - 1)
    t_cross = t[np.arange(len(t)), first]
    return np.argmin(np.abs(t - (t_cross - lead)[:, None]), axis=1)


def evaluate(scorer, data: QualityData, baseline_lead: float = 0.1) -> dict:
    """The issue's metrics on ``data`` (see the module docstring)."""
    G, M = data.ngroups, data.m
    rs = lambda name: data.col(name).astype(np.float64).reshape(G, M, -1)  # noqa: E731
    true = rs("score")[:, :, 0]
    pred = scorer(rs("obj_pos"), rs("obj_quat"), rs("obj_linvel"), rs("hand_pos")[:, 0], rs("hand_quat")[:, 0])
    pred = np.asarray(pred, np.float64).reshape(G, M)
    best = true.max(1)
    ok = best > 1e-9
    ar = np.arange(G)

    def regret(choice):
        r = true[ar, choice] / np.where(ok, best, 1.0)
        return r[ok]

    rho = spearman_rows(pred, true)
    ch_net = pred.argmax(1)
    ch_close = np.linalg.norm(rs("obj_pos") - rs("hand_pos"), axis=2).argmin(1)
    ch_plane = plane_crossing_choice(rs("obj_pos"), rs("obj_linvel"), rs("t")[:, :, 0], rs("hand_pos")[:, 0],
                                     baseline_lead)

    def summary(choice):
        r = regret(choice)
        return {"true_score_mean": float(true[ar, choice].mean()), "top1_regret_median": float(np.median(r)),
                "top1_regret_mean": float(r.mean()), "picks_best_share": float((choice == true.argmax(1)).mean())}

    per_object = {}
    obj = data.index[::M, 3]
    for i, name in enumerate(data.objects):
        sel = obj == i
        if sel.any():
            per_object[name] = {"groups": int(sel.sum()), "spearman_median": float(np.nanmedian(rho[sel])),
                                "true_score_of_choice_mean": float(true[sel][np.arange(sel.sum()), ch_net[sel]].mean())}
    return {
        "data": str(data.path), "data_seed": data.header.get("seed"), "groups": int(G), "poses_per_group": int(M),
        "spearman_median": float(np.nanmedian(rho)), "spearman_mean": float(np.nanmean(rho)),
        "spearman_undefined_groups": int(np.isnan(rho).sum()),
        "top1_regret_median": float(np.median(regret(ch_net))), "top1_regret_mean": float(regret(ch_net).mean()),
        "mae": float(np.abs(pred - true).mean()), "true_score_mean": float(true.mean()),
        "true_best_score_mean": float(best.mean()),
        "baselines": {"network": summary(ch_net), "closest_to_hand": summary(ch_close),
                      f"plane_crossing_minus_{baseline_lead:g}s": summary(ch_plane)},
        "per_object": per_object,
        "_arrays": {"pred": pred, "true": true, "choice": ch_net},
    }


def measure_speed(scorer, nworld: int = 256, ncand: int = 100, repeats: int = 30) -> dict:
    """ms to score ``ncand`` candidates for each of ``nworld`` worlds in one call, one thread."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        g = torch.Generator().manual_seed(0)
        po = torch.randn(nworld, ncand, 3, generator=g)
        qo = torch.randn(nworld, ncand, 4, generator=g)
        vo = torch.randn(nworld, ncand, 3, generator=g)
        ph = torch.randn(nworld, 1, 3, generator=g)
        qh = torch.randn(nworld, 1, 4, generator=g)
        for _ in range(3):
            scorer.score_tensors(po, qo, vo, ph, qh)
        ts = []
        for _ in range(repeats):
            a = time.perf_counter()
            scorer.score_tensors(po, qo, vo, ph, qh)
            ts.append(time.perf_counter() - a)
    finally:
        torch.set_num_threads(threads)
    return {"median_ms": float(np.median(ts) * 1e3), "p90_ms": float(np.percentile(ts, 90) * 1e3)}


def plot_scores(result: dict, data: QualityData, path, groups: int = 3) -> None:
    """Fig. 7 of the paper, ours: true and predicted scores along flights, the chosen pose marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arr = result["_arrays"]
    M = data.m
    t = data.col("t")[:, 0].reshape(-1, M)
    x = data.col("obj_pos")[:, 0].reshape(-1, M)
    pick = np.linspace(0, data.ngroups - 1, groups).astype(int)
    fig, axes = plt.subplots(1, groups, figsize=(4.2 * groups, 3.4), squeeze=False)
    for ax, g in zip(axes[0], pick):
        ax.plot(t[g], arr["true"][g], "o-", label="eq. 1 (measured)")
        ax.plot(t[g], arr["pred"][g], "s--", label="network")
        c = arr["choice"][g]
        ax.axvline(t[g, c], color="C3", lw=1)
        ax.plot([t[g, c]], [arr["true"][g, c]], "*", color="C3", ms=14, label="chosen")
        ax.set_xlabel("flight time of the pose (s)")
        ax.set_title(f"group {g}: x from {x[g, 0]:.2f} to {x[g, -1]:.2f} m", fontsize=9)
    axes[0, 0].set_ylabel("score")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- CLI ------------------------------------------------------------------------------------
DATA_FLAGS = ("n", "m", "k", "seed", "nworld", "shards", "reach_time", "device")


def add_data_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.configs import add_flags
    from warpcatch.ray_pool import add_ray_argument

    add_flags(p, QualityDataConfig, DATA_FLAGS, prefix="quality data")
    add_ray_argument(p, "flights, start hand poses and rollouts (chunks of --nworld worlds)")
    p.add_argument("--reach", default=None, help=f"reaching policy (default {REACH_CHECKPOINT})")
    p.add_argument("--out", type=Path, default=None, help=f"dataset folder (default {DEFAULT_DATA})")
    p.add_argument("--config", type=Path, default=None, help="TOML file with QualityDataConfig fields (flags win)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _data_config(args, base=None) -> QualityDataConfig:
    from warpcatch.configs import flag_layer, resolve
    from warpcatch.io_util import load_toml

    layers = []
    if getattr(args, "config", None):
        layers.append((str(args.config), load_toml(args.config)))
    layers.append(flag_layer(args, QualityDataConfig, DATA_FLAGS, prefix="quality data"))
    return resolve(QualityDataConfig, base=base, layers=layers)


def make_dataset(cfg: QualityDataConfig, out, reach=None, progress: bool = True, ray: str | None = None) -> dict:
    from warpcatch.nets.checkpoint import _plain, command_line, git_commit
    from warpcatch.sim import check_device

    check_device(cfg.device)
    commit = git_commit()
    data = generate(cfg, reach or REACH_CHECKPOINT, progress=progress, ray=ray)
    meta = {"config": _plain(cfg), "seed": cfg.seed, "command": command_line(), "commit": commit,
            "backend": "local" if ray is None else f"ray ({ray})",
            "wall_time_s": round(data["wall_time_s"], 1), "faulted_rollouts": data["faulted"], "reach": data["reach"]}
    write_data(out, data, meta)
    return data


def data_main(args) -> int:
    from warpcatch.io_util import check_folder_out

    cfg = _data_config(args)
    out = check_folder_out(args.out or DEFAULT_DATA, marker="header.json", kind="quality dataset")
    data = make_dataset(cfg, out, args.reach, progress=not args.quiet, ray=getattr(args, "ray", None))
    s = data["rows"][:, column_slices()["score"]]
    print(f"wrote {out}: {len(data['rows'])} data points ({cfg.n} flights x {cfg.m} poses x {cfg.k} hand poses), "
          f"score mean {float(s.mean()):.3f} (max {float(s.max()):.3f}), {data['faulted']} faulted rollout(s), "
          f"{data['wall_time_s']:.0f} s")
    return 0


def add_train_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.configs import add_flags

    p.description = "Train the catching pose quality network (paper III-B) on a `warpcatch data quality` dataset."
    add_flags(p, QualityConfig, ("features", "epochs", "batch_size", "lr", "seed", "torch_threads"),
              prefix="quality")
    p.add_argument("--data", type=Path, default=DEFAULT_DATA, help=f"dataset folder (default {DEFAULT_DATA})")
    p.add_argument("--out", type=Path, default=Path("runs/quality/model"), help="output folder")
    p.add_argument("--config", type=Path, default=None, help="TOML file with QualityConfig fields (flags win)")
    p.add_argument("--no-eval", action="store_true", help="skip the evaluation at the end")
    p.add_argument("--eval-data", type=Path, default=DEFAULT_EVAL_DATA,
                   help=f"evaluation dataset (default {DEFAULT_EVAL_DATA}; made with seed {EVAL_SEED} if missing)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def train_main(args) -> int:
    from warpcatch.configs import flag_layer, resolve
    from warpcatch.io_util import json_text, keep_outputs, load_toml, prepare_dir

    layers = []
    if args.config:
        layers.append((str(args.config), load_toml(args.config)))
    layers.append(flag_layer(args, QualityConfig, ("features", "epochs", "batch_size", "lr", "seed", "torch_threads"),
                             prefix="quality"))
    cfg = resolve(QualityConfig, layers=layers)
    data = QualityData(args.data)
    out = prepare_dir(args.out)
    facts = train(cfg, data, out, progress=not args.quiet)
    keep_outputs()
    res = {"training": facts}
    if not args.no_eval:
        from warpcatch.nets.checkpoint import update_manifest
        from warpcatch.quality import load_quality

        ev = eval_report(load_quality(out), _eval_data(args.eval_data, progress=not args.quiet))
        update_manifest(out / "model.pt", evaluation=ev)
        res["evaluation"] = ev
    print(json_text(res))
    return 0


def _eval_data(path, progress: bool = True, reach=None) -> QualityData:
    """The evaluation dataset: ``path``, made there with :data:`EVAL_SEED` when missing, but only
    at the default place (:data:`DEFAULT_EVAL_DATA`): a path typed that holds no dataset is a
    one-line error, not a 21,000-rollout job started at a typo."""
    path = Path(path)
    if not (path / "header.json").exists():
        from warpcatch.errors import fail
        from warpcatch.io_util import check_folder_out

        if path.absolute() != DEFAULT_EVAL_DATA.absolute():
            raise fail(path, f"no quality dataset there (make one: warpcatch data quality --n 100 --seed {EVAL_SEED} "
                             f"--out {path})")

        cfg = QualityDataConfig(n=100, seed=EVAL_SEED)
        print(f"making the evaluation dataset {path} ({cfg.n} flights, seed {EVAL_SEED}) ...", flush=True)
        check_folder_out(path, marker="header.json", kind="quality dataset")
        make_dataset(cfg, path, reach, progress=progress)
    return QualityData(path)


def eval_report(scorer, data: QualityData, out=None, speed: bool = True) -> dict:
    """The evaluation's JSON (plus the figure in ``out``)."""
    from warpcatch.quality import QualityScorer

    res = evaluate(scorer, data)
    if out is not None:
        plot_scores(res, data, Path(out) / "quality_scores.png")
        res["figure"] = str(Path(out) / "quality_scores.png")
    del res["_arrays"]
    if speed:
        sp = {"float32": measure_speed(scorer)}
        half = QualityScorer(scorer.net, scorer.kind, scorer.manifest, scorer.path, dtype="bfloat16")
        sp["bfloat16"] = measure_speed(half)
        ev_half = evaluate(half, data)
        sp["bfloat16"]["spearman_median"] = ev_half["spearman_median"]
        sp["bfloat16"]["top1_regret_median"] = ev_half["top1_regret_median"]
        res["speed_256x100"] = sp
        res["score_ms_256x100"] = min(sp["float32"]["median_ms"], sp["bfloat16"]["median_ms"])
        res["score_ms_256x100_dtype"] = min(sp, key=lambda k: sp[k]["median_ms"])
    res["checkpoint"] = str(scorer.path)
    res["features"] = scorer.kind
    return res


def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", default=None, help=f"quality network (default {DEFAULT_CHECKPOINT})")
    p.add_argument("--data", type=Path, default=DEFAULT_EVAL_DATA,
                   help=f"evaluation dataset (default {DEFAULT_EVAL_DATA}, made with seed {EVAL_SEED} if missing)")
    p.add_argument("--out", type=Path, default=None, help="folder for the figure and report.json")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--no-speed", action="store_true", help="skip the speed measurement")


def eval_main(args) -> int:
    from warpcatch.io_util import json_text, prepare_dir
    from warpcatch.quality import load_quality

    scorer = load_quality(args.checkpoint or DEFAULT_CHECKPOINT)
    out = prepare_dir(args.out) if args.out else None
    data = _eval_data(args.data, progress=not args.json)
    res = eval_report(scorer, data, out, speed=not args.no_speed)
    if out is not None:
        write_json_atomic(out / "report.json", res)
    if args.json:
        print(json_text(res, indent=None))
        return 0
    b = res["baselines"]
    print(f"quality network {res['checkpoint']} ({res['features']} features) on {res['groups']} groups of "
          f"{res['poses_per_group']} poses ({res['data']})")
    print(f"  Spearman median {res['spearman_median']:.3f} (goal >= 0.9), top-1 regret median "
          f"{res['top1_regret_median']:.3f} (goal >= 0.95), MAE {res['mae']:.4f}")
    for name, r in b.items():
        print(f"  {name:28s} true score of the choice {r['true_score_mean']:.3f}, regret median "
              f"{r['top1_regret_median']:.3f}, picks the best {r['picks_best_share']:.2f}")
    if "score_ms_256x100" in res:
        print(f"  scoring 256 x 100 candidates on one thread: {res['score_ms_256x100']:.2f} ms "
              f"({res['score_ms_256x100_dtype']})")
    return 0
