"""Optical-flow cost: ms per frame pair for each DIS preset and TV-L1 (when cv2.optflow exists).

Also each method's end-point error against the known motion, and the cost of the flow cache
for one clip (quantise + write, read) and its size on disk. Frames are a smooth random texture
drifting 1 px per frame diagonally and a noise square moving 3 px per frame across it, so every
method has structure to track. Prints markdown tables; times are medians over ``--repeats``.

With ``--flow-files GLOB`` (a generated dataset's ``flow/*.npz``) it also compares the flow file
formats on that real flow: the zlib-6 npz written before (``np.savez_compressed`` of u and v)
against ``save_flow``'s zstd frame, in CPU ms per file written and read and KB per file.

    .venv/bin/python bench/bench_flow.py [--pairs 20] [--repeats 5] [--sizes 112,224]
        [--flow-files 'data/flow/*.npz'] [--flow-count 40]
"""

from __future__ import annotations

import argparse
import glob
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from predictor.flow import (
    DIS_PRESETS,
    FLOW_BOUND,
    TVL1_FAST,
    FlowMethod,
    compute_flow,
    dis_method,
    has_tvl1,
    load_flow,
    quantise_flow,
    save_flow,
    tvl1_method,
)

CACHE_CLIP_FRAMES = 32
"""Frames of the clip whose flow the cache bench writes and reads (measured.md's clip length)."""


SQUARE_STEP = 3
"""Pixels per frame the square moves right."""

EPE_MARGIN = 4
"""Border pixels left out of the end-point error: new background enters there."""


def _square(size: int, t: int) -> tuple[int, int, int]:
    """(top, left, side) of the square in frame t."""
    side = size // 4
    return size // 3, (SQUARE_STEP * t) % (size - side), side


