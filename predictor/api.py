"""Predict from Python: ``predictor.load(RUN).predict(frames, nouns=[...])``."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from mcenv.taxonomy import COMPONENT_VALUES, COMPONENTS, MotionCode
from mcenv.verbs import rows_for
from predictor.data import prepare_inputs
from predictor.flow import compute_flow, default_method
from predictor.model import decode_codes, probabilities
from predictor.runs import LoadedModel, load_run
from predictor.video import DEFAULT_FPS, VideoError, read_video, sample_indices

MIN_FRAMES = 2
"""A clip needs two sampled frames at least: flow is the motion between consecutive frames."""


@dataclass
class Prediction:
    """A predicted code, each component's class probabilities, and its motions in Table II."""

    code: MotionCode
    probabilities: dict[str, dict[str, float]]
    motions: list[str]
    model: str
    stream: str

    def to_dict(self) -> dict:
        return {
            "code": str(self.code),
            "probabilities": self.probabilities,
            "motions": self.motions,
            "model": self.model,
            "stream": self.stream,
        }

    def report(self) -> str:
        """Text for a terminal: the code, its motions, and each component's probabilities."""
        lines = [
            f"motion code: {self.code}",
            "motions: " + ("; ".join(self.motions) or "none in the paper's table"),
        ]
        for comp, probs in self.probabilities.items():
            cells = "  ".join(f"{k}:{v:.2f}" for k, v in probs.items())
            lines.append(f"  {comp:<12} {cells}")
        lines.append(f"({self.model} model, {self.stream} stream)")
        return "\n".join(lines)


class Predictor:
    """A trained run: picks the nouns model when nouns are given, else the baseline."""

    def __init__(self, models: dict[str, LoadedModel]) -> None:
        self.models = models

    def _pick(self, nouns: Sequence[str] | None) -> LoadedModel:
        if nouns and "nouns" in self.models:
            return self.models["nouns"]
        if "baseline" in self.models:
            return self.models["baseline"]
        raise ValueError("this run has only a model trained with nouns: pass nouns=[...]")

    @torch.no_grad()
    def predict(
        self, frames: np.ndarray, nouns: Sequence[str] | None = None, fps: float = DEFAULT_FPS
    ) -> Prediction:
        """Code for uint8 RGB frames (T, H, W, 3) recorded at ``fps`` frames per second."""
        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
            raise ValueError(
                f"frames must be uint8 (T, H, W, 3), got {frames.dtype} {frames.shape}"
            )
        model = self._pick(nouns)
        cfg = model.config
        rgb = frames[sample_indices(len(frames), fps, cfg["fps"])]
        if len(rgb) < MIN_FRAMES:
            raise VideoError(
                f"clip too short: {len(rgb)} frame(s) at {cfg['fps']} fps, need {MIN_FRAMES}"
            )
        flow = compute_flow(rgb, default_method()) if "flow" in model.spec.streams else None
        inputs = {
            k: v.unsqueeze(0)
            for k, v in prepare_inputs(
                rgb, flow, cfg["frames"], cfg["size"], model.spec.streams
            ).items()
        }
        if model.encoder is not None:
            inputs["nouns"] = torch.from_numpy(model.encoder.encode(list(nouns or []))).unsqueeze(0)
        probs = probabilities(model.net(inputs))
        stream = "fused" if "fused" in probs else model.spec.streams[0]
        heads = probs[stream]
        code = decode_codes(heads)[0]
        table = {
            comp: {
                v: float(p) for v, p in zip(COMPONENT_VALUES[i], heads[i][0].tolist(), strict=True)
            }
            for i, comp in enumerate(COMPONENTS)
        }
        motions = [row.label for row in rows_for(code)]
        return Prediction(code, table, motions, model.name, stream)

    def predict_video(self, path: str | Path, nouns: Sequence[str] | None = None) -> Prediction:
        """Code for a video file (any frame rate: frames are resampled to the model's fps)."""
        frames, fps = read_video(path, min_frames=MIN_FRAMES)
        return self.predict(frames, nouns=nouns, fps=fps or DEFAULT_FPS)


def load(run: str | Path) -> Predictor:
    """Load a run folder written by ``predictor train`` (or one of its checkpoints)."""
    return Predictor(load_run(run))
