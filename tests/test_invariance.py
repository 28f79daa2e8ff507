"""Properties of the labeller: what does not matter leaves the code alone, what does flips it.

Invariances (docs/labeller.md): the measured code does not change when a record is padded with
rest before or after, when the same motion is done slower or faster (resampled), or when it is
done elsewhere in the kitchen facing another way (rotated about the vertical, translated). They
are checked on episodes recorded from the simulator here (a few real tasks, one per kind of
motion) and on synthetic trajectories. Each component then flips under the smallest physical
change that should flip it, on both sides of its threshold.

The transformations are written here, independently of the labeller's own helpers.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_labeller import qmul

from mcenv import labeller as L
from mcenv.labeller import measure_code
from mcenv.trajectory import Trajectory

RECORDED_TASKS = (
    "pour",
    "press",
    "open_door",
    "close_drawer",
    "pick_place",
    "shake_prismatic",
    "stir",
    "cut",
    "squeeze",
    "turn_knob",
    "dry_hands",
)
"""One task per kind of motion: non-contact, a brief press, an articulated hinge and slide, a
carry, a shake, a stir in a fluid, a cut, a flex squeeze, a knob pinched and turned on its
hinge, a soft rub back and forth that drags a free object to and fro."""

SEEDS = {"press": 2}
"""Seed per task (1 otherwise). Seed 1 of press presses twice and its longest contact is 0.50 of
the manipulation, exactly CONTINUOUS_MIN_FRACTION: the same kind of script-at-threshold case."""

PER_STEP = ("contact", "penetration", "deformation", "pieces", "force", "joint_pos", "joint_vel")


@functools.cache
def recorded(task: str) -> Trajectory:
    """The trajectory of one scripted episode of ``task``, recorded once per session."""
    from mcenv.demos import run_episode
    from mcenv.env import MotionCodeKitchenEnv

    env = MotionCodeKitchenEnv()
    try:
        run_episode(env, task, SEEDS.get(task, 1), variant=0)
        return env.trajectory()
    finally:
        env.close()


def code(traj: Trajectory) -> str:
    return str(measure_code(traj)[0])


def rebuild(traj: Trajectory, **arrays: np.ndarray) -> Trajectory:
    """A copy of ``traj`` with some per-sample arrays replaced (all must keep one length)."""
    fields = {
        name: np.asarray(getattr(traj, name))
        for name in ("active_pos", "active_quat", "passive_pos", "passive_quat", *PER_STEP)
    }
    fields["touched"] = np.asarray(traj.touched)
    fields.update(arrays)
    return Trajectory(
        dt=traj.dt,
        active_name=traj.active_name,
        passive_name=traj.passive_name,
        joint_kind=traj.joint_kind,
        touched_names=traj.touched_names,
        **fields,
    )


def pad(traj: Trajectory, before: int, after: int) -> Trajectory:
    """Rest added: the first sample held ``before`` times, the last ``after`` times (the hand
    still where it was, touching what it touched)."""
    n = len(traj)
    idx = np.concatenate([np.zeros(before, int), np.arange(n), np.full(after, n - 1)])
    return _take(traj, idx)


def _take(traj: Trajectory, idx: np.ndarray) -> Trajectory:
    names = ("active_pos", "active_quat", "passive_pos", "passive_quat", *PER_STEP, "touched")
    return rebuild(traj, **{n: np.asarray(getattr(traj, n))[idx] for n in names})


def _nlerp(q: np.ndarray, lo: np.ndarray, hi: np.ndarray, w: np.ndarray) -> np.ndarray:
    a, b = q[lo], q[hi].copy()
    b[np.sum(a * b, axis=1) < 0] *= -1
    out = (1 - w)[:, None] * a + w[:, None] * b
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def time_scale(traj: Trajectory, factor: float) -> Trajectory:
    """The same motion taking ``factor`` times as long, sampled at the same dt: poses and levels
    interpolated, contact and depth taken over the time each new sample stands for (as the
    simulator does over its physics steps)."""
    n = len(traj)
    m = max(int(round((n - 1) * factor)) + 1, 2)
    u = np.linspace(0.0, n - 1, m)
    lo = np.floor(u).astype(int)
    hi = np.minimum(lo + 1, n - 1)
    w = u - lo
    step = (n - 1) / (m - 1)
    # Like the simulator, a sample's contact and depth cover the time since the sample before:
    # original sample k covers (k - 1, k]; new sample j covers (u_j - step, u_j].
    first = np.clip(np.floor(u - step + 1e-9).astype(int) + 1, 0, n - 1)
    last = np.clip(np.ceil(u - 1e-9).astype(int), 0, n - 1)
    last = np.maximum(last, first)

    def over(values: np.ndarray, reduce) -> np.ndarray:
        windows = zip(first, last, strict=True)
        return np.array([reduce(values[a : b + 1], axis=0) for a, b in windows])

    def lin(values: np.ndarray) -> np.ndarray:
        values = np.asarray(values, float)
        return values[lo] + (values[hi] - values[lo]) * (w if values.ndim == 1 else w[:, None])

    nearest = np.rint(u).astype(int)
    return rebuild(
        traj,
        active_pos=lin(traj.active_pos),
        active_quat=_nlerp(np.asarray(traj.active_quat, float), lo, hi, w),
        passive_pos=lin(traj.passive_pos),
        passive_quat=_nlerp(np.asarray(traj.passive_quat, float), lo, hi, w),
        contact=over(np.asarray(traj.contact), np.any),
        penetration=over(np.asarray(traj.penetration, float), np.max),
        deformation=lin(traj.deformation),
        pieces=np.asarray(traj.pieces)[nearest],
        force=lin(traj.force),
        joint_pos=lin(traj.joint_pos),
        joint_vel=lin(traj.joint_vel) / factor,
        touched=np.asarray(traj.touched)[nearest],
    )


def rigid(traj: Trajectory, yaw: float, offset: np.ndarray) -> Trajectory:
    """The record turned by ``yaw`` about the vertical through the origin, then moved by
    ``offset``: the same manipulation elsewhere in the kitchen, facing another way."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    qz = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])

    def turn(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, float)
        return qmul(np.broadcast_to(qz, q.shape), q)

    return rebuild(
        traj,
        active_pos=np.asarray(traj.active_pos) @ rot.T + offset,
        active_quat=turn(traj.active_quat),
        passive_pos=np.asarray(traj.passive_pos) @ rot.T + offset,
        passive_quat=turn(traj.passive_quat),
    )


