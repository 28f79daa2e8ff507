"""Write synthetic labelled clip datasets: videos per camera, optional optical flow, trajectories,
an EPIC-KITCHENS-style manifest and a dataset card.

Two modes: task-first (``codes="tasks"``, the default) plays the scripted tasks of
``mcenv.tasks``; code-first (``codes="all"``, ``"table"`` or a list) draws each clip's code, then
a scene that performs it (``mcenv.compose.context_for``), then the motion's parameters,
appearance and camera, and records the composed motion (``mcenv.demos.record_composed``). Either
way the labeller measures every clip and the measured code is the label.

Every clip is planned up front from the arguments alone (task or code, episode seed, split), so
the output is the same whatever the number of workers. Each clip's files are written to
temporary names and renamed, then a per-clip row file marks it done: a killed run, started again
with the same arguments, skips finished clips and redoes the rest.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import hashlib
import json
import os
from collections import Counter, deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcenv.balance import BALANCE_MODES, component_weights
from mcenv.taxonomy import COMPONENTS, MotionCode

GENERATOR_VERSION = "5"
"""Bumped whenever the same arguments would give different bytes (5: ``--cameras ego-heldout``
without ``--holdout-views`` renders every clip from it, not only the test episodes; 4: sites are
no longer drawn in the frames; 3: the ego view drawn from ranges, the held-out splits)."""
CAMERA_DRAW_STREAM = 7  # the episode-seeded stream --camera-draw picks each episode's view from

EPIC_COLUMNS: tuple[str, ...] = (
    "uid", "participant_id", "video_id", "narration", "start_timestamp", "stop_timestamp",
    "start_frame", "stop_frame", "verb", "verb_class", "noun", "noun_class", "all_nouns",
    "all_noun_classes",
)  # fmt: skip
"""The EPIC-KITCHENS-100 annotation columns, as EPIC names them."""

EXTRA_COLUMNS: tuple[str, ...] = (
    "motion_code", *COMPONENTS, "task", "objects", "seed", "camera", "split", "declared_code",
)  # fmt: skip
"""``motion_code`` is the code the labeller measured from the episode's physics (the label);
``objects`` the task variant's active and passive objects (``"whisk>bowl"``), drawn per seed;
``declared_code`` is what the scripted motion set out to do (the two differ only on a bug,
which ``mcenv check-labels`` exists to catch; the card counts such clips). A code-first clip's
``task`` is its scene's task (whose objects and place the composed motion uses), its nouns its
scene's objects, its verb Table II's first verb for the measured code (``CODE_FIRST_VERB`` when
the table has none), and ``declared_code`` the code drawn for it."""
MANIFEST_COLUMNS = EPIC_COLUMNS + EXTRA_COLUMNS

SPLIT_MODULUS = 10
"""Episode seed % 10: 0 -> test, 1 -> val, else train (80/10/10 by seed); with
``split_appearance`` 2 -> heldout_appearance (70/10/10/10)."""

HELDOUT_SPLITS: tuple[str, ...] = (
    "heldout_codes",
    "heldout_objects",
    "heldout_appearance",
    "heldout_views",
)
"""Splits that hold something out of train and val, beside the in-distribution ``test``."""

HOLDOUT_CODE_STREAM = 0x686F6C64
"""Entropy mixed with the dataset seed to draw the held-out codes and object-and-code pairs."""

CODE_STREAM = 0x636F6465
"""Entropy mixed with the dataset seed to order the codes of a code-first dataset's clips."""

CONTRAST_STREAM = 0x636F6E74
"""Entropy mixed with the dataset seed to draw the partner codes of a ``--contrast`` group."""

CODE_SETS: tuple[str, ...] = ("tasks", "all", "table")
"""``--codes``: the scripted tasks (task-first), every code a composed motion performs
(``mcenv.reachable_codes()``), or those of them in the paper's Table II; else a list of codes."""

CODE_FIRST_VERB = "manipulate"
"""The verb of a code-first clip whose measured code no row of Table II names."""

MANIFEST = "manifest.csv"
CARD = "dataset_card.json"
REQUEST = "request.json"
"""The arguments a folder was started with (``GenerateConfig.identity`` and the generator
version): resuming or growing checks them."""
ROWS_DIR = "rows"
TRAJECTORIES_DIR = "trajectories"


class DatasetError(ValueError):
    """A generation request or a dataset on disk that is not usable; the message says why."""


@dataclass(frozen=True)
class GenerateConfig:
    """Everything that determines a dataset's bytes (all of it goes into the card)."""

    out: str
    clips: int
    seed: int = 0
    size: int = 112
    fps: float = 6.0
    cameras: tuple[str, ...] = ("ego",)
    tasks: tuple[str, ...] = ()
    flow: bool = False
    split_appearance: bool = False
    heldout_appearance: bool = False
    holdout_codes: str = ""
    holdout_objects: bool = False
    holdout_views: bool = False
    flow_method: str = "dis"
    codes: str = "tasks"
    """``CODE_SETS`` or a comma-separated list of codes; anything but ``tasks`` is code-first."""
    balance: str = "none"
    camera_draw: tuple[str, ...] = ()
    """Views to draw one from per episode (seeded by the episode), in place of ``cameras``."""
    contrast: int = 1
    """Clips per episode context, code-first (``contrast_draws``): each group of ``contrast``
    clips shares one episode seed (scene, objects, appearance, camera) under codes that differ
    in one component; 1 gives every clip its own context."""

    @property
    def code_first(self) -> bool:
        """Whether clips are drawn code first (composed motions) rather than task first."""
        return self.codes.strip() != "tasks"

    def identity(self) -> dict:
        """The parameters that fix the content (``out`` and worker counts do not). The
        code-first fields appear only when set, so a task-first folder written before they
        existed resumes."""
        d = dataclasses.asdict(self)
        d.pop("out")
        if not self.flow:
            d.pop("flow_method")
        if not self.code_first:
            d.pop("codes")
        if self.balance == "none":
            d.pop("balance")
        if not self.camera_draw:
            d.pop("camera_draw")
        if self.contrast == 1:
            d.pop("contrast")
        return d

    def flow_spec(self):
        """How ``--flow`` computes each video's flow (``predictor.flow.FlowSpec``): the chosen
        method between consecutive frames at the dataset's fps and frame size, the way
        ``predictor`` computes it for a model at that fps and size."""
        from predictor.flow import FlowSpec, flow_method

        return FlowSpec(flow_method(self.flow_method), self.fps, self.size)


