"""The object state predictor's network (paper III-A): an LSTM over the last n states, frozen or trained.

Network: one LSTM layer of 100 hidden features and one fully connected hidden layer of 100
(paper III-A), ReLU, a linear output. Input: the last ``window`` states X^o (19 each, layout in
:mod:`warpcatch.states`), as 21 features per step: position relative to the window's
last position (3; flight physics is translation-invariant), the first two columns of the
rotation matrix (6; continuous and blind to the quaternion's sign), linear/angular velocity
and acceleration (12). Output: the next state as 18 *deltas* (``target = "residual"``, the
default): the change of position, orientation (world-frame rotation vector, so q and -q
are the same), velocities and accelerations beyond a constant-acceleration step from the last
state (p + v dt + a dt^2/2, w dt + al dt^2/2, v + a dt, w + al dt, a, al). With
``target = "delta"`` the deltas are plain differences. Inputs and outputs are normalised by
training-set statistics kept as buffers, so they travel in the checkpoint.

``Predictor.rollout(history (B, n, 19), horizon) -> (B, horizon, 19)`` feeds each prediction
back as the newest state of a sliding window, for all worlds at once, at 100 Hz;
``predict_trajectory`` stops once every world's object has passed the robot (x < stop_x).

Two modes (``PredictorConfig.mode``, recorded in the checkpoint; checkpoints from before it
are window models):

* ``window`` (the shipped ``checkpoints/predictor``): the features are relative to the
  window's last position, so every prediction re-runs the LSTM over all n states (10 LSTM
  steps per predicted state);
* ``stream``: the position feature is the displacement p_t - p_(t-1) (the first state of a
  stream uses v dt - a dt^2/2, which is that displacement for finite-difference states), so
  no feature depends on later states and the LSTM state is *carried*: the observed states
  are read once, and each predicted state costs one LSTM step. It is trained the way it is
  used, by teacher forcing on flight sequences of ``seq_len`` states from random starts, a
  prediction after every state, the first ``window`` - 1 (the warm-up) not scored.
  :class:`PredictorStream` (``model.stream(n_worlds)``) carries that state for the catching
  system, batched over worlds: ``observe`` / ``reset`` / ``rollout`` / ``predict_trajectory``
  with per-world masks; its rollout runs the network folded into a few matrices
  (:func:`_fused_weights`) in preallocated buffers, about 20 torch ops per step.
  ``Predictor.rollout`` of a stream model encodes the whole given history, then rolls out.
  ``warpcatch bench predictor`` times it against the shipped window model. The shipped
  stream model (``checkpoints/predictor_stream``) has 64 LSTM and 64 FC features, not the
  paper's 100: with 100 the gate products alone keep its rollout near 10x the window
  model's speed, with 64 it is 14x (``docs/predictor.md``, with its accuracy).

Window ``n = 10`` (0.1 s) by default (ours; the paper leaves n open): the throws reach the
robot about 0.6-0.7 s after release, and the first prediction needs n + 2 poses (two for the
finite differences), so a longer window leaves less of the flight to act on (n = 20: 0.22 s
gone), while n = 5 gives the LSTM too little of the curve to see the drag; see
``warpcatch eval predictor``.

Training, evaluation and the ``warpcatch train|eval|bench predictor`` commands are
:mod:`warpcatch.learn.predictor`; this module imports no trainer.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from warpcatch import geometry_torch as GT
from warpcatch.configs import SEED_MAX, Config, spec
from warpcatch.errors import WarpcatchError, fail
from warpcatch.paths import shipped_checkpoint
from warpcatch.states import DT, STATE_DIM

N_IN = 21
N_OUT = 18
CHECKPOINT_NAME = "predictor.pt"
DEFAULT_CHECKPOINT = shipped_checkpoint("predictor")  # read from the package location, any folder


@dataclasses.dataclass(frozen=True)
class PredictorConfig(Config):
    mode: str = spec("window", choices=("window", "stream"),
                     help="window: the LSTM re-reads the last n states per prediction; stream: its state is carried")
    window: int = spec(10, lo=1, hi=100, help="past states n (0.1 s); stream mode: the unscored warm-up")
    seq_len: int = spec(60, lo=2, hi=10_000, help="stream mode: states per training sequence")
    hidden: int = spec(100, lo=1, hi=4096, help="LSTM features (paper: 100)")
    fc: int = spec(100, lo=1, hi=4096, help="fully connected features (paper: 100)")
    target: str = spec("residual", choices=("residual", "delta"),
                       help="residual: beyond a constant-acceleration step; delta: plain differences")
    epochs: int = spec(30, lo=1, hi=10_000, help="max epochs")
    batch_size: int = spec(512, lo=1, hi=1_000_000)
    lr: float = spec(1e-3, lo=0.0, lo_open=True, hi=1.0)
    weight_decay: float = spec(0.0, lo=0.0)
    grad_clip: float = spec(1.0, lo=0.0, lo_open=True)
    patience: int = spec(5, lo=1, help="epochs without a better test loss before stopping")
    max_batches_per_epoch: int = spec(0, lo=0, help="0: every training window once per epoch")
    test_windows: int = spec(50000, lo=1, help="test windows per early-stopping evaluation (random, fixed)")
    seed: int = spec(0, lo=0, hi=SEED_MAX)
    stop_x: float = spec(-0.3, lo=-5.0, hi=5.0, help="m: the object has passed the robot")
    max_horizon: int = spec(100, lo=1, hi=10_000, help="records (1 s)")


def _torch():
    return torch


# --- the network --------------------------------------------------------------------------
class Predictor(torch.nn.Module):
    """LSTM(100) -> FC(100) -> linear; see the module docstring."""

    def __init__(self, cfg: PredictorConfig = PredictorConfig()):
        torch = _torch()
        nn = torch.nn
        super().__init__()
        if cfg.target not in ("residual", "delta"):
            raise WarpcatchError(f"unknown predictor target {cfg.target!r} (residual or delta)")
        if cfg.window < 1:
            raise WarpcatchError("predictor window must be >= 1")
        if cfg.mode not in ("window", "stream"):
            raise WarpcatchError(f"unknown predictor mode {cfg.mode!r} (window or stream)")
        self.cfg = cfg
        self.lstm = nn.LSTM(N_IN, cfg.hidden, num_layers=1, batch_first=True)
        self.fc = nn.Linear(cfg.hidden, cfg.fc)
        self.out = nn.Linear(cfg.fc, N_OUT)
        self.register_buffer("in_mean", torch.zeros(N_IN))
        self.register_buffer("in_std", torch.ones(N_IN))
        self.register_buffer("out_mean", torch.zeros(N_OUT))
        self.register_buffer("out_std", torch.ones(N_OUT))

    @property
    def window(self) -> int:
        return self.cfg.window

    @property
    def mode(self) -> str:
        return self.cfg.mode

    # representation
    def features(self, states, prev_pos=None):
        """Per-step features (B, T, 21) of states (B, T, 19).

        Window mode: position relative to the window's last one. Stream mode: the displacement
        p_t - p_{t-1}, which does not depend on later states, so the LSTM state can be carried;
        the first step's previous position is ``prev_pos`` (B, 3), or, without it,
        p - (v dt - a dt^2/2) (exact for the finite-difference states of a flight)."""
        torch = _torch()
        if self.cfg.mode == "window":
            p = states[..., 0:3] - states[..., -1:, 0:3]
        else:
            p = states[..., 0:3]
            if prev_pos is None:
                prev_pos = p[:, 0] - (states[:, 0, 7:10] * DT - 0.5 * DT**2 * states[:, 0, 13:16])
            p = p - torch.cat([prev_pos[:, None], p[:, :-1]], 1)
        return torch.cat([p, GT.quat_to_r6(states[..., 3:7]), states[..., 7:19]], -1)

    def _base(self, last):
        """Constant-acceleration step from ``last`` (B, 19): (p, rotvec, v, w, a, al)."""
        p, v, w, a, al = last[:, 0:3], last[:, 7:10], last[:, 10:13], last[:, 13:16], last[:, 16:19]
        if self.cfg.target == "delta":
            return p, 0.0 * w, v, w, a, al
        return p + v * DT + 0.5 * a * DT**2, w * DT + 0.5 * al * DT**2, v + a * DT, w + al * DT, a, al

    def encode(self, last, nxt):
        """The (un-normalised) target deltas (B, 18) that take ``last`` to ``nxt``."""
        torch = _torch()
        pb, rb, vb, wb, ab, alb = self._base(last)
        r = GT.quat_to_rotvec(GT.quat_mul(nxt[:, 3:7], GT.quat_conj(last[:, 3:7])))
        return torch.cat([nxt[:, 0:3] - pb, r - rb, nxt[:, 7:10] - vb, nxt[:, 10:13] - wb,
                          nxt[:, 13:16] - ab, nxt[:, 16:19] - alb], -1)

    def decode(self, last, d):
        """Apply deltas (B, 18) to ``last`` (B, 19) -> next state (B, 19)."""
        torch = _torch()
        pb, rb, vb, wb, ab, alb = self._base(last)
        q = GT.quat_mul(GT.rotvec_to_quat(rb + d[:, 3:6]), last[:, 3:7])
        q = q / q.norm(dim=-1, keepdim=True)
        return torch.cat([pb + d[:, 0:3], q, vb + d[:, 6:9], wb + d[:, 9:12], ab + d[:, 12:15],
                          alb + d[:, 15:18]], -1)

    def forward(self, states):
        """Normalised deltas (B, 18) for windows ``states`` (B, n, 19) (stream mode: whole
        histories from a zero LSTM state)."""
        if self.cfg.mode == "stream":
            return self.sequence(states)[0][:, -1]
        x = (self.features(states) - self.in_mean) / self.in_std
        h, _ = self.lstm(x)
        return self.out(_torch().relu(self.fc(h[:, -1])))

    def sequence(self, states, hc=None, prev_pos=None):
        """Stream mode: normalised deltas (B, T, 18) predicting the state after each of
        ``states`` (B, T, 19), and the LSTM state (h, c) after the last one; ``hc`` and
        ``prev_pos`` carry on from earlier states (None: a fresh stream)."""
        if self.cfg.mode != "stream":
            raise WarpcatchError("Predictor.sequence needs a stream-mode predictor")
        x = (self.features(states, prev_pos) - self.in_mean) / self.in_std
        h, hc = self.lstm(x, hc)
        return self.out(_torch().relu(self.fc(h))), hc

    def step(self, states):
        """Next state (B, 19) after windows (B, n, 19) (stream mode: after whole histories,
        recomputed from scratch; :meth:`stream` carries the state instead)."""
        d = self.forward(states) * self.out_std + self.out_mean
        return self.decode(states[:, -1], d)

    def _cached(self, name: str, make):
        """``make(self)``, kept until a parameter or buffer changes (training steps,
        ``load_state_dict``, ``set_normalization``, ``.to``)."""
        key = tuple((t.data_ptr(), t._version) for t in (*self.parameters(), *self.buffers()))
        caches = self.__dict__.setdefault("_weight_caches", {})
        cache = caches.get(name)
        if cache is None or cache[0] != key:
            with _torch().no_grad():
                cache = (key, make(self))
            caches[name] = cache
        return cache[1]

    def fused_weights(self) -> dict:
        """The network folded for streaming (:func:`_fused_weights`), cached."""
        return self._cached("fused", _fused_weights)

    def fused_weights_numpy(self) -> dict:
        """:meth:`fused_weights` as float32 numpy arrays on the CPU (the compiled loop's), cached."""
        return self._cached("fused_np", lambda m: {k: v.detach().cpu().contiguous().numpy()
                                                   for k, v in m.fused_weights().items()})

    def lstm_weights(self) -> dict:
        """The LSTM cell as the compiled observe loop reads it (``rollout_compiled.stream_observe``),
        unfolded, so it reads states as exactly as ``nn.LSTM`` does: the input normalisation, the
        input and recurrent weights transposed, the summed biases (torch's gate order i, f, g, o).
        Float32 on the CPU, cached."""
        def make(m):
            f32 = {"in_mean": m.in_mean, "in_std": m.in_std, "w_ih_t": m.lstm.weight_ih_l0.T,
                   "w_hh_t": m.lstm.weight_hh_l0.T, "b": m.lstm.bias_ih_l0 + m.lstm.bias_hh_l0}
            return {k: v.detach().to("cpu", _torch().float32).contiguous().numpy() for k, v in f32.items()}

        return self._cached("lstm", make)

    def stream(self, n_worlds: int, backend: str = "auto") -> PredictorStream:
        """A carried LSTM state for ``n_worlds`` worlds (stream mode); see :class:`PredictorStream`."""
        return PredictorStream(self, n_worlds, backend=backend)

    def _as_tensor(self, history):
        torch = _torch()
        is_np = not isinstance(history, torch.Tensor)
        h = torch.as_tensor(np.asarray(history, np.float32) if is_np else history, dtype=torch.float32,
                            device=self.in_mean.device)
        if h.ndim != 3 or h.shape[-1] != STATE_DIM:
            raise WarpcatchError(f"predictor history must be (B, n, {STATE_DIM}), got {tuple(h.shape)}")
        if h.shape[1] < self.window:
            raise WarpcatchError(f"predictor needs {self.window} past states, got {h.shape[1]}")
        return (h if self.cfg.mode == "stream" else h[:, -self.window:]), is_np

    def rollout(self, history, horizon: int):
        """Predicted states (B, horizon, 19) at 100 Hz after ``history`` (B, >= n, 19).

        Accepts a torch tensor (returns one) or a numpy array (returns float64 numpy)."""
        torch = _torch()
        h, is_np = self._as_tensor(history)
        if self.cfg.mode == "stream":
            st = self.stream(len(h))
            st.observe(h)
            traj = st.rollout(int(horizon))
            return traj.cpu().double().numpy() if is_np else traj
        out = []
        with torch.inference_mode():
            for _ in range(int(horizon)):
                nxt = self.step(h)
                out.append(nxt)
                h = torch.cat([h[:, 1:], nxt[:, None]], 1)
        traj = torch.stack(out, 1) if out else h[:, :0]
        return traj.cpu().double().numpy() if is_np else traj

    def predict_trajectory(self, history, max_horizon: int | None = None, stop_x: float | None = None):
        """Roll out until every object has passed the robot (x < stop_x) or ``max_horizon``.

        Returns (trajectory (B, H, 19), valid (B, H) bool): valid up to and including each
        world's first state past the robot."""
        torch = _torch()
        max_horizon = self.cfg.max_horizon if max_horizon is None else max_horizon
        stop_x = self.cfg.stop_x if stop_x is None else stop_x
        h, is_np = self._as_tensor(history)
        if self.cfg.mode == "stream":
            st = self.stream(len(h))
            st.observe(h)
            traj, ok = st.predict_trajectory(max_horizon, stop_x)
            return (traj.cpu().double().numpy(), ok.cpu().numpy()) if is_np else (traj, ok)
        out, valid = [], []
        alive = torch.ones(len(h), dtype=torch.bool, device=h.device)
        with torch.inference_mode():
            for _ in range(int(max_horizon)):
                nxt = self.step(h)
                out.append(nxt)
                valid.append(alive.clone())
                alive &= nxt[:, 0] >= stop_x
                h = torch.cat([h[:, 1:], nxt[:, None]], 1)
                if not alive.any():
                    break
        traj, ok = torch.stack(out, 1), torch.stack(valid, 1)
        if is_np:
            return traj.cpu().double().numpy(), ok.cpu().numpy()
        return traj, ok

    def set_normalization(self, in_mean, in_std, out_mean, out_std) -> None:
        torch = _torch()
        for name, v in (("in_mean", in_mean), ("in_std", in_std), ("out_mean", out_mean), ("out_std", out_std)):
            getattr(self, name).copy_(torch.as_tensor(v, dtype=torch.float32))

    # checkpoints
    def save(self, path, manifest: dict) -> Path:
        from warpcatch.nets.checkpoint import save_checkpoint

        return save_checkpoint(path, self, manifest,
                               extra={"kind": "predictor", "config": dataclasses.asdict(self.cfg)})

    @classmethod
    def load(cls, path=DEFAULT_CHECKPOINT, map_location="cpu") -> Predictor:
        from warpcatch.nets.checkpoint import load_checkpoint, load_state_into

        ck = load_checkpoint(path, default_name=CHECKPOINT_NAME, map_location=map_location)
        if ck.extra.get("kind") != "predictor":
            raise fail(ck.path, f"not a predictor checkpoint (kind {ck.extra.get('kind')!r})")
        # checkpoints from before the stream mode are window models
        cfg = _config_from_dict({"mode": "window"} | dict(ck.extra.get("config", {})), ck.path)
        model = cls(cfg)
        load_state_into(model, ck.state_dict, ck.path)
        model.eval()
        model.manifest = ck.manifest
        model.checkpoint_path = ck.path
        return model


def _config_from_dict(d: dict, path=None) -> PredictorConfig:
    from warpcatch.configs import from_dict

    return from_dict(PredictorConfig, d, source=str(path) if path else "")


# --- the streaming predictor --------------------------------------------------------------
def _fused_weights(model: Predictor) -> dict:
    """The stream-mode network folded into a few matrices (float64 algebra, float32 result).

    One rollout step from the LSTM state (h, c) after state s, in z's layout (25 numbers:
    p 0:3 | q 3:7 | u 7:10 | v, w, a, al 10:22 | displacement 22:25, u being half the
    rotation increment):

    * y = relu(h @ W_fc + b_fc);
    * z' = [y | z[0:22]] @ W_z + b_z: the output layer, its de-normalisation and the residual
      base in one product (z's quaternion and u rows are zero), giving the next state but its
      quaternion, u and the displacement to the next position (the stream feature, computed
      without cancelling two positions);
    * q' = (cos|u|, u sin|u| / |u|) (x) q through the product tensor ``C`` (16, 4);
    * r6 = (q' q'^T) @ R, the rotation-matrix columns (quadratic in q', :func:`_r6_quadratic`);
    * gates = [z'[10:25] | r6 | h] @ W_x + b_g: the input normalisation, the features and the
      input weights folded, the gates reordered i, f, o, g with the g rows doubled (see
      :func:`_stream_rollout`).
    """
    torch = _torch()
    f64 = torch.float64
    H, cfg = model.cfg.hidden, model.cfg
    w_ih = model.lstm.weight_ih_l0.detach().to(f64)
    w_hh = model.lstm.weight_hh_l0.detach().to(f64)
    b = (model.lstm.bias_ih_l0 + model.lstm.bias_hh_l0).detach().to(f64)
    in_mean, in_std = model.in_mean.to(f64), model.in_std.to(f64)
    w_in = w_ih / in_std  # (4H, 21): acts on raw features
    b_gates = b - w_in @ in_mean
    # gates i, f, g, o (torch's order) -> i, f, o, 2g: one sigmoid for all (tanh x = 2 sigmoid(2x) - 1)
    order = torch.cat([torch.arange(0, 2 * H), torch.arange(3 * H, 4 * H), torch.arange(2 * H, 3 * H)])
    scale = torch.ones(4 * H, 1, dtype=f64)
    scale[3 * H :] = 2.0
    w_in = w_in[order] * scale
    w_hh = w_hh[order] * scale
    b_gates = b_gates[order] * scale[:, 0]
    # the output layer, its de-normalisation and the residual base -> z (see the docstring)
    out_w = model.out.weight.detach().to(f64) * model.out_std.to(f64)[:, None]  # (18, FC)
    out_b = model.out.bias.detach().to(f64) * model.out_std.to(f64) + model.out_mean.to(f64)
    half = torch.ones(18, dtype=f64)
    half[3:6] = 0.5  # u = r / 2
    out_w, out_b = out_w * half[:, None], out_b * half
    cols = [0, 1, 2, 7, 8, 9] + list(range(10, 22))  # dp, dr/2, dv, dw, da, dal -> z
    W_z = torch.zeros(cfg.fc + 22, 25, dtype=f64)  # acts on [y | z_prev[0:22]]
    b_z = torch.zeros(25, dtype=f64)
    W_z[: cfg.fc, cols] = out_w.T
    b_z[cols] = out_b
    W_z[: cfg.fc, 22:25] = out_w[0:3].T  # the displacement gets the position delta too
    b_z[22:25] = out_b[0:3]
    M = W_z[cfg.fc :]  # (22, 25): the previous state's part, in z's layout
    eye3 = torch.eye(3, dtype=f64)
    for k in (0, 10, 13, 16, 19):  # p, v, w, a, al carried over
        M[k : k + 3, k : k + 3] = eye3
    if cfg.target == "residual":
        M[10:13, 0:3] = DT * eye3  # p + v dt + a dt^2/2
        M[16:19, 0:3] = 0.5 * DT**2 * eye3
        M[16:19, 10:13] = DT * eye3  # v + a dt
        M[19:22, 13:16] = DT * eye3  # w + al dt
        M[13:16, 7:10] = 0.5 * DT * eye3  # half the rotation w dt + al dt^2/2
        M[19:22, 7:10] = 0.25 * DT**2 * eye3
        M[10:13, 22:25] = DT * eye3  # displacement v dt + a dt^2/2
        M[16:19, 22:25] = 0.5 * DT**2 * eye3
    # products of basis quaternions: C[i*4+j] = e_i (x) e_j; r6 = (q q^T) @ R (unit q)
    e = torch.eye(4, dtype=f64)
    C = GT.quat_mul(e[:, None, :].expand(4, 4, 4), e[None, :, :].expand(4, 4, 4)).reshape(16, 4)
    # acts on [v, w, a, al | displacement | r6 | h] = z[10:25], then the rest of the slot
    W_x = torch.cat([w_in[:, 9:21].T, w_in[:, 0:3].T, w_in[:, 3:9].T, w_hh.T], 0)
    fused = {"W_x": W_x, "b_g": b_gates, "W_fc": model.fc.weight.detach().to(f64).T,
             "b_fc": model.fc.bias.detach().to(f64), "W_z": W_z, "b_z": b_z, "C": C, "R": _r6_quadratic().to(f64)}
    f32 = {k: v.to(torch.float32).contiguous() for k, v in fused.items()}
    return {k: v.to(model.in_mean.device) for k, v in f32.items()}


def _r6_quadratic():
    """R (16, 6) with quat_to_r6(q) = (q q^T).reshape(16) @ R for unit q (w^2 + x^2 + y^2 + z^2 = 1)."""
    torch = _torch()
    # quat_to_mat's entries written as quadratic forms; the "1 - 2(..)" diagonal uses |q| = 1
    R = torch.zeros(4, 4, 6, dtype=torch.float64)
    w, x, y, z = range(4)

    def put(col, terms):
        for coef, i, j in terms:
            R[i, j, col] += coef

    put(0, [(1, w, w), (1, x, x), (-1, y, y), (-1, z, z)])  # m00
    put(1, [(2, x, y), (2, w, z)])  # m10
    put(2, [(2, x, z), (-2, w, y)])  # m20
    put(3, [(2, x, y), (-2, w, z)])  # m01
    put(4, [(1, w, w), (-1, x, x), (1, y, y), (-1, z, z)])  # m11
    put(5, [(2, y, z), (2, w, x)])  # m21
    return R.reshape(16, 6)


def _workspace(ws: dict[str, torch.Tensor], n: int, horizon: int, width: int, Hn: int, like: torch.Tensor) -> None:
    """Grow the rollout buffers in ``ws`` to ``n`` worlds and ``horizon`` steps. They are kept
    between rollouts: freshly allocated memory costs a page fault per 4 KiB on first touch."""
    P = ws.get("P")
    if P is None or P.shape[1] < n or P.shape[0] < horizon + 1:
        rows = max(n, P.shape[1] if P is not None else 0)
        steps = max(horizon + 1, P.shape[0] if P is not None else 0)
        kw = {"dtype": like.dtype, "device": like.device}
        ws.update(P=torch.zeros(steps, rows, width, **kw), c=torch.zeros(rows, Hn, **kw),
                  t=torch.zeros(rows, Hn, **kw), gates=torch.zeros(rows, 4 * Hn, **kw), dq=torch.zeros(rows, 4, **kw),
                  valid=torch.ones(rows, steps - 1, dtype=torch.bool, device=like.device))


def _rollout_loop(W_x: torch.Tensor, b_g: torch.Tensor, W_fc: torch.Tensor, b_fc: torch.Tensor, W_z: torch.Tensor,
                  b_z: torch.Tensor, C: torch.Tensor, R: torch.Tensor, P: torch.Tensor, cb: torch.Tensor,
                  tb: torch.Tensor, gates: torch.Tensor, dq: torch.Tensor, valid: torch.Tensor, horizon: int,
                  stop_x: float, stop: bool) -> int:
    """The rollout's steps in the buffers (see :func:`_stream_rollout`); returns the steps made."""
    Hn, F = W_fc.shape[0], W_fc.shape[1]
    B = P.shape[1]
    i, f, o, g = gates[:, :Hn], gates[:, Hn : 2 * Hn], gates[:, 2 * Hn : 3 * Hn], gates[:, 3 * Hn :]
    alive = valid[:, 0].clone()
    for k in range(horizon):
        Pk, Pn = P[k], P[k + 1]
        torch.addmm(b_fc, Pn[:, F + 31 :], W_fc, out=Pk[:, :F]).relu_()
        z = Pn[:, F : F + 25]
        torch.addmm(b_z, Pk[:, : F + 22], W_z, out=z)
        u = z[:, 7:10]
        ang = torch.linalg.vector_norm(u, dim=1, keepdim=True)
        torch.cos(ang, out=dq[:, 0:1])
        torch.mul(u, ang.sin().div_(ang.clamp_min_(1e-12)), out=dq[:, 1:4])
        qn = z[:, 3:7]
        torch.mm((dq.unsqueeze(2) * Pk[:, F + 3 : F + 7].unsqueeze(1)).view(B, 16), C, out=qn)
        if stop:
            valid[:, k] = alive
            alive = alive & (z[:, 0] >= stop_x)
            if not bool(alive.any()):
                return k + 1
        if k + 1 == horizon:
            break
        torch.mm((qn.unsqueeze(2) * qn.unsqueeze(1)).view(B, 16), R, out=Pn[:, F + 25 : F + 31])
        torch.addmm(b_g, Pn[:, F + 10 :], W_x, out=gates).sigmoid_()
        cb.mul_(f).addcmul_(i, g, value=2.0).sub_(i)
        torch.mul(o, torch.tanh(cb, out=tb), out=P[k + 2, :, F + 31 :])
    return horizon


_LOOP = {"fn": None}


def _loop_fn():
    """:func:`_rollout_loop` compiled by TorchScript where it can be (less per-op overhead),
    else the plain function."""
    if _LOOP["fn"] is None:
        import warnings

        fn = _rollout_loop
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                fn = torch.jit.script(_rollout_loop)
        except Exception:  # TorchScript is optional: any failure keeps the plain loop
            fn = _rollout_loop
        _LOOP["fn"] = fn
    return _LOOP["fn"]


def _stream_rollout(W: dict[str, torch.Tensor], ws: dict[str, torch.Tensor], h: torch.Tensor, c: torch.Tensor,
                    s: torch.Tensor, horizon: int, stop_x: float, stop: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """``horizon`` predicted states (B, horizon, 19) from the LSTM state (h, c) after state s.

    With ``stop``: ends early once every object has passed x < stop_x; the second result is
    then the valid mask (B, H) (valid up to and including the first state past stop_x).

    About 20 torch ops a step and no copies (see :func:`_fused_weights`). Slot k of the
    buffer P (B rows each) is [y_k | z_k | r6_k | h_(k-1)]: the ops write their results
    in place, so the next state is one product with [y_k | z_k[0:22]] and the gates one with
    [z_(k+1)[10:25] | r6_(k+1) | h_k]. The gates are ordered i, f, o, g with the g rows doubled,
    so one sigmoid serves all four (tanh x = 2 sigmoid(2x) - 1). The quaternion is normalised
    once at the end (each step's rotation is a unit quaternion), and the positions are summed
    from the displacements there (in float64; inside the loop only the stop test reads them)."""
    Hn, F, B = W["W_fc"].shape[0], W["W_fc"].shape[1], s.shape[0]
    _workspace(ws, B, horizon, F + 31 + Hn, Hn, s)
    P, cb = ws["P"][: horizon + 1, :B], ws["c"][:B]
    P[0, :, F : F + 7] = s[:, 0:7]
    P[0, :, F + 10 : F + 22] = s[:, 7:19]
    P[1, :, F + 31 :] = h
    cb.copy_(c)
    valid = ws["valid"][:B, :horizon]
    valid.fill_(True)
    steps = _loop_fn()(W["W_x"], W["b_g"], W["W_fc"], W["b_fc"], W["W_z"], W["b_z"], W["C"], W["R"], P, cb, ws["t"][:B],
                       ws["gates"][:B], ws["dq"][:B], valid, horizon, float(stop_x), bool(stop))
    z = P[1 : steps + 1, :, F : F + 25].transpose(0, 1)
    out = torch.cat([z[..., 0:7], z[..., 10:22]], -1)
    out[..., 3:7] /= torch.linalg.vector_norm(out[..., 3:7], dim=-1, keepdim=True)
    # positions as the last observed one plus the summed displacements, in float64: the same
    # numbers, without float32's rounding of a metres-sized position at every step
    out[..., 0:3] = (s[:, None, 0:3].double() + z[..., 22:25].double().cumsum(1)).to(out.dtype)
    return out, valid[:, :steps].clone()


def _observe_step(W: dict[str, torch.Tensor], s: torch.Tensor, prev_pos: torch.Tensor, h: torch.Tensor,
                  c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The LSTM state (h, c) after reading state s (B, 19), whose previous position is
    ``prev_pos`` (B, 3), with the folded weights of :func:`_fused_weights`."""
    B, Hn = s.shape[0], h.shape[1]
    X = torch.empty(B, 21 + Hn, dtype=s.dtype, device=s.device)  # [v, w, a, al | displacement | r6 | h]
    X[:, 0:12] = s[:, 7:19]
    torch.sub(s[:, 0:3], prev_pos, out=X[:, 12:15])
    q = s[:, 3:7]
    torch.mm((q.unsqueeze(2) * q.unsqueeze(1)).view(B, 16), W["R"], out=X[:, 15:21])
    X[:, 21:] = h
    gates = torch.addmm(W["b_g"], X, W["W_x"]).sigmoid_()
    i, f, o, g = gates[:, :Hn], gates[:, Hn : 2 * Hn], gates[:, 2 * Hn : 3 * Hn], gates[:, 3 * Hn :]
    c = (f * c).addcmul_(i, g, value=2.0).sub_(i)
    return o * c.tanh(), c


class PredictorStream:
    """The carried LSTM state of a stream-mode :class:`Predictor` for ``n_worlds`` worlds.

    The catching system feeds each world's newest observed state once (:meth:`observe`, one
    LSTM step) and predicts from a copy of the carried state (:meth:`rollout`,
    :meth:`predict_trajectory`: one LSTM step per predicted state), all worlds at once::

        stream = model.stream(n_worlds)
        stream.reset(done)                  # worlds whose episode restarted
        stream.observe(states, mask)        # (B, 19) or (B, T, 19); only the masked worlds advance
        traj = stream.rollout(50, mask)     # (B, 50, 19); the carried state is unchanged

    ``count`` is the number of states each world has observed since its reset; ``ready``
    says where it reached the model's ``window`` (the warm-up the model was trained with;
    earlier predictions are allowed but were never scored). The network runs folded into a
    few matrices (:meth:`Predictor.fused_weights`, refolded when the model changes). Inputs
    may be numpy or torch (on the model's device); results are float32 torch tensors, rows
    of worlds outside a rollout's mask NaN.

    ``backend`` picks the rollout's loop: ``torch`` (TorchScript, batched products), ``compiled``
    (:mod:`warpcatch.nets.rollout_compiled`, numba: a few worlds without per-op overhead), or
    ``auto`` (the default: compiled for at most ``rollout_compiled.MAX_WORLDS`` worlds on the CPU
    when numba is installed, else torch). Both give the same states to float32 rounding."""

    BACKENDS = ("auto", "torch", "compiled")

    def __init__(self, model: Predictor, n_worlds: int, backend: str = "auto"):
        torch = _torch()
        if model.cfg.mode != "stream":
            raise WarpcatchError("a predictor stream needs a stream-mode predictor (this one re-reads windows)")
        if int(n_worlds) < 1:
            raise WarpcatchError(f"a predictor stream needs n_worlds >= 1, got {n_worlds}")
        self.model = model
        self.n_worlds = int(n_worlds)
        dev = model.in_mean.device
        self.device = dev
        self._ws: dict = {}  # rollout buffers, kept between rollouts (see _workspace)
        H = model.cfg.hidden
        self.h = torch.zeros(self.n_worlds, H, device=dev)
        self.c = torch.zeros(self.n_worlds, H, device=dev)
        self.last = torch.zeros(self.n_worlds, STATE_DIM, device=dev)
        self.last[:, 3] = 1.0
        self.count = torch.zeros(self.n_worlds, dtype=torch.int64, device=dev)
        self.backend = backend
        # frozen: the compiled loops' weights are copied once, at their first use, and never
        # checked again (a running controller's; :meth:`Predictor._cached` otherwise walks every
        # parameter on each call to see whether training changed one). The torch loop reads the
        # live model in any case.
        self.frozen = False
        self._frozen_weights: dict = {}

    def _weights(self, name: str) -> dict:
        """``fused_weights_numpy`` or ``lstm_weights`` of the model (taken once when frozen)."""
        if not self.frozen:
            return getattr(self.model, name)()
        if name not in self._frozen_weights:  # copies: the cached arrays may share the model's buffers
            self._frozen_weights[name] = {k: np.array(v, copy=True) for k, v in getattr(self.model, name)().items()}
        return self._frozen_weights[name]

    @property
    def backend(self) -> str:
        """The rollout's loop (class docstring); setting it is checked."""
        return self._backend

    @backend.setter
    def backend(self, backend: str) -> None:
        from warpcatch.nets import rollout_compiled

        if backend not in self.BACKENDS:
            raise WarpcatchError(f"predictor stream backend {backend!r}: expected one of {', '.join(self.BACKENDS)}")
        if backend == "compiled" and not rollout_compiled.available():
            raise WarpcatchError("predictor stream backend 'compiled' needs numba (pip install numba)")
        if backend == "compiled" and self.device.type != "cpu":
            raise WarpcatchError(f"predictor stream backend 'compiled' runs on the CPU, the model is on {self.device}")
        self._backend = backend

    def _uses_compiled(self, worlds: int) -> bool:
        from warpcatch.nets import rollout_compiled

        if self.backend == "auto":
            return rollout_compiled.available() and self.device.type == "cpu" and worlds <= rollout_compiled.MAX_WORLDS
        return self.backend == "compiled"

    def _rollout(self, h, c, last, horizon: int, stop_x: float, stop: bool):
        if self._uses_compiled(h.shape[0]):
            from warpcatch.nets.rollout_compiled import stream_rollout

            return stream_rollout(self._weights("fused_weights_numpy"), h, c, last, horizon, stop_x, stop)
        return _stream_rollout(self._w, self._ws, h, c, last, horizon, stop_x, stop)

    @property
    def _w(self) -> dict:
        return self.model.fused_weights()

    @property
    def ready(self):
        return self.count >= self.model.window

    def ready_numpy(self) -> np.ndarray:
        """:attr:`ready` as a numpy bool array (on the CPU through a view of the counts: no torch op)."""
        if self.device.type == "cpu":
            return self.count.numpy() >= self.model.window
        return self.ready.cpu().numpy()

    def _mask(self, mask):
        """Indices of the selected worlds (None: all) as a long tensor, or None for all."""
        torch = _torch()
        if mask is None:
            return None
        m = torch.as_tensor(mask, device=self.device)
        if m.dtype != torch.bool or m.shape != (self.n_worlds,):
            raise WarpcatchError(f"stream mask must be bool ({self.n_worlds},), got {m.dtype} {tuple(m.shape)}")
        if bool(m.all()):
            return None
        return m.nonzero().squeeze(1)

    def reset(self, mask=None) -> None:
        """Forget the history of the masked worlds (None: all)."""
        idx = self._mask(mask)
        sel = slice(None) if idx is None else idx
        self.h[sel] = 0.0
        self.c[sel] = 0.0
        self.last[sel] = 0.0
        self.last[sel, 3] = 1.0
        self.count[sel] = 0

    def observe(self, states, mask=None) -> None:
        """Feed the newest observed state(s) of the masked worlds (None: all): (B, 19), or
        (B, T, 19) for T states in order. Rows of unmasked worlds are ignored."""
        torch = _torch()
        if not isinstance(states, torch.Tensor) and self.device.type == "cpu" and self._uses_compiled(self.n_worlds):
            return self._observe_numpy(states, mask)
        x = torch.as_tensor(np.asarray(states, np.float32) if not isinstance(states, torch.Tensor) else states,
                            dtype=torch.float32, device=self.device)
        if x.ndim == 2:
            x = x[:, None]
        if x.ndim != 3 or x.shape[0] != self.n_worlds or x.shape[2] != STATE_DIM:
            raise WarpcatchError(f"stream states must be ({self.n_worlds}, {STATE_DIM}) or ({self.n_worlds}, T, "
                                 f"{STATE_DIM}), got {tuple(x.shape)}")
        if x.shape[1] == 0:
            return
        idx = self._mask(mask)
        sel = slice(None) if idx is None else idx
        if idx is not None and len(idx) == 0:
            return
        x, h, c, last, n = x[sel], self.h[sel], self.c[sel], self.last[sel], self.count[sel]
        fresh = (n == 0)[:, None]
        first = x[:, 0]
        prev = torch.where(fresh, first[:, 0:3] - (first[:, 7:10] * DT - 0.5 * DT**2 * first[:, 13:16]), last[:, 0:3])
        m = self.model
        with torch.inference_mode():
            if self._uses_compiled(x.shape[0]):  # a few worlds: the folded weights' steps, compiled
                from warpcatch.nets.rollout_compiled import stream_observe

                h, c = stream_observe(self._weights("lstm_weights"), x, prev, h, c)
            elif x.shape[1] == 1:  # one LSTM step with the folded weights
                h, c = _observe_step(self._w, x[:, 0], prev, h, c)
            else:
                f = (m.features(x, prev) - m.in_mean) / m.in_std
                _, (h, c) = m.lstm(f, (h[None], c[None]))
                h, c = h[0], c[0]
        self.h[sel] = h
        self.c[sel] = c
        self.last[sel] = x[:, -1]
        self.count[sel] = n + x.shape[1]

    def _observe_numpy(self, states, mask) -> None:
        """:meth:`observe` for numpy input and the compiled loop: the carried state updated in
        place through numpy views of its tensors, without torch's per-op overhead."""
        from warpcatch.nets.rollout_compiled import observe_into

        n = self.n_worlds
        x = np.asarray(states, np.float32)
        if x.ndim == 2:
            x = x[:, None]
        if x.ndim != 3 or x.shape[0] != n or x.shape[2] != STATE_DIM:
            raise WarpcatchError(f"stream states must be ({n}, {STATE_DIM}) or ({n}, T, {STATE_DIM}), got {x.shape}")
        if x.shape[1] == 0:
            return
        if mask is None:
            sel = np.arange(n)
        else:
            m = np.asarray(mask)
            if m.dtype != bool or m.shape != (n,):
                raise WarpcatchError(f"stream mask must be bool ({n},), got {m.dtype} {m.shape}")
            sel = np.flatnonzero(m)
            if sel.size == 0:
                return
        h, c, last, count = (t.numpy() for t in (self.h, self.c, self.last, self.count))
        xs = np.ascontiguousarray(x[sel])
        first = xs[:, 0]
        start = first[:, 0:3] - (first[:, 7:10] * DT - 0.5 * DT**2 * first[:, 13:16])  # a fresh world's (features)
        prev = np.where((count[sel] == 0)[:, None], start, last[sel, 0:3]).astype(np.float32)
        hs, cs = h[sel], c[sel]  # copies
        observe_into(self._weights("lstm_weights"), xs, prev, hs, cs)
        h[sel], c[sel], last[sel] = hs, cs, xs[:, -1]
        count[sel] += x.shape[1]

    def _predict(self, horizon: int, mask, stop_x: float, stop: bool):
        torch = _torch()
        idx = self._mask(mask)
        horizon = int(horizon)
        if horizon < 0:
            raise WarpcatchError(f"rollout horizon must be >= 0, got {horizon}")
        if idx is not None and len(idx) == 0 or horizon == 0:
            return (torch.full((self.n_worlds, 0, STATE_DIM), float("nan"), device=self.device),
                    torch.zeros(self.n_worlds, 0, dtype=torch.bool, device=self.device))
        with torch.inference_mode():
            if idx is None:
                return self._rollout(self.h, self.c, self.last, horizon, stop_x, stop)
            h, c, last = self.h[idx], self.c[idx], self.last[idx]
            traj, ok = self._rollout(h, c, last, horizon, stop_x, stop)
            full = torch.full((self.n_worlds,) + tuple(traj.shape[1:]), float("nan"), device=self.device)
            full[idx] = traj
            valid = torch.zeros((self.n_worlds, traj.shape[1]), dtype=torch.bool, device=self.device)
            valid[idx] = ok
            return full, valid

    def rollout(self, horizon: int, mask=None):
        """Predicted states (B, horizon, 19) at 100 Hz after each world's last observed state,
        for the masked worlds (None: all; other rows NaN). The carried state is not changed."""
        return self._predict(horizon, mask, 0.0, False)[0]

    def predict_trajectory(self, max_horizon: int | None = None, stop_x: float | None = None, mask=None):
        """Roll out until every (masked) object has passed the robot (x < stop_x) or ``max_horizon``.

        Returns (trajectory (B, H, 19), valid (B, H) bool) as :meth:`Predictor.predict_trajectory`;
        unmasked worlds are never valid."""
        cfg = self.model.cfg
        return self._predict(cfg.max_horizon if max_horizon is None else max_horizon, mask,
                             cfg.stop_x if stop_x is None else float(stop_x), True)
