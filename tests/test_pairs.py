"""Training on pairs (``predictor train --pairs W``): the order keeps a context's two clips in
one batch, and the loss ties every head but the changed component's to read them alike."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from mcenv.dataset import GenerateConfig, generate
from predictor.config import TrainConfig
from predictor.data import read_annotations
from predictor.pairs import batch_pairs, pair_loss, pair_units
from predictor.train import train

PAIR = "000-0-01-00-0,000-0-01-01-0"
"""Two hover codes that differ in the revolute component only (one context performs both)."""


def test_units_keep_each_seeds_clips_together_and_cover_every_clip_once():
    seeds = [5, 7, 5, 9, 7, 11, 5, 13]
    units = pair_units(seeds, torch.Generator().manual_seed(0))
    assert all(len(u) == 2 for u in units)
    assert sorted(i for u in units for i in u) == list(range(len(seeds)))
    shared = [u for u in units if seeds[u[0]] == seeds[u[1]]]
    assert len(shared) == 2  # seed 7's two clips, and two of seed 5's three
    again = pair_units(seeds, torch.Generator().manual_seed(0))
    assert again == units
    assert pair_units(seeds, torch.Generator().manual_seed(1)) != units
    with pytest.raises(ValueError, match="episode seed"):
        pair_units([1, None], torch.Generator())


def test_pairs_are_the_even_odd_neighbours_one_component_apart():
    seeds = [1, 1, 2, 2, 3, 4, 5, 5]
    targets = np.array([
        [2, 0, 1, 0, 0], [2, 0, 1, 1, 0],  # one context, revolute apart: a pair
        [2, 0, 1, 0, 0], [2, 0, 1, 0, 0],  # one context, one code (two cameras): none
        [2, 0, 0, 0, 0], [2, 1, 0, 0, 0],  # one component apart, two contexts: none
        [1, 0, 1, 0, 0], [2, 1, 1, 0, 0],  # one context, two components apart: none
    ])  # fmt: skip
    assert batch_pairs(list(range(8)), seeds, targets).tolist() == [[0, 1, 3]]
    shifted = [7, 0, 1, 2]  # a unit split by the batch's start pairs nothing
    assert batch_pairs(shifted, seeds, targets).tolist() == []


def test_the_loss_counts_the_shared_heads_alone():
    torch.manual_seed(0)
    classes = (5, 2, 3, 3, 2)
    same = [torch.randn(1, c).repeat(2, 1) for c in classes]
    pairs = torch.tensor([[0, 1, 3]])
    apart = [lg.clone() for lg in same]
    apart[3][1] += torch.tensor([4.0, 0.0, -4.0])  # only the changed component's head differs
    assert float(pair_loss({"rgb": apart}, pairs)) == pytest.approx(0.0, abs=1e-7)
    wrong = [lg.clone().requires_grad_() for lg in same]
    shift = torch.zeros(2, 3)
    shift[1] = torch.tensor([4.0, 0.0, -4.0])
    shifted = [w + shift if i == 2 else w for i, w in enumerate(wrong)]
    loss = pair_loss({"rgb": shifted}, pairs)
    assert float(loss.detach()) > 0.1  # prismatic is shared: reading it apart costs
    loss.backward()
    assert wrong[2].grad.abs().sum() > 0
    assert wrong[3].grad.abs().sum() == 0  # the changed component's head is left alone
    two = pair_loss({"rgb": apart, "flow": [w.detach() for w in shifted]}, pairs)
    assert float(two) == pytest.approx(float(loss.detach()), rel=1e-6)  # summed over streams
    assert float(pair_loss({"rgb": same}, torch.zeros(0, 3, dtype=torch.long))) == 0.0


@pytest.fixture(scope="module")
def paired(tmp_path_factory):
    """Two contexts, each rendered under both codes of ``PAIR`` (four clips, 32 px)."""
    out = tmp_path_factory.mktemp("paired")
    cfg = GenerateConfig(out=str(out), clips=4, seed=2, size=32, codes=PAIR, contrast=2)
    return generate(cfg, show_progress=False).parent


def test_a_run_with_pairs_records_the_pair_loss(paired, tmp_path):
    records = read_annotations(paired / "manifest.csv")
    split = max({r.split for r in records}, key=[r.split for r in records].count)
    chosen = [r for r in records if r.split == split]
    assert len({r.seed for r in chosen}) < len(chosen), "the fixture has no pair in one split"
    cfg = TrainConfig(
        data=str(paired), out=str(tmp_path / "run"), variant="tiny", streams="rgb",
        nouns="off", epochs=1, batch_size=2, frames=8, size=32, split=split, pairs=1.0,
    )  # fmt: skip
    (path,) = train(cfg)
    history = json.loads((path.parent / "history.json").read_text())
    assert math.isfinite(history[0]["pair_loss"]) and history[0]["pair_loss"] > 0
    plain = dataclasses.replace(cfg, out=str(tmp_path / "plain"), pairs=0.0)
    (path,) = train(plain)
    assert "pair_loss" not in json.loads((path.parent / "history.json").read_text())[0]


@pytest.mark.parametrize(
    "change, message",
    [({"batch_size": 3}, "even --batch-size"), ({"balance": "components"}, "sets the clip order"),
     ({"pairs": -1.0}, "pairs must be >= 0")],
)  # fmt: skip
def test_bad_pair_settings_are_refused(paired, tmp_path, change, message):
    cfg = TrainConfig(
        data=str(paired), out=str(tmp_path / "run"), variant="tiny", streams="rgb",
        nouns="off", epochs=1, batch_size=2, frames=8, size=32, pairs=1.0,
    )  # fmt: skip
    with pytest.raises(ValueError, match=message):
        train(dataclasses.replace(cfg, **change))
