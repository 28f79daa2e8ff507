"""Measure the motion code of an executed trajectory from physics, never from a declared label.

The definitions (docs/labeller.md has them at length, with the paper's flip example):

- **Manipulation phase.** From the first to the last moment the active unit acts on the passive
  object: its first and last contact (a run of MIN_CONTACT_STEPS samples; a lone glancing sample
  does not open or close it; the last contact sample's pose, taken after the time its contact
  covers, is left out). For a non-contact motion (a pour) it is the time the active unit
  moves with respect to the passive object: from the last sample still within REST_DISTANCE of
  its starting pose (in the world or relative to the passive object) to the first sample within
  REST_DISTANCE of its final pose. Approach, retreat and rest before or after do not belong to it.
  (docs/labeller.md defines each component at length.)
- **Interaction.** Contact: the active unit touches the passive object (the contact list, or an
  overlap with an object whose declared material admits it) on at least MIN_CONTACT_STEPS
  samples. Soft: while in contact the passive (or active) object changes shape by more than
  SOFT_DEFORMATION or admits the active unit deeper than SOFT_PENETRATION (each held on
  SOFT_HOLD_FRACTION of the contact samples), or it comes apart into more pieces. Continuous:
  contact, once made, holds for most of the manipulation: the longest unbroken contact covers
  more than CONTINUOUS_MIN_FRACTION of the time from the first contact to the end of the
  manipulation (its last motion or contact; rest after it does not count), so a press or a tap
  followed by the retreat is brief and a dab-lift-dab is broken.
- **Recurrence.** The active unit's path during the phase repeats: along some principal axis of
  its translation or rotation path, swings that return to the same place add up to at least
  CYCLICAL_MIN_CYCLES cycles.
- **Prismatic / revolute DOF.** The number of principal axes of the active unit's translation /
  rotation-vector path during the phase whose extent is significant (absolute and relative to
  the largest). Axes come from the path weighted by arc length, so how long the hand dwells at a
  point (rest, slower motion) does not tilt them.
- **Passive motion.** During the phase the passive object moves on a trajectory of its own: an
  articulated part moves on its own joint (a door's hinge, a drawer's slide, a knob, a button:
  the mechanism, not the hand, sets its path), or a free object moves in the world and with
  respect to the active unit (per step the smaller of the two, less what a change of shape
  explains), by at least PASSIVE_MIN_OWN and PASSIVE_MIN_FRACTION of its motion in the world.

Each component has a small pure function ``measure_<component>(traj, phase=None) -> (class
index, evidence)``; :func:`measure_code` finds the manipulation phase once, runs all five over it
and returns the code with the evidence behind every decision (a component given no phase finds
it itself). Every threshold is a module constant in physical units with the reason for its
value. Ratios of times and lengths make the code independent of rest before or after, of the
speed of execution (within MIN_SWING_SECONDS, the fastest deliberate repetition), and of where
in the kitchen and facing which way the motion is done (tests/test_invariance.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mcenv.taxonomy import COMPONENT_VALUES, COMPONENTS, MotionCode
from mcenv.trajectory import Trajectory, trajectory_fields

# --- input checks -------------------------------------------------------------------------------
QUAT_NORM_TOLERANCE = 1e-3
"""|1 - |q|| above this is a non-unit quaternion: MuJoCo keeps quaternions normalised to ~1e-9 and
float32 storage rounds to ~1e-7, so 1e-3 only catches quaternions that were never normalised."""

# --- the manipulation phase -------------------------------------------------------------------
REST_DISTANCE = 0.003
"""Metres (rotation counted at PASSIVE_ANGLE_LENGTH per radian, so 0.06 rad): the active unit
has started to move once its pose, in the world or relative to the passive object, is this far
from where it started (and is done once it stays this close to where it ends). A still hand
tracks its target to well under a millimetre and a held tool lags its weld by 1-2 mm; every
deliberate motion covers centimetres."""

MIN_CONTACT_STEPS = 2
"""Samples: contact on fewer samples, or a run shorter than this at either end of the phase, is
one glancing touch (one control step of a brush), not the active unit acting on the object."""

# --- interaction ----------------------------------------------------------------------------------
SOFT_PENETRATION = 0.005
"""Metres. Rigid MuJoCo contacts penetrate 1-2 mm (their soft constraint): with the hand driven
down at full action for 60 steps, at most 1.7 mm into the cup, the plate, the sponge. A tool
admitted into a soft body or a fluid goes centimetres in (a knife into the loaf, a spoon into
the bowl's contents). 5 mm is more than twice any rigid depth: deeper means admitted."""

SOFT_DEFORMATION = 0.05
"""Fraction of the object's size: a flex at rest settles within 0.2% of its rest shape and a
finger press compresses it by tens of percent (mujoco-notes.md), so 5% is a real shape change;
rigid bodies report 0."""

SOFT_HOLD_FRACTION = 0.1
"""Penetration counts at the level it keeps on a tenth of the contact samples, deformation at the
level it keeps on a tenth of the manipulation from the first contact on (their 90th
percentiles): fingers closing on a rigid handle spike a contact 5 mm deep for one sample of the
78 the hand holds the door (measured; each sample is the deepest of its physics steps), while a
tool admitted into a soft body stays in, and a squeezed body stays squeezed, for a good part of
it. A share of the samples, not a count, so the same motion done slower keeps its engagement."""

CONTINUOUS_MIN_FRACTION = 0.5
"""Continuous contact, once made, persists for most of the manipulation: the longest unbroken
contact covers more than half of the time from the first contact to the manipulation's end.
A press or a tap is brief against the retreat after it; a dab, a lift and a dab again is
broken; a grasp that carries, a wipe, a cut, a stir hold on to the end."""

CONTACT_GAP_FRACTION = 0.01
"""A contact run survives a dropout shorter than 1% of the manipulation (at least one sample): a
sliding contact leaves the contact list for a physics step while it re-forms, far shorter than
a lift-off between taps. A fraction of the manipulation, not seconds, so the same motion done
slower or faster bridges the same dropouts."""

# --- recurrence -----------------------------------------------------------------------------------
SMOOTH_SECONDS = 0.05
"""Moving-average window before reversals are sought: removes step-to-step physics jitter while
staying a fifth of the period of a 4 Hz shake (see MIN_SWING_SECONDS); at the env's 40 ms control
step it is one sample, i.e. no smoothing, and the hysteresis alone rejects jitter."""

CYCLE_MIN_SWING = 0.006
"""Metres peak to peak: a swing smaller than 6 mm is jitter or lag, not a repetition: twice
REST_DISTANCE, and far above the hand's sample-to-sample jitter in the kitchen (0.08 mm at most,
measured on a hand squeezing dough). Below PRISMATIC_MIN_EXTENT on purpose: a vibration in place
repeats (cyclical) without spanning a significant translation axis, so codes like 1-00-00 stay
reachable."""

CYCLE_MIN_SWING_ANGLE = 0.2
"""Radians peak to peak (~11 degrees), equal to REVOLUTE_MIN_EXTENT: a hand holding a handle
wobbles up to 0.15 rad under a still action (measured on the drawer), and that must not repeat
into a cycle. (Translation alone already makes codes like 1-00-00 reachable.)"""

REVERSAL_HYSTERESIS = 0.5
"""A reversal is counted when the projection retraces this fraction of the swing size being looked
for: half a swing is more than any jitter that size allows, and less than any swing that counts."""

MIN_SWING_SECONDS = 0.12
"""A swing lasts at least this long: half the period of a 4 Hz shake (faster than any scripted
repetition), and several control steps, so sample-to-sample jitter does not make swings: measured
on a still hand with 2 mm of white jitter, 0 of 100 episodes were cyclical at control steps from
2 to 100 ms (with 0.08 s, 9 of 40 were at 50 ms and 4 mm of jitter; 0.12 s cut that to 2)."""

SWING_SCALE_STEP = 2.0
"""Swing sizes are searched from the minimum swing up in steps of this factor (hysteresis scaling
with them), so a large noisy shake is seen at its own scale and a small stir after a long
approach at the small one; a factor of 2 leaves every real swing within 2x of some scale."""

SAME_PLACE_FRACTION = 0.5
"""Two swings belong to one repeated path when the second returns to within half a swing of where
the first started (in full 3-D, not only along the axis). Pick then place goes down twice at two
places a carry apart, so it does not chain into a cycle."""

CYCLICAL_MIN_CYCLES = 1.75
"""Two full back-and-forth cycles, less a quarter for the end swings that smoothing or lag cut
short; 1.5 (there, back, there) and one there-and-back (press and retract) stay acyclical."""

# --- prismatic / revolute DOF ---------------------------------------------------------------------
PRISMATIC_MIN_EXTENT = 0.01
"""Metres, max - min of the positions along a principal axis. The smallest deliberate translation
here is a push button's 12 mm stroke (assets/stove.xml), which a press moves the finger along;
hand jitter (under 0.1 mm per sample), a held tool's lag and contact compliance (1-3 mm,
REST_DISTANCE) stay well under 1 cm."""

PRISMATIC_MIN_FRACTION = 0.15
"""A secondary axis counts when it also spans at least 15% of the largest extent. A stroke meant
straight bulges sideways by a few percent of its length (a hand's reaching path is nearly
straight; a contact's compliance adds millimetres), so 15% keeps clear of a line, while a lift of
a few centimetres over a carry of decimetres is a second axis."""

REVOLUTE_MIN_EXTENT = 0.2
"""Radians (11 degrees) along a principal axis of the rotation-vector path: a grasp holds a tool to
a few degrees (a hand on a handle wobbles up to 0.15 rad under a still action, measured on the
drawer), while turning anything on purpose (a knob, a pour, a flip) takes tens of degrees."""

REVOLUTE_MIN_FRACTION = 0.25
"""As PRISMATIC_MIN_FRACTION, for rotation: a wrist turning about one axis tilts about the others
by the same few degrees as a grasp wobbles, under a quarter of any deliberate turn."""

# --- passive motion -------------------------------------------------------------------------------
PASSIVE_ANGLE_LENGTH = 0.05
"""Metres per radian: turns rotation into a displacement, the radius of a typical kitchen object
(a 10 cm cup or knob rotated by 1 rad moves its rim 5 cm)."""

PASSIVE_STEP = 0.003
"""Metres: the resolution at which the passive object's path is measured (a new point once it is
this far from the last). Motion that returns within 3 mm adds nothing: the ringing of a soft body
(+-1 mm, measured on the dough at 25 Hz control) or the weld lag of a carried cup."""

PASSIVE_SHAPE_LENGTH = 0.1
"""Metres: the size used to turn a change of deformation into a displacement of the centre. A body
changing shape moves its centre by at most its largest vertex displacement, deformation x size;
0.1 m is above every deformable object's size (the dough is 5.4 cm), so a squeezed body's centre
sinking with its shape is never counted as motion of its own."""

PASSIVE_MIN_OWN = 0.006
"""Metres: the passive object's own path must be at least 6 mm long: twice PASSIVE_STEP (the
resolution of its path) and several times the 1-2 mm a rigid part yields under a push (contact
compliance); the smallest mechanism here, a push button, travels 12 mm (assets/stove.xml)."""

PASSIVE_MIN_FRACTION = 0.2
"""A free object's own motion must be at least a fifth of its motion in the world: a carried or
shaken object lags its grasp by millimetres while travelling decimetres (a few percent); an object
slipping free or pushed round moves mostly on its own. (A jointed part moves only along its joint,
so all its motion is its own.)"""


class InvalidTrajectory(ValueError):
    """Raised for a trajectory the labeller cannot measure (empty, NaN, non-unit quaternions)."""


# --- quaternion helpers (w, x, y, z) ------------------------------------------------------------


_TINY_ANGLE = 1e-9
"""Radians below which a rotation has no defined axis (float64 round-off of a unit quaternion)."""


_TINY_LENGTH = 1e-12
"""Metres: a step shorter than this is no motion (guards a division)."""


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternion arrays (..., 4)."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _qconj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _qlog(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of unit quaternions, taking the shorter way round (angle <= pi)."""
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    scale = np.where(s > _TINY_ANGLE, angle / np.maximum(s, _TINY_ANGLE), 2.0)
    return v * scale


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of vector arrays (..., 3): the products and differences np.cross takes
    (the same bits), without its axis handling, which cost more than the arithmetic here."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _qrotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4)."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


_NO_WRAP_REACH = 3.0
"""Radians, under pi: while a sample and the one before it are together less than this from the
start, no 2 pi shift of the sample is nearer the one before than the sample itself (k = 0), so
``rotation_path`` skips the dot product that would find k; a shortcut, not a threshold."""


def _norm(v: np.ndarray) -> float:
    """Length of a contiguous float64 vector, the same bits as ``float(np.linalg.norm(v))``
    (which is ``sqrt(v.dot(v))`` for one), without its argument handling: the labeller takes it
    once per sample in the loops that follow a path."""
    return math.sqrt(v.dot(v))


def rotation_path(quats: np.ndarray) -> np.ndarray:
    """Rotation vectors (T, 3) of q_t q_0^-1 (world frame, from the first orientation), unwrapped.

    The log map alone jumps at 180 degrees (the axis flips and the angle restarts); each sample
    here takes, of the equivalent vectors axis * (angle + 2 pi k), the one nearest the previous
    sample, so a rotation about one fixed axis stays on one straight line whatever the angle. It is
    a function of the orientation (unlike summed increments, which drift under a coning wrist), so
    a repeated orientation returns to the same point and recurrence can see it.
    """
    quats = np.asarray(quats, dtype=np.float64)
    logs = _qlog(_qmul(quats, _qconj(quats[:1]))) if len(quats) else np.zeros((0, 3))
    angles = [_norm(r) for r in logs]
    # Every turned sample's own axis at once (the same division as one sample at a time).
    column = np.array(angles).reshape(-1, 1)
    axes = np.divide(logs, column, out=np.zeros_like(logs), where=column > _TINY_ANGLE)
    # Sample t is axes[t] * scale[t] (multiplied at the end: the same products as one at a time),
    # or its own log where it has not turned and there is no axis to follow yet (kept).
    scale = np.zeros(len(logs))
    kept = np.zeros(len(logs), bool)
    reach = 0.0  # the previous sample's angle from the start (its length, to round-off)
    for t, angle in enumerate(angles):
        prev = None  # sample t - 1, made only when it is needed
        if angle <= _TINY_ANGLE or reach + angle >= _NO_WRAP_REACH:
            if t == 0:
                prev = np.zeros(3)
            else:
                prev = logs[t - 1] if kept[t - 1] else axes[t - 1] * scale[t - 1]
        if angle > _TINY_ANGLE:
            axis = axes[t]
        elif (prev_angle := _norm(prev)) > _TINY_ANGLE:
            axis, angle = prev / prev_angle, 0.0
            axes[t] = axis
        else:
            kept[t] = True
            reach = angle
            continue
        k = 0 if prev is None else round((float(prev @ axis) - angle) / (2.0 * np.pi))
        shifted = angle + 2.0 * np.pi * k
        scale[t], reach = shifted, abs(shifted)
    path = axes * scale[:, None]
    path[kept] = logs[kept]
    return path


# --- input validation -----------------------------------------------------------------------------


def check_trajectory(traj: Trajectory) -> None:
    """Raise InvalidTrajectory naming the field and sample when the labeller cannot measure it."""
    if len(traj) == 0:
        raise InvalidTrajectory("trajectory is empty: the labeller needs at least one sample")
    for name in ("active_pos", "active_quat", "passive_pos", "passive_quat"):
        arr = np.asarray(getattr(traj, name), dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(arr).all(axis=-1))
        if bad.size:
            raise InvalidTrajectory(f"trajectory field {name}: NaN or inf at sample {int(bad[0])}")
    for name in ("penetration", "deformation"):
        arr = np.asarray(getattr(traj, name), dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise InvalidTrajectory(f"trajectory field {name}: NaN or inf at sample {int(bad[0])}")
        neg = np.flatnonzero(arr < 0)
        if neg.size:
            raise InvalidTrajectory(
                f"trajectory field {name}: {arr[neg[0]]:.4g} at sample {int(neg[0])} is negative; "
                "it must be a depth or a shape change >= 0 (MuJoCo's contact dist is negative "
                "inside: record -dist, clipped at 0)"
            )
    for name in ("active_quat", "passive_quat"):
        norms = np.linalg.norm(np.asarray(getattr(traj, name), dtype=np.float64), axis=-1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > QUAT_NORM_TOLERANCE)
        if bad.size:
            raise InvalidTrajectory(
                f"trajectory field {name}: quaternion at sample {int(bad[0])} has norm "
                f"{norms[bad[0]]:.6g}, not a unit quaternion (w, x, y, z)"
            )
    pieces = np.asarray(traj.pieces)
    bad = np.flatnonzero(pieces < 1)
    if bad.size:
        raise InvalidTrajectory(
            f"trajectory field pieces: {int(pieces[bad[0]])} at sample {int(bad[0])}; "
            "an object is in at least 1 piece"
        )


# --- the manipulation phase -------------------------------------------------------------------


@dataclass(frozen=True)
class Phase:
    """Sample ranges (start, stop), stop exclusive, that the components are measured over.

    ``contact``: first to last contact (None without contact); ``motion``: while the active unit
    moves in the world or relative to the passive object (None when it never does); ``phase``:
    the manipulation phase (``contact`` less its last sample, whose pose is taken after the
    time its contact covers; else ``motion``; else the whole record); ``extent``:
    the manipulation with its approach and retreat (from the first motion or contact to the
    last); contact duration is a share of its part from the first contact on.
    """

    contact: tuple[int, int] | None
    motion: tuple[int, int] | None
    phase: tuple[int, int]
    extent: tuple[int, int]


def _held_start(mask: np.ndarray) -> int:
    """Start of the first run of MIN_CONTACT_STEPS True samples, else the first True, else -1."""
    if not mask.any():
        return -1
    k = MIN_CONTACT_STEPS
    if len(mask) >= k:
        held = np.flatnonzero(np.convolve(mask, np.ones(k, int), mode="valid") == k)
        if held.size:
            return int(held[0])
    return int(np.argmax(mask))


def contact_span(contact: np.ndarray) -> tuple[int, int] | None:
    """(first, last + 1) of the contact, each end the outer sample of a held run; None when the
    contact is on fewer than MIN_CONTACT_STEPS samples."""
    contact = np.asarray(contact, dtype=bool)
    if int(contact.sum()) < MIN_CONTACT_STEPS:
        return None
    first = _held_start(contact)
    last = len(contact) - 1 - _held_start(contact[::-1])
    return first, last + 1


def _pose_distance(pos: np.ndarray, quat: np.ndarray, ref: int) -> np.ndarray:
    """Per sample, |p - p_ref| + PASSIVE_ANGLE_LENGTH * angle(q, q_ref) (metres)."""
    turned = np.linalg.norm(_qlog(_qmul(quat, _qconj(quat[ref]))), axis=1)
    return np.linalg.norm(pos - pos[ref], axis=1) + PASSIVE_ANGLE_LENGTH * turned


def motion_span(traj: Trajectory) -> tuple[int, int] | None:
    """(start, stop) while the active unit moves in the world or relative to the passive
    object: from the last sample within REST_DISTANCE of the starting pose to the first within
    REST_DISTANCE of the final pose; None when it never leaves its starting pose."""
    pa = np.asarray(traj.active_pos, dtype=np.float64)
    qa = np.asarray(traj.active_quat, dtype=np.float64)
    pp = np.asarray(traj.passive_pos, dtype=np.float64)
    qp = np.asarray(traj.passive_quat, dtype=np.float64)
    inv = _qconj(qp)
    rel_p, rel_q = _qrotate(inv, pa - pp), _qmul(inv, qa)
    n = len(pa)
    if n < 2:
        return None
    d_start = np.maximum(_pose_distance(pa, qa, 0), _pose_distance(rel_p, rel_q, 0))
    d_end = np.maximum(_pose_distance(pa, qa, n - 1), _pose_distance(rel_p, rel_q, n - 1))
    away_start, away_end = d_start > REST_DISTANCE, d_end > REST_DISTANCE
    if not away_start.any():
        return None
    start = _back_to_rest(d_start, int(np.argmax(away_start)))
    last = n - 1 - _back_to_rest(d_end[::-1], int(np.argmax(away_end[::-1])))
    return start, max(last + 1, start + 1)


def _back_to_rest(distance: np.ndarray, first_away: int) -> int:
    """From the first sample beyond REST_DISTANCE, back while the distance keeps falling and is
    above a tenth of REST_DISTANCE (0.3 mm, over the hand's jitter of under 0.1 mm): the sample
    where the motion left the rest pose, so the phase keeps its first millimetres but not a slow
    settling creep."""
    i = max(first_away - 1, 0)
    while i > 0 and distance[i - 1] < distance[i] and distance[i] > 0.1 * REST_DISTANCE:
        i -= 1
    return i


def manipulation_phase(traj: Trajectory) -> Phase:
    """The manipulation phase and the spans it comes from (see :class:`Phase`)."""
    n = len(traj)
    contact = contact_span(traj.contact)
    motion = motion_span(traj)
    spans = [sp for sp in (contact, motion) if sp is not None]
    if contact is not None:
        # A sample's contact covers the time since the sample before and its pose is taken at
        # its end: the last contact sample's pose may already be past the contact (retreat).
        phase = (contact[0], max(contact[1] - 1, contact[0] + 1))
    else:
        phase = motion or (0, n)
    if spans:
        extent = (min(sp[0] for sp in spans), max(sp[1] for sp in spans))
    else:
        extent = (0, n)
    return Phase(contact, motion, phase, extent)


def crop(traj: Trajectory, span: tuple[int, int]) -> Trajectory:
    """The samples ``span[0]:span[1]`` as a Trajectory of their own."""
    a, b = span
    arrays = {
        name: np.asarray(getattr(traj, name))[a:b]
        for name in (*trajectory_fields(), "force", "joint_pos", "joint_vel", "touched")
    }
    return Trajectory(
        dt=traj.dt,
        active_name=traj.active_name,
        passive_name=traj.passive_name,
        meta=dict(traj.meta),
        joint_kind=traj.joint_kind,
        touched_names=traj.touched_names,
        **arrays,
    )


# --- interaction ----------------------------------------------------------------------------------


def _longest_run(mask: np.ndarray, gap: int) -> int:
    """Length of the longest run of True, bridging gaps of at most ``gap`` False samples."""
    best = run = 0
    misses = 0
    for value in mask:
        if value:
            run += misses + 1
            misses = 0
            best = max(best, run)
        elif run and misses < gap:
            misses += 1
        else:
            run = misses = 0
    return best


def _held_level(signal: np.ndarray) -> float:
    """The level the signal keeps on SOFT_HOLD_FRACTION of its samples (0 for no samples)."""
    if not signal.size:
        return 0.0
    return float(np.quantile(signal, 1.0 - SOFT_HOLD_FRACTION))


def measure_interaction(traj: Trajectory, phase: Phase | None = None) -> tuple[int, dict[str, Any]]:
    """Contact, engagement (rigid/soft) and duration (discontinuous/continuous) -> index 0..4."""
    ph = phase or manipulation_phase(traj)
    contact = np.asarray(traj.contact, dtype=bool)
    steps = int(contact.sum())
    touched = ph.contact is not None
    e0 = ph.contact[0] if ph.contact else ph.extent[0]
    e1 = ph.extent[1]
    span = e1 - e0
    gap = max(1, int(CONTACT_GAP_FRACTION * span))
    run = _longest_run(contact[e0:e1], gap)
    run_fraction = float(run / span) if span else 0.0
    in_contact = float(contact[e0:e1].sum() / span) if span else 0.0
    max_pen = _held_level(np.asarray(traj.penetration, dtype=np.float64)[contact])
    max_def = _held_level(np.asarray(traj.deformation, dtype=np.float64)[contact])
    pieces = np.asarray(traj.pieces)[e0:e1]
    pieces_start, pieces_max = int(pieces[0]), int(pieces.max())
    soft_by = [
        name
        for name, hit in (
            ("penetration", max_pen > SOFT_PENETRATION),
            ("deformation", max_def > SOFT_DEFORMATION),
            ("pieces", pieces_max > pieces_start),
        )
        if hit
    ]
    soft = bool(soft_by)
    continuous = run_fraction > CONTINUOUS_MIN_FRACTION
    index = 0 if not touched else 1 + 2 * int(soft) + int(continuous)
    force = np.asarray(traj.force, dtype=np.float64)[contact]
    measured_force = force[np.isfinite(force)]
    evidence = {
        "contact_steps": steps,
        "samples": len(contact),
        "contact": touched,
        "after_contact_steps": span,
        "contact_fraction": in_contact,
        "longest_run_steps": run,
        "longest_run_fraction": run_fraction,
        "continuous": bool(touched and continuous),
        "max_penetration_m": max_pen,
        "max_deformation": max_def,
        "peak_penetration_m": float(np.max(traj.penetration)),
        "pieces_start": pieces_start,
        "pieces_max": pieces_max,
        "soft": bool(touched and soft),
        "soft_by": soft_by if touched else [],
        "peak_force_n": float(measured_force.max()) if measured_force.size else None,
        "median_force_n": float(np.median(measured_force)) if measured_force.size else None,
    }
    return index, evidence


# --- recurrence -----------------------------------------------------------------------------------


def _smooth(path: np.ndarray, dt: float) -> np.ndarray:
    """Moving average over SMOOTH_SECONDS (at least one sample), edges held.

    scipy is imported here, not with the module: at the env's 40 ms control step the window is one
    sample and nothing is filtered, so a generator worker never pays the import (0.2 s of its
    start-up); only control steps under 33 ms bring it in."""
    window = max(1, int(round(SMOOTH_SECONDS / dt)))
    if window <= 1 or len(path) < 2:
        return path
    from scipy.ndimage import uniform_filter1d

    return uniform_filter1d(path, size=window, axis=0, mode="nearest")


def _turning_points(s: np.ndarray, hysteresis: float) -> list[int]:
    """Indices where the 1-D signal reverses after moving at least ``hysteresis`` each way."""
    points: list[int] = []
    direction = 0
    extreme = 0
    for i in range(1, len(s)):
        x = s[i]
        if direction == 0:
            if abs(x - s[0]) >= hysteresis:
                direction = 1 if x > s[0] else -1
                extreme = i
        elif direction > 0:
            if x > s[extreme]:
                extreme = i
            elif s[extreme] - x >= hysteresis:
                points.append(extreme)
                direction, extreme = -1, i
        else:
            if x < s[extreme]:
                extreme = i
            elif x - s[extreme] >= hysteresis:
                points.append(extreme)
                direction, extreme = 1, i
    return points


def _median(values: np.ndarray) -> float:
    """The median of a short 1-D array of finite floats, the value np.median gives (the middle
    one, or the mean of the middle two) without its partition and mean machinery, which cost
    more than the few swings of a run."""
    ordered = sorted(values.tolist())
    mid = len(ordered) // 2
    return ordered[mid] if len(ordered) % 2 else (ordered[mid - 1] + ordered[mid]) / 2


def _axis_cycles(
    path: np.ndarray, s: np.ndarray, swing: float, min_steps: int
) -> tuple[float, int]:
    """Cycles of the longest repeated back-and-forth of swings >= ``swing`` along projection ``s``.

    Swings run between turning points found with hysteresis REVERSAL_HYSTERESIS * swing (the
    first and last swings from the ends of the path). A run is a chain of interior swings, each at
    least ``swing`` and ``min_steps`` samples long, each returning to where the swing before it
    started (SAME_PLACE_FRACTION, in the full path). Cycles = the run's travel, plus the end swings
    capped at its median swing, over two median swings; without a run, half a cycle per big-enough
    swing, at most one.
    Returns (cycles, reversals).
    """
    turns = _turning_points(s, REVERSAL_HYSTERESIS * swing)
    points = [0, *turns, len(s) - 1]
    amps = np.abs(np.diff(s[points]))
    n = len(amps) - 1
    ok = (amps >= swing) & (np.diff(points) >= min_steps)
    best = 0.0
    j = 1
    while j < n:
        if not ok[j]:
            j += 1
            continue
        start = j
        while (
            j + 1 < n
            and ok[j + 1]
            and _norm(path[points[j + 2]] - path[points[j]])
            <= SAME_PLACE_FRACTION * max(amps[j], amps[j + 1])
        ):
            j += 1
        run = amps[start : j + 1]
        median = _median(run)
        travel = float(run.sum())
        if start == 1:
            travel += min(float(amps[0]), median)
        if j == n - 1:
            travel += min(float(amps[n]), median)
        best = max(best, travel / (2.0 * median))
        j += 1
    if best == 0.0:
        best = min(0.5 * int(ok.sum()), 1.0)
    return best, len(turns)


def _path_cycles(path: np.ndarray, dt: float, min_swing: float) -> dict[str, Any]:
    """Most cycles along any principal axis of a (T, 3) path at any swing scale, smoothed first.

    The axes are the curve's (``principal_axes``), not the samples': rest padded before a small
    stir weighed the samples' axes towards the rest point and hid the stir's own axis."""
    best: dict[str, Any] = {"cycles": 0.0, "reversals": 0, "axis": -1, "swing": 0.0}
    smooth = _smooth(path, dt)
    centred = smooth - smooth.mean(axis=0)
    if len(path) < 3 or not np.any(centred):
        return best
    vt = principal_axes(smooth)
    min_steps = max(1, int(np.ceil(MIN_SWING_SECONDS / dt)))
    for k, axis in enumerate(vt):
        s = centred @ axis
        extent = float(np.ptp(s))
        swing = min_swing
        while swing <= extent:
            cycles, reversals = _axis_cycles(smooth, s, swing, min_steps)
            if cycles > best["cycles"]:
                best = {"cycles": cycles, "reversals": reversals, "axis": k, "swing": swing}
            swing *= SWING_SCALE_STEP
    return best


def measure_recurrence(traj: Trajectory, phase: Phase | None = None) -> tuple[int, dict[str, Any]]:
    """Cyclical (1) when, during the manipulation phase, the translation or the rotation path
    repeats >= CYCLICAL_MIN_CYCLES."""
    traj = crop(traj, (phase or manipulation_phase(traj)).phase)
    pos = np.asarray(traj.active_pos, dtype=np.float64)
    rot = rotation_path(traj.active_quat)
    trans = _path_cycles(pos, traj.dt, CYCLE_MIN_SWING)
    turn = _path_cycles(rot, traj.dt, CYCLE_MIN_SWING_ANGLE)
    cyclical = max(trans["cycles"], turn["cycles"]) >= CYCLICAL_MIN_CYCLES
    evidence = {
        "translation_cycles": float(trans["cycles"]),
        "translation_reversals": int(trans["reversals"]),
        "translation_swing_m": float(trans["swing"]),
        "rotation_cycles": float(turn["cycles"]),
        "rotation_reversals": int(turn["reversals"]),
        "rotation_swing_rad": float(turn["swing"]),
        "min_cycles": CYCLICAL_MIN_CYCLES,
        "cyclical": bool(cyclical),
    }
    return int(cyclical), evidence


# --- prismatic / revolute -------------------------------------------------------------------------


def principal_axes(path: np.ndarray) -> np.ndarray:
    """Principal axes (rows, largest spread first) of a (T, D) path as a curve.

    Each segment is weighted by its length and spread along it, so samples that dwell at one point
    (rest, slow motion) do not pull the axes towards it: padding a record with rest or resampling
    it leaves them where they were. None moved: the identity."""
    path = np.asarray(path, dtype=np.float64)
    dims = path.shape[1]
    if len(path) < 2:
        return np.eye(dims)
    seg = np.diff(path, axis=0)
    w = np.linalg.norm(seg, axis=1)
    total = float(w.sum())
    if total < _TINY_LENGTH:
        return np.eye(dims)
    mid = 0.5 * (path[1:] + path[:-1])
    mean = (w[:, None] * mid).sum(axis=0) / total
    c = mid - mean
    cov = ((w[:, None] * c).T @ c + (w[:, None] * seg).T @ seg / 12.0) / total
    _, vecs = np.linalg.eigh(cov)
    return vecs.T[::-1]


def principal_extents(path: np.ndarray) -> np.ndarray:
    """Max - min of the path's projections on its principal axes (``principal_axes``), largest
    first (3 values)."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) < 2:
        return np.zeros(path.shape[1])
    extents = np.ptp(path @ principal_axes(path).T, axis=0)
    return np.sort(extents)[::-1]


def _axis_thresholds(extents: np.ndarray, minimum: float, fraction: float) -> np.ndarray:
    """Each axis's threshold for principal extents, largest first: ``minimum`` for the largest,
    the larger of ``minimum`` and ``fraction`` of the largest for the others."""
    thresholds = np.full(len(extents), float(minimum))
    if len(extents) > 1:
        thresholds[1:] = max(minimum, fraction * float(extents[0]))
    return thresholds


def _count_axes(extents: np.ndarray, minimum: float, fraction: float) -> int:
    """Axes whose extent is at least ``minimum`` and ``fraction`` of the largest."""
    return int(np.sum(extents >= _axis_thresholds(extents, minimum, fraction)))


def axes_margin(extents: np.ndarray, minimum: float, fraction: float) -> float:
    """How far ``_count_axes`` sits from another count: the smallest |log(extent / threshold)|
    over the axes (``_axis_thresholds``). Every extent can move by a factor under
    exp(margin / 2) either way without changing the count (infinite where no extent is set)."""
    extents = np.sort(np.asarray(extents, dtype=np.float64))[::-1]
    if not extents.size:
        return float("inf")
    with np.errstate(divide="ignore"):
        return float(np.min(np.abs(np.log(extents / _axis_thresholds(extents, minimum, fraction)))))


def _dof_index(axes: int) -> int:
    """0 axes -> 00 (index 0), 1 -> 01 (1), 2 or 3 -> 11 (2)."""
    return min(axes, 2)


def measure_prismatic(traj: Trajectory, phase: Phase | None = None) -> tuple[int, dict[str, Any]]:
    """Translation DOF from the principal extents of the active unit's positions during the
    manipulation phase."""
    traj = crop(traj, (phase or manipulation_phase(traj)).phase)
    extents = principal_extents(traj.active_pos)
    axes = _count_axes(extents, PRISMATIC_MIN_EXTENT, PRISMATIC_MIN_FRACTION)
    evidence = {
        "extents_m": [float(e) for e in extents],
        "axes": axes,
        "min_extent_m": PRISMATIC_MIN_EXTENT,
        "min_fraction": PRISMATIC_MIN_FRACTION,
    }
    return _dof_index(axes), evidence


def measure_revolute(traj: Trajectory, phase: Phase | None = None) -> tuple[int, dict[str, Any]]:
    """Rotation DOF from the principal extents of the rotation-vector path during the
    manipulation phase."""
    traj = crop(traj, (phase or manipulation_phase(traj)).phase)
    path = rotation_path(traj.active_quat)
    extents = principal_extents(path)
    axes = _count_axes(extents, REVOLUTE_MIN_EXTENT, REVOLUTE_MIN_FRACTION)
    travelled = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0
    evidence = {
        "extents_rad": [float(e) for e in extents],
        "axes": axes,
        "angle_travelled_rad": travelled,
        "min_extent_rad": REVOLUTE_MIN_EXTENT,
        "min_fraction": REVOLUTE_MIN_FRACTION,
    }
    return _dof_index(axes), evidence


# --- passive motion -------------------------------------------------------------------------------


def _path_length(path: np.ndarray, step: float) -> float:
    """Length of a path measured at resolution ``step``: a new point once ``step`` from the last."""
    total = 0.0
    anchor = path[0]
    for point in path[1:]:
        d = _norm(point - anchor)
        if d >= step:
            total += d
            anchor = point
    return total


def _pose_steps(centres: np.ndarray, quats: np.ndarray) -> np.ndarray:
    """Per-step (d centre, L * rotation vector) (T-1, 6), in the frame the poses are given in."""
    turned = _qlog(_qmul(quats[1:], _qconj(quats[:-1])))
    return np.concatenate([np.diff(centres, axis=0), PASSIVE_ANGLE_LENGTH * turned], axis=1)


def _joint_path(traj: Trajectory) -> float:
    """Length (m) of the passive part's path along its own joint at PASSIVE_STEP resolution: a
    slide's travel, a hinge's angle at PASSIVE_ANGLE_LENGTH per radian; 0 without a joint."""
    if not traj.joint_kind or len(traj) < 2:
        return 0.0
    q = np.asarray(traj.joint_pos, dtype=np.float64)
    scale = PASSIVE_ANGLE_LENGTH if traj.joint_kind == "hinge" else 1.0
    return _path_length((scale * (q - q[0]))[:, None], PASSIVE_STEP)


def measure_passive(traj: Trajectory, phase: Phase | None = None) -> tuple[int, dict[str, Any]]:
    """1 when, during the manipulation phase, the passive object moves on a trajectory of its own.

    An articulated part's own motion is its path along its joint (all of its motion, so the
    fraction test does not apply to it). A free object's: per step the
    passive pose moves by ``world`` (in the world) and by ``relative`` (in the active unit's
    frame, turned back into world axes); its own step is the smaller of the two (zero when it
    stays still, zero when it is carried rigidly), less what its change of shape explains. The
    own steps are summed into a path whose length, at PASSIVE_STEP resolution, is compared with
    the length of its path in the world.
    """
    traj = crop(traj, (phase or manipulation_phase(traj)).phase)
    pa = np.asarray(traj.active_pos, dtype=np.float64)
    qa = np.asarray(traj.active_quat, dtype=np.float64)
    pp = np.asarray(traj.passive_pos, dtype=np.float64)
    qp = np.asarray(traj.passive_quat, dtype=np.float64)
    world_sum = free_sum = 0.0
    if len(pp) > 1:
        inv = _qconj(qa)
        world = _pose_steps(pp, qp)
        local = _pose_steps(_qrotate(inv, pp - pa), _qmul(inv, qp))
        relative = np.concatenate(
            [_qrotate(qa[1:], local[:, :3]), _qrotate(qa[1:], local[:, 3:])], axis=1
        )
        w_norm = np.linalg.norm(world, axis=1)
        r_norm = np.linalg.norm(relative, axis=1)
        own = np.where((w_norm <= r_norm)[:, None], world, relative)
        own_norm = np.minimum(w_norm, r_norm)
        shape = PASSIVE_SHAPE_LENGTH * np.abs(np.diff(np.asarray(traj.deformation, float)))
        keep = np.clip(1.0 - shape / np.maximum(own_norm, _TINY_LENGTH), 0.0, 1.0)
        start = np.zeros((1, 6))
        world_sum = _path_length(np.concatenate([start, np.cumsum(world, axis=0)]), PASSIVE_STEP)
        own_path = np.concatenate([start, np.cumsum(own * keep[:, None], axis=0)])
        free_sum = _path_length(own_path, PASSIVE_STEP)
    joint_sum = _joint_path(traj)
    if traj.joint_kind:
        # A jointed part moves only along its joint: all of its motion is its own.
        own_sum, fraction = joint_sum, 1.0 if joint_sum > 0 else 0.0
    else:
        own_sum = free_sum
        fraction = own_sum / world_sum if world_sum > 0 else 0.0
    moves = own_sum >= PASSIVE_MIN_OWN and fraction >= PASSIVE_MIN_FRACTION
    evidence = {
        "own_motion_m": own_sum,
        "world_motion_m": world_sum,
        "own_fraction": fraction,
        "by": ("joint " + traj.joint_kind) if traj.joint_kind else "pose",
        "joint_motion_m": joint_sum,
        "relative_motion_m": free_sum,
        "net_displacement_m": float(np.linalg.norm(pp[-1] - pp[0])) if len(pp) else 0.0,
        "min_own_m": PASSIVE_MIN_OWN,
        "min_fraction": PASSIVE_MIN_FRACTION,
    }
    return int(moves), evidence


# --- the whole code -------------------------------------------------------------------------------

_MEASURES = (
    measure_interaction,
    measure_recurrence,
    measure_prismatic,
    measure_revolute,
    measure_passive,
)


def measure_code(traj: Trajectory) -> tuple[MotionCode, dict[str, Any]]:
    """The code the trajectory executed, with the JSON-serialisable evidence for each component."""
    check_trajectory(traj)
    ph = manipulation_phase(traj)
    indices: list[int] = []
    evidence: dict[str, Any] = {}
    for i, (name, measure) in enumerate(zip(COMPONENTS, _MEASURES, strict=True)):
        index, ev = measure(traj, ph)
        indices.append(index)
        evidence[name] = {"value": COMPONENT_VALUES[i][index], **ev}
    code = MotionCode.from_components(*indices)
    evidence["phase"] = {
        "contact": list(ph.contact) if ph.contact else None,
        "motion": list(ph.motion) if ph.motion else None,
        "phase": list(ph.phase),
        "extent": list(ph.extent),
        "seconds": traj.dt * (ph.phase[1] - ph.phase[0]),
    }
    evidence["code"] = str(code)
    return code, evidence


def code_reward(target: MotionCode | str, executed: MotionCode | str) -> float:
    """Episode reward 1 - hamming/9: 1.0 for the target code, 0.0 when all nine bits differ.

    Each wrong bit costs the same 1/9, so a policy gets credit for every component it gets right.
    """
    target, executed = MotionCode.parse(target), MotionCode.parse(executed)
    return 1.0 - target.hamming(executed) / MotionCode.LENGTH


def _fmt(values: list[float], unit: str) -> str:
    """Comma-separated values with three decimals and a unit."""
    return ", ".join(f"{v:.3f}" for v in values) + f" {unit}"


def format_evidence(evidence: dict[str, Any]) -> str:
    """The evidence as one readable line per component, for printing next to a code."""
    i, r = evidence["interaction"], evidence["recurrence"]
    p, v, s = evidence["prismatic"], evidence["revolute"], evidence["passive"]
    ph = evidence["phase"]
    lines = [
        f"code         {evidence['code']}",
        f"phase        samples {ph['phase'][0]}..{ph['phase'][1]} ({ph['seconds']:.2f} s; contact "
        f"{ph['contact']}, motion {ph['motion']}, manipulation with approach {ph['extent']})",
        f"interaction  {i['value']:<4} contact on {i['contact_steps']}/{i['samples']} samples "
        f"(need {MIN_CONTACT_STEPS}); {i['contact_fraction']:.2f} of the manipulation in "
        f"contact, longest run {i['longest_run_fraction']:.2f} (continuous above "
        f"{CONTINUOUS_MIN_FRACTION}); penetration held "
        f"{1000 * i['max_penetration_m']:.1f} mm (peak {1000 * i['peak_penetration_m']:.1f}; "
        f"soft above {1000 * SOFT_PENETRATION:.0f}), deformation held {i['max_deformation']:.3f} "
        f"(soft above {SOFT_DEFORMATION}), pieces {i['pieces_start']} -> {i['pieces_max']}"
        + (f"; soft by {', '.join(i['soft_by'])}" if i["soft_by"] else ""),
        f"recurrence   {r['value']:<4} translation {r['translation_cycles']:.2f} cycles "
        f"({r['translation_reversals']} reversals), rotation {r['rotation_cycles']:.2f} cycles "
        f"({r['rotation_reversals']} reversals); cyclical from {r['min_cycles']}",
        f"prismatic    {p['value']:<4} principal extents {_fmt(p['extents_m'], 'm')}: "
        f"{p['axes']} axes (>= {p['min_extent_m']} m and {p['min_fraction']:.0%} of the largest)",
        f"revolute     {v['value']:<4} principal extents {_fmt(v['extents_rad'], 'rad')}: "
        f"{v['axes']} axes (>= {v['min_extent_rad']} rad and {v['min_fraction']:.0%} of the "
        f"largest); turned {v['angle_travelled_rad']:.2f} rad in all",
        f"passive      {s['value']:<4} own motion ({s['by']}) {s['own_motion_m']:.4f} m of "
        f"{s['world_motion_m']:.4f} m in the world ({s['own_fraction']:.0%}; need >= "
        f"{s['min_own_m']} m and {s['min_fraction']:.0%})",
    ]
    return "\n".join(lines)
