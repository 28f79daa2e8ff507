"""One clip loader for generated datasets and for EPIC-KITCHENS: annotations in, tensors out.

Annotations are EPIC-style CSVs read by column name (EPIC-55 names the id ``uid``, EPIC-100
``narration_id``; both orders work), with the motion code in a ``motion_code`` column or in a
separate ``uid,motion_code`` CSV. Frames come from one of two layouts (:class:`FrameLayout`):

- generated (``mcenv generate``): ``videos/{video_id}.mp4`` holds one whole clip, and the
  optional ``flow/{video_id}.npz`` (``predictor.flow.save_flow``) holds the flow between its
  consecutive frames at the video's resolution;
- EPIC-KITCHENS as downloaded: EPIC-55 ``rgb/{train,test}/P01/P01_01/frame_0000000001.jpg`` and
  ``flow/{train,test}/P01/P01_01/{u,v}/...`` (:data:`EPIC55_LAYOUT`; :data:`EPIC_LAYOUT` is the
  same without the ``train``/``test`` level), EPIC-100 ``P01/rgb_frames/P01_01/`` and
  ``P01/flow_frames/P01_01/{u,v}/`` (:data:`EPIC100_LAYOUT`), for the frames
  ``start_frame..stop_frame`` (1-based).

EPIC computed flow of its 2018 recordings (all of EPIC-55, and EPIC-100's ``PXX_YY`` videos) at
half the RGB rate: flow frame k runs from RGB frame ``1 + (k - 1) * stride`` to ``dilation``
frames later, with stride 2 and dilation 3 (``epic_kitchens.time.flow_frame_count``). RGB frame
``r`` reads flow frame ``k = ceil(r / stride)`` (EPIC-55's ``FlowModalityIterator``; EPIC-100's
``convert_rgb_to_flow_frame_idxs.py`` writes it ``(r - 1) // stride + 1``, the same number); a
video's last RGB frames have no flow frame of their own, so they read the last one there is (at
most ``ceil(dilation / stride)`` back). EPIC-100's 2020 recordings (``PXX_1YY``) have flow at the
RGB rate (stride 1, dilation 1).

Source frame rates: EPIC-100 has 59.94 fps (2018) and mostly 50 fps (2020) recordings, with a few
at 29.97, 47.95 and 90; the loader takes each video's rate from EPIC's ``video_info`` file when
given (``source_fps``), else from the row's stop frame and time.
"""

from __future__ import annotations

import ast
import csv
import hashlib
import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from mcenv.taxonomy import COMPONENTS, MotionCode
from predictor.augment import AugmentConfig, augment_clip
from predictor.crop import check_crop, crop_to_motion, needs_flow
from predictor.flow import FlowCache, FlowSpec, default_method, load_flow, read_flow_frames
from predictor.nouns import NounEncoder
from predictor.video import (
    DEFAULT_FPS,
    VideoError,
    read_frames,
    read_video,
    resize_frames,
    sample_indices,
    to_model_rgb,
)

AUGMENT_STREAM = 0x617567
"""Entropy that gives augmentation its own generator per (seed, epoch, clip), so turning it on
leaves the crops and flips of a run without it as they were."""

TRAIN_SCALE = 1.15
"""Train-time crops come from frames resized to 1.15x the crop (I3D's 256 -> 224 is 1.14x)."""

EPIC_FPS = 60.0
"""EPIC-55's usual video rate: used only when a row's timestamps cannot give the rate."""

ID_COLUMNS = ("uid", "narration_id")
"""The clip id: EPIC-55 and generated manifests say ``uid``, EPIC-100 ``narration_id``."""

REQUIRED_COLUMNS = ("participant_id", "video_id", "start_frame", "stop_frame")

_INT_COLUMNS = ("start_frame", "stop_frame", "verb_class", "noun_class", "seed")
_TEXT_COLUMNS = (
    "participant_id",
    "video_id",
    "narration",
    "start_timestamp",
    "stop_timestamp",
    "verb",
    "noun",
    "task",
    "camera",
    "split",
)
_OPTIONAL_TEXT = ("task", "camera", "split")
"""Generator-only columns: None when absent, so records from EPIC say 'unknown'."""
_KNOWN = {
    *ID_COLUMNS,
    *_INT_COLUMNS,
    *_TEXT_COLUMNS,
    *COMPONENTS,
    "all_nouns",
    "all_noun_classes",
    "motion_code",
}
_SAFE_KEY = re.compile(r"^[A-Za-z0-9._-]+$")


class AnnotationError(ValueError):
    """An annotation or code CSV that cannot be read; the message names the file and row."""


