"""Videos of episodes: frames of the attitude at a real-time rate, one or two controllers side by side.

``quadattitude episode ... --video out.mp4`` (or ``--gif out.gif``, ``--compare lee,predictor``)
runs the episode(s) with :func:`quadattitude.simulate` and renders every N-th 1 ms sample,
N = 1 / (fps x 1 ms), so a 10 s episode is a 10 s video. Frames come from MuJoCo's offscreen
renderer on ``models/scene.xml`` with a cheap scene by default (no multisample
anti-aliasing, no shadows, no floor reflection: about 10x faster under software OpenGL);
``msaa=True`` and ``shadows=True`` turn them back on. Each frame carries an overlay with
the controller's name, t and theta. Files are written with imageio (the extra
``quadattitude[video]``: imageio and imageio-ffmpeg, whose wheel ships ffmpeg): MP4 as
H.264, GIF through Pillow.

Headless machines need an offscreen OpenGL: ``import quadattitude`` sets ``MUJOCO_GL=egl``
when there is no display, no ``MUJOCO_GL`` and mujoco is not imported yet (else set it, or
``osmesa``, before mujoco is first imported).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..model import load_model
from ..sim.episode import Trajectory
from ..so3 import matrix_to_quat_wxyz

__all__ = ["VIDEO_INSTALL_HINT", "FrameRenderer", "episode_frames", "iter_frames", "write_video", "DEFAULT_FPS", "MAX_FPS"]

#: The one line printed when the video extra is missing.
VIDEO_INSTALL_HINT = 'writing a video needs the video extra: pip install "quadattitude[video]" (imageio, imageio-ffmpeg)'
#: Frames per second of a video: real time at 30 fps (one frame every 33 1 ms samples).
DEFAULT_FPS: int = 30
#: At most one frame per 1 ms sample.
MAX_FPS: int = 1000


def require_imageio() -> Any:
    """``imageio.v2``, or ``ValueError`` with the install line."""
    try:
        import imageio.v2 as iio
    except ImportError:
        raise ValueError(VIDEO_INSTALL_HINT) from None
    return iio


class FrameRenderer:
    """Renders the quadrotor at given attitudes from a camera of ``scene.xml``.

    Parameters
    ----------
    width, height
        Frame size in pixels.
    camera
        A camera of ``scene.xml`` (default ``"chase"``).
    msaa, shadows
        Multisample anti-aliasing (4 samples) and shadows with the floor's reflection; both
        off by default, the cheap scene.
    """

    def __init__(self, width: int = 480, height: int = 360, camera: str = "chase", *, msaa: bool = False, shadows: bool = False) -> None:
        scene = load_model(scene=True)
        if mujoco.mj_name2id(scene, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            names = [scene.camera(i).name for i in range(scene.ncam)]
            raise ValueError(f"camera {camera!r} is not in scene.xml; cameras: {', '.join(names)}")
        scene.vis.global_.offwidth = max(int(width), scene.vis.global_.offwidth)
        scene.vis.global_.offheight = max(int(height), scene.vis.global_.offheight)
        scene.vis.quality.offsamples = 4 if msaa else 0
        try:
            self._renderer = mujoco.Renderer(scene, height=int(height), width=int(width))
        except Exception as exc:
            raise RuntimeError(
                f"MuJoCo could not start an OpenGL context for offscreen rendering ({' '.join(str(exc).split())}); "
                "on a machine without a display set MUJOCO_GL=egl (or osmesa) before mujoco is first imported"
            ) from exc
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(shadows)
        self.model = scene
        self.data = mujoco.MjData(scene)
        self.camera = camera
        self.width, self.height = int(width), int(height)
        self.shadows = bool(shadows)

    def render(self, quat_wxyz: NDArray[np.float64]) -> NDArray[np.uint8]:
        """One RGB frame (height, width, 3) of the body at attitude ``quat_wxyz``."""
        self.data.qpos[:] = quat_wxyz
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        self._renderer.update_scene(self.data, camera=self.camera)
        # update_scene sets the scene's flags from the model; the cheap scene turns them off again
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.shadows
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _overlay(frame: NDArray[np.uint8], lines: Sequence[str]) -> NDArray[np.uint8]:
    """``frame`` with ``lines`` of white text on a dark band at its top left (Pillow)."""
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    size = max(10, frame.shape[0] // 24)
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one bitmap size
        font = ImageFont.load_default()
    pad = size // 3
    widths = [draw.textlength(line, font=font) for line in lines]
    draw.rectangle([0, 0, int(max(widths)) + 2 * pad, len(lines) * (size + pad) + pad], fill=(0, 0, 0))
    for k, line in enumerate(lines):
        draw.text((pad, pad + k * (size + pad)), line, fill=(255, 255, 255), font=font)
    return np.asarray(img)


def sample_indices(traj: Trajectory, fps: float, duration_s: float | None = None) -> list[int]:
    """Indices of the samples shown at ``fps``: every N-th, N = 1 / (fps dt), over
    ``duration_s`` (default: the trajectory's); past its end (a diverged episode) the last."""
    stride = 1.0 / (float(fps) * traj.control_dt)
    duration = traj.t[-1] if duration_s is None else float(duration_s)
    n_frames = int(math.floor(duration * fps + 1e-9)) + 1
    last = len(traj.t) - 1
    return [min(last, round(k * stride)) for k in range(n_frames)]


def iter_frames(
    trajectories: Sequence[Trajectory],
    renderer: FrameRenderer,
    fps: float = DEFAULT_FPS,
    duration_s: float | None = None,
) -> Iterator[NDArray[np.uint8]]:
    """The frames of one trajectory, or of several side by side (same times; a diverged
    episode holds its last frame, marked "diverged at t"), one at a time: a video of any
    length is written without holding its frames."""
    if not trajectories:
        raise ValueError("episode_frames needs at least one trajectory")
    duration = max(float(tr.t[-1]) for tr in trajectories) if duration_s is None else float(duration_s)
    per = [sample_indices(tr, fps, duration) for tr in trajectories]
    quats = [matrix_to_quat_wxyz(tr.R) for tr in trajectories]
    for k in range(len(per[0])):
        row = []
        for tr, idx, q in zip(trajectories, per, quats):
            i = idx[k]
            t_s = k / fps
            theta = float(np.degrees(np.arccos(np.clip((np.trace(tr.R[i]) - 1.0) / 2.0, -1.0, 1.0))))
            lines = [f"{tr.controller or 'controller'}  D = {tr.delay:g} s", f"t = {t_s:5.2f} s  theta = {theta:6.2f} deg"]
            if tr.diverged and i == len(tr.t) - 1 and t_s > tr.t[-1]:
                lines.append(f"diverged at t = {tr.t[-1]:.2f} s")
            row.append(_overlay(renderer.render(q[i]), lines))
        yield np.concatenate(row, axis=1) if len(row) > 1 else row[0]


def episode_frames(
    trajectories: Sequence[Trajectory],
    renderer: FrameRenderer,
    fps: float = DEFAULT_FPS,
    duration_s: float | None = None,
) -> list[NDArray[np.uint8]]:
    """:func:`iter_frames` as a list (for short clips)."""
    return list(iter_frames(trajectories, renderer, fps, duration_s))


def write_video(paths: str | Path | Sequence[str | Path], frames: Iterable[NDArray[np.uint8]], fps: float = DEFAULT_FPS) -> int:
    """Write ``frames`` to each of ``paths`` as they come: ``.mp4`` (H.264, yuv420p) or
    ``.gif`` (loops). Returns the number of frames written. Each file is written under a
    temporary name and renamed when it is complete: an interrupted or failed write (a full
    disk) leaves no file under its name, and a failure is an ``OSError`` naming the file."""
    import contextlib

    from .._atomic import atomic_target

    iio = require_imageio()
    targets = [Path(paths)] if isinstance(paths, (str, Path)) else [Path(p) for p in paths]
    for out in targets:
        if out.suffix.lower() not in (".gif", ".mp4"):
            raise ValueError(f"a video file ends in .mp4 or .gif, got {out.name!r}")
    with contextlib.ExitStack() as stack:
        tmps = [stack.enter_context(atomic_target(out)) for out in targets]
        writers = []
        current = targets[0]
        try:
            for out, tmp in zip(targets, tmps):
                current = out
                if out.suffix.lower() == ".gif":
                    writers.append(iio.get_writer(tmp, mode="I", duration=1000.0 / fps, loop=0))
                else:
                    # H.264 wants even sizes; imageio pads to a macro block of 2
                    writers.append(iio.get_writer(tmp, fps=fps, codec="libx264", quality=7, pixelformat="yuv420p", macro_block_size=2,
                                                  ffmpeg_log_level="quiet"))
            n = 0
            for frame in frames:
                for out, w in zip(targets, writers):
                    current = out
                    w.append_data(frame)
                n += 1
            while writers:  # closing finishes the file (the MP4's index): it can fail too
                current = targets[len(targets) - len(writers)]
                writers[0].close()
                writers.pop(0)
                if current.suffix.lower() == ".mp4":
                    _check_mp4(tmps[targets.index(current)])
        except (OSError, RuntimeError, ValueError) as exc:
            for w in writers:
                _abandon(w)
            raise OSError(f"writing {current}: {' '.join(str(exc).split())[:200]}") from None
        except BaseException:
            for w in writers:
                _abandon(w)
            raise
    return n


def _check_mp4(path: str | Path) -> None:
    """``OSError`` unless ``path`` is a whole MP4: its top-level boxes (ISO/IEC 14496-12,
    section 4.2: a 32-bit size, a type, a 64-bit size when the first is 1) tile the file and
    include the index, ``moov``. imageio does not check ffmpeg's exit status, and an ffmpeg that
    could not write its trailer (a full disk) leaves frames without the index: no player opens
    that file."""
    import struct

    size = os.path.getsize(path)
    kinds = []
    with open(path, "rb") as fh:
        at = 0
        while at < size:
            fh.seek(at)
            head = fh.read(8)
            if len(head) < 8:
                break
            n, kind = struct.unpack(">I4s", head)
            if n == 1:
                large = fh.read(8)
                n = struct.unpack(">Q", large)[0] if len(large) == 8 else 0
            elif n == 0:
                n = size - at
            if n < 8 or at + n > size:
                break
            kinds.append(kind)
            at += n
    if b"moov" not in kinds or at != size:
        raise OSError("ffmpeg could not finish the MP4 (no complete index box, moov): is the disk full?")


def _abandon(writer: Any) -> None:
    """Close a writer whose file failed, once: imageio's writers close again when collected
    (Pillow's GIF writer then re-encodes every frame into the full disk and prints its
    tracebacks as "Exception ignored"), so a failed close is not retried."""
    import contextlib

    with contextlib.suppress(Exception):
        writer.close()
    for obj in (writer, getattr(writer, "instance", None)):
        if obj is not None:
            with contextlib.suppress(Exception):
                obj.close = lambda: None
    request = getattr(getattr(writer, "instance", None), "_request", None) or getattr(writer, "request", None)
    with contextlib.suppress(Exception):
        request.finish()
