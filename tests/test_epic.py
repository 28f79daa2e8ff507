"""EPIC-KITCHENS support on excerpts of the published annotations (tests/data/epic): weak labels
from verbs, the official frame layouts with EPIC's RGB-to-flow frame numbers, splits, mixing."""

from __future__ import annotations

import csv
import shutil
from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from mcenv import codes_for
from mcenv.taxonomy import MotionCode
from predictor.cli import main
from predictor.data import (
    EPIC55_LAYOUT,
    EPIC100_LAYOUT,
    ClipDataset,
    custom_layout,
    detect_layout,
    read_annotations,
)
from predictor.epic import VerbCoder, label_file, read_verb_classes, read_verb_map
from predictor.sources import (
    DataSource,
    assign_splits,
    mix_weights,
    mixed_order,
    open_source,
    read_video_fps,
    split_groups,
)
from predictor.video import VideoError

DATA = Path(__file__).parent / "data" / "epic"
EPIC55 = DATA / "EPIC_train_action_labels.csv"
EPIC100 = DATA / "EPIC_100_validation.csv"
EPIC100_2020 = DATA / "EPIC_100_uda_target_val.csv"


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def codes_written(path: Path) -> dict[str, tuple[str, str]]:
    return {r.get("uid") or r["narration_id"]: (r["motion_code"], r["source"]) for r in rows(path)}


def test_verb_class_files_of_both_releases_are_read():
    v55 = read_verb_classes(DATA / "EPIC_verb_classes.csv")
    v100 = read_verb_classes(DATA / "EPIC_100_verb_classes.csv")
    assert len(v55) == 125 and len(v100) == 97
    assert v55[0].key == "take" and "grab" in v55[0].verbs
    assert v100[2].key == "wash" and "wipe" in v100[2].verbs  # EPIC-100 folds wipe into wash


def test_epic55_segments_get_a_code_only_from_a_single_table_row(tmp_path):
    out = tmp_path / "codes.csv"
    cov = label_file(EPIC55, out)
    written = codes_written(out)
    classes = read_verb_classes(DATA / "EPIC_verb_classes.csv")
    # Recompute each row's expectation straight from Table II: the verb, else its class key.
    expected = {}
    for r in rows(EPIC55):
        for name in (r["verb"], classes[int(r["verb_class"])].key):
            codes = codes_for(name)
            if codes:
                if len(codes) == 1:
                    expected[r["uid"]] = str(codes[0])
                break
    assert {uid: code for uid, (code, _) in written.items()} == expected
    assert written["0"] == ("101-0-11-00-1", "table:open")  # open door
    assert "1" not in written  # turn on light: a button row and a knob row
    pick_up = next(r["uid"] for r in rows(EPIC55) if r["verb"] == "pick-up")
    assert written[pick_up] == ("101-0-11-00-0", "table:take")  # through its class, take
    assert cov.segments == 270 and len(cov.labelled) == len(expected)
    why = {vc: reason for _, vc, reason, _ in cov.left_out()}
    assert "100-0-01-00-1" in why["turn-on"] and "100-0-11-01-1" in why["turn-on"]
    assert why["roll"] == "no row in Table II"


def test_epic100_verbs_decide_before_their_class(tmp_path):
    out = tmp_path / "codes.csv"
    label_file(EPIC100, out)
    written = codes_written(out)
    assert list(rows(out)[0]) == ["narration_id", "motion_code", "source"]
    assert written["P01_11_103"] == ("101-0-01-00-0", "table:wipe")  # wipe, in class wash
    assert written["P01_11_100"] == ("101-1-11-01-1", "table:wash")
    assert written["P01_11_1"] == ("101-0-11-00-0", "table:put")  # put-down -> class put


def test_verb_map_and_hand_labels_take_precedence(tmp_path):
    vmap = tmp_path / "verbs.csv"
    vmap.write_text("verb,motion_code\nturn-on,100-0-01-00-1\ntake,none\n")
    hand = tmp_path / "hand.csv"
    hand.write_text("uid,motion_code\n0,111-1-11-00-0\n")
    out = tmp_path / "codes.csv"
    cov = label_file(EPIC55, out, verb_map=vmap, hand_labels=hand)
    written = codes_written(out)
    assert written["0"] == ("111-1-11-00-0", "hand")
    assert written["1"] == ("100-0-01-00-1", "verb-map:turn on")
    takes = [r["uid"] for r in rows(EPIC55) if r["verb"] in ("take", "pick-up")]
    assert takes and not any(uid in written for uid in takes)
    assert any(why == "excluded by the verb map (take)" for _, _, why, _ in cov.left_out())
    assert read_verb_map(vmap)["turn on"] == MotionCode.parse("100-0-01-00-1")


