"""The paper's motion-code model: an I3D stream per modality, optional noun vector concatenated to
its features, five classifier heads; late fusion averages the streams' per-head probabilities."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import torch
from torch import nn

from mcenv.taxonomy import NUM_CLASSES, MotionCode
from predictor.config import READOUT
from predictor.i3d import CheckpointError, build_i3d, load_i3d_checkpoint, read_state_dict

IN_CHANNELS: dict[str, int] = {"rgb": 3, "flow": 2}
"""Input channels per visual stream: RGB frames, and (u, v) optical flow."""

NOUNS_ONLY = "nouns"
"""Name of the auxiliary stream that sees only the noun vector (the table's nouns-only row)."""


@dataclass(frozen=True)
class ModelSpec:
    """What a checkpoint needs to rebuild the model."""

    variant: str = "small"
    streams: tuple[str, ...] = ("rgb", "flow")
    noun_dim: int = 0
    dropout: float = 0.5
    aux_dim: int = 0
    """Auxiliary regression outputs per visual stream (``predictor.evidence``; 0: none)."""
    views: int = 1
    """Views of one episode read together (``predictor.views``): each stream's input is then
    (B, V, C, T, H, W), and the features are pooled over the views before the heads."""
    readout: str = READOUT
    """The backbone endpoint the heads read (its map averaged over time and space); an earlier
    one than Mixed_5c leaves the later blocks unused (kept, so checkpoints load as before)."""

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping) -> ModelSpec:
        return cls(
            variant=str(d["variant"]),
            streams=tuple(d["streams"]),
            noun_dim=int(d["noun_dim"]),
            dropout=float(d["dropout"]),
            aux_dim=int(d.get("aux_dim", 0)),
            views=int(d.get("views", 1)),
            readout=str(d.get("readout", READOUT)),
        )


