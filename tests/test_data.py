"""The clip loader on a tiny generated-layout folder and a tiny EPIC-layout folder."""

import csv
import pickle

import cv2
import numpy as np
import pytest
import torch
from gensim.models import KeyedVectors

from mcenv.taxonomy import MotionCode
from predictor.data import (
    EPIC100_LAYOUT,
    EPIC_LAYOUT,
    GENERATED_LAYOUT,
    AnnotationError,
    ClipDataset,
    FrameLayout,
    _spatial,
    detect_layout,
    fit_length,
    read_annotations,
    record_fps,
    replace_nouns,
)
from predictor.flow import FlowCache, FlowSpec, dis_method, save_flow
from predictor.nouns import NounEncoder
from predictor.video import VideoError, write_video

GENERATED_COLUMNS = [
    "uid", "participant_id", "video_id", "narration", "start_timestamp", "stop_timestamp",
    "start_frame", "stop_frame", "verb", "verb_class", "noun", "noun_class", "all_nouns",
    "all_noun_classes", "motion_code", "interaction", "recurrence", "prismatic", "revolute",
    "passive", "task", "seed", "camera", "split", "lighting",
]  # fmt: skip
EPIC100_COLUMNS = [
    "narration_id", "participant_id", "video_id", "narration_timestamp", "start_timestamp",
    "stop_timestamp", "start_frame", "stop_frame", "narration", "verb", "verb_class", "noun",
    "noun_class", "all_nouns", "all_noun_classes",
]  # fmt: skip
CODES = ["101-0-01-01-0", "111-1-01-00-1", "000-0-11-00-0"]


def write_csv(path, columns, rows):
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    return path


def square_clip(num_frames, size=48, step=3):
    """A textured square sliding right (wrapping back every 7 frames): something to track."""
    rng = np.random.default_rng(num_frames)
    patch = rng.integers(0, 255, (12, 12, 3), dtype=np.uint8).repeat(2, 0).repeat(2, 1)
    frames = np.full((num_frames, size, size, 3), 60, np.uint8)
    for t in range(num_frames):
        x = 2 + (step * t) % 21
        frames[t, 12:36, x : x + 24] = patch
    return frames


def generated_row(i, num_frames, code, **over):
    code = MotionCode.parse(code)
    row = {
        "uid": f"sim0_{i:06d}_ego",
        "participant_id": "SIMT",
        "video_id": f"sim0_{i:06d}_ego",
        "narration": "cut bread",
        "start_timestamp": "00:00:00.00",
        "stop_timestamp": f"00:00:{(num_frames - 1) / 6:05.2f}",
        "start_frame": 1,
        "stop_frame": num_frames,
        "verb": "cut",
        "verb_class": 2,
        "noun": "bread",
        "noun_class": 0,
        "all_nouns": "['bread', 'knife']",
        "all_noun_classes": "[0, 3]",
        "motion_code": str(code),
        **dict(zip(["interaction", "recurrence", "prismatic", "revolute", "passive"],
                   code.components, strict=True)),
        "task": "cut_bread",
        "seed": 40 + i,
        "camera": "ego",
        "split": "train",
        "lighting": "warm",
    }  # fmt: skip
    row.update(over)
    return row


@pytest.fixture
def generated(tmp_path):
    """Three 6-fps clips of 5, 12 and 20 frames; the second has precomputed flow."""
    root = tmp_path / "gen"
    rows = []
    for i, (n, code) in enumerate(zip((5, 12, 20), CODES, strict=True)):
        row = generated_row(i, n, code)
        write_video(root / "videos" / f"{row['video_id']}.mp4", square_clip(n), 6.0)
        rows.append(row)
    flow = np.full((11, 48, 48, 2), 0.25, np.float32)
    save_flow(root / "flow" / f"{rows[1]['video_id']}.npz", flow, dis_method())
    write_csv(root / "manifest.csv", GENERATED_COLUMNS, rows)
    return root


