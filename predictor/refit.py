"""Refit a trained run's heads on plain clips: the second stage after augmented training.

The heads are linear, so on fixed features refitting them is convex: each visual stream's five
heads become L2-regularised multinomial logistic regressions on what they read (the backbone's
pooled features, and the nouns for a nouns model) for the run's own training clips, read
unaugmented as evaluation reads them. The L2 weight is chosen per component on the validation
split by the fused accuracy (by 3-fold cross-validation on the training clips where a dataset
has no val clips, as a small one may not). An augmented run's heads were fitted on augmented
clips and are scored on plain ones; the refit moves only the heads (backbones, the auxiliary and
nouns-only heads stay as trained) and writes a new run beside the old.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader

from mcenv.taxonomy import COMPONENTS, NUM_CLASSES
from predictor.evaluate import assign_run_splits, model_inputs, run_sources
from predictor.metrics import code_metrics
from predictor.model import head_inputs, probabilities
from predictor.runs import CHECKPOINT, MODEL_DIRS, LoadedModel, load_run
from predictor.sources import DataSource, OpenSource, open_source, source_names
from predictor.train import save_atomic

L2_WEIGHTS: tuple[float, ...] = (1e-4, 1e-3, 1e-2, 1e-1)
"""L2 weights tried per component (on standardised features); validation picks one."""

REPORT = "refit.json"
"""What the refit measured, written into the new run last (a run with it is finished)."""

CV_FOLDS = 3
"""Folds of the cross-validation on train that chooses the L2 weights when there is no val."""

RUN_FILES = ("config.json", "splits.json")
"""The run's records the refit run keeps as they are (what it trained on and how)."""


