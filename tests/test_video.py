"""Videos: ``episode --video/--gif/--compare`` and the env's frame rate.

A short clip has the promised frame count and frame rate, decodes, and its frames are not
blank; side by side is two panels wide; the env's ``render_fps`` equals the frames it makes
(one per step: 1000 at 1 ms, 100 with a 10 ms control period). Skipped, with the reason,
without the video extra or an offscreen OpenGL.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from quadattitude.env import ENV_ID, TRAIN_ENV_ID

iio = pytest.importorskip("imageio.v2", reason='the video extra is not installed (pip install ".[video]")')


def _episode(tmp_path: Path, *args: str, backend: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MUJOCO_GL": backend}
    return subprocess.run([sys.executable, "-m", "quadattitude.cli", "episode", "--delay", "0.1", "--horizon", "1", "--no-plot", *args],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env)


@pytest.fixture(scope="module")
def backend(gl_backend):
    return gl_backend


@pytest.mark.slow
def test_a_clip_has_the_promised_frames_and_rate_and_is_not_blank(tmp_path, backend):
    res = _episode(tmp_path, "--controller", "predictor", "--video", "clip.mp4", "--gif", "clip.gif", "--fps", "20",
                   "--size", "160x120", backend=backend)
    assert res.returncode == 0, res.stderr
    assert "21 frames at 20 fps" in res.stdout  # 1 s at 20 fps: t = 0, 0.05, ..., 1.0
    reader = iio.get_reader(tmp_path / "clip.mp4")
    assert reader.get_meta_data()["fps"] == pytest.approx(20.0)
    frames = np.array(list(reader.iter_data()))
    assert frames.shape == (21, 120, 160, 3)
    gif = np.array(iio.mimread(tmp_path / "clip.gif"))
    assert gif.shape[:3] == (21, 120, 160)
    for f in (frames[0], frames[-1], gif[10]):
        assert f.std() > 10 and len(np.unique(f.reshape(-1, f.shape[-1]), axis=0)) > 50
    # the body turns over the second (90 deg about y at t = 0): first and last frames differ
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 2


@pytest.mark.slow
def test_compare_puts_two_controllers_side_by_side(tmp_path, backend):
    res = _episode(tmp_path, "--compare", "lee,predictor", "--video", "both.mp4", "--fps", "10", "--size", "96x64", backend=backend)
    assert res.returncode == 0, res.stderr
    frames = np.array(list(iio.get_reader(tmp_path / "both.mp4").iter_data()))
    assert frames.shape == (11, 64, 192, 3)
    assert "## lee" in res.stdout and "## predictor" in res.stdout


@pytest.mark.slow
def test_video_refusals_are_one_line_and_write_nothing(tmp_path):
    (tmp_path / "old.mp4").write_bytes(b"mine")
    for args, needle in [
        (["--controller", "lee", "--video", "old.mp4"], "already exist"),
        (["--controller", "lee", "--video", "clip.avi"], "a video ends in .mp4"),
        (["--compare", "lee", "--video", "x.mp4"], "--compare takes two controllers"),
        (["--controller", "lee", "--compare", "lee,pd"], "give --controller NAME or --compare A,B"),
        (["--controller", "lee", "--video", "x.mp4", "--size", "10x10"], "--size 10x10"),
        (["--controller", "lee", "--video", "x.mp4", "--fps", "5000"], "--fps 5000: at most 1000"),
    ]:
        res = _episode(tmp_path, *args, backend="egl")
        assert res.returncode == 2 and needle in res.stderr and len(res.stderr.strip().splitlines()) == 1, (args, res.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.mp4"] and (tmp_path / "old.mp4").read_bytes() == b"mine"


def test_render_fps_is_the_rate_of_the_frames_the_env_makes():
    assert gymnasium.make(ENV_ID).metadata["render_fps"] == 1000  # one frame per 1 ms step
    assert gymnasium.make(TRAIN_ENV_ID).metadata["render_fps"] == 100  # one per 10 ms decision
    assert gymnasium.make(ENV_ID, control_period_s=0.04).metadata["render_fps"] == 25


def test_an_mp4_without_its_index_is_refused_and_a_whole_one_passes(tmp_path):
    """The check behind a full disk's MP4: a file cut before ffmpeg wrote ``moov`` (or cut
    mid-box) is an ``OSError``; the whole file passes."""
    from quadattitude.plots.video import _check_mp4, write_video

    frames = [np.full((32, 48, 3), 40 * i, dtype=np.uint8) for i in range(5)]
    whole = tmp_path / "whole.mp4"
    assert write_video(whole, frames, fps=10) == 5
    _check_mp4(whole)
    data = whole.read_bytes()
    at = data.find(b"moov") - 4  # the box starts at its 32-bit size, before its type
    assert at > 0
    for cut in (at, at + 20, len(data) - 1):
        part = tmp_path / f"cut{cut}.mp4"
        part.write_bytes(data[:cut])
        with pytest.raises(OSError, match="moov"):
            _check_mp4(part)


def _small_tmpfs(path: Path) -> bool:
    path.mkdir()
    return subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16k", "tmpfs", str(path)], capture_output=True).returncode == 0


@pytest.mark.slow
def test_a_full_disk_gives_one_line_exit_2_and_no_file(tmp_path, backend):
    """A 16 KiB tmpfs (needs mount rights; skipped without them) is too small for either file:
    one line naming the file, exit 2, nothing left under the name or a temporary one, no
    "Exception ignored" from Pillow's or imageio's collectors, no ffmpeg lines."""
    disk = tmp_path / "full"
    if not _small_tmpfs(disk):
        pytest.skip("cannot mount a small tmpfs here (no mount rights)")
    try:
        for name in ("a.gif", "a.mp4"):
            flag = "--gif" if name.endswith(".gif") else "--video"
            res = _episode(tmp_path, "--controller", "lee", flag, str(disk / name), backend=backend)
            assert res.returncode == 2, (name, res.stderr)
            lines = res.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith(f"quadattitude episode: error: writing {disk / name}"), (name, res.stderr)
            assert list(disk.iterdir()) == []
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)
