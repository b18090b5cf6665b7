"""Flight datasets for the object state predictor (paper III-A, IV-A) and ``warpcatch data``.

Recording
---------
``warpcatch data flights`` throws objects (``ThrowConfig().sample``) in the batched MuJoCo Warp
simulator (object + floor, no robot: gravity and the linear/angular damping of the scene) and
records the object pose at 100 Hz (``ESTIMATOR_HZ``: ``ESTIMATOR_DECIMATION`` physics steps
per record). A flight ends at the first record with the object past the robot
(x < ``stop_x`` = -0.3 m, that record kept), before the first record whose height is less
than the object's bounding radius plus ``floor_clearance`` (2 cm: it may touch the floor within
the next record; that record dropped) or at ``max_time`` (1.5 s). A flight is free flight only:
no record is ever taken after a contact.

The state vector X^o (19 numbers, ``STATE_*`` slices below)::

    position (3) | quaternion w,x,y,z (4) | linear vel (3) | angular vel (3, world frame)
    | linear acc (3) | angular acc (3, world frame)

Velocities and accelerations are *numerical differentials of the recorded 100 Hz poses*, as
the paper says, and causal (they use only the current and the two previous poses, so the
running system can compute the same state online with :func:`finite_difference_states`):

* v_t = (3 p_t - 4 p_{t-1} + p_{t-2}) / (2 dt)      (2nd-order backward; exact on a parabola)
* a_t = (p_t - 2 p_{t-1} + p_{t-2}) / dt^2
* w_t = (4 log(q_t q_{t-1}^*) - log(q_t q_{t-2}^*)) / (2 dt)   (same stencil on SO(3))
* al_t = (log(q_t q_{t-1}^*) - log(q_{t-1} q_{t-2}^*)) / dt^2

so a flight's first state is at its third pose. The quaternion sign is made continuous along
each flight (the first one has w >= 0). The predictor and the baselines use these
finite-difference velocities; the simulator's own velocities are stored beside them
(``sim_linvel``, ``sim_angvel``, world frame) for reference and checks only.

Format (``FORMAT_VERSION`` 1): a folder with

* ``header.json``: format, format_version, dt, columns, counts, objects, config, seed, ...
* ``records.npy``: float32 (n_records, 26): t | state (19) | sim_linvel (3) | sim_angvel (3)
* ``index.npy``: int64 (n_flights, 4): offset, length, object id, split (0 train, 1 test)

``records.npy`` is memory-mapped (:class:`FlightDataset` reads lazily). The folder is
written beside its destination and renamed onto it, so a crash leaves no half dataset.
The 90/10 train/test split is by flight.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import datetime
import json
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import mujoco
import numpy as np

from warpcatch import config as C
from warpcatch.configs import SEED_MAX, Config, spec
from warpcatch.errors import WarpcatchError, fail
from warpcatch.geometry import quat_conj, quat_rotate
from warpcatch.io_util import load_toml, write_json_atomic
from warpcatch.states import DT, STATE_DIM, finite_difference_states

FORMAT = "warpcatch-flights"
FORMAT_VERSION = 1
COLUMNS = {"t": [0, 1], "state": [1, 20], "sim_linvel": [20, 23], "sim_angvel": [23, 26]}
NCOL = 26
SPLIT_NAMES = ("train", "test")
FLIGHT_NCONMAX, FLIGHT_NJMAX = 64, 256  # contact and constraint rows per world (see simulate_flights)


# --- configuration --------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class FlightsConfig(Config):
    # at most 100 x the paper's 10,000 flights: ~1.6 GB of records (our bound, so a typo does
    # not ask for terabytes)
    n: int = spec(10000, lo=1, hi=1_000_000, help="number of flights (paper IV-A: 10,000)")
    objects: str = spec("train", choices=("train", "test", "family", "all"),
                        help="catalog split of the thrown objects (all: train + test)")
    nworld: int = spec(512, lo=1, hi=65536, help="worlds simulated at once")
    seed: int = spec(0, lo=0, hi=SEED_MAX, help="random seed")
    device: str = spec("cpu", help="Warp device")
    test_fraction: float = spec(0.1, lo=0.0, hi=1.0, hi_open=True, help="share of flights held out (paper: 10 %)")
    stop_x: float = spec(-0.3, lo=-5.0, hi=5.0, help="m: the object has passed the robot")
    floor_clearance: float = spec(0.02, lo=0.0, hi=1.0, help="m above the bounding radius: about to hit the floor")
    max_time: float = spec(1.5, lo=0.0, lo_open=True, hi=10.0, help="s")
    throw: C.ThrowConfig = spec(default_factory=C.ThrowConfig)


def default_out(objects: str) -> Path:
    return Path("runs") / "flights" / objects


# --- the simulator path -------------------------------------------------------------------
def object_names(objects: str) -> list[str]:
    from warpcatch.assets.objects import load_catalog

    names = load_catalog().select(objects)
    if not names:
        raise WarpcatchError(f"the object catalog has no '{objects}' objects")
    return names


def scene_flight_model(name: str):
    """(MjModel, qpos address of the object's free joint): the real scene, robot off."""
    from warpcatch.assets.scene import build_scene

    scene = build_scene([name], robot=False, object_contacts=True)
    return scene.mjm, scene.object_qpos


# ---- DEVELOPMENT / TEST HELPER: a minimal object + floor model without the catalog --------
DEV_OBJECTS = {"dev_ball": ("sphere", "0.035"), "dev_cylinder": ("cylinder", "0.03 0.08")}


def dev_flight_model(name: str):
    """A minimal object+floor MJCF (``DEV_OBJECTS``) with the scene's damping convention.

    For tests and development only; ``warpcatch data flights`` always uses the real scene."""
    import mujoco

    gtype, size = DEV_OBJECTS[name]
    xml = f"""<mujoco><option timestep="{C.PHYSICS_DT!r}" gravity="{' '.join(map(repr, C.GRAVITY))}"
      integrator="implicitfast"/><worldbody><geom name="floor" type="plane" size="6 6 .1"/>
      <body name="object" pos="2.75 -0.5 0.8"><freejoint name="object_free"/>
      <geom type="{gtype}" size="{size}" mass="{C.OBJECT_MASS!r}"/></body></worldbody></mujoco>"""
    mjm = mujoco.MjModel.from_xml_string(xml)
    b = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, "object")
    mjm.dof_damping[0:3] = C.OBJECT_MASS * C.LINEAR_DAMPING_RATE
    mjm.dof_damping[3:6] = float(np.mean(mjm.body_inertia[b])) * C.ANGULAR_DAMPING_RATE
    return mjm, 0


