"""Benchmark MotionCodeKitchen-v0: render fps, env overhead against raw MuJoCo, memory growth.

    python bench/bench_env.py            # render fps per preset, env vs raw ratio, 200 cycles
    python bench/bench_env.py --franka   # also FrankaKitchen-v1 (builds its own venv in /tmp)
    python bench/bench_env.py --baseline 080e660 [--baseline-python PY] [--cycles 20]

Timings are medians over interleaved rounds (the machine is shared and noisy). The render limit
is a bare ``mujoco.Renderer`` (no shadows, no MSAA) drawing the same state from the same camera:
``fast`` should render at it. ``--baseline REV`` measures git revision REV in the same run, then
this checkout, and prints both (see bench/baseline.py).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import mcenv  # before mujoco: it sets MUJOCO_GL=egl
from mcenv.env import QUALITY_PRESETS, mujoco

ROUNDS = 5
"""Timing rounds for render fps; the median is reported."""

PAIRED_ROUNDS = 15
"""Rounds of env-then-raw for the ratio; the median of the per-round ratios is reported,
which cancels the slow drifts of a shared machine's load."""

FRAMES = 40
"""Frames (or control steps) per round."""

CYCLES = 200
"""make/render/close cycles for the memory figure (the issue asks for 200)."""

FRANKA_VENV = Path("/tmp/franka-venv")
FRANKA_PACKAGES = ("mujoco==3.10.0", "gymnasium-robotics==1.4.2")
"""FrankaKitchen-v1 breaks on mujoco >= 3.12 (issue 3): the last gymnasium-robotics, on 3.10."""


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _median_rate(fn, n: int) -> float:
    """Median calls per second of ``fn`` over ROUNDS rounds of ``n`` calls."""
    rates = []
    for _ in range(ROUNDS):
        start = time.perf_counter()
        for _ in range(n):
            fn()
        rates.append(n / (time.perf_counter() - start))
    return statistics.median(rates)


def render_fps(size: int) -> dict[str, float]:
    """rgb_array fps of env.render() for each quality preset, interleaved."""
    envs = {}
    for quality in QUALITY_PRESETS:
        env = gym.make(
            mcenv.ENV_ID, render_mode="rgb_array", width=size, height=size, quality=quality
        )
        env.reset(seed=0, options={"task": "stir"})
        env.render()
        envs[quality] = env
    rates: dict[str, list[float]] = {q: [] for q in envs}
    for _ in range(ROUNDS):
        for quality, env in envs.items():
            start = time.perf_counter()
            for _ in range(FRAMES):
                env.render()
            rates[quality].append(FRAMES / (time.perf_counter() - start))
    for env in envs.values():
        env.close()
    return {q: statistics.median(r) for q, r in rates.items()}


def render_limit(size: int = 112) -> tuple[float, float, float]:
    """Frames per second of env.render() (``fast``) and of a bare Renderer on the same state and
    camera, interleaved; and the median per-round ratio (1.0: the env renders at the limit)."""
    env = gym.make(mcenv.ENV_ID, render_mode="rgb_array", width=size, height=size)
    env.reset(seed=0, options={"task": "stir"})
    env.render()
    inner = env.unwrapped
    model, data = inner.model, inner.data
    renderer = mujoco.Renderer(model, size, size)
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
    camera = model.camera(inner.camera).id

    def raw() -> None:
        renderer.update_scene(data, camera=camera)
        renderer.render()

    env_rates, raw_rates = [], []
    for _ in range(PAIRED_ROUNDS):
        for fn, rates in ((env.render, env_rates), (raw, raw_rates)):
            start = time.perf_counter()
            for _ in range(FRAMES):
                fn()
            rates.append(FRAMES / (time.perf_counter() - start))
    renderer.close()
    env.close()
    ratio = statistics.median(e / r for e, r in zip(env_rates, raw_rates, strict=True))
    return statistics.median(env_rates), statistics.median(raw_rates), ratio


