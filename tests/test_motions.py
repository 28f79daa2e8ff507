"""Scripted motions: the primitives, every task's script against the labeller, composed codes, and
a random policy that must never crash the env."""

from __future__ import annotations

import numpy as np
import pytest

from mcenv import motions, scripts
from mcenv.compose import (
    COMPOSABLE_CODES,
    NotComposable,
    compose_motion,
    compose_plan,
)
from mcenv.demos import measure_composed, motion_rng, run_episode
from mcenv.env import MotionCodeKitchenEnv
from mcenv.labeller import MIN_CONTACT_STEPS
from mcenv.physics import ANGULAR_SPEED, LINEAR_SPEED
from mcenv.tasks import TASKS, UnknownTask, get_task, task_variants
from mcenv.taxonomy import MotionCode

DT = motions.DEFAULT_DT


@pytest.fixture(scope="module")
def env() -> MotionCodeKitchenEnv:
    e = MotionCodeKitchenEnv()
    yield e
    e.close()


def _view(**fields: np.ndarray) -> motions.View:
    layout = motions.default_layout()
    state = np.zeros(max(s.stop for s in layout.values()))
    for name, value in fields.items():
        state[layout[name]] = value
    return motions.View(state, layout)


def _travel(seg: motions.Segment, view: motions.View) -> tuple[np.ndarray, np.ndarray]:
    """Integrated (linear, angular) displacement of an open-loop segment."""
    seg.start(view)
    lin, ang = np.zeros(3), np.zeros(3)
    for k in range(seg.steps):
        v, w = seg.velocity(k, view, DT)
        lin, ang = lin + v * DT, ang + w * DT
    return lin, ang


# ----- primitives -----------------------------------------------------------------------------


def test_move_covers_its_delta_and_turn() -> None:
    lin, ang = _travel(motions.move((0.05, -0.02, 0.01), 20, (0.0, 0.0, 0.4)), _view())
    np.testing.assert_allclose(lin, (0.05, -0.02, 0.01), atol=1e-9)
    np.testing.assert_allclose(ang, (0.0, 0.0, 0.4), atol=1e-9)


def test_profiles_are_stretched_so_actions_never_clip() -> None:
    seg = motions.move((0.3, 0.0, 0.0), 5)
    assert seg.steps > 5
    peak = max(np.linalg.norm(seg.velocity(k, _view(), DT)[0]) for k in range(seg.steps))
    assert peak <= LINEAR_SPEED * motions.SPEED_MARGIN + 1e-9
    spin = motions.oscillate((0, 0, 0), 4, 10, (0.0, 0.0, 1.5))
    peak = max(np.linalg.norm(spin.velocity(k, _view(), DT)[1]) for k in range(spin.steps))
    assert peak <= ANGULAR_SPEED * motions.SPEED_MARGIN + 1e-9


def test_oscillate_and_circle_return_to_their_start() -> None:
    lin, ang = _travel(motions.oscillate((0.04, 0, 0), 3, 60, (0.3, 0, 0)), _view())
    np.testing.assert_allclose(lin, 0.0, atol=1e-9)
    np.testing.assert_allclose(ang, 0.0, atol=1e-9)
    lin, _ = _travel(motions.circle((1, 0, 0), (0, 1, 0), 0.02, 2, 60), _view())
    np.testing.assert_allclose(lin, 0.0, atol=1e-9)


def test_reach_heads_for_its_goal_within_its_speed() -> None:
    seg = motions.Reach(10, None, lambda v: v["tip_pos"] + (0.1, 0.0, 0.0), speed=0.1)
    view = _view(tip_pos=np.array([0.2, 0.0, 1.0]))
    seg.start(view)
    lin, _ = seg.velocity(0, view, DT)
    np.testing.assert_allclose(lin, (0.1, 0.0, 0.0), atol=1e-12)


def test_view_reads_fields_by_name_and_the_first_observation() -> None:
    layout = motions.default_layout()
    first = np.arange(35.0)
    view = motions.View(first + 100.0, layout, first)
    np.testing.assert_array_equal(view["tip_pos"], first[layout["tip_pos"]] + 100.0)
    np.testing.assert_array_equal(view.first("tip_pos"), first[layout["tip_pos"]])