@dataclass(frozen=True)
class ClipRecord:
    """One annotated clip: EPIC's columns, its motion code, and the generator's extra columns.

    ``nouns`` is the parsed ``all_nouns`` list (or ``(noun,)`` when that column is absent);
    ``extra`` keeps every column this loader does not know, as text.
    """

    uid: str
    participant_id: str
    video_id: str
    start_frame: int
    stop_frame: int
    motion_code: MotionCode | None = None
    narration: str = ""
    start_timestamp: str = ""
    stop_timestamp: str = ""
    verb: str = ""
    verb_class: int | None = None
    noun: str = ""
    noun_class: int | None = None
    nouns: tuple[str, ...] = ()
    noun_classes: tuple[int, ...] = ()
    task: str | None = None
    seed: int | None = None
    camera: str | None = None
    split: str | None = None
    extra: dict[str, str] = field(default_factory=dict, compare=False)

    @property
    def target(self) -> tuple[int, int, int, int, int]:
        """The five component class indices the heads are trained on."""
        if self.motion_code is None:
            raise AnnotationError(f"clip {self.uid}: no motion code")
        return self.motion_code.components

    def fields(self) -> dict[str, object]:
        """Values the frame-path patterns may use: every column, by name."""
        values = {k: v for k, v in self.__dict__.items() if k != "extra"}
        return {**self.extra, **values}


def parse_timestamp(text: str) -> float:
    """Seconds from EPIC's ``HH:MM:SS.fff`` (or ``MM:SS.ff``, or plain seconds)."""
    parts = text.strip().split(":")
    try:
        seconds = 0.0
        for part in parts:
            seconds = seconds * 60 + float(part)
    except ValueError as err:
        raise ValueError(f"timestamp {text!r}: expected HH:MM:SS.fff") from err
    return seconds


def _literal_list(text: str, what: str, kind: type) -> tuple:
    """A Python-list string such as "['knife', 'bread']", checked element by element."""
    try:
        value = ast.literal_eval(text)
    except (ValueError, SyntaxError) as err:
        raise ValueError(f"{what} {text!r}: not a Python list") from err
    if not isinstance(value, list | tuple) or not all(isinstance(v, kind) for v in value):
        raise ValueError(f"{what} {text!r}: expected a list of {kind.__name__}")
    return tuple(value)


def _read_csv(path: Path) -> tuple[list[str], list[tuple[int, dict[str, str]]]]:
    """(header, [(line number, row)]) of a CSV, or AnnotationError naming the file."""
    if not path.is_file():
        raise AnnotationError(f"annotations {path}: file not found")
    try:
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            rows = [(reader.line_num, row) for row in reader]
            header = list(reader.fieldnames or [])
    except (UnicodeDecodeError, csv.Error) as err:
        raise AnnotationError(f"annotations {path}: unreadable CSV ({err})") from err
    return header, rows


def read_codes(path: str | os.PathLike) -> dict[str, MotionCode]:
    """A ``uid,motion_code`` CSV as a dict; a bad or repeated row is an AnnotationError."""
    path = Path(path)
    header, rows = _read_csv(path)
    id_column = next((c for c in ID_COLUMNS if c in header), None)
    if id_column is None or "motion_code" not in header:
        raise AnnotationError(f"codes {path}: needs columns uid and motion_code, has {header}")
    codes: dict[str, MotionCode] = {}
    for line, row in rows:
        uid = row[id_column].strip()
        if uid in codes:
            raise AnnotationError(f"codes {path} line {line}: uid {uid} appears twice")
        try:
            codes[uid] = MotionCode.parse(row["motion_code"])
        except ValueError as err:
            raise AnnotationError(f"codes {path} line {line} (uid {uid}): {err}") from err
    return codes


def read_annotations(
    csv_path: str | os.PathLike, codes_csv: str | os.PathLike | None = None
) -> list[ClipRecord]:
    """Clip records from an EPIC-style CSV, columns matched by name.

    With ``codes_csv`` the codes come from that ``uid,motion_code`` file instead, and only the
    clips it lists are returned (EPIC's CSV covers every clip, the code file the labelled ones);
    a uid it lists that the annotations lack is an error.
    """
    path = Path(csv_path)
    header, rows = _read_csv(path)
    id_column = next((c for c in ID_COLUMNS if c in header), None)
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if id_column is None or missing:
        need = missing + ([] if id_column else ["uid (or narration_id)"])
        raise AnnotationError(f"annotations {path}: missing columns {', '.join(need)}")
    codes = read_codes(codes_csv) if codes_csv is not None else None
    records = []
    for line, row in rows:
        uid = (row.get(id_column) or "").strip()
        if codes is not None and uid not in codes:
            continue
        try:
            record = _record(row, uid, codes)
        except ValueError as err:
            raise AnnotationError(f"annotations {path} line {line} (uid {uid}): {err}") from err
        records.append(record)
    if codes is not None:
        absent = sorted(set(codes) - {r.uid for r in records})
        if absent:
            shown = ", ".join(absent[:5]) + (" ..." if len(absent) > 5 else "")
            raise AnnotationError(f"codes {codes_csv}: {len(absent)} uids not in {path}: {shown}")
    return records


