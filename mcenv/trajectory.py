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

FORMAT_VERSION = 2
"""Version 2 added ``force``, ``joint_pos``, ``joint_vel`` (with ``joint_kind``) and ``touched``
(with ``touched_names``). A version-1 file loads with force unknown (NaN), no joint and no
touched bodies; a file from a newer version is refused with a message saying so."""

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
"""The per-step arrays every trajectory has (version 1 on)."""

_OPTIONAL_SHAPES: dict[str, tuple[int, ...]] = {
    "force": (),
    "joint_pos": (),
    "joint_vel": (),
}
"""Per-step arrays added in version 2; absent ones are filled (force NaN: not measured)."""

JOINT_KINDS: tuple[str, ...] = ("", "hinge", "slide")
"""``joint_kind`` values: no joint of its own (a free or fixed body, a flex), a hinge (radians),
a slide (metres)."""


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
    - ``force`` (T,) newtons: the largest total normal force between the active unit and the
      passive object over the step's physics steps; 0 apart, NaN where not measured (version-1
      files). Overlap with a region that admits the tool (the bowl's contents, a blade in the
      loaf) has no contact force: it shows in ``penetration``.
    - ``joint_pos`` / ``joint_vel`` (T,): the value (rad or m) and velocity of the passive part's
      own joint when it is articulated (``joint_kind`` "hinge" or "slide": the door, the drawer,
      a knob, a button); zeros and ``joint_kind`` "" otherwise.
    - ``touched`` (T, K) bool: which of the bodies ``touched_names`` (K, every body the active
      unit touched in the episode, the passive object's among them) it touched in each step.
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
    force: np.ndarray | None = None
    joint_pos: np.ndarray | None = None
    joint_vel: np.ndarray | None = None
    joint_kind: str = ""
    touched: np.ndarray | None = None
    touched_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = int(np.asarray(self.active_pos).shape[0]) if np.ndim(self.active_pos) else 0
        if self.force is None:
            self.force = np.full(n, np.nan)
        for name in ("joint_pos", "joint_vel"):
            if getattr(self, name) is None:
                setattr(self, name, np.zeros(n))
        self.touched_names = tuple(str(t) for t in self.touched_names)
        if self.touched is None:
            self.touched = np.zeros((n, len(self.touched_names)), bool)
        shapes = {**_ARRAY_SHAPES, **_OPTIONAL_SHAPES, "touched": (len(self.touched_names),)}
        for name, tail in shapes.items():
            arr = np.asarray(getattr(self, name))
            if arr.ndim != 1 + len(tail) or arr.shape[1:] != tail:
                raise ValueError(f"trajectory field {name}: shape {arr.shape}, want (T, *{tail})")
            if arr.shape[0] != n:
                raise ValueError(f"trajectory field {name}: {arr.shape[0]} samples, others {n}")
            setattr(self, name, arr)
        if self.joint_kind not in JOINT_KINDS:
            raise ValueError(
                f"trajectory joint_kind {self.joint_kind!r}: want one of {JOINT_KINDS}"
            )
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
        arrays = {name: getattr(self, name) for name in (*_ARRAY_SHAPES, *_OPTIONAL_SHAPES)}
        arrays.update(
            format_version=np.int64(FORMAT_VERSION),
            touched=self.touched,
            touched_names=np.array(self.touched_names, dtype=np.str_),
            joint_kind=np.str_(self.joint_kind),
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
        """Read a trajectory written by :meth:`save` (any version up to FORMAT_VERSION)."""
        with np.load(path, allow_pickle=False) as z:
            version = int(z["format_version"]) if "format_version" in z.files else 1
            if version > FORMAT_VERSION:
                raise ValueError(
                    f"{path}: trajectory format version {version}, this mcenv reads up to "
                    f"{FORMAT_VERSION}; upgrade mcenv to read it"
                )
            arrays = {name: z[name] for name in _ARRAY_SHAPES}
            extra = {name: z[name] for name in _OPTIONAL_SHAPES if name in z.files}
            if version >= 2:
                extra.update(
                    touched=z["touched"],
                    touched_names=tuple(z["touched_names"].tolist()),
                    joint_kind=str(z["joint_kind"]),
                )
            meta = dict(zip(z["meta_keys"].tolist(), z["meta_values"].tolist(), strict=True))
            return cls(
                dt=float(z["dt"]),
                active_name=str(z["active_name"]),
                passive_name=str(z["passive_name"]),
                meta=meta,
                **arrays,
                **extra,
            )


_SAMPLE_EXTRAS = ("touched", "joint_kind")
"""Sample keys that are not plain per-step arrays: the names of the bodies touched in the step
(an iterable of str) and the passive part's joint kind (constant over an episode)."""


class TrajectoryRecorder:
    """Collects one sample per step; :meth:`finish` turns them into a :class:`Trajectory`."""

    def __init__(self, dt: float, active_name: str = "hand", passive_name: str = "") -> None:
        self.dt = dt
        self.active_name = active_name
        self.passive_name = passive_name
        self._rows: dict[str, list[np.ndarray]] = {
            k: [] for k in (*_ARRAY_SHAPES, *_OPTIONAL_SHAPES)
        }
        self._touched: list[frozenset[str]] = []
        self._joint_kind: str | None = None

    def append(self, **sample: object) -> None:
        """Add one step: every array of version 1 must be given; ``force``, ``joint_pos``,
        ``joint_vel`` (absent: unmeasured force, no joint), ``touched`` and ``joint_kind`` may."""
        known = {*_ARRAY_SHAPES, *_OPTIONAL_SHAPES, *_SAMPLE_EXTRAS}
        missing = set(_ARRAY_SHAPES) - set(sample)
        extra = set(sample) - known
        if missing or extra:
            raise ValueError(
                f"trajectory sample: missing {sorted(missing)}, unknown {sorted(extra)}"
            )
        kind = str(sample.pop("joint_kind", ""))
        if self._joint_kind is None:
            self._joint_kind = kind
        elif kind != self._joint_kind:
            raise ValueError(f"trajectory sample: joint_kind {kind!r} after {self._joint_kind!r}")
        self._touched.append(frozenset(str(t) for t in sample.pop("touched", ())))  # type: ignore[attr-defined]
        sample.setdefault("force", np.nan)
        sample.setdefault("joint_pos", 0.0)
        sample.setdefault("joint_vel", 0.0)
        for k, v in sample.items():
            self._rows[k].append(np.array(v, copy=True))

    def __len__(self) -> int:
        return len(self._rows["contact"])

    def finish(self, meta: dict[str, str] | None = None) -> Trajectory:
        """The samples so far as a Trajectory (the recorder keeps them)."""
        dtypes = {"contact": bool, "pieces": np.int32}
        shapes = {**_ARRAY_SHAPES, **_OPTIONAL_SHAPES}
        arrays = {
            k: np.asarray(v, dtype=dtypes.get(k, np.float64)).reshape((len(v), *shapes[k]))
            for k, v in self._rows.items()
        }
        names = tuple(sorted(set().union(*self._touched))) if self._touched else ()
        touched = np.array([[n in step for n in names] for step in self._touched], bool)
        return Trajectory(
            dt=self.dt,
            active_name=self.active_name,
            passive_name=self.passive_name,
            meta=dict(meta or {}),
            joint_kind=self._joint_kind or "",
            touched=touched.reshape(len(self._touched), len(names)),
            touched_names=names,
            **arrays,
        )


def trajectory_fields() -> list[str]:
    """Names of the per-step arrays, in order."""
    return [f.name for f in fields(Trajectory) if f.name in _ARRAY_SHAPES]
