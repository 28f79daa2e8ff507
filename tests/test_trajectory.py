"""The trajectory record: shape checks, and byte-reproducible atomic save/load."""

from __future__ import annotations

import numpy as np
import pytest

from mcenv.trajectory import Trajectory, TrajectoryRecorder


def _record(n: int = 6) -> Trajectory:
    rec = TrajectoryRecorder(0.05, "hand", "cup")
    for i in range(n):
        rec.append(
            active_pos=[0.01 * i, 0, 0],
            active_quat=[1, 0, 0, 0],
            passive_pos=[0, 0, 0],
            passive_quat=[1, 0, 0, 0],
            contact=i > 2,
            penetration=0.001 * i,
            deformation=0.0,
            pieces=1 + (i > 4),
        )
    return rec.finish({"task": "pick_place"})


def test_round_trip_is_exact_and_bytes_repeat(tmp_path):
    t = _record()
    t.save(tmp_path / "a.npz")
    _record().save(tmp_path / "b.npz")
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    u = Trajectory.load(tmp_path / "a.npz")
    assert u.meta == {"task": "pick_place"} and u.passive_name == "cup" and len(u) == 6
    for name in ("active_pos", "contact", "penetration", "pieces"):
        np.testing.assert_array_equal(getattr(u, name), getattr(t, name))
    assert u.duration == pytest.approx(0.25)
    assert not list(tmp_path.glob("*.tmp"))


def test_bad_shapes_and_missing_fields_are_named():
    t = _record()
    with pytest.raises(ValueError, match="active_quat"):
        Trajectory(
            dt=0.05,
            active_pos=t.active_pos,
            active_quat=t.active_quat[:, :3],
            passive_pos=t.passive_pos,
            passive_quat=t.passive_quat,
            contact=t.contact,
            penetration=t.penetration,
            deformation=t.deformation,
            pieces=t.pieces,
        )
    rec = TrajectoryRecorder(0.05)
    with pytest.raises(ValueError, match="missing"):
        rec.append(active_pos=[0, 0, 0])


def test_version_2_fields_round_trip(tmp_path):
    rec = TrajectoryRecorder(0.04, "hand", "door")
    for i in range(4):
        rec.append(
            active_pos=[0, 0, 0],
            active_quat=[1, 0, 0, 0],
            passive_pos=[0, 0, 0],
            passive_quat=[1, 0, 0, 0],
            contact=i > 0,
            penetration=0.0,
            deformation=0.0,
            pieces=1,
            force=2.5 * i,
            joint_pos=0.1 * i,
            joint_vel=2.5,
            joint_kind="hinge",
            touched=["door"] if i > 0 else (["counter", "door"] if i == 3 else []),
        )
    t = rec.finish()
    assert t.touched_names == ("door",) and t.touched[:, 0].tolist() == [False, True, True, True]
    t.save(tmp_path / "t.npz")
    u = Trajectory.load(tmp_path / "t.npz")
    assert u.joint_kind == "hinge" and u.touched_names == ("door",)
    np.testing.assert_array_equal(u.force, [0.0, 2.5, 5.0, 7.5])
    np.testing.assert_array_equal(u.joint_pos, t.joint_pos)
    np.testing.assert_array_equal(u.touched, t.touched)


def _write_npz(path, arrays):
    import zipfile

    with zipfile.ZipFile(path, "w") as zf:
        for name, arr in arrays.items():
            with zf.open(f"{name}.npy", "w") as f:
                np.lib.format.write_array(f, np.asarray(arr), allow_pickle=False)


def test_a_version_1_file_loads_with_force_unknown_and_no_joint(tmp_path):
    """Version 1 had the eight arrays and no format_version member."""
    t = _record()
    v1 = {name: getattr(t, name) for name in
          ("active_pos", "active_quat", "passive_pos", "passive_quat", "contact",
           "penetration", "deformation", "pieces")}  # fmt: skip
    empty = np.array([], dtype=np.str_)
    v1.update(dt=np.float64(0.05), active_name=np.str_("hand"), passive_name=np.str_("cup"))
    v1.update(meta_keys=empty, meta_values=empty)
    _write_npz(tmp_path / "old.npz", v1)
    u = Trajectory.load(tmp_path / "old.npz")
    assert len(u) == 6 and np.isnan(u.force).all() and u.joint_kind == ""
    assert u.touched.shape == (6, 0)
    np.testing.assert_array_equal(u.pieces, t.pieces)


def test_a_file_from_a_newer_version_is_refused_with_a_message(tmp_path):
    t = _record()
    t.save(tmp_path / "t.npz")
    import zipfile

    with zipfile.ZipFile(tmp_path / "t.npz") as zf:
        members = {n[:-4]: np.load(zf.open(n)) for n in zf.namelist()}
    members["format_version"] = np.int64(99)
    _write_npz(tmp_path / "new.npz", members)
    with pytest.raises(ValueError, match="version 99.*upgrade mcenv"):
        Trajectory.load(tmp_path / "new.npz")


def _episode(task: str, seed: int = 2) -> Trajectory:
    from mcenv.demos import run_episode
    from mcenv.env import MotionCodeKitchenEnv

    env = MotionCodeKitchenEnv()
    try:
        run_episode(env, task, seed, variant=0)
        return env.trajectory()
    finally:
        env.close()


def test_a_press_records_the_button_stroke_the_force_and_what_the_finger_touched():
    t = _episode("press")
    assert t.joint_kind == "slide" and "button" in t.touched_names
    assert float(np.ptp(t.joint_pos)) > 0.005  # pushed along its slide (range 12 mm, soft limit)
    assert np.nanmax(t.force[t.contact]) > 0.1 and (t.force[~t.contact] == 0).all()
    # the button moves (tens of mm/s) and is back at rest at the end
    assert np.abs(t.joint_vel).max() > 0.01 and abs(t.joint_vel[-1]) < 1e-6


def test_a_cut_records_the_piece_coming_apart_and_a_squeeze_the_shape_change():
    cut = _episode("cut")
    assert cut.pieces[0] == 1 and cut.pieces[-1] == 2 and cut.joint_kind == ""
    assert np.isnan(cut.force).sum() == 0 and cut.penetration.max() > 0.0
    squeeze = _episode("squeeze")
    assert squeeze.deformation[0] < 0.01 and squeeze.deformation.max() > 0.1
    assert "dough" in squeeze.touched_names