@pytest.fixture
def epic(tmp_path):
    """P01_01: 80 RGB frames at 60 fps (48 x 64) whose grey level encodes the frame number,
    and 40 flow frames whose u encodes the flow frame number; an EPIC-100-ordered CSV."""
    root = tmp_path / "epic"
    rgb_dir = root / "rgb" / "P01" / "P01_01"
    rgb_dir.mkdir(parents=True)
    for n in range(1, 81):
        cv2.imwrite(str(rgb_dir / f"frame_{n:010d}.jpg"), np.full((48, 64, 3), 3 * n, np.uint8))
    for axis in "uv":
        (root / "flow" / "P01" / "P01_01" / axis).mkdir(parents=True)
    for n in range(1, 41):
        u = np.full((48, 64), 128 + 2 * n, np.uint8)
        v = np.full((48, 64), 128, np.uint8)
        cv2.imwrite(str(root / "flow" / "P01" / "P01_01" / "u" / f"frame_{n:010d}.jpg"), u)
        cv2.imwrite(str(root / "flow" / "P01" / "P01_01" / "v" / f"frame_{n:010d}.jpg"), v)
    base = {"participant_id": "P01", "video_id": "P01_01", "narration_timestamp": "00:00:00.000"}
    rows = [
        {**base, "narration_id": "P01_01_0", "start_timestamp": "00:00:00.183",
         "stop_timestamp": "00:00:01.000", "start_frame": 12, "stop_frame": 61,
         "narration": "cut bread", "verb": "cut", "verb_class": 7, "noun": "bread",
         "noun_class": 10, "all_nouns": "['bread', 'knife']", "all_noun_classes": "[10, 4]"},
        {**base, "narration_id": "P01_01_1", "start_timestamp": "00:00:00.500",
         "stop_timestamp": "00:00:01.300", "start_frame": 31, "stop_frame": 79,
         "narration": "open cupboard", "verb": "open", "verb_class": 3, "noun": "pan:frying",
         "noun_class": 1, "all_nouns": "['pan:frying']", "all_noun_classes": "[1]"},
        {**base, "narration_id": "P01_01_2", "start_timestamp": "00:00:00.100",
         "stop_timestamp": "00:00:00.500", "start_frame": 7, "stop_frame": 31,
         "narration": "wash hands", "verb": "wash", "verb_class": 2, "noun": "hand",
         "noun_class": 9, "all_nouns": "['hand']", "all_noun_classes": "[9]"},
    ]  # fmt: skip
    write_csv(root / "EPIC_100_train.csv", EPIC100_COLUMNS, rows)
    write_csv(
        root / "codes.csv",
        ["narration_id", "motion_code"],
        [{"narration_id": "P01_01_0", "motion_code": CODES[0]},
         {"narration_id": "P01_01_1", "motion_code": CODES[1]}],
    )  # fmt: skip
    return root


def test_reads_the_generated_manifest(generated):
    records = read_annotations(generated / "manifest.csv")
    assert [r.uid for r in records] == ["sim0_000000_ego", "sim0_000001_ego", "sim0_000002_ego"]
    r = records[1]
    assert r.motion_code == MotionCode.parse(CODES[1]) and r.target == r.motion_code.components
    assert r.nouns == ("bread", "knife") and r.noun_classes == (0, 3)
    assert (r.start_frame, r.stop_frame, r.verb_class, r.seed) == (1, 12, 2, 41)
    assert (r.task, r.camera, r.split) == ("cut_bread", "ego", "train")
    assert r.extra == {"lighting": "warm"}


def test_reads_epic_columns_by_name_with_a_code_file(epic):
    records = read_annotations(epic / "EPIC_100_train.csv", epic / "codes.csv")
    assert [r.uid for r in records] == ["P01_01_0", "P01_01_1"]
    r = records[1]
    assert (r.participant_id, r.video_id, r.start_frame, r.stop_frame) == ("P01", "P01_01", 31, 79)
    assert r.nouns == ("pan:frying",) and r.noun == "pan:frying" and r.verb == "open"
    assert str(r.motion_code) == CODES[1] and r.split is None and r.task is None
    assert r.extra == {"narration_timestamp": "00:00:00.000"}
    unlabelled = read_annotations(epic / "EPIC_100_train.csv")
    assert len(unlabelled) == 3 and all(x.motion_code is None for x in unlabelled)
    assert record_fps(records[0]) == pytest.approx(60.0)


def test_code_file_uid_missing_from_annotations(epic, tmp_path):
    codes = write_csv(
        tmp_path / "c.csv", ["uid", "motion_code"], [{"uid": "P09_99_1", "motion_code": CODES[0]}]
    )
    with pytest.raises(AnnotationError, match=r"1 uids not in .*EPIC_100_train.csv: P09_99_1"):
        read_annotations(epic / "EPIC_100_train.csv", codes)


