"""Load trained runs back: a run folder holds ``baseline/`` and/or ``nouns/``, each with a
``checkpoint.pt`` that records how to rebuild its model and its noun encoder."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from predictor.config import source_size
from predictor.crop import needs_flow
from predictor.flow import FlowMismatch, FlowSpec, default_method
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
    flow: dict | None = None
    """How the run's flow was made (``predictor.flow.FlowSpec.to_dict``); None before runs
    recorded it."""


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
    config = dict(state["config"])
    flow = state.get("flow") if needs_flow(spec.streams, config.get("crop", "centre")) else None
    return LoadedModel(name, net, spec, config, encoder, int(state["epoch"]), flow)


def run_flow_spec(
    model: LoadedModel, asked: str | None = None, new_video: bool = False
) -> FlowSpec | None:
    """How flow must be made for ``model``: its recorded spec (None when it has no flow stream,
    or read precomputed flow frames; with ``new_video``, where flow must be computed, that is a
    FlowMismatch). ``asked`` (a ``--flow`` name) must be the recorded method.

    A run trained before runs recorded their flow is read as DIS at its fps and size (what
    ``predictor train`` computed where opencv-contrib was absent), with a warning.
    """
    cfg = model.config
    if not needs_flow(model.spec.streams, cfg.get("crop", "centre")):
        return None
    flow = model.flow
    if flow is not None and flow.get("method") == "mixed":
        records = _source_records(flow)
        computed = [r for r in records if r.get("method") != "frames"]
        flow = computed[0] if computed else records[0]
    if flow is None:
        import warnings

        warnings.warn(
            f"{model.name} model records no flow method (trained before runs recorded it): "
            "reading it as DIS",
            stacklevel=2,
        )
        spec = FlowSpec(default_method(), cfg["fps"], source_size(cfg))
    elif flow.get("method") == "frames" and asked is None and not new_video:
        return None
    else:
        spec = FlowSpec.from_dict(flow, f"the {model.name} model")
    if asked is not None and asked != spec.method.name:
        raise FlowMismatch(
            f"the {model.name} model was trained on {spec.describe()}; --flow {asked} would "
            "give it other flow inputs"
        )
    if abs(spec.fps - cfg["fps"]) > 1e-6 or spec.size != source_size(cfg):
        raise FlowMismatch(f"the {model.name} model's flow record {flow} disagrees with "
                           f"its config ({cfg['fps']} fps, {source_size(cfg)} px)")  # fmt: skip
    return spec


def merged_flow_record(records: list[dict | None], names: list[str]) -> dict | None:
    """A run's flow record for its sources: theirs when they agree, else each source's by name
    (a mix of generated clips, whose flow is computed, and precomputed EPIC flow frames)."""
    if all(r == records[0] for r in records):
        return records[0]
    return {"method": "mixed", "sources": dict(zip(names, records, strict=True))}


def _source_records(flow: dict) -> list[dict]:
    """The flow records a run was trained on: one, or each source's of a mixed run."""
    return list(flow["sources"].values()) if flow.get("method") == "mixed" else [flow]


def check_flow_record(model: LoadedModel, record: dict | None, what: str) -> None:
    """FlowMismatch when ``what`` (a dataset) makes flow other than ``model`` recorded."""
    if model.flow is not None and record not in _source_records(model.flow):
        raise FlowMismatch(
            f"{what} gives flow {record}, the {model.name} model was trained on {model.flow}"
        )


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
