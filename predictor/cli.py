"""The ``predictor`` command: train, evaluate and predict motion codes from videos."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from mcenv.commandline import OneLineParser, UsageError, run_command
from predictor.config import TrainConfig, add_dataclass_args, from_namespace


def _cmd_train(args: argparse.Namespace) -> int:
    from predictor.train import train

    cfg = from_namespace(TrainConfig, args)
    if not cfg.data:
        raise UsageError("predictor train: --data is required")
    for path in train(cfg):
        print(f"checkpoint: {path}")
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from predictor.evaluate import evaluate, evaluate_splits, summary_markdown
    from predictor.metrics import table_markdown

    out = args.out or f"{args.checkpoint.rstrip('/')}/eval-{args.split}"
    if args.split == "auto":
        results = evaluate_splits(
            args.checkpoint,
            args.data,
            out=out,
            batch_size=args.batch_size,
            seed=args.seed,
            max_clips=args.max_clips,
        )
        for split, result in results.items():
            print(f"## {split}")
            print(table_markdown(result["table"], result["n_clips"]))
        print(summary_markdown(results))
        print(f"written under {out}: results.* and per_code.md per split, summary.md")
        return 0
    result = evaluate(
        args.checkpoint,
        args.data,
        split=args.split,
        out=out,
        batch_size=args.batch_size,
        seed=args.seed,
        max_clips=args.max_clips,
    )
    print(table_markdown(result["table"], result["n_clips"]))
    if result["top_confusions"]:
        print("most frequent confusions (true -> predicted, clips):")
        for c in result["top_confusions"][:5]:
            print(f"  {c['true']} -> {c['predicted']}: {c['count']}")
    print(f"written under {out}: results.md, results.json, results.csv, confusion_*.png")
    return 0


def _cmd_predict(args: argparse.Namespace) -> int:
    from predictor.api import load

    nouns = [n.strip() for n in args.nouns.split(",") if n.strip()] if args.nouns else None
    pred = load(args.checkpoint).predict_video(args.video, nouns=nouns)
    if args.json:
        print(json.dumps(pred.to_dict(), indent=1))
    else:
        print(pred.report())
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The command's parser; each subcommand sets ``func``."""
    p = OneLineParser(prog="predictor", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    s = sub.add_parser(
        "train",
        help="train the two-stream model (the paper's recipe by default)",
        description=TrainConfig.__doc__,
    )
    add_dataclass_args(s, TrainConfig)
    s.set_defaults(func=_cmd_train)

    s = sub.add_parser("eval", help="the paper's accuracy table for a trained run on a split")
    s.add_argument("--data", required=True, help="dataset folder (manifest.csv) or annotation CSV")
    s.add_argument("--checkpoint", required=True, help="run folder (or one checkpoint.pt)")
    s.add_argument(
        "--split",
        default="auto",
        help="split to evaluate; auto (default): test and every held-out split found "
        "(heldout_codes, heldout_objects, heldout_appearance, heldout_views), side by side",
    )
    s.add_argument("--out", default="", help="where to write tables and pictures")
    s.add_argument("--batch-size", type=int, default=8)
    s.add_argument("--max-clips", type=int, default=0, help="evaluate at most this many clips")
    s.add_argument("--seed", type=int, default=0, help="seed for the 20%% wrong nouns")
    s.set_defaults(func=_cmd_eval)

    s = sub.add_parser("predict", help="predict the motion code of one video")
    s.add_argument("video", help="a video file (mp4, avi, ...)")
    s.add_argument("--checkpoint", required=True, help="run folder (or one checkpoint.pt)")
    s.add_argument("--nouns", default="", help="object words, comma-separated: knife,bread")
    s.add_argument("--json", action="store_true", help="print JSON instead of text")
    s.set_defaults(func=_cmd_predict)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; return its exit status."""
    return run_command("predictor", build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
