"""Main-job outputs side by side: for each ``mcenv main`` folder, the fused whole code (within
one bit) of every split its ``results/summary.json`` holds, with its clips, seed, epochs and wall
time; prints a markdown table (components after ``;`` with ``--components``) and draws whole
code against training clips (a colour per split, a line style per seed), so a learning curve
over recipes run with the same command reads at a glance.

    .venv/bin/python bench/compare_main.py out/main out/main2000 out/main3000 \\
        [--plot compare.png] [--components] [--trained-heads]

``--trained-heads`` reads the rows of the heads before the refit (``trained_heads`` in the
summary of a refitted job; a job run with ``--no-refit`` has only those).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from predictor.metrics import ROW_NAMES

SPLITS = ("test", "heldout_codes", "heldout_views", "fresh_demos")
"""The main job's rows, in the order the README gives them."""


def read_summary(out: Path) -> dict:
    """The job's ``results/summary.json``; a folder without one is named in the error."""
    path = out / "results" / "summary.json"
    if not path.exists():
        raise SystemExit(f"{out}: no results/summary.json (has `mcenv main --out {out}` finished?)")
    return json.loads(path.read_text())


def fused(row: dict) -> dict[str, float]:
    """The fused stream's figures of a split's row (the one model the main job trains)."""
    (model,) = row["table"].values()
    return model["Fused"]


def cell(row: dict | None, components: bool) -> str:
    if row is None:
        return ""
    f = fused(row)
    text = f"{f[ROW_NAMES[0]]:.1f} ({f[ROW_NAMES[1]]:.1f})"
    if components:
        text += "; " + "/".join(f"{f[n]:.1f}" for n in ROW_NAMES[2:])
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("outs", nargs="+", type=Path, help="mcenv main --out folders")
    ap.add_argument("--plot", type=Path, default=None, help="write the curve here (.png)")
    ap.add_argument("--components", action="store_true", help="add the five components")
    ap.add_argument(
        "--trained-heads", action="store_true", help="the heads before the refit, where refitted"
    )
    args = ap.parse_args()

    runs = [(out, read_summary(out)) for out in args.outs]
    if args.trained_heads:
        runs = [(out, {**s, **(s.get("trained_heads") or {})}) for out, s in runs]
    head = ["job", "clips", "contrast", "seed", "epochs", "heads", "wall s", *SPLITS]
    head.append("views / test")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for out, s in runs:
        c = s["config"]
        whole = {split: fused(s[split])[ROW_NAMES[0]] for split in SPLITS if split in s}
        ratio = ""
        if "heldout_views" in whole and whole.get("test"):
            ratio = f"{whole['heldout_views'] / whole['test']:.2f}x"
        cells = [out.name, str(c["clips"]), str(c.get("contrast", 1)), str(c["seed"])]
        cells.append(str(c["epochs"]))
        heads = "refitted" if s.get("refit") and not args.trained_heads else "trained"
        cells += [heads, f"{s['seconds']:.0f}"]
        cells += [cell(s.get(split), args.components) for split in SPLITS] + [ratio]
        print("| " + " | ".join(cells) + " |")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        seeds = sorted({s["config"]["seed"] for _, s in runs})
        styles = ("-", "--", ":", "-.")
        for colour, split in enumerate(SPLITS):
            for k, seed in enumerate(seeds):
                points = sorted(
                    (s["config"]["clips"], fused(s[split])[ROW_NAMES[0]])
                    for _, s in runs
                    if s["config"]["seed"] == seed and split in s
                )
                if points:
                    xs, ys = zip(*points, strict=True)
                    ax.plot(xs, ys, marker="o", color=f"C{colour}", ls=styles[k % len(styles)],
                            label=f"{split}, seed {seed}")  # fmt: skip
        ax.set_xlabel("clips generated")
        ax.set_ylabel("whole code, fused (%)")
        ax.set_ylim(0, 100)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"written: {args.plot}")


if __name__ == "__main__":
    main()
