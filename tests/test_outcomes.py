"""Physical outcomes of the scripted verbs, read from the simulator's state (not the labeller):
the flipped patty ends upside down, a cut (or a peel) leaves two pieces, a scrape cuts nothing,
the drawer is pulled straight, the door is swung without an added approach, and a rotated cup
turns in place."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mcenv import scene
from mcenv.demos import run_episode
from mcenv.env import MotionCodeKitchenEnv
from mcenv.tasks import get_task


@pytest.fixture(scope="module")
def env() -> MotionCodeKitchenEnv:
    e = MotionCodeKitchenEnv()
    yield e
    e.close()


def _up(quat: np.ndarray) -> np.ndarray:
    """The body's local +z axis in the world, from its quaternion (MuJoCo's own rotation)."""
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.array([0.0, 0.0, 1.0]), np.asarray(quat, float))
    return out


def _extents(path: np.ndarray) -> np.ndarray:
    """Peak-to-peak spans of a (T, 3) path along its principal axes, largest first."""
    centred = path - path.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    return np.sort(np.ptp(centred @ vt.T, axis=0))[::-1]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_flip_leaves_the_patty_upside_down(env, seed: int) -> None:
    patty = env.model.body("patty").id
    run_episode(env, "flip", seed)
    traj = env.trajectory()
    assert _up(traj.passive_quat[0])[2] > 0.95, "it starts the right way up on the blade"
    assert _up(env.data.xquat[patty])[2] < -0.95, "its top face ends facing down"
    assert env.data.xpos[patty][2] < scene.COUNTER_TOP + 0.02, "it lies on the counter"


@pytest.mark.parametrize("task", ["cut", "chop", "peel"])
def test_a_cut_leaves_two_pieces(env, task: str) -> None:
    plane = get_task(task).start.cut_plane
    piece, rest = env.model.body(f"loaf_{plane}").id, env.model.body(f"loaf_{plane + 1}").id
    before = env.data.xpos[rest] - env.data.xpos[piece]
    run_episode(env, task, 0)
    assert not env.data.eq_active[env.model.equality(f"cut_{plane}").id], "the weld released"
    after = env.data.xpos[rest] - env.data.xpos[piece]
    assert np.linalg.norm(after - before) > 0.01, "the severed piece moved apart from the loaf"


@pytest.mark.parametrize("task", ["open_drawer", "close_drawer"])
def test_the_drawer_is_moved_straight_along_its_slide(env, task: str) -> None:
    slide = env.model.jnt_qposadr[env.model.joint("drawer_slide").id]
    run_episode(env, task, 0)
    start = dict(get_task(task).start.joints).get("drawer_slide", 0.0)
    assert abs(env.data.qpos[slide] - start) > 0.08, "the drawer ran 8 cm or more"
    traj = env.trajectory()
    along = _extents(traj.active_pos[traj.contact])
    assert along[0] > 0.08 and along[1] < 0.005, f"hand path in contact spans {along}"


@pytest.mark.parametrize("task", ["open_door", "close_door"])
def test_the_door_swings_on_its_hinge_with_no_added_approach(env, task: str) -> None:
    hinge = env.model.jnt_qposadr[env.model.joint("door_hinge").id]
    start = dict(get_task(task).start.joints).get("door_hinge", 0.0)
    run_episode(env, task, 0)
    assert abs(env.data.qpos[hinge] - start) > 1.4, "the door turned most of a quarter turn"
    height = env.trajectory().active_pos[:, 2]
    assert np.ptp(height) < 0.01, "the hand stays at the handle's height"


def test_scrape_drags_the_edge_along_the_board_and_cuts_nothing(env) -> None:
    welds = [env.model.equality(f"cut_{k}").id for k in range(len(scene.LOAF_SLICES) - 1)]
    run_episode(env, "scrape", 0)
    traj = env.trajectory()
    touching = np.flatnonzero(traj.contact)
    assert touching.size > 0.9 * (touching[-1] - touching[0] + 1), "the edge stays on the board"
    along = _extents(traj.active_pos[traj.contact])
    assert along[0] > 0.05 and along[1] < 0.005, f"hand path in contact spans {along}"
    assert np.ptp(traj.active_pos[traj.contact][:, 2]) < 0.005, "it is dragged along the surface"
    assert all(env.data.eq_active[w] for w in welds), "the loaf is left whole"


def test_rotate_turns_the_cup_in_place_in_contact(env) -> None:
    run_episode(env, "rotate", 0, variant=0)
    traj = env.trajectory()
    touching = np.flatnonzero(traj.contact)
    first, last = touching[0], touching[-1]
    assert touching.size > 0.9 * (last - first + 1), "the hand holds the cup while turning it"
    turned = np.zeros(3)
    q0, q1 = traj.passive_quat[first], traj.passive_quat[last]
    rel = np.zeros(4)
    mujoco.mju_mulQuat(rel, q1, np.array([q0[0], -q0[1], -q0[2], -q0[3]]))
    mujoco.mju_quat2Vel(turned, rel, 1.0)
    assert abs(turned[2]) > 0.8, "the cup turned about the vertical"
    assert np.linalg.norm(traj.passive_pos[-1] - traj.passive_pos[0]) < 0.01, "in place"
