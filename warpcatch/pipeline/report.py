"""The one-page report of a ``warpcatch train all`` run: every stage, its time and its figure,
beside the shipped system's and the paper's (``DIR/report.md`` and ``DIR/report.json``).

Read only from the run's files (each stage's ``stage.json`` and its outputs' manifests) and the
shipped checkpoints' manifests, so it can be rewritten at any time
(:func:`write_report`). The paper's Table I figure of a row is its mean over the objects the
run threw (the paper's per-object cells), not its 18-object mean, when the run threw fewer.
"""

from __future__ import annotations

from pathlib import Path

from warpcatch.paths import shipped_checkpoint
from warpcatch.pipeline import STAGE_FILE, STAGES, _fmt_s, _read_json

# every figure's unit, as its key says: module rates are fractions, Table I is in percent (the paper's)
UNITS = {"*_rate": "fraction of episodes, 0-1", "*_percent": "percent of throws, 0-100", "*_mm_*": "millimetres",
         "*_s": "seconds", "quality_spearman_median": "rank correlation, -1-1",
         "quality_top1_regret_median": "the quality score's own units (paper eq. 1)"}


def _get(doc, *keys):
    for k in keys:
        if not isinstance(doc, dict):
            return None
        doc = doc.get(k)
    return doc


def module_figures(manifests: dict) -> dict:
    """The headline figure of each module from its manifest (None where it has none)."""
    pred, reach, qual, grasp, gate = (manifests.get(k) for k in ("predictor", "reach", "quality", "grasp", "gate"))
    lstm = _get(pred, "evaluation", "position_error_m", "lstm")
    at = None if not isinstance(lstm, dict) else lstm.get("0.2")
    return {
        "predictor_position_error_mm_0.2s": None if at is None else 1000.0 * at,
        "reach_success_rate": _get(reach, "evaluation", "success_rate"),
        "quality_spearman_median": _get(qual, "evaluation", "spearman_median"),
        "quality_top1_regret_median": _get(qual, "evaluation", "top1_regret_median"),
        "grasp_success_rate": _get(grasp, "evaluation", "success_rate"),
        "gate_success_rate": _get(gate, "evaluation", "success_rate"),
        "steps": {k: _get(manifests.get(k), "steps") for k in ("reach", "grasp", "gate")},
        # the throws each policy's evaluation ran: two figures compare only on the same ones
        "evaluated_on": {k: _evaluated_on(manifests.get(k)) for k in ("grasp", "gate")},
    }


def _evaluated_on(manifest) -> dict | None:
    """The evaluation's seed, episodes per object and objects (None without an evaluation)."""
    ev = _get(manifest, "evaluation")
    if not isinstance(ev, dict):
        return None
    return {"eval_seed": ev.get("eval_seed"), "episodes_per_object": ev.get("episodes_per_object"),
            "objects": sorted(ev.get("per_object") or ev.get("objects") or [])}


def _run_manifests(run: Path) -> dict:
    return {k: _read_json(run / k / "out" / ("predictor.json" if k == "predictor" else "model.json"))
            for k in ("predictor", "reach", "quality", "grasp", "gate")}


def _shipped(module: str, robot, name: str):
    """The shipped manifest of ``robot``'s module (None where that robot has none yet)."""
    from warpcatch.errors import WarpcatchError

    try:
        return _read_json(shipped_checkpoint(module, robot) / name)
    except WarpcatchError:
        return None


def _shipped_manifests(robot=None) -> dict:
    return {"predictor": _shipped("predictor_stream", robot, "predictor.json"),
            **{k: _shipped(k, robot, "model.json") for k in ("reach", "quality", "grasp", "gate")}}


