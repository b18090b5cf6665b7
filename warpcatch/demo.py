"""``warpcatch demo``: the shipped catching system on a handful of throws, with a video.

Converts the shipped robot (URDF -> MJCF), then for each object throws ``throws`` objects from
the paper's ranges (the mean throw first) at the arm and lets the shipped modules catch them:
the predictor and the quality network choose the target, the reaching policy moves the hand,
and the gating network blends in the grasping policy (``integrated``), or, where no gating
network is shipped, the grasping policy takes over at the hand-coded switch (T = 0.15 s), or,
where no grasping policy is shipped either, the fingers close on a fixed schedule (the
scripted baseline). The demo says which it ran. Primitive objects share one batch of worlds (one compiled model); a
mesh object gets its own.

Per throw it prints the object, caught or not, the failure reason (``warpcatch.tasks.catch``),
when control switched to grasping and how close the object came to the grasp centre; it writes
into ``--out``: ``catch.mp4`` (every throw, MuJoCo's offscreen renderer, ``MUJOCO_GL=egl``
without a display), ``velocity.png`` (the hand's and the object's speed around a catch, as the
paper's Fig. 9) and ``report.json``.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from warpcatch.configs import SEED_MAX, Config, add_flags, flag_layer, resolve, spec


@dataclasses.dataclass(frozen=True)
class DemoConfig(Config):
    objects: tuple = spec(("cylinder0", "ball", "rubiks_cube", "orange"), help="catalog objects, comma-separated")
    throws: int = spec(2, lo=1, hi=64, help="throws per object")
    seed: int = spec(0, lo=0, hi=SEED_MAX, help="random seed")
    device: str = spec("cpu", help="Warp device (cpu, cuda:0, ...)")
    video: bool = spec(True, help="write catch.mp4")
    width: int = spec(320, lo=16, hi=4096, help="video width, pixels")
    height: int = spec(240, lo=16, hi=4096, help="video height, pixels")


FLAGS = ("objects", "throws", "seed", "device", "video")


def add_arguments(p) -> None:
    from warpcatch.assets.objects import add_catalog_argument

    add_flags(p, DemoConfig, FLAGS, prefix="demo")
    add_catalog_argument(p)
    p.add_argument("--out", default="out/demo", help="folder for the MJCF, the video, the figure and the report")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _system():
    """(task name, options, label) of the best shipped system."""
    from warpcatch.paths import shipped_checkpoint

    grasp, gate = shipped_checkpoint("grasp"), shipped_checkpoint("gate")
    if (gate / "model.pt").is_file() and (grasp / "model.pt").is_file():
        return "gate", {"grasp_checkpoint": str(grasp)}, "integrated: gating network blending reach and grasp", gate
    if (grasp / "model.pt").is_file():
        return "catch", {"after_switch": "agent", "switch_time": (0.15, 0.15)}, \
            "hand-coded switch at T = 0.15 s to the grasping policy (no gating network shipped)", grasp
    return "catch", {"after_switch": "scripted", "switch_time": (0.15, 0.15)}, \
        "scripted finger closing at T = 0.15 s (no grasping policy shipped)", None


def _renderer():
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco.Renderer


def _camera():
    """A fixed view from the side and above of the arm and the throws' last metre."""
    import mujoco

    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (0.45, -0.3, 0.55)
    cam.distance, cam.azimuth, cam.elevation = 2.2, -35.0, -15.0
    return cam


def _scene_option():
    """Every geom group drawn (the robot's geoms are in group 3, which MuJoCo hides by default)."""
    import mujoco

    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 1
    return opt


