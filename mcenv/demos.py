"""Scripted demonstrations: run a task's motion in the kitchen, render it, measure its code.

:func:`record_demo` plays the task's scripted motion (``mcenv.scripts``) in
``MotionCodeKitchen-v0`` and renders frames at ``fps`` only (rendering is the cost), for one
camera or several, and returns a :class:`Demo`: the frames, the declared code (the task's) and
the measured code (the labeller's, from the physics, with its evidence). :func:`check_labels`
runs every task over many seeds without rendering and tabulates, per component, how often the
measured code agrees with the declared one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mcenv.taxonomy import COMPONENT_TITLES, COMPONENTS, MotionCode
from mcenv.trajectory import Trajectory

MOTION_STREAM = 0x6D6F74
"""Entropy mixed into a demo's seed for its motion's generator, so the script's draws (speed,
amplitude, cycles, direction) are independent of the env's (placement, colours)."""

MIN_SECONDS = 3.0
"""Shortest demo (s): the dataset's clips last 3-5 s (issue 5). A script that is done sooner
starts with a still pause at its start pose (no motion, so no swing, extent or own motion; any
contact it adds is contact already held at the start)."""

MAX_FPS = 25.0
"""Highest frame rate a demo renders: one frame per control step of the env's default 40 ms."""


@dataclass
class Demo:
    """One recorded demonstration."""

    task: str
    seed: int
    fps: float
    frames: dict[str, np.ndarray]
    declared: MotionCode
    measured: MotionCode
    evidence: dict[str, Any]
    nouns: tuple[str, ...]
    trajectory: Trajectory
    actions: np.ndarray
    reward: float
    appearance: str = "train"
    variant: int = 0
    objects: str = ""

    @property
    def video(self) -> np.ndarray:
        """The first camera's frames, uint8 (T, H, W, 3)."""
        return next(iter(self.frames.values()))

    @property
    def agrees(self) -> bool:
        """Whether the measured code equals the declared one."""
        return self.measured == self.declared


def motion_rng(seed: int) -> np.random.Generator:
    """The generator a demo's motion draws its variation from."""
    return np.random.default_rng([MOTION_STREAM, int(seed)])


def _check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    return int(seed)


def run_episode(
    env: Any,
    task: str,
    seed: int,
    appearance: str = "train",
    on_step: Callable[[int], None] | None = None,
    motion: Any = None,
    min_seconds: float = MIN_SECONDS,
    variant: int | None = None,
    start: Any = None,
    target: MotionCode | None = None,
) -> tuple[dict[str, Any], np.ndarray, float]:
    """Play ``task``'s scripted motion (or ``motion``, e.g. a composed one, in the default
    objects of ``task``'s scene) for one episode of ``env`` (the unwrapped kitchen env).

    ``variant`` picks the task's objects (``mcenv.tasks.task_variants``); ``None`` lets the env
    draw them from the seed (variant 0 with a ``motion``). ``start`` (a ``mcenv.tasks.Start``)
    replaces the task's start pose and ``target`` its code as the episode's target, as a
    composed motion's scene sets them.
    The episode lasts exactly the motion's steps, at least ``min_seconds`` (the env truncates
    then, and measures the code);
    ``on_step(i)`` is called after reset (i = 0) and after each step i. Returns the final info
    (``executed_code``, ``evidence``...), the actions (N, 7) and the reward (against ``target``
    when given, else the task's declared code).
    """
    from mcenv.scripts import motion_for

    seed = _check_seed(seed)
    options: dict[str, Any] = {"task": task, "appearance": appearance}
    if variant is not None:
        options["variant"] = variant
    elif motion is not None:
        options["variant"] = 0
    if start is not None:
        options["start"] = start
    if target is not None:
        options["target_code"] = str(target)
    if motion is None:
        motion = motion_for(task, env.state_layout, env.dt)
    obs, info = env.reset(seed=seed, options=options)
    min_steps = int(np.ceil(min_seconds / env.dt - 1e-9))
    motion.reset(motion_rng(seed), {**info, "min_steps": min_steps})
    env.max_steps = motion.steps
    if on_step is not None:
        on_step(0)
    actions = np.zeros((motion.steps, 7))
    reward = 0.0
    for i in range(motion.steps):
        actions[i] = motion.act(obs)
        obs, reward, _, _, info = env.step(actions[i])
        if on_step is not None:
            on_step(i + 1)
    return info, actions, float(reward)


