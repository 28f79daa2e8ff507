"""The main job end to end at a tiny size: code-first data with held-out codes and views, one
epoch of training, every split evaluated, fresh demos scored, the summary and pictures written;
then the same job with its heads refitted (the default), resumed from the first's stages."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from mcenv.mainjob import MainConfig, run_main
from predictor.i3d import CheckpointError, build_i3d
from predictor.runs import load_checkpoint

CODES = ("100-0-00-00-0", "101-0-00-00-0", "100-0-01-00-0", "101-0-01-00-0")
"""Taps and carries, still or along one axis: the held-out one's every component value is in
another code, so training sees each value."""
HELD = "101-0-01-00-0"


def test_main_job_runs_every_stage_and_keeps_held_out_codes_out_of_training(tmp_path) -> None:
    cfg = MainConfig(
        out=str(tmp_path / "main"),
        clips=12,
        seed=6,  # its 12 clips have 2 val and 2 test clips of trained codes (for the refit's val)
        score_clips=3,
        epochs=1,
        workers=1,
        size=32,
        source_size=48,
        codes=",".join(CODES),
        holdout_codes=HELD,
        refit=False,
    )
    results = run_main(cfg)
    summary = json.loads((results / "summary.json").read_text())
    held = summary["held_out_codes"]
    assert held == [HELD]
    with open(Path(cfg.out) / "data" / "manifest.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    trained = {r["motion_code"] for r in rows if r["split"] in ("train", "val")}
    assert trained and not trained & set(held)
    assert {r["motion_code"] for r in rows if r["split"] == "heldout_codes"} <= set(held)
    for split in ("test", "heldout_codes", "fresh_demos"):
        row = summary[split]
        assert row["n_clips"] > 0, split
        assert len(row["table"]) == 1, "nouns off by default: the model without nouns only"
        (fused,) = [streams["Fused"] for streams in row["table"].values()]
        assert all(0.0 <= v <= 100.0 for v in fused.values()), fused
    scored = {r["motion_code"] for r in _rows(Path(cfg.out) / "score-data" / "manifest.csv")}
    assert scored and not scored & set(held), "fresh demos are of the trained codes"
    assert (results / "summary.md").read_text().count("|") > 10
    assert (results / "contact_sheet.png").stat().st_size > 0
    run = load_checkpoint(Path(cfg.out) / "run" / "baseline" / "checkpoint.pt")
    assert (run.config["crop"], run.config["crop_source"], run.config["size"]) == ("motion", 48, 32)
    card = json.loads((Path(cfg.out) / "data" / "dataset_card.json").read_text())
    assert card["parameters"]["size"] == 48
    assert summary["refit"] is None and Path(summary["run"]).name == "run"
    assert summary["trained_heads"] is None
    unrefitted = summary

    refit = replace(cfg, refit=True)
    summary = json.loads((run_main(refit) / "summary.json").read_text())
    assert Path(summary["run"]).name == "run-refit", "the refitted run is the one evaluated"
    before = summary["trained_heads"]
    assert set(before) == {"test", "heldout_codes", "heldout_views", "fresh_demos"}
    for split, row in before.items():  # the same trained run the first job evaluated
        assert row["table"] == unrefitted[split]["table"], split
        assert row["n_clips"] == summary[split]["n_clips"], split
    assert "before the refit" in (results / "summary.md").read_text()
    report = summary["refit"]["models"]["baseline"]
    assert report["train_items"] == len([r for r in rows if r["split"] == "train"])
    trained, refitted = (
        load_checkpoint(Path(cfg.out) / r / "baseline" / "checkpoint.pt").net.state_dict()
        for r in ("run", "run-refit")
    )
    changed = {k for k in trained if not torch.equal(trained[k], refitted[k])}
    assert changed and all(".heads.heads." in k for k in changed), changed
    again = json.loads((run_main(refit) / "summary.json").read_text())
    assert again["refit"] == summary["refit"], "a finished refit is kept, not redone"
    report_file = Path(cfg.out) / "run-refit" / "refit.json"
    stale = json.loads(report_file.read_text())
    stale["checkpoints"] = {"baseline": "0" * 64}  # as if the run was retrained since
    report_file.write_text(json.dumps(stale))
    redone = json.loads((run_main(refit) / "summary.json").read_text())
    assert redone["refit"] == summary["refit"], "a refit of other checkpoints is redone"
    data = sorted((Path(cfg.out) / "data").rglob("*"))
    with pytest.raises(ValueError, match="holds a run trained on its 12 clips; --clips 14"):
        run_main(replace(refit, clips=14))
    assert sorted((Path(cfg.out) / "data").rglob("*")) == data, "refused before generating"


def test_main_job_refuses_a_checkpoint_it_cannot_start_from_before_any_stage(tmp_path) -> None:
    out = tmp_path / "main"
    cfg = MainConfig(out=str(out), clips=4, codes=",".join(CODES), holdout_codes=HELD)
    missing = replace(cfg, variant="full", rgb_init=str(tmp_path / "rgb_imagenet.pt"))
    with pytest.raises(CheckpointError, match="rgb_imagenet.pt: no such checkpoint file"):
        run_main(missing)
    flow = tmp_path / "flow_tiny.pt"
    torch.save(build_i3d("tiny", in_channels=2, num_classes=400).state_dict(), flow)
    with pytest.raises(CheckpointError, match=r"flow stream\): .*fit --variant full, not small"):
        run_main(replace(cfg, variant="small", flow_init=str(flow)))
    assert not out.exists(), "refused before any stage wrote anything"


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
