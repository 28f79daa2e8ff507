"""The record of one executed manipulation: what the env writes and the labeller reads.

Data flows one way: the scene steps physics, the env appends one :class:`Trajectory` sample per
control step, and :func:`mcenv.labeller.measure_code` turns the finished record into a code.
Nothing here knows the code a scripted motion declares, so a measured code can disagree with it.
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
"""A fixed timestamp for the npz members, so equal data gives equal bytes."""

_ARRAY_SHAPES: dict[str, tuple[int, ...]] = {
    "active_pos": (3,),
    "active_quat": (4,),
    "passive_pos": (3,),
    "passive_quat": (4,),
    "contact": (),
    "penetration": (),
    "deformation": (),
    "pieces": (),
}


@dataclass
class Trajectory:
    """Per-step samples of the active unit and the passive object, all in world coordinates.

    - ``active_pos`` (T, 3) metres and ``active_quat`` (T, 4, w-x-y-z): the active unit (the hand,
      or the hand and the tool it holds, which move rigidly together).
    - ``passive_pos`` (T, 3): the centre of the passive object (of the moving part for an
      articulated one: the door leaf, the drawer, the knob, the button cap; of the severed piece
      for a cut), and ``passive_quat`` (T, 4) its orientation.
    - ``contact`` (T,) bool: a geom of the active unit touches the passive object (contact list).
    - ``penetration`` (T,) metres: how deep the active unit is inside the passive object, from
      contact depth or from its depth inside a soft or fluid region; 0 when apart.
    - ``deformation`` (T,) fraction: the passive (or active) object's shape change, the largest
      vertex displacement from its rest shape over its size; 0 for rigid bodies.
    - ``pieces`` (T,) int: how many separate pieces the passive object is in (1 until a cut).
    """

    dt: float
    active_pos: np.ndarray
    active_quat: np.ndarray
    passive_pos: np.ndarray
    passive_quat: np.ndarray
    contact: np.ndarray
    penetration: np.ndarray
    deformation: np.ndarray
    pieces: np.ndarray
    active_name: str = "hand"
    passive_name: str = ""
    meta: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = None
        for name, tail in _ARRAY_SHAPES.items():
            arr = np.asarray(getattr(self, name))
            if arr.ndim != 1 + len(tail) or arr.shape[1:] != tail:
                raise ValueError(f"trajectory field {name}: shape {arr.shape}, want (T, *{tail})")
            n = arr.shape[0] if n is None else n
            if arr.shape[0] != n:
                raise ValueError(f"trajectory field {name}: {arr.shape[0]} samples, others {n}")
            setattr(self, name, arr)
        if not self.dt > 0:
            raise ValueError(f"trajectory dt must be positive, got {self.dt}")

    def __len__(self) -> int:
        return int(self.active_pos.shape[0])

    @property
    def duration(self) -> float:
        """Seconds covered by the samples."""
        return self.dt * max(len(self) - 1, 0)

    def save(self, path: str | Path) -> None:
        """Write the samples to an ``.npz``, atomically and byte-reproducibly (fixed zip times)."""
        arrays = {name: getattr(self, name) for name in _ARRAY_SHAPES}
        arrays.update(
            dt=np.float64(self.dt),
            active_name=np.str_(self.active_name),
            passive_name=np.str_(self.passive_name),
            meta_keys=np.array(list(self.meta), dtype=np.str_),
            meta_values=np.array(list(self.meta.values()), dtype=np.str_),
        )
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED) as zf:
            for name, arr in arrays.items():
                info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME)
                with zf.open(info, "w") as f:
                    np.lib.format.write_array(f, np.asarray(arr), allow_pickle=False)
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a trajectory written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as z:
            arrays = {name: z[name] for name in _ARRAY_SHAPES}
            meta = dict(zip(z["meta_keys"].tolist(), z["meta_values"].tolist(), strict=True))
            return cls(
                dt=float(z["dt"]),
                active_name=str(z["active_name"]),
                passive_name=str(z["passive_name"]),
                meta=meta,
                **arrays,
            )


class TrajectoryRecorder:
    """Collects one sample per step; :meth:`finish` turns them into a :class:`Trajectory`."""

    def __init__(self, dt: float, active_name: str = "hand", passive_name: str = "") -> None:
        self.dt = dt
        self.active_name = active_name
        self.passive_name = passive_name
        self._rows: dict[str, list[np.ndarray]] = {k: [] for k in _ARRAY_SHAPES}

    def append(self, **sample: np.ndarray | float | bool | int) -> None:
        """Add one step; every field of :class:`Trajectory`'s arrays must be given."""
        missing = set(_ARRAY_SHAPES) - set(sample)
        extra = set(sample) - set(_ARRAY_SHAPES)
        if missing or extra:
            raise ValueError(
                f"trajectory sample: missing {sorted(missing)}, unknown {sorted(extra)}"
            )
        for k, v in sample.items():
            self._rows[k].append(np.array(v, copy=True))

    def __len__(self) -> int:
        return len(self._rows["contact"])

    def finish(self, meta: dict[str, str] | None = None) -> Trajectory:
        """The samples so far as a Trajectory (the recorder keeps them)."""
        dtypes = {"contact": bool, "pieces": np.int32}
        arrays = {
            k: np.asarray(v, dtype=dtypes.get(k, np.float64)).reshape((len(v), *_ARRAY_SHAPES[k]))
            for k, v in self._rows.items()
        }
        return Trajectory(
            dt=self.dt,
            active_name=self.active_name,
            passive_name=self.passive_name,
            meta=dict(meta or {}),
            **arrays,
        )


def trajectory_fields() -> list[str]:
    """Names of the per-step arrays, in order."""
    return [f.name for f in fields(Trajectory) if f.name in _ARRAY_SHAPES]
