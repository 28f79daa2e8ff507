"""CPU cost of the labeller per stored trajectory, and a byte-exact check of everything it returns.

    python bench/bench_labeller.py                        # CPU ms per trajectory
    python bench/bench_labeller.py --write ref.jsonl      # store every output as the reference
    python bench/bench_labeller.py --check ref.jsonl      # fail unless every output is identical
    python bench/bench_labeller.py --profile 300          # cProfile over the first 300

Stored clips turn the hand by at most a radian or two, so ``--twisted K`` adds, for the first K,
a copy whose active unit also turns 2-6 pi about a random fixed axis (seeded) over the record:
rotation paths that wrap past pi, which the stored ones never reach.

Trajectories are loaded first (``Trajectory.load``, as ``mcenv validate`` does) and only
``measure_code`` is timed, with ``time.process_time`` (CPU time of this process, so a loaded
machine slows the wall clock but not the figure much). Each output is written as one JSON line:
the code and the evidence with every float as its exact hex (``float.hex``) and every other
value with its type, so a change of one ulp anywhere shows as a difference.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import json
import pstats
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from mcenv.labeller import measure_code
from mcenv.trajectory import Trajectory

DEFAULT_DIRS = ("data/trajectories",)
"""Stored trajectories labelled by default: those of a dataset made with ``mcenv generate --out
data ...`` (the README's example; code-first ``--codes all`` clips cover every component)."""


def exact(value: Any) -> Any:
    """``value`` as JSON that keeps its type and every bit: floats as hex, numpy scalars named."""
    if isinstance(value, dict):
        return {str(k): exact(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [type(value).__name__, [exact(v) for v in value]]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, float):
        return ["float", value.hex(), type(value).__name__]
    if isinstance(value, int):
        return ["int", int(value), type(value).__name__]
    return [type(value).__name__, repr(value)]


def load_all(dirs: list[str], limit: int) -> list[tuple[str, Trajectory]]:
    """(name, trajectory) for the first ``limit`` .npz files (sorted) of the folders, in order."""
    paths = [p for d in dirs for p in sorted(Path(d).glob("*.npz"))][:limit]
    if not paths:
        sys.exit(f"no .npz trajectories under {', '.join(dirs)}")
    return [(f"{p.parent.parent.name}/{p.stem}", Trajectory.load(p)) for p in paths]


def twisted(traj: Trajectory, rng: np.random.Generator) -> Trajectory:
    """``traj`` with its active unit turned, on top of its own orientation, by an angle growing
    from 0 to 2-6 pi about a random fixed axis (world frame), so its rotation path wraps."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    half = 0.5 * np.linspace(0.0, rng.uniform(2 * np.pi, 6 * np.pi), len(traj))
    turn = np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * axis], axis=1)
    q = traj.active_quat
    w1, v1, w2, v2 = turn[:, :1], turn[:, 1:], q[:, :1], q[:, 1:]
    quat = np.concatenate([w1 * w2 - (v1 * v2).sum(1, keepdims=True),
                           w1 * v2 + w2 * v1 + np.cross(v1, v2)], axis=1)  # fmt: skip
    return dataclasses.replace(traj, active_quat=quat / np.linalg.norm(quat, axis=1)[:, None])


def label_all(trajs: list[tuple[str, Trajectory]]) -> tuple[list[str], float]:
    """One exact JSON line per trajectory and the CPU seconds ``measure_code`` took in all."""
    lines = []
    cpu = 0.0
    for name, traj in trajs:
        t0 = time.process_time()
        code, evidence = measure_code(traj)
        cpu += time.process_time() - t0
        lines.append(json.dumps({"clip": name, "code": str(code), "evidence": exact(evidence)}))
    return lines, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--dirs", nargs="+", default=list(DEFAULT_DIRS), help="folders of trajectory .npz files"
    )
    parser.add_argument("--limit", type=int, default=3000, help="trajectories at most")
    parser.add_argument("--twisted", type=int, default=500, help="turned copies of the first K")
    parser.add_argument("--write", type=Path, help="store the outputs here as the reference")
    parser.add_argument("--check", type=Path, help="compare the outputs with this reference")
    parser.add_argument("--profile", type=int, default=0, help="cProfile over this many")
    args = parser.parse_args()
    trajs = load_all(args.dirs, args.limit)
    rng = np.random.default_rng(0)
    trajs += [(f"{name}/twisted", twisted(t, rng)) for name, t in trajs[: args.twisted]]
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        label_all(trajs[: args.profile])
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(18)
        pstats.Stats(prof).sort_stats("cumulative").print_stats(22)
        return
    lines, cpu = label_all(trajs)
    samples = sum(len(t) for _, t in trajs)
    print(
        f"{len(trajs)} trajectories ({samples / len(trajs):.0f} samples each on average): "
        f"{1000 * cpu / len(trajs):.2f} CPU ms per trajectory"
    )
    if args.write:
        args.write.write_text("\n".join(lines) + "\n")
        print(f"wrote {len(lines)} outputs to {args.write}")
    if args.check:
        ref = args.check.read_text().splitlines()
        if len(ref) != len(lines):
            sys.exit(f"reference has {len(ref)} outputs, this run {len(lines)}")
        diff = [json.loads(a)["clip"] for a, b in zip(ref, lines, strict=True) if a != b]
        if diff:
            sys.exit(f"{len(diff)} of {len(lines)} outputs differ, first {diff[:5]}")
        print(f"all {len(lines)} outputs byte-identical to {args.check}")


if __name__ == "__main__":
    main()
