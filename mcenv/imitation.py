"""Close the loop: a video's predicted code is executed in the kitchen and measured again.

demo -> predicted code -> scripted execution of that code (with objects that fit the nouns) ->
code measured from the execution's physics. ``execute_code`` is the middle step for any code the
tasks declare or the composed motions reach; ``imitate`` and ``loop_rate`` put the predictor in.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from mcenv.taxonomy import MotionCode

PredictFn = Callable[[np.ndarray, Sequence[str]], MotionCode]


@dataclass
class Execution:
    """What the env executed for a requested code, and the code measured from it."""

    requested: MotionCode
    task: str
    composed: bool
    measured: MotionCode
    frames: np.ndarray
    fps: float

    @property
    def hamming(self) -> int:
        return self.requested.hamming(self.measured)

    @property
    def match(self) -> bool:
        return self.requested == self.measured


def choose_task(code: MotionCode, nouns: Sequence[str] = ()) -> tuple[str, int | None, bool]:
    """(task name, variant, composed?): the task variant declaring ``code`` whose nouns share
    most words with ``nouns`` (variant ``None``, drawn from the seed, when no noun is shared);
    else the context task of a composed motion."""
    from mcenv.compose import compose_plan
    from mcenv.tasks import TASKS, task_variants

    wanted = {w for n in nouns for w in n.lower().replace(":", " ").split()}
    declaring = [v for t in TASKS for v in task_variants(t) if v.code == code]
    if declaring:
        best = max(declaring, key=lambda t: len(wanted & set(t.nouns)))
        return best.name, best.variant if wanted & set(best.nouns) else None, False
    task, _ = compose_plan(code)
    return task, 0, True


def execute_code(
    code: MotionCode | str,
    nouns: Sequence[str] = (),
    seed: int = 0,
    size: int = 112,
    camera: str = "ego",
    fps: float = 6.0,
) -> Execution:
    """Execute a scripted motion for ``code`` (with the objects ``nouns`` name, where a task
    variant has them) and measure what was executed."""
    from mcenv.demos import record_composed, record_demo

    code = MotionCode.parse(code)
    task, variant, composed = choose_task(code, nouns)
    if composed:
        demo = record_composed(code, seed=seed, width=size, height=size, camera=camera, fps=fps)
    else:
        demo = record_demo(
            task, seed=seed, width=size, height=size, camera=camera, fps=fps, variant=variant
        )
    return Execution(code, demo.task, composed, demo.measured, demo.video, demo.fps)


class VideoPredictor(Protocol):
    """What ``imitate`` needs of a predictor: ``predictor.api.Predictor`` is one."""

    def read(self, path: str | Path, nouns: Sequence[str] | None, fps: float | None) -> Any: ...

    def predict_windows(
        self, clip: Any, nouns: Sequence[str] | None, window: Any, stride: Any
    ) -> list[Any]: ...


def imitate(
    video: str | Path,
    predictor: VideoPredictor,
    nouns: Sequence[str] = (),
    seed: int = 0,
    out: str | Path | None = None,
    size: int = 112,
    fps: float | None = None,
    window: str | float | None = "auto",
    stride: str | float | None = None,
) -> dict:
    """Predict ``video``'s code (per window for a long one), execute each, measure it; save each
    execution as ``out`` (mp4; ``out_w{i}`` per window when there are several).

    The video is read at its own frame rate (by its timestamps; ``fps`` for a folder of frames)
    and resampled to the model's; the execution is rendered at the video's rate, up to the
    ``MAX_FPS`` a demo renders.
    """
    from mcenv.demos import MAX_FPS
    from predictor.video import write_video

    clip = predictor.read(video, list(nouns) or None, fps)
    predictions = predictor.predict_windows(clip, list(nouns) or None, window, stride)
    render_fps = min(clip.source_fps, MAX_FPS)
    windows = []
    for i, p in enumerate(predictions):
        ex = execute_code(p.code, nouns, seed=seed, size=size, fps=render_fps)
        path = None
        if out is not None:
            path = Path(out)
            if len(predictions) > 1:
                path = path.with_name(f"{path.stem}_w{i}{path.suffix}")
            write_video(path, ex.frames, ex.fps)
        windows.append(
            {
                "start": round(p.start, 4),
                "end": round(p.end, 4),
                "predicted": str(p.code),
                "task": ex.task,
                "composed": ex.composed,
                "executed": str(ex.measured),
                "match": ex.match,
                "hamming": ex.hamming,
                "execution_video": str(path) if path else None,
            }
        )
    result = {
        "video": str(video),
        "source_fps": round(clip.source_fps, 4),
        "duration": round(clip.duration, 4),
        "windows": windows,
    }
    if len(windows) == 1:
        result.update(windows[0])
    return result


def loop_rate(
    predict: PredictFn,
    clips: int = 20,
    seed: int = 0,
    size: int = 112,
    tasks: Sequence[str] = (),
    progress: bool = True,
) -> dict:
    """How often demo -> predicted -> executed -> measured returns the demo's true code."""
    from tqdm import tqdm

    from mcenv.compose import NotComposable
    from mcenv.dataset import GenerateConfig, plan_clips
    from mcenv.demos import record_demo
    from mcenv.tasks import TASKS

    rows = []
    cfg = GenerateConfig(out="", clips=clips, seed=seed, tasks=tuple(tasks))
    for plan in tqdm(plan_clips(cfg, TASKS), desc="loop", unit="demo", disable=not progress):
        demo = record_demo(plan.task, seed=plan.seed, width=size, height=size)
        predicted = MotionCode.parse(predict(demo.video, demo.nouns))
        try:
            executed = execute_code(predicted, demo.nouns, seed=plan.seed, size=size).measured
        except NotComposable:
            executed = None
        rows.append(
            {
                "task": plan.task,
                "true": str(demo.measured),
                "predicted": str(predicted),
                "executed": None if executed is None else str(executed),
                "returns": executed == demo.measured,
            }
        )
    n = len(rows)
    return {
        "demos": n,
        "predicted_right": sum(r["true"] == r["predicted"] for r in rows) / n,
        "returns_true_code": sum(r["returns"] for r in rows) / n,
        "not_executable": sum(r["executed"] is None for r in rows) / n,
        "rows": rows,
    }