def _record(row: dict[str, str], uid: str, codes: dict[str, MotionCode] | None) -> ClipRecord:
    """One CSV row as a ClipRecord; ValueError names the column and the problem."""
    if not uid:
        raise ValueError("empty uid")
    values: dict[str, object] = {"uid": uid}
    for name in _TEXT_COLUMNS:
        text = (row.get(name) or "").strip()
        values[name] = (text or None) if name in _OPTIONAL_TEXT else text
    if not values["video_id"]:
        raise ValueError("column video_id is empty")
    for name in _INT_COLUMNS:
        text = (row.get(name) or "").strip()
        if text:
            try:
                values[name] = int(text)
            except ValueError as err:
                raise ValueError(f"column {name} {text!r}: not an integer") from err
        elif name in REQUIRED_COLUMNS:
            raise ValueError(f"column {name} is empty")
    if values["stop_frame"] < values["start_frame"]:
        raise ValueError(f"stop_frame {values['stop_frame']} < start_frame {values['start_frame']}")
    if (row.get("all_nouns") or "").strip():
        values["nouns"] = _literal_list(row["all_nouns"], "all_nouns", str)
    elif values.get("noun"):
        values["nouns"] = (values["noun"],)
    if (row.get("all_noun_classes") or "").strip():
        values["noun_classes"] = _literal_list(row["all_noun_classes"], "all_noun_classes", int)
    values["motion_code"] = _code(row, codes[uid] if codes is not None else None)
    extra = {k: v for k, v in row.items() if k is not None and k not in _KNOWN}
    return ClipRecord(**values, extra=extra)  # type: ignore[arg-type]


def _code(row: dict[str, str], given: MotionCode | None) -> MotionCode | None:
    """The row's code from the code file, ``motion_code`` or the five component columns.

    When both the code and component columns are present they must agree.
    """
    text = (row.get("motion_code") or "").strip()
    code = given or (MotionCode.parse(text) if text else None)
    present = [c for c in COMPONENTS if (row.get(c) or "").strip()]
    if not present:
        return code
    if len(present) < len(COMPONENTS):
        absent = [c for c in COMPONENTS if c not in present]
        raise ValueError(f"component columns incomplete: {', '.join(absent)} empty")
    try:
        indices = tuple(int(row[c]) for c in COMPONENTS)
    except ValueError as err:
        raise ValueError(f"component columns {[row[c] for c in COMPONENTS]}: not integers") from err
    from_components = MotionCode.from_components(*indices)
    if code is not None and given is None and code != from_components:
        raise ValueError(f"motion_code {code} disagrees with component columns {indices}")
    return code or from_components


def replace_nouns(
    records: Sequence[ClipRecord], nouns_list: Iterable[Sequence[str]]
) -> list[ClipRecord]:
    """Copies of ``records`` with new nouns (e.g. from ``predictor.nouns.corrupt_nouns``)."""
    return [replace(r, nouns=tuple(n)) for r, n in zip(records, nouns_list, strict=True)]


@dataclass(frozen=True)
class FrameLayout:
    """Where a clip's frames live under the dataset root; each pattern is a ``str.format``
    template over the record's columns (plus ``frame``, for flow JPEGs ``axis``, and
    ``subset``: the first of ``subsets`` under which the video's folder exists)."""

    video: str | None = "videos/{video_id}.mp4"
    flow_file: str | None = "flow/{video_id}.npz"
    rgb_frame: str | None = None
    flow_frame: str | None = None
    flow_stride: int = 2
    flow_dilation: int = 3
    fps: float | None = None
    flow_2020: tuple[int, int] | None = None
    """(stride, dilation) of EPIC-100's 2020 recordings (``PXX_1YY``); None: as every video."""
    subsets: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if (self.video is None) == (self.rgb_frame is None):
            raise ValueError("a FrameLayout needs exactly one of video and rgb_frame")
        strides = [(self.flow_stride, self.flow_dilation)]
        strides += [tuple(self.flow_2020)] if self.flow_2020 is not None else []
        if any(s < 1 or d < 1 for s, d in strides):
            raise ValueError(f"flow stride and dilation must be at least 1, got {strides}")

    def flow_params(self, video_id: str | None = None) -> tuple[int, int]:
        """(stride, dilation) of a video's flow; EPIC-100 tells 2020 recordings by their
        three-digit number, as its own conversion script does."""
        if self.flow_2020 is not None and video_id and len(video_id.split("_")[-1]) == 3:
            return self.flow_2020
        return self.flow_stride, self.flow_dilation

    def flow_frames_for(self, rgb_frame: int, video_id: str | None = None) -> list[int]:
        """Flow frame numbers for an RGB frame, best first: the one starting at or just
        before it, then earlier ones for the end of a video, where flow frames run out."""
        stride, dilation = self.flow_params(video_id)
        first = max(1, math.ceil(rgb_frame / stride))
        back = math.ceil(dilation / stride)
        return list(range(first, max(0, first - back - 1), -1))


