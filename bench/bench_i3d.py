"""Throughput of the I3D backbone in clips/s: inference and Adam training steps in three modes
(fp32 in the contiguous layout, the baseline; fp32 in channels_last_3d, the backbone's default;
channels_last_3d with bf16 autocast), on the CPU and on CUDA when there is one; prints a table
with each mode's ratio to the contiguous baseline measured in the same run.

    .venv/bin/python bench/bench_i3d.py                       # full, small, tiny at T16 112x112
    .venv/bin/python bench/bench_i3d.py --variants tiny --frames 32 --size 64
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch
from baseline import cpu_model

from predictor.i3d import I3D_VARIANTS, build_i3d

NUM_CLASSES = 32  # about the five motion-code heads together; the backbone dominates the cost
INFER_BATCH = 8  # measured.md's inference batch
TRAIN_BATCH = 4  # measured.md's training batch
WARMUP = 2  # first calls pay for allocation and oneDNN / cuDNN kernel selection
LEARNING_RATE = 3e-4  # the paper's Adam rate; the value does not change the cost


@dataclass(frozen=True)
class Mode:
    """Where and how a model runs."""

    device: str
    channels_last: bool  # the backbone's channels_last_3d layout (its default)
    bf16: bool  # bf16 autocast

    @property
    def label(self) -> str:
        layout = "channels_last_3d" if self.channels_last else "contiguous"
        return f"{layout} + bf16" if self.bf16 else f"{layout} fp32"


def modes() -> list[Mode]:
    """CPU modes always; CUDA modes when torch sees a GPU. The first per device is the baseline."""
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    layouts = [(False, False), (True, False), (True, True)]
    return [Mode(device, last, bf16) for device in devices for last, bf16 in layouts]


def call_seconds(step: Callable[[], None], repeats: int, device: str) -> list[float]:
    """Wall time of each timed step() after warm-up, synchronising CUDA around each call."""
    times = []
    for i in range(WARMUP + repeats):
        if device == "cuda":
            torch.cuda.synchronize()
        start = time.perf_counter()
        step()
        if device == "cuda":
            torch.cuda.synchronize()
        if i >= WARMUP:
            times.append(time.perf_counter() - start)
    return times


def prepare(
    variant: str, mode: Mode, shape: tuple[int, ...]
) -> tuple[torch.nn.Module, torch.Tensor]:
    """A fresh model in the mode's layout and a random clip batch, on the mode's device."""
    model = build_i3d(variant, num_classes=NUM_CLASSES, channels_last=mode.channels_last)
    return model.to(mode.device), torch.randn(shape, device=mode.device)


def autocast(mode: Mode) -> torch.autocast:
    return torch.autocast(mode.device, dtype=torch.bfloat16, enabled=mode.bf16)


def rate(batch: int, times: list[float]) -> tuple[float, float]:
    """Clips/s at the median and at the best call (the one least disturbed by other jobs)."""
    return batch / statistics.median(times), batch / min(times)


def inference_rate(
    variant: str, mode: Mode, frames: int, size: int, repeats: int
) -> tuple[float, float]:
    """Clips/s of eval-mode clip_logits under no_grad at batch INFER_BATCH."""
    model, clip = prepare(variant, mode, (INFER_BATCH, 3, frames, size, size))
    model.eval()

    def step() -> None:
        with torch.no_grad(), autocast(mode):
            model.clip_logits(clip)

    return rate(INFER_BATCH, call_seconds(step, repeats, mode.device))


def training_rate(
    variant: str, mode: Mode, frames: int, size: int, repeats: int
) -> tuple[float, float]:
    """Clips/s of forward, cross-entropy, backward and an Adam step at batch TRAIN_BATCH."""
    model, clip = prepare(variant, mode, (TRAIN_BATCH, 3, frames, size, size))
    model.train()
    labels = torch.randint(NUM_CLASSES, (TRAIN_BATCH,), device=mode.device)
    optimizer = torch.optim.Adam(model.parameters(), lr=LEARNING_RATE)

    def step() -> None:
        optimizer.zero_grad(set_to_none=True)
        with autocast(mode):
            loss = torch.nn.functional.cross_entropy(model.clip_logits(clip), labels)
        loss.backward()
        optimizer.step()

    return rate(TRAIN_BATCH, call_seconds(step, repeats, mode.device))


def main() -> None:
    """Parse the options, run every variant in every mode, print a markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", nargs="+", default=list(I3D_VARIANTS), choices=I3D_VARIANTS)
    parser.add_argument("--frames", type=int, default=16, help="frames per clip")
    parser.add_argument("--size", type=int, default=112, help="square frame side in pixels")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per figure")
    args = parser.parse_args()
    gpu = torch.cuda.get_device_name() if torch.cuda.is_available() else "none"
    print(
        f"{cpu_model()}; torch {torch.__version__}, {torch.get_num_threads()} CPU threads, "
        f"GPU: {gpu}; clips (3, {args.frames}, {args.size}, {args.size}), {NUM_CLASSES} classes, "
        f"clips/s as median / best of {args.repeats} calls, x = median against the contiguous "
        "fp32 baseline on the same device in this run; load = 1-minute load average after the "
        "row (this run alone gives ~2)\n"
    )
    print(
        f"| variant | params | device | mode | infer clips/s (batch {INFER_BATCH}) "
        f"| train clips/s (batch {TRAIN_BATCH}) | load |"
    )
    print("|---|---|---|---|---|---|---|")
    for variant in args.variants:
        params = sum(p.numel() for p in build_i3d(variant, num_classes=NUM_CLASSES).parameters())
        baseline: dict[str, tuple[float, float]] = {}
        for mode in modes():
            infer = inference_rate(variant, mode, args.frames, args.size, args.repeats)
            train = training_rate(variant, mode, args.frames, args.size, args.repeats)
            base = baseline.setdefault(mode.device, (infer[0], train[0]))
            cells = [
                f"{median:.1f} / {best:.1f} ({median / ref:.2f}x)"
                for (median, best), ref in ((infer, base[0]), (train, base[1]))
            ]
            print(
                f"| {variant} | {params / 1e6:.2f} M | {mode.device} | {mode.label} "
                f"| {cells[0]} | {cells[1]} | {os.getloadavg()[0]:.1f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
