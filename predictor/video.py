"""Clip frames in and out: read and write videos with OpenCV, resample in time, resize, scale.

Frames are always ``uint8`` arrays shaped ``(T, H, W, 3)`` in RGB order; OpenCV's BGR stays
inside this module.

Any video a user brings (:func:`read_clip`: mp4, avi, webm, mov, mkv, or a folder of frames)
is resampled to the model's rate by its frames' timestamps while it is decoded: the frame shown
at each instant ``k / fps`` is kept (the last frame whose timestamp is at or before it), so a
30 fps and a 60 fps recording of one motion give the same frames, and a variable-rate file is
read at its real times. Frames are shrunk as they are decoded so the short side is the model's
size; the model then sees the centre square (the evaluation crop: a wide video loses its left
and right edges). Long videos are cut into windows (:func:`window_spans`), one code each.
"""

from __future__ import annotations

import math
import os
import re
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import cv2
import numpy as np

DEFAULT_FPS = 6.0
"""The paper samples frames at 6 fps before they reach the network."""

VIDEO_CODEC = "mp4v"
"""MPEG-4 part 2: the codec OpenCV's VideoWriter opens here (``avc1`` does not; see measured.md)."""

T = TypeVar("T")

RGB_SCALE = 127.5
"""Maps uint8 0..255 onto [-1, 1], the range I3D's published checkpoints were trained on."""


TIME_TOLERANCE = 0.5e-3
"""Seconds a frame's timestamp may lie after an instant and still be the frame shown then:
containers round timestamps to their time base, WebM and Matroska to the millisecond."""

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")
"""Frame files a folder of frames may hold, read in natural name order (frame_2 before _10)."""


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


def resample(
    stream: Iterable[tuple[float, T]], fps: float, what: str = "video"
) -> Iterator[tuple[float, T]]:
    """(instant, item) for the instants ``t0 + k / fps`` from the first timestamp ``t0`` to the
    last, each with the item shown then: the last one whose time is at or before the instant
    (within ``TIME_TOLERANCE``). Reads one item ahead only, so a long video streams."""
    if not fps > 0:
        raise ValueError(f"frame rate must be positive, got {fps}")
    k, start, prev = 0, None, None
    for t, item in stream:
        t = float(t)
        if not math.isfinite(t):
            raise VideoError(f"{what}: frame timestamp {t} is not a number")
        if prev is None:
            start, prev = t, (t, item)
            continue
        if t <= prev[0]:
            raise VideoError(f"{what}: frame timestamps do not increase ({prev[0]:.4f}, {t:.4f} s)")
        while start + k / fps + TIME_TOLERANCE < t:
            yield start + k / fps, prev[1]
            k += 1
        prev = (t, item)
    if prev is None:
        return
    while start + k / fps <= prev[0] + TIME_TOLERANCE:
        yield start + k / fps, prev[1]
        k += 1


def sample_times(times: Sequence[float], fps: float) -> np.ndarray:
    """Indices of the frames shown at the instants ``k / fps`` (see ``resample``)."""
    stream = zip(times, range(len(times)), strict=True)
    return np.array([i for _, i in resample(stream, fps)], np.int64)


def sample_indices(num_frames: int, src_fps: float, fps: float = DEFAULT_FPS) -> np.ndarray:
    """``sample_times`` for ``num_frames`` frames at a constant ``src_fps``.

    A clip of ``num_frames`` at ``src_fps`` spans ``(num_frames - 1) / src_fps`` seconds; the
    result has ``floor(span * fps) + 1`` entries, so a 30-frame clip at 30 fps gives 6 at 6 fps.
    Asking for more fps than the source repeats frames.
    """
    if num_frames < 1:
        raise ValueError(f"need at least one frame to sample, got {num_frames}")
    if not (src_fps > 0 and fps > 0):
        raise ValueError(f"frame rates must be positive, got src_fps={src_fps}, fps={fps}")
    return sample_times(np.arange(num_frames) / src_fps, fps)


@dataclass(frozen=True)
class Clip:
    """Frames at known times: uint8 (T, H, W, 3) and ``times`` (T,) in seconds from the first."""

    frames: np.ndarray
    times: np.ndarray
    source: str
    source_fps: float

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0]) if len(self.times) else 0.0

    def between(self, start: float, end: float, closed: bool = False) -> Clip:
        """The frames from ``start`` up to ``end`` seconds (and at ``end`` too if ``closed``),
        within ``TIME_TOLERANCE``: back-to-back windows share no frame."""
        tol = TIME_TOLERANCE
        before_end = self.times <= end + tol if closed else self.times < end - tol
        keep = (self.times >= start - tol) & before_end
        return Clip(self.frames[keep], self.times[keep], self.source, self.source_fps)