# --- synthetic motions ---------------------------------------------------------------------------

DT = 0.04
X, Y, Z = np.eye(3)


def synthetic(
    n: int = 100,
    path: np.ndarray | None = None,
    angle: np.ndarray | None = None,
    contact: np.ndarray | None = None,
    penetration: float = 0.0,
    joint: np.ndarray | None = None,
) -> Trajectory:
    """A hand at the origin above an object 5 cm below, with the given path (n, 3), rotation
    angle about z (n,), contact mask, depth held during contact and slide joint value."""
    path = np.zeros((n, 3)) if path is None else path
    angle = np.zeros(n) if angle is None else angle
    contact = np.zeros(n, bool) if contact is None else contact
    quat = np.stack([np.cos(angle / 2), 0 * angle, 0 * angle, np.sin(angle / 2)], axis=1)
    return Trajectory(
        dt=DT,
        active_pos=path,
        active_quat=quat,
        passive_pos=np.tile([0.0, 0.0, -0.05], (n, 1)) + np.outer(0 if joint is None else joint, X),
        passive_quat=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
        contact=contact,
        penetration=np.where(contact, penetration, 0.0),
        deformation=np.zeros(n),
        pieces=np.ones(n, np.int32),
        force=np.where(contact, 2.0, 0.0),
        joint_pos=np.zeros(n) if joint is None else joint,
        joint_vel=np.zeros(n),
        joint_kind="" if joint is None else "slide",
    )


def circles(n: int, turns: float) -> np.ndarray:
    """A unit circle in the horizontal plane, gone round ``turns`` times."""
    a = np.linspace(0, 2 * np.pi * turns, n)
    return np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)


def ramp(n: int, a: int, b: int) -> np.ndarray:
    """0 before sample a, 1 after b, a smooth rise between."""
    t = np.clip((np.arange(n) - a) / max(b - a, 1), 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * t)


def stroke(n: int, length: float, axis=X, a: int = 20, b: int = 80) -> np.ndarray:
    return np.outer(length * ramp(n, a, b), axis)


