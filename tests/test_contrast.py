"""``mcenv generate --contrast K``: code-first clips in groups of K that share one episode context
(scene, objects, appearance, camera) under codes one component apart."""

from __future__ import annotations

import csv
import dataclasses
import json
from collections import Counter

import numpy as np
import pytest

from mcenv.dataset import (
    DatasetError,
    GenerateConfig,
    contrast_partners,
    generate,
    plan_clips,
    record_clip,
    resolve_holdouts,
    validate,
)
from mcenv.tasks import TASKS
from mcenv.taxonomy import MotionCode

DOF = (1, 2, 3)
"""Recurrence, prismatic, revolute: the components a group's codes may differ in."""


def _one_apart(a: str, b: str) -> list[int]:
    ca, cb = MotionCode.parse(a).components, MotionCode.parse(b).components
    return [i for i in range(5) if ca[i] != cb[i]]


def test_groups_share_a_context_under_codes_one_component_apart():
    k = 3
    cfg = GenerateConfig(out="", clips=600, seed=4, codes="all", holdout_codes="12", contrast=k)
    plans = plan_clips(cfg, TASKS)
    held = set(resolve_holdouts(cfg).codes)
    alone = plan_clips(dataclasses.replace(cfg, clips=200, contrast=1), TASKS)
    anchors = plans[::k]
    assert [(p.code, p.seed, p.split) for p in anchors] == [
        (p.code, p.seed, p.split) for p in alone
    ]
    shared = fallback = 0
    for g, anchor in enumerate(anchors):
        members = plans[g * k : (g + 1) * k]
        assert len({m.code for m in members if m.seed == anchor.seed}) == sum(
            m.seed == anchor.seed for m in members
        )  # no code twice in one context
        for m in members[1:]:
            if m.seed == anchor.seed:
                shared += 1
                assert _one_apart(anchor.code, m.code) in ([1], [2], [3])
                assert (m.task, m.split, m.views) == (anchor.task, anchor.split, anchor.views)
                assert (m.code in held) == (anchor.code in held)
            else:
                fallback += 1
                assert m.code == anchor.code
    assert shared > 0.9 * len(plans) * (k - 1) / k and fallback > 0
    varied = Counter(
        _one_apart(p.code, plans[p.index - p.index % k].code)[0]
        for p in plans
        if p.index % k and p.seed == plans[p.index - p.index % k].seed
    )
    assert set(varied) == set(DOF)
    assert all(p.split == "heldout_codes" for p in plans if p.code in held)
    assert plan_clips(dataclasses.replace(cfg, clips=601), TASKS)[:600] == plans  # grows in place
    plain = GenerateConfig(out="", clips=50, seed=4, codes="all")
    assert "contrast" not in plain.identity()
    assert plan_clips(dataclasses.replace(plain, contrast=1), TASKS) == plan_clips(plain, TASKS)


def test_partners_are_the_codes_one_dof_component_away_in_the_same_context():
    import mcenv

    codes = [str(c) for c in mcenv.reachable_codes()]
    hover = "000-0-01-00-0"
    partners = contrast_partners(hover, codes)
    assert partners and all(_one_apart(hover, c) in ([1], [2], [3]) for c in partners)
    assert all(mcenv.context_for(c).context == "hover" for c in partners)
    # every code one DOF component away that the hover context performs is a partner
    near = [c for c in codes if _one_apart(hover, c) in ([1], [2], [3])]
    assert sorted(partners) == sorted(c for c in near if mcenv.context_for(c).context == "hover")


def test_bad_contrast_requests_are_refused():
    with pytest.raises(DatasetError, match="--contrast must be at least 1, got 0"):
        plan_clips(GenerateConfig(out="", clips=4, codes="all", contrast=0), TASKS)
    with pytest.raises(DatasetError, match="--contrast groups code-first clips"):
        plan_clips(GenerateConfig(out="", clips=4, contrast=2), TASKS)


PAIR = "000-0-01-00-0,000-0-01-01-0"
"""Two hover codes that differ in the revolute component only."""


def test_a_pair_starts_from_the_same_picture_and_moves_apart(tmp_path):
    cfg = GenerateConfig(out=str(tmp_path), clips=2, seed=1, size=32, codes=PAIR, contrast=2)
    generate(cfg, show_progress=False)
    plans = plan_clips(cfg, TASKS)
    assert plans[0].seed == plans[1].seed and plans[0].code != plans[1].code
    first, second = (np.asarray(record_clip(cfg, p).frames["ego"]).astype(int) for p in plans)
    assert np.array_equal(first[0], second[0])  # one scene, one look, one camera
    n = min(len(first), len(second))
    assert np.abs(first[n - 1] - second[n - 1]).max() > 30  # different motions
    with (tmp_path / "manifest.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["motion_code"] for r in rows) == sorted(PAIR.split(","))
    assert rows[0]["seed"] == rows[1]["seed"]
    card = json.loads((tmp_path / "dataset_card.json").read_text())
    assert card["parameters"]["contrast"] == 2
    assert card["code_first"]["contrast"] == {
        "clips_per_context": 2,
        "partners_one_component_away": 1,
        "partners_in_a_context_of_their_own": 0,
    }
    assert validate(tmp_path) == []
