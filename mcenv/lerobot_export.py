"""Export a generated dataset as a LeRobot dataset (format v3), one episode per clip.

Written with LeRobot's own dataset code, the ``lerobot-dataset`` package (module ``ledataset``:
LeRobot's ``LeRobotDataset`` with relaxed dependencies; the full ``lerobot`` pins torch below
2.11). A LeRobot dataset has one frame rate for every feature, so an episode's frames are the
clip's video frames, at the dataset's fps:

- ``observation.images.<camera>``: the clip's frames, decoded from its mp4 and encoded again by
  LeRobot (AV1, its default), so they match the clip within codec error;
- ``observation.state`` (float32, named per axis from ``mcenv.env.STATE_FIELDS``): the env's state
  at the control step the frame was rendered at (``mcenv.demos.frame_steps``), from replaying the
  clip's scripted episode (``mcenv.clip_replay``);
- ``action`` (float32, 7): the mean of the env actions from that step to the next frame's (the
  velocities' mean times the frame interval is the hand target's displacement, so a policy at the
  frame rate commands the same motion); zeros on a last frame after which nothing was commanded;
- ``timestamp`` (frame index / fps), ``frame_index``, ``episode_index``, ``index``, and the
  clip's narration (``"cut bread"``) as the episode's task.

Each episode's labels are extra columns of LeRobot's episode table (``dataset.meta.episodes``):
:data:`LABEL_COLUMNS`, i.e. the clip's uid, kitchen task, seed, split, appearance, objects,
measured motion code, its five components and the declared code.

Atomic and resumable: episodes are written in parts of :data:`PART_CLIPS` clips, each a whole
LeRobot dataset made under a temporary name and renamed when finished, in ``ROOT.partial``; a run
started again with the same arguments keeps the finished parts. LeRobot's own writer appends each
episode to shared parquet and mp4 files, so a part cut short cannot be continued and is made
again. The parts are then joined with LeRobot's ``aggregate_datasets`` and renamed to ``ROOT``.
Bad input found part-way (an unreadable video, a replay that measures another code) removes the
partial export: running again would meet it again.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mcenv.clip_replay import (
    ClipEpisode,
    EpisodeRecorder,
    ExportError,
    clip_episodes,
    read_manifest,
    replay_clip,
)
from mcenv.dataset import MANIFEST
from mcenv.taxonomy import COMPONENTS

EXPORT_VERSION = "1"
"""Bumped whenever the same arguments would give a different export (refuses to resume then)."""

PART_CLIPS = 50
"""Clips per part: what a resumed export can lose. LeRobot appends every episode's video to the
part's mp4 by copying it, so a part's cost grows with its square; 50 small clips stay cheap."""

VCODEC = "libsvtav1"
"""LeRobot's default video codec (AV1), encoded by the PyAV that LeRobot installs."""

SVT_LOG_ERRORS = "1"
"""The AV1 encoder's log level (its ``SVT_LOG`` variable) unless set: errors only, not its
configuration banner for every episode."""

ROBOT_TYPE = "mcenv_floating_hand"

ACTION_NAMES: tuple[str, ...] = ("vx", "vy", "vz", "wx", "wy", "wz", "grip")
"""The env's action, in order: hand linear and angular velocity (world frame), grip."""

AXES: dict[int, tuple[str, ...]] = {3: ("x", "y", "z"), 4: ("w", "x", "y", "z")}
"""Axis names of a state field by its size (positions and velocities; w-x-y-z quaternions)."""

LABEL_COLUMNS: tuple[str, ...] = (
    "uid", "kitchen_task", "seed", "split", "appearance", "objects", "motion_code",
    *COMPONENTS, "declared_code",
)  # fmt: skip
"""The per-episode columns this export adds to LeRobot's episode table."""


class LeRobotExportError(ExportError):
    """A dataset or a target that cannot be used for a LeRobot export; the message says why."""


