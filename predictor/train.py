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
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import distributed as dist
from torch.utils.data import ConcatDataset, DataLoader, DistributedSampler, Subset

from mcenv.balance import BALANCE_MODES, component_weights
from predictor.augment import AugmentConfig
from predictor.config import READOUT, TrainConfig
from predictor.crop import needs_flow
from predictor.data import ClipDataset, replace_nouns
from predictor.evidence import AUX_FIELDS, evidence_targets, standardise
from predictor.model import ModelSpec, MotionCodeNet, aux_loss, code_loss
from predictor.nouns import NounEncoder, corrupt_nouns, load_word_vectors
from predictor.pairs import batch_pairs, pair_loss, pair_units
from predictor.runs import CHECKPOINT, merged_flow_record
from predictor.sources import (
    DataSource,
    OpenSource,
    assign_splits,
    dataset_source,
    mix_weights,
    mixed_order,
    open_source,
    source_names,
    split_record,
    write_splits,
)
from predictor.views import ViewsDataset, flat_records, group_views, parse_views

__all__ = ["dataset_source", "fingerprint", "open_sources", "train", "train_model"]

MODEL_NAMES = {False: "baseline", True: "nouns"}
"""Sub-folder of the run for the model trained without / with noun vectors."""

NOUN_NOISE_STREAM = 0x6E6F6973
"""Entropy mixed with the run's seed to draw which training clips get wrong nouns."""


FAST_BF16_FLAGS = ("avx512_bf16", "amx_bf16")
"""CPU flags (``/proc/cpuinfo``) of bf16 arithmetic in hardware: bf16 autocast is fast with one."""


def cpu_bf16_support(cpuinfo: str | None = None) -> bool | None:
    """Whether the CPU does bf16 arithmetic in hardware (AVX-512 BF16 or AMX), read from
    ``/proc/cpuinfo``'s flags (or ``cpuinfo``'s text); None where there is no such file."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return None
    flags = {f for line in cpuinfo.splitlines() if line.startswith("flags") for f in line.split()}
    return any(f in flags for f in FAST_BF16_FLAGS)


def balanced_order(targets: np.ndarray, gen: torch.Generator) -> list[int]:
    """One epoch's clip order (as many draws as clips, with replacement), weighted so that
    each component's values come about equally often (``mcenv.balance.component_weights``)."""
    w = torch.as_tensor(component_weights(targets), dtype=torch.float64)
    return torch.multinomial(w, len(w), replacement=True, generator=gen).tolist()


def noisy_noun_records(records: list, fraction: float, seed: int) -> list:
    """The paper's noisy nouns as training data: ``fraction`` of the clips, drawn from the
    seed, get wrong nouns from the split's own vocabulary (``nouns.corrupt_nouns``)."""
    vocab = sorted({n for r in records for n in r.nouns})
    rng = np.random.default_rng([NOUN_NOISE_STREAM, seed])
    return replace_nouns(records, corrupt_nouns([r.nouns for r in records], fraction, vocab, rng))


def fingerprint(records: list, cfg: TrainConfig, names: Sequence[str] = ()) -> str:
    """Hash of the training clips and their labels plus the input shape: resume checks it.
    With several sources each clip is keyed by its source's name (``names``, one per record),
    and the mixing weights count too."""
    h = hashlib.sha1()
    keyed = zip(names, records, strict=True) if names else (("", r) for r in records)
    for name, r in sorted(keyed, key=lambda nr: (nr[0], nr[1].uid)):
        h.update(f"{name + '/' if name else ''}{r.uid}|{r.motion_code}|".encode())
    h.update(f"{cfg.frames}|{cfg.size}|{cfg.fps}|{cfg.streams}".encode())
    if cfg.mix:
        h.update(f"|mix {cfg.mix}".encode())
    if cfg.crop != "centre":
        h.update(f"|crop {cfg.crop} from {cfg.crop_source}".encode())
    if cfg.augment or cfg.balance != "none" or cfg.noun_noise:
        h.update(f"|{cfg.augment}|{cfg.balance}|{cfg.noun_noise}".encode())
    if cfg.aux:
        h.update(f"|aux {cfg.aux}".encode())
    if cfg.pairs:
        h.update(f"|pairs {cfg.pairs}".encode())
    if cfg.views:
        h.update(f"|views {cfg.views}".encode())
    if cfg.readout != READOUT:
        h.update(f"|readout {cfg.readout}".encode())
    return h.hexdigest()[:16]


