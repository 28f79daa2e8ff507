"""The labeller on synthetic trajectories: every value of every component, and all 180 codes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mcenv.labeller import (
    PRISMATIC_MIN_EXTENT,
    PRISMATIC_MIN_FRACTION,
    InvalidTrajectory,
    _count_axes,
    axes_margin,
    code_reward,
    format_evidence,
    measure_code,
    measure_interaction,
    measure_passive,
    measure_prismatic,
    measure_recurrence,
    measure_revolute,
    rotation_path,
)
from mcenv.taxonomy import COMPONENTS, MotionCode
from mcenv.trajectory import Trajectory

DT = 0.02
N = 200
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
X, Y, Z = np.eye(3)


def phase(n: int = N) -> np.ndarray:
    """Time from 0 to 1 over n samples."""
    return np.linspace(0.0, 1.0, n)


def make(
    pos=None,
    quat=None,
    ppos=None,
    pquat=None,
    contact=None,
    penetration=None,
    deformation=None,
    pieces=None,
    n: int = N,
    dt: float = DT,
) -> Trajectory:
    """A trajectory with a still hand at the origin and a still object beside it unless given."""
    return Trajectory(
        dt=dt,
        active_pos=np.zeros((n, 3)) if pos is None else pos,
        active_quat=np.tile(IDENTITY, (n, 1)) if quat is None else quat,
        passive_pos=np.tile([0.1, 0.0, 0.0], (n, 1)) if ppos is None else ppos,
        passive_quat=np.tile(IDENTITY, (n, 1)) if pquat is None else pquat,
        contact=np.zeros(n, bool) if contact is None else contact,
        penetration=np.zeros(n) if penetration is None else penetration,
        deformation=np.zeros(n) if deformation is None else deformation,
        pieces=np.ones(n, np.int32) if pieces is None else pieces,
    )


def line(length: float, axis=X, n: int = N) -> np.ndarray:
    """A straight slide of ``length`` metres."""
    return np.outer(phase(n) * length, axis)


def there_and_back(amp: float, cycles: float, axis=X, n: int = N) -> np.ndarray:
    """Out and back ``cycles`` times from the start: 0 -> amp -> 0 per cycle."""
    s = amp * 0.5 * (1.0 - np.cos(2 * np.pi * cycles * phase(n)))
    return np.outer(s, axis)


def circle(radius: float, turns: float, n: int = N) -> np.ndarray:
    """A circle in the horizontal plane, starting on the +x side."""
    a = 2 * np.pi * turns * phase(n)
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)], axis=1)


def about(axis, angles: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) for rotations by ``angles`` about a fixed unit ``axis``."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    half = 0.5 * np.asarray(angles)[:, None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=1)


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Hamilton product (the test's own, independent of the labeller's)."""
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=1,
    )


def two_axis_turn(angle: float, n: int = N) -> np.ndarray:
    """Turn about x for the first half, then about y for the second."""
    t = phase(n)
    ax = about(X, angle * np.clip(2 * t, 0, 1))
    ay = about(Y, angle * np.clip(2 * t - 1, 0, 1))
    return qmul(ay, ax)


def wrist_circles(angle: float, turns: float, n: int = N) -> np.ndarray:
    """The tool tilts by ``angle`` and the tilt direction goes round (rotation about two axes)."""
    a = 2 * np.pi * turns * phase(n)
    tilt = np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)
    half = 0.5 * angle
    return np.concatenate([np.full((n, 1), np.cos(half)), np.sin(half) * tilt], axis=1)


def contact_window(start: int, stop: int, n: int = N) -> np.ndarray:
    """Contact on samples [start, stop)."""
    mask = np.zeros(n, bool)
    mask[start:stop] = True
    return mask


def down_and_up(depth: float = 0.05, n: int = N) -> np.ndarray:
    """The hand comes down ``depth`` onto the object and goes back up (a press, a tap, a dab)."""
    return there_and_back(depth, 1, axis=-Z, n=n)


def taps(starts, width: int = 3, n: int = N) -> np.ndarray:
    """Contact on ``width`` samples from each start."""
    mask = np.zeros(n, bool)
    for s in starts:
        mask[s : s + width] = True
    return mask


