"""Training-time clip augmentation: random resized crop, colour and brightness jitter, temporal
jitter and speed change, so the model reads the motion rather than one look, framing or tempo.

:func:`augment_clip` takes a clip's frames as the loader has sampled them (RGB uint8
``(S, H, W, 3)`` and flow float32 ``(N, H, W, 2)``, flow frame k starting at RGB frame k) and
draws everything from the ``rng`` it is given, the same draw for every frame of the clip. Flow
gets the geometric and temporal changes the RGB gets, consistently: the same crop (as fractions
of each array's own size, so the loader's resize scales the displacements right), the same frame
picks, and its displacements times the speed (flow is measured between consecutive source
frames, whose motion a faster playback makes larger). Colour changes touch the RGB only. Eval
never calls it (``ClipDataset(train=False)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AugmentConfig:
    """Ranges of each augmentation; every value is drawn uniformly per clip."""

    crop_area: tuple[float, float] = (0.55, 1.0)
    """Area of the square crop over the frame's largest square: 0.55 keeps the hand and the
    object in view for a camera that looks at them (the ego view frames both)."""
    brightness: float = 0.2
    """Added to every channel, in units of full scale (+-)."""
    contrast: float = 0.25
    """Contrast factor about the clip's mean grey, 1 +- this."""
    saturation: float = 0.3
    """Saturation factor (blend with grey), 1 +- this."""
    channel_gain: float = 0.08
    """Per-channel gain 1 +- this: a colour cast, like another white balance."""
    speed: tuple[float, float] = (0.75, 1.33)
    """Playback speed factor: frames are picked every ``speed`` sampled frames."""
    keep: tuple[float, float] = (0.8, 1.0)
    """Temporal jitter: the fraction of the clip's time kept, the window placed at random."""

    def __post_init__(self) -> None:
        lo, hi = self.crop_area
        if not 0 < lo <= hi <= 1:
            raise ValueError(f"crop_area must satisfy 0 < low <= high <= 1, got {self.crop_area}")
        if not 0 < self.speed[0] <= self.speed[1]:
            raise ValueError(f"speed must be a positive (low, high), got {self.speed}")
        if not 0 < self.keep[0] <= self.keep[1] <= 1:
            raise ValueError(f"keep must satisfy 0 < low <= high <= 1, got {self.keep}")


@dataclass(frozen=True)
class AugmentDraw:
    """One clip's draw: the crop (side, top, left as fractions), frame picks, speed, colour."""

    side: float
    top: float
    left: float
    picks: np.ndarray
    speed: float
    brightness: float
    contrast: float
    saturation: float
    gains: np.ndarray


def draw_augment(length: int, rng: np.random.Generator, cfg: AugmentConfig) -> AugmentDraw:
    """Draw one clip's augmentation for a clip of ``length`` sampled frames."""
    side = float(np.sqrt(rng.uniform(*cfg.crop_area)))
    top, left = float(rng.random()), float(rng.random())
    speed = float(rng.uniform(*cfg.speed))
    window = max(1.0, length * float(rng.uniform(*cfg.keep)))
    start = float(rng.uniform(0.0, length - window))
    times = start + speed * np.arange(int(np.floor((window - 1) / speed)) + 1)
    picks = np.clip(np.rint(times), 0, length - 1).astype(np.int64)
    return AugmentDraw(
        side=side,
        top=top,
        left=left,
        picks=picks,
        speed=speed,
        brightness=float(rng.uniform(-cfg.brightness, cfg.brightness)),
        contrast=float(1 + rng.uniform(-cfg.contrast, cfg.contrast)),
        saturation=float(1 + rng.uniform(-cfg.saturation, cfg.saturation)),
        gains=1 + rng.uniform(-cfg.channel_gain, cfg.channel_gain, 3),
    )


def crop(frames: np.ndarray, draw: AugmentDraw) -> np.ndarray:
    """The draw's square crop of (T, H, W, C) frames: ``side`` of the short side, placed at
    ``top``/``left`` fractions of the slack."""
    height, width = frames.shape[1:3]
    size = max(1, round(draw.side * min(height, width)))
    y = round(draw.top * (height - size))
    x = round(draw.left * (width - size))
    return frames[:, y : y + size, x : x + size]


def jitter_colour(rgb: np.ndarray, draw: AugmentDraw) -> np.ndarray:
    """Brightness, contrast, saturation and a colour cast on uint8 RGB (one draw per clip)."""
    x = rgb.astype(np.float32) / 255.0
    grey = x @ np.array([0.299, 0.587, 0.114], np.float32)
    x = grey[..., None] + draw.saturation * (x - grey[..., None])
    x = float(grey.mean()) + draw.contrast * (x - float(grey.mean()))
    x = x * draw.gains.astype(np.float32) + draw.brightness
    return np.clip(np.rint(x * 255.0), 0, 255).astype(np.uint8)


def augment_clip(
    rgb: np.ndarray | None,
    flow: np.ndarray | None,
    rng: np.random.Generator,
    cfg: AugmentConfig | None = None,
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(RGB, flow) of one clip after one draw of every augmentation (see the module)."""
    cfg = cfg or AugmentConfig()
    length = len(rgb) if rgb is not None else len(flow) if flow is not None else 0
    if length == 0:
        return rgb, flow
    draw = draw_augment(length, rng, cfg)
    if rgb is not None:
        rgb = jitter_colour(crop(rgb[draw.picks], draw), draw)
    if flow is not None:
        picks = np.minimum(draw.picks, len(flow) - 1)
        flow = np.clip(crop(flow[picks], draw) * np.float32(draw.speed), -1.0, 1.0)
    return rgb, flow
