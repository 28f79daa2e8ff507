"""Read a generated dataset's clips and replay their scripted episodes, for the exporters.

A generated dataset keeps each clip's trajectory (poses, contacts), not the env's observations or
actions. A scripted episode is fixed by its task, episode seed and appearance (a code-first
clip's by its code, seed and appearance: the composed motion in the scene the seed draws), so an
exporter runs
every clip's episode again in ``MotionCodeKitchen-v0`` through :class:`EpisodeRecorder`, which
keeps what the env returned; :func:`replay_clip` checks the replay measures the clip's label.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from mcenv.dataset import CARD, MANIFEST, GenerateConfig, plan_clips

ACTION_SPACE = gym.spaces.Box(-1.0, 1.0, (7,), np.float64)
"""The recorded actions' space: the env's bounds and shape, in float64, the precision the
scripted motions act in and the env computes in; rounding them to the env's declared float32
would make a replay differ from the clips' (contacts amplify the difference)."""


class ExportError(ValueError):
    """A generated dataset that cannot be exported; the message says why."""


@dataclass(frozen=True)
class ClipEpisode:
    """What fixes one clip's episode (task, seed, appearance; ``code``, the code drawn for a
    code-first clip, whose episode is that code's composed motion) and the labels it carries."""

    uid: str
    task: str
    seed: int
    appearance: str
    split: str
    motion_code: str
    declared_code: str
    code: str = ""


class EpisodeRecorder(gym.Wrapper):
    """Records every observation, action, reward, termination and truncation of one episode.

    It also passes through the kitchen's ``state_layout``, ``dt`` and ``max_steps`` (settable),
    which ``mcenv.demos.run_episode`` reads and sets on the env it drives.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observations: list[dict[str, np.ndarray]] = []
        self.actions: list[np.ndarray] = []
        self.rewards: list[float] = []
        self.terminations: list[bool] = []
        self.truncations: list[bool] = []

    @property
    def state_layout(self) -> dict[str, slice]:
        return self.env.unwrapped.state_layout

    @property
    def dt(self) -> float:
        return self.env.unwrapped.dt

    @property
    def max_steps(self) -> int:
        return self.env.unwrapped.max_steps

    @max_steps.setter
    def max_steps(self, value: int) -> None:
        self.env.unwrapped.max_steps = value

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.observations = [_copy(obs)]
        self.actions, self.rewards, self.terminations, self.truncations = [], [], [], []
        return obs, info

    def step(self, action: np.ndarray):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.observations.append(_copy(obs))
        self.actions.append(np.array(action, dtype=ACTION_SPACE.dtype))
        self.rewards.append(float(reward))
        self.terminations.append(bool(terminated))
        self.truncations.append(bool(truncated))
        return obs, reward, terminated, truncated, info


def _copy(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: np.array(v, copy=True) for k, v in obs.items()}


def read_manifest(dataset_dir: str | Path) -> tuple[list[dict[str, str]], dict[str, Any]]:
    """A finished generated dataset's manifest rows and its card's generation parameters."""
    root = Path(dataset_dir)
    try:
        with (root / MANIFEST).open(newline="") as f:
            rows = list(csv.DictReader(f))
        params = json.loads((root / CARD).read_text())["parameters"]
    except (OSError, ValueError, KeyError) as err:
        raise ExportError(
            f"{root}: not a finished generated dataset ({MANIFEST} and {CARD}): {err}"
        ) from err
    return rows, params


def clip_episodes(dataset_dir: str | Path) -> list[ClipEpisode]:
    """One entry per clip of a generated dataset, in manifest order: task, seed and split from
    the manifest (a clip's split is routed after recording, e.g. to ``heldout_objects``), the
    appearance from the generator's plan for the card's parameters (checked to agree)."""
    from mcenv.tasks import TASKS

    root = Path(dataset_dir)
    rows, params = read_manifest(root)
    try:
        cfg = GenerateConfig(
            out=str(root), **{k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}
        )
    except TypeError as err:
        raise ExportError(f"{root / CARD}: parameters this generator does not know: {err}") from err
    plans = {p.uid: p for p in plan_clips(cfg, TASKS)}
    clips: dict[str, ClipEpisode] = {}
    for r in rows:
        uid = r["video_id"][: -len(r["camera"]) - 1]
        plan = plans.get(uid)
        if plan is None or plan.task != r["task"] or plan.seed != int(r["seed"]):
            raise ExportError(
                f"{root / MANIFEST}: clip {uid} ({r['task']}, seed {r['seed']}) is not in the "
                f"plan for the card's parameters; the manifest or the card was edited"
            )
        clips.setdefault(
            uid,
            ClipEpisode(
                uid,
                plan.task,
                plan.seed,
                plan.appearance,
                r["split"],
                r["motion_code"],
                r["declared_code"],
                plan.code,
            ),
        )
    if not clips:
        raise ExportError(f"{root / MANIFEST}: no clips")
    return list(clips.values())


def replay_clip(recorder: EpisodeRecorder, clip: ClipEpisode) -> dict[str, Any]:
    """Run ``clip``'s scripted (or composed) episode again through ``recorder``; its final info,
    checked to measure the clip's label (another kitchen version could measure another code)."""
    from mcenv.demos import run_composed, run_episode

    if clip.code:
        _, info, _ = run_composed(recorder, clip.code, clip.seed, clip.appearance)
    else:
        info, _, _ = run_episode(recorder, clip.task, clip.seed, clip.appearance)
    if info.get("executed_code") != clip.motion_code:
        raise ExportError(
            f"clip {clip.uid}: its episode measures {info.get('executed_code')} now, the dataset "
            f"says {clip.motion_code} (made by another version of the kitchen?)"
        )
    return info


__all__ = [
    "ACTION_SPACE",
    "ClipEpisode",
    "EpisodeRecorder",
    "ExportError",
    "clip_episodes",
    "read_manifest",
    "replay_clip",
]
