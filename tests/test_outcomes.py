"""Physical outcomes of the scripted verbs, read from the simulator's state (not the labeller):
the flipped patty ends upside down, a cut (or a peel) leaves two pieces, a scrape cuts nothing,
the drawer is pulled straight, the door is swung without an added approach, a rotated cup
turns in place, and dough squeezed in the hand stays where it is."""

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


def _turned(quats: np.ndarray, first: int, last: int) -> np.ndarray:
    """Rotation vector (rad, world axes) from sample ``first``'s orientation to ``last``'s."""
    q0, q1 = quats[first], quats[last]
    rel, turned = np.zeros(4), np.zeros(3)
    mujoco.mju_mulQuat(rel, q1, np.array([q0[0], -q0[1], -q0[2], -q0[3]]))
    mujoco.mju_quat2Vel(turned, rel, 1.0)
    return turned


@pytest.mark.parametrize("seed", [0, 1])
def test_turn_knob_pinches_the_fin_and_turns_the_knob_with_the_wrist(env, seed: int) -> None:
    run_episode(env, "turn_knob", seed, variant=seed)
    traj = env.trajectory()
    touching = np.flatnonzero(traj.contact)
    first, last = touching[0], touching[-1]
    assert touching.size > 0.9 * (last - first + 1), "the fingers hold the fin while turning"
    knob = traj.joint_pos[last] - traj.joint_pos[first]
    assert abs(knob) > 0.9, f"the knob turned {knob:.2f} rad on its hinge while pinched"
    wrist = _turned(traj.active_quat, first, last)
    assert abs(wrist[0]) > 0.9 and np.linalg.norm(wrist[1:]) < 0.1, "the wrist turned about x"
    assert abs(abs(knob) - abs(wrist[0])) < 0.1, "the knob turned with the wrist, not slipping"
    name = get_task("turn_knob", seed).passive
    axis = env.data.xpos[env.model.body(name).id]
    off_axis = np.linalg.norm((traj.active_pos[first : last + 1] - axis)[:, 1:], axis=1)
    assert off_axis.max() < 0.03, "the pinch point stays within the knob's radius of its axis"


def _reversals(x: np.ndarray, swing: float) -> int:
    """Times the signal ``x`` turns back after going at least ``swing`` one way."""
    count, direction, extreme = 0, 0, x[0]
    for value in x[1:]:
        if direction >= 0 and value > extreme or direction < 0 and value < extreme:
            extreme = value
        elif abs(value - extreme) >= swing:
            count += direction != 0
            direction, extreme = (-1 if value < extreme else 1), value
    return count


@pytest.mark.parametrize("seed", [0, 1])
def test_dry_hands_rubs_the_towel_to_and_fro_in_its_cloth(env, seed: int) -> None:
    run_episode(env, "dry_hands", seed)
    traj = env.trajectory()
    touching = traj.contact
    assert touching.all(), "the hand stays on the towel from start to end"
    assert np.min(traj.penetration[touching]) > 0.008, "its pads stay pressed into the cloth"
    assert np.ptp(traj.active_pos[touching][:, 2]) < 0.005, "the rub is horizontal"
    towel = traj.passive_pos[:, :2] - traj.passive_pos[0, :2]
    along = towel @ np.linalg.svd(towel - towel.mean(axis=0))[2][0]
    assert np.ptp(along) > 0.01, "the towel is dragged along"
    assert _reversals(along, 0.003) >= 4, "to and fro, stroke after stroke"


@pytest.mark.parametrize("seed", [0, 1])
def test_squeeze_wrings_the_dough_in_place(env, seed: int) -> None:
    run_episode(env, "squeeze", seed)
    traj = env.trajectory()
    touching = np.flatnonzero(traj.contact)
    first, last = touching[0], touching[-1]
    assert np.max(traj.deformation[touching]) > 0.3, "the closed hand squeezes the dough"
    assert abs(_turned(traj.active_quat, first, last)[2]) > 0.3, "and wrings it"
    drift = np.linalg.norm(traj.passive_pos[touching, :2] - traj.passive_pos[first, :2], axis=1)
    assert drift.max() < 0.004, f"its centre stays in place (moved {1000 * drift.max():.1f} mm)"


@pytest.mark.parametrize("seed", [49, 3_000_000_000])
def test_squeeze_in_hand_squeezes_the_dough_where_it_is(env, seed: int) -> None:
    run_episode(env, "squeeze_in_hand", seed)
    traj = env.trajectory()
    touching = np.flatnonzero(traj.contact)
    first = touching[0]
    assert np.max(traj.deformation[touching]) > 0.3, "the closed hand squeezes the dough"
    hand = np.linalg.norm(traj.active_pos[touching] - traj.active_pos[first], axis=1)
    assert hand.max() < 0.002, "the hand stays still while it squeezes"
    # Sideways only: the squeezed dough's centre sinks a few millimetres as it changes shape.
    drift = np.linalg.norm(traj.passive_pos[touching, :2] - traj.passive_pos[first, :2], axis=1)
    assert drift.max() < 0.005, f"it stays in the hand (moved {1000 * drift.max():.1f} mm aside)"


@pytest.mark.parametrize("seed", [0, 1])
def test_squeeze_fold_folds_the_dough_without_tearing_it(env, seed: int) -> None:
    run_episode(env, "squeeze_fold", seed)
    traj = env.trajectory()
    touching = np.flatnonzero(traj.contact)
    path = traj.active_pos[touching[0] : touching[-1] + 1]
    across = np.linalg.norm(path[-1, :2] - path[0, :2])
    assert across > 0.03 and path[0, 2] - path[-1, 2] > 0.012, "across, then down, holding it"
    centre = traj.passive_pos
    assert np.linalg.norm(np.diff(centre, axis=0), axis=1).max() < 0.008, "no jumps (a tear)"
    assert centre[:, 2].min() > scene.COUNTER_TOP, "its centre stays over the counter"
