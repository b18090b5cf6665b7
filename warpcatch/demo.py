"""``warpcatch demo``: convert the shipped robot, build the scene, throw objects at the arm.

For now the arm holds its start configuration (the policies come in later issues); the demo
reports, per throw, how close the object came to the palm, whether it touched the hand, and
where it ended.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from warpcatch.configs import Config, add_flags, flag_layer, resolve, spec


@dataclasses.dataclass(frozen=True)
class DemoConfig(Config):
    objects: tuple = spec(("cylinder0", "ball"), help="catalog objects, comma-separated")
    throws: int = spec(4, lo=1, hi=4096, help="worlds, one throw each")
    seconds: float = spec(1.0, lo=0.0, lo_open=True, hi=60.0, help="simulated time per throw, s")
    seed: int = spec(0, lo=0, help="random seed")
    device: str = spec("cpu", help="Warp device (cpu, cuda:0, ...)")


FLAGS = ("objects", "throws", "seconds", "seed", "device")


def add_arguments(p) -> None:
    add_flags(p, DemoConfig, FLAGS, prefix="demo")
    p.add_argument("--out", default="out/demo", help="folder for the converted MJCF and the report")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def main(args) -> int:
    from warpcatch.assets import scene as S
    from warpcatch.assets.objects import load_catalog
    from warpcatch.assets.urdf import convert_urdf
    from warpcatch.io_util import json_text, prepare_dir, write_json_atomic
    from warpcatch.sim import check_device
    from warpcatch.sim.simulator import SimConfig, Simulator

    dc = resolve(DemoConfig, layers=[flag_layer(args, DemoConfig, FLAGS, prefix="demo")])
    objects = load_catalog().check_names(dc.objects, "--objects")
    check_device(dc.device)
    out = prepare_dir(args.out)  # checked (and created) before any work; removed again on failure
    t0 = time.perf_counter()
    mjcf = out / "panda_allegro.xml"
    convert_urdf(S.ROBOT_URDF, spec_path=S.ROBOT_SPEC, out_path=mjcf)
    cfg = SimConfig(nworld=dc.throws, objects=objects, seed=dc.seed, device=dc.device, on_overflow="reset")
    sim = Simulator(cfg)
    n = sim.nworld
    # the mean throw first, then random ones
    th = cfg.throw.sample(np.random.default_rng(dc.seed), n)
    mean = cfg.throw.mean()
    for k in th:
        th[k][0] = mean[k][0]
    sim.reset(throws=th, variants=np.arange(n) % len(objects))
    t_build = time.perf_counter() - t0
    v = sim.views
    steps = max(1, int(round(dc.seconds / sim.control_dt)))
    min_dist = np.full(n, np.inf)
    touched = np.zeros(n, bool)
    floor_t = np.full(n, np.nan)
    t1 = time.perf_counter()
    for s in range(steps):
        sim.step()
        d = np.linalg.norm(v["obj_pos"] - v["palm_pos"], axis=1)
        min_dist = np.minimum(min_dist, d)
        touched |= v["robot_contact"].astype(bool)
        hit = v["floor_contact"].astype(bool) & np.isnan(floor_t)
        floor_t[hit] = (s + 1) * sim.control_dt
    t_sim = time.perf_counter() - t1
    rows = []
    for w in range(n):
        rows.append({
            "world": w,
            "object": objects[int(v["variant"][w])],
            "throw": "mean" if w == 0 else "random",
            "min_palm_distance_m": round(float(min_dist[w]), 4),
            "touched_robot": bool(touched[w]),
            "floor_hit_s": None if np.isnan(floor_t[w]) else round(float(floor_t[w]), 3),
            "final_pos_m": [round(float(x), 3) for x in v["obj_pos"][w]],
        })
    report = {
        "mjcf": str(mjcf),
        "throws": rows,
        "sim_seconds": dc.seconds,
        "control_steps": steps,
        "wall_build_s": round(t_build, 2),
        "wall_sim_s": round(t_sim, 2),
        "note": "arm holds its start configuration; catching policies arrive with later issues",
    }
    write_json_atomic(out / "report.json", report)
    if args.json:
        print(json_text(report, indent=None))
        return 0
    print(f"robot converted -> {mjcf}")
    print(f"scene: {len(objects)} object variant(s), {n} world(s), dt {sim.mjm.opt.timestep*1e3:.1f} ms, "
          f"control {1/sim.control_dt:.0f} Hz   (build {t_build:.1f} s, simulate {t_sim:.1f} s)")
    print(f"{'world':>5} {'object':<12} {'throw':<7} {'closest to palm':>15} {'touched':>8} {'floor at':>9}  "
          "final position")
    for r in rows:
        fl = "-" if r["floor_hit_s"] is None else f"{r['floor_hit_s']:.2f} s"
        print(f"{r['world']:>5} {r['object']:<12} {r['throw']:<7} {r['min_palm_distance_m']*100:>12.1f} cm "
              f"{'yes' if r['touched_robot'] else 'no':>8} {fl:>9}  {r['final_pos_m']}")
    print(f"report -> {out / 'report.json'}")
    return 0
