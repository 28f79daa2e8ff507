"""The paper's metrics: whole-code accuracy, whole code within one bit, per-component accuracy,
laid out as its Table III (rows per metric, columns RGB / Flow / Fused, one block per noun
setting), with confusion matrices per component."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from mcenv.taxonomy import COMPONENT_VALUES, COMPONENTS, NUM_CLASSES, MotionCode

ROW_NAMES: tuple[str, ...] = (
    "Entire code",
    "Entire code with 1 bit off",
    "Interaction",
    "Recurrence",
    "Prismatic trajectory",
    "Revolute trajectory",
    "Passive motion",
)
"""Rows of the paper's table, in its order."""

STREAMS: tuple[str, ...] = ("RGB", "Flow", "Fused")
BLOCKS: tuple[str, ...] = ("Baseline", "Nouns", "Nouns (20% noise)", "Nouns only")


def _bits_table() -> np.ndarray:
    """(5, max classes, bits) lookup: the bit string of every class index of every component."""
    out = []
    for values in COMPONENT_VALUES:
        out.append([[int(c) for c in v] for v in values])
    return out  # type: ignore[return-value]


_BITS = _bits_table()


def components_to_bits(components: np.ndarray) -> np.ndarray:
    """(N, 5) class indices -> (N, 9) bits."""
    comps = np.asarray(components, dtype=np.int64)
    parts = [np.asarray(_BITS[i])[comps[:, i]] for i in range(len(COMPONENTS))]
    return np.concatenate(parts, axis=1)


def code_metrics(pred: np.ndarray, true: np.ndarray) -> dict[str, float]:
    """Accuracies (in %) for predicted and true (N, 5) component indices, keyed by ROW_NAMES."""
    pred = np.asarray(pred, dtype=np.int64)
    true = np.asarray(true, dtype=np.int64)
    if pred.shape != true.shape or pred.ndim != 2 or pred.shape[1] != len(COMPONENTS):
        raise ValueError(f"metrics need two (N, 5) arrays, got {pred.shape} and {true.shape}")
    if len(pred) == 0:
        raise ValueError("metrics need at least one clip")
    wrong_bits = (components_to_bits(pred) != components_to_bits(true)).sum(axis=1)
    out = {
        ROW_NAMES[0]: 100.0 * float(np.mean(wrong_bits == 0)),
        ROW_NAMES[1]: 100.0 * float(np.mean(wrong_bits <= 1)),
    }
    for i, name in enumerate(ROW_NAMES[2:]):
        out[name] = 100.0 * float(np.mean(pred[:, i] == true[:, i]))
    return out


def per_task_accuracy(
    tasks: Sequence[str], pred: np.ndarray, true: np.ndarray
) -> dict[str, dict[str, float]]:
    """Clips, whole-code and within-one-bit accuracy (%) per task name; empty names skipped."""
    pred, true = np.asarray(pred), np.asarray(true)
    out = {}
    for task in sorted({t for t in tasks if t}):
        idx = [i for i, t in enumerate(tasks) if t == task]
        m = code_metrics(pred[idx], true[idx])
        out[task] = {
            "clips": len(idx),
            "entire_code": m[ROW_NAMES[0]],
            "within_one_bit": m[ROW_NAMES[1]],
        }
    return out


def confusion_matrices(pred: np.ndarray, true: np.ndarray) -> dict[str, np.ndarray]:
    """Per component, counts[true class, predicted class]."""
    pred = np.asarray(pred, dtype=np.int64)
    true = np.asarray(true, dtype=np.int64)
    out = {}
    for i, name in enumerate(COMPONENTS):
        m = np.zeros((NUM_CLASSES[i], NUM_CLASSES[i]), dtype=np.int64)
        np.add.at(m, (true[:, i], pred[:, i]), 1)
        out[name] = m
    return out


def top_confusions(pred: np.ndarray, true: np.ndarray, k: int = 10) -> list[tuple[str, str, int]]:
    """The k most frequent (true code, predicted code, count) pairs among wrong predictions."""
    counts: dict[tuple[str, str], int] = {}
    for p, t in zip(np.asarray(pred), np.asarray(true), strict=True):
        if (p != t).any():
            key = (
                str(MotionCode.from_components(*map(int, t))),
                str(MotionCode.from_components(*map(int, p))),
            )
            counts[key] = counts.get(key, 0) + 1
    ranked = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))[:k]
    return [(t, p, n) for (t, p), n in ranked]


