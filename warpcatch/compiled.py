"""numba, optional, for the running controller's one-world loops (ours).

:func:`jit` compiles a plain-Python loop once, lazily at its first call, cached on disk; the
modules with compiled twins (``nets/rollout_compiled.py``, ``system/fk_compiled.py``,
``system/states_compiled.py``) share it and :func:`available`. Without numba each caller runs
its numpy or torch path.
"""

from __future__ import annotations

try:  # optional: the numpy and torch paths run without it
    import numba
except ImportError:  # pragma: no cover - depends on the installation
    numba = None

_JITTED: dict = {}


def available() -> bool:
    return numba is not None


def jit(fn):
    """``fn`` compiled by numba (``njit``, cached on disk, nogil); the same dispatcher each call."""
    if fn not in _JITTED:
        _JITTED[fn] = numba.njit(cache=True, nogil=True)(fn)
    return _JITTED[fn]
