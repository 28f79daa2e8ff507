"""Auxiliary physics targets (predictor.evidence) and a run that regresses them (--aux)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from mcenv.dataset import GenerateConfig, episode_id, generate
from mcenv.labeller import PRISMATIC_MIN_EXTENT, REVOLUTE_MIN_EXTENT
from predictor.config import TrainConfig
from predictor.data import ClipDataset, read_annotations
from predictor.evidence import (
    ANGLE_FLOOR,
    AUX_FIELDS,
    LENGTH_FLOOR,
    EvidenceError,
    evidence_targets,
    standardise,
)
from predictor.model import ModelSpec, MotionCodeNet, aux_loss
from predictor.runs import load_checkpoint
from predictor.train import train

PRI = AUX_FIELDS.index("log_prismatic_extent_1")
REV = AUX_FIELDS.index("log_revolute_extent_1")


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    """Three scripted clips of different codes: a cup shaken, a drawer pulled, a knob turned."""
    out = tmp_path_factory.mktemp("gen")
    tasks = ("shake_prismatic", "open_drawer", "turn_knob")
    cfg = GenerateConfig(out=str(out), clips=3, seed=3, size=64, tasks=tasks)
    return generate(cfg, show_progress=False).parent


def test_targets_are_the_physics_the_labels_were_thresholded_from(generated):
    records = read_annotations(generated / "manifest.csv")
    targets = evidence_targets(records, generated)
    assert targets.shape == (len(records), len(AUX_FIELDS)) and np.isfinite(targets).all()
    for record, row in zip(records, targets, strict=True):
        _, _, prismatic, revolute, _ = record.target
        moved = 10 ** row[PRI] - LENGTH_FLOOR >= PRISMATIC_MIN_EXTENT
        turned = 10 ** row[REV] - ANGLE_FLOOR >= REVOLUTE_MIN_EXTENT
        assert moved == (prismatic > 0), (record.uid, record.motion_code, row[PRI])
        assert turned == (revolute > 0), (record.uid, record.motion_code, row[REV])
    assert len({tuple(r.target) for r in records}) > 1  # the clips differ, so the rows can


def test_standardise_leaves_a_constant_column_at_zero():
    values = np.array([[1.0, 5.0], [3.0, 5.0]], np.float32)
    z, mean, std = standardise(values)
    assert np.allclose(mean, [2.0, 5.0]) and np.allclose(std, [1.0, 1.0])
    assert np.allclose(z, [[-1.0, 0.0], [1.0, 0.0]])


def test_a_clip_without_its_trajectory_is_named(generated, tmp_path):
    broken = tmp_path / "data"
    shutil.copytree(generated, broken)
    records = read_annotations(broken / "manifest.csv")
    episode = episode_id(records[0].video_id, records[0].camera)
    (broken / "trajectories" / f"{episode}.npz").unlink()
    with pytest.raises(EvidenceError, match=episode):
        evidence_targets(records, broken)


def test_the_auxiliary_head_trains_the_backbone_and_prediction_ignores_it():
    spec = ModelSpec(variant="tiny", streams=("rgb", "flow"), aux_dim=len(AUX_FIELDS))
    net = MotionCodeNet(spec)
    batch = {"rgb": torch.randn(2, 3, 8, 64, 64), "flow": torch.randn(2, 2, 8, 64, 64)}
    logits, aux = net(batch, with_aux=True)
    assert set(aux) == {"rgb", "flow"} and aux["rgb"].shape == (2, len(AUX_FIELDS))
    aux_loss(aux, torch.zeros(2, len(AUX_FIELDS))).backward()
    for stream in ("rgb", "flow"):
        grads = [p.grad for p in net.streams[stream].backbone.parameters()]
        assert any(g is not None and g.abs().sum() > 0 for g in grads)
        assert all(p.grad is None for p in net.streams[stream].heads.parameters())
    net.eval()
    plain = net(batch)
    assert set(plain) == {"rgb", "flow"} and all(len(heads) == 5 for heads in plain.values())
    assert ModelSpec.from_dict({**spec.to_dict(), "aux_dim": 0}).aux_dim == 0
    old = {k: v for k, v in spec.to_dict().items() if k != "aux_dim"}  # before aux existed
    assert ModelSpec.from_dict(old).aux_dim == 0


def test_a_run_with_aux_records_its_loss_and_predicts(generated, tmp_path):
    records = read_annotations(generated / "manifest.csv")
    split = max({r.split for r in records}, key=[r.split for r in records].count)
    cfg = TrainConfig(
        data=str(generated), out=str(tmp_path / "run"), variant="tiny", streams="rgb",
        nouns="off", epochs=1, batch_size=2, frames=8, size=64, split=split, aux=1.0,
    )  # fmt: skip
    (path,) = train(cfg)
    history = json.loads((path.parent / "history.json").read_text())
    assert math.isfinite(history[0]["aux_loss"]) and history[0]["aux_loss"] > 0
    model = load_checkpoint(path)
    assert model.spec.aux_dim == len(AUX_FIELDS)
    scale = torch.load(path, weights_only=False)["aux_scale"]
    raw = evidence_targets([r for r in records if r.split == split], generated)
    assert scale["fields"] == list(AUX_FIELDS)
    assert np.allclose(scale["mean"], raw.mean(axis=0), atol=1e-5)
    item = ClipDataset(records, generated, frames=8, size=64, streams=("rgb",))[0]
    with torch.no_grad():
        out = model.net({"rgb": item["rgb"][None]})
    assert len(out["rgb"]) == 5 and out["rgb"][0].shape == (1, 5)
