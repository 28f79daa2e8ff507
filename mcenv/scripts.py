"""The scripted motion of every task: one plan per task, built from ``mcenv.motions`` primitives.

Each plan draws its episode's variation from the generator it is given (speed, amplitude,
cycles, direction, pauses) and reads the scene only through the observation; constants carry
the geometry they come from (the MJCF parts under ``assets/``). ``mcenv check-labels`` runs every
plan over many seeds and compares the labeller's measured code with the task's declared code.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mcenv import scene
from mcenv.motions import (
    DEFAULT_DT,
    REACH_TIME_STEPS,
    Orbit,
    Oscillate,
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
from mcenv.physics import START_JITTER
from mcenv.tasks import DOOR_WRIST_FOLLOW, Task, get_task


def _sign(rng: np.random.Generator) -> float:
    return float(rng.choice((-1.0, 1.0)))


def _steps(rng: np.random.Generator, low: int, high: int) -> int:
    return int(rng.integers(low, high + 1))


def _axis(index: int, sign: float = 1.0) -> np.ndarray:
    out = np.zeros(3)
    out[index] = sign
    return out


def _pour(rng: np.random.Generator) -> list[Segment]:
    """Tilt the held cup about one horizontal axis over the bowl, hold, tilt back."""
    angle = rng.uniform(1.1, 1.7) * _sign(rng)
    turn = _axis(int(rng.integers(2)), angle)
    return [
        hold(_steps(rng, 4, 10)),
        rotate(turn, _steps(rng, 22, 34)),
        hold(_steps(rng, 8, 20)),
        rotate(-turn, _steps(rng, 22, 34)),
        hold(_steps(rng, 4, 10)),
    ]


def _sprinkle(rng: np.random.Generator) -> list[Segment]:
    """Carry the upturned shaker across the bowl in one straight stroke."""
    delta = _axis(int(rng.integers(2)), rng.uniform(0.06, 0.11) * _sign(rng))
    return [
        hold(_steps(rng, 4, 10)),
        move(-delta / 2, _steps(rng, 12, 20)),
        move(delta, _steps(rng, 30, 50)),
        hold(_steps(rng, 4, 10)),
    ]


CUP_HALF_HEIGHT = 0.045
"""Half the cup's height (m), from assets/cup.xml."""


def _rotate(press: float | None) -> Plan:
    """Turn the passive object in place about the vertical with the hand on it: the open hand
    starts round the cup's top (or just over the plate, which it first comes down onto, the
    grasp point ``press`` m into its top face), closes on it, turns the wrist by ROTATE_ANGLE
    and lets go. The object turns with the hand, in contact throughout, and stays in place."""

    def plan(rng: np.random.Generator) -> list[Segment]:
        angle = rng.uniform(*ROTATE_ANGLE) * _sign(rng)
        level = None if press is None else _plate_top(press)
        return [
            hold(_steps(rng, 2, 4)),
            move((0, 0, 0), _steps(rng, 8, 12), height=level, keep_height=level is None),
            grip(True, _steps(rng, 3, 5)),
            move((0, 0, 0), _steps(rng, 28, 40), (0.0, 0.0, angle), level, level is None),
            grip(False, _steps(rng, 3, 5)),
        ]

    return plan


ROTATE_ANGLE = (0.9, 1.4)
"""Radians the hand turns the object: a quarter turn, more or less, as a person turns a cup
to bring its handle round."""


PAD_AHEAD = 0.012
"""How far (m) the closed fist's finger pads reach ahead (+x) of the hand's grasp point: their
half depth (assets/hand.xml)."""

BUTTON_TRAVEL = 0.012
"""Travel (m) of a push button's cap on its slide before it bottoms out (assets/stove.xml)."""

BUTTON_CAP_HALF_DEPTH = 0.008
"""How far (m) the button's face stands in front (-x) of the cap's centre, the passive
object's observed position: half the cap's depth (assets/stove.xml)."""


def button_target(past_face: float) -> Callable[[View], np.ndarray]:
    """Where the tip goes for the fist's pads to stand ``past_face`` m beyond the button's face
    along +x (negative: short of it), at the tip's own height and side. The face is found from
    the cap's centre as the episode's first observation saw it, at rest (a pressed cap moves
    with the fist), so the placement jitter does not move the touch."""

    def target(v: View) -> np.ndarray:
        out = v["tip_pos"]
        face = float(v.first("passive_pos")[0]) - BUTTON_CAP_HALF_DEPTH
        out[0] = face - PAD_AHEAD + past_face
        return out

    return target


PRESS_CLEAR = (0.002, 0.003)
"""Gap (m) between the fist and the cap where the approach stops, short of the observed face
(so whatever the start's jitter): the press itself makes the contact, early in its push while
still slow (under 2 mm a step), so the samples in contact see the cap's whole travel."""

PRESS_OVERDRIVE = (0.004, 0.006)
"""How far (m) past the cap's bottomed-out position the push aims: the cap is pressed home
whatever the hand's lag, in flush with the panel (the slide's 12 mm limit is soft against the
hand's drive: the cap went 15-16 mm in, measured on 25 seeds), whose face then stops the fist
(the pads touched it on 14 of the 25)."""

PRESS_WITHDRAW = (0.09, 0.12)
"""Gap (m) to the cap's face the fist is drawn back to after the press task's press: the hand
taken clear of the panel, as a person withdraws it after pressing a button."""


