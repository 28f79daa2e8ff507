"""The task registry: one manipulation per motion, each with its objects and declared code.

A :class:`Task` names the verb, the active tool (``None`` for the bare hand), the passive object,
the EPIC-style nouns, the declared code, the paper's Table II row for the verb and how the
episode starts (:class:`Start`). The declared code is what the scripted motion does by the
labeller's definitions; where that is not the table's row, the task says why. The same object
appears in several tasks with different codes (the cup is poured, shaken, picked, pushed), so
the nouns alone never give the code.

Many tasks can be done with more than one compatible set of objects (stir with the spoon or the
whisk, pick up the cup or the shaker): those are the task's *variants*, concrete :class:`Task`
values with the same name and code and their own objects, nouns and start; variant 0 is the
default. The env draws one per episode from its seed (``mcenv.env``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from mcenv.taxonomy import MotionCode
from mcenv.verbs import VERB_TABLE


class UnknownTask(ValueError):
    """Raised for a task name that is not registered; the message lists the valid names."""


class NoTaskForCode(ValueError):
    """Raised when no registered task declares the requested target code."""


@dataclass(frozen=True)
class Start:
    """How an episode starts: where the hand is relative to the passive object, and the scene.

    - ``tip``: where the active tip (the held tool's ``<tool>_tip`` site, or the hand's grasp
      point for the bare hand) starts, as an offset (m) from the passive object's anchor (its
      centre; the handle of an articulated part; the top of the cut plane for the loaf).
    - ``frame``: ``"world"`` or ``"passive"``: the axes ``tip`` is expressed in.
    - ``euler``: the hand's orientation, degrees, applied z (yaw) then y (pitch) then x (roll);
      zero is fingers down with a held tool pointing along +x.
    - ``held``: the body welded to the hand at the start (the tool, or the passive object when
      the hand itself moves it, as when shaking a cup); ``None`` for an open hand.
    - ``closed``: start with the fingers closed (pushing with a fist), without grasping.
    - ``joints``: initial joint values (e.g. the door already open for ``close_door``).
    - ``cut_plane``: for the loaf, which slice boundary sits over the board's edge; the piece
      beyond it is the passive object and falls free when the cut releases.
    - ``place``: where the passive object starts when not at its rest spot: ``"sink"``,
      ``"drawer"``, ``"hand"`` (with ``held``) or ``"tool"`` (resting on the held tool, as the
      patty on the turner's blade).
    """

    tip: tuple[float, float, float] = (0.0, 0.0, 0.05)
    frame: str = "world"
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)
    held: str | None = None
    closed: bool = False
    joints: tuple[tuple[str, float], ...] = ()
    cut_plane: int | None = None
    place: str | None = None


@dataclass(frozen=True)
class Task:
    """One manipulation: verb, active tool, passive object, nouns, declared code, start.

    ``code`` is what the scripted motion does by the labeller's definitions (physics decides
    it); ``table_code`` is the paper's Table II row for the verb, and ``why`` says, where the
    two differ, what in the motion makes them differ."""

    name: str
    verb: str
    tool: str | None
    passive: str
    nouns: tuple[str, ...]
    code: MotionCode
    start: Start = field(default_factory=Start)
    variant: int = 0
    table_code: MotionCode | None = None
    why: str = ""

    def __post_init__(self) -> None:
        if self.table_code is None:
            object.__setattr__(self, "table_code", self.code)

    @property
    def active(self) -> str:
        """The active unit's name: the tool (held by the hand), or ``"hand"``."""
        return self.tool or "hand"

    @property
    def objects(self) -> str:
        """The variant's objects in words, active then passive (``"whisk>bowl"``)."""
        return f"{self.active}>{self.passive}"


def _t(
    name: str,
    verb: str,
    tool: str | None,
    passive: str,
    nouns: tuple[str, ...],
    code: str,
    table: str | None = None,
    why: str = "",
    **start: object,
) -> Task:
    declared = MotionCode.parse(code)
    paper = MotionCode.parse(table) if table is not None else declared
    return Task(
        name, verb, tool, passive, nouns, declared, Start(**start), 0, paper, why  # type: ignore[arg-type]
    )  # fmt: skip


