"""KitchenSim's cheaper physics: resting objects sleep, the episode's own objects never do, and
sleeping leaves an episode independent of the episodes the process ran before."""

from __future__ import annotations

import mujoco
import numpy as np

from mcenv.demos import run_episode
from mcenv.env import MotionCodeKitchenEnv


def _trees(env: MotionCodeKitchenEnv, names: list[str]) -> list[int]:
    m = env.model
    return [int(m.body_treeid[m.body(n).id]) for n in names]


def test_resting_objects_sleep_and_the_episodes_own_do_not() -> None:
    env = MotionCodeKitchenEnv()
    env.reset(seed=0, options={"task": "cut", "variant": 0})
    hold = np.array([0, 0, 0, 0, 0, 0, 1.0])
    for _ in range(3):
        env.step(hold)
    asleep = env.data.tree_asleep
    own = _trees(env, ["hand", "knife", *[f"loaf_{i}" for i in range(5)]])
    away = _trees(env, ["plate", "bowl", "cup", "whisk"])
    assert all(asleep[t] < 0 for t in own)  # awake: < 0 counts down to sleep
    assert all(asleep[t] >= 0 for t in away)
    assert env.data.ntree_awake < env.model.ntree


def test_fixtures_sit_where_the_seed_put_them() -> None:
    """Static bodies get their poses at mj_resetData when sleeping is on: the seed's placement
    must be in the model by then, not the previous episode's."""
    env = MotionCodeKitchenEnv()
    for seed in (0, 1):
        env.reset(seed=seed, options={"task": "stir"})
        board = env.model.body("board").id
        np.testing.assert_allclose(env.data.xpos[board], env.model.body_pos[board], atol=1e-12)
    assert env.model.body_pos[board][0] != env.sim.base.body_pos[board][0]


def test_an_episode_does_not_depend_on_the_one_before() -> None:
    fresh = MotionCodeKitchenEnv()
    run_episode(fresh, "peel", 0)
    used = MotionCodeKitchenEnv()
    run_episode(used, "pour", 0)
    run_episode(used, "peel", 0)
    assert np.array_equal(fresh.data.qpos, used.data.qpos)
    assert int(fresh.model.opt.enableflags) & int(mujoco.mjtEnableBit.mjENBL_SLEEP)
