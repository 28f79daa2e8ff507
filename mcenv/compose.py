"""Motion synthesis: a motion built from primitives with drawn parameters, whose code follows
from those parameters by the definitions (``docs/synthesis.md``).

A code's interaction and passive bits pick a *context* (:data:`SYNTHS`): what the active unit
does to the passive object, set up by the scene the seed draws (a task variant's objects and a
start pose):

- ``hover`` (000, passive still): a held cup or shaker moved in the air over a bowl or plate;
- ``tap`` (100, still): a closed fist touching the top of a standing cup or a plate and leaving
  it, vertically (the object is pressed into the counter, never pushed along it);
- ``carry`` (101, carried): a cup or shaker held in the hand, so it moves rigidly with it;
- ``door`` (101, jointed): the hand holding the door's handle while the door turns on its hinge;
- ``drawer`` (101, jointed): the hand holding the drawer's handle, pulling and pushing it
  along its slide;
- ``press`` (100, jointed): the closed fist pressing a push button and leaving it, the cap
  moving on its slide while pressed;
- ``dab`` (110, still): the spoon dipped into the heavy bowl's contents and lifted out;
- ``chop`` (110, free): the knife chopped into the loaf and lifted out, the last chop through:
  the severed piece falls free;
- ``stir`` (111, still): the spoon kept in the contents;
- ``cut`` (111, free): the knife kept in the loaf until the piece falls free.

Its recurrence and DOF bits then fix the kinematics performed in that context: repeated three to
five times at one place, or one way (a path that never returns to where it was); translation
along none, one or two axes and rotation about none, one or two axes, each amplitude well clear
of what is significant (1 cm, 0.2 rad) or insignificant (under 1 cm, no rotation). A touch
context breaks contact between touches (discontinuous); the others keep it (continuous).
:func:`context_for` gives the scene and the plan for a code and a seed,
:func:`reachable_codes` the codes performed, ``mcenv compose --random N`` measures N motions
with random codes and parameters.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mcenv.motions import (
    DEFAULT_DT,
    GRIP_CLOSED,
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
from mcenv.scene import LOAF_HALF_HEIGHT
from mcenv.scripts import (
    BLADE_INSET,
    DOOR_SWING,
    PRESS_CLEAR,
    PRESS_WITHDRAW,
    button_target,
    cut_target,
    door_hinge,
    press_segments,
)
from mcenv.tasks import Start, get_task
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


VIBRATION = 0.008
"""Peak-to-peak (m) of a repeated motion that spans no translation axis: above the labeller's
6 mm smallest swing (CYCLE_MIN_SWING), below its 1 cm smallest significant extent
(PRISMATIC_MIN_EXTENT), by 2 mm on each side (the hand's lag and compliance are 1-3 mm)."""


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


def _space_plan(
    space: Space,
    before: Callable[[np.random.Generator], list[Segment]] = lambda rng: [],
    after: Callable[[np.random.Generator], list[Segment]] = lambda rng: [hold(4)],
) -> Callable[[MotionCode, Scene], Plan]:
    """Plans that play ``before``, then the :func:`kinematics` of the code in ``space``, then
    ``after`` (a context that holds its contact, or its distance, throughout)."""

    def build(code: MotionCode, scene: Scene) -> Plan:
        _, rec, pri, rev, _ = code.components

        def plan(rng: np.random.Generator) -> list[Segment]:
            return [*before(rng), *kinematics(rng, space, rec, pri, rev), *after(rng)]

        return plan

    return build


_AIR = Space(((1, 0, 0), (0, 0, 1)), (0.05, 0.07), ((0, 0, 1), (1, 0, 0)), (0.5, 0.7))
"""The cup held 12 cm over the bowl: along x and up, turning about the vertical and x."""

_CARRY = Space(((0, 1, 0), (0, 0, 1)), (0.05, 0.07), ((0, 0, 1), (0, 1, 0)), (0.5, 0.7))
"""The cup in the hand 15 cm over the counter: along y and z, turning about z and y."""

_STIR = Space(((1, 0, 0), (0, 1, 0)), (0.026, 0.03), ((0, 0, 1), (1, 0, 0)), (0.3, 0.34))
"""The spoon's bowl in the bowl's contents: small strokes and turns that keep it off the walls."""

_DOOR = Space(((1, 0, 0), (0, 1, 0)), (0.0, 0.0), ((0, 0, 1), (0, 1, 0)), (0.3, 0.35), (22, 28))
"""Holding the door's handle: the door's arc gives the translation; the wrist turns at the grasp
(the grasp is a ball joint). The leaf presses a finger from 0.7-1.1 rad of swing on and twists
the hand by up to 0.24 rad about the vertical: turns drawn from 0.25 rad measured a second axis
of 0.19 under it (compose --random 2000 --seed 5), so they are drawn from 0.3. That twist is why
the door has no code whose hand keeps its orientation (docs/codes-left-out.md)."""


def _door_before(rng: np.random.Generator) -> list[Segment]:
    """The open_door task starts with the open hand round the handle: close it (no approach)."""
    return [grip(True, _n(rng, 3, 5))]


DOOR_REPEATED_SWING = (1.3, 1.5)
"""Radians of each of the repeated swings: less than a one-way swing, so four swings stay
smooth (the hand's orientation wobbles on fast wide swings), and still an arc whose sagitta is
over 16% of its chord (tan(angle / 4) / 2)."""


def _door_context(recurrence: int) -> Callable[[np.random.Generator], list[Segment]]:
    """Swing the door open once by DOOR_SWING, or open and shut and open again (a repeated
    arc): the arc alone spans the two translation axes."""

    def after(rng: np.random.Generator) -> list[Segment]:
        angle = rng.uniform(*DOOR_SWING)
        if recurrence == 0:
            return [Orbit(_n(rng, 40, 55), None, door_hinge, angle), hold(3), grip(False, 3)]
        angle = rng.uniform(*DOOR_REPEATED_SWING)
        swings = [Orbit(_n(rng, 42, 48), None, door_hinge, a) for a in (angle, -angle) * 2]
        return [*swings, hold(3), grip(False, 3)]

    return after


def _door_plan(code: MotionCode) -> Plan:
    _, rec, _, rev, _ = code.components

    def plan(rng: np.random.Generator) -> list[Segment]:
        turns = kinematics(rng, _DOOR, 0, 0, rev) if rev else []
        return [*_door_before(rng), *turns, *_door_context(rec)(rng)]

    return plan


_DRAWER = Space(
    ((1, 0, 0), (0, 1, 0)), (0.04, 0.05), ((0, 0, 1), (1, 0, 0)), (0.35, 0.45), (22, 28)
)
"""Holding the drawer's handle: pulled out and pushed in along its slide (x); the wrist turns
about the vertical or rolls about the slide's axis at the grasp (a ball joint), the fingers
staying round the bar (a pitch would swing the palm, 6 cm behind the grasp, down to the
counter). The fingers' grip on the bar holds the wrist back: turns drawn at 0.3 rad measured
0.25 when repeated with the strokes, so they are drawn from 0.35."""

DRAWER_EULER = (-90.0, 0.0, 90.0)
"""The hand's orientation at the drawer's handle: fingers forward (+x), closing up and down
round the horizontal bar, the palm 6 cm behind it and the fingertips 2 cm short of the
drawer's front."""

DRAWER_STARTS = ((-0.035, 0.0), (-0.04, 0.04), (-0.035, -0.04))
"""(drawer slide (m), grasp point along the handle (m)) of the drawer scenes: the drawer
3.5-4 cm open, held at the middle of the bar or 4 cm to either side. A stroke centred on the
start (up to 2.5 cm each way) neither shuts the drawer nor brings the palm, 7 cm in front of
the handle and 11 cm tall, within 1.5 cm of the sink's back wall (assets/sink.xml, 15 cm in
front of the closed handle)."""


def _drawer_plan(code: MotionCode) -> Plan:
    """Close the open hand on the drawer's handle (it starts round it), then pull and push the
    drawer along its slide with any wrist turns (:func:`kinematics`, one translation axis),
    and let go: the hand's path is the slide's line, the drawer moves on its own joint."""
    _, rec, _, rev, _ = code.components

    def plan(rng: np.random.Generator) -> list[Segment]:
        moves = kinematics(rng, _DRAWER, rec, 1, rev)
        return [grip(True, _n(rng, 3, 5)), *moves, hold(3), grip(False, 3)]

    return plan


def _sign(rng: np.random.Generator) -> float:
    return float(rng.choice((-1.0, 1.0)))


# ----- scenes: the objects and start pose a composed motion uses -------------------------------


@dataclass(frozen=True)
class Scene:
    """A registered task variant whose objects a composed motion uses, and the start pose it
    begins from (``None``: the task's own). Which scene of a context an episode uses is drawn
    from its seed, so one code is performed with several objects and places."""

    task: str
    variant: int = 0
    start: Start | None = None


def _start(task: str, variant: int = 0, **fields: Any) -> Start:
    """The start pose of ``task``'s variant with ``fields`` replaced."""
    return replace(get_task(task, variant).start, **fields)


# ----- touch and go: brief or broken contact ------------------------------------------------


@dataclass(frozen=True)
class Touch:
    """How a context makes and breaks contact: the touching point (what ``tip_pos`` tracks, less
    ``below``) comes down along -z from ``gap`` above the passive object's surface (``surface``
    above its observed centre) to ``depth`` past it, and back up. ``lateral`` is the axis of a
    second translation in the air between touches; ``turns`` the rotation axes (world) and the
    sign that keeps the tool clear of what is below it."""

    soft: bool
    surface: float
    below: float
    depth: float
    lateral: tuple[float, float, float]
    turns: tuple[tuple[float, float, float], tuple[float, float, float]]
    angle: tuple[float, float]
    shift: tuple[float, float] = (0.04, 0.05)


TOUCH_CYCLES = (3, 5)
"""Cycles of a repeated motion (drawn per seed): three or more is well clear of the two full
cycles that make a repetition; one-way motions touch twice and never return."""

STROKE_AXIS = (0.028, 0.034)
"""Stroke (m) of a touch that is a translation axis: well above the 1 cm of a significant
extent."""

STROKE_VIBRATION = (0.0075, 0.0085)
"""Stroke (m) of a repeated touch that spans no translation axis: a swing of more than 6 mm
(CYCLE_MIN_SWING), an extent of less than 1 cm (PRISMATIC_MIN_EXTENT)."""

STROKE_SMALL = 0.004
"""Stroke (m) of a one-way rigid touch with no translation axis: with CLEAR_FOR_TURN, the
hand's path between the touches stays under the 1 cm significant extent (8 mm)."""

RIGID_PRESS = 0.005
"""How far (m) past a rigid surface a touch is driven: the surface stops the hand within a
millimetre, and the press makes the contact whatever the hand's lag."""

CLEAR_FOR_TURN = 0.004
"""Lift (m) before a turn in the air after a small touch: a fist turned 0.3-0.4 rad about a
horizontal axis lowers its pads' corner by 4-5.3 mm, under the 8 mm this and STROKE_SMALL give."""


def _turn_swings(
    rng: np.random.Generator, turns: list[np.ndarray], one_sided: int = -1
) -> list[Segment]:
    """Each turn as a swing centred on the start orientation (half back, whole forward, half
    back), one axis after another, and back where they started: a cross whose principal extents
    are the turn angles themselves (an L's second extent is only 0.7 of its legs). Turn number
    ``one_sided`` goes out and back from the start instead (a T: the same extents)."""
    out: list[Segment] = []
    for k, t in enumerate(turns):
        steps = _n(rng, 6, 8)
        if k == one_sided:
            out += [rotate(t, 2 * steps), rotate(-t, 2 * steps)]
        else:
            out += [rotate(-t / 2, steps), rotate(t, 2 * steps), rotate(-t / 2, steps)]
    return out


def _hover(touch: Touch, gap: float, offset: np.ndarray) -> Callable[[View], np.ndarray]:
    def target(v: View) -> np.ndarray:
        return v["passive_pos"] + offset + (0.0, 0.0, touch.surface + touch.below + gap)

    return target


def touch_kinematics(
    rng: np.random.Generator, touch: Touch, recurrence: int, prismatic: int, revolute: int
) -> list[Segment]:
    """Touches with ``prismatic`` (0-2) translation axes and ``revolute`` (0-2) rotation axes:
    repeated three to five times at one place (``recurrence`` 1), or twice (0: the
    manipulation phase, first to last contact, holds 1.5 swings of the touch, a shift between
    the touches, turns in the air out and back once, so the second touch is square: a tilted
    fist's edge tipped the cup). Every touch is left again, the last one too: a touch held to
    the end of the record would make the contact's duration depend on when recording stops
    (rest padded after it, still touching, measured it continuous). Contact is broken between
    touches (discontinuous)."""
    if prismatic == 0:
        stroke = rng.uniform(*STROKE_VIBRATION) if recurrence else STROKE_SMALL
    else:
        stroke = rng.uniform(*STROKE_AXIS)
    gap = stroke - touch.depth if touch.soft else stroke
    depth = touch.depth if touch.soft else RIGID_PRESS
    lateral = _vec(touch.lateral) * rng.uniform(*touch.shift)
    th = rng.uniform(*touch.angle)
    turns = [_vec(r) * th for r in touch.turns][:revolute]
    down = np.array([0.0, 0.0, -(gap + depth)])
    offset = -lateral / 2 if prismatic == 2 else np.zeros(3)
    out: list[Segment] = [Reach(_n(rng, 8, 12), None, _hover(touch, gap, offset), speed=0.05)]

    def tap() -> list[Segment]:
        steps = _n(rng, 6, 8)
        return [move(down, steps), hold(_n(rng, 2, 3)), move(-down, steps), hold(_n(rng, 4, 6))]

    if recurrence:
        cycles = _n(rng, *TOUCH_CYCLES)
        for _ in range(cycles):
            out += tap()
            if prismatic == 2:
                out += [move(lateral, _n(rng, 10, 14)), move(-lateral, _n(rng, 10, 14))]
            out += _turn_swings(rng, turns)
        return out
    out += tap()
    if turns and prismatic == 0:
        out.append(move((0.0, 0.0, CLEAR_FOR_TURN), _n(rng, 5, 7)))
    if prismatic == 2:
        out.append(move(lateral, _n(rng, 12, 16)))
    out += _turn_swings(rng, turns)
    if turns and prismatic == 0:
        out.append(move((0.0, 0.0, -CLEAR_FOR_TURN), _n(rng, 5, 7)))
    out += [hold(_n(rng, 6, 10)), *tap()]
    return out


FIST_BELOW_GRASP = 0.01
"""How far (m) the closed fingers reach below the hand's grasp point (assets/hand.xml)."""

_FIST_TURNS = ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0))