# ---------------------------------------------------------------------------------------------


def simulate_flights(mjm, qadr: int, throws: dict, cfg: FlightsConfig, progress=None,
                     stats: dict | None = None, nworld: int | None = None) -> list[np.ndarray]:
    """Fly ``len(throws['pos'])`` throws of one model, ``nworld`` (default ``cfg.nworld``, at
    most the number of throws) at a time.

    Returns per flight a float64 array (T, 14): t, pos (3), quat (4), sim linvel (3),
    sim angvel (3, world frame), already cut at the flight's end. ``stats["solver_limit_records"]``
    counts the records (of live flights) in whose physics steps the constraint solver stopped
    at its iteration limit (mujoco_warp would print a line for each; here they are counted).
    A contact buffer overflow is an error (the trajectory would be silently wrong)."""
    import mujoco_warp as mjw
    import warp as wp

    import warpcatch.sim  # noqa: F401  (quiets Warp's per-module log)

    n = len(throws["pos"])
    out: list[np.ndarray] = []
    nworld = int(nworld) if nworld is not None else max(1, min(cfg.nworld, n))
    per_record = C.ESTIMATOR_DECIMATION
    max_records = int(round(cfg.max_time * C.ESTIMATOR_HZ)) + 1
    joints = [j for j in range(mjm.njnt) if int(mjm.jnt_qposadr[j]) == qadr]
    if not joints:
        raise WarpcatchError("flight model: no free joint at the given qpos address")
    dadr, body = int(mjm.jnt_dofadr[joints[0]]), int(mjm.jnt_bodyid[joints[0]])
    # the object's bounding radius (every geom but the floor plane belongs to it)
    obj_geoms = [g for g in range(mjm.ngeom) if mjm.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE]
    floor_z = float(max(mjm.geom_rbound[obj_geoms])) + cfg.floor_clearance
    from warpcatch.sim import state_kernels as K
    from warpcatch.sim.simulator import BUFFER_OVERFLOWS, SOLVER_LIMITS, drop_object_damping

    stats = stats if stats is not None else {}
    stats.setdefault("solver_limit_records", 0)
    with wp.ScopedDevice(cfg.device):
        m = mjw.put_model(mjm)
        m.opt.warn_overflow = int(BUFFER_OVERFLOWS)  # solver limits are counted, not printed
        # contact buffers: a flight is contact-free, but a world whose flight has ended keeps
        # falling and may rest on the floor; a mesh object's convex parts (up to 8) then
        # overflow the defaults, which is an error below
        d = mjw.make_data(mjm, nworld=nworld, nconmax=FLIGHT_NCONMAX, njmax=FLIGHT_NJMAX)
        # the object's drag exactly as the simulator runs it (per principal axis), not joint damping
        drop_object_damping(m, dadr)
        drag = {"variant_in": wp.zeros(nworld, dtype=wp.int32),
                "variant_mass_in": wp.array([float(mjm.body_mass[body])], dtype=wp.float32),
                "variant_inertial_in": wp.array(np.concatenate([mjm.body_ipos[body], mjm.body_iquat[body],
                                                                mjm.body_inertia[body]])[None].astype(np.float32),
                                                dtype=wp.float32),
                "obj_body": body, "obj_qadr": qadr, "obj_dadr": dadr, "object_gravity": wp.vec3(0.0, 0.0, 0.0),
                "linear_rate": float(C.LINEAR_DAMPING_RATE), "angular_rate": float(C.ANGULAR_DAMPING_RATE),
                "qpos_in": d.qpos, "qvel_in": d.qvel, "xfrc_applied_out": d.xfrc_applied}
        for b0 in range(0, n, nworld):
            idx = np.arange(b0, min(b0 + nworld, n))
            pad = np.concatenate([idx, np.full(nworld - len(idx), idx[-1])])
            qpos = np.tile(mjm.qpos0, (nworld, 1))
            qvel = np.zeros((nworld, mjm.nv))
            quat = throws["quat"][pad]
            qpos[:, qadr : qadr + 3] = throws["pos"][pad]
            qpos[:, qadr + 3 : qadr + 7] = quat
            qvel[:, dadr : dadr + 3] = throws["linvel"][pad]
            # free-joint angular velocity is in the body frame
            qvel[:, dadr + 3 : dadr + 6] = quat_rotate(quat_conj(quat), throws["angvel"][pad])
            mjw.reset_data(m, d)
            d.qpos.assign(qpos.astype(np.float32))
            d.qvel.assign(qvel.astype(np.float32))
            rec = np.zeros((max_records, nworld, 14))
            length = np.full(nworld, max_records)
            alive = np.ones(nworld, bool)
            for k in range(max_records):
                if k > 0:
                    for _ in range(per_record):
                        K.launch_object_forces(**drag)
                        mjw.step(m, d)
                if k > 0:
                    over = d.overflow.numpy()
                    if (over & BUFFER_OVERFLOWS).any():
                        raise WarpcatchError("flight simulation: contact buffer overflow (raise nconmax)")
                    stats["solver_limit_records"] += int((alive & ((over & SOLVER_LIMITS) != 0)).sum())
                    d.overflow.zero_()
                qp = d.qpos.numpy()[:, qadr : qadr + 7].astype(float)
                qv = d.qvel.numpy()[:, dadr : dadr + 6].astype(float)
                if not np.isfinite(qp).all() or not np.isfinite(qv).all():
                    raise WarpcatchError("flight simulation produced a non-finite state")
                rec[k, :, 0] = k * DT
                rec[k, :, 1:8] = qp
                rec[k, :, 8:11] = qv[:, :3]
                rec[k, :, 11:14] = quat_rotate(qp[:, 3:7], qv[:, 3:6])
                below = alive & (qp[:, 2] < floor_z)
                length[below] = k  # this record dropped
                alive &= ~below
                past = alive & (qp[:, 0] < cfg.stop_x)
                length[past] = k + 1  # this record kept
                alive &= ~past
                if not alive.any():
                    break
            for w in range(len(idx)):
                out.append(rec[: length[w], w].copy())
            if progress is not None:
                progress.update(len(idx))
    return out


