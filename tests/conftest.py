"""Import mcenv before any test module imports mujoco: mcenv sets MUJOCO_GL=egl (when unset),
which MuJoCo reads once at import; a test file run first that imports mujoco directly would
otherwise leave no GL backend for the rendering tests."""

import pytest

import mcenv  # noqa: F401


@pytest.fixture(scope="session")
def two_task_run(tmp_path_factory):
    """A tiny run trained briefly on two kitchen tasks (tests/video_fixtures.py), shared by the
    video and imitation tests."""
    from video_fixtures import train_two_task_run

    return train_two_task_run(tmp_path_factory.mktemp("two_task"))