def _mosaic(tiles: list) -> np.ndarray:
    """Frames of several worlds side by side, at most 4 a row."""
    cols = min(4, len(tiles))
    rows = -(-len(tiles) // cols)
    h, w, c = tiles[0].shape
    out = np.zeros((rows * h, cols * w, c), np.uint8)
    for i, t in enumerate(tiles):
        out[(i // cols) * h:(i // cols + 1) * h, (i % cols) * w:(i % cols + 1) * w] = t
    return out


def main(args) -> int:
    from warpcatch.assets import scene as S
    from warpcatch.assets.objects import load_catalog
    from warpcatch.assets.urdf import convert_urdf
    from warpcatch.io_util import json_text, prepare_dir, write_json_atomic
    from warpcatch.sim import check_device
    from warpcatch.tasks.catch import FAILURES
    from warpcatch.tasks.registry import make_task

    dc = resolve(DemoConfig, layers=[flag_layer(args, DemoConfig, FLAGS, prefix="demo")])
    objects = load_catalog().check_names(dc.objects, "--objects")
    check_device(dc.device)
    out = prepare_dir(args.out)  # checked (and created) before any work; removed again on failure
    t0 = time.perf_counter()
    mjcf = out / "panda_allegro.xml"
    convert_urdf(S.ROBOT_URDF, spec_path=S.ROBOT_SPEC, out_path=mjcf)
    task_name, opts, label, ckpt = _system()
    policy = None
    if ckpt is not None:
        from warpcatch.evaluation.table1 import module_episode
        from warpcatch.policies import load_policy

        policy = load_policy(ckpt)
        # the exact observations and unperturbed throws, whatever the module was trained with
        opts = {**module_episode(policy, ("after_switch",)), **opts}
    frames, rows, traces = [], [], []
    Renderer = _renderer() if dc.video else None
    video_note = None
    cat = load_catalog()
    prim = [o for o in objects if all(p.type != "mesh" for p in cat[o].parts)]
    groups = ([tuple(prim)] if prim else []) + [(o,) for o in objects if o not in prim]  # meshes: own scenes
    for gi, group in enumerate(groups):
        n = dc.throws * len(group)
        task = make_task(task_name, n, device=dc.device, seed=dc.seed + gi, objects=group, **opts)
        task.world_objects = np.repeat(np.arange(len(group)), dc.throws)
        obs = task.reset(seed=dc.seed + gi)
        closest = np.full(n, np.inf)
        speed = {"t": [], "hand": [], "object": []}
        result = None
        renderer = None
        if Renderer is not None and video_note is None:
            try:
                renderer = Renderer(task.sim.mjm, height=dc.height, width=dc.width)
            except Exception as e:  # no OpenGL context: no video, say so
                video_note = f"no video: MuJoCo's renderer failed ({type(e).__name__}: {str(e)[:80]})"
        cam, vis = _camera(), _scene_option()
        for _ in range(task.max_episode_steps):
            act = policy(obs) if policy is not None else np.zeros((n, task.act_dim), np.float32)
            r = task.step(act)
            v = task.sim.views
            closest = np.minimum(closest, np.linalg.norm(v["obj_pos"] - task.grasp_centre(), axis=1))
            speed["t"].append(len(speed["t"]) * task.dt)
            speed["hand"].append(np.linalg.norm(v["palm_linvel"], axis=1))
            speed["object"].append(np.linalg.norm(v["obj_linvel"], axis=1))
            if renderer is not None and not r.done.any():
                tiles = []
                for w in range(n):
                    mjm, mjd = task.sim.to_mujoco(w)
                    renderer.update_scene(mjd, camera=cam, scene_option=vis)
                    tiles.append(renderer.render().copy())
                frames.append(_mosaic(tiles))
            obs = r.obs
            if r.done.all():
                result = r
                break
        if renderer is not None:
            renderer.close()
        for w in range(n):
            name = group[int(task.world_objects[w])]
            sw = int(result.info["switch_step"][w])
            rows.append({"object": name, "throw": "mean" if w % dc.throws == 0 else "random",
                         "caught": bool(result.success[w]), "failure": FAILURES[int(result.info["failure"][w])],
                         "switch_time_s": None if sw < 0 else round(sw * task.dt, 3),
                         "closest_to_grasp_centre_m": round(float(closest[w]), 4)})
            traces.append({"object": name, "caught": bool(result.success[w]), "switch_step": sw,
                           "t": speed["t"], "hand": [float(x[w]) for x in speed["hand"]],
                           "object_speed": [float(x[w]) for x in speed["object"]]})
        task.close()
    files = {}
    if frames:
        import imageio.v2 as imageio

        h = max(f.shape[0] for f in frames)
        wmax = max(f.shape[1] for f in frames)
        padded = [np.pad(f, ((0, h - f.shape[0]), (0, wmax - f.shape[1]), (0, 0))) for f in frames]
        imageio.mimwrite(out / "catch.mp4", padded, fps=50, macro_block_size=1)
        files["video"] = str(out / "catch.mp4")
    _velocity_figure(out / "velocity.png", traces)
    files["velocity_figure"] = str(out / "velocity.png")
    report = {"mjcf": str(mjcf), "system": label, "throws": rows,
              "caught": int(sum(r["caught"] for r in rows)), "files": files, "video_note": video_note,
              "wall_s": round(time.perf_counter() - t0, 1)}
    write_json_atomic(out / "report.json", report)
    if args.json:
        print(json_text(report, indent=None))
        return 0
    print(f"robot converted -> {mjcf}")
    print(f"system: {label}")
    print(f"{'object':<12} {'throw':<7} {'caught':<7} {'failure':<14} {'switch at':>9} {'closest':>9}")
    for r in rows:
        sw = "-" if r["switch_time_s"] is None else f"{r['switch_time_s']:.2f} s"
        print(f"{r['object']:<12} {r['throw']:<7} {'yes' if r['caught'] else 'no':<7} "
              f"{'-' if r['caught'] else r['failure']:<14} {sw:>9} {r['closest_to_grasp_centre_m'] * 100:>7.1f} cm")
    print(f"caught {report['caught']} of {len(rows)}; {report['wall_s']:.0f} s")
    for k, f in files.items():
        print(f"{k} -> {f}")
    if video_note:
        print(video_note)
    print(f"report -> {out / 'report.json'}")
    return 0


def _velocity_figure(path: Path, traces: list) -> None:
    """The hand's and the object's speed around a catch (paper Fig. 9): the first caught throw
    (else the first), the switch marked; pre-catch before it, catching and holding after."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = next((t for t in traces if t["caught"]), traces[0])
    fig, ax = plt.subplots(figsize=(5.5, 3.2))
    ax.plot(tr["t"], tr["object_speed"], label="object")
    ax.plot(tr["t"], tr["hand"], label="hand (palm)")
    if tr["switch_step"] >= 0:
        ts = tr["t"][min(tr["switch_step"], len(tr["t"]) - 1)]
        ax.axvline(ts, color="C3", lw=1, ls="--", label="switch to grasping")
    ax.set_xlabel("time since release (s)")
    ax.set_ylabel("speed (m/s)")
    ax.set_title(f"{tr['object']}: {'caught' if tr['caught'] else 'not caught'}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