SYNTHETIC = {
    "pour": lambda: synthetic(angle=1.6 * ramp(100, 20, 80)),
    "slide": lambda: synthetic(path=stroke(100, 0.2), contact=np.arange(100) >= 15),
    "press": lambda: synthetic(
        path=np.outer(0.05 * np.sin(np.pi * ramp(100, 10, 90)), -Z),
        contact=(np.arange(100) >= 45) & (np.arange(100) < 55),
    ),
    "stir": lambda: synthetic(
        path=0.04 * circles(100, 3),
        contact=np.ones(100, bool),
        penetration=0.02,
    ),
    # A small stir in place (8 mm, just over the 6 mm swing) after pressing 6 mm in, as recorded
    # in a composed 111-1-00-00-0: rest padded before it once tilted the cycle count's axes.
    "vibrate": lambda: synthetic(
        path=np.outer(0.006 * ramp(100, 0, 6), -Z)
        + np.outer(-0.004 * ramp(100, 0, 8) * np.cos(2 * np.pi * 3 * ramp(100, 20, 90)), X),
        contact=np.ones(100, bool),
        penetration=0.02,
    ),
    "drawer": lambda: synthetic(
        path=stroke(100, -0.15),
        contact=(np.arange(100) >= 10) & (np.arange(100) < 90),
        joint=-0.15 * ramp(100, 20, 80),
    ),
}


def all_cases() -> list[tuple[str, str]]:
    return [("recorded", t) for t in RECORDED_TASKS] + [("synthetic", s) for s in SYNTHETIC]


def case(kind: str, name: str) -> Trajectory:
    return recorded(name) if kind == "recorded" else SYNTHETIC[name]()


PROPERTY = settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize(("kind", "name"), all_cases())
@PROPERTY
@given(before=st.integers(0, 75), after=st.integers(0, 75))
def test_rest_before_or_after_does_not_change_the_code(kind, name, before, after):
    traj = case(kind, name)
    assert code(pad(traj, before, after)) == code(traj)


def test_rest_before_a_small_stir_in_place_leaves_it_cyclical():
    """Every pad from 0 to 75 samples, not a sample of them: the cycle count along the samples'
    axes lost this stir (0.5 cycles) for a band of pads that random draws can miss."""
    traj = SYNTHETIC["vibrate"]()
    assert code(traj) == "111-1-00-00-0"
    assert all(code(pad(traj, before, 0)) == code(traj) for before in range(0, 76, 3))


@pytest.mark.parametrize(("kind", "name"), all_cases())
@PROPERTY
@given(factor=st.floats(0.5, 2.0))
def test_the_same_motion_slower_or_faster_has_the_same_code(kind, name, factor):
    traj = case(kind, name)
    assert code(time_scale(traj, factor)) == code(traj)


@pytest.mark.parametrize(("kind", "name"), all_cases())
@PROPERTY
# No subnormal draws: a library loaded earlier in the test process can set flush-to-zero, under
# which hypothesis refuses ranges that span zero with subnormals allowed.
@given(
    yaw=st.floats(-np.pi, np.pi, allow_subnormal=False),
    offset=st.tuples(*(st.floats(-r, r, allow_subnormal=False) for r in (2, 2, 0.5))),
)
def test_turned_about_the_vertical_and_moved_it_has_the_same_code(kind, name, yaw, offset):
    traj = case(kind, name)
    assert code(rigid(traj, yaw, np.asarray(offset))) == code(traj)


def test_the_recorded_episodes_cover_every_component_value_they_should():
    """The fixture is not trivial: its codes differ in every component."""
    codes = [measure_code(recorded(t))[0].components for t in RECORDED_TASKS]
    for i in range(5):
        assert len({c[i] for c in codes}) >= 2, f"component {i} is the same in every episode"


# --- each component flips under the smallest change that should flip it ---------------------------

MARGIN = st.floats(0.1, 0.5)
"""How far each side of a threshold the two motions of a flip test lie (a fraction of it)."""


@PROPERTY
@given(length=st.integers(2, 40), start=st.integers(5, 55))
def test_contact_flips_when_the_object_is_just_out_of_reach(length, start):
    contact = np.zeros(100, bool)
    contact[start : start + length] = True
    path = stroke(100, 0.1)
    assert code(synthetic(path=path, contact=contact))[0] == "1"
    assert code(synthetic(path=path, contact=np.zeros(100, bool)))[:3] == "000"


@PROPERTY
@given(margin=MARGIN)
def test_engagement_flips_when_the_tool_goes_in_deeper_than_rigid_contact(margin):
    path, contact = stroke(100, 0.1), np.arange(100) >= 10
    shallow = synthetic(path=path, contact=contact, penetration=L.SOFT_PENETRATION * (1 - margin))
    deep = synthetic(path=path, contact=contact, penetration=L.SOFT_PENETRATION * (1 + margin))
    assert code(shallow)[:2] == "10" and code(deep)[:2] == "11"