def code_of(traj: Trajectory) -> str:
    return str(measure_code(traj)[0])


# --- prismatic ------------------------------------------------------------------------------------


def test_still_hand_has_no_translation():
    assert measure_prismatic(make())[0] == 0


def test_one_axis_slide_is_prismatic_01():
    index, ev = measure_prismatic(make(pos=line(0.2, axis=[1, 1, 0] / np.sqrt(2))))
    assert index == 1
    assert ev["extents_m"][0] == pytest.approx(0.2, abs=1e-6)


def test_slide_with_small_sideways_drift_is_still_one_axis():
    pos = line(0.3) + np.outer(np.sin(np.pi * phase()), Y) * 0.03
    assert measure_prismatic(make(pos=pos))[0] == 1


def test_a_low_lift_and_a_long_carry_is_prismatic_11():
    up, over, down = (0, 0, 0.07), (0.3, 0, 0.07), (0.3, 0, 0)
    legs = [((0, 0, 0), up), (up, over), (over, down)]
    pos = np.concatenate([np.linspace(a, b, 60) for a, b in legs])
    assert measure_prismatic(make(pos=pos, n=len(pos)))[0] == 2


def test_circle_in_a_plane_is_prismatic_11():
    assert measure_prismatic(make(pos=circle(0.05, 1.0)))[0] == 2


def test_millimetre_jitter_is_no_translation():
    rng = np.random.default_rng(0)
    assert measure_prismatic(make(pos=rng.normal(0, 0.001, (N, 3))))[0] == 0


# --- revolute -------------------------------------------------------------------------------------


def test_no_rotation_is_revolute_00():
    assert measure_revolute(make(pos=line(0.2)))[0] == 0


def test_rotation_about_one_axis_is_revolute_01():
    assert measure_revolute(make(quat=about([0, 1, 1], np.pi / 2 * phase())))[0] == 1


def test_full_turn_about_one_axis_is_still_one_axis():
    index, ev = measure_revolute(make(quat=about(Z, 2 * np.pi * phase())))
    assert index == 1
    assert ev["extents_rad"][0] == pytest.approx(2 * np.pi, rel=1e-3)
    assert ev["extents_rad"][1] < 1e-6


def test_rotation_about_two_axes_is_revolute_11():
    assert measure_revolute(make(quat=two_axis_turn(np.pi / 2)))[0] == 2


def test_rotation_path_of_a_fixed_axis_is_a_straight_line():
    path = rotation_path(about(Z, 3 * np.pi * phase()))
    assert np.allclose(path[:, :2], 0) and path[-1, 2] == pytest.approx(3 * np.pi)


def test_rotation_path_returns_to_the_same_point_for_the_same_orientation():
    path = rotation_path(wrist_circles(0.5, 2, n=201))
    assert np.allclose(path[:100], path[100:200], atol=1e-9)
    assert np.linalg.norm(path[50]) > 0.5


# --- recurrence -----------------------------------------------------------------------------------


def test_two_back_and_forth_cycles_are_recurrent():
    index, ev = measure_recurrence(make(pos=there_and_back(0.06, 2)))
    assert index == 1
    assert ev["translation_cycles"] == pytest.approx(2.0, abs=0.15)


def test_one_there_and_back_is_not_recurrent():
    assert measure_recurrence(make(pos=there_and_back(0.1, 1)))[0] == 0


def test_there_back_there_is_not_recurrent():
    assert measure_recurrence(make(pos=there_and_back(0.06, 1.5)))[0] == 0


def test_press_then_retract_after_an_approach_is_not_recurrent():
    s = np.concatenate([np.linspace(0.2, 0.0, 80), np.zeros(40), np.linspace(0.0, 0.2, 80)])
    assert measure_recurrence(make(pos=np.outer(s, Z)))[0] == 0