_TAP_CUP = Touch(False, 0.045, FIST_BELOW_GRASP, 0.0, (1, 0, 0), _FIST_TURNS, (0.3, 0.4))
"""The fist over the cup's top (4.5 cm above its centre, assets/cup.xml)."""

_TAP_PLATE = Touch(False, 0.004, FIST_BELOW_GRASP, 0.0, (1, 0, 0), _FIST_TURNS, (0.3, 0.4))
"""The fist over the plate's top (4 mm above its centre, assets/plate.xml)."""

BOWL_CONTENTS_ABOVE_CENTRE = 0.0316
"""Height (m) of the contents' top over the bowl's mass centre: the top at 4.8 cm over its
origin, the centre of its 1.2 kg bottom and 0.8 kg of walls at 1.64 cm (assets/bowl.xml)."""

DAB_DEPTH = 0.009
"""How far (m) a dab takes the spoon's bowl into the contents: nearly twice the 5 mm a rigid
contact never reaches (every dab here has a 2.8-3.4 cm stroke, a translation axis: a dab with
none would have to go 5-10 mm in and out, docs/codes-left-out.md)."""


_DAB = Touch(
    True,
    BOWL_CONTENTS_ABOVE_CENTRE,
    0.0,
    DAB_DEPTH,
    (1, 0, 0),
    ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0)),
    (0.3, 0.35),
    (0.03, 0.035),
)
"""The spoon over the bowl's contents: dabs 3-3.5 cm apart along x about the centre, turns that
raise its head (about -y) or roll it (about x), so its head (5 cm long) stays off the walls
(12.4 cm apart inside)."""


