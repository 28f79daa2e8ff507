"""mcenv export-lerobot: a generated dataset as a LeRobot dataset that LeRobot's own
``LeRobotDataset`` loads offline, with the clips' frames, states, actions and labels."""

from __future__ import annotations

import csv
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

os.environ["HF_HUB_OFFLINE"] = "1"  # read by huggingface_hub at import: nothing may download

from mcenv.cli import main  # noqa: E402
from mcenv.dataset import GenerateConfig, generate  # noqa: E402
from mcenv.taxonomy import COMPONENTS  # noqa: E402
from mcenv.trajectory import Trajectory  # noqa: E402

try:
    from ledataset.datasets import lerobot_dataset as lerobot
except (ImportError, RuntimeError, OSError) as err:  # torchvision built for another torch
    if os.environ.get("MCENV_REQUIRE_LEROBOT") == "1":  # ./dev.sh test-lerobot: never skip there
        raise
    pytest.skip(f"lerobot-dataset does not import here: {err}", allow_module_level=True)

REPO = "mcenv-test/kitchen"
FPS = 6
SIZE = 64
"""Frames big enough that the codec keeps the hand's motion between frames (at 32 px AV1 turns
many inter frames into copies of the previous one)."""
MIN_PSNR_DB = 30.0
"""Decoded frames against the clip's own: 30 dB is the usual floor of acceptable lossy video
(each frame is encoded twice, once by the generator, once by LeRobot)."""


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gen")
    cfg = GenerateConfig(
        out=str(out), clips=3, seed=2, size=SIZE, cameras=("ego", "third"), tasks=("press", "cut")
    )
    return generate(cfg, show_progress=False).parent


@pytest.fixture(scope="module")
def exported(generated, tmp_path_factory):
    root = tmp_path_factory.mktemp("lerobot") / "kitchen"
    assert main(["export-lerobot", str(generated), "--repo-id", REPO, "--root", str(root)]) == 0
    return lerobot.LeRobotDataset(REPO, root=root)


