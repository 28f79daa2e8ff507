"""Score any predictor on simulated demos: the paper's metrics, per task, and frequent confusions.

``score(predict_fn)`` takes any callable ``(frames, nouns) -> MotionCode`` (our model or a
user's), records fresh demos (or reads a generated dataset), and compares each prediction with
the code the labeller measured from the demo's physics. The demos are chosen as ``mcenv
generate`` chooses clips, by its planner: task first (the scripted tasks) or code first (each
demo's code drawn, then a scene that performs it, then the composed motion).
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mcenv.taxonomy import MotionCode
from predictor.metrics import (
    code_metrics,
    confusion_matrices,
    per_task_accuracy,
    top_confusions,
)

PredictFn = Callable[[np.ndarray, Sequence[str]], MotionCode]
"""A predictor: uint8 RGB frames (T, H, W, 3) at the demo's fps and the object nouns -> code."""


@dataclass
class ScoredClip:
    """One demo: what it was, the true (measured) code and the prediction; ``drawn`` is the
    code drawn for a code-first demo (empty task first), ``task`` then its scene's task."""

    uid: str
    task: str
    seed: int
    nouns: tuple[str, ...]
    true: MotionCode
    predicted: MotionCode
    drawn: str = ""


@dataclass
class ScoreResult:
    """All scored clips with the paper's metrics, per-task accuracy and top confusions."""

    clips: list[ScoredClip]
    metrics: dict[str, float] = field(default_factory=dict)
    per_task: dict[str, dict[str, float]] = field(default_factory=dict)
    per_code: dict[str, dict[str, float]] = field(default_factory=dict)
    confusions: list[tuple[str, str, int]] = field(default_factory=list)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(predicted, true) component indices, (N, 5) each."""
        pred = np.array([c.predicted.components for c in self.clips])
        true = np.array([c.true.components for c in self.clips])
        return pred, true

    def confusion_matrices(self) -> dict[str, np.ndarray]:
        pred, true = self.arrays()
        return confusion_matrices(pred, true)

    def report(self) -> str:
        """Text: the metric rows, the per-task breakdown and the most frequent confusions."""
        lines = [f"{len(self.clips)} simulated demos"]
        lines += [f"  {name:<28} {value:5.1f}%" for name, value in self.metrics.items()]
        code_first = any(c.drawn for c in self.clips)
        heading = "per scene (the task whose scene performed it)" if code_first else "per task"
        lines.append(f"{heading} (entire code / within one bit, %):")
        for task, m in self.per_task.items():
            lines.append(
                f"  {task:<18} {m['clips']:4d} clips  {m['entire_code']:5.1f}  "
                f"{m['within_one_bit']:5.1f}"
            )
        lines.append("per true code (entire code / within one bit, %):")
        for code, m in self.per_code.items():
            lines.append(
                f"  {code:<18} {m['clips']:4d} clips  {m['entire_code']:5.1f}  "
                f"{m['within_one_bit']:5.1f}"
            )
        if self.confusions:
            lines.append("most frequent confusions (true -> predicted: clips):")
            lines += [f"  {t} -> {p}: {n}" for t, p, n in self.confusions]
        return "\n".join(lines)


def _summarise(clips: list[ScoredClip]) -> ScoreResult:
    if not clips:
        raise ValueError("nothing to score: no clips")
    result = ScoreResult(clips)
    pred, true = result.arrays()
    result.metrics = code_metrics(pred, true)
    result.per_task = per_task_accuracy([c.task for c in clips], pred, true)
    result.per_code = per_task_accuracy([str(c.true) for c in clips], pred, true)
    result.confusions = top_confusions(pred, true)
    return result


def tasks_for_codes(codes: Sequence[str]) -> tuple[str, ...]:
    """The tasks that declare any of ``codes``, in registry order; a code no task declares
    is a ValueError (``mcenv.tasks.NoTaskForCode``) naming it."""
    from mcenv.tasks import TASKS, get_task, tasks_for_code

    wanted = {MotionCode.parse(c) for c in codes}
    for code in wanted:
        tasks_for_code(code)
    return tuple(t for t in TASKS if get_task(t).code in wanted)


def score(
    predict_fn: PredictFn,
    clips: int = 40,
    seed: int = 0,
    tasks: Sequence[str] | None = None,
    appearance: str = "train",
    camera: str = "ego",
    size: int = 112,
    fps: float = 6.0,
    data: str | Path | None = None,
    split: str | None = None,
    progress: bool = True,
    codes: str | Sequence[str] | None = "tasks",
    balance: str = "none",
) -> ScoreResult:
    """Score ``predict_fn`` on ``clips`` fresh seeded demos planned as ``mcenv generate`` plans
    clips (``mcenv.dataset.plan_clips``), or on the clips of the dataset ``data``.

    ``codes`` as ``generate --codes``: ``"tasks"`` (or None) the scripted ``tasks`` (default
    all), balanced; ``"all"``, ``"table"`` or a list of codes (comma-separated or a sequence)
    code first, each demo's code drawn (``balance`` ``components``: each component's values
    about equally frequent), then a scene that performs it, then the composed motion. The
    truth is always the code the labeller measured. ``camera`` is any view
    (``mcenv.scene.parse_view``: ``ego-heldout``, ``third``, ``ego-third-50``...);
    ``appearance`` ``heldout`` draws the looks training never sees."""
    from tqdm import tqdm

    if data is not None:
        return _score_dataset(predict_fn, Path(data), split, progress)
    from mcenv.dataset import GenerateConfig, plan_clips, record_clip
    from mcenv.scene import APPEARANCES
    from mcenv.tasks import TASKS

    if appearance not in APPEARANCES:
        raise ValueError(f"appearance must be one of {', '.join(APPEARANCES)}, got {appearance!r}")
    spec = codes if isinstance(codes, str) else "tasks" if codes is None else ",".join(codes)
    cfg = GenerateConfig(
        out="",
        clips=clips,
        seed=seed,
        size=size,
        fps=fps,
        cameras=(camera,),
        tasks=tuple(tasks or ()),
        heldout_appearance=appearance == "heldout",
        codes=spec,
        balance=balance,
    )
    scored = []
    for plan in tqdm(plan_clips(cfg, TASKS), desc="score", unit="demo", disable=not progress):
        demo = record_clip(cfg, plan)
        predicted = MotionCode.parse(predict_fn(demo.video, demo.nouns))
        scored.append(
            ScoredClip(
                plan.uid,
                plan.task,
                plan.seed,
                tuple(demo.nouns),
                demo.measured,
                predicted,
                plan.code,
            )
        )
    return _summarise(scored)


def _score_dataset(
    predict_fn: PredictFn, root: Path, split: str | None, progress: bool
) -> ScoreResult:
    """Score on a generated dataset's videos (optionally one split)."""
    import ast

    from tqdm import tqdm

    from predictor.video import read_video

    manifest = root / "manifest.csv"
    if not manifest.exists():
        raise FileNotFoundError(f"{root}: no manifest.csv (not a generated dataset)")
    with manifest.open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if split is None or r.get("split") == split]
    scored = []
    for r in tqdm(rows, desc="score", unit="clip", disable=not progress):
        frames, _ = read_video(root / "videos" / f"{r['video_id']}.mp4")
        nouns = tuple(ast.literal_eval(r["all_nouns"]))
        predicted = MotionCode.parse(predict_fn(frames, nouns))
        scored.append(
            ScoredClip(
                r["uid"],
                r.get("task", ""),
                int(r.get("seed") or 0),
                nouns,
                MotionCode.parse(r["motion_code"]),
                predicted,
            )
        )
    return _summarise(scored)
