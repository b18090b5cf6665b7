"""Training and evaluation of the object state predictor (paper III-A, IV-A, Fig. 8).

The network (window and stream LSTM, its fused rollout, :class:`PredictorStream`) is
:mod:`warpcatch.nets.predictor`, apart from this trainer so acting code imports no training
module; its names are re-exported here. This module trains it on a flights dataset
(``warpcatch train predictor``), evaluates it against two physics baselines
(``warpcatch eval predictor``) and times it (``warpcatch bench predictor``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import torch

from warpcatch.errors import WarpcatchError, fail
from warpcatch.geometry import quat_angle_deg
from warpcatch.io_util import keep_outputs, load_toml
from warpcatch.learn import baselines as B
from warpcatch.learn.flights import FlightDataset, default_out
from warpcatch.nets.predictor import (  # noqa: F401 - the network, re-exported for the trainer's callers
    CHECKPOINT_NAME,
    DEFAULT_CHECKPOINT,
    N_IN,
    N_OUT,
    Predictor,
    PredictorConfig,
    PredictorStream,
    _torch,
)
from warpcatch.paths import shipped_checkpoint  # noqa: F401 - the callers of the trainer take it from here
from warpcatch.states import DT, STATE_DIM

DEFAULT_TRAIN_OUT = Path("runs") / "predictor"  # training never writes into checkpoints/ unless told to
REMAINING_STEPS = (1, 5, 10, 15, 20, 25, 30, 35, 40, 45, 50)  # 100 Hz records before the target


# --- training -----------------------------------------------------------------------------
def _gather(S, starts, n):
    torch = _torch()
    rows = torch.as_tensor(starts)[:, None] + torch.arange(n + 1)
    w = S[rows]
    return w[:, :n], w[:, n]


def fit_normalization(model: Predictor, S, starts, max_windows: int = 100_000, seed: int = 0) -> None:
    """Set the model's input/output statistics from training windows."""
    torch = _torch()
    rng = np.random.default_rng(seed)
    if len(starts) > max_windows:
        starts = rng.choice(starts, max_windows, replace=False)
    hist, nxt = _gather(S, starts, model.window)
    with torch.no_grad():
        f = model.features(hist).reshape(-1, N_IN).double()
        t = model.encode(hist[:, -1], nxt).double()
    in_std = f.std(0)
    in_std = torch.where(in_std < 1e-6, torch.ones_like(in_std), in_std)
    out_std = t.std(0).clamp_min(1e-7)
    model.set_normalization(f.mean(0), in_std, t.mean(0), out_std)


def window_loss(model: Predictor, S, starts):
    hist, nxt = _gather(S, starts, model.window)
    target = (model.encode(hist[:, -1], nxt) - model.out_mean) / model.out_std
    return ((model(hist) - target) ** 2).mean()


def _sequence_batch(model: Predictor, S, ends, starts):
    """Training sequences from rows ``starts``: states (B, L, 19), the state after each
    (B, L, 19) and which predictions are scored (B, L): inside the flight and after the
    first ``window`` states (the warm-up)."""
    torch = _torch()
    L, n = model.cfg.seq_len, model.window
    starts = torch.as_tensor(starts)
    rows = starts[:, None] + torch.arange(L + 1)
    end = torch.as_tensor(ends)[starts][:, None]
    w = S[torch.minimum(rows, end - 1)]
    scored = (rows[:, 1:] < end) & (torch.arange(L) >= n - 1)
    return w[:, :L], w[:, 1:], scored


def sequence_loss(model: Predictor, S, ends, starts, reduce: bool = True):
    """Stream mode, teacher forcing: the mean squared normalised delta error of every scored
    next-state prediction along the sequences from rows ``starts`` (``ends``:
    :meth:`FlightDataset.row_ends`). ``reduce=False``: (error sum, count)."""
    x, nxt, scored = _sequence_batch(model, S, ends, starts)
    B, L = scored.shape
    target = (model.encode(x.reshape(-1, STATE_DIM), nxt.reshape(-1, STATE_DIM)) - model.out_mean) / model.out_std
    d, _ = model.sequence(x)
    err = (((d.reshape(-1, N_OUT) - target) ** 2).mean(-1) * scored.reshape(-1)).sum()
    count = scored.sum()
    return err / count.clamp_min(1) if reduce else (err, int(count))


