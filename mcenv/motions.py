"""Scripted motions: one small policy interface, built from shared primitives.

A :class:`Motion` is reset with a random generator (its per-seed variation: speed, amplitude,
cycles, direction, pauses) and then maps each observation to a 7-d action of
``MotionCodeKitchen-v0`` (hand linear velocity, angular velocity, grip). It reads the observation
by name through the env's state layout and acts only through the action interface: it never sets
an object's pose. A script is a list of segments (hold, move along an axis, rotate about an axis,
oscillate, circle, orbit a point, reach a point, grip); :func:`mcenv.scripts.motion_for` gives
the script of each task in ``mcenv.tasks.TASKS`` and :func:`mcenv.compose.compose_motion` builds
one for a target code (both build on this module, which imports neither).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from mcenv.physics import ANGULAR_SPEED, LINEAR_SPEED
from mcenv.state import state_layout
from mcenv.tasks import get_task

DEFAULT_DT = 0.04
"""Seconds per control step of the env's defaults (20 physics steps of 2 ms)."""

GRIP_CLOSED = 1.0
GRIP_OPEN = -1.0


def default_layout() -> dict[str, slice]:
    """The env's state layout (name -> slice), built from its field list."""
    return state_layout()


class View:
    """Named access to one observation's state vector, and to the episode's first one."""

    def __init__(
        self, state: np.ndarray, layout: dict[str, slice], first: np.ndarray | None = None
    ) -> None:
        self.state = np.asarray(state, dtype=np.float64)
        self.layout = layout
        self._first = self.state if first is None else np.asarray(first, dtype=np.float64)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.state[self.layout[name]].copy()

    def first(self, name: str) -> np.ndarray:
        """The field's value in the episode's first observation (the start pose)."""
        return self._first[self.layout[name]].copy()


class Motion(Protocol):
    """A scripted policy: reset per episode, then one 7-d action per observation."""

    steps: int

    def reset(self, rng: np.random.Generator, info: dict[str, Any]) -> None:
        """Draw this episode's variation (speed, amplitude, cycles, direction, pauses)."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The action for this observation: linear velocity, angular velocity, grip."""


# ----- segments -------------------------------------------------------------------------------


SPEED_MARGIN = 0.9
"""Profiles are stretched so their peak stays within this fraction of the action's full scale:
a clipped action would lose distance (or angle) that the script counts on."""


def _fit_steps(steps: int, linear_per_step: float, angular_per_step: float) -> int:
    """``steps``, or more, so that a profile with peak speeds ``linear_per_step / steps`` (m/s)
    and ``angular_per_step / steps`` (rad/s) stays within SPEED_MARGIN of the action's range."""
    need = max(
        linear_per_step / (SPEED_MARGIN * LINEAR_SPEED),
        angular_per_step / (SPEED_MARGIN * ANGULAR_SPEED),
    )
    return max(int(steps), int(np.ceil(need)), 1)


def _bump(t: np.ndarray | float) -> np.ndarray | float:
    """Velocity profile on [0, 1] with unit integral that starts and ends at rest."""
    return 1.0 - np.cos(2.0 * np.pi * t)


