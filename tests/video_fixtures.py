"""Shared by the video, flow and imitation tests: one scripted episode rendered at any frame
rate, and a briefly trained two-task run to predict with."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

TASKS = ("shake_prismatic", "open_drawer")
"""Two hand tasks (no knife, so no cut the substep renderer could time differently) whose codes
differ in three components: shaking a cup in place, and pulling a drawer open."""

SIZE = 64
"""Frame side of the demos and of the model: tiny I3D's feature maps vanish at 32 px."""


def render_episode(task: str, seed: int, fps: float, size: int = SIZE, camera: str = "ego"):
    """``mcenv.demos.record_demo``'s episode for (task, seed), rendered at ``fps``: frames at the
    2 ms physics substep nearest each instant k / fps (record_demo renders at most once per
    40 ms control step). The physics are the same: each control step's substeps run one by
    one, with rendering (which reads the state only) between them. Returns (frames, code)."""
    from mcenv.demos import run_episode
    from mcenv.env import MotionCodeKitchenEnv

    env = MotionCodeKitchenEnv(width=size, height=size)
    substep = float(env.model.opt.timestep)
    frames: list[np.ndarray] = []
    clock = {"substeps": 0, "next": 0}

    def grab() -> None:
        while round(clock["next"] / fps / substep) == clock["substeps"]:
            frames.append(env.render_camera(camera))
            clock["next"] += 1

    real_step = env.sim.step

    def step(n: int) -> None:
        for _ in range(n):
            real_step(1)
            clock["substeps"] += 1
            grab()

    env.sim.step = step
    try:
        info, _, _ = run_episode(env, task, seed, on_step=lambda i: grab() if i == 0 else None)
    finally:
        env.close()
    return np.stack(frames), info["executed_code"]


def recompute_batchnorm(run: Path, data: Path) -> None:
    """Set every BatchNorm's statistics to the training clips' (torch's ``update_bn``).

    pytorch-i3d's BatchNorm momentum is 0.01, so the few dozen batches of a test's training
    leave the running statistics near their initial values and the model in eval mode answers
    the same for every clip; the main job's thousands of batches do not have this problem.
    """
    from torch.optim.swa_utils import update_bn
    from torch.utils.data import DataLoader

    from predictor.data import ClipDataset, read_annotations
    from predictor.runs import load_checkpoint

    path = run / "baseline" / "checkpoint.pt"
    model = load_checkpoint(path)
    cfg = model.config
    records = [r for r in read_annotations(data / "manifest.csv") if r.split == "train"]
    ds = ClipDataset(records, data, cfg["frames"], cfg["size"], cfg["fps"], model.spec.streams)

    class Visual(torch.nn.Module):
        def __init__(self, net: torch.nn.Module) -> None:
            super().__init__()
            self.net = net

        def forward(self, batch: dict) -> dict:
            return self.net({k: batch[k] for k in model.spec.streams})

    update_bn(DataLoader(ds, batch_size=4, drop_last=True), Visual(model.net))
    state = torch.load(path, weights_only=False)
    state["model"] = model.net.state_dict()
    torch.save(state, path)


def train_two_task_run(root: Path) -> Path:
    """Generate 16 clips of ``TASKS`` (64 px, 6 fps, DIS flow), train the tiny model on them
    for 8 epochs without nouns, fix its BatchNorm statistics; return the run folder."""
    from mcenv.dataset import GenerateConfig, generate
    from predictor.config import TrainConfig
    from predictor.train import train

    data, run = root / "data", root / "run"
    generate(
        GenerateConfig(out=str(data), clips=16, seed=0, size=SIZE, tasks=TASKS, flow=True),
        show_progress=False,
    )
    train(
        TrainConfig(
            data=str(data),
            out=str(run),
            variant="tiny",
            frames=8,
            size=SIZE,
            epochs=8,
            batch_size=4,
            lr=1e-3,
            freeze_epochs=0,
            threads=1,
            nouns="off",
        )  # fmt: skip
    )
    recompute_batchnorm(run, data)
    return run
