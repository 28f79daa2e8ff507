"""mcenv export-minari: a generated dataset's episodes as a Minari dataset that loads, recovers
MotionCodeKitchen-v0 and holds the clips' own episodes (trajectories, actions, rewards)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from mcenv.cli import main
from mcenv.dataset import GenerateConfig, generate
from mcenv.labeller import code_reward
from mcenv.trajectory import Trajectory, trajectory_fields

minari = pytest.importorskip("minari", reason="minari is not installed (extra 'minari')")

NAME = "mcenv-test/kitchen-v0"


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gen")
    cfg = GenerateConfig(out=str(out), clips=3, seed=2, size=32, tasks=("press", "cut", "stir"))
    return generate(cfg, show_progress=False).parent


@pytest.fixture(scope="module")
def exported(generated, tmp_path_factory):
    """The Minari dataset written by the command, under a temporary MINARI_DATASETS_PATH."""
    mp = pytest.MonkeyPatch()
    mp.setenv("MINARI_DATASETS_PATH", str(tmp_path_factory.mktemp("minari")))
    assert main(["export-minari", str(generated), NAME]) == 0
    yield minari.load_dataset(NAME)
    mp.undo()


def _manifest(root: Path) -> list[dict]:
    with (root / "manifest.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def _trajectory(root: Path, row: dict) -> Trajectory:
    clip = row["video_id"][: -len(row["camera"]) - 1]
    return Trajectory.load(root / "trajectories" / f"{clip}.npz")


def test_every_clip_is_an_episode_with_the_envs_spec_and_spaces(exported, generated):
    rows = _manifest(generated)
    assert exported.total_episodes == len(rows) == 3
    env = exported.recover_environment()
    try:
        assert env.spec.id == "MotionCodeKitchen-v0"
        assert set(exported.observation_space.spaces) == {"state", "target_code"}
        assert exported.observation_space == env.observation_space
        assert exported.action_space.shape == env.action_space.shape == (7,)
    finally:
        env.close()
    metas = list(exported.storage.get_episode_metadata(range(3)))
    assert [m["uid"] + "_ego" for m in metas] == [r["uid"] for r in rows]
    assert [m["seed"] for m in metas] == [int(r["seed"]) for r in rows]
    assert [m["options"]["task"] for m in metas] == [r["task"] for r in rows]


def test_episodes_are_the_clips_trajectories_rewards_and_labels(exported, generated):
    env = exported.recover_environment()
    layout = env.unwrapped.state_layout
    env.close()
    for ep, row in zip(exported.iterate_episodes(), _manifest(generated), strict=True):
        traj = _trajectory(generated, row)
        n = len(ep)
        assert n == len(traj) - 1 and ep.actions.shape == (n, 7)
        state = ep.observations["state"]
        assert state.shape[0] == n + 1
        np.testing.assert_array_equal(state[:, layout["hand_pos"]], traj.active_pos)
        np.testing.assert_array_equal(state[:, layout["passive_pos"]], traj.passive_pos)
        assert not ep.terminations.any() and ep.truncations.tolist() == [False] * (n - 1) + [True]
        assert not ep.rewards[:-1].any()
        assert ep.rewards[-1] == code_reward(row["declared_code"], row["motion_code"])


def test_stored_actions_replayed_in_the_recovered_env_give_the_clip_again(exported, generated):
    ep = exported[1]
    meta = next(iter(exported.storage.get_episode_metadata([1])))
    row = _manifest(generated)[1]
    env = exported.recover_environment(max_steps=meta["max_steps"])
    try:
        obs, _ = env.reset(seed=meta["seed"], options=meta["options"])
        states = [obs["state"]]
        for action in ep.actions:
            obs, reward, _, truncated, info = env.step(action)
            states.append(obs["state"])
        np.testing.assert_array_equal(np.stack(states), ep.observations["state"])
        assert truncated and reward == ep.rewards[-1]
        assert info["executed_code"] == row["motion_code"]
        replayed, saved = env.unwrapped.trajectory(), _trajectory(generated, row)
        for name in trajectory_fields():
            np.testing.assert_array_equal(getattr(replayed, name), getattr(saved, name), name)
    finally:
        env.close()


def test_bad_names_and_folders_are_one_line_errors(exported, generated, tmp_path, capsys):
    assert main(["export-minari", str(generated), NAME]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["export-minari", str(generated), "no version"]) == 2
    assert "name-vN" in capsys.readouterr().err
    assert main(["export-minari", str(tmp_path), "mcenv-test/other-v0"]) == 2
    err = capsys.readouterr().err
    assert "not a finished generated dataset" in err and len(err.strip().splitlines()) == 1
