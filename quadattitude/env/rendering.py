"""Frames of the envs' ``rgb_array`` mode: MuJoCo's offscreen renderer on ``models/scene.xml``,
made on the first frame (:class:`~quadattitude.plots.video.FrameRenderer`), shared by the
single env and the vector env (which renders sub-env 0)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from .. import _validate
from ..model import load_model

__all__ = ["Frames", "render_settings"]


def render_settings(render_mode: str | None, modes: Sequence[str], width: object, height: object, camera: object
                    ) -> tuple[str | None, int, int, str]:
    """``(render_mode, width, height, camera)`` checked: a known mode, positive sizes, and a
    camera that ``scene.xml`` has (looked up only when rendering)."""
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode must be None or one of {list(modes)}, got {render_mode!r}")
    w = _validate.positive_int(width, "width")
    h = _validate.positive_int(height, "height")
    if not isinstance(camera, str):
        raise ValueError(f"camera must be the name of a camera in scene.xml, got {camera!r}")
    if render_mode is not None:
        scene = load_model(scene=True)
        if mujoco.mj_name2id(scene, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            names = [scene.camera(i).name for i in range(scene.ncam)]
            raise ValueError(f"camera {camera!r} is not in scene.xml; cameras: {', '.join(names)}")
    return render_mode, w, h, camera


class Frames:
    """The renderer of one env, made on the first frame and freed by :meth:`close`."""

    def __init__(self, width: int, height: int, camera: str, msaa: bool, shadows: bool) -> None:
        self.settings = (width, height, camera, msaa, shadows)
        self._renderer: Any = None

    def render(self, quat_wxyz: NDArray[np.float64]) -> NDArray[np.uint8]:
        """An RGB frame (height, width, 3) uint8 of the attitude ``quat_wxyz``."""
        if self._renderer is None:
            from ..plots.video import FrameRenderer

            width, height, camera, msaa, shadows = self.settings
            self._renderer = FrameRenderer(width, height, camera, msaa=msaa, shadows=shadows)
        return self._renderer.render(quat_wxyz)  # type: ignore[no-any-return]

    def close(self) -> None:
        """Free the OpenGL context; closing twice is harmless."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
