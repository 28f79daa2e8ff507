"""Train the motion-code model: the paper's recipe in one loop, read top to bottom.

Runs single-process or under ``torchrun`` (torch DDP; gloo on CPU, nccl on GPU). A checkpoint
(weights, optimizer, scheduler, epoch, config, data fingerprint, random states) is written
atomically after every epoch and, every ``checkpoint_minutes``, within one (with the batches it
has done), so an interrupted run continues with ``--resume`` where it stopped, to the same
weights an uninterrupted run reaches.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import random
import time
from pathlib import Path

import numpy as np
import torch
from torch import distributed as dist
from torch.utils.data import DataLoader, DistributedSampler, Subset

from predictor.config import TrainConfig
from predictor.data import ClipDataset, read_annotations
from predictor.model import ModelSpec, MotionCodeNet, code_loss
from predictor.nouns import NounEncoder, load_word_vectors
from predictor.runs import CHECKPOINT

MODEL_NAMES = {False: "baseline", True: "nouns"}
"""Sub-folder of the run for the model trained without / with noun vectors."""


def dataset_source(data: str) -> tuple[Path, Path]:
    """(root folder, annotation CSV) from a dataset folder or a CSV path."""
    p = Path(data)
    if p.is_dir():
        csv = p / "manifest.csv"
        if not csv.exists():
            raise FileNotFoundError(f"{p}: no manifest.csv in the dataset folder")
        return p, csv
    if p.suffix == ".csv" and p.exists():
        return p.parent, p
    raise FileNotFoundError(f"{data}: not a dataset folder or annotation CSV")


def fingerprint(records: list, cfg: TrainConfig) -> str:
    """Hash of the training clips and their labels plus the input shape: resume checks it."""
    h = hashlib.sha1()
    for r in sorted(records, key=lambda r: r.uid):
        h.update(f"{r.uid}|{r.motion_code}|".encode())
    h.update(f"{cfg.frames}|{cfg.size}|{cfg.fps}|{cfg.streams}".encode())
    return h.hexdigest()[:16]


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def save_atomic(obj: dict, path: Path) -> None:
    """torch.save to a temp file, then rename: a kill never leaves a truncated checkpoint."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _dist_info() -> tuple[int, int]:
    """(rank, world size) from torchrun's environment; (0, 1) when run directly."""
    return int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1))


