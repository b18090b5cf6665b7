"""Frames of one world for people to look at: the cameras, the drawn geom groups, a renderer.

Shared by ``warpcatch demo``, the tasks' ``render()`` (and so the Gymnasium view and the
VecEnv) and the replays. MuJoCo's offscreen renderer needs an OpenGL context; without a display
the ``warpcatch`` command and the tests choose software EGL (``MUJOCO_GL=egl``) before MuJoCo
is first imported. Where no context can be made, :func:`render_frame` returns None.

The robot's geoms are collision geoms in group 3 (its visual meshes are dropped for speed:
``SceneConfig.visual``), which MuJoCo hides by default; every group is drawn here.
"""

from __future__ import annotations

import os

import numpy as np

# name -> (look-at point (m, world frame), distance (m), azimuth, elevation (deg))
CAMERAS = {
    # the arm and the throws' last metre, from the side and above (the demo's overview tiles)
    "overview": ((0.45, -0.3, 0.55), 2.2, -35.0, -15.0),
    # closer, from the side: the palm and the object arriving from +x into it (the demo's clips
    # and the replays follow the palm with it; from behind the arm the hand hid the object)
    "hand": ((0.45, -0.35, 0.75), 1.2, 75.0, -10.0),
}


def camera(name: str = "overview", lookat=None):
    """A free camera by name (:data:`CAMERAS`); ``lookat`` moves its target (e.g. to the hand)."""
    import mujoco

    from warpcatch.errors import WarpcatchError

    if name not in CAMERAS:
        raise WarpcatchError(f"camera {name!r}: expected one of {', '.join(CAMERAS)}")
    at, dist, az, el = CAMERAS[name]
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = at if lookat is None else np.asarray(lookat, np.float64)
    cam.distance, cam.azimuth, cam.elevation = dist, az, el
    return cam


def scene_option():
    """Every geom group drawn (the robot's collision geoms are in group 3)."""
    import mujoco

    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 1
    return opt


def renderer_class():
    """``mujoco.Renderer``, with software EGL chosen first when there is no display."""
    if not os.environ.get("DISPLAY"):
        os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco.Renderer


class FrameRenderer:
    """One offscreen renderer for frames of one model size, kept open between frames (making
    an OpenGL context costs more than a frame). ``frame(mjm, mjd)`` -> (H, W, 3) uint8, or
    None where no OpenGL context can be made (the reason in ``error``)."""

    def __init__(self, width: int = 320, height: int = 240, camera_name: str = "overview"):
        self.width, self.height, self.camera_name = int(width), int(height), camera_name
        self._r = None
        self._model = None
        self.error: str | None = None

    def frame(self, mjm, mjd, lookat=None, overlay=None) -> np.ndarray | None:
        """``overlay(scene)``: adds geoms to MuJoCo's scene after it is updated (markers)."""
        import warnings

        if self.error is not None:
            return None
        try:
            if self._r is None or self._model is not mjm:
                self.close()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # GLFW complains loudly when there is no display
                    self._r = renderer_class()(mjm, height=self.height, width=self.width)
                self._model = mjm
            self._r.update_scene(mjd, camera=camera(self.camera_name, lookat), scene_option=scene_option())
            if overlay is not None:
                overlay(self._r.scene)
            return self._r.render().copy()
        except Exception as e:  # noqa: BLE001 - no OpenGL context (headless without EGL): no frame
            self.error = f"{type(e).__name__}: {str(e)[:120]}"
            self.close()
            return None

    def close(self) -> None:
        if self._r is not None:
            try:
                self._r.close()
            finally:
                self._r, self._model = None, None


def caption(frame: np.ndarray, lines: list[str], bottom: list[str] | None = None) -> np.ndarray:
    """``frame`` with ``lines`` written on a dark band along its top (and ``bottom`` along its
    bottom), in a size that scales with the frame (Pillow's default font)."""
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img, "RGBA")
    size = max(10, frame.shape[0] // 24)
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one fixed size
        font = ImageFont.load_default()
    pad = size // 3

    def band(texts, top: bool):
        if not texts:
            return
        h = len(texts) * (size + pad) + pad
        y0 = 0 if top else frame.shape[0] - h
        draw.rectangle([0, y0, frame.shape[1], y0 + h], fill=(0, 0, 0, 150))
        for i, t in enumerate(texts):
            draw.text((pad * 2, y0 + pad + i * (size + pad)), t, fill=(255, 255, 255, 255), font=font)

    band(lines, True)
    band(bottom or [], False)
    return np.asarray(img)
