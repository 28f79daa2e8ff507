"""Optical flow: values on a known translation, the [-1, 1] scaling, the cache, EPIC flow JPEGs."""

import json
import zipfile

import cv2
import numpy as np
import pytest

from predictor.flow import (
    FLOW_BOUND,
    FlowCache,
    FlowMethod,
    FlowMismatch,
    FlowSpec,
    compute_flow,
    default_method,
    dequantise_flow,
    dis_method,
    flow_method,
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


def test_the_default_method_is_dis_whatever_is_installed():
    assert default_method() == dis_method("medium") == flow_method("dis")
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


def test_flow_file_is_one_zstd_frame_and_reads_as_the_old_format(tmp_path):
    method = dis_method("ultrafast")
    flow = compute_flow(shifting_texture(), method)
    path = save_flow(tmp_path / "new.npz", flow, method)
    with zipfile.ZipFile(path) as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_STORED}
    with np.load(path) as data:
        assert sorted(data.files) == ["method", "shape", "uv_zstd"]
        assert data["uv_zstd"][:4].tobytes() == b"\x28\xb5\x2f\xfd"  # zstd's frame magic
    u, v = quantise_flow(flow)
    np.savez_compressed(tmp_path / "old.npz", u=u, v=v, method=np.array(method.describe()))
    new_flow, new_method = load_flow(path)
    old_flow, old_method = load_flow(tmp_path / "old.npz")
    assert np.array_equal(new_flow, old_flow) and new_method == old_method
    assert np.array_equal(new_flow, dequantise_flow(u, v))


def test_same_flow_same_file_bytes(tmp_path):
    spec = FlowSpec(dis_method("ultrafast"), 6.0, 64)
    flow = spec.compute(shifting_texture())
    first = save_flow(tmp_path / "a" / "clip.npz", flow, spec.method, spec).read_bytes()
    second = save_flow(tmp_path / "b" / "clip.npz", flow.copy(), spec.method, spec).read_bytes()
    assert first == second
    other = save_flow(tmp_path / "c.npz", np.roll(flow, 1, axis=0), spec.method, spec)
    assert other.read_bytes() != first


