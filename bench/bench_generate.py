"""Clip generation throughput: clips/s with 1 and 2 workers, and where a clip's time goes.

    python bench/bench_generate.py [--clips 40] [--size 112] [--fps 6] [--flow]
    python bench/bench_generate.py --flow --profile --clips 20
    python bench/bench_generate.py --flow --shares-only --clips 20   # CPU only, no wall clock
    python bench/bench_generate.py --flow --baseline 080e660 [--baseline-python PY] [--rounds 2]
    python bench/bench_generate.py --flow --codes all     # code-first clips (composed motions)

Shares are measured in one process on the same clips, in CPU time (the process's, GL threads
included, so a busy machine's other work does not land in them): physics (the scripted episode
without rendering, labeller included), rendering (the same episode rendered, minus physics),
encoding (writing the mp4), flow (with ``--flow``) and bookkeeping (the rest of writing a clip:
trajectory, flow file, rows, manifest).
The 1- and 2-worker outputs are compared file by file (same seed, same bytes).

``--shares-only`` prints only those shares (CPU time, so usable on a loaded machine).
``--profile`` instead runs cProfile over writing ``--clips`` clips in this process (after one
clip that opens the GL context and settles the dough) and prints the top functions by own
time, with the CPU seconds per clip of that run (the profiler's overhead included).

``--baseline REV`` measures git revision REV (e.g. the commit before the physics changes) in
the same run, alternating with this checkout, and prints the ratios (see bench/baseline.py);
``--baseline-python`` runs it under another interpreter (a venv with the older MuJoCo).
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from baseline import cpu_model

import mcenv  # noqa: F401 - sets MUJOCO_GL before mujoco loads

COMPARED = ("manifest.csv", "videos", "flow", "trajectories")
"""What the 1- and 2-worker runs must write byte for byte alike."""


def _cpu_seconds() -> float:
    """CPU time of this process and of its waited-for children (the workers)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _config(out: Path, clips: int, size: int, fps: float, flow: bool, codes: str):
    """The generator's config for the measured clips (``codes``: ``tasks`` or code-first)."""
    from mcenv.dataset import GenerateConfig

    return GenerateConfig(
        out=str(out), clips=clips, seed=11, size=size, fps=fps, flow=flow, codes=codes
    )


def _time_generate(
    out: Path, clips: int, workers: int, size: int, fps: float, flow: bool, codes: str
) -> tuple[float, float]:
    """Wall seconds and CPU seconds (all processes) to generate ``clips`` clips."""
    from mcenv.dataset import generate

    cfg = _config(out, clips, size, fps, flow, codes)
    t, cpu = time.perf_counter(), _cpu_seconds()
    generate(cfg, workers=workers, show_progress=False)
    return time.perf_counter() - t, _cpu_seconds() - cpu


def _shares(
    clips: int, size: int, fps: float, flow: bool, codes: str = "tasks"
) -> dict[str, float]:
    from mcenv.dataset import make_clip, plan_clips, record_clip
    from mcenv.demos import run_composed, run_episode
    from mcenv.env import MotionCodeKitchenEnv
    from mcenv.tasks import TASKS
    from predictor.video import write_video

    tmp = Path(tempfile.mkdtemp())
    cfg = _config(tmp, clips, size, fps, flow, codes)
    for sub in ("videos", "trajectories", "rows", "flow"):
        (tmp / sub).mkdir()
    plans = plan_clips(cfg, TASKS)
    from predictor.flow import compute_flow, default_method

    times = {"physics": 0.0, "physics+render": 0.0, "encoding": 0.0, "flow": 0.0}
    times["whole clip"] = 0.0
    env = MotionCodeKitchenEnv(width=size, height=size)
    for p in plans:
        t = time.process_time()
        if p.code:
            run_composed(env, p.code, p.seed, p.appearance)
        else:
            run_episode(env, p.task, p.seed, p.appearance)
        times["physics"] += time.process_time() - t
        t = time.process_time()
        demo = record_clip(cfg, p)
        times["physics+render"] += time.process_time() - t
        t = time.process_time()
        write_video(tmp / "enc.mp4", demo.video, fps)
        times["encoding"] += time.process_time() - t
        if flow:
            t = time.process_time()
            compute_flow(demo.video, default_method())
            times["flow"] += time.process_time() - t
        t = time.process_time()
        make_clip(cfg, p)
        times["whole clip"] += time.process_time() - t
    env.close()
    shutil.rmtree(tmp)
    whole = times["whole clip"]
    render = times["physics+render"] - times["physics"]
    other = whole - times["physics+render"] - times["encoding"] - times["flow"]
    return {
        "physics": times["physics"] / whole,
        "rendering": render / whole,
        "encoding": times["encoding"] / whole,
        "flow": times["flow"] / whole,
        "bookkeeping": other / whole,
        "CPU seconds per clip": whole / len(plans),
    }


def profile(
    clips: int, size: int, fps: float, flow: bool, codes: str = "tasks", top: int = 25
) -> None:
    """Print cProfile's top ``top`` functions (own time) over writing ``clips`` clips here."""
    import cProfile
    import pstats

    from mcenv.dataset import make_clip, plan_clips
    from mcenv.tasks import TASKS

    tmp = Path(tempfile.mkdtemp())
    cfg = _config(tmp, clips + 1, size, fps, flow, codes)
    for sub in ("videos", "trajectories", "rows", "flow"):
        (tmp / sub).mkdir()
    plans = plan_clips(cfg, TASKS)
    make_clip(cfg, plans[0])
    cpu = _cpu_seconds()
    prof = cProfile.Profile()
    prof.enable()
    for p in plans[1:]:
        make_clip(cfg, p)
    prof.disable()
    print(f"{(_cpu_seconds() - cpu) / clips:.3f} CPU s per clip under the profiler")
    pstats.Stats(prof).sort_stats("tottime").print_stats(top)
    shutil.rmtree(tmp)


