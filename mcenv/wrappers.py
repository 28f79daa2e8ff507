"""Wrappers that set an episode's target code from outside, e.g. from a video's predicted code,
so a learning agent is rewarded for reproducing the motion code of a demonstration."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

from mcenv.taxonomy import MotionCode

CodeSource = MotionCode | str | Callable[[], MotionCode | str]


class TargetCodeWrapper(gym.Wrapper):
    """Every reset asks the env for ``target`` (a code, or a callable giving one per episode).

    The env draws a task declaring that code; for a code only a composed motion performs, the
    wrapper sets up that motion's scene (``mcenv.compose.context_for``: the env itself knows
    no composed motions). At the episode's end the agent is rewarded by how close the code it
    executed (measured from physics) is to the target.
    """

    def __init__(self, env: gym.Env, target: CodeSource) -> None:
        super().__init__(env)
        self._target = target
        if not callable(target):
            MotionCode.parse(target)

    def current_target(self) -> MotionCode:
        """The code the next episode is asked for."""
        value = self._target() if callable(self._target) else self._target
        return MotionCode.parse(value)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset with the next target; for a code no task declares, in the scene (objects and
        start pose) of the composed motion that performs it, drawn from ``seed``."""
        from mcenv.compose import context_for
        from mcenv.tasks import NoTaskForCode, tasks_for_code

        drop = ("task", "target_code", "variant", "start")
        opts = {k: v for k, v in (options or {}).items() if k not in drop}
        target = self.current_target()
        opts["target_code"] = str(target)
        try:
            tasks_for_code(target)
        except NoTaskForCode:
            comp = context_for(target, 0 if seed is None else seed)
            opts.update(task=comp.task, variant=comp.variant)
            if comp.start is not None:
                opts["start"] = comp.start
        return self.env.reset(seed=seed, options=opts)


def target_from_video(predict: Callable[..., Any], video: str, **kwargs: Any) -> MotionCode:
    """The code a predictor (e.g. ``predictor.load(RUN).predict_video``) gives for a video."""
    result = predict(video, **kwargs)
    return MotionCode.parse(getattr(result, "code", result))
