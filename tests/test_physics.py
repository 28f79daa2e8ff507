"""KitchenSim's cheaper physics: resting objects sleep, the episode's own objects never do, the
dough is simulated only where it can be touched (and drawn alike everywhere), the contact
sensors note what the Python check after every step notes, and none of it leaves an episode
dependent on the episodes the process ran before."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mcenv import labeller
from mcenv.demos import run_composed, run_episode
from mcenv.env import MotionCodeKitchenEnv
from mcenv.physics import KitchenSim, _flat_pairs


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
    """Nor on the kitchen the one before ran on (squeeze: the simulated dough)."""
    fresh = MotionCodeKitchenEnv()
    run_episode(fresh, "peel", 0)
    used = MotionCodeKitchenEnv()
    run_episode(used, "pour", 0)
    run_episode(used, "squeeze", 0)
    run_episode(used, "peel", 0)
    assert np.array_equal(fresh.data.qpos, used.data.qpos)
    assert int(fresh.model.opt.enableflags) & int(mujoco.mjtEnableBit.mjENBL_SLEEP)


def test_the_flat_pair_table_answers_as_the_mask_for_every_geom_pair() -> None:
    """Contact geoms run from -1 (a flex side) to ngeom - 1; each pair's code must find its own
    cell of the (ngeom + 1)^2 mask, flex rows and columns included."""
    rng = np.random.default_rng(0)
    mask = rng.random((9, 9)) < 0.3
    flat = _flat_pairs(mask)
    ids = np.arange(-1, 8, dtype=np.int32)
    pairs = np.stack(np.meshgrid(ids, ids, indexing="ij"), axis=-1).reshape(-1, 2)
    codes = pairs @ np.array([9, 1], np.int32)
    assert len(set(codes.tolist())) == len(pairs)
    assert np.array_equal(flat[codes], mask[pairs[:, 0], pairs[:, 1]])


def test_touching_reads_the_hand_dough_contacts_as_the_mask_does() -> None:
    """Through a squeeze (the dough is a flex: its contacts have geom -1), the per-step check
    agrees with indexing the pair mask by each contact's two geoms."""
    env = MotionCodeKitchenEnv()
    sim = env.sim
    seen = {"flex": 0, "hit": 0}

    def check(_: int) -> None:
        d = env.data
        geom = d.contact.geom[: d.ncon]
        hit = sim.pair_mask[geom[:, 0], geom[:, 1]]
        depth = max(0.0, float(-d.contact.dist[hit].min())) if hit.any() else 0.0
        assert sim._touching() == (bool(hit.any()), depth)
        seen["flex"] += int((geom == -1).any())
        seen["hit"] += int(hit.any())

    run_episode(env, "squeeze", 0, on_step=check)
    assert seen["flex"] > 0 and seen["hit"] > 0


def _always() -> MotionCodeKitchenEnv:
    """An env whose every episode simulates the dough (the kitchen before issue 14)."""
    env = MotionCodeKitchenEnv(width=64, height=64)
    env.sim = KitchenSim(dough_always=True)
    return env


def test_an_episode_off_the_dough_runs_without_it_and_draws_it_as_settled() -> None:
    env, always = MotionCodeKitchenEnv(width=64, height=64), _always()
    frames = {}
    for task in ("squeeze", "press"):  # a dough episode first: the switch back is rendered too
        for e in (env, always):
            e.reset(seed=1, options={"task": task})
            e.step(np.zeros(7))
        frames[task] = [e.render_camera("third") for e in (env, always)]
    assert env.model is env.sim.model and env.data is env.sim.data
    assert env.model.nv == always.model.nv - 12  # the dough's 4 free nodes, 3 DOFs each
    assert env.model.nflex == 0 and always.model.nflex == 1
    skin = env.model.geom("dough_skin")
    assert skin.contype[0] == skin.conaffinity[0] == 0
    a, b = (f.astype(int) for f in frames["press"])
    assert np.abs(a - b).max() <= 1, "drawn as the simulated dough (float32 skin: 1 level at most)"
    env.model.geom_group[skin.id] = 5  # a group MuJoCo does not draw: the frame without it
    assert not np.array_equal(env.render_camera("third"), frames["press"][0])


def test_a_dough_episode_simulates_the_dough() -> None:
    env = MotionCodeKitchenEnv()
    run_episode(env, "squeeze", 0)
    assert env.model is env.sim.kitchens[True].model and env.model.flex_contype[0] != 0
    assert env.trajectory().deformation.max() > labeller.SOFT_DEFORMATION


def _same_trajectories(a: object, b: object) -> list[str]:
    """The array fields in which two trajectories differ (by bytes)."""
    fields = [f for f, v in vars(a).items() if isinstance(v, np.ndarray)]
    return [f for f in fields if not np.array_equal(getattr(a, f), getattr(b, f))]


@pytest.mark.parametrize(
    ("task", "frame_skip"),
    [("cut", 20), ("stir", 20), ("pick_place", 20), ("press", 7), ("wipe", 45)],
)
def test_the_contact_sensors_note_what_the_python_check_notes(task: str, frame_skip: int) -> None:
    """Byte-identical trajectories either way: a loaf cut (the knife and the hand against six
    slices), a tool in a bowl, a carried item, and control steps shorter (the sensors' newest
    7 samples) and longer (three mj_step calls) than the sensors' history."""
    sensed = MotionCodeKitchenEnv(frame_skip=frame_skip)
    python = MotionCodeKitchenEnv(frame_skip=frame_skip)
    python.sim = KitchenSim(python_contacts=True)
    for env in (sensed, python):
        run_episode(env, task, 3)
    assert sensed.sim._touch_pairs > 0 and python.sim._touch_pairs == 0
    a, b = sensed.trajectory(), python.trajectory()
    assert b.contact.any() and _same_trajectories(a, b) == []


def test_the_contact_sensors_agree_on_composed_motions_and_the_dough_stays_in_python() -> None:
    sensed, python = MotionCodeKitchenEnv(), MotionCodeKitchenEnv()
    python.sim = KitchenSim(python_contacts=True)
    for code in ("111-1-11-00-0", "100-0-01-00-0", "101-0-11-01-0"):
        measured = [run_composed(env, code, 11)[0] for env in (sensed, python)]
        assert measured[0] == measured[1]
        assert _same_trajectories(sensed.trajectory(), python.trajectory()) == []
    run_episode(sensed, "squeeze", 0)
    assert sensed.sim._touch_pairs == 0 and sensed.trajectory().contact.any()


def test_a_contact_sensor_pointed_elsewhere_would_be_noticed() -> None:
    """The comparison can fail: a sensor that matches the wrong body changes the contacts."""
    sensed, python = MotionCodeKitchenEnv(), MotionCodeKitchenEnv()
    python.sim = KitchenSim(python_contacts=True)
    original = KitchenSim._point_touch_sensors

    def misdirected(sim: KitchenSim, task: object) -> None:
        original(sim, task)
        sim.model.sensor_refid[sim.touch_sensors] = sim.model.body("plate").id

    sensed.sim._point_touch_sensors = misdirected.__get__(sensed.sim)
    for env in (sensed, python):
        run_episode(env, "press", 3)
    assert "contact" in _same_trajectories(sensed.trajectory(), python.trajectory())