@dataclass(frozen=True)
class _Alt:
    """Another compatible set of objects for a task: its tool, passive object, nouns, start."""

    tool: str | None
    passive: str
    nouns: tuple[str, ...]
    start: Start


def _alt(tool: str | None, passive: str, nouns: tuple[str, ...], **start: object) -> _Alt:
    return _Alt(tool, passive, nouns, Start(**start))  # type: ignore[arg-type]


_POUR = "000-0-00-01-0"
_SPRINKLE = "000-0-01-00-0"
_ROTATE = "100-0-00-01-0"
_PRESS = "100-0-01-00-1"
_KNOB = "100-0-11-01-1"
_PUSH = "101-0-01-00-0"
_FLIP = "101-0-01-01-0"
_PICK = "101-0-11-00-0"
_DOOR = "101-0-11-00-1"
_SHAKE_REV = "101-1-00-01-0"
_SHAKE_PRI = "101-1-01-00-0"
_WASH = "101-1-11-01-1"
_DRY = "110-0-11-01-0"
_SQUEEZE_HAND = "111-0-00-00-0"
_DIP = "111-0-01-00-0"
_CUT = "111-0-01-00-1"
_SQUEEZE = "111-0-01-01-0"
_DRY_HANDS = "111-0-01-01-1"
_FOLD = "111-0-11-00-0"
_MIX = "111-1-11-00-0"

DOOR_WRIST_FOLLOW = 0.5
"""Fraction of the door's swing the hand's wrist turns with it, about the vertical (the door
scripts' orbit): a hand that kept its orientation through a 1.6 rad swing ran its finger into
the door's leaf past about 80 degrees, which twisted it (measured), and a person's wrist does
turn part of the way with a handle. The grasp is a ball joint, so the door still turns
relative to the hand by the rest of the swing."""

_OPEN_DOOR = 1.8
"""Door angle (rad) when a task starts with it open: wide open (the hinge stops at 1.9), so
closing it swings the handle through most of a quarter circle or more."""

_FINGERS_FORWARD = -90.0
"""Pitch (degrees) that points the fingers along +x (into the door's handle) with the palm
behind them: a palm above the grasp point would lie in the door's leaf."""


_BEFORE_HANDLE = -0.005
"""x offset (m, door frame) of the grasp point from the door's handle at the start: the open
hand starts round the handle, its fingers either side of it, and closes on it where it is."""

_DOOR_TURNED = "101-0-11-01-1"

_WHY_DOOR = (
    "the wrist turns about the vertical with the handle, half of the door's swing "
    "(DOOR_WRIST_FOLLOW): one axis of rotation; the table's row has the hand keep its "
    "orientation, which over a wide swing runs a finger into the door's leaf"
)

_DRAWER_PULL = "101-0-01-00-1"

_WHY_DRAWER = (
    "the drawer is pulled (pushed) straight along its slide: the hand's path is one axis; the "
    "drawer travels on its slide, a jointed part's own motion by the labeller's definition "
    "(docs/labeller.md, passive motion); the table gives the door's row, two axes"
)

_KNOB_PINCHED = "101-0-01-01-1"

_WHY_KNOB = (
    "the fingers pinch the knob's fin and hold it while the wrist turns the knob a quarter turn "
    "about its axis: contact holds through the turn (continuous), and the pinch point goes round "
    "the axis on one short arc (one translation axis); the table's row is a fingertip pushing "
    "the pointer round, a brief touch"
)

_KNOB_START = {"tip": (-0.004, 0.0, 0.02), "euler": (0.0, _FINGERS_FORWARD, 0.0)}
"""The open hand in front of the knob, fingers forward (+x) either side of its fin: the grasp
point 4 mm in front of the knob's grip site and 2 cm above its axis (scripts.KNOB_FIN)."""