class CodeHeads(nn.Module):
    """Five linear classifiers, one per motion-code component (5, 2, 3, 3, 2 classes)."""

    def __init__(self, in_features: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.dropout = nn.Dropout(dropout)
        self.heads = nn.ModuleList(nn.Linear(in_features, n) for n in NUM_CLASSES)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = self.dropout(x)
        return [head(x) for head in self.heads]


class VisualStream(nn.Module):
    """One I3D backbone and its heads; nouns, when given, are concatenated to the features.
    With ``aux_dim`` a linear head on the visual features alone also regresses the clip's
    physics (``predictor.evidence``), a training signal only: prediction never reads it."""

    def __init__(
        self,
        variant: str,
        in_channels: int,
        noun_dim: int,
        dropout: float,
        aux_dim: int = 0,
        readout: str = READOUT,
    ) -> None:
        super().__init__()
        self.backbone = build_i3d(variant, in_channels=in_channels, num_classes=400)
        self.readout = readout
        features = self.backbone.endpoint_channels(readout)
        self.noun_dim = noun_dim
        self.heads = CodeHeads(features + noun_dim, dropout)
        self.aux = nn.Linear(features, aux_dim) if aux_dim else None
        self.backbone_frozen = False
        self.pretrained = False  # set by MotionCodeNet.load_backbone

    def visual_features(self, clip: torch.Tensor) -> torch.Tensor:
        """(B, features): the readout endpoint's map averaged over time and space. ``clip`` is
        (B, C, T, H, W), or (B, V, C, T, H, W) for V views of each episode: the backbone runs on
        every view and each feature keeps its largest value over the views (view pooling)."""
        with torch.set_grad_enabled(torch.is_grad_enabled() and not self.backbone_frozen):
            if clip.dim() == 6:
                b, v = clip.shape[:2]
                feats = self.backbone.extract_features(clip.flatten(0, 1), self.readout)
                return feats.view(b, v, -1).amax(dim=1)
            return self.backbone.extract_features(clip, self.readout)

    def head_input(self, feats: torch.Tensor, nouns: torch.Tensor | None) -> torch.Tensor:
        """What the heads read: the visual features, with the noun vector after them when the
        model was trained with nouns."""
        if not self.noun_dim:
            return feats
        if nouns is None:
            raise ValueError("this model was trained with nouns: pass a noun vector")
        return torch.cat([feats, nouns.to(feats.dtype)], dim=1)

    def forward(
        self, clip: torch.Tensor, nouns: torch.Tensor | None = None
    ) -> tuple[list[torch.Tensor], torch.Tensor | None]:
        """(the five heads' logits, the auxiliary regression or None) for ``clip`` as
        :meth:`visual_features` takes it."""
        feats = self.visual_features(clip)
        aux = self.aux(feats) if self.aux is not None else None
        return self.heads(self.head_input(feats, nouns)), aux


class MotionCodeNet(nn.Module):
    """Two-stream I3D with noun vectors and five heads per stream (plus a nouns-only stream)."""

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__()
        unknown = [s for s in spec.streams if s not in IN_CHANNELS]
        if unknown or not spec.streams:
            raise ValueError(
                f"streams must be a subset of {sorted(IN_CHANNELS)}, got {spec.streams}"
            )
        self.spec = spec
        self.streams = nn.ModuleDict(
            {
                s: VisualStream(
                    spec.variant,
                    IN_CHANNELS[s],
                    spec.noun_dim,
                    spec.dropout,
                    spec.aux_dim,
                    spec.readout,
                )
                for s in spec.streams
            }
        )
        self.nouns_only = CodeHeads(spec.noun_dim) if spec.noun_dim else None

    def load_backbone(self, stream: str, path: str) -> None:
        """Initialise a stream's I3D from a pytorch-i3d checkpoint (rgb_imagenet.pt,
        flow_imagenet.pt, rgb_charades.pt, ...): strict, so only the "full" variant takes one.
        The Kinetics/Charades logits are not used by the heads and are set aside."""
        if stream not in self.streams:
            raise ValueError(f"no {stream} stream in this model (streams: {self.spec.streams})")
        state = read_state_dict(path)
        backbone = self.streams[stream].backbone
        logits = {str(k).removeprefix("module."): v for k, v in state.items()}.get(
            "logits.conv3d.weight"
        )
        own_classes = backbone.num_classes
        if isinstance(logits, torch.Tensor) and logits.shape[0] != own_classes:
            backbone.replace_logits(int(logits.shape[0]))
        try:
            load_i3d_checkpoint(backbone, state)
        except CheckpointError as err:
            hint = ""
            if self.spec.variant != "full":
                hint = f"; pytorch-i3d checkpoints fit --variant full, not {self.spec.variant}"
            raise CheckpointError(f"{path} ({stream} stream): {err}{hint}") from err
        finally:
            if backbone.num_classes != own_classes:
                backbone.replace_logits(own_classes)
        self.streams[stream].pretrained = True

    def heads_of(self, stream: str) -> Sequence[nn.Linear]:
        """The five linear heads of a visual stream, one per component (what a refit sets)."""
        return list(self.streams[stream].heads.heads)

    def set_backbone_frozen(self, frozen: bool) -> tuple[str, ...]:
        """Freeze the pretrained I3D backbones (no gradients: the recipe's first epochs train
        their heads only); return the frozen streams. A backbone trained from scratch never
        freezes: heads on its random features would only spend the epochs."""
        for s in self.streams.values():
            s.backbone_frozen = frozen and s.pretrained
        return tuple(name for name, s in self.streams.items() if s.backbone_frozen)

    def backbones_eval(self) -> None:
        """Put the frozen backbones' BatchNorm in eval mode, so they stay fixed."""
        for s in self.streams.values():
            if s.backbone_frozen:
                s.backbone.eval()

    def forward(
        self, batch: Mapping[str, torch.Tensor], with_aux: bool = False
    ) -> dict[str, list[torch.Tensor]] | tuple[dict, dict[str, torch.Tensor]]:
        """Logits per stream and head: {"rgb": [5 tensors], "flow": [...], "nouns": [...]};
        ``with_aux`` (training) also returns each visual stream's auxiliary regression,
        {"rgb": (B, aux_dim), ...}, empty for a model without one."""
        nouns = batch.get("nouns") if self.spec.noun_dim else None
        out, aux = {}, {}
        for s, m in self.streams.items():
            views = batch[s].shape[1] if batch[s].dim() == 6 else 1
            if views != self.spec.views:
                raise ValueError(
                    f"this model reads {self.spec.views} view(s) of an episode together; "
                    f"its {s} input has {views}"
                )
            out[s], a = m(batch[s], nouns)
            if a is not None:
                aux[s] = a
        if self.nouns_only is not None and nouns is not None:
            out[NOUNS_ONLY] = self.nouns_only(nouns)
        return (out, aux) if with_aux else out


def head_inputs(net: MotionCodeNet, batch: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Per visual stream, what its heads read for ``batch`` (features and nouns): the fixed
    inputs a refit of the heads is fitted on (``predictor.refit``)."""
    nouns = batch.get("nouns") if net.spec.noun_dim else None
    return {s: m.head_input(m.visual_features(batch[s]), nouns) for s, m in net.streams.items()}


def code_loss(
    logits: Sequence[torch.Tensor], target: torch.Tensor, weights: Sequence[float] = (1.0,) * 5
) -> torch.Tensor:
    """sum_i lambda_i * CE_i over the five heads; ``target`` is (B, 5) component indices."""
    return sum(
        w * nn.functional.cross_entropy(lg.float(), target[:, i])
        for i, (lg, w) in enumerate(zip(logits, weights, strict=True))
    )


def aux_loss(aux: Mapping[str, torch.Tensor], target: torch.Tensor) -> torch.Tensor:
    """Mean squared error of every stream's auxiliary regression against ``target`` (B, A),
    summed over the streams (each stream is taught the physics on its own)."""
    return sum(nn.functional.mse_loss(a.float(), target) for a in aux.values())


def probabilities(logits: Mapping[str, Sequence[torch.Tensor]]) -> dict[str, list[torch.Tensor]]:
    """Softmax per stream and head, plus ``"fused"``: the mean over the visual streams."""
    probs = {s: [torch.softmax(lg.float(), dim=1) for lg in heads] for s, heads in logits.items()}
    visual = [s for s in probs if s in IN_CHANNELS]
    if visual:
        probs["fused"] = [
            torch.stack([probs[s][i] for s in visual]).mean(dim=0) for i in range(len(NUM_CLASSES))
        ]
    return probs


def decode(head_probs: Sequence[torch.Tensor]) -> torch.Tensor:
    """(B, 5) component indices: each head's argmax. Every combination is one of the 180 codes."""
    return torch.stack([p.argmax(dim=1) for p in head_probs], dim=1)


def decode_codes(head_probs: Sequence[torch.Tensor]) -> list[MotionCode]:
    """Decoded MotionCodes, one per clip."""
    return [MotionCode.from_components(*map(int, row)) for row in decode(head_probs).tolist()]