def _clip_rows(root: Path) -> list[dict]:
    """The manifest's rows of the first camera: one per clip."""
    with (root / "manifest.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    return [r for r in rows if r["camera"] == rows[0]["camera"]]


def _episode(ds, i: int) -> list[dict]:
    ep = ds.meta.episodes[i]
    return [ds[j] for j in range(ep["dataset_from_index"], ep["dataset_to_index"])]


def test_counts_fps_and_features(exported, generated):
    rows = _clip_rows(generated)
    assert exported.num_episodes == len(rows) == 3
    frames = [int(r["stop_frame"]) - int(r["start_frame"]) + 1 for r in rows]
    assert exported.num_frames == sum(frames)
    assert exported.fps == FPS
    assert exported.meta.info["codebase_version"] == "v3.0"
    assert exported.meta.video_keys == ["observation.images.ego", "observation.images.third"]
    assert exported.meta.shapes["observation.images.ego"] == (SIZE, SIZE, 3)
    names = exported.meta.names["observation.state"]
    assert names[:4] == ["hand_pos.x", "hand_pos.y", "hand_pos.z", "hand_quat.w"]
    assert exported.meta.names["action"][-1] == "grip"
    for i, n in enumerate(frames):
        ep = exported.meta.episodes[i]
        assert ep["length"] == n
        assert exported.hf_dataset[ep["dataset_to_index"] - 1]["frame_index"].item() == n - 1


def test_episode_metadata_is_the_manifests(exported, generated):
    for i, row in enumerate(_clip_rows(generated)):
        ep = exported.meta.episodes[i]
        assert ep["uid"] + "_" + row["camera"] == row["uid"]
        assert ep["tasks"] == [row["narration"]]
        assert ep["motion_code"] == row["motion_code"]
        assert [ep[c] for c in COMPONENTS] == [int(row[c]) for c in COMPONENTS]
        for key, col in (("objects", "objects"), ("split", "split"), ("kitchen_task", "task")):
            assert ep[key] == row[col]
        assert ep["seed"] == int(row["seed"]) and ep["declared_code"] == row["declared_code"]
        item = exported[ep["dataset_from_index"]]
        assert item["task"] == row["narration"] and item["episode_index"].item() == i


def test_decoded_frames_are_the_clips(exported, generated):
    from predictor.video import read_video

    for i, row in enumerate(_clip_rows(generated)):
        items = _episode(exported, i)
        for camera in ("ego", "third"):
            clip = row["video_id"][: -len(row["camera"]) - 1]
            source, _ = read_video(generated / "videos" / f"{clip}_{camera}.mp4")
            got = np.stack([it[f"observation.images.{camera}"].numpy() for it in items])
            got = np.round(got.transpose(0, 2, 3, 1) * 255.0)
            assert got.shape == source.shape
            err = ((got - source) ** 2).reshape(len(got), -1).mean(axis=1)
            psnr = 10 * np.log10(255.0**2 / np.maximum(err, 1e-12))
            assert psnr.min() > MIN_PSNR_DB, (camera, psnr)
            # in time with the clip: farther, on average, from the source shifted by a frame
            dist = ((got[:, None] - source[None].astype(float)) ** 2).mean(axis=(2, 3, 4))
            own = dist.diagonal().mean()
            assert own < dist.diagonal(1).mean() and own < dist.diagonal(-1).mean()


def test_states_and_actions_are_the_episodes_at_its_frames(exported, generated):
    import gymnasium as gym

    import mcenv
    from mcenv.demos import frame_steps, run_episode

    env = gym.make(mcenv.ENV_ID).unwrapped
    layout = env.state_layout
    try:
        for i, row in enumerate(_clip_rows(generated)):
            ep = exported.meta.episodes[i]
            items = _episode(exported, i)
            traj = Trajectory.load(generated / "trajectories" / f"{ep['uid']}.npz")
            steps = frame_steps(len(traj) - 1, traj.dt, FPS)
            state = np.stack([it["observation.state"].numpy() for it in items])
            np.testing.assert_array_equal(
                state[:, layout["hand_pos"]], traj.active_pos[steps].astype(np.float32)
            )
            np.testing.assert_array_equal(
                state[:, layout["passive_pos"]], traj.passive_pos[steps].astype(np.float32)
            )
            stamps = np.array([it["timestamp"].item() for it in items])
            np.testing.assert_allclose(stamps, np.arange(len(items)) / FPS, atol=1e-6)
            _, actions, _ = run_episode(env, row["task"], int(row["seed"]), ep["appearance"])
            edges = list(steps) + [len(actions)]
            want = [
                actions[a:b].mean(axis=0) if b > a else np.zeros(7)
                for a, b in zip(edges[:-1], edges[1:], strict=True)
            ]
            got = np.stack([it["action"].numpy() for it in items])
            np.testing.assert_array_equal(got, np.asarray(want, dtype=np.float32))
    finally:
        env.close()


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_bad_input_is_one_line_and_leaves_nothing(exported, generated, tmp_path, capsys):
    root = tmp_path / "out"
    args = ["--repo-id", REPO, "--root", str(root)]
    assert main(["export-lerobot", str(tmp_path / "nothing"), *args]) == 2
    assert "not a finished generated dataset" in _one_line(capsys)
    assert main(["export-lerobot", str(generated), *args[:-1], str(exported.root)]) == 2
    assert "already exists" in _one_line(capsys)
    assert main(["export-lerobot", str(generated), *args, "--cameras", "top"]) == 2
    assert "--cameras top" in _one_line(capsys)
    broken = tmp_path / "broken"
    shutil.copytree(generated, broken)
    victim = sorted((broken / "videos").glob("*_third.mp4"))[-1]
    victim.unlink()
    assert main(["export-lerobot", str(broken), *args]) == 2
    assert f"video {victim} is missing" in _one_line(capsys)
    assert not root.exists() and not root.with_name("out.partial").exists()


def test_an_interrupted_export_resumes_from_its_finished_parts(generated, tmp_path, monkeypatch):
    from mcenv import lerobot_export

    monkeypatch.setattr(lerobot_export, "PART_CLIPS", 1)
    real = lerobot_export.replay_clip
    calls = []

    def crash_on_third(recorder, clip):
        calls.append(clip.uid)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(recorder, clip)

    monkeypatch.setattr(lerobot_export, "replay_clip", crash_on_third)
    root = tmp_path / "kitchen"
    with pytest.raises(KeyboardInterrupt):
        lerobot_export.export_lerobot(generated, REPO, root, show_progress=False)
    parts = root.with_name("kitchen.partial") / "parts"
    assert not root.exists()
    finished = sorted(p.name for p in parts.iterdir() if p.suffix != ".tmp")
    assert finished == ["part-00000", "part-00001"]  # part-00002.tmp: made again on resume
    monkeypatch.setattr(lerobot_export, "replay_clip", real)
    done = lerobot_export.export_lerobot(generated, REPO, root, show_progress=False)
    assert done.resumed_clips == 2 and done.episodes == 3
    assert not root.with_name("kitchen.partial").exists()
    ds = lerobot.LeRobotDataset(REPO, root=root)
    rows = _clip_rows(generated)
    assert ds.num_episodes == 3
    assert [ds.meta.episodes[i]["motion_code"] for i in range(3)] == [
        r["motion_code"] for r in rows
    ]
    assert ds.num_frames == sum(int(r["stop_frame"]) for r in rows)
    last = ds[ds.num_frames - 1]
    assert last["episode_index"].item() == 2 and last["task"] == rows[2]["narration"]
