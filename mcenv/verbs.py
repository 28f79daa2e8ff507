"""The paper's Table II: which motions carry which code. Many-to-many, looked up both ways."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from mcenv.taxonomy import MotionCode


@dataclass(frozen=True)
class VerbRow:
    """One row of Table II: a code, the row's text as printed, and the verbs it names."""

    code: MotionCode
    label: str
    verbs: tuple[str, ...]


def _row(code: str, label: str, *verbs: str) -> VerbRow:
    return VerbRow(MotionCode.parse(code), label, tuple(verbs))


VERB_TABLE: tuple[VerbRow, ...] = (
    _row("000-0-00-01-0", "pour", "pour"),
    _row("000-0-01-00-0", "sprinkle", "sprinkle"),
    _row("100-0-00-01-0", "rotate", "rotate"),
    _row("100-0-01-00-1", "switch, press, turn on (button)", "switch", "press", "turn on"),
    _row("100-0-11-01-1", "turn on, switch (knob)", "turn on", "switch"),
    _row(
        "101-0-01-00-0", "pull, push, move, wipe, spread", "pull", "push", "move", "wipe", "spread"
    ),
    _row("101-0-01-01-0", "turn over, flip", "turn over", "flip"),
    _row(
        "101-0-11-00-0",
        "put/take (in, out), remove, pick, place",
        "put",
        "take",
        "put in",
        "put out",
        "take in",
        "take out",
        "remove",
        "pick",
        "place",
    ),
    _row("101-0-11-00-1", "open, close (door)", "open", "close"),
    _row("101-1-00-01-0", "shake (revolute)", "shake"),
    _row("101-1-01-00-0", "shake (prismatic)", "shake"),
    _row("101-1-11-01-1", "shake, wash, move", "shake", "wash", "move"),
    _row("110-0-11-01-0", "dry, shake (drying)", "dry", "shake"),
    _row("111-0-00-00-0", "squeeze (in hand)", "squeeze"),
    _row("111-0-01-00-0", "dip, insert, pierce, crack (egg)", "dip", "insert", "pierce", "crack"),
    _row(
        "111-0-01-00-1",
        "peel, break, cut, chop, slice, scrape",
        "peel",
        "break",
        "cut",
        "chop",
        "slice",
        "scrape",
    ),
    _row("111-0-01-01-0", "squeeze", "squeeze"),
    _row("111-0-01-01-1", "dry (hands)", "dry"),
    _row("111-0-11-00-0", "fold, break, spread, squeeze", "fold", "break", "spread", "squeeze"),
    _row("111-1-11-00-0", "mix, stir, beat, whisk", "mix", "stir", "beat", "whisk"),
)
"""All 20 rows, in the paper's order."""


def normalise_verb(verb: str) -> str:
    """Lower-case; collapse spaces, hyphens, underscores (``Turn-Over`` -> ``turn over``)."""
    return re.sub(r"[\s_\-]+", " ", verb.strip().lower())


def codes_for(verb: str) -> list[MotionCode]:
    """Every code whose row names ``verb`` (case-insensitive); empty for an unknown verb."""
    v = normalise_verb(verb)
    return [row.code for row in VERB_TABLE if v in row.verbs]


def verbs_for(code: MotionCode | str | Sequence[int]) -> list[str]:
    """The verbs of every row that has ``code``; empty for a code outside the table."""
    c = MotionCode.parse(code)
    out: list[str] = []
    for row in VERB_TABLE:
        if row.code == c:
            out.extend(v for v in row.verbs if v not in out)
    return out


def rows_for(code: MotionCode | str | Sequence[int]) -> list[VerbRow]:
    """The table rows with ``code`` (row labels keep the paper's qualifiers, e.g. '(knob)')."""
    c = MotionCode.parse(code)
    return [row for row in VERB_TABLE if row.code == c]
