"""The kitchen scene: composition from parts, per-seed variation, and the task registry."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mcenv import scene
from mcenv.tasks import TASKS, NoTaskForCode, UnknownTask, get_task, tasks_for_code
from mcenv.verbs import VERB_TABLE

MAX_GEOMS = 80
"""Render cost is about 70 us per geom (measured.md): keep the kitchen modest."""


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(scene.compose_xml(dough="simulated"))


def test_compose_is_deterministic_and_compiles(model: mujoco.MjModel) -> None:
    assert scene.compose_xml(dough="simulated") == scene.compose_xml(dough="simulated")
    assert scene.compose_xml(dough="none") != scene.compose_xml(dough="simulated")
    assert model.ngeom <= MAX_GEOMS
    assert model.nflex == 1
    with pytest.raises(ValueError, match="dough must be one of none, simulated, static"):
        scene.compose_xml(dough=True)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="dough_skin is given exactly when dough is 'static'"):
        scene.compose_xml(dough="static")


def test_the_static_dough_is_a_mesh_without_dofs_or_contacts(model: mujoco.MjModel) -> None:
    corners = np.array([[0.2, 0.2, 0.93], [0.25, 0.2, 0.93], [0.2, 0.25, 0.93], [0.2, 0.2, 0.98]])
    tri = corners[[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]]  # a tetrahedron's four faces
    skin = (tri, np.broadcast_to([0.0, 0.0, 1.0], tri.shape))
    static = mujoco.MjModel.from_xml_string(scene.compose_xml(dough="static", dough_skin=skin))
    bare = mujoco.MjModel.from_xml_string(scene.compose_xml(dough="none"))
    assert static.nflex == 0 and static.nv == bare.nv < model.nv
    geom = static.geom("dough_skin")
    assert geom.contype[0] == geom.conaffinity[0] == 0 and static.body_jntnum[geom.bodyid[0]] == 0
    assert static.ngeom == model.ngeom + 1 and static.nmat == model.nmat
    with pytest.raises(ValueError, match="triangles and their normals"):
        scene.compose_xml(dough="static", dough_skin=(tri[0], tri[0]))


def test_every_part_is_in_the_model(model: mujoco.MjModel) -> None:
    for name in (*scene.TOOLS, *scene.ITEMS, "hand", "hand_mocap", "door", "drawer", "knob"):
        model.body(name)
    for name in ("door_hinge", "drawer_slide", "knob_hinge", "button_slide"):
        model.joint(name)
    for name in scene.CAMERA_NAMES:
        model.camera(name)
    assert [model.equality(f"cut_{i}").id for i in range(len(scene.LOAF_SLICES) - 1)]


def test_fixtures_are_articulated_as_specified(model: mujoco.MjModel) -> None:
    hinge, slide = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
    assert int(model.joint("door_hinge").type[0]) == hinge
    assert int(model.joint("drawer_slide").type[0]) == slide
    assert model.joint("knob_hinge").damping[0] > 0
    button = model.joint("button_slide")
    assert button.stiffness[0] > 0 and button.limited[0]


def test_knife_blade_passes_through_the_loaf_but_meets_the_board(model: mujoco.MjModel) -> None:
    def collide(a: str, b: str) -> bool:
        ga, gb = model.geom(a), model.geom(b)
        return bool((ga.contype & gb.conaffinity) or (gb.contype & ga.conaffinity))

    assert not collide("knife_blade", "loaf_0_geom")
    assert not collide("knife_blade", "patty_body")
    assert collide("knife_blade", "board_top")
    assert collide("turner_blade", "patty_body")
    assert not collide("bowl_wall_n", "counter")
    assert collide("bowl_wall_n", "finger_l_pad")


def test_look_at_axes_are_orthonormal_and_face_the_target() -> None:
    axes = scene.look_at_xyaxes((0.0, 0.0, 2.0), (1.0, 0.0, 1.0)).reshape(2, 3)
    np.testing.assert_allclose(axes @ axes.T, np.eye(2), atol=1e-12)
    forward = np.cross(axes[1], axes[0])
    np.testing.assert_allclose(forward, np.array([1.0, 0.0, -1.0]) / np.sqrt(2), atol=1e-12)
    down = scene.look_at_xyaxes((0.0, 0.0, 2.0), (0.0, 0.0, 0.0))
    assert np.isfinite(down).all()


def _arrays(model: mujoco.MjModel) -> list[bytes]:
    return [
        a.tobytes()
        for a in (model.body_pos, model.mat_rgba, model.light_pos, model.cam_pos, model.cam_quat)
    ]


def test_variation_same_seed_same_bytes_other_seed_differs(model: mujoco.MjModel) -> None:
    base = scene.SceneBase(model)
    scene.apply_variation(model, base, scene.draw_variation(model, np.random.default_rng(7)))
    first = _arrays(model)
    scene.apply_variation(model, base, scene.draw_variation(model, np.random.default_rng(3)))
    other = _arrays(model)
    scene.apply_variation(model, base, scene.draw_variation(model, np.random.default_rng(7)))
    assert _arrays(model) == first
    assert all(a != b for a, b in zip(first, other, strict=True))


def test_variation_stays_within_its_jitter(model: mujoco.MjModel) -> None:
    base = scene.SceneBase(model)
    scene.apply_variation(model, base, scene.draw_variation(model, np.random.default_rng(1)))
    moved = np.abs(model.body_pos - base.body_pos).max()
    assert 0 < moved <= scene.POSITION_JITTER
    assert np.abs(model.cam_pos - base.cam_pos).max() <= scene.CAMERA_POS_JITTER
    norms = np.linalg.norm(model.cam_quat, axis=1)
    np.testing.assert_allclose(norms, 1.0, atol=1e-9)


def test_every_table_code_has_a_task_and_objects_recur() -> None:
    codes = {get_task(t).table_code for t in TASKS}
    assert codes == {row.code for row in VERB_TABLE}
    for t in TASKS:
        task = get_task(t)
        assert (task.code != task.table_code) == bool(task.why), t
    for noun in ("cup", "spoon", "knife", "bowl", "dough"):
        tasks = [t for t in TASKS if noun in get_task(t).nouns]
        assert len({get_task(t).code for t in tasks}) >= 2, noun


def test_issue_motions_are_registered() -> None:
    wanted = (
        "pour sprinkle rotate press turn_knob push pull wipe spread flip pick_place put_in "
        "take_out open_door close_door open_drawer close_drawer shake_revolute shake_prismatic "
        "shake_wash dry squeeze_in_hand squeeze squeeze_fold dip insert pierce cut slice chop "
        "peel scrape mix stir beat whisk"
    ).split()
    assert set(wanted) <= set(TASKS)


def test_unknown_task_lists_the_valid_names() -> None:
    with pytest.raises(UnknownTask, match="valid tasks: pour, sprinkle"):
        get_task("juggle")
    assert issubclass(UnknownTask, ValueError)


def test_tasks_for_code() -> None:
    assert {t.name for t in tasks_for_code("111-1-11-00-0")} == {"mix", "stir", "beat", "whisk"}
    with pytest.raises(NoTaskForCode, match="no task declares code 110-0-00-00-0"):
        tasks_for_code("110-0-00-00-0")


def test_heldout_appearance_is_disjoint_from_train(model: mujoco.MjModel) -> None:
    def looks(pool: str, seed: int) -> np.ndarray:
        var = scene.draw_variation(model, np.random.default_rng(seed), pool)
        colours = np.concatenate([v / scene.COLOUR_JITTER for v in var.material_rgb.values()])
        return np.concatenate(
            [
                colours,
                (var.camera_offset / scene.CAMERA_POS_JITTER).ravel(),
                (var.camera_rotvec / scene.CAMERA_ANGLE_JITTER).ravel(),
                (var.light_offset / scene.LIGHT_POS_JITTER).ravel(),
            ]
        )

    train = np.abs(np.concatenate([looks("train", s) for s in range(5)]))
    heldout = np.abs(np.concatenate([looks("heldout", s) for s in range(5)]))
    assert train.max() <= 1.0 and heldout.min() >= 1.0 and heldout.max() <= 2.0
    lo, hi = scene.LIGHT_SCALE
    scales = scene.draw_variation(model, np.random.default_rng(0), "heldout").light_scale
    assert ((scales <= lo) | (scales >= hi)).all()
    with pytest.raises(ValueError, match="appearance must be one of train, heldout"):
        scene.draw_variation(model, np.random.default_rng(0), "test")


def test_surface_textures_vary_per_seed_from_disjoint_pools(model: mujoco.MjModel) -> None:
    train = {
        scene.draw_variation(model, np.random.default_rng(s)).surface_texture["counter"]
        for s in range(40)
    }
    heldout = {
        scene.draw_variation(model, np.random.default_rng(s), "heldout").surface_texture["counter"]
        for s in range(40)
    }
    assert len(train) >= 4 and len(heldout) >= 2 and not train & heldout
    names = {t for t, _ in (*scene.TEXTURE_POOLS["train"], *scene.TEXTURE_POOLS["heldout"])}
    assert all(model.texture(n).id >= 0 for n in names)
    var = scene.draw_variation(model, np.random.default_rng(1), "heldout")
    scene.apply_variation(model, scene.SceneBase(model), var)
    rgb = int(mujoco.mjtTextureRole.mjTEXROLE_RGB)
    for surface, (texture, repeat) in var.surface_texture.items():
        i = model.material(surface).id
        assert model.mat_texid[i, rgb] == model.texture(texture).id
        assert model.mat_texrepeat[i, 0] == repeat