def hover_start(touch: Touch, code: MotionCode) -> tuple[float, float, float]:
    """The middle of the hover points :func:`touch_kinematics` draws for ``code``, from the
    passive object's centre: the episode starts there, so reaching the exact hover only takes
    out the start's jitter (no approach)."""
    _, rec, pri, _, _ = code.components
    if pri == 0:
        stroke = float(np.mean(STROKE_VIBRATION)) if rec else STROKE_SMALL
    else:
        stroke = float(np.mean(STROKE_AXIS))
    gap = stroke - touch.depth if touch.soft else stroke
    side = -_vec(touch.lateral) * float(np.mean(touch.shift)) / 2 if pri == 2 else np.zeros(3)
    return (float(side[0]), float(side[1]), float(side[2] + gap))


def _tap_scenes(code: MotionCode) -> tuple[Scene, ...]:
    out = []
    for variant, touch in enumerate((_TAP_CUP, _TAP_PLATE)):
        x, y, z = hover_start(touch, code)
        tip = (x, y, z + touch.surface + touch.below)
        out.append(Scene("rotate", variant, _start("rotate", variant, tip=tip, closed=True)))
    return tuple(out)


DAB_PITCH = 20.0
"""Pitch (degrees) of the hand over the bowl for dabs: the spoon's bowl comes down flat."""


