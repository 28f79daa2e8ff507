"""Predict from Python: ``predictor.load(RUN).predict(frames, nouns=[...])``."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from mcenv.taxonomy import COMPONENT_VALUES, COMPONENTS, MotionCode
from mcenv.verbs import rows_for
from predictor.config import source_size
from predictor.data import prepare_inputs
from predictor.model import decode_codes, probabilities
from predictor.runs import LoadedModel, load_run, run_flow_spec
from predictor.video import (
    DEFAULT_FPS,
    Clip,
    VideoError,
    read_clip,
    sample_indices,
    window_spans,
)
from predictor.views import ViewsError, run_views

MIN_FRAMES = 2
"""A clip needs two sampled frames at least: flow is the motion between consecutive frames."""

LONG_SECONDS = 5.0
"""A video longer than the longest clip the kitchen's demos make (3-5 s) holds more than one
motion: with ``window="auto"`` it is cut into windows of ``AUTO_WINDOW_SECONDS``."""

AUTO_WINDOW_SECONDS = 4.0
"""The middle of the demos' 3-5 s: the window a long video is cut into unless told."""


@dataclass
class Prediction:
    """A predicted code, each component's class probabilities, and its motions in Table II,
    for the clip from ``start`` to ``end`` seconds of its video."""

    code: MotionCode
    probabilities: dict[str, dict[str, float]]
    motions: list[str]
    model: str
    stream: str
    start: float = 0.0
    end: float = 0.0

    def to_dict(self) -> dict:
        return {
            "code": str(self.code),
            "probabilities": self.probabilities,
            "motions": self.motions,
            "model": self.model,
            "stream": self.stream,
            "start": round(self.start, 4),
            "end": round(self.end, 4),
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


def parse_window(text: str | None, source_fps: float) -> float | None:
    """``--window`` in seconds: ``4`` or ``4s`` seconds, ``48f`` source frames (at the video's
    rate), ``auto`` or None as is (``Predictor.predict_windows`` decides)."""
    if text is None or text == "auto":
        return None
    value = text.strip().lower()
    try:
        if value.endswith("f"):
            seconds = float(value[:-1]) / source_fps
        else:
            seconds = float(value.removesuffix("s"))
    except ValueError as err:
        raise ValueError(f"--window {text!r}: give seconds (4, 4s) or frames (48f)") from err
    if not seconds > 0:
        raise ValueError(f"--window {text!r}: must be positive")
    return seconds


class Predictor:
    """A trained run: picks the nouns model when nouns are given, else the baseline.

    ``flow`` (a ``--flow`` name) asserts the flow method; a run trained on another one is a
    FlowMismatch, as is a run whose recorded flow cannot be made for a new video.
    """

    def __init__(self, models: dict[str, LoadedModel], flow: str | None = None) -> None:
        self.models = models
        self.flow = flow

    def pick(self, nouns: Sequence[str] | None) -> LoadedModel:
        """The model that runs for these nouns: the nouns model when given nouns, else baseline."""
        if nouns and "nouns" in self.models:
            return self.models["nouns"]
        if "baseline" in self.models:
            return self.models["baseline"]
        raise ValueError("this run has only a model trained with nouns: pass nouns=[...]")

    def inputs(
        self,
        frames: np.ndarray | Sequence[np.ndarray],
        nouns: Sequence[str] | None = None,
        fps: float = DEFAULT_FPS,
    ) -> dict[str, torch.Tensor]:
        """The model's input tensors (batch of one) for uint8 RGB frames (T, H, W, 3) recorded
        at ``fps``: resampled to the model's rate, flow as the run recorded it, centre crop. A
        model trained on several views together (``predictor.views``) takes a list of frame
        arrays, one per view, in the order of its ``views``."""
        model = self.pick(nouns)
        views = run_views(model.config)
        if views:
            if isinstance(frames, np.ndarray) or len(frames) != len(views):
                raise ViewsError(
                    f"this model reads the views {', '.join(views)} of an episode together: "
                    f"pass a list of {len(views)} frame arrays, in that order"
                )
            per_view = [self._view_inputs(model, f, fps) for f in frames]
            inputs = {k: torch.stack([v[k] for v in per_view]) for k in per_view[0]}
        else:
            inputs = self._view_inputs(model, frames, fps)
        inputs = {k: v.unsqueeze(0) for k, v in inputs.items()}
        if model.encoder is not None:
            inputs["nouns"] = torch.from_numpy(model.encoder.encode(list(nouns or []))).unsqueeze(0)
        return inputs

    def _view_inputs(
        self, model: LoadedModel, frames: np.ndarray, fps: float
    ) -> dict[str, torch.Tensor]:
        """One view's stream tensors (no batch axis) for uint8 RGB frames at ``fps``."""
        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
            raise ValueError(
                f"frames must be uint8 (T, H, W, 3), got {frames.dtype} {frames.shape}"
            )
        cfg = model.config
        rgb = frames[sample_indices(len(frames), fps, cfg["fps"])]
        if len(rgb) < MIN_FRAMES:
            raise VideoError(
                f"clip too short: {len(rgb)} frame(s) at {cfg['fps']:g} fps, need {MIN_FRAMES} "
                f"({(MIN_FRAMES - 1) / cfg['fps']:.2f} s)"
            )
        spec = run_flow_spec(model, self.flow, new_video=True)
        flow = spec.compute(rgb) if spec is not None else None
        return prepare_inputs(
            rgb,
            flow,
            cfg["frames"],
            cfg["size"],
            model.spec.streams,
            crop=cfg.get("crop", "centre"),
        )

    @torch.no_grad()
    def predict(
        self,
        frames: np.ndarray | Sequence[np.ndarray],
        nouns: Sequence[str] | None = None,
        fps: float = DEFAULT_FPS,
    ) -> Prediction:
        """Code for uint8 RGB frames (T, H, W, 3) recorded at ``fps`` frames per second (a list
        of them, one per view, for a model trained with ``--views``)."""
        model = self.pick(nouns)
        probs = probabilities(model.net(self.inputs(frames, nouns, fps)))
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
        length = len(frames) if isinstance(frames, np.ndarray) else len(frames[0])
        return Prediction(code, table, motions, model.name, stream, 0.0, (length - 1) / fps)

    def read(
        self, path: str | Path, nouns: Sequence[str] | None = None, fps: float | None = None
    ) -> Clip:
        """A video file or frame folder (``fps``: a folder's rate) at the model's rate and
        short side (the larger side a motion crop is cut from), by its timestamps
        (``predictor.video.read_clip``)."""
        cfg = self.pick(nouns).config
        size = source_size(cfg)
        return read_clip(path, cfg["fps"], size, source_fps=fps, min_frames=MIN_FRAMES)

    def predict_clip(self, clip: Clip, nouns: Sequence[str] | None = None) -> Prediction:
        """Code for a clip already at the model's rate (``read``)."""
        fps = self.pick(nouns).config["fps"]
        p = self.predict(clip.frames, nouns=nouns, fps=fps)
        p.start, p.end = float(clip.times[0]), float(clip.times[-1])
        return p

    def predict_video(
        self, path: str | Path, nouns: Sequence[str] | None = None, fps: float | None = None
    ) -> Prediction:
        """One code for a whole video (any frame rate: resampled to the model's by timestamps)."""
        return self.predict_clip(self.read(path, nouns, fps), nouns)

    def predict_windows(
        self,
        path: str | Path | Clip,
        nouns: Sequence[str] | None = None,
        window: str | float | None = "auto",
        stride: str | float | None = None,
        fps: float | None = None,
    ) -> list[Prediction]:
        """One code per window of a video: ``window`` seconds (or ``parse_window`` text) every
        ``stride``; ``"auto"``: the whole video up to ``LONG_SECONDS``, else windows of
        ``AUTO_WINDOW_SECONDS``; None: the whole video. A window holds the frames from its start
        up to (not at) its end; the last one holds the video's last frame too."""
        clip = path if isinstance(path, Clip) else self.read(path, nouns, fps)
        spans = self.spans(clip, window, stride)
        out = []
        for i, (start, end) in enumerate(spans):
            p = self.predict_clip(clip.between(start, end, closed=i == len(spans) - 1), nouns)
            p.start, p.end = start, end
            out.append(p)
        return out

    def spans(
        self, clip: Clip, window: str | float | None = "auto", stride: str | float | None = None
    ) -> list[tuple[float, float]]:
        """The (start, end) seconds ``predict_windows`` cuts ``clip`` into."""
        if window == "auto":
            window = AUTO_WINDOW_SECONDS if clip.duration > LONG_SECONDS else None
        if isinstance(window, str):
            window = parse_window(window, clip.source_fps)
        if isinstance(stride, str):
            stride = parse_window(stride, clip.source_fps)
        return window_spans(clip.duration, window, stride)


def load(run: str | Path, flow: str | None = None) -> Predictor:
    """Load a run folder written by ``predictor train`` (or one of its checkpoints); ``flow``
    asserts its flow method (see ``Predictor``)."""
    return Predictor(load_run(run), flow)
