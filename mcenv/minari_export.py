"""Export a generated dataset's episodes as a Minari dataset, for offline RL in the kitchen.

The export runs every clip's episode again in ``MotionCodeKitchen-v0`` (``mcenv.clip_replay``) and
stores what the env returned: observations (the Dict of ``state`` and ``target_code``), actions,
rewards (0 until the last step, then the labeller's code reward), terminations (never) and
truncations (the last step). Each episode's seed and reset options are stored with it, with the
clip's uid, split and codes, so ``dataset.recover_environment(max_steps=...)`` reset with them
and stepped with the stored actions gives the stored observations again.

Minari's ``DataCollector`` needs jax (``minari[create]``) to grow its buffers; the episodes are
built whole here and written with ``minari.create_dataset_from_buffers`` instead.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from mcenv import clip_replay
from mcenv.clip_replay import ACTION_SPACE, ClipEpisode, ExportError, clip_episodes, replay_clip

MINARI_FORMAT = "arrow"
"""Minari's storage format: pyarrow is already a dependency, hdf5 would add h5py."""

EXPORT_CHUNK = 64
"""Episodes held in memory before they are written (each is ~40 KB of observations)."""

QUIET_METADATA = ("author_email", "code_permalink", "eval_env")
"""Minari fields this export has no value for, whose "is set to None" warnings are silenced."""


class MinariExportError(ExportError):
    """A dataset that cannot be exported, or a Minari name that cannot be used; says why."""


class EpisodeRecorder(clip_replay.EpisodeRecorder):
    """:class:`mcenv.clip_replay.EpisodeRecorder` that hands its episode to Minari."""

    def buffer(self, seed: int, options: dict[str, Any]) -> Any:
        """The recorded episode as a Minari ``EpisodeBuffer``."""
        from minari.data_collector.episode_buffer import EpisodeBuffer

        keys = self.observations[0].keys()
        return EpisodeBuffer(
            seed=seed,
            options=options,
            observations={k: np.stack([o[k] for o in self.observations]) for k in keys},
            actions=np.stack(self.actions),
            rewards=list(self.rewards),
            terminations=list(self.terminations),
            truncations=list(self.truncations),
        )


def record_episode(recorder: EpisodeRecorder, clip: ClipEpisode) -> Any:
    """Run ``clip``'s scripted episode again; its ``EpisodeBuffer``, checked against the label."""
    replay_clip(recorder, clip)
    return recorder.buffer(clip.seed, {"task": clip.task, "appearance": clip.appearance})


def _check_name(name: str) -> None:
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.storage.datasets_root_dir import get_dataset_path

    try:
        parse_dataset_id(name)
    except (ValueError, TypeError) as err:
        raise MinariExportError(
            f"Minari dataset name {name!r}: want (namespace/)name-vN, e.g. mcenv/kitchen-v0"
        ) from err
    if get_dataset_path(name).exists():
        raise MinariExportError(
            f"Minari dataset {name} already exists at {get_dataset_path(name)}; "
            "delete it (minari delete NAME) or use another name or version"
        )


def _episode_metadata(clip: ClipEpisode, steps: int) -> dict[str, Any]:
    return {
        "uid": clip.uid,
        "task": clip.task,
        "split": clip.split,
        "motion_code": clip.motion_code,
        "declared_code": clip.declared_code,
        "max_steps": steps,
    }


def _chunks(items: Sequence[ClipEpisode], size: int) -> list[Sequence[ClipEpisode]]:
    return [items[i : i + size] for i in range(0, len(items), size)]


def export_minari(dataset_dir: str | Path, name: str, show_progress: bool = True) -> Any:
    """Write every clip's episode of the generated dataset as the Minari dataset ``name``
    (under ``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``); return the MinariDataset.

    A failure part-way removes the partial dataset, so the same command can be run again.
    """
    try:
        import minari
    except ImportError as err:
        raise MinariExportError(
            "export-minari needs minari: pip install 'motion-code-kitchen[minari]'"
        ) from err
    from tqdm import tqdm

    import mcenv

    clips = clip_episodes(dataset_dir)
    _check_name(name)
    env = gym.make(mcenv.ENV_ID)
    recorder = EpisodeRecorder(env)
    dataset = None
    try:
        with tqdm(total=len(clips), desc="episodes", unit="ep", disable=not show_progress) as bar:
            for chunk in _chunks(clips, EXPORT_CHUNK):
                buffers = []
                for clip in chunk:
                    buffers.append(record_episode(recorder, clip))
                    bar.update(1)
                first = 0 if dataset is None else dataset.total_episodes
                if dataset is None:
                    dataset = _create(minari, name, buffers, env, dataset_dir, len(clips))
                else:
                    dataset.update_dataset_from_buffer(buffers)
                dataset.storage.update_episode_metadata(
                    [_episode_metadata(c, len(b)) for c, b in zip(chunk, buffers, strict=True)],
                    range(first, first + len(chunk)),
                )
    except BaseException:
        if dataset is not None:
            minari.delete_dataset(name)
        raise
    finally:
        env.close()
    return minari.load_dataset(name)


def _create(
    minari: Any, name: str, buffers: list, env: gym.Env, dataset_dir: str | Path, clips: int
) -> Any:
    """The Minari dataset, created with its first episodes, the env's spec and our metadata."""
    import mcenv

    with warnings.catch_warnings():
        for field in QUIET_METADATA:
            warnings.filterwarnings("ignore", message=f"`{field}` is set to None")
        return minari.create_dataset_from_buffers(
            dataset_id=name,
            buffer=buffers,
            env=env,
            action_space=ACTION_SPACE,
            algorithm_name="mcenv scripted motions (mcenv.motions)",
            author="motion-code-kitchen",
            description=(
                f"{clips} scripted episodes of {mcenv.ENV_ID}, one per clip of the generated "
                f"dataset {Path(dataset_dir).name} (mcenv generate); episode metadata holds "
                "each clip's uid, task, split, measured and declared motion codes and max_steps"
            ),
            requirements=[f"motion-code-kitchen=={mcenv.__version__}"],
            data_format=MINARI_FORMAT,
        )


__all__ = [
    "ACTION_SPACE",
    "ClipEpisode",
    "EpisodeRecorder",
    "MinariExportError",
    "clip_episodes",
    "export_minari",
    "record_episode",
]