def press_segments(
    rng: np.random.Generator, clear: float, withdraw: float, steps: tuple[int, int] = (16, 20)
) -> list[Segment]:
    """One press of a button by the fist standing ``clear`` m short of its face: one quick
    push straight along +x past the cap's bottomed-out position (the stove stops the fist),
    then straight back to ``withdraw`` m short of the face, starting at the drive's full speed
    (the cap springs back and is left at once) and slowing as it gets there."""
    push = clear + BUTTON_TRAVEL + rng.uniform(*PRESS_OVERDRIVE)
    return [
        move((push, 0.0, 0.0), _steps(rng, 8, 9)),
        Reach(_steps(rng, *steps), None, button_target(-withdraw), speed=0.3),
    ]


def _press(rng: np.random.Generator) -> list[Segment]:
    """Bring the fist to just short of the button, press it and let go at once, drawing the
    fist straight back and clear of the panel (:func:`press_segments`), and wait there: the fist
    moves on one axis, the cap travels on its slide while pressed and springs back as the fist
    leaves (the brief contact of a press)."""
    clear = rng.uniform(*PRESS_CLEAR)
    return [
        hold(_steps(rng, 2, 6)),
        Reach(_steps(rng, 14, 18), None, button_target(-clear), speed=0.15),
        *press_segments(rng, clear, rng.uniform(*PRESS_WITHDRAW)),
        hold(_steps(rng, 25, 40)),
    ]


BUTTON_RADIUS = 0.016
"""Radius (m) of the button's cap, from assets/stove.xml."""

FINGER_BELOW_GRASP = 0.01
"""How far (m) the finger pads reach below the hand's grasp point, from assets/hand.xml."""


KNOB_FIN = np.array([-0.034, 0.0, 0.02])
"""Where the fingers pinch the knob's fin (m, knob frame, from its hinge at the panel's face):
at the fin's front, 2 cm out from the hinge (the fin is 1.2 cm deep, 8 mm thick and stands 2.8
cm out from the axis, assets/stove.xml). The finger tips, 1 cm ahead of the grasp point, then
stop at the cap's face, 8 mm short of the push buttons beside the knob: the open fingers (8.6
cm apart) do not fit round the cap itself between the knob and its button."""

KNOB_AXIS = np.array([-1.0, 0.0, 0.0])
"""The knob's hinge axis in its own frame, from assets/stove.xml."""

KNOB_TURN = (1.0, 1.3)
"""Radians the wrist turns the knob: a quarter turn or a little less, a stove's knob from off to
on. The palm (11 cm wide) swings round the knob's axis 6 cm above the counter; past about 1.4
rad its corner comes within 3 mm of the counter (from assets/hand.xml's geometry)."""


@dataclass
class _Twist(Segment):
    """Turn the hand by ``angle`` (rad) about the line through ``pivot(view)`` along
    ``axis(view)`` (both fixed at the start), with the bump profile: the grasp point goes round
    that line on its arc (corrected towards it), the hand turning with it, as a wrist turns a
    knob it pinches."""

    pivot: Callable[[View], np.ndarray] = field(default=lambda v: v["tip_pos"])
    axis: Callable[[View], np.ndarray] = field(default=lambda v: np.array([0.0, 0.0, 1.0]))
    angle: float = 1.0
    _centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _unit: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    _arm: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def start(self, view: View) -> None:
        self._centre = np.asarray(self.pivot(view), float)
        unit = np.asarray(self.axis(view), float)
        self._unit = unit / np.linalg.norm(unit)
        self._arm = view["tip_pos"] - self._centre

    def _phase(self, fraction: float) -> float:
        return self.angle * (fraction - np.sin(2 * np.pi * fraction) / (2 * np.pi))

    def _point(self, fraction: float) -> np.ndarray:
        phi, u, r = self._phase(fraction), self._unit, self._arm
        turned = r * np.cos(phi) + np.cross(u, r) * np.sin(phi) + u * (u @ r) * (1 - np.cos(phi))
        return self._centre + turned

    def velocity(self, k: int, view: View, dt: float) -> tuple[np.ndarray, np.ndarray]:
        here, ahead = self._point(k / self.steps), self._point((k + 1) / self.steps)
        lin = (ahead - here) / dt + (here - view["tip_pos"]) / (REACH_TIME_STEPS * dt)
        turn = self._phase((k + 1) / self.steps) - self._phase(k / self.steps)
        return lin, self._unit * (turn / dt)


KNOB_CENTRE_FROM_HINGE = np.array([-0.01429, 0.0, 0.002])
"""The knob's mass centre (its observed position) from its hinge on the panel's face (m, knob
frame): cap (30 g, 1.2 cm out) and fin (5 g, 2.8 cm out, 1.4 cm off the axis), assets/stove.xml."""


def _knob_point(local: np.ndarray) -> Callable[[View], np.ndarray]:
    """A point fixed in the knob (``local`` m, knob frame from its hinge), from its observed
    pose."""
    return lambda v: (
        v["passive_pos"] + _quat_rotate(v["passive_quat"], local - KNOB_CENTRE_FROM_HINGE)
    )


def _turn_knob(rng: np.random.Generator) -> list[Segment]:
    """Bring the open fingers either side of the knob's fin (KNOB_FIN), pinch it, turn the wrist
    about the knob's axis by KNOB_TURN (the pinch point goes round the axis on a 2 cm arc and
    the knob turns on its hinge with the hand), let go and draw the hand back and up, off the
    fin: drawn straight back 2.5-3.5 cm, the turned palm's low corner (a few mm over the
    counter) ran into the patty lying on the burner beside the stove on 9 seeds of 50 (measured)."""
    angle = rng.uniform(*KNOB_TURN) * _sign(rng)
    return [
        hold(_steps(rng, 2, 5)),
        Reach(_steps(rng, 8, 12), None, _knob_point(KNOB_FIN), speed=0.03),
        grip(True, _steps(rng, 4, 6)),
        _Twist(
            _steps(rng, 32, 42),
            None,
            _knob_point(np.zeros(3)),
            lambda v: _quat_rotate(v["passive_quat"], KNOB_AXIS),
            angle,
        ),
        hold(_steps(rng, 2, 4)),
        grip(False, _steps(rng, 3, 5)),
        move((-rng.uniform(0.015, 0.02), 0, rng.uniform(0.02, 0.025)), _steps(rng, 8, 12)),
        hold(_steps(rng, 3, 6)),
    ]


