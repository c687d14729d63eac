"""Offscreen pictures of a plant or rig (PNG), through MuJoCo's renderer on OSMesa."""

from __future__ import annotations

import contextlib
from pathlib import Path

import mujoco
import numpy as np

from forcer.errors import RenderingUnavailable

__all__ = ["offscreen_renderer", "render_png"]

REMEDY = (
    "install Debian's libosmesa6 (bash scripts/install-system-packages) to render it; "
    "Forcer selects OSMesa unless MUJOCO_GL is set"
)


@contextlib.contextmanager
def offscreen_renderer(
    model: mujoco.MjModel,
    width: int,
    height: int,
    lookat,
    distance: float,
    azimuth: float,
    elevation: float,
):
    """Yield ``render(data) -> image`` (an RGB array) from a fixed camera, closing the
    renderer after. Raises RenderingUnavailable with the remedy if no offscreen OpenGL is
    available."""
    import ctypes.util
    import os

    backend = os.environ.get("MUJOCO_GL", "")
    if backend == "osmesa" and ctypes.util.find_library("OSMesa") is None:
        raise RenderingUnavailable(
            f"offscreen rendering is not available (no OSMesa library on this machine); {REMEDY}"
        )
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as exc:  # the GL backend failed to start
        raise RenderingUnavailable(
            f"offscreen rendering is not available (MUJOCO_GL="
            f"{backend or 'unset'}: {exc}); {REMEDY}"
        ) from None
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


def render_png(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    path: str | Path,
    width: int = 800,
    height: int = 600,
    lookat=(-0.65, 0.15, 0.05),
    distance: float = 2.4,
    azimuth: float = 75.0,
    elevation: float = -18.0,
) -> Path:
    """Render the current state to a PNG file and return its path.

    Raises RenderingUnavailable with the remedy if no offscreen OpenGL is available.
    """
    import matplotlib.image

    with offscreen_renderer(model, width, height, lookat, distance, azimuth, elevation) as render:
        image = render(data)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    matplotlib.image.imsave(path, np.ascontiguousarray(image))
    return path
