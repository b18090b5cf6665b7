"""The stream predictor's rollout for a few worlds as one compiled loop (numba).

A running controller predicts one world's flight at every 50 Hz tick: 44-60 LSTM steps of a
64-unit network. In torch (TorchScript) that is about 15 small ops a step, and their dispatch
costs more than their arithmetic (docs/catch.md, "Speed"). This module runs the same steps as
plain loops that numba compiles to machine code once (cached on disk), so a one-world tick is
arithmetic only: the rollout on the same folded weights as
:func:`warpcatch.nets.predictor._rollout_loop` (:func:`stream_rollout`), and the observed states
on the LSTM cell unfolded (:func:`stream_observe`), which reads them as exactly as ``nn.LSTM``
does (folding the input normalisation into the weights costs float32 digits: 3.5e-5 in h over 78
states against float64, the unfolded cell 4e-7).

It is ours, and optional: without numba the torch loop runs. Batched training (hundreds of
worlds) keeps the torch loop, whose matrix products use BLAS; :data:`MAX_WORLDS` is where the
compiled loop stops being faster (measured by ``warpcatch bench predictor``). The results
agree with the torch loop's to float32 rounding (``tests/test_predictor.py``): the sums are
taken in another order.
"""

from __future__ import annotations

import numpy as np

from warpcatch.compiled import available, jit  # noqa: F401 (available: this module's, for its callers)

# rollouts of at most this many worlds take the compiled loop (warpcatch bench predictor: at 1 world
# it is several times faster than torch's, at 64 worlds torch's batched products win)
MAX_WORLDS = 8


def _loop(W_x, b_g, W_fc, b_fc, W_z, b_z, C, R, h0, c0, s, horizon, stop_x, stop, Z, valid):  # pragma: no cover
    """The rollout's steps (as ``_rollout_loop``): Z[b, k] is z_(k+1) of world b (25 numbers, z's
    layout), valid[b, k] its stop mask; returns the steps made. Compiled by :func:`_compiled`."""
    B = s.shape[0]
    Hn = W_fc.shape[0]
    F = W_fc.shape[1]
    nx = W_x.shape[0]
    G = W_x.shape[1]
    h = h0.copy()
    c = c0.copy()
    z = np.zeros((B, 25), np.float32)
    for b in range(B):
        for j in range(7):
            z[b, j] = s[b, j]
        for j in range(12):
            z[b, 10 + j] = s[b, 7 + j]
    alive = np.ones(B, np.bool_)
    y = np.zeros(F, np.float32)
    zn = np.zeros(25, np.float32)
    x = np.zeros(nx, np.float32)
    gates = np.zeros(G, np.float32)
    dq = np.zeros(4, np.float32)
    for k in range(horizon):
        any_alive = False
        for b in range(B):
            # y = relu(h W_fc + b_fc)
            for j in range(F):
                y[j] = b_fc[j]
            for i in range(Hn):
                hi = h[b, i]
                for j in range(F):
                    y[j] += hi * W_fc[i, j]
            for j in range(F):
                if y[j] < 0.0:
                    y[j] = 0.0
            # z' = [y | z[0:22]] W_z + b_z
            for j in range(25):
                zn[j] = b_z[j]
            for i in range(F):
                yi = y[i]
                for j in range(25):
                    zn[j] += yi * W_z[i, j]
            for i in range(22):
                zi = z[b, i]
                for j in range(25):
                    zn[j] += zi * W_z[F + i, j]
            # the rotation step: dq = (cos|u|, u sin|u| / |u|), q' = dq (x) q through C
            ang = np.float32(np.sqrt(zn[7] * zn[7] + zn[8] * zn[8] + zn[9] * zn[9]))
            sa = np.float32(np.sin(ang)) / max(ang, np.float32(1e-12))
            dq[0] = np.cos(ang)
            dq[1] = zn[7] * sa
            dq[2] = zn[8] * sa
            dq[3] = zn[9] * sa
            for j in range(4):
                acc = np.float32(0.0)
                for a in range(4):
                    for e in range(4):
                        acc += dq[a] * z[b, 3 + e] * C[a * 4 + e, j]
                zn[3 + j] = acc
            for j in range(25):
                z[b, j] = zn[j]
                Z[b, k, j] = zn[j]
            if stop:
                valid[b, k] = alive[b]
                alive[b] = alive[b] and zn[0] >= stop_x
                any_alive = any_alive or alive[b]
            if k + 1 == horizon:
                continue
            # gates = sigmoid([z'[10:25] | r6 | h] W_x + b_g), r6 = (q' q'^T) R
            for j in range(15):
                x[j] = zn[10 + j]
            for j in range(6):
                acc = np.float32(0.0)
                for a in range(4):
                    for e in range(4):
                        acc += zn[3 + a] * zn[3 + e] * R[a * 4 + e, j]
                x[15 + j] = acc
            for j in range(Hn):
                x[21 + j] = h[b, j]
            for j in range(G):
                gates[j] = b_g[j]
            for i in range(nx):
                xi = x[i]
                for j in range(G):
                    gates[j] += xi * W_x[i, j]
            for j in range(Hn):  # gates i, f, o, 2g: tanh g = 2 sigmoid(2g) - 1
                gi = 1.0 / (1.0 + np.exp(-gates[j]))
                gf = 1.0 / (1.0 + np.exp(-gates[Hn + j]))
                go = 1.0 / (1.0 + np.exp(-gates[2 * Hn + j]))
                gg = 1.0 / (1.0 + np.exp(-gates[3 * Hn + j]))
                cj = np.float32(gf * c[b, j] + 2.0 * gi * gg - gi)
                c[b, j] = cj
                h[b, j] = np.float32(go * np.tanh(cj))
        if stop and not any_alive:
            return k + 1
    return horizon


