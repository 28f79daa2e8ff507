"""Evaluate a run on a dataset split: the paper's table (Baseline, Nouns, Nouns with 20% wrong
nouns, plus a nouns-only row), per-task accuracy, frequent confusions and confusion pictures."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader

from predictor.data import ClipDataset, read_annotations
from predictor.metrics import (
    code_metrics,
    confusion_matrices,
    per_task_accuracy,
    plot_accuracy,
    plot_confusions,
    top_confusions,
    write_table,
)
from predictor.model import NOUNS_ONLY, decode, probabilities
from predictor.nouns import corrupt_nouns
from predictor.runs import LoadedModel, check_flow_record, load_run, run_flow_spec
from predictor.train import dataset_source

STREAM_COLUMNS = {"rgb": "RGB", "flow": "Flow", "fused": "Fused"}
NOISE_FRACTION = 0.2
"""The paper's noisy-noun setting: 20% of clips get wrong nouns."""


@dataclass
class Predictions:
    """Decoded component indices per stream for every clip, with the truth."""

    uids: list[str]
    true: np.ndarray
    by_stream: dict[str, np.ndarray]


@torch.no_grad()
def predict_dataset(
    model: LoadedModel,
    records: Sequence,
    root: Path,
    batch_size: int = 8,
    workers: int = 0,
    desc: str = "eval",
) -> Predictions:
    """Run ``model`` over ``records`` (eval mode, no grad) and decode every stream."""
    from tqdm import tqdm

    cfg = model.config
    ds = ClipDataset(
        list(records),
        root,
        frames=cfg["frames"],
        size=cfg["size"],
        fps=cfg["fps"],
        streams=model.spec.streams,
        noun_encoder=model.encoder,
        train=False,
        flow_spec=run_flow_spec(model),
    )
    check_flow_record(model, ds.flow_record(), f"dataset {root}")
    loader = DataLoader(ds, batch_size=batch_size, shuffle=False, num_workers=workers)
    model.net.eval()
    uids: list[str] = []
    true, preds = [], {}
    for batch in tqdm(loader, desc=desc, leave=False):
        inputs = {k: v for k, v in batch.items() if isinstance(v, torch.Tensor)}
        target = inputs.pop("target")
        probs = probabilities(model.net(inputs))
        for stream, heads in probs.items():
            preds.setdefault(stream, []).append(decode(heads).numpy())
        true.append(target.numpy())
        uids.extend(batch["uid"])
    return Predictions(uids, np.concatenate(true), {k: np.concatenate(v) for k, v in preds.items()})


def _block(p: Predictions) -> dict[str, dict[str, float]]:
    return {
        STREAM_COLUMNS[s]: code_metrics(v, p.true)
        for s, v in p.by_stream.items()
        if s in STREAM_COLUMNS
    }


def evaluate(
    run: str | Path,
    data: str | Path,
    split: str | None = "test",
    out: str | Path | None = None,
    batch_size: int = 8,
    seed: int = 0,
    max_clips: int = 0,
) -> dict:
    """The paper's table for every model in ``run`` on ``split`` (None: every clip); written
    under ``out`` if given."""
    models = load_run(run)
    root, csv = dataset_source(str(data))
    records = [r for r in read_annotations(csv) if split is None or (r.split or "test") == split]
    if max_clips:
        records = records[:max_clips]
    if not records:
        raise ValueError(f"{csv}: no clips in split {split!r}")
    table: dict[str, dict[str, dict[str, float]]] = {}
    headline: Predictions | None = None
    if "baseline" in models:
        p = predict_dataset(models["baseline"], records, root, batch_size, desc="baseline")
        table["Baseline"] = _block(p)
        headline = p
    if "nouns" in models:
        m = models["nouns"]
        p = predict_dataset(m, records, root, batch_size, desc="nouns")
        table["Nouns"] = _block(p)
        headline = p
        rng = np.random.default_rng(seed)
        noisy_nouns = corrupt_nouns(
            [r.nouns for r in records],
            NOISE_FRACTION,
            vocab=sorted({n for r in records for n in r.nouns}),
            rng=rng,
        )
        noisy = [replace(r, nouns=tuple(n)) for r, n in zip(records, noisy_nouns, strict=True)]
        table["Nouns (20% noise)"] = _block(
            predict_dataset(m, noisy, root, batch_size, desc="nouns 20% noise")
        )
        if NOUNS_ONLY in p.by_stream:
            table["Nouns only"] = {"Fused": code_metrics(p.by_stream[NOUNS_ONLY], p.true)}
    fused = headline.by_stream["fused"]
    per_task = per_task_accuracy([r.task or "" for r in records], fused, headline.true)
    result = {
        "n_clips": len(records),
        "split": split,
        "table": table,
        "per_task": per_task,
        "top_confusions": [
            {"true": t, "predicted": pr, "count": n}
            for t, pr, n in top_confusions(fused, headline.true)
        ],
    }
    if out is not None:
        out = Path(out)
        write_table(
            table,
            out,
            len(records),
            extra={k: v for k, v in result.items() if k not in ("table", "n_clips")},
        )
        plot_confusions(confusion_matrices(fused, headline.true), out)
        plot_accuracy(table, out)
    return result
