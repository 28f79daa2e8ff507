"""The same scripted demos at 6, 30 and 60 fps through ``predictor predict``: codes and inputs.

Trains the two-task tiny run of the tests (tests/video_fixtures.py), records held-out demos
with ``record_demo`` at 6 fps and renders the same physics episodes at 30 and 60 fps, writes
the mp4s, and prints per demo the predicted code at each rate and the mean absolute difference
of the model's inputs from the 6 fps ones (and the flow difference the old behaviour, a 60 fps
video read as if it were at 6 fps, gives):

    .venv/bin/python bench/bench_video_rates.py --out out/rates [--demos 4]
    predictor predict out/rates/shake_prismatic_101_60fps.mp4 --checkpoint out/rates/run
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from video_fixtures import SIZE, TASKS, render_episode, train_two_task_run  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/rates")
    ap.add_argument("--demos", type=int, default=4, help="held-out demos (tasks alternate)")
    args = ap.parse_args()
    torch.set_num_threads(1)

    import predictor
    from mcenv.demos import record_demo
    from predictor.video import read_video, write_video

    out = Path(args.out)
    t0 = time.monotonic()
    run = out / "run" if (out / "run" / "baseline").is_dir() else train_two_task_run(out)
    print(f"run {run} ({time.monotonic() - t0:.0f} s)")
    model = predictor.load(run)
    same = 0
    for i in range(args.demos):
        task, seed = TASKS[i % 2], 101 + i
        demo = record_demo(task, seed=seed, width=SIZE, height=SIZE, fps=6.0)
        frames = {6: demo.video}
        for fps in (30, 60):
            frames[fps], _ = render_episode(task, seed, fps)
        paths = {f: write_video(out / f"{task}_{seed}_{f}fps.mp4", v, f) for f, v in frames.items()}
        codes = {f: model.predict_video(p).code for f, p in paths.items()}
        inputs = {f: model.inputs(model.read(p).frames, fps=6.0) for f, p in paths.items()}
        dropped = model.inputs(read_video(paths[60])[0], fps=6.0)

        def diff(a: dict, b: dict, k: str) -> float:
            return float((a[k] - b[k]).abs().mean())

        same += codes[30] == codes[6] == codes[60]
        rgb30, rgb60 = (diff(inputs[f], inputs[6], "rgb") for f in (30, 60))
        print(
            f"{task} seed {seed} (measured {demo.measured}): code 6/30/60 fps "
            f"{codes[6]} / {codes[30]} / {codes[60]}; mean |input - 6 fps input| "
            f"rgb {rgb30:.4f} / {rgb60:.4f}, flow {diff(inputs[30], inputs[6], 'flow'):.5f} / "
            f"{diff(inputs[60], inputs[6], 'flow'):.5f} (mean |flow| "
            f"{float(inputs[6]['flow'].abs().mean()):.5f}; 60 fps read as 6 fps: "
            f"{diff(dropped, inputs[6], 'flow'):.5f})"
        )
    print(f"same code at 6, 30 and 60 fps: {same}/{args.demos} demos "
          f"({time.monotonic() - t0:.0f} s)")  # fmt: skip


if __name__ == "__main__":
    main()
