"""Replays of evaluated throws: record them step by step, render one to MP4, or write a page to scrub.

``warpcatch eval catch --scenario S --record N --out DIR`` keeps each object's first N throws
(caught and failed alike) as ``DIR/records/S/OBJECT/throw_K_OUTCOME.npz``
(:func:`save_record`): per 50 Hz control step, the simulator's joint positions (robot and
object), the predicted trajectory the target selector holds (positions and which are valid),
the chosen target pose and whether there is one, and the grasping share of control (the gate's
``w_g``; 0 or 1 with the hand-coded switch); and the throw's outcome, seed and system.

``warpcatch replay FILE.npz`` renders one to MP4 (:func:`render_mp4`: the catch scene rebuilt
for the record's object, MuJoCo's offscreen renderer, a camera following the hand, the
predicted trajectory and the target drawn into the scene, a caption per frame) and/or a
self-contained HTML page (:func:`write_html`): the robot's and the object's geoms per step as
primitives, drawn by a small script of our own on a 2-D canvas (no library, no network), with a
slider to scrub, play, drag to turn the view and the wheel to zoom; the predicted trajectory,
the target and the switch are drawn with them. The page is tested in headless Chromium
(tests/test_replay.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from warpcatch.errors import WarpcatchError, fail

RECORD_FORMAT = "warpcatch-throw-record"
RECORD_VERSION = 1


class EpisodeRecorder:
    """Keeps worlds ``worlds`` of a catching task's batch step by step (their first episode)."""

    def __init__(self, task, worlds):
        self.task = task
        self.worlds = np.asarray(worlds, np.int64)
        self.steps: list[dict] = []

    def after_step(self, live) -> None:
        """Call after each task step; ``live``: the worlds whose episode goes on (a world's
        sample from the step that ended its episode is the next throw's and is not kept)."""
        t, w = self.task, self.worlds
        sel = t.selector
        self.steps.append({
            "live": np.asarray(live, bool)[w].copy(),
            "qpos": t.sim.d.qpos.numpy()[w].astype(np.float32),
            "traj": sel.traj[w, :, 0:3].astype(np.float32),
            "traj_valid": sel.traj_valid[w].copy(),
            "target": np.concatenate([sel.target_pos[w], sel.target_quat[w]], 1).astype(np.float32),
            "have": sel.have[w].copy(),
            "w_g": np.asarray(getattr(t, "w_g", t.phase), np.float32)[w].copy(),
        })

    def finish(self, out: dict, seed: int, task_name: str, objects: tuple) -> list[dict]:
        """One record per world (:func:`save_record`'s fields), its steps up to its episode's end."""
        from warpcatch.tasks.catch import FAILURES

        t = self.task
        recs = []
        for i, w in enumerate(self.worlds):
            keep = [s for s in self.steps if s["live"][i]]
            if not keep:
                continue
            stack = {k: np.stack([s[k][i] for s in keep]) for k in keep[0] if k != "live"}
            recs.append({**stack, "dt": float(t.dt), "world": int(w), "seed": int(seed), "task": task_name,
                         "object": objects[int(t.variant[w])], "objects": list(objects), "robot": t.cfg.robot,
                         "success": bool(out["success"][w]), "failure": FAILURES[int(out["failure"][w])],
                         "switch_step": int(out["switch_step"][w])})
        return recs


ARRAYS = ("qpos", "traj", "traj_valid", "target", "have", "w_g")


def outcome(rec: dict) -> str:
    return "caught" if rec["success"] else rec["failure"]


def save_record(path, rec: dict) -> Path:
    """One throw's record as ``.npz``: the arrays, and the rest as a JSON string ``meta``."""
    from warpcatch.io_util import write_bytes_atomic

    meta = {k: v for k, v in rec.items() if k not in ARRAYS}
    meta.update(format=RECORD_FORMAT, version=RECORD_VERSION)
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, meta=np.array(json.dumps(meta)), **{k: np.asarray(rec[k]) for k in ARRAYS})
    path = Path(path)
    write_bytes_atomic(path, buf.getvalue())
    return path


def load_record(path) -> dict:
    """A record written by :func:`save_record` (one-line errors for anything else)."""
    path = Path(path)
    if not path.is_file():
        raise fail(path, "no such record (warpcatch eval catch --record N --out DIR writes them)")
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            rec = {k: z[k] for k in ARRAYS}
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as e:
        raise fail(path, f"not a throw record ({type(e).__name__})") from None
    if meta.get("format") != RECORD_FORMAT or int(meta.get("version", 0)) > RECORD_VERSION:
        raise fail(path, f"not a throw record of this version (format {meta.get('format')!r})")
    return {**meta, **rec}