def frame_steps(steps: int, dt: float, fps: float) -> np.ndarray:
    """Control steps (0 = after reset) at which frames at ``fps`` fall, for a ``steps`` episode."""
    times = np.arange(0.0, steps * dt + 1e-9, 1.0 / fps)
    return np.unique(np.clip(np.round(times / dt).astype(int), 0, steps))


def _cameras(camera: str, cameras: Sequence[str] | None) -> tuple[str, ...]:
    from mcenv.scene import parse_view

    chosen = tuple(cameras) if cameras else (camera,)
    if not chosen:
        raise ValueError("cameras must name at least one camera")
    for name in chosen:
        parse_view(name)
    if len(set(chosen)) != len(chosen):
        raise ValueError(f"cameras repeat a camera: {list(chosen)}")
    return chosen


def record_demo(
    task: str,
    seed: int = 0,
    width: int = 112,
    height: int = 112,
    camera: str = "ego",
    cameras: Sequence[str] | None = None,
    fps: float = 6.0,
    appearance: str = "train",
    quality: str = "fast",
    variant: int | None = None,
) -> Demo:
    """Run ``task``'s scripted motion with episode seed ``seed`` and render it at ``fps``.

    ``cameras`` (e.g. ``("ego", "third")``) renders several views of the same episode; without
    it, ``camera`` alone. ``appearance`` ``"heldout"`` draws colours, lighting and camera poses
    from ranges the ``"train"`` pool never uses. ``variant`` picks the task's objects
    (``mcenv.tasks.task_variants``; ``None``: drawn from the seed). The same arguments give
    identical frames.
    """
    from mcenv.tasks import get_task

    spec = get_task(task, 0 if variant is None else variant)
    return _record(
        spec.name,
        spec.code,
        None,
        seed,
        width,
        height,
        camera,
        cameras,
        fps,
        appearance,
        quality,
        variant,
    )


def record_composed(
    code: MotionCode | str,
    seed: int = 0,
    width: int = 112,
    height: int = 112,
    camera: str = "ego",
    cameras: Sequence[str] | None = None,
    fps: float = 6.0,
    appearance: str = "train",
    quality: str = "fast",
) -> Demo:
    """Like :func:`record_demo`, for a code performed by a composed motion (``mcenv.compose``):
    the seed draws the scene (objects and place) and the motion's parameters; ``declared`` is
    ``code``, ``task`` the scene's task, ``reward`` against ``code``."""
    from mcenv.compose import context_for

    seed = _check_seed(seed)
    comp = context_for(code, seed)
    return _record(
        comp.task,
        comp.code,
        comp.plan,
        seed,
        width,
        height,
        camera,
        cameras,
        fps,
        appearance,
        quality,
        comp.variant,
        comp.start,
    )


def measure_composed(code: MotionCode | str, seeds: Sequence[int] | int = 3) -> list[MotionCode]:
    """Run the composed motion for ``code`` with each seed (``seeds`` an int: 0..seeds-1) as
    :func:`record_composed` runs it, without rendering; the measured codes."""
    from mcenv.env import MotionCodeKitchenEnv

    chosen = range(seeds) if isinstance(seeds, int) else seeds
    env = MotionCodeKitchenEnv()
    try:
        return [run_composed(env, code, seed)[0] for seed in chosen]
    finally:
        env.close()


def run_composed(
    env: Any, code: MotionCode | str, seed: int, appearance: str = "train"
) -> tuple[MotionCode, dict[str, Any], Any]:
    """One composed episode of ``code`` with ``seed`` (and ``appearance``) in ``env``
    (unrendered): the measured code, the final info and the composition (scene and plan)."""
    from mcenv.compose import context_for
    from mcenv.motions import Script

    comp = context_for(code, seed)
    motion = Script(comp.plan, env.state_layout, env.dt)
    info, _, _ = run_episode(
        env,
        comp.task,
        seed,
        appearance,
        motion=motion,
        variant=comp.variant,
        start=comp.start,
        target=comp.code,
    )
    return MotionCode.parse(info["executed_code"]), info, comp


