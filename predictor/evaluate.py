"""Evaluate a run on a dataset split: the paper's table (Baseline, Nouns, Nouns with 20% wrong
nouns, plus a nouns-only row), per-task and per-code accuracy, frequent confusions and
confusion pictures; :func:`evaluate_splits` does it for the in-distribution test and every
held-out split a generated dataset has, with a summary that sets them side by side."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader

from mcenv.dataset import HELDOUT_SPLITS
from predictor.data import ClipDataset, read_annotations
from predictor.metrics import (
    ROW_NAMES,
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
from predictor.runs import LoadedModel, load_run
from predictor.train import dataset_source

STREAM_COLUMNS = {"rgb": "RGB", "flow": "Flow", "fused": "Fused"}
NOISE_FRACTION = 0.2
"""The paper's noisy-noun setting: 20% of clips get wrong nouns."""

SUMMARY_ROWS: tuple[str, ...] = ROW_NAMES
"""Metrics the split summary shows per split (fused)."""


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
    )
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
    codes = [str(r.motion_code) for r in records]
    per_code: dict[str, dict[str, dict[str, float]]] = {}
    headline: Predictions | None = None
    if "baseline" in models:
        p = predict_dataset(models["baseline"], records, root, batch_size, desc="baseline")
        table["Baseline"] = _block(p)
        per_code["Baseline"] = per_code_accuracy(codes, p.by_stream["fused"], p.true)
        headline = p
    if "nouns" in models:
        m = models["nouns"]
        p = predict_dataset(m, records, root, batch_size, desc="nouns")
        trained_noise = float(m.config.get("noun_noise") or 0.0)
        name = f"Nouns (trained with {trained_noise:.0%} noise)" if trained_noise else "Nouns"
        table[name] = _block(p)
        per_code[name] = per_code_accuracy(codes, p.by_stream["fused"], p.true)
        headline = p
        rng = np.random.default_rng(seed)
        noisy_nouns = corrupt_nouns(
            [r.nouns for r in records],
            NOISE_FRACTION,
            vocab=sorted({n for r in records for n in r.nouns}),
            rng=rng,
        )
        noisy = [replace(r, nouns=tuple(n)) for r, n in zip(records, noisy_nouns, strict=True)]
        table[f"{name} (20% noise)" if trained_noise else "Nouns (20% noise)"] = _block(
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
        "per_code": per_code,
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
        _write_text(out / "per_code.md", per_code_markdown(per_code))
    return result


def per_code_accuracy(
    codes: Sequence[str], pred: np.ndarray, true: np.ndarray
) -> dict[str, dict[str, float]]:
    """Per true code: clips and every row of the paper's table (%), for one stream."""
    pred, true = np.asarray(pred), np.asarray(true)
    out: dict[str, dict[str, float]] = {}
    for code in sorted(set(codes)):
        idx = [i for i, c in enumerate(codes) if c == code]
        out[code] = {"clips": len(idx), **code_metrics(pred[idx], true[idx])}
    return out


def per_code_markdown(per_code: dict[str, dict[str, dict[str, float]]]) -> str:
    """The per-code tables: per model, one row per true code, the paper's metrics (fused)."""
    lines = []
    for block, rows in per_code.items():
        lines += [f"**{block}** (fused, %)", ""]
        lines.append("| code | clips | " + " | ".join(ROW_NAMES) + " |")
        lines.append("|" + "---|" * (len(ROW_NAMES) + 2))
        for code, m in rows.items():
            cells = " | ".join(f"{m[r]:.1f}" for r in ROW_NAMES)
            lines.append(f"| {code} | {int(m['clips'])} | {cells} |")
        lines.append("")
    return "\n".join(lines)


def _write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def splits_found(data: str | Path) -> list[str]:
    """``test`` and every held-out split the dataset's annotations have, in report order."""
    _, csv = dataset_source(str(data))
    present = {r.split or "test" for r in read_annotations(csv)}
    return [s for s in ("test", *HELDOUT_SPLITS) if s in present]


def evaluate_splits(
    run: str | Path,
    data: str | Path,
    out: str | Path | None = None,
    batch_size: int = 8,
    seed: int = 0,
    max_clips: int = 0,
) -> dict[str, dict]:
    """:func:`evaluate` on the in-distribution ``test`` (written under ``out``) and on each
    held-out split found (under ``out/SPLIT``), with ``out/summary.md`` (and ``.json``)
    setting them side by side."""
    splits = splits_found(data)
    if not splits:
        raise ValueError(f"{data}: no test or held-out split to evaluate")
    results = {
        split: evaluate(
            run,
            data,
            split=split,
            out=None if out is None else Path(out) / ("" if split == "test" else split),
            batch_size=batch_size,
            seed=seed,
            max_clips=max_clips,
        )
        for split in splits
    }
    if out is not None:
        import json

        _write_text(Path(out) / "summary.md", summary_markdown(results))
        _write_text(Path(out) / "summary.json", json.dumps(summary_rows(results), indent=1))
    return results


def summary_rows(results: dict[str, dict]) -> dict[str, dict[str, dict[str, float]]]:
    """block -> split -> fused metrics (with ``clips``) for every split's result."""
    rows: dict[str, dict[str, dict[str, float]]] = {}
    for split, result in results.items():
        for block, streams in result["table"].items():
            if "Fused" in streams:
                entry = {"clips": result["n_clips"], **streams["Fused"]}
                rows.setdefault(block, {})[split] = entry
    return rows


def summary_markdown(results: dict[str, dict]) -> str:
    """One table per noun setting: a row per split (fused), and its whole-code accuracy as a
    fraction of the in-distribution test's."""
    lines = []
    short = [r.replace(" trajectory", "").replace("Entire code", "Code") for r in SUMMARY_ROWS]
    for block, splits in summary_rows(results).items():
        lines += [f"**{block}** (fused, %)", ""]
        lines.append("| split | clips | " + " | ".join(short) + " | code / test |")
        lines.append("|" + "---|" * (len(SUMMARY_ROWS) + 3))
        test = splits.get("test", {}).get(ROW_NAMES[0])
        for split, m in splits.items():
            ratio = f"{m[ROW_NAMES[0]] / test:.2f}" if test else ""
            cells = " | ".join(f"{m[r]:.1f}" for r in SUMMARY_ROWS)
            lines.append(f"| {split} | {int(m['clips'])} | {cells} | {ratio} |")
        lines.append("")
    return "\n".join(lines)
