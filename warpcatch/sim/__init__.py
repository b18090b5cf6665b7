"""Batched simulation on MuJoCo Warp.

Importing this package initialises Warp quietly: its informational log (the start-up banner
and one line per module load) is turned down to warnings, and the CUDA driver's "could not
find or load the NVIDIA CUDA driver" line on a machine without a GPU (where none is needed:
the cpu device is the default) is not printed; ``warpcatch.sim.CUDA_AVAILABLE`` says whether
a CUDA device exists. Set ``WARPCATCH_WARP_VERBOSE=1`` to keep all of Warp's output.
"""

import os

import warp as _wp


def _init_quietly() -> bool:
    """``wp.init()`` with the C library's stderr muted while it probes for a CUDA driver."""
    import sys

    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no real stderr (e.g. captured): nothing to mute
        _wp.init()
        return _wp.is_cuda_available()
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)
        os.close(devnull)
        _wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return _wp.is_cuda_available()


if not os.environ.get("WARPCATCH_WARP_VERBOSE"):
    _wp.config.log_level = _wp.LOG_WARNING
    CUDA_AVAILABLE = _init_quietly()
else:  # pragma: no cover - diagnostic mode
    _wp.init()
    CUDA_AVAILABLE = _wp.is_cuda_available()


def check_device(name: str) -> str:
    """``name`` if Warp has that device (``cpu``, ``cuda``, ``cuda:N``), else a one-line error."""
    from warpcatch.errors import WarpcatchError

    try:
        _wp.get_device(str(name))
    except (RuntimeError, ValueError, TypeError):
        known = ", ".join(str(d) for d in _wp.get_devices())
        raise WarpcatchError(f"--device {name!r}: no such Warp device here (available: {known})") from None
    return str(name)