def _dab_scenes(code: MotionCode) -> tuple[Scene, ...]:
    x, y, z = hover_start(_DAB, code)
    over = {
        "tip": (x, y, z + BOWL_TIP_ABOVE_CONTENTS),
        "euler": (0.0, DAB_PITCH, 0.0),
    }
    return tuple(Scene(t, v, _start(t, v, **over)) for t, v in (("mix", 0), ("stir", 0)))


BOWL_TIP_ABOVE_CONTENTS = 0.0
"""The bowl's anchor (its ``bowl_tip`` site) is the contents' top (assets/bowl.xml)."""


# ----- presses: a push button pressed and left -------------------------------------------------

PRESS_GAP = (0.028, 0.034)
"""Gap (m) to the button's face the fist draws back to between presses: with the cap's 12 mm
travel, each press-and-return is a 4-5 cm stroke along x (a translation axis, and a swing well
over 6 mm when repeated), and the fist turns in the air clear of the panel (a 0.4 rad yaw brings
the pads' corners 4 mm nearer; the knobs' pointers stand 1.8 cm proud of the caps)."""

PRESS_TURN = (0.3, 0.4)
"""Angle (rad) of a turn of the wrist in the air between presses: a roll about the press's own
axis (x) or a yaw about the vertical, swung about the fist's square orientation, so each press
is square to the cap (the pads' face flat on it)."""

PRESS_SHIFT = (0.03, 0.04)
"""Sideways shift (m) of the fist in the air between presses, towards the other button (7 cm
away) and back: a second translation axis, never over a knob."""

PRESS_CYCLES = (4, 5)
"""Presses of a repeated motion (drawn per seed): three or more full press-and-return cycles
within the phase, against the 1.75 that make a repetition; one-way motions press twice
(there, back, there: under 1.5 cycles)."""