def test_a_verb_without_a_class_number_finds_its_class_by_synonym():
    coder = VerbCoder(read_verb_classes(DATA / "EPIC_verb_classes.csv"))
    assert coder.lookup("grab-up") == (MotionCode.parse("101-0-11-00-0"), "table:take", "")
    code, _, why = coder.lookup("shake")
    assert code is None and why.startswith("several codes in Table II for 'shake'")


def test_epic_codes_cli(tmp_path, capsys):
    out = tmp_path / "codes.csv"
    assert main(["epic-codes", str(EPIC55), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    n = len(rows(out))
    assert f"segments labelled: {n}/270" in text and "left out:" in text and "turn-on" in text
    bad = tmp_path / "bad.csv"
    bad.write_text("verb,motion_code\ntake,111-0\n")
    assert main(["epic-codes", str(EPIC55), "--out", str(out), "--verb-map", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "verb map" in err[0] and "line 2" in err[0]


# Frames in the official layouts: grey level = RGB frame number % 250; flow u = 128 + frame % 100.
U_GAIN = round(32 * 16 / 24) / 32
"""A 24 x 32 flow frame resized to a 16 px short side scales u by 21 / 32."""


def _rgb(path: Path, n: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.full((24, 32, 3), n % 250, np.uint8))


def _flow(folder: Path, k: int) -> None:
    for axis, value in (("u", 128 + k % 100), ("v", 128)):
        (folder / axis).mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(folder / axis / f"frame_{k:010d}.jpg"), np.full((24, 32), value, np.uint8))


def epic55_tree(root: Path, records, subset: str = "train") -> None:
    """RGB frames start..stop and flow frames ceil(start/2)..ceil(stop/2) for each record."""
    for r in records:
        base = f"{subset}/{r.participant_id}/{r.video_id}"
        for n in range(r.start_frame, r.stop_frame + 1):
            _rgb(root / "rgb" / base / f"frame_{n:010d}.jpg", n)
        for k in range(-(-r.start_frame // 2), -(-r.stop_frame // 2) + 1):
            _flow(root / "flow" / base, k)


def epic100_tree(root: Path, records, stride: int) -> None:
    for r in records:
        for n in range(r.start_frame, r.stop_frame + 1):
            _rgb(root / r.participant_id / "rgb_frames" / r.video_id / f"frame_{n:010d}.jpg", n)
        for k in range((r.start_frame - 1) // stride + 1, (r.stop_frame - 1) // stride + 2):
            _flow(root / r.participant_id / "flow_frames" / r.video_id, k)


def _labelled(path: Path, tmp_path: Path, uids: list[str]) -> list:
    codes = tmp_path / f"{path.stem}-codes.csv"
    label_file(path, codes)
    kept = [r for r in rows(codes) if (r.get("uid") or r["narration_id"]) in uids]
    with codes.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(kept[0]))
        w.writeheader()
        w.writerows(kept)
    return read_annotations(path, codes), codes


def sampled(record, fps: float, frames: int) -> np.ndarray:
    """The RGB frame numbers a clip at ``fps`` gives at 6 fps, spread over ``frames``."""
    k = np.arange(0, 10_000)
    taken = record.start_frame + np.floor(k * fps / 6 + 1e-9).astype(int)
    taken = taken[taken <= record.stop_frame]
    return taken[np.rint(np.linspace(0, len(taken) - 1, frames)).astype(int)]


def test_epic55_official_layout_reads_flow_at_half_the_rgb_rate(tmp_path):
    records, _ = _labelled(EPIC55, tmp_path, ["0", "6391"])  # P01_01 and P03_04
    epic55_tree(tmp_path, records[:1], "train")
    epic55_tree(tmp_path, records[1:], "test")  # a video's folder may be under test/
    assert detect_layout(tmp_path) == EPIC55_LAYOUT
    fps = read_video_fps(DATA / "EPIC_video_info.csv")
    ds = ClipDataset(records, tmp_path, frames=4, size=16, source_fps=fps)
    item = ds[0]
    spread = sampled(records[0], 59.9400599400599, 4)  # segment 0: frames 8..202
    grey = ((item["rgb"][0, :, 8, 8] + 1) * 127.5).numpy()
    assert grey == pytest.approx(spread % 250, abs=2)
    u = (item["flow"][0, :, 8, 8] * 128 / U_GAIN).numpy()
    assert u == pytest.approx((-(-spread // 2)) % 100, abs=1.5)  # flow frame ceil(r / 2)
    assert ds[1]["rgb"].shape == (3, 4, 16, 16)  # found under rgb/test/


def test_a_missing_frame_names_the_segment_and_path(tmp_path):
    records, _ = _labelled(EPIC55, tmp_path, ["0"])
    epic55_tree(tmp_path, records)
    (tmp_path / "rgb/train/P01/P01_01/frame_0000000017.jpg").unlink()
    ds = ClipDataset(records, tmp_path, frames=4, size=16, streams=("rgb",))
    with pytest.raises(VideoError, match=r"^segment 0: frame .*train/P01/P01_01/frame_0000000017"):
        ds[0]
    shutil.rmtree(tmp_path / "rgb")
    (tmp_path / "rgb" / "train").mkdir(parents=True)
    with pytest.raises(VideoError, match=r"segment 0: no folder for video P01_01: tried .*test"):
        ClipDataset(records, tmp_path, frames=4, size=16, streams=("rgb",), layout=EPIC55_LAYOUT)[0]


@pytest.mark.parametrize(
    ("path", "uid", "stride", "fps"),
    [(EPIC100, "P01_11_1", 2, 59.9400599400599), (EPIC100_2020, "P03_101_1", 1, 50.0)],
)
def test_epic100_flow_stride_and_rate_per_recording_year(tmp_path, path, uid, stride, fps):
    records, codes = _labelled(path, tmp_path, [uid])
    epic100_tree(tmp_path / "frames", records, stride)
    opened = open_source(DataSource(str(path), str(codes), str(tmp_path / "frames"), "epic100"))
    assert opened.source_fps[records[0].video_id] == fps  # from EPIC_100_video_info.csv
    assert EPIC100_LAYOUT.flow_params(records[0].video_id) == ((2, 3) if stride == 2 else (1, 1))
    ds = ClipDataset(
        opened.records, opened.root, frames=3, size=16, layout=opened.layout,
        source_fps=opened.source_fps,
    )  # fmt: skip
    item = ds[0]
    spread = sampled(records[0], fps, 3)
    grey = ((item["rgb"][0, :, 8, 8] + 1) * 127.5).numpy()
    assert grey == pytest.approx(spread % 250, abs=2)
    u = (item["flow"][0, :, 8, 8] * 128 / U_GAIN).numpy()
    assert u == pytest.approx(((spread - 1) // stride + 1) % 100, abs=1.5)


def test_custom_layout_patterns(tmp_path):
    records, codes = _labelled(EPIC55, tmp_path, ["0"])
    for n in range(8, 203):
        _rgb(tmp_path / "mine" / "P01_01" / f"img_{n:05d}.jpg", n)
    layout = custom_layout("mine/{video_id}/img_{frame:05d}.jpg")
    item = ClipDataset(records, tmp_path, frames=4, size=16, streams=("rgb",), layout=layout)[0]
    assert item["rgb"].shape == (3, 4, 16, 16)
    with pytest.raises(ValueError, match="needs a {frame} field"):
        custom_layout("mine/{video_id}.jpg")


def test_splits_by_video_and_participant_are_disjoint_and_deterministic(tmp_path):
    codes = tmp_path / "codes.csv"
    label_file(EPIC55, codes)
    source = DataSource(str(EPIC55), str(codes), str(tmp_path))
    (tmp_path / "rgb" / "train").mkdir(parents=True)
    by_video = assign_splits(open_source(source), "video")
    videos = {s: {r.video_id for r in by_video.split(s)} for s in ("train", "val", "test")}
    assert videos["test"] and videos["val"] and videos["train"]
    assert not (videos["train"] & videos["test"]) and not (videos["train"] & videos["val"])
    assert len(videos["train"] | videos["val"] | videos["test"]) == 6
    assert split_groups(sorted({r.video_id for r in by_video.records})) == by_video.groups
    three = ["P22_07", "P01_01", "P03_04"]
    assert split_groups(three) == split_groups(three[::-1])
    by_person = assign_splits(open_source(source), "participant")
    people = {s: {r.participant_id for r in by_person.split(s)} for s in ("train", "test")}
    assert people["test"] and not (people["train"] & people["test"])


def test_mixed_order_follows_the_weights():
    gen = torch.Generator().manual_seed(0)
    assert set(mixed_order([3, 5], [1.0, 0.0], gen)) == {0, 1, 2}
    order = mixed_order([4, 400], [0.5, 0.5], torch.Generator().manual_seed(1))
    small = Counter(i for i in order if i < 4)
    assert len(order) == 404 and sum(small.values()) == pytest.approx(202, abs=40)
    assert set(small) == {0, 1, 2, 3} and max(small.values()) - min(small.values()) <= 1
    again = mixed_order([4, 400], [0.5, 0.5], torch.Generator().manual_seed(1))
    assert again == order
    assert mix_weights("1,3", 2) == [0.25, 0.75]
    with pytest.raises(ValueError, match="2 weights for 3"):
        mix_weights("1,1", 3)