def flight_rows(raw: np.ndarray) -> np.ndarray:
    """One flight's raw records (T, 14) -> dataset rows (T-2, 26)."""
    t = raw[:, 0]
    states = finite_difference_states(raw[:, 1:4], raw[:, 4:8], DT)
    return np.concatenate([t[2:, None], states, raw[2:, 8:11], raw[2:, 11:14]], axis=1)


def flight_chunks(obj: np.ndarray, nobjects: int, nworld: int) -> list[tuple[int, np.ndarray, int]]:
    """The batches of a recording, ``(object id, flight numbers, worlds)``: per object (in the
    catalog's order) its flights in blocks of ``min(nworld, its flights)`` worlds, as
    :func:`simulate_flights` batches them in a local run. A Ray run (``--ray``) makes each
    block one task; a flight's throw is drawn before the split, so it does not depend on it."""
    out = []
    for oid in range(nobjects):
        sel = np.flatnonzero(obj == oid)
        if len(sel) == 0:
            continue
        nw = max(1, min(int(nworld), len(sel)))
        out += [(oid, sel[b0:b0 + nw], nw) for b0 in range(0, len(sel), nw)]
    return out


class FlightWorker:
    """Flies blocks of throws (:func:`flight_chunks`), keeping each object's model: the Ray
    actor of ``data flights --ray`` (plain constructor arguments; ``model_factory`` as in
    :func:`record_flights`)."""

    def __init__(self, model_factory: Callable | None = None):
        self.model_factory = model_factory or scene_flight_model
        self.models: dict = {}

    def fly(self, cfg: FlightsConfig, name: str, throws: dict, nworld: int) -> dict:
        """``{"raw": per flight (T, 14), "solver_limit_records": n}`` (:func:`simulate_flights`)."""
        if name not in self.models:
            self.models[name] = self.model_factory(name)
        mjm, qadr = self.models[name]
        stats = {"solver_limit_records": 0}
        raw = simulate_flights(mjm, qadr, throws, cfg, stats=stats, nworld=nworld)
        return {"raw": raw, **stats}