@dataclass(frozen=True)
class ExportClip:
    """One clip to export: its episode, its labels and its videos (camera -> path)."""

    episode: ClipEpisode
    narration: str
    objects: str
    videos: dict[str, Path]

    def labels(self) -> dict[str, Any]:
        """The clip's :data:`LABEL_COLUMNS` values."""
        from mcenv.taxonomy import MotionCode

        ep = self.episode
        code = MotionCode.parse(ep.motion_code)
        return {
            "uid": ep.uid,
            "kitchen_task": ep.task,
            "seed": ep.seed,
            "split": ep.split,
            "appearance": ep.appearance,
            "objects": self.objects,
            "motion_code": str(code),
            **dict(zip(COMPONENTS, code.components, strict=True)),
            "declared_code": ep.declared_code,
        }


@dataclass(frozen=True)
class ExportPlan:
    """What an export writes: its clips, cameras, frame rate and frame size."""

    clips: list[ExportClip]
    cameras: tuple[str, ...]
    fps: int
    size: int
    manifest_sha1: str


@dataclass(frozen=True)
class ExportSummary:
    """What an export wrote, and how long it took."""

    root: Path
    episodes: int
    frames: int
    cameras: tuple[str, ...]
    seconds: float
    resumed_clips: int


def plan_export(dataset_dir: str | Path, cameras: Sequence[str] = ()) -> ExportPlan:
    """Check a generated dataset can be exported with ``cameras`` (default: all of its own) and
    list what to write; every clip's video must be there."""
    root = Path(dataset_dir)
    rows, params = read_manifest(root)
    episodes = clip_episodes(root)
    if params.get("camera_draw"):
        raise LeRobotExportError(
            f"{root}: each episode was rendered from one view drawn from "
            f"{','.join(params['camera_draw'])} (--camera-draw); a LeRobot dataset needs the "
            "same cameras in every episode: generate with --cameras to export"
        )
    have = tuple(params.get("cameras", ()))
    chosen = tuple(cameras) or have
    missing = [c for c in chosen if c not in have]
    if missing or len(set(chosen)) != len(chosen):
        raise LeRobotExportError(
            f"--cameras {','.join(chosen)}: the dataset has cameras {','.join(have)} "
            "(each at most once)"
        )
    fps = float(params.get("fps", 0))
    if not fps.is_integer() or fps < 1:
        raise LeRobotExportError(f"{root}: fps {fps:g}; LeRobot datasets need a whole fps")
    by_clip: dict[str, dict[str, dict[str, str]]] = {}
    for r in rows:
        by_clip.setdefault(r["video_id"][: -len(r["camera"]) - 1], {})[r["camera"]] = r
    clips = []
    for ep in episodes:
        views = by_clip[ep.uid]
        videos = {}
        for camera in chosen:
            path = root / "videos" / f"{ep.uid}_{camera}.mp4"
            if camera not in views or not path.is_file():
                raise LeRobotExportError(f"clip {ep.uid}: video {path} is missing")
            videos[camera] = path
        first = views[chosen[0]]
        clips.append(ExportClip(ep, first["narration"], first["objects"], videos))
    sha1 = hashlib.sha1((root / MANIFEST).read_bytes()).hexdigest()
    return ExportPlan(clips, chosen, int(fps), int(params["size"]), sha1)


def state_names(state_layout: dict[str, slice]) -> list[str]:
    """One name per value of the env's state vector, e.g. ``hand_pos.x``, ``grip``."""
    names = []
    for field, sl in state_layout.items():
        size = sl.stop - sl.start
        names += [field] if size == 1 else [f"{field}.{a}" for a in AXES[size]]
    return names