@pytest.mark.parametrize(
    "over, message",
    [
        ({"motion_code": "010-0-00-00-0"}, "interaction '010': a non-contact code must be 000"),
        ({"motion_code": "101-0-10-01-0"}, "active prismatic '10'"),
        ({"interaction": "3"}, "disagrees with component columns"),
        ({"recurrence": ""}, "component columns incomplete: recurrence"),
        ({"start_frame": "one"}, "column start_frame 'one': not an integer"),
        ({"stop_frame": "0"}, "stop_frame 0 < start_frame 1"),
        ({"all_nouns": "['bread', 3]"}, "expected a list of str"),
        ({"all_nouns": "__import__('os')"}, "not a Python list"),
        ({"video_id": ""}, "video_id is empty"),
    ],
)
def test_bad_rows_name_the_line_and_the_problem(tmp_path, over, message):
    rows = [generated_row(0, 5, CODES[0]), generated_row(1, 5, CODES[1], **over)]
    path = write_csv(tmp_path / "m.csv", GENERATED_COLUMNS, rows)
    with pytest.raises(AnnotationError, match=r"m\.csv line 3 \(uid sim0_000001_ego\): .*"):
        read_annotations(path)
    with pytest.raises(AnnotationError, match=message.replace("(", r"\(").replace("[", r"\[")):
        read_annotations(path)


def test_missing_columns_and_files(tmp_path):
    path = write_csv(tmp_path / "m.csv", ["uid", "video_id"], [{"uid": "1", "video_id": "v"}])
    with pytest.raises(AnnotationError, match="missing columns participant_id, start_frame"):
        read_annotations(path)
    with pytest.raises(AnnotationError, match=r"nothere\.csv: file not found"):
        read_annotations(tmp_path / "nothere.csv")
    good = write_csv(tmp_path / "g.csv", GENERATED_COLUMNS, [generated_row(0, 5, CODES[0])])
    codes = write_csv(tmp_path / "c.csv", ["uid", "code"], [{"uid": "1", "code": CODES[0]}])
    with pytest.raises(AnnotationError, match=r"c\.csv: needs columns uid and motion_code"):
        read_annotations(good, codes)


def test_fit_length_spreads_or_pads():
    assert fit_length(5, 8).tolist() == [0, 1, 2, 3, 4, 4, 4, 4]
    assert fit_length(20, 5).tolist() == [0, 5, 10, 14, 19]
    assert fit_length(4, 4).tolist() == [0, 1, 2, 3]


def test_generated_clips_become_tensors(generated, tmp_path):
    records = read_annotations(generated / "manifest.csv")
    cache = FlowCache(tmp_path / "flowcache", dis_method("fast"))
    ds = ClipDataset(records, generated, frames=8, size=32, flow_cache=cache)
    assert ds.layout == GENERATED_LAYOUT and len(ds) == 3
    item = ds[0]
    assert item["uid"] == "sim0_000000_ego"
    assert item["rgb"].shape == (3, 8, 32, 32) and item["rgb"].dtype == torch.float32
    assert item["flow"].shape == (2, 8, 32, 32) and item["flow"].dtype == torch.float32
    assert item["rgb"].min() >= -1 and item["rgb"].max() <= 1
    assert torch.equal(item["target"], torch.tensor(MotionCode.parse(CODES[0]).components))
    assert item["target"].dtype == torch.int64 and "nouns" not in item
    # 5 frames padded to 8 by repeating the last; 4 flow frames likewise.
    assert torch.equal(item["rgb"][:, 4], item["rgb"][:, 7])
    assert not torch.equal(item["rgb"][:, 0], item["rgb"][:, 4])
    # The square moves right 3 px per frame: flow u is positive, and scaled by 32/48.
    inside = item["flow"][0, :4, 11:21, 6:16]  # where the square is in the first 4 flow frames
    assert inside.median() * 20 == pytest.approx(3 * 32 / 48, abs=0.2)
    assert (cache.misses, cache.hits) == (1, 0)
    ds[0]
    assert (cache.misses, cache.hits) == (1, 1)
    # The second clip's flow file (0.25 everywhere) is read, scaled by the resize, where it was
    # made the way the dataset makes flow (DIS at 6 fps on 48 px frames); else it is computed.
    spec = FlowSpec(dis_method(), 6, 48)
    same = ClipDataset(records, generated, frames=8, size=32, flow_spec=spec)
    stored = same[1]["flow"]
    assert torch.allclose(stored, torch.full_like(stored, 0.25 * 32 / 48), atol=0.01)
    assert cache.misses == 1 and not torch.allclose(ds[1]["flow"], stored, atol=0.01)