def test_pick_then_place_is_not_recurrent():
    legs = [((0, 0, 0.1), (0, 0, 0)), ((0, 0, 0), (0, 0, 0.1)), ((0, 0, 0.1), (0.3, 0, 0.1))]
    legs += [((0.3, 0, 0.1), (0.3, 0, 0)), ((0.3, 0, 0), (0.3, 0, 0.1))]
    pos = np.concatenate([np.linspace(a, b, 40) for a, b in legs])
    assert measure_recurrence(make(pos=pos))[0] == 0
    assert measure_prismatic(make(pos=pos))[0] == 2


def test_stirring_circles_after_an_approach_are_recurrent():
    approach = np.linspace((0.05, 0, 0.3), (0.05, 0, 0), 60)
    pos = np.concatenate([approach, circle(0.05, 3, n=140)])
    assert measure_recurrence(make(pos=pos))[0] == 1


def test_shaking_rotation_is_recurrent():
    quat = about(X, 0.5 * np.sin(2 * np.pi * 3 * phase()))
    index, ev = measure_recurrence(make(quat=quat))
    assert index == 1 and ev["rotation_cycles"] >= 2.5


@pytest.mark.parametrize("dt", [0.002, 0.02, 0.05])
def test_recurrence_survives_jitter_at_any_control_rate(dt):
    n = int(round(4.0 / dt))
    rng = np.random.default_rng(2)
    jitter = rng.normal(0, 0.002, (n, 3))

    def recurrent(pos):
        return measure_recurrence(make(pos=pos + jitter, n=n, dt=dt))[0]

    assert recurrent(there_and_back(0.05, 2, n=n)) == 1
    assert recurrent(there_and_back(0.05, 1, n=n)) == 0
    assert recurrent(there_and_back(0.05, 1.5, n=n)) == 0
    assert recurrent(np.zeros((n, 3))) == 0


@pytest.mark.parametrize("seed", range(5))
def test_a_shake_under_heavy_jitter_is_recurrent_and_a_stroke_is_not(seed):
    rng = np.random.default_rng(seed)
    jitter = rng.normal(0, 0.005, (N, 3))
    index, ev = measure_recurrence(make(pos=there_and_back(0.1, 2) + jitter))
    assert index == 1 and ev["translation_swing_m"] >= 0.01
    assert measure_recurrence(make(pos=there_and_back(0.1, 1) + jitter))[0] == 0


@pytest.mark.parametrize("dt", [0.1, 0.05, 0.02])
def test_jitter_alone_is_never_a_repetition(dt):
    """1 mm white jitter: twelve times the hand's sample-to-sample jitter in the kitchen (0.08 mm
    at most, second differences of a hand squeezing dough; 0.003 mm holding a cup still)."""
    n = int(round(4.0 / dt))
    for seed in range(20):
        jitter = np.random.default_rng(seed).normal(0, 0.001, (n, 3))
        assert measure_recurrence(make(pos=jitter, n=n, dt=dt))[0] == 0, seed


def test_a_hand_wobbling_on_a_handle_is_not_recurrent():
    quat = about(X, 0.07 * np.sin(2 * np.pi * 3 * phase()))
    assert measure_recurrence(make(quat=quat))[0] == 0


def test_noisy_still_hand_is_not_recurrent():
    rng = np.random.default_rng(1)
    assert measure_recurrence(make(pos=rng.normal(0, 0.001, (N, 3))))[0] == 0


# --- passive --------------------------------------------------------------------------------------


def test_still_object_is_passive_0():
    assert measure_passive(make(pos=circle(0.1, 1)))[0] == 0


def test_carried_cup_is_passive_0():
    hand = line(0.3) + there_and_back(0.1, 1, axis=Z)
    quat = about(Y, 0.6 * phase())
    offset = np.array([0.0, 0.0, -0.05])
    cup = hand + np.array([_rotate(q, offset) for q in quat])
    index, ev = measure_passive(make(pos=hand, quat=quat, ppos=cup, pquat=quat))
    assert index == 0 and ev["world_motion_m"] > 0.3


def test_pushed_box_moving_with_the_hand_is_passive_0():
    hand = line(0.2)
    box = hand + np.array([0.05, 0, 0])
    assert measure_passive(make(pos=hand, ppos=box, contact=np.ones(N, bool)))[0] == 0