def open_sources(cfg: TrainConfig, sources: Sequence[DataSource] | None = None) -> list[OpenSource]:
    """The run's sources (``cfg.data`` alone when none are given), read and split."""
    sources = list(sources) if sources else [DataSource(cfg.data)]
    names = source_names(sources)
    return [
        assign_splits(open_source(s, n), cfg.split_by) for s, n in zip(sources, names, strict=True)
    ]


def training_clips(opened: OpenSource, cfg: TrainConfig) -> list:
    """A source's clips the run trains on: the training split, at most ``cfg.max_clips`` of
    them, and with ``cfg.views`` only episodes that have every view, each episode's clips one
    after another (``predictor.views``)."""
    records = opened.split(cfg.split)
    if cfg.max_clips:
        records = records[: cfg.max_clips]
    if not records:
        raise ValueError(f"{opened.csv}: no clips in split {cfg.split!r}")
    views = parse_views(cfg.views)
    return flat_records(group_views(records, views)) if views else records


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


def train_model(
    cfg: TrainConfig, use_nouns: bool, opened: Sequence[OpenSource] | None = None
) -> Path:
    """Train one model (with or without nouns) under ``cfg.out`` on the sources ``opened``
    (:func:`open_sources`; ``cfg.data`` when None); return its checkpoint path."""
    rank, world = _dist_info()
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    device = torch.device(
        f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}" if torch.cuda.is_available() else "cpu"
    )
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.set_flush_denormal(True)  # denormal fp32 gradients made CPU steps ~100x slower
    if cfg.bf16 and device.type == "cpu" and cpu_bf16_support() is False:
        warnings.warn(
            "--bf16 on a CPU without AVX-512 BF16 or AMX: autocast emulates bf16 there and "
            "trains far slower than fp32 (bench/bench_i3d.py measures it); drop --bf16",
            stacklevel=2,
        )
    seed_everything(cfg.seed)
    out_dir = Path(cfg.out) / MODEL_NAMES[use_nouns]
    out_dir.mkdir(parents=True, exist_ok=True)
    ckpt_path = out_dir / CHECKPOINT

    # Data: each source's training clips, noun vectors when asked, one concatenated dataset.
    opened = list(opened) if opened else open_sources(cfg)
    if cfg.balance not in BALANCE_MODES:
        raise ValueError(f"balance must be one of {', '.join(BALANCE_MODES)}, got {cfg.balance!r}")
    if not 0.0 <= cfg.noun_noise < 1.0:
        raise ValueError(f"noun_noise must be in [0, 1), got {cfg.noun_noise}")
    if cfg.balance != "none" and cfg.mix:
        raise ValueError("give --mix or --balance components, not both (each sets the order)")
    if cfg.aux < 0:
        raise ValueError(f"aux must be >= 0, got {cfg.aux}")
    if cfg.pairs < 0:
        raise ValueError(f"pairs must be >= 0, got {cfg.pairs}")
    if cfg.pairs and (cfg.balance != "none" or cfg.mix or cfg.views):
        raise ValueError("--pairs sets the clip order: give it without --balance, --mix, --views")
    if cfg.pairs and cfg.batch_size % 2:
        raise ValueError(f"--pairs needs an even --batch-size, got {cfg.batch_size}")
    per_source = [training_clips(o, cfg) for o in opened]
    views = parse_views(cfg.views)
    per_item = max(len(views), 1)  # clips per dataset item
    if use_nouns and cfg.noun_noise > 0:
        per_source = [noisy_noun_records(rs, cfg.noun_noise, cfg.seed) for rs in per_source]
    records = [r for rs in per_source for r in rs]
    names = [o.name for o, rs in zip(opened, per_source, strict=True) for _ in rs]
    names = names if len(opened) > 1 else []
    weights = mix_weights(cfg.mix, len(opened))
    encoder = NounEncoder(load_word_vectors(cfg.word_vectors or None)) if use_nouns else None
    aux, aux_scale = None, None  # per source: the physics targets, z-scored over all clips
    if cfg.aux:
        raw = [evidence_targets(rs, o.root) for o, rs in zip(opened, per_source, strict=True)]
        z, mean, std = standardise(np.concatenate(raw))
        aux = np.split(z, np.cumsum([len(r) for r in raw])[:-1])
        aux_scale = {"fields": list(AUX_FIELDS), "mean": mean.tolist(), "std": std.tolist()}
    parts = [
        _views_or_clips(
            views,
            ClipDataset(
                rs,
                o.root,
                frames=cfg.frames,
                size=cfg.size,
                fps=cfg.fps,
                streams=cfg.stream_list,
                noun_encoder=encoder,
                train=True,
                seed=cfg.seed,
                layout=o.layout,
                cache=cfg.cache,
                source_fps=o.source_fps,
                augment=AugmentConfig() if cfg.augment else None,
                flow_spec=cfg.flow_spec if needs_flow(cfg.stream_list, cfg.crop) else None,
                crop=cfg.crop,
                aux=aux[i] if aux is not None else None,
            ),
        )
        for i, (o, rs) in enumerate(zip(opened, per_source, strict=True))
    ]
    ds = parts[0] if len(parts) == 1 else ConcatDataset(parts)
    flow_record = merged_flow_record([p.flow_record() for p in parts], [o.name for o in opened])
    sampler = (
        DistributedSampler(ds, num_replicas=world, rank=rank, seed=cfg.seed)
        if world > 1 and weights is None
        else None
    )
    gen = torch.Generator().manual_seed(cfg.seed)  # the epochs' clip orders, nothing else
    drop_last = len(ds) > cfg.batch_size
    seeds = [r.seed for r in records]
    targets = np.array([r.target for r in records]) if cfg.pairs else None

    # Model, optimizer (Adam; weight_decay adds the L2 term's gradient), step schedule.
    spec = ModelSpec(
        variant=cfg.variant,
        streams=cfg.stream_list,
        noun_dim=encoder.dim if encoder else 0,
        aux_dim=len(AUX_FIELDS) if cfg.aux else 0,
        views=per_item,
        readout=cfg.readout,
    )
    model = MotionCodeNet(spec)
    for stream, path in (("rgb", cfg.rgb_init), ("flow", cfg.flow_init)):
        if path:
            model.load_backbone(stream, path)
    model = model.to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    scheduler = torch.optim.lr_scheduler.StepLR(
        optimizer, step_size=cfg.lr_step, gamma=cfg.lr_decay
    )
    data_fp = fingerprint(records, cfg, names)
    start_epoch, history = 0, []
    skip, skipped_losses = 0, []  # batches (and their losses) a mid-epoch checkpoint had done

    if cfg.resume and ckpt_path.exists():
        state = torch.load(ckpt_path, map_location=device, weights_only=False)
        if state["data_fingerprint"] != data_fp:
            raise ValueError(f"{ckpt_path}: trained on other data or input shape; start a new run")
        if state.get("flow") != flow_record:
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
                "flow": flow_record,
                "aux_scale": aux_scale,  # the auxiliary head's outputs are z-scores of these
                "torch_rng": torch.get_rng_state(),
                "order_rng": order_rng,
                "partial": partial,
            },
            ckpt_path,
        )

    last_save = time.monotonic()
    for epoch in range(start_epoch, cfg.epochs):
        frozen = bool(model.set_backbone_frozen(epoch < cfg.freeze_epochs))
        model.train()
        model.backbones_eval()
        for part in parts:
            part.set_epoch(epoch)
        epoch_rng = gen.get_state()
        if cfg.pairs:
            units = pair_units(seeds, gen)
            units = (units + units[: -len(units) % world])[rank::world]  # equal shards
            order = [i for u in units for i in u]
        elif cfg.balance == "components":
            order = balanced_order(np.array([r.target for r in records[::per_item]]), gen)
            order = (order + order[: -len(order) % world])[rank::world]  # equal shards
        elif weights is not None:
            order = mixed_order([len(p) for p in parts], weights, gen)
            order = (order + order[: -len(order) % world])[rank::world]  # equal shards
        elif sampler is not None:
            sampler.set_epoch(epoch)
            order = list(sampler)
        else:
            order = torch.randperm(len(ds), generator=gen).tolist()
        per_epoch = len(order) // cfg.batch_size if drop_last else -(-len(order) // cfg.batch_size)
        done, losses = (skip, list(skipped_losses)) if epoch == start_epoch else (0, [])
        aux_losses: list[float] = []  # this process's batches since the epoch (re)started
        pair_losses: list[float] = []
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
            target, aux_target = inputs.pop("target"), inputs.pop("aux", None)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=cfg.bf16):
                logits, aux_out = net(inputs, with_aux=True)
            loss = sum(code_loss(lg, target, cfg.lambda_list) for lg in logits.values())
            if aux_target is not None:
                physics = aux_loss(aux_out, aux_target)
                aux_losses.append(float(physics.detach()))
                loss = loss + cfg.aux * physics
            if cfg.pairs:
                first = done * cfg.batch_size
                positions = order[first : first + len(target)]
                alike = pair_loss(logits, batch_pairs(positions, seeds, targets))
                pair_losses.append(float(alike.detach()))
                loss = loss + cfg.pairs * alike
            if not torch.isfinite(loss):
                raise FloatingPointError(
                    f"training loss is {loss.item()} at epoch {epoch + 1}, batch {done + 1}: "
                    f"stopped before the step; {ckpt_path} holds the last checkpoint written "
                    "(--resume continues from it; a lower --lr, or without --bf16)"
                )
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
                **({"aux_loss": float(np.mean(aux_losses))} if aux_losses else {}),
                **({"pair_loss": float(np.mean(pair_losses))} if pair_losses else {}),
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