def _press_plan(code: MotionCode, scene: Scene) -> Plan:
    """Presses of the button (the fist starts in front of it, closed): each one a quick push
    past the cap's bottomed-out position and straight back, so the cap moves on its slide while
    pressed and the fist leaves it (brief contact, passive motion on its joint). Four or five
    presses at one place (repeated) or two (one-way); between presses, in the air, a sideways
    shift out and back (two axes) and wrist turns out and back (revolute), after every press or
    once."""
    _, rec, pri, rev, _ = code.components
    side = -1.0 if scene.variant == 0 else 1.0

    def plan(rng: np.random.Generator) -> list[Segment]:
        clear = rng.uniform(*PRESS_CLEAR)
        gap = rng.uniform(*PRESS_GAP)
        th = rng.uniform(*PRESS_TURN)
        turns = [np.array([th, 0.0, 0.0]), np.array([0.0, 0.0, th])][:rev]
        shift = np.array([0.0, side * rng.uniform(*PRESS_SHIFT), 0.0])
        presses = _n(rng, *PRESS_CYCLES) if rec else 2
        out: list[Segment] = [
            hold(1, GRIP_CLOSED),
            Reach(_n(rng, 14, 18), None, button_target(-clear), speed=0.15),
        ]
        for _ in range(presses - 1):
            out += press_segments(rng, clear, gap, (8, 10))
            if pri == 2:
                out += [move(shift, _n(rng, 10, 14)), move(-shift, _n(rng, 10, 14))]
            out += _turn_swings(rng, turns)
            out.append(Reach(_n(rng, 10, 14), None, button_target(-clear), speed=0.15))
        out += press_segments(rng, clear, rng.uniform(*PRESS_WITHDRAW))
        return [*out, hold(_n(rng, 4, 8))]

    return plan


# ----- chops and cuts: the knife in the loaf ----------------------------------------------------

CHOP_CLEAR = 0.015
"""Height (m) over the loaf's top the blade's edge rises to between chops: out of the loaf."""

CHOP_SPEED = (0.2, 0.25)
"""Speed (m/s) of a chop: a 6 cm stroke in about a third of a second."""

CHOP_REST = (16, 20)
"""Control steps the blade rests over the loaf after each lift, so it is in the loaf for well
under half of each chop's time: contact broken for most of the manipulation."""

CHOP_TURN = (0.3, 0.36)
"""Angle (rad) of a turn of the knife in the air between chops: swung +-half about the vertical,
or out and back about -y, which raises the blade's far end (dipping it would take it into the
loaf 1.5 cm below)."""

CHOP_DEPTHS = (0.042, 0.05)
"""Depth (m) under the loaf's top (7 cm high) of a chop that does not cut through: its edge
stays 2 cm over the bottom, beyond the 6 mm at which the piece's weld lets go."""


def _chop_plan(code: MotionCode, plane: int) -> Plan:
    """Chops at cut plane ``plane``, the blade lifted out of the loaf between them, the last one
    down to the board: the piece beyond the plane falls free. Three or four chops at one place
    (repeated), or two, the second after a shift along the blade or a turn (one-way); the blade
    is lifted out after the last one as after the others, so the contact's duration does not
    depend on when recording stops. Turns in the air go out and back, so each chop is square to
    the plane."""
    _, rec, pri, rev, _ = code.components

    def plan(rng: np.random.Generator) -> list[Segment]:
        up = cut_target(plane, -CHOP_CLEAR)
        shift = np.array([rng.uniform(0.025, 0.035) * _sign(rng), 0.0, 0.0])
        th = rng.uniform(*CHOP_TURN)
        turns = [np.array([0.0, 0.0, th]), np.array([0.0, -th, 0.0])][:rev]
        speed = rng.uniform(*CHOP_SPEED)
        out: list[Segment] = [Reach(_n(rng, 8, 12), None, up, speed=0.08)]

        def chop(depth: float | None) -> list[Segment]:
            return [Reach(_n(rng, 15, 18), None, cut_target(plane, depth), speed=speed)]

        def lift() -> list[Segment]:
            return [Reach(_n(rng, 14, 16), None, up, speed=speed), hold(_n(rng, *CHOP_REST))]

        if rec:
            cycles = _n(rng, 3, 4)
            for k in range(cycles):
                out += chop(None if k == cycles - 1 else rng.uniform(*CHOP_DEPTHS))
                if k == cycles - 1:
                    break
                out += lift()
                if pri == 2:
                    out += [move(shift, _n(rng, 8, 10)), move(-shift, _n(rng, 8, 10))]
                out += _turn_swings(rng, turns, one_sided=1)
            return [*out, hold(_n(rng, 4, 6)), *lift()]
        out += [*chop(rng.uniform(*CHOP_DEPTHS)), *lift()]
        if pri == 2:
            out.append(move(shift, _n(rng, 10, 14)))
        out += [*_turn_swings(rng, turns, 1), hold(_n(rng, 6, 10)), *chop(None)]
        return [*out, hold(_n(rng, 4, 6)), *lift()]

    return plan


CUT_START_ABOVE_BOTTOM = 0.014
"""Height (m) over the loaf's bottom where a continuous cut starts, the blade already in the
loaf: well above the 6 mm at which the piece is released (physics.CUT_DEPTH_MARGIN), so the
motion does the cut; the last push through is then 1.3 cm, a translation axis (vertical, the
line of the first translation :func:`_in_loaf` performs)."""


