"""Whether the refit's L2 weights, chosen otherwise, would read codes never trained on better.

    python bench/refit_l2.py --run RUN --data DATASET [--l2 1e-4,1e-3,1e-2,1e-1,1]

``predictor refit`` chooses each component's L2 weight on the validation split, whose clips are
of the trained codes. This reads the run's backbone features once (train as the run split it,
val, test, heldout_codes), fits the fused heads at every weight (``predictor.refit.fit_logistic``
per visual stream, probabilities averaged) and prints each component's accuracy per split, and
the whole code under three rules: the refit's (the best val accuracy), a rule that could see
codes generalise without the held-out split (3-fold cross-validation on train with the folds
by code, so each fold's codes are unseen by its heads), and every single weight for all
components. Writes the figures as JSON where ``--out`` says.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mcenv.taxonomy import COMPONENTS, NUM_CLASSES
from predictor.evaluate import assign_run_splits, model_items
from predictor.refit import fused_fits, fused_probs, head_features
from predictor.runs import load_run
from predictor.sources import DataSource, open_source

SPLITS = ("train", "val", "test", "heldout_codes")
FOLDS = 3


def features(run: str, data: str) -> dict[str, tuple[dict[str, np.ndarray], np.ndarray, list]]:
    """Per split: (standardised features per stream, targets (N, 5), each row's code)."""
    model = load_run(run)["baseline"]
    opened = open_source(DataSource(data))
    trained = set(assign_run_splits(run, opened)["trained_uids"])
    raw = {}
    for split in SPLITS:
        records = [r for r in opened.split(split) if split != "train" or r.uid in trained]
        if records:
            x, y = head_features(model, records, opened, desc=split)
            raw[split] = (x, y, [str(r.motion_code) for r in model_items(model, records)])
    scale = {s: (v.mean(0), v.std(0) + 1e-6) for s, v in raw["train"][0].items()}
    return {
        k: ({s: (v - scale[s][0]) / scale[s][1] for s, v in x.items()}, y, codes)
        for k, (x, y, codes) in raw.items()
    }


def fused_argmax(x: dict, y: np.ndarray, rows: np.ndarray, to: dict, classes: int, l2: float):
    """Fit one head per stream on ``rows`` of ``x`` and return the fused argmax on ``to``."""
    return fused_probs(fused_fits(x, y, classes, l2, rows), to, slice(None)).argmax(1)


def sweep(feats: dict, l2s: list[float]) -> dict:
    """Accuracy (%) per component, weight and split (``code_cv``: the code-grouped folds), the
    predictions kept for the whole-code rules."""
    x, y, codes = feats["train"]
    uniq = sorted(set(codes))
    fold_of = dict(zip(uniq, np.random.default_rng(0).permutation(len(uniq)) % FOLDS, strict=True))
    folds = np.array([fold_of[c] for c in codes])
    rows = np.arange(len(y))
    acc, pred = {}, {}
    for c, classes in enumerate(NUM_CLASSES):
        for l2 in l2s:
            entry = {}
            for split in feats:
                if split == "train":
                    continue
                p = fused_argmax(x, y[:, c], rows, feats[split][0], classes, l2)
                pred[split, c, l2] = p
                entry[split] = 100 * float((p == feats[split][1][:, c]).mean())
            oof = np.zeros(len(y), int)
            for k in range(FOLDS):
                held = {s: v[folds == k] for s, v in x.items()}
                oof[folds == k] = fused_argmax(x, y[:, c], rows[folds != k], held, classes, l2)
            entry["code_cv"] = 100 * float((oof == y[:, c]).mean())
            acc[COMPONENTS[c], l2] = entry
    return {"acc": acc, "pred": pred}


def rules(feats: dict, result: dict, l2s: list[float]) -> dict[str, dict]:
    """Whole code (%) per split under the refit's rule, the code-grouped rule, each weight."""
    acc, pred = result["acc"], result["pred"]
    picks = {
        rule: [max(l2s, key=lambda w, n=n: (acc[n, w][key], w)) for n in COMPONENTS]
        for rule, key in (("val (the refit's)", "val"), ("code-grouped CV on train", "code_cv"))
        if all(key in acc[n, l2s[0]] for n in COMPONENTS)
    }
    picks.update({f"L2 {w:g} for all": [w] * len(COMPONENTS) for w in l2s})
    out = {}
    for rule, pick in picks.items():
        out[rule] = {"l2": pick}
        for split in (s for s in feats if s != "train"):
            p = np.stack([pred[split, c, w] for c, w in enumerate(pick)], 1)
            out[rule][split] = 100 * float((p == feats[split][1]).all(1).mean())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", required=True, help="a run folder from 'predictor train'")
    ap.add_argument("--data", required=True, help="the generated dataset folder it trained on")
    ap.add_argument("--l2", default="1e-4,1e-3,1e-2,1e-1,1", help="the weights to try")
    ap.add_argument("--out", help="write the figures here as JSON")
    args = ap.parse_args()
    l2s = [float(v) for v in args.l2.split(",")]
    feats = features(args.run, args.data)
    result = sweep(feats, l2s)
    print(f"{Path(args.run).name}: fused accuracy per component, L2 weight and split (%)")
    for (name, w), entry in result["acc"].items():
        shown = ", ".join(f"{k} {v:.1f}" for k, v in entry.items())
        print(f"  {name:<11} L2 {w:<6g} {shown}")
    whole = rules(feats, result, l2s)
    print("whole code (%) by the rule that chose the weights:")
    for rule, r in whole.items():
        shown = ", ".join(f"{k} {v:.1f}" for k, v in r.items() if k != "l2")
        print(f"  {rule:<26} {shown}  (L2 {', '.join(f'{w:g}' for w in r['l2'])})")
    if args.out:
        acc = {f"{n} {w:g}": e for (n, w), e in result["acc"].items()}
        Path(args.out).write_text(json.dumps({"accuracy": acc, "whole_code": whole}, indent=1))


if __name__ == "__main__":
    main()
