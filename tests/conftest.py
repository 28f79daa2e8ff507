"""Import mcenv before any test module imports mujoco: mcenv sets MUJOCO_GL=egl (when unset),
which MuJoCo reads once at import; a test file run first that imports mujoco directly would
otherwise leave no GL backend for the rendering tests."""

import mcenv  # noqa: F401