def env_vs_raw(size: int = 112) -> tuple[float, float, float, float]:
    """Control steps per second with a frame each: the env, and raw mj_step + Renderer.

    Both start from the same state (the env's, just after reset) and hold the hand still, so
    the physics is the same and the difference is the env's own work (contact checks every
    physics step, the trajectory sample, the observation, the wrappers). A third figure is
    the env under random actions (more contacts as the hand moves).
    """
    env = gym.make(mcenv.ENV_ID, render_mode="rgb_array", width=size, height=size)
    env.reset(seed=0, options={"task": "stir"})
    inner = env.unwrapped
    model = inner.model
    start = mujoco.MjData(model)
    mujoco.mj_copyData(start, model, inner.data)
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, size, size)
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
    hold = np.zeros(7)
    hold[6] = 1.0  # keep holding the spoon
    moves = np.random.default_rng(0).uniform(-0.3, 0.3, (FRAMES, 7))

    def run_env(actions: np.ndarray) -> float:
        mujoco.mj_copyData(inner.data, model, start)
        inner._steps = 0
        begin = time.perf_counter()
        for a in actions:
            env.step(a)
            env.render()
        return FRAMES / (time.perf_counter() - begin)

    def run_raw() -> float:
        mujoco.mj_copyData(data, model, start)
        begin = time.perf_counter()
        for _ in range(FRAMES):
            mujoco.mj_step(model, data, nstep=inner.frame_skip)
            renderer.update_scene(data, camera="ego")
            renderer.render()
        return FRAMES / (time.perf_counter() - begin)

    env_rates, raw_rates, moving = [], [], []
    for _ in range(PAIRED_ROUNDS):
        env_rates.append(run_env(np.tile(hold, (FRAMES, 1))))
        raw_rates.append(run_raw())
        moving.append(run_env(moves))
    renderer.close()
    env.close()
    ratio = statistics.median(e / r for e, r in zip(env_rates, raw_rates, strict=True))
    return (
        statistics.median(env_rates),
        statistics.median(raw_rates),
        ratio,
        statistics.median(moving),
    )


def memory_growth(cycles: int = CYCLES) -> tuple[float, float]:
    """RSS (MB) after a few warm-up cycles and after ``cycles`` make/reset/render/close."""
    for _ in range(3):
        env = gym.make(mcenv.ENV_ID, render_mode="rgb_array")
        env.reset(seed=0)
        env.render()
        env.close()
    before = _rss_mb()
    for i in range(cycles):
        env = gym.make(mcenv.ENV_ID, render_mode="rgb_array")
        env.reset(seed=i)
        env.render()
        env.close()
    return before, _rss_mb()


_FRANKA_SCRIPT = textwrap.dedent(
    """
    import os, statistics, time
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym, gymnasium_robotics
    gym.register_envs(gymnasium_robotics)
    env = gym.make("FrankaKitchen-v1", render_mode="rgb_array", width=256, height=256)
    env.reset(seed=0)
    env.render()
    def rate(fn, n=10):
        rates = []
        for _ in range(3):
            start = time.perf_counter()
            for _ in range(n):
                fn()
            rates.append(n / (time.perf_counter() - start))
        return statistics.median(rates)
    print("FRANKA_RENDER", rate(env.render))
    print("FRANKA_STEP_RENDER", rate(lambda: (env.step(env.action_space.sample()), env.render())))
    """
)


def franka_fps() -> str:
    """Build a venv with gymnasium-robotics and mujoco 3.x, and time FrankaKitchen-v1."""
    python = FRANKA_VENV / "bin" / "python"
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(FRANKA_VENV)], check=True)
        subprocess.run(
            [str(python), "-m", "pip", "install", "-q", *FRANKA_PACKAGES],
            check=True,
            timeout=1200,
        )
    out = subprocess.run(
        [str(python), "-c", _FRANKA_SCRIPT],
        capture_output=True,
        text=True,
        timeout=1200,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )
    figures = dict(line.split() for line in out.stdout.splitlines() if line.startswith("FRANKA"))
    if len(figures) != 2:
        return "failed: " + (out.stderr.strip().splitlines() or ["no output"])[-1]
    render, both = float(figures["FRANKA_RENDER"]), float(figures["FRANKA_STEP_RENDER"])
    return f"render {render:.2f} fps, step+render {both:.2f} steps/s"


