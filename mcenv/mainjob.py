"""The main job, end to end on a small default: generate a code-first dataset (each clip's code
drawn first, then a scene that performs it) with held-out codes and a held-out head-camera
range, train a small predictor, evaluate it on the in-distribution test and on each held-out
split, score it on fresh demos of the trained codes from unseen seeds, and write every result
under one folder."""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path


@dataclass
class MainConfig:
    """Sizes of the end-to-end run (budget: 30 minutes on 2 CPU cores; README: the time taken)."""

    out: str = "out/main"
    clips: int = 1000
    """Clips to generate. At 112 px (the motion crop's source) a code-first clip takes about
    twice the generation time it does at 64 px, so the job has fewer clips than it had without
    the crop (1,500); docs/experiments.md: 1,000 clips with the crop read fresh demos of the
    trained codes as well as 2,000 without it (45.8 against 44.9% whole code, 20 epochs)."""
    score_clips: int = 111
    seed: int = 0
    workers: int = 2
    size: int = 64
    """The model's frame side."""
    crop: str = "motion"
    """``predictor train --crop``: ``motion`` cuts each clip to the square around where its flow
    moves, from frames generated at ``source_size`` (docs/experiments.md: on the same 1,000
    episodes, test 24.7 -> 36.4% whole code, held-out codes 17.4 -> 20.7%, the far ``top``
    camera from chance to 11%); ``centre`` generates at ``size`` and sees the whole frame."""
    source_size: int = 112
    """Frame side the clips are generated (and flow made) at for the motion crop."""
    frames: int = 32
    """Frames the model sees per clip, spread over it. Composed clips run 3-26 s at 6 fps (19-156
    frames): 8 frames sampled one every 1-3 s, slower than any repetition, and the recurrence
    head stayed at chance (48% on test); with 32 it read 83% (the README has both runs)."""
    variant: str = "tiny"
    """``predictor train --variant``: ``tiny`` (0.8 M parameters), ``small`` (3.1 M) or ``full``
    (12.3 M, the paper's I3D: the one that takes the published checkpoints below)."""
    rgb_init: str = ""
    """``predictor train --rgb-init``: a pytorch-i3d checkpoint (``rgb_imagenet.pt``) for the
    ``full`` RGB backbone; its first 3 epochs then train the heads only."""
    flow_init: str = ""
    """``predictor train --flow-init``: the same for the flow backbone (``flow_imagenet.pt``)."""
    bf16: bool = False
    """``predictor train --bf16``: bf16 autocast, for CPUs with AVX-512 BF16 or AMX
    (``bench/bench_i3d.py`` measures it; far slower where the CPU has neither)."""
    epochs: int = 18
    """An epoch of ``tiny`` at 32x64 px over the ~740 train clips takes about a minute on 2
    cores once the clips are cached (the backbone in channels_last_3d; the first, which decodes
    them and finds each crop box, about 100 s): with 18 the whole job took 1,644 s here
    (generation 322 s, training 1,250 s), inside the 30-minute budget; 12 took 1,155 s."""
    batch_size: int = 8
    lr: float = 1e-3
    """Higher than the paper's 3e-4: a tiny I3D from scratch in a few epochs (no pretrained
    backbone to preserve); the paper's recipe stays the ``predictor train`` default, and is the
    one to give (``--lr 3e-4``) when fine-tuning the published checkpoints."""
    codes: str = "all"
    """The codes clips are drawn from (``mcenv generate --codes``): ``all`` is every code a
    composed motion performs; ``tasks`` is the scripted tasks (task-first)."""
    balance: str = "none"
    """``mcenv generate --balance``: ``none`` draws codes uniformly (every code about equally
    often, so each held-out code has test clips), ``components`` balances each component's
    values instead (some codes then get one clip or none at this size)."""
    contrast: int = 1
    """``mcenv generate --contrast``: clips per episode context, each group under codes one
    component apart (1: every clip its own context)."""
    holdout_codes: str = "12"
    """Codes never trained on (``mcenv generate --holdout-codes``): K drawn from the seed, or a
    comma-separated list. 12 of the composed codes (the issue's minimum; 113 codes when
    written) leaves about 100 for training while every component value stays in train (the
    draw guarantees it); with ``codes="tasks"`` give 3 or so of the table's 20."""
    holdout_views: bool = True
    """Also show the test episodes from the held-out head-camera range (``ego-heldout``)."""
    augment: bool = False
    """Train with ``predictor.augment`` (crop, colour, tempo)."""
    refit: bool = True
    """After training, refit the heads on the plain training clips (``predictor refit``: each
    component's L2 weight chosen on val, about 80 s) and evaluate that run (``run-refit``):
    18 epochs leave the jointly trained heads short of the features (docs/experiments.md: on
    the default job, test 28.6 -> 50.6% whole code, held-out codes 13.0 -> 19.6, fresh demos
    44.1 -> 58.6; with 12 epochs the refit reads 32.5 / 7.6 / 37.8, so the epochs stay)."""
    nouns: str = "off"
    """Models to train (``predictor train --nouns``): ``off`` (without noun vectors, the
    headline), ``on`` or ``both``. One model is what fits the 30-minute budget: training one
    took 1,250 s of the default job's 1,644 s on 2 cores, and ``both`` trains two."""

    @property
    def frame_size(self) -> int:
        """The side clips are generated at: ``source_size`` for the motion crop, else ``size``."""
        return self.source_size if self.crop == "motion" else self.size