def train_model(cfg: TrainConfig, use_nouns: bool) -> Path:
    """Train one model (with or without nouns) under ``cfg.out``; return its checkpoint path."""
    rank, world = _dist_info()
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    device = torch.device(
        f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}" if torch.cuda.is_available() else "cpu"
    )
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.set_flush_denormal(True)  # denormal fp32 gradients made CPU steps ~100x slower
    seed_everything(cfg.seed)
    out_dir = Path(cfg.out) / MODEL_NAMES[use_nouns]
    out_dir.mkdir(parents=True, exist_ok=True)
    ckpt_path = out_dir / CHECKPOINT

    # Data: the split's clips, noun vectors when asked, a sampler that shards under DDP.
    root, csv = dataset_source(cfg.data)
    records = [r for r in read_annotations(csv) if (r.split or "train") == cfg.split]
    if cfg.max_clips:
        records = records[: cfg.max_clips]
    if not records:
        raise ValueError(f"{csv}: no clips in split {cfg.split!r}")
    encoder = NounEncoder(load_word_vectors(cfg.word_vectors or None)) if use_nouns else None
    ds = ClipDataset(
        records,
        root,
        frames=cfg.frames,
        size=cfg.size,
        fps=cfg.fps,
        streams=cfg.stream_list,
        noun_encoder=encoder,
        train=True,
        seed=cfg.seed,
        cache=cfg.cache,
        flow_spec=cfg.flow_spec if "flow" in cfg.stream_list else None,
    )
    sampler = (
        DistributedSampler(ds, num_replicas=world, rank=rank, seed=cfg.seed) if world > 1 else None
    )
    gen = torch.Generator().manual_seed(cfg.seed)  # the epochs' clip orders, nothing else
    drop_last = len(ds) > cfg.batch_size

    # Model, optimizer (Adam; weight_decay adds the L2 term's gradient), step schedule.
    spec = ModelSpec(
        variant=cfg.variant, streams=cfg.stream_list, noun_dim=encoder.dim if encoder else 0
    )
    model = MotionCodeNet(spec)
    for stream, path in (("rgb", cfg.rgb_init), ("flow", cfg.flow_init)):
        if path:
            model.load_backbone(stream, path)
    model = model.to(device)
    if cfg.bf16:
        model = model.to(memory_format=torch.channels_last_3d)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    scheduler = torch.optim.lr_scheduler.StepLR(
        optimizer, step_size=cfg.lr_step, gamma=cfg.lr_decay
    )
    data_fp = fingerprint(records, cfg)
    start_epoch, history = 0, []
    skip, skipped_losses = 0, []  # batches (and their losses) a mid-epoch checkpoint had done

    if cfg.resume and ckpt_path.exists():
        state = torch.load(ckpt_path, map_location=device, weights_only=False)
        if state["data_fingerprint"] != data_fp:
            raise ValueError(f"{ckpt_path}: trained on other data or input shape; start a new run")
        if state.get("flow") != ds.flow_record():
            raise ValueError(f"{ckpt_path}: trained with other flow ({state.get('flow')}); --flow")
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        start_epoch, history = state["epoch"] + 1, state["history"]
        torch.set_rng_state(state["torch_rng"])
        if "order_rng" in state:
            gen.set_state(state["order_rng"])
        partial = state.get("partial")
        if partial:
            start_epoch, skip = partial["epoch"], partial["batches"]
            skipped_losses = partial["losses"]
    net = model
    if world > 1:
        net = torch.nn.parallel.DistributedDataParallel(model, find_unused_parameters=True)

    from tqdm import tqdm

    def save(epoch_done: int, order_rng: torch.Tensor, partial: dict | None) -> None:
        """Write the checkpoint: ``epoch_done`` is the last whole epoch; ``partial`` the batches
        done of the next; ``order_rng`` the clip-order generator's state that epoch starts from."""
        save_atomic(
            {
                "model": model.state_dict(),
                "optimizer": optimizer.state_dict(),
                "scheduler": scheduler.state_dict(),
                "epoch": epoch_done,
                "history": history,
                "config": dataclasses.asdict(cfg),
                "spec": spec.to_dict(),
                "use_nouns": use_nouns,
                "word_vectors": cfg.word_vectors,
                "data_fingerprint": data_fp,
                "flow": ds.flow_record(),
                "torch_rng": torch.get_rng_state(),
                "order_rng": order_rng,
                "partial": partial,
            },
            ckpt_path,
        )

    last_save = time.monotonic()
    for epoch in range(start_epoch, cfg.epochs):
        frozen = epoch < cfg.freeze_epochs
        model.set_backbone_frozen(frozen)
        model.train()
        if frozen:
            model.backbones_eval()
        ds.set_epoch(epoch)
        epoch_rng = gen.get_state()
        if sampler is not None:
            sampler.set_epoch(epoch)
            order = list(sampler)
        else:
            order = torch.randperm(len(ds), generator=gen).tolist()
        per_epoch = len(order) // cfg.batch_size if drop_last else -(-len(order) // cfg.batch_size)
        done, losses = (skip, list(skipped_losses)) if epoch == start_epoch else (0, [])
        loader = DataLoader(
            Subset(ds, order[done * cfg.batch_size :]),
            batch_size=cfg.batch_size,
            shuffle=False,
            num_workers=cfg.workers,
            drop_last=drop_last,
            generator=torch.Generator().manual_seed(cfg.seed),  # leaves the global RNG alone
        )
        bar = tqdm(
            loader,
            desc=f"{MODEL_NAMES[use_nouns]} epoch {epoch + 1}/{cfg.epochs}",
            total=per_epoch,
            initial=done,
            disable=rank != 0,
            leave=False,
        )
        for batch in bar:
            inputs = {k: v.to(device) for k, v in batch.items() if isinstance(v, torch.Tensor)}
            target = inputs.pop("target")
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=cfg.bf16):
                logits = net(inputs)
            loss = sum(code_loss(lg, target, cfg.lambda_list) for lg in logits.values())
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
            done += 1
            bar.set_postfix(loss=f"{np.mean(losses[-20:]):.3f}")
            due = time.monotonic() - last_save >= 60.0 * cfg.checkpoint_minutes
            if rank == 0 and due and done < per_epoch:
                partial = {"epoch": epoch, "batches": done, "losses": losses}
                save(epoch - 1, epoch_rng, partial)
                last_save = time.monotonic()
        scheduler.step()
        mean_loss = _mean_across(np.mean(losses) if losses else float("nan"), world)
        history.append(
            {
                "epoch": epoch + 1,
                "loss": mean_loss,
                "lr": optimizer.param_groups[0]["lr"],
                "frozen": frozen,
            }
        )
        if rank == 0:
            save(epoch, gen.get_state(), None)
            last_save = time.monotonic()
            (out_dir / "history.json").write_text(json.dumps(history, indent=1))
            print(
                f"{MODEL_NAMES[use_nouns]} epoch {epoch + 1}/{cfg.epochs} loss {mean_loss:.4f}",
                flush=True,
            )
    if world > 1:
        dist.barrier()
    return ckpt_path


def _mean_across(value: float, world: int) -> float:
    """The mean of a per-process number over all DDP processes."""
    if world == 1:
        return float(value)
    t = torch.tensor([float(value)], dtype=torch.float64)
    dist.all_reduce(t)
    return float(t.item() / world)


def train(cfg: TrainConfig) -> list[Path]:
    """Train every model the config asks for (baseline and/or nouns); return checkpoint paths."""
    Path(cfg.out).mkdir(parents=True, exist_ok=True)
    (Path(cfg.out) / "config.json").write_text(json.dumps(dataclasses.asdict(cfg), indent=1))
    return [train_model(cfg, use_nouns) for use_nouns in cfg.noun_settings]