def test_door_turning_under_a_hand_that_does_not_rotate_is_passive_1():
    angle = np.pi / 2 * phase()
    radius, half_width = 0.4, 0.2
    hand = np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(N)], axis=1)
    leaf = hand * half_width / radius
    index, ev = measure_passive(make(pos=hand, ppos=leaf, pquat=about(Z, angle)))
    assert index == 1 and ev["own_fraction"] > 0.5


def test_knob_turned_by_a_pushing_finger_is_passive_1():
    angle = np.pi / 2 * phase()
    finger = np.stack([0.03 * np.cos(angle), 0.03 * np.sin(angle), np.zeros(N)], axis=1)
    knob = np.zeros((N, 3))
    assert measure_passive(make(pos=finger, ppos=knob, pquat=about(Z, angle)))[0] == 1


def test_button_springing_back_after_the_press_is_passive_1():
    stroke = 0.012
    press = np.concatenate([np.linspace(0, stroke, 60), np.full(40, stroke), np.zeros(100)])
    finger = np.outer(np.concatenate([press[:100], np.linspace(stroke, -0.05, 100)]), -Z)
    button = np.outer(press, -Z) + [0, 0, -0.01]
    index, ev = measure_passive(make(pos=finger, ppos=button))
    assert index == 1


def test_a_ringing_soft_body_is_passive_0():
    ring = np.outer(0.0015 * (-1.0) ** np.arange(N) * np.exp(-np.arange(N) / 80), Y)
    index, ev = measure_passive(make(ppos=ring + [0.1, 0, 0], deformation=np.full(N, 0.1)))
    assert index == 0 and ev["own_motion_m"] == 0.0


def test_a_squeezed_body_whose_centre_sinks_with_its_shape_is_passive_0():
    squeeze = np.concatenate([np.linspace(0, 0.4, 60), np.full(80, 0.4), np.linspace(0.4, 0, 60)])
    centre = np.outer(-0.5 * 0.054 * squeeze, Z) + [0.1, 0, 0]
    traj = make(ppos=centre, deformation=squeeze, contact=np.ones(N, bool))
    assert measure_passive(traj)[0] == 0
    traj.deformation = np.zeros(N)
    assert measure_passive(traj)[0] == 1


