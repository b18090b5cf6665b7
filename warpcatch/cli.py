"""The ``warpcatch`` command.

Each subcommand lives in its own module, imported only when used (so ``warpcatch objects list``
does not pay for importing torch or compiling Warp kernels). A command module exposes
``add_arguments(parser)`` and ``main(args) -> int``. ``train`` and ``eval`` dispatch one level
further, on the module name (``warpcatch train reach``), to ``add_train_arguments``/``train_main``
and ``add_eval_arguments``/``eval_main``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from warpcatch.errors import WarpcatchError

COMMANDS = {
    "convert": ("warpcatch.assets.convert", "convert a URDF (+ sidecar spec) to MJCF"),
    "objects": ("warpcatch.assets.objects_cli", "list or import catchable objects"),
    "demo": ("warpcatch.demo", "throw an object at the arm and report what happened"),
    "bench": ("warpcatch.bench", "speed benchmarks (ratios against references, same run)"),
    "data": ("warpcatch.learn.flights", "record datasets (flights)"),
}
# name -> module providing add_train_arguments/train_main and add_eval_arguments/eval_main
LEARNERS = {
    "predictor": "warpcatch.learn.predictor",
    "reach": "warpcatch.learn.reach",
}


def _learner_parsers(sub, verb: str) -> None:
    p = sub.add_parser(verb, help=f"{verb} a module ({', '.join(LEARNERS)})")
    lsub = p.add_subparsers(dest="learner", required=True, metavar="MODULE")
    for name, modname in LEARNERS.items():
        lp = lsub.add_parser(name, help=f"{verb} the {name} module")
        lp.set_defaults(_module=modname, _verb=verb)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="warpcatch", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (modname, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_)
        p.set_defaults(_module=modname, _verb=None)
    _learner_parsers(sub, "train")
    _learner_parsers(sub, "eval")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    # Two-pass parse: find the command (and learner), then let its module add its own
    # arguments; `warpcatch COMMAND -h` must reach the module's parser, so the first pass
    # sees only the leading words.
    head = argv[:2] if argv[:1] in (["train"], ["eval"]) else argv[:1]
    if not head or any(a.startswith("-") for a in head):
        parser.parse_args(argv)  # prints help or the usage error
        return 2
    ns = parser.parse_args(head)
    try:
        mod = importlib.import_module(ns._module)
    except ModuleNotFoundError as e:
        if e.name and e.name.startswith("warpcatch"):
            print(f"warpcatch: error: command not available in this build ({e.name})", file=sys.stderr)
            return 2
        raise
    # Rebuild the leaf parser with the module's arguments.
    depth = 1 if ns._verb is None else 2
    full = argparse.ArgumentParser(prog=" ".join(["warpcatch", *argv[:depth]]))
    if ns._verb is None:
        mod.add_arguments(full)
        rest = argv[1:]
        run = mod.main
    else:
        getattr(mod, f"add_{ns._verb}_arguments")(full)
        rest = argv[2:]
        run = getattr(mod, f"{ns._verb}_main")
    args = full.parse_args(rest)
    try:
        return int(run(args) or 0)
    except WarpcatchError as e:
        print(f"warpcatch: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("warpcatch: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `warpcatch objects list | head`
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