def _observe_loop(in_mean, in_std, w_ih_t, w_hh_t, bias, x, prev, h, c):  # pragma: no cover - compiled
    """Read the states x (B, T, 19) in order into the LSTM state (h, c) (B, H), in place, as
    ``nn.LSTM`` reads the stream model's features (``Predictor.features``: the displacement, the
    rotation's first two columns, the velocities and accelerations), normalised; ``prev`` (B, 3)
    is the position before each world's first state. Torch's gate order i, f, g, o."""
    B, T = x.shape[0], x.shape[1]
    Hn = h.shape[1]
    nf = w_ih_t.shape[0]
    f = np.zeros(nf, np.float32)
    gates = np.zeros(4 * Hn, np.float32)
    for b in range(B):
        for t in range(T):
            for j in range(3):
                f[j] = x[b, t, j] - (prev[b, j] if t == 0 else x[b, t - 1, j])
            w, qx, qy, qz = x[b, t, 3], x[b, t, 4], x[b, t, 5], x[b, t, 6]
            f[3] = 1 - 2 * (qy * qy + qz * qz)  # the rotation matrix's column 0, then column 1
            f[4] = 2 * (qx * qy + w * qz)
            f[5] = 2 * (qx * qz - w * qy)
            f[6] = 2 * (qx * qy - w * qz)
            f[7] = 1 - 2 * (qx * qx + qz * qz)
            f[8] = 2 * (qy * qz + w * qx)
            for j in range(12):
                f[9 + j] = x[b, t, 7 + j]
            for j in range(nf):
                f[j] = (f[j] - in_mean[j]) / in_std[j]
            for j in range(4 * Hn):
                gates[j] = bias[j]
            for i in range(nf):
                fi = f[i]
                for j in range(4 * Hn):
                    gates[j] += fi * w_ih_t[i, j]
            for i in range(Hn):
                hi = h[b, i]
                for j in range(4 * Hn):
                    gates[j] += hi * w_hh_t[i, j]
            for j in range(Hn):
                gi = 1.0 / (1.0 + np.exp(-gates[j]))
                gf = 1.0 / (1.0 + np.exp(-gates[Hn + j]))
                go = 1.0 / (1.0 + np.exp(-gates[3 * Hn + j]))
                cj = np.float32(gf * c[b, j] + gi * np.tanh(gates[2 * Hn + j]))
                c[b, j] = cj
                h[b, j] = np.float32(go * np.tanh(cj))




def _np32(t):
    import torch

    return t.detach().to("cpu", torch.float32).contiguous().numpy()


def observe_into(L: dict, x: np.ndarray, prev: np.ndarray, h: np.ndarray, c: np.ndarray) -> None:
    """Read the states x (B, T, 19) in order into (h, c) (B, H), in place (float32 numpy), the
    position before the first being ``prev`` (B, 3), with the cell ``L`` of
    ``Predictor.lstm_weights``: what ``nn.LSTM`` gives, through the compiled loop."""
    jit(_observe_loop)(L["in_mean"], L["in_std"], L["w_ih_t"], L["w_hh_t"], L["b"], x, prev, h, c)


def stream_observe(L: dict, x, prev, h, c):
    """:func:`observe_into` on torch tensors: the new (h, c) as float32 torch tensors."""
    import torch

    hn, cn = _np32(h).copy(), _np32(c).copy()
    observe_into(L, _np32(x), _np32(prev), hn, cn)
    return torch.from_numpy(hn), torch.from_numpy(cn)


def stream_rollout(W: dict, h, c, s, horizon: int, stop_x: float, stop: bool):
    """As :func:`warpcatch.nets.predictor._stream_rollout` (same arguments but the workspace,
    same results as float32 torch tensors), through the compiled loop; ``W`` as torch tensors or
    as float32 numpy arrays (``Predictor.fused_weights_numpy``)."""
    import torch

    Wn = W if isinstance(W["W_x"], np.ndarray) else {k: _np32(v) for k, v in W.items()}
    s_np = _np32(s)
    B = s_np.shape[0]
    Z = np.zeros((B, horizon, 25), np.float32)
    valid = np.ones((B, horizon), np.bool_)
    steps = jit(_loop)(Wn["W_x"], Wn["b_g"], Wn["W_fc"], Wn["b_fc"], Wn["W_z"], Wn["b_z"], Wn["C"], Wn["R"],
                        _np32(h), _np32(c), s_np, int(horizon), np.float32(stop_x), bool(stop), Z, valid)
    z = Z[:, :steps]
    out = np.concatenate([z[..., 0:7], z[..., 10:22]], -1)
    out[..., 3:7] /= np.linalg.norm(out[..., 3:7], axis=-1, keepdims=True)
    # positions as the last observed one plus the summed displacements, in float64 (as the torch loop)
    out[..., 0:3] = s_np[:, None, 0:3].astype(np.float64) + z[..., 22:25].astype(np.float64).cumsum(1)
    return torch.from_numpy(out), torch.from_numpy(valid[:, :steps].copy())