_HAND_ON_TOWEL = 0.012
"""Height (m) of the open hand's grasp point over the towel's centre when dry_hands starts: its
finger pads (1 cm below it) 1 cm into the 1.2 cm of cloth over the towel's core, the hand laid
on the towel. Pressed from above, the pads were in contact for the whole 11 mm the cloth gives,
a vertical translation at the labeller's 1 cm axis threshold (0.99-1.22 cm on 25 seeds)."""

_SQUEEZED_IN_PLACE = "111-0-00-01-0"

_WHY_SQUEEZE = (
    "the hand squeezes the dough and twists it in place: it does not translate while in "
    "contact (the table row's translation axis was the approach, outside the manipulation "
    "phase)"
)

_OPEN_DRAWER = -0.15
"""Drawer slide (m) when a task starts with it open."""

_REGISTRY: tuple[Task, ...] = (
    _t("pour", "pour", "cup", "bowl", ("cup", "bowl"), _POUR, tip=(0.0, -0.09, 0.12), held="cup"),
    _t(
        "sprinkle",
        "sprinkle",
        "shaker",
        "bowl",
        ("shaker", "bowl"),
        _SPRINKLE,
        tip=(0.0, 0.0, 0.12),
        euler=(0.0, 180.0, 0.0),
        held="shaker",
    ),
    _t(
        "rotate",
        "rotate",
        None,
        "cup",
        ("cup",),
        "101-0-00-01-0",
        _ROTATE,
        "the hand holds the object while it turns it, so contact is continuous; the table's "
        "row is a brief touch",
        tip=(0.0, 0.0, 0.02),
    ),
    _t(
        "press",
        "press",
        None,
        "button",
        ("button", "stove"),
        _PRESS,
        tip=(-0.04, 0.0, 0.017),
        closed=True,
    ),
    _t(
        "turn_knob",
        "turn on",
        None,
        "knob",
        ("knob", "stove"),
        _KNOB_PINCHED,
        _KNOB,
        _WHY_KNOB,
        **_KNOB_START,
    ),
    _t("push", "push", None, "plate", ("plate",), _PUSH, tip=(-0.106, 0.0, 0.009), closed=True),
    _t("pull", "pull", None, "patty", ("patty",), _PUSH, tip=(0.07, 0.0, 0.009), closed=True),
    _t(
        "wipe",
        "wipe",
        "sponge",
        "plate",
        ("sponge", "plate"),
        _PUSH,
        tip=(0.0, 0.0, 0.008),
        held="sponge",
    ),
    _t(
        "spread",
        "spread",
        "spoon",
        "plate",
        ("spoon", "plate"),
        _PUSH,
        tip=(-0.03, 0.0, 0.01),
        euler=(0.0, 10.0, 0.0),
        held="spoon",
    ),
    _t(
        "flip",
        "flip",
        "turner",
        "patty",
        ("turner", "patty"),
        _FLIP,
        tip=(0.045, 0.0, 0.02),
        held="turner",
        place="tool",
    ),
    _t("pick_place", "pick", None, "cup", ("cup",), _PICK, tip=(0.0, 0.0, 0.06)),
    _t("put_in", "put in", None, "cup", ("cup", "sink"), _PICK, tip=(0.0, 0.0, 0.06)),
    _t(
        "take_out",
        "take out",
        None,
        "cup",
        ("cup", "sink"),
        _PICK,
        tip=(0.0, 0.0, 0.06),
        place="sink",
    ),
    _t(
        "open_door",
        "open",
        None,
        "door",
        ("door", "cupboard"),
        _DOOR_TURNED,
        _DOOR,
        _WHY_DOOR,
        tip=(_BEFORE_HANDLE, 0.0, 0.0),
        euler=(0.0, _FINGERS_FORWARD, 0.0),
    ),
    _t(
        "close_door",
        "close",
        None,
        "door",
        ("door", "cupboard"),
        _DOOR_TURNED,
        _DOOR,
        _WHY_DOOR,
        tip=(_BEFORE_HANDLE, 0.0, 0.0),
        frame="passive",
        euler=(math.degrees(DOOR_WRIST_FOLLOW * _OPEN_DOOR), _FINGERS_FORWARD, 0.0),
        joints=(("door_hinge", _OPEN_DOOR),),
    ),
    _t(
        "open_drawer",
        "open",
        None,
        "drawer",
        ("drawer",),
        _DRAWER_PULL,
        _DOOR,
        _WHY_DRAWER,
        tip=(-0.031, -0.03, 0.0),
        euler=(90.0, 0.0, 0.0),
    ),
    _t(
        "close_drawer",
        "close",
        None,
        "drawer",
        ("drawer",),
        _DRAWER_PULL,
        _DOOR,
        _WHY_DRAWER,
        tip=(-0.03, -0.03, 0.01),
        closed=True,
        joints=(("drawer_slide", _OPEN_DRAWER),),
    ),
    _t(
        "shake_revolute",
        "shake",
        None,
        "cup",
        ("cup",),
        _SHAKE_REV,
        tip=(0.0, 0.0, 0.15),
        held="cup",
        place="hand",
    ),
    _t(
        "shake_prismatic",
        "shake",
        None,
        "shaker",
        ("shaker",),
        _SHAKE_PRI,
        tip=(0.0, 0.0, 0.15),
        held="shaker",
        place="hand",
    ),
    _t(
        "shake_wash",
        "wash",
        "sponge",
        "plate",
        ("sponge", "plate", "sink"),
        _WASH,
        tip=(0.0, 0.0, 0.008),
        held="sponge",
        place="sink",
    ),
    _t(
        "dry",
        "dry",
        "towel",
        "cup",
        ("towel", "cup"),
        "111-1-01-00-0",
        _DRY,
        "the towel is rubbed back and forth across the cup's top, pressed into its cloth: soft, "
        "continuous contact, repeated strokes along one axis, no turn; the table's row is a dab "
        "with the towel carried about",
        tip=(0.0, 0.0, 0.045),
        held="towel",
    ),
    _t(
        "dry_hands",
        "dry",
        None,
        "towel",
        ("towel", "hand"),
        "111-1-01-01-1",
        _DRY_HANDS,
        "the hand, laid pressed into the towel, rubs back and forth along it, several strokes, "
        "the wrist swinging with each: repeated; the table's row is one stroke",
        tip=(0.0, 0.0, _HAND_ON_TOWEL),
    ),
    _t("squeeze_in_hand", "squeeze", None, "dough", ("dough",), _SQUEEZE_HAND, tip=(0.0, 0.0, 0.0)),
    _t(
        "squeeze",
        "squeeze",
        None,
        "dough",
        ("dough",),
        _SQUEEZED_IN_PLACE,
        _SQUEEZE,
        _WHY_SQUEEZE,
        tip=(0.0, 0.0, 0.06),
    ),
    _t("squeeze_fold", "fold", None, "dough", ("dough",), _FOLD, tip=(0.0, 0.0, 0.01)),
    _t(
        "dip",
        "dip",
        "spoon",
        "bowl",
        ("spoon", "bowl"),
        _DIP,
        tip=(0.0, 0.0, 0.03),
        euler=(0.0, 45.0, 0.0),
        held="spoon",
    ),
    _t(
        "insert",
        "insert",
        "knife",
        "loaf",
        ("knife", "bread"),
        _DIP,
        tip=(0.0, 0.0, 0.01),
        held="knife",
    ),
    _t(
        "pierce",
        "pierce",
        "knife",
        "patty",
        ("knife", "patty"),
        _DIP,
        tip=(0.0, 0.0, 0.015),
        held="knife",
    ),
    _t(
        "cut",
        "cut",
        "knife",
        "loaf",
        ("knife", "bread"),
        _CUT,
        tip=(0.0, 0.0, 0.012),
        held="knife",
        cut_plane=2,
    ),
    _t(
        "slice",
        "slice",
        "knife",
        "loaf",
        ("knife", "bread"),
        _CUT,
        tip=(0.0, 0.0, 0.012),
        held="knife",
        cut_plane=3,
    ),
    _t(
        "chop",
        "chop",
        "knife",
        "loaf",
        ("knife", "bread"),
        _CUT,
        tip=(0.0, 0.0, 0.05),
        held="knife",
        cut_plane=1,
    ),
    _t(
        "peel",
        "peel",
        "knife",
        "loaf",
        ("knife", "bread"),
        _CUT,
        tip=(0.025, 0.0, 0.008),
        held="knife",
        cut_plane=0,
    ),
    _t(
        "scrape",
        "scrape",
        "knife",
        "board",
        ("knife", "board"),
        _PUSH,
        _CUT,
        "the blade's edge is dragged across the rigid board: nothing gives or comes apart, and "
        "the board stays put; the table's row counts what is scraped off, which the kitchen "
        "does not model",
        tip=(0.0, 0.1, 0.023),
        held="knife",
    ),
    _t(
        "mix",
        "mix",
        "spoon",
        "bowl",
        ("spoon", "bowl"),
        _MIX,
        tip=(0.0, 0.0, -0.008),
        euler=(0.0, 50.0, 0.0),
        held="spoon",
    ),
    _t(
        "stir",
        "stir",
        "spoon",
        "bowl",
        ("spoon", "bowl"),
        _MIX,
        tip=(0.0, 0.0, -0.008),
        euler=(0.0, 50.0, 0.0),
        held="spoon",
    ),
    _t(
        "beat",
        "beat",
        "whisk",
        "bowl",
        ("whisk", "bowl"),
        _MIX,
        tip=(0.0, 0.0, -0.005),
        euler=(0.0, 40.0, 0.0),
        held="whisk",
    ),
    _t(
        "whisk",
        "whisk",
        "whisk",
        "bowl",
        ("whisk", "bowl"),
        _MIX,
        tip=(0.0, 0.0, -0.005),
        euler=(0.0, 40.0, 0.0),
        held="whisk",
    ),
)

