"""Batched simulation on MuJoCo Warp.

Importing this package turns Warp's informational log (the start-up banner and one line per
module load) down to warnings, so command output stays readable and ``--json`` output stays
JSON; set ``WARPCATCH_WARP_VERBOSE=1`` to keep it.
"""

import os

import warp as _wp

if not os.environ.get("WARPCATCH_WARP_VERBOSE"):
    _wp.config.log_level = _wp.LOG_WARNING
