"""Jointed passive parts moved by the hand, checked physically from the record: a push button
pressed home and left (the press task and the composed presses; the fist may meet the panel
round the cap, nothing else), and the drawer held at its bar, following the hand along its
slide (the composed drawer context), the hand touching nothing but the drawer."""

from __future__ import annotations

import numpy as np
import pytest

from mcenv.demos import run_composed, run_episode
from mcenv.env import MotionCodeKitchenEnv
from mcenv.scripts import BUTTON_CAP_HALF_DEPTH, BUTTON_TRAVEL, PAD_AHEAD, PRESS_WITHDRAW
from mcenv.trajectory import Trajectory

PRESSED = BUTTON_TRAVEL - 0.002
"""A cap pushed to within 2 mm of its bottomed-out travel is pressed home."""

AT_REST = 0.001
"""A cap within 1 mm of its rest position has sprung back."""


@pytest.fixture(scope="module")
def env() -> MotionCodeKitchenEnv:
    e = MotionCodeKitchenEnv()
    yield e
    e.close()


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True samples."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def _touched_only(traj: Trajectory, names: set[str]) -> set[str]:
    """The bodies outside ``names`` the active unit touched at any step."""
    hit = np.asarray(traj.touched, bool).any(axis=0)
    return {n for n, h in zip(traj.touched_names, hit, strict=True) if h} - names


@pytest.mark.parametrize("seed", [0, 1])
def test_the_press_task_pushes_the_cap_home_and_lets_go(env, seed: int) -> None:
    run_episode(env, "press", seed)
    traj = env.trajectory()
    joint = np.asarray(traj.joint_pos, float)
    runs = _runs(np.asarray(traj.contact, bool))
    assert len(runs) == 1, f"one press, touched {len(runs)} times"
    start, stop = runs[0]
    assert joint[start:stop].max() >= PRESSED
    assert np.all(np.abs(joint[stop:]) < AT_REST), "the cap springs back once the fist leaves"
    face = float(traj.passive_pos[0][0]) - BUTTON_CAP_HALF_DEPTH
    gap = face - PAD_AHEAD - float(traj.active_pos[-1][0])
    assert gap >= PRESS_WITHDRAW[0] - 0.01, f"the fist ends {gap * 100:.1f} cm from the face"
    assert not _touched_only(traj, {traj.passive_name, "stove"})


@pytest.mark.parametrize(("code", "seed"), [("100-1-01-00-1", 2), ("100-0-11-01-1", 5)])
def test_composed_presses_push_the_cap_home_and_leave_it_each_time(
    env, code: str, seed: int
) -> None:
    measured, _, _ = run_composed(env, code, seed)
    traj = env.trajectory()
    joint = np.asarray(traj.joint_pos, float)
    runs = _runs(np.asarray(traj.contact, bool))
    assert len(runs) >= (4 if code[4] == "1" else 2)
    for (_, stop), (start, _) in zip(runs, runs[1:], strict=False):
        assert np.abs(joint[stop:start]).min() < AT_REST, "the cap springs back between presses"
    assert all(joint[a:b].max() >= PRESSED for a, b in runs)
    assert not _touched_only(traj, {traj.passive_name, "stove"}), "a turn hit a knob"
    assert str(measured) == code


@pytest.mark.parametrize(("code", "seed"), [("101-0-01-00-1", 1), ("101-1-01-11-1", 2)])
def test_the_held_drawer_follows_the_hand_along_its_slide(env, code: str, seed: int) -> None:
    measured, _, _ = run_composed(env, code, seed)
    traj = env.trajectory()
    contact = np.asarray(traj.contact, bool)
    first, last = int(np.argmax(contact)), len(contact) - int(np.argmax(contact[::-1]))
    hand_x = np.asarray(traj.active_pos, float)[first:last, 0]
    slide = np.asarray(traj.joint_pos, float)[first:last]
    assert contact[first:last].all(), "the hand holds the bar from its grip to its release"
    assert np.ptp(slide) >= 0.03
    drift = (hand_x - hand_x[0]) - (slide - slide[0])
    assert np.abs(drift).max() < 0.005, "the drawer moves with the hand, not under it"
    assert not _touched_only(traj, {traj.passive_name})
    assert str(measured) == code
