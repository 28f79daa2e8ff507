"""The motion-code model: heads, fusion, decoding, and initialising from pytorch-i3d weights."""

from __future__ import annotations

import pytest
import torch

from mcenv import MotionCode
from predictor.i3d import CheckpointError, InceptionI3d, build_i3d
from predictor.model import (
    ModelSpec,
    MotionCodeNet,
    code_loss,
    decode,
    decode_codes,
    probabilities,
)


def _batch(b: int = 2, t: int = 8, s: int = 32, nouns: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    out = {
        "rgb": torch.rand(b, 3, t, s, s, generator=g) * 2 - 1,
        "flow": torch.rand(b, 2, t, s, s, generator=g) * 2 - 1,
    }
    if nouns:
        out["nouns"] = torch.rand(b, nouns, generator=g)
    return out


def test_five_heads_per_stream_fusion_and_valid_decoding():
    net = MotionCodeNet(ModelSpec(variant="tiny", noun_dim=6)).eval()
    with torch.no_grad():
        out = net(_batch(nouns=6))
    assert set(out) == {"rgb", "flow", "nouns"}
    assert [h.shape[1] for h in out["rgb"]] == [5, 2, 3, 3, 2]
    probs = probabilities(out)
    for i in range(5):
        mean = (probs["rgb"][i] + probs["flow"][i]) / 2
        torch.testing.assert_close(probs["fused"][i], mean)
    assert decode(probs["fused"]).shape == (2, 5)
    assert all(isinstance(c, MotionCode) for c in decode_codes(probs["fused"]))
    with pytest.raises(ValueError, match="nouns"):
        net({k: v for k, v in _batch().items()})


def test_loss_is_the_weighted_sum_of_head_cross_entropies():
    logits = [torch.zeros(3, n) for n in (5, 2, 3, 3, 2)]
    target = torch.zeros(3, 5, dtype=torch.long)
    expected = sum(torch.log(torch.tensor(float(n))) for n in (5, 2, 3, 3, 2))
    torch.testing.assert_close(code_loss(logits, target), expected)
    weighted = code_loss(logits, target, (2, 0, 0, 0, 0))
    torch.testing.assert_close(weighted, 2 * torch.log(torch.tensor(5.0)))


def test_only_a_pretrained_backbone_freezes_and_gets_no_gradient(tmp_path):
    net = MotionCodeNet(ModelSpec(variant="tiny", streams=("rgb", "flow")))
    path = tmp_path / "rgb_tiny.pt"
    torch.save(build_i3d("tiny", in_channels=3, num_classes=400).state_dict(), path)
    net.load_backbone("rgb", str(path))
    assert net.set_backbone_frozen(True) == ("rgb",)
    net.train()
    net.backbones_eval()
    assert not net.streams["rgb"].backbone.training and net.streams["flow"].backbone.training
    target = torch.zeros(2, 5, dtype=torch.long)
    logits = net(_batch())
    sum(code_loss(logits[s], target) for s in ("rgb", "flow")).backward()
    assert all(p.grad is None for p in net.streams["rgb"].backbone.parameters())
    assert all(p.grad is not None for p in net.streams["rgb"].heads.parameters())
    assert any(p.grad is not None for p in net.streams["flow"].backbone.parameters())
    assert net.set_backbone_frozen(False) == ()


def test_backbone_initialises_from_a_pytorch_i3d_state_dict(tmp_path):
    ref = InceptionI3d(num_classes=157, in_channels=2)
    path = tmp_path / "flow_charades.pt"
    torch.save({f"module.{k}": v for k, v in ref.state_dict().items()}, path)
    net = MotionCodeNet(ModelSpec(variant="full", streams=("flow",)))
    net.load_backbone("flow", str(path))
    got = net.streams["flow"].backbone.state_dict()
    key = "Mixed_5c.b3b.conv3d.weight"
    torch.testing.assert_close(got[key], ref.state_dict()[key])
    assert got["logits.conv3d.weight"].shape[0] == 400
    rgb = MotionCodeNet(ModelSpec(variant="full", streams=("rgb",)))
    with pytest.raises(CheckpointError, match="Conv3d_1a_7x7"):
        rgb.load_backbone("rgb", str(path))


def test_a_missing_or_mismatched_checkpoint_names_the_file_stream_and_variant(tmp_path):
    net = MotionCodeNet(ModelSpec(variant="tiny", streams=("rgb",)))
    backbone = net.streams["rgb"].backbone
    classes = backbone.num_classes
    path = tmp_path / "rgb_imagenet.pt"
    with pytest.raises(CheckpointError, match="rgb_imagenet.pt: no such checkpoint file"):
        net.load_backbone("rgb", str(path))
    torch.save(InceptionI3d(num_classes=157).state_dict(), path)  # the published layout
    with pytest.raises(
        CheckpointError, match=r"rgb_imagenet.pt \(rgb stream\): .*fit --variant full, not tiny"
    ):
        net.load_backbone("rgb", str(path))
    assert backbone.num_classes == classes, "the logits swapped in for the load are put back"
    assert not net.streams["rgb"].pretrained and net.set_backbone_frozen(True) == ()


def test_heads_can_read_an_earlier_endpoint_whose_later_blocks_then_stay_unused():
    spec = ModelSpec(variant="tiny", streams=("flow",), readout="Mixed_4f")
    net = MotionCodeNet(spec)
    stream = net.streams["flow"]
    assert stream.heads.heads[0].in_features == 208  # Mixed_4f's 832 channels at width 0.25
    batch, seen = _batch(), {}
    stream.backbone.Mixed_4f.register_forward_hook(lambda m, i, o: seen.update(map=o))
    stream.backbone.Mixed_5b.register_forward_hook(lambda m, i, o: seen.update(later=o))
    stream.heads.heads[0].register_forward_hook(lambda m, i, o: seen.update(heads=i[0]))
    with torch.no_grad():
        net.eval()(batch)
    assert "later" not in seen  # the blocks after the readout never run
    torch.testing.assert_close(seen["heads"], seen["map"].mean((2, 3, 4)))
    net.train()
    code_loss(net(batch)["flow"], torch.zeros(2, 5, dtype=torch.long)).backward()
    assert stream.backbone.Mixed_5c.b0.conv3d.weight.grad is None
    assert stream.backbone.Mixed_4f.b0.conv3d.weight.grad is not None
    assert ModelSpec.from_dict(spec.to_dict()) == spec
    old = {k: v for k, v in ModelSpec(variant="tiny").to_dict().items() if k != "readout"}
    assert ModelSpec.from_dict(old).readout == "Mixed_5c"  # checkpoints from before readout
    with pytest.raises(ValueError, match="no endpoint 'Mixed_9z'"):
        MotionCodeNet(ModelSpec(variant="tiny", readout="Mixed_9z"))
