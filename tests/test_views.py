"""Views: the ego camera drawn per episode from ranges, its head motion, the held-out range,
and poses between the scene's cameras, checked against MuJoCo's own camera rendering."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from mcenv import scene
from mcenv.env import MotionCodeKitchenEnv

SIZE = 48


@pytest.fixture(scope="module")
def env() -> MotionCodeKitchenEnv:
    e = MotionCodeKitchenEnv(render_mode="rgb_array", width=SIZE, height=SIZE, task="cut")
    yield e
    e.close()


def _value_in(value: float, bounds: tuple[float, float], symmetric: bool) -> bool:
    lo, hi = bounds
    return lo <= (abs(value) if symmetric else value) <= hi


def test_views_are_drawn_inside_their_range_and_the_heldout_range_is_disjoint() -> None:
    for pool in ("train", "heldout"):
        spec = scene.VIEW_RANGES[pool]
        for seed in range(30):
            view = scene.draw_ego_view(np.random.default_rng(seed), pool)
            for name in ("distance", "azimuth", "elevation", "roll", "sway", "bob"):
                bounds = getattr(spec, name)
                assert _value_in(getattr(view, name), bounds, name in spec.symmetric), name
            assert scene.in_range(view, pool)
            assert not scene.in_range(view, "heldout" if pool == "train" else "train")
    assert scene.draw_ego_view(np.random.default_rng(4)) == scene.draw_ego_view(
        np.random.default_rng(4)
    )
    with pytest.raises(ValueError, match="views must be one of train, heldout"):
        scene.draw_ego_view(np.random.default_rng(0), "side")


def test_an_ego_pose_looks_at_the_gaze_from_its_distance_and_angles() -> None:
    view = scene.EgoView(0.5, 30.0, 45.0, 0.0, 0.0, 0.0, 2.0, (0.0, 0.0, 0.0))
    gaze = np.array([0.2, 0.1, 0.95])
    pose = view.pose(gaze, 0.7)
    offset = pose.pos - gaze
    assert np.linalg.norm(offset) == pytest.approx(0.5)
    assert np.degrees(np.arcsin(offset[2] / 0.5)) == pytest.approx(45.0)
    # azimuth 0 is behind the counter (-x); +30 degrees turns the head anticlockwise about z
    assert np.degrees(np.arctan2(offset[1], offset[0])) == pytest.approx(180.0 + 30.0 - 360.0)
    np.testing.assert_allclose(pose.forward, -offset / 0.5, atol=1e-12)
    np.testing.assert_allclose(pose.xmat.T @ pose.xmat, np.eye(3), atol=1e-12)
    rolled = dataclasses.replace(view, roll=20.0).pose(gaze, 0.7)
    np.testing.assert_allclose(rolled.forward, pose.forward, atol=1e-12)
    assert np.degrees(np.arccos(rolled.up @ pose.up)) == pytest.approx(20.0)
    moving = dataclasses.replace(view, sway=2.0, bob=0.01)
    assert not np.allclose(moving.pose(gaze, 0.0).pos, moving.pose(gaze, 0.5).pos)
    np.testing.assert_allclose(moving.pose(gaze, 0.0).pos, moving.pose(gaze, 2.0).pos)


def test_blend_runs_from_one_pose_to_the_other() -> None:
    a = scene.CameraPose.look_at(np.array([0.0, 0, 2]), np.zeros(3), 0.0, 40.0)
    b = scene.CameraPose.look_at(np.array([2.0, 0, 1]), np.zeros(3), 10.0, 60.0)
    for t, want in ((0.0, a), (1.0, b)):
        got = scene.blend_poses(a, b, t)
        np.testing.assert_allclose(got.pos, want.pos, atol=1e-12)
        np.testing.assert_allclose(got.xmat, want.xmat, atol=1e-9)
    mid = scene.blend_poses(a, b, 0.5)
    np.testing.assert_allclose(mid.pos, [1.0, 0, 1.5])
    assert mid.fovy == pytest.approx(50.0)
    angle = lambda p, q: np.arccos(np.clip((np.trace(p.xmat.T @ q.xmat) - 1) / 2, -1, 1))  # noqa: E731
    assert angle(a, mid) == pytest.approx(angle(mid, b)) and angle(a, mid) > 0


def test_view_names_parse_and_bad_ones_say_what_is_allowed() -> None:
    assert scene.parse_view("ego-third-30") == scene.ViewSpec("ego-third-30", "ego", "third", 0.3)
    assert scene.parse_view("ego-heldout-top-5").second == "top"
    assert scene.parse_view("ego-heldout") == scene.ViewSpec("ego-heldout", "ego-heldout")
    for bad in ("side", "ego-ego-50", "ego-third-0", "ego-third-100", "ego-third-05", "ego-third"):
        with pytest.raises(ValueError, match="camera must be one of ego, third, top"):
            scene.parse_view(bad)


def _render_from_model_camera(env: MotionCodeKitchenEnv, pose: scene.CameraPose) -> np.ndarray:
    """Render ``pose`` the ordinary MuJoCo way: a model camera placed there (on a copy)."""
    model = mujoco.MjModel.from_xml_string(env.sim.xml)
    model.vis.global_.offwidth, model.vis.global_.offheight = SIZE, SIZE
    model.mat_rgba[:] = env.model.mat_rgba
    model.mat_texid[:] = env.model.mat_texid
    model.mat_texrepeat[:] = env.model.mat_texrepeat
    model.mat_texuniform[:] = env.model.mat_texuniform
    model.light_pos[:] = env.model.light_pos
    model.light_diffuse[:] = env.model.light_diffuse
    model.light_castshadow[:] = False
    model.body_pos[:] = env.model.body_pos
    cam = model.camera("top").id
    model.cam_pos[cam] = pose.pos
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, pose.xmat.reshape(9))
    model.cam_quat[cam] = quat
    model.cam_fovy[cam] = pose.fovy
    data = mujoco.MjData(model)
    data.qpos[:] = env.data.qpos
    data.mocap_pos[:], data.mocap_quat[:] = env.data.mocap_pos, env.data.mocap_quat
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, SIZE, SIZE) as renderer:
        renderer.update_scene(data, camera=cam)
        return renderer.render().copy()


@pytest.mark.parametrize("view", ["ego", "ego-heldout", "ego-third-40"])
def test_a_drawn_view_renders_as_a_model_camera_at_its_pose(env, view) -> None:
    env.reset(seed=2)
    for _ in range(3):
        env.step(np.zeros(7))
    got = env.render_camera(view)
    want = _render_from_model_camera(env, env.view_pose(view))
    assert np.abs(got.astype(int) - want.astype(int)).mean() < 1.0
    assert (got == want).mean() > 0.97
    assert np.abs(got.astype(int) - env.render_camera("third").astype(int)).mean() > 5


def test_ego_is_drawn_per_episode_moves_with_the_head_and_leaves_physics_alone(env) -> None:
    obs_a, _ = env.reset(seed=7)
    views_a, start_a = env.ego_views, env.view_pose("ego")
    third_a = env.view_pose("third")
    env.step(np.zeros(7))
    env.step(np.zeros(7))
    moved = env.view_pose("ego")
    assert not np.allclose(moved.pos, start_a.pos)
    np.testing.assert_array_equal(env.view_pose("third").pos, third_a.pos)
    obs_b, _ = env.reset(seed=7)
    assert env.ego_views == views_a
    np.testing.assert_array_equal(obs_a["state"], obs_b["state"])
    env.reset(seed=8)
    assert env.ego_views["train"] != views_a["train"]
    assert scene.in_range(views_a["train"], "train")
    assert scene.in_range(views_a["heldout"], "heldout")


def test_score_takes_codes_a_view_and_an_appearance() -> None:
    from mcenv.scoring import score, tasks_for_codes
    from mcenv.tasks import get_task

    pour = str(get_task("pour").code)
    assert set(tasks_for_codes([pour])) == {"pour"}
    shapes = []

    def guess(frames, nouns):
        shapes.append(frames.shape)
        return pour

    result = score(guess, clips=2, seed=3, codes=[pour], camera="ego-heldout", size=32,
                   appearance="heldout", progress=False)  # fmt: skip
    assert {c.drawn for c in result.clips} == {pour} and len(shapes) == 2  # code first
    assert result.per_code[pour]["clips"] == sum(str(c.true) == pour for c in result.clips)
    with pytest.raises(ValueError, match="no task declares code 110-0-00-00-0"):
        tasks_for_codes(["110-0-00-00-0"])


@pytest.mark.parametrize(
    "args,needle",
    [
        (("generate", "--out", "x", "--clips", "1", "--cameras", "side"), "camera must be one of"),
        (("generate", "--out", "x", "--clips", "1", "--holdout-codes", "99"), "K must be in 1"),
        (("score", "--checkpoint", "x", "--codes", "110-0-00-00-0"), "no composed motion for"),
    ],
)
def test_bad_view_and_holdout_arguments_are_one_line_and_status_2(args, needle, tmp_path) -> None:
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "mcenv", *args], capture_output=True, text=True,
                       timeout=120, cwd=tmp_path)  # fmt: skip
    assert r.returncode == 2 and needle in r.stderr, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_the_view_draw_takes_nothing_from_the_physics_stream(env) -> None:
    from mcenv.physics import KitchenSim
    from mcenv.tasks import get_task

    env.reset(seed=9, options={"task": "cut"})
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(9)))
    sim = KitchenSim()
    sim.reset(get_task("cut"), rng)
    np.testing.assert_array_equal(env.data.qpos, sim.data.qpos)
    assert env.np_random.random() == rng.random()


@pytest.mark.parametrize("task", ["open_door", "stir", "pour", "press"])
def test_the_ego_views_keep_the_hand_in_the_frame(env, task) -> None:
    """MuJoCo's segmentation render: some pixels show the hand, from either ego range."""
    hand = [env.model.body(n).id for n in ("hand", "finger_l", "finger_r")]
    env.reset(seed=4, options={"task": task})
    for view in ("ego", "ego-heldout"):
        renderer = env.update_scene_for(view)
        renderer.enable_segmentation_rendering()
        seg = renderer.render()
        renderer.disable_segmentation_rendering()
        geom = (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (seg[..., 0] >= 0)
        bodies = env.model.geom_bodyid[np.where(geom, seg[..., 0], 0)]
        assert (np.isin(bodies, hand) & geom).any(), view


@pytest.mark.parametrize("view", ["ego", "ego-heldout", "third", "top"])
def test_a_projected_point_lands_on_its_own_pixels(env, view) -> None:
    """``CameraPose.project``: the palm's centre falls on palm pixels of a segmentation render,
    and a point 1 cm away lands ``pixels_per_metre / 100`` pixels off."""
    env.reset(seed=2, options={"task": "stir"})
    palm = env.model.geom("hand_palm").id
    renderer = env.update_scene_for(view)
    renderer.enable_segmentation_rendering()
    seg = renderer.render()
    renderer.disable_segmentation_rendering()
    pose = env.view_pose(view)
    centre = env.data.geom_xpos[palm]
    col, row, depth = pose.project(centre, SIZE)
    assert depth > 0
    r, c = int(row), int(col)
    window = seg[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2]
    is_palm = (window[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (window[..., 0] == palm)
    assert is_palm.any(), (view, col, row)
    beside = centre + 0.01 * pose.xmat[:, 0]  # 1 cm to the view's right
    assert pose.project(beside, SIZE)[0] - col == pytest.approx(
        pose.pixels_per_metre(centre, SIZE) / 100, rel=0.02
    )
    assert pose.project(env.data.geom_xpos[palm] - 5 * pose.forward, SIZE)[2] < 0


def _unculled(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make every geom count as seen, as before the renderer left any out."""
    monkeypatch.setattr(
        scene.CameraPose, "sees", lambda self, centres, radii, aspect=1.0: np.ones(len(radii), bool)
    )


@pytest.mark.parametrize(("width", "height"), [(SIZE, SIZE), (96, 40)])
def test_leaving_out_the_geoms_a_view_cannot_see_changes_no_pixel(monkeypatch, width, height):
    env = MotionCodeKitchenEnv(render_mode="rgb_array", width=width, height=height)
    views = ("ego", "ego-heldout", "third", "top", "ego-third-50")
    frames, drawn = {}, {}
    for task, seed in (("cut", 1), ("open_door", 2), ("stir", 3)):
        env.reset(seed=seed, options={"task": task})
        for _ in range(4):
            env.step(np.zeros(7))
        for view in views:
            frames[task, view] = env.render_camera(view)
            drawn[task, view] = env.update_scene_for(view).scene.ngeom
    with monkeypatch.context() as patch:
        _unculled(patch)
        for task, seed in (("cut", 1), ("open_door", 2), ("stir", 3)):
            env.reset(seed=seed, options={"task": task})
            for _ in range(4):
                env.step(np.zeros(7))
            for view in views:
                assert np.array_equal(env.render_camera(view), frames[task, view]), (task, view)
                everything = env.update_scene_for(view).scene.ngeom
                if view.startswith("ego"):
                    assert drawn[task, view] < everything, (task, view)  # some were left out
    env.close()


def test_nothing_is_left_out_where_shadows_could_show_it(monkeypatch) -> None:
    env = MotionCodeKitchenEnv(render_mode="rgb_array", width=SIZE, height=SIZE, quality="high")
    env.reset(seed=1, options={"task": "cut"})
    everything = env.update_scene_for("ego").scene.ngeom
    frame = env.render_camera("ego")
    with monkeypatch.context() as patch:
        _unculled(patch)
        assert env.update_scene_for("ego").scene.ngeom == everything
        assert np.array_equal(env.render_camera("ego"), frame)
    env.close()


def test_a_sphere_is_seen_unless_wholly_behind_or_beyond_a_side() -> None:
    pose = scene.CameraPose.look_at(np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.0, 60.0)
    half = np.tan(np.radians(30.0))
    edge = np.array([1.0, half, 0.0])  # on the frustum's side plane, 1 m ahead (y is left)
    out = edge * np.array([1.0, 1.2, 1.0])
    gap = np.linalg.norm(np.cross(out, edge)) / np.linalg.norm(edge)  # roughly its distance
    centres = np.array([[2.0, 0.0, 0.0], [-0.5, 0.0, 0.0], [-0.5, 0.0, 0.0], out, out, edge])
    radii = np.array([0.01, 0.1, 0.6, 0.5 * gap, 2.0 * gap, 0.001])
    assert pose.sees(centres, radii).tolist() == [True, False, True, False, True, True]
    assert not pose.sees(np.array([[1.0, 0.0, half * 1.5]]), np.array([0.01]))[0]  # above
    assert pose.sees(np.array([[1.0, half * 1.5, 0.0]]), np.array([0.01]), aspect=2.0)[0]


def test_sites_are_not_drawn(env) -> None:
    env.reset(seed=0, options={"task": "cut"})
    for view in ("ego", "third"):
        sc = env.update_scene_for(view).scene
        kinds = {int(sc.geoms[i].objtype) for i in range(sc.ngeom)}
        assert int(mujoco.mjtObj.mjOBJ_SITE) not in kinds and env.model.nsite > 0