def build_report(run) -> dict:
    """The report as plain data (see the module docstring)."""
    from warpcatch.evaluation.table1 import PAPER_TABLE1, paper_mean

    run = Path(run)
    meta = _read_json(run / "run.json") or {}
    stages = []
    manifests = _run_manifests(run)
    for s in STAGES:
        doc = _read_json(run / s.name / STAGE_FILE)
        stages.append({"stage": s.name, "what": s.what, "done": doc is not None,
                       "wall_time_s": None if doc is None else doc.get("wall_time_s"),
                       "attempts": len(_get(doc, "attempts") or []) or None,
                       # a PPO stage's training over all its attempts (its manifest's, carried over resumes)
                       "training_wall_time_s": None if doc is None or not s.resumable
                       else _get(manifests.get(s.name), "wall_time_s"),
                       "commands": None if doc is None else doc.get("commands"),
                       "reused_from": _get(doc, "reused_from", "run")})
    t1 = _read_json(run / "table1" / "out" / "table1.json")
    rows = {}
    objects = list((t1 or {}).get("objects") or [])
    robot = meta.get("robot")  # the run's robot: compared with that robot's shipped system, if any
    shipped_t1 = _get(_shipped("gate", robot, "model.json"), "evaluation_table1") or {}
    shipped_means = shipped_t1.get("mean_success_percent") or {}
    # a --reuse run's baseline: the run it copied its early stages from, on the same throws, so
    # the difference is this run's lever (and PPO's seed-to-seed spread)
    base_run = _get(meta, "reused", "run")
    base_t1 = _read_json(Path(base_run) / "table1" / "out" / "table1.json") if base_run else None
    if base_t1 is not None and (base_t1.get("objects") != objects or base_t1.get("trials") != (t1 or {}).get("trials")
                                or base_t1.get("seed") != (t1 or {}).get("seed")):
        base_t1 = None  # other throws: not a baseline
    for sc in PAPER_TABLE1:
        ours = _get(t1, "table", sc, "avg")
        paper = paper_mean(sc, objects)
        rows[sc] = {"run_percent": ours, "shipped_18_objects_percent": shipped_means.get(sc),
                    "paper_same_objects_percent": paper}
        if base_t1 is not None:
            base = _get(base_t1, "table", sc, "avg")
            rows[sc]["reused_run_percent"] = base
            rows[sc]["minus_reused_run_percent"] = None if None in (ours, base) else ours - base
            rows[sc]["difference_standard_error_percent"] = difference_se(ours, base, len(objects) * t1["trials"])
    run_fig = module_figures(manifests)
    ship_fig = module_figures(_shipped_manifests(robot))
    per_object = _per_object(t1, base_t1, "integrated")
    return {"run": str(run), "budget": meta.get("budget"), "recipe": meta.get("recipe"),
            "train_objects": meta.get("train_objects", "paper"), "units": UNITS,
            "stages": stages,
            # a resumed PPO stage counts its training over all attempts (its record: the last attempt's)
            "total_stage_time_s": round(sum(max(s["wall_time_s"] or 0.0, s["training_wall_time_s"] or 0.0)
                                            for s in stages), 1),
            "reused": meta.get("reused"),
            "modules": {"run": run_fig, "shipped": ship_fig,
                        **({"reused_run": module_figures(_run_manifests(Path(base_run)))} if base_run else {})},
            "table1": {"objects": objects, "trials": (t1 or {}).get("trials"), "rows": rows,
                       "integrated_per_object": per_object,
                       "shipped_trials": shipped_t1.get("trials"), "shipped_command": shipped_t1.get("command")}}


# the catching task's failure reasons (warpcatch/tasks/catch.py FAILURES, less "none"; not
# imported: that module loads the simulator, 3.6 s, and this one reads files only), in the
# report's column order
FAILURES = ("floor", "slip", "timeout", "imbalance", "never_reached", "collision")


def _per_object(t1, base_t1, scenario: str) -> list:
    """Each object's success (percent) and failure counts in ``scenario``, with the reused
    run's success where there is one (the lever's per-object effect)."""
    row = _get(t1, "table", scenario) or {}
    per, fails = row.get("per_object") or {}, row.get("failures_per_object") or {}
    base = _get(base_t1, "table", scenario, "per_object") or {}
    out = []
    for obj in (t1 or {}).get("objects") or []:
        entry = {"object": obj, "run_percent": per.get(obj), **{f: (fails.get(obj) or {}).get(f) for f in FAILURES}}
        if base_t1 is not None:
            entry["reused_run_percent"] = base.get(obj)
        out.append(entry)
    return out


def difference_se(a_percent, b_percent, throws: int) -> float | None:
    """The standard error (percent) of the difference of two success rates, each over ``throws``
    independent throws: sqrt(p1 (1 - p1) / n + p2 (1 - p2) / n)."""
    if None in (a_percent, b_percent) or not throws:
        return None
    p1, p2 = a_percent / 100.0, b_percent / 100.0
    return 100.0 * ((p1 * (1 - p1) + p2 * (1 - p2)) / throws) ** 0.5


def _f(v, fmt="{:.3f}"):
    return "" if v is None else fmt.format(v)