def test_rgb_only_and_flow_only(generated):
    records = read_annotations(generated / "manifest.csv")
    rgb_only = ClipDataset(records, generated, frames=4, size=24, streams=("rgb",))[2]
    assert set(rgb_only) == {"uid", "rgb", "target"}
    flow_only = ClipDataset(records, generated, frames=4, size=24, streams=("flow",))[2]
    assert set(flow_only) == {"uid", "flow", "target"}
    with pytest.raises(ValueError, match="streams"):
        ClipDataset(records, generated, streams=("depth",))


def test_train_augmentation_is_seeded_and_flips_flow():
    frames = np.zeros((2, 40, 60, 2), np.float32)
    frames[..., 0] = 0.3
    flipped = _spatial(frames, 20, (1.0, 0.5, 0.5), flip=True, flow=True)
    assert flipped.shape == (2, 20, 20, 2)
    assert np.allclose(flipped[..., 0], -0.3 * 0.5) and np.allclose(flipped[..., 1], 0)
    rgb = np.arange(40 * 60, dtype=np.uint8).reshape(1, 40, 60, 1).repeat(3, 3)
    mirror = _spatial(rgb, 40, (1.0, 0.5, 0.5), flip=True, flow=False)
    assert np.array_equal(mirror[0, :, ::-1], rgb[0, :, 10:50])


def test_train_mode_crops_differ_by_epoch_and_repeat_by_seed(generated):
    records = read_annotations(generated / "manifest.csv")
    ds = ClipDataset(records, generated, frames=4, size=32, streams=("rgb",), train=True, seed=1)
    again = ClipDataset(records, generated, frames=4, size=32, streams=("rgb",), train=True, seed=1)
    first = [ds[i]["rgb"] for i in range(3)]
    assert all(torch.equal(a, again[i]["rgb"]) for i, a in enumerate(first))
    ds.set_epoch(1)
    assert any(not torch.equal(a, ds[i]["rgb"]) for i, a in enumerate(first))
    evaluation = ClipDataset(records, generated, frames=4, size=32, streams=("rgb",))
    assert torch.equal(evaluation[0]["rgb"], evaluation[0]["rgb"])


def test_nouns_are_encoded_once_per_record(generated):
    kv = KeyedVectors(vector_size=3)
    kv.add_vectors(["bread", "knife", "pan"], np.eye(3, dtype=np.float32))
    encoder = NounEncoder(kv)
    records = read_annotations(generated / "manifest.csv")
    ds = ClipDataset(records, generated, frames=4, size=24, streams=("rgb",), noun_encoder=encoder)
    assert ds[0]["nouns"].tolist() == pytest.approx([0.5, 0.5, 0.0])
    swapped = replace_nouns(records, [["pan"]] * 3)
    ds2 = ClipDataset(swapped, generated, frames=4, size=24, streams=("rgb",), noun_encoder=encoder)
    assert ds2[0]["nouns"].tolist() == [0.0, 0.0, 1.0]
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=3)))
    assert batch["rgb"].shape == (3, 3, 4, 24, 24) and batch["nouns"].shape == (3, 3)
    assert len(batch["uid"]) == 3
    assert len(pickle.dumps(ds)) < 100_000  # workers get records and vectors, not the encoder


def test_epic_frames_sampled_at_6_fps_and_flow_at_half_rate(epic):
    records = read_annotations(epic / "EPIC_100_train.csv", epic / "codes.csv")
    ds = ClipDataset(records, epic, frames=5, size=24)
    assert ds.layout == EPIC_LAYOUT
    item = ds[0]
    assert item["rgb"].shape == (3, 5, 24, 24) and item["flow"].shape == (2, 5, 24, 24)
    # Frames 12..61 at 60 fps -> 6 fps: 12, 22, 32, 42, 52 (grey level 3 * n).
    grey = (item["rgb"][0, :, 12, 12] + 1) * 127.5
    assert grey.numpy() == pytest.approx([36, 66, 96, 126, 156], abs=3)
    # Flow frame ceil(n / 2): 6, 11, 16, 21, 26; u = 2 * k / 128, times the 24/48 resize.
    u = item["flow"][0, :, 12, 12] * 128 / (24 / 48)
    assert u.numpy() == pytest.approx([12, 22, 32, 42, 52], abs=1.5)
    assert torch.allclose(item["flow"][1], torch.zeros(5, 24, 24), atol=0.01)