@dataclass
class Segment:
    """A piece of a script lasting ``steps`` control steps; ``grip`` None keeps the grip."""

    steps: int
    grip: float | None = None

    def start(self, view: View) -> None:
        """Called at the segment's first step, with the observation then."""

    def velocity(self, k: int, view: View, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """World-frame (linear m/s, angular rad/s) at step ``k`` of the segment."""
        return np.zeros(3), np.zeros(3)


def hold(steps: int, grip: float | None = None) -> Segment:
    """Keep the hand still (the grip may change at the first step)."""
    return Segment(steps, grip)


def grip(closed: bool, steps: int = 2) -> Segment:
    """Close (grasping the nearest graspable) or open the hand, holding still."""
    return Segment(steps, GRIP_CLOSED if closed else GRIP_OPEN)


@dataclass
class Move(Segment):
    """Translate by ``delta`` (m, world) with a smooth velocity profile; optionally rotate by
    ``turn`` (rotation vector, rad, world) over the same steps."""

    delta: np.ndarray = field(default_factory=lambda: np.zeros(3))
    turn: np.ndarray = field(default_factory=lambda: np.zeros(3))
    height: Callable[[View], float] | None = None
    keep_height: bool = False
    _level: float | None = None

    def __post_init__(self) -> None:
        peak = 2.0 / DEFAULT_DT  # the bump's peak is twice its mean
        self.steps = _fit_steps(
            self.steps, peak * np.linalg.norm(self.delta), peak * np.linalg.norm(self.turn)
        )

    def start(self, view: View) -> None:
        self._level = float(view["tip_pos"][2]) if self.keep_height else None

    def velocity(self, k: int, view: View, dt: float) -> tuple[np.ndarray, np.ndarray]:
        total = self.steps * dt
        scale = float(_bump((k + 0.5) / self.steps)) / total
        lin = np.asarray(self.delta) * scale
        level = self.height(view) if self.height is not None else self._level
        if level is not None:
            lin[2] = (level - view["tip_pos"][2]) / (HEIGHT_TIME_STEPS * dt)
        return lin, np.asarray(self.turn) * scale


HEIGHT_TIME_STEPS = 3
"""Control steps over which a held height is restored: fast enough to follow a 2 mm press into
a surface, slow enough not to bounce on it."""


def move(
    delta: Sequence[float],
    steps: int,
    turn: Sequence[float] = (0, 0, 0),
    height: Callable[[View], float] | None = None,
    keep_height: bool = False,
) -> Move:
    """Translate by ``delta`` (and rotate by ``turn``) in ``steps`` control steps; with
    ``height`` the tip's height follows ``height(view)`` instead of ``delta[2]``, with
    ``keep_height`` it stays at its height when the segment starts."""
    return Move(steps, None, np.asarray(delta, float), np.asarray(turn, float), height, keep_height)


def rotate(turn: Sequence[float], steps: int) -> Move:
    """Rotate by the rotation vector ``turn`` (rad, world frame) about the hand's origin."""
    return Move(steps, None, np.zeros(3), np.asarray(turn, float))


@dataclass
class Oscillate(Segment):
    """Go out and back along ``axis`` (m) and/or about ``turn_axis`` (rad), ``cycles`` times:
    offset(t) = amplitude * (1 - cos(2 pi cycles t)) / 2, so it starts and ends at rest."""

    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))
    turn_axis: np.ndarray = field(default_factory=lambda: np.zeros(3))
    cycles: float = 2.0

    def __post_init__(self) -> None:
        peak = np.pi * self.cycles / DEFAULT_DT
        self.steps = _fit_steps(
            self.steps, peak * np.linalg.norm(self.axis), peak * np.linalg.norm(self.turn_axis)
        )

    def velocity(self, k: int, view: View, dt: float) -> tuple[np.ndarray, np.ndarray]:
        total = self.steps * dt
        w = 2.0 * np.pi * self.cycles / total
        s = 0.5 * w * np.sin(w * (k + 0.5) * dt)
        return np.asarray(self.axis) * s, np.asarray(self.turn_axis) * s


def oscillate(
    axis: Sequence[float], cycles: float, steps: int, turn: Sequence[float] = (0, 0, 0)
) -> Oscillate:
    """``cycles`` out-and-back swings of peak-to-peak ``axis`` (m) and ``turn`` (rad)."""
    return Oscillate(steps, None, np.asarray(axis, float), np.asarray(turn, float), cycles)


@dataclass
class Circle(Segment):
    """Circles of ``radius`` in the plane of unit vectors ``u``, ``v``, starting at rest: the
    centre is ``radius`` along -u from the start; optional ``turn_axis`` oscillation with it."""

    u: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    v: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    radius: float = 0.02
    cycles: float = 2.0
    turn_axis: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        peak = 2.0 * np.pi * self.cycles / DEFAULT_DT
        self.steps = _fit_steps(
            self.steps, peak * self.radius, 0.5 * peak * np.linalg.norm(self.turn_axis)
        )

    def velocity(self, k: int, view: View, dt: float) -> tuple[np.ndarray, np.ndarray]:
        total = self.steps * dt
        w = 2.0 * np.pi * self.cycles / total
        theta = w * (k + 0.5) * dt
        lin = self.radius * w * (-np.sin(theta) * self.u + np.cos(theta) * self.v)
        ang = 0.5 * w * np.sin(theta) * np.asarray(self.turn_axis)
        return lin, ang


def circle(
    u: Sequence[float],
    v: Sequence[float],
    radius: float,
    cycles: float,
    steps: int,
    turn: Sequence[float] = (0, 0, 0),
) -> Circle:
    """``cycles`` circles of ``radius`` (m) in the u-v plane, optionally swinging ``turn``."""
    return Circle(
        steps,
        None,
        np.asarray(u, float),
        np.asarray(v, float),
        radius,
        cycles,
        np.asarray(turn, float),
    )


REACH_TIME_STEPS = 3
"""Time constant (control steps) of the reach controller near its goal: the hand closes most of
a remaining error within a few steps without overshooting on its drive's lag."""


@dataclass
class Reach(Segment):
    """Bring the observed point ``field_name`` to the target ``target(view0)`` (fixed at the
    segment's start), with a proportional controller capped at ``speed`` m/s."""

    target: Callable[[View], np.ndarray] = field(default=lambda v: v["tip_pos"])
    field_name: str = "tip_pos"
    speed: float = 0.15
    goal: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def start(self, view: View) -> None:
        self.goal = np.asarray(self.target(view), float)

    def velocity(self, k: int, view: View, dt: float) -> tuple[np.ndarray, np.ndarray]:
        error = self.goal - view[self.field_name]
        lin = error / (REACH_TIME_STEPS * dt)
        norm = float(np.linalg.norm(lin))
        if norm > self.speed:
            lin *= self.speed / norm
        return lin, np.zeros(3)