def synthetic_clip(num_frames: int, size: int, seed: int = 0) -> np.ndarray:
    """uint8 RGB (T, size, size, 3): a background drifting 1 px/frame, a square moving 3 px."""
    rng = np.random.default_rng(seed)
    big = cv2.GaussianBlur(rng.uniform(0, 255, (size * 2, size * 2)), (0, 0), size / 56)
    big = cv2.normalize(big, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    side = size // 4
    patch = rng.integers(0, 255, (side, side), dtype=np.uint8)
    frames = []
    for t in range(num_frames):
        frame = big[t : t + size, t : t + size].copy()
        top, x, side = _square(size, t)
        frame[top : top + side, x : x + side] = patch
        frames.append(np.repeat(frame[..., None], 3, axis=2))
    return np.stack(frames)


def end_point_error(frames: np.ndarray, method: FlowMethod) -> float:
    """Mean end-point error in pixels against the true motion, over pairs where the square
    does not wrap round, away from the borders."""
    flow = compute_flow(frames, method) * FLOW_BOUND
    size = frames.shape[1]
    errors = []
    for t in range(len(flow)):
        top, x, side = _square(size, t)
        if _square(size, t + 1)[1] != x + SQUARE_STEP:
            continue
        truth = np.full((size, size, 2), -1.0, np.float32)  # the background moves up-left
        truth[top : top + side, x : x + side] = (SQUARE_STEP, 0)
        err = np.linalg.norm(flow[t] - truth, axis=-1)
        errors.append(err[EPE_MARGIN:-EPE_MARGIN, EPE_MARGIN:-EPE_MARGIN].mean())
    return float(np.mean(errors))


def ms_per_pair(frames: np.ndarray, method: FlowMethod, repeats: int) -> float:
    """Median over ``repeats`` of compute_flow's wall time divided by the number of pairs."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        compute_flow(frames, method)
        times.append((time.perf_counter() - start) * 1000 / (len(frames) - 1))
    return statistics.median(times)


def cache_costs(size: int, repeats: int) -> tuple[float, float, int]:
    """(write ms, read ms, bytes) of one CACHE_CLIP_FRAMES-frame clip's flow file."""
    method = dis_method("fast")
    flow = compute_flow(synthetic_clip(CACHE_CLIP_FRAMES, size), method)
    writes, reads = [], []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "clip.npz"
        for _ in range(repeats):
            start = time.perf_counter()
            save_flow(path, flow, method)
            writes.append((time.perf_counter() - start) * 1000)
            start = time.perf_counter()
            load_flow(path)
            reads.append((time.perf_counter() - start) * 1000)
        nbytes = path.stat().st_size
    return statistics.median(writes), statistics.median(reads), nbytes


def _save_zlib6(path: Path, flow: np.ndarray, method: FlowMethod) -> None:
    """The flow file format before zstd: np.savez_compressed (zlib level 6) of u and v."""
    u, v = quantise_flow(flow)
    np.savez_compressed(path, u=u, v=v, method=np.array(method.describe()))


def file_costs(pattern: str, count: int) -> dict[str, tuple[float, float, float]]:
    """Per format, (write CPU ms, read CPU ms, KB) per file, averaged over the first ``count``
    flow files matching ``pattern``; each is read, then written and read back in each format."""
    paths = sorted(glob.glob(pattern))[:count]
    if not paths:
        raise SystemExit(f"--flow-files {pattern!r} matches no file")
    flows = [load_flow(p)[0] for p in paths]
    method = dis_method()
    writers = {"zlib-6 npz (before)": _save_zlib6, "zstd npz (save_flow)": save_flow}
    costs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, write in writers.items():
            out = [Path(tmp) / f"{name[:4]}-{i}.npz" for i in range(len(flows))]
            start = time.process_time()
            for path, flow in zip(out, flows, strict=True):
                write(path, flow, method)
            write_s = time.process_time() - start
            start = time.process_time()
            back = [load_flow(path)[0] for path in out]
            read_s = time.process_time() - start
            kb = sum(p.stat().st_size for p in out) / 1000
            costs[name] = (write_s * 1000 / len(out), read_s * 1000 / len(out), kb / len(out))
            if not all(np.array_equal(b, f) for b, f in zip(back, flows, strict=True)):
                raise SystemExit(f"{name}: flow read back differs from the flow written")
    return costs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=20, help="frame pairs per timing")
    parser.add_argument("--repeats", type=int, default=5, help="timings per figure (median)")
    parser.add_argument("--sizes", default="112,224", help="square frame sizes, comma-separated")
    parser.add_argument("--flow-files", help="glob of real flow files to compare formats on")
    parser.add_argument("--flow-count", type=int, default=40, help="flow files to compare on")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]

    methods = [(f"DIS {p}", dis_method(p)) for p in DIS_PRESETS]
    if has_tvl1():
        methods.append((f"TV-L1 {TVL1_FAST}", tvl1_method()))
        methods.append(("TV-L1 OpenCV defaults", FlowMethod("tvl1", {})))
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads, cv2.optflow: {has_tvl1()}")
    print(f"{args.pairs} pairs per timing, median of {args.repeats}\n")
    header = [f"{s}² ms/pair" for s in sizes] + [f"{s}² EPE px" for s in sizes]
    print("| method | " + " | ".join(header) + " |")
    print("|---|" + "---|" * len(header))
    clips = {s: synthetic_clip(args.pairs + 1, s) for s in sizes}
    for name, method in methods:
        cells = [f"{ms_per_pair(clips[s], method, args.repeats):.2f}" for s in sizes]
        cells += [f"{end_point_error(clips[s], method):.2f}" for s in sizes]
        print(f"| {name} | " + " | ".join(cells) + " |")
    if not has_tvl1():
        print("| TV-L1 | not available (needs opencv-contrib-python-headless) |")

    print(f"\nFlow cache, one {CACHE_CLIP_FRAMES}-frame clip (uint8 u/v, zstd npz):\n")
    print("| size | write ms | read ms | bytes |")
    print("|---|---|---|---|")
    for s in sizes:
        write_ms, read_ms, nbytes = cache_costs(s, args.repeats)
        print(f"| {s}² | {write_ms:.1f} | {read_ms:.1f} | {nbytes / 1000:.1f} k |")

    if args.flow_files:
        costs = file_costs(args.flow_files, args.flow_count)
        print(f"\nFlow file formats on {args.flow_files} (CPU ms per file, mean):\n")
        print("| format | write ms | read ms | KB |")
        print("|---|---|---|---|")
        for name, (write_ms, read_ms, kb) in costs.items():
            print(f"| {name} | {write_ms:.1f} | {read_ms:.1f} | {kb:.1f} |")
        (w0, r0, k0), (w1, r1, k1) = costs.values()
        print(f"\nzlib-6 / zstd: write {w0 / w1:.2f}x, read {r0 / r1:.2f}x; bytes {k1 / k0:.2f}x")


if __name__ == "__main__":
    main()
