"""MotionCodeKitchen-v0: the gymnasium API, determinism, physics signals and the workers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mcenv
from mcenv.env import STATE_FIELDS, MotionCodeKitchenEnv
from mcenv.tasks import TASKS, NoTaskForCode, UnknownTask, get_task
from mcenv.taxonomy import MotionCode

SMALL = {"width": 32, "height": 32}


def _make(**kwargs: object) -> MotionCodeKitchenEnv:
    return gym.make(mcenv.ENV_ID, **{**SMALL, **kwargs}).unwrapped  # type: ignore[return-value]


def _act(v: tuple[float, ...] = (0, 0, 0), w: tuple[float, ...] = (0, 0, 0), g: float = 1.0):
    return np.array([*v, *w, g], dtype=np.float32)


@pytest.mark.parametrize("task", TASKS)
def test_check_env_passes_without_warnings(task: str) -> None:
    env = _make(render_mode="rgb_array", task=task)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)
    env.close()


def test_make_by_module_string_and_spec_is_json() -> None:
    env = gym.make("mcenv:MotionCodeKitchen-v0", render_mode="rgb_array", camera="top", **SMALL)
    spec = json.loads(env.spec.to_json())
    assert spec["kwargs"]["camera"] == "top"
    obs, info = env.reset(seed=0)
    assert set(info) >= {"task", "nouns", "target_code", "active", "passive"}
    assert info["target_code"] == str(get_task(info["task"]).code)
    assert obs["target_code"].tolist() == list(get_task(info["task"]).code.bits)
    env.close()


def test_state_layout_names_the_state() -> None:
    env = _make(task="cut")
    obs, _ = env.reset(seed=1)
    layout = env.state_layout
    assert list(layout) == [name for name, _ in STATE_FIELDS]
    assert sum(s.stop - s.start for s in layout.values()) == obs["state"].shape[0]
    state = obs["state"]
    np.testing.assert_allclose(state[layout["hand_pos"]], env.data.body("hand").xpos)
    np.testing.assert_allclose(state[layout["tool_pos"]], env.data.body("knife").xpos)
    assert state[layout["holding"]][0] == 1.0
    assert state[layout["pieces"]][0] == 1.0
    env.close()


def test_reset_options_choose_the_task() -> None:
    env = _make()
    _, info = env.reset(seed=0, options={"task": "flip"})
    assert (info["task"], info["active"], info["passive"]) == ("flip", "turner", "patty")
    _, info = env.reset(seed=0, options={"target_code": "111-1-11-00-0"})
    assert info["task"] in {"mix", "stir", "beat", "whisk"}
    with pytest.raises(NoTaskForCode, match="no task declares"):
        env.reset(options={"target_code": "110-0-00-00-0"})
    with pytest.raises(UnknownTask, match="valid tasks"):
        env.reset(options={"task": "juggle"})
    with pytest.raises(ValueError, match="unknown keys"):
        env.reset(options={"tsak": "cut"})
    seen = {env.reset(seed=s)[1]["task"] for s in range(12)}
    assert len(seen) > 3
    env.close()


def test_bad_kwargs_and_actions_raise_clear_errors() -> None:
    with pytest.raises(ValueError, match="camera must be one of ego, third, top"):
        _make(camera="side")
    with pytest.raises(ValueError, match="quality"):
        _make(quality="ultra")
    with pytest.raises(ValueError, match="frame_skip must be a positive int"):
        _make(frame_skip=0)
    env = _make(task="push")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan, 0, 0, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(6))
    env.close()


def test_out_of_range_actions_are_clipped() -> None:
    states = []
    for scale in (1.0, 5.0):
        env = _make(task="push")
        env.reset(seed=4)
        for _ in range(3):
            obs, *_ = env.step(_act((scale, 0, -scale), (0, scale, 0)))
        states.append(obs["state"])
        env.close()
    np.testing.assert_array_equal(states[0], states[1])


def _episode_frames(seed: int, camera: str = "ego") -> list[np.ndarray]:
    env = _make(render_mode="rgb_array", camera=camera, task="stir")
    env.reset(seed=seed)
    rng = np.random.default_rng(0)
    frames = [env.render()]
    for _ in range(4):
        env.step(rng.uniform(-1, 1, 7))
        frames.append(env.render())
    env.close()
    return frames


def test_same_seed_same_actions_identical_frames() -> None:
    first, second = _episode_frames(11), _episode_frames(11)
    for a, b in zip(first, second, strict=True):
        assert a.dtype == np.uint8 and a.shape == (32, 32, 3)
        assert a.tobytes() == b.tobytes()
    other = _episode_frames(12)
    assert any(a.tobytes() != b.tobytes() for a, b in zip(first, other, strict=True))


def test_heldout_appearance_changes_the_look_not_the_physics() -> None:
    env = _make(render_mode="rgb_array", task="cut")
    obs_train, _ = env.reset(seed=5)
    train = env.render()
    obs_held, _ = env.reset(seed=5, options={"appearance": "heldout"})
    assert env.render().tobytes() != train.tobytes()
    lay = env.state_layout
    assert obs_train["state"][lay["passive_pos"]].tolist() == pytest.approx(
        obs_held["state"][lay["passive_pos"]].tolist(), abs=0.01
    )
    with pytest.raises(ValueError, match="appearance must be one of"):
        env.reset(seed=5, options={"appearance": "test"})
    env.close()


def test_depth_is_metres_and_rgb_observation() -> None:
    env = _make(render_mode="depth_array", obs_mode="rgb", task="pour")
    obs, _ = env.reset(seed=0)
    depth = env.render()
    assert depth.dtype == np.float32 and depth.shape == (32, 32)
    assert 0.3 < float(np.median(depth)) < 3.0
    assert obs["image"].dtype == np.uint8 and obs["image"].shape == (32, 32, 3)
    assert obs["image"].std() > 0
    env.close()


def _drive_to(env: MotionCodeKitchenEnv, target: np.ndarray, grip: float, steps: int) -> None:
    """Move the hand's grasp point to ``target`` through the action interface only."""
    per_step = env.dt * 0.3  # the action's linear scale: 1 = 0.3 m/s
    for _ in range(steps):
        error = target - env.data.body("hand").xpos
        env.step(_act(tuple(np.clip(error / per_step, -1, 1)), g=grip))