CUT_STROKE = (0.026, 0.032)
"""Stroke (m) of a translation of the blade inside the loaf: along its length (x), centred on
the start, or up (z) and back, so the edge never nears the board before the last push."""

CUT_TURN = (0.28, 0.34)
"""Angle (rad) of a turn of the blade inside the loaf: a roll about its length (x), centred,
or a tilt about -y that raises its far end and comes back (a tilt the other way would drive
the far end, 21 cm out, into the board 1.4 cm below). (Turning about the vertical swept the
blade out of the piece: the contact broke, measured discontinuous.)"""


def _in_loaf(rng: np.random.Generator, rec: int, pri: int, rev: int) -> list[Segment]:
    """The blade's kinematics inside the loaf: ``pri`` translations (the first up the cut and back,
    on the line of the last push through; the second along the blade) and ``rev`` turns, each out
    and back once (one way) or repeated three to five times; with neither, a repeated vibration
    along the blade or nothing. The loaf never stops a blade (it passes through, bit 4)."""
    d = rng.uniform(*CUT_STROKE)
    th = rng.uniform(*CUT_TURN)
    moves = [np.array([0.0, 0.0, d]), np.array([d, 0.0, 0.0])][:pri]
    turns = [np.array([th, 0.0, 0.0]), np.array([0.0, -th, 0.0])][:rev]

    def once() -> list[Segment]:
        out: list[Segment] = []
        for k, m in enumerate(moves):
            steps = _n(rng, 8, 10)
            if k == 0:
                out += [move(m, 2 * steps), move(-m, 2 * steps)]
            else:
                out += [move(-m / 2, steps), move(m, 2 * steps), move(-m / 2, steps)]
        return out + _turn_swings(rng, turns, one_sided=1)

    if rec == 0:
        return once() or [hold(_n(rng, 20, 30))]
    cycles = _n(rng, *TOUCH_CYCLES)
    if pri == 0 and rev == 0:
        vib = np.array([VIBRATION, 0.0, 0.0])
        steps = cycles * _n(rng, 20, 26)
        return [move(-vib / 2, _n(rng, 6, 8)), oscillate(vib, cycles, steps), move(vib / 2, 6)]
    return [seg for _ in range(cycles) for seg in once()]


def _cut_plan(code: MotionCode, plane: int) -> Plan:
    """The blade starts in the loaf at cut plane ``plane``; any kinematics inside it, then the
    last 1.3 cm through to the board: the piece beyond the plane falls free (soft, continuous,
    passive)."""
    _, rec, pri, rev, _ = code.components

    def plan(rng: np.random.Generator) -> list[Segment]:
        return [
            *_in_loaf(rng, rec, pri, rev),
            Reach(_n(rng, 12, 16), None, cut_target(plane), speed=rng.uniform(0.03, 0.05)),
            hold(_n(rng, 6, 10)),
        ]

    return plan


CUT_INSIDE = 0.008
"""How far (m) inside the piece, from the cut plane, the blade starts: a roll of 0.17 rad moves
its edge 5 mm sideways, so it stays in the piece (from 3 mm inside, the blade left it on 9 of
2,000 random motions: contact broken, measured discontinuous); the last push brings it back to
BLADE_INSET, well within the 1 cm at which the cut releases."""


def _cut_start(task: str) -> Start:
    """``task``'s start with the knife's edge inside the piece at its plane (the anchor is the
    plane's top), CUT_START_ABOVE_BOTTOM over the bottom."""
    return _start(task, tip=(0.0, -CUT_INSIDE, CUT_START_ABOVE_BOTTOM - 2 * LOAF_HALF_HEIGHT))


_CUT_TASKS = ("cut", "chop")
"""Tasks whose loaf has a cut plane over the board's edge (planes 2 and 1: pieces of 7.4 and
4.4 cm). (From slice's plane 3, one seed in three measured discontinuous: the 10.5 cm piece
tipped off the blade before the cut.)"""

# ----- the contexts -------------------------------------------------------------------------


@dataclass(frozen=True)
class Synth:
    """A context: the interaction and passive bits its scenes give, the recurrence and DOF
    values it performs, and how it builds the plan for a code in one of its scenes."""

    name: str
    interaction: str
    passive: str
    scenes: Callable[[MotionCode], tuple[Scene, ...]]
    build: Callable[[MotionCode, Scene], Plan]
    prismatic: tuple[int, ...] = (0, 1, 2)
    revolute: tuple[int, ...] = (0, 1, 2)
    recurrence: tuple[int, ...] = (0, 1)
    excluded: tuple[str, ...] = ()

    def allows(self, code: MotionCode) -> bool:
        """Whether this context performs ``code``."""
        i, _, _, _, s = code.parts
        _, rec, pri, rev, _ = code.components
        return (
            i == self.interaction
            and s == self.passive
            and rec in self.recurrence
            and pri in self.prismatic
            and rev in self.revolute
            and str(code) not in self.excluded
        )


