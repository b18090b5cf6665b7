"""The catching pose quality network for acting (paper III-B): features, network, frozen scorer.

Given the current hand pose and candidate object poses on a predicted trajectory, the network
scores how well the hand can reach and catch the object at each; the system catches at the
best. The paper's input is ``[p^o, q^o, p^h, q^h]`` (object and hand position and quaternion);
the score it learns is eq. 1 (:func:`warpcatch.equations.catch_pose_score`) measured after a
fixed period of reaching (:mod:`warpcatch.learn.quality` makes the data and trains it).

Here "the hand's position" p^h is the *grasp centre*: the open hand's key-point median (a fixed
point of the palm, the reaching task's tool point), so that p^h = p^o is the object in the
hand; q^h is the palm site's orientation.

Feature sets (:data:`FEATURE_SETS`; which one a checkpoint uses is in its manifest):

* ``paper``: p^o (3), q^o (4), p^h (3), q^h (4) = 14, quaternions made canonical (w >= 0),
  since q and -q are the same rotation.
* ``ours`` (default): the paper's 14, then p^o - p^h (3), both rotation matrices row-major
  (9 + 9: continuous where the canonical quaternion's sign flips, as the reaching task found),
  and the object's linear velocity v (3), because eq. 1's third factor depends on v, which
  poses alone do not give: 38 floats. Measured against ``paper`` in ``docs/quality.md``.

:class:`QualityScorer` scores (n worlds x m candidates) in one batched call
(``scorer(obj_pos, obj_quat, obj_vel, hand_pos, hand_quat) -> (n, m)``); it is what the
catching system runs at 100 Hz. It imports torch, never a trainer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warpcatch.errors import WarpcatchError, fail
from warpcatch.paths import shipped_checkpoint

FEATURE_SETS = {"paper": 14, "ours": 38}
# QualityScorer(backend="auto") scores in numpy up to this many candidates a call, in torch above.
# Ours, measured 2026-12-22 on the shipped network, one thread, ms a call (torch, numpy): 60
# candidates (a one-world controller's tick) 0.33, 0.16; 256: 0.44, 0.34; 1024: 0.76, 1.05;
# 30,000 (a training batch) 30.2, 38.9. Numpy saves torch's per-op dispatch, torch's products win
# on large batches.
NUMPY_MAX_ROWS = 512
MODEL_NAME = "model.pt"
DEFAULT_CHECKPOINT = shipped_checkpoint("quality")
KIND = "quality-net"


def _canonical(q):
    """Quaternions with w >= 0 (torch or numpy)."""
    sign = (q[..., :1] < 0) * -2.0 + 1.0
    return q * sign


def features(obj_pos, obj_quat, obj_vel, hand_pos, hand_quat, kind: str = "ours"):
    """The network input for candidates (..., 3/4) against hand poses broadcast to them.

    torch tensors in, torch tensor out (float32, (..., FEATURE_SETS[kind])); see the module
    docstring for the layout.
    """
    import torch

    from warpcatch.geometry_torch import quat_to_mat

    if kind not in FEATURE_SETS:
        raise WarpcatchError(f"quality features must be one of {', '.join(FEATURE_SETS)}, not {kind!r}")
    shape = torch.broadcast_shapes(obj_pos.shape[:-1], hand_pos.shape[:-1])
    po = obj_pos.expand(*shape, 3)
    qo = _canonical(obj_quat / obj_quat.norm(dim=-1, keepdim=True).clamp_min(1e-12)).expand(*shape, 4)
    ph = hand_pos.expand(*shape, 3)
    qh = _canonical(hand_quat / hand_quat.norm(dim=-1, keepdim=True).clamp_min(1e-12)).expand(*shape, 4)
    parts = [po, qo, ph, qh]
    if kind == "ours":
        parts += [po - ph, quat_to_mat(qo).reshape(*shape, 9), quat_to_mat(qh).reshape(*shape, 9),
                  obj_vel.expand(*shape, 3)]
    return torch.cat(parts, dim=-1).float()


def features_numpy(obj_pos, obj_quat, obj_vel, hand_pos, hand_quat, kind: str = "ours") -> np.ndarray:
    """:func:`features` in float32 numpy (the same layout and operations)."""
    from warpcatch.geometry import quat_to_mat

    if kind not in FEATURE_SETS:
        raise WarpcatchError(f"quality features must be one of {', '.join(FEATURE_SETS)}, not {kind!r}")
    f32 = lambda a: np.asarray(a, np.float32)  # noqa: E731
    po, qo, vo, ph, qh = f32(obj_pos), f32(obj_quat), f32(obj_vel), f32(hand_pos), f32(hand_quat)
    shape = np.broadcast_shapes(po.shape[:-1], ph.shape[:-1])
    unit = lambda q: _canonical(q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), np.float32(1e-12)))  # noqa: E731
    qo, qh = np.broadcast_to(unit(qo), shape + (4,)), np.broadcast_to(unit(qh), shape + (4,))
    po, ph = np.broadcast_to(po, shape + (3,)), np.broadcast_to(ph, shape + (3,))
    parts = [po, qo, ph, qh]
    if kind == "ours":
        parts += [po - ph, quat_to_mat(qo).reshape(*shape, 9), quat_to_mat(qh).reshape(*shape, 9),
                  np.broadcast_to(vo, shape + (3,))]
    return np.concatenate([np.asarray(p, np.float32) for p in parts], axis=-1)


def _torch_module():
    import torch

    class QualityNet(torch.nn.Module):
        """Normalised features -> fully connected hidden layers (paper: 2 x 100) -> one score."""

        def __init__(self, in_dim: int, hidden=(100, 100), activation: str = "relu"):
            super().__init__()
            acts = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh, "elu": torch.nn.ELU}
            if activation not in acts:
                raise WarpcatchError(f"quality activation must be one of {', '.join(acts)}, not {activation!r}")
            layers, d = [], in_dim
            for h in hidden:
                layers += [torch.nn.Linear(d, int(h)), acts[activation]()]
                d = int(h)
            layers.append(torch.nn.Linear(d, 1))
            self.net = torch.nn.Sequential(*layers)
            self.register_buffer("in_mean", torch.zeros(in_dim))
            self.register_buffer("in_std", torch.ones(in_dim))
            self.register_buffer("out_mean", torch.zeros(()))
            self.register_buffer("out_std", torch.ones(()))

        def forward(self, x):
            z = (x - self.in_mean) / self.in_std
            return self.net(z).squeeze(-1) * self.out_std + self.out_mean

    return QualityNet


def make_network(in_dim: int, hidden=(100, 100), activation: str = "relu"):
    return _torch_module()(in_dim, hidden, activation)


class QualityScorer:
    """A trained quality network as a batched callable (see the module docstring).

    ``dtype``: "float32" (default) or "bfloat16" (faster on CPUs with bf16 units; its ranking
    accuracy against float32 is measured by ``warpcatch eval quality``).
    """

    def __init__(self, net, kind: str, manifest: dict, path: Path, dtype: str = "float32", backend: str = "torch"):
        import torch

        self.net = net.eval()
        self.kind = kind
        self.manifest = manifest
        self.path = path
        self.dtype = dtype
        self.backend = backend
        self._torch = torch
        self._numpy = None
        self._half = None
        if dtype == "bfloat16":
            import copy

            self._half = copy.deepcopy(self.net).to(torch.bfloat16)
        elif dtype != "float32":
            raise WarpcatchError(f"quality scorer dtype must be float32 or bfloat16, not {dtype!r}")

    def score_tensors(self, obj_pos, obj_quat, obj_vel, hand_pos, hand_quat):
        """torch in (candidates (n, m, ·), hands (n, 1, ·) or broadcastable), torch (n, m) out."""
        torch = self._torch
        with torch.inference_mode():
            x = features(obj_pos, obj_quat, obj_vel, hand_pos, hand_quat, self.kind)
            if self._half is not None:
                return self._half(x.to(torch.bfloat16)).float()
            return self.net(x)

    @property
    def backend(self) -> str:
        """Where :meth:`__call__` scores: ``torch`` (the default: the batched tasks, training and
        Table I, so their seeded results stay bit for bit), ``numpy`` (the same float32 network as
        plain numpy products, without torch's per-op dispatch, to float32 rounding), or ``auto``
        (numpy up to :data:`NUMPY_MAX_ROWS` candidates a call: what a running
        :class:`~warpcatch.system.controller.CatchingSystem` sets, its tick scoring about 60)."""
        return self._backend

    @backend.setter
    def backend(self, value: str) -> None:
        if value not in ("auto", "torch", "numpy"):
            raise WarpcatchError(f"quality scorer backend must be auto, torch or numpy, not {value!r}")
        self._backend = value

    def _numpy_layers(self):
        """The network as float32 numpy arrays (cached: a scorer's network is frozen)."""
        if self._numpy is None:
            t = self._torch
            acts = {t.nn.ReLU: lambda x: np.maximum(x, np.float32(0.0)), t.nn.Tanh: np.tanh,
                    t.nn.ELU: lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, np.float32(0.0))))}
            layers = []
            for m in self.net.net:
                if isinstance(m, t.nn.Linear):
                    layers.append([m.weight.detach().float().numpy().T.copy(), m.bias.detach().float().numpy().copy(),
                                   None])
                else:
                    layers[-1][2] = acts[type(m)]
            f = lambda b: b.detach().float().numpy().copy()  # noqa: E731
            self._numpy = ([tuple(x) for x in layers], f(self.net.in_mean), f(self.net.in_std),
                           np.float32(self.net.out_mean.item()), np.float32(self.net.out_std.item()))
        return self._numpy

    def score_numpy(self, obj_pos, obj_quat, obj_vel, hand_pos, hand_quat) -> np.ndarray:
        """:meth:`__call__` in float32 numpy: the torch network's scores to float32 rounding."""
        layers, in_mean, in_std, out_mean, out_std = self._numpy_layers()
        x = features_numpy(obj_pos, obj_quat, obj_vel, hand_pos, hand_quat, self.kind)
        z = (x - in_mean) / in_std
        for w, b, act in layers:
            z = z @ w + b
            if act is not None:
                z = act(z)
        return z[..., 0] * out_std + out_mean

    def __call__(self, obj_pos, obj_quat, obj_vel, hand_pos, hand_quat) -> np.ndarray:
        """Scores (n, m) of m candidate object poses (n, m, 3/4/3) for n hand poses (n, 3/4)."""
        torch = self._torch
        po = np.asarray(obj_pos, np.float32)
        if self._half is None and (self._backend == "numpy"
                                   or (self._backend == "auto" and po.size // 3 <= NUMPY_MAX_ROWS)):
            ph, qh = np.asarray(hand_pos, np.float32), np.asarray(hand_quat, np.float32)
            if po.ndim == 3 and ph.ndim == 2:
                ph, qh = ph[:, None], qh[:, None]
            return self.score_numpy(po, np.asarray(obj_quat, np.float32), np.asarray(obj_vel, np.float32), ph, qh)
        t = lambda a: torch.as_tensor(np.asarray(a, np.float32))  # noqa: E731
        po, qo, vo = t(obj_pos), t(obj_quat), t(obj_vel)
        ph, qh = t(hand_pos), t(hand_quat)
        if po.ndim == 3 and ph.ndim == 2:
            ph, qh = ph[:, None], qh[:, None]
        return self.score_tensors(po, qo, vo, ph, qh).numpy()


def load_quality(path=DEFAULT_CHECKPOINT, dtype: str = "float32", backend: str = "torch") -> QualityScorer:
    """Load a quality network checkpoint (a ``model.pt`` or the folder holding one); ``backend``
    as :attr:`QualityScorer.backend`."""
    from warpcatch.nets.checkpoint import load_checkpoint, load_state_into

    ck = load_checkpoint(path, MODEL_NAME)
    ex = ck.extra
    if ex.get("kind") != KIND:
        raise fail(ck.path, "not a quality network checkpoint")
    kind = ex.get("features")
    if kind not in FEATURE_SETS:
        raise fail(ck.path, f"unknown feature set {kind!r}")
    net = make_network(FEATURE_SETS[kind], tuple(ex.get("hidden", (100, 100))), ex.get("activation", "relu"))
    load_state_into(net, ck.state_dict, ck.path)
    return QualityScorer(net, kind, ck.manifest, ck.path, dtype=dtype, backend=backend)