GENERATED_LAYOUT = FrameLayout()
"""``mcenv generate``'s layout: one mp4 per clip, optional precomputed flow npz."""

EPIC55_LAYOUT = FrameLayout(
    video=None,
    flow_file=None,
    rgb_frame="rgb/{subset}/{participant_id}/{video_id}/frame_{frame:010d}.jpg",
    flow_frame="flow/{subset}/{participant_id}/{video_id}/{axis}/frame_{frame:010d}.jpg",
    subsets=("train", "test"),
)
"""EPIC-KITCHENS-55's ``frames_rgb_flow`` download, untarred in place (flow at stride 2,
dilation 3); the rate comes from each row's frames and timestamps or the video info file."""

EPIC_LAYOUT = replace(
    EPIC55_LAYOUT,
    rgb_frame="rgb/{participant_id}/{video_id}/frame_{frame:010d}.jpg",
    flow_frame="flow/{participant_id}/{video_id}/{axis}/frame_{frame:010d}.jpg",
    subsets=(),
)
"""EPIC-55's frames without the ``train``/``test`` level."""

EPIC100_LAYOUT = FrameLayout(
    video=None,
    flow_file=None,
    rgb_frame="{participant_id}/rgb_frames/{video_id}/frame_{frame:010d}.jpg",
    flow_frame="{participant_id}/flow_frames/{video_id}/{axis}/frame_{frame:010d}.jpg",
    flow_2020=(1, 1),
)
"""EPIC-KITCHENS-100's download layout: flow at stride 2 for its 2018 videos (``PXX_YY``) and
at the RGB rate for its 2020 ones (``PXX_1YY``), as in the official TSN/TSM code."""

LAYOUTS = {"generated": GENERATED_LAYOUT, "epic55": EPIC55_LAYOUT, "epic100": EPIC100_LAYOUT}
"""The ``--layout`` names; ``custom`` takes patterns instead (:func:`custom_layout`)."""


def custom_layout(rgb_pattern: str, flow_pattern: str | None = None) -> FrameLayout:
    """Frames at ``rgb_pattern`` (``{video_id}``, ``{frame}``, ... fields), flow JPEGs at
    ``flow_pattern`` (with ``{axis}``) numbered like the RGB frames, else flow computed."""
    for pattern in (rgb_pattern, flow_pattern):
        if pattern is not None and "{frame" not in pattern:
            raise ValueError(f"layout pattern {pattern!r}: needs a {{frame}} field")
    if flow_pattern is not None and "{axis}" not in flow_pattern:
        raise ValueError(f"flow pattern {flow_pattern!r}: needs an {{axis}} field (u, v)")
    return FrameLayout(
        video=None,
        flow_file=None,
        rgb_frame=rgb_pattern,
        flow_frame=flow_pattern,
        flow_stride=1,
        flow_dilation=1,
    )


def detect_layout(root: str | os.PathLike) -> FrameLayout:
    """GENERATED_LAYOUT when ``root/videos`` exists, EPIC55_LAYOUT when ``root/rgb/train`` or
    ``root/rgb/test`` does (EPIC_LAYOUT for a plain ``root/rgb``), EPIC100_LAYOUT when
    ``root/*/rgb_frames`` does."""
    root = Path(root)
    if (root / "videos").is_dir():
        return GENERATED_LAYOUT
    if any((root / "rgb" / s).is_dir() for s in EPIC55_LAYOUT.subsets):
        return EPIC55_LAYOUT
    if (root / "rgb").is_dir():
        return EPIC_LAYOUT
    if any(p.is_dir() for p in root.glob("*/rgb_frames")):
        return EPIC100_LAYOUT
    raise VideoError(
        f"dataset {root}: no videos/ (generated), rgb/ (EPIC-55) or */rgb_frames (EPIC-100)"
    )


def fit_length(count: int, length: int) -> np.ndarray:
    """``length`` indices into ``count`` items: spread uniformly, or padded with the last one."""
    if count < 1:
        raise ValueError("cannot fit an empty sequence")
    if count >= length:
        return np.rint(np.linspace(0, count - 1, length)).astype(np.int64)
    return np.concatenate([np.arange(count), np.full(length - count, count - 1)]).astype(np.int64)


def record_fps(record: ClipRecord, default: float = EPIC_FPS) -> float:
    """A clip's source frame rate from its stop frame and time (EPIC rows carry both).

    EPIC numbers frames from 1 at time 0, so the rate is ``(stop_frame - 1) / stop_time``;
    ``default`` when the timestamp is missing or zero.
    """
    try:
        stop = parse_timestamp(record.stop_timestamp)
    except ValueError:
        return default
    if stop > 0 and record.stop_frame > 1:
        return (record.stop_frame - 1) / stop
    return default


