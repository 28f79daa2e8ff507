"""Invariance of the measured code over a folder of recorded trajectories (.npz).

    python bench/invariance_sweep.py DIR [--seed 0] [--record SEEDS]

With ``--record N`` it first records every task's scripted episodes for seeds 0..N-1 (variant
seed % number of object sets, as check-labels does) into DIR.

For each trajectory: rest padding before/after, the same motion x0.5..x2 slower/faster, turned
about the vertical and moved; prints how many transformed records keep their code, and each that
does not with the component and the original evidence numbers near its threshold.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_invariance import pad, rigid, time_scale  # noqa: E402

from mcenv.labeller import measure_code  # noqa: E402
from mcenv.trajectory import Trajectory  # noqa: E402


def _record(out: Path, seeds: int) -> None:
    from mcenv.demos import run_episode
    from mcenv.env import MotionCodeKitchenEnv
    from mcenv.tasks import TASKS, task_variants

    out.mkdir(parents=True, exist_ok=True)
    env = MotionCodeKitchenEnv()
    for task in TASKS:
        for seed in range(seeds):
            run_episode(env, task, seed, variant=seed % len(task_variants(task)))
            env.trajectory().save(out / f"{task}_{seed}.npz")
    env.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--record", type=int, default=0, help="record N seeds per task into DIR")
    args = ap.parse_args()
    if args.record:
        _record(Path(args.dir), args.record)
    rng = np.random.default_rng(args.seed)
    total = kept = 0
    for path in sorted(Path(args.dir).glob("*.npz")):
        traj = Trajectory.load(path)
        code = str(measure_code(traj)[0])
        variants = {
            "pad": pad(traj, int(rng.integers(10, 75)), int(rng.integers(10, 75))),
            "slower": time_scale(traj, float(rng.uniform(1.2, 2.0))),
            "faster": time_scale(traj, float(rng.uniform(0.5, 0.85))),
            "rigid": rigid(traj, float(rng.uniform(-np.pi, np.pi)), rng.uniform(-1, 1, 3)),
        }
        for name, other in variants.items():
            total += 1
            new = str(measure_code(other)[0])
            if new == code:
                kept += 1
            else:
                print(f"{path.stem} {name}: {code} -> {new}")
    print(f"{kept}/{total} transformed records keep their code")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
