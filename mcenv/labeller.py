"""Measure the motion code of an executed trajectory from physics, never from a declared label.

Each component has a small pure function ``measure_<component>(traj) -> (class index, evidence)``;
:func:`measure_code` runs all five and returns the code with the evidence behind every decision,
so a disagreement with a scripted motion's declared code can be traced to a number:

- interaction: contact on at least MIN_CONTACT_STEPS samples, else ``000``. Soft when the deepest
  penetration or the largest deformation held for SOFT_HOLD_STEPS samples passes its threshold,
  or the passive object's pieces increase (a cut). Continuous when, from the first contact to
  the end, the samples in contact and the longest unbroken contact run are both most of that span.
- recurrence: on the smoothed translation path and on the rotation path, the projection on each
  principal axis is cut into swings at its reversals, at swing sizes from the minimum up; a
  chain of swings that keeps returning to the same places, two full cycles long, is cyclical.
- prismatic / revolute: the number of principal axes of the translation path / of the unwrapped
  rotation-vector path with a significant extent, absolute and relative to the largest.
- passive: the passive object's own motion, per step the smaller of its motion in the world and
  its motion in the active unit's frame (less what a change of shape explains), summed into a path
  whose length must pass an absolute threshold and a fraction of its length in the world.

Thresholds are module constants; each carries the reason for its value. The env's scripted motions
are designed against these definitions (``mcenv check-labels`` verifies they agree).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.ndimage import uniform_filter1d

from mcenv.taxonomy import COMPONENT_VALUES, COMPONENTS, MotionCode
from mcenv.trajectory import Trajectory

# --- input checks -------------------------------------------------------------------------------
QUAT_NORM_TOLERANCE = 1e-3
"""|1 - |q|| above this is a non-unit quaternion: MuJoCo keeps quaternions normalised to ~1e-9 and
float32 storage rounds to ~1e-7, so 1e-3 only catches quaternions that were never normalised."""

# --- interaction ----------------------------------------------------------------------------------
MIN_CONTACT_STEPS = 2
"""Contact on fewer samples is a single glancing touch (one control step of a brush)."""

SOFT_PENETRATION = 0.005
"""Metres. Rigid MuJoCo contacts penetrate ~1-2 mm (soft constraint): measured in the kitchen with
the hand driven down at full action for 60 steps, at most 1.7 mm (cup, plate, sponge); a knife in
the loaf or the patty reached 8-15 mm and a spoon in the bowl contents 28-37 mm. 5 mm lies
between, well over rigid depth: deeper means the active unit is admitted into the passive object."""

SOFT_DEFORMATION = 0.05
"""Fraction of the object's size. A flex at rest settles within ~0.2% of its rest shape and a hand
press compresses it ~40% (mujoco-notes.md), so 5% is a real shape change; rigid bodies report 0."""

SOFT_HOLD_STEPS = 2
"""Penetration and deformation count at the level they hold for this many consecutive samples:
fingers closing on the door handle spiked a rigid contact to 5.6 mm for one sample (measured; each
sample is the deepest of its physics steps), while a tool admitted into a soft body stays in
(a knife in the patty held 8 mm for 20 samples)."""

CONTINUOUS_MIN_FRACTION = 0.6
"""Contact, once made, must hold on at least 60% of the remaining samples ("most of the
manipulation"): a held grasp or a wipe stays in contact; a press or a tap leaves soon."""

CONTINUOUS_MIN_RUN_FRACTION = 0.5
"""The longest unbroken contact run must cover half of the span from first contact to the end, so
many short taps that add up to a large fraction are still discontinuous."""

CONTACT_GAP_STEPS = 1
"""A contact run survives gaps of this many samples: a sliding contact can drop out of the contact
list for one step while it re-forms; a lift-off in a tap lasts several control steps."""

# --- recurrence -----------------------------------------------------------------------------------
SMOOTH_SECONDS = 0.05
"""Moving-average window before reversals are sought: removes step-to-step physics jitter while
staying a fifth of the period of a 4 Hz shake (see MIN_SWING_SECONDS); at the env's 40 ms control
step it is one sample, i.e. no smoothing, and the hysteresis alone rejects jitter."""

CYCLE_MIN_SWING = 0.01
"""Metres peak to peak. A swing smaller than 1 cm is jitter or lag of the hand, not a repetition.
It is below PRISMATIC_MIN_EXTENT on purpose: a small vibration in place repeats (cyclical) without
spanning a significant translation axis, which makes codes like 1-00-00 reachable."""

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
PRISMATIC_MIN_EXTENT = 0.02
"""Metres, max - min of the positions along a principal axis. Hand jitter and contact lag are
millimetres; every scripted translation is several centimetres."""

PRISMATIC_MIN_FRACTION = 0.15
"""A secondary axis counts when it also spans at least 15% of the largest extent: a 30 cm push
that drifts 3 cm sideways (10%) is one axis; a pick that lifts 8 cm and carries 30 cm is two.
Measured on the scripted motions (4 seeds): lifts and arcs of the two-axis tasks span 26-100% of
the main axis, so 25% was too tight; every one-axis task's second extent is under 1.6 cm, which
PRISMATIC_MIN_EXTENT already rejects."""

REVOLUTE_MIN_EXTENT = 0.2
"""Radians (~11 degrees) along a principal axis of the rotation-vector path: above the wobble of a
held object, below the smallest scripted rotation (a knob or a flip turns tens of degrees)."""

REVOLUTE_MIN_FRACTION = 0.25
"""As PRISMATIC_MIN_FRACTION, for rotation: a 180 degree flip with some tilt is one axis."""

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
"""Metres: the passive object's own path must be at least 6 mm long, half the 12 mm stroke of the
button springing back (the smallest passive motion a script makes), twice PASSIVE_STEP."""

PASSIVE_MIN_FRACTION = 0.2
"""Own motion must be at least a fifth of the world motion: a carried or shaken cup lags its weld
by millimetres while travelling decimetres (a few percent); a button springing back is ~half."""


class InvalidTrajectory(ValueError):
    """Raised for a trajectory the labeller cannot measure (empty, NaN, non-unit quaternions)."""


# --- quaternion helpers (w, x, y, z) ------------------------------------------------------------


_TINY_ANGLE = 1e-9
"""Radians below which a rotation has no defined axis (float64 round-off of a unit quaternion)."""


_TINY_LENGTH = 1e-12
"""Metres: a step shorter than this is no motion (guards a division)."""


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternion arrays (..., 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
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


def _qrotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4)."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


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
    path = np.zeros_like(logs)
    prev = np.zeros(3)
    for t, r in enumerate(logs):
        angle = float(np.linalg.norm(r))
        if angle > _TINY_ANGLE:
            axis = r / angle
        elif np.linalg.norm(prev) > _TINY_ANGLE:
            axis, angle = prev / np.linalg.norm(prev), 0.0
        else:
            path[t] = r
            prev = r
            continue
        k = round((float(prev @ axis) - angle) / (2.0 * np.pi))
        path[t] = axis * (angle + 2.0 * np.pi * k)
        prev = path[t]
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


def _held_max(signal: np.ndarray, steps: int) -> float:
    """The largest level the signal stays at or above for ``steps`` consecutive samples."""
    if len(signal) < steps:
        return float(signal.min())
    windows = np.lib.stride_tricks.sliding_window_view(signal, steps)
    return float(windows.min(axis=1).max())


def _first_contact(contact: np.ndarray) -> int:
    """Start of the first run of MIN_CONTACT_STEPS contact samples (a glance before it does not
    start the manipulation), else the first contact sample, else len(contact)."""
    if not contact.any():
        return len(contact)
    k = MIN_CONTACT_STEPS
    if len(contact) >= k:
        held = np.flatnonzero(np.convolve(contact, np.ones(k, int), mode="valid") == k)
        if held.size:
            return int(held[0])
    return int(np.argmax(contact))


def measure_interaction(traj: Trajectory) -> tuple[int, dict[str, Any]]:
    """Contact, engagement (rigid/soft) and duration (discontinuous/continuous) -> index 0..4."""
    contact = np.asarray(traj.contact, dtype=bool)
    n = len(contact)
    steps = int(contact.sum())
    touched = steps >= MIN_CONTACT_STEPS
    first = _first_contact(contact)
    after = contact[first:]
    span = max(len(after), 1)
    after_fraction = float(after.sum() / span) if after.size else 0.0
    run = _longest_run(after, CONTACT_GAP_STEPS)
    run_fraction = float(run / span) if after.size else 0.0
    max_pen = _held_max(np.asarray(traj.penetration, dtype=np.float64), SOFT_HOLD_STEPS)
    max_def = _held_max(np.asarray(traj.deformation, dtype=np.float64), SOFT_HOLD_STEPS)
    pieces = np.asarray(traj.pieces)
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
    continuous = (
        after_fraction >= CONTINUOUS_MIN_FRACTION and run_fraction >= CONTINUOUS_MIN_RUN_FRACTION
    )
    index = 0 if not touched else 1 + 2 * int(soft) + int(continuous)
    evidence = {
        "contact_steps": steps,
        "samples": n,
        "contact": touched,
        "first_contact_step": first if first < n else -1,
        "contact_fraction_after_first": after_fraction,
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
    }
    return index, evidence


# --- recurrence -----------------------------------------------------------------------------------


def _smooth(path: np.ndarray, dt: float) -> np.ndarray:
    """Moving average over SMOOTH_SECONDS (at least one sample), edges held."""
    window = max(1, int(round(SMOOTH_SECONDS / dt)))
    if window <= 1 or len(path) < 2:
        return path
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
            and np.linalg.norm(path[points[j + 2]] - path[points[j]])
            <= SAME_PLACE_FRACTION * max(amps[j], amps[j + 1])
        ):
            j += 1
        run = amps[start : j + 1]
        median = float(np.median(run))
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
    """Most cycles along any principal axis of a (T, 3) path at any swing scale, smoothed first."""
    best: dict[str, Any] = {"cycles": 0.0, "reversals": 0, "axis": -1, "swing": 0.0}
    smooth = _smooth(path, dt)
    centred = smooth - smooth.mean(axis=0)
    if len(path) < 3 or not np.any(centred):
        return best
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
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


