"""Training for generalisation: clip augmentation (crop, colour, tempo; flow kept consistent;
off in eval), sampling balanced per component, and training with noisy nouns."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from mcenv import MotionCode
from mcenv.balance import component_weights
from predictor.augment import AugmentConfig, augment_clip, draw_augment
from predictor.config import TrainConfig
from predictor.data import ClipDataset, read_annotations
from predictor.train import balanced_order, noisy_noun_records, train
from predictor.video import write_video

STILL_COLOUR = {"brightness": 0.0, "contrast": 0.0, "saturation": 0.0, "channel_gain": 0.0}
S, H, W = 10, 30, 40


def _coded_clip() -> tuple[np.ndarray, np.ndarray]:
    """RGB whose pixels say (x, y, frame) and flow whose pixels say (frame, pixel index)."""
    t, y, x = np.meshgrid(np.arange(S), np.arange(H), np.arange(W), indexing="ij")
    rgb = np.stack([x * 5, y * 5, t * 20], axis=-1).astype(np.uint8)
    flow = np.stack([t / 20.0, (y * W + x) / (H * W) - 0.5], axis=-1).astype(np.float32)
    return rgb, flow


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_rgb_and_flow_get_the_same_crop_and_frames_and_flow_scales_with_speed(seed):
    cfg = AugmentConfig(**STILL_COLOUR)
    rgb, flow = _coded_clip()
    draw = draw_augment(S, np.random.default_rng(seed), cfg)
    out_rgb, out_flow = augment_clip(rgb, flow, np.random.default_rng(seed), cfg)
    side = out_rgb.shape[1]
    assert out_rgb.shape[1:3] == (side, side) and out_flow.shape[:3] == out_rgb.shape[:3]
    assert cfg.crop_area[0] <= side**2 / H**2 <= cfg.crop_area[1] + 0.05
    x0, y0 = out_rgb[0, 0, 0, :2] // 5
    frames = out_rgb[:, 0, 0, 2] // 20
    # flow: same frames (u says the frame), same top-left pixel (v says which), times speed
    np.testing.assert_allclose(out_flow[:, 0, 0, 0] / draw.speed, frames / 20.0, atol=1e-6)
    index = (out_flow[0, 0, 0, 1] / draw.speed + 0.5) * H * W
    assert round(float(index)) == y0 * W + x0
    steps = np.diff(frames.astype(int))
    assert (steps >= 0).all() and abs(steps.mean() - draw.speed) < 0.75
    assert len(frames) >= 1 and frames.max() - frames.min() <= S - 1


def test_colour_jitter_changes_rgb_only_and_geometry_can_be_switched_off():
    cfg = AugmentConfig(crop_area=(1.0, 1.0), speed=(1.0, 1.0), keep=(1.0, 1.0))
    rgb, flow = _coded_clip()
    x = round(draw_augment(S, np.random.default_rng(5), cfg).left * (W - H))
    out_rgb, out_flow = augment_clip(rgb, flow, np.random.default_rng(5), cfg)
    np.testing.assert_array_equal(out_flow, flow[:, :, x : x + H])
    assert out_rgb.shape == (S, H, H, 3) and not np.array_equal(out_rgb, rgb[:, :, x : x + H])
    still, _ = augment_clip(
        rgb,
        flow,
        np.random.default_rng(5),
        AugmentConfig(crop_area=(1.0, 1.0), speed=(1.0, 1.0), keep=(1.0, 1.0), **STILL_COLOUR),
    )
    np.testing.assert_array_equal(still, rgb[:, :, x : x + H])
    with pytest.raises(ValueError, match="crop_area"):
        AugmentConfig(crop_area=(0.0, 1.0))


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory) -> Path:
    """Eight short clips: a square sliding (one code) or still (another), four nouns."""
    root = tmp_path_factory.mktemp("aug")
    rows = []
    codes = ("101-0-01-00-0", "101-0-11-00-0", "111-0-01-00-0", "101-1-01-00-0")
    nouns = ("cup", "knife", "bowl", "spoon")
    for i in range(8):
        frames = np.full((12, 40, 40, 3), 30, np.uint8)
        for t in range(12):
            x = 4 + (2 * t if i % 2 else 0)
            frames[t, 10:18, x : x + 8] = (220, 180, 40)
        vid = f"c{i}_ego"
        write_video(root / "videos" / f"{vid}.mp4", frames, 6.0)
        code = MotionCode.parse(codes[i % 4])
        rows.append({"uid": vid, "participant_id": "SIMT", "video_id": vid,
                     "start_timestamp": "00:00:00.00", "stop_timestamp": "00:00:01.83",
                     "start_frame": 1, "stop_frame": 12, "noun": nouns[i % 4],
                     "all_nouns": repr([nouns[i % 4]]), "motion_code": str(code),
                     "task": f"t{i % 4}", "camera": "ego", "split": "train"})  # fmt: skip
    with (root / "manifest.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return root


def test_the_loader_augments_in_training_only_and_the_same_draw_repeats(tiny_data):
    records = read_annotations(tiny_data / "manifest.csv")
    kw = {"frames": 6, "size": 24, "streams": ("rgb", "flow")}
    aug = AugmentConfig()
    plain_eval = ClipDataset(records, tiny_data, **kw)[3]
    aug_eval = ClipDataset(records, tiny_data, augment=aug, **kw)[3]
    for key in ("rgb", "flow"):
        assert torch.equal(plain_eval[key], aug_eval[key])
    plain = ClipDataset(records, tiny_data, train=True, **kw)[3]
    first = ClipDataset(records, tiny_data, train=True, augment=aug, **kw)[3]
    again = ClipDataset(records, tiny_data, train=True, augment=aug, **kw)[3]
    assert torch.equal(first["rgb"], again["rgb"]) and torch.equal(first["flow"], again["flow"])
    assert not torch.equal(first["rgb"], plain["rgb"])
    assert first["rgb"].shape == plain["rgb"].shape and first["flow"].shape == plain["flow"].shape


def _shares(targets: np.ndarray, order: list[int], component: int) -> np.ndarray:
    values = np.unique(targets[:, component])
    picked = targets[order, component]
    return np.array([(picked == v).mean() for v in values])


def test_balanced_sampling_evens_out_each_component():
    rng = np.random.default_rng(0)
    n = 600
    targets = np.zeros((n, 5), np.int64)
    targets[:, 0] = rng.choice(5, n, p=[0.6, 0.2, 0.1, 0.05, 0.05])
    targets[:, 1] = rng.choice(2, n, p=[0.9, 0.1])
    targets[:, 3] = rng.choice(3, n, p=[0.7, 0.2, 0.1])
    w = component_weights(targets)
    assert w.sum() == pytest.approx(1.0) and (w > 0).all()
    for c, k in ((0, 5), (1, 2), (3, 3)):
        sums = [w[targets[:, c] == v].sum() for v in range(k)]
        np.testing.assert_allclose(sums, np.full(k, 1.0 / k), atol=1e-6)
    np.testing.assert_allclose(component_weights(np.zeros((4, 5))), np.full(4, 0.25))
    gen = torch.Generator().manual_seed(0)
    order = [i for _ in range(20) for i in balanced_order(targets, gen)]
    plain = list(range(n))
    for c in (0, 1, 3):
        spread_plain = np.ptp(_shares(targets, plain, c))
        spread_balanced = np.ptp(_shares(targets, order, c))
        assert spread_balanced < 0.5 * spread_plain, c
    again = balanced_order(targets, torch.Generator().manual_seed(0))
    assert again == order[:n]


def test_noisy_noun_training_records_swap_a_fifth_of_the_nouns(tiny_data):
    records = read_annotations(tiny_data / "manifest.csv") * 5
    noisy = noisy_noun_records(records, 0.2, seed=1)
    changed = [a.nouns != b.nouns for a, b in zip(records, noisy, strict=True)]
    assert sum(changed) == round(0.2 * len(records))
    pairs = list(zip(records, noisy, strict=True))
    swapped = [p for p, c in zip(pairs, changed, strict=True) if c]
    assert all(set(b.nouns).isdisjoint(a.nouns) for a, b in swapped)
    assert [r.nouns for r in noisy_noun_records(records, 0.2, seed=1)] == [r.nouns for r in noisy]
    assert all(a.uid == b.uid and a.motion_code == b.motion_code for a, b in pairs)


def test_training_with_augmentation_balance_and_noisy_nouns_runs(tiny_data, tmp_path):
    cfg = TrainConfig(
        data=str(tiny_data), out=str(tmp_path / "run"), variant="tiny", frames=8, size=32,
        batch_size=4, epochs=1, freeze_epochs=0, threads=1, nouns="on", augment=True,
        balance="components", noun_noise=0.25,
    )  # fmt: skip
    (path,) = train(cfg)
    state = torch.load(path, weights_only=False)
    assert state["config"]["noun_noise"] == 0.25 and state["config"]["augment"] is True
    history = json.loads((Path(cfg.out) / "nouns" / "history.json").read_text())
    assert len(history) == 1 and np.isfinite(history[0]["loss"])
    with pytest.raises(ValueError, match="balance must be one of none, components"):
        train(TrainConfig(data=str(tiny_data), out=str(tmp_path / "bad"), balance="tasks"))
