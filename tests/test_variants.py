"""Task variants: per seed the env picks which compatible objects a task is done with, and the
script, the observation, the trajectory, the demo, the dataset and the loop all follow it."""

from __future__ import annotations

import numpy as np
import pytest

from mcenv.demos import check_labels, format_check_table, record_demo
from mcenv.env import MotionCodeKitchenEnv
from mcenv.imitation import choose_task
from mcenv.tasks import TASKS, get_task, task_variants


@pytest.fixture(scope="module")
def env() -> MotionCodeKitchenEnv:
    e = MotionCodeKitchenEnv()
    yield e
    e.close()


def test_registry_has_object_variants_that_share_name_and_code() -> None:
    many = [t for t in TASKS if len(task_variants(t)) > 1]
    assert len(many) >= 15
    for name in many:
        variants = task_variants(name)
        assert [v.variant for v in variants] == list(range(len(variants)))
        assert len({v.code for v in variants}) == 1 and len({v.objects for v in variants}) == len(
            variants
        )
        for v in variants:
            assert v.start.held in (None, v.tool, v.passive)
            assert v.passive.removesuffix("_2") in v.nouns or v.passive == "loaf"


def test_a_bad_variant_names_the_task_and_its_objects(env) -> None:
    with pytest.raises(ValueError, match=r"task 'stir' has no variant 7.*1: whisk>bowl"):
        get_task("stir", 7)
    with pytest.raises(ValueError, match="no variant"):
        env.reset(seed=0, options={"task": "wipe", "variant": 1})


def test_the_seed_draws_the_objects_and_the_env_uses_them(env) -> None:
    seen = {}
    for seed in range(12):
        _, info = env.reset(seed=seed, options={"task": "stir"})
        seen.setdefault(info["variant"], seed)
        _, again = env.reset(seed=seed, options={"task": "stir"})
        assert again["variant"] == info["variant"], "same seed, same objects"
    assert set(seen) == {0, 1}
    for variant, seed in seen.items():
        obs, info = env.reset(seed=seed, options={"task": "stir"})
        task = get_task("stir", variant)
        assert info["active"] == task.tool and tuple(info["nouns"]) == task.nouns
        held = env.model.body(task.tool).id
        assert env.sim.held_body == held
        state = obs["state"]
        np.testing.assert_allclose(state[env.state_layout["tool_pos"]], env.data.xpos[held])
        assert env.trajectory().meta["objects"] == task.objects


def test_the_variant_option_overrides_the_draw(env) -> None:
    for variant in (0, 1, 2):
        _, info = env.reset(seed=5, options={"task": "pour", "variant": variant})
        assert info["variant"] == variant and info["passive"] == get_task("pour", variant).passive


def test_record_demo_reports_its_objects_and_they_change_the_pixels() -> None:
    a = record_demo("pick_place", seed=2, width=32, height=32, variant=0)
    b = record_demo("pick_place", seed=2, width=32, height=32, variant=1)
    assert (a.objects, b.objects) == ("hand>cup", "hand>shaker")
    assert a.nouns == ("cup",) and b.nouns == ("shaker",)
    assert a.agrees and b.agrees
    assert not np.array_equal(a.video, b.video)


def test_check_labels_counts_episodes_per_object_set() -> None:
    table = check_labels(seeds=6, tasks=["mix"])
    (row,) = table.rows
    assert row.objects == {"spoon>bowl": 3, "whisk>bowl": 3}
    assert table.all_agree
    assert "whisk>bowl" in format_check_table(table)


def test_the_loop_executes_with_the_objects_the_nouns_name() -> None:
    mix = get_task("mix").code
    name, variant, composed = choose_task(mix, ["whisk", "bowl"])
    assert not composed and "whisk" in get_task(name, variant).nouns
    name, variant, _ = choose_task(mix, ["shaker"])
    assert variant is None, "no shared noun: the seed picks the objects"


def test_check_labels_runs_seeds_like_the_generators() -> None:
    table = check_labels(seeds=2, tasks=["rotate"], start=3_000_000_000)
    assert table.rows[0].objects == {"hand>cup": 1, "hand>plate": 1} and table.all_agree
    with pytest.raises(ValueError, match="seed must be a non-negative int"):
        check_labels(seeds=1, tasks=["rotate"], start=-1)