def train(cfg: PredictorConfig, data, out=DEFAULT_CHECKPOINT, logdir=None, show_progress: bool = True,
          command: str | None = None, evaluate_flights: int = 100) -> tuple[Predictor, dict]:
    """Train on the flights in ``data`` (train split), early stopping on its test split.

    Writes ``out/predictor.pt`` (+ manifest, config.json) at every test-loss improvement."""
    from tqdm import tqdm

    from warpcatch.io_util import write_json_atomic
    from warpcatch.nets.checkpoint import git_commit, make_manifest, resolve_path, update_manifest

    t0 = time.time()
    commit = git_commit()  # the code this run runs (edits made while it trains do not change it)
    torch.manual_seed(cfg.seed)
    data = Path(data)
    train_ds, test_ds = FlightDataset(data, "train"), FlightDataset(data, "test")
    S = torch.from_numpy(train_ds.states())  # every record; test windows index it too
    tr = train_ds.window_starts(cfg.window, 1)
    te = test_ds.window_starts(cfg.window, 1)
    if len(tr) == 0 or len(te) == 0:
        raise fail(data, f"no windows of {cfg.window}+1 states in the train or test flights")
    rng = np.random.default_rng(cfg.seed)
    stream = cfg.mode == "stream"
    # stream mode: sequences of seq_len states, each scoring up to seq_len - window + 1 predictions
    per_item = max(1, cfg.seq_len - cfg.window + 1) if stream else 1
    n_test = max(1, cfg.test_windows // per_item)
    if len(te) > n_test:
        te = np.sort(rng.choice(te, n_test, replace=False))
    model = Predictor(cfg)
    if stream:
        ends = train_ds.row_ends()
        batch_loss = lambda sl, reduce=True: sequence_loss(model, S, ends, sl, reduce)
    else:
        def batch_loss(sl, reduce=True):
            loss = window_loss(model, S, sl)
            return loss if reduce else (loss * len(sl), len(sl))
    fit_normalization(model, S, tr, seed=cfg.seed)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.5, patience=max(1, cfg.patience // 2))
    out = Path(out)
    ckpt = resolve_path(out, CHECKPOINT_NAME)
    writer = None
    if logdir:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(logdir))
    write_json_atomic(ckpt.parent / "config.json", dataclasses.asdict(cfg) | {"data": str(data)})

    def test_loss() -> float:
        model.eval()
        with torch.no_grad():
            tot, count = 0.0, 0
            chunk = max(1, 8192 // per_item)
            for b in range(0, len(te), chunk):
                err, k = batch_loss(te[b : b + chunk], reduce=False)
                tot, count = tot + float(err), count + k
        model.train()
        return tot / max(count, 1)

    nb = math.ceil(len(tr) / (cfg.batch_size * per_item))
    if cfg.max_batches_per_epoch > 0:
        nb = min(nb, cfg.max_batches_per_epoch)
    best, best_epoch, bad_epochs, steps = math.inf, -1, 0, 0
    history = []
    best_state = None
    first_loss = test_loss()
    if writer:
        writer.add_scalar("test/loss", first_loss, 0)
    bar = tqdm(total=cfg.epochs * nb, desc="train predictor", unit="batch", disable=not show_progress)
    try:
        for epoch in range(cfg.epochs):
            perm = rng.permutation(tr)
            run = 0.0
            for b in range(nb):
                sl = perm[b * cfg.batch_size : (b + 1) * cfg.batch_size]
                loss = batch_loss(sl)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.grad_clip > 0:
                    torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                opt.step()
                steps += 1
                run += float(loss.detach())
                if writer and steps % 20 == 0:
                    writer.add_scalar("train/loss", float(loss.detach()), steps)
                bar.update(1)
            tl = test_loss()
            sched.step(tl)
            history.append({"epoch": epoch + 1, "train_loss": run / nb, "test_loss": tl})
            bar.set_postfix(train=f"{run / nb:.3g}", test=f"{tl:.3g}")
            if writer:
                writer.add_scalar("test/loss", tl, steps)
                writer.add_scalar("train/epoch_loss", run / nb, steps)
                writer.add_scalar("train/lr", opt.param_groups[0]["lr"], steps)
            if tl < best:
                best, best_epoch, bad_epochs = tl, epoch + 1, 0
                best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
                model.save(ckpt, make_manifest(command=command, commit=commit, config=cfg, seed=cfg.seed, steps=steps,
                                               wall_time_s=round(time.time() - t0, 2),
                                               evaluation={"test_loss": tl, "epoch": epoch + 1},
                                               data=str(data)))
                keep_outputs()  # a trained checkpoint stays, whatever happens later in the run
            else:
                bad_epochs += 1
                if bad_epochs >= cfg.patience:
                    break
    finally:
        bar.close()
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    evaluation = {"test_loss": best, "initial_test_loss": first_loss, "best_epoch": best_epoch,
                  "epochs_run": len(history)}
    if evaluate_flights > 0 and best_state is not None:
        ev = evaluate(model, test_ds, max_flights=evaluate_flights, seed=cfg.seed)
        for key in ("position_error_m", "orientation_error_deg"):
            evaluation[key] = {m: dict(zip(map(str, ev["remaining_time_s"]), v)) for m, v in ev[key].items()}
        evaluation["eval_flights"] = ev["n_flights"]
    summary = {"steps": steps, "wall_time_s": round(time.time() - t0, 2), "evaluation": evaluation,
               "history": history, "checkpoint": str(ckpt)}
    if best_state is not None:
        update_manifest(ckpt, steps=steps, wall_time_s=summary["wall_time_s"], evaluation=evaluation,
                        history=history)
    if writer:
        writer.close()
    return model, summary


# --- evaluation (Fig. 8) ------------------------------------------------------------------
def _nan_to_none(x):
    return [None if (v is None or not np.isfinite(v)) else float(v) for v in x]


def evaluate(model: Predictor, ds: FlightDataset, max_flights: int = 200, seed: int = 0,
             remaining_steps=REMAINING_STEPS, chunk: int = 4096, window: int | None = None,
             history: str = "window") -> dict:
    """Pose error of the prediction *for* a target moment against the time remaining to it.

    Targets are every record j of a flight with j >= window-1 + max(remaining); the prediction
    for j at remaining time h dt is made from the window ending at j - h (so every remaining
    time is measured on the same targets: the late part of the flight, where catches happen).
    The LSTM and both baselines see exactly the same windows. ``window`` (>= the model's)
    fixes the target set when comparing models of different n. ``history="flight"`` gives
    the LSTM every state of the flight up to j - h instead of the window (what a stream
    observing from the throw on has seen; a window model still reads only its last n)."""
    if history not in ("window", "flight"):
        raise WarpcatchError(f"unknown evaluation history {history!r} (window or flight)")
    H = max(remaining_steps)
    n = model.window
    n_t = max(n, window or n)
    rng = np.random.default_rng(seed)
    flights = np.arange(len(ds))
    if len(flights) > max_flights:
        flights = np.sort(rng.choice(flights, max_flights, replace=False))
    hs = np.asarray(remaining_steps)
    hist, tgt_rows, ends, fl_states = [], [], [], []
    for f in flights:
        S = ds[f].astype(np.float64)
        T = len(S)
        j0 = n_t - 1 + H
        if T <= j0:
            continue
        for i in range(j0 - H, T - 1):
            hist.append(S[i - n + 1 : i + 1])
            ends.append(i)
            fl_states.append(len(tgt_rows))
        tgt_rows.append((S, j0))
    methods = ("lstm", "projectile", "damped_fit")
    sums = {m: {"pos": np.zeros(len(hs)), "ang": np.zeros(len(hs))} for m in methods}
    counts = np.zeros(len(hs))
    if hist:
        hist = np.asarray(hist)
        ends = np.asarray(ends)
        fl = np.asarray(fl_states)
        for b in range(0, len(hist), chunk):
            hb, eb, fb = hist[b : b + chunk], ends[b : b + chunk], fl[b : b + chunk]
            lstm = model.rollout(hb, H) if history == "window" else _flight_rollout(model, tgt_rows, fb, eb, H)
            preds = {"lstm": lstm, "projectile": B.projectile_rollout(hb, H), "damped_fit": B.damped_rollout(hb, H)}
            for k, h in enumerate(hs):
                sel, truth = [], []
                for w in range(len(hb)):
                    S, j0 = tgt_rows[fb[w]]
                    j = eb[w] + h
                    if j0 <= j < len(S):
                        sel.append(w)
                        truth.append(S[j])
                if not sel:
                    continue
                sel, truth = np.asarray(sel), np.asarray(truth)
                counts[k] += len(sel)
                for m in methods:
                    p = preds[m][sel, h - 1]
                    sums[m]["pos"][k] += np.linalg.norm(p[:, 0:3] - truth[:, 0:3], axis=1).sum()
                    sums[m]["ang"][k] += quat_angle_deg(p[:, 3:7], truth[:, 3:7]).sum()
    with np.errstate(invalid="ignore", divide="ignore"):
        pos = {m: _nan_to_none(sums[m]["pos"] / counts) for m in methods}
        ang = {m: _nan_to_none(sums[m]["ang"] / counts) for m in methods}
    return {
        "remaining_time_s": [round(float(h) * DT, 4) for h in hs],
        "position_error_m": pos,
        "orientation_error_deg": ang,
        "n_flights": int(len(tgt_rows)),
        "n_predictions": [int(c) for c in counts],
        "window": n,
    }


def _flight_rollout(model: Predictor, flights, fb, eb, H: int) -> np.ndarray:
    """Rollouts from each flight's states 0..i (flight ``flights[fb[w]][0]``, i = ``eb[w]``),
    batched by history length."""
    out = np.zeros((len(eb), H, STATE_DIM))
    for i in np.unique(eb):
        sel = np.flatnonzero(eb == i)
        out[sel] = model.rollout(np.stack([flights[f][0][: i + 1] for f in fb[sel]]), H)
    return out


def measure_latency(model: Predictor, nworld: int, horizon: int = 50, repeats: int = 5, history=None) -> dict:
    """Median wall time (ms) of one rollout of ``horizon`` records for ``nworld`` worlds,
    LSTM and damped-fit baseline (the reference) in the same run."""
    torch = _torch()
    if history is None:
        history = np.zeros((1, model.window, STATE_DIM), np.float32)
        history[..., 3] = 1.0
    h = np.repeat(np.asarray(history, np.float32)[:1], nworld, axis=0)
    ht = torch.as_tensor(h)

    def timed(fn):
        fn()
        ts = []
        for _ in range(repeats):
            t = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t)
        return 1000.0 * float(np.median(ts))

    # one thread, so the figure does not depend on what else shares the cores
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        res = {"lstm_ms": timed(lambda: model.rollout(ht, horizon)),
               "damped_fit_ms": timed(lambda: B.damped_rollout(h, horizon)),
               "horizon": horizon, "nworld": nworld, "torch_threads": 1, "mode": model.mode}
        if model.mode == "stream":  # the running system's figures: from the carried state, and one new state
            st = model.stream(nworld)
            st.observe(ht)
            res["stream_rollout_ms"] = timed(lambda: st.rollout(horizon))
            res["observe_ms"] = timed(lambda: st.observe(ht[:, -1]))
        return res
    finally:
        torch.set_num_threads(threads)


def synthetic_history(nworld: int, n: int, seed: int = 0) -> np.ndarray:
    """(nworld, n, 19) finite-difference states of drag-free spinning throws towards the robot
    (for timing only)."""
    from warpcatch.geometry import quat_mul, rotvec_to_quat
    from warpcatch.states import finite_difference_states

    rng = np.random.default_rng(seed)
    t = np.arange(n + 2) * DT
    p0 = np.array([2.7, -0.5, 0.9]) + rng.uniform(-0.2, 0.2, (nworld, 1, 3))
    v0 = np.array([-4.4, 0.3, 2.8]) + rng.uniform(-0.3, 0.3, (nworld, 1, 3))
    pos = p0 + v0 * t[:, None] + 0.5 * np.array([0.0, 0.0, -9.81]) * t[:, None] ** 2
    spin = rng.uniform(-8.0, 8.0, (nworld, 1, 3))
    quat = quat_mul(rotvec_to_quat(spin * t[:, None]), rotvec_to_quat(rng.uniform(-1, 1, (nworld, 1, 3))))
    return finite_difference_states(pos, quat, DT).astype(np.float32)


def compare_speed(model: Predictor, reference: Predictor, nworld: int = 256, horizon: int = 50, rounds: int = 15,
                  history=None) -> dict:
    """Wall time (ms, one thread) of a ``horizon``-record rollout for ``nworld`` worlds, the
    models taking turns round by round (so a load on the machine hits them alike): the
    ``reference`` (usually the shipped window model) through :meth:`Predictor.rollout`; a
    stream-mode ``model`` both through :meth:`Predictor.rollout` (encoding the history first)
    and from a carried :class:`PredictorStream` state, plus one :meth:`PredictorStream.observe`.
    Medians, minima and the reference's time over each."""
    torch = _torch()
    n = max(model.window, reference.window)
    h = torch.as_tensor(synthetic_history(nworld, n) if history is None else np.asarray(history, np.float32))
    cases = {"reference_rollout": lambda: reference.rollout(h, horizon), "rollout": lambda: model.rollout(h, horizon)}
    if model.mode == "stream":
        from warpcatch.nets import rollout_compiled

        # the loop the system runs at this size (auto), and each loop by name (nets/rollout_compiled.py)
        backends = ("auto", "torch", "compiled") if rollout_compiled.available() else ("auto",)
        for b in backends:
            st = model.stream(nworld, backend=b)
            st.observe(h)
            cases["stream_rollout" if b == "auto" else f"stream_rollout_{b}"] = st.rollout
        obs = model.stream(nworld)
        cases["stream_observe"] = lambda: obs.observe(h[:, -1])
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    times = {k: [] for k in cases}
    try:
        calls = {k: (lambda f=fn: f(horizon)) if k.startswith("stream_rollout") else fn for k, fn in cases.items()}
        for fn in calls.values():
            fn()  # warm-up (buffers, TorchScript, numba)
        for _ in range(int(rounds)):
            for k, fn in calls.items():
                t = time.perf_counter()
                fn()
                times[k].append(1000.0 * (time.perf_counter() - t))
    finally:
        torch.set_num_threads(threads)
    res = {"nworld": nworld, "horizon": horizon, "rounds": int(rounds), "torch_threads": 1,
           "median_ms": {k: float(np.median(v)) for k, v in times.items()},
           "min_ms": {k: float(np.min(v)) for k, v in times.items()}}
    ref = res["median_ms"]["reference_rollout"]
    res["speedup_median"] = {k: ref / v for k, v in res["median_ms"].items() if "rollout" in k
                             and k != "reference_rollout"}
    ref = res["min_ms"]["reference_rollout"]
    res["speedup_min"] = {k: ref / v for k, v in res["min_ms"].items() if "rollout" in k
                          and k != "reference_rollout"}
    return res


def plot_errors(result: dict, path, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from warpcatch.io_util import atomic_path

    t = result["remaining_time_s"]
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    for m, style in (("lstm", "-o"), ("projectile", "--s"), ("damped_fit", ":^")):
        pe = [np.nan if v is None else v for v in result["position_error_m"][m]]
        oe = [np.nan if v is None else v for v in result["orientation_error_deg"][m]]
        ax[0].plot(t, np.asarray(pe) * 100.0, style, label=m, ms=3)
        ax[1].plot(t, oe, style, label=m, ms=3)
    ax[0].set_ylabel("position error [cm]")
    ax[1].set_ylabel("orientation error [deg]")
    for a in ax:
        a.set_xlabel("remaining time to target [s]")
        a.invert_xaxis()
        a.grid(alpha=0.3)
        a.legend()
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)


def _table(result: dict) -> tuple[str, str]:
    methods = list(result["position_error_m"])
    head = ["remaining_s"] + [f"{m}_pos_cm" for m in methods] + [f"{m}_ori_deg" for m in methods]
    rows = []
    for k, t in enumerate(result["remaining_time_s"]):
        vals = ([result["position_error_m"][m][k] for m in methods]
                + [result["orientation_error_deg"][m][k] for m in methods])
        vals = ["" if v is None else f"{v * 100:.2f}" if i < len(methods) else f"{v:.2f}" for i, v in enumerate(vals)]
        rows.append([f"{t:.2f}"] + vals)
    csv = "\n".join(",".join(r) for r in [head] + rows) + "\n"
    md = "| " + " | ".join(head) + " |\n|" + "---|" * len(head) + "\n"
    md += "".join("| " + " | ".join(r) + " |\n" for r in rows)
    return csv, md


# --- commands -----------------------------------------------------------------------------
TRAIN_FLAGS = ("mode", "epochs", "seed", "window", "seq_len", "batch_size", "lr", "patience", "hidden", "fc",
               "target", "max_batches_per_epoch")


def add_train_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.configs import add_flags, int_flag

    p.add_argument("--data", type=Path, default=None, help="flights dataset (default runs/flights/train)")
    p.add_argument("--out", type=Path, default=DEFAULT_TRAIN_OUT,
                   help=f"checkpoint folder (default {DEFAULT_TRAIN_OUT}; the shipped one is {DEFAULT_CHECKPOINT})")
    add_flags(p, PredictorConfig, TRAIN_FLAGS, prefix="predictor")
    p.add_argument("--config", type=Path, default=None, help="TOML file with PredictorConfig fields (flags win)")
    p.add_argument("--logdir", type=Path, default=None, help="TensorBoard folder (default runs/tb/predictor-TIME)")
    p.add_argument("--threads", type=int_flag(1, 1_000_000), default=None, help="torch CPU threads")
    p.add_argument("--quiet", action="store_true")


def config_from_args(args) -> PredictorConfig:
    """Defaults < ``--config`` TOML < flags (one-line errors naming the file or the flag)."""
    from warpcatch.configs import flag_layer, resolve

    layers = [(str(args.config), load_toml(args.config))] if args.config else []
    layers.append(flag_layer(args, PredictorConfig, TRAIN_FLAGS, prefix="predictor"))
    return resolve(PredictorConfig, layers=layers)


def train_main(args) -> int:

    from warpcatch.io_util import prepare_dir
    from warpcatch.nets.checkpoint import command_line

    cfg = config_from_args(args)
    data = args.data or default_out("train")
    FlightDataset(data)  # a missing or broken dataset fails now, before anything is written
    prepare_dir(args.out, "checkpoint folder")
    logdir = args.logdir or Path("runs") / "tb" / f"predictor-{time.strftime('%Y%m%d-%H%M%S')}"
    prepare_dir(logdir, "TensorBoard folder")
    if args.threads:
        torch.set_num_threads(args.threads)
    model, summary = train(cfg, data, args.out, logdir=logdir, show_progress=not args.quiet, command=command_line())
    ev = summary["evaluation"]
    print(f"wrote {summary['checkpoint']}: {summary['steps']} steps, best test loss {ev['test_loss']:.4g} "
          f"(epoch {ev['best_epoch']}), {summary['wall_time_s']:.0f} s; TensorBoard: {logdir}")
    if "position_error_m" in ev:
        for m, d in ev["position_error_m"].items():
            print(f"  {m:>10}: position error at 0.25 s {100 * (d.get('0.25') or float('nan')):.2f} cm, "
                  f"at 0.5 s {100 * (d.get('0.5') or float('nan')):.2f} cm")
    return 0


def bench_main(args) -> int:
    """``warpcatch bench predictor`` (flags: :func:`warpcatch.bench.add_predictor_arguments`)."""
    from warpcatch.io_util import json_text

    model, ref = Predictor.load(args.checkpoint), Predictor.load(args.reference)
    res = compare_speed(model, ref, nworld=args.nworld, horizon=args.horizon, rounds=args.rounds)
    res.update({"checkpoint": str(model.checkpoint_path), "mode": model.mode,
                "reference": str(ref.checkpoint_path), "reference_mode": ref.mode})
    if args.json:
        print(json_text(res, indent=None))
        return 0
    print(f"{args.nworld} worlds, {args.horizon} records, one thread, {args.rounds} rounds (median / min ms):")
    for k in res["median_ms"]:
        line = f"  {k:>18}: {res['median_ms'][k]:8.2f} / {res['min_ms'][k]:8.2f}"
        if k in res["speedup_median"]:
            line += f"   reference / this: {res['speedup_median'][k]:.1f}x / {res['speedup_min'][k]:.1f}x"
        print(line)
    return 0


def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    from warpcatch.configs import SEED_MAX, int_flag

    p.add_argument("--objects", choices=["train", "test"], default="train",
                   help="train: held-out flights of the training objects; test: household objects never trained on")
    p.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT, help=f"default {DEFAULT_CHECKPOINT}")
    p.add_argument("--data", type=Path, default=None, help="flights dataset (default runs/flights/OBJECTS)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", type=Path, default=Path("runs") / "eval" / "predictor", help="folder for PNG/CSV/MD/JSON")
    p.add_argument("--max-flights", type=int_flag(1, 1_000_000), default=200, help="flights evaluated (default 200)")
    p.add_argument("--seed", type=int_flag(0, SEED_MAX), default=0)
    p.add_argument("--no-latency", action="store_true", help="skip the latency measurement")
    p.add_argument("--history", choices=["window", "flight"], default="window",
                   help="what the LSTM is given: the last n states (default), or the flight from its start")
    p.add_argument("--threads", type=int_flag(1, 1_000_000), default=None, help="torch CPU threads")


