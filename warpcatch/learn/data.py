"""``warpcatch data DATASET``: record the supervised modules' datasets.

* ``flights``: throws recorded at 100 Hz for the object state predictor (:mod:`warpcatch.learn.flights`);
* ``quality``: reaching rollouts scored by eq. 1 for the catching pose quality network
  (:mod:`warpcatch.learn.quality`).
"""

from __future__ import annotations

import argparse
import importlib

DATASETS = {
    "flights": ("warpcatch.learn.flights", "record flights of thrown objects (predictor data)"),
    "quality": ("warpcatch.learn.quality", "score reaching rollouts by eq. 1 (quality network data)"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="data_command", required=True, metavar="DATASET")
    for name, (modname, help_) in DATASETS.items():
        p = sub.add_parser(name, help=help_)
        importlib.import_module(modname).add_data_arguments(p)


def main(args) -> int:
    return importlib.import_module(DATASETS[args.data_command][0]).data_main(args)
