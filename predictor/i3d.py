"""Inflated Inception-V1 (I3D), the paper's video backbone, laid out so pytorch-i3d's published
checkpoints load into it unchanged.

The module names, state-dict keys, TF "SAME" padding and BatchNorm settings follow pytorch-i3d's
``InceptionI3d`` (Carreira & Zisserman, "Quo Vadis, Action Recognition?", 2017), so
``rgb_imagenet.pt``, ``flow_imagenet.pt`` (2 input channels) and ``rgb_charades.pt`` (157 classes)
load with ``strict=True`` through :func:`load_i3d_checkpoint`. Smaller variants for CPU training
scale every width (:data:`I3D_VARIANTS`, :func:`build_i3d`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple, TypeVar

import torch
import torch.nn.functional as F
from torch import nn

BN_EPS = 1e-3  # TF Inception's epsilon, which the published weights were trained with
BN_MOMENTUM = 0.01  # pytorch-i3d's momentum (TF's moving-average decay of 0.99)
CHANNEL_MULTIPLE = 8  # scaled widths are rounded to this so convs stay SIMD friendly
MIN_FRAMES = 8  # time is strided by 8 before Mixed_5c: a shorter clip is mostly padding there
MIN_SIZE = 32  # space is strided by 32 before Mixed_5c: a smaller frame is mostly padding there
LOGITS_WINDOW = 2  # frames of Mixed_5c each logit averages: the reference's AvgPool3d([2, 7, 7])
CHANNELS_LAST = torch.channels_last_3d  # oneDNN's fast layout: fp32 fwd+bwd 1.4-2.0x on the CPU
BF16_UNSAFE_FRAMES = 2
"""Input frames at which a conv with a temporal kernel runs in fp32 under CPU bf16 autocast:
oneDNN's bf16 backward of a 3-frame kernel over 2 frames gives non-finite gradients for about
a fifth of random inputs (torch 2.13; any other frame count tried, 1-8, gives none). Mixed_5
sees 2 frames at the paper's 16 (tests/test_i3d.py)."""


class Conv(NamedTuple):
    """A Unit3D layer: output channels, kernel and stride (T, H, W)."""

    channels: int
    kernel: tuple[int, int, int]
    stride: tuple[int, int, int]


class Pool(NamedTuple):
    """A "SAME"-padded max pool: kernel and stride (T, H, W)."""

    kernel: tuple[int, int, int]
    stride: tuple[int, int, int]


class Mixed(NamedTuple):
    """An Inception module's widths: 1x1 | 1x1 -> 3x3 | 1x1 -> 3x3 | pool -> 1x1."""

    b0: int
    b1a: int
    b1b: int
    b2a: int
    b2b: int
    b3b: int


# The backbone in order, as Inception-V1 inflated by Carreira & Zisserman (the reference's widths).
LAYOUT: tuple[tuple[str, Conv | Pool | Mixed], ...] = (
    ("Conv3d_1a_7x7", Conv(64, (7, 7, 7), (2, 2, 2))),
    ("MaxPool3d_2a_3x3", Pool((1, 3, 3), (1, 2, 2))),
    ("Conv3d_2b_1x1", Conv(64, (1, 1, 1), (1, 1, 1))),
    ("Conv3d_2c_3x3", Conv(192, (3, 3, 3), (1, 1, 1))),
    ("MaxPool3d_3a_3x3", Pool((1, 3, 3), (1, 2, 2))),
    ("Mixed_3b", Mixed(64, 96, 128, 16, 32, 32)),
    ("Mixed_3c", Mixed(128, 128, 192, 32, 96, 64)),
    ("MaxPool3d_4a_3x3", Pool((3, 3, 3), (2, 2, 2))),
    ("Mixed_4b", Mixed(192, 96, 208, 16, 48, 64)),
    ("Mixed_4c", Mixed(160, 112, 224, 24, 64, 64)),
    ("Mixed_4d", Mixed(128, 128, 256, 24, 64, 64)),
    ("Mixed_4e", Mixed(112, 144, 288, 32, 64, 64)),
    ("Mixed_4f", Mixed(256, 160, 320, 32, 128, 128)),
    ("MaxPool3d_5a_2x2", Pool((2, 2, 2), (2, 2, 2))),
    ("Mixed_5b", Mixed(256, 160, 320, 32, 128, 128)),
    ("Mixed_5c", Mixed(384, 192, 384, 48, 128, 128)),
)
HEAD_ENDPOINTS = ("Logits", "Predictions")


