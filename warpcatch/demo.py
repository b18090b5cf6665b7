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
into ``--out`` (MuJoCo's offscreen renderer, ``MUJOCO_GL=egl`` without a display):

* ``catch.mp4``: one clip per throw, 640 x 480, a camera following the hand, slowed down to
  :data:`SLOW_MOTION` of real time (said on screen), each captioned with the object, the
  system, the time since the release and, at its end, caught or the failure reason;
* ``overview.mp4``: every throw at once, side by side, in real time;
* ``velocity.png``: the hand's and the object's speed over the episode of a catch (the paper's
  Fig. 9), the episode only (the world's reset after it is not drawn);
* ``report.json``.
"""

from __future__ import annotations

import dataclasses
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
    video: bool = spec(True, help="write catch.mp4 (a clip per throw) and overview.mp4 (all at once)")
    width: int = spec(640, lo=16, hi=4096, help="clip width, pixels (the overview's tiles are half)")
    height: int = spec(480, lo=16, hi=4096, help="clip height, pixels")


# the clips' speed: 50 Hz control steps shown at 12.5 frames a second (ours: a catch is over in
# ~0.1 s, too fast to follow at real time)
SLOW_MOTION = 0.25
HOLD_LAST_S = 1.0  # each clip's last frame stays this long (s of video), with the outcome


FLAGS = ("objects", "throws", "seed", "device", "video")


def add_arguments(p) -> None:
    from warpcatch.assets.objects import add_catalog_argument
    from warpcatch.assets.robots import add_robot_argument

    add_flags(p, DemoConfig, FLAGS, prefix="demo")
    add_catalog_argument(p)
    add_robot_argument(p, "the robot whose shipped system catches (checkpoints/NAME for a robot other than the "
                          "default)")
    p.add_argument("--out", default="out/demo", help="folder for the MJCF, the video, the figure and the report")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _system(robot=None):
    """(task name, options, label, checkpoint) of the best shipped system of ``robot``."""
    from warpcatch.paths import shipped_checkpoint

    grasp, gate = shipped_checkpoint("grasp", robot), shipped_checkpoint("gate", robot)
    if (gate / "model.pt").is_file() and (grasp / "model.pt").is_file():
        return "gate", {"grasp_checkpoint": str(grasp)}, "integrated: gating network blending reach and grasp", gate
    if (grasp / "model.pt").is_file():
        return "catch", {"after_switch": "agent", "switch_time": (0.15, 0.15)}, \
            "hand-coded switch at T = 0.15 s to the grasping policy (no gating network shipped)", grasp
    return "catch", {"after_switch": "scripted", "switch_time": (0.15, 0.15)}, \
        "scripted finger closing at T = 0.15 s (no grasping policy shipped)", None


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
    from warpcatch.assets.objects import load_catalog
    from warpcatch.assets.robots import resolve_robot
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
    robot = resolve_robot(args.robot)
    mjcf = out / f"{robot.name}.xml"
    convert_urdf(robot.urdf, spec_path=robot.spec, out_path=mjcf)
    task_name, opts, label, ckpt = _system(args.robot)
    policy = None
    if ckpt is not None:
        from warpcatch.evaluation.table1 import module_episode
        from warpcatch.policies import load_policy

        policy = load_policy(ckpt)
        # the exact observations and unperturbed throws, whatever the module was trained with
        opts = {**module_episode(policy, ("after_switch",)), **opts}
    elif args.robot:  # the scripted grasp: no module's episode says which robot
        opts = {**opts, "robot": args.robot}
    frames, clips, rows, traces = [], [], [], []
    poster = None
    from warpcatch.render import FrameRenderer, camera, caption, renderer_class, scene_option

    Renderer = renderer_class() if dc.video else None
    video_note = None
    scenario = "integrated" if task_name == "gate" else "hand-coded switch"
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
        renderer = None
        if Renderer is not None and video_note is None:
            try:
                renderer = Renderer(task.sim.mjm, height=dc.height // 2, width=dc.width // 2)
            except Exception as e:  # no OpenGL context: no video, say so
                video_note = f"no video: MuJoCo's renderer failed ({type(e).__name__}: {str(e)[:80]})"
        close_up = FrameRenderer(dc.width, dc.height, "hand") if renderer is not None else None
        world_clips = [[] for _ in range(n)]
        last_tile = [np.zeros((dc.height // 2, dc.width // 2, 3), np.uint8) for _ in range(n)]
        raw_last: dict = {}  # world -> (its last close-up frame uncaptioned, its step)
        clip_dist = [[] for _ in range(n)]  # per clip frame: the object's distance to the grasp centre

        def clip_title(w, k, group=group, task=task):
            name = group[int(task.world_objects[w])]
            return [f"{name} - {scenario} - throw {w % dc.throws + 1}",
                    f"t = {(k + 1) * task.dt:.2f} s since the release"]

        ended = np.zeros(n, bool)  # a world's episode is over: its later samples are the next throw's
        ends = {}
        lookat = task.grasp_centre().copy()
        cam, vis = camera("overview"), scene_option()
        for k in range(task.max_episode_steps):
            act = policy(obs) if policy is not None else np.zeros((n, task.act_dim), np.float32)
            r = task.step(act)
            v = task.sim.views
            for w in np.flatnonzero(r.done & ~ended):
                ends[int(w)] = r  # the step that ended world w (its outcome; its views: the next throw)
            ended |= r.done
            live = ~ended
            closest = np.where(live, np.minimum(closest, np.linalg.norm(v["obj_pos"] - task.grasp_centre(), axis=1)),
                               closest)
            speed["t"].append(len(speed["t"]) * task.dt)
            speed["hand"].append(np.where(live, np.linalg.norm(v["palm_linvel"], axis=1), np.nan))
            speed["object"].append(np.where(live, np.linalg.norm(v["obj_linvel"], axis=1), np.nan))
            if renderer is not None and live.any():
                lookat = 0.8 * lookat + 0.2 * task.grasp_centre()  # the camera follows the hand, smoothly
                for w in np.flatnonzero(live):  # an ended world's tile stays at its last frame
                    mjm, mjd = task.sim.to_mujoco(w)
                    renderer.update_scene(mjd, camera=cam, scene_option=vis)
                    last_tile[w] = renderer.render().copy()
                    f = close_up.frame(mjm, mjd, lookat=lookat[w])
                    if f is not None:
                        raw_last[w] = (f, k)
                        clip_dist[w].append(float(np.linalg.norm(v["obj_pos"][w] - task.grasp_centre()[w])))
                        world_clips[w].append(caption(f, clip_title(w, k), [f"slow motion {SLOW_MOTION:g}x"]))
                frames.append(_mosaic(last_tile))
            obs = r.obs
            if ended.all():
                break
        if renderer is not None:
            renderer.close()
            close_up.close()
        for w in range(n):
            name = group[int(task.world_objects[w])]
            res = ends.get(w, r)  # the step that ended the world's episode
            sw = int(res.info["switch_step"][w])
            caught, failure = bool(res.success[w]), FAILURES[int(res.info["failure"][w])]
            rows.append({"object": name, "throw": "mean" if w % dc.throws == 0 else "random",
                         "caught": caught, "failure": failure,
                         "switch_time_s": None if sw < 0 else round(sw * task.dt, 3),
                         "closest_to_grasp_centre_m": round(float(closest[w]), 4)})
            traces.append({"object": name, "caught": caught, "switch_step": sw,
                           "t": speed["t"], "hand": [float(x[w]) for x in speed["hand"]],
                           "object_speed": [float(x[w]) for x in speed["object"]]})
            if world_clips[w]:
                outcome = "CAUGHT" if caught else f"not caught: {failure}"
                f, k = raw_last[w]
                end = caption(f, clip_title(w, k), [f"{outcome} - slow motion {SLOW_MOTION:g}x"])
                hold = int(round(HOLD_LAST_S * SLOW_MOTION / task.dt))
                if poster is None and caught:  # the README's picture: a caught throw as the object arrives
                    arrive = next((i for i, d in enumerate(clip_dist[w]) if d < 0.15), len(clip_dist[w]) - 1)
                    poster = world_clips[w][max(0, arrive - 1)]
                clips += world_clips[w] + [end] * hold
        task.close()
    files = {}
    if frames:
        import imageio.v2 as imageio

        h = max(f.shape[0] for f in frames)
        wmax = max(f.shape[1] for f in frames)
        padded = [np.pad(f, ((0, h - f.shape[0]), (0, wmax - f.shape[1]), (0, 0))) for f in frames]
        imageio.mimwrite(out / "overview.mp4", padded, fps=50, macro_block_size=1)
        files["overview_video"] = str(out / "overview.mp4")
    if clips:
        import imageio.v2 as imageio

        fps = SLOW_MOTION / (1.0 / 50.0)  # one control step (20 ms) per frame, shown SLOW_MOTION x as fast
        imageio.mimwrite(out / "catch.mp4", clips, fps=fps, macro_block_size=1)
        imageio.imwrite(out / "first_frame.png", poster if poster is not None else clips[0])
        files["video"] = str(out / "catch.mp4")
        files["first_frame"] = str(out / "first_frame.png")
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