@dataclass
class Orbit(Segment):
    """Carry the tip round a vertical axis through ``centre(view)`` (fixed at the start) by
    ``angle`` (rad), with the bump profile, correcting towards the arc: a door's handle path.
    With ``follow`` the hand also turns about the vertical by that fraction of the angle (a
    wrist that turns part of the way with the handle it holds)."""

    centre: Callable[[View], np.ndarray] = field(default=lambda v: v["tip_pos"])
    angle: float = 1.0
    follow: float = 0.0
    _pivot: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _arm: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        self.steps = _fit_steps(self.steps, 2.0 / DEFAULT_DT * abs(self.angle) * MAX_ARM, 0.0)

    def start(self, view: View) -> None:
        self._pivot = np.asarray(self.centre(view), float)
        self._arm = view["tip_pos"] - self._pivot
        self._arm[2] = 0.0

    def _point(self, fraction: float) -> np.ndarray:
        phi = self._phase(fraction)
        c, s = np.cos(phi), np.sin(phi)
        x, y = self._arm[0], self._arm[1]
        return self._pivot + np.array([c * x - s * y, s * x + c * y, 0.0])

    def velocity(self, k: int, view: View, dt: float) -> tuple[np.ndarray, np.ndarray]:
        here, ahead = self._point(k / self.steps), self._point((k + 1) / self.steps)
        lin = (ahead - here) / dt + (here - view["tip_pos"]) / (REACH_TIME_STEPS * dt)
        lin[2] = 0.0
        turn = self.follow * (self._phase((k + 1) / self.steps) - self._phase(k / self.steps))
        return lin, np.array([0.0, 0.0, turn / dt])

    def _phase(self, fraction: float) -> float:
        """The arc's angle (rad) at ``fraction`` of the segment: the bump profile's integral."""
        return self.angle * (fraction - np.sin(2 * np.pi * fraction) / (2 * np.pi))


MAX_ARM = 0.4
"""Longest orbit radius (m) a script uses (a door's handle is 34 cm from its hinge): orbits are
stretched so the handle's peak speed on it stays within the action's range."""


# ----- scripts --------------------------------------------------------------------------------

Plan = Callable[[np.random.Generator], list[Segment]]


class Script:
    """A :class:`Motion` that plays the segments a plan draws from the episode's generator.

    With ``plan=None`` and a ``planner`` (what :func:`mcenv.scripts.motion_for` gives) the plan
    is ``planner(task)`` for the task variant named by the reset ``info`` (``info["task"]``,
    ``info["variant"]``), so reset the motion with the info the env's ``reset`` returned: the
    env draws the variant (its objects).
    """

    def __init__(
        self,
        plan: Plan | None,
        layout: dict[str, slice] | None = None,
        dt: float = DEFAULT_DT,
        planner: Callable[[Any], Plan] | None = None,
    ) -> None:
        self.plan = plan
        self.planner = planner
        self.layout = layout or default_layout()
        self.dt = dt
        self.segments: list[Segment] = []
        self.steps = 0
        self._index = 0
        self._k = 0
        self._grip = GRIP_OPEN
        self._first: np.ndarray | None = None

    def reset(self, rng: np.random.Generator, info: dict[str, Any]) -> None:
        """Draw the segments; the grip starts as the episode starts (``info["grip_closed"]``,
        else as the task starts: closed when holding). With
        ``info["min_steps"]``, a still pause first makes the episode at least that long."""
        task = get_task(info["task"], info.get("variant", 0)) if "task" in info else None
        if self.plan is not None:
            plan = self.plan
        elif task is not None and self.planner is not None:
            plan = self.planner(task)
        else:
            raise ValueError(
                "a task's script needs a planner and the reset info's 'task' (and 'variant')"
            )
        self.segments = plan(rng)
        self.steps = sum(s.steps for s in self.segments)
        pad = int(info.get("min_steps", 0)) - self.steps
        if pad > 0:
            self.segments.insert(0, hold(pad))
            self.steps += pad
        self._index = self._k = 0
        self._first = None
        closed = bool(task and (task.start.held is not None or task.start.closed))
        self._grip = GRIP_CLOSED if info.get("grip_closed", closed) else GRIP_OPEN

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The current segment's velocity as an action, then advance one step."""
        action = np.zeros(7)
        action[6] = self._grip
        while self._index < len(self.segments) and self._k >= self.segments[self._index].steps:
            self._index += 1
            self._k = 0
        if self._index >= len(self.segments):
            return action
        seg = self.segments[self._index]
        if self._first is None:
            self._first = np.asarray(obs["state"], dtype=np.float64).copy()
        view = View(obs["state"], self.layout, self._first)
        if self._k == 0:
            seg.start(view)
            if seg.grip is not None:
                self._grip = seg.grip
        lin, ang = seg.velocity(self._k, view, self.dt)
        self._k += 1
        action[:3] = lin / LINEAR_SPEED
        action[3:6] = ang / ANGULAR_SPEED
        action[6] = self._grip
        return np.clip(action, -1.0, 1.0)


__all__ = [
    "Motion",
    "Script",
    "Segment",
    "View",
    "circle",
    "grip",
    "hold",
    "move",
    "oscillate",
    "rotate",
]