@dataclass(frozen=True)
class ClipPlan:
    """One clip to make: its index, uid, task, episode seed, split, appearance pool and the
    views to render; ``code`` the code drawn for a code-first clip (``task`` then its scene's
    task, drawn from the seed), empty for a task-first one. ``split`` is final except that a
    clip whose objects and code form a held-out pair moves to ``heldout_objects``
    (``route_split``)."""

    index: int
    uid: str
    task: str
    seed: int
    split: str
    appearance: str
    views: tuple[str, ...] = ("ego",)
    code: str = ""


@dataclass(frozen=True)
class Holdouts:
    """What the held-out splits hold out of train and val, resolved from a config."""

    codes: tuple[str, ...] = ()
    pairs: tuple[tuple[str, str], ...] = ()
    """(objects, code): ``("cup>plate", "000-0-00-01-0")``."""


def split_for_seed(seed: int, split_appearance: bool = False) -> str:
    """The split a clip belongs to, from its episode seed alone."""
    r = seed % SPLIT_MODULUS
    if r == 2 and split_appearance:
        return "heldout_appearance"
    return "test" if r == 0 else "val" if r == 1 else "train"


def _chosen_tasks(cfg: GenerateConfig, all_tasks: Sequence[str]) -> list[str]:
    tasks = list(cfg.tasks or all_tasks)
    unknown = [t for t in tasks if t not in all_tasks]
    if unknown:
        raise DatasetError(f"unknown task(s) {unknown}; known: {', '.join(all_tasks)}")
    return tasks


def chosen_codes(cfg: GenerateConfig) -> list[str]:
    """The codes a code-first config draws from, in the taxonomy's order: ``all`` every code a
    composed motion performs, ``table`` those Table II lists, or the config's list (each must be
    performable: a code none performs is refused with ``mcenv.compose``'s reason)."""
    from mcenv.compose import reachable_codes
    from mcenv.verbs import VERB_TABLE

    reachable = [str(c) for c in reachable_codes()]
    spec = cfg.codes.strip()
    if spec == "all":
        return reachable
    if spec == "table":
        table = {str(row.code) for row in VERB_TABLE}
        return [c for c in reachable if c in table]
    wanted = set(
        _codes_among(
            spec,
            reachable,
            lambda err: f"--codes: {err} (or give one of {', '.join(CODE_SETS)})",
            lambda code: f"--codes: {_not_composed(code)}",
        )
    )
    return [c for c in reachable if c in wanted]


def _not_composed(code: str) -> str:
    """Why no composed motion performs ``code``: ``mcenv.compose``'s NotComposable message (which
    contexts leave it out), or, for a code a context attempts but was not measured to perform,
    that it is not among the composable codes."""
    from mcenv.compose import NotComposable, context_for

    try:
        context_for(code)
    except NotComposable as err:
        return str(err)
    return f"{code} is not among the composable codes ('mcenv compose' lists them)"


def _codes_among(
    spec: str,
    candidates: Sequence[str],
    bad: Callable[[ValueError], str],
    absent: Callable[[str], str],
) -> list[str]:
    """The comma-separated codes of ``spec``, each parsed and one of ``candidates``; else a
    DatasetError with ``bad(error)`` or ``absent(code)`` as its message."""
    codes = []
    for text in spec.split(","):
        try:
            code = str(MotionCode.parse(text.strip()))
        except ValueError as err:
            raise DatasetError(bad(err)) from err
        if code not in candidates:
            raise DatasetError(absent(code))
        codes.append(code)
    return codes


def code_weights(codes: Sequence[str]) -> np.ndarray:
    """Code frequencies (summing to 1) under which each component's values are as equally
    frequent as the codes allow (``mcenv.balance.component_weights`` over their components)."""
    return component_weights(np.array([MotionCode.parse(c).components for c in codes]))


