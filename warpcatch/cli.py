"""The ``warpcatch`` command.

Each subcommand lives in its own module, imported only when used (so ``warpcatch objects list``
does not pay for importing torch or compiling Warp kernels). A command module exposes
``add_arguments(parser)`` and ``main(args) -> int``. ``train`` and ``eval`` dispatch one level
further, on the module name (``warpcatch train reach``), to ``add_train_arguments``/``train_main``
and ``add_eval_arguments``/``eval_main``.

Bad input is handled here, once, for every command (docs/architecture.md, "Bad input"):
argparse errors, :class:`~warpcatch.errors.WarpcatchError` (configs that check themselves,
files that do not fit) and OS errors on user paths become one line on stderr and exit code
2; whatever the command created through :func:`warpcatch.io_util.prepare_dir` and friends is
removed again (:func:`warpcatch.io_util.command_outputs`). Engine chatter (MuJoCo warnings,
which MuJoCo would also write to ``MUJOCO_LOG.TXT`` in the current folder) is counted and
summarised in one line at the end.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from warpcatch.errors import WarpcatchError

DESCRIPTION = ("warpcatch: learn to catch objects in flight with a robot arm and hand (MuJoCo Warp, PPO), "
               "and run the catching system. Each COMMAND has its own -h.")


class DefaultsFormatter(argparse.HelpFormatter):
    """Help that shows each option's default, unless its text already says it."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("default" in text or action.default in (None, False, True, argparse.SUPPRESS, [])
                or not action.option_strings or text == argparse.SUPPRESS):
            return text
        return f"{text} (default %(default)s)" if text else "default %(default)s"


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``warpcatch train reach: error: ...``), exit code 2, the
    defaults in ``-h``, and a subcommand's one-line help as its description."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def add_subparsers(self, **kwargs):
        action = super().add_subparsers(**kwargs)
        add = action.add_parser

        def add_parser(name, **kw):
            if kw.get("help") and not kw.get("description"):
                kw["description"] = _sentence(kw["help"])
            return add(name, **kw)

        action.add_parser = add_parser
        return action

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} -h)\n")


def _sentence(text: str) -> str:
    text = text.strip()
    return text[:1].upper() + text[1:] + ("" if text.endswith(".") else ".")


COMMANDS = {
    "convert": ("warpcatch.assets.convert", "convert a URDF (+ sidecar spec) to MJCF"),
    "assemble": ("warpcatch.assets.assemble", "mount a hand URDF on an arm URDF: one arm-hand URDF"),
    "objects": ("warpcatch.assets.objects_cli", "list or import catchable objects"),
    "demo": ("warpcatch.demo", "throw an object at the arm and report what happened"),
    "bench": ("warpcatch.bench", "speed benchmarks (ratios against references, same run)"),
    "data": ("warpcatch.learn.data", "record datasets (flights, quality)"),
    "replay": ("warpcatch.evaluation.replay", "replay a recorded throw as an MP4 and a page to scrub in a browser"),
}
# what each `warpcatch train|eval NAME` does (its -h description where the module gives none)
LEAF_DESCRIPTIONS = {
    ("train", "predictor"): "Train the object state predictor (paper III-A: an LSTM over the object's recent states, "
                            "window or stream mode) on a `warpcatch data flights` folder.",
    ("eval", "predictor"): "Evaluate a state predictor against the physics baselines (projectile, damped fit) on "
                           "held-out flights: position and orientation errors over the horizon.",
    ("eval", "reach"): "Evaluate a reaching policy (paper III-C) on sampled pre-catch poses: success, time to "
                       "reach, terminations.",
    ("eval", "quality"): "Evaluate a catching pose quality network (paper III-B) on a held-out quality dataset: "
                         "rank correlation and the regret of its top choice.",
    ("eval", "grasp"): "Evaluate a grasping policy (paper III-D) on the catching task with the hand-coded switch, "
                       "beside the scripted-grasp and no-grasp baselines.",
    ("eval", "gate"): "Evaluate a gating network (paper III-E) on the catching task, and draw its weights over "
                      "time (Fig. 10).",
    ("eval", "catch"): "Evaluate the whole catching system in one of Table I's scenarios, per object.",
    ("eval", "table1"): "Reproduce the paper's Table I: every scenario x every object, with the paper's figures "
                        "beside ours.",
}

# name -> module providing add_train_arguments/train_main and add_eval_arguments/eval_main
LEARNERS = {
    "predictor": "warpcatch.learn.predictor",
    "reach": "warpcatch.learn.reach",
    "quality": "warpcatch.learn.quality",
    "grasp": "warpcatch.learn.grasp",
    "gate": "warpcatch.learn.gate",
}


# training that is not of one module: name -> module (add_train_arguments / train_main)
PIPELINES = {
    "all": "warpcatch.pipeline",
}

# evaluations that are not of one module: name -> (module, function prefix: add_{p}_arguments / {p}_main)
EVALUATIONS = {
    "catch": ("warpcatch.evaluation.table1", "eval"),
    "table1": ("warpcatch.evaluation.table1", "table1"),
    "robot": ("warpcatch.evaluation.robot", "robot"),
}