def _push(direction: tuple[float, float, float], gap: float, seconds_per_metre: float) -> Plan:
    """Push the passive object with the fist along ``direction``: close the ``gap`` (m) slowly,
    so the first touch does not knock it ahead, then one stroke at its height, at most as fast
    as ``seconds_per_metre`` allows (a light patty slides ahead of a fast fist)."""
    unit = np.asarray(direction, float)

    def plan(rng: np.random.Generator) -> list[Segment]:
        dist = rng.uniform(0.08, 0.15)
        low = int(np.ceil(dist * seconds_per_metre / DEFAULT_DT))
        return [
            hold(_steps(rng, 2, 6)),
            move(unit * (gap + START_JITTER), _steps(rng, 10, 14), keep_height=True),
            move(unit * dist, _steps(rng, low, low + 20), keep_height=True),
            hold(_steps(rng, 3, 8)),
        ]

    return plan


def _plate_top(press: float) -> Callable[[View], float]:
    """Tip height ``press`` (m) into the plate's top face: contact without dragging it."""
    return lambda v: float(v["passive_pos"][2]) + PLATE_HALF_THICKNESS - press


PLATE_HALF_THICKNESS = 0.004
"""Half the plate's thickness (m), from assets/plate.xml."""

ROTATE_PRESS = 0.0
"""How far (m) the finger pads press into the plate's top to turn it: a firm touch."""


def _stroke(start: tuple[float, float], reach: float) -> Plan:
    """Wipe or spread: one straight stroke of the held tool across the plate, pressed lightly,
    from the start tip offset ``start`` (m, from the plate's centre) to at most ``reach`` from
    the centre, in a direction drawn per seed."""
    origin = np.asarray(start, float)

    def plan(rng: np.random.Generator) -> list[Segment]:
        while True:
            angle = rng.uniform(0, 2 * np.pi)
            axis = np.array([np.cos(angle), np.sin(angle)])
            along = float(origin @ axis)
            room = -along + np.sqrt(max(along**2 - origin @ origin + reach**2, 0.0))
            if room >= MIN_STROKE + 0.01:
                break
        dist = rng.uniform(MIN_STROKE, room)
        press = rng.uniform(0.0002, 0.0008)
        return [
            move((0, 0, 0), _steps(rng, 5, 8), height=_plate_top(press)),
            move((*(axis * dist), 0.0), _steps(rng, 30, 50), height=_plate_top(press)),
            hold(_steps(rng, 3, 8)),
        ]

    return plan


MIN_STROKE = 0.04
"""Shortest straight stroke (m): twice the labeller's smallest significant translation."""


def _shake_turn(rng: np.random.Generator) -> list[Segment]:
    """Shake the held cup by rocking it about one axis, several cycles."""
    cycles = int(rng.integers(3, 6))
    turn = _axis(int(rng.integers(3)), rng.uniform(0.5, 0.9))
    return [
        hold(_steps(rng, 2, 6)),
        oscillate((0, 0, 0), cycles, cycles * _steps(rng, 12, 18), turn),
        hold(3),
    ]


def _shake_slide(rng: np.random.Generator) -> list[Segment]:
    """Shake the held shaker along one axis, several cycles."""
    cycles = int(rng.integers(3, 6))
    axis = _axis(int(rng.integers(3)), rng.uniform(0.04, 0.07))
    return [hold(_steps(rng, 2, 6)), oscillate(axis, cycles, cycles * _steps(rng, 10, 16)), hold(3)]


def _flip(rng: np.random.Generator) -> list[Segment]:
    """Turn the patty over: lift the turner with the patty on its blade and turn the turner
    over (half a turn about its length). The patty rides the tilting blade (it is sticky, see
    assets/patty.xml) to about 70 degrees, slides off past its edge and lands upside down on
    the counter beside it (it falls free after it leaves the blade: the manipulation ends
    there). Lifted FLIP_LIFT, the blade's edges clear the counter as it turns."""
    turn = (np.pi * _sign(rng), 0.0, 0.0)
    return [
        hold(_steps(rng, 2, 4)),
        move((0, 0, rng.uniform(*FLIP_LIFT)), _steps(rng, 12, 16)),
        rotate(turn, _steps(rng, 28, 32)),
        hold(_steps(rng, 6, 10)),
    ]


FLIP_LIFT = (0.1, 0.12)
"""Metres the turner is lifted before it turns over. Its blade's edges sweep 4.2 cm round the
hand, which starts 4.1 cm over the counter: lifted 1-2 cm, the patty came down on its rim
against the blade and was held up by it (measured). Lifted 5.5-7 cm or 10-12 cm it lands on
its top (25 of 25 and 16 of 16 seeds); the higher lift carries the patty further on the blade
before it slides off, so the slide is a smaller share of its motion while the turner touches
it (8-18% at 10-12 cm, 9-24% at 5.5-7 cm: the passive threshold is 20%)."""