def test_severed_piece_falling_away_is_passive_1():
    knife = there_and_back(0.05, 1, axis=-Z)
    piece = np.tile([0.02, 0, -0.03], (N, 1))
    piece[120:] += np.outer(np.linspace(0, 0.1, 80), X)
    assert measure_passive(make(pos=knife, ppos=piece))[0] == 1


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v rotated by unit quaternion q, through its rotation matrix."""
    w, x, y, z = q
    m = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return m @ v


# --- interaction ----------------------------------------------------------------------------------


def test_no_contact_is_000():
    assert measure_interaction(make(penetration=np.full(N, 0.02)))[0] == 0


def test_a_single_glancing_sample_is_no_contact():
    assert measure_interaction(make(contact=contact_window(50, 51)))[0] == 0


def test_a_brief_press_in_a_down_and_up_motion_is_discontinuous():
    index, ev = measure_interaction(make(pos=down_and_up(), contact=contact_window(95, 106)))
    assert index == 1 and not ev["continuous"]
    assert ev["longest_run_steps"] == 11 and ev["after_contact_steps"] > 5 * 11


def test_the_same_motion_holding_contact_for_most_of_it_is_continuous():
    index, ev = measure_interaction(make(pos=down_and_up(), contact=contact_window(20, 180)))
    assert index == 2 and ev["longest_run_steps"] == 160


def test_a_still_hand_that_holds_contact_while_it_acts_is_continuous():
    """Squeezing in hand: the hand does not move, so the manipulation is the contact itself."""
    index, ev = measure_interaction(make(contact=contact_window(80, 120)))
    assert index == 2 and ev["after_contact_steps"] == 40


def test_many_short_taps_are_discontinuous():
    contact = np.zeros(N, bool)
    for k in range(4):
        contact[40 + k :: 6] = True
    assert measure_interaction(make(contact=contact))[0] == 1


def test_held_contact_is_continuous():
    index, ev = measure_interaction(make(contact=contact_window(30, N)))
    assert index == 2 and ev["longest_run_fraction"] == 1.0


def test_a_glance_before_a_held_contact_does_not_start_the_manipulation():
    contact = contact_window(120, N)
    contact[10] = True
    index, ev = measure_interaction(make(contact=contact))
    assert index == 2 and ev["after_contact_steps"] == N - 120


def test_held_contact_with_one_sample_dropouts_is_continuous():
    contact = contact_window(30, N)
    contact[60::25] = False
    assert measure_interaction(make(contact=contact))[0] == 2


def test_penetration_beyond_threshold_is_soft():
    pen = np.where(contact_window(30, N), 0.015, 0.0)
    index, ev = measure_interaction(make(contact=contact_window(30, N), penetration=pen))
    assert index == 4 and ev["soft_by"] == ["penetration"]


def test_one_millimetre_penetration_is_rigid():
    pen = np.where(contact_window(30, N), 0.001, 0.0)
    assert measure_interaction(make(contact=contact_window(30, N), penetration=pen))[0] == 2


def test_a_one_sample_penetration_spike_is_rigid():
    pen = np.where(contact_window(30, N), 0.0005, 0.0)
    pen[31] = 0.009
    index, ev = measure_interaction(make(contact=contact_window(30, N), penetration=pen))
    assert index == 2 and ev["peak_penetration_m"] == 0.009


def test_pieces_going_from_one_to_two_is_soft():
    pieces = np.where(np.arange(N) < 120, 1, 2).astype(np.int32)
    index, ev = measure_interaction(make(contact=contact_window(60, 190), pieces=pieces))
    assert ev["soft_by"] == ["pieces"] and index == 4


def test_deformation_is_soft():
    deformation = np.where(contact_window(95, 105), 0.3, 0.0)
    traj = make(pos=down_and_up(), contact=contact_window(95, 105), deformation=deformation)
    index, ev = measure_interaction(traj)
    assert index == 3 and ev["soft_by"] == ["deformation"]


# --- the whole code, and all 180 ----------------------------------------------------------------


def build(code: MotionCode) -> Trajectory:
    """A synthetic trajectory that executes ``code``, composed from one builder per component."""
    inter, rec, pris, rev, passive = code.components
    cyc = rec == 1
    if pris == 0:
        pos = there_and_back(0.008, 3) if cyc and rev == 0 else np.zeros((N, 3))
    elif pris == 1:
        pos = there_and_back(0.08, 3, axis=Y) if cyc else line(0.2, axis=Y)
    else:
        pos = circle(0.05, 3) if cyc else circle(0.08, 0.5)
    if rev == 0:
        quat = np.tile(IDENTITY, (N, 1))
    elif rev == 1:
        quat = about(Z, 0.5 * np.sin(2 * np.pi * 3 * phase())) if cyc else about(Z, 2 * phase())
    else:
        quat = wrist_circles(0.5, 3) if cyc else two_axis_turn(1.0)
    pquat = about(X, 1.5 * phase()) if passive else None
    contact = None
    if inter:
        contact = contact_window(0, N) if inter in (2, 4) else taps([0, 98, N - 3])
    soft = inter in (3, 4)
    penetration = np.where(contact, 0.02 if soft else 0.001, 0.0) if contact is not None else None
    return make(pos=pos, quat=quat, pquat=pquat, contact=contact, penetration=penetration)


@pytest.mark.parametrize("code", MotionCode.all(), ids=str)
def test_every_code_is_measured_from_a_trajectory_that_executes_it(code):
    measured, evidence = measure_code(build(code))
    assert measured == code, format_evidence(evidence)


def test_table_ii_examples():
    flip = make(pos=line(0.1, axis=Z), quat=about(Y, np.pi * phase()), contact=np.ones(N, bool))
    flip.passive_pos = flip.active_pos + [_rotate(q, [0.05, 0, 0]) for q in flip.active_quat]
    flip.passive_quat = flip.active_quat
    assert code_of(flip) == "101-0-01-01-0"
    assert code_of(make(quat=about(X, 2 * phase()))) == "000-0-00-01-0"


def test_evidence_is_json_and_says_what_it_measured():
    contact = contact_window(20, 180)
    traj = make(pos=down_and_up(), contact=contact, penetration=np.where(contact, 0.02, 0.0))
    code, evidence = measure_code(traj)
    back = json.loads(json.dumps(evidence))
    assert back["interaction"]["contact_steps"] == 160
    # the phase ends one sample before the last contact sample, whose pose follows its contact
    assert back["phase"]["contact"] == [20, 180] and back["phase"]["phase"] == [20, 179]
    assert back["interaction"]["max_penetration_m"] == pytest.approx(0.02)
    printed = format_evidence(evidence)
    assert "soft by penetration" in printed and "samples 20..179" in printed
    assert len(printed.splitlines()) == 7


def test_code_reward_is_one_minus_hamming_over_nine():
    assert code_reward("101-0-01-01-0", "101-0-01-01-0") == 1.0
    assert code_reward("101-0-01-01-0", "101-0-01-00-0") == pytest.approx(8 / 9)
    assert code_reward(MotionCode.parse("000-0-00-00-0"), "111-1-11-11-1") == 0.0


# --- bad input ------------------------------------------------------------------------------------


def test_empty_trajectory_is_rejected():
    with pytest.raises(InvalidTrajectory, match="empty"):
        measure_code(make(n=0))


def test_nan_pose_is_rejected_naming_field_and_sample():
    pos = np.zeros((N, 3))
    pos[17, 1] = np.nan
    with pytest.raises(InvalidTrajectory, match="active_pos.*sample 17"):
        measure_code(make(pos=pos))


def test_non_unit_quaternion_is_rejected():
    quat = np.tile(IDENTITY, (N, 1))
    quat[5] = [1.0, 0.2, 0.0, 0.0]
    with pytest.raises(InvalidTrajectory, match="passive_quat.*sample 5.*unit"):
        measure_code(make(pquat=quat))


def test_negative_penetration_is_rejected():
    with pytest.raises(InvalidTrajectory, match="penetration.*negative"):
        measure_code(make(penetration=np.full(N, -0.001)))


def test_zero_pieces_is_rejected():
    with pytest.raises(InvalidTrajectory, match="pieces"):
        measure_code(make(pieces=np.zeros(N, np.int32)))


def test_invalid_trajectory_is_a_value_error():
    assert issubclass(InvalidTrajectory, ValueError)


def test_single_sample_gives_a_code():
    assert code_of(make(n=1)) == "000-0-00-00-0"


# --- physically natural motions and the codes the definitions give -------------------------------


def test_a_straight_drawer_pull_is_one_axis_and_the_drawer_moves_on_its_slide():
    """The hand holds the handle and pulls 15 cm straight out; the drawer runs on its slide, so
    the hand's path during contact is one axis and the drawer moves on a joint of its own."""
    n = 100
    pull = 0.15 * np.clip((np.arange(n) - 20) / 60, 0, 1)
    hand = np.outer(-pull, X) + np.outer(0.002 * np.sin(np.arange(n)), Y)  # 2 mm wobble
    drawer = hand + [0.05, 0.0, -0.02]
    traj = Trajectory(
        dt=0.04, active_pos=hand, active_quat=np.tile(IDENTITY, (n, 1)),
        passive_pos=drawer, passive_quat=np.tile(IDENTITY, (n, 1)),
        contact=(np.arange(n) >= 10) & (np.arange(n) < 90), penetration=np.zeros(n),
        deformation=np.zeros(n), pieces=np.ones(n, np.int32),
        joint_pos=-pull, joint_vel=np.gradient(-pull, 0.04), joint_kind="slide",
    )  # fmt: skip
    code, ev = measure_code(traj)
    assert str(code) == "101-0-01-00-1", format_evidence(ev)
    assert ev["prismatic"]["extents_m"][1] < 0.005 and ev["passive"]["by"] == "joint slide"