def measure_recurrence(traj: Trajectory) -> tuple[int, dict[str, Any]]:
    """Cyclical (1) when the translation or the rotation path repeats >= CYCLICAL_MIN_CYCLES."""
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


def principal_extents(path: np.ndarray) -> np.ndarray:
    """Max - min of the path's projections on its principal axes, largest first (3 values)."""
    path = np.asarray(path, dtype=np.float64)
    centred = path - path.mean(axis=0)
    if len(path) < 2 or not np.any(centred):
        return np.zeros(path.shape[1])
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    proj = centred @ vt.T
    extents = np.zeros(path.shape[1])
    extents[: proj.shape[1]] = np.ptp(proj, axis=0)
    return np.sort(extents)[::-1]


def _count_axes(extents: np.ndarray, minimum: float, fraction: float) -> int:
    """Axes whose extent is at least ``minimum`` and ``fraction`` of the largest."""
    largest = float(extents[0]) if extents.size else 0.0
    return int(np.sum((extents >= minimum) & (extents >= fraction * largest)))


def _dof_index(axes: int) -> int:
    """0 axes -> 00 (index 0), 1 -> 01 (1), 2 or 3 -> 11 (2)."""
    return min(axes, 2)


def measure_prismatic(traj: Trajectory) -> tuple[int, dict[str, Any]]:
    """Translation DOF from the principal extents of the active unit's positions."""
    extents = principal_extents(traj.active_pos)
    axes = _count_axes(extents, PRISMATIC_MIN_EXTENT, PRISMATIC_MIN_FRACTION)
    evidence = {
        "extents_m": [float(e) for e in extents],
        "axes": axes,
        "min_extent_m": PRISMATIC_MIN_EXTENT,
        "min_fraction": PRISMATIC_MIN_FRACTION,
    }
    return _dof_index(axes), evidence


