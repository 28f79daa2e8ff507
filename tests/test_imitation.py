"""Closing the loop: execute a predicted code, measure it again."""

from __future__ import annotations

import pytest

from mcenv import MotionCode
from mcenv.compose import NotComposable
from mcenv.imitation import choose_task, execute_code, loop_rate


def test_a_table_code_runs_the_task_that_fits_the_nouns():
    straight = MotionCode.parse("101-0-01-00-1")  # a straight pull of the drawer on its slide
    assert choose_task(straight, ["drawer"]) == ("open_drawer", 0, False)
    door = MotionCode.parse("101-0-11-01-1")  # the door swung, the wrist turning with it
    assert choose_task(door, ["door"])[0] in ("open_door", "close_door")
    ex = execute_code("111-0-01-00-1", nouns=["knife", "bread"], seed=1, size=32)
    assert not ex.composed and ex.match and ex.hamming == 0
    assert ex.frames.shape[1:] == (32, 32, 3)


def test_a_code_beyond_the_table_is_composed_and_measured():
    ex = execute_code("000-0-11-00-0", seed=2, size=32)
    assert ex.composed and ex.measured == MotionCode.parse("000-0-11-00-0")
    with pytest.raises(NotComposable, match="110-0-00-00-1"):
        execute_code("110-0-00-00-1")  # docs/codes-left-out.md: impossible here


def test_loop_rate_tells_a_right_predictor_from_a_wrong_one():
    from mcenv.tasks import get_task

    by_nouns = {}

    def oracle(frames, nouns):
        return by_nouns[tuple(nouns)]

    for name in ("open_door", "cut"):
        t = get_task(name)
        by_nouns[tuple(t.nouns)] = t.code
    from mcenv import dataset

    tasks = ("open_door", "cut")
    plans = dataset.plan_clips(dataset.GenerateConfig(out="", clips=2, seed=0), tasks)
    assert {p.task for p in plans} == set(tasks)
    right = loop_rate(oracle, clips=2, seed=0, tasks=tasks, size=32, progress=False)
    assert right["returns_true_code"] == 1.0 and right["predicted_right"] == 1.0
    wrong = loop_rate(
        lambda f, n: "000-0-11-00-0", clips=2, seed=0, tasks=tasks, size=32, progress=False
    )
    assert wrong["returns_true_code"] == 0.0


def test_imitate_reads_the_video_at_its_own_rate(two_task_run, tmp_path):
    from video_fixtures import render_episode

    import predictor
    from mcenv.demos import MAX_FPS
    from mcenv.imitation import imitate
    from predictor.video import read_video, write_video

    frames, _ = render_episode("shake_prismatic", 101, 30)
    video = write_video(tmp_path / "shake_30fps.mp4", frames, 30.0)
    model = predictor.load(two_task_run)
    result = imitate(video, model, seed=1, out=tmp_path / "done.mp4", size=32)
    assert result["source_fps"] == 30.0 and len(result["windows"]) == 1
    assert result["predicted"] == str(model.predict_video(video).code)
    executed, fps = read_video(tmp_path / "done.mp4")
    assert fps == MAX_FPS and executed.shape[1:] == (32, 32, 3)  # rendered at 25 of the 30 fps
    assert result["executed"] == str(MotionCode.parse(result["executed"]))
    # Read as if it were at the model's 6 fps (the old behaviour), the clip would last 5x longer.
    assert result["duration"] == pytest.approx((len(frames) - 1) / 30, abs=1 / 6)


def test_imitate_command_prints_the_windows(two_task_run, tmp_path, capsys):
    import json

    from video_fixtures import render_episode

    from mcenv.cli import main
    from predictor.video import write_video

    frames, _ = render_episode("open_drawer", 102, 30)
    video = write_video(tmp_path / "drawer.mp4", frames, 30.0)
    args = ["imitate", str(video), "--checkpoint", str(two_task_run), "--size", "32"]
    assert main([*args, "--window", "1.5s", "--flow", "dis"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [(w["start"], w["end"]) for w in out["windows"]] == [(0.0, 1.5), (1.5, 3.0)]
    assert all((tmp_path / f"drawer_executed_w{i}.mp4").is_file() for i in range(2))
    assert main([*args, "--flow", "tvl1"]) == 2
