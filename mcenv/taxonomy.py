"""The 9-bit motion code of Alibayev, Paulius and Sun: parsing, validation, components.

A code is written ``III-R-PP-VV-S``: interaction (3 bits), recurrence (1), active prismatic
DOF (2), active revolute DOF (2), passive motion (1). 5 * 2 * 3 * 3 * 2 = 180 codes are valid.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import ClassVar

COMPONENTS: tuple[str, ...] = ("interaction", "recurrence", "prismatic", "revolute", "passive")
"""The five components, in bit order."""

COMPONENT_TITLES: dict[str, str] = {
    "interaction": "interaction",
    "recurrence": "recurrence",
    "prismatic": "active prismatic",
    "revolute": "active revolute",
    "passive": "passive motion",
}

COMPONENT_BITS: tuple[int, ...] = (3, 1, 2, 2, 1)
"""Bits per component; they sum to 9."""

INTERACTION_VALUES: tuple[str, ...] = ("000", "100", "101", "110", "111")
RECURRENCE_VALUES: tuple[str, ...] = ("0", "1")
DOF_VALUES: tuple[str, ...] = ("00", "01", "11")
PASSIVE_VALUES: tuple[str, ...] = ("0", "1")

COMPONENT_VALUES: tuple[tuple[str, ...], ...] = (
    INTERACTION_VALUES,
    RECURRENCE_VALUES,
    DOF_VALUES,
    DOF_VALUES,
    PASSIVE_VALUES,
)
"""The valid bit strings of each component; a component's class index is its position here."""

NUM_CLASSES: tuple[int, ...] = tuple(len(v) for v in COMPONENT_VALUES)
"""Classes per component (5, 2, 3, 3, 2): the sizes of the predictor's five heads."""

_INTERACTION_WORDS = {
    "000": "non-contact",
    "100": "contact, rigid engagement, discontinuous",
    "101": "contact, rigid engagement, continuous",
    "110": "contact, soft engagement, discontinuous",
    "111": "contact, soft engagement, continuous",
}
_DOF_WORDS = {"00": "none", "01": "one DOF", "11": "many DOF"}
_WORDS = (
    _INTERACTION_WORDS,
    {"0": "acyclical", "1": "cyclical"},
    {k: f"{v} of translation" if k != "00" else "no translation" for k, v in _DOF_WORDS.items()},
    {k: f"{v} of rotation" if k != "00" else "no rotation" for k, v in _DOF_WORDS.items()},
    {
        "0": "the passive object does not move relative to the active object",
        "1": "the passive object moves on a trajectory of its own",
    },
)


class InvalidMotionCode(ValueError):
    """Raised for a string, sequence or component index that is not one of the 180 codes."""


def _check_component(index: int, value: str) -> None:
    """Raise InvalidMotionCode naming the component when ``value`` is not one of its values."""
    name = COMPONENT_TITLES[COMPONENTS[index]]
    if value in COMPONENT_VALUES[index]:
        return
    if index == 0:
        if value[0] == "0":
            raise InvalidMotionCode(f"interaction '{value}': a non-contact code must be 000")
        raise InvalidMotionCode(f"interaction '{value}': not a valid interaction")
    if index in (2, 3):
        raise InvalidMotionCode(
            f"{name} '{value}': DOF must be 00 (none), 01 (one) or 11 (many); 10 is not valid"
        )
    raise InvalidMotionCode(f"{name} '{value}': not a valid value")


def _split(bits: Sequence[int]) -> list[str]:
    """Cut 9 bits into the five component strings."""
    out, i = [], 0
    for n in COMPONENT_BITS:
        out.append("".join(str(b) for b in bits[i : i + n]))
        i += n
    return out