class _Stages:
    """Prints each stage as ``[elapsed] k/n name``."""

    def __init__(self, total: int) -> None:
        self.started, self.total, self.done = time.monotonic(), total, 0

    def __call__(self, name: str, numbered: bool = True) -> None:
        if numbered:
            self.done += 1
            name = f"{self.done}/{self.total} {name}"
        print(f"[{time.monotonic() - self.started:7.1f} s] {name}", flush=True)


def _spread(s: dict) -> str:
    return f"{s['min']}-{s['max']} (median {s['median']:g})"


def _trained(gen, held: tuple[str, ...]) -> dict:
    """The fresh demos' choice of clips: the trained codes (code-first) or the tasks that
    declare no held-out code (task-first); nothing held out, everything."""
    from mcenv.dataset import chosen_codes
    from mcenv.scoring import tasks_for_codes
    from mcenv.tasks import TASKS

    if gen.code_first:
        return {"codes": ",".join(c for c in chosen_codes(gen) if c not in held)}
    skip = set(tasks_for_codes(held))
    return {"tasks": tuple(t for t in TASKS if t not in skip)} if held else {}


def _refit(run: Path, out: Path) -> dict:
    """``predictor refit`` of ``run`` into ``out``, unless a finished refit of the same
    checkpoints is there (its report is written last); one cut short, or made from checkpoints
    since retrained, is redone (it takes a minute or two). The report."""
    import shutil

    from predictor.refit import REPORT, checkpoint_digests, refit_run, report_lines

    if (out / REPORT).exists():
        report = json.loads((out / REPORT).read_text())
        if report.get("checkpoints") == checkpoint_digests(run):
            return report
    shutil.rmtree(out, ignore_errors=True)
    report = refit_run(run, out)
    print("\n".join(report_lines(report, brief=True)), flush=True)
    return report


TRAINED_HEADS = "trained_heads"
"""Results folder (and summary key) of the run's own heads, before the refit: the refit lifts the
trained codes on every run tried but moved the codes never trained on either way (README)."""
TRAINED_HEADS_TITLE = "The trained heads, before the refit (`--no-refit` evaluates only these):"


def _check_no_stale_run(out: Path, clips: int) -> None:
    """Refuse, before any stage, a ``--clips`` other than the one ``out``'s run was trained on:
    the data would grow (``mcenv generate``) and training then stop on a run of other data; the
    run is the user's to move, never removed here."""
    from mcenv.dataset import requested_clips

    had = requested_clips(out / "data")
    if had is not None and had != clips and (out / "run").exists():
        raise ValueError(
            f"{out} holds a run trained on its {had} clips; --clips {clips} would retrain it: "
            f"move {out / 'run'} and {out / 'run-refit'} away (the data then grows to {clips}), "
            "or give a new --out"
        )


def _check_inits(cfg: MainConfig) -> None:
    """Load each checkpoint to start from into a backbone of the job's variant before any
    stage, so a missing file or one of another layout stops the job before it generates."""
    from predictor.model import ModelSpec, MotionCodeNet

    for stream, path in (("rgb", cfg.rgb_init), ("flow", cfg.flow_init)):
        if path:
            spec = ModelSpec(variant=cfg.variant, streams=(stream,))
            MotionCodeNet(spec).load_backbone(stream, path)


