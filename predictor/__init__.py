"""predictor: motion codes from demo videos with the paper's two-stream I3D, noun vectors
and five classifier heads.

``predictor.load(RUN).predict(frames, nouns=[...])`` predicts from Python; the ``predictor``
command trains, evaluates and predicts.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
"""FFmpeg's own log lines would break the one-line error for a corrupt video; errors are ours."""

__version__ = "0.1.0"

if TYPE_CHECKING:
    from predictor.api import Predictor


def load(run: str | Path, flow: str | None = None) -> Predictor:
    """Load a trained run folder; ``flow`` asserts its flow method (see
    :func:`predictor.api.load`)."""
    from predictor.api import load as _load

    return _load(run, flow)


__all__ = ["load"]
