"""Motion synthesis: composed codes measure as constructed, scenes vary with the seed, and the
layers import one way (the env knows no composed motions; physics knows no task registry)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import mcenv
from mcenv.compose import NotComposable, context_for, reachable_codes
from mcenv.demos import measure_composed, run_composed
from mcenv.env import MotionCodeKitchenEnv
from mcenv.taxonomy import MotionCode


@pytest.fixture(scope="module")
def env() -> MotionCodeKitchenEnv:
    e = MotionCodeKitchenEnv()
    yield e
    e.close()


@pytest.mark.parametrize(
    ("code", "seed"),
    [
        ("100-0-00-00-0", 3),  # two small taps of the fist, no axis
        ("110-1-11-01-0", 4),  # repeated dabs into the contents, a shift and a turn between
        ("111-0-01-00-1", 5),  # up the cut and back, then the last 1.3 cm through the loaf
        ("000-1-11-11-0", 6),  # circles and two-axis turns in the air over a bowl or plate
        ("100-1-11-01-1", 7),  # presses of a button, a sideways shift and a wrist roll between
        ("100-0-01-11-1", 8),  # a button pressed twice, the wrist turning about two axes between
        ("101-1-01-01-1", 9),  # the drawer pulled and pushed at its bar, the wrist turning with it
        ("101-0-01-00-1", 10),  # the drawer pulled straight out along its slide
    ],
)
def test_a_composed_motion_measures_as_constructed(env, code: str, seed: int) -> None:
    measured, info, comp = run_composed(env, code, seed)
    assert str(measured) == code, mcenv.format_evidence(info["evidence"])
    assert info["target_code"] == code and info["task"] == comp.task


@pytest.mark.parametrize(
    ("code", "seed"),
    [
        ("100-0-00-00-0", 945),  # two small taps of the fist
        ("110-0-01-00-0", 1),  # two dabs into the contents, a stroke apart
        ("110-0-01-00-1", 2),  # two chops, the second through to the board
    ],
)
def test_a_one_way_touch_is_left_again_so_rest_after_it_keeps_its_code(
    env, code: str, seed: int
) -> None:
    """A brief touch held to the end of the record would be measured continuous once rest,
    still touching, is added after it: the last touch is left like the others."""
    from test_invariance import pad

    from mcenv.labeller import measure_code

    measured, _, _ = run_composed(env, code, seed)
    traj = env.trajectory()
    contact = np.asarray(traj.contact, bool)
    last = int(np.flatnonzero(contact)[-1])
    assert last < len(contact) - 3, "the last touch is left before the record ends"
    assert str(measured) == code
    assert str(measure_code(pad(traj, 0, 60))[0]) == code


def test_a_composed_motion_draws_its_scene_from_the_seed(env) -> None:
    code = "100-1-01-01-0"
    scenes = {(c.task, c.variant) for c in (context_for(code, s) for s in range(10))}
    assert len(scenes) >= 2
    passives = set()
    for seed in range(4):
        _, info, comp = run_composed(env, code, seed)
        assert (info["task"], info["variant"]) == (comp.task, comp.variant)
        passives.add(info["passive"])
    assert passives == {"cup", "plate"}


def test_the_press_and_drawer_contexts_draw_their_scenes_from_the_seed() -> None:
    presses = {(c.task, c.variant) for c in (context_for("100-1-01-00-1", s) for s in range(10))}
    assert presses == {("press", 0), ("press", 1)}
    drawers = [context_for("101-0-01-00-1", s) for s in range(10)]
    assert {c.task for c in drawers} == {"open_drawer"}
    assert len({(c.start.joints, c.start.tip) for c in drawers}) >= 2  # opening, place on the bar


def test_the_same_seed_gives_the_same_episode(env) -> None:
    a = run_composed(env, "101-1-01-00-0", 9)[1]["evidence"]
    b = run_composed(env, "101-1-01-00-0", 9)[1]["evidence"]
    c = run_composed(env, "101-1-01-00-0", 10)[1]["evidence"]
    assert a == b and a != c


def test_reachable_codes_are_valid_and_each_composable() -> None:
    codes = reachable_codes()
    assert len(codes) >= 130 and len(set(codes)) == len(codes)  # docs/codes-left-out.md
    for code in codes:
        assert context_for(code, 0).code == code
    assert not any(c.parts[0] == "000" and c.parts[4] == "1" for c in codes)


def test_a_code_no_context_performs_is_refused_with_the_contexts() -> None:
    with pytest.raises(NotComposable, match="000-0-00-00-1: the contexts are hover"):
        context_for("000-0-00-00-1")
    # The door's leaf twists the hand: the door and drawer contexts say they leave it out.
    with pytest.raises(NotComposable, match=r"101-\*-\*-\*-1 \(door, drawer\) leave it out"):
        context_for("101-0-11-00-1")
    assert measure_composed("101-0-01-00-0", seeds=[2]) == [MotionCode.parse("101-0-01-00-0")]


def test_the_env_needs_the_caller_to_set_up_a_code_no_task_declares(env) -> None:
    with pytest.raises(mcenv.NoTaskForCode, match="TargetCodeWrapper"):
        env.reset(seed=0, options={"target_code": "110-0-11-00-0"})
    comp = context_for("110-0-11-00-0", 0)
    options = {"target_code": "110-0-11-00-0", "task": comp.task, "variant": comp.variant}
    _, info = env.reset(seed=0, options={**options, "start": comp.start})
    assert info["target_code"] == "110-0-11-00-0" and info["task"] == comp.task
    with pytest.raises(ValueError, match="start must be"):
        env.reset(seed=0, options={**options, "start": (0.0, 0.0, 0.1)})


_IMPORTS = """
import sys
import {module}
bad = sorted(m for m in sys.modules if m in {forbidden!r})
print(",".join(bad))
"""


@pytest.mark.parametrize(
    ("module", "forbidden"),
    [
        ("mcenv.env", {"mcenv.compose", "mcenv.motions", "mcenv.scripts", "mcenv.demos"}),
        ("mcenv.physics", {"mcenv.tasks", "mcenv.env"}),
        ("mcenv.scene", {"mcenv.tasks", "mcenv.physics"}),
        ("mcenv.motions", {"mcenv.env", "mcenv.compose", "mcenv.demos", "mcenv.scripts"}),
        ("mcenv.compose", {"mcenv.env", "mcenv.demos"}),
        ("mcenv.labeller", {"mcenv.env", "mcenv.motions", "mcenv.compose", "mcenv.scripts"}),
    ],
)
def test_modules_import_one_way(module: str, forbidden: set[str]) -> None:
    code = _IMPORTS.format(module=module, forbidden=forbidden)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"{module} imports {out.stdout.strip()}"
