"""Several views of one episode read together: the clips a generated dataset renders of the same
episode from different cameras (``mcenv generate --cameras ego,third``), grouped and stacked so
one model sees them all.

One view hides what another shows: from the head camera half of the two-axis translations are a
line in the picture, from ``ego`` and ``third`` together almost none are
(``bench/bench_view_dof.py``). A model trained with ``--views ego,third`` runs its backbone on
each view and keeps, per feature, the largest response over the views (view pooling, as in
multi-view CNNs), so the heads see what any view shows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from torch.utils.data import Dataset

from mcenv.dataset import episode_id
from predictor.data import ClipDataset, ClipRecord

STAND_INS = {"ego": "ego-heldout"}
"""A view and the camera whose clip fills its place in an episode that has no clip from the view
itself: the held-out head-camera range is still the head camera, so a run that reads ``ego`` with
other views reads the ``ego-heldout`` clip there (the ``heldout_views`` split, fresh demos from
``--camera ego-heldout,third``)."""


class ViewsError(ValueError):
    """Views asked of clips that do not have them, or an episode whose views disagree."""


def parse_views(text: str) -> tuple[str, ...]:
    """``"ego,third"`` -> ("ego", "third"); '' -> () (one clip at a time). Repeats are errors."""
    views = tuple(v.strip() for v in text.split(",") if v.strip())
    if len(set(views)) != len(views):
        raise ViewsError(f"views {text!r}: a view is named twice")
    if len(views) == 1:
        raise ViewsError(f"views {text!r}: name two or more views to read together, or none")
    return views


def run_views(config: Mapping) -> tuple[str, ...]:
    """The views a run's config reads together (its ``views``; () for runs without)."""
    return parse_views(config.get("views", ""))


def group_views(
    records: Sequence[ClipRecord], views: Sequence[str]
) -> list[tuple[ClipRecord, ...]]:
    """Per episode (in the order its first clip comes), its clips from ``views``, in that order,
    a view's stand-in (``STAND_INS``) where the episode has no clip from the view. An episode
    missing any of the views is left out; none left is an error that says which cameras the
    clips have. Clips of one episode must carry one code."""
    by_episode: dict[str, dict[str, ClipRecord]] = {}
    for r in records:
        if r.camera is None:
            raise ViewsError(f"clip {r.uid}: no camera column; views need a generated dataset")
        by_episode.setdefault(episode_id(r.video_id, r.camera), {})[r.camera] = r
    groups = []
    for episode, cams in by_episode.items():
        chosen = [cams.get(v) or cams.get(STAND_INS.get(v, "")) for v in views]
        if any(c is None for c in chosen):
            continue
        group = tuple(chosen)
        codes = {str(r.motion_code) for r in group}
        if len(codes) > 1:
            raise ViewsError(f"episode {episode}: its views carry different codes {sorted(codes)}")
        groups.append(group)
    if not groups:
        present = sorted({r.camera or "" for r in records})
        raise ViewsError(
            f"no episode has every one of the views {', '.join(views)} (the clips' cameras: "
            f"{', '.join(present)}); generate with --cameras {','.join(views)}"
        )
    return groups


class ViewsDataset(Dataset):
    """Items of whole episodes: each visual stream's tensor stacked over the views, (V, C, T, H,
    W), the first view's nouns and target, the episode as ``uid``. ``clips`` is a
    :class:`ClipDataset` over the groups' clips flattened in order (``flat_records``)."""

    def __init__(self, clips: ClipDataset, n_views: int) -> None:
        if len(clips) % n_views:
            raise ViewsError(f"{len(clips)} clips do not split into groups of {n_views} views")
        self.clips, self.n_views = clips, n_views

    def __len__(self) -> int:
        return len(self.clips) // self.n_views

    def set_epoch(self, epoch: int) -> None:
        self.clips.set_epoch(epoch)

    def flow_record(self) -> dict | None:
        return self.clips.flow_record()

    def __getitem__(self, index: int) -> dict[str, torch.Tensor | str]:
        items = [self.clips[index * self.n_views + k] for k in range(self.n_views)]
        first = items[0]
        out: dict[str, torch.Tensor | str] = {
            k: v for k, v in first.items() if k not in ("rgb", "flow", "uid")
        }
        for stream in ("rgb", "flow"):
            if stream in first:
                out[stream] = torch.stack([it[stream] for it in items])
        record = self.clips.records[index * self.n_views]
        out["uid"] = episode_id(record.video_id, record.camera or "")
        return out


def with_partner_views(
    records: Sequence[ClipRecord], pool: Sequence[ClipRecord], views: Sequence[str]
) -> list[ClipRecord]:
    """``records`` and, from ``pool``, the clips of the same episodes for the views that
    ``records`` fills neither from the view nor from its stand-in: a split holding one view of its
    episodes (``heldout_views`` holds their ``ego-heldout`` clips, the other views are in
    ``test``) read by a views run."""
    slot = {camera: view for view, camera in STAND_INS.items()}
    filled = {
        (episode_id(r.video_id, r.camera or ""), slot.get(r.camera or "", r.camera))
        for r in records
    }
    episodes = {e for e, _ in filled}
    extra = []
    for r in pool:
        key = (episode_id(r.video_id, r.camera or ""), r.camera)
        if r.camera in views and key[0] in episodes and key not in filled:
            extra.append(r)
    return [*records, *extra]


def flat_records(groups: Sequence[Sequence[ClipRecord]]) -> list[ClipRecord]:
    """The groups' clips one after another: the order :class:`ViewsDataset` reads them in."""
    return [r for g in groups for r in g]