def record_flights(cfg: FlightsConfig, model_factory: Callable | None = None,
                   names: Sequence[str] | None = None, show_progress: bool = True, ray: str | None = None,
                   pool=None) -> dict:
    """Simulate ``cfg.n`` flights; returns ``{"records", "index", "objects"}`` arrays.

    ``model_factory(name) -> (MjModel, qpos address)`` defaults to the real scene (on Ray: a
    module-level function, so the workers can import it). ``ray`` (an address or "auto") flies
    the batches of :func:`flight_chunks` as Ray tasks on :class:`FlightWorker` actors, or
    ``pool`` (a :class:`~warpcatch.ray_pool.RayPool` of actors with a ``fly`` method) runs
    them; the arrays equal the local run's."""
    from tqdm import tqdm

    names = list(names) if names is not None else object_names(cfg.objects)
    rng = np.random.default_rng(cfg.seed)
    throws = cfg.throw.sample(rng, cfg.n)
    obj = rng.integers(0, len(names), size=cfg.n)
    split = np.zeros(cfg.n, np.int64)
    ntest = int(round(cfg.test_fraction * cfg.n))
    split[rng.permutation(cfg.n)[:ntest]] = 1
    rows: list = [None] * cfg.n
    stats: dict = {"solver_limit_records": 0}

    def keep(i, name, raw):
        if len(raw) < 3:
            raise WarpcatchError(f"flight {i} ({name}) is shorter than 3 records")
        rows[i] = flight_rows(raw)

    with contextlib.ExitStack() as stack:
        if ray is not None and pool is None:  # connected and the workers started before the bar shows
            from warpcatch.ray_pool import RayPool, ray_session

            runtime_env = stack.enter_context(ray_session(ray))
            chunks = flight_chunks(obj, len(names), cfg.nworld)
            pool = stack.enter_context(RayPool(FlightWorker, {"model_factory": model_factory}, ntasks=len(chunks),
                                               runtime_env=runtime_env))
        bar = stack.enter_context(tqdm(total=cfg.n, desc="data flights", unit="flight", disable=not show_progress))
        if pool is None:
            model_factory = model_factory or scene_flight_model
            for oid, name in enumerate(names):
                sel = np.flatnonzero(obj == oid)
                if len(sel) == 0:
                    continue
                mjm, qadr = model_factory(name)
                sub = {k: v[sel] for k, v in throws.items()}
                for i, raw in zip(sel, simulate_flights(mjm, qadr, sub, cfg, progress=bar, stats=stats)):
                    keep(i, name, raw)
        else:
            chunks = flight_chunks(obj, len(names), cfg.nworld)
            tasks = [(c, (cfg, names[oid], {k: v[sel] for k, v in throws.items()}, nw))
                     for c, (oid, sel, nw) in enumerate(chunks)]
            got = pool.run("fly", tasks, progress=lambda key, res: bar.update(len(res["raw"])))
            for c, (oid, sel, _) in enumerate(chunks):  # keyed by chunk: each flight once
                stats["solver_limit_records"] += got[c]["solver_limit_records"]
                for i, raw in zip(sel, got[c]["raw"], strict=True):
                    keep(i, names[oid], raw)
    lengths = np.asarray([len(r) for r in rows], np.int64)
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    index = np.stack([offsets, lengths, obj.astype(np.int64), split], axis=1)
    records = np.concatenate(rows, axis=0).astype(np.float32)
    return {"records": records, "index": index, "objects": list(names), **stats}


