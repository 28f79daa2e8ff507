"""The ``mcenv`` command: the code table, explanations, and (as they land) demos and datasets.

Bad input exits with status 2 and one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from mcenv.balance import BALANCE_MODES
from mcenv.commandline import OneLineParser, UsageError, run_command
from mcenv.taxonomy import MotionCode
from mcenv.verbs import VERB_TABLE, rows_for


def _add_code_choice(
    s: argparse.ArgumentParser, item: str, codes: str = "tasks", balance: str = "none"
) -> None:
    """``--codes`` and ``--balance`` (defaults ``codes`` and ``balance``), shared by generate,
    score and main: how each ``item``'s code is chosen."""
    s.add_argument(
        "--codes",
        default=codes,
        metavar="tasks|all|table|LIST",
        help=f"tasks: the scripted tasks (task-first); else code-first: each {item}'s code drawn "
        "from every code a composed motion performs (all), those in the paper's Table II "
        "(table) or a comma-separated list, then a scene that performs it",
    )
    s.add_argument(
        "--balance",
        choices=BALANCE_MODES,
        default=balance,
        help="code-first: codes uniform (none) or each component's values about equally "
        "frequent (components)",
    )


def _add_contrast(s: argparse.ArgumentParser, default: int = 1) -> None:
    """``--contrast``, shared by generate and main."""
    s.add_argument(
        "--contrast",
        type=int,
        default=default,
        metavar="K",
        help="code-first: clips per episode context; each group of K shares its scene, objects, "
        "appearance and camera under codes one component apart (1: a context per clip)",
    )


def _switch(s: argparse.ArgumentParser, flag: str, default: bool, help: str) -> None:
    """An on/off option (``--x`` / ``--no-x``)."""
    s.add_argument(flag, action=argparse.BooleanOptionalAction, default=default, help=help)


def _cmd_codes(args: argparse.Namespace) -> int:
    print(f"{'code':<15} motions")
    for row in VERB_TABLE:
        print(f"{str(row.code):<15} {row.label}")
    return 0


def _cmd_explain(args: argparse.Namespace) -> int:
    code = MotionCode.parse(args.code)
    print(f"{code}  (components {list(code.components)})")
    print(code.describe())
    rows = rows_for(code)
    print("motions: " + ("; ".join(r.label for r in rows) if rows else "none in the paper's table"))
    return 0


def _csv_list(text: str) -> tuple[str, ...]:
    return tuple(t.strip() for t in text.split(",") if t.strip())


def _cmd_generate(args: argparse.Namespace) -> int:
    from mcenv.dataset import GenerateConfig, generate

    cfg = GenerateConfig(
        out=args.out,
        clips=args.clips,
        seed=args.seed,
        size=args.size,
        fps=args.fps,
        cameras=_csv_list(args.cameras),
        tasks=_csv_list(args.tasks),
        flow=bool(args.flow),
        flow_method=args.flow or "dis",
        split_appearance=args.split_appearance,
        holdout_codes=args.holdout_codes,
        holdout_objects=args.holdout_objects,
        holdout_views=args.holdout_views,
        codes=args.codes,
        balance=args.balance,
        camera_draw=_csv_list(args.camera_draw),
        contrast=args.contrast,
    )
    manifest = generate(cfg, workers=args.workers, backend=args.backend)
    print(f"wrote {manifest}")
    return 0


def _cmd_export_minari(args: argparse.Namespace) -> int:
    from mcenv.minari_export import export_minari

    dataset = export_minari(args.dir, args.name)
    print(
        f"wrote Minari dataset {args.name}: {dataset.total_episodes} episodes, "
        f"{dataset.total_steps} steps ({dataset.spec.data_path})"
    )
    return 0


def _cmd_export_lerobot(args: argparse.Namespace) -> int:
    from mcenv.lerobot_export import export_lerobot

    done = export_lerobot(args.dir, args.repo_id, args.root, _csv_list(args.cameras))
    made = done.episodes - done.resumed_clips
    kept = done.resumed_clips
    print(
        f"wrote LeRobot dataset {args.repo_id} at {done.root}: {done.episodes} episodes, "
        f"{done.frames} frames, cameras {','.join(done.cameras)}; {done.seconds:.1f} s"
        + (f", {done.seconds / made:.2f} s per clip" if made else "")
        + (f" ({kept} clips kept from a partial export)" if kept else "")
    )
    return 0