def fit_logistic(
    x: np.ndarray,
    y: np.ndarray,
    classes: int,
    l2: float,
    alike: np.ndarray | None = None,
    mu: float = 0.0,
) -> torch.Tensor:
    """Weights (D + 1, classes), the bias last, of a multinomial logistic regression with an
    L2 penalty on the weights, L-BFGS to convergence (float64: deterministic). ``alike`` (P, D)
    adds ``mu`` times the mean squared logit change along each of its rows: differences of
    features the head should read alike (``bench/pair_readout.py``)."""
    xb = torch.tensor(np.hstack([x, np.ones((len(x), 1))]), dtype=torch.float64)
    yt = torch.as_tensor(y, dtype=torch.long)
    d = torch.tensor(alike, dtype=torch.float64) if alike is not None and mu else None
    w = torch.zeros(xb.shape[1], classes, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([w], max_iter=300, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        opt.zero_grad()
        loss = torch.nn.functional.cross_entropy(xb @ w, yt) + l2 * (w[:-1] ** 2).sum()
        if d is not None and len(d):
            loss = loss + mu * ((d @ w[:-1]) ** 2).sum(1).mean()
        loss.backward()
        return loss

    opt.step(closure)
    return w.detach()


def logistic_probs(w: torch.Tensor, x: np.ndarray) -> np.ndarray:
    """(N, classes) class probabilities of :func:`fit_logistic`'s weights on ``x``."""
    xb = torch.tensor(np.hstack([x, np.ones((len(x), 1))]), dtype=torch.float64)
    return torch.softmax(xb @ w, dim=1).numpy()


@torch.no_grad()
def head_features(
    model: LoadedModel,
    records: Sequence,
    opened: OpenSource,
    batch_size: int = 8,
    desc: str = "features",
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """(per visual stream the heads' inputs (N, D), the targets (N, 5)) for ``records`` of the
    open source ``opened``, one row per prediction the model makes (views grouped)."""
    from tqdm import tqdm

    data = model_inputs(model, records, opened.root, opened.layout, opened.source_fps)
    model.net.eval()
    feats: dict[str, list[np.ndarray]] = {}
    targets = []
    for batch in tqdm(DataLoader(data, batch_size=batch_size), desc=desc, leave=False):
        inputs = {k: v for k, v in batch.items() if isinstance(v, torch.Tensor)}
        targets.append(inputs.pop("target").numpy())
        for stream, x in head_inputs(model.net, inputs).items():
            feats.setdefault(stream, []).append(x.double().numpy())
    return {s: np.concatenate(v) for s, v in feats.items()}, np.concatenate(targets)


def _own_fused_probs(model: LoadedModel, x: dict[str, np.ndarray]) -> list[np.ndarray]:
    """The run's own heads on the features ``x`` (per stream), fused: per component (N, classes)."""
    xt = {s: torch.tensor(v, dtype=torch.float32) for s, v in x.items()}
    with torch.no_grad():
        logits = {s: [h(xt[s]) for h in model.net.heads_of(s)] for s in xt}
    return [p.double().numpy() for p in probabilities(logits)["fused"]]


def _accuracy(probs: Sequence[np.ndarray], y: np.ndarray) -> dict[str, float]:
    """The paper's rows (``metrics.code_metrics``, %) of per-component probabilities' argmax."""
    pred = np.stack([p.argmax(1) for p in probs], 1)
    return {k: round(v, 2) for k, v in code_metrics(pred, y).items()}


def _fold_of(n: int, folds: int) -> np.ndarray:
    """Each of ``n`` rows' fold (0..folds-1), a fixed shuffle: the same rows, the same folds."""
    return np.random.default_rng(0).permutation(n) % folds


def fused_fits(
    z: dict[str, np.ndarray],
    y: np.ndarray,
    classes: int,
    l2: float,
    rows: np.ndarray,
    alike: dict[str, np.ndarray] | None = None,
    mu: float = 0.0,
) -> dict[str, torch.Tensor]:
    """One :func:`fit_logistic` head per visual stream of ``z``, fitted on ``rows``."""
    return {
        s: fit_logistic(x[rows], y[rows], classes, l2, alike[s] if alike else None, mu)
        for s, x in z.items()
    }


def fused_probs(fits: dict[str, torch.Tensor], z: dict[str, np.ndarray], rows) -> np.ndarray:
    """The streams' heads on ``rows`` of ``z``, fused as the model fuses them (probabilities
    averaged)."""
    return np.mean([logistic_probs(w, z[s][rows]) for s, w in fits.items()], axis=0)


def fit_heads(
    train: dict[str, np.ndarray],
    y_train: np.ndarray,
    val: dict[str, np.ndarray],
    y_val: np.ndarray,
    l2_weights: Sequence[float] = L2_WEIGHTS,
    pairs: np.ndarray | None = None,
    mu: float = 0.0,
) -> tuple[dict[str, list[tuple[np.ndarray, np.ndarray]]], list[float], list[np.ndarray]]:
    """Per stream and component the refitted head as (weight (classes, D), bias (classes,)) on
    the raw features; the L2 weight each component took (the best fused validation accuracy,
    the larger weight on a tie); and the fused validation probabilities per component. With no
    val rows the weights are chosen by :data:`CV_FOLDS`-fold cross-validation on train, and the
    probabilities returned are train's out-of-fold ones. ``pairs`` (P, 3) rows (a, b, changed
    component) of train add ``mu`` times a penalty on each other head's logit change from a to
    b (``fit_logistic``'s ``alike``; ``bench/pair_readout.py``)."""
    n = len(y_train)
    cv = len(y_val) == 0
    if cv and n < 2:
        raise ValueError(f"choosing the L2 weight needs val rows or 2 or more train rows, got {n}")
    folds = _fold_of(n, min(CV_FOLDS, n))
    every = np.arange(n)
    scale = {s: (x.mean(0), x.std(0) + 1e-6) for s, x in train.items()}
    z_train = {s: (x - scale[s][0]) / scale[s][1] for s, x in train.items()}
    z_val = {s: (x - scale[s][0]) / scale[s][1] for s, x in val.items()}
    heads: dict[str, list] = {s: [] for s in train}
    chosen, fused_val = [], []
    for c, classes in enumerate(NUM_CLASSES):
        alike = None
        if pairs is not None and mu:
            others = pairs[pairs[:, 2] != c]
            alike = {s: x[others[:, 0]] - x[others[:, 1]] for s, x in z_train.items()}
        best = None
        for l2 in sorted(l2_weights, reverse=True):
            if cv:
                fused = np.zeros((n, classes))
                for k in np.unique(folds):
                    fits = fused_fits(
                        z_train, y_train[:, c], classes, l2, every[folds != k], alike, mu
                    )
                    fused[folds == k] = fused_probs(fits, z_train, every[folds == k])
                acc = float((fused.argmax(1) == y_train[:, c]).mean())
            else:
                fits = fused_fits(z_train, y_train[:, c], classes, l2, every, alike, mu)
                fused = fused_probs(fits, z_val, slice(None))
                acc = float((fused.argmax(1) == y_val[:, c]).mean())
            if best is None or acc > best[0]:
                best = (acc, l2, fits, fused)
        _, l2, fits, fused = best
        if cv:
            fits = fused_fits(z_train, y_train[:, c], classes, l2, every, alike, mu)
        chosen.append(l2)
        fused_val.append(fused)
        for s, w in fits.items():
            mean, sd = scale[s]
            wn = w.numpy()
            weight = (wn[:-1] / sd[:, None]).T
            bias = wn[-1] - (mean / sd) @ wn[:-1]
            heads[s].append((weight, bias))
    return heads, chosen, fused_val


def checkpoint_digests(run: str | Path) -> dict[str, str]:
    """Each model's checkpoint in ``run`` as a SHA-256: what a refit was made from."""
    run = Path(run)
    return {
        d: hashlib.sha256((run / d / CHECKPOINT).read_bytes()).hexdigest()
        for d in MODEL_DIRS
        if (run / d / CHECKPOINT).exists()
    }


def report_lines(report: dict, brief: bool = False) -> list[str]:
    """``refit_run``'s report for a person: per model its items, L2 weights and fused accuracy
    before and after (whole code, within one bit, each component); ``brief`` one line per model
    with the whole code alone, as the main job prints it."""
    lines = []
    for name, m in report["models"].items():
        rows = [w for w in ("val_before", "val_after", "cv_after") if w in m]
        if brief:
            key = next(iter(m[rows[0]]))
            if "cv_after" in m:
                shown = f"no val clips, train cross-validated {key} {m['cv_after'][key]:.1f}"
            else:
                shown = f"val {key} {m['val_before'][key]:.1f} -> {m['val_after'][key]:.1f}"
            lines.append(f"  {name}: {shown} (fused)")
            continue
        l2s = ", ".join(f"{c} {v:g}" for c, v in m["l2"].items())
        lines.append(f"{name}: {m['train_items']} train items, L2 {l2s}")
        if "cv_after" in m:
            lines.append(f"  no val clips: L2 chosen by {report['l2_chosen_on']}")
        for when in rows:
            whole, one_off, *parts = m[when].values()
            shown = "/".join(f"{v:.1f}" for v in parts)
            items = m["train_items"] if when == "cv_after" else m["val_items"]
            what = when.replace("_", " ")
            lines.append(f"  {what} (fused, {items} items): {whole:.1f} ({one_off:.1f}); {shown}")
    return lines


def refit_run(
    run: str | Path,
    out: str | Path,
    sources: Sequence[DataSource] | None = None,
    l2_weights: Sequence[float] = L2_WEIGHTS,
    batch_size: int = 8,
) -> dict:
    """Refit every model of ``run`` (baseline and/or nouns) on its own training clips from
    ``sources`` (the run's when None) and write the new run under ``out``; return what was
    measured per model (clips, L2 per component, fused validation accuracy before and after)."""
    run, out = Path(run), Path(out)
    if out.resolve() == run.resolve():
        raise ValueError(f"{out}: the refit run needs its own folder (--out), not the run's")
    if any((out / d / CHECKPOINT).exists() for d in MODEL_DIRS):
        raise ValueError(f"{out}: already holds a run; give a new --out")
    if not l2_weights or min(l2_weights) < 0:
        raise ValueError(f"l2 weights must be >= 0, got {list(l2_weights)}")
    if run.is_file() or (run / CHECKPOINT).exists():
        raise ValueError(f"{run}: give the run folder (with splits.json), not one checkpoint")
    models = load_run(run)
    named = list(zip(source_names(sources), sources, strict=True)) if sources else run_sources(run)
    opened = [open_source(s, n) for n, s in named]
    split = str(next(iter(models.values())).config.get("split", "train"))  # --split it trained on
    plan = []
    for o in opened:
        entry = assign_run_splits(run, o)
        if entry is None:
            raise ValueError(f"{run}: splits.json has no entry for {o.csv}: not a source it saw")
        trained = set(entry["trained_uids"])
        val = o.split("val") if split != "val" else []
        plan.append((o, [r for r in o.split(split) if r.uid in trained], val))
    if not any(train for _, train, _ in plan):
        raise ValueError(
            f"{run}: none of the clips its splits.json says it trained on are in its sources"
        )
    has_val = any(val for _, _, val in plan)
    report: dict = {
        "from": str(run),
        "checkpoints": checkpoint_digests(run),
        "l2_weights": list(l2_weights),
        "l2_chosen_on": "val" if has_val else f"{CV_FOLDS}-fold cross-validation on train",
        "models": {},
    }
    out.mkdir(parents=True, exist_ok=True)
    for name, model in models.items():
        parts = {"train": [], "val": []}
        for o, train_records, val_records in plan:
            for split, records in (("train", train_records), ("val", val_records)):
                if records:
                    parts[split].append(
                        head_features(model, records, o, batch_size, f"{name} {o.name} {split}")
                    )
        streams = parts["train"][0][0]
        none = {s: np.zeros((0, v.shape[1])) for s, v in streams.items()}
        x = {k: {s: np.concatenate([none[s]] + [f[s] for f, _ in got]) for s in streams}
             for k, got in parts.items()}  # fmt: skip
        none_y = np.zeros((0, len(COMPONENTS)), np.int64)
        y = {k: np.concatenate([none_y] + [t for _, t in got]) for k, got in parts.items()}
        before = _own_fused_probs(model, x["val"]) if has_val else None
        heads, chosen, after = fit_heads(x["train"], y["train"], x["val"], y["val"], l2_weights)
        with torch.no_grad():
            for s, per_component in heads.items():
                for head, (weight, bias) in zip(model.net.heads_of(s), per_component, strict=True):
                    head.weight.copy_(torch.as_tensor(weight))
                    head.bias.copy_(torch.as_tensor(bias))
        state = torch.load(run / name / CHECKPOINT, map_location="cpu", weights_only=False)
        state["model"] = model.net.state_dict()
        entry = {
            "train_items": int(len(y["train"])),
            "val_items": int(len(y["val"])),
            "l2": dict(zip(COMPONENTS, chosen, strict=True)),
        }
        if has_val:
            entry["val_before"] = _accuracy(before, y["val"])
            entry["val_after"] = _accuracy(after, y["val"])
        else:
            entry["cv_after"] = _accuracy(after, y["train"])
        state["refit"] = {"from": str(run), **entry}
        (out / name).mkdir(parents=True, exist_ok=True)
        save_atomic(state, out / name / CHECKPOINT)
        report["models"][name] = entry
    for f in RUN_FILES:
        if (run / f).exists():
            shutil.copyfile(run / f, out / f)
    (out / REPORT).write_text(json.dumps(report, indent=1))
    return report