def report_markdown(rep: dict) -> str:
    trained_on = "the generated family" if rep.get("train_objects") == "family" else "the paper's four objects"
    ru = rep.get("reused")
    reused = (f", {', '.join(ru['stages'])} reused from `{ru['run']}` (commit {(ru.get('commit') or 'unknown')[:12]}, "
              "`train all --reuse`)") if ru else ""
    lines = [f"# `warpcatch train all` report: {rep['run']}", "",
             f"Budget `{rep['budget']}`, recipe `{rep['recipe']}`, the policies trained on "
             f"{trained_on}"
             f" (`--train-objects {rep.get('train_objects', 'paper')}`). Stage times sum to "
             f"{_fmt_s(rep['total_stage_time_s'])} (a resumed policy stage: its training over all attempts)"
             f"{reused}.", "",
             "| stage | what | time | command(s) |", "|---|---|---|---|"]
    for s in rep["stages"]:
        cmds = "<br>".join(f"`{c}`" for c in (s["commands"] or [])) or "(not run)"
        t = _fmt_s(s["wall_time_s"]) if s["wall_time_s"] is not None else ""
        if t and (s.get("attempts") or 1) > 1:  # a resumed stage: its record holds the last attempt's time
            t += f" (its last of {s['attempts']} attempts"
            if s.get("training_wall_time_s"):
                t += f"; training {_fmt_s(s['training_wall_time_s'])} over all"
            t += ")"
        if s.get("reused_from"):
            t += f" (in {s['reused_from']}, reused)"
        lines.append(f"| {s['stage']} | {s['what']} | {t} | {cmds} |")
    m_run, m_ship = rep["modules"]["run"], rep["modules"]["shipped"]
    m_base = rep["modules"].get("reused_run")  # a --reuse run: the run it reuses, whose later modules it retrains
    others = [m_base, m_ship] if m_base is not None else [m_ship]
    lines += ["", "## Modules", "", "Success rates are fractions of episodes (0-1); Table I below is in percent.", "",
              "| figure | this run |" + (" reused run |" if m_base is not None else "") + " shipped |",
              "|---|---|" + ("---|" if m_base is not None else "") + "---|"]

    def cell(m, key):
        text = _f(m.get(key), "{:.4g}")
        policy = key.split("_")[0]
        if text and policy in ("grasp", "gate") and (m_run.get("evaluated_on") or {}).get(policy) != \
                (m.get("evaluated_on") or {}).get(policy):
            text += " (other throws: not comparable)"
        return text

    for key in ("predictor_position_error_mm_0.2s", "reach_success_rate", "quality_spearman_median",
                "quality_top1_regret_median", "grasp_success_rate", "gate_success_rate"):
        lines.append(f"| {key} | {_f(m_run.get(key), '{:.4g}')} | " + " | ".join(cell(m, key) for m in others) + " |")
    for k in ("reach", "grasp", "gate"):
        lines.append(f"| {k} PPO steps | {m_run['steps'].get(k) or ''} | "
                     + " | ".join(str(m["steps"].get(k) or "") for m in others) + " |")
    t = rep["table1"]
    objs = t["objects"]
    lines += ["", "## Table I (success, %)", "",
              f"This run: {len(objs)} object(s) x {t['trials']} throws"
              + (f" ({', '.join(objs)})" if 0 < len(objs) < 18 else "")
              + f". Shipped: 18 objects x {t['shipped_trials']} (`{t['shipped_command']}`). Paper: its mean over "
              "the same objects.",
              ]
    base = any("reused_run_percent" in r for r in t["rows"].values())
    if base:
        lines[-1] += (f" The run it reuses (`{rep['reused']['run']}`), on the same throws: this run's lever, "
                      "with the difference's standard error.")
        lines += ["", "| scenario | this run | reused run | this - reused | shipped | paper |",
                  "|---|---|---|---|---|---|"]
    else:
        lines += ["", "| scenario | this run | shipped | paper |", "|---|---|---|---|"]
    for sc, r in t["rows"].items():
        cells = [_f(r["run_percent"], "{:.1f}")]
        if base:
            d, se = r.get("minus_reused_run_percent"), r.get("difference_standard_error_percent")
            cells += [_f(r.get("reused_run_percent"), "{:.1f}"),
                      "" if d is None else f"{d:+.1f} ± {_f(se, '{:.1f}')}"]
        cells += [_f(r["shipped_18_objects_percent"], "{:.1f}"), _f(r["paper_same_objects_percent"], "{:.1f}")]
        lines.append(f"| {sc} | " + " | ".join(cells) + " |")
    per = t.get("integrated_per_object") or []
    if per:
        has_base = "reused_run_percent" in per[0]
        lines += ["", "### Integrated, per object (success %, failure counts)", "",
                  "| object | this run |" + (" reused run |" if has_base else "") + " "
                  + " | ".join(FAILURES) + " |",
                  "|---|---|" + ("---|" if has_base else "") + "---|" * len(FAILURES)]
        for e in per:
            cells = [_f(e["run_percent"], "{:.0f}")] + ([_f(e.get("reused_run_percent"), "{:.0f}")] if has_base else [])
            cells += ["" if e[f] is None else str(e[f]) for f in FAILURES]
            lines.append(f"| {e['object']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_report(run) -> dict:
    """``DIR/report.md`` and ``DIR/report.json``, atomically; returns the report with its paths."""
    from warpcatch.io_util import write_json_atomic, write_text_atomic

    run = Path(run)
    rep = build_report(run)
    write_json_atomic(run / "report.json", rep)
    write_text_atomic(run / "report.md", report_markdown(rep))
    rep["paths"] = {"md": str(run / "report.md"), "json": str(run / "report.json")}
    return rep
