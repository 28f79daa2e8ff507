"""Several views of one episode read together (predictor.views, --views): grouping the clips,
the model's view pooling, and a run that trains, evaluates and predicts on them."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

import predictor
from mcenv.dataset import GenerateConfig, episode_id, generate
from predictor.config import TrainConfig
from predictor.data import read_annotations
from predictor.evaluate import model_items, predict_dataset
from predictor.model import CodeHeads, ModelSpec, MotionCodeNet
from predictor.runs import load_run
from predictor.sources import DataSource, open_source
from predictor.train import train, training_clips
from predictor.video import read_video
from predictor.views import (
    ViewsError,
    flat_records,
    group_views,
    parse_views,
    with_partner_views,
)


@pytest.fixture(scope="module")
def two_views(tmp_path_factory) -> Path:
    """Three scripted episodes of different codes, each rendered from ego and third."""
    out = tmp_path_factory.mktemp("views")
    tasks = ("shake_prismatic", "open_drawer", "turn_knob")
    cfg = GenerateConfig(
        out=str(out), clips=3, seed=3, size=64, tasks=tasks, cameras=("ego", "third")
    )
    return generate(cfg, show_progress=False).parent


@pytest.fixture(scope="module")
def views_run(two_views, tmp_path_factory) -> Path:
    """A tiny RGB run trained one epoch on the episodes' ego and third views together."""
    records = read_annotations(two_views / "manifest.csv")
    split = max(sorted({r.split for r in records}), key=[r.split for r in records].count)
    out = tmp_path_factory.mktemp("views_run")
    cfg = TrainConfig(
        data=str(two_views), out=str(out), variant="tiny", streams="rgb", nouns="off",
        epochs=1, batch_size=2, frames=8, size=64, split=split, views="ego,third",
    )  # fmt: skip
    train(cfg)
    return out


def test_views_are_parsed_strictly():
    assert parse_views("") == ()
    assert parse_views("ego, third") == ("ego", "third")
    with pytest.raises(ViewsError, match="twice"):
        parse_views("ego,ego")
    with pytest.raises(ViewsError, match="two or more"):
        parse_views("ego")


def test_clips_group_into_episodes_in_the_order_of_the_views(two_views):
    records = read_annotations(two_views / "manifest.csv")
    groups = group_views(records, ("third", "ego"))
    assert len(groups) == 3
    for third, ego in groups:
        assert (third.camera, ego.camera) == ("third", "ego")
        assert episode_id(third.video_id, "third") == episode_id(ego.video_id, "ego")
        assert third.motion_code == ego.motion_code
    assert len({g[0].motion_code for g in groups}) > 1
    assert flat_records(groups)[:2] == list(groups[0])
    # An episode without one of the views is left out; none with them all is an error.
    short = [r for r in records if r.uid != groups[0][0].uid]
    assert len(group_views(short, ("third", "ego"))) == 2
    with pytest.raises(ViewsError, match="cameras: ego, third"):
        group_views(records, ("ego", "top"))
    mixed = [replace(r, motion_code=groups[1][0].motion_code) if r is groups[0][0] else r
             for r in records]  # fmt: skip
    with pytest.raises(ViewsError, match="different codes"):
        group_views(mixed, ("third", "ego"))


def test_a_views_run_trains_on_and_records_only_episodes_with_every_view(two_views):
    opened = open_source(DataSource(str(two_views)))
    records = [replace(r, split="train") for r in opened.records]
    lone = records[0]  # its episode's other view dropped: nothing to pair it with
    opened.records = [r for r in records
                      if r is lone or episode_id(r.video_id, r.camera)
                      != episode_id(lone.video_id, lone.camera)]  # fmt: skip
    cfg = TrainConfig(data=str(two_views), split="train", views="ego,third")
    used = training_clips(opened, cfg)
    assert lone not in used and len(used) == 2 * len(group_views(used, ("ego", "third")))
    assert lone in training_clips(opened, replace(cfg, views=""))


def test_view_pooling_keeps_each_features_largest_value_over_the_views():
    torch.manual_seed(0)
    net = MotionCodeNet(ModelSpec(variant="tiny", streams=("rgb",), views=2)).eval()
    a, b = torch.randn(2, 3, 8, 64, 64), torch.randn(2, 3, 8, 64, 64)
    with torch.no_grad():
        logits = net({"rgb": torch.stack([a, b], dim=1)})["rgb"]
    assert [tuple(lg.shape) for lg in logits] == [(2, 5), (2, 2), (2, 3), (2, 3), (2, 2)]
    # The pooling itself, on features one can read (each channel's mean) instead of a fresh
    # I3D's, whose features are all about 1e-5: the heads see max(view a, view b).
    stream = net.streams["rgb"]
    stream.backbone.extract_features = lambda x, endpoint=None: x.mean((2, 3, 4))
    stream.heads = CodeHeads(3).eval()
    with torch.no_grad():
        ab = stream(torch.stack([a, b], dim=1))[0]
        ba = stream(torch.stack([b, a], dim=1))[0]
        want = stream.heads(torch.maximum(a.mean((2, 3, 4)), b.mean((2, 3, 4))))
    assert all(torch.equal(x, y) for x, y in zip(ab, ba, strict=True))
    assert all(torch.allclose(x, y) for x, y in zip(ab, want, strict=True))
    with pytest.raises(ValueError, match="2 view"):
        net({"rgb": a})
    assert ModelSpec.from_dict({"variant": "tiny", "streams": ["rgb"], "noun_dim": 0,
                                "dropout": 0.5}).views == 1  # fmt: skip


