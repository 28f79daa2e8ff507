"""mcenv: motion codes, and a MuJoCo kitchen that executes manipulations and measures their code.

Importing the package registers ``MotionCodeKitchen-v0`` with gymnasium (lazily, by string
entry point) and sets ``MUJOCO_GL=egl`` when the user has not chosen a GL backend.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from mcenv.taxonomy import (  # noqa: E402
    COMPONENTS,
    NUM_CLASSES,
    InvalidMotionCode,
    MotionCode,
)
from mcenv.verbs import VERB_TABLE, codes_for, verbs_for  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "COMPONENTS",
    "NUM_CLASSES",
    "VERB_TABLE",
    "InvalidMotionCode",
    "MotionCode",
    "codes_for",
    "verbs_for",
]