def test_a_180_degree_flip_with_a_turner_is_101_0_01_01_0():
    """The paper's example: the turner slides under the patty (contact), lifts it 6 cm and turns
    it over about one horizontal axis; the patty rides the blade until it falls off at the end."""
    n = 120
    t = np.clip((np.arange(n) - 10) / 90, 0, 1)
    hand = np.outer(0.06 * np.sin(np.pi * t), Z)
    quat = about(Y, np.pi * t)
    patty = hand + np.array([_rotate(q, [0.12, 0, 0.01]) for q in quat])
    contact = np.arange(n) < 105
    patty[105:] = patty[104] + np.outer(np.linspace(0, 0.05, 15), -Z)  # falls onto the pan
    traj = make(pos=hand, quat=quat, ppos=patty, pquat=quat, contact=contact, n=n)
    assert code_of(traj) == "101-0-01-01-0"


@pytest.mark.parametrize(("turns", "cyclical"), [(1, "0"), (2, "1"), (4, "1")])
def test_a_stir_in_the_bowl_is_cyclical_from_two_turns(turns, cyclical):
    """The spoon goes round the bowl's contents ``turns`` times, 2 cm deep (soft, continuous)."""
    n = 50 * turns
    a = np.linspace(0, 2 * np.pi * turns, n)
    spoon = 0.04 * np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)
    traj = make(pos=spoon, contact=np.ones(n, bool), penetration=np.full(n, 0.02), n=n)
    assert code_of(traj) == f"111-{cyclical}-11-00-0"