def eval_main(args) -> int:

    from warpcatch.io_util import json_text, prepare_dir, write_json_atomic, write_text_atomic

    if args.threads:
        torch.set_num_threads(args.threads)
    model = Predictor.load(args.checkpoint)
    data = args.data or default_out(args.objects)
    # training objects: the held-out 10 % of flights; household objects: every flight
    ds = FlightDataset(data, "test" if args.objects == "train" else None)
    if len(ds) == 0:
        raise fail(data, "no flights to evaluate")
    out = prepare_dir(args.out)  # before the evaluation's work
    res = evaluate(model, ds, max_flights=args.max_flights, seed=args.seed, history=args.history)
    res.update({"objects": args.objects, "history": args.history, "data": str(data),
                "checkpoint": str(model.checkpoint_path),
                "object_names": sorted({ds.object_name(i) for i in range(len(ds))})})
    if not args.no_latency:
        hist = ds[0][None, : model.window] if len(ds[0]) >= model.window else None
        res["latency"] = {str(nw): measure_latency(model, nw, history=hist) for nw in (1, 256)}
    stem = f"predictor_{args.objects}"
    csv, md = _table(res)
    write_json_atomic(out / f"{stem}.json", res)
    write_text_atomic(out / f"{stem}.csv", csv)
    write_text_atomic(out / f"{stem}.md", md)
    plot_errors(res, out / f"{stem}.png",
                title=f"prediction error, {args.objects} objects ({res['n_flights']} flights)")
    res["files"] = [str(out / f"{stem}.{e}") for e in ("json", "csv", "md", "png")]
    if args.json:
        print(json_text(res, indent=None))
    else:
        print(md, end="")
        if "latency" in res:
            for nw, lat in res["latency"].items():
                extra = ""
                if "stream_rollout_ms" in lat:
                    extra = (f", from the carried state {lat['stream_rollout_ms']:.1f} ms, "
                             f"observe {lat['observe_ms']:.2f} ms")
                print(f"latency, {nw} world(s), {lat['horizon']} records: LSTM {lat['lstm_ms']:.1f} ms{extra}, "
                      f"damped fit {lat['damped_fit_ms']:.2f} ms")
        print(f"wrote {', '.join(res['files'])}")
    return 0
