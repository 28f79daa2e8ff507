"""Scoring any callable predictor on fresh simulated demos."""

from __future__ import annotations

import numpy as np
import pytest

from mcenv import MotionCode
from mcenv.scoring import score
from mcenv.tasks import get_task


def test_score_any_callable_on_fresh_demos():
    pick = get_task("pick_place").code
    seen = []

    def always_pick(frames, nouns):
        seen.append((frames.shape, tuple(nouns)))
        return pick

    result = score(
        always_pick, clips=4, seed=2, tasks=("pick_place", "pour"), size=32, progress=False
    )
    assert len(result.clips) == 4 and len(seen) == 4
    assert all(shape[1:] == (32, 32, 3) for shape, _ in seen)
    right = [c for c in result.clips if c.true == pick]
    assert result.metrics["Entire code"] == pytest.approx(100 * len(right) / 4)
    assert result.per_task["pick_place"]["entire_code"] == pytest.approx(100.0)
    assert result.per_task["pour"]["entire_code"] == pytest.approx(0.0)
    pour = str(get_task("pour").code)
    assert result.confusions[0][:2] == (pour, str(pick))
    assert "per task" in result.report()


def test_a_bad_prediction_is_a_clear_error():
    with pytest.raises(ValueError, match="interaction"):
        score(lambda f, n: "010-0-00-00-0", clips=1, tasks=("press",), size=32, progress=False)
    assert MotionCode.parse("101-0-11-00-0")


COMPOSED = ("000-0-00-11-0", "000-0-01-01-0", "111-1-01-11-1")
"""Codes composed motions perform and no scripted task declares."""


def test_the_composed_codes_are_ones_no_task_declares():
    from mcenv import reachable_codes
    from mcenv.tasks import TASKS

    declared = {str(get_task(t).code) for t in TASKS}
    assert not set(COMPOSED) & declared
    assert set(COMPOSED) <= {str(c) for c in reachable_codes()}


def test_score_draws_codes_first_and_the_truth_is_the_measured_code():
    from mcenv.compose import context_for
    from mcenv.demos import measure_composed

    nouns = []

    def guess(frames, n):
        nouns.append(tuple(n))
        return COMPOSED[0]

    result = score(guess, clips=4, seed=1, codes=COMPOSED[:2], size=32, progress=False)
    assert len(result.clips) == 4
    assert {c.drawn for c in result.clips} == set(COMPOSED[:2])  # shuffled rounds: both drawn
    for clip in result.clips:
        assert clip.true == measure_composed(clip.drawn, [clip.seed])[0]  # physics, run again
        assert clip.task == context_for(clip.drawn, clip.seed).task  # the scene drawn for it
    assert nouns == [c.nouns for c in result.clips]
    right = sum(str(c.true) == COMPOSED[0] for c in result.clips)
    assert result.metrics["Entire code"] == pytest.approx(100 * right / 4)
    assert set(result.per_code) == {str(c.true) for c in result.clips}
    assert "per scene" in result.report() and "per task" not in result.report()


def test_a_code_first_truth_is_what_the_labeller_measured_not_the_code_drawn(monkeypatch):
    import dataclasses

    from mcenv import demos

    real = demos.record_composed
    other = MotionCode.parse("000-0-00-00-0")

    def mislabelled(code, **kw):
        return dataclasses.replace(real(code, **kw), measured=other)

    monkeypatch.setattr(demos, "record_composed", mislabelled)
    result = score(lambda f, n: other, clips=1, codes=COMPOSED[2], size=32, progress=False)
    assert result.clips[0].drawn == COMPOSED[2] and result.clips[0].true == other
    assert result.metrics["Entire code"] == pytest.approx(100.0)


def test_score_codes_all_draws_from_the_reachable_codes():
    from mcenv import reachable_codes

    reachable = {str(c) for c in reachable_codes()}
    result = score(lambda f, n: COMPOSED[0], clips=3, seed=4, codes="all", size=32,
                   progress=False)  # fmt: skip
    drawn = {c.drawn for c in result.clips}
    assert len(drawn) == 3 and drawn <= reachable  # one round of shuffled codes: three distinct
    assert {str(c.true) for c in result.clips} <= reachable


def test_the_camera_and_the_appearance_reach_code_first_demos():
    from mcenv.demos import record_composed

    def frames_of(**kw):
        seen = []

        def guess(frames, nouns):
            seen.append(frames)
            return COMPOSED[0]

        result = score(guess, clips=1, seed=5, codes=[COMPOSED[1]], size=32, progress=False, **kw)
        return seen[0], result.clips[0].seed

    default, seed = frames_of()
    third, _ = frames_of(camera="third")
    heldout, _ = frames_of(appearance="heldout")
    same = dict(seed=seed, width=32, height=32)
    np.testing.assert_array_equal(third, record_composed(COMPOSED[1], camera="third", **same).video)
    np.testing.assert_array_equal(
        heldout, record_composed(COMPOSED[1], appearance="heldout", **same).video
    )
    assert default.shape == third.shape == heldout.shape
    assert not np.array_equal(default, third) and not np.array_equal(default, heldout)


UNCOMPOSED = r"no composed motion for 110-0-00-00-1: the contexts for 110-\*-\*-\*-1 \(chop\) leave"


@pytest.mark.parametrize(
    "kw,needle",
    [
        (dict(codes="everything"), "--codes: .*or give one of tasks, all, table"),
        (dict(codes=["110-0-00-00-1"]), UNCOMPOSED),
        (dict(codes="all", tasks=("pour",)), "--tasks chooses task-first clips"),
        (dict(codes="all", camera="side"), "camera must be one of"),
        (dict(appearance="novel"), "appearance must be one of train, heldout"),
    ],
)
def test_bad_code_first_requests_are_one_line_errors(kw, needle):
    with pytest.raises(ValueError, match=needle) as err:
        score(lambda f, n: COMPOSED[0], clips=1, size=32, progress=False, **kw)
    assert "\n" not in str(err.value)


def test_score_command_scores_code_first_demos_of_a_trained_run(two_task_run, tmp_path, capsys):
    import csv

    from mcenv.cli import main
    from mcenv.dataset import validate

    out = tmp_path / "scored"
    args = ["score", "--checkpoint", str(two_task_run), "--codes", ",".join(COMPOSED[:2]),
            "--clips", "2", "--size", "64", "--workers", "1", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    printed = capsys.readouterr().out
    with (out / "demos" / "manifest.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["declared_code"] for r in rows} == set(COMPOSED[:2])
    assert validate(out / "demos") == []  # every truth re-measured from the stored physics
    per_code = printed.split("per true code")[1]
    assert all(r["motion_code"] in per_code for r in rows)
    assert (out / "per_code.md").exists()


def test_score_from_two_cameras_prints_each_cameras_figures(two_task_run, tmp_path, capsys):
    """A run that reads one clip at a time, scored on demos from two cameras: the headline
    table counts both views' clips, and each camera's own figures follow it."""
    from mcenv.cli import main

    out = tmp_path / "two_views"
    args = ["score", "--checkpoint", str(two_task_run), "--codes", COMPOSED[0],
            "--clips", "2", "--size", "64", "--workers", "1", "--camera", "ego,third",
            "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "on 4 clips" in printed
    per_camera = printed.split("per camera, fused")[1].split("per task")[0]
    assert [line.split()[:2] for line in per_camera.strip().splitlines()[1:]] == [
        ["ego", "2"],
        ["third", "2"],
    ]
