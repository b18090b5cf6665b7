"""Settings and fixtures shared by every test file."""

from __future__ import annotations

import os
import tempfile

import pytest

# MuJoCo picks its OpenGL backend when it is first imported (before any test module imports
# it): EGL renders offscreen without a display.
os.environ.setdefault("MUJOCO_GL", "egl")
# The user catalog (warpcatch objects import, eval catch --mesh) lives in the per-user data
# folder: tests get a fresh one, never the real one, and no --catalog left over from a shell.
os.environ["WARPCATCH_DATA"] = tempfile.mkdtemp(prefix="warpcatch-test-data-")
os.environ.pop("WARPCATCH_CATALOG", None)


def mujoco_gl_error() -> str | None:
    """None when MuJoCo's offscreen renderer can make an OpenGL context here, else why not."""
    import mujoco

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
    try:
        with mujoco.Renderer(model, height=8, width=8):
            pass
    except Exception as e:  # noqa: BLE001 - any failure to get a context means no GL backend
        return f"{type(e).__name__}: {e}"
    return None


@pytest.fixture(scope="session")
def gl_error() -> str | None:
    return mujoco_gl_error()


@pytest.fixture(scope="session")
def gl(gl_error):
    """Skip (naming the reason) where no OpenGL backend exists; rendering tests need one."""
    if gl_error is not None:
        pytest.skip(f"no OpenGL backend for MuJoCo's renderer (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}): {gl_error}")