_SPOON_IN_BOWL = {"tip": (0.0, 0.0, -0.008), "euler": (0.0, 50.0, 0.0), "held": "spoon"}
_WHISK_IN_BOWL = {"tip": (0.0, 0.0, -0.005), "euler": (0.0, 40.0, 0.0), "held": "whisk"}
_SHAKER_OVER = {"tip": (0.0, 0.0, 0.1), "euler": (0.0, 180.0, 0.0), "held": "shaker"}
_HELD_CUP = {"tip": (0.0, 0.0, 0.15), "held": "cup", "place": "hand"}
_HELD_SHAKER = {"tip": (0.0, 0.0, 0.15), "held": "shaker", "place": "hand"}

_ALTERNATIVES: dict[str, tuple[_Alt, ...]] = {
    "pour": (
        _alt("cup", "plate", ("cup", "plate"), tip=(0.0, -0.09, 0.12), held="cup"),
        _alt("shaker", "bowl", ("shaker", "bowl"), tip=(0.0, -0.09, 0.2), held="shaker"),
    ),
    "sprinkle": (
        _alt("shaker", "plate", ("shaker", "plate"), **_SHAKER_OVER),
        _alt("shaker", "patty", ("shaker", "patty"), **_SHAKER_OVER),
    ),
    "rotate": (_alt(None, "plate", ("plate",), tip=(0.0, 0.0, 0.02)),),
    "press": (_alt(None, "button_2", ("button", "stove"), tip=(-0.04, 0.0, 0.017), closed=True),),
    "turn_knob": (_alt(None, "knob_2", ("knob", "stove"), **_KNOB_START),),
    "push": (
        _alt(
            None, "patty", ("patty",), tip=(0.0, -0.061, 0.009), euler=(90.0, 0.0, 0.0), closed=True
        ),
    ),
    "pick_place": (_alt(None, "shaker", ("shaker",), tip=(0.0, 0.0, 0.07)),),
    "put_in": (_alt(None, "shaker", ("shaker", "sink"), tip=(0.0, 0.0, 0.07)),),
    "take_out": (_alt(None, "shaker", ("shaker", "sink"), tip=(0.0, 0.0, 0.07), place="sink"),),
    "shake_revolute": (_alt(None, "shaker", ("shaker",), **_HELD_SHAKER),),
    "shake_prismatic": (_alt(None, "cup", ("cup",), **_HELD_CUP),),
    "dry": (_alt("towel", "shaker", ("towel", "shaker"), tip=(0.0, 0.0, 0.051), held="towel"),),
    "dip": (
        _alt(
            "whisk",
            "bowl",
            ("whisk", "bowl"),
            tip=(0.0, 0.0, 0.03),
            euler=(0.0, 35.0, 0.0),
            held="whisk",
        ),
    ),
    "insert": (_alt("knife", "patty", ("knife", "patty"), tip=(0.0, 0.0, 0.015), held="knife"),),
    "pierce": (_alt("knife", "loaf", ("knife", "bread"), tip=(0.0, 0.0, 0.01), held="knife"),),
    "mix": (_alt("whisk", "bowl", ("whisk", "bowl"), **_WHISK_IN_BOWL),),
    "stir": (_alt("whisk", "bowl", ("whisk", "bowl"), **_WHISK_IN_BOWL),),
    "beat": (_alt("spoon", "bowl", ("spoon", "bowl"), **_SPOON_IN_BOWL),),
}
"""Other compatible objects per task (variant 1, 2, ... after the registry's default)."""


