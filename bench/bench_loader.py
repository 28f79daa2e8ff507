"""What the training loader costs once its clips are cached: milliseconds an item and the memory
kept per clip, for the motion-crop recipe (32 frames, 64 px, crop from 112 px), on a dataset
folder's training clips. Prints figures; ``--baseline REV`` measures that git revision too, in
the same run (``bench/baseline.py``), and prints the ratios.

    python bench/bench_loader.py --data out/main/data [--clips 200] [--baseline d187282]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
import tracemalloc

import torch
from baseline import cpu_model

EPOCHS = 3  # cached epochs timed after the first (which decodes); the best is reported


def measure(data: str, clips: int, frames: int, size: int, source: int) -> dict:
    """Load the first ``clips`` training clips once (decode, crop, cache), then time
    :data:`EPOCHS` cached epochs item by item; the best epoch's ms an item and MB kept a clip
    (what is still allocated after the first pass, as tracemalloc counts it)."""
    from predictor.data import ClipDataset, read_annotations
    from predictor.flow import FlowSpec, default_method

    torch.set_num_threads(1)
    records = [r for r in read_annotations(f"{data}/manifest.csv") if r.split == "train"][:clips]
    if not records:
        raise SystemExit(f"{data}: no training clips")
    ds = ClipDataset(
        records,
        data,
        frames=frames,
        size=size,
        train=True,
        cache=True,
        crop="motion",
        flow_spec=FlowSpec(default_method(), 6.0, source),
    )
    tracemalloc.start()  # numpy reports its buffers to it: what the cache keeps, on any revision
    for i in range(len(ds)):
        ds[i]
    kept = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    best = float("inf")
    for epoch in range(1, EPOCHS + 1):
        ds.set_epoch(epoch)
        start = time.perf_counter()
        for i in range(len(ds)):
            ds[i]
        best = min(best, (time.perf_counter() - start) / len(ds))
    return {"ms an item": 1000 * best, "MB a clip": kept / len(ds) / 1e6, "clips": len(ds)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="a generated dataset folder with flow")
    ap.add_argument("--clips", type=int, default=200)
    ap.add_argument("--frames", type=int, default=32)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--source", type=int, default=112, help="the crop's source frame side")
    ap.add_argument("--baseline", metavar="REV", help="git revision measured alongside")
    ap.add_argument("--json", action="store_true", help="print one JSON line (for --baseline)")
    args = ap.parse_args()
    args.data = os.path.abspath(args.data)  # the baseline runs in its own folder
    sizes = (args.data, args.clips, args.frames, args.size, args.source)
    if args.json:
        print(json.dumps(measure(*sizes)))
        return
    print(f"{cpu_model()}; torch {torch.__version__}, 1 thread; {args.data}")
    sides = {"this checkout": measure(*sizes)}
    if args.baseline:
        from baseline import export_revision, run_measurement

        root = export_revision(args.baseline)
        forward = ["--data", args.data, "--clips", str(args.clips), "--frames", str(args.frames)]
        forward += ["--size", str(args.size), "--source", str(args.source)]
        sides[f"baseline {args.baseline}"] = run_measurement(
            sys.executable, root, "bench_loader.py", forward
        )
        shutil.rmtree(root)
    for side, m in sides.items():
        print(
            f"{side}: {m['ms an item']:.2f} ms an item (cached, best of {EPOCHS} epochs), "
            f"{m['MB a clip']:.2f} MB kept a clip, {m['clips']} clips"
        )
    if args.baseline:
        new, old = sides["this checkout"], sides[f"baseline {args.baseline}"]
        print(
            f"baseline / this checkout: {old['ms an item'] / new['ms an item']:.2f}x the time, "
            f"{old['MB a clip'] / new['MB a clip']:.2f}x the memory"
        )


if __name__ == "__main__":
    main()
