"""Auxiliary training targets from a generated clip's physics: the labeller's continuous evidence
(contact, cycles, the path's principal extents, the passive object's own motion), so a model is
also taught the quantities each component is thresholded from, not only the classes."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

AUX_FIELDS: tuple[str, ...] = (
    "contact_fraction",
    "longest_run_fraction",
    "log_penetration",
    "deformation",
    "log_translation_cycles",
    "log_rotation_cycles",
    "log_prismatic_extent_1",
    "log_prismatic_extent_2",
    "log_prismatic_extent_3",
    "log_revolute_extent_1",
    "log_revolute_extent_2",
    "log_revolute_extent_3",
    "log_passive_own_motion",
    "passive_own_fraction",
)
"""The regressed quantities, in order. Lengths and angles are log10 of the value plus a floor
below anything the labeller tells apart (1 mm, 0.01 rad, ``LENGTH_FLOOR``/``ANGLE_FLOOR``), so
a still axis and a 1 cm one differ by a step as large as 1 cm and 10 cm do."""

LENGTH_FLOOR = 1e-3
"""Metres added before the log: a tenth of the smallest translation the labeller counts (1 cm)."""

ANGLE_FLOOR = 1e-2
"""Radians added before the log: a twentieth of the smallest rotation the labeller counts."""


class EvidenceError(ValueError):
    """A clip whose physics cannot be read: no trajectory file, or not a generated dataset."""


def evidence_vector(evidence: Mapping) -> np.ndarray:
    """``AUX_FIELDS`` (float32) from ``mcenv.labeller.measure_code``'s evidence of one clip."""
    inter, rec = evidence["interaction"], evidence["recurrence"]
    pri, rev, pas = evidence["prismatic"], evidence["revolute"], evidence["passive"]

    def log_len(x: float) -> float:
        return math.log10(max(float(x), 0.0) + LENGTH_FLOOR)

    def log_ang(x: float) -> float:
        return math.log10(max(float(x), 0.0) + ANGLE_FLOOR)

    values = [
        float(inter["contact_fraction"]),
        float(inter["longest_run_fraction"]),
        log_len(inter["max_penetration_m"]),
        min(float(inter["max_deformation"]), 1.0),
        math.log1p(float(rec["translation_cycles"])),
        math.log1p(float(rec["rotation_cycles"])),
        *(log_len(e) for e in pri["extents_m"]),
        *(log_ang(e) for e in rev["extents_rad"]),
        log_len(pas["own_motion_m"]),
        float(pas["own_fraction"]),
    ]
    return np.asarray(values, dtype=np.float32)


def _episode(record: object) -> str:
    """A generated clip's episode id (``mcenv.dataset.episode_id``), or EvidenceError when its
    video id does not end in its camera (not a generated dataset)."""
    from mcenv.dataset import episode_id

    video, camera = str(record.video_id), str(record.camera or "")
    if not camera or not video.endswith("_" + camera):
        raise EvidenceError(
            f"clip {record.uid}: no camera in its video id {video!r}; auxiliary targets need a "
            "dataset from 'mcenv generate'"
        )
    return episode_id(video, camera)


def evidence_targets(records: Sequence, root: str | os.PathLike) -> np.ndarray:
    """(N, len(AUX_FIELDS)) float32: each record's evidence, measured on its episode's
    trajectory (``trajectories/<episode>.npz``, shared by the episode's cameras)."""
    from mcenv.dataset import trajectory_path
    from mcenv.labeller import measure_code
    from mcenv.trajectory import Trajectory

    root = Path(root)
    by_episode: dict[str, np.ndarray] = {}
    rows = []
    for record in records:
        episode = _episode(record)
        if episode not in by_episode:
            path = trajectory_path(root, episode)
            if not path.is_file():
                raise EvidenceError(
                    f"clip {record.uid}: no trajectory {path}; auxiliary targets need a dataset "
                    "from 'mcenv generate'"
                )
            _, evidence = measure_code(Trajectory.load(path))
            by_episode[episode] = evidence_vector(evidence)
        rows.append(by_episode[episode])
    return np.stack(rows) if rows else np.zeros((0, len(AUX_FIELDS)), np.float32)


def standardise(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(z-scores, mean, std) per column; a constant column gets std 1, so its z-score is 0."""
    values = np.asarray(values, dtype=np.float32)
    mean = values.mean(axis=0)
    std = values.std(axis=0)
    std = np.where(std > 1e-6, std, 1.0).astype(np.float32)
    return ((values - mean) / std).astype(np.float32), mean, std