def _touch_plan(touch_for: Callable[[Scene], Touch]) -> Callable[[MotionCode, Scene], Plan]:
    def build(code: MotionCode, scene: Scene) -> Plan:
        _, rec, pri, rev, _ = code.components
        touch = touch_for(scene)

        def plan(rng: np.random.Generator) -> list[Segment]:
            return [hold(1, GRIP_CLOSED), *touch_kinematics(rng, touch, rec, pri, rev)]

        return plan

    return build


def _fixed(*scenes: Scene) -> Callable[[MotionCode], tuple[Scene, ...]]:
    return lambda code: scenes


SYNTHS: tuple[Synth, ...] = (
    Synth(
        "hover",
        "000",
        "0",
        _fixed(Scene("pour", 0), Scene("pour", 1), Scene("pour", 2)),
        _space_plan(_AIR),
    ),
    Synth(
        "carry",
        "101",
        "0",
        _fixed(
            Scene("shake_revolute", 0),
            Scene("shake_revolute", 1),
            Scene("shake_prismatic", 0),
            Scene("shake_prismatic", 1),
        ),
        _space_plan(_CARRY),
    ),
    Synth(
        "stir",
        "111",
        "0",
        _fixed(Scene("mix", 0), Scene("stir", 0), Scene("beat", 1)),
        _space_plan(_STIR, before=lambda rng: [move((0, 0, -0.006), 6)]),
    ),
    Synth(
        "tap",
        "100",
        "0",
        _tap_scenes,
        _touch_plan(lambda s: _TAP_CUP if s.variant == 0 else _TAP_PLATE),
    ),
    Synth(
        "dab",
        "110",
        "0",
        _dab_scenes,
        _touch_plan(lambda s: _DAB),
        prismatic=(1, 2),
    ),
    Synth(
        "door",
        "101",
        "1",
        _fixed(Scene("open_door", 0)),
        lambda code, scene: _door_plan(code),
        prismatic=(2,),
        excluded=("101-0-11-00-1", "101-1-11-00-1"),
    ),
    Synth(
        "drawer",
        "101",
        "1",
        lambda code: tuple(
            Scene(
                "open_drawer",
                0,
                _start(
                    "open_drawer",
                    tip=(0.0, y, 0.0),
                    euler=DRAWER_EULER,
                    joints=(("drawer_slide", slide),),
                ),
            )
            for slide, y in DRAWER_STARTS
        ),
        lambda code, scene: _drawer_plan(code),
        prismatic=(1,),
    ),
    Synth(
        "press",
        "100",
        "1",
        _fixed(Scene("press", 0), Scene("press", 1)),
        _press_plan,
        prismatic=(1, 2),
    ),
    Synth(
        "chop",
        "110",
        "1",
        lambda code: tuple(
            Scene(t, 0, _start(t, tip=(0.0, -BLADE_INSET, CHOP_CLEAR))) for t in _CUT_TASKS
        ),
        lambda code, scene: _chop_plan(code, get_task(scene.task).start.cut_plane or 0),
        prismatic=(1, 2),
    ),
    Synth(
        "cut",
        "111",
        "1",
        lambda code: tuple(Scene(t, 0, _cut_start(t)) for t in _CUT_TASKS),
        lambda code, scene: _cut_plan(code, get_task(scene.task).start.cut_plane or 0),
        prismatic=(1, 2),
    ),
)
"""Every context, each a family of codes; the first that performs a code is used."""


SCENE_STREAM = 0x736365
"""Entropy mixed into a seed for the draw of the scene (objects and place) a composed motion
uses, independent of the motion's own draws and of the env's."""


@dataclass(frozen=True)
class Composition:
    """What performs ``code`` for one seed: the scene (task variant and start) and the plan."""

    code: MotionCode
    context: str
    task: str
    variant: int
    start: Start | None
    plan: Plan


def _synth_for(code: MotionCode) -> Synth:
    for synth in SYNTHS:
        if synth.allows(code):
            return synth
    i, _, _, _, p = code.parts
    near = [s.name for s in SYNTHS if s.interaction == i and s.passive == p]
    if near:
        raise NotComposable(
            f"no composed motion for {code}: the contexts for {i}-*-*-*-{p} ({', '.join(near)}) "
            "leave it out; docs/codes-left-out.md gives the physical reason for each code left out"
        )
    have = ", ".join(f"{s.name} ({s.interaction}-*-*-*-{s.passive})" for s in SYNTHS)
    raise NotComposable(f"no composed motion for {code}: the contexts are {have}")


def context_for(code: MotionCode | str, seed: int = 0) -> Composition:
    """The scene (drawn from ``seed``) and the plan that perform ``code``; NotComposable when no
    context performs it."""
    target = MotionCode.parse(code)
    synth = _synth_for(target)
    scenes = synth.scenes(target)
    scene = scenes[int(np.random.default_rng([SCENE_STREAM, int(seed)]).integers(len(scenes)))]
    plan = synth.build(target, scene)
    return Composition(target, synth.name, scene.task, scene.variant, scene.start, plan)