# --- the file format ------------------------------------------------------------------------
def write_dataset(out, records: np.ndarray, index: np.ndarray, objects: Sequence[str], *,
                  meta: dict | None = None) -> Path:
    """Write a dataset folder atomically (build beside ``out``, then rename onto it)."""
    out = Path(out)
    records = np.ascontiguousarray(records, np.float32)
    index = np.ascontiguousarray(index, np.int64)
    _check_arrays(out, records, index, len(objects))
    from warpcatch.io_util import replace_folder_atomic

    def build(tmp: Path) -> None:
        np.save(tmp / "records.npy", records)
        np.save(tmp / "index.npy", index)
        header = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "dt": DT,
            "columns": COLUMNS,
            "state_layout": {"pos": [0, 3], "quat_wxyz": [3, 7], "linvel": [7, 10], "angvel": [10, 13],
                             "linacc": [13, 16], "angacc": [16, 19]},
            "velocities": "finite differences of the 100 Hz poses (see warpcatch/learn/flights.py); "
                          "sim_linvel/sim_angvel are the simulator's, world frame",
            "n_flights": int(len(index)),
            "n_records": int(len(records)),
            "objects": list(objects),
            "splits": list(SPLIT_NAMES),
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        }
        header.update(meta or {})
        write_json_atomic(tmp / "header.json", header)

    return replace_folder_atomic(out, build, marker="header.json", kind="flights dataset")


