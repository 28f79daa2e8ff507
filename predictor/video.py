"""Clip frames in and out: read and write videos with OpenCV, resample in time, resize, scale.

Frames are always ``uint8`` arrays shaped ``(T, H, W, 3)`` in RGB order; OpenCV's BGR stays
inside this module.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

DEFAULT_FPS = 6.0
"""The paper samples frames at 6 fps before they reach the network."""

VIDEO_CODEC = "mp4v"
"""MPEG-4 part 2: the codec OpenCV's VideoWriter opens here (``avc1`` does not; see measured.md)."""

RGB_SCALE = 127.5
"""Maps uint8 0..255 onto [-1, 1], the range I3D's published checkpoints were trained on."""


class VideoError(ValueError):
    """A video file is missing, unreadable, empty or too short; the message names the file."""


def _check_frames(frames: np.ndarray, what: str = "frames") -> np.ndarray:
    """Return ``frames`` as an array, raising ValueError unless it is uint8 (T, H, W, 3), T >= 1."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"{what} must be shaped (T, H, W, 3), got {frames.shape}")
    if frames.dtype != np.uint8:
        raise ValueError(f"{what} must be uint8, got {frames.dtype}")
    if frames.shape[0] < 1:
        raise ValueError(f"{what} must hold at least one frame")
    return frames


def read_video(path: str | os.PathLike, min_frames: int = 1) -> tuple[np.ndarray, float]:
    """Decode a whole video into uint8 RGB frames (T, H, W, 3) and its frame rate."""
    path = Path(path)
    if not path.is_file():
        raise VideoError(f"video {path}: file not found")
    capture = cv2.VideoCapture(str(path))
    try:
        if not capture.isOpened():
            raise VideoError(f"video {path}: cannot be opened (corrupt or not a video)")
        fps = float(capture.get(cv2.CAP_PROP_FPS))
        frames = []
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
    finally:
        capture.release()
    if not frames:
        raise VideoError(f"video {path}: no frame could be decoded (corrupt or empty)")
    if len(frames) < min_frames:
        raise VideoError(f"video {path}: too short, {len(frames)} frames (need {min_frames})")
    if not math.isfinite(fps) or fps <= 0:
        raise VideoError(f"video {path}: no valid frame rate in the file ({fps})")
    return np.stack(frames), fps


def read_image(path: str | os.PathLike, what: str, flags: int) -> np.ndarray:
    """One image file through ``cv2.imread(path, flags)``, or VideoError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise VideoError(f"{what} {path}: file not found")
    image = cv2.imread(str(path), flags)
    if image is None:
        raise VideoError(f"{what} {path}: unreadable image")
    return image


def read_frames(paths: Sequence[str | os.PathLike]) -> np.ndarray:
    """Read image files (EPIC's ``frame_%010d.jpg``) into uint8 RGB frames (T, H, W, 3)."""
    if not paths:
        raise VideoError("no frame files to read")
    frames = []
    for p in paths:
        path = Path(p)
        image = read_image(path, "frame", cv2.IMREAD_COLOR)
        if frames and image.shape != frames[0].shape:
            raise VideoError(
                f"frame {path}: size {image.shape[:2]} differs from {frames[0].shape[:2]}"
            )
        frames.append(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
    return np.stack(frames)


def write_video(path: str | os.PathLike, frames: np.ndarray, fps: float) -> Path:
    """Encode RGB frames as an mp4v ``.mp4``, atomically (temp file, then ``os.replace``)."""
    frames = _check_frames(frames)
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise ValueError(f"video {path}: write_video writes .mp4 files only")
    if not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"video {path}: fps must be positive, got {fps}")
    height, width = frames.shape[1:3]
    if height % 2 or width % 2:
        raise ValueError(
            f"video {path}: {VIDEO_CODEC} needs even frame sizes, got {width}x{height} "
            "(it would drop the odd row or column silently)"
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp_name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".mp4", dir=path.parent)
    os.close(handle)
    try:
        writer = cv2.VideoWriter(
            tmp_name, cv2.VideoWriter_fourcc(*VIDEO_CODEC), float(fps), (width, height)
        )
        if not writer.isOpened():
            raise VideoError(f"video {path}: OpenCV cannot open an {VIDEO_CODEC} writer")
        try:
            for frame in frames:
                writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        finally:
            writer.release()
        os.replace(tmp_name, path)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise
    return path


def sample_indices(num_frames: int, src_fps: float, fps: float = DEFAULT_FPS) -> np.ndarray:
    """Indices of the source frames nearest below the instants k / fps that fall inside the clip.

    A clip of ``num_frames`` at ``src_fps`` spans ``(num_frames - 1) / src_fps`` seconds; the
    result has ``floor(span * fps) + 1`` entries, so a 30-frame clip at 30 fps gives 6 at 6 fps.
    Asking for more fps than the source repeats frames.
    """
    if num_frames < 1:
        raise ValueError(f"need at least one frame to sample, got {num_frames}")
    if not (src_fps > 0 and fps > 0):
        raise ValueError(f"frame rates must be positive, got src_fps={src_fps}, fps={fps}")
    ratio = src_fps / fps
    # The epsilon keeps k * ratio == an integer from rounding down past it.
    count = math.floor((num_frames - 1) / ratio + 1e-9) + 1
    indices = np.floor(np.arange(count) * ratio + 1e-9).astype(np.int64)
    return np.minimum(indices, num_frames - 1)


def sample_frames(frames: np.ndarray, src_fps: float, fps: float = DEFAULT_FPS) -> np.ndarray:
    """Resample frames uniformly in time from ``src_fps`` to ``fps`` (see ``sample_indices``)."""
    frames = np.asarray(frames)
    return frames[sample_indices(len(frames), src_fps, fps)]


def _target_size(
    height: int, width: int, size: int | tuple[int, int], short_side: bool
) -> tuple[int, int]:
    """The (height, width) a resize to ``size`` gives."""
    if isinstance(size, tuple):
        if short_side:
            raise ValueError("short_side needs a single int size")
        out_h, out_w = size
    elif short_side:
        scale = size / min(height, width)
        out_h, out_w = max(1, round(height * scale)), max(1, round(width * scale))
    else:
        out_h = out_w = size
    if out_h < 1 or out_w < 1:
        raise ValueError(f"resize target must be at least 1x1, got {size}")
    return int(out_h), int(out_w)


def resize_frames(
    frames: np.ndarray, size: int | tuple[int, int], short_side: bool = False
) -> np.ndarray:
    """Resize every frame to ``size`` (an int is square, a tuple is (height, width)).

    With ``short_side=True`` an int sets the shorter side and keeps the aspect ratio. Works on
    any channel count (RGB, or 2-channel flow); area interpolation when shrinking.
    """
    frames = np.asarray(frames)
    if frames.ndim != 4:
        raise ValueError(f"frames must be shaped (T, H, W, C), got {frames.shape}")
    height, width = frames.shape[1:3]
    out_h, out_w = _target_size(height, width, size, short_side)
    if (out_h, out_w) == (height, width):
        return frames
    shrink = out_h < height or out_w < width
    interpolation = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
    out = [cv2.resize(f, (out_w, out_h), interpolation=interpolation) for f in frames]
    return np.stack(out).reshape(len(frames), out_h, out_w, frames.shape[3])


def to_model_rgb(frames: np.ndarray) -> np.ndarray:
    """Scale uint8 RGB frames to float32 in [-1, 1], the network's input range."""
    frames = _check_frames(frames)
    return frames.astype(np.float32) / RGB_SCALE - 1.0
