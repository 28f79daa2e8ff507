"""Clip generation throughput: clips/s with 1 and 2 workers, and where a clip's time goes.

    python bench/bench_generate.py [--clips 40] [--size 112] [--fps 6] [--flow]

Shares are measured in one process on the same clips: physics (the scripted episode without
rendering, labeller included), rendering (the same episode rendered, minus physics), encoding
(writing the mp4) and bookkeeping (the rest of writing a clip: trajectory, rows, manifest).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import mcenv  # noqa: F401 - sets MUJOCO_GL before mujoco loads


def _time_generate(out: Path, clips: int, workers: int, size: int, fps: float, flow: bool) -> float:
    from mcenv.dataset import GenerateConfig, generate

    cfg = GenerateConfig(out=str(out), clips=clips, seed=11, size=size, fps=fps, flow=flow)
    t = time.perf_counter()
    generate(cfg, workers=workers, show_progress=False)
    return time.perf_counter() - t


def _shares(clips: int, size: int, fps: float, flow: bool) -> dict[str, float]:
    from mcenv.dataset import GenerateConfig, make_clip, plan_clips
    from mcenv.demos import record_demo, run_episode
    from mcenv.env import MotionCodeKitchenEnv
    from mcenv.tasks import TASKS
    from predictor.video import write_video

    tmp = Path(tempfile.mkdtemp())
    cfg = GenerateConfig(out=str(tmp), clips=clips, seed=11, size=size, fps=fps, flow=flow)
    for sub in ("videos", "trajectories", "rows", "flow"):
        (tmp / sub).mkdir()
    plans = plan_clips(cfg, TASKS)
    times = {"physics": 0.0, "physics+render": 0.0, "encoding": 0.0, "whole clip": 0.0}
    env = MotionCodeKitchenEnv(width=size, height=size)
    for p in plans:
        t = time.perf_counter()
        run_episode(env, p.task, p.seed)
        times["physics"] += time.perf_counter() - t
        t = time.perf_counter()
        demo = record_demo(p.task, seed=p.seed, width=size, height=size, fps=fps)
        times["physics+render"] += time.perf_counter() - t
        t = time.perf_counter()
        write_video(tmp / "enc.mp4", demo.video, fps)
        times["encoding"] += time.perf_counter() - t
        t = time.perf_counter()
        make_clip(cfg, p)
        times["whole clip"] += time.perf_counter() - t
    env.close()
    shutil.rmtree(tmp)
    whole = times["whole clip"]
    render = times["physics+render"] - times["physics"]
    other = whole - times["physics+render"] - times["encoding"]
    return {
        "physics": times["physics"] / whole,
        "rendering": render / whole,
        "encoding": times["encoding"] / whole,
        "bookkeeping": other / whole,
        "seconds per clip": whole / len(plans),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", type=int, default=40)
    ap.add_argument("--size", type=int, default=112)
    ap.add_argument("--fps", type=float, default=6.0)
    ap.add_argument("--flow", action="store_true", help="also compute and store flow")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp())
    rates = {}
    for workers in (1, 2):
        seconds = _time_generate(
            root / f"w{workers}", args.clips, workers, args.size, args.fps, args.flow
        )
        rates[workers] = args.clips / seconds
        print(
            f"{workers} worker(s): {rates[workers]:.2f} clips/s ({seconds:.1f} s for "
            f"{args.clips} clips)",
            flush=True,
        )
    same = all(
        (root / "w1" / f).read_bytes() == (root / "w2" / f).read_bytes() for f in ("manifest.csv",)
    )
    print(f"2 workers / 1 worker: {rates[2] / rates[1]:.2f}x (manifests identical: {same})")
    shares = _shares(min(args.clips, 20), args.size, args.fps, args.flow)
    print(f"one clip: {shares.pop('seconds per clip'):.3f} s; shares of its time:")
    for name, share in shares.items():
        print(f"  {name:<12} {100 * share:5.1f}%")
    print(f"physics + rendering: {100 * (shares['physics'] + shares['rendering']):.1f}%")
    shutil.rmtree(root)


if __name__ == "__main__":
    main()