class ClipShapeError(ValueError):
    """A clip batch the backbone cannot take (wrong rank, channels, or too small)."""


class CheckpointError(ValueError):
    """A checkpoint that is unreadable or does not match the model's state dict."""


def same_padding(
    size: Sequence[int], kernel: Sequence[int], stride: Sequence[int]
) -> tuple[tuple[int, int], ...]:
    """TF "SAME" padding (front, back) per dimension for this input size, extra cell at the back."""
    pads = []
    for n, k, s in zip(size, kernel, stride, strict=True):
        total = max(k - (s if n % s == 0 else n % s), 0)
        pads.append((total // 2, total - total // 2))
    return tuple(pads)


def _pad(x: torch.Tensor, pads: tuple[tuple[int, int], ...]) -> torch.Tensor:
    """Zero-pad the last three dims; F.pad wants (W, H, T) order, front then back."""
    return F.pad(x, [p for front_back in reversed(pads) for p in front_back])


def _symmetric(pads: tuple[tuple[int, int], ...]) -> tuple[int, ...] | None:
    """The per-dimension padding when ``pads`` puts as much in front as behind, else None: such
    padding can go to the conv or pool itself instead of a padded copy of the input."""
    if all(front == back for front, back in pads):
        return tuple(front for front, _ in pads)
    return None


def _cpu_bf16(x: torch.Tensor) -> bool:
    """Whether ``x``'s convolutions run in CPU bf16 autocast."""
    return x.device.type == "cpu" and torch.is_autocast_enabled("cpu")


class Unit3D(nn.Module):
    """Conv3d with "SAME" padding computed from each input, then BatchNorm and ReLU if enabled.

    Symmetric padding (every stride-1 conv) goes to the convolution itself: the same zeros without
    copying the input into a padded tensor first (4% of a ``tiny`` fwd+bwd's CPU at 32x64x64)."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel: tuple[int, int, int] = (1, 1, 1),
        stride: tuple[int, int, int] = (1, 1, 1),
        batch_norm: bool = True,
        activation: bool = True,
    ) -> None:
        super().__init__()
        self.kernel, self.stride, self.activation = kernel, stride, activation
        self.conv3d = nn.Conv3d(in_channels, out_channels, kernel, stride, bias=not batch_norm)
        self.bn = nn.BatchNorm3d(out_channels, BN_EPS, BN_MOMENTUM) if batch_norm else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.kernel[0] > 1 and x.shape[2] == BF16_UNSAFE_FRAMES and _cpu_bf16(x):
            with torch.autocast("cpu", enabled=False):
                return self._forward(x.float())
        return self._forward(x)

    def _forward(self, x: torch.Tensor) -> torch.Tensor:
        pads = same_padding(x.shape[2:], self.kernel, self.stride)
        padding = _symmetric(pads)
        if padding is not None:
            conv = self.conv3d
            x = F.conv3d(x, conv.weight, conv.bias, conv.stride, padding)
        else:
            x = self.conv3d(_pad(x, pads))
        if self.bn is not None:
            x = self.bn(x)
        return F.relu(x) if self.activation else x


class MaxPool3dSame(nn.Module):
    """Max pool with "SAME" zero padding, like the reference (inputs are post-ReLU, so >= 0).

    Symmetric padding goes to the pool itself: its implicit padding never wins a max over inputs
    >= 0, so the result equals zero padding without copying the input."""

    def __init__(self, kernel: tuple[int, int, int], stride: tuple[int, int, int]) -> None:
        super().__init__()
        self.kernel, self.stride = kernel, stride

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        pads = same_padding(x.shape[2:], self.kernel, self.stride)
        padding = _symmetric(pads)
        if padding is not None:
            return F.max_pool3d(x, self.kernel, self.stride, padding)
        return F.max_pool3d(_pad(x, pads), self.kernel, self.stride)


class InceptionModule(nn.Module):
    """Four parallel branches concatenated on channels (the reference's b0 ... b3b names)."""

    def __init__(self, in_channels: int, w: Mixed) -> None:
        super().__init__()
        self.b0 = Unit3D(in_channels, w.b0)
        self.b1a = Unit3D(in_channels, w.b1a)
        self.b1b = Unit3D(w.b1a, w.b1b, (3, 3, 3))
        self.b2a = Unit3D(in_channels, w.b2a)
        self.b2b = Unit3D(w.b2a, w.b2b, (3, 3, 3))
        self.b3a = MaxPool3dSame((3, 3, 3), (1, 1, 1))
        self.b3b = Unit3D(in_channels, w.b3b)
        self.out_channels = w.b0 + w.b1b + w.b2b + w.b3b

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat(
            [self.b0(x), self.b1b(self.b1a(x)), self.b2b(self.b2a(x)), self.b3b(self.b3a(x))], 1
        )


def scale_width(channels: int, width: float) -> int:
    """Channels times the width multiplier, to the nearest multiple of 8 (halves up, at least 8)."""
    multiples = math.floor(channels * width / CHANNEL_MULTIPLE + 0.5)
    return max(CHANNEL_MULTIPLE, multiples * CHANNEL_MULTIPLE)


class InceptionI3d(nn.Module):
    """Inception-V1 I3D; pytorch-i3d's state-dict layout, with these documented differences.

    - ``dropout`` is the drop probability (the reference hands its ``dropout_keep_prob`` to
      ``nn.Dropout`` as p; at the default 0.5 the two agree).
    - The logits pool is sized to the feature map: a (2, H', W') average with stride 1, or
      (1, H', W') when Mixed_5c has one frame. At 224x224 that is the reference's
      ``AvgPool3d([2, 7, 7])`` with identical numerics; unlike it, any clip with T >= 8 and
      H, W >= 32 works. Smaller clips, or the wrong channel count, raise :class:`ClipShapeError`.
    - ``forward(x)`` gives logits (B, num_classes, T'') as the reference does, T'' = max(T' - 1, 1)
      for the T' = ceil(T / 8) frames of Mixed_5c; ``(B, num_classes, T'', 1, 1)`` when
      ``spatial_squeeze`` is False (which the reference crashes on). :meth:`clip_logits` gives one
      (B, num_classes) row per clip: the logits of :meth:`extract_features`, equal to
      ``forward(x).mean(2)`` whenever T' <= 2 (e.g. T = 16).
    - :meth:`extract_features` gives the (B, C) mean over Mixed_5c's whole map (C = 1024 at
      width 1.0); the reference returns the (B, C, T'', 1, 1) sliding pool instead.
    - A ``final_endpoint`` before "Logits" builds the backbone up to it and ``forward`` returns
      that endpoint's map; "Predictions" builds the same model as "Logits", as in the reference.
    - ``width`` scales every channel count (:func:`scale_width`); 1.0 is the published layout.
      ``name`` is kept for the reference's signature; it names nothing in the state dict.
    - ``channels_last`` (default) keeps the convolutions' weights and activations in
      ``torch.channels_last_3d``, the layout oneDNN convolves fastest (``bench/bench_i3d.py``);
      the state dict's keys, shapes and values are the same, and outputs come back contiguous.
    """

    VALID_ENDPOINTS = tuple(name for name, _ in LAYOUT) + HEAD_ENDPOINTS

    def __init__(
        self,
        num_classes: int = 400,
        spatial_squeeze: bool = True,
        final_endpoint: str = "Logits",
        name: str = "inception_i3d",
        in_channels: int = 3,
        dropout: float = 0.5,
        width: float = 1.0,
        channels_last: bool = True,
    ) -> None:
        if final_endpoint not in self.VALID_ENDPOINTS:
            raise ValueError(
                f"unknown final endpoint {final_endpoint!r}; one of {self.VALID_ENDPOINTS}"
            )
        if num_classes < 1 or in_channels < 1:
            raise ValueError(
                f"need num_classes, in_channels >= 1, got {num_classes}, {in_channels}"
            )
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout is a drop probability in [0, 1), got {dropout}")
        if not width > 0.0:
            raise ValueError(f"width multiplier must be positive, got {width}")
        super().__init__()
        self.name, self.in_channels, self.width = name, in_channels, width
        self.channels_last = channels_last
        self.spatial_squeeze, self.final_endpoint = spatial_squeeze, final_endpoint
        channels = in_channels
        self._channels: dict[str, int] = {}  # each endpoint's map channels, as built
        for endpoint, spec in LAYOUT:
            if isinstance(spec, Conv):
                layer = Unit3D(
                    channels, scale_width(spec.channels, width), spec.kernel, spec.stride
                )
                channels = layer.conv3d.out_channels
            elif isinstance(spec, Pool):
                layer = MaxPool3dSame(spec.kernel, spec.stride)
            else:
                layer = InceptionModule(channels, Mixed(*(scale_width(c, width) for c in spec)))
                channels = layer.out_channels
            self.add_module(endpoint, layer)
            self._channels[endpoint] = channels
            if endpoint == final_endpoint:
                break
        self.endpoints = tuple(self._modules)
        self.num_features = channels
        self.dropout = nn.Dropout(dropout)
        self.logits: Unit3D | None = None
        self.num_classes: int | None = None
        if final_endpoint in HEAD_ENDPOINTS:
            self.replace_logits(num_classes)
        if channels_last:
            self.to(memory_format=CHANNELS_LAST)

    def replace_logits(self, num_classes: int) -> None:
        """Put a fresh (B, C) -> num_classes layer on top, e.g. to fine-tune a Kinetics model."""
        if self.final_endpoint not in HEAD_ENDPOINTS:
            raise ValueError(f"model ends at {self.final_endpoint}, it has no logits to replace")
        if num_classes < 1:
            raise ValueError(f"need num_classes >= 1, got {num_classes}")
        ref = next(self.parameters())
        self.num_classes = num_classes
        logits = Unit3D(self.num_features, num_classes, batch_norm=False, activation=False)
        layout = CHANNELS_LAST if self.channels_last else torch.contiguous_format
        self.logits = logits.to(device=ref.device, dtype=ref.dtype, memory_format=layout)

    def check_clip(self, x: torch.Tensor) -> None:
        """Raise ClipShapeError unless x is a (B, in_channels, T >= 8, H >= 32, W >= 32) batch."""
        if x.dim() != 5:
            raise ClipShapeError(
                f"expected a clip batch (B, C, T, H, W), got shape {tuple(x.shape)}"
            )
        _, c, t, h, w = x.shape
        if c != self.in_channels:
            raise ClipShapeError(f"clip has {c} channels, this model takes {self.in_channels}")
        if t < MIN_FRAMES or h < MIN_SIZE or w < MIN_SIZE:
            raise ClipShapeError(
                f"clip of {t} frames at {h}x{w} is too small: I3D needs T >= {MIN_FRAMES}"
                f" and H, W >= {MIN_SIZE}"
            )

    def feature_map(self, x: torch.Tensor, endpoint: str | None = None) -> torch.Tensor:
        """The final endpoint's map (B, C, T', H', W'), Mixed_5c for a full model, or an
        earlier ``endpoint``'s (the later layers not run)."""
        return self._mixed_5c(x, endpoint).contiguous()

    def _mixed_5c(self, x: torch.Tensor, until: str | None = None) -> torch.Tensor:
        """The final endpoint's map (or ``until``'s, the layers after it not run) in the
        backbone's own memory layout."""
        self.check_clip(x)
        if until is not None and until not in self.endpoints:
            raise ValueError(f"no endpoint {until!r} in this backbone; one of {self.endpoints}")
        if self.channels_last:
            x = x.contiguous(memory_format=CHANNELS_LAST)
        for endpoint in self.endpoints:
            x = self._modules[endpoint](x)
            if endpoint == until:
                break
        return x

    def extract_features(self, x: torch.Tensor, endpoint: str | None = None) -> torch.Tensor:
        """Pooled clip features (B, C): the mean over the final endpoint's time and space, or
        over an earlier ``endpoint``'s (e.g. "Mixed_4f"; the later layers are then not run)."""
        return self._mixed_5c(x, endpoint).mean((2, 3, 4))

    def endpoint_channels(self, endpoint: str) -> int:
        """Channels of an endpoint's map (what :meth:`extract_features` gives there)."""
        if endpoint not in self._channels:
            raise ValueError(f"no endpoint {endpoint!r} in this backbone; one of {self.endpoints}")
        return self._channels[endpoint]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (B, num_classes, T'') as the reference gives them (see the class docstring)."""
        x = self._mixed_5c(x)
        if self.logits is None:
            return x.contiguous()
        t, h, w = x.shape[2:]
        x = F.avg_pool3d(x, (min(LOGITS_WINDOW, t), h, w), stride=1)
        x = self.logits(self.dropout(x)).contiguous()
        return x.squeeze(4).squeeze(3) if self.spatial_squeeze else x

    def clip_logits(self, x: torch.Tensor) -> torch.Tensor:
        """One row of logits per clip (B, num_classes): the logits of extract_features(x)."""
        if self.logits is None:
            raise ValueError(f"model ends at {self.final_endpoint}, it has no logits")
        features = self.extract_features(x)[:, :, None, None, None]
        return self.logits(self.dropout(features)).flatten(1)


@dataclass(frozen=True)
class I3DVariant:
    """A named backbone size and the clip shape it is meant to see."""

    width: float  # channel multiplier (scale_width)
    frames: int  # frames per clip
    size: int  # square frame side in pixels
    about: str


# Sizes from torch.utils.flop_counter at batch 1, 400 classes (FLOPs = 2 x multiply-adds).
I3D_VARIANTS: dict[str, I3DVariant] = {
    "full": I3DVariant(
        width=1.0,
        frames=16,
        size=224,
        about="the published layout (12.7 M parameters), what rgb/flow_imagenet.pt load into;"
        " 55.6 GFLOPs per 16x224x224 clip, 14.0 at 112x112; 16 frames = 2.7 s at 6 fps",
    ),
    "small": I3DVariant(
        width=0.5,
        frames=16,
        size=112,
        about="half width (3.3 M parameters): 4.3 GFLOPs per 16x112x112 clip",
    ),
    "tiny": I3DVariant(
        width=0.25,
        frames=8,
        size=64,
        about="quarter width (0.92 M parameters): 0.25 GFLOPs per 8x64x64 clip, for smoke tests"
        " and minutes-long CPU runs",
    ),
}


def build_i3d(
    variant: str = "full",
    in_channels: int = 3,
    num_classes: int = 400,
    dropout: float = 0.5,
    final_endpoint: str = "Logits",
    channels_last: bool = True,
) -> InceptionI3d:
    """An InceptionI3d of a named I3D_VARIANTS entry; 3 input channels for RGB, 2 for flow.

    ``final_endpoint="Mixed_5c"`` gives a headless backbone for extract_features alone.
    """
    if variant not in I3D_VARIANTS:
        raise ValueError(f"unknown I3D variant {variant!r}; one of {sorted(I3D_VARIANTS)}")
    return InceptionI3d(
        num_classes,
        final_endpoint=final_endpoint,
        in_channels=in_channels,
        dropout=dropout,
        width=I3D_VARIANTS[variant].width,
        channels_last=channels_last,
    )


Model = TypeVar("Model", bound=nn.Module)
PARALLEL_WRAPPERS = (nn.DataParallel, nn.parallel.DistributedDataParallel)


def read_state_dict(source: str | os.PathLike[str] | Mapping) -> Mapping:
    """The state dict itself, or the one torch.load reads from a path (tensors only, on CPU);
    CheckpointError naming the file when it is missing, unreadable or not a state dict."""
    if isinstance(source, Mapping):
        return source
    if not os.path.isfile(source):
        raise CheckpointError(f"{source}: no such checkpoint file")
    try:
        state = torch.load(source, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for a damaged file
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(f"{source}: not a readable torch checkpoint ({reason})") from err
    if not isinstance(state, Mapping):
        raise CheckpointError(f"{source}: holds a {type(state).__name__}, not a state dict")
    return state


def _first_mismatch(model_state: Mapping, state: Mapping) -> list[str]:
    """One line per differing key, model order first, then keys the model does not have."""
    problems = []
    for key, value in model_state.items():
        if key not in state:
            problems.append(f"{key}: missing from checkpoint, model {tuple(value.shape)}")
        elif not isinstance(state[key], torch.Tensor):
            problems.append(f"{key}: checkpoint holds a {type(state[key]).__name__}, not a tensor")
        elif state[key].shape != value.shape:
            ours, theirs = tuple(value.shape), tuple(state[key].shape)
            problems.append(f"{key}: checkpoint {theirs}, model {ours}")
    problems += [f"{key}: unexpected in checkpoint" for key in state if key not in model_state]
    return problems


def load_i3d_checkpoint(
    model: Model, path_or_state_dict: str | os.PathLike[str] | Mapping
) -> Model:
    """Load a pytorch-i3d checkpoint strictly, dropping DataParallel's ``module.`` prefix.

    A DataParallel or DistributedDataParallel model is loaded through its ``module``.
    Checkpoints saved before BatchNorm counted batches lack ``num_batches_tracked``; the model's
    own counters are kept for those. Any other difference raises CheckpointError naming the
    first differing key and both shapes.
    """
    target = model.module if isinstance(model, PARALLEL_WRAPPERS) else model
    raw = read_state_dict(path_or_state_dict)
    state = {str(key).removeprefix("module."): value for key, value in raw.items()}
    model_state = target.state_dict()
    for key, value in model_state.items():
        if key.endswith("num_batches_tracked") and key not in state:
            state[key] = value
    problems = _first_mismatch(model_state, state)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise CheckpointError(problems[0] + more)
    try:
        target.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise CheckpointError(str(err).strip().splitlines()[0]) from err
    return model