def _box_scale(train: bool) -> float:
    """The crop box's scale over the crop: fixed per dataset, so a resized clip can be kept."""
    return TRAIN_SCALE if train else 1.0


def _crop_box(rng: np.random.Generator | None) -> tuple[float, float, float]:
    """(scale over the crop, top, left as fractions of the slack): random with ``rng``, else
    the centre of a frame whose short side is the crop."""
    if rng is None:
        return _box_scale(False), 0.5, 0.5
    return _box_scale(True), float(rng.random()), float(rng.random())


def _resize(frames: np.ndarray, size: int, scale: float) -> np.ndarray:
    """(T, H, W, C) frames resized so the short side is ``scale * size`` (at least ``size``)."""
    height, width = frames.shape[1:3]
    factor = size * scale / min(height, width)
    new_h, new_w = max(size, round(height * factor)), max(size, round(width * factor))
    interpolation = cv2.INTER_AREA if factor < 1 else cv2.INTER_LINEAR
    out = np.empty((len(frames), new_h, new_w, frames.shape[3]), frames.dtype)
    for i, frame in enumerate(frames):
        out[i] = cv2.resize(frame, (new_w, new_h), interpolation=interpolation).reshape(
            new_h, new_w, -1
        )
    return out


def _cut(
    resized: np.ndarray, size: int, at: tuple[float, float], flip: bool, gain: np.ndarray | None
) -> np.ndarray:
    """Crop size x size from resized frames at (top, left) fractions of the slack, maybe mirror.
    ``gain`` (flow only, the resize's (x, y) factors): flow values are displacements, so they
    scale with the resize, and u changes sign on a mirror."""
    new_h, new_w = resized.shape[1:3]
    top, left = round(at[0] * (new_h - size)), round(at[1] * (new_w - size))
    out = resized[:, top : top + size, left : left + size]
    if flip:
        out = out[:, :, ::-1]
    if gain is not None:
        out = np.clip(out * gain, -1.0, 1.0).astype(np.float32)
        if flip:
            out[..., 0] *= -1
    return np.ascontiguousarray(out)