Table = dict[str, dict[str, dict[str, float]]]
"""block -> stream -> row -> accuracy in %."""


def counted(n: int, views: Sequence[str] = ()) -> str:
    """What a table counts: clips, or for a model that reads views together (its ``views``)
    episodes, one prediction each."""
    if views:
        return f"{n} episodes, each read from {' and '.join(views)}"
    return f"{n} clips"


def table_markdown(table: Table, n_clips: int | None = None, views: Sequence[str] = ()) -> str:
    """The table as markdown in the paper's layout: a block per noun setting, RGB/Flow/Fused.
    ``n_clips`` counts predictions: clips, or episodes for a ``views`` model."""
    lines = []
    if n_clips is not None:
        lines.append(f"Motion prediction accuracy on {counted(n_clips, views)} (%).")
        lines.append("")
    lines.append("| Models | RGB | Flow | Fused |")
    lines.append("|---|---|---|---|")
    for block, streams in table.items():
        lines.append(f"| **{block}** | | | |")
        for row in ROW_NAMES:
            cells = [streams.get(s, {}).get(row) for s in STREAMS]
            text = ["" if c is None else f"{c:.1f}" for c in cells]
            lines.append(f"| {row} | " + " | ".join(text) + " |")
    return "\n".join(lines) + "\n"


def result_markdown(result: Mapping) -> str:
    """:func:`table_markdown` of an evaluation result (its ``table``, ``n_clips``, ``views``)."""
    return table_markdown(result["table"], result["n_clips"], result.get("views", ()))


def table_csv(table: Table) -> str:
    """The table as CSV: block, row, RGB, Flow, Fused."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["block", "metric", *STREAMS])
    for block, streams in table.items():
        for row in ROW_NAMES:
            vals = [streams.get(s, {}).get(row) for s in STREAMS]
            w.writerow([block, row, *["" if v is None else f"{v:.2f}" for v in vals]])
    return buf.getvalue()


def write_table(
    table: Table,
    out_dir: Path,
    n_clips: int | None = None,
    extra: Mapping[str, object] | None = None,
) -> list[Path]:
    """Write results.md, results.json and results.csv under ``out_dir``; return their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    payload = {"n_clips": n_clips, "table": table, **(extra or {})}
    files = {
        "results.md": table_markdown(table, n_clips, (extra or {}).get("views", ())),
        "results.json": json.dumps(payload, indent=2, sort_keys=False),
        "results.csv": table_csv(table),
    }
    paths = []
    for name, text in files.items():
        path = out_dir / name
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(text)
        tmp.replace(path)
        paths.append(path)
    return paths


def plot_confusions(
    matrices: Mapping[str, np.ndarray], out_dir: Path, prefix: str = "confusion"
) -> list[Path]:
    """One PNG per component: the row-normalised confusion matrix with counts in the cells."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, name in enumerate(COMPONENTS):
        m = np.asarray(matrices[name])
        norm = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        labels: Sequence[str] = COMPONENT_VALUES[i]
        fig, ax = plt.subplots(figsize=(1.2 + 0.7 * len(labels), 1.0 + 0.7 * len(labels)))
        ax.imshow(norm, vmin=0, vmax=1, cmap="Blues")
        for (r, c), v in np.ndenumerate(m):
            ax.text(
                c,
                r,
                str(v),
                ha="center",
                va="center",
                color="white" if norm[r, c] > 0.5 else "black",
                fontsize=8,
            )
        ax.set_xticks(range(len(labels)), labels)
        ax.set_yticks(range(len(labels)), labels)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(name)
        fig.tight_layout()
        path = out_dir / f"{prefix}_{name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_accuracy(table: Table, out: Path, stream: str = "Fused") -> Path:
    """A bar chart of every row of the table for ``stream``, one group of bars per block."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    blocks = [b for b, streams in table.items() if stream in streams]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    width = 0.8 / max(len(blocks), 1)
    for k, block in enumerate(blocks):
        values = [table[block][stream][row] for row in ROW_NAMES]
        ax.bar(np.arange(len(ROW_NAMES)) + k * width, values, width, label=block)
    ax.set_xticks(
        np.arange(len(ROW_NAMES)) + width * (len(blocks) - 1) / 2,
        [r.replace(" trajectory", "").replace("Entire code", "Code") for r in ROW_NAMES],
        fontsize=8,
    )
    ax.set_ylim(0, 100)
    ax.set_ylabel(f"{stream} accuracy (%)")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path = Path(out) / "accuracy.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
