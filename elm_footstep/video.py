"""Offscreen video of StarlETH from a sequence of poses (MuJoCo renderer → MP4 with imageio-ffmpeg).

Needs an OpenGL backend: ``MUJOCO_GL=egl`` (Debian's libegl1 + libgl1-mesa-dri) or ``osmesa``
(libosmesa6). :func:`open_renderer` returns None with the reason when there is none, so callers can
still write their plots.
"""
from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Iterable

import numpy as np

log = logging.getLogger(__name__)


def open_renderer(model, width: int = 640, height: int = 480):
    """(renderer, None) or (None, why-not). Close the renderer when done (OSMesa complains otherwise)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    try:
        return mujoco.Renderer(model, height=height, width=width), None
    except Exception as exc:  # noqa: BLE001 - GL back-ends fail in many ways
        return None, (f"no OpenGL backend for offscreen rendering (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {exc}; "
                      "install libegl1 + libgl1-mesa-dri (MUJOCO_GL=egl) or libosmesa6 (MUJOCO_GL=osmesa)")


def tracking_camera(distance_m: float = 2.2, azimuth_deg: float = 135.0, elevation_deg: float = -20.0):
    import mujoco

    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth, cam.elevation = distance_m, azimuth_deg, elevation_deg
    return cam


def render_frames(model, qpos_sequence: Iterable[np.ndarray], width: int = 640, height: int = 480
                  ) -> tuple[list[np.ndarray], str | None]:
    """Frames (RGB uint8) for each full ``qpos`` of ``model``, camera following the base; ([], why) without GL."""
    import mujoco

    renderer, why = open_renderer(model, width, height)
    if renderer is None:
        return [], why
    data = mujoco.MjData(model)
    cam = tracking_camera()
    frames = []
    try:
        for qpos in qpos_sequence:
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            cam.lookat[:] = (qpos[0], qpos[1], 0.3)
            renderer.update_scene(data, camera=cam)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return frames, None


def write_mp4(frames: list[np.ndarray], path: str | os.PathLike[str], fps: int) -> Path:
    import imageio.v2 as imageio

    path = Path(path)
    imageio.mimwrite(path, frames, fps=fps, macro_block_size=1)
    return path


def contact_sheet(frames: list[np.ndarray], path: str | os.PathLike[str], columns: int = 4, count: int = 12) -> Path:
    """A PNG grid of ``count`` frames spread over the sequence."""
    import imageio.v2 as imageio

    idx = np.linspace(0, len(frames) - 1, min(count, len(frames))).round().astype(int)
    picks = [frames[i] for i in idx]
    rows = -(-len(picks) // columns)
    h, w, c = picks[0].shape
    sheet = np.full((rows * h, columns * w, c), 255, dtype=np.uint8)
    for k, img in enumerate(picks):
        r, col = divmod(k, columns)
        sheet[r * h:(r + 1) * h, col * w:(col + 1) * w] = img
    path = Path(path)
    imageio.imwrite(path, sheet)
    return path
