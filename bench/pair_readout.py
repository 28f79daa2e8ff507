"""Heads refitted to read a context's pair alike: does a readout that ignores what the other
components change read codes the run never trained on?

    python bench/pair_readout.py --run RUN --data DATASET [--mu 0,1,10,100] [--out DIR]

On a dataset made with ``mcenv generate --contrast 2`` each training context is rendered under
two codes one component apart. The run's fixed features of every split are read as the refit
reads them (``predictor.refit.head_features``); each component's head is refitted per stream as
``predictor refit`` does (L2 logistic regression on standardised features, streams averaged,
the L2 weight chosen on val) with a penalty ``mu`` on how far its logits move between the two
clips of each training pair whose changed component is another one. ``mu`` 0 is the refit
itself; a row per ``mu``, and the row val chooses among them. Scores are never used to choose.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from mcenv.taxonomy import COMPONENTS, NUM_CLASSES
from predictor.evaluate import assign_run_splits, run_sources
from predictor.metrics import code_metrics
from predictor.refit import fit_heads, head_features
from predictor.runs import load_run
from predictor.sources import DataSource, open_source

SPLITS = ("train", "val", "test", "heldout_codes", "heldout_views")


def training_pairs(seeds: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(P, 3) rows (a, b, changed component) of the train clips that share an episode seed and
    whose codes differ in one component."""
    by_seed: dict[int, list[int]] = {}
    for i, s in enumerate(seeds):
        by_seed.setdefault(int(s), []).append(i)
    rows = []
    for members in by_seed.values():
        for k, a in enumerate(members):
            for b in members[k + 1 :]:
                changed = np.flatnonzero(y[a] != y[b])
                if len(changed) == 1:
                    rows.append((a, b, int(changed[0])))
    return np.array(rows, dtype=np.int64).reshape(-1, 3)


def read(run: str, data: str) -> dict[str, dict]:
    """Per split the run's head features per stream, the targets and the episode seeds."""
    model = load_run(run)["baseline"]
    sources = [("", DataSource(data))] if data else run_sources(run)
    ((name, source),) = sources
    opened = open_source(source, name)
    assign_run_splits(run, opened)
    out = {}
    for split in SPLITS:
        records = opened.split(split)
        if records:
            x, y = head_features(model, records, opened, desc=split)
            out[split] = {"x": x, "y": y, "seed": np.array([r.seed for r in records])}
    return out


def refit(feats: dict[str, dict], pairs: np.ndarray, mu: float) -> tuple[dict, list]:
    """Each split's predictions (N, 5) of heads refitted (``predictor.refit.fit_heads``) with
    pair penalty ``mu``; the L2 weight and val accuracy each component took."""
    train, val = feats["train"], feats["val"]
    heads, l2s, fused_val = fit_heads(
        train["x"], train["y"], val["x"], val["y"], pairs=pairs, mu=mu
    )
    chosen = [
        (l2, float((p.argmax(1) == val["y"][:, c]).mean()))
        for c, (l2, p) in enumerate(zip(l2s, fused_val, strict=True))
    ]
    preds = {}
    for k, f in feats.items():
        per_component = []
        for c in range(len(NUM_CLASSES)):
            probs = []
            for s, x in f["x"].items():
                weight, bias = heads[s][c]
                logits = torch.as_tensor(x @ weight.T + bias)
                probs.append(torch.softmax(logits, 1).numpy())
            per_component.append(np.mean(probs, 0).argmax(1))
        preds[k] = np.stack(per_component, 1)
    return preds, chosen


def cell(pred: np.ndarray, y: np.ndarray) -> str:
    whole, one_off, *parts = code_metrics(pred, y).values()
    return f"{whole:.1f} ({one_off:.1f}); " + "/".join(f"{v:.0f}" for v in parts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--run", required=True, help="a predictor run folder (its baseline model)")
    ap.add_argument("--data", default="", help="its dataset (default: the run's own source)")
    ap.add_argument("--mu", default="0,1,10,100", help="pair penalties to refit with")
    ap.add_argument("--out", default="", help="folder to write pair_readout.md in")
    args = ap.parse_args()
    feats = read(args.run, args.data)
    if "val" not in feats:
        raise SystemExit(f"{args.run}: its dataset has no val clips to choose the L2 weight on")
    pairs = training_pairs(feats["train"]["seed"], feats["train"]["y"])
    if len(pairs) == 0:
        raise SystemExit("no training pairs: make the dataset with mcenv generate --contrast 2")
    counts = np.bincount(pairs[:, 2], minlength=len(COMPONENTS))
    shown = [k for k in SPLITS if k in feats]
    lines = [
        f"Heads refitted on {args.run} with a pair penalty ({len(pairs)} training pairs; "
        "changed: " + ", ".join(f"{c} {n}" for c, n in zip(COMPONENTS, counts, strict=True)) + "); "
        "whole code (within one bit); " + "/".join(COMPONENTS) + " in %",
        "",
        "| mu | val accuracy per component | " + " | ".join(shown) + " |",
        "|---" * (len(shown) + 2) + "|",
    ]
    best_mu, best_val = None, -1.0
    for mu in (float(m) for m in args.mu.split(",")):
        preds, chosen = refit(feats, pairs, mu)
        val = float(np.mean([a for _, a in chosen]))
        if val > best_val:
            best_mu, best_val = mu, val
        accs = "/".join(f"{100 * a:.0f}" for _, a in chosen)
        cells = " | ".join(cell(preds[k], feats[k]["y"]) for k in shown)
        lines.append(f"| {mu:g} | {accs} | {cells} |")
        print(lines[-1], flush=True)
    lines += ["", f"val (mean component accuracy) chooses mu {best_mu:g}"]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        Path(args.out).mkdir(parents=True, exist_ok=True)
        (Path(args.out) / "pair_readout.md").write_text(text)


if __name__ == "__main__":
    main()
