"""The ``predictor`` command: train, evaluate and predict motion codes from videos."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from mcenv.commandline import OneLineParser, UsageError, run_command
from predictor.config import TrainConfig, add_dataclass_args, from_namespace


class _SourceAction(argparse.Action):
    """``--data`` starts a data source; ``--codes``, ``--frames-root``, ``--layout`` and
    ``--video-info`` belong to the ``--data`` before them."""

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: ANN001
        sources = list(getattr(namespace, "sources", None) or [])
        if self.dest == "data":
            sources.append({"data": values})
        elif not sources:
            raise UsageError(f"{parser.prog}: {option_string} must follow the --data it is for")
        elif self.dest in sources[-1]:
            raise UsageError(
                f"{parser.prog}: {option_string} given twice for --data {sources[-1]['data']}"
            )
        elif self.dest == "layout":
            name, *patterns = values
            sources[-1].update(layout=name, patterns=tuple(patterns))
        else:
            sources[-1][self.dest] = values
        namespace.sources = sources


def _add_source_args(p: argparse.ArgumentParser, required: bool) -> None:
    """The per-source flags shared by train and eval."""
    need = "" if required else " (default: the sources the run was trained on)"
    p.add_argument(
        "--data",
        action=_SourceAction,
        help="dataset folder (manifest.csv) or annotation CSV; repeat for several sources" + need,
    )
    p.add_argument("--codes", action=_SourceAction, help="uid,motion_code CSV for that --data")
    p.add_argument("--frames-root", action=_SourceAction, help="where that --data's frames are")
    p.add_argument(
        "--layout",
        action=_SourceAction,
        nargs="+",
        metavar="NAME",
        help="frame layout: generated, epic55, epic100, or custom RGB_PATTERN [FLOW_PATTERN] "
        "(str.format fields: video_id, participant_id, frame, axis); default: detected",
    )
    p.add_argument(
        "--video-info", action=_SourceAction, help="EPIC video info CSV (frame rates) for it"
    )
    p.set_defaults(sources=None)


def _sources(args: argparse.Namespace) -> list:
    from predictor.sources import DataSource

    try:
        return [DataSource(**s) for s in args.sources or []]
    except ValueError as err:
        raise UsageError(f"predictor {args.command}: {err}") from err


def _cmd_train(args: argparse.Namespace) -> int:
    from predictor.train import train

    sources = _sources(args)
    if not sources:
        raise UsageError("predictor train: --data is required")
    cfg = from_namespace(TrainConfig, args, data=sources[0].data)
    for path in train(cfg, sources):
        print(f"checkpoint: {path}")
    return 0


def _cmd_epic_codes(args: argparse.Namespace) -> int:
    from predictor.epic import coverage_report, label_file

    cov = label_file(args.annotations, args.out, args.verb_classes, args.verb_map, args.labels)
    print(f"{args.annotations}: {cov.segments} segments")
    print(coverage_report(cov, 0 if args.show_all else 25))
    print(f"written: {args.out}")
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from predictor.evaluate import evaluate_all_splits, evaluate_sources, summary_markdown
    from predictor.metrics import counted, result_markdown

    out = args.out or f"{args.checkpoint.rstrip('/')}/eval-{args.split}"
    if args.split == "auto":
        found = evaluate_all_splits(
            args.checkpoint,
            _sources(args) or None,
            out=out,
            batch_size=args.batch_size,
            seed=args.seed,
            max_clips=args.max_clips,
        )
        for name, splits in found.items():
            for split, result in splits.items():
                videos = result["videos"]
                shown = ", ".join(videos[:8]) + (" ..." if len(videos) > 8 else "")
                n = counted(result["n_clips"], result.get("views", ()))
                print(f"## {name}: split {split}, {n}, videos {shown}")
                print(result_markdown(result))
            print(summary_markdown(splits))
        where = f"{out}/NAME" if len(found) > 1 else out
        print(f"written under {where}: results.* and per_code.md per split, summary.md")
        return 0
    results = evaluate_sources(
        args.checkpoint,
        _sources(args) or None,
        split=None if args.split == "all" else args.split,
        out=out,
        batch_size=args.batch_size,
        seed=args.seed,
        max_clips=args.max_clips,
    )
    for name, result in results.items():
        videos = result["videos"]
        shown = ", ".join(videos[:8]) + (" ..." if len(videos) > 8 else "")
        n = counted(result["n_clips"], result.get("views", ()))
        print(f"## {name}: split {args.split}, {n}, videos {shown}")
        print(result_markdown(result))
        if result["top_confusions"]:
            print("most frequent confusions (true -> predicted, clips):")
            for c in result["top_confusions"][:5]:
                print(f"  {c['true']} -> {c['predicted']}: {c['count']}")
    where = f"{out}/NAME" if len(results) > 1 else out
    print(f"written under {where}: results.md, results.json, results.csv, confusion_*.png")
    return 0


def _cmd_refit(args: argparse.Namespace) -> int:
    from predictor.refit import refit_run, report_lines

    try:
        l2 = tuple(float(v) for v in args.l2.split(","))
    except ValueError as err:
        raise UsageError(f"predictor refit: --l2 wants numbers, got {args.l2!r}") from err
    report = refit_run(args.checkpoint, args.out, _sources(args) or None, l2, args.batch_size)
    print("\n".join(report_lines(report)))
    print(f"written: {args.out} (predictor eval --checkpoint {args.out})")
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
    add_dataclass_args(s, TrainConfig, skip=("data",))
    _add_source_args(s, required=True)
    s.set_defaults(func=_cmd_train)

    s = sub.add_parser(
        "epic-codes",
        help="weak motion-code labels for EPIC segments from their verbs (Table II)",
        description="Write uid,motion_code,source for every segment whose verb maps to exactly "
        "one code; print the coverage and the verbs left out.",
    )
    s.add_argument("annotations", help="EPIC-55 or EPIC-100 annotation CSV")
    s.add_argument("--out", required=True, help="codes CSV to write")
    s.add_argument("--verb-map", help="verb,motion_code CSV overriding or extending Table II")
    s.add_argument(
        "--verb-classes", help="EPIC verb classes CSV (default: the one beside the annotations)"
    )
    s.add_argument("--labels", help="hand-made uid,motion_code labels; they take precedence")
    s.add_argument("--show-all", action="store_true", help="list every verb class left out")
    s.set_defaults(func=_cmd_epic_codes)

    s = sub.add_parser("eval", help="the paper's accuracy table for a trained run on a split")
    _add_source_args(s, required=False)
    s.add_argument("--checkpoint", required=True, help="run folder (or one checkpoint.pt)")
    s.add_argument(
        "--split",
        default="auto",
        help="split to evaluate, 'all', or 'auto' (default): test and every held-out split found "
        "(heldout_codes, heldout_objects, heldout_appearance, heldout_views), side by side; "
        "clips the run trained on are refused",
    )
    s.add_argument("--out", default="", help="where to write tables and pictures")
    s.add_argument("--batch-size", type=int, default=8)
    s.add_argument("--max-clips", type=int, default=0, help="evaluate at most this many clips")
    s.add_argument("--seed", type=int, default=0, help="seed for the 20%% wrong nouns")
    s.set_defaults(func=_cmd_eval)

    s = sub.add_parser(
        "refit",
        help="refit a run's heads on its plain training clips (after augmented training)",
        description="Each stream's five heads refitted as L2 logistic regressions on the fixed "
        "features of the run's own training clips, read unaugmented; the L2 weight per "
        "component chosen on the val split. Writes a new run.",
    )
    _add_source_args(s, required=False)
    s.add_argument("--checkpoint", required=True, help="the run folder to refit")
    s.add_argument("--out", required=True, help="new run folder to write")
    s.add_argument(
        "--l2", default="1e-4,1e-3,1e-2,1e-1", help="L2 weights to choose among (comma-separated)"
    )
    s.add_argument("--batch-size", type=int, default=8)
    s.set_defaults(func=_cmd_refit)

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