def _natural_key(name: str) -> list:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def _decoded(path: Path) -> tuple[Iterator[tuple[float, np.ndarray]], float]:
    """(stream of (seconds, RGB frame), nominal fps) for a video file, by its timestamps.

    The timestamps are OpenCV's per-frame ``CAP_PROP_POS_MSEC``; a backend that reports none
    (every frame at 0) gets ``index / nominal fps``.
    """
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        capture.release()
        raise VideoError(f"video {path}: cannot be opened (corrupt or not a video)")
    nominal = float(capture.get(cv2.CAP_PROP_FPS))

    def frames() -> Iterator[tuple[float, np.ndarray]]:
        try:
            index, by_index = 0, False
            while True:
                ok, frame = capture.read()
                if not ok:
                    return
                ms = float(capture.get(cv2.CAP_PROP_POS_MSEC))
                by_index = by_index or (index == 1 and ms <= 0.0)
                if by_index:
                    if not (math.isfinite(nominal) and nominal > 0):
                        raise VideoError(f"video {path}: no frame timestamps and no frame rate")
                    ms = 1000.0 * index / nominal
                yield ms / 1000.0, frame
                index += 1
        finally:
            capture.release()

    return frames(), nominal


def _frame_folder(
    path: Path, fps: float | None
) -> tuple[Iterator[tuple[float, np.ndarray]], float]:
    """(stream of (seconds, BGR frame), fps) for a folder of frame images at ``fps``."""
    files = sorted(
        (p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES),
        key=lambda p: _natural_key(p.name),
    )
    if not files:
        raise VideoError(f"frames {path}: no {'/'.join(IMAGE_SUFFIXES)} files in the folder")
    if fps is None:
        raise VideoError(f"frames {path}: a folder of frames has no frame rate; give it (--fps)")

    def frames() -> Iterator[tuple[float, np.ndarray]]:
        shape = None
        for i, file in enumerate(files):
            image = read_image(file, "frame", cv2.IMREAD_COLOR)
            if shape is not None and image.shape != shape:
                raise VideoError(f"frame {file}: size {image.shape[:2]} differs from {shape[:2]}")
            shape = image.shape
            yield i / fps, image

    return frames(), float(fps)


def read_clip(
    path: str | os.PathLike,
    fps: float,
    size: int | None = None,
    source_fps: float | None = None,
    min_frames: int = 1,
) -> Clip:
    """A video file or a folder of frames, resampled to ``fps`` by timestamps while decoding
    and, with ``size``, shrunk so the short side is ``size`` (only the kept frames are).

    ``source_fps`` is the rate of a folder of frames (required there); for a file it replaces
    the file's timestamps with ``index / source_fps``. Fewer than ``min_frames`` frames at
    ``fps``, or nothing decodable, is a VideoError naming the file.
    """
    path = Path(path)
    if source_fps is not None and not (math.isfinite(source_fps) and source_fps > 0):
        raise VideoError(f"video {path}: the source frame rate must be positive, got {source_fps}")
    if path.is_dir():
        stream, nominal = _frame_folder(path, source_fps)
    elif path.is_file():
        stream, nominal = _decoded(path)
        if source_fps is not None:
            stream = ((i / source_fps, f) for i, (_, f) in enumerate(stream))
            nominal = source_fps
    else:
        raise VideoError(f"video {path}: no such file or folder")
    seen = {"first": 0.0, "last": 0.0}  # the source's span, for the too-short message

    def noting(source: Iterator[tuple[float, np.ndarray]]) -> Iterator[tuple[float, np.ndarray]]:
        for i, (t, frame) in enumerate(source):
            seen["first" if i == 0 else "last"] = t
            yield t, frame

    kept, times, last = [], [], (None, None)
    for t, frame in resample(noting(stream), fps, f"video {path}"):
        if frame is not last[0]:
            rgb = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
            last = (frame, rgb if size is None else resize_frames(rgb[None], size, True)[0])
        kept.append(last[1])
        times.append(t)
    if not kept:
        raise VideoError(f"video {path}: no frame could be decoded (corrupt or empty)")
    if len(kept) < min_frames:
        span = max(0.0, seen["last"] - seen["first"])
        raise VideoError(
            f"video {path}: too short, {span:.2f} s gives {len(kept)} frame(s) at {fps:g} fps "
            f"(need {min_frames}, at least {(min_frames - 1) / fps:.2f} s)"
        )
    times_arr = np.asarray(times, np.float64)
    return Clip(np.stack(kept), times_arr - times_arr[0], str(path), float(nominal))


def window_spans(
    duration: float, window: float | None, stride: float | None = None
) -> list[tuple[float, float]]:
    """(start, end) seconds of the windows a ``duration``-second clip is cut into.

    ``window`` None (or at least the duration) is one window, the whole clip. Otherwise windows
    of ``window`` seconds every ``stride`` (default: ``window``, back to back); the last one is
    moved back to end at the clip's end, so every window is whole and the end is covered.
    """
    if window is None or window >= duration - TIME_TOLERANCE:
        return [(0.0, duration)]
    stride = window if stride is None else stride
    if not (window > 0 and stride > 0):
        raise ValueError(f"window and stride must be positive, got {window}, {stride}")
    starts = list(np.arange(0.0, duration - window + TIME_TOLERANCE, stride))
    if starts[-1] + window < duration - TIME_TOLERANCE:
        starts.append(duration - window)
    return [(float(s), float(s) + window) for s in starts]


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
