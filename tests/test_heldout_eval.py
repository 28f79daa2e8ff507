"""predictor eval over held-out splits: a table per split found beside the in-distribution test,
a summary setting them side by side, and per-code accuracy that adds up to the whole."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from predictor.config import TrainConfig
from predictor.evaluate import splits_found
from predictor.sources import DataSource, open_source
from predictor.train import train
from predictor.video import write_video

CODES = ("101-0-01-00-0", "101-1-01-00-0", "101-0-11-00-0")
SPLITS = {0: "train", 1: "train", 2: "test", 3: "heldout_codes", 4: "heldout_views"}
CAMERAS = ("ego", "ego", "top")  # a drawn view per clip (mcenv generate --camera-draw)


def _clip(code_index: int, rng: np.random.Generator) -> np.ndarray:
    frames = np.full((12, 40, 40, 3), 25, np.uint8)
    x0, y0 = rng.integers(4, 10, size=2)
    for t in range(12):
        dx = (2 * t, 0, t)[code_index]
        dy = (0, int(8 * abs(np.sin(np.pi * t / 3))), t)[code_index]
        frames[t, y0 + dy : y0 + dy + 8, x0 + dx : x0 + dx + 8] = (230, 190, 50)
    return frames


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("held")
    rng = np.random.default_rng(0)
    rows = []
    for i in range(30):
        split = SPLITS[i % 5]
        code = 2 if split == "heldout_codes" else i % 2
        vid = f"c{i:02d}_ego"
        write_video(root / "videos" / f"{vid}.mp4", _clip(code, rng), 6.0)
        rows.append({"uid": vid, "participant_id": "SIMT", "video_id": vid,
                     "start_timestamp": "00:00:00.00", "stop_timestamp": "00:00:01.83",
                     "start_frame": 1, "stop_frame": 12, "noun": "cup", "all_nouns": "['cup']",
                     "motion_code": CODES[code], "task": f"t{code}", "camera": CAMERAS[i % 3],
                     "split": split})  # fmt: skip
    with (root / "manifest.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return root


def test_eval_writes_a_table_per_split_found_and_a_summary(data, tmp_path):
    run = tmp_path / "run"
    cfg = TrainConfig(
        data=str(data), out=str(run), variant="tiny", streams="rgb", nouns="off",
        frames=8, size=32, batch_size=4, epochs=1, freeze_epochs=0, threads=1,
    )  # fmt: skip
    train(cfg)
    assert splits_found(open_source(DataSource(str(data)))) == [
        "test",
        "heldout_codes",
        "heldout_views",
    ]
    out = tmp_path / "eval"
    r = subprocess.run(
        [sys.executable, "-m", "predictor", "eval", "--data", str(data), "--checkpoint",
         str(run), "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    with (data / "manifest.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    for split, folder in (("test", out), ("heldout_codes", out / "heldout_codes"),
                          ("heldout_views", out / "heldout_views")):  # fmt: skip
        result = json.loads((folder / "results.json").read_text())
        mine = [row for row in rows if row["split"] == split]
        assert result["n_clips"] == len(mine) and result["split"] == split
        per_code = result["per_code"]["Baseline"]
        counted = {c: int(m["clips"]) for c, m in per_code.items()}
        codes = {m["motion_code"] for m in mine}
        assert counted == {c: sum(row["motion_code"] == c for row in mine) for c in codes}
        whole = sum(m["clips"] * m["Entire code"] for m in per_code.values()) / len(mine)
        assert whole == pytest.approx(result["table"]["Baseline"]["Fused"]["Entire code"])
        assert (folder / "per_code.md").read_text().count("| 10") >= 1
        per_camera = result["per_camera"]
        assert {c: int(m["clips"]) for c, m in per_camera.items()} == {
            c: sum(row["camera"] == c for row in mine) for c in ("ego", "top")
        }
        whole = sum(m["clips"] * m["Entire code"] for m in per_camera.values()) / len(mine)
        assert whole == pytest.approx(result["table"]["Baseline"]["Fused"]["Entire code"])
        assert "| top | " in (folder / "per_camera.md").read_text()
    summary = (out / "summary.md").read_text()
    assert all(f"| {s} | 6 |" in summary for s in ("test", "heldout_codes", "heldout_views"))
    assert "split heldout_codes" in r.stdout and "code / test" in r.stdout