def _quat_rotate(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Rotate ``vec`` by the unit quaternion ``quat`` (w, x, y, z)."""
    w, u = quat[0], quat[1:]
    t = 2.0 * np.cross(u, vec)
    return vec + w * t + np.cross(u, t)


def _pick(
    carry: Callable[[np.random.Generator], list[np.ndarray]],
    lift: tuple[float, float] = (0.1, 0.14),
    drop: float = 0.0,
    above: float = 0.0,
) -> Plan:
    """Reach down to ``above`` (m) over the passive object's centre, grasp, lift, carry along the
    legs ``carry(rng)``, lower by the lift less ``drop`` (m; a floor higher than where it was),
    release, and lift the hand away."""
    grasp = np.array([0.0, 0.0, above])

    def plan(rng: np.random.Generator) -> list[Segment]:
        up = rng.uniform(*lift)
        offset = carry(rng)
        return [
            Reach(_steps(rng, 12, 18), None, lambda v: v["passive_pos"] + grasp),
            grip(True, 3),
            move((0, 0, up), _steps(rng, 12, 18)),
            *(move(leg, _steps(rng, 20, 30)) for leg in offset),
            move((0, 0, -up + drop), _steps(rng, 12, 18)),
            grip(False, 3),
            move((0, 0, 0.03), 6),
        ]

    return plan


SINK_FLOOR_ABOVE_COUNTER = 0.006
"""Height (m) of the sink's floor above the counter (scene.PLACE_FLOOR)."""


def _carry_to_sink(rng: np.random.Generator) -> list[np.ndarray]:
    """From the cup's rest spot to over the sink's basin, on its near side: the cup and the sink
    are each jittered by 1.5 cm, so this stays 3 cm inside the walls and clear of the tap."""
    return [np.array([0.23, 0.2, 0.0]) + rng.uniform(-0.005, 0.005, 3) * (1, 1, 0)]


def _carry_out_of_sink(rng: np.random.Generator) -> list[np.ndarray]:
    """From the sink's basin back towards the cup's rest spot, clear of the shaker and dough."""
    return [np.array([-0.2, -0.25, 0.0]) + rng.uniform(-0.01, 0.01, 3) * (1, 1, 0)]


def _carry_counter(rng: np.random.Generator) -> list[np.ndarray]:
    """A carry on the counter towards +x and a little -y, set down 2 cm or more from the board's
    edge, the dough and the counter's front edge. Towards -y (as before) the cup could land
    with its rim on the board (the hand turned: 1 in 120 random seeds) or, carried far
    towards -x, past the counter's edge."""
    angle = rng.uniform(-0.3 * np.pi, -0.1 * np.pi)
    return [np.array([np.cos(angle), np.sin(angle), 0.0]) * rng.uniform(0.09, 0.12)]


def _carry_shaker_to_sink(rng: np.random.Generator) -> list[np.ndarray]:
    """From the shaker's rest spot (12 cm beyond the cup's) to the same spot over the basin as
    the cup's carry: the spout of the tap hangs over the basin's far end."""
    return [np.array([0.23, 0.08, 0.0]) + rng.uniform(-0.005, 0.005, 3) * (1, 1, 0)]


def _carry_shaker_out_of_sink(rng: np.random.Generator) -> list[np.ndarray]:
    """From the basin back to about the shaker's rest spot, clear of the cup standing at its own."""
    return [np.array([-0.2, -0.12, 0.0]) + rng.uniform(-0.01, 0.01, 3) * (1, 1, 0)]


def _carry_shaker_counter(rng: np.random.Generator) -> list[np.ndarray]:
    """A carry on the counter towards +x and -y, set down 8 cm or more from the cup and before
    the sink's wall (which runs from 2 cm short of the shaker's y towards +y)."""
    angle = rng.uniform(-0.27 * np.pi, -0.2 * np.pi)
    return [np.array([np.cos(angle), np.sin(angle), 0.0]) * rng.uniform(0.12, 0.14)]


SHAKER_GRASP_ABOVE = 0.012
"""Grasp the shaker this far (m) above its centre: its cap stands 5.1 cm over the centre, the
palm's underside 4.6 cm over the grasp point (assets/shaker.xml, hand.xml)."""


BLADE_INSET = 0.003
"""How far (m) the blade's edge goes into the severed piece from the cut plane: more than its
half thickness (1.2 mm), so it meets the piece, well within the 1 cm the cut release allows."""

BOARD_CLEARANCE = 0.001
"""The blade's edge stops this far (m) above the loaf's bottom (the board)."""


def _plane_offset(k: int) -> float:
    """y (m) of cut plane ``k`` from the mass centre of the slices before it (the piece)."""
    t = np.asarray(scene.LOAF_SLICES[: k + 1])
    starts = np.concatenate([[0.0], np.cumsum(t[:-1] + scene.LOAF_GAP)])
    centre = float(np.sum((starts + t / 2) * t) / t.sum())
    plane = float(starts[-1] + t[-1] + scene.LOAF_GAP / 2)
    return plane - centre


def cut_target(plane: int, below_top: float | None = None) -> Callable[[View], np.ndarray]:
    """Where the knife's edge goes for cut plane ``plane``: just inside the piece, down to the
    board (or ``below_top`` m under the loaf's top), at the edge's current x."""

    def target(view: View) -> np.ndarray:
        tip, centre = view["tip_pos"], view["passive_pos"]
        tip[1] = centre[1] + _plane_offset(plane) - BLADE_INSET
        if below_top is None:
            tip[2] = centre[2] - scene.LOAF_HALF_HEIGHT + BOARD_CLEARANCE
        else:
            tip[2] = centre[2] + scene.LOAF_HALF_HEIGHT - below_top
        return tip

    return target


def _knife_down(
    task_name: str, depth: float, steps: tuple[int, int], speed: tuple[float, float] = (0.06, 0.12)
) -> Plan:
    """Bring the held knife's edge down by ``depth`` into the passive object; for a cut, at the
    task's cut plane (just inside the piece) and down to the board, then hold."""
    plane = get_task(task_name).start.cut_plane

    def down(view: View) -> np.ndarray:
        return view["tip_pos"] - (0.0, 0.0, depth)

    target = down if plane is None else cut_target(plane)

    def plan(rng: np.random.Generator) -> list[Segment]:
        return [
            hold(_steps(rng, 2, 5)),
            Reach(_steps(rng, *steps), None, target, speed=rng.uniform(*speed)),
            hold(_steps(rng, 4, 8)),
        ]

    return plan


def _peel(rng: np.random.Generator) -> list[Segment]:
    """Peel the loaf's heel: the blade's flat lies along the loaf's end face, just inside the
    14 mm heel, and is drawn along its own length towards the person (-x) while it goes down,
    edge first, in one straight slanting stroke from the top to the board: the thin layer
    comes away along the surface (and drops off the board's edge), not chopped from above."""
    draw = rng.uniform(*PEEL_DRAW)

    def target(view: View) -> np.ndarray:
        goal = cut_target(PEEL_PLANE)(view)
        goal[0] = view.first("tip_pos")[0] - draw
        return goal

    return [
        hold(_steps(rng, 2, 4)),
        Reach(_steps(rng, 60, 75), None, target, speed=rng.uniform(0.04, 0.06)),
        hold(_steps(rng, 10, 14)),
    ]


PEEL_PLANE = get_task("peel").start.cut_plane or 0
"""The peel's plane: the boundary of the loaf's 14 mm heel (scene.LOAF_SLICES)."""

PEEL_DRAW = (0.04, 0.06)
"""How far (m) the blade is drawn along its length while it goes down the loaf's 7 cm (it
starts 2.5 cm past the loaf's middle, see the peel task's start): the stroke slants 30-40
degrees from the vertical; the 17 cm blade spans the 9 cm loaf throughout, so the whole heel
comes off."""


def _scrape(rng: np.random.Generator) -> list[Segment]:
    """Scrape the board clean: put the knife's edge down on the board's free end and drag the
    blade across the board flat-first (along y, square to the blade) in one stroke, the hand
    held at the height that puts the edge on the surface. The hand's height is set once, not
    servoed on the edge: pressed on the rigid board the knife tilts in the hand, its edge
    rises, and a servo on the edge drove the hand 4 cm down (measured)."""
    dist = rng.uniform(0.06, 0.075)
    press = rng.uniform(0.0005, 0.001)

    def down(v: View) -> np.ndarray:
        top = float(v["passive_pos"][2]) + BOARD_HALF_THICKNESS
        return v["hand_pos"] + (0.0, 0.0, top - press - float(v["tip_pos"][2]))

    return [
        hold(_steps(rng, 2, 4)),
        Reach(_steps(rng, 8, 12), None, down, field_name="hand_pos", speed=0.02),
        move((0, dist, 0), _steps(rng, 35, 50)),
        hold(_steps(rng, 3, 6)),
    ]


BOARD_HALF_THICKNESS = 0.01
"""Half the board's thickness (m), from assets/board.xml: its top over its centre."""


def _dip(rng: np.random.Generator) -> list[Segment]:
    """Lower the spoon into the bowl's contents, hold, and lift it most of the way."""
    depth = rng.uniform(0.035, 0.05)
    return [
        hold(_steps(rng, 2, 5)),
        move((0, 0, -depth), _steps(rng, 15, 25)),
        hold(_steps(rng, 10, 20)),
        move((0, 0, depth * 0.6), _steps(rng, 10, 15)),
    ]


def _stir(radius: tuple[float, float], lead: float) -> Plan:
    """Circle the tool in the bowl's contents, several cycles, about the point ``lead`` (m) ahead
    of the tip along x (where the tool's head is centred in the bowl)."""

    def plan(rng: np.random.Generator) -> list[Segment]:
        cycles = int(rng.integers(3, 5))
        r = rng.uniform(*radius)
        v = (0.0, _sign(rng), 0.0)
        return [
            move((lead + r, 0, -0.01), _steps(rng, 8, 12)),
            circle((1, 0, 0), v, r, cycles, cycles * _steps(rng, 18, 26)),
            hold(3),
        ]

    return plan


def _dry(top: float, depth: tuple[float, float] = (0.007, 0.009)) -> Plan:
    """Rub the object dry: press the held towel onto its top (``top`` m over its centre), its
    underside ``depth`` m below that top (into its 2.4 cm of cloth, assets/towel.xml, not to its
    rigid core), and rub it back and forth across the top along the towel's length, several
    strokes at that depth. The cloth gives round the top; the object stays standing."""

    def plan(rng: np.random.Generator) -> list[Segment]:
        press = rng.uniform(*depth)
        cycles = int(rng.integers(3, 5))
        stroke = np.array([rng.uniform(0.05, 0.065), 0.0, 0.0])

        def level(v: View) -> float:
            return float(v["passive_pos"][2]) + top - press

        return [
            hold(_steps(rng, 2, 4)),
            move((0, 0, 0), _steps(rng, 8, 12), height=level),
            move(-stroke / 2, _steps(rng, 8, 12), height=level),
            Oscillate(cycles * _steps(rng, 14, 18), None, stroke, np.zeros(3), cycles),
            move(stroke / 2, _steps(rng, 8, 12), height=level),
            hold(_steps(rng, 3, 5)),
        ]

    return plan


SHAKER_CAP_ABOVE = 0.051
"""Height (m) of the shaker's cap over its centre, from assets/shaker.xml."""

SHAKER_DRY_PRESS = (0.012, 0.014)
"""How far (m) the towel's underside goes below the shaker's cap: the cap is small (2 cm
radius), so the cloth gives more round it than round the cup's rim for the same depth (7-9 mm
below the cap met it only 2.3-3.9 mm deep, measured)."""


def _dry_hands(rng: np.random.Generator) -> list[Segment]:
    """Rub the hand dry on the towel: the open hand starts pressed into the towel's cloth (as
    hands are laid on a towel before they are rubbed on it), its finger pads held RUB_DEPTH
    into the cloth (whatever the start's jitter), and rubs back and forth along the towel's
    length (within RUB_SPREAD of x), RUB_STROKE each way, several strokes, the wrist swinging
    about the vertical with each: the soft towel is dragged to and fro and twisted under the
    hand, not carried (the start pose: dry_hands in mcenv.tasks)."""
    into = rng.uniform(*RUB_DEPTH)
    angle = rng.uniform(-RUB_SPREAD, RUB_SPREAD) + rng.choice((0.0, np.pi))
    stroke = np.array([np.cos(angle), np.sin(angle), 0.0]) * rng.uniform(*RUB_STROKE)
    turn = np.array([0.0, 0.0, rng.uniform(0.45, 0.6) * _sign(rng)])
    cycles = int(rng.integers(3, 5))

    def level(v: View) -> float:
        return float(v["passive_pos"][2]) + TOWEL_HALF_THICKNESS + FINGER_BELOW_GRASP - into

    return [
        move((0, 0, 0), _steps(rng, 4, 6), height=level),
        move(-stroke / 2, _steps(rng, 8, 12), height=level),
        Oscillate(cycles * _steps(rng, 16, 20), None, stroke, turn, cycles),
        hold(_steps(rng, 3, 6)),
    ]


TOWEL_HALF_THICKNESS = 0.012
"""Half the towel's cloth thickness (m), from assets/towel.xml."""

RUB_DEPTH = (0.013, 0.015)
"""How far (m) the finger pads are pressed into the towel's 2.4 cm of cloth to rub it, a little
over half: they stop on its rigid core about 11 mm in (penetration 11.1-11.6 mm measured), where
the press drags the towel along (11-13 mm dragged it 13-32 mm on 24 seeds of 25 and 3 mm on
one; 13-15 mm, 18-35 mm on all 25, one stroke)."""

RUB_STROKE = (0.04, 0.05)
"""Length (m) of each rubbing stroke: a hand rubbed on a towel goes a few centimetres each way,
well within the towel's 16 cm length (the pads are 2.4 cm long)."""


RUB_SPREAD = 0.5
"""Largest angle (rad) between a dry_hands rub and the towel's length (x): rubbed across its
width (y) the towel was dragged only 6.4-12 mm over 25 seeds, near PASSIVE_MIN_OWN (6 mm);
within 0.5 rad of its length, 10.8 mm or more (median 22 mm; measured at cloth friction 1).
With the cloth's friction at 0.5 (assets/towel.xml) the pads press RUB_DEPTH into it, held
there from the towel's observed height (a fixed move down left the 4 mm start jitter in the
depth: one seed in 25 pressed 9 mm and dragged the towel 3 mm)."""


def _wash(rng: np.random.Generator) -> list[Segment]:
    """Scrub the plate in the sink with the sponge: circles pressed onto it, the sponge swivelling
    about the vertical with each circle; the wet plate slides about under it."""
    cycles = int(rng.integers(3, 5))
    radius = rng.uniform(0.02, 0.03)
    press = rng.uniform(0.002, 0.003)
    steps = cycles * _steps(rng, 16, 22)
    scrub = circle((1, 0, 0), (0, _sign(rng), 0), radius, cycles, steps)
    scrub.turn_axis = np.array([0.0, 0.0, rng.uniform(0.4, 0.6)])
    return [
        move((0, 0, 0), _steps(rng, 5, 8), height=_plate_top(press)),
        scrub,
        hold(_steps(rng, 3, 5)),
    ]


def _over_dough(view: View) -> np.ndarray:
    """The tip's height, centred over the dough: fingers closing off-centre (by the 4 mm start
    jitter) pushed the dough's centre 6.5 mm aside (1 seed in 20: passive motion measured);
    centred, at most 4.1 mm over 56 seeds."""
    return np.array([*view["passive_pos"][:2], view["tip_pos"][2]])


def _squeeze_in_hand(rng: np.random.Generator) -> list[Segment]:
    """Centre the open hand on the dough, its grasp point IN_HAND_GRASP_ABOVE over the dough's
    centre (the start's jitter taken out of the height as well as across), close it and keep
    squeezing, the hand still: the dough is squeezed in the hand, where it is."""
    return [
        Reach(_steps(rng, 6, 9), None, _in_hand, speed=0.03),
        grip(True, _steps(rng, 50, 80)),
    ]


IN_HAND_GRASP_ABOVE = 0.004
"""Height (m) of the grasp point over the dough's centre where squeeze_in_hand closes the hand: the
6 cm pads, their tips FINGER_BELOW_GRASP below it, close round the dough's middle and top. Left
at the start's jitter (+-4 mm about the centre), pads reaching lower (their tips 12 mm or more
below the centre, past the dough's lower free row of vertices, 8 mm below it and 17 mm over
its pinned bottom) squeezed its lower half too and it gave way sideways, along the pads: its
centre moved up to 8-10 mm while the hand stood still (seeds 49 and 3e9: own motion 6.4 and 12
mm, 22% and 61% of its path). A grasp 2, 4 or 8 mm below the centre moved it up to 7.9, 12.5 and
10.9 mm (2 of 15, 1 of 15 and 3 of 25 seeds from 3e9 measured passive); 0 to 8 mm above it, at
most 4.5 mm sideways (own motion at most 4.7 mm, none passive, 50 seeds from 0 and 50 from 3e9
at each of 0, 2, 4, 6, 8 mm): this height is the middle of that range, 4 mm clear of either end."""


def _in_hand(view: View) -> np.ndarray:
    """The grasp point centred on the dough, IN_HAND_GRASP_ABOVE over its centre."""
    return view["passive_pos"] + (0.0, 0.0, IN_HAND_GRASP_ABOVE)


def _squeeze_twist(rng: np.random.Generator) -> list[Segment]:
    """Centre the open hand over the dough, come down round it, close the hand on it and wring
    it about the vertical: the dough's top turns with the hand, its pinned bottom stays, and its
    centre stays where it is (a twist changes its shape, it does not carry it)."""
    depth = rng.uniform(0.055, 0.06)
    turn = (0.0, 0.0, rng.uniform(0.35, 0.6) * _sign(rng))
    return [
        Reach(_steps(rng, 6, 9), None, _over_dough, speed=0.03),
        move((0, 0, -depth), _steps(rng, 18, 26)),
        grip(True, _steps(rng, 8, 12)),
        rotate(turn, _steps(rng, 20, 30)),
        hold(_steps(rng, 4, 8)),
    ]


FOLD_GRASP_ABOVE = get_task("squeeze_fold").start.tip[2]
"""Height (m) of the grasp point over the dough's centre where the fold closes the hand: the
pads (6 cm, their tips 1 cm below it) round the dough's top half, as the task starts."""


def _round_dough_top(view: View) -> np.ndarray:
    """The grasp point centred on the dough, FOLD_GRASP_ABOVE over its centre: the start's 4 mm
    jitter is taken out of the grasp (across) and out of the length of the press down."""
    return view["passive_pos"] + (0.0, 0.0, FOLD_GRASP_ABOVE)


def _squeeze_fold(rng: np.random.Generator) -> list[Segment]:
    """Centre the open hand on the dough, close it on the dough's top and fold it over: across,
    then down onto itself until the finger tips are FOLD_CLEARANCE over the counter. The top is
    carried over and pressed onto the pinned bottom: the dough changes shape under the hand,
    its centre following the fold (what the change of shape explains), not sliding on its own."""
    angle = rng.uniform(0, 2 * np.pi)
    across = np.array([np.cos(angle), np.sin(angle), 0.0]) * rng.uniform(0.033, 0.039)
    low = scene.COUNTER_TOP + FINGER_BELOW_GRASP + rng.uniform(*FOLD_CLEARANCE)
    return [
        Reach(_steps(rng, 6, 9), None, _round_dough_top, speed=0.03),
        grip(True, _steps(rng, 8, 12)),
        move(across, _steps(rng, 20, 28)),
        move((0, 0, 0), _steps(rng, 15, 22), height=lambda v: low),
        hold(_steps(rng, 4, 8)),
    ]


FOLD_CLEARANCE = (0.01, 0.014)
"""How far (m) over the counter the finger tips stop when the fold comes down. The dough's
counter contacts are off (scene.DOUGH_REST), so a hand brought down a fixed 3-3.6 cm put its
finger tips on the counter and pressed the dough's vertices through it: the flex tore about
(its centre jumped 2-5 cm a sample, down to 2.5 cm under the counter's top; own motion measured
20-23% on 4 seeds of 25). At 6-10 mm it still tore on 1 seed of 50. Stopped here, the centre
stays over the counter and moves at most 4.3 mm a sample; the corners of the dough's top
outside the pads (2.4 cm wide, on a 5.4 cm dough) still hang down past its base and, with no
counter contacts, dip up to 3.6 cm below the counter's top (measured): a limit of the dough's
collision setting, not of the fold."""


DOOR_CENTRE_FROM_HINGE = np.array([-0.00147, 0.1988, 0.0])
"""The door's mass centre from its hinge (m, door frame): leaf (0.8 kg, 19 cm out) and handle
(0.05 kg, 34 cm out), from assets/unit.xml; the hinge is found from the observed door pose."""


def door_hinge(view: View) -> np.ndarray:
    return view["passive_pos"] - _quat_rotate(view["passive_quat"], DOOR_CENTRE_FROM_HINGE)


DOOR_SWING = (1.6, 1.8)
"""Radians the door is swung open or shut (the hinge stops at 1.9): a person opens a cupboard
door most of the way. The handle's path is an arc 34 cm from the hinge; over 1.6 rad its
sagitta is 22% of its chord (tan(angle / 4) / 2), an arc in the plane, not a straight line."""


def _door(sign: float) -> Plan:
    """Close the open hand on the door's handle (it starts round it), swing the door open
    (sign +1) or shut (-1) round its hinge, the wrist turning with it by DOOR_WRIST_FOLLOW of
    the swing (the grasp is a ball joint, so the door turns relative to the hand by the rest),
    then let go."""

    def plan(rng: np.random.Generator) -> list[Segment]:
        angle = sign * rng.uniform(*DOOR_SWING)
        return [
            grip(True, _steps(rng, 3, 6)),
            Orbit(_steps(rng, 65, 85), None, door_hinge, angle, follow=DOOR_WRIST_FOLLOW),
            hold(_steps(rng, 3, 6)),
            grip(False, _steps(rng, 3, 6)),
        ]

    return plan


def _open_drawer(rng: np.random.Generator) -> list[Segment]:
    """Hook the open hand's far finger behind the drawer's bar handle and pull the drawer
    straight out (-x) along its slide: the hand's path while it touches the handle is one axis,
    and the drawer comes out with the hand (it does not move relative to it)."""
    pull = rng.uniform(0.1, 0.13)
    return [
        hold(_steps(rng, 2, 5)),
        move((-pull, 0.0, 0.0), _steps(rng, 40, 55), keep_height=True),
        hold(_steps(rng, 3, 6)),
    ]


def _close_drawer(rng: np.random.Generator) -> list[Segment]:
    """The fist starts in front of the open drawer's handle, at its height: close the gap
    slowly (a fast first touch knocks the drawer ahead of the fist), then push the drawer
    straight in (+x) along its slide."""
    push = rng.uniform(0.09, 0.13)
    return [
        hold(_steps(rng, 2, 5)),
        move((DRAWER_GAP + START_JITTER, 0, 0), _steps(rng, 8, 10), keep_height=True),
        move((push, 0.0, 0.0), _steps(rng, 35, 50), keep_height=True),
        hold(_steps(rng, 3, 6)),
    ]


DRAWER_GAP = 0.01
"""Gap (m) between the fist and the drawer's handle at the close_drawer start, closed slowly so
the first touch does not knock the drawer ahead."""


WHISK_HEAD_BEHIND_TIP = 0.023
"""How far (m, along x) the whisk's head centre lies behind its tip site at the tasks' 40 degree
pitch (3 cm along the tool, from assets/whisk.xml): the tip leads by this to centre the head."""


PLANS: dict[str, Plan] = {
    "pour": _pour,
    "sprinkle": _sprinkle,
    "rotate": _rotate(None),
    "press": _press,
    "turn_knob": _turn_knob,
    "push": _push((1.0, 0.0, 0.0), 0.004, 16.0),
    "pull": _push((-1.0, 0.0, 0.0), 0.013, 20.0),
    "wipe": _stroke((0.0, 0.0), 0.055),
    "spread": _stroke((-0.03, 0.0), 0.07),
    "shake_revolute": _shake_turn,
    "shake_prismatic": _shake_slide,
    "pick_place": _pick(_carry_counter),
    "put_in": _pick(_carry_to_sink, (0.08, 0.09), SINK_FLOOR_ABOVE_COUNTER + 0.002),
    "take_out": _pick(_carry_out_of_sink, (0.08, 0.09), -SINK_FLOOR_ABOVE_COUNTER - 0.002),
    "insert": _knife_down("insert", 0.05, (25, 40)),
    "pierce": _knife_down("pierce", 0.03, (15, 25)),
    "cut": _knife_down("cut", 0.0, (35, 55)),
    "slice": _knife_down("slice", 0.0, (35, 55)),
    "chop": _knife_down("chop", 0.0, (25, 35), (0.16, 0.25)),
    "peel": _peel,
    "scrape": _scrape,
    "flip": _flip,
    "open_door": _door(1.0),
    "close_door": _door(-1.0),
    "open_drawer": _open_drawer,
    "close_drawer": _close_drawer,
    "shake_wash": _wash,
    "dry": _dry(CUP_HALF_HEIGHT),
    "dry_hands": _dry_hands,
    "dip": _dip,
    "squeeze_in_hand": _squeeze_in_hand,
    "squeeze": _squeeze_twist,
    "squeeze_fold": _squeeze_fold,
    "mix": _stir((0.018, 0.028), 0.0),
    "stir": _stir((0.018, 0.028), 0.0),
    "beat": _stir((0.012, 0.016), WHISK_HEAD_BEHIND_TIP),
    "whisk": _stir((0.012, 0.016), WHISK_HEAD_BEHIND_TIP),
}


_STIR_SPOON = PLANS["stir"]
_STIR_WHISK = PLANS["whisk"]

OBJECT_PLANS: dict[tuple[str, str, str], Plan] = {
    ("mix", "whisk", "bowl"): _STIR_WHISK,
    ("stir", "whisk", "bowl"): _STIR_WHISK,
    ("beat", "spoon", "bowl"): _STIR_SPOON,
    ("insert", "knife", "patty"): PLANS["pierce"],
    ("pierce", "knife", "loaf"): PLANS["insert"],
    ("rotate", "hand", "plate"): _rotate(ROTATE_PRESS - FINGER_BELOW_GRASP),
    ("push", "hand", "patty"): _push((0.0, 1.0, 0.0), 0.004, 20.0),
    ("dry", "towel", "shaker"): _dry(SHAKER_CAP_ABOVE, SHAKER_DRY_PRESS),
    ("pick_place", "hand", "shaker"): _pick(_carry_shaker_counter, above=SHAKER_GRASP_ABOVE),
    ("put_in", "hand", "shaker"): _pick(
        _carry_shaker_to_sink, (0.08, 0.09), SINK_FLOOR_ABOVE_COUNTER + 0.002, SHAKER_GRASP_ABOVE
    ),
    ("take_out", "hand", "shaker"): _pick(
        _carry_shaker_out_of_sink,
        (0.08, 0.09),
        -SINK_FLOOR_ABOVE_COUNTER - 0.002,
        SHAKER_GRASP_ABOVE,
    ),
}
"""Plans for a task variant (task, active, passive) whose objects need their own geometry;
a variant not listed plays its task's plan in :data:`PLANS`."""


def plan_for(task: Task) -> Plan:
    """The scripted plan of a task variant: its own (:data:`OBJECT_PLANS`) or its task's."""
    return OBJECT_PLANS.get((task.name, task.active, task.passive), PLANS[task.name])


def motion_for(
    task_name: str, layout: dict[str, slice] | None = None, dt: float = DEFAULT_DT
) -> Script:
    """The scripted motion of a registered task (UnknownTask for an unknown name); it plays the
    plan of the variant the reset info names (``Script.reset``)."""
    get_task(task_name)
    return Script(None, layout, dt, planner=plan_for)