def _check_arrays(path, records, index, nobjects):
    if records.ndim != 2 or records.shape[1] != NCOL:
        raise fail(path, f"records have shape {records.shape}, expected (n, {NCOL})")
    if index.ndim != 2 or index.shape[1] != 4:
        raise fail(path, f"index has shape {index.shape}, expected (n_flights, 4)")
    if len(index) == 0:
        raise fail(path, "dataset has no flights")
    off, ln, obj, spl = index.T
    if (ln < 1).any() or off[0] != 0 or (off[1:] != (off + ln)[:-1]).any() or off[-1] + ln[-1] != len(records):
        raise fail(path, "flight offsets/lengths do not tile the records")
    if (obj < 0).any() or (obj >= nobjects).any():
        raise fail(path, "flight object id out of range")
    if not np.isin(spl, [0, 1]).all():
        raise fail(path, "flight split must be 0 (train) or 1 (test)")


class FlightDataset:
    """A flights dataset folder, read lazily (``records.npy`` is memory-mapped).

    ``split`` selects the flights of the 90/10 split ("train", "test") or all (None).
    ``len(ds)`` is the number of selected flights; ``ds[i]`` the states (T, 19) of flight i."""

    def __init__(self, path, split: str | None = None):
        path = Path(path)
        if path.name == "header.json":
            path = path.parent
        self.path = path
        hp = path / "header.json"
        if not path.exists():
            raise fail(path, "no such flights dataset (record one with `warpcatch data flights`)")
        if not hp.is_file():
            raise fail(path, "not a flights dataset (no header.json)")
        try:
            self.header = json.loads(hp.read_text())
        except (OSError, ValueError) as e:
            raise fail(hp, f"corrupt header ({e})") from None
        if not isinstance(self.header, dict) or self.header.get("format") != FORMAT:
            raise fail(hp, f"not a {FORMAT} header")
        v = self.header.get("format_version")
        if v != FORMAT_VERSION:
            raise fail(hp, f"format_version {v!r}; this build reads version {FORMAT_VERSION}")
        try:
            self.records = np.load(path / "records.npy", mmap_mode="r")
            self._index_all = np.load(path / "index.npy")
        except (OSError, ValueError, EOFError) as e:
            raise fail(path, f"corrupt dataset arrays ({e})") from None
        self.objects = list(self.header.get("objects", []))
        if self.records.dtype != np.float32:
            raise fail(path / "records.npy", f"dtype {self.records.dtype}, expected float32")
        if len(self.records) != self.header.get("n_records") or len(self._index_all) != self.header.get("n_flights"):
            raise fail(path, "arrays do not match the header's counts (truncated or mixed files)")
        _check_arrays(path, self.records, self._index_all, len(self.objects))
        if split is not None and split not in SPLIT_NAMES:
            raise WarpcatchError(f"unknown flight split {split!r}; valid: {', '.join(SPLIT_NAMES)}")
        self.split = split
        sel = (np.ones(len(self._index_all), bool) if split is None
               else self._index_all[:, 3] == SPLIT_NAMES.index(split))
        self.flight_ids = np.flatnonzero(sel)
        self.index = self._index_all[sel]

    # flights
    def __len__(self) -> int:
        return len(self.index)

    def subset(self, split: str | None) -> FlightDataset:
        return FlightDataset(self.path, split)

    def _rows(self, i):
        off, ln = self.index[i, 0], self.index[i, 1]
        return self.records[off : off + ln]

    def __getitem__(self, i) -> np.ndarray:
        return np.asarray(self._rows(i)[:, 1:20])

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in range(len(self)):
            yield self[i]

    def times(self, i) -> np.ndarray:
        return np.asarray(self._rows(i)[:, 0])

    def object_name(self, i) -> str:
        return self.objects[int(self.index[i, 2])]

    @property
    def n_records(self) -> int:
        return int(self.index[:, 1].sum())

    def states(self) -> np.ndarray:
        """All records' states (n_records of the whole file, 19) in memory; use with
        :meth:`window_starts`, whose row numbers index this array."""
        return np.ascontiguousarray(self.records[:, 1:20])

    def row_ends(self) -> np.ndarray:
        """For every record of the whole file (rows of :meth:`states`), the row just past the
        end of its flight."""
        off, ln = self._index_all[:, 0], self._index_all[:, 1]
        return np.repeat(off + ln, ln).astype(np.int64)

    # windows
    def window_starts(self, n: int, horizon: int = 1, stride: int = 1) -> np.ndarray:
        """Row numbers r (into :meth:`states`) such that rows r .. r+n+horizon-1 lie in one
        selected flight: the window is rows r..r+n-1, its future r+n..r+n+horizon-1."""
        starts = []
        for off, ln in self.index[:, :2]:
            m = ln - n - horizon + 1
            if m > 0:
                starts.append(off + np.arange(0, m, stride))
        return np.concatenate(starts).astype(np.int64) if starts else np.zeros(0, np.int64)

    def windows(self, n: int, horizon: int = 1, batch_size: int = 1024, shuffle: bool = False,
                seed: int = 0, stride: int = 1) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Yield batches (history (B, n, 19), future (B, horizon, 19)) float32."""
        starts = self.window_starts(n, horizon, stride)
        if shuffle:
            starts = np.random.default_rng(seed).permutation(starts)
        states = self.records
        k = np.arange(n + horizon)
        for b in range(0, len(starts), batch_size):
            rows = starts[b : b + batch_size, None] + k
            w = np.asarray(states[rows.ravel()][:, 1:20]).reshape(len(rows), n + horizon, STATE_DIM)
            yield w[:, :n], w[:, n:]


# --- the command --------------------------------------------------------------------------
FLAGS = ("n", "objects", "seed", "nworld", "device")


def add_data_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``warpcatch data flights`` (the ``data`` command is :mod:`warpcatch.learn.data`)."""
    from warpcatch.assets.objects import add_catalog_argument
    from warpcatch.configs import add_flags
    from warpcatch.ray_pool import add_ray_argument

    add_flags(p, FlightsConfig, FLAGS, prefix="flights")
    add_catalog_argument(p)
    add_ray_argument(p, "batches of flights (one per object and --nworld worlds)")
    p.add_argument("--out", type=Path, default=None, help="dataset folder (default runs/flights/OBJECTS)")
    p.add_argument("--config", type=Path, default=None, help="TOML file with FlightsConfig fields (flags win)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def config_from_args(args) -> FlightsConfig:
    """Defaults < ``--config`` TOML < flags (one-line errors naming the file or the flag)."""
    from warpcatch.configs import flag_layer, resolve

    layers = []
    if getattr(args, "config", None):
        layers.append((str(args.config), load_toml(args.config)))
    layers.append(flag_layer(args, FlightsConfig, FLAGS, prefix="flights"))
    return resolve(FlightsConfig, layers=layers)


def check_dataset_out(out) -> Path:
    """Before recording: ``out`` can become a dataset (its folder writable, not another kind of folder)."""
    from warpcatch.io_util import check_folder_out

    return check_folder_out(out, marker="header.json", kind="flights dataset")


def data_main(args) -> int:
    from warpcatch.nets.checkpoint import _plain, command_line, git_commit

    cfg = config_from_args(args)
    from warpcatch.sim import check_device

    check_device(cfg.device)
    out = check_dataset_out(args.out or default_out(cfg.objects))  # before the work, not after it
    t0 = time.time()
    ray = getattr(args, "ray", None)
    data = record_flights(cfg, show_progress=not args.quiet, ray=ray)
    meta = {"config": _plain(cfg), "seed": cfg.seed, "object_set": cfg.objects, "command": command_line(),
            "backend": "local" if ray is None else f"ray ({ray})",
            "commit": git_commit(), "wall_time_s": round(time.time() - t0, 2),
            "solver_limit_records": data["solver_limit_records"]}
    write_dataset(out, data["records"], data["index"], data["objects"], meta=meta)
    idx = data["index"]
    print(f"wrote {out}: {len(idx)} flights ({int((idx[:, 3] == 0).sum())} train, "
          f"{int((idx[:, 3] == 1).sum())} test), {len(data['records'])} records, "
          f"objects {', '.join(data['objects'])}, {time.time() - t0:.1f} s; "
          f"solver at its iteration limit in {data['solver_limit_records']} record(s)")
    return 0

