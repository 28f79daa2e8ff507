"""Whether a run's misses are clips whose labels sit near the labeller's thresholds.

    python bench/label_margins.py --run RUN --data DATASET [--splits test,heldout_codes]

For every clip of each split (as the run split them) it measures, from the clip's recorded
trajectory, how far the prismatic and revolute labels sit from another axis count
(``mcenv.labeller.axes_margin``: the smallest |log(extent / threshold)| over the principal
axes, in the labeller's own phase), predicts the clip with the run's fused baseline model, and
prints the component's accuracy per quartile of that margin. Misses that gather in the lowest
quartile are clips a reader could hardly tell from the neighbouring label; misses spread over
all quartiles (or gathered where the margin is large) are the model's own.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mcenv import labeller
from mcenv.dataset import episode_id, trajectory_path
from mcenv.taxonomy import COMPONENTS
from mcenv.trajectory import Trajectory
from predictor.evaluate import eval_clips, model_items, predict_dataset
from predictor.runs import load_run
from predictor.sources import DataSource, open_source

NEAR = float(np.log(1.25))
"""A label counts as near its threshold when an extent within 25% of it decides the count."""


def clip_margins(traj: Trajectory) -> dict[str, float]:
    """The prismatic and revolute margins of one recorded clip, from the labeller's evidence."""
    _, evidence = labeller.measure_code(traj)
    pris, rev = evidence["prismatic"], evidence["revolute"]
    return {
        "prismatic": labeller.axes_margin(
            np.array(pris["extents_m"]), pris["min_extent_m"], pris["min_fraction"]
        ),
        "revolute": labeller.axes_margin(
            np.array(rev["extents_rad"]), rev["min_extent_rad"], rev["min_fraction"]
        ),
    }


def measure(run: str, data: str, split: str) -> dict[str, dict]:
    """Per component: the margins' quartiles, the accuracy per quartile, the share near."""
    opened = open_source(DataSource(data))
    records = eval_clips(run, opened, split)
    model = load_run(run)["baseline"]
    p = predict_dataset(
        model, records, opened.root, desc=split, layout=opened.layout, source_fps=opened.source_fps
    )
    items = model_items(model, records)
    margins = [
        clip_margins(
            Trajectory.load(trajectory_path(opened.root, episode_id(r.video_id, r.camera)))
        )
        for r in items
    ]
    hit = p.by_stream["fused"] == p.true
    out = {}
    for name in ("prismatic", "revolute"):
        m = np.array([x[name] for x in margins])
        right = hit[:, COMPONENTS.index(name)]
        edges = [0.0, *np.quantile(m, [0.25, 0.5, 0.75]), np.inf]
        per_q = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            inside = (m >= lo) & (m < hi) if hi < np.inf else m >= lo
            per_q.append(100 * float(right[inside].mean()) if inside.any() else float("nan"))
        out[name] = {
            "clips": len(m),
            "quartiles": [float(q) for q in edges[1:4]],
            "accuracy_per_quartile": per_q,
            "accuracy": 100 * float(right.mean()),
            "near_percent": 100 * float((m < NEAR).mean()),
            "accuracy_near": 100 * float(right[m < NEAR].mean()) if (m < NEAR).any() else None,
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", required=True, help="a run folder from 'predictor train'")
    ap.add_argument("--data", required=True, help="the generated dataset folder it trained on")
    ap.add_argument("--splits", default="test,heldout_codes")
    args = ap.parse_args()
    print(f"{Path(args.run).name} on {args.data}; margin = min |log(extent / threshold)|")
    for split in args.splits.split(","):
        for name, r in measure(args.run, args.data, split).items():
            q = ", ".join(f"{v:.2f}" for v in r["quartiles"])
            acc = " / ".join(f"{v:.1f}" for v in r["accuracy_per_quartile"])
            near = "" if r["accuracy_near"] is None else f" (read right {r['accuracy_near']:.1f})"
            print(
                f"{split:>14} {name:<9} {r['clips']} clips: accuracy {r['accuracy']:.1f}, per "
                f"margin quartile {acc} (quartiles {q}); {r['near_percent']:.1f}% within "
                f"25% of a threshold{near}"
            )


if __name__ == "__main__":
    main()