@dataclass(frozen=True, order=True)
class MotionCode:
    """One valid 9-bit motion code; hashable, ordered by its bits.

    Build it with :meth:`parse` or :meth:`from_components`; the constructor validates too.
    """

    bits: tuple[int, ...]

    LENGTH: ClassVar[int] = 9

    def __post_init__(self) -> None:
        bits = tuple(self.bits)
        if len(bits) != self.LENGTH:
            raise InvalidMotionCode(f"motion code needs 9 bits, got {len(bits)}")
        if any(b not in (0, 1) for b in bits):
            raise InvalidMotionCode(f"motion code bits must be 0 or 1, got {list(bits)}")
        for i, value in enumerate(_split(bits)):
            _check_component(i, value)
        object.__setattr__(self, "bits", tuple(int(b) for b in bits))

    @classmethod
    def parse(cls, value: str | Sequence[int] | MotionCode) -> MotionCode:
        """Read ``"101-0-01-01-0"``, ``"101001010"``, a sequence of 9 ints, or a MotionCode."""
        if isinstance(value, MotionCode):
            return value
        if isinstance(value, str):
            return cls(_bits_from_string(value))
        try:
            items = list(value)
        except TypeError as err:
            raise InvalidMotionCode(f"cannot read a motion code from {value!r}") from err
        try:
            bits = tuple(int(b) for b in items)
        except (TypeError, ValueError) as err:
            raise InvalidMotionCode(f"motion code bits must be 0 or 1, got {items!r}") from err
        if any(b != x for b, x in zip(bits, items, strict=True)):
            raise InvalidMotionCode(f"motion code bits must be 0 or 1, got {items!r}")
        return cls(bits)

    @classmethod
    def from_components(
        cls, interaction: int, recurrence: int, prismatic: int, revolute: int, passive: int
    ) -> MotionCode:
        """Build a code from its five class indices (the inverse of :attr:`components`)."""
        indices = (interaction, recurrence, prismatic, revolute, passive)
        bits: list[int] = []
        for i, idx in enumerate(indices):
            values = COMPONENT_VALUES[i]
            if not isinstance(idx, int | bool) and not hasattr(idx, "__index__"):
                raise InvalidMotionCode(f"{COMPONENTS[i]} index must be an int, got {idx!r}")
            idx = int(idx)
            if not 0 <= idx < len(values):
                raise InvalidMotionCode(
                    f"{COMPONENTS[i]} index {idx} out of range 0..{len(values) - 1}"
                )
            bits.extend(int(c) for c in values[idx])
        return cls(tuple(bits))

    @classmethod
    def all(cls) -> list[MotionCode]:
        """The 180 valid codes, in component-index order (interaction slowest)."""
        return [cls.from_components(*c) for c in itertools.product(*map(range, NUM_CLASSES))]

    @property
    def components(self) -> tuple[int, int, int, int, int]:
        """The five class indices: interaction 0..4, recurrence 0..1, prismatic 0..2,
        revolute 0..2, passive 0..1."""
        parts = _split(self.bits)
        return tuple(COMPONENT_VALUES[i].index(p) for i, p in enumerate(parts))  # type: ignore[return-value]

    @property
    def parts(self) -> tuple[str, ...]:
        """The five component bit strings, e.g. ``("101", "0", "01", "01", "0")``."""
        return tuple(_split(self.bits))

    @property
    def contact(self) -> bool:
        """True for the four contact interactions."""
        return self.bits[0] == 1

    def hamming(self, other: MotionCode | str | Sequence[int]) -> int:
        """Number of the 9 bits that differ from ``other``."""
        other = MotionCode.parse(other)
        return sum(a != b for a, b in zip(self.bits, other.bits, strict=True))

    def describe(self) -> str:
        """Each component in words, one line each."""
        lines = []
        for i, part in enumerate(self.parts):
            title = COMPONENT_TITLES[COMPONENTS[i]]
            lines.append(f"{title:<17} {part:<4} {_WORDS[i][part]}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return "-".join(self.parts)

    def __repr__(self) -> str:
        return f"MotionCode('{self}')"


def _bits_from_string(text: str) -> tuple[int, ...]:
    """Turn a hyphenated or plain 9-character string into bits, naming the problem if any."""
    s = text.strip()
    if "-" in s:
        groups = s.split("-")
        if [len(g) for g in groups] != list(COMPONENT_BITS):
            raise InvalidMotionCode(
                f"motion code '{text}': expected groups III-R-PP-VV-S (3-1-2-2-1 bits)"
            )
        s = "".join(groups)
    if len(s) != MotionCode.LENGTH:
        raise InvalidMotionCode(f"motion code '{text}': needs 9 bits, got {len(s)}")
    bad = sorted({c for c in s if c not in "01"})
    if bad:
        raise InvalidMotionCode(f"motion code '{text}': bits must be 0 or 1, found {bad}")
    return tuple(int(c) for c in s)


def parse_codes(values: Iterable[str]) -> list[MotionCode]:
    """Parse many codes at once (e.g. a CLI list)."""
    return [MotionCode.parse(v) for v in values]
