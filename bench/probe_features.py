"""Linear probes on a trained run's backbone features: which endpoint and pooling carries the
motion code to codes the run never trained on.

    python bench/probe_features.py --run RUN --data DATASET [--out DIR] \\
        [--endpoints Mixed_3c,Mixed_4f,Mixed_5c] [--probes flow:Mixed_5c:mean,...]

For every clip of the dataset's ``train``, ``test`` and ``heldout_codes`` splits (as the run
split them) it reads the clip as the run's model does, takes each stream's map at each endpoint
(the run's trained backbone and a freshly initialised one of the same spec, ``fresh:``) pooled
over time and space (``mean``, ``std``, ``max``; ``time``: the mean over space per time step),
and a crude tracker from the flow alone (``track``: the flow-weighted centroid per frame, its
path's spread and principal extents). One multinomial logistic regression per motion-code
component is fitted on the train clips (features standardised on them, the L2 weight chosen
among four by accuracy on the test split) and scored on the held-out codes: the probe never
sees a held-out clip before it is scored. The run's own heads read Mixed_5c's mean.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader
from tqdm import tqdm

from mcenv.taxonomy import COMPONENTS, NUM_CLASSES
from predictor.evaluate import assign_run_splits, model_dataset
from predictor.model import MotionCodeNet
from predictor.refit import L2_WEIGHTS, fit_logistic, logistic_probs
from predictor.runs import load_run
from predictor.sources import DataSource, open_source

SPLITS = ("train", "test", "heldout_codes")
POOLS = ("mean", "std", "max", "time")
DEFAULT_PROBES = (
    "flow:Mixed_5c:mean",
    "flow:Mixed_5c:mean+flow:Mixed_5c:std",
    "flow:Mixed_5c:mean+flow:Mixed_5c:max",
    "flow:Mixed_5c:time",
    "track",
    "rgb:Mixed_5c:mean+flow:Mixed_5c:mean",
    "rgb:Mixed_5c:mean+rgb:Mixed_5c:std+flow:Mixed_5c:mean+flow:Mixed_5c:std",
    "flow:Mixed_3c:mean",
    "flow:Mixed_4b:mean",
    "flow:Mixed_4f:mean",
    "rgb:Mixed_4f:mean+flow:Mixed_4f:mean",
    "rgb:Mixed_4f:mean+flow:Mixed_4f:mean+rgb:Mixed_5c:mean+flow:Mixed_5c:mean",
    "fresh:flow:Mixed_4f:mean",
    "fresh:rgb:Mixed_5c:mean+fresh:flow:Mixed_5c:mean",
)


def pooled(fmap: torch.Tensor) -> dict[str, np.ndarray]:
    """A (B, C, T, H, W) map's per-clip statistics: mean, std and max over time and space, and
    the mean over space per time step (B, C * T)."""
    return {
        "mean": fmap.mean((2, 3, 4)).numpy(),
        "std": fmap.std((2, 3, 4)).numpy(),
        "max": fmap.amax((2, 3, 4)).numpy(),
        "time": fmap.mean((3, 4)).flatten(1).numpy(),
    }


def flow_track(flow: torch.Tensor) -> np.ndarray:
    """A tracker that sees only the flow (B, 2, T, H, W): per frame the flow-magnitude-weighted
    centroid and mean flow; per clip the spread, principal extents and ratio of the centroid's
    path, the velocities and their running sum, with the per-frame energy and velocities."""
    _, _, t, h, w = flow.shape
    u, v = flow[:, 0], flow[:, 1]
    mag = (u**2 + v**2).sqrt()
    weights = mag / mag.sum((2, 3), keepdim=True).clamp_min(1e-6)
    ys = torch.linspace(-1, 1, h)[None, None, :, None]
    xs = torch.linspace(-1, 1, w)[None, None, None, :]
    centroid = torch.stack([(weights * xs).sum((2, 3)), (weights * ys).sum((2, 3))], -1)
    velocity = torch.stack([(weights * u).sum((2, 3)), (weights * v).sum((2, 3))], -1)
    rows = []
    for pos, vel, energy in zip(centroid, velocity, mag.mean((2, 3)), strict=True):
        parts = []
        path = vel.cumsum(0)
        for z in (pos, vel, path):
            zc = z - z.mean(0)
            extents = torch.linalg.eigvalsh(zc.T @ zc / t).clamp_min(0).sqrt()
            ratio = (extents[0] / extents[1].clamp_min(1e-6))[None]
            parts += [extents, ratio, z.std(0), z.abs().mean(0)]
        parts += [energy, (path - path.mean(0)).flatten(), vel.flatten()]
        rows.append(torch.cat(parts).numpy())
    return np.stack(rows)


@torch.no_grad()
def extract(run: str, data: str, endpoints: tuple[str, ...]) -> dict[str, dict[str, np.ndarray]]:
    """Per split: ``target`` (N, 5), ``track`` and each ``[fresh:]stream:endpoint:pool``."""
    model = load_run(run)["baseline"]
    torch.manual_seed(0)
    fresh = MotionCodeNet(model.spec).eval()
    model.net.eval()
    opened = open_source(DataSource(data))
    assign_run_splits(run, opened)
    out = {}
    for split in SPLITS:
        records = opened.split(split)
        if not records:
            raise SystemExit(f"{data}: no clips in split {split!r}; probes need all of {SPLITS}")
        ds = model_dataset(model, records, opened.root, opened.layout, opened.source_fps)
        got: dict[str, list[np.ndarray]] = {}
        for batch in tqdm(DataLoader(ds, batch_size=8), desc=split):
            got.setdefault("target", []).append(batch["target"].numpy())
            if "flow" in batch:
                got.setdefault("track", []).append(flow_track(batch["flow"]))
            for stream in model.spec.streams:
                for tag, net in (("", model.net), ("fresh:", fresh)):
                    backbone = net.streams[stream].backbone
                    for endpoint in endpoints:
                        fmap = backbone.feature_map(batch[stream], endpoint)
                        for pool, value in pooled(fmap).items():
                            got.setdefault(f"{tag}{stream}:{endpoint}:{pool}", []).append(value)
        out[split] = {k: np.concatenate(v) for k, v in got.items()}
    return out


def predict(w: torch.Tensor, x: np.ndarray) -> np.ndarray:
    return logistic_probs(w, x).argmax(1)


def probe(feats: dict[str, dict[str, np.ndarray]], keys: list[str]) -> dict[str, np.ndarray]:
    """Predicted components (N, 5) per scored split for the features ``keys`` side by side."""
    x = {s: np.hstack([feats[s][k].reshape(len(feats[s][k]), -1) for k in keys]) for s in SPLITS}
    mu, sd = x["train"].mean(0), x["train"].std(0) + 1e-6
    x = {s: (v - mu) / sd for s, v in x.items()}
    preds: dict[str, list[np.ndarray]] = {"test": [], "heldout_codes": []}
    for c, classes in enumerate(NUM_CLASSES):
        fits = [fit_logistic(x["train"], feats["train"]["target"][:, c], classes, l2)
                for l2 in L2_WEIGHTS]  # fmt: skip
        scores = [(predict(w, x["test"]) == feats["test"]["target"][:, c]).mean() for w in fits]
        best = fits[int(np.argmax(scores))]
        for split in preds:
            preds[split].append(predict(best, x[split]))
    return {s: np.stack(p, 1) for s, p in preds.items()}


def row(pred: np.ndarray, true: np.ndarray) -> str:
    """Whole code, then each component's accuracy, in %."""
    hit = pred == true
    return f"{hit.all(1).mean() * 100:.1f}; " + "/".join(f"{a * 100:.0f}" for a in hit.mean(0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--run", required=True, help="a predictor run folder (its baseline model)")
    ap.add_argument("--data", required=True, help="the generated dataset the run trained on")
    ap.add_argument("--out", default="", help="folder to write probes.md in")
    ap.add_argument("--endpoints", default="Mixed_3c,Mixed_4b,Mixed_4f,Mixed_5c")
    ap.add_argument("--probes", default=",".join(DEFAULT_PROBES))
    args = ap.parse_args()
    feats = extract(args.run, args.data, tuple(args.endpoints.split(",")))
    names = ", ".join(COMPONENTS)
    lines = [
        f"Linear probes on {args.run} ({len(feats['train']['target'])} train clips; whole code; "
        f"{names} in %)",
        "",
        f"| features | test ({len(feats['test']['target'])}) "
        f"| held-out codes ({len(feats['heldout_codes']['target'])}) |",
        "|---|---|---|",
    ]
    for spec in args.probes.split(","):
        keys = spec.split("+")
        missing = [k for k in keys if k not in feats["train"]]
        if missing:
            raise SystemExit(f"no feature {missing[0]!r}; have {sorted(feats['train'])}")
        preds = probe(feats, keys)
        cells = [row(preds[s], feats[s]["target"]) for s in ("test", "heldout_codes")]
        lines.append(f"| {spec} | {cells[0]} | {cells[1]} |")
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "probes.md").write_text(text)


if __name__ == "__main__":
    main()
