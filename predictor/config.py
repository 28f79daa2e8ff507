"""One config dataclass for training (CleanRL style): its field docs are the ``--help`` text."""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass, field
from typing import Any

READOUT = "Mixed_5c"
"""The endpoint the heads read by default: the backbone's last (the paper's model)."""


def _f(default: Any, help: str) -> Any:
    return field(default=default, metadata={"help": help})


@dataclass
class TrainConfig:
    """Training recipe; defaults are the paper's (Adam 3e-4, x0.6 every 5 epochs, backbone frozen
    for 3 epochs, L2 weight decay, 50 epochs, frames at 6 fps)."""

    data: str = _f("", "dataset folder (manifest.csv) or an annotation CSV")
    out: str = _f("runs/predictor", "run folder: checkpoints, history, config")
    variant: str = _f("small", "I3D variant: full (published checkpoints), small, tiny")
    streams: str = _f("rgb,flow", "visual streams, comma-separated: rgb, flow")
    nouns: str = _f("both", "train with noun vectors: on, off, or both (two models)")
    word_vectors: str = _f(
        "", "word vectors file (word2vec .bin/.txt, gensim .kv); '' = GloVe 50-d"
    )
    rgb_init: str = _f("", "pytorch-i3d checkpoint for the RGB I3D (e.g. rgb_imagenet.pt; full)")
    flow_init: str = _f("", "pytorch-i3d checkpoint for the flow I3D (flow_imagenet.pt; full)")
    epochs: int = _f(50, "epochs")
    batch_size: int = _f(8, "clips per batch (per process under torchrun)")
    lr: float = _f(3e-4, "Adam learning rate")
    lr_decay: float = _f(0.6, "learning-rate factor applied every lr_step epochs")
    lr_step: int = _f(5, "epochs between learning-rate decays")
    freeze_epochs: int = _f(
        3, "epochs with the pretrained I3D backbones frozen (heads only; from scratch: none)"
    )
    weight_decay: float = _f(1e-5, "L2 weight decay")
    lambdas: str = _f("1,1,1,1,1", "loss weight per head: interaction..passive")
    frames: int = _f(16, "frames per clip fed to the model")
    size: int = _f(112, "frame side in pixels")
    fps: float = _f(6.0, "frames sampled per second of video")
    flow: str = _f(
        "dis", "optical flow: dis (OpenCV's DIS) or tvl1 (needs opencv-contrib-python-headless)"
    )
    crop: str = _f(
        "centre",
        "spatial crop: centre (the whole frame) or motion (one square per clip around its flow, "
        "cut from frames of --crop-source px)",
    )
    crop_source: int = _f(
        0, "with --crop motion: short side (px) the crop is cut from and flow made at (0: --size)"
    )
    split: str = _f("train", "manifest split to train on")
    split_by: str = _f(
        "video", "without a split column: split 80/10/10 by video or participant (recorded)"
    )
    mix: str = _f("", "sampling weight per --data source, comma-separated (e.g. 0.5,0.5)")
    max_clips: int = _f(0, "use at most this many training clips per source (0 = all)")
    augment: bool = _f(
        False, "augment training clips: resized crop, colour jitter, temporal jitter, speed"
    )
    balance: str = _f("none", "clip sampling: none, or components (balanced per component)")
    noun_noise: float = _f(0.0, "train the nouns model with this fraction of wrong nouns")
    aux: float = _f(
        0.0,
        "weight of an auxiliary loss: each visual stream also regresses the clip's physics "
        "(path extents, cycles, contact; generated datasets only; 0: off)",
    )
    pairs: float = _f(
        0.0,
        "weight of a pair loss: the clips of one episode seed whose codes are one component "
        "apart (mcenv generate --contrast 2) share a batch, and every other head is taught to "
        "read the two alike (0: off)",
    )
    views: str = _f(
        "",
        "views of each episode read together, e.g. ego,third (a dataset generated with "
        "--cameras ego,third; '' = every clip on its own)",
    )
    readout: str = _f(
        READOUT,
        "I3D endpoint the heads read, averaged over time and space (e.g. Mixed_4f: the blocks "
        "after it unused)",
    )
    seed: int = _f(0, "seed for weights, sampling and augmentation")
    workers: int = _f(0, "DataLoader worker processes")
    threads: int = _f(0, "torch CPU threads (0 = torch's default)")
    cache: bool = _f(True, "keep decoded clips in memory after the first epoch (~2 MB a clip)")
    bf16: bool = _f(
        False,
        "bf16 autocast: faster where the CPU has AMX, about 30x slower on an AVX2-only CPU "
        "(bench/bench_i3d.py)",
    )
    resume: bool = _f(False, "continue from the run's last checkpoint")
    checkpoint_minutes: float = _f(
        10.0, "also checkpoint within an epoch this often (minutes; 0: after every batch)"
    )

    @property
    def stream_list(self) -> tuple[str, ...]:
        return tuple(s.strip() for s in self.streams.split(",") if s.strip())

    @property
    def flow_spec(self):
        """How flow is computed for this run (``predictor.flow.FlowSpec``): the method, at the
        run's fps and frame size."""
        from predictor.flow import FlowSpec, flow_method

        return FlowSpec(flow_method(self.flow), self.fps, source_size(dataclasses.asdict(self)))

    @property
    def lambda_list(self) -> tuple[float, ...]:
        vals = tuple(float(x) for x in self.lambdas.split(","))
        if len(vals) != 5:
            raise ValueError(f"lambdas needs 5 comma-separated weights, got {self.lambdas!r}")
        return vals

    @property
    def noun_settings(self) -> tuple[bool, ...]:
        """Which models to train: (False,) baseline, (True,) nouns, or both."""
        table = {"on": (True,), "off": (False,), "both": (False, True)}
        if self.nouns not in table:
            raise ValueError(f"nouns must be on, off or both, got {self.nouns!r}")
        return table[self.nouns]


def source_size(config: dict) -> int:
    """The short side a run reads frames and makes flow at: ``crop_source`` for a motion crop,
    else the model's ``size`` (a run config as a dict; runs before crops read ``size``)."""
    if config.get("crop", "centre") == "motion" and config.get("crop_source"):
        return int(config["crop_source"])
    return int(config["size"])


def add_dataclass_args(
    parser: argparse.ArgumentParser, cls: type, skip: tuple[str, ...] = ()
) -> None:
    """Add one ``--flag`` per dataclass field, with its metadata help and default."""
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        flag = "--" + f.name.replace("_", "-")
        help_text = f"{f.metadata.get('help', '')} (default: {f.default!r})"
        if f.type in ("bool", bool):
            parser.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=f.default, help=help_text
            )
        else:
            kind = {"int": int, "float": float, "str": str}[str(f.type)]
            parser.add_argument(flag, type=kind, default=f.default, help=help_text)


def from_namespace(cls: type, ns: argparse.Namespace, **overrides: Any) -> Any:
    """Build the dataclass from parsed args (fields it has), then apply overrides."""
    names = {f.name for f in dataclasses.fields(cls)}
    values = {k: v for k, v in vars(ns).items() if k in names}
    values.update(overrides)
    return cls(**values)