@PROPERTY
@given(margin=MARGIN, start=st.integers(0, 30))
def test_duration_flips_when_contact_holds_past_half_of_the_manipulation(margin, start):
    n = 100
    span = n - start
    path = stroke(n, 0.1, a=start, b=n - 1)

    def held(fraction: float) -> str:
        contact = np.zeros(n, bool)
        contact[start : start + int(round(fraction * span))] = True
        return code(synthetic(path=path, contact=contact))[:3]

    assert held(L.CONTINUOUS_MIN_FRACTION * (1 - margin)) == "100"
    assert held(min(L.CONTINUOUS_MIN_FRACTION * (1 + margin), 1.0)) == "101"


@PROPERTY
@given(amplitude=st.floats(0.03, 0.1))
def test_recurrence_flips_from_one_to_two_back_and_forth_cycles(amplitude):
    n = 120

    def shake(cycles: int) -> str:
        s = amplitude * 0.5 * (1 - np.cos(2 * np.pi * cycles * np.linspace(0, 1, n)))
        return code(synthetic(n=n, path=np.outer(s, X), contact=np.ones(n, bool)))

    assert shake(1)[4] == "0" and shake(2)[4] == "1" and shake(3)[4] == "1"


@PROPERTY
@given(margin=MARGIN)
def test_prismatic_flips_when_a_stroke_grows_past_the_smallest_translation(margin):
    contact = np.ones(100, bool)
    short = synthetic(path=stroke(100, L.PRISMATIC_MIN_EXTENT * (1 - margin)), contact=contact)
    long = synthetic(path=stroke(100, L.PRISMATIC_MIN_EXTENT * (1 + margin)), contact=contact)
    assert code(short)[6:8] == "00" and code(long)[6:8] == "01"


@PROPERTY
@given(margin=MARGIN, length=st.floats(0.15, 0.4))
def test_prismatic_flips_to_many_when_a_sideways_move_grows_past_its_share(margin, length):
    contact = np.ones(100, bool)

    def with_side(fraction: float) -> str:
        path = stroke(100, length, a=20, b=60) + stroke(100, fraction * length, axis=Z, a=60, b=80)
        return code(synthetic(path=path, contact=contact))[6:8]

    assert with_side(L.PRISMATIC_MIN_FRACTION * (1 - margin)) == "01"
    assert with_side(max(L.PRISMATIC_MIN_FRACTION * (1 + margin), 0.02 / length * 1.1)) == "11"


@PROPERTY
@given(margin=MARGIN)
def test_revolute_flips_when_a_turn_grows_past_the_wobble_of_a_grasp(margin):
    contact, turn = np.ones(100, bool), ramp(100, 20, 80)
    small = synthetic(angle=L.REVOLUTE_MIN_EXTENT * (1 - margin) * turn, contact=contact)
    large = synthetic(angle=L.REVOLUTE_MIN_EXTENT * (1 + margin) * turn, contact=contact)
    assert code(small)[9:11] == "00" and code(large)[9:11] == "01"


@PROPERTY
@given(margin=MARGIN)
def test_passive_flips_when_a_jointed_part_travels_past_contact_compliance(margin):
    """A finger on a slide part: the part yielding less than PASSIVE_MIN_OWN is not motion of its
    own; travelling more is. (The finger stays in contact and still: nothing else changes.)"""
    contact = np.ones(100, bool)

    def travel(metres: float) -> str:
        return code(synthetic(contact=contact, joint=metres * ramp(100, 20, 80)))[-1]

    assert travel(L.PASSIVE_MIN_OWN * (1 - margin)) == "0"
    assert travel(L.PASSIVE_MIN_OWN * (1 + margin) + L.PASSIVE_STEP) == "1"


def test_passive_counts_only_during_the_manipulation_phase():
    """An object that rolls away after the hand has let go (after the last contact) does not move
    during the manipulation; the same roll while the hand still touches it does."""
    n = 100
    path = stroke(n, 0.1, a=10, b=50)
    roll = np.zeros((n, 3))
    roll[60:] = np.outer(np.linspace(0, 0.1, 40), Y)
    base = synthetic(path=path, contact=np.arange(n) < 55)
    late = rebuild(base, passive_pos=base.passive_pos + roll)
    during = rebuild(late, contact=np.ones(n, bool))
    assert code(late)[-1] == "0" and code(during)[-1] == "1"