@pytest.mark.parametrize(
    "damage",
    [
        lambda b: b[: len(b) // 2],  # truncated frame
        lambda b: b[:40] + bytes([b[40] ^ 0xFF]) + b[41:],  # one byte flipped
        lambda b: b"\x00" * len(b),  # not a zstd frame
    ],
    ids=["truncated", "flipped", "garbage"],
)
def test_corrupt_zstd_payload_is_a_video_error_naming_the_file(tmp_path, damage):
    path = save_flow(tmp_path / "clip.npz", compute_flow(shifting_texture()), default_method())
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    payload = damage(arrays["uv_zstd"].tobytes())
    arrays["uv_zstd"] = np.frombuffer(payload, np.uint8)
    np.savez(tmp_path / "bad.npz", **arrays)  # a whole zip: only the zstd frame is damaged
    with pytest.raises(VideoError, match=r"flow .*bad\.npz: unreadable"):
        load_flow(tmp_path / "bad.npz")
    arrays["uv_zstd"], arrays["shape"] = np.load(path)["uv_zstd"], np.array([1, 64, 64])
    np.savez(tmp_path / "wrong_shape.npz", **arrays)
    with pytest.raises(VideoError, match=r"wrong_shape\.npz: unreadable .*need 8192"):
        load_flow(tmp_path / "wrong_shape.npz")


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


# ----- one flow: the spec, its record, and a mismatch as an error ------------------------------


def texture_at_rate(fps: float, seconds: float = 1.0, speed: float = 30.0, size: int = 64):
    """The same motion filmed at ``fps``: a texture sliding right at ``speed`` px per second."""
    rng = np.random.default_rng(3)
    big = cv2.GaussianBlur(rng.uniform(0, 255, (size, size * 3)), (0, 0), 2.0)
    big = cv2.normalize(big, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    n = round(seconds * fps) + 1
    shifts = [round(speed * i / fps) for i in range(n)]  # whole pixels: exact frames
    frames = [big[:, size - s : 2 * size - s] for s in shifts]
    return np.repeat(np.stack(frames)[..., None], 3, axis=3)


def test_the_same_motion_at_30_and_60_fps_gives_the_same_flow():
    from predictor.video import sample_indices

    spec = FlowSpec(dis_method(), fps=6.0, size=64)
    at = {f: texture_at_rate(f) for f in (30.0, 60.0)}
    flows = {f: spec.compute(v[sample_indices(len(v), f, spec.fps)]) for f, v in at.items()}
    assert np.array_equal(flows[30.0], flows[60.0])
    inner = flows[30.0][:, 12:-12, 12:-12, 0] * FLOW_BOUND
    assert np.median(inner) == pytest.approx(30.0 / 6.0, abs=0.3)  # 30 px/s over 1/6 s
    # Flow between consecutive source frames instead would halve from 30 to 60 fps.
    source_rate = {f: np.median(compute_flow(v[:3])[..., 0]) * FLOW_BOUND for f, v in at.items()}
    assert source_rate[30.0] == pytest.approx(2 * source_rate[60.0], rel=0.1)


def test_a_spec_resizes_before_flow_so_size_does_not_change_it():
    spec = FlowSpec(dis_method(), fps=6.0, size=64)
    small = shifting_texture(num_frames=3, size=64, dx=2, dy=0, blur=3.0)
    large = np.stack([cv2.resize(f, (128, 128), interpolation=cv2.INTER_LINEAR) for f in small])
    a, b = spec.compute(small), spec.compute(large)
    assert a.shape == b.shape == (2, 64, 64, 2)
    inner = (slice(None), slice(16, -16), slice(16, -16), 0)
    assert np.median(b[inner]) * FLOW_BOUND == pytest.approx(2.0, abs=0.3)
    assert np.median(a[inner]) == pytest.approx(np.median(b[inner]), abs=0.3 / FLOW_BOUND)


def test_spec_record_round_trip_and_mismatch():
    spec = FlowSpec(dis_method(), 6.0, 64)
    record = spec.to_dict()
    assert record["method"] == "dis" and record["params"] == {"preset": "medium"}
    assert (record["fps"], record["size"]) == (6.0, 64)
    assert FlowSpec.from_dict(record) == spec
    spec.check(FlowSpec.from_dict(record), "the dataset", "the run")
    with pytest.raises(FlowMismatch, match=r"at 12 fps.*at 6 fps"):
        spec.check(FlowSpec(dis_method(), 12.0, 64), "the dataset", "the run")
    with pytest.raises(FlowMismatch, match="precomputed flow frames"):
        FlowSpec.from_dict({"method": "frames", "source": "precomputed flow frames u/ v/"})
    with pytest.raises(ValueError, match="--flow must be one of dis, tvl1"):
        flow_method("farneback")


@pytest.mark.skipif(has_tvl1(), reason="opencv-contrib is installed here: TV-L1 works")
def test_tvl1_without_opencv_contrib_says_what_to_install():
    with pytest.raises(ValueError, match="opencv-contrib-python-headless"):
        flow_method("tvl1")


def test_flow_files_carry_their_spec(tmp_path):
    spec = FlowSpec(dis_method(), 6.0, 64)
    frames = shifting_texture(num_frames=3)
    path = save_flow(tmp_path / "f.npz", spec.compute(frames), spec.method, spec)
    with np.load(path) as data:
        assert FlowSpec.from_dict(json.loads(str(data["spec"]))) == spec
    assert load_flow(path)[1] == spec.method.describe()


def test_runs_and_datasets_record_their_flow_and_predict_checks_it(two_task_run, tmp_path, capsys):
    import torch

    import predictor
    from predictor.cli import main

    expected = FlowSpec(dis_method(), 6.0, 64).to_dict()
    state = torch.load(two_task_run / "baseline" / "checkpoint.pt", weights_only=False)
    assert state["flow"] == expected and state["config"]["flow"] == "dis"
    card = json.loads((two_task_run.parent / "data" / "dataset_card.json").read_text())
    assert card["flow"] == expected and card["parameters"]["flow_method"] == "dis"
    video = next((two_task_run.parent / "data" / "videos").glob("*.mp4"))
    assert main(["predict", str(video), "--checkpoint", str(two_task_run), "--flow", "dis"]) == 0
    capsys.readouterr()
    # Asking for another method than the run's is one line and status 2, never other inputs.
    assert main(["predict", str(video), "--checkpoint", str(two_task_run), "--flow", "tvl1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "trained on dis (preset medium) at 6 fps, 64 px" in err
    # A run recording flow at another rate than its config is refused, not drifted.
    state["flow"] = {**expected, "fps": 12.0}
    torch.save(state, tmp_path / "odd.pt")
    with pytest.raises(FlowMismatch, match="disagrees with its config"):
        predictor.load(tmp_path / "odd.pt").predict_video(video)
    # Evaluation makes the flow the run's way: a run on DIS 'fast' does not read the dataset's
    # DIS 'medium' flow files; a run trained on precomputed flow frames cannot be evaluated on
    # (or predict for) data whose flow would be computed instead.
    from predictor.evaluate import evaluate

    state["flow"] = {**expected, "params": {"preset": "fast"}}
    torch.save(state, tmp_path / "fast.pt")
    assert evaluate(tmp_path / "fast.pt", two_task_run.parent / "data", max_clips=1)["n_clips"] == 1
    state["flow"] = {"method": "frames", "source": "precomputed flow frames u/ v/", "fps": 6.0}
    torch.save(state, tmp_path / "frames.pt")
    with pytest.raises(FlowMismatch, match="trained on"):
        evaluate(tmp_path / "frames.pt", two_task_run.parent / "data", max_clips=1)
    with pytest.raises(FlowMismatch, match="cannot be made the same way"):
        predictor.load(tmp_path / "frames.pt").predict_video(video)


@pytest.mark.skipif(not has_tvl1(), reason="TV-L1 needs opencv-contrib-python-headless")
def test_tvl1_where_installed_is_chosen_recorded_and_recovers_motion(tmp_path):
    from mcenv.dataset import GenerateConfig, generate

    method = flow_method("tvl1")
    flow = compute_flow(shifting_texture(), method)
    inner = flow[:, 12:-12, 12:-12]
    assert np.median(inner[..., 0]) * FLOW_BOUND == pytest.approx(2.0, abs=0.3)
    assert np.median(inner[..., 1]) * FLOW_BOUND == pytest.approx(1.0, abs=0.3)
    cfg = GenerateConfig(out=str(tmp_path), clips=1, size=32, tasks=("press",), flow=True,
                         flow_method="tvl1")  # fmt: skip
    generate(cfg, show_progress=False)
    card = json.loads((tmp_path / "dataset_card.json").read_text())
    assert card["flow"] == FlowSpec(method, 6.0, 32).to_dict()
    (stored,) = (tmp_path / "flow").glob("*.npz")
    assert load_flow(stored)[1] == method.describe()