def test_script_is_deterministic_bounded_and_holds_the_start_grip(env) -> None:
    obs, info = env.reset(seed=0, options={"task": "cut"})
    runs = []
    for _ in range(2):
        m = scripts.motion_for("cut", env.state_layout, env.dt)
        m.reset(motion_rng(7), info)
        runs.append(np.array([m.act(obs) for _ in range(m.steps)]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert runs[0].shape[1] == 7 and np.all(np.abs(runs[0]) <= 1.0)
    assert np.all(runs[0][:, 6] > 0), "the knife is held from the start"


def test_motion_for_unknown_task_names_the_valid_ones() -> None:
    with pytest.raises(UnknownTask, match="valid tasks"):
        scripts.motion_for("juggle")


# ----- every task against the labeller --------------------------------------------------------


KNOWN_MISSES: dict[str, str] = {}
"""Tasks whose script does not yet measure as declared under the manipulation-phase labeller,
each with what was measured (mcenv check-labels --seeds 5)."""

VARIANTS = [
    pytest.param(
        t,
        v.variant,
        id=f"{t}-{v.variant}",
        marks=[pytest.mark.xfail(reason=KNOWN_MISSES[t])] if t in KNOWN_MISSES else [],
    )
    for t in TASKS
    for v in task_variants(t)
]


@pytest.mark.parametrize(("task", "variant"), VARIANTS)
def test_scripted_motion_measures_as_declared(env, task: str, variant: int) -> None:
    declared = get_task(task, variant).code
    for seed in (0, 1):
        info, actions, reward = run_episode(env, task, seed, variant=variant)
        assert info["variant"] == variant and info["passive"] == get_task(task, variant).passive
        measured = MotionCode.parse(info["executed_code"])
        assert measured == declared, f"{task} variant {variant} seed {seed}: measured {measured}"
        assert reward == 1.0
        assert np.all(np.abs(actions) <= 1.0)


def test_seeds_vary_the_script() -> None:
    a, b = scripts.motion_for("stir"), scripts.motion_for("stir")
    a.reset(motion_rng(0), {"task": "stir"})
    b.reset(motion_rng(1), {"task": "stir"})
    assert a.steps != b.steps or any(
        x.steps != y.steps for x, y in zip(a.segments, b.segments, strict=False)
    )


# ----- composed codes -------------------------------------------------------------------------


def test_at_least_forty_codes_are_composable_and_all_valid() -> None:
    assert len(set(COMPOSABLE_CODES)) >= 40
    for code in COMPOSABLE_CODES:
        MotionCode.parse(code)
        compose_plan(code)


@pytest.mark.parametrize(
    "code",
    ["000-1-11-01-0", "100-1-01-11-0", "101-0-01-11-0", "101-1-11-01-1", "111-1-11-01-1"],
)
def test_a_sample_of_composed_codes_measures_as_requested(code: str) -> None:
    assert code in COMPOSABLE_CODES
    assert [str(m) for m in measure_composed(code, seeds=1)] == [code]


def test_compose_refuses_a_code_no_context_performs() -> None:
    with pytest.raises(NotComposable, match="no composed motion for 110-1-00-00-1"):
        compose_motion("110-1-00-00-1")


# ----- a random policy ------------------------------------------------------------------------

RANDOM_STEPS = 4_000
RANDOM_EPISODE = 200


def test_a_random_policy_is_measured_from_what_its_record_shows() -> None:
    """Random actions: the interaction bits agree with the recorded contact flags (no contact
    sample: non-contact; a contact code: at least MIN_CONTACT_STEPS contact samples)."""
    env = MotionCodeKitchenEnv(max_steps=RANDOM_EPISODE)
    rng = np.random.default_rng(0)
    try:
        for episode in range(RANDOM_STEPS // RANDOM_EPISODE):
            env.reset(seed=episode)
            for _ in range(RANDOM_EPISODE):
                *_, truncated, info = env.step(rng.uniform(-1.5, 1.5, 7))
            assert truncated
            traj = env.trajectory()
            code = MotionCode.parse(info["executed_code"])
            assert np.isfinite(traj.active_pos).all()
            touched = int(np.count_nonzero(traj.contact))
            if touched == 0:
                assert code.parts[0] == "000", f"episode {episode}: contact code, no contact"
            if code.parts[0] != "000":
                assert touched >= MIN_CONTACT_STEPS, f"episode {episode}: {touched} contacts"
    finally:
        env.close()