def _views_or_clips(views: tuple[str, ...], clips: ClipDataset) -> ClipDataset | ViewsDataset:
    """The clips as they are, or grouped into episodes of ``views`` (``predictor.views``)."""
    return ViewsDataset(clips, len(views)) if views else clips


def _mean_across(value: float, world: int) -> float:
    """The mean of a per-process number over all DDP processes."""
    if world == 1:
        return float(value)
    t = torch.tensor([float(value)], dtype=torch.float64)
    dist.all_reduce(t)
    return float(t.item() / world)


def train(cfg: TrainConfig, sources: Sequence[DataSource] | None = None) -> list[Path]:
    """Train every model the config asks for (baseline and/or nouns) on ``sources`` (``cfg.data``
    when None); record the config and each source's split; return checkpoint paths."""
    rank, _ = _dist_info()
    opened = open_sources(cfg, sources)
    trained = [training_clips(o, cfg) for o in opened]
    mix_weights(cfg.mix, len(opened))  # a bad --mix fails before any file is written
    Path(cfg.out).mkdir(parents=True, exist_ok=True)
    if rank == 0:
        (Path(cfg.out) / "config.json").write_text(json.dumps(dataclasses.asdict(cfg), indent=1))
        entries = [split_record(o, t) for o, t in zip(opened, trained, strict=True)]
        write_splits(cfg.out, entries, mix_weights(cfg.mix, len(opened)))
    return [train_model(cfg, use_nouns, opened) for use_nouns in cfg.noun_settings]
