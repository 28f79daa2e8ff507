"""Evaluate a run on a dataset split: the paper's table (Baseline, Nouns, Nouns with 20% wrong
nouns, plus a nouns-only row), per-task and per-code accuracy, frequent confusions and confusion
pictures, one table per data source; :func:`evaluate_all_splits` does it for the
in-distribution test and every held-out split a generated dataset has, with a summary that sets
them side by side.

The split is the run's own (``splits.json``): a source split by video is split again exactly as
the run recorded it, and a clip the run trained on is refused, whatever split is asked for."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader

from mcenv.dataset import HELDOUT_SPLITS
from predictor.data import ClipDataset, FrameLayout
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
from predictor.runs import LoadedModel, check_flow_record, load_run, run_flow_spec
from predictor.sources import (
    DataSource,
    OpenSource,
    assign_splits,
    open_source,
    read_splits,
    source_names,
)
from predictor.views import (
    ViewsDataset,
    flat_records,
    group_views,
    run_views,
    with_partner_views,
)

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


def model_dataset(
    model: LoadedModel,
    records: Sequence,
    root: Path,
    layout: FrameLayout | None = None,
    source_fps: dict[str, float] | None = None,
) -> ClipDataset:
    """The clips as ``model`` reads them at evaluation: its frames, size, rate, streams, nouns,
    flow and crop, unaugmented; flow made another way than the run's is refused."""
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
        layout=layout,
        source_fps=source_fps,
        flow_spec=run_flow_spec(model),
        crop=cfg.get("crop", "centre"),
    )
    check_flow_record(model, ds.flow_record(), f"dataset {root}")
    return ds


def model_inputs(
    model: LoadedModel,
    records: Sequence,
    root: Path,
    layout: FrameLayout | None = None,
    source_fps: dict[str, float] | None = None,
) -> ClipDataset | ViewsDataset:
    """One item per prediction ``model`` makes (:func:`model_items`): each clip as
    :func:`model_dataset` reads it, or for a model that reads views together each episode's
    clips from them."""
    views = run_views(model.config)
    if views:
        records = flat_records(group_views(records, views))
    ds = model_dataset(model, records, root, layout, source_fps)
    return ViewsDataset(ds, len(views)) if views else ds


@torch.no_grad()
def predict_dataset(
    model: LoadedModel,
    records: Sequence,
    root: Path,
    batch_size: int = 8,
    workers: int = 0,
    desc: str = "eval",
    layout: FrameLayout | None = None,
    source_fps: dict[str, float] | None = None,
) -> Predictions:
    """Run ``model`` over ``records`` (eval mode, no grad) and decode every stream. A model that
    reads several views together (``predictor.views``) gets each episode's clips from them, one
    prediction per episode (its ``uid`` the episode), in :func:`model_items`'s order."""
    from tqdm import tqdm

    data = model_inputs(model, records, root, layout, source_fps)
    loader = DataLoader(data, batch_size=batch_size, shuffle=False, num_workers=workers)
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


def model_items(model: LoadedModel, records: Sequence) -> list:
    """One record per prediction :func:`predict_dataset` makes: every clip, or for a model that
    reads views together the first view's clip of each episode that has them all."""
    views = run_views(model.config)
    return [g[0] for g in group_views(records, views)] if views else list(records)


def _block(p: Predictions) -> dict[str, dict[str, float]]:
    return {
        STREAM_COLUMNS[s]: code_metrics(v, p.true)
        for s, v in p.by_stream.items()
        if s in STREAM_COLUMNS
    }


class LeakError(ValueError):
    """Evaluation asked on clips the run trained on."""


def _run_entry(record: dict | None, opened: OpenSource) -> dict | None:
    """The run's split record of this source (matched by its annotation file), if any."""
    for entry in (record or {}).get("sources", []):
        if Path(entry["csv"]) == opened.csv:
            return entry
    return None


def assign_run_splits(run: str | Path, opened: OpenSource) -> dict | None:
    """Split the source's clips as the run did (its ``splits.json`` entry, returned), or by
    the CSV's split column."""
    entry = _run_entry(read_splits(run), opened)
    if entry is None or entry["split_by"] == "column":
        assign_splits(opened)
    else:
        assign_splits(opened, entry["split_by"], recorded=entry["groups"])
    return entry


