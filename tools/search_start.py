"""Search the arm's start configuration for the best catchability ceiling (docs/catchability.md).

    PYTHONPATH=. python tools/search_start.py [--robot NAME|DIR] [--throws 100] [--search-seed 0] [--final-throws 1000]
        [--final-seed 7]

Runs :func:`warpcatch.analysis.catchability.search_start` (the mean ceiling over the training
objects, few throws, ``--search-seed``) for the robot (default the Panda; ``docs/robots.md``),
then evaluates the robot's spec start pose and the best few
found on more throws of another seed, and prints one JSON object. Analysis only: it changes
no file of the robot.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np


def main(argv=None) -> int:
    from warpcatch.analysis import catchability as K
    from warpcatch.io_util import json_text

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--throws", type=int, default=100, help="throws per object during the search")
    ap.add_argument("--final-throws", type=int, default=1000)
    ap.add_argument("--final-seed", type=int, default=7)
    ap.add_argument("--finalists", type=int, default=5)
    ap.add_argument("--random-samples", type=int, default=20000)
    ap.add_argument("--task-samples", type=int, default=4000)
    ap.add_argument("--screen", type=int, default=24)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--search-seed", type=int, default=0, help="seed of the throws and of the candidates")
    ap.add_argument("--min-x", type=float, default=-float("inf"), help="m: catch points only this far in front")
    ap.add_argument("--robot", default=None, help="robot: a shipped robot's name, a folder or a spec .toml")
    args = ap.parse_args(argv)
    log = lambda *a: print(*a, file=sys.stderr, flush=True)  # noqa: E731
    t0 = time.perf_counter()
    model = K.CatchModel(robot=args.robot)
    cfg = K.CatchabilityConfig(throws=args.throws, seed=args.search_seed, objects=K.TRAINING_OBJECTS,
                               min_x=args.min_x, **({"robot": args.robot} if args.robot else {}))
    res = K.search_start(model, cfg, random_samples=args.random_samples, task_samples=args.task_samples,
                         screen=args.screen, task_screen=args.screen, rounds=args.rounds,
                         seed=args.search_seed, extra=[K.shipped_start(args.robot)], log=log)
    t_search = time.perf_counter() - t0
    final_cfg = dataclasses.replace(cfg, throws=args.final_throws, seed=args.final_seed)
    fl = model.flights(final_cfg, K.TRAINING_OBJECTS)
    shipped = np.asarray(K.shipped_start(args.robot))
    finalists = [shipped] + [q for _, q, _, _ in res["tried"][: args.finalists]]
    out = []
    for q in finalists:
        r = model.evaluate(q, fl, final_cfg)
        shares = {n: r[n]["share"] for n in K.TRAINING_OBJECTS}
        search = next((s for s, qq, _, _ in res["tried"] if np.array_equal(qq, q)), None)
        checks = K.start_pose_checks(model, q[None])
        out.append({"q": [round(float(x), 4) for x in q], "search_mean": search,
                    "final_mean": float(np.mean(list(shares.values()))), "final": shares,
                    "checks": {k: v[0].item() for k, v in checks.items()}})
        log(f"  final {out[-1]['final_mean']:.3f} (search {search}) q {out[-1]['q']}")
    print(json_text({"robot": args.robot or "panda_allegro", "min_x": args.min_x,
                     "search_throws": args.throws, "search_seed": args.search_seed, "final_throws": args.final_throws,
                     "final_seed": args.final_seed, "evaluated": len(res["tried"]),
                     "random_feasible": res["random_feasible"], "task_feasible": res["task_feasible"],
                     "search_seconds": t_search, "seconds": time.perf_counter() - t0, "finalists": out}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
