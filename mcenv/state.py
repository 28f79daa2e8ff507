"""The env's state vector: its fields by name, shared by the env (which fills it) and the
scripted motions (which read it), so neither has to import the other."""

from __future__ import annotations

STATE_FIELDS: tuple[tuple[str, int], ...] = (
    ("hand_pos", 3),
    ("hand_quat", 4),
    ("hand_angvel", 3),
    ("hand_linvel", 3),
    ("grip", 1),
    ("fingers", 1),
    ("holding", 1),
    ("tip_pos", 3),
    ("tool_pos", 3),
    ("tool_quat", 4),
    ("passive_pos", 3),
    ("passive_quat", 4),
    ("passive_joint", 1),
    ("pieces", 1),
)
"""The state vector, in order: name and size. ``tool_*`` is the hand's pose for a bare-hand
task; ``passive_joint`` is the hinge/slide value of an articulated passive part (else 0)."""


def state_layout() -> dict[str, slice]:
    """Name -> slice of each field in the state vector."""
    layout, start = {}, 0
    for name, size in STATE_FIELDS:
        layout[name] = slice(start, start + size)
        start += size
    return layout
