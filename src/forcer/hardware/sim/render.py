"""Offscreen pictures of a plant or rig (PNG), through MuJoCo's renderer on OSMesa."""

from __future__ import annotations

import contextlib
from pathlib import Path

import mujoco
import numpy as np

from forcer.errors import ForcerError

__all__ = ["offscreen_renderer", "render_png"]


@contextlib.contextmanager
def offscreen_renderer(model: mujoco.MjModel, width: int, height: int, lookat,
                       distance: float, azimuth: float, elevation: float):
    """Yield ``render(data) -> image`` (an RGB array) from a fixed camera, closing the
    renderer after. Raises ForcerError with the remedy if no offscreen OpenGL is available."""
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as exc:   # the GL backend failed to start
        raise ForcerError(
            f"offscreen rendering is not available ({exc}); install Debian's libosmesa6 "
            "(scripts/install-system-packages) and set MUJOCO_GL=osmesa before MuJoCo is "
            "imported") from None
    camera = mujoco.MjvCamera()
    camera.lookat[:] = lookat
    camera.distance, camera.azimuth, camera.elevation = distance, azimuth, elevation

    def render(data: mujoco.MjData) -> np.ndarray:
        renderer.update_scene(data, camera)
        return renderer.render()
    try:
        yield render
    finally:
        renderer.close()


def render_png(model: mujoco.MjModel, data: mujoco.MjData, path: str | Path,
               width: int = 800, height: int = 600, lookat=(-0.65, 0.15, 0.05),
               distance: float = 2.4, azimuth: float = 75.0, elevation: float = -18.0) -> Path:
    """Render the current state to a PNG file and return its path.

    Raises ForcerError with the remedy if no offscreen OpenGL is available.
    """
    import matplotlib.image

    with offscreen_renderer(model, width, height, lookat, distance, azimuth,
                            elevation) as render:
        image = render(data)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    matplotlib.image.imsave(path, np.ascontiguousarray(image))
    return path