def write_records(out_dir, cells: list[dict]) -> list[str]:
    """``OUT/records/SCENARIO/OBJECT/throw_K_OUTCOME.npz`` for every record of ``cells``."""
    paths = []
    for c in cells:
        for k, rec in enumerate(c.get("records") or []):
            p = Path(out_dir) / "records" / c["scenario"] / c["object"] / f"throw_{k}_{outcome(rec)}.npz"
            paths.append(str(save_record(p, rec)))
    return paths


# --- the scene of a record -------------------------------------------------------------------
def record_scene(rec: dict):
    """(MjModel, MjData) of the catch scene with the record's robot (records from before there was
    a choice: the default robot) and object, its qpos layout checked."""
    import mujoco

    from warpcatch.assets.robots import robot_scene_config
    from warpcatch.assets.scene import build_scene

    scene = build_scene(objects=(rec["object"],), config=robot_scene_config(rec.get("robot") or None))
    mjm = scene.mjm
    if rec["qpos"].shape[1] != mjm.nq:
        raise WarpcatchError(f"record of {rec['object']}: {rec['qpos'].shape[1]} joint positions, the scene has "
                             f"{mjm.nq} (recorded with another robot or model)")
    return mjm, mujoco.MjData(mjm), scene


def _caption_lines(rec: dict, k: int) -> tuple[list[str], list[str]]:
    t = (k + 1) * rec["dt"]
    top = [f"{rec['object']} - {rec.get('scenario', rec['task'])} - seed {rec['seed']} world {rec['world']}",
           f"t = {t:.2f} s   grasping share w_g = {float(rec['w_g'][k]):.2f}"]
    end = k == len(rec["qpos"]) - 1
    bottom = [("CAUGHT" if rec["success"] else f"not caught: {rec['failure']}") if end else
              ("switched to grasping" if rec["switch_step"] >= 0 and k >= rec["switch_step"] else "reaching")]
    return top, bottom


def _add_overlay(scn, rec: dict, k: int) -> None:
    """The predicted trajectory (small spheres) and the target (a larger one) into MuJoCo's scene."""
    import mujoco

    def sphere(pos, size, rgba):
        if scn.ngeom >= scn.maxgeom:
            return
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([size, 0, 0]), np.asarray(pos, np.float64),
                            np.eye(3).ravel(), np.asarray(rgba, np.float32))
        scn.ngeom += 1

    traj, ok = rec["traj"][k], rec["traj_valid"][k]
    for p in traj[ok][::3]:
        sphere(p, 0.008, (0.1, 0.5, 1.0, 0.8))
    if rec["have"][k]:
        sphere(rec["target"][k, :3], 0.02, (0.1, 0.9, 0.2, 0.9))


def render_mp4(rec: dict, path, width: int = 640, height: int = 480, slow_motion: float = 0.25) -> Path:
    """The record as an MP4 (see the module docstring); ``slow_motion`` x real time."""
    import imageio.v2 as imageio
    import mujoco

    from warpcatch.io_util import write_bytes_atomic
    from warpcatch.render import FrameRenderer, caption

    mjm, mjd, scene = record_scene(rec)
    r = FrameRenderer(width, height, "hand")
    frames = []
    lookat = None
    try:
        for k in range(len(rec["qpos"])):
            mjd.qpos[:] = rec["qpos"][k]
            mujoco.mj_forward(mjm, mjd)
            hand = np.array(mjd.site_xpos[scene.palm_site])  # the camera follows the palm, smoothly
            lookat = hand if lookat is None else 0.8 * lookat + 0.2 * hand
            f = r.frame(mjm, mjd, lookat=lookat, overlay=lambda scn, k=k: _add_overlay(scn, rec, k))
            if f is None:
                raise WarpcatchError(f"replay: MuJoCo's renderer has no OpenGL context here ({r.error})")
            frames.append(caption(f, *_caption_lines(rec, k)))
    finally:
        r.close()
    import io

    buf = io.BytesIO()
    frames += [frames[-1]] * int(round(1.0 * slow_motion / rec["dt"]))  # the outcome stays 1 s of video
    imageio.mimwrite(buf, frames, format="mp4", fps=slow_motion / rec["dt"], macro_block_size=1)
    path = Path(path)
    write_bytes_atomic(path, buf.getvalue())
    return path


