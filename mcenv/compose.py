"""Scripted motions for codes beyond the paper's table, composed from the same primitives.

A target code fixes five things. Its interaction and passive bits pick a *context*: a task
whose start pose brings the hand (or its tool) into the right relation with a passive object —
the cup held in the air over the bowl (no contact), a fist tapping the cup's top (rigid,
brief), holding the cup (rigid, continuous, carried), holding the door's handle (rigid,
continuous, the door turning on its hinge), the spoon in the bowl's contents (soft,
continuous), the knife through the loaf (soft, continuous, a piece cut off). Its recurrence and
DOF bits then pick the kinematics performed in that context: none, one or two translation axes,
none, one or two rotation axes, one-way or repeated (oscillations and circles).
:func:`compose_motion` returns the context's task and the script; :data:`COMPOSABLE_CODES` lists
the codes whose composed scripts the labeller measured as requested (``mcenv compose --check``
measures them again).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mcenv.motions import (
    Orbit,
    Plan,
    Reach,
    Script,
    Segment,
    View,
    circle,
    grip,
    hold,
    move,
    oscillate,
    rotate,
)
from mcenv.taxonomy import MotionCode


class NotComposable(ValueError):
    """Raised for a code no context can perform; the message says which part is missing."""


@dataclass(frozen=True)
class Space:
    """Where a context's kinematics may go: two translation axes with a stroke range (m), two
    rotation axes with an angle range (rad), and the cycles of a repeated motion."""

    axes: tuple[tuple[float, float, float], tuple[float, float, float]]
    stroke: tuple[float, float]
    turns: tuple[tuple[float, float, float], tuple[float, float, float]]
    angle: tuple[float, float]
    cycle_steps: tuple[int, int] = (16, 22)


VIBRATION = 0.014
"""Peak-to-peak (m) of a repeated motion that spans no translation axis: above the labeller's
1 cm smallest swing, below its 2 cm smallest significant extent."""


def _n(rng: np.random.Generator, low: int, high: int) -> int:
    return int(rng.integers(low, high + 1))


def _vec(v: tuple[float, float, float]) -> np.ndarray:
    return np.asarray(v, float)


def kinematics(
    rng: np.random.Generator, space: Space, recurrence: int, prismatic: int, revolute: int
) -> list[Segment]:
    """Segments with ``prismatic`` (0-2) translation axes and ``revolute`` (0-2) rotation axes,
    one-way (``recurrence`` 0) or repeated three or four times (1), centred on the start."""
    a1, a2 = (_vec(a) for a in space.axes)
    r1, r2 = (_vec(r) for r in space.turns)
    d = rng.uniform(*space.stroke)
    th = rng.uniform(*space.angle) * float(rng.choice((-1.0, 1.0)))
    out: list[Segment] = []
    if recurrence == 0:
        for k, axis in enumerate((a1, a2)[:prismatic]):
            out += _swing(rng, axis * d, move, centre_back=k + 1 < prismatic)
        for k, axis in enumerate((r1, r2)[:revolute]):
            out += _swing(rng, axis * th, rotate, centre_back=k + 1 < revolute)
        return out or [hold(_n(rng, 20, 30))]
    cycles = int(rng.integers(3, 5))
    steps = cycles * _n(rng, *space.cycle_steps)
    turns = [r1 * th, r2 * th][:revolute] or [np.zeros(3)]
    if prismatic == 2:
        out.append(move(a1 * d / 2, _n(rng, 8, 12)))
        for t in turns:
            out += [rotate(-t / 2, _n(rng, 6, 8)), circle(a1, a2, d / 2, cycles, steps, t)]
            out.append(rotate(t / 2, _n(rng, 6, 8)))
        return out
    lin = a1 * (d if prismatic == 1 else VIBRATION if revolute == 0 else 0.0)
    out.append(move(-lin / 2, _n(rng, 8, 12)))
    for t in turns:
        out += [rotate(-t / 2, _n(rng, 6, 8)), oscillate(lin, cycles, steps, t)]
        out.append(rotate(t / 2, _n(rng, 6, 8)))
    return out


def _swing(
    rng: np.random.Generator,
    span: np.ndarray,
    primitive: Callable[..., Segment],
    centre_back: bool,
) -> list[Segment]:
    """Half a ``span`` back, the whole span forward (one way, centred on the start), and back to
    the centre when another axis follows: axes done one at a time form a cross, whose principal
    extents are the spans themselves (an L's second extent is only 0.7 of its legs)."""
    out = [primitive(-span / 2, _n(rng, 8, 12)), primitive(span, _n(rng, 16, 22))]
    if centre_back:
        out.append(primitive(-span / 2, _n(rng, 8, 12)))
    return out


@dataclass(frozen=True)
class Context:
    """A task whose start sets the interaction and passive bits, and the kinematics it allows."""

    task: str
    interaction: str
    passive: str
    space: Space
    before: Callable[[np.random.Generator], list[Segment]] = lambda rng: []
    after: Callable[[np.random.Generator], list[Segment]] = lambda rng: [hold(4)]
    prismatic: tuple[int, ...] = (0, 1, 2)
    revolute: tuple[int, ...] = (0, 1, 2)
    recurrence: tuple[int, ...] = (0, 1)

    def plan(self, code: MotionCode) -> Plan:
        _, rec, pri, rev, _ = code.components

        def plan(rng: np.random.Generator) -> list[Segment]:
            return [
                *self.before(rng),
                *kinematics(rng, self.space, rec, pri, rev),
                *self.after(rng),
            ]

        return plan

    def allows(self, code: MotionCode) -> bool:
        """Whether this context can perform ``code``."""
        i, _, _, _, s = code.parts
        _, rec, pri, rev, _ = code.components
        return (
            i == self.interaction
            and s == self.passive
            and rec in self.recurrence
            and pri in self.prismatic
            and rev in self.revolute
        )


_AIR = Space(((1, 0, 0), (0, 0, 1)), (0.05, 0.07), ((0, 0, 1), (1, 0, 0)), (0.5, 0.7))
"""The cup held 12 cm over the bowl: along x and up, turning about the vertical and x."""

_CARRY = Space(((0, 1, 0), (0, 0, 1)), (0.05, 0.07), ((0, 0, 1), (0, 1, 0)), (0.5, 0.7))
"""The cup in the hand 15 cm over the counter: along y and z, turning about z and y."""

_STIR = Space(((1, 0, 0), (0, 1, 0)), (0.024, 0.028), ((0, 0, 1), (1, 0, 0)), (0.24, 0.28))
"""The spoon's bowl in the bowl's contents: small strokes and turns that keep it off the walls."""

_DOOR = Space(((1, 0, 0), (0, 1, 0)), (0.0, 0.0), ((0, 0, 1), (0, 1, 0)), (0.25, 0.3), (22, 28))
"""Holding the door's handle: the door's arc gives the translation; the wrist turns at the grasp
(the grasp is a ball joint)."""


DOOR_ABOVE_HANDLE = 0.12
"""Height (m) the composed door motions first rise above the handle and come down from (the
open_door task now starts with the hand at the handle): the 12 cm approach the door context
was measured with, whose vertical axis its one-way codes rely on (its 0.8-1.0 rad arcs alone
are one axis)."""


def _handle(v: View) -> np.ndarray:
    return v.first("tip_pos")


def _door_before(rng: np.random.Generator) -> list[Segment]:
    return [
        move((0.0, 0.0, DOOR_ABOVE_HANDLE), _n(rng, 14, 18)),
        Reach(_n(rng, 14, 20), None, _handle, speed=0.15),
        grip(True, _n(rng, 3, 5)),
    ]


def _door_context(recurrence: int) -> Callable[[np.random.Generator], list[Segment]]:
    """Swing the door open once, or open and shut and open again (a repeated arc)."""
    from mcenv.scripts import door_hinge

    def after(rng: np.random.Generator) -> list[Segment]:
        angle = rng.uniform(0.8, 1.0)
        if recurrence == 0:
            return [Orbit(_n(rng, 40, 55), None, door_hinge, angle), hold(3), grip(False, 3)]
        swings = [Orbit(_n(rng, 24, 30), None, door_hinge, a) for a in (angle, -angle) * 2]
        return [*swings, hold(3), grip(False, 3)]

    return after


TAP_STROKE = 0.026
"""Stroke (m) of the fist's taps on the cup's top: above the labeller's 2 cm axis, so a tap is a
translation axis (the tap context starts at one DOF)."""

TAP_PRESS = 0.002
"""How far (m) the fist's lowest point goes below the cup's top: a touch that leaves it still."""

_TAP = Space(((0, 0, 1), (1, 0, 0)), (TAP_STROKE, TAP_STROKE), ((0, 0, 1), (0, 1, 0)), (0.4, 0.6))
"""A fist over the cup: taps along z (the swing's low point on the cup's top), strokes along x,
turns about z and y (neither dips the fingers)."""


TAP_CLEAR = 0.06
"""How far (m) the open hand first rises from the rotate task's start (round the cup's top)
before it closes: the grasp point then lies 8 cm from the cup's centre, out of grasp reach."""


def _tap_before(rng: np.random.Generator) -> list[Segment]:
    """Rise out of grasp reach, close the fist and bring it to where the taps' low point is
    TAP_PRESS into the cup's top."""
    from mcenv.scripts import CUP_HALF_HEIGHT, FINGER_BELOW_GRASP

    rise = CUP_HALF_HEIGHT + FINGER_BELOW_GRASP + TAP_STROKE / 2 - TAP_PRESS

    def over(v: View) -> np.ndarray:
        return v["passive_pos"] + (0.0, 0.0, rise)

    return [
        move((0.0, 0.0, TAP_CLEAR), _n(rng, 8, 12)),
        grip(True, _n(rng, 3, 5)),
        Reach(_n(rng, 10, 14), None, over, speed=0.08),
    ]


_CONTEXTS: tuple[Context, ...] = (
    Context("rotate", "100", "0", _TAP, before=_tap_before, prismatic=(1, 2)),
    Context("pour", "000", "0", _AIR),
    Context("shake_revolute", "101", "0", _CARRY),
    Context("mix", "111", "0", _STIR, before=lambda rng: [move((0, 0, -0.006), 6)]),
)


def _door_plan(code: MotionCode) -> Plan:
    _, rec, _, rev, _ = code.components

    def plan(rng: np.random.Generator) -> list[Segment]:
        turns = kinematics(rng, _DOOR, 0, 0, rev) if rev else []
        return [*_door_before(rng), *turns, *_door_context(rec)(rng)]

    return plan


CUT_TASK = "cut"
"""The cut context: the knife held over the loaf with a cut plane over the board's edge."""

CUT_ENTRY = 0.03
"""Depth (m) under the loaf's top where a composed cut saws or turns before going through."""


def _cut_plan(code: MotionCode) -> Plan:
    """Knife into the loaf at the cut plane, then saw (along the blade, x) or chop (z) repeatedly,
    or slide along the blade once, or roll the blade about its length, then through to the board:
    the piece beyond the plane falls free."""
    from mcenv.scripts import cut_target
    from mcenv.tasks import get_task

    _, rec, pri, rev, _ = code.components
    plane = get_task(CUT_TASK).start.cut_plane or 0

    def plan(rng: np.random.Generator) -> list[Segment]:
        out: list[Segment] = [
            hold(_n(rng, 2, 4)),
            Reach(_n(rng, 10, 14), None, cut_target(plane, CUT_ENTRY), speed=0.08),
        ]
        saw = np.array([1.0, 0.0, 0.0]) if pri == 2 else np.array([0.0, 0.0, 1.0])
        if rec:
            cycles = int(rng.integers(3, 5))
            stroke = saw * rng.uniform(0.03, 0.04) if pri == 2 else saw * rng.uniform(0.02, 0.025)
            out += [move(-stroke / 2, 8), oscillate(stroke, cycles, cycles * _n(rng, 12, 16))]
        elif pri == 2:
            out.append(move(saw * rng.uniform(0.03, 0.04) * _sign(rng), _n(rng, 14, 18)))
        if rev:
            out.append(rotate((-rng.uniform(0.24, 0.3), 0.0, 0.0), _n(rng, 10, 14)))
        out += [
            Reach(_n(rng, 25, 35), None, cut_target(plane), speed=rng.uniform(0.05, 0.08)),
            hold(_n(rng, 4, 8)),
        ]
        return out

    return plan


def _sign(rng: np.random.Generator) -> float:
    return float(rng.choice((-1.0, 1.0)))


def compose_plan(code: MotionCode | str) -> tuple[str, Plan]:
    """The context task and the plan for ``code``; NotComposable when none performs it."""
    target = MotionCode.parse(code)
    i, _, p, _, s = target.parts
    if i == "101" and s == "1" and p == "11":
        return "open_door", _door_plan(target)
    if i == "111" and s == "1" and p != "00" and target.parts[3] != "11":
        return CUT_TASK, _cut_plan(target)
    for ctx in _CONTEXTS:
        if ctx.allows(target):
            return ctx.task, ctx.plan(target)
    have = sorted({f"{c.interaction}-*-*-*-{c.passive}" for c in _CONTEXTS})
    raise NotComposable(
        f"no composed motion for {target}: contexts cover {', '.join(have)}, 101-*-11-*-1 "
        "and 111-*-01|11-00|01-1"
    )


def compose_motion(
    code: MotionCode | str, layout: dict[str, slice] | None = None, dt: float | None = None
) -> tuple[str, Script]:
    """A (task name, scripted motion) that performs ``code`` (reset the env with that task)."""
    from mcenv.motions import DEFAULT_DT

    task, plan = compose_plan(code)
    return task, Script(plan, layout, dt or DEFAULT_DT)


COMPOSABLE_CODES: tuple[str, ...] = (
    "000-0-00-00-0",
    "000-0-00-01-0",
    "000-0-00-11-0",
    "000-0-01-00-0",
    "000-0-01-01-0",
    "000-0-01-11-0",
    "000-0-11-00-0",
    "000-0-11-01-0",
    "000-0-11-11-0",
    "000-1-00-00-0",
    "000-1-00-01-0",
    "000-1-00-11-0",
    "000-1-01-00-0",
    "000-1-01-01-0",
    "000-1-01-11-0",
    "000-1-11-00-0",
    "000-1-11-01-0",
    "000-1-11-11-0",
    "100-0-01-00-0",
    "100-0-01-01-0",
    "100-0-01-11-0",
    "100-0-11-01-0",
    "100-0-11-11-0",
    "100-1-01-00-0",
    "100-1-01-01-0",
    "100-1-01-11-0",
    "101-0-00-00-0",
    "101-0-00-01-0",
    "101-0-00-11-0",
    "101-0-01-00-0",
    "101-0-01-01-0",
    "101-0-01-11-0",
    "101-0-11-00-0",
    "101-0-11-00-1",
    "101-0-11-01-0",
    "101-0-11-01-1",
    "101-0-11-11-0",
    "101-0-11-11-1",
    "101-1-00-00-0",
    "101-1-00-01-0",
    "101-1-00-11-0",
    "101-1-01-00-0",
    "101-1-01-01-0",
    "101-1-01-11-0",
    "101-1-11-00-0",
    "101-1-11-00-1",
    "101-1-11-01-0",
    "101-1-11-01-1",
    "101-1-11-11-0",
    "101-1-11-11-1",
    "111-0-00-00-0",
    "111-0-00-01-0",
    "111-0-00-11-0",
    "111-0-01-00-0",
    "111-0-01-00-1",
    "111-0-01-01-0",
    "111-0-01-01-1",
    "111-0-01-11-0",
    "111-0-11-00-0",
    "111-0-11-00-1",
    "111-0-11-01-0",
    "111-0-11-01-1",
    "111-0-11-11-0",
    "111-1-00-00-0",
    "111-1-00-01-0",
    "111-1-01-00-0",
    "111-1-01-00-1",
    "111-1-01-01-0",
    "111-1-01-01-1",
    "111-1-11-00-0",
    "111-1-11-00-1",
    "111-1-11-01-0",
    "111-1-11-01-1",
    "111-1-11-11-0",
)
"""The composed codes the labeller measured as requested on seeds 0-5 each (``mcenv compose
--check --seeds 6`` measures them again). Of the 80 codes the contexts attempt, six are left
out: 100-0-11-00-0 measured 100-0-00-00-0; the fist's repeated circles over the cup (100-1-11-*)
dragged it along (passive 1); the spoon's repeated two-axis turns in the contents
(111-1-00-11-0, 111-1-01-11-0) measured 111-0-00-00-0 and 111-1-01-00-0."""


def candidate_codes() -> list[MotionCode]:
    """Every valid code some context can attempt (not all of them come out as requested)."""
    out = []
    for code in MotionCode.all():
        try:
            compose_plan(code)
        except NotComposable:
            continue
        out.append(code)
    return out


def measure_composed(code: MotionCode | str, seeds: int = 3) -> list[MotionCode]:
    """Run the composed motion for ``code`` over seeds 0..seeds-1 as a demo runs it (the same
    episode as ``record_composed``, without rendering); the measured codes."""
    from mcenv.demos import run_episode
    from mcenv.env import MotionCodeKitchenEnv

    target = MotionCode.parse(code)
    env = MotionCodeKitchenEnv()
    try:
        task, motion = compose_motion(target, env.state_layout, env.dt)
        measured = []
        for seed in range(seeds):
            info, _, _ = run_episode(env, task, seed, motion=motion)
            measured.append(MotionCode.parse(info["executed_code"]))
    finally:
        env.close()
    return measured