def _flow_gain(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The (x, y) factors a resize from ``before`` to ``after`` (T, H, W, C) scaled space by."""
    return np.array(
        [after.shape[2] / before.shape[2], after.shape[1] / before.shape[1]], np.float32
    )


def _spatial(
    frames: np.ndarray, size: int, box: tuple[float, float, float], flip: bool, flow: bool
) -> np.ndarray:
    """Resize (T, H, W, C) frames so the short side is ``scale * size``, crop size x size at
    the box, maybe mirror (:func:`_resize`, then :func:`_cut`)."""
    resized = _resize(frames, size, box[0])
    return _cut(resized, size, box[1:], flip, _flow_gain(frames, resized) if flow else None)


class ScaledClip(NamedTuple):
    """A clip cut to its crop, fitted to the model's frames and resized to the box's scale:
    what a dataset without augmentation keeps, so an epoch only cuts and mirrors it."""

    rgb: np.ndarray | None
    flow: np.ndarray | None
    flow_gain: np.ndarray | None


def scale_clip(
    rgb: np.ndarray | None, flow: np.ndarray | None, size: int, scale: float
) -> ScaledClip:
    """:func:`clip_for_model`'s output resized once for boxes of ``scale``."""
    rgb_r = _resize(rgb, size, scale) if rgb is not None else None
    flow_r = _resize(flow, size, scale) if flow is not None else None
    return ScaledClip(rgb_r, flow_r, _flow_gain(flow, flow_r) if flow is not None else None)


def scaled_tensors(
    clip: ScaledClip, size: int, at: tuple[float, float], flip: bool
) -> dict[str, torch.Tensor]:
    """The model tensors of a :class:`ScaledClip` cut at ``at``: what :func:`model_tensors`
    gives for the same clip and a box of the clip's scale, to the bit."""
    return _as_tensors(
        _cut(clip.rgb, size, at, flip, None) if clip.rgb is not None else None,
        _cut(clip.flow, size, at, flip, clip.flow_gain) if clip.flow is not None else None,
    )


def _as_tensors(rgb: np.ndarray | None, flow: np.ndarray | None) -> dict[str, torch.Tensor]:
    """Cut (T, size, size, C) frames as the model's (C, T, size, size) tensors, RGB scaled to
    [-1, 1]; a stream that is None is left out."""
    out: dict[str, torch.Tensor] = {}
    if rgb is not None:
        out["rgb"] = torch.from_numpy(np.ascontiguousarray(to_model_rgb(rgb).transpose(3, 0, 1, 2)))
    if flow is not None:
        out["flow"] = torch.from_numpy(np.ascontiguousarray(flow.transpose(3, 0, 1, 2)))
    return out


def prepare_inputs(
    rgb: np.ndarray | None,
    flow: np.ndarray | None,
    frames: int,
    size: int,
    streams: Sequence[str],
    box: tuple[float, float, float] = (1.0, 0.5, 0.5),
    flip: bool = False,
    crop: str = "centre",
) -> dict[str, torch.Tensor]:
    """Model tensors from frames already sampled at the model's fps: ``rgb`` (3, T, H, W) in
    [-1, 1] and ``flow`` (2, T, H, W); the one preprocessing path for training and inference
    (the default box is the eval centre crop). ``crop="motion"`` first cuts both to the square
    around the clip's flow (``predictor.crop``), so it needs the flow even for an RGB model.
    It is :func:`clip_for_model` followed by :func:`model_tensors`."""
    rgb, flow = clip_for_model(rgb, flow, frames, streams, crop)
    return model_tensors(rgb, flow, size, box, flip)


def clip_for_model(
    rgb: np.ndarray | None,
    flow: np.ndarray | None,
    frames: int,
    streams: Sequence[str],
    crop: str = "centre",
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The deterministic half of :func:`prepare_inputs`: the streams' frames cut to the crop's
    square and fitted to ``frames``, before the spatial box and flip (a dataset may keep it)."""
    check_crop(crop)
    if crop == "motion":
        if flow is None:
            raise ValueError("crop='motion' needs the clip's flow")
        rgb, flow = crop_to_motion(rgb, flow)
    rgb = rgb[fit_length(len(rgb), frames)] if "rgb" in streams else None
    flow = flow[fit_length(len(flow), frames)] if "flow" in streams else None
    return rgb, flow


def model_tensors(
    rgb: np.ndarray | None,
    flow: np.ndarray | None,
    size: int,
    box: tuple[float, float, float] = (1.0, 0.5, 0.5),
    flip: bool = False,
) -> dict[str, torch.Tensor]:
    """The rest of :func:`prepare_inputs`: each stream :func:`clip_for_model` kept, boxed,
    flipped and resized to ``size``, as (C, T, size, size) tensors."""
    return _as_tensors(
        _spatial(rgb, size, box, flip, flow=False) if rgb is not None else None,
        _spatial(flow, size, box, flip, flow=True) if flow is not None else None,
    )


class ClipDataset(Dataset):
    """Clips as model inputs: ``rgb`` (3, T, H, W) in [-1, 1], ``flow`` (2, T, H, W),
    ``nouns`` (dim,) with an encoder, ``target`` (5,) int64 component indices, and ``uid``.

    Frames are sampled at ``fps``, then fitted to ``frames`` (spread uniformly over a longer
    clip, padded with the last frame for a shorter one); flow frames likewise. Eval resizes
    the short side to ``size`` and crops the centre; ``train=True`` crops at random from a
    ``TRAIN_SCALE`` larger frame and mirrors half the clips, seeded by (seed, epoch, index).
    ``source_fps`` maps a video id to its recorded rate (EPIC's video info file) for frame
    layouts; without it the rate comes from each row's frames and timestamps.
    Flow without a precomputed file is computed on the sampled frames as ``flow_spec`` says
    (default: DIS at ``fps`` and ``size``), through ``flow_cache`` when given; a generated
    dataset's flow file is used only where it was made the same way. ``cache=True`` keeps
    every decoded clip in memory after its first read (about 2 MB per 112 px clip with flow),
    so later epochs skip decoding (per worker process); without ``augment`` it keeps the clip
    already cut to the crop, fitted to ``frames`` (:func:`clip_for_model`) and resized to the
    box's scale (:class:`ScaledClip`), so later epochs skip finding the motion box and resizing
    too, and only cut and mirror it.
    ``augment`` (training only) adds ``predictor.augment`` on top: crop, colour, tempo.
    ``crop="motion"`` cuts every clip to the square around its flow first (``predictor.crop``;
    the flow is then loaded even for an RGB-only model, at ``flow_spec``'s short side).
    ``aux`` (N, A), one row per record, is given back as each item's ``aux`` (float32): the
    auxiliary targets (``predictor.evidence``) a training run regresses.
    """

    def __init__(
        self,
        records: Sequence[ClipRecord],
        root: str | os.PathLike,
        frames: int = 16,
        size: int = 112,
        fps: float = DEFAULT_FPS,
        streams: Sequence[str] = ("rgb", "flow"),
        flow_cache: FlowCache | None = None,
        noun_encoder: NounEncoder | None = None,
        train: bool = False,
        seed: int = 0,
        layout: FrameLayout | None = None,
        cache: bool = False,
        source_fps: Mapping[str, float] | None = None,
        augment: AugmentConfig | None = None,
        flow_spec: FlowSpec | None = None,
        crop: str = "centre",
        aux: np.ndarray | None = None,
    ) -> None:
        check_crop(crop)
        unknown = sorted(set(streams) - {"rgb", "flow"})
        if unknown or not streams:
            raise ValueError(f"streams must be a non-empty subset of rgb, flow; got {streams}")
        if frames < 1 or size < 1 or fps <= 0:
            raise ValueError(f"frames, size and fps must be positive, got {frames}, {size}, {fps}")
        unlabelled = [r.uid for r in records if r.motion_code is None]
        if unlabelled:
            raise AnnotationError(f"{len(unlabelled)} clips have no motion code: {unlabelled[:3]}")
        self.records = list(records)
        self.root = Path(root)
        self.layout = layout or detect_layout(self.root)
        self.source_fps = dict(source_fps or {})
        self._subsets: dict[tuple[str, str], str] = {}
        self.frames, self.size, self.fps = frames, size, fps
        self.streams = tuple(streams)
        self.flow_cache = flow_cache
        method = flow_cache.method if flow_cache is not None else default_method()
        self.flow_spec = flow_spec or FlowSpec(method, fps, size)
        if flow_cache is not None and flow_cache.method != self.flow_spec.method:
            raise ValueError("the flow cache's method differs from the dataset's flow_spec")
        self._memory: dict[int, tuple[np.ndarray | None, np.ndarray | None]] | None = (
            {} if cache else None
        )
        self.crop = crop
        self.train, self.seed, self.epoch = train, seed, 0
        self.augment = augment if train else None
        if aux is not None and len(aux) != len(self.records):
            raise ValueError(f"aux has {len(aux)} rows for {len(self.records)} clips")
        self.aux = None if aux is None else np.asarray(aux, dtype=np.float32)
        self.noun_vectors = (
            np.stack([noun_encoder.encode(r.nouns) for r in self.records])
            if noun_encoder is not None and self.records
            else None
        )

    def __len__(self) -> int:
        return len(self.records)

    def set_epoch(self, epoch: int) -> None:
        """Draw new crops and flips for ``epoch`` (call it like DistributedSampler.set_epoch)."""
        self.epoch = epoch

    def __getitem__(self, index: int) -> dict[str, torch.Tensor | str]:
        record = self.records[index]
        kept = self._memory.get(index) if self._memory is not None else None
        if kept is None:
            kept = self._load(record)
            if self.augment is None:  # nothing random comes before the box: do it once
                cut = clip_for_model(*kept, self.frames, self.streams, self.crop)
                kept = scale_clip(*cut, self.size, _box_scale(self.train))
            if self._memory is not None:
                self._memory[index] = kept
        rng = np.random.default_rng([self.seed, self.epoch, index]) if self.train else None
        box = _crop_box(rng)
        flip = bool(rng.random() < 0.5) if rng is not None else False
        item: dict[str, torch.Tensor | str] = {"uid": record.uid}
        if self.augment is not None:
            aug_rng = np.random.default_rng([self.seed, self.epoch, index, AUGMENT_STREAM])
            rgb, flow = augment_clip(*kept, aug_rng, self.augment)
            rgb, flow = clip_for_model(rgb, flow, self.frames, self.streams, self.crop)
            item.update(model_tensors(rgb, flow, self.size, box, flip))
        else:
            item.update(scaled_tensors(kept, self.size, box[1:], flip))
        if self.noun_vectors is not None:
            item["nouns"] = torch.from_numpy(self.noun_vectors[index])
        if self.aux is not None:
            item["aux"] = torch.from_numpy(self.aux[index])
        item["target"] = torch.tensor(record.target, dtype=torch.int64)
        return item

    def _load(self, record: ClipRecord) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(RGB uint8 (S, H, W, 3) or None, flow float32 (N, H, W, 2) or None), at ``fps``."""
        want_flow = needs_flow(self.streams, self.crop)
        if self.layout.video is not None:
            return self._load_video(record, want_flow)
        return self._load_epic(record, want_flow)

    def _path(self, pattern: str, record: ClipRecord, **more: object) -> Path:
        """A pattern filled in from the record; a column the pattern names must exist."""
        if "{subset}" in pattern:
            more["subset"] = self._subset(pattern, record)
        try:
            return self.root / pattern.format(**record.fields(), **more)
        except (KeyError, IndexError, ValueError) as err:
            raise AnnotationError(f"clip {record.uid}: pattern {pattern!r}: {err}") from err

    def _subset(self, pattern: str, record: ClipRecord) -> str:
        """The first of the layout's subsets (EPIC-55: train, test) holding the video's folder."""
        key = (pattern, record.video_id)
        if key not in self._subsets:
            folder = Path(pattern).parent.parent if "{axis}" in pattern else Path(pattern).parent
            tried = []
            for subset in self.layout.subsets:
                path = self.root / str(folder).format(**record.fields(), subset=subset)
                if path.is_dir():
                    self._subsets[key] = subset
                    break
                tried.append(str(path))
            else:
                raise VideoError(
                    f"segment {record.uid}: no folder for video {record.video_id}: "
                    f"tried {' and '.join(tried)}"
                )
        return self._subsets[key]

    def _load_video(self, record: ClipRecord, want_flow: bool):
        path = self._path(self.layout.video, record)
        frames, src_fps = read_video(path)
        rgb = frames[sample_indices(len(frames), src_fps, self.fps)]
        if not want_flow:
            return rgb, None
        stored = self._path(self.layout.flow_file, record) if self.layout.flow_file else None
        if len(frames) < 2:
            raise VideoError(f"video {path}: too short for flow, 1 frame")
        flow = self._stored_flow(stored, src_fps, frames) if stored is not None else None
        if flow is not None:
            if len(flow) != len(frames) - 1:
                raise VideoError(
                    f"flow {stored}: {len(flow)} flow frames for a {len(frames)}-frame video"
                )
            # flow[i] runs from frame i to i + 1: take it at every sampled frame but the last.
            picks = sample_indices(len(frames), src_fps, self.fps)
            picks = picks[:-1] if len(picks) > 1 else picks
            return rgb, flow[np.minimum(picks, len(flow) - 1)]
        return rgb, self._computed_flow(record, rgb, path)

    def _computed_flow(self, record: ClipRecord, rgb: np.ndarray, path: Path) -> np.ndarray:
        """Flow between consecutive sampled frames, through the cache when there is one."""
        if len(rgb) < 2:
            raise VideoError(
                f"video {path}: too short for flow, {len(rgb)} frame at {self.fps} fps"
            )
        if self.flow_cache is None:
            return self.flow_spec.compute(rgb)
        key = f"{record.video_id}-{record.start_frame}-{record.stop_frame}-{self.fps:g}fps"
        key += f"-{self.flow_spec.size}px"
        if not _SAFE_KEY.match(key):
            key = hashlib.sha1(key.encode()).hexdigest()
        return self.flow_cache.get(key, lambda: resize_frames(rgb, self.flow_spec.size, True))

    def _stored_flow(self, stored: Path, src_fps: float, frames: np.ndarray) -> np.ndarray | None:
        """A generated flow file's flow where it is the flow ``flow_spec`` makes (same method,
        video at the spec's fps and short side), else None: the flow is computed instead."""
        spec = self.flow_spec
        if not stored.is_file() or abs(src_fps - spec.fps) > 1e-6:
            return None
        if min(frames.shape[1:3]) != spec.size:
            return None
        flow, described = load_flow(stored)
        return flow if described == spec.method.describe() else None

    def flow_record(self) -> dict | None:
        """How this dataset's flow is made, for the run to record (None without a flow stream)."""
        if not needs_flow(self.streams, self.crop):
            return None
        if self.layout.video is None and self.layout.flow_frame is not None:
            return {
                "method": "frames",
                "source": f"precomputed flow frames {self.layout.flow_frame} "
                f"(stride {self.layout.flow_stride}, dilation {self.layout.flow_dilation})",
                "fps": float(self.fps),
            }
        return self.flow_spec.to_dict()

    def _load_epic(self, record: ClipRecord, want_flow: bool):
        try:
            return self._read_epic(record, want_flow)
        except VideoError as err:
            if str(err).startswith("segment "):
                raise
            raise VideoError(f"segment {record.uid}: {err}") from err

    def _read_epic(self, record: ClipRecord, want_flow: bool):
        count = record.stop_frame - record.start_frame + 1
        src_fps = self.layout.fps or self.source_fps.get(record.video_id) or record_fps(record)
        numbers = record.start_frame + sample_indices(count, src_fps, self.fps)
        rgb = None
        if "rgb" in self.streams or (want_flow and self.layout.flow_frame is None):
            paths = [self._path(self.layout.rgb_frame, record, frame=int(n)) for n in numbers]
            rgb = read_frames(paths)
        if not want_flow:
            return rgb, None
        if self.layout.flow_frame is None:
            return rgb, self._computed_flow(record, rgb, self.root / record.video_id)
        u, v = [], []
        for n in numbers:
            candidates = self.layout.flow_frames_for(int(n), record.video_id)
            found = next(
                (k for k in candidates if self._flow_path(record, k, "u").is_file()), candidates[0]
            )
            u.append(self._flow_path(record, found, "u"))
            v.append(self._flow_path(record, found, "v"))
        return rgb, read_flow_frames(u, v)

    def _flow_path(self, record: ClipRecord, frame: int, axis: str) -> Path:
        return self._path(self.layout.flow_frame, record, frame=frame, axis=axis)