# --- the page ----------------------------------------------------------------------------------
_GEOM_KIND = {2: "sphere", 3: "capsule", 5: "cylinder", 6: "box", 4: "ellipsoid", 7: "mesh"}


def page_data(rec: dict) -> dict:
    """What the page draws: each geom once (kind, size, colour, mesh), then per step every
    geom's position and rotation, the predicted trajectory, the target and w_g."""
    import mujoco

    mjm, mjd, scene = record_scene(rec)
    drawn = [g for g in range(mjm.ngeom) if int(mjm.geom_type[g]) in _GEOM_KIND
             and (mjm.geom_rbound[g] > 1e-3 or int(mjm.geom_type[g]) == 7)]
    obj_body = scene.object_body
    geoms = []
    for g in drawn:
        kind = _GEOM_KIND[int(mjm.geom_type[g])]
        is_obj = int(mjm.geom_bodyid[g]) == obj_body
        d = {"kind": kind, "size": [round(float(x), 5) for x in mjm.geom_size[g]], "object": is_obj,
             "rgb": [0.85, 0.15, 0.1] if is_obj else [0.6, 0.62, 0.66]}
        if kind == "mesh":
            m = int(mjm.geom_dataid[g])
            va, vn = int(mjm.mesh_vertadr[m]), int(mjm.mesh_vertnum[m])
            fa, fn = int(mjm.mesh_faceadr[m]), int(mjm.mesh_facenum[m])
            d["verts"] = np.round(mjm.mesh_vert[va:va + vn], 5).ravel().tolist()
            d["faces"] = mjm.mesh_face[fa:fa + fn].ravel().tolist()
        geoms.append(d)
    frames = []
    for k in range(len(rec["qpos"])):
        mjd.qpos[:] = rec["qpos"][k]
        mujoco.mj_kinematics(mjm, mjd)
        ok = rec["traj_valid"][k]
        frames.append({
            "pos": np.round(mjd.geom_xpos[drawn], 4).ravel().tolist(),
            "mat": np.round(mjd.geom_xmat[drawn], 4).ravel().tolist(),
            "traj": np.round(rec["traj"][k][ok], 4).ravel().tolist(),
            "target": np.round(rec["target"][k, :3], 4).tolist() if rec["have"][k] else None,
            "w_g": round(float(rec["w_g"][k]), 3)})
    return {"object": rec["object"], "scenario": rec.get("scenario", rec["task"]), "dt": rec["dt"],
            "seed": rec["seed"], "world": rec["world"], "outcome": "CAUGHT" if rec["success"] else
            f"not caught: {rec['failure']}", "switch_step": rec["switch_step"], "geoms": geoms, "frames": frames}


def write_html(rec: dict, path) -> Path:
    """The self-contained page (see the module docstring)."""
    from warpcatch.io_util import write_text_atomic

    data = json.dumps(page_data(rec), separators=(",", ":"))
    html = (_PAGE.replace("__TITLE__", f"{rec['object']}: {outcome(rec)}")
            .replace("__DATA__", data.replace("</", "<\\/")))
    path = Path(path)
    write_text_atomic(path, html)
    return path


from warpcatch.evaluation.replay_page import PAGE as _PAGE  # noqa: E402


# --- the command -------------------------------------------------------------------------------
def add_arguments(p) -> None:
    p.description = ("Replay a throw recorded by `warpcatch eval catch --record N --out DIR`: an MP4 (slowed "
                     "down, captioned, the predicted trajectory and the target drawn) and/or a self-contained HTML "
                     "page to scrub and turn in a browser.")
    p.add_argument("record", help="a record: DIR/records/SCENARIO/OBJECT/throw_K_OUTCOME.npz")
    p.add_argument("--mp4", default=None, help="write the video here (default: beside the record, .mp4)")
    p.add_argument("--html", default=None, help="write the page here (default: beside the record, .html)")
    p.add_argument("--no-mp4", action="store_true", help="only the page")
    p.add_argument("--no-html", action="store_true", help="only the video")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def main(args) -> int:
    from warpcatch.io_util import json_text

    rec = load_record(args.record)
    src = Path(args.record)
    out = {"record": str(src), "object": rec["object"], "outcome": outcome(rec), "steps": int(len(rec["qpos"]))}
    if not args.no_html:
        out["html"] = str(write_html(rec, args.html or src.with_suffix(".html")))
    if not args.no_mp4:
        out["mp4"] = str(render_mp4(rec, args.mp4 or src.with_suffix(".mp4")))
    print(json_text(out, indent=None) if args.json else "\n".join(f"{k}: {v}" for k, v in out.items()))
    return 0