ENV_CACHE_SIZE = 4
"""Kitchens kept per process, one per (width, height, quality): a renderer's GL context costs
~115 ms to create (measured here), a third of a whole demo, and every episode resets the
physics and the scene's variation from the seed, so reusing one changes no output."""

_ENVS: dict[tuple[int, int, str], Any] = {}


def _cached_env(width: int, height: int, quality: str) -> Any:
    """The process's kitchen env for this image size and quality, created on first use."""
    from mcenv.env import MotionCodeKitchenEnv

    key = (width, height, quality)
    if key not in _ENVS:
        env = MotionCodeKitchenEnv(width=width, height=height, quality=quality)
        if len(_ENVS) >= ENV_CACHE_SIZE:
            _ENVS.pop(next(iter(_ENVS))).close()
        _ENVS[key] = env
    return _ENVS[key]


def _record(
    task: str,
    declared: MotionCode,
    plan: Any,
    seed: int,
    width: int,
    height: int,
    camera: str,
    cameras: Sequence[str] | None,
    fps: float,
    appearance: str,
    quality: str,
    variant: int | None,
    start: Any = None,
) -> Demo:
    """Run one episode (the task's script, or ``plan`` in its scene from ``start``) and render
    it at ``fps``; the reward is against ``declared``."""
    from mcenv.motions import Script
    from mcenv.tasks import get_task

    views = _cameras(camera, cameras)
    if not isinstance(fps, int | float) or not 0 < fps <= MAX_FPS:
        raise ValueError(f"fps must be in (0, {MAX_FPS:g}], got {fps!r}")
    env = _cached_env(width, height, quality)
    frames: dict[str, list[np.ndarray]] = {v: [] for v in views}
    wanted: set[int] = set()

    def render(i: int) -> None:
        if i == 0:
            wanted.update(frame_steps(env.max_steps, env.dt, fps).tolist())
        if i not in wanted:
            return
        for view in views:
            frames[view].append(env.render_camera(view))

    motion = None if plan is None else Script(plan, env.state_layout, env.dt)
    info, actions, reward = run_episode(
        env, task, seed, appearance, render, motion, variant=variant, start=start, target=declared
    )
    spec = get_task(task, info["variant"])
    trajectory = env.trajectory()
    return Demo(
        task=spec.name,
        seed=int(seed),
        fps=float(fps),
        frames={v: np.stack(f) for v, f in frames.items()},
        declared=declared,
        measured=MotionCode.parse(info["executed_code"]),
        evidence=info["evidence"],
        nouns=tuple(spec.nouns),
        trajectory=trajectory,
        actions=actions,
        reward=reward,
        appearance=appearance,
        variant=spec.variant,
        objects=spec.objects,
    )


# ----- checking the labels ---------------------------------------------------------------------


@dataclass
class TaskAgreement:
    """How often one task's measured code agreed with its declared code, per component."""

    task: str
    declared: MotionCode
    episodes: int = 0
    agree: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COMPONENTS, 0))
    whole: int = 0
    misses: list[tuple[int, MotionCode, str]] = field(default_factory=list)
    objects: dict[str, int] = field(default_factory=dict)

    def add(self, seed: int, measured: MotionCode, objects: str = "") -> None:
        """Count one episode, done with ``objects`` (the task variant's, ``"whisk>bowl"``)."""
        self.episodes += 1
        self.objects[objects] = self.objects.get(objects, 0) + 1
        for name, a, b in zip(COMPONENTS, self.declared.parts, measured.parts, strict=True):
            self.agree[name] += int(a == b)
        if measured == self.declared:
            self.whole += 1
        else:
            self.misses.append((seed, measured, objects))