def measure_revolute(traj: Trajectory) -> tuple[int, dict[str, Any]]:
    """Rotation DOF from the principal extents of the accumulated rotation-vector path."""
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
        d = float(np.linalg.norm(point - anchor))
        if d >= step:
            total += d
            anchor = point
    return total


def _pose_steps(centres: np.ndarray, quats: np.ndarray) -> np.ndarray:
    """Per-step (d centre, L * rotation vector) (T-1, 6), in the frame the poses are given in."""
    turned = _qlog(_qmul(quats[1:], _qconj(quats[:-1])))
    return np.concatenate([np.diff(centres, axis=0), PASSIVE_ANGLE_LENGTH * turned], axis=1)


def measure_passive(traj: Trajectory) -> tuple[int, dict[str, Any]]:
    """1 when the passive object moves in the world and not rigidly with the active unit.

    Per step the passive pose moves by ``world`` (in the world) and by ``relative`` (in the
    active unit's frame, turned back into world axes); its own step is the smaller of the two
    (zero when it stays still, zero when it is carried rigidly), less what its change of shape
    explains. The own steps are summed into a path whose length, at PASSIVE_STEP resolution, is
    compared with the length of its path in the world.
    """
    pa = np.asarray(traj.active_pos, dtype=np.float64)
    qa = np.asarray(traj.active_quat, dtype=np.float64)
    pp = np.asarray(traj.passive_pos, dtype=np.float64)
    qp = np.asarray(traj.passive_quat, dtype=np.float64)
    world_sum = own_sum = 0.0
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
        own_sum = _path_length(own_path, PASSIVE_STEP)
    fraction = own_sum / world_sum if world_sum > 0 else 0.0
    moves = own_sum >= PASSIVE_MIN_OWN and fraction >= PASSIVE_MIN_FRACTION
    evidence = {
        "own_motion_m": own_sum,
        "world_motion_m": world_sum,
        "own_fraction": fraction,
        "net_displacement_m": float(np.linalg.norm(pp[-1] - pp[0])),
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
    indices: list[int] = []
    evidence: dict[str, Any] = {}
    for i, (name, measure) in enumerate(zip(COMPONENTS, _MEASURES, strict=True)):
        index, ev = measure(traj)
        indices.append(index)
        evidence[name] = {"value": COMPONENT_VALUES[i][index], **ev}
    code = MotionCode.from_components(*indices)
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
    lines = [
        f"code         {evidence['code']}",
        f"interaction  {i['value']:<4} contact on {i['contact_steps']}/{i['samples']} samples "
        f"(need {MIN_CONTACT_STEPS}); after first contact {i['contact_fraction_after_first']:.2f} "
        f"in contact, longest run {i['longest_run_fraction']:.2f}; penetration held "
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
        f"passive      {s['value']:<4} own motion {s['own_motion_m']:.4f} m of "
        f"{s['world_motion_m']:.4f} m in the world ({s['own_fraction']:.0%}; need >= "
        f"{s['min_own_m']} m and {s['min_fraction']:.0%})",
    ]
    return "\n".join(lines)
