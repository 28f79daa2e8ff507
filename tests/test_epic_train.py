"""``predictor train`` and ``eval`` on the published EPIC-55 annotations (excerpt) with weak labels,
frames made up in the official EPIC-55 layout, alone and mixed with a generated-layout dataset:
the split is by video, recorded in the run, and evaluation refuses clips the run trained on."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from test_epic import EPIC55, epic55_tree, rows

from mcenv import MotionCode
from predictor.cli import main
from predictor.epic import label_file
from predictor.video import write_video

TINY = ["--variant", "tiny", "--frames", "8", "--size", "32", "--batch-size", "4",
        "--threads", "1", "--freeze-epochs", "0", "--epochs", "1", "--nouns", "off"]  # fmt: skip


@pytest.fixture(scope="module")
def epic(tmp_path_factory) -> tuple[Path, Path]:
    """(codes CSV, frames root): the two shortest weakly labelled segments of each of the
    excerpt's six videos, with their RGB and flow JPEGs in the EPIC-55 layout."""
    from predictor.data import read_annotations

    tmp = tmp_path_factory.mktemp("epic")
    codes = tmp / "codes.csv"
    label_file(EPIC55, codes)
    labelled = {r["uid"] for r in rows(codes)}
    chosen = []
    for video in sorted({r["video_id"] for r in rows(EPIC55)}):
        mine = [r for r in rows(EPIC55) if r["video_id"] == video and r["uid"] in labelled]
        mine.sort(key=lambda r: int(r["stop_frame"]) - int(r["start_frame"]))
        chosen += [r["uid"] for r in mine[:2]]
    kept = [r for r in rows(codes) if r["uid"] in chosen]
    with codes.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(kept[0]))
        w.writeheader()
        w.writerows(kept)
    epic55_tree(tmp / "frames", read_annotations(EPIC55, codes))
    return codes, tmp / "frames"


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    """Eight clips in ``mcenv generate``'s layout, with a split column."""
    root = tmp_path_factory.mktemp("gen")
    rng = np.random.default_rng(0)
    out = []
    for i in range(8):
        vid = f"clip{i:03d}_ego"
        frames = rng.integers(0, 255, (8, 32, 32, 3), dtype=np.uint8)
        write_video(root / "videos" / f"{vid}.mp4", frames, 6.0)
        out.append({"uid": vid, "participant_id": "SIM", "video_id": vid, "narration": "cut",
                    "start_timestamp": "00:00:00.00", "stop_timestamp": "00:00:01.17",
                    "start_frame": 1, "stop_frame": 8, "verb": "cut", "noun": "bread",
                    "motion_code": str(MotionCode.parse("111-0-01-00-1")),
                    "split": "test" if i >= 6 else "train"})  # fmt: skip
    with (root / "manifest.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(out[0]))
        w.writeheader()
        w.writerows(out)
    return root


def _epic_args(epic) -> list[str]:
    codes, frames = epic
    return ["--data", str(EPIC55), "--codes", str(codes), "--frames-root", str(frames),
            "--layout", "epic55"]  # fmt: skip


def test_train_and_eval_on_epic55_layout_split_by_video(epic, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *_epic_args(epic), "--out", str(run), *TINY]) == 0
    record = json.loads((run / "splits.json").read_text())
    (entry,) = record["sources"]
    groups = entry["groups"]
    assert entry["split_by"] == "video" and groups["test"] and groups["train"]
    assert not set(groups["train"]) & (set(groups["test"]) | set(groups["val"]))
    video_of = {r["uid"]: r["video_id"] for r in rows(EPIC55)}
    trained = {video_of[u] for u in entry["trained_uids"]}
    assert trained == set(groups["train"]) and len(entry["trained_uids"]) == 2 * len(trained)
    capsys.readouterr()

    assert main(["eval", "--checkpoint", str(run), "--out", str(tmp_path / "ev")]) == 0
    text = capsys.readouterr().out
    test_videos = ", ".join(groups["test"])
    n = 2 * len(groups["test"])
    assert f"## EPIC_train_action_labels: split test, {n} clips, videos {test_videos}" in text
    result = json.loads((tmp_path / "ev" / "results.json").read_text())
    assert set(result["videos"]) == set(groups["test"])

    assert main(["eval", "--checkpoint", str(run), "--split", "train"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"trained on {2 * len(trained)} of the" in err[0]
    # The same annotations named again: split as the run recorded it; all of them: refused.
    again = ["eval", "--checkpoint", str(run), *_epic_args(epic)]
    assert main([*again, "--out", str(tmp_path / "ev2")]) == 0
    assert f"{n} clips, videos {test_videos}" in capsys.readouterr().out
    assert main([*again, "--split", "all"]) == 2
    assert "split 'all'" in capsys.readouterr().err


def test_mix_of_epic_and_generated_sources(epic, generated, tmp_path, capsys):
    run = tmp_path / "run"
    args = ["train", "--data", str(generated), *_epic_args(epic), "--mix", "0.5,0.5"]
    assert main([*args, "--out", str(run), *TINY]) == 0
    record = json.loads((run / "splits.json").read_text())
    assert [e["name"] for e in record["sources"]] == [generated.name, "EPIC_train_action_labels"]
    assert record["sources"][0]["split_by"] == "column" and record["mix"] == [0.5, 0.5]
    assert len(record["sources"][0]["trained_uids"]) == 6
    capsys.readouterr()
    assert main(["eval", "--checkpoint", str(run), "--out", str(tmp_path / "ev")]) == 0
    text = capsys.readouterr().out
    assert f"## {generated.name}: split test, 2 clips" in text
    assert "## EPIC_train_action_labels: split test," in text
    assert (tmp_path / "ev" / generated.name / "results.md").is_file()


def test_source_flags_need_their_data(tmp_path, capsys):
    assert main(["train", "--codes", "c.csv", "--data", str(EPIC55)]) == 2
    assert "--codes must follow the --data" in capsys.readouterr().err
    assert main(["train", "--data", str(EPIC55), "--out", str(tmp_path), *TINY]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "predictor epic-codes" in err[0] and "--codes" in err[0]
    assert main(["train", "--data", str(EPIC55), "--layout", "epic99"]) == 2
    assert "--layout 'epic99'" in capsys.readouterr().err