def _model_predict_fn(checkpoint: str):
    """(frames, nouns) -> MotionCode from a trained run, for the loop commands."""
    import predictor

    model = predictor.load(checkpoint)
    return lambda frames, nouns: model.predict(frames, nouns=list(nouns) or None).code


def _cmd_imitate(args: argparse.Namespace) -> int:
    import json

    import predictor
    from mcenv.imitation import imitate

    nouns = _csv_list(args.nouns)
    out = args.out or str(Path(args.video).with_suffix("")) + "_executed.mp4"
    result = imitate(
        args.video,
        predictor.load(args.checkpoint, flow=args.flow or None),
        nouns,
        seed=args.seed,
        out=out,
        size=args.size,
        fps=args.fps,
        window=args.window,
        stride=args.stride or None,
    )
    print(json.dumps(result, indent=1))
    return 0


def _cmd_loop(args: argparse.Namespace) -> int:
    from mcenv.imitation import loop_rate

    r = loop_rate(
        _model_predict_fn(args.checkpoint), clips=args.clips, seed=args.seed, size=args.size
    )
    print(
        f"{r['demos']} demos: predicted code right {100 * r['predicted_right']:.1f}%, "
        f"demo -> predicted -> executed -> measured returns the true code "
        f"{100 * r['returns_true_code']:.1f}%, predicted code not executable "
        f"{100 * r['not_executable']:.1f}%"
    )
    return 0


def _cmd_label(args: argparse.Namespace) -> int:
    from mcenv.labeller import format_evidence, measure_code
    from mcenv.trajectory import Trajectory

    code, evidence = measure_code(Trajectory.load(args.trajectory))
    print(f"measured {code}")
    print(format_evidence(evidence))
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from mcenv.dataset import validate

    problems = validate(args.dir)
    for p in problems:
        print(p)
    if problems:
        print(f"{args.dir}: {len(problems)} problem(s)", file=sys.stderr)
        return 1
    print(f"{args.dir}: ok")
    return 0


def _cmd_main(args: argparse.Namespace) -> int:
    from mcenv.mainjob import MainConfig, run_main

    cfg = MainConfig(
        out=args.out,
        clips=args.clips,
        score_clips=args.score_clips,
        seed=args.seed,
        workers=args.workers,
        epochs=args.epochs,
        codes=args.codes,
        balance=args.balance,
        contrast=args.contrast,
        holdout_codes=args.holdout_codes,
        holdout_views=args.holdout_views,
        augment=args.augment,
        refit=args.refit,
        nouns=args.nouns,
        crop=args.crop,
        variant=args.variant,
        rgb_init=args.rgb_init,
        flow_init=args.flow_init,
        lr=args.lr,
        bf16=args.bf16,
    )
    run_main(cfg)
    return 0


