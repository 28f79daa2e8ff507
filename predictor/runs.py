"""Load trained runs back: a run folder holds ``baseline/`` and/or ``nouns/``, each with a
``checkpoint.pt`` that records how to rebuild its model and its noun encoder."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from predictor.model import ModelSpec, MotionCodeNet
from predictor.nouns import NounEncoder, load_word_vectors

CHECKPOINT = "checkpoint.pt"
MODEL_DIRS = ("baseline", "nouns")


class RunError(ValueError):
    """A run folder or checkpoint that cannot be loaded; the message names the file."""


@dataclass
class LoadedModel:
    """A trained model ready for inference, with the config it was trained under."""

    name: str
    net: MotionCodeNet
    spec: ModelSpec
    config: dict
    encoder: NounEncoder | None
    epoch: int


def load_checkpoint(path: Path, encoder_cache: dict | None = None) -> LoadedModel:
    """Rebuild one model from its checkpoint; a wrong shape or a missing key is one clear line."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # noqa: BLE001 - any unreadable file is the same user error
        raise RunError(f"{path}: not a readable checkpoint ({type(err).__name__})") from err
    if not isinstance(state, dict) or "spec" not in state or "model" not in state:
        raise RunError(f"{path}: not a motion-code checkpoint (no 'spec'/'model' entries)")
    spec = ModelSpec.from_dict(state["spec"])
    net = MotionCodeNet(spec)
    own = net.state_dict()
    for key, value in state["model"].items():
        if key not in own:
            raise RunError(f"{path}: unexpected weight {key}")
        if tuple(own[key].shape) != tuple(value.shape):
            raise RunError(
                f"{path}: {key} has shape {tuple(value.shape)}, the model "
                f"{spec.variant} wants {tuple(own[key].shape)}"
            )
    missing = sorted(set(own) - set(state["model"]))
    if missing:
        raise RunError(f"{path}: missing weight {missing[0]} ({len(missing)} missing)")
    net.load_state_dict(state["model"])
    net.eval()
    torch.set_flush_denormal(True)
    encoder = None
    if spec.noun_dim:
        source = state.get("word_vectors") or None
        cache = encoder_cache if encoder_cache is not None else {}
        if source not in cache:
            cache[source] = NounEncoder(load_word_vectors(source))
        encoder = cache[source]
        if encoder.dim != spec.noun_dim:
            raise RunError(
                f"{path}: trained with {spec.noun_dim}-d word vectors, "
                f"{source or 'the default'} has {encoder.dim}"
            )
    name = "nouns" if spec.noun_dim else "baseline"
    return LoadedModel(name, net, spec, dict(state["config"]), encoder, int(state["epoch"]))


def load_run(run: str | Path) -> dict[str, LoadedModel]:
    """Every model in a run folder (or the one checkpoint a path names), by name."""
    run = Path(run)
    if run.is_file():
        m = load_checkpoint(run)
        return {m.name: m}
    if not run.is_dir():
        raise RunError(f"{run}: no such run folder or checkpoint")
    paths = [run / d / CHECKPOINT for d in MODEL_DIRS if (run / d / CHECKPOINT).exists()]
    if (run / CHECKPOINT).exists():
        paths.append(run / CHECKPOINT)
    if not paths:
        raise RunError(
            f"{run}: no checkpoint (expected baseline/{CHECKPOINT} or nouns/{CHECKPOINT})"
        )
    cache: dict = {}
    models = [load_checkpoint(p, cache) for p in paths]
    return {m.name: m for m in models}