def _variants(task: Task) -> tuple[Task, ...]:
    alts = _ALTERNATIVES.get(task.name, ())
    more = (
        replace(task, tool=a.tool, passive=a.passive, nouns=a.nouns, start=a.start, variant=i)
        for i, a in enumerate(alts, start=1)
    )
    return (task, *more)


TASKS: tuple[str, ...] = tuple(t.name for t in _REGISTRY)
"""Every registered task name, in a fixed order."""

_BY_NAME: dict[str, tuple[Task, ...]] = {t.name: _variants(t) for t in _REGISTRY}


def task_variants(name: str) -> tuple[Task, ...]:
    """Every variant of the task called ``name`` (its compatible object sets), default first."""
    try:
        return _BY_NAME[name]
    except (KeyError, TypeError):
        raise UnknownTask(f"unknown task {name!r}; valid tasks: {', '.join(TASKS)}") from None


def get_task(name: str, variant: int = 0) -> Task:
    """The task called ``name`` with variant ``variant``'s objects (0: the default ones).

    UnknownTask (listing the valid names) for an unknown name, ValueError for a variant the
    task does not have."""
    found = task_variants(name)
    if isinstance(variant, bool) or not isinstance(variant, int) or not 0 <= variant < len(found):
        objects = ", ".join(f"{t.variant}: {t.objects}" for t in found)
        raise ValueError(f"task {name!r} has no variant {variant!r}; its variants are {objects}")
    return found[variant]