def _cmd_score(args: argparse.Namespace) -> int:
    from mcenv.dataset import GenerateConfig, generate
    from predictor.evaluate import evaluate
    from predictor.metrics import result_markdown

    out = Path(args.out or f"{args.checkpoint.rstrip('/')}/score-seed{args.seed}")
    tasks = _csv_list(args.tasks)
    if args.data is None:
        data, split = out / "demos", None
        heldout = args.appearance == "heldout" or args.split == "appearance"
        generate(
            GenerateConfig(
                out=str(data),
                clips=args.clips,
                seed=args.seed,
                size=args.size,
                cameras=_csv_list(args.camera),
                tasks=tasks,
                flow=True,
                heldout_appearance=heldout,
                codes=args.codes,
                balance=args.balance,
            ),
            workers=args.workers,
        )
    else:
        chosen = tasks or args.codes != "tasks" or args.balance != "none"
        if chosen or args.appearance != "train" or args.camera != "ego":
            raise UsageError(
                "mcenv score --data scores that dataset's clips as they are: --tasks, --codes, "
                "--balance, --camera and --appearance choose what to generate, so give them "
                "without --data"
            )
        data = args.data
        split = {"all": None, "appearance": "heldout_appearance"}.get(args.split, args.split)
    result = evaluate(args.checkpoint, data, split=split, out=out)
    print(result_markdown(result))
    if result["per_camera"]:
        print("per camera, fused (entire code / within one bit, %; the table above counts all):")
        for camera, m in result["per_camera"].items():
            print(
                f"  {camera:<18} {m['clips']:4d} clips  {m['Entire code']:5.1f}  "
                f"{m['Entire code with 1 bit off']:5.1f}"
            )
    print("per task (entire code / within one bit, %):")
    for task, m in result["per_task"].items():
        print(
            f"  {task:<18} {m['clips']:4d} clips  {m['entire_code']:5.1f}  "
            f"{m['within_one_bit']:5.1f}"
        )
    print("per true code (entire code / within one bit, %):")
    for code, m in next(iter(result["per_code"].values())).items():
        print(
            f"  {code:<18} {m['clips']:4d} clips  {m['Entire code']:5.1f}  "
            f"{m['Entire code with 1 bit off']:5.1f}"
        )
    print("most frequent confusions (true -> predicted: clips):")
    for c in result["top_confusions"]:
        print(f"  {c['true']} -> {c['predicted']}: {c['count']}")
    print(f"written under {out}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from mcenv.demos import record_demo
    from mcenv.labeller import format_evidence
    from predictor.video import write_video

    demo = record_demo(
        args.task,
        seed=args.seed,
        width=args.size,
        height=args.size,
        camera=args.camera,
        fps=args.fps,
        appearance=args.appearance,
        variant=args.variant,
    )
    path = write_video(args.out, demo.video, demo.fps)
    verdict = "agree" if demo.agrees else "DISAGREE"
    print(
        f"task {demo.task}  seed {demo.seed}  objects {demo.objects} (variant {demo.variant})  "
        f"nouns {', '.join(demo.nouns)}"
    )
    print(f"declared {demo.declared}  measured {demo.measured}  ({verdict})")
    print(format_evidence(demo.evidence))
    print(f"wrote {path} ({len(demo.video)} frames at {demo.fps:g} fps, {args.camera})")
    return 0


def _cmd_tasks(args: argparse.Namespace) -> int:
    from mcenv.tasks import TASKS, task_variants

    print(f"{'task':<16} {'verb':<9} {'code':<14} variants (objects: active>passive)")
    for name in TASKS:
        variants = task_variants(name)
        used = ", ".join(f"{v.variant}: {v.objects}" for v in variants)
        print(f"{name:<16} {variants[0].verb:<9} {str(variants[0].code):<14} {used}")
    total = sum(len(task_variants(t)) for t in TASKS)
    print(f"{len(TASKS)} tasks, {total} object sets")
    return 0


def _cmd_check_labels(args: argparse.Namespace) -> int:
    from mcenv.demos import check_labels, format_check_table

    table = check_labels(
        seeds=args.seeds, tasks=_csv_list(args.tasks) or None, progress=True, start=args.start
    )
    print(format_check_table(table))
    return 0 if table.all_agree else 1


def _cmd_compose(args: argparse.Namespace) -> int:
    from mcenv.compose import COMPOSABLE_CODES, context_for

    if args.random is not None:
        return _compose_sweep(args.random, args.seed, args.workers)
    if not args.check:
        for code in COMPOSABLE_CODES:
            comps = [context_for(code, seed) for seed in range(8)]
            scenes = sorted({f"{c.task}:{c.variant}" for c in comps})
            print(f"{code}  {context_for(code).context:<6} {', '.join(scenes)}")
        print(f"{len(COMPOSABLE_CODES)} composable codes (verify them with --check or --random N)")
        return 0
    from mcenv.demos import measure_composed

    failed = 0
    for code in COMPOSABLE_CODES:
        measured = measure_composed(code, seeds=args.seeds)
        wrong = [str(m) for m in measured if str(m) != code]
        failed += bool(wrong)
        print(f"{code}  {'ok' if not wrong else 'measured ' + ', '.join(wrong)}")
    total = len(COMPOSABLE_CODES)
    print(f"{total - failed} of {total} composed codes measured as requested ({args.seeds} seeds)")
    return 0 if not failed else 1


def _compose_sweep(episodes: int, seed: int, workers: int = 1) -> int:
    """``episodes`` composed motions: codes dealt from shuffled rounds of all composable codes
    (each about equally often), each with a motion seed drawn from 0..2^31 (its scene and
    parameters follow from it); every miss is named."""
    import multiprocessing

    import numpy as np

    from mcenv.compose import COMPOSABLE_CODES

    if episodes < 1:
        raise ValueError(f"--random must be a positive number of episodes, got {episodes}")
    if workers < 1:
        raise ValueError(f"--workers must be a positive int, got {workers}")
    rng = np.random.default_rng(seed)
    rounds = -(-episodes // len(COMPOSABLE_CODES))
    order = np.concatenate([rng.permutation(len(COMPOSABLE_CODES)) for _ in range(rounds)])
    jobs = [
        (COMPOSABLE_CODES[int(k)], int(s))
        for k, s in zip(order[:episodes], rng.integers(0, 2**31, size=episodes), strict=True)
    ]
    chunks = [jobs[w::workers] for w in range(workers)]
    if workers == 1:
        results = [_sweep_chunk(jobs)]
    else:
        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            results = pool.map(_sweep_chunk, chunks)
    misses = [m for part in results for m in part]
    ok = episodes - len(misses)
    print(
        f"{ok} of {episodes} composed motions ({len({c for c, _ in jobs})} codes, random "
        f"parameters, sweep seed {seed}) measured as constructed ({100.0 * ok / episodes:.1f}%)"
    )
    for line in misses:
        print(f"  miss: {line}")
    return 0 if not misses else 1


def _sweep_chunk(jobs: list[tuple[str, int]]) -> list[str]:
    """Run (code, seed) composed episodes in one env; the misses, one line each."""
    from tqdm import tqdm

    from mcenv.demos import run_composed
    from mcenv.env import MotionCodeKitchenEnv

    env = MotionCodeKitchenEnv()
    misses = []
    try:
        for code, seed in tqdm(jobs, desc="compose", unit="ep", mininterval=30):
            measured, _, comp = run_composed(env, code, seed)
            if str(measured) != code:
                misses.append(f"{code} seed {seed} ({comp.task}:{comp.variant}): {measured}")
    finally:
        env.close()
    return misses


def build_parser() -> argparse.ArgumentParser:
    """The command's parser; each subcommand sets ``func``."""
    p = OneLineParser(prog="mcenv", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    s = sub.add_parser("codes", help="print the paper's table of motion codes and their motions")
    s.set_defaults(func=_cmd_codes)
    from mcenv.mainjob import MainConfig
    from predictor.crop import CROPS

    d = MainConfig()
    s = sub.add_parser("main", help="the whole loop on a small default: generate, train, score")
    s.add_argument("--out", default=d.out, help="folder for every result")
    s.add_argument("--clips", type=int, default=d.clips, help="clips to generate for training")
    s.add_argument("--score-clips", type=int, default=d.score_clips, help="fresh demos to score")
    s.add_argument("--epochs", type=int, default=d.epochs, help="training epochs")
    s.add_argument("--workers", type=int, default=d.workers, help="generator worker processes")
    s.add_argument("--seed", type=int, default=d.seed)
    _add_code_choice(s, "clip", d.codes, d.balance)
    _add_contrast(s, d.contrast)
    s.add_argument(
        "--holdout-codes",
        default=d.holdout_codes,
        metavar="LIST|K",
        help="codes never trained on: K drawn from the seed or a comma-separated list",
    )
    _switch(
        s,
        "--holdout-views",
        d.holdout_views,
        "also evaluate the test episodes from the held-out head-camera range",
    )
    _switch(s, "--augment", d.augment, "train with crop, colour and tempo augmentation")
    _switch(
        s,
        "--refit",
        d.refit,
        "after training, refit the heads on the plain training clips (predictor refit) "
        "and evaluate that run",
    )
    s.add_argument(
        "--nouns",
        choices=("both", "off", "on"),
        default=d.nouns,
        help="models to train: without nouns (off, the default), with (on) or both",
    )
    s.add_argument(
        "--crop",
        choices=CROPS,
        default=d.crop,
        help=f"motion: clips generated at {d.source_size} px, each cut to the square around "
        f"its flow, then {d.size} px (the default); centre: generated and seen at {d.size} px",
    )
    s.add_argument(
        "--variant",
        choices=("tiny", "small", "full"),
        default=d.variant,
        help="the I3D backbone of both streams: tiny (0.8 M parameters), small (3.1 M) or "
        "full (12.3 M, the paper's; the one --rgb-init and --flow-init load into)",
    )
    for stream, what in (("rgb", "RGB"), ("flow", "flow")):
        s.add_argument(
            f"--{stream}-init",
            default=getattr(d, f"{stream}_init"),
            metavar="PATH",
            help=f"pytorch-i3d checkpoint to start the full {what} backbone from "
            f"({stream}_imagenet.pt)",
        )
    s.add_argument(
        "--lr",
        type=float,
        default=d.lr,
        help=f"Adam learning rate (default {d.lr:g}, for a backbone from scratch; the paper's "
        "3e-4 to fine-tune the published checkpoints)",
    )
    _switch(
        s,
        "--bf16",
        d.bf16,
        "train in bf16 autocast (fast on CPUs with AVX-512 BF16 or AMX, slow elsewhere)",
    )
    s.set_defaults(func=_cmd_main)
    s = sub.add_parser("explain", help="explain a motion code component by component")
    s.add_argument("code", help="a code such as 101-0-01-01-0 or 101001010")
    s.set_defaults(func=_cmd_explain)
    s = sub.add_parser("generate", help="write a synthetic labelled clip dataset")
    s.add_argument(
        "--out",
        required=True,
        help="dataset folder (resumes if it exists; a larger --clips grows it)",
    )
    s.add_argument("--clips", type=int, required=True, help="number of clips")
    s.add_argument("--seed", type=int, default=0, help="dataset seed")
    s.add_argument(
        "--workers",
        type=int,
        default=0,
        help="worker processes (spawned); 0: one per CPU core (the same bytes either way)",
    )
    s.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="run clips locally or on a Ray cluster (extra 'ray')",
    )
    s.add_argument("--size", type=int, default=112, help="frame side in pixels")
    s.add_argument("--fps", type=float, default=6.0, help="frames per second of the videos")
    s.add_argument(
        "--cameras",
        default="ego",
        help="comma-separated views of each episode: ego, third, top, ego-heldout, or A-B-P "
        "(the pose P%% of the way from view A to view B, e.g. ego-third-50)",
    )
    s.add_argument(
        "--camera-draw",
        default="",
        help="comma-separated views to draw one from per episode, uniformly, seeded by the "
        "episode (e.g. ego,third,top: training sees far views without rendering each episode "
        "three times); in place of --cameras",
    )
    s.add_argument(
        "--tasks", default="", help="comma-separated task names (default: all; --codes tasks)"
    )
    _add_code_choice(s, "clip")
    _add_contrast(s)
    s.add_argument(
        "--flow",
        nargs="?",
        const="dis",
        default="",
        choices=("dis", "tvl1"),
        help="also store optical flow per video, by this method (--flow alone: dis)",
    )
    s.add_argument(
        "--split-appearance",
        action="store_true",
        help="split heldout_appearance (seed %% 10 == 2): textures, colours, lighting and "
        "camera jitter train never sees",
    )
    s.add_argument(
        "--holdout-codes",
        default="",
        metavar="LIST|K",
        help="split heldout_codes: these codes (comma-separated) or K codes drawn from the "
        "seed never appear in train or val",
    )
    s.add_argument(
        "--holdout-objects",
        action="store_true",
        help="split heldout_objects: per code, one object set never seen with it in train",
    )
    s.add_argument(
        "--holdout-views",
        action="store_true",
        help="split heldout_views: the test episodes also from ego-heldout, a head-camera "
        "range (angles and distances) train never uses",
    )
    s.set_defaults(func=_cmd_generate)
    s = sub.add_parser(
        "export-minari", help="write a generated dataset's episodes as a Minari dataset"
    )
    s.add_argument("dir", help="dataset folder written by 'mcenv generate'")
    s.add_argument("name", help="Minari dataset id, (namespace/)name-vN, e.g. mcenv/kitchen-v0")
    s.set_defaults(func=_cmd_export_minari)
    s = sub.add_parser(
        "export-lerobot", help="write a generated dataset as a LeRobot dataset (format v3)"
    )
    s.add_argument("dir", help="dataset folder written by 'mcenv generate'")
    s.add_argument("--repo-id", required=True, help="LeRobot repo id, owner/name: mcenv/kitchen")
    s.add_argument("--root", required=True, help="folder to write (must not exist)")
    s.add_argument("--cameras", default="", help="comma-separated (default: the dataset's all)")
    s.set_defaults(func=_cmd_export_lerobot)
    s = sub.add_parser("score", help="score a trained predictor on simulated demos")
    s.add_argument("--checkpoint", required=True, help="run folder from 'predictor train'")
    s.add_argument("--clips", type=int, default=72, help="fresh demos to generate")
    s.add_argument("--seed", type=int, default=1, help="seed of the fresh demos")
    s.add_argument(
        "--split",
        default="all",
        help="with --data: a split name (or all); 'appearance': like --appearance heldout",
    )
    _add_code_choice(s, "demo")
    s.add_argument(
        "--appearance",
        choices=("train", "heldout"),
        default="train",
        help="heldout: textures, colours and lighting training never sees",
    )
    s.add_argument("--data", default=None, help="score on this generated dataset instead")
    s.add_argument(
        "--tasks", default="", help="comma-separated task names (default: all; --codes tasks)"
    )
    s.add_argument(
        "--camera",
        default="ego",
        help="view of the fresh demos: ego, ego-heldout, third, top or A-B-P (ego-third-50); "
        "several, comma-separated, render each demo from each (a model trained with --views "
        "reads them together, any other model each clip alone)",
    )
    s.add_argument("--size", type=int, default=112, help="frame side of the fresh demos")
    s.add_argument("--workers", type=int, default=2)
    s.add_argument("--out", default="", help="where to write the tables (default: in the run)")
    s.set_defaults(func=_cmd_score)
    s = sub.add_parser("demo", help="record one scripted demo to an mp4 and print its codes")
    s.add_argument("--task", required=True, help="task name (see mcenv.tasks.TASKS)")
    s.add_argument("--seed", type=int, default=0, help="episode seed")
    s.add_argument("--camera", default="ego", help="ego, third or top")
    s.add_argument("--out", required=True, help="the .mp4 to write")
    s.add_argument("--size", type=int, default=112, help="frame side in pixels (even)")
    s.add_argument("--fps", type=float, default=6.0, help="frames per second")
    s.add_argument("--appearance", choices=("train", "heldout"), default="train")
    s.add_argument(
        "--variant", type=int, default=None, help="which objects (mcenv tasks; default: by seed)"
    )
    s.set_defaults(func=_cmd_demo)
    s = sub.add_parser("tasks", help="list the tasks, their codes and their object variants")
    s.set_defaults(func=_cmd_tasks)
    s = sub.add_parser("check-labels", help="measured vs declared code for every task and seed")
    s.add_argument("--seeds", type=int, default=25, help="episodes per task (seeds S..S+N-1)")
    s.add_argument("--start", type=int, default=0, help="first seed S (default 0)")
    s.add_argument("--tasks", default="", help="comma-separated task names (default: all)")
    s.set_defaults(func=_cmd_check_labels)
    s = sub.add_parser("compose", help="codes performed by motions synthesized from primitives")
    s.add_argument("--check", action="store_true", help="measure each composed code again")
    s.add_argument("--seeds", type=int, default=3, help="episodes per code with --check")
    s.add_argument(
        "--random",
        type=int,
        default=None,
        metavar="N",
        help="N composed motions, random codes and parameters, all measured",
    )
    s.add_argument("--seed", type=int, default=0, help="seed of the --random draw")
    s.add_argument("--workers", type=int, default=1, help="processes for --random")
    s.set_defaults(func=_cmd_compose)
    s = sub.add_parser("imitate", help="predict a video's code, execute it, measure it again")
    s.add_argument("video", help="a video (mp4, avi, webm, mov, mkv) or a folder of frames")
    s.add_argument("--checkpoint", required=True, help="run folder from 'predictor train'")
    s.add_argument("--nouns", default="", help="object words, comma-separated")
    s.add_argument("--out", default="", help="mp4 of the execution (default: beside the video)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--size", type=int, default=112)
    s.add_argument("--fps", type=float, default=None, help="a frame folder's rate")
    s.add_argument(
        "--window", default="auto", help="seconds (4s) or frames (48f) per code; auto: 4 s past 5 s"
    )
    s.add_argument("--stride", default="", help="window start every (default: the window)")
    s.add_argument("--flow", choices=("dis", "tvl1"), default="", help="assert the flow method")
    s.set_defaults(func=_cmd_imitate)
    s = sub.add_parser("loop", help="how often demo -> prediction -> execution keeps the code")
    s.add_argument("--checkpoint", required=True, help="run folder from 'predictor train'")
    s.add_argument("--clips", type=int, default=37)
    s.add_argument("--seed", type=int, default=5)
    s.add_argument("--size", type=int, default=112)
    s.set_defaults(func=_cmd_loop)
    s = sub.add_parser("label", help="measure the code of a saved trajectory (.npz), with evidence")
    s.add_argument("trajectory", help="a trajectory file, e.g. DATA/trajectories/CLIP.npz")
    s.set_defaults(func=_cmd_label)
    s = sub.add_parser(
        "validate",
        help="check a generated dataset (files, manifest, and every clip's code re-measured from "
        "its trajectory) and say what is wrong",
    )
    s.add_argument("dir", help="dataset folder")
    s.set_defaults(func=_cmd_validate)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; return its exit status."""
    return run_command("mcenv", build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