def eval_clips(run: str | Path, opened: OpenSource, split: str | None) -> list:
    """The source's clips of ``split`` (None: all) as the run split them; LeakError when any of
    them is a clip the run trained on."""
    entry = assign_run_splits(run, opened)
    records = opened.split(split)
    trained = set(entry["trained_uids"]) if entry else set()
    leaked = [r.uid for r in records if r.uid in trained]
    if leaked:
        raise LeakError(
            f"run {run} trained on {len(leaked)} of the {len(records)} clips of split "
            f"{split or 'all'!r} in {opened.csv} (e.g. {leaked[0]}): evaluate on its test "
            "split or on clips it never saw"
        )
    return records


def run_sources(run: str | Path) -> list[tuple[str, DataSource]]:
    """The (name, source) pairs a run was trained on, from its ``splits.json``."""
    record = read_splits(run)
    if not record:
        raise ValueError(f"{run}: no splits.json (trained before runs recorded them): give --data")
    return [(e["name"], DataSource.from_dict(e["source"])) for e in record["sources"]]


def evaluate_sources(
    run: str | Path,
    sources: Sequence[DataSource] | None = None,
    split: str | None = "test",
    out: str | Path | None = None,
    batch_size: int = 8,
    seed: int = 0,
    max_clips: int = 0,
) -> dict[str, dict]:
    """:func:`evaluate` per source (the run's own when ``sources`` is None), by source name;
    with several sources each one's files go under ``out/NAME``."""
    named = list(zip(source_names(sources), sources, strict=True)) if sources else run_sources(run)
    results = {}
    for name, source in named:
        where = None if out is None else Path(out) / name if len(named) > 1 else Path(out)
        results[name] = _evaluate_open(
            run, open_source(source, name), split, where, batch_size, seed, max_clips
        )
    return results


def evaluate(
    run: str | Path,
    data: str | Path,
    split: str | None = "test",
    out: str | Path | None = None,
    batch_size: int = 8,
    seed: int = 0,
    max_clips: int = 0,
) -> dict:
    """The paper's table for every model in ``run`` on ``split`` (None: every clip) of one
    dataset folder or annotation CSV; written under ``out`` if given."""
    opened = open_source(DataSource(str(data)))
    return _evaluate_open(run, opened, split, out, batch_size, seed, max_clips)


def _evaluate_open(
    run: str | Path,
    opened: OpenSource,
    split: str | None,
    out: str | Path | None,
    batch_size: int,
    seed: int,
    max_clips: int,
) -> dict:
    models = load_run(run)
    records = eval_clips(run, opened, split)
    if max_clips:
        records = records[:max_clips]
    if not records:
        raise ValueError(f"{opened.csv}: no clips in split {split!r}")
    first = next(iter(models.values()))  # the run's models share their views
    views = run_views(first.config)
    if views and split == "heldout_views":  # its episodes' other views are in test
        records = with_partner_views(records, eval_clips(run, opened, "test"), views)
    root = opened.root
    where = {"layout": opened.layout, "source_fps": opened.source_fps}
    table: dict[str, dict[str, dict[str, float]]] = {}
    items = model_items(first, records)
    codes = [str(r.motion_code) for r in items]
    per_code: dict[str, dict[str, dict[str, float]]] = {}
    headline: Predictions | None = None
    headline_name = ""
    if "baseline" in models:
        p = predict_dataset(models["baseline"], records, root, batch_size, desc="baseline", **where)
        table["Baseline"] = _block(p)
        per_code["Baseline"] = per_code_accuracy(codes, p.by_stream["fused"], p.true)
        headline, headline_name = p, "Baseline"
    if "nouns" in models:
        m = models["nouns"]
        p = predict_dataset(m, records, root, batch_size, desc="nouns", **where)
        trained_noise = float(m.config.get("noun_noise") or 0.0)
        name = f"Nouns (trained with {trained_noise:.0%} noise)" if trained_noise else "Nouns"
        table[name] = _block(p)
        per_code[name] = per_code_accuracy(codes, p.by_stream["fused"], p.true)
        headline, headline_name = p, name
        rng = np.random.default_rng(seed)
        noisy_nouns = corrupt_nouns(
            [r.nouns for r in records],
            NOISE_FRACTION,
            vocab=sorted({n for r in records for n in r.nouns}),
            rng=rng,
        )
        noisy = [replace(r, nouns=tuple(n)) for r, n in zip(records, noisy_nouns, strict=True)]
        table[f"{name} (20% noise)" if trained_noise else "Nouns (20% noise)"] = _block(
            predict_dataset(m, noisy, root, batch_size, desc="nouns 20% noise", **where)
        )
        if NOUNS_ONLY in p.by_stream:
            table["Nouns only"] = {"Fused": code_metrics(p.by_stream[NOUNS_ONLY], p.true)}
    fused = headline.by_stream["fused"]
    per_task = per_task_accuracy([r.task or "" for r in items], fused, headline.true)
    cameras = ["+".join(views)] * len(items) if views else [r.camera or "" for r in items]
    per_camera = per_code_accuracy(cameras, fused, headline.true) if len(set(cameras)) > 1 else {}
    result = {
        "n_clips": len(items),
        **({"views": list(views)} if views else {}),
        "split": split,
        "source": opened.name,
        "videos": sorted({r.video_id for r in records}),
        "table": table,
        "per_task": per_task,
        "per_code": per_code,
        "per_camera": per_camera,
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
            len(items),
            extra={k: v for k, v in result.items() if k not in ("table", "n_clips")},
        )
        plot_confusions(confusion_matrices(fused, headline.true), out)
        plot_accuracy(table, out)
        _write_text(out / "per_code.md", per_code_markdown(per_code))
        if per_camera:
            text = per_code_markdown({headline_name: per_camera}).replace("| code |", "| camera |")
            _write_text(out / "per_camera.md", text)
    return result


