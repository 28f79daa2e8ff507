"""CPU cost of an episode's physics with the dough simulated in every episode (as before issue
14) and simulated only where it can be touched (now), interleaved in one process.

    python bench/bench_dough.py                      # 5 tasks, 4 seeds each
    python bench/bench_dough.py --tasks stir squeeze --seeds 8

Both kitchens run the same scripted episodes (task, seed, variant); ``always`` is the env with
a ``KitchenSim(dough_always=True)``. Reported per episode: CPU seconds inside ``mujoco.mj_step``
(the settle steps at reset included) and of the whole episode (reset, steps, sensing,
labelling), medians over seeds, after one warm-up episode in each. CPU time
(``time.process_time``), not wall clock, so a shared machine's load changes the figures less;
the ratio is the figure to read.
"""

from __future__ import annotations

import argparse
import statistics
import time
from types import SimpleNamespace

import mcenv  # noqa: F401  (before mujoco: it sets MUJOCO_GL=egl)
from mcenv import physics
from mcenv.demos import run_episode
from mcenv.env import MotionCodeKitchenEnv
from mcenv.tasks import task_variants

TASKS = ("press", "stir", "cut", "wipe", "pour", "squeeze")
"""Five tasks that do not touch the dough, and one that does (squeeze)."""


def _timed_mujoco(clock: dict[str, float]) -> SimpleNamespace:
    """The mujoco module as mcenv.physics sees it, with mj_step's CPU time added to ``clock``."""
    real = physics.mujoco

    def mj_step(m, d, nstep: int = 1) -> None:
        start = time.process_time()
        real.mj_step(m, d, nstep=nstep)
        clock["mj_step"] += time.process_time() - start

    names = {n: getattr(real, n) for n in dir(real) if not n.startswith("__")}
    return SimpleNamespace(**{**names, "mj_step": mj_step})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--seeds", type=int, default=4)
    args = parser.parse_args()
    clock = {"mj_step": 0.0}
    physics.mujoco = _timed_mujoco(clock)
    always, now = MotionCodeKitchenEnv(), MotionCodeKitchenEnv()
    always.sim = physics.KitchenSim(dough_always=True)
    for env in (always, now):  # warm up: imports, the settled dough, numpy's first calls
        run_episode(env, args.tasks[0], 0, variant=0)
    rows = {}
    for task in args.tasks:
        times: dict[str, list[tuple[float, float]]] = {"always": [], "now": []}
        codes: dict[str, list[str]] = {"always": [], "now": []}
        for seed in range(args.seeds):
            variant = seed % len(task_variants(task))
            for name, env in (("always", always), ("now", now)):
                clock["mj_step"] = 0.0
                start = time.process_time()
                info, _, _ = run_episode(env, task, seed, variant=variant)
                times[name].append((clock["mj_step"], time.process_time() - start))
                codes[name].append(info["executed_code"])
        same = codes["always"] == codes["now"]
        rows[task] = (times, same, now.model.nv, always.model.nv)
    print(f"{'task':<8} {'nv':>7}  {'mj_step ms/ep':>21}  {'episode ms':>21}  same codes")
    for task, (times, same, nv_now, nv_always) in rows.items():
        step = [statistics.median(t[0] for t in times[k]) * 1e3 for k in ("always", "now")]
        whole = [statistics.median(t[1] for t in times[k]) * 1e3 for k in ("always", "now")]
        print(
            f"{task:<8} {nv_always:>3}>{nv_now:<3}  "
            f"{step[0]:6.1f} -> {step[1]:6.1f} ({step[1] / step[0]:.2f}x)  "
            f"{whole[0]:6.1f} -> {whole[1]:6.1f} ({whole[1] / whole[0]:.2f}x)  {same}"
        )
    always.close()
    now.close()


if __name__ == "__main__":
    main()
