"""Training data sources: where each one's clips, codes and frames are, how its clips split into
train/val/test without leaking, and how several sources mix in one epoch.

A source is a generated dataset folder (``manifest.csv``) or an annotation CSV (EPIC's, with a
``--codes`` file from ``predictor epic-codes``) with its frames under ``frames_root`` in a named
layout. A CSV with a ``split`` column keeps it; one without is split by video (or participant):
every clip of a video lands in the same split, so a model never sees a test video in training.
The run records each source, its split and the clips it trained on (``splits.json``), and
``predictor eval`` reads them back.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import torch

from predictor.data import (
    LAYOUTS,
    AnnotationError,
    ClipRecord,
    FrameLayout,
    custom_layout,
    detect_layout,
    read_annotations,
)
from predictor.epic import companion

SPLITS_FILE = "splits.json"
SPLIT_FRACTIONS = {"train": 0.8, "val": 0.1, "test": 0.1}
"""Shares of the videos (or participants) per split when the annotations have no split column."""
SPLIT_BY = ("video", "participant")


def dataset_source(data: str | os.PathLike) -> tuple[Path, Path]:
    """(root folder, annotation CSV) from a dataset folder or a CSV path."""
    p = Path(data)
    if p.is_dir():
        path = p / "manifest.csv"
        if not path.exists():
            raise FileNotFoundError(f"{p}: no manifest.csv in the dataset folder")
        return p, path
    if p.suffix == ".csv" and p.exists():
        return p.parent, p
    raise FileNotFoundError(f"{data}: not a dataset folder or annotation CSV")


@dataclass(frozen=True)
class DataSource:
    """One ``--data`` with its options: annotations, codes, frames root and layout."""

    data: str
    codes: str = ""
    frames_root: str = ""
    layout: str = ""
    """'' (detect from the frames root), generated, epic55, epic100 or custom."""
    patterns: tuple[str, ...] = ()
    """custom: the RGB frame pattern, and optionally the flow pattern (with ``{axis}``)."""
    video_info: str = ""
    """EPIC's video info CSV (frame rates); '' finds ``EPIC*_video_info.csv`` beside the data."""

    def __post_init__(self) -> None:
        if self.layout and self.layout not in (*LAYOUTS, "custom"):
            raise ValueError(
                f"--layout {self.layout!r}: expected one of {', '.join(LAYOUTS)}, custom PATTERN"
            )
        if (self.layout == "custom") != bool(self.patterns) or len(self.patterns) > 2:
            raise ValueError("--layout custom takes an RGB pattern and optionally a flow pattern")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["patterns"] = list(self.patterns)
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> DataSource:
        return cls(**{**d, "patterns": tuple(d.get("patterns", ()))})


def read_video_fps(path: str | os.PathLike) -> dict[str, float]:
    """Video id -> frame rate from EPIC's video info CSV (EPIC-55 names the id ``video``)."""
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        header = reader.fieldnames or []
        id_col = next((c for c in ("video_id", "video") if c in header), None)
        if id_col is None or "fps" not in header:
            raise AnnotationError(f"video info {path}: needs columns video_id and fps")
        try:
            return {row[id_col]: float(row["fps"]) for row in reader}
        except ValueError as err:
            raise AnnotationError(f"video info {path}: {err}") from err


@dataclass
class OpenSource:
    """A source read in: its labelled clips and what the loader needs to find their frames."""

    source: DataSource
    name: str
    csv: Path
    root: Path
    layout: FrameLayout
    source_fps: dict[str, float]
    records: list[ClipRecord]
    unlabelled: int = 0
    split_by: str = "column"
    groups: dict[str, list[str]] = field(default_factory=dict)

    def split(self, name: str | None) -> list[ClipRecord]:
        """The clips of split ``name`` (None: every clip)."""
        return [r for r in self.records if name is None or r.split == name]


def open_source(source: DataSource, name: str = "") -> OpenSource:
    """Read a source's annotations and codes and find its frame layout; clips without a code
    are dropped (counted in ``unlabelled``), and none at all is an error saying how to label."""
    root, path = dataset_source(source.data)
    if source.frames_root:
        root = Path(source.frames_root)
        if not root.is_dir():
            raise FileNotFoundError(f"--frames-root {root}: no such folder")
    records = read_annotations(path, source.codes or None)
    labelled = [r for r in records if r.motion_code is not None]
    if not labelled:
        raise AnnotationError(
            f"annotations {path}: none of {len(records)} clips has a motion code; label them "
            f"with `predictor epic-codes {path} --out codes.csv` and add --codes codes.csv"
        )
    if source.layout == "custom":
        layout = custom_layout(*source.patterns)
    elif source.layout:
        layout = LAYOUTS[source.layout]
    else:
        layout = detect_layout(root)
    info = Path(source.video_info) if source.video_info else companion(path, "video_info")
    fps = read_video_fps(info) if info is not None else {}
    return OpenSource(
        source,
        name or Path(source.data).stem,
        path.resolve(),
        root,
        layout,
        fps,
        labelled,
        len(records) - len(labelled),
    )