def run_main(cfg: MainConfig) -> Path:
    """Run every stage (each resumes if interrupted); return the results folder."""
    from mcenv.dataset import CARD, GenerateConfig, generate, resolve_holdouts
    from mcenv.pictures import contact_sheet
    from predictor.config import TrainConfig
    from predictor.evaluate import evaluate, evaluate_splits, summary_markdown
    from predictor.metrics import result_markdown
    from predictor.train import train

    _check_inits(cfg)
    stage = _Stages(6 if cfg.refit else 5)
    out = Path(cfg.out)
    results = out / "results"
    results.mkdir(parents=True, exist_ok=True)

    gen = GenerateConfig(
        out=str(out / "data"),
        clips=cfg.clips,
        seed=cfg.seed,
        size=cfg.frame_size,
        flow=True,
        holdout_codes=cfg.holdout_codes,
        holdout_views=cfg.holdout_views,
        codes=cfg.codes,
        balance=cfg.balance,
        contrast=cfg.contrast,
    )
    _check_no_stale_run(out, cfg.clips)
    held = resolve_holdouts(gen).codes
    source = "scripted tasks" if cfg.codes == "tasks" else f"codes {cfg.codes} (code-first)"
    stage(
        f"generating {cfg.clips} clips of {source} with flow under {out / 'data'} "
        f"(held-out codes: {', '.join(held) or 'none'})",
    )
    generate(gen, workers=cfg.workers)

    stage(f"training the {cfg.variant} two-stream predictor for {cfg.epochs} epochs")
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
            resume=True,
            seed=cfg.seed,
            augment=cfg.augment,
            nouns=cfg.nouns,
            crop=cfg.crop,
            crop_source=cfg.frame_size,  # read only for the motion crop
            bf16=cfg.bf16,
            rgb_init=cfg.rgb_init,
            flow_init=cfg.flow_init,
        )
    )
    run, refit = out / "run", None
    if cfg.refit:
        stage("refitting the heads on the plain training clips")
        run, refit = out / "run-refit", _refit(out / "run", out / "run-refit")

    stage(f"evaluating {run.name} on the test split and every held-out split")
    splits = evaluate_splits(run, out / "data", out=results)
    before = None
    if refit is not None:
        before = evaluate_splits(out / "run", out / "data", out=results / TRAINED_HEADS)

    stage(f"scoring on {cfg.score_clips} fresh demos of the trained codes")
    fresh = GenerateConfig(
        out=str(out / "score-data"),
        clips=cfg.score_clips,
        seed=cfg.seed + 1_000_003,
        size=cfg.frame_size,
        flow=True,
        **_trained(gen, held),
    )
    generate(fresh, workers=cfg.workers)
    scored = evaluate(run, out / "score-data", split=None, out=results / "fresh")
    if before is not None:
        fresh_before = results / TRAINED_HEADS / "fresh"
        before["fresh_demos"] = evaluate(out / "run", out / "score-data", None, out=fresh_before)

    stage("contact sheet")
    contact_sheet(out / "data", results / "contact_sheet.png")
    rows = {**splits, "fresh_demos": scored}
    seconds = round(time.monotonic() - stage.started, 1)
    card = json.loads((out / "data" / CARD).read_text())
    summary = {
        "config": asdict(cfg),
        "seconds": seconds,
        "run": str(run),
        "refit": refit,
        "trained_heads": before,
        "held_out_codes": list(held),
        "variety": card["variety"],
        **rows,
    }
    (results / "summary.json").write_text(json.dumps(summary, indent=1))
    table = summary_markdown(rows)
    variety = card["variety"]
    note = (
        f"held-out codes: {', '.join(held) or 'none'}; "
        f"contexts per code {_spread(variety['contexts_per_code_spread'])}, "
        f"codes per object set {_spread(variety['codes_per_object_set_spread'])}; "
        f"wall time {seconds:.0f} s\n"
    )
    if before is not None:
        table += f"\n{TRAINED_HEADS_TITLE}\n\n" + summary_markdown(before)
    (results / "summary.md").write_text(table + "\n" + note)
    test = splits["test"]
    print(result_markdown(test))
    print(table)
    print(note, end="")
    stage(f"done: results under {results}", numbered=False)
    return results
