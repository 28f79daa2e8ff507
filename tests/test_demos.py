"""record_demo (frames, codes, determinism), check_labels and its table, and the CLI commands."""

from __future__ import annotations

import numpy as np
import pytest

from mcenv import cli
from mcenv.demos import (
    CheckTable,
    TaskAgreement,
    check_labels,
    format_check_table,
    frame_steps,
    record_composed,
    record_demo,
)
from mcenv.tasks import UnknownTask, get_task
from mcenv.taxonomy import MotionCode

SIZE = 32


@pytest.fixture(scope="module")
def cut_demo():
    return record_demo("cut", seed=3, width=SIZE, height=SIZE + 8, cameras=("ego", "third"))


def test_record_demo_shapes_and_codes(cut_demo) -> None:
    d = cut_demo
    steps = len(d.actions)
    expected = len(frame_steps(steps, 0.04, 6.0))
    assert set(d.frames) == {"ego", "third"}
    for frames in d.frames.values():
        assert frames.shape == (expected, SIZE + 8, SIZE, 3) and frames.dtype == np.uint8
    assert d.video is d.frames["ego"]
    assert d.actions.shape == (steps, 7)
    assert steps * 0.04 >= 3.0, "clips last at least 3 s"
    assert len(d.trajectory) == steps + 1
    # A knife kept in the loaf along one stroke until a piece falls free, by the definitions:
    # soft, continuous, one way, one axis, no turn, the passive object moves on its own.
    assert str(d.measured) == "111-0-01-00-1"
    assert d.trajectory.pieces[-1] > d.trajectory.pieces[0], "the cut leaves two pieces"
    assert d.reward == 1.0 and d.agrees
    assert d.nouns == ("knife", "bread")
    assert not np.array_equal(d.frames["ego"], d.frames["third"])
    assert d.video.std() > 5, "the frames show a scene, not a blank"


def test_record_demo_is_deterministic_and_seeds_differ(cut_demo) -> None:
    again = record_demo("cut", seed=3, width=SIZE, height=SIZE + 8, cameras=("ego", "third"))
    for cam in ("ego", "third"):
        np.testing.assert_array_equal(again.frames[cam], cut_demo.frames[cam])
    np.testing.assert_array_equal(again.actions, cut_demo.actions)
    other = record_demo("cut", seed=4, width=SIZE, height=SIZE + 8)
    assert other.actions.shape != cut_demo.actions.shape or not np.array_equal(
        other.actions, cut_demo.actions
    )


def test_heldout_appearance_changes_the_look_not_the_motion() -> None:
    train = record_demo("pour", seed=1, width=SIZE, height=SIZE, fps=2.0)
    held = record_demo("pour", seed=1, width=SIZE, height=SIZE, fps=2.0, appearance="heldout")
    assert held.appearance == "heldout" and held.measured == held.declared
    np.testing.assert_array_equal(held.actions, train.actions)
    assert not np.array_equal(held.video, train.video)


def test_record_composed_declares_the_requested_code() -> None:
    d = record_composed("000-1-11-01-0", seed=2, width=SIZE, height=SIZE, fps=3.0)
    assert d.task == "pour" and not d.trajectory.contact.any(), "a non-contact motion"
    assert str(d.measured) == "000-1-11-01-0" and d.reward == 1.0
    assert d.video.shape[1:] == (SIZE, SIZE, 3)


def test_frame_steps_fall_at_the_frame_rate() -> None:
    steps = frame_steps(100, 0.04, 6.0)
    assert steps[0] == 0 and steps[-1] <= 100
    assert np.all(np.abs(np.diff(steps) * 0.04 - 1 / 6) <= 0.04)
    assert len(frame_steps(100, 0.04, 25.0)) == 101


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"task": "juggle"}, UnknownTask, "valid tasks"),
        ({"task": "cut", "fps": 0}, ValueError, "fps"),
        ({"task": "cut", "fps": 50}, ValueError, "fps"),
        ({"task": "cut", "camera": "side"}, ValueError, "camera"),
        ({"task": "cut", "cameras": ("ego", "ego")}, ValueError, "repeat"),
        ({"task": "cut", "seed": -1}, ValueError, "seed"),
        ({"task": "cut", "appearance": "night"}, ValueError, "appearance"),
    ],
)
def test_record_demo_rejects_bad_input(kwargs, error, match) -> None:
    with pytest.raises(error, match=match):
        record_demo(width=SIZE, height=SIZE, **kwargs)


def test_check_labels_agrees_on_scripted_tasks() -> None:
    table = check_labels(seeds=2, tasks=["pour", "wipe"])
    assert [r.task for r in table.rows] == ["pour", "wipe"]
    assert table.episodes == 4 and table.all_agree
    text = format_check_table(table)
    assert "pour" in text and "100.0%" in text and "disagree" not in text


def test_check_table_counts_a_disagreement_per_component() -> None:
    row = TaskAgreement("press", get_task("press").code)
    row.add(0, get_task("press").code)
    row.add(1, MotionCode.parse("100-0-01-00-0"))
    table = CheckTable(2, [row])
    assert table.disagreements == 1 and not table.all_agree
    assert row.agree["passive"] == 1 and row.agree["interaction"] == 2
    text = format_check_table(table)
    assert "press seed 1: measured 100-0-01-00-0" in text and " 50.0%" in text


def test_check_labels_rejects_bad_seeds() -> None:
    with pytest.raises(ValueError, match="seeds"):
        check_labels(seeds=0)


def test_cli_demo_writes_a_video_and_prints_the_codes(tmp_path, capsys) -> None:
    out = tmp_path / "door.mp4"
    args = ["demo", "--task", "open_door", "--seed", "2", "--out", str(out), "--size", "32"]
    assert cli.main(args) == 0
    text = capsys.readouterr().out
    assert out.stat().st_size > 0
    assert "declared 101-0-11-01-1  measured 101-0-11-01-1  (agree)" in text
    assert "passive" in text and "own motion" in text


def test_cli_check_labels_and_bad_input(capsys) -> None:
    assert cli.main(["check-labels", "--seeds", "1", "--tasks", "sprinkle,chop"]) == 0
    assert "chop" in capsys.readouterr().out
    assert cli.main(["check-labels", "--seeds", "1", "--tasks", "juggle"]) == 2
    assert "unknown task 'juggle'" in capsys.readouterr().err
    assert cli.main(["demo", "--task", "cut", "--out", "x.avi"]) == 2


def test_cli_compose_lists_the_codes(capsys) -> None:
    assert cli.main(["compose"]) == 0
    assert "composable codes" in capsys.readouterr().out
