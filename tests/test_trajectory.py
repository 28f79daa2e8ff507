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