def features(plan: ExportPlan, state_layout: dict[str, slice]) -> dict[str, dict]:
    """The LeRobot features of an exported episode (LeRobot adds its index features)."""
    names = state_names(state_layout)
    out: dict[str, dict] = {
        "observation.state": {"dtype": "float32", "shape": (len(names),), "names": names},
        "action": {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": list(ACTION_NAMES)},
    }
    for camera in plan.cameras:
        out[f"observation.images.{camera}"] = {
            "dtype": "video",
            "shape": (plan.size, plan.size, 3),
            "names": ["height", "width", "channels"],
        }
    return out


def frame_samples(recorder: EpisodeRecorder, fps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(steps, states, actions) at a replayed episode's frames: the control step of each frame,
    the state there, and the mean action until the next frame (zeros after the last step)."""
    from mcenv.demos import frame_steps

    actions = np.stack(recorder.actions)
    steps = frame_steps(len(actions), recorder.dt, fps)
    states = np.stack([recorder.observations[s]["state"] for s in steps])
    ends = np.append(steps[1:], len(actions))
    means = np.zeros((len(steps), actions.shape[1]))
    for k, (a, b) in enumerate(zip(steps, ends, strict=True)):
        if b > a:
            means[k] = actions[a:b].mean(axis=0)
    return steps, states.astype(np.float32), means.astype(np.float32)


def _clip_frames(clip: ExportClip, count: int) -> dict[str, np.ndarray]:
    from predictor.video import read_video

    frames = {}
    for camera, path in clip.videos.items():
        video, _ = read_video(path)
        if len(video) != count:
            raise LeRobotExportError(
                f"clip {clip.episode.uid}: {path.name} has {len(video)} frames, its replayed "
                f"episode renders {count} (made by another version of the kitchen?)"
            )
        frames[camera] = video
    return frames


def add_episode_labels(root: Path, labels: Sequence[dict[str, Any]]) -> None:
    """Add :data:`LABEL_COLUMNS` to a finished LeRobot dataset's episode table, matched by
    ``episode_index`` (``labels[i]`` is episode i's)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    paths = sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    for path in paths:
        table = pq.read_table(path)
        index = table.column("episode_index").to_pylist()
        for name in LABEL_COLUMNS:
            table = table.append_column(name, pa.array([labels[i][name] for i in index]))
        tmp = path.with_name(path.name + ".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)


def write_part(
    clips: Sequence[ExportClip], plan: ExportPlan, repo_id: str, root: Path, env: Any
) -> None:
    """Write ``clips`` as a whole LeRobot dataset at ``root`` (which must not exist)."""
    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    os.environ.setdefault("SVT_LOG", SVT_LOG_ERRORS)
    recorder = EpisodeRecorder(env)
    dataset = LeRobotDataset.create(
        repo_id,
        fps=plan.fps,
        features=features(plan, env.unwrapped.state_layout),
        root=root,
        robot_type=ROBOT_TYPE,
        use_videos=True,
        vcodec=VCODEC,
    )
    try:
        for clip in clips:
            replay_clip(recorder, clip.episode)
            steps, states, actions = frame_samples(recorder, plan.fps)
            frames = _clip_frames(clip, len(steps))
            for k in range(len(steps)):
                frame = {"observation.state": states[k], "action": actions[k]}
                frame.update({f"observation.images.{c}": v[k] for c, v in frames.items()})
                dataset.add_frame({**frame, "task": clip.narration})
            dataset.save_episode(parallel_encoding=False)
    finally:
        dataset.finalize()
    add_episode_labels(root, [c.labels() for c in clips])


def _request(plan: ExportPlan, repo_id: str) -> dict[str, Any]:
    return {
        "export_version": EXPORT_VERSION,
        "repo_id": repo_id,
        "cameras": list(plan.cameras),
        "part_clips": PART_CLIPS,
        "vcodec": VCODEC,
        "manifest_sha1": plan.manifest_sha1,
    }


def _check_request(work: Path, request: dict[str, Any]) -> None:
    """Refuse to resume a partial export started with other arguments or from other data."""
    path = work / "request.json"
    if path.exists():
        have = json.loads(path.read_text())
        if have != request:
            raise LeRobotExportError(
                f"{work} holds a partial export with other arguments or data ({json.dumps(have)})"
                "; delete it or run the same command"
            )
        return
    work.mkdir(parents=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(request, sort_keys=True))
    os.replace(tmp, path)


@contextlib.contextmanager
def _quiet_libraries() -> Iterator[None]:
    """Keep the ``datasets`` progress bars LeRobot opens for every episode off the terminal
    while the export runs (its own progress bar stays)."""
    import datasets

    bars = datasets.is_progress_bar_enabled()
    datasets.disable_progress_bars()
    try:
        yield
    finally:
        if bars:
            datasets.enable_progress_bars()


def _import_lerobot() -> None:
    """LeRobot's dataset code, or one line saying what is missing."""
    try:
        import ledataset.datasets.lerobot_dataset  # noqa: F401
    except ImportError as err:
        raise LeRobotExportError(
            f"export-lerobot needs lerobot-dataset: pip install 'motion-code-kitchen[lerobot]' "
            f"({err})"
        ) from err
    except (RuntimeError, OSError) as err:
        raise LeRobotExportError(
            f"lerobot-dataset does not import ({err}): it needs the torchvision built for this "
            "torch; PyPI's are CUDA builds, a CPU torch needs its own index's torchvision"
        ) from err


def export_lerobot(
    dataset_dir: str | Path,
    repo_id: str,
    root: str | Path,
    cameras: Sequence[str] = (),
    show_progress: bool = True,
) -> ExportSummary:
    """Write every clip of the generated dataset as one episode of the LeRobot dataset
    ``repo_id`` at ``root`` (which must not exist); resumes a partial export of the same data."""
    root = Path(root)
    if root.exists():
        raise LeRobotExportError(f"{root} already exists; delete it or choose another --root")
    if "/" not in repo_id.strip("/"):
        raise LeRobotExportError(f"--repo-id {repo_id!r}: want owner/name, e.g. mcenv/kitchen")
    plan = plan_export(dataset_dir, cameras)
    _import_lerobot()
    work = root.with_name(root.name + ".partial")
    _check_request(work, _request(plan, repo_id))
    parts = [plan.clips[i : i + PART_CLIPS] for i in range(0, len(plan.clips), PART_CLIPS)]
    names = [f"part-{i:05d}" for i in range(len(parts))]
    start = time.perf_counter()
    whole = work / "whole"
    try:
        with _quiet_libraries():
            todo = dict(zip(names, parts, strict=True))
            resumed = _write_parts(plan, repo_id, todo, work, show_progress)
            shutil.rmtree(whole, ignore_errors=True)
            _aggregate(repo_id, names, work / "parts", whole)
    except ExportError:
        shutil.rmtree(work, ignore_errors=True)
        raise
    os.replace(whole, root)
    shutil.rmtree(work)
    frames = json.loads((root / "meta" / "info.json").read_text())["total_frames"]
    seconds = time.perf_counter() - start
    return ExportSummary(root, len(plan.clips), frames, plan.cameras, seconds, resumed)


def _write_parts(
    plan: ExportPlan,
    repo_id: str,
    parts: dict[str, Sequence[ExportClip]],
    work: Path,
    show_progress: bool,
) -> int:
    """Write every part not yet finished under ``work/parts``; return the clips already there."""
    import gymnasium as gym
    from tqdm import tqdm

    import mcenv

    done = {n for n in parts if (work / "parts" / n).is_dir()}
    resumed = sum(len(parts[n]) for n in done)
    env = gym.make(mcenv.ENV_ID)
    bar = tqdm(
        total=len(plan.clips),
        initial=resumed,
        desc="episodes",
        unit="ep",
        disable=not show_progress,
    )
    try:
        for name, part in parts.items():
            if name in done:
                continue
            tmp = work / "parts" / f"{name}.tmp"
            shutil.rmtree(tmp, ignore_errors=True)
            tmp.parent.mkdir(parents=True, exist_ok=True)
            write_part(part, plan, f"{repo_id}-{name}", tmp, env)
            os.replace(tmp, work / "parts" / name)
            bar.update(len(part))
    finally:
        bar.close()
        env.close()
    return resumed


def _aggregate(repo_id: str, names: Sequence[str], parts: Path, whole: Path) -> None:
    """Join the finished parts into one LeRobot dataset with LeRobot's own aggregation."""
    import logging

    from ledataset.datasets.aggregate import aggregate_datasets

    level = logging.getLogger().level
    logging.getLogger().setLevel(logging.WARNING)
    try:
        aggregate_datasets(
            [f"{repo_id}-{n}" for n in names],
            repo_id,
            roots=[parts / n for n in names],
            aggr_root=whole,
        )
    finally:
        logging.getLogger().setLevel(level)


__all__ = [
    "LABEL_COLUMNS",
    "ExportClip",
    "ExportPlan",
    "ExportSummary",
    "LeRobotExportError",
    "add_episode_labels",
    "export_lerobot",
    "features",
    "frame_samples",
    "plan_export",
    "state_names",
]