def _files(root: Path) -> dict[str, bytes]:
    """Every compared file under a generated folder, by relative path."""
    out = {}
    for name in COMPARED:
        path = root / name
        paths = sorted(path.rglob("*")) if path.is_dir() else [path]
        out.update({str(p.relative_to(root)): p.read_bytes() for p in paths if p.is_file()})
    return out


def measure(clips: int, size: int, fps: float, flow: bool, codes: str = "tasks") -> dict:
    """clips/s with 1 and 2 workers, whether their outputs match, and one clip's time shares."""
    import mujoco

    root = Path(tempfile.mkdtemp())
    rates, cpu = {}, {}
    for workers in (1, 2):
        out = root / f"w{workers}"
        seconds, cpu[workers] = _time_generate(out, clips, workers, size, fps, flow, codes)
        rates[workers] = clips / seconds
    one, two = _files(root / "w1"), _files(root / "w2")
    shutil.rmtree(root)
    return {
        "mujoco": mujoco.__version__,
        "clips/s 1 worker": rates[1],
        "clips/s 2 workers": rates[2],
        "scaling": rates[2] / rates[1],
        "CPU s per clip 1 worker": cpu[1] / clips,
        "CPU s per clip 2 workers": cpu[2] / clips,
        "files": len(one),
        "same bytes": one == two,
        "shares": _shares(min(clips, 20), size, fps, flow, codes),
    }


def _report(m: dict) -> None:
    print(f"{cpu_model()}; mujoco {m['mujoco']}")
    for w in ("1 worker", "2 workers"):
        rate, cpu = m["clips/s " + w], m["CPU s per clip " + w]
        print(f"{w}: {rate:.2f} clips/s, {cpu:.3f} CPU s per clip, {rate * cpu:.2f} cores busy")
    same = "identical" if m["same bytes"] else "DIFFERENT"
    print(f"2 workers / 1 worker: {m['scaling']:.2f}x ({m['files']} files {same})")
    shares = dict(m["shares"])
    print(f"one clip: {shares.pop('CPU seconds per clip'):.3f} CPU s; shares of its CPU time:")
    for name, share in shares.items():
        print(f"  {name:<12} {100 * share:5.1f}%")
    print(f"physics + rendering: {100 * (shares['physics'] + shares['rendering']):.1f}%")


def _compare(args: argparse.Namespace) -> None:
    """Alternate baseline and this checkout for ``args.rounds`` rounds; medians and ratios."""
    from baseline import ROOT, export_revision, run_measurement

    old_root = export_revision(args.baseline)
    forward = ["--clips", str(args.clips), "--size", str(args.size), "--fps", str(args.fps)]
    forward += ["--flow"] if args.flow else []
    forward += ["--codes", args.codes]
    runs: dict[str, list[dict]] = {"baseline": [], "new": []}
    for r in range(args.rounds):
        for side, python, root in (
            ("baseline", args.baseline_python, old_root),
            ("new", sys.executable, ROOT),
        ):
            runs[side].append(run_measurement(python, root, "bench_generate.py", forward))
            print(f"round {r + 1} {side} done", file=sys.stderr, flush=True)
    shutil.rmtree(old_root)
    keys = ("clips/s 1 worker", "clips/s 2 workers", "scaling")
    keys += ("CPU s per clip 1 worker", "CPU s per clip 2 workers")
    med = {s: {k: statistics.median(m[k] for m in ms) for k in keys} for s, ms in runs.items()}
    for side, label in (("baseline", f"baseline {args.baseline}"), ("new", "this checkout")):
        print(f"--- {label} (last round)")
        _report(runs[side][-1])
    print(f"--- medians over {args.rounds} round(s), new / baseline")
    for k in keys:
        b, n = med["baseline"][k], med["new"][k]
        print(f"  {k:<24} {b:6.3f} -> {n:6.3f}  ({n / b:.2f}x)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", type=int, default=40)
    ap.add_argument("--size", type=int, default=112)
    ap.add_argument("--fps", type=float, default=6.0)
    ap.add_argument("--flow", action="store_true", help="also compute and store flow")
    ap.add_argument("--codes", default="tasks", help="generate's --codes: tasks, all, table")
    ap.add_argument("--baseline", metavar="REV", help="git revision measured alongside")
    ap.add_argument("--baseline-python", default=sys.executable, help="interpreter for REV")
    ap.add_argument("--rounds", type=int, default=1, help="baseline/new rounds (alternating)")
    ap.add_argument("--json", action="store_true", help="print one JSON line (for --baseline)")
    ap.add_argument("--profile", action="store_true", help="cProfile --clips clips, one process")
    ap.add_argument(
        "--shares-only", action="store_true", help="only the CPU shares of --clips clips"
    )
    args = ap.parse_args()
    if args.profile:
        profile(args.clips, args.size, args.fps, args.flow, args.codes)
        return
    if args.shares_only:
        shares = _shares(args.clips, args.size, args.fps, args.flow, args.codes)
        per = shares.pop("CPU seconds per clip")
        print(f"one clip: {per:.3f} CPU s; by part (CPU s per clip):")
        for name, share in shares.items():
            print(f"  {name:<12} {per * share:.4f}  ({100 * share:4.1f}%)")
        return
    if args.baseline:
        _compare(args)
        return
    result = measure(args.clips, args.size, args.fps, args.flow, args.codes)
    if args.json:
        print(json.dumps(result))
    else:
        _report(result)


if __name__ == "__main__":
    main()
