"""The motion crop: the square around where a clip's flow moves, and the inputs it gives."""

from __future__ import annotations

import numpy as np
import pytest

from predictor.crop import MIN_FRACTION, crop_to_motion, motion_box
from predictor.data import prepare_inputs


def _blob_flow(side: int = 112, at: tuple[int, int] = (70, 20), size: int = 12) -> np.ndarray:
    """Flow (5, side, side, 2) with a ``size`` px patch moving right at (row, col) ``at``."""
    flow = np.zeros((5, side, side, 2), np.float32)
    row, col = at
    for t in range(5):
        flow[t, row : row + size, col + 2 * t : col + 2 * t + size, 0] = 0.1
    return flow


def test_the_box_holds_the_moving_patch_and_stays_in_the_frame():
    flow = _blob_flow()
    top, left, side = motion_box(flow)
    moving = np.argwhere(np.abs(flow).sum((0, 3)) > 0)
    (r0, c0), (r1, c1) = moving.min(0), moving.max(0)
    assert top <= r0 and r1 < top + side and left <= c0 and c1 < left + side
    assert 0 <= top and top + side <= 112 and 0 <= left and left + side <= 112
    assert side < 112 / 2  # the patch spans 20 px: the crop magnifies


def test_the_cameras_own_motion_does_not_move_the_box():
    flow = _blob_flow()
    panned = flow + np.array([0.03, -0.02], np.float32)  # the whole frame drifts
    assert motion_box(panned) == motion_box(flow)


def test_a_speck_is_not_blown_up_past_the_smallest_box():
    flow = np.zeros((3, 90, 120, 2), np.float32)
    flow[:, 10:12, 110:112, 1] = 0.2  # a 2 px speck near the right edge
    top, left, side = motion_box(flow)
    assert side == round(MIN_FRACTION * 90)
    assert left + side == 120 and top == 0  # pushed inside the frame


def test_a_still_clip_keeps_the_centre_square():
    assert motion_box(np.zeros((4, 60, 100, 2), np.float32)) == (0, 20, 60)


def test_bad_flow_is_named():
    with pytest.raises(ValueError, match="flow must be"):
        motion_box(np.zeros((60, 100, 2), np.float32))


def test_rgb_of_another_size_is_cut_where_the_flow_is():
    flow = _blob_flow(side=56, at=(30, 6), size=8)
    rgb = np.zeros((6, 112, 112, 3), np.uint8)
    rgb[:, 60:76, 12:28] = 255  # the patch at twice the flow's resolution
    cut_rgb, cut_flow = crop_to_motion(rgb, flow)
    top, left, side = motion_box(flow)
    assert cut_flow.shape == (5, side, side, 2) and cut_rgb.shape == (6, side, side, 3)
    bright = np.argwhere(cut_rgb[0, ..., 0] > 128)
    assert (bright.min(0) == (30 - top, 6 - left)).all()


def test_prepare_inputs_with_the_motion_crop():
    flow = _blob_flow(side=64, at=(40, 8), size=8)
    rgb = np.random.default_rng(0).integers(0, 255, (6, 64, 64, 3), dtype=np.uint8)
    centre = prepare_inputs(rgb, flow, 4, 16, ("rgb", "flow"))
    motion = prepare_inputs(rgb, flow, 4, 16, ("rgb", "flow"), crop="motion")
    assert motion["rgb"].shape == centre["rgb"].shape == (3, 4, 16, 16)
    assert motion["flow"].shape == (2, 4, 16, 16)
    assert motion["flow"].abs().max() > centre["flow"].abs().max()  # magnified displacements
    rgb_only = prepare_inputs(rgb, flow, 4, 16, ("rgb",), crop="motion")
    assert set(rgb_only) == {"rgb"} and (rgb_only["rgb"] == motion["rgb"]).all()
    with pytest.raises(ValueError, match="needs the clip's flow"):
        prepare_inputs(rgb, None, 4, 16, ("rgb",), crop="motion")
    with pytest.raises(ValueError, match="crop must be one of"):
        prepare_inputs(rgb, flow, 4, 16, ("rgb",), crop="middle")
