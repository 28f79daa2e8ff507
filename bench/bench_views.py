"""How large the hand is in each view: the fraction of pixels showing the hand (MuJoCo's
segmentation render) at the first frame of every task, over a few seeds, per view.

The ego views aim at the hand and the passive object; this says how much of the frame the hand
fills from the train range, the held-out range and the scene's far cameras, and whether any
view loses it. Prints a markdown table.

    .venv/bin/python bench/bench_views.py [--seeds 3] [--size 64] [--views ego,third]
"""

from __future__ import annotations

import argparse

import numpy as np

from mcenv.env import MotionCodeKitchenEnv  # sets MUJOCO_GL before mujoco's import
from mcenv.tasks import TASKS

HAND_BODIES = ("hand", "finger_l", "finger_r")


def hand_fraction(env: MotionCodeKitchenEnv, view: str) -> float:
    """Fraction of the view's pixels whose geom belongs to the hand or its fingers."""
    import mujoco

    renderer = env.update_scene_for(view)
    renderer.enable_segmentation_rendering()
    try:
        seg = renderer.render()
    finally:
        renderer.disable_segmentation_rendering()
    m = env.model
    geom = (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (seg[..., 0] >= 0)
    bodies = m.geom_bodyid[np.where(geom, seg[..., 0], 0)]
    hand = np.isin(bodies, [m.body(n).id for n in HAND_BODIES]) & geom
    return float(hand.mean())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--size", type=int, default=64)
    p.add_argument("--views", default="ego,ego-heldout,third,top")
    args = p.parse_args()
    views = [v for v in args.views.split(",") if v]
    env = MotionCodeKitchenEnv(width=args.size, height=args.size)
    found: dict[str, list[float]] = {v: [] for v in views}
    for task in TASKS:
        for seed in range(args.seeds):
            env.reset(seed=seed, options={"task": task})
            for view in views:
                found[view].append(hand_fraction(env, view))
    env.close()
    print(f"hand pixels at {args.size} px, first frame of {len(TASKS)} tasks x {args.seeds} seeds")
    print("| view | median % | min % | frames without the hand |")
    print("|---|---|---|---|")
    for view, values in found.items():
        v = 100 * np.array(values)
        print(f"| {view} | {np.median(v):.2f} | {v.min():.2f} | {(v == 0).sum()}/{len(v)} |")


if __name__ == "__main__":
    main()
