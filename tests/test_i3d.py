"""The I3D backbone: pytorch-i3d's state-dict layout, checkpoint loading, shapes and variants."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from predictor.i3d import (
    I3D_VARIANTS,
    CheckpointError,
    ClipShapeError,
    InceptionI3d,
    build_i3d,
    load_i3d_checkpoint,
    same_padding,
    scale_width,
)

DATA = Path(__file__).parent / "data"
REFERENCE = json.loads((DATA / "i3d_reference_state_dict.json").read_text())
GOLDEN = json.loads((DATA / "i3d_reference_logits.json").read_text())
FIRST_CONV = "Conv3d_1a_7x7.conv3d.weight"


def shapes(model: torch.nn.Module) -> dict[str, list[int]]:
    return {k: list(v.shape) for k, v in model.state_dict().items()}


def clip(channels: int = 3, frames: int = 8, size: int = 32, batch: int = 2) -> torch.Tensor:
    return torch.randn(
        batch, channels, frames, size, size, generator=torch.Generator().manual_seed(0)
    )


def randomise_batch_norm(model: torch.nn.Module) -> None:
    """Give every BN non-trivial statistics so eval-mode BN is not the identity."""
    gen = torch.Generator().manual_seed(1)
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm3d):
            m.running_mean.copy_(torch.rand(m.num_features, generator=gen) - 0.5)
            m.running_var.copy_(torch.rand(m.num_features, generator=gen) + 0.5)


def seeded_state(layout: dict[str, list[int]], seed: int) -> dict[str, torch.Tensor]:
    """A reproducible state dict for a layout: He-scaled convs, BN statistics away from 0 and 1."""
    gen = torch.Generator().manual_seed(seed)
    state = {}
    for key, shape in sorted(layout.items()):
        if key.endswith("num_batches_tracked"):
            state[key] = torch.tensor(0)
        elif key.endswith("conv3d.weight"):
            fan_in = math.prod(shape[1:])
            state[key] = torch.randn(shape, generator=gen) * math.sqrt(2.0 / fan_in)
        elif key.endswith(("bn.weight", "bn.running_var")):
            state[key] = torch.rand(shape, generator=gen) + 0.5
        else:
            state[key] = (torch.rand(shape, generator=gen) - 0.5) * 0.4
    return state


def golden_clip() -> torch.Tensor:
    """The input the golden logits were computed on."""
    gen = torch.Generator().manual_seed(GOLDEN["input_seed"])
    return torch.rand(GOLDEN["input_shape"], generator=gen) * 2 - 1


@pytest.fixture(scope="module")
def full() -> InceptionI3d:
    return InceptionI3d()


def test_full_state_dict_is_the_reference_layout(full):
    assert shapes(full) == REFERENCE["shapes"]
    assert sum(p.numel() for p in full.parameters()) == 12_697_264
    assert full.num_features == 1024


def test_batch_norm_settings_are_tf_inception(full):
    norms = [m for m in full.modules() if isinstance(m, torch.nn.BatchNorm3d)]
    assert len(norms) == 57
    assert all(m.eps == 1e-3 and m.momentum == 0.01 for m in norms)


def test_logits_equal_the_reference_on_the_same_weights(full):
    load_i3d_checkpoint(full, seeded_state(REFERENCE["shapes"], GOLDEN["weight_seed"]))
    with torch.no_grad():
        logits = full.eval()(golden_clip())
    expected = torch.tensor(GOLDEN["logits"])
    assert logits.shape == expected.shape
    torch.testing.assert_close(logits, expected, rtol=1e-4, atol=1e-4 * expected.abs().max().item())


def test_flow_and_charades_layouts_differ_only_where_the_checkpoints_do():
    flow, charades = shapes(InceptionI3d(in_channels=2)), shapes(InceptionI3d(157))
    expected = dict(REFERENCE["shapes"], **{FIRST_CONV: [64, 2, 7, 7, 7]})
    assert flow == expected
    assert charades["logits.conv3d.weight"] == [157, 1024, 1, 1, 1]
    assert charades["logits.conv3d.bias"] == [157]


def test_data_parallel_checkpoint_file_loads(tmp_path):
    source, target = build_i3d("tiny"), build_i3d("tiny")
    prefixed = {"module." + k: v for k, v in source.state_dict().items()}
    for legacy in (False, True):  # the published files predate torch's zip format
        path = tmp_path / f"dp-{legacy}.pt"
        torch.save(prefixed, path, _use_new_zipfile_serialization=not legacy)
        load_i3d_checkpoint(target, path)
        for key, value in source.state_dict().items():
            assert torch.equal(target.state_dict()[key], value), key
        target = build_i3d("tiny")


def test_checkpoint_loads_into_a_data_parallel_model():
    source, target = build_i3d("tiny"), build_i3d("tiny")
    assert load_i3d_checkpoint(torch.nn.DataParallel(target), source.state_dict()).module is target
    assert torch.equal(target.logits.conv3d.weight, source.logits.conv3d.weight)


def test_checkpoint_without_batch_counters_loads(full):
    old = {k: v for k, v in InceptionI3d().state_dict().items() if "num_batches_tracked" not in k}
    before = full.state_dict()["Mixed_5c.b0.bn.num_batches_tracked"].clone()
    assert load_i3d_checkpoint(full, old) is full
    assert torch.equal(full.state_dict()["logits.conv3d.weight"], old["logits.conv3d.weight"])
    assert torch.equal(full.state_dict()["Mixed_5c.b0.bn.num_batches_tracked"], before)


def test_rgb_checkpoint_into_flow_model_names_the_key(full):
    with pytest.raises(CheckpointError) as err:
        load_i3d_checkpoint(InceptionI3d(in_channels=2), full.state_dict())
    assert str(err.value) == f"{FIRST_CONV}: checkpoint (64, 3, 7, 7, 7), model (64, 2, 7, 7, 7)"


def test_wrong_class_count_and_stray_keys_are_one_line(full):
    with pytest.raises(CheckpointError, match=r"^logits\.conv3d\.weight: checkpoint \(400, 1024"):
        load_i3d_checkpoint(InceptionI3d(157), full.state_dict())
    stray = dict(full.state_dict(), **{"head.weight": torch.zeros(1)})
    with pytest.raises(CheckpointError, match=r"^head\.weight: unexpected in checkpoint$"):
        load_i3d_checkpoint(full, stray)
    missing = {k: v for k, v in full.state_dict().items() if k != FIRST_CONV}
    with pytest.raises(CheckpointError, match=r"^Conv3d_1a_7x7\.conv3d\.weight: missing") as err:
        load_i3d_checkpoint(full, missing)
    assert "\n" not in str(err.value)


def test_unreadable_checkpoint_files(tmp_path):
    with pytest.raises(CheckpointError, match="no such checkpoint file"):
        load_i3d_checkpoint(build_i3d("tiny"), tmp_path / "absent.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable torch checkpoint") as err:
        load_i3d_checkpoint(build_i3d("tiny"), tmp_path / "junk.pt")
    assert "\n" not in str(err.value)
    torch.save([1, 2], tmp_path / "list.pt")
    with pytest.raises(CheckpointError, match="holds a list, not a state dict"):
        load_i3d_checkpoint(build_i3d("tiny"), tmp_path / "list.pt")


def mixed_5c_frames(frames: int) -> int:
    """Frames left after the three temporal stride-2 stages, each rounding up."""
    for _ in range(3):
        frames = math.ceil(frames / 2)
    return frames


@pytest.mark.parametrize("frames", [8, 9, 12, 16])
@pytest.mark.parametrize("height,width", [(32, 32), (48, 64), (112, 112)])
def test_output_shapes(frames, height, width):
    model = build_i3d("tiny", num_classes=7).eval()
    x = torch.randn(2, 3, frames, height, width)
    with torch.no_grad():
        fmap, logits = model.feature_map(x), model(x)
        features, per_clip = model.extract_features(x), model.clip_logits(x)
    t = mixed_5c_frames(frames)
    assert fmap.shape == (2, model.num_features, t, math.ceil(height / 32), math.ceil(width / 32))
    assert logits.shape == (2, 7, max(t - 1, 1))
    assert features.shape == (2, model.num_features)
    assert per_clip.shape == (2, 7)


def test_adaptive_pool_averages_two_frame_windows_over_the_whole_map():
    model = build_i3d("tiny", num_classes=5).eval()
    randomise_batch_norm(model)
    x = clip(frames=24, size=112)
    with torch.no_grad():
        fmap, logits = model.feature_map(x), model(x)
        assert fmap.shape[2:] == (3, 4, 4)
        head = model.logits.conv3d
        windows = [fmap[:, :, i : i + 2].mean((2, 3, 4)) for i in range(2)]
        expected = torch.stack([w @ head.weight.flatten(1).T + head.bias for w in windows], 2)
        torch.testing.assert_close(logits, expected, rtol=1e-5, atol=1e-6)
        pooled = fmap.mean((2, 3, 4)) @ head.weight.flatten(1).T + head.bias
        torch.testing.assert_close(model.clip_logits(x), pooled, rtol=1e-5, atol=1e-6)


def test_clip_logits_equal_forward_mean_for_sixteen_frames():
    model = build_i3d("tiny", num_classes=5).eval()
    randomise_batch_norm(model)
    x = clip(frames=16, size=64)
    with torch.no_grad():
        torch.testing.assert_close(model.clip_logits(x), model(x).mean(2), rtol=1e-5, atol=1e-6)


def test_spatial_squeeze_off_keeps_the_unit_dims():
    model = InceptionI3d(3, spatial_squeeze=False, width=0.25).eval()
    with torch.no_grad():
        assert model(clip(size=32)).shape == (2, 3, 1, 1, 1)


@pytest.mark.parametrize(
    "shape,problem",
    [
        ((2, 3, 7, 32, 32), "7 frames"),
        ((2, 3, 8, 31, 32), "too small"),
        ((2, 3, 8, 32, 16), "too small"),
        ((2, 2, 8, 32, 32), "2 channels, this model takes 3"),
        ((3, 8, 32, 32), "expected a clip batch"),
    ],
)
def test_bad_clips_raise(shape, problem):
    model = build_i3d("tiny")
    with pytest.raises(ClipShapeError, match=problem):
        model(torch.zeros(shape))
    with pytest.raises(ValueError, match=problem):
        model.extract_features(torch.zeros(shape))


@pytest.mark.parametrize("variant", sorted(I3D_VARIANTS))
@pytest.mark.parametrize("channels", [3, 2])
def test_variants_train_a_step(variant, channels):
    model = build_i3d(variant, in_channels=channels, num_classes=4).train()
    logits = model.clip_logits(clip(channels, frames=8, size=32))
    torch.nn.functional.cross_entropy(logits, torch.tensor([0, 3])).backward()
    for name, p in model.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), name
    assert model.Conv3d_1a_7x7.bn.num_batches_tracked.item() == 1


def test_variants_shrink_and_keep_channels_multiples_of_eight():
    sizes = {name: sum(p.numel() for p in build_i3d(name).parameters()) for name in I3D_VARIANTS}
    assert sizes["full"] > sizes["small"] > sizes["tiny"]
    for name, variant in I3D_VARIANTS.items():
        model = build_i3d(name)
        assert model.width == variant.width
        assert variant.frames >= 8 and variant.size >= 32
        convs = [m for m in model.modules() if isinstance(m, torch.nn.Conv3d)][:-1]
        assert all(c.out_channels % 8 == 0 for c in convs), name
    assert build_i3d("small").num_features == 512
    assert [scale_width(c, 0.25) for c in (16, 24, 64, 208, 1)] == [8, 8, 16, 56, 8]


def test_dropout_is_a_drop_probability():
    x = clip(size=32)
    for p, same in ((0.0, True), (0.5, False)):
        model = build_i3d("tiny", num_classes=6, dropout=p)
        randomise_batch_norm(model)
        model.train()
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm3d):
                m.eval()
        torch.manual_seed(0)
        with torch.no_grad():
            train_out = model.clip_logits(x)
            eval_out = model.eval().clip_logits(x)
        assert torch.allclose(train_out, eval_out) == same, p
        assert model.dropout.p == p


def test_replace_logits_and_truncated_models():
    model = build_i3d("tiny")
    model.replace_logits(11)
    assert model.num_classes == 11 and model.logits.conv3d.weight.shape[0] == 11
    with torch.no_grad():
        assert model.eval()(clip()).shape == (2, 11, 1)
    trunk = InceptionI3d(final_endpoint="Mixed_4f", width=0.25)
    assert not any(k.startswith(("logits", "Mixed_5")) for k in trunk.state_dict())
    with torch.no_grad():
        assert trunk.eval()(clip()).shape == (2, trunk.num_features, 2, 2, 2)
    with pytest.raises(ValueError, match="no logits"):
        trunk.replace_logits(3)
    headless = build_i3d("tiny", final_endpoint="Mixed_5c")
    assert headless.logits is None and headless.num_features == build_i3d("tiny").num_features
    with torch.no_grad():
        assert headless.eval().extract_features(clip()).shape == (2, headless.num_features)
    with pytest.raises(ValueError, match="no logits"):
        headless.clip_logits(clip())


@pytest.mark.parametrize(
    "kwargs,problem",
    [
        ({"final_endpoint": "Mixed_9z"}, "unknown final endpoint"),
        ({"dropout": 1.0}, "drop probability"),
        ({"width": 0.0}, "width multiplier"),
        ({"num_classes": 0}, "num_classes"),
    ],
)
def test_bad_arguments(kwargs, problem):
    with pytest.raises(ValueError, match=problem):
        InceptionI3d(**kwargs)
    with pytest.raises(ValueError, match="unknown I3D variant 'huge'"):
        build_i3d("huge")


@given(st.integers(1, 300), st.integers(1, 7), st.integers(1, 3))
def test_same_padding_gives_tf_output_size(size, kernel, stride):
    ((front, back),) = same_padding([size], [kernel], [stride])
    assert 0 <= back - front <= 1
    padded = size + front + back
    out = (padded - kernel) // stride + 1 if padded >= kernel else 0
    assert out == math.ceil(size / stride)


def test_channels_last_bf16_autocast_matches_fp32():
    model = build_i3d("tiny", num_classes=5).eval()
    randomise_batch_norm(model)
    x = clip(frames=16, size=64)
    with torch.no_grad():
        ref = model(x)
        fast = model.to(memory_format=torch.channels_last_3d)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            out = fast(x.to(memory_format=torch.channels_last_3d))
    assert out.shape == ref.shape
    torch.testing.assert_close(out.float(), ref, rtol=0.1, atol=0.05)


def test_bf16_autocast_training_gradients_stay_finite_where_the_map_has_two_frames():
    """16 frames leave Mixed_5 two frames (8 frames at 32 px leave Mixed_4 two), where oneDNN's
    bf16 backward of a 3-frame kernel gave non-finite gradients for some inputs: those convs run
    in fp32, so every gradient of a training step is finite."""
    for frames, size in ((8, 32), (16, 64)):
        for seed in range(4):
            torch.manual_seed(seed)
            model = build_i3d("tiny", num_classes=5).train()
            x = clip(frames=frames, size=size).contiguous(memory_format=torch.channels_last_3d)
            with torch.autocast("cpu", dtype=torch.bfloat16):
                loss = model(x).float().square().mean()
            loss.backward()
            bad = [n for n, p in model.named_parameters() if not torch.isfinite(p.grad).all()]
            assert not bad, (frames, size, seed, bad)


def test_channels_last_layout_computes_what_the_contiguous_layout_does():
    """Same state dict, same outputs (fp32) and same gradients (float64: in fp32 a max pool whose
    window holds two values within rounding may route a gradient to either, in both layouts)."""
    torch.manual_seed(0)
    fast = build_i3d("tiny", num_classes=5, dropout=0.0)
    plain = build_i3d("tiny", num_classes=5, dropout=0.0, channels_last=False)
    randomise_batch_norm(fast)
    plain.load_state_dict(fast.state_dict())
    conv = fast.Conv3d_1a_7x7.conv3d.weight
    assert conv.is_contiguous(memory_format=torch.channels_last_3d) and not conv.is_contiguous()
    assert plain.Conv3d_1a_7x7.conv3d.weight.is_contiguous()
    x = clip(frames=16, size=64)
    with torch.no_grad():
        fa, fb = fast.eval().forward(x), plain.eval().forward(x)
    assert fa.is_contiguous() and fa.shape == fb.shape
    torch.testing.assert_close(fa, fb, rtol=1e-4, atol=1e-4)
    grads = []
    for model in (fast.double().train(), plain.double().train()):
        logits = model.clip_logits(x.double())
        logits.square().sum().backward()
        grads.append({n: p.grad for n, p in model.named_parameters() if p.grad is not None})
        assert model.Conv3d_1a_7x7.conv3d.weight.is_contiguous() == (model is plain)
    assert grads[0].keys() == grads[1].keys() and len(grads[0]) > 100
    for name, grad in grads[0].items():
        assert grad.norm() > 0, name
        torch.testing.assert_close(grad, grads[1][name], rtol=1e-7, atol=1e-9)