def test_cut_separates_the_piece_and_it_falls_on_its_own() -> None:
    env = _make(task="cut", max_steps=60)
    env.reset(seed=0)
    for _ in range(30):
        env.step(_act((0, 0, -0.5)))
    for _ in range(8):
        env.step(_act((0, 0, 0.5)))
    traj = env.trajectory()
    assert len(traj) == 39
    assert traj.pieces[0] == 1 and traj.pieces[-1] == 2
    assert traj.penetration.max() > 0.01
    assert traj.passive_pos[0, 2] - traj.passive_pos[-1, 2] > 0.01
    env.close()


def test_grasp_lifts_the_cup_and_release_drops_it() -> None:
    env = _make(task="pick_place")
    env.reset(seed=0, options={"variant": 0})
    cup = env.data.body("cup").xpos.copy()
    _drive_to(env, cup + [0, 0, 0.06], grip=-1.0, steps=15)
    _drive_to(env, cup, grip=-1.0, steps=15)
    for _ in range(10):
        obs, *_ = env.step(_act((0, 0, 0.5)))
    lay = env.state_layout
    lifted = obs["state"][lay["passive_pos"]][2]
    assert obs["state"][lay["holding"]][0] == 1.0
    for _ in range(15):
        obs, *_ = env.step(_act(g=-1.0))
    traj = env.trajectory()
    assert lifted - cup[2] > 0.04
    assert traj.passive_pos[-1, 2] < lifted - 0.04
    assert traj.contact.any()
    env.close()


def test_rigid_contact_shallow_soft_contact_deep() -> None:
    env = _make(task="press")
    env.reset(seed=0, options={"variant": 0})
    button = env.data.site("button_grip").xpos.copy()
    _drive_to(env, button - [0.03, 0, 0], grip=1.0, steps=20)
    for _ in range(8):
        env.step(_act((0.5, 0, 0)))
    press = env.trajectory()
    assert press.contact.any() and 0 < press.penetration.max() < 0.002
    env = _make(task="dry_hands")
    env.reset(seed=0)
    _drive_to(env, env.data.body("towel").xpos.copy(), grip=1.0, steps=20)
    assert env.trajectory().penetration.max() > 0.01
    env = _make(task="squeeze_in_hand")
    env.reset(seed=0)
    _drive_to(env, env.sim.anchor(env.task)[0], grip=-1.0, steps=15)
    for _ in range(10):
        env.step(_act())
    assert env.trajectory().deformation.max() > 0.1
    env.close()


