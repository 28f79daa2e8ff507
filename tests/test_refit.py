"""predictor refit: a run's heads refitted on the fixed features of its plain training clips,
written as a new run whose backbones are the old run's and whose heads give what was fitted."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from mcenv.taxonomy import NUM_CLASSES
from predictor.config import TrainConfig
from predictor.evaluate import predict_dataset
from predictor.model import CodeHeads
from predictor.refit import fit_heads, fit_logistic, refit_run, report_lines
from predictor.runs import load_run
from predictor.sources import DataSource, open_source
from predictor.train import train
from predictor.video import write_video

CODES = ("101-0-01-00-0", "101-1-01-00-0")
SPLITS = ("train", "train", "train", "val", "test")


def _clip(code: int, rng: np.random.Generator) -> np.ndarray:
    """A bright square sliding right once, or bouncing up and down."""
    frames = np.full((12, 40, 40, 3), 25, np.uint8)
    x0, y0 = rng.integers(4, 10, size=2)
    for t in range(12):
        x = x0 + (2 * t if code == 0 else 8)
        y = y0 + (8 if code == 0 else int(8 * abs(np.sin(np.pi * t / 3))))
        frames[t, y : y + 8, x : x + 8] = (230, 190, 50)
    return frames


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("refit_data")
    rng = np.random.default_rng(0)
    rows = []
    for i in range(30):
        code = i % 2
        vid = f"r{i:02d}_ego"
        write_video(root / "videos" / f"{vid}.mp4", _clip(code, rng), 6.0)
        rows.append({"uid": vid, "participant_id": "SIMT", "video_id": vid,
                     "start_timestamp": "00:00:00.00", "stop_timestamp": "00:00:01.83",
                     "start_frame": 1, "stop_frame": 12, "noun": "cup", "all_nouns": "['cup']",
                     "motion_code": CODES[code], "task": f"t{code}", "camera": "ego",
                     "split": SPLITS[(i // 2) % 5]})  # fmt: skip
    with (root / "manifest.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return root


@pytest.fixture(scope="module")
def run(data, tmp_path_factory) -> Path:
    """One augmented epoch of the tiny two-stream model: heads fitted on augmented clips."""
    out = tmp_path_factory.mktemp("refit_run")
    cfg = TrainConfig(data=str(data), out=str(out), variant="tiny", frames=8, size=32,
                      epochs=1, batch_size=4, threads=1, nouns="off", augment=True)  # fmt: skip
    train(cfg)
    return out


def test_fit_heads_on_raw_features_give_the_fitted_probabilities():
    """The refitted heads, folded back onto unstandardised features, give exactly the fused
    validation probabilities the fit chose with, and separate separable components."""
    rng = np.random.default_rng(1)
    y = np.stack([rng.integers(0, n, 200) for n in NUM_CLASSES], 1)
    x = rng.normal(size=(200, 10)) * 0.3 + np.repeat(y, 2, axis=1) * 3.0 + 50.0
    train_x, val_x = {"flow": x[:150]}, {"flow": x[150:]}
    heads, chosen, fused = fit_heads(train_x, y[:150], val_x, y[150:])
    assert len(chosen) == len(NUM_CLASSES)
    module = CodeHeads(10)
    for head, (weight, bias) in zip(module.heads, heads["flow"], strict=True):
        head.weight.data = torch.tensor(weight, dtype=torch.float32)
        head.bias.data = torch.tensor(bias, dtype=torch.float32)
    with torch.no_grad():
        got = [
            torch.softmax(lg.double(), 1).numpy()
            for lg in module(torch.tensor(val_x["flow"]).float())
        ]
    for g, f, c in zip(got, fused, range(len(NUM_CLASSES)), strict=True):
        np.testing.assert_allclose(g, f, atol=1e-4)
        assert (g.argmax(1) == y[150:, c]).mean() == 1.0


def test_a_pair_penalty_turns_the_head_away_from_what_the_pairs_change():
    rng = np.random.default_rng(0)
    y = rng.integers(0, 2, 200)
    x = np.stack([y + 0.3 * rng.normal(size=200), y + 0.3 * rng.normal(size=200)], 1)
    alike = np.stack([rng.normal(size=50), np.zeros(50)], 1)  # pairs differ in feature 0 alone
    free = fit_logistic(x, y, 2, 1e-3)
    tied = fit_logistic(x, y, 2, 1e-3, alike, mu=100.0)

    def spread(w: torch.Tensor) -> tuple[float, float]:  # each feature's class-logit difference
        return abs(float(w[0, 1] - w[0, 0])), abs(float(w[1, 1] - w[1, 0]))

    assert min(spread(free)) > 1.0  # both features read the class
    assert spread(tied)[0] < 0.05 * spread(free)[0] and spread(tied)[1] > spread(free)[1]
    assert torch.equal(fit_logistic(x, y, 2, 1e-3, alike, mu=0.0), free)


def test_fit_heads_without_val_choose_by_cross_validation_on_train():
    """No val rows (a small dataset): the L2 weights come from train's folds, the probabilities
    returned are out-of-fold (one row per train row), and the heads still read held-back rows."""
    rng = np.random.default_rng(2)
    y = np.stack([rng.integers(0, n, 120) for n in NUM_CLASSES], 1)
    x = rng.normal(size=(120, 10)) * 0.3 + np.repeat(y, 2, axis=1) * 3.0
    none_x, none_y = {"flow": np.zeros((0, 10))}, np.zeros((0, len(NUM_CLASSES)), np.int64)
    heads, chosen, fused = fit_heads({"flow": x[:90]}, y[:90], none_x, none_y)
    assert len(chosen) == len(NUM_CLASSES)
    for (weight, bias), f, c in zip(heads["flow"], fused, range(len(NUM_CLASSES)), strict=True):
        assert f.shape == (90, NUM_CLASSES[c])
        assert (f.argmax(1) == y[:90, c]).mean() >= 0.95
        assert ((x[90:] @ weight.T + bias).argmax(1) == y[90:, c]).mean() == 1.0
    with pytest.raises(ValueError, match="needs val rows or 2 or more train rows"):
        fit_heads({"flow": x[:1]}, y[:1], none_x, none_y)


def test_refit_moves_only_the_heads_and_the_new_run_reads_as_reported(run, data, tmp_path):
    out = tmp_path / "refit"
    report = refit_run(run, out)
    entry = report["models"]["baseline"]
    assert entry["train_items"] == 18 and entry["val_items"] == 6
    old = torch.load(run / "baseline" / "checkpoint.pt", weights_only=False)["model"]
    new = torch.load(out / "baseline" / "checkpoint.pt", weights_only=False)["model"]
    changed = {k for k in old if not torch.equal(old[k], new[k])}
    assert changed and all(".heads.heads." in k for k in changed)
    assert json.loads((out / "refit.json").read_text())["models"]["baseline"] == entry
    before, after = (entry[k]["Entire code"] for k in ("val_before", "val_after"))
    lines = report_lines(report)
    assert lines[0].startswith("baseline: 18 train items, L2 interaction ")
    assert lines[1].startswith(f"  val before (fused, 6 items): {before:.1f} (")
    assert lines[2].startswith(f"  val after (fused, 6 items): {after:.1f} (")
    brief = f"  baseline: val Entire code {before:.1f} -> {after:.1f} (fused)"
    assert report_lines(report, brief=True) == [brief]
    assert (out / "splits.json").read_bytes() == (run / "splits.json").read_bytes()
    opened = open_source(DataSource(str(data)))
    val = opened.split("val")
    for folder, key in ((run, "val_before"), (out, "val_after")):
        pred = predict_dataset(load_run(folder)["baseline"], val, opened.root)
        hit = pred.by_stream["fused"] == pred.true
        assert round(float(hit.all(1).mean() * 100), 2) == entry[key]["Entire code"], key
        assert round(float(hit.mean(0)[1] * 100), 2) == entry[key]["Recurrence"], key
    cli = subprocess.run([sys.executable, "-m", "predictor", "eval", "--checkpoint", str(out),
                          "--split", "test"],
                         capture_output=True, text=True, timeout=600)  # fmt: skip
    assert cli.returncode == 0, cli.stderr[-2000:]
    assert "Baseline" in cli.stdout and "6 clips" in cli.stdout


def test_refit_refuses_its_own_folder_and_a_second_write(run, tmp_path):
    with pytest.raises(ValueError, match="its own folder"):
        refit_run(run, run)
    with pytest.raises(ValueError, match="l2 weights must be >= 0"):
        refit_run(run, tmp_path / "neg", l2_weights=(-1.0,))
    taken = tmp_path / "taken"
    (taken / "baseline").mkdir(parents=True)
    (taken / "baseline" / "checkpoint.pt").write_bytes(b"a run")
    with pytest.raises(ValueError, match="already holds a run"):
        refit_run(run, taken)
    assert (taken / "baseline" / "checkpoint.pt").read_bytes() == b"a run"
    edited = tmp_path / "edited"
    shutil.copytree(run, edited)
    record = json.loads((edited / "splits.json").read_text())
    for entry in record["sources"]:
        entry["trained_uids"] = ["not-in-the-manifest"]
    (edited / "splits.json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match="none of the clips its splits.json says it trained on"):
        refit_run(edited, tmp_path / "y")
    cli = subprocess.run([sys.executable, "-m", "predictor", "refit", "--checkpoint", str(run),
                          "--out", str(tmp_path / "x"), "--l2", "a,b"],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert cli.returncode == 2 and "--l2 wants numbers" in cli.stderr


def test_refit_of_a_dataset_without_val_clips_cross_validates(run, data, tmp_path):
    """The run's data with its val clips relabelled test: the refit chooses its L2 weights on
    train's folds, says so, and records which checkpoints it was made from."""
    from predictor.refit import checkpoint_digests

    nv = tmp_path / "no_val"
    shutil.copytree(data, nv)
    manifest = (nv / "manifest.csv").read_text()
    (nv / "manifest.csv").write_text(manifest.replace(",val\n", ",test\n"))
    moved = tmp_path / "run_no_val"
    shutil.copytree(run, moved)
    record = (moved / "splits.json").read_text().replace(str(data), str(nv))
    (moved / "splits.json").write_text(record)
    report = refit_run(moved, tmp_path / "refit")
    entry = report["models"]["baseline"]
    assert report["l2_chosen_on"] == "3-fold cross-validation on train"
    assert entry["val_items"] == 0 and "val_after" not in entry
    assert entry["train_items"] == 18 and 0 <= entry["cv_after"]["Entire code"] <= 100
    assert report["checkpoints"] == checkpoint_digests(run) != {}
    cv = entry["cv_after"]["Entire code"]
    brief = f"  baseline: no val clips, train cross-validated Entire code {cv:.1f} (fused)"
    assert report_lines(report, brief=True) == [brief]
    cli = subprocess.run([sys.executable, "-m", "predictor", "refit", "--checkpoint", str(moved),
                          "--out", str(tmp_path / "cli")],
                         capture_output=True, text=True, timeout=600)  # fmt: skip
    assert cli.returncode == 0, cli.stderr[-2000:]
    assert "L2 chosen by 3-fold cross-validation on train" in cli.stdout
    assert "cv after (fused, 18 items)" in cli.stdout