def per_code_accuracy(
    codes: Sequence[str], pred: np.ndarray, true: np.ndarray
) -> dict[str, dict[str, float]]:
    """Per true code (or any other label per clip, e.g. the camera): clips and every row of the
    paper's table (%), for one stream."""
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


def splits_found(opened: OpenSource) -> list[str]:
    """``test`` and every held-out split the source's clips have (as split), in report order."""
    present = {r.split for r in opened.records}
    return [s for s in ("test", *HELDOUT_SPLITS) if s in present]


def evaluate_all_splits(
    run: str | Path,
    sources: Sequence[DataSource] | None = None,
    out: str | Path | None = None,
    batch_size: int = 8,
    seed: int = 0,
    max_clips: int = 0,
) -> dict[str, dict[str, dict]]:
    """Per source (the run's own when ``sources`` is None; several go under ``out/NAME``),
    :func:`evaluate` on the in-distribution ``test`` (written there) and on each held-out split
    found (under ``SPLIT/``), with ``summary.md`` (and ``.json``) setting them side by side."""
    import json

    named = list(zip(source_names(sources), sources, strict=True)) if sources else run_sources(run)
    everything: dict[str, dict[str, dict]] = {}
    for name, source in named:
        base = None if out is None else Path(out) / name if len(named) > 1 else Path(out)
        opened = open_source(source, name)
        assign_run_splits(run, opened)
        splits = splits_found(opened)
        if not splits:
            raise ValueError(f"{opened.csv}: no test or held-out split to evaluate")
        results = {
            split: _evaluate_open(
                run,
                opened,
                split,
                None if base is None else base / ("" if split == "test" else split),
                batch_size,
                seed,
                max_clips,
            )
            for split in splits
        }
        if base is not None:
            _write_text(base / "summary.md", summary_markdown(results))
            _write_text(base / "summary.json", json.dumps(summary_rows(results), indent=1))
        everything[name] = results
    return everything


def evaluate_splits(
    run: str | Path,
    data: str | Path,
    out: str | Path | None = None,
    batch_size: int = 8,
    seed: int = 0,
    max_clips: int = 0,
) -> dict[str, dict]:
    """:func:`evaluate_all_splits` for one dataset folder or annotation CSV: split -> result."""
    source = DataSource(str(data))
    found = evaluate_all_splits(run, [source], out, batch_size, seed, max_clips)
    return next(iter(found.values()))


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
