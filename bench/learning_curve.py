"""Learning curve: training clips and epochs against accuracy on held-out codes, to see which
limit binds (more data or more training).

For each training-set size N (the first N clips of the dataset's train split, which a
code-first dataset orders in rounds over its codes) one run is trained, without nouns, and
evaluated after each number of epochs E (the run resumes from its checkpoint for the next E,
with one learning-rate schedule), on ``heldout_codes`` and on the in-distribution ``test``.
Prints a markdown table, writes ``curve.json`` (resumable: points done are kept) and draws
``curve.png``: whole-code accuracy against epochs, one line per N, for both splits.

    .venv/bin/python bench/learning_curve.py --data out/main/data --out out/curve \\
        [--clips 100,200,400] [--epochs 2,4,8] [--variant tiny] [--size 64] [--frames 32]

The dataset needs a ``heldout_codes`` split (``mcenv generate --codes all --holdout-codes K``,
as the main job's is).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from predictor.config import TrainConfig
from predictor.evaluate import evaluate
from predictor.metrics import ROW_NAMES
from predictor.train import train

SPLITS = ("heldout_codes", "test")
"""Splits each point is evaluated on: codes never trained on, and fresh seeds of trained ones."""

LR_STEP = 4
"""Epochs between learning-rate decays, the same for every E so a resumed run keeps its
schedule (the main job's 12 epochs decay every 4)."""


def _ints(text: str) -> list[int]:
    values = sorted({int(t) for t in text.split(",") if t.strip()})
    if not values or values[0] < 1:
        raise SystemExit(f"learning_curve: need positive integers, got {text!r}")
    return values


def _save(path: Path, points: list[dict]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(points, indent=1))
    os.replace(tmp, path)


def _table(points: list[dict]) -> str:
    lines = [
        "| train clips | epochs | held-out: code | within 1 bit | test: code | within 1 bit |",
        "|---|---|---|---|---|---|",
    ]
    for p in sorted(points, key=lambda p: (p["clips"], p["epochs"])):
        h, t = p["heldout_codes"], p["test"]
        lines.append(
            f"| {p['clips']} | {p['epochs']} | {h['code']:.1f} | {h['one_bit']:.1f} | "
            f"{t['code']:.1f} | {t['one_bit']:.1f} |"
        )
    return "\n".join(lines)


def _plot(points: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, split in zip(axes, SPLITS, strict=True):
        for n in sorted({p["clips"] for p in points}):
            mine = sorted((p for p in points if p["clips"] == n), key=lambda p: p["epochs"])
            ax.plot([p["epochs"] for p in mine], [p[split]["code"] for p in mine], "o-",
                    label=f"{n} clips")  # fmt: skip
            ax.plot([p["epochs"] for p in mine], [p[split]["one_bit"] for p in mine], ":",
                    color=ax.lines[-1].get_color())  # fmt: skip
        ax.set_title(f"{split} (solid: whole code, dotted: within 1 bit)")
        ax.set_xlabel("epochs")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fused accuracy without nouns (%)")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True, help="code-first dataset with a heldout_codes split")
    p.add_argument("--out", required=True, help="folder for the runs, curve.json and curve.png")
    p.add_argument("--clips", default="100,200,400", help="training-set sizes")
    p.add_argument("--epochs", default="2,4,8", help="epochs at which each run is evaluated")
    p.add_argument("--variant", default="tiny")
    p.add_argument("--size", type=int, default=64)
    p.add_argument("--frames", type=int, default=32, help="frames per clip (the main job's)")
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    done_path = out / "curve.json"
    points = json.loads(done_path.read_text()) if done_path.exists() else []
    have = {(q["clips"], q["epochs"]) for q in points}
    for n in _ints(args.clips):
        for e in _ints(args.epochs):
            if (n, e) in have:
                continue
            run = out / f"clips{n}"
            train(
                TrainConfig(
                    data=args.data,
                    out=str(run),
                    variant=args.variant,
                    nouns="off",
                    epochs=e,
                    frames=args.frames,
                    size=args.size,
                    lr=args.lr,
                    lr_step=LR_STEP,
                    max_clips=n,
                    resume=True,
                    seed=args.seed,
                )
            )
            point = {"clips": n, "epochs": e}
            for split in SPLITS:
                result = evaluate(run, args.data, split=split)
                fused = result["table"]["Baseline"]["Fused"]
                point[split] = {
                    "clips": result["n_clips"],
                    "code": fused[ROW_NAMES[0]],
                    "one_bit": fused[ROW_NAMES[1]],
                    **{name: fused[name] for name in ROW_NAMES[2:]},
                }
            points.append(point)
            _save(done_path, points)
            print(_table([point]).splitlines()[-1], flush=True)
    table = _table(points)
    (out / "curve.md").write_text(table + "\n")
    _plot(points, out / "curve.png")
    print(table)
    print(f"wrote {out / 'curve.png'}")


if __name__ == "__main__":
    main()