def source_names(sources: Sequence[DataSource]) -> list[str]:
    """Short distinct names for the sources (folder or CSV name; ``-2`` on a repeat)."""
    names: list[str] = []
    for s in sources:
        base = Path(s.data.rstrip("/")).stem or "data"
        name, k = base, 2
        while name in names:
            name, k = f"{base}-{k}", k + 1
        names.append(name)
    return names


def _group(record: ClipRecord, by: str) -> str:
    return record.video_id if by == "video" else record.participant_id


def split_groups(groups: Sequence[str]) -> dict[str, list[str]]:
    """Videos (or participants) to train/val/test, deterministically: ordered by a hash of
    their name, the first 10% test, the next 10% val (at least one test group when there are
    two, one val group when there are three or more), the rest train."""
    ordered = sorted(set(groups), key=lambda g: (hashlib.sha1(g.encode()).hexdigest(), g))
    n = len(ordered)
    n_test = max(1 if n >= 2 else 0, round(SPLIT_FRACTIONS["test"] * n))
    n_val = max(1 if n >= 3 else 0, round(SPLIT_FRACTIONS["val"] * n))
    return {
        "test": sorted(ordered[:n_test]),
        "val": sorted(ordered[n_test : n_test + n_val]),
        "train": sorted(ordered[n_test + n_val :]),
    }


def assign_splits(
    opened: OpenSource, by: str = "video", recorded: Mapping[str, list[str]] | None = None
) -> OpenSource:
    """Give every clip its split: the CSV's ``split`` column when every row has one, else by
    video or participant (``recorded`` groups from a run when given, else :func:`split_groups`);
    a clip of a group the record lacks gets no split."""
    if by not in SPLIT_BY:
        raise ValueError(f"--split-by {by!r}: expected video or participant")
    with_column = [r for r in opened.records if r.split]
    if with_column and recorded is None:
        if len(with_column) < len(opened.records):
            raise AnnotationError(
                f"annotations {opened.csv}: {len(opened.records) - len(with_column)} clips "
                "have an empty split while others have one"
            )
        opened.split_by, opened.groups = "column", {}
        return opened
    groups = (
        dict(recorded)
        if recorded is not None
        else split_groups([_group(r, by) for r in opened.records])
    )
    where = {g: name for name, members in groups.items() for g in members}
    opened.records = [replace(r, split=where.get(_group(r, by))) for r in opened.records]
    opened.split_by, opened.groups = by, {k: list(v) for k, v in groups.items()}
    return opened


def mix_weights(text: str, count: int) -> list[float] | None:
    """``--mix 0.5,0.5`` as one weight per source (normalised); '' means no mixing."""
    if not text:
        return None
    try:
        weights = [float(w) for w in text.split(",")]
    except ValueError as err:
        raise ValueError(f"--mix {text!r}: expected comma-separated numbers") from err
    if len(weights) != count:
        raise ValueError(f"--mix {text!r}: {len(weights)} weights for {count} --data sources")
    if any(not math.isfinite(w) or w < 0 for w in weights) or sum(weights) <= 0:
        raise ValueError(f"--mix {text!r}: weights must be non-negative with a positive sum")
    total = sum(weights)
    return [w / total for w in weights]


def mixed_order(
    sizes: Sequence[int], weights: Sequence[float], generator: torch.Generator
) -> list[int]:
    """One epoch's clip order over concatenated sources: ``sum(sizes)`` draws, each from a
    source picked with its weight, within a source its clips in a shuffled cycle (so a small
    source with a large weight repeats, and a large one with a small weight is subsampled)."""
    total = sum(sizes)
    usable = torch.tensor([w if n else 0.0 for w, n in zip(weights, sizes, strict=True)])
    if total == 0 or float(usable.sum()) <= 0:
        return []
    picks = torch.multinomial(usable, total, replacement=True, generator=generator).tolist()
    offsets = [sum(sizes[:i]) for i in range(len(sizes))]
    cycles = [torch.randperm(n, generator=generator).tolist() if n else [] for n in sizes]
    used = [0] * len(sizes)
    order = []
    for s in picks:
        if used[s] and used[s] % sizes[s] == 0:
            cycles[s] = torch.randperm(sizes[s], generator=generator).tolist()
        order.append(offsets[s] + cycles[s][used[s] % sizes[s]])
        used[s] += 1
    return order


def split_record(opened: OpenSource, trained: Sequence[ClipRecord]) -> dict:
    """What the run keeps of a source: where it is, how it split, which clips it trained on."""
    return {
        "name": opened.name,
        "source": opened.source.to_dict(),
        "csv": str(opened.csv),
        "split_by": opened.split_by,
        "groups": opened.groups,
        "trained_uids": sorted(r.uid for r in trained),
    }


def write_splits(run: str | os.PathLike, entries: Sequence[dict], mix: list[float] | None) -> Path:
    """``splits.json`` in the run folder, atomically."""
    path = Path(run) / SPLITS_FILE
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"sources": list(entries), "mix": mix}, indent=1))
    os.replace(tmp, path)
    return path


def read_splits(run: str | os.PathLike) -> dict | None:
    """The run's ``splits.json`` (None for a run trained before runs recorded their splits)."""
    run = Path(run)
    path = (run.parent if run.is_file() else run) / SPLITS_FILE
    if not path.is_file() and run.is_file():
        path = run.parent.parent / SPLITS_FILE
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: unreadable split record ({err})") from err
