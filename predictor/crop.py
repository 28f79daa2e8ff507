"""Where a clip moves: one square crop per clip around its optical flow, cut from frames larger
than the model's, so the hand's motion spans more of the model's pixels.

The prismatic and revolute heads read motions of about a pixel per centimetre at 64 px from the
ego camera (``bench/bench_motion_pixels.py``), and a far camera shows the hand a few pixels
across. Cutting the square that holds the clip's motion out of a larger frame (say 112 px) and
resizing it to the model's side gives the motion more pixels at the model's cost, and brings
near and far views to a similar scale. The box is found from the video alone (its flow), so a
real video is cropped the same way as a simulated one; it is fixed for the whole clip, so the
motion keeps the camera's frame of reference.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

CROPS: tuple[str, ...] = ("centre", "motion")
"""``centre``: the whole frame (its centre square); ``motion``: :func:`motion_box`."""

MASS_QUANTILES = (0.05, 0.95)
"""The box spans these quantiles of the clip's motion mass along each axis: a few stray pixels
(noise, a distant flicker) do not stretch it."""

TAIL = 0.25
"""Motion mass under this fraction of the clip's peak is left out: DIS spreads a moving patch's
flow into the textureless surroundings as a smooth tail that covers the frame (seen on the
generated clips' flow), which would stretch every box to the whole frame."""

MARGIN = 0.5
"""The box grows by this fraction of its side: the passive object and the start and end of the
stroke sit around the moving pixels, not only on them."""

MIN_FRACTION = 1.0 / 3.0
"""The smallest box, as a fraction of the frame's short side: at most 3x magnification, so a
speck of motion is not blown up to fill the model's frame."""


def check_crop(crop: str) -> None:
    """ValueError naming the allowed crops for one that is not."""
    if crop not in CROPS:
        raise ValueError(f"crop must be one of {', '.join(CROPS)}, got {crop!r}")


def needs_flow(streams: Sequence[str], crop: str) -> bool:
    """Whether a model reads flow: a flow stream, or a motion crop (its box comes from flow)."""
    return "flow" in streams or crop == "motion"


STILL = 1e-6
"""Mean motion (flow units per pixel and frame) under which a clip counts as still: the whole
frame is kept."""


def motion_box(flow: np.ndarray, min_fraction: float = MIN_FRACTION) -> tuple[int, int, int]:
    """(top, left, side) of the square that holds a clip's motion, for flow (N, H, W, 2).

    Each frame's median flow (the camera's own motion) is taken out; the rest's magnitude,
    summed over the frames and less ``TAIL`` of its peak, is the motion mass. The square is
    centred on the box between the mass's ``MASS_QUANTILES`` on each axis, grown by ``MARGIN``,
    at least ``min_fraction`` and at most all of the short side, moved to lie inside the frame."""
    flow = np.asarray(flow, np.float32)
    if flow.ndim != 4 or flow.shape[-1] != 2 or len(flow) == 0:
        raise ValueError(f"flow must be (N, H, W, 2) with N >= 1, got {flow.shape}")
    height, width = flow.shape[1:3]
    short = min(height, width)
    residual = flow - np.median(flow.reshape(len(flow), -1, 2), axis=1)[:, None, None, :]
    residual *= residual
    mass = np.sqrt(residual[..., 0] + residual[..., 1]).sum(0)
    if mass.mean() < STILL:
        return (height - short) // 2, (width - short) // 2, short
    mass = np.clip(mass - TAIL * mass.max(), 0.0, None)
    lo_y, hi_y = _quantile_span(mass.sum(1))
    lo_x, hi_x = _quantile_span(mass.sum(0))
    side = max(hi_y - lo_y, hi_x - lo_x) * (1.0 + MARGIN)
    side = int(round(min(short, max(side, min_fraction * short))))
    top = _place((lo_y + hi_y) / 2.0, side, height)
    left = _place((lo_x + hi_x) / 2.0, side, width)
    return top, left, side


def _quantile_span(profile: np.ndarray) -> tuple[float, float]:
    """Pixel edges between which a 1-D mass profile holds ``MASS_QUANTILES`` of its mass."""
    cumulative = np.concatenate([[0.0], np.cumsum(profile, dtype=np.float64)])
    cumulative /= cumulative[-1]
    edges = np.arange(len(cumulative), dtype=np.float64)
    lo, hi = (float(np.interp(q, cumulative, edges)) for q in MASS_QUANTILES)
    return lo, hi


def _place(centre: float, side: int, extent: int) -> int:
    """The first pixel of a ``side``-long span centred at ``centre``, kept inside ``extent``."""
    return int(min(max(round(centre - side / 2.0), 0), extent - side))


def crop_to_motion(
    rgb: np.ndarray | None, flow: np.ndarray, min_fraction: float = MIN_FRACTION
) -> tuple[np.ndarray | None, np.ndarray]:
    """RGB (S, H', W', 3) and flow (N, H, W, 2) cut to the flow's :func:`motion_box`; RGB of
    another size is first resized to the flow's. Flow values are displacements in the flow
    frame's own units, so a crop leaves them as they are (the resize to the model scales them)."""
    height, width = flow.shape[1:3]
    top, left, side = motion_box(flow, min_fraction)
    flow = np.ascontiguousarray(flow[:, top : top + side, left : left + side])
    if rgb is None:
        return None, flow
    if rgb.shape[1:3] != (height, width):
        interpolation = cv2.INTER_AREA if rgb.shape[1] > height else cv2.INTER_LINEAR
        rgb = np.stack([cv2.resize(f, (width, height), interpolation=interpolation) for f in rgb])
    return np.ascontiguousarray(rgb[:, top : top + side, left : left + side]), flow
