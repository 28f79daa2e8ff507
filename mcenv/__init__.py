"""mcenv: motion codes, and a MuJoCo kitchen that executes manipulations and measures their code.

Importing the package registers ``MotionCodeKitchen-v0`` with gymnasium (lazily, by string
entry point) and sets ``MUJOCO_GL=egl`` when the user has not chosen a GL backend. The heavier
parts (the env, the labeller, demos) load on first use.
"""

from __future__ import annotations

import importlib
import os
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402

from mcenv.taxonomy import (  # noqa: E402
    COMPONENTS,
    NUM_CLASSES,
    InvalidMotionCode,
    MotionCode,
)
from mcenv.verbs import VERB_TABLE, codes_for, verbs_for  # noqa: E402

__version__ = "0.1.0"

ENV_ID = "MotionCodeKitchen-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="mcenv.env:MotionCodeKitchenEnv")

_LAZY = {
    "TASKS": "mcenv.tasks",
    "UnknownTask": "mcenv.tasks",
    "get_task": "mcenv.tasks",
    "NoTaskForCode": "mcenv.tasks",
    "tasks_for_code": "mcenv.tasks",
    "RenderBackendError": "mcenv.gl",
    "measure_code": "mcenv.labeller",
    "code_reward": "mcenv.labeller",
    "format_evidence": "mcenv.labeller",
    "InvalidTrajectory": "mcenv.labeller",
    "record_demo": "mcenv.demos",
    "record_composed": "mcenv.demos",
    "check_labels": "mcenv.demos",
    "motion_for": "mcenv.scripts",
    "measure_composed": "mcenv.demos",
    "compose_motion": "mcenv.compose",
    "context_for": "mcenv.compose",
    "reachable_codes": "mcenv.compose",
    "COMPOSABLE_CODES": "mcenv.compose",
    "score": "mcenv.scoring",
    "Trajectory": "mcenv.trajectory",
}


def __getattr__(name: str) -> Any:
    """Load the env-side API on first use, so ``import mcenv`` stays light."""
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'mcenv' has no attribute {name!r}")


__all__ = [
    "COMPONENTS",
    "ENV_ID",
    "NUM_CLASSES",
    "VERB_TABLE",
    "InvalidMotionCode",
    "MotionCode",
    "codes_for",
    "verbs_for",
    *_LAZY,
]