def tasks_for_code(code: MotionCode | str) -> tuple[Task, ...]:
    """The tasks whose declared code is ``code``; NoTaskForCode when there are none."""
    target = MotionCode.parse(code)
    found = tuple(t for t in _REGISTRY if t.code == target)
    if not found:
        covered = sorted({str(t.code) for t in _REGISTRY})
        raise NoTaskForCode(
            f"no task declares code {target}; codes with a task: {', '.join(covered)}"
        )
    return found


def _check_registry() -> None:
    """Each task's table code must be a row of Table II listing its verb, and a declared code
    that differs from it must say why; a variant holds its own tool (or its passive object,
    when the hand moves that)."""
    for task in _REGISTRY:
        rows = [r for r in VERB_TABLE if r.code == task.table_code]
        if not any(task.verb in r.verbs for r in rows):
            raise RuntimeError(f"task {task.name}: verb {task.verb!r} not in row {task.table_code}")
        if (task.code != task.table_code) != bool(task.why):
            raise RuntimeError(f"task {task.name}: a why exactly when code differs from table")
    for name in _ALTERNATIVES:
        for task in task_variants(name):
            if task.start.held not in (task.tool, task.passive):
                raise RuntimeError(f"task {name} variant {task.variant}: holds {task.start.held}")


_check_registry()
