"""Optical flow: values on a known translation, the [-1, 1] scaling, the cache, EPIC flow JPEGs."""

import cv2
import numpy as np
import pytest

from predictor.flow import (
    FLOW_BOUND,
    FlowCache,
    FlowMethod,
    compute_flow,
    default_method,
    dequantise_flow,
    dis_method,
    has_tvl1,
    load_flow,
    quantise_flow,
    read_flow_frames,
    save_flow,
)
from predictor.video import VideoError


def shifting_texture(num_frames=4, size=64, dx=2, dy=1, blur=2.0, seed=0):
    """A smooth random texture translated by (dx, dy) pixels per frame, as RGB frames."""
    rng = np.random.default_rng(seed)
    big = cv2.GaussianBlur(rng.uniform(0, 255, (size * 2, size * 2)), (0, 0), blur)
    big = cv2.normalize(big, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    frames = []
    for t in range(num_frames):
        y0, x0 = size // 2 - dy * t, size // 2 - dx * t
        frames.append(np.repeat(big[y0 : y0 + size, x0 : x0 + size, None], 3, axis=2))
    return np.stack(frames)


def test_flow_recovers_a_translation():
    flow = compute_flow(shifting_texture(), dis_method("medium"))
    assert flow.shape == (3, 64, 64, 2) and flow.dtype == np.float32
    inner = flow[:, 12:-12, 12:-12]
    assert np.median(inner[..., 0]) * FLOW_BOUND == pytest.approx(2.0, abs=0.2)
    assert np.median(inner[..., 1]) * FLOW_BOUND == pytest.approx(1.0, abs=0.2)


def test_flow_is_clipped_and_scaled_to_unit_range():
    # 24 px per frame on a coarse texture: DIS finds it, and it is clipped to 20 px.
    frames = shifting_texture(num_frames=2, size=128, dx=24, dy=0, blur=8.0)
    flow = compute_flow(frames, dis_method("medium"))
    assert flow.min() >= -1.0 and flow.max() <= 1.0
    assert np.median(flow[0, 20:-20, 40:-20, 0]) == 1.0


def test_flow_needs_two_uint8_frames():
    with pytest.raises(ValueError, match="at least 2 frames"):
        compute_flow(shifting_texture(num_frames=1))
    with pytest.raises(ValueError, match="uint8"):
        compute_flow(shifting_texture().astype(np.float32))


def test_default_method_matches_what_opencv_has():
    assert default_method().name == ("tvl1" if has_tvl1() else "dis")
    assert {dis_method("fast"), dis_method("fast"), dis_method("medium")} == {
        dis_method("fast"),
        dis_method("medium"),
    }
    with pytest.raises(ValueError, match="preset"):
        dis_method("slowest")
    with pytest.raises(ValueError, match="'dis' or 'tvl1'"):
        FlowMethod("farneback")


def test_quantisation_keeps_zero_exact_and_error_small():
    # +20 px saturates one step short (255 is 127/128), as in EPIC's JPEGs.
    flow = np.linspace(-1, 127 / 128, 2 * 50, dtype=np.float32).reshape(1, 5, 10, 2)
    u, v = quantise_flow(flow)
    assert u.dtype == np.uint8
    back = dequantise_flow(u, v)
    assert np.abs(back - flow).max() <= 0.5 / 128 + 1e-6
    zero_u, zero_v = quantise_flow(np.zeros((1, 2, 2, 2), np.float32))
    assert (zero_u == 128).all() and (dequantise_flow(zero_u, zero_v) == 0).all()


def test_save_and_load_round_trip(tmp_path):
    flow = compute_flow(shifting_texture(), dis_method("ultrafast"))
    path = save_flow(tmp_path / "clip.npz", flow, dis_method("ultrafast"))
    back, described = load_flow(path)
    assert back.shape == flow.shape
    assert np.abs(back - flow).max() <= 0.5 / 128 + 1e-6
    assert '"ultrafast"' in described
    assert [p.name for p in tmp_path.iterdir()] == ["clip.npz"]
    (tmp_path / "bad.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(VideoError, match=r"bad\.npz: unreadable"):
        load_flow(tmp_path / "bad.npz")
    with pytest.raises(VideoError, match="file not found"):
        load_flow(tmp_path / "none.npz")


def test_cache_computes_once_and_keys_on_the_method(tmp_path):
    frames = shifting_texture()
    calls = []

    def loader():
        calls.append(1)
        return frames

    cache = FlowCache(tmp_path, dis_method("fast"))
    first = cache.get("clip-1", loader)
    second = cache.get("clip-1", loader)
    assert len(calls) == 1 and (cache.hits, cache.misses) == (1, 1)
    assert np.array_equal(first, second)
    other = FlowCache(tmp_path, dis_method("ultrafast"))
    assert other.path_for("clip-1") != cache.path_for("clip-1")
    other.get("clip-1", loader)
    assert len(calls) == 2 and other.misses == 1
    assert FlowCache(tmp_path, dis_method("fast")).get("clip-1", loader) is not None
    assert len(calls) == 2
    with pytest.raises(ValueError, match="cache key"):
        cache.path_for("../escape")


def test_cache_recomputes_an_unreadable_file(tmp_path):
    cache = FlowCache(tmp_path, dis_method("ultrafast"))
    path = cache.path_for("c")
    path.parent.mkdir(parents=True)
    path.write_bytes(b"garbage")
    flow = cache.get("c", shifting_texture())
    assert flow.shape == (3, 64, 64, 2) and cache.misses == 1
    assert load_flow(path)[0].shape == flow.shape


def test_read_epic_flow_frames(tmp_path):
    u = np.full((8, 10), 128, np.uint8)
    u[0, 0] = 255
    v = np.full((8, 10), 0, np.uint8)
    (tmp_path / "u").mkdir()
    (tmp_path / "v").mkdir()
    cv2.imwrite(str(tmp_path / "u" / "frame_0000000001.jpg"), u)
    cv2.imwrite(str(tmp_path / "v" / "frame_0000000001.jpg"), v)
    flow = read_flow_frames(
        [tmp_path / "u" / "frame_0000000001.jpg"], [tmp_path / "v" / "frame_0000000001.jpg"]
    )
    assert flow.shape == (1, 8, 10, 2) and flow.dtype == np.float32
    assert np.median(flow[..., 0]) == pytest.approx(0.0, abs=0.02)
    assert np.median(flow[..., 1]) == pytest.approx(-1.0, abs=0.02)
    with pytest.raises(VideoError, match="frame_0000000002.jpg: file not found"):
        read_flow_frames([tmp_path / "u" / "frame_0000000002.jpg"], [tmp_path / "v" / "x.jpg"])
    with pytest.raises(ValueError, match="1 u flow frames but 0"):
        read_flow_frames([tmp_path / "u" / "frame_0000000001.jpg"], [])
