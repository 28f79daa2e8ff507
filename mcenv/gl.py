"""GL backend check: one clear error when MuJoCo cannot open an offscreen OpenGL context."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TypeVar

BACKENDS: tuple[str, ...] = ("egl", "glfw", "glx", "osmesa")
"""Backends MuJoCo can render with on Linux (``MUJOCO_GL``)."""

OFF_VALUES: tuple[str, ...] = ("disable", "disabled", "off", "false", "0")
"""Values with which MuJoCo imports without any GL backend (rendering then fails)."""

_T = TypeVar("_T")


class RenderBackendError(RuntimeError):
    """No OpenGL backend could start; the message says what to install and what to set."""


def backend() -> str:
    """The backend MuJoCo will use: ``MUJOCO_GL`` (mcenv sets ``egl`` when it is unset)."""
    return os.environ.get("MUJOCO_GL", "egl").strip().lower()


def explain(err: BaseException | None = None) -> str:
    """The message for a backend that failed to start: the cause, the packages, the variable."""
    name = backend()
    cause = f": {type(err).__name__}: {err}" if err is not None else ""
    lines = [f"MuJoCo could not start an OpenGL context with MUJOCO_GL={name!r}{cause}."]
    if name not in BACKENDS:
        lines.append(f"MUJOCO_GL must be one of {', '.join(BACKENDS)} to render.")
    lines.append(
        "Headless (no display): install an EGL driver, on Debian/Ubuntu "
        "`apt-get install libegl1 libgl1-mesa-dri` (software rendering through Mesa llvmpipe), "
        "and set MUJOCO_GL=egl."
    )
    lines.append(
        "With a display: set MUJOCO_GL=glfw (needs DISPLAY and `pip install glfw`). "
        "MUJOCO_GL=osmesa needs libosmesa6 and is not known to work here."
    )
    lines.append(
        "Set the variable before Python imports mujoco: MuJoCo reads it once, at import "
        "(``import mcenv`` sets MUJOCO_GL=egl when unset, so import it before mujoco)."
    )
    return " ".join(lines)


def check_variable() -> None:
    """Raise RenderBackendError for a ``MUJOCO_GL`` that MuJoCo would refuse at import.

    Call it before ``import mujoco``: with an invalid value that import itself fails.
    """
    if backend() not in (*BACKENDS, *OFF_VALUES, ""):
        raise RenderBackendError(explain())


def guarded(make: Callable[[], _T]) -> _T:
    """Call ``make`` (which opens a GL context) and turn any GL failure into RenderBackendError."""
    check_variable()
    try:
        return make()
    except RenderBackendError:
        raise
    except Exception as err:  # noqa: BLE001 - every GL failure gets the same advice
        raise RenderBackendError(explain(err)) from err


def check_backend() -> None:
    """Open and close a 1x1 context; raise RenderBackendError when that is impossible."""

    def _probe() -> None:
        import mujoco

        ctx = mujoco.GLContext(1, 1)
        ctx.make_current()
        ctx.free()

    guarded(_probe)