def compose_plan(code: MotionCode | str) -> tuple[str, Plan]:
    """The context task and the plan for ``code`` in its first scene; NotComposable when none
    performs it (use :func:`context_for` for the scene a seed draws)."""
    target = MotionCode.parse(code)
    synth = _synth_for(target)
    scene = synth.scenes(target)[0]
    return scene.task, synth.build(target, scene)


def compose_motion(
    code: MotionCode | str, layout: dict[str, slice] | None = None, dt: float | None = None
) -> tuple[str, Script]:
    """A (task name, scripted motion) that performs ``code`` in its first scene."""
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
    "100-0-00-00-0",
    "100-0-00-01-0",
    "100-0-00-11-0",
    "100-0-01-00-0",
    "100-0-01-00-1",
    "100-0-01-01-0",
    "100-0-01-01-1",
    "100-0-01-11-0",
    "100-0-01-11-1",
    "100-0-11-00-0",
    "100-0-11-00-1",
    "100-0-11-01-0",
    "100-0-11-01-1",
    "100-0-11-11-0",
    "100-0-11-11-1",
    "100-1-00-00-0",
    "100-1-00-01-0",
    "100-1-00-11-0",
    "100-1-01-00-0",
    "100-1-01-00-1",
    "100-1-01-01-0",
    "100-1-01-01-1",
    "100-1-01-11-0",
    "100-1-01-11-1",
    "100-1-11-00-0",
    "100-1-11-00-1",
    "100-1-11-01-0",
    "100-1-11-01-1",
    "100-1-11-11-0",
    "100-1-11-11-1",
    "101-0-00-00-0",
    "101-0-00-01-0",
    "101-0-00-11-0",
    "101-0-01-00-0",
    "101-0-01-00-1",
    "101-0-01-01-0",
    "101-0-01-01-1",
    "101-0-01-11-0",
    "101-0-01-11-1",
    "101-0-11-00-0",
    "101-0-11-01-0",
    "101-0-11-01-1",
    "101-0-11-11-0",
    "101-0-11-11-1",
    "101-1-00-00-0",
    "101-1-00-01-0",
    "101-1-00-11-0",
    "101-1-01-00-0",
    "101-1-01-00-1",
    "101-1-01-01-0",
    "101-1-01-01-1",
    "101-1-01-11-0",
    "101-1-01-11-1",
    "101-1-11-00-0",
    "101-1-11-01-0",
    "101-1-11-01-1",
    "101-1-11-11-0",
    "101-1-11-11-1",
    "110-0-01-00-0",
    "110-0-01-00-1",
    "110-0-01-01-0",
    "110-0-01-01-1",
    "110-0-01-11-0",
    "110-0-01-11-1",
    "110-0-11-00-0",
    "110-0-11-00-1",
    "110-0-11-01-0",
    "110-0-11-01-1",
    "110-0-11-11-0",
    "110-0-11-11-1",
    "110-1-01-00-0",
    "110-1-01-00-1",
    "110-1-01-01-0",
    "110-1-01-01-1",
    "110-1-01-11-0",
    "110-1-01-11-1",
    "110-1-11-00-0",
    "110-1-11-00-1",
    "110-1-11-01-0",
    "110-1-11-01-1",
    "110-1-11-11-0",
    "110-1-11-11-1",
    "111-0-00-00-0",
    "111-0-00-01-0",
    "111-0-00-11-0",
    "111-0-01-00-0",
    "111-0-01-00-1",
    "111-0-01-01-0",
    "111-0-01-01-1",
    "111-0-01-11-0",
    "111-0-01-11-1",
    "111-0-11-00-0",
    "111-0-11-00-1",
    "111-0-11-01-0",
    "111-0-11-01-1",
    "111-0-11-11-0",
    "111-0-11-11-1",
    "111-1-00-00-0",
    "111-1-00-01-0",
    "111-1-00-11-0",
    "111-1-01-00-0",
    "111-1-01-00-1",
    "111-1-01-01-0",
    "111-1-01-01-1",
    "111-1-01-11-0",
    "111-1-01-11-1",
    "111-1-11-00-0",
    "111-1-11-00-1",
    "111-1-11-01-0",
    "111-1-11-01-1",
    "111-1-11-11-0",
    "111-1-11-11-1",
)
"""The codes composed motions perform: every code a context attempts (130 of the 180). Each was
measured as constructed on two or three seeds while the contexts were built, and all of them
together by ``mcenv compose --random 2000`` (README); ``docs/codes-left-out.md`` gives the
reason for each of the 50 others."""


def reachable_codes() -> list[MotionCode]:
    """The codes composed motions perform (:data:`COMPOSABLE_CODES`), in the taxonomy's order:
    each was measured as constructed over many seeds, scenes and parameters
    (``mcenv compose --random N`` measures them again)."""
    wanted = set(COMPOSABLE_CODES)
    return [code for code in MotionCode.all() if str(code) in wanted]


def candidate_codes() -> list[MotionCode]:
    """Every valid code some context attempts (``COMPOSABLE_CODES``: those measured so)."""
    out = []
    for code in MotionCode.all():
        try:
            _synth_for(code)
        except NotComposable:
            continue
        out.append(code)
    return out
