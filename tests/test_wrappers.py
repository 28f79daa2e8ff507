"""Setting an episode's target from outside (a predicted code), and the contact sheet."""

from __future__ import annotations

import csv

import gymnasium as gym
import numpy as np
import pytest

import mcenv
from mcenv import MotionCode
from mcenv.pictures import contact_sheet
from mcenv.wrappers import TargetCodeWrapper, target_from_video
from predictor.video import read_video, write_video


def test_wrapper_sets_each_episodes_target_code():
    codes = iter(["101-0-11-01-1", "111-0-01-00-1"])
    env = TargetCodeWrapper(gym.make("MotionCodeKitchen-v0", max_steps=3), lambda: next(codes))
    obs, info = env.reset(seed=0, options={"task": "pour"})
    assert info["target_code"] == "101-0-11-01-1"
    assert MotionCode.parse(obs["target_code"]) == MotionCode.parse("101-0-11-01-1")
    _, info = env.reset(seed=1)
    assert info["target_code"] == "111-0-01-00-1"
    for _ in range(3):
        _, reward, _, truncated, info = env.step(np.zeros(7))
    assert truncated and "executed_code" in info
    assert reward == pytest.approx(
        1 - MotionCode.parse(info["executed_code"]).hamming("111-0-01-00-1") / 9
    )
    env.close()
    with pytest.raises(ValueError, match="interaction"):
        TargetCodeWrapper(gym.make("MotionCodeKitchen-v0"), "010-0-00-00-0")


def test_target_from_video_reads_a_predictions_code():
    class Pred:
        code = MotionCode.parse("000-0-00-01-0")

    assert target_from_video(lambda v: Pred(), "clip.mp4") == Pred.code


def test_contact_sheet_has_one_row_per_code(tmp_path):
    rows = []
    for i, code in enumerate(["101-0-01-00-0", "000-0-00-01-0", "101-0-01-00-0"]):
        vid = f"c{i}_ego"
        frames = np.full((6, 32, 32, 3), 40 * i, np.uint8)
        write_video(tmp_path / "videos" / f"{vid}.mp4", frames, 6.0)
        rows.append(
            {
                "uid": vid,
                "video_id": vid,
                "motion_code": code,
                "camera": "ego",
                "task": "t",
                "all_nouns": "['cup']",
            }
        )
    with (tmp_path / "manifest.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    out = contact_sheet(tmp_path, tmp_path / "sheet.png", frames_per_clip=3)
    sheet, _ = read_video(out)
    assert sheet.shape[1] == 2 * (32 + 14) and sheet.shape[2] == 3 * 32


def test_a_target_no_task_declares_is_set_up_in_a_composed_scene():
    bare = gym.make("MotionCodeKitchen-v0", max_steps=2)
    with pytest.raises(mcenv.NoTaskForCode, match="TargetCodeWrapper"):
        bare.reset(seed=0, options={"target_code": "000-0-11-00-0"})
    env = TargetCodeWrapper(bare, "000-0-11-00-0")
    obs, info = env.reset(seed=0)
    assert info["target_code"] == "000-0-11-00-0" and info["task"] == "pour"
    assert MotionCode.parse(obs["target_code"]) == MotionCode.parse("000-0-11-00-0")
    with pytest.raises(ValueError, match="110-0-00-00-1"):
        TargetCodeWrapper(bare, "110-0-00-00-1").reset(seed=0)
    env.close()