def measure(cycles: int) -> dict:
    """Every figure of this bench (FrankaKitchen aside), as a dict."""
    out: dict = {"mujoco": mujoco.__version__, "MUJOCO_GL": os.environ.get("MUJOCO_GL")}
    out["render fps"] = render_fps(112)
    out["render env"], out["render raw"], out["render ratio"] = render_limit(112)
    env_rate, raw_rate, ratio, moving = env_vs_raw(112)
    out.update({"step env": env_rate, "step raw": raw_rate, "step ratio": ratio})
    out["step moving"] = moving
    out["rss before"], out["rss after"] = memory_growth(cycles)
    out["cycles"] = cycles
    return out


def report(m: dict) -> None:
    """Print one measurement."""
    from baseline import cpu_model

    print(f"{cpu_model()}; mujoco {m['mujoco']}, MUJOCO_GL={m['MUJOCO_GL']}")
    for quality, fps in m["render fps"].items():
        print(f"render 112x112 rgb_array, quality={quality:<5} {fps:8.1f} fps")
    print(f"env.render (fast)                     {m['render env']:8.1f} fps")
    print(f"bare mujoco.Renderer, same state      {m['render raw']:8.1f} fps")
    print(f"ratio env/bare render                 {m['render ratio']:8.3f} (median per round)")
    print(f"env step+render (112x112, same state) {m['step env']:8.1f} steps/s")
    print(f"raw mj_step x frame_skip + Renderer   {m['step raw']:8.1f} steps/s")
    print(f"ratio env/raw                         {m['step ratio']:8.3f} (median per round)")
    print(f"env step+render, random actions       {m['step moving']:8.1f} steps/s")
    before, after = m["rss before"], m["rss after"]
    print(
        f"RSS over {m['cycles']} make/render/close cycles: {before:.1f} -> {after:.1f} MB "
        f"(+{after - before:.1f} MB, goal < 50)"
    )


def compare(rev: str, python: str, cycles: int) -> None:
    """Measure revision ``rev`` and this checkout one after the other; print both and ratios."""
    from baseline import ROOT, export_revision, run_measurement

    old_root = export_revision(rev)
    old = run_measurement(python, old_root, "bench_env.py", ["--cycles", str(cycles)])
    new = run_measurement(sys.executable, ROOT, "bench_env.py", ["--cycles", str(cycles)])
    print(f"--- baseline {rev}")
    report(old)
    print("--- this checkout")
    report(new)
    print("--- new / baseline")
    for key in ("render env", "step env", "step raw", "step moving"):
        print(f"  {key:<12} {new[key] / old[key]:.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--franka", action="store_true", help="also time FrankaKitchen-v1")
    parser.add_argument("--cycles", type=int, default=CYCLES, help="make/render/close cycles")
    parser.add_argument("--baseline", metavar="REV", help="git revision measured alongside")
    parser.add_argument("--baseline-python", default=sys.executable, help="interpreter for REV")
    parser.add_argument("--json", action="store_true", help="print one JSON line (for --baseline)")
    args = parser.parse_args()
    if args.baseline:
        compare(args.baseline, args.baseline_python, args.cycles)
        return
    result = measure(args.cycles)
    if args.json:
        print(json.dumps(result))
        return
    report(result)
    if args.franka:
        ours = render_fps(256)["fast"]
        print(f"MotionCodeKitchen-v0 render 256x256 fast   {ours:8.1f} fps")
        print(f"FrankaKitchen-v1 256x256 rgb_array          {franka_fps()}")


if __name__ == "__main__":
    main()
