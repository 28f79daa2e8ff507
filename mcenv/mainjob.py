"""The main job, end to end on a small default: generate a dataset, train a small predictor,
evaluate it, score it on fresh demos from unseen seeds, and write every result under one folder."""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path


@dataclass
class MainConfig:
    """Sizes of the end-to-end run (the defaults took 11 minutes on 2 CPU cores; budget 30)."""

    out: str = "out/main"
    clips: int = 1000
    score_clips: int = 111
    seed: int = 0
    workers: int = 2
    size: int = 64
    frames: int = 8
    variant: str = "tiny"
    epochs: int = 12
    batch_size: int = 8
    lr: float = 1e-3
    """Higher than the paper's 3e-4: a tiny I3D from scratch in a few epochs (no pretrained
    backbone to preserve); the paper's recipe stays the ``predictor train`` default."""


def _stage(name: str, started: float) -> None:
    print(f"[{time.monotonic() - started:7.1f} s] {name}", flush=True)


def run_main(cfg: MainConfig) -> Path:
    """Run every stage (each resumes if interrupted); return the results folder."""
    from mcenv.dataset import GenerateConfig, generate
    from mcenv.pictures import contact_sheet
    from predictor.config import TrainConfig
    from predictor.evaluate import evaluate
    from predictor.metrics import table_markdown
    from predictor.train import train

    t0 = time.monotonic()
    out = Path(cfg.out)
    results = out / "results"
    results.mkdir(parents=True, exist_ok=True)

    _stage(f"1/5 generating {cfg.clips} clips with flow under {out / 'data'}", t0)
    gen = GenerateConfig(
        out=str(out / "data"), clips=cfg.clips, seed=cfg.seed, size=cfg.size, flow=True
    )
    generate(gen, workers=cfg.workers)

    _stage(f"2/5 training the {cfg.variant} two-stream predictor for {cfg.epochs} epochs", t0)
    train(
        TrainConfig(
            data=str(out / "data"),
            out=str(out / "run"),
            variant=cfg.variant,
            epochs=cfg.epochs,
            batch_size=cfg.batch_size,
            frames=cfg.frames,
            size=cfg.size,
            lr=cfg.lr,
            lr_step=max(1, cfg.epochs // 3),
            freeze_epochs=1,
            resume=True,
            seed=cfg.seed,
        )
    )

    _stage("3/5 evaluating on the test split", t0)
    test = evaluate(out / "run", out / "data", split="test", out=results / "test")

    _stage(f"4/5 scoring on {cfg.score_clips} fresh demos from unseen seeds", t0)
    fresh = GenerateConfig(
        out=str(out / "score-data"),
        clips=cfg.score_clips,
        seed=cfg.seed + 1_000_003,
        size=cfg.size,
        flow=True,
    )
    generate(fresh, workers=cfg.workers)
    scored = evaluate(out / "run", out / "score-data", split=None, out=results / "fresh")

    _stage("5/5 contact sheet", t0)
    contact_sheet(out / "data", results / "contact_sheet.png")
    summary = {
        "config": asdict(cfg),
        "seconds": round(time.monotonic() - t0, 1),
        "test": test,
        "fresh_demos": scored,
    }
    (results / "summary.json").write_text(json.dumps(summary, indent=1))
    print(table_markdown(test["table"], test["n_clips"]))
    print(
        f"fresh demos, fused whole-code accuracy: "
        f"{_fused(scored, 'Entire code'):.1f}% (within one bit "
        f"{_fused(scored, 'Entire code with 1 bit off'):.1f}%)"
    )
    _stage(f"done: results under {results}", t0)
    return results


def _fused(result: dict, row: str) -> float:
    block = result["table"].get("Nouns") or result["table"]["Baseline"]
    return float(block["Fused"][row])