def draw_code_sequence(codes: Sequence[str], n: int, seed: int, balance: str) -> list[str]:
    """The code of each of ``n`` clips: shuffled rounds of ``codes`` (each code ``n/len`` times
    give or take one), or with ``balance="components"`` an apportionment of
    ``code_weights`` (clip i goes to the code furthest below its share of i + 1 clips; ties
    to a seed-drawn order)."""
    _check_balance(balance)
    out: list[str] = []
    if balance == "none":
        for rnd in range(-(-n // len(codes))):
            order = np.random.default_rng([CODE_STREAM, seed, rnd]).permutation(len(codes))
            out.extend(codes[k] for k in order)
        return out[:n]
    weights = code_weights(codes)
    order = np.random.default_rng([CODE_STREAM, seed]).permutation(len(codes))
    counts = np.zeros(len(codes))
    for i in range(n):
        deficit = weights[order] * (i + 1) - counts[order]
        k = order[int(np.argmax(deficit))]
        counts[k] += 1
        out.append(codes[k])
    return out


def episode_seed(seed: int, index: int) -> int:
    """Clip ``index``'s episode seed in a dataset with ``seed``."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


@functools.lru_cache(maxsize=16)
def code_draws(cfg: GenerateConfig) -> tuple[tuple[str, int], ...]:
    """A code-first config's (code, episode seed) per clip: clip i's own draw, or with
    ``contrast`` K, member i % K of group i // K (``contrast_draws``)."""
    codes = chosen_codes(cfg)
    k = cfg.contrast
    groups = -(-cfg.clips // k)
    seq = draw_code_sequence(codes, groups, cfg.seed, cfg.balance)
    if k == 1:
        return tuple((code, episode_seed(cfg.seed, i)) for i, code in enumerate(seq))
    held = set(_heldout_codes(cfg))
    draws: list[tuple[str, int]] = []
    for g, anchor in enumerate(seq):
        draws.extend(contrast_draws(anchor, codes, held, cfg.seed, g, k))
    return tuple(draws[: cfg.clips])


def contrast_partners(code: str, candidates: Sequence[str]) -> list[str]:
    """The candidates a composed motion performs in ``code``'s context (``mcenv.compose``) that
    differ from it in exactly one of recurrence, prismatic and revolute: the same scene can
    perform them, so only that component tells them apart."""
    return list(_partners(str(MotionCode.parse(code)), tuple(candidates)))


@functools.lru_cache(maxsize=4096)
def _partners(code: str, candidates: tuple[str, ...]) -> tuple[str, ...]:
    from mcenv.compose import NotComposable, context_for

    target = MotionCode.parse(code)
    context = context_for(target).context
    out = []
    for other in candidates:
        parsed = MotionCode.parse(other)
        pairs = zip(target.components, parsed.components, strict=True)
        diff = [i for i, (a, b) in enumerate(pairs) if a != b]
        if diff not in ([1], [2], [3]):
            continue
        try:
            same = context_for(parsed).context == context
        except NotComposable:
            same = False
        if same:
            out.append(str(parsed))
    return tuple(out)


def contrast_draws(
    anchor: str, codes: Sequence[str], held: set[str], seed: int, group: int, k: int
) -> list[tuple[str, int]]:
    """Group ``group``'s ``k`` (code, episode seed): the anchor with the group's seed, then
    partners with the same seed, each a code one component away from the anchor
    (``contrast_partners``) not yet in the group, held out exactly when the anchor is (so a
    held-out code never shares a context with a trained one). Where none is left, the member
    is the anchor's code in a context of its own (a seed drawn for it)."""
    shared = episode_seed(seed, group)
    pool = [c for c in _partners(anchor, tuple(codes)) if (c in held) == (anchor in held)]
    out = [(anchor, shared)]
    for member in range(1, k):
        used = {code for code, _ in out}
        left = [c for c in pool if c not in used]
        if left:
            rng = np.random.default_rng([CONTRAST_STREAM, seed, group, member])
            out.append((left[int(rng.integers(len(left)))], shared))
        else:
            own = np.random.SeedSequence([CONTRAST_STREAM, seed, group, member])
            out.append((anchor, int(own.generate_state(1)[0])))
    return out


def context_objects(code: str, seed: int) -> tuple[str, str]:
    """(scene task, objects) of the scene ``mcenv.compose.context_for`` draws for code and seed."""
    from mcenv.compose import context_for
    from mcenv.tasks import get_task

    comp = context_for(code, seed)
    return comp.task, get_task(comp.task, comp.variant).objects


def _component_values(codes: Iterable[str]) -> set[tuple[int, int]]:
    """(component, value) pairs the codes cover."""
    return {(i, v) for c in codes for i, v in enumerate(MotionCode.parse(c).components)}


def draw_heldout_codes(candidates: Sequence[str], k: int, seed: int) -> tuple[str, ...]:
    """``k`` codes drawn from the seed, each only if the codes left still cover every value of
    every component the candidates cover: a held-out code is a new combination of parts the
    model has seen, never a part it could not know."""
    pool = sorted(set(candidates))
    if not 0 < k < len(pool):
        raise DatasetError(f"--holdout-codes K: K must be in 1..{len(pool) - 1}, got {k}")
    need = _component_values(pool)
    rng = np.random.default_rng([HOLDOUT_CODE_STREAM, seed])
    held: list[str] = []
    for i in rng.permutation(len(pool)):
        rest = [c for c in pool if c not in held and c != pool[i]]
        if len(held) < k and _component_values(rest) == need:
            held.append(pool[i])
    if len(held) < k:
        raise DatasetError(
            f"--holdout-codes {k}: only {len(held)} of the {len(pool)} codes can be held out "
            "while the rest still show every value of every component"
        )
    return tuple(sorted(held))


def _parse_code_list(
    spec: str, candidates: Sequence[str], chosen: str = "no chosen task declares"
) -> tuple[str, ...]:
    codes = _codes_among(
        spec,
        candidates,
        lambda err: f"--holdout-codes: {err}",
        lambda code: f"--holdout-codes: {chosen} code {code}",
    )
    if set(codes) >= set(candidates):
        raise DatasetError("--holdout-codes: that holds out every code; leave some for train")
    return tuple(sorted(set(codes)))


def draw_heldout_pairs(pairs: Iterable[tuple[str, str]], seed: int) -> tuple[tuple[str, str], ...]:
    """Per code done with several object sets, one (objects, code) pair drawn from the seed
    whose active and passive objects both stay in train in other pairs: train sees the code
    and the objects, never the two together."""
    left = sorted(set(pairs))
    rng = np.random.default_rng([HOLDOUT_CODE_STREAM, seed, 1])
    held = []
    for code in sorted({c for _, c in left}):
        eligible = []
        for objects, c in left:
            if c != code or sum(c2 == code for _, c2 in left) < 2:
                continue
            rest = [o for o, c2 in left if (o, c2) != (objects, c)]
            seen = {part for o in rest for part in o.split(">")}
            if set(objects.split(">")) <= seen:
                eligible.append((objects, c))
        if eligible:
            pick = eligible[int(rng.integers(len(eligible)))]
            held.append(pick)
            left.remove(pick)
    return tuple(sorted(held))


@functools.lru_cache(maxsize=16)
def _heldout_codes(cfg: GenerateConfig) -> tuple[str, ...]:
    """The codes a config holds out (``--holdout-codes``), from its seed or its list."""
    from mcenv.tasks import TASKS, get_task

    if cfg.code_first:
        candidates = chosen_codes(cfg)
        chosen = "the chosen codes (--codes) do not include"
    else:
        tasks = _chosen_tasks(cfg, TASKS)
        candidates = sorted({str(get_task(t).code) for t in tasks})
        chosen = "no chosen task declares"
    spec = cfg.holdout_codes.strip()
    if not spec:
        return ()
    if spec.isdigit():
        return draw_heldout_codes(candidates, int(spec), cfg.seed)
    return _parse_code_list(spec, candidates, chosen)


@functools.lru_cache(maxsize=16)
def resolve_holdouts(cfg: GenerateConfig) -> Holdouts:
    """The codes and object-and-code pairs a config holds out (from its seed): held-out codes
    come from the chosen codes (code-first) or the chosen tasks' codes; pairs from the object
    sets each code is done with (the planned clips' scenes, code-first)."""
    from mcenv.tasks import TASKS, task_variants

    codes = _heldout_codes(cfg)
    tasks = [] if cfg.code_first else _chosen_tasks(cfg, TASKS)
    pairs: tuple[tuple[str, str], ...] = ()
    if cfg.holdout_objects and cfg.code_first:
        seen = {(context_objects(c, s)[1], c) for c, s in code_draws(cfg) if c not in codes}
        pairs = draw_heldout_pairs(seen, cfg.seed)
    elif cfg.holdout_objects:
        variants = [v for t in tasks for v in task_variants(t) if str(v.code) not in codes]
        pairs = draw_heldout_pairs(((v.objects, str(v.code)) for v in variants), cfg.seed)
    return Holdouts(codes, pairs)


def route_split(
    planned: str, holdouts: Holdouts, declared: str, measured: str, objects: str
) -> str:
    """A recorded clip's split: ``heldout_codes`` when its declared or measured code is held
    out (so no held-out code reaches train or val), ``heldout_objects`` when its objects and
    code are a held-out pair, else the planned split."""
    if declared in holdouts.codes or measured in holdouts.codes:
        return "heldout_codes"
    if (objects, declared) in holdouts.pairs or (objects, measured) in holdouts.pairs:
        return "heldout_objects"
    return planned


def _check_balance(balance: str) -> None:
    if balance not in BALANCE_MODES:
        raise DatasetError(f"--balance must be one of {', '.join(BALANCE_MODES)}, got {balance!r}")


def _check_codes_request(cfg: GenerateConfig) -> None:
    _check_balance(cfg.balance)
    if cfg.contrast < 1:
        raise DatasetError(f"--contrast must be at least 1, got {cfg.contrast}")
    if not cfg.code_first:
        if cfg.contrast != 1:
            raise DatasetError(
                "--contrast groups code-first clips: give it with --codes all|table|LIST"
            )
        if cfg.balance != "none":
            raise DatasetError(
                "--balance components draws codes: give it with --codes all|table|LIST"
            )
        return
    if cfg.tasks:
        raise DatasetError("--tasks chooses task-first clips: give it with --codes tasks only")
    if not cfg.codes.strip():
        raise DatasetError(f"--codes: give one of {', '.join(CODE_SETS)} or a list of codes")


def plan_clips(cfg: GenerateConfig, all_tasks: Sequence[str]) -> list[ClipPlan]:
    """The deterministic plan, one seed per clip: task-first, tasks balanced by shuffled rounds;
    code-first, each clip's code (``code_draws``) and the scene its seed draws for it."""
    from mcenv.scene import HELDOUT_EGO, parse_view
    from mcenv.tasks import get_task

    _check_codes_request(cfg)
    tasks = [] if cfg.code_first else _chosen_tasks(cfg, all_tasks)
    if cfg.clips < 1:
        raise DatasetError(f"--clips must be at least 1, got {cfg.clips}")
    if cfg.size < 16 or cfg.size % 2:
        raise DatasetError(f"--size must be even and at least 16 (mp4 frames), got {cfg.size}")
    for option, views in (("--cameras", cfg.cameras), ("--camera-draw", cfg.camera_draw)):
        for view in views:
            try:
                parse_view(view)
            except ValueError as err:
                raise DatasetError(f"{option}: {err}") from err
        if cfg.holdout_views and HELDOUT_EGO in views:
            raise DatasetError(f"--holdout-views: {HELDOUT_EGO} cannot also be a training camera")
    if cfg.camera_draw and tuple(cfg.cameras) != ("ego",):
        raise DatasetError("--camera-draw draws each episode's one view: leave --cameras out")
    held = resolve_holdouts(cfg)
    draws = code_draws(cfg) if cfg.code_first else ()
    plans = []
    order: list[int] = []
    for i in range(cfg.clips):
        code = ""
        if cfg.code_first:
            code, ep_seed = draws[i]
            task = context_objects(code, ep_seed)[0]
        else:
            rnd, pos = divmod(i, len(tasks))
            if pos == 0:
                order = list(np.random.default_rng([cfg.seed, rnd]).permutation(len(tasks)))
            ep_seed = episode_seed(cfg.seed, i)
            task = tasks[order[pos]]
        split = split_for_seed(ep_seed, cfg.split_appearance)
        if (code or str(get_task(task).code)) in held.codes:
            split = "heldout_codes"
        heldout = cfg.heldout_appearance or split == "heldout_appearance"
        appearance = "heldout" if heldout else "train"
        views = tuple(cfg.cameras)
        if cfg.camera_draw:
            draw = np.random.default_rng([ep_seed, CAMERA_DRAW_STREAM])
            views = (cfg.camera_draw[int(draw.integers(len(cfg.camera_draw)))],)
        if cfg.holdout_views and split == "test":
            views += (HELDOUT_EGO,)
        plans.append(
            ClipPlan(i, f"sim{cfg.seed}_{i:06d}", task, ep_seed, split, appearance, views, code)
        )
    return plans


def _timestamp(seconds: float) -> str:
    """EPIC's HH:MM:SS.ss form."""
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{int(h):02d}:{int(m):02d}:{s:05.2f}"


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def vocabularies(all_tasks: Sequence[str]) -> tuple[list[str], list[str]]:
    """(verbs, nouns): sorted class lists, so verb_class / noun_class are stable indices."""
    from mcenv.tasks import task_variants

    variants = [v for t in all_tasks for v in task_variants(t)]
    verbs = sorted({v.verb for v in variants})
    nouns = sorted({n for v in variants for n in v.nouns})
    return verbs, nouns


def clip_verb(code: MotionCode, verbs: Sequence[str]) -> str:
    """A code-first clip's verb: Table II's first verb for ``code`` that is in ``verbs``, else
    ``CODE_FIRST_VERB``."""
    from mcenv.verbs import verbs_for

    return next((v for v in verbs_for(code) if v in verbs), CODE_FIRST_VERB)


def code_first_verbs(all_tasks: Sequence[str]) -> list[str]:
    """A code-first dataset's verb classes: the tasks' verbs, Table II's and ``CODE_FIRST_VERB``."""
    from mcenv.verbs import VERB_TABLE

    table = {v for row in VERB_TABLE for v in row.verbs}
    return sorted(set(vocabularies(all_tasks)[0]) | table | {CODE_FIRST_VERB})


def record_clip(cfg: GenerateConfig, plan: ClipPlan):
    """The clip's demo (``mcenv.demos.Demo``), rendered from every one of its views: the
    composed motion for a code-first plan (``record_composed``), else the task's script."""
    from mcenv.demos import record_composed, record_demo

    kw = dict(
        seed=plan.seed,
        width=cfg.size,
        height=cfg.size,
        cameras=plan.views,
        fps=cfg.fps,
        appearance=plan.appearance,
    )
    if plan.code:
        return record_composed(plan.code, **kw)
    return record_demo(plan.task, **kw)


def make_clip(cfg: GenerateConfig, plan: ClipPlan) -> list[dict]:
    """Record one clip, write its files atomically, return its manifest rows (one per camera)."""
    from mcenv.scene import HELDOUT_EGO
    from mcenv.tasks import TASKS, get_task
    from predictor.video import write_video

    out = Path(cfg.out)
    demo = record_clip(cfg, plan)
    if demo.task != plan.task:
        raise DatasetError(f"clip {plan.uid}: planned scene {plan.task}, recorded {demo.task}")
    demo.trajectory.meta.update(
        declared=str(demo.declared),
        measured=str(demo.measured),
        task=plan.task,
        seed=str(plan.seed),
    )
    demo.trajectory.save(trajectory_path(out, plan.uid))
    task = get_task(plan.task, demo.variant)
    verbs, nouns = vocabularies(TASKS)
    verb = task.verb
    if plan.code:
        verbs = code_first_verbs(TASKS)
        verb = clip_verb(demo.measured, verbs)
    split = route_split(
        plan.split, resolve_holdouts(cfg), str(demo.declared), str(demo.measured), task.objects
    )
    rows = []
    for camera in plan.views:
        if cfg.holdout_views and camera == HELDOUT_EGO and split != "test":
            continue  # the split shows only in-distribution test episodes from held-out views
        frames = demo.frames[camera]
        video_id = f"{plan.uid}_{camera}"
        write_video(out / "videos" / f"{video_id}.mp4", frames, cfg.fps)
        if cfg.flow:
            from predictor.flow import save_flow

            spec = cfg.flow_spec()
            save_flow(out / "flow" / f"{video_id}.npz", spec.compute(frames), spec.method, spec)
        code = demo.measured
        rows.append(
            {
                "uid": video_id,
                "participant_id": f"SIM{plan.appearance[0].upper()}",
                "video_id": video_id,
                "narration": f"{verb} {' '.join(task.nouns[:1])}".strip(),
                "start_timestamp": _timestamp(0.0),
                "stop_timestamp": _timestamp((len(frames) - 1) / cfg.fps),
                "start_frame": 1,
                "stop_frame": len(frames),
                "verb": verb,
                "verb_class": verbs.index(verb),
                "noun": task.nouns[0],
                "noun_class": nouns.index(task.nouns[0]),
                "all_nouns": repr(list(task.nouns)),
                "all_noun_classes": repr([nouns.index(n) for n in task.nouns]),
                "motion_code": str(code),
                "declared_code": str(demo.declared),
                **dict(zip(COMPONENTS, code.components, strict=True)),
                "task": plan.task,
                "objects": task.objects,
                "seed": plan.seed,
                "camera": camera,
                "split": "heldout_views" if camera == HELDOUT_EGO else split,
            }
        )
    _atomic_write_text(out / ROWS_DIR / f"{plan.uid}.json", json.dumps(rows, sort_keys=True))
    return rows


def episode_id(video_id: str, camera: str) -> str:
    """The episode (its trajectory's name) a generated video belongs to: the video id,
    ``<episode>_<camera>``, less the camera."""
    return video_id[: -len(camera) - 1]


def trajectory_path(root: str | os.PathLike, episode: str) -> Path:
    """Where a dataset keeps an episode's trajectory: one file per episode, shared by the
    episode's cameras (see ``episode_id``)."""
    return Path(root) / TRAJECTORIES_DIR / f"{episode}.npz"


def _clip_id(row: Mapping) -> str:
    """The clip (episode) a manifest row belongs to: its video id less the camera."""
    return episode_id(row["video_id"], row["camera"])


def _done(out: Path, plan: ClipPlan, cfg: GenerateConfig) -> bool:
    """A clip is done when its row file exists and every file it names is there."""
    row_file = out / ROWS_DIR / f"{plan.uid}.json"
    if not row_file.exists():
        return False
    cameras = [r["camera"] for r in json.loads(row_file.read_text())]
    return all(p.exists() for p in _clip_files(out, plan.uid, cameras, cfg.flow))


def _clip_files(out: Path, uid: str, cameras: Sequence[str], flow: bool) -> list[Path]:
    files = [trajectory_path(out, uid)]
    files += [out / "videos" / f"{uid}_{c}.mp4" for c in cameras]
    if flow:
        files += [out / "flow" / f"{uid}_{c}.npz" for c in cameras]
    return files


def growth_problem(have: GenerateConfig, want: GenerateConfig) -> str:
    """Why a folder generated with ``have`` cannot grow into ``want`` by making more clips ('' when
    it can): only ``clips`` may differ, upward, and the clips it holds must keep their plans
    (task, seed, split, views) and the held-out sets their members, so the grown folder is the
    one ``want`` makes from scratch."""
    if have.identity() | {"clips": want.clips} != want.identity():
        return "arguments other than --clips differ"
    if want.clips < have.clips:
        return f"it holds {have.clips} clips, more than --clips {want.clips}"
    from mcenv.tasks import TASKS

    if resolve_holdouts(have) != resolve_holdouts(want):
        return "the held-out sets depend on --clips here (--holdout-objects with code-first)"
    if plan_clips(want, TASKS)[: have.clips] != plan_clips(have, TASKS):
        return "the first clips' plans would change"
    return ""


def requested_clips(out: str | Path) -> int | None:
    """The ``--clips`` the dataset folder ``out`` was last started or grown with; None where no
    generation was started there."""
    req = Path(out) / REQUEST
    return int(json.loads(req.read_text())["clips"]) if req.exists() else None


def _check_same_request(out: Path, cfg: GenerateConfig) -> None:
    """Refuse to resume into a folder that was started with other arguments or by another
    generator version (its clips would differ from the ones this version makes); a folder made
    with fewer clips and otherwise the same arguments grows (``growth_problem``)."""
    req = out / REQUEST
    ident = json.dumps(cfg.identity(), sort_keys=True)
    request = {**cfg.identity(), "generator_version": GENERATOR_VERSION}
    if req.exists():
        have = json.loads(req.read_text())
        version = str(have.pop("generator_version", "1"))
        if version != GENERATOR_VERSION:
            raise DatasetError(
                f"{out} was started by generator version {version}, this is version "
                f"{GENERATOR_VERSION} (its clips would differ); use a new --out"
            )
        if json.dumps(have, sort_keys=True) == ident:
            return
        if json.dumps({**have, "clips": cfg.clips}, sort_keys=True) != ident:
            raise DatasetError(
                f"{out} was generated with other arguments ({json.dumps(have, sort_keys=True)}); "
                "use a new --out or the same arguments to resume"
            )
        problem = growth_problem(dataclasses.replace(cfg, clips=int(have["clips"])), cfg)
        if problem:
            raise DatasetError(
                f"{out} cannot grow from {have['clips']} to {cfg.clips} clips: {problem}; "
                "use a new --out"
            )
    _atomic_write_text(req, json.dumps(request, sort_keys=True))


def _make_dirs(out: Path, cfg: GenerateConfig) -> None:
    """The dataset's folders, which make_clip writes into."""
    for sub in ("videos", TRAJECTORIES_DIR, ROWS_DIR, *(("flow",) if cfg.flow else ())):
        (out / sub).mkdir(parents=True, exist_ok=True)


WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1"}
"""Set for spawned generator workers: each worker is one process per core, so BLAS threads of
their own only spin against the other worker (1-2.5% of a clip's CPU measured)."""


def _init_worker() -> None:
    """A generator worker runs OpenCV on one thread: with one worker per core its flow threads
    only compete with the other worker (DIS gives the same flow on one thread, for less CPU)."""
    import cv2

    cv2.setNumThreads(1)


def _spawn_pool(workers: int):
    """A spawn pool of generator workers started with ``WORKER_ENV`` (this process's own
    environment is left as it was)."""
    import multiprocessing as mp

    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        return mp.get_context("spawn").Pool(workers, initializer=_init_worker)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _worker(args: tuple[GenerateConfig, ClipPlan]) -> int:
    cfg, plan = args
    make_clip(cfg, plan)
    return plan.index


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def resolve_workers(workers: int, clips: int) -> int:
    """``workers`` as given, or for 0 one per usable core; never more than the clips to make."""
    if workers < 0:
        raise ValueError(f"workers must be 0 (one per core) or positive, got {workers}")
    return max(1, min(workers or usable_cores(), clips))


def run_plans(
    cfg: GenerateConfig,
    plans: Sequence[ClipPlan],
    workers: int,
    backend: str,
    progress: Callable[[int], None],
) -> None:
    """Make every planned clip with the chosen backend; ``progress`` is called once per clip."""
    jobs = [(cfg, p) for p in plans]
    if backend == "ray":
        _run_ray(jobs, workers, progress)
    elif workers <= 1:
        for job in jobs:
            _worker(job)
            progress(1)
    else:
        with _spawn_pool(workers) as pool:
            for _ in pool.imap_unordered(_worker, jobs):
                progress(1)


RAY_TASKS_PER_CPU = 2
"""Ray tasks kept in flight per cluster CPU: enough to keep every worker busy while finished
clips travel back, few enough that the object store never holds more than a few clips' files."""


def _make_clip_files(job: tuple[GenerateConfig, ClipPlan]) -> list[tuple[str, bytes]]:
    """Make one clip in a scratch folder and return its files (path under the dataset, bytes),
    the row file last: a Ray worker may run on a machine that cannot see the dataset folder."""
    import tempfile

    cfg, plan = job
    with tempfile.TemporaryDirectory(prefix="mcenv-clip-") as scratch:
        root = Path(scratch)
        _make_dirs(root, cfg)
        make_clip(dataclasses.replace(cfg, out=scratch), plan)
        paths = sorted(p for p in root.rglob("*") if p.is_file())
        rows = [p for p in paths if p.parent.name == ROWS_DIR]
        others = [p for p in paths if p.parent.name != ROWS_DIR]
        return [(p.relative_to(root).as_posix(), p.read_bytes()) for p in others + rows]


def _write_clip_files(out: Path, files: Sequence[tuple[str, bytes]]) -> None:
    """Write a clip's files atomically in order, so its row file (last) marks it done."""
    for rel, data in files:
        path = out / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_bytes(data)
        os.replace(tmp, path)


def _run_ray(
    jobs: Sequence[tuple[GenerateConfig, ClipPlan]], workers: int, progress: Callable[[int], None]
) -> None:
    """Make the clips as Ray tasks; the driver writes their files, so output is the local one's.

    Uses the Ray instance already initialised in this process, else the cluster named by
    ``RAY_ADDRESS`` (``auto`` for one started with ``ray start`` on this machine), else a new
    local instance with ``workers`` CPUs; one it starts it shuts down. Every node needs this
    package installed; none needs to see the dataset folder.
    """
    try:
        import ray
    except ImportError as err:
        raise DatasetError(
            "--backend ray needs ray: pip install 'motion-code-kitchen[ray]'"
        ) from err
    if not jobs:
        return
    out = Path(jobs[0][0].out)
    started = not ray.is_initialized()
    if started and os.environ.get("RAY_ADDRESS"):
        ray.init(log_to_driver=False)
    elif started:
        ray.init(
            address="local",
            num_cpus=max(workers, 1),
            include_dashboard=False,
            log_to_driver=False,
        )
    try:
        task = ray.remote(_make_clip_files)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        window = max(1, RAY_TASKS_PER_CPU * cpus)
        queue = deque(jobs)
        pending: list = []
        while queue or pending:
            while queue and len(pending) < window:
                pending.append(task.remote(queue.popleft()))
            done, pending = ray.wait(pending, num_returns=1)
            try:
                files = ray.get(done[0])
            except ray.exceptions.RayTaskError as err:
                cause = getattr(err, "cause", None)
                if isinstance(cause, Exception):
                    raise cause from err
                raise
            _write_clip_files(out, files)
            progress(1)
    finally:
        if started:
            ray.shutdown()


def generate(
    cfg: GenerateConfig, workers: int = 1, backend: str = "local", show_progress: bool = True
) -> Path:
    """Write (or finish) the dataset; return the manifest's path. ``workers`` 0 starts one
    worker process per usable core (never more than the clips left to make)."""
    from tqdm import tqdm

    from mcenv.tasks import TASKS

    out = Path(cfg.out)
    if cfg.flow:
        cfg.flow_spec()  # an unknown or uninstalled method fails here, before any clip
    plans = plan_clips(cfg, TASKS)
    _make_dirs(out, cfg)
    _check_same_request(out, cfg)
    todo = [p for p in plans if not _done(out, p, cfg)]
    with tqdm(
        total=len(plans),
        initial=len(plans) - len(todo),
        desc="clips",
        unit="clip",
        disable=not show_progress,
    ) as bar:
        run_plans(cfg, todo, resolve_workers(workers, len(todo)), backend, bar.update)
    rows = [r for p in plans for r in json.loads((out / ROWS_DIR / f"{p.uid}.json").read_text())]
    _write_manifest(out / MANIFEST, rows)
    _write_card(out, cfg, plans, rows)
    return out / MANIFEST


def _write_manifest(path: Path, rows: Iterable[dict]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=MANIFEST_COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


def describe_holdouts(cfg: GenerateConfig, rows: Sequence[dict]) -> dict[str, dict]:
    """For the card: per held-out split present, what it holds out of train and val."""
    from mcenv import scene

    held = resolve_holdouts(cfg)
    out: dict[str, dict] = {
        "test": {"holds_out": "nothing: episode seeds never trained on (seed % 10 == 0)"}
    }
    if cfg.holdout_codes.strip():
        out["heldout_codes"] = {
            "holds_out": "motion codes that no train or val clip shows (declared or measured); "
            "every value of every component still appears in train",
            "codes": list(held.codes),
            "request": cfg.holdout_codes,
        }
    if cfg.holdout_objects:
        out["heldout_objects"] = {
            "holds_out": "object-and-code pairs never in train; each code and each object "
            "appears in train in other pairs",
            "pairs": [f"{o} {c}" for o, c in held.pairs],
        }
    if cfg.split_appearance:
        out["heldout_appearance"] = {
            "holds_out": "surface textures, colours, lighting and third/top camera jitter "
            "from pools train never uses (seed % 10 == 2)",
            "textures": [t for t, _ in scene.TEXTURE_POOLS["heldout"]],
        }
    if cfg.holdout_views:
        out["heldout_views"] = {
            "holds_out": f"head-camera poses never trained on: the test episodes rendered by "
            f"the {scene.HELDOUT_EGO} view, whose distance, azimuth, elevation and roll lie "
            "outside train's ego range",
            "camera": scene.HELDOUT_EGO,
            "range": dataclasses.asdict(scene.VIEW_RANGES["heldout"]),
            "train_range": dataclasses.asdict(scene.VIEW_RANGES["train"]),
        }
    for split, entry in out.items():
        entry["rows"] = sum(r["split"] == split for r in rows)
    return out


def _spread(counts: dict[str, int]) -> dict[str, float]:
    values = sorted(counts.values())
    if not values:
        return {"min": 0, "median": 0, "max": 0}
    return {"min": values[0], "median": float(np.median(values)), "max": values[-1]}


def describe_variety(clips: Sequence[dict]) -> dict:
    """For the card: how little the objects and the scene tell the code, over one row per clip
    and the measured code. ``codes_per_object_set``: distinct codes each object set appears
    under; ``contexts_per_code``: distinct scenes (task and objects) each code appears in;
    ``object_sets_per_code``: distinct object sets; ``component_values``: clips per value of
    each component. Each with its min / median / max."""
    by_objects: dict[str, set[str]] = {}
    scenes: dict[str, set[str]] = {}
    objects: dict[str, set[str]] = {}
    for r in clips:
        code = r["motion_code"]
        by_objects.setdefault(r["objects"], set()).add(code)
        scenes.setdefault(code, set()).add(f"{r['task']} {r['objects']}")
        objects.setdefault(code, set()).add(r["objects"])
    per_objects = {k: len(v) for k, v in sorted(by_objects.items())}
    per_code = {k: len(v) for k, v in sorted(scenes.items())}
    sets_per_code = {k: len(v) for k, v in sorted(objects.items())}
    components = {
        name: dict(sorted(Counter(str(r[name]) for r in clips).items())) for name in COMPONENTS
    }
    return {
        "codes_per_object_set": per_objects,
        "codes_per_object_set_spread": _spread(per_objects),
        "contexts_per_code": per_code,
        "contexts_per_code_spread": _spread(per_code),
        "object_sets_per_code_spread": _spread(sets_per_code),
        "codes_in_one_context": sorted(c for c, n in per_code.items() if n == 1),
        "component_values": components,
    }


def _write_card(
    out: Path, cfg: GenerateConfig, plans: Sequence[ClipPlan], rows: list[dict]
) -> None:
    first_rows: dict[str, dict] = {}  # one row per clip: its first view that is not held out
    for r in rows:
        if r["split"] != "heldout_views":
            first_rows.setdefault(_clip_id(r), r)
    clips = list(first_rows.values())
    views = [r for r in rows if r["split"] == "heldout_views"]  # test clips seen anew

    def counts(values: Iterable[str]) -> dict[str, int]:
        return dict(sorted(Counter(values).items()))

    card = {
        "generator": "mcenv.generate",
        "generator_version": GENERATOR_VERSION,
        "parameters": cfg.identity(),
        "clips": len(plans),
        "rows": len(rows),
        "splits": counts([r["split"] for r in clips] + [r["split"] for r in views]),
        "rows_per_split": counts(r["split"] for r in rows),
        "holdouts": describe_holdouts(cfg, rows),
        "codes_per_split": {
            split: counts(r["motion_code"] for r in rows if r["split"] == split)
            for split in sorted({r["split"] for r in rows})
        },
        "tasks": counts(p.task for p in plans),
        "objects": counts(f"{r['task']} {r['objects']}" for r in clips),
        "declared_differs": sum(r["motion_code"] != r["declared_code"] for r in clips),
        "code_histogram": counts(r["motion_code"] for r in clips),
        "variety": describe_variety(clips),
        **({"code_first": _describe_code_first(cfg, plans)} if cfg.code_first else {}),
        "flow": cfg.flow_spec().to_dict() if cfg.flow else None,
        "manifest_sha1": hashlib.sha1((out / MANIFEST).read_bytes()).hexdigest(),
    }
    _atomic_write_text(out / CARD, json.dumps(card, indent=1, sort_keys=True))


def _describe_code_first(cfg: GenerateConfig, plans: Sequence[ClipPlan]) -> dict:
    codes = chosen_codes(cfg)
    drawn = Counter(p.code for p in plans)
    out = {
        "request": cfg.codes,
        "balance": cfg.balance,
        "chosen_codes": len(codes),
        "clips_per_drawn_code_spread": _spread({c: drawn.get(c, 0) for c in codes}),
        "codes_never_drawn": [c for c in codes if not drawn.get(c)],
    }
    if cfg.contrast > 1:
        anchors = {p.index: p for p in plans if p.index % cfg.contrast == 0}
        partners = [p for p in plans if p.index % cfg.contrast]
        shared = sum(p.seed == anchors[p.index - p.index % cfg.contrast].seed for p in partners)
        out["contrast"] = {
            "clips_per_context": cfg.contrast,
            "partners_one_component_away": shared,
            "partners_in_a_context_of_their_own": len(partners) - shared,
        }
    return out


def validate(out: str | Path) -> list[str]:
    """Problems found in a dataset folder (empty when it is whole and consistent): the manifest
    and card agree, every video and flow file is there and whole, and every clip's code,
    re-measured from its stored trajectory by the labeller, is the manifest's."""
    from mcenv.trajectory import Trajectory
    from predictor.flow import load_flow
    from predictor.video import VideoError, read_video

    out = Path(out)
    problems: list[str] = []
    if not (out / MANIFEST).exists():
        return [f"{out}: no {MANIFEST} (generation unfinished or not a dataset)"]
    try:
        card = json.loads((out / CARD).read_text())
    except (OSError, ValueError) as err:
        return [f"{out / CARD}: missing or unreadable ({err})"]
    with (out / MANIFEST).open(newline="") as f:
        rows = list(csv.DictReader(f))
    if hashlib.sha1((out / MANIFEST).read_bytes()).hexdigest() != card.get("manifest_sha1"):
        problems.append(f"{MANIFEST}: does not match the card's checksum (edited after writing)")
    if len(rows) != card.get("rows"):
        problems.append(f"{MANIFEST}: {len(rows)} rows, the card says {card.get('rows')}")
    uids = [r["uid"] for r in rows]
    for uid, n in Counter(uids).items():
        if n > 1:
            problems.append(f"{MANIFEST}: uid {uid} appears {n} times")
    flow = bool(card.get("parameters", {}).get("flow"))
    checked_traj: set[str] = set()
    for r in rows:
        where = f"row {r['uid']}"
        try:
            code = MotionCode.parse(r["motion_code"])
        except ValueError as err:
            problems.append(f"{where}: {err}")
            continue
        comps = tuple(int(r[c]) for c in COMPONENTS)
        if comps != code.components:
            problems.append(f"{where}: components {comps} disagree with code {code}")
        try:
            frames, _ = read_video(out / "videos" / f"{r['video_id']}.mp4")
            if len(frames) != int(r["stop_frame"]) - int(r["start_frame"]) + 1:
                problems.append(
                    f"{where}: video has {len(frames)} frames, the row says "
                    f"{r['start_frame']}..{r['stop_frame']}"
                )
        except VideoError as err:
            problems.append(f"{where}: {err}")
        if flow:
            try:
                load_flow(out / "flow" / f"{r['video_id']}.npz")
            except VideoError as err:
                problems.append(f"{where}: {err}")
        clip = _clip_id(r)
        if clip not in checked_traj:
            checked_traj.add(clip)
            problems.extend(_check_trajectory(trajectory_path(out, clip), code, where, Trajectory))
    return problems


def _check_trajectory(path: Path, code: MotionCode, where: str, traj_cls: type) -> list[str]:
    """Re-measure the clip's code from its stored trajectory with the labeller; a problem naming
    the clip when it is not the manifest's code (the label no longer follows from the physics)."""
    from mcenv.labeller import InvalidTrajectory, measure_code

    try:
        traj = traj_cls.load(path)
    except (OSError, ValueError, KeyError) as err:
        return [f"{where}: trajectory {path.name} unreadable ({err})"]
    try:
        measured, _ = measure_code(traj)
    except InvalidTrajectory as err:
        return [f"{where}: clip {path.stem}: trajectory cannot be measured ({err})"]
    if measured != code:
        return [
            f"{where}: clip {path.stem}: its trajectory measures {measured}, "
            f"the manifest says {code}"
        ]
    return []