def test_door_turns_under_a_grasping_hand() -> None:
    env = _make(task="open_door")
    env.reset(seed=0)
    _drive_to(env, env.data.site("door_grip").xpos.copy(), grip=-1.0, steps=25)
    env.step(_act(g=1.0))
    assert env.sim.held_handle == env.model.body("door").id
    for _ in range(30):
        obs, *_ = env.step(_act((-0.6, -0.3, 0)))
    assert obs["state"][env.state_layout["passive_joint"]][0] > 0.15
    env.close()


def test_truncation_reports_the_executed_code() -> None:
    env = _make(task="press", max_steps=5)
    env.reset(seed=0)
    for _ in range(5):
        _, reward, terminated, truncated, info = env.step(_act((0.5, 0, 0)))
    assert truncated and not terminated
    assert set(info) >= {"executed_code", "code_hamming", "evidence"}
    assert 0.0 <= reward <= 1.0
    target, executed = get_task("press").code.bits, MotionCode.parse(info["executed_code"]).bits
    assert info["code_hamming"] == sum(a != b for a, b in zip(target, executed, strict=True))
    env.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_envs(mode: str) -> None:
    kwargs = {"vector_kwargs": {"context": "spawn"}} if mode == "async" else {}
    envs = gym.make_vec(
        mcenv.ENV_ID,
        num_envs=2,
        vectorization_mode=mode,
        render_mode="rgb_array",
        obs_mode="rgb",
        **SMALL,
        **kwargs,
    )
    obs, _ = envs.reset(seed=[0, 1])
    assert obs["image"].shape == (2, 32, 32, 3)
    local = _make(obs_mode="rgb")
    # the same seed gives the same frame in a worker process as here, bit for bit
    assert local.reset(seed=1)[0]["image"].tobytes() == obs["image"][1].tobytes()
    local.close()
    obs, reward, *_ = envs.step(envs.action_space.sample())
    assert obs["state"].shape[0] == 2 and reward.shape == (2,)
    envs.close()


def test_record_video_writes_a_file(tmp_path) -> None:
    pytest.importorskip("moviepy")
    env = gym.make(mcenv.ENV_ID, render_mode="rgb_array", task="stir", max_steps=8, **SMALL)
    folder = tmp_path / "videos"
    env = gym.wrappers.RecordVideo(env, str(folder), episode_trigger=lambda e: True)
    env.reset(seed=0)
    for _ in range(8):
        env.step(env.action_space.sample())
    env.close()
    assert list(folder.glob("*.mp4"))


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def test_make_render_close_cycles_do_not_leak() -> None:
    for _ in range(3):
        env = _make(render_mode="rgb_array")
        env.reset(seed=0)
        env.render()
        env.close()
    before = _rss_mb()
    for i in range(15):
        env = _make(render_mode="rgb_array")
        env.reset(seed=i)
        env.render()
        env.close()
    assert _rss_mb() - before < 15


_NO_GL = """
import mcenv, gymnasium as gym
from mcenv.gl import RenderBackendError
try:
    env = gym.make("MotionCodeKitchen-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
except RenderBackendError as err:
    print("ERR", err)
"""


@pytest.mark.parametrize("value", ["nonsense", "off"])
def test_no_gl_backend_gives_one_clear_error(value: str) -> None:
    out = subprocess.run(
        [sys.executable, "-c", _NO_GL],
        env={**os.environ, "MUJOCO_GL": value},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.stdout.startswith("ERR"), out.stderr
    assert f"MUJOCO_GL='{value}'" in out.stdout and "libegl1" in out.stdout


def test_frames_do_not_depend_on_what_the_renderer_drew_before() -> None:
    used = MotionCodeKitchenEnv(render_mode="rgb_array", width=32, height=32, camera="top")
    frames = {}
    for seed in range(8):
        used.reset(seed=seed, options={"task": "cut"})
        frames[seed] = used.render()
    used.close()
    for seed in (3, 7):
        fresh = MotionCodeKitchenEnv(render_mode="rgb_array", width=32, height=32, camera="top")
        fresh.reset(seed=seed, options={"task": "cut"})
        np.testing.assert_array_equal(fresh.render(), frames[seed])
        fresh.close()