def test_epic_layout_patterns_are_configurable(epic):
    (epic / "rgb").rename(epic / "frames")
    layout = FrameLayout(
        video=None,
        flow_file=None,
        rgb_frame="frames/{participant_id}/{video_id}/frame_{frame:010d}.jpg",
    )
    records = read_annotations(epic / "EPIC_100_train.csv", epic / "codes.csv")
    item = ClipDataset(records, epic, frames=4, size=16, streams=("rgb",), layout=layout)[1]
    assert item["rgb"].shape == (3, 4, 16, 16)
    with pytest.raises(VideoError, match=r"no videos/ \(generated\), rgb/ \(EPIC-55\)"):
        detect_layout(epic)
    bad = FrameLayout(video=None, rgb_frame="frames/{camera_angle}/{frame}.jpg")
    with pytest.raises(AnnotationError, match="camera_angle"):
        ClipDataset(records, epic, streams=("rgb",), layout=bad)[0]


def test_flow_frame_mapping_and_the_end_of_a_video(epic):
    assert EPIC_LAYOUT.flow_frames_for(1) == [1]
    assert EPIC_LAYOUT.flow_frames_for(12) == [6, 5, 4]
    assert EPIC_LAYOUT.flow_frames_for(13) == [7, 6, 5]
    assert EPIC100_LAYOUT.flow_frames_for(12, "P01_101") == [12, 11]
    assert EPIC100_LAYOUT.flow_frames_for(12, "P01_01") == [6, 5, 4]
    records = read_annotations(epic / "EPIC_100_train.csv", epic / "codes.csv")
    # Frames 31..79 sample 31, 41, 51, 61, 71 -> flow 16, 21, 26, 31, 36; drop 36 (as if the
    # video ended): frame 71 reads flow 35.
    for axis in "uv":
        (epic / "flow" / "P01" / "P01_01" / axis / "frame_0000000036.jpg").unlink()
    item = ClipDataset(records, epic, frames=5, size=24, streams=("flow",))[1]
    u = item["flow"][0, :, 12, 12] * 128 / (24 / 48)
    assert u.numpy() == pytest.approx([32, 42, 52, 62, 70], abs=1.5)
    for axis in "uv":
        (epic / "flow" / "P01" / "P01_01" / axis / "frame_0000000035.jpg").unlink()
        (epic / "flow" / "P01" / "P01_01" / axis / "frame_0000000034.jpg").unlink()
    with pytest.raises(VideoError, match=r"u/frame_0000000036\.jpg: file not found"):
        ClipDataset(records, epic, frames=5, size=24, streams=("flow",))[1]


def test_epic100_layout_is_detected(tmp_path):
    (tmp_path / "P01" / "rgb_frames" / "P01_01").mkdir(parents=True)
    assert detect_layout(tmp_path) == EPIC100_LAYOUT


def test_missing_epic_frame_names_the_file(epic):
    records = read_annotations(epic / "EPIC_100_train.csv", epic / "codes.csv")
    (epic / "rgb" / "P01" / "P01_01" / "frame_0000000022.jpg").unlink()
    with pytest.raises(VideoError, match=r"frame_0000000022\.jpg: file not found"):
        ClipDataset(records, epic, frames=4, size=16, streams=("rgb",))[0]


def test_corrupt_video_names_the_file(generated):
    records = read_annotations(generated / "manifest.csv")
    (generated / "videos" / "sim0_000002_ego.mp4").write_bytes(b"\x00" * 300)
    ds = ClipDataset(records, generated, frames=4, size=16, streams=("rgb",))
    with pytest.raises(VideoError, match=r"sim0_000002_ego\.mp4"):
        ds[2]


def test_unlabelled_records_are_refused(epic):
    records = read_annotations(epic / "EPIC_100_train.csv")
    with pytest.raises(AnnotationError, match="3 clips have no motion code"):
        ClipDataset(records, epic)