def test_measure_code_gives_each_component_the_phase_it_would_find_alone():
    """measure_code finds the manipulation phase once and hands it to the five components; each
    component's evidence must be what it measures on its own (finding the phase itself), on a
    record whose phase is neither the whole record nor its motion: rest, an approach, a contact
    carrying and turning the object, a retreat, rest."""
    n = 160
    t = np.clip((np.arange(n) - 20) / 110, 0, 1)
    hand = np.outer(0.05 * np.sin(np.pi * t), Z) + np.outer(0.2 * t, X)
    quat = about(Y, 0.8 * np.sin(2 * np.pi * t))
    contact = (np.arange(n) >= 40) & (np.arange(n) < 120)
    cup = np.where(contact[:, None], hand + [0.02, 0, 0], np.nan)
    cup[:40], cup[120:] = cup[40], cup[119]
    traj = make(pos=hand, quat=quat, ppos=cup, contact=contact, n=n)
    _, evidence = measure_code(traj)
    assert evidence["phase"]["phase"] == [40, 119]
    alone = (measure_interaction, measure_recurrence, measure_prismatic, measure_revolute,
             measure_passive)  # fmt: skip
    for name, measure in zip(COMPONENTS, alone, strict=True):
        _, ev = measure(traj)
        assert {"value": evidence[name]["value"], **ev} == evidence[name], name


def test_the_axes_margin_is_how_far_every_extent_can_move_before_the_count_changes() -> None:
    lo, frac = PRISMATIC_MIN_EXTENT, PRISMATIC_MIN_FRACTION
    # 20 cm, 2 cm, 1 mm: thresholds 1 cm, then 15% of 20 cm = 3 cm; the 2 cm axis is nearest.
    assert axes_margin(np.array([0.2, 0.02, 0.001]), lo, frac) == pytest.approx(np.log(1.5))
    assert axes_margin(np.array([]), lo, frac) == float("inf")
    assert axes_margin(np.zeros(3), lo, frac) == float("inf")  # still: 0 axes, nothing near
    rng = np.random.default_rng(0)
    changed = 0
    for _ in range(2000):
        extents = np.sort(np.exp(rng.uniform(np.log(1e-4), np.log(0.5), 3)))[::-1]
        m = axes_margin(extents, lo, frac)
        axes = _count_axes(extents, lo, frac)
        inside = np.sort(extents * np.exp(rng.uniform(-0.49, 0.49, 3) * m))[::-1]
        assert _count_axes(inside, lo, frac) == axes, (extents, inside)
        beyond = np.sort(extents * np.exp(rng.choice([-1.02, 1.02], 3) * m))[::-1]
        changed += _count_axes(beyond, lo, frac) != axes
    assert changed > 100, "moves past the margin must change the count for some extents"
