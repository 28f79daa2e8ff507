"""How much of the prismatic DOF one view can show: the labeller's own rule applied to a perfect
track of the active unit in the picture.

    python bench/bench_view_dof.py [--episodes 400] [--seed 0] [--views ego,third,top] \\
        [--combine ego+third,ego+top,ego+third+top]

Runs composed motions of randomly drawn reachable codes (no rendering). For each episode and
view it projects the active unit's recorded path into the view (the episode's own camera, the
head still at its first pose or moving as rendered), scales it to metres at the path's median
depth (a tracker that knows the scale), and measures the translation DOF of that flat path with
``mcenv.labeller.measure_prismatic`` over the episode's own manipulation phase. Agreement with
the 3-D label is what a reader of the picture's motion could reach with nothing but the path: a
second axis along the line of sight (a lift while carrying toward the head camera) leaves the
picture a line. A combination of views counts the most axes any of its views shows.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
from tqdm import tqdm

from mcenv.compose import reachable_codes
from mcenv.demos import run_composed
from mcenv.env import MotionCodeKitchenEnv
from mcenv.labeller import manipulation_phase, measure_prismatic

HEAD = ("still", "moving")
"""The head camera at its first pose for the whole clip, or moving as the clip renders it."""


def picture_path(
    env: MotionCodeKitchenEnv, path: np.ndarray, dt: float, view: str, head: str
) -> np.ndarray:
    """The path as ``view`` shows it, in metres at its median depth: (x, y, 0) per sample."""
    rel = []
    for k, point in enumerate(path):
        pose = env.view_pose(view, at=0.0 if head == "still" else k * dt)
        rel.append(pose.xmat.T @ (point - pose.pos))
    rel = np.asarray(rel)
    depth = -rel[:, 2]
    scale = float(np.median(depth)) / np.maximum(depth, 1e-6)
    return np.stack([rel[:, 0] * scale, rel[:, 1] * scale, np.zeros(len(rel))], axis=1)


def measure(episodes: int, seed: int, views: list[str]) -> tuple[np.ndarray, dict]:
    """The 3-D prismatic index per episode and, per (view, head), the index its picture shows."""
    rng = np.random.default_rng(seed)
    pool = [str(c) for c in reachable_codes()]
    truth: list[int] = []
    shown: dict[tuple[str, str], list[int]] = {(v, h): [] for v in views for h in HEAD}
    env = MotionCodeKitchenEnv()
    try:
        for _ in tqdm(range(episodes), desc="episodes", unit="ep"):
            run_composed(env, pool[int(rng.integers(len(pool)))], int(rng.integers(2**31)))
            traj = env.trajectory()
            phase = manipulation_phase(traj)
            truth.append(measure_prismatic(traj, phase)[0])
            path = np.asarray(traj.active_pos)
            for view, head in shown:
                flat = picture_path(env, path, traj.dt, view, head)
                shown[(view, head)].append(
                    measure_prismatic(replace(traj, active_pos=flat), phase)[0]
                )
    finally:
        env.close()
    return np.asarray(truth), {k: np.asarray(v) for k, v in shown.items()}


def confusion(truth: np.ndarray, shown: np.ndarray) -> np.ndarray:
    """3x3 counts: rows the 3-D index (00, 01, 11), columns the picture's."""
    out = np.zeros((3, 3), dtype=int)
    np.add.at(out, (truth, shown), 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=400, help="composed episodes, codes uniform")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--views", default="ego,third,top")
    ap.add_argument(
        "--combine",
        default="ego+third,ego+top,ego+third+top",
        help="comma-separated view sets joined by '+': the most axes any view shows",
    )
    args = ap.parse_args()
    views = [v.strip() for v in args.views.split(",") if v.strip()]
    combos = [c.split("+") for c in args.combine.split(",") if c.strip()]
    for combo in combos:
        unknown = set(combo) - set(views)
        if unknown:
            ap.error(f"--combine {'+'.join(combo)}: {sorted(unknown)} not in --views")
    truth, shown = measure(args.episodes, args.seed, views)
    print(
        f"{args.episodes} composed episodes, seed {args.seed}; prismatic 00/01/11 in 3-D: "
        f"{' / '.join(str(n) for n in np.bincount(truth, minlength=3))}"
    )
    print("| view | head | agrees with 3-D | 01 shown as 00 | 11 shown with fewer | confusion |")
    print("|---|---|---|---|---|---|")
    rows = list(shown.items())
    for combo in combos:
        for head in HEAD:
            best = np.max([shown[(v, head)] for v in combo], axis=0)
            rows.append((("+".join(combo), head), best))
    for (view, head), got in rows:
        c = confusion(truth, got)
        lost_1 = c[1, 0] / max(c[1].sum(), 1)
        lost_2 = c[2, :2].sum() / max(c[2].sum(), 1)
        print(
            f"| {view} | {head} | {100 * np.mean(got == truth):.1f}% | {100 * lost_1:.1f}% "
            f"| {100 * lost_2:.1f}% | {c.tolist()} |"
        )


if __name__ == "__main__":
    main()
