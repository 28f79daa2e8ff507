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
    from predictor.evaluate import evaluate
    from predictor.metrics import table_markdown

    out = args.out or f"{args.checkpoint.rstrip('/')}/eval-{args.split}"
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
    predictor = load(args.checkpoint, flow=args.flow or None)
    clip = predictor.read(args.video, nouns, args.fps)
    windows = predictor.predict_windows(clip, nouns, args.window, args.stride or None)
    if args.json:
        out = {
            "video": args.video,
            "source_fps": round(clip.source_fps, 4),
            "duration": round(clip.duration, 4),
            "model_fps": predictor.pick(nouns).config["fps"],
            "windows": [w.to_dict() for w in windows],
        }
        if len(windows) == 1:
            out.update(windows[0].to_dict())
        print(json.dumps(out, indent=1))
    elif len(windows) == 1:
        print(windows[0].report())
    else:
        for w in windows:
            motions = "; ".join(w.motions) or "none in the paper's table"
            print(f"{w.start:.2f}-{w.end:.2f} s  {w.code}  {motions}")
        print(f"({len(windows)} windows, {windows[0].model} model, {windows[0].stream} stream)")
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
    s.add_argument("--split", default="test", help="split to evaluate (default: test)")
    s.add_argument("--out", default="", help="where to write tables and pictures")
    s.add_argument("--batch-size", type=int, default=8)
    s.add_argument("--max-clips", type=int, default=0, help="evaluate at most this many clips")
    s.add_argument("--seed", type=int, default=0, help="seed for the 20%% wrong nouns")
    s.set_defaults(func=_cmd_eval)

    s = sub.add_parser(
        "predict",
        help="predict the motion code of one video",
        description="Any frame rate (resampled to the model's by the frames' timestamps), any "
        "size (short side scaled to the model's, centre square kept), any length (windows).",
    )
    s.add_argument("video", help="a video (mp4, avi, webm, mov, mkv) or a folder of frames")
    s.add_argument("--checkpoint", required=True, help="run folder (or one checkpoint.pt)")
    s.add_argument("--nouns", default="", help="object words, comma-separated: knife,bread")
    s.add_argument("--json", action="store_true", help="print JSON instead of text")
    s.add_argument(
        "--fps", type=float, default=None, help="a frame folder's rate (or to override a file's)"
    )
    s.add_argument(
        "--window",
        default="auto",
        help="one code per window: seconds (4, 4s) or source frames (48f); auto: whole video "
        "up to 5 s, else 4 s windows (default: auto)",
    )
    s.add_argument("--stride", default="", help="window start every (default: the window)")
    s.add_argument(
        "--flow", choices=("dis", "tvl1"), default="", help="assert the run's flow method"
    )
    s.set_defaults(func=_cmd_predict)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; return its exit status."""
    return run_command("predictor", build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
