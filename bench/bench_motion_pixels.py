"""How large the labelled motion is in the picture: for each view, how often the active unit is
in frame and how many pixels the labeller's thresholds span at a frame size.

    python bench/bench_motion_pixels.py [--codes 40] [--seed 0] [--size 64] \\
        [--views ego,ego-heldout,third,top]

Runs composed motions of randomly drawn reachable codes (no rendering), projects the active
unit's recorded path into each view with the episode's own camera poses, and prints per view:
the share of samples with the active unit inside the frame, pixels per centimetre at its depth,
and what the labeller's smallest swing (``CYCLE_MIN_SWING``) and smallest translation axis
(``PRISMATIC_MIN_EXTENT``) span in pixels. A motion a predictor must read from a sub-pixel
displacement is a limit of the frame size, not of the model.
"""

from __future__ import annotations

import argparse

import numpy as np

from mcenv.compose import reachable_codes
from mcenv.demos import run_composed
from mcenv.env import MotionCodeKitchenEnv
from mcenv.labeller import CYCLE_MIN_SWING, PRISMATIC_MIN_EXTENT


def measure(codes: int, seed: int, size: int, views: list[str]) -> dict[str, dict[str, float]]:
    """Per view: in-frame share and pixels per cm (10th, 50th, 90th percentile) over samples."""
    rng = np.random.default_rng(seed)
    pool = [str(c) for c in reachable_codes()]
    chosen = rng.choice(pool, size=min(codes, len(pool)), replace=False)
    inside: dict[str, list[bool]] = {v: [] for v in views}
    per_cm: dict[str, list[float]] = {v: [] for v in views}
    env = MotionCodeKitchenEnv()
    try:
        for code in chosen:
            run_composed(env, str(code), int(rng.integers(2**31)))
            traj = env.trajectory()
            for k, point in enumerate(np.asarray(traj.active_pos)):
                for view in views:
                    pose = env.view_pose(view, at=k * traj.dt)
                    col, row, depth = pose.project(point, size)
                    inside[view].append(depth > 0 and 0 <= col < size and 0 <= row < size)
                    per_cm[view].append(pose.pixels_per_metre(point, size) / 100.0)
    finally:
        env.close()
    out = {}
    for view in views:
        p10, p50, p90 = np.percentile(per_cm[view], [10, 50, 90])
        out[view] = {"inside": float(np.mean(inside[view])), "p10": p10, "p50": p50, "p90": p90}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--codes", type=int, default=40, help="reachable codes drawn, one episode each")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", type=int, default=64, help="frame side in pixels")
    ap.add_argument("--views", default="ego,ego-heldout,third,top")
    args = ap.parse_args()
    views = [v.strip() for v in args.views.split(",") if v.strip()]
    rows = measure(args.codes, args.seed, args.size, views)
    swing_cm, axis_cm = 100 * CYCLE_MIN_SWING, 100 * PRISMATIC_MIN_EXTENT
    print(f"{args.codes} composed codes, seed {args.seed}, {args.size} px frames")
    print(
        f"| view | active unit in frame | px per cm (p10 / p50 / p90) | "
        f"{swing_cm:g} cm swing, px (p50) | {axis_cm:g} cm axis, px (p50) |"
    )
    print("|---|---|---|---|---|")
    for view, r in rows.items():
        print(
            f"| {view} | {100 * r['inside']:.1f}% "
            f"| {r['p10']:.2f} / {r['p50']:.2f} / {r['p90']:.2f} "
            f"| {swing_cm * r['p50']:.2f} | {axis_cm * r['p50']:.2f} |"
        )


if __name__ == "__main__":
    main()