@dataclass
class CheckTable:
    """Per-task agreement of measured and declared codes over ``seeds`` episodes each."""

    seeds: int
    rows: list[TaskAgreement]

    @property
    def episodes(self) -> int:
        return sum(r.episodes for r in self.rows)

    @property
    def disagreements(self) -> int:
        """Episodes whose measured code differs from the declared one."""
        return sum(r.episodes - r.whole for r in self.rows)

    @property
    def all_agree(self) -> bool:
        return self.disagreements == 0


def check_labels(
    seeds: int = 25,
    tasks: Sequence[str] | None = None,
    appearance: str = "train",
    progress: bool = False,
    start: int = 0,
) -> CheckTable:
    """Run every task (or ``tasks``) over seeds start..start+seeds-1 without rendering; tabulate
    agreement. A large ``start`` checks seeds like the generator's (drawn from 0..2^32).

    Seed ``s`` of a task with ``n`` object sets uses variant ``s % n``, so every set is checked
    on its share of the seeds (generated data lets the seed draw them); the table counts the
    episodes per set."""
    from tqdm import tqdm

    from mcenv.env import MotionCodeKitchenEnv
    from mcenv.tasks import TASKS, get_task, task_variants

    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"seeds must be a positive int, got {seeds!r}")
    start = _check_seed(start)
    names = [get_task(t).name for t in (tasks or TASKS)]
    env = MotionCodeKitchenEnv()
    rows = []
    try:
        jobs = [(t, s) for t in names for s in range(start, start + seeds)]
        bar = tqdm(jobs, desc="check-labels", unit="ep", disable=not progress)
        current: TaskAgreement | None = None
        for task, seed in bar:
            if current is None or current.task != task:
                current = TaskAgreement(task, get_task(task).code)
                rows.append(current)
            variant = seed % len(task_variants(task))
            info, _, _ = run_episode(env, task, seed, appearance, variant=variant)
            objects = get_task(task, info["variant"]).objects
            current.add(seed, MotionCode.parse(info["executed_code"]), objects)
    finally:
        env.close()
    return CheckTable(seeds, rows)


def format_check_table(table: CheckTable) -> str:
    """The agreement table: one row per task, the percentage per component and whole code."""
    short = {"interaction": "inter", "recurrence": "recur", "prismatic": "prism",
             "revolute": "revol", "passive": "pass"}  # fmt: skip
    head = f"{'task':<16} {'declared':<14} {'n':>4} " + " ".join(
        f"{short[c]:>6}" for c in COMPONENTS
    )
    lines = [head + f" {'code':>6}  objects (episodes)", "-" * (len(head) + 27)]
    for r in table.rows:
        cells = " ".join(f"{100.0 * r.agree[c] / r.episodes:>5.1f}%" for c in COMPONENTS)
        whole = 100.0 * r.whole / r.episodes
        used = ", ".join(f"{o} {n}" for o, n in sorted(r.objects.items()))
        lines.append(
            f"{r.task:<16} {str(r.declared):<14} {r.episodes:>4} {cells} {whole:>5.1f}%  {used}"
        )
    total = table.episodes
    per = " ".join(
        f"{100.0 * sum(r.agree[c] for r in table.rows) / total:>5.1f}%" for c in COMPONENTS
    )
    whole = 100.0 * (total - table.disagreements) / total
    sets = sum(len(r.objects) for r in table.rows)
    lines.append("-" * (len(head) + 27))
    lines.append(f"{'all':<16} {'':<14} {total:>4} {per} {whole:>5.1f}%  {sets} object sets")
    misses = [(r.task, s, m, o) for r in table.rows for s, m, o in r.misses]
    if misses:
        lines.append(f"{len(misses)} episode(s) disagree:")
        lines += [
            f"  {t} seed {s}" + (f" ({o})" if o else "") + f": measured {m}"
            for t, s, m, o in misses
        ]
    titles = ", ".join(f"{short[c]} = {COMPONENT_TITLES[c]}" for c in COMPONENTS)
    lines.append(f"({titles}; code = whole code)")
    return "\n".join(lines)


__all__ = [
    "CheckTable",
    "Demo",
    "TaskAgreement",
    "check_labels",
    "format_check_table",
    "frame_steps",
    "motion_rng",
    "measure_composed",
    "record_composed",
    "record_demo",
    "run_composed",
    "run_episode",
]