def _learner_parsers(sub, verb: str) -> None:
    extra = EVALUATIONS if verb == "eval" else {name: (mod, "train") for name, mod in PIPELINES.items()}
    p = sub.add_parser(verb, help=f"{verb} a module ({', '.join([*LEARNERS, *extra])})")
    lsub = p.add_subparsers(dest="learner", required=True, metavar="MODULE")
    for name, modname in LEARNERS.items():
        lp = lsub.add_parser(name, help=f"{verb} the {name} module")
        lp.set_defaults(_module=modname, _verb=verb)
    for name, (modname, prefix) in extra.items():
        lp = lsub.add_parser(name, help=f"evaluate: {name}" if verb == "eval" else "every module, then Table I")
        lp.set_defaults(_module=modname, _verb=prefix)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="warpcatch", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (modname, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_)
        p.set_defaults(_module=modname, _verb=None)
    _learner_parsers(sub, "train")
    _learner_parsers(sub, "eval")
    return parser


def main(argv: list[str] | None = None) -> int:
    import os

    # MuJoCo's offscreen renderer (demo videos, task renders) needs its OpenGL platform chosen
    # before mujoco is imported: without a display, software EGL
    if not os.environ.get("DISPLAY"):
        os.environ.setdefault("MUJOCO_GL", "egl")
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    # Two-pass parse: find the command (and learner), then let its module add its own
    # arguments; `warpcatch COMMAND -h` must reach the module's parser, so the first pass
    # sees only the leading words.
    head = argv[:2] if argv[:1] in (["train"], ["eval"]) else argv[:1]
    if not head or any(a.startswith("-") for a in head):
        try:
            parser.parse_args(argv)  # prints help or the usage error
        except SystemExit as e:
            return int(e.code or 0)
        return 2
    try:
        ns = parser.parse_args(head)
    except SystemExit as e:  # -h or a usage error (already printed as one line)
        return int(e.code or 0)
    try:
        mod = importlib.import_module(ns._module)
    except ModuleNotFoundError as e:
        if e.name and e.name.startswith("warpcatch"):
            print(f"warpcatch: error: command not available in this build ({e.name})", file=sys.stderr)
            return 2
        raise
    # Rebuild the leaf parser with the module's arguments.
    depth = 1 if ns._verb is None else 2
    full = Parser(prog=" ".join(["warpcatch", *argv[:depth]]))
    if ns._verb is None:
        mod.add_arguments(full)
        rest = argv[1:]
        run = mod.main
    else:
        getattr(mod, f"add_{ns._verb}_arguments")(full)
        rest = argv[2:]
        run = getattr(mod, f"{ns._verb}_main")
    if not full.description:
        full.description = LEAF_DESCRIPTIONS.get(tuple(argv[:2])) or _sentence(_help_of(parser, argv[:depth]))
    try:
        args = full.parse_args(rest)
    except SystemExit as e:
        return int(e.code or 0)
    return run_command(run, args)


def _help_of(parser, words: list[str]) -> str:
    """The one-line help the first-pass parser gives the subcommand ``words``."""
    for w in words:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        helps = {c.dest: c.help for c in sub._choices_actions}
        text, parser = helps.get(w, ""), sub.choices[w]
    return text


def run_command(run, args) -> int:
    """Run one command under the shared bad-input handling (see the module docstring)."""
    import contextlib
    import os

    from warpcatch.assets.objects import USER_CATALOG_ENV
    from warpcatch.io_util import command_outputs, json_stdout

    warnings = _count_mujoco_warnings()
    catalog_env = os.environ.get(USER_CATALOG_ENV)
    try:
        # --json: native messages (MuJoCo Warp's overflow warnings) go to stderr, not into the document
        with command_outputs(), (json_stdout() if getattr(args, "json", False) is True else contextlib.nullcontext()):
            if getattr(args, "catalog", None) is not None:  # --catalog: the user catalog, shards inherit it
                from warpcatch.assets.objects import use_user_catalog

                use_user_catalog(args.catalog)
            return int(run(args) or 0)
    except WarpcatchError as e:
        return _fail(str(e))
    except OSError as e:
        if isinstance(e, BrokenPipeError):  # `warpcatch objects list | head`
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        if e.filename is None:
            raise
        where = e.filename if e.filename2 is None else f"{e.filename} -> {e.filename2}"
        return _fail(f"{where}: {e.strerror or e}")
    except MemoryError:
        return _fail("out of memory (ask for less: fewer worlds, flights or episodes)")
    except KeyboardInterrupt:
        print("warpcatch: interrupted", file=sys.stderr)
        return 130
    finally:
        if catalog_env is None:  # the command's --catalog ends with it (in-process callers, tests)
            os.environ.pop(USER_CATALOG_ENV, None)
        else:
            os.environ[USER_CATALOG_ENV] = catalog_env
        if warnings["count"]:
            first = warnings["first"].strip().splitlines()[0] if warnings["first"] else ""
            print(f"warpcatch: note: MuJoCo warned {warnings['count']} time(s) (first: {first})", file=sys.stderr)


def _fail(message: str) -> int:
    line = " ".join(str(message).split())  # one line, whatever the message held
    print(f"warpcatch: error: {line}", file=sys.stderr)
    return 2


def _count_mujoco_warnings() -> dict:
    """Route MuJoCo C's warnings into a count (instead of stderr and ``MUJOCO_LOG.TXT``)."""
    state = {"count": 0, "first": None}
    try:
        import mujoco
    except ImportError:  # pragma: no cover - mujoco is a dependency
        return state

    def handler(msg):
        state["count"] += 1
        if state["first"] is None:
            state["first"] = msg if isinstance(msg, str) else msg.decode(errors="replace")

    mujoco.set_mju_user_warning(handler)
    return state


if __name__ == "__main__":
    sys.exit(main())