def test_a_run_with_views_trains_evaluates_and_predicts(two_views, views_run):
    records = read_annotations(two_views / "manifest.csv")
    model = load_run(views_run)["baseline"]
    assert model.spec.views == 2
    episodes = model_items(model, records)
    assert len(episodes) == 3 and {r.camera for r in episodes} == {"ego"}
    p = predict_dataset(model, records, two_views)
    assert p.uids == [episode_id(r.video_id, "ego") for r in episodes]
    assert np.array_equal(p.true, np.array([r.target for r in episodes]))
    ego, third = (read_video(two_views / "videos" / f"{episodes[0].video_id[:-3]}{c}.mp4")[0]
                  for c in ("ego", "third"))  # fmt: skip
    run = predictor.load(views_run)
    assert run.predict([ego, third]).code is not None
    with pytest.raises(ViewsError, match="ego, third"):
        run.predict(ego)


def test_score_renders_fresh_demos_from_every_view_a_views_run_reads(views_run, tmp_path, capsys):
    from mcenv.cli import main

    args = ["score", "--checkpoint", str(views_run), "--tasks", "open_drawer,turn_knob",
            "--clips", "2", "--size", "64", "--workers", "1"]  # fmt: skip
    assert main([*args, "--camera", "ego,third", "--out", str(tmp_path / "s")]) == 0
    out = capsys.readouterr().out  # one prediction per demo, both views
    assert "on 2 episodes, each read from ego and third" in out
    assert main([*args, "--camera", "ego", "--out", str(tmp_path / "one")]) == 2
    assert "every one of the views ego, third" in capsys.readouterr().err


def test_a_views_run_refits_per_episode_and_the_refitted_run_reads_both_views(
    two_views, views_run, tmp_path
):
    from predictor.refit import refit_run

    records = read_annotations(two_views / "manifest.csv")
    report = refit_run(views_run, tmp_path / "refit")
    entry = report["models"]["baseline"]
    trained = load_run(views_run)["baseline"]
    episodes = model_items(trained, records)
    split = trained.config["split"]
    assert split != "train", "trained on another split than train: the refit reads the run's"
    assert entry["train_items"] == len([r for r in episodes if r.split == split]) == 1
    assert entry["val_items"] == len([r for r in episodes if r.split == "val"]) == 1
    refitted = load_run(tmp_path / "refit")["baseline"]
    assert refitted.spec.views == 2
    val = [r for r in records if r.split == "val"]
    for run, key in ((trained, "val_before"), (refitted, "val_after")):
        p = predict_dataset(run, val, two_views)
        assert len(p.uids) == 1, "the episode's two views are one prediction"
        hit = p.by_stream["fused"] == p.true
        assert round(float(hit.all(1).mean() * 100), 2) == entry[key]["Entire code"], key


@pytest.fixture(scope="module")
def views_with_range(tmp_path_factory) -> tuple[Path, Path]:
    """The three episodes again with --holdout-views (the test episode also from ego-heldout), and
    a views run trained on their train split."""
    out = tmp_path_factory.mktemp("views_range")
    cfg = GenerateConfig(
        out=str(out), clips=3, seed=3, size=64, tasks=("shake_prismatic", "open_drawer",
        "turn_knob"), cameras=("ego", "third"), holdout_views=True,
    )  # fmt: skip
    data = generate(cfg, show_progress=False).parent
    run = tmp_path_factory.mktemp("views_range_run")
    train(TrainConfig(
        data=str(data), out=str(run), variant="tiny", streams="rgb", nouns="off", epochs=1,
        batch_size=1, frames=8, size=64, split="train", views="ego,third",
    ))  # fmt: skip
    return data, run


def test_a_views_run_reads_the_heldout_range_in_the_head_cameras_place(views_with_range):
    from mcenv.scene import HELDOUT_EGO
    from predictor.evaluate import evaluate_splits
    from predictor.views import STAND_INS

    assert STAND_INS == {"ego": HELDOUT_EGO}, "the stand-in is the scene's held-out head camera"
    data, run = views_with_range
    records = read_annotations(data / "manifest.csv")
    ranged = [r for r in records if r.split == "heldout_views"]
    test = [r for r in records if r.split == "test"]
    assert [r.camera for r in ranged] == ["ego-heldout"] and len(test) == 2
    # The split holds only the range's clip; its episode's third view comes from test, and the
    # range's clip stands in for ego, not the episode's own ego clip.
    (group,) = group_views(with_partner_views(ranged, test, ("ego", "third")), ("ego", "third"))
    assert [r.camera for r in group] == ["ego-heldout", "third"]
    assert group[1] in test
    (both,) = group_views([*test, *ranged], ("ego", "third"))
    assert [r.camera for r in both] == ["ego", "third"], "a clip of the view itself comes first"
    results = evaluate_splits(run, data)
    assert set(results) == {"test", "heldout_views"}
    assert results["heldout_views"]["n_clips"] == 1
    assert results["heldout_views"]["videos"] == sorted(r.video_id for r in group)
    assert results["test"]["videos"] == sorted(r.video_id for r in test)
