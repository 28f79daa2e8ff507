"""Pictures a person would rather look at: a contact sheet of one clip per motion code."""

from __future__ import annotations

import ast
import csv
from pathlib import Path

import cv2
import numpy as np

LABEL_HEIGHT = 14
"""Pixels of the caption strip above each row (the code, the task and the nouns)."""


def contact_sheet(
    dataset: str | Path, out: str | Path, frames_per_clip: int = 4, camera: str | None = None
) -> Path:
    """A PNG with one row per motion code in ``dataset``: evenly spaced frames of its first clip."""
    from predictor.video import read_video

    root = Path(dataset)
    with (root / "manifest.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    first: dict[str, dict] = {}
    for r in rows:
        if camera is None or r.get("camera") == camera:
            first.setdefault(r["motion_code"], r)
    if not first:
        raise ValueError(f"{root}: no clips to show")
    strips = []
    for code in sorted(first):
        r = first[code]
        frames, _ = read_video(root / "videos" / f"{r['video_id']}.mp4")
        idx = np.rint(np.linspace(0, len(frames) - 1, frames_per_clip)).astype(int)
        row = np.concatenate([frames[i] for i in idx], axis=1)
        nouns = ", ".join(ast.literal_eval(r.get("all_nouns") or "[]"))
        strips.append(_captioned(row, f"{code}  {r.get('task', '')}  ({nouns})"))
    width = max(s.shape[1] for s in strips)
    sheet = np.concatenate([np.pad(s, ((0, 0), (0, width - s.shape[1]), (0, 0))) for s in strips])
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".tmp.png")
    cv2.imwrite(str(tmp), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    tmp.replace(out)
    return out


def _captioned(row: np.ndarray, text: str) -> np.ndarray:
    """``row`` with a white caption strip on top."""
    strip = np.full((LABEL_HEIGHT, row.shape[1], 3), 255, np.uint8)
    cv2.putText(
        strip,
        text,
        (2, LABEL_HEIGHT - 4),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.35,
        (0, 0, 0),
        1,
        cv2.LINE_AA,
    )
    return np.concatenate([strip, row], axis=0)
