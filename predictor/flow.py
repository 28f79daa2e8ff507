"""Optical flow for the flow stream: computed with OpenCV, clipped, scaled, cached on disk.

Flow is computed one way everywhere (training, evaluation, prediction, generated datasets), as a
:class:`FlowSpec` says: the frames are first resampled to the model's rate (``fps``) and resized
so their short side is the model's frame size (``size``), then flow runs between consecutive
resampled frames with one named method (``dis`` or ``tvl1``). So flow always spans ``1 / fps``
seconds at one resolution: the same motion filmed at 30 or 60 fps, small or large, gives the
same flow input. The spec is recorded in every run and dataset card and checked where flow is
used again.

Flow is float32 ``(T - 1, H, W, 2)`` (u = x, v = y displacement), clipped to +-``FLOW_BOUND``
pixels and divided by it, so it lies in [-1, 1] as I3D's flow checkpoints expect. On disk it
is quantised to uint8 the way EPIC-KITCHENS distributes flow: 128 is zero, one step is
``FLOW_BOUND / 128`` px (0.16 px), 0 is -20 px and 255 is +19.84 px. A flow file is an
uncompressed ``.npz`` whose ``uv_zstd`` is one zstd frame of the u planes then the v planes
(``FLOW_ZSTD_LEVEL``), with their ``shape``, ``method`` and ``spec``; files written before
(``np.savez_compressed`` of ``u`` and ``v``) load the same way.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import zstandard

from predictor.video import VideoError, read_image, resize_frames

FLOW_BOUND = 20.0
"""Clip at +-20 px: the bound of I3D's flow preprocessing and of EPIC-KITCHENS' flow JPEGs."""

QUANT_ZERO = 128
"""The uint8 value that means zero flow (EPIC's convention)."""

QUANT_SCALE = 128.0
"""uint8 steps per unit of scaled flow: 128 steps span FLOW_BOUND pixels."""

DIS_PRESETS = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}

DEFAULT_DIS_PRESET = "medium"
"""DIS 'medium': the densest, most accurate preset, ~1 ms per 112² pair here (measured.md)."""

TVL1_FAST = {"nscales": 3, "warps": 3, "epsilon": 0.05}
"""TV-L1 with fewer scales and warps: ~4.7 ms per 112² pair instead of 56 (measured.md)."""

FLOW_ZSTD_LEVEL = 3
"""zstd's default level for a flow file's u/v planes. Generation writes one file per clip, so
write CPU wins over bytes: on 40 generated 112-px clips' flow (20 pairs, 975 KB of planes;
``bench/bench_flow.py --flow-files``) a file took 7.1 ms of CPU to write and was 101 KB, against
32.4 ms and 82 KB with zlib level 6 (np.savez_compressed, the format before); at 64 px 2.6
against 8.5 ms, 22 against 19 KB. Reading costs the same either way (dequantising dominates).
Level 7 would match zlib's bytes for 3x level 3's compression CPU (16.4 against 5.0 ms)."""

_UNREADABLE = (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zstandard.ZstdError)
"""What a missing entry, a truncated zip or a corrupt zstd frame raises while a flow file loads."""

_KEY_PATTERN = re.compile(r"^[A-Za-z0-9._-]+$")


FLOW_METHODS = ("dis", "tvl1")
"""The methods ``--flow`` accepts. DIS ships with opencv-python-headless and is the default."""

TVL1_INSTALL = (
    "TV-L1 flow needs cv2.optflow, which only opencv-contrib-python-headless has; it replaces "
    "opencv-python-headless (same cv2 module): pip uninstall -y opencv-python-headless && "
    "pip install opencv-contrib-python-headless, or use --flow dis"
)


class FlowMismatch(ValueError):
    """Flow asked for or found that differs from the flow a run or dataset recorded."""


def has_tvl1() -> bool:
    """True when OpenCV has the contrib module ``cv2.optflow`` (and so TV-L1)."""
    return hasattr(cv2, "optflow") and hasattr(cv2.optflow, "DualTVL1OpticalFlow_create")


@dataclass(frozen=True)
class FlowMethod:
    """An OpenCV flow algorithm and its parameters; its ``tag`` is part of every cache key."""

    name: str
    params: dict[str, float | int | str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.name not in FLOW_METHODS:
            raise ValueError(f"flow method must be 'dis' or 'tvl1', got {self.name!r}")
        if self.name == "dis" and self.params.get("preset") not in DIS_PRESETS:
            raise ValueError(f"DIS preset must be one of {sorted(DIS_PRESETS)}, got {self.params}")
        if self.name == "tvl1" and not has_tvl1():
            raise ValueError(TVL1_INSTALL)

    def __hash__(self) -> int:
        return hash(self.describe())

    @property
    def tag(self) -> str:
        """A short, file-name-safe name for the method and its exact parameters."""
        text = json.dumps({"name": self.name, "params": self.params}, sort_keys=True)
        return f"{self.name}-{hashlib.sha1(text.encode()).hexdigest()[:10]}"

    def describe(self) -> str:
        """The method and parameters in JSON, stored beside the flow it produced."""
        return json.dumps({"name": self.name, "params": self.params}, sort_keys=True)

    def create(self) -> cv2.DenseOpticalFlow:
        """A fresh OpenCV flow object for these settings."""
        if self.name == "dis":
            return cv2.DISOpticalFlow_create(DIS_PRESETS[self.params["preset"]])
        # opencv-contrib spells this keyword with three n's.
        kwargs = {
            "innnerIterations" if k == "inner_iterations" else k: v for k, v in self.params.items()
        }
        return cv2.optflow.DualTVL1OpticalFlow_create(**kwargs)


def dis_method(preset: str = DEFAULT_DIS_PRESET) -> FlowMethod:
    """DIS flow (always available in OpenCV) with one of its presets."""
    return FlowMethod("dis", {"preset": preset})


def tvl1_method(**params: float | int) -> FlowMethod:
    """TV-L1 flow (needs opencv-contrib); defaults to ``TVL1_FAST``, overridable per keyword."""
    return FlowMethod("tvl1", {**TVL1_FAST, **params})


def default_method() -> FlowMethod:
    """DIS 'medium', whatever is installed: the method is chosen, never found (``--flow``)."""
    return dis_method()


def flow_method(name: str) -> FlowMethod:
    """The method ``--flow NAME`` names, with its default parameters; TV-L1 without
    opencv-contrib is a ValueError saying what to install."""
    if name == "dis":
        return dis_method()
    if name == "tvl1":
        return tvl1_method()
    raise ValueError(f"--flow must be one of {', '.join(FLOW_METHODS)}, got {name!r}")


@dataclass(frozen=True)
class FlowSpec:
    """How flow is made: ``method`` between consecutive frames resampled to ``fps`` and resized
    to a short side of ``size`` pixels (see the module's docstring)."""

    method: FlowMethod
    fps: float
    size: int

    def __post_init__(self) -> None:
        if not (self.fps > 0 and self.size >= 8):
            raise ValueError(f"flow needs fps > 0 and size >= 8, got {self.fps}, {self.size}")

    def compute(self, frames: np.ndarray) -> np.ndarray:
        """Flow (T - 1, h, w, 2) for frames already resampled to ``fps``, at short side ``size``."""
        frames = resize_frames(_check_rgb(frames), self.size, short_side=True)
        return compute_flow(frames, self.method)

    def to_dict(self) -> dict:
        """The record written into runs and dataset cards."""
        return {
            "method": self.method.name,
            "params": dict(self.method.params),
            "fps": float(self.fps),
            "size": int(self.size),
            "between": "consecutive frames resampled to fps, short side resized to size",
        }

    @classmethod
    def from_dict(cls, record: dict, where: str = "flow record") -> FlowSpec:
        """A spec from ``to_dict``'s record; ValueError naming ``where`` for one it cannot use."""
        method = record.get("method")
        if method not in FLOW_METHODS:
            raise FlowMismatch(
                f"{where}: flow {method!r} was not computed by this package "
                f"({record.get('source', 'precomputed flow frames')}); flow for a new video "
                "cannot be made the same way (train with computed flow, --flow dis)"
            )
        try:
            return cls(FlowMethod(method, dict(record.get("params") or {})), record["fps"],
                       record["size"])  # fmt: skip
        except KeyError as err:
            raise ValueError(f"{where}: flow record lacks {err}") from err

    def describe(self) -> str:
        """One line for messages: method, parameters, rate and size."""
        params = ", ".join(f"{k} {v}" for k, v in sorted(self.method.params.items()))
        return f"{self.method.name} ({params}) at {self.fps:g} fps, {self.size} px short side"

    def check(self, other: FlowSpec, what: str, against: str) -> None:
        """FlowMismatch unless ``other`` (what ``what`` has) equals this spec (``against``'s)."""
        if other != self:
            raise FlowMismatch(
                f"{what} has flow {other.describe()}, {against} has {self.describe()}: the flow "
                "inputs would differ (use the same --flow, fps and size)"
            )


def _check_rgb(frames: np.ndarray) -> np.ndarray:
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"flow needs RGB frames (T, H, W, 3), got {frames.shape}")
    return frames


def _gray(frames: np.ndarray) -> np.ndarray:
    """uint8 grayscale (T, H, W) from RGB (T, H, W, 3) or grayscale frames."""
    frames = np.asarray(frames)
    if frames.dtype != np.uint8:
        raise ValueError(f"flow needs uint8 frames, got {frames.dtype}")
    if frames.ndim == 4 and frames.shape[-1] == 3:
        return np.stack([cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames])
    if frames.ndim == 3:
        return frames
    raise ValueError(f"flow needs frames shaped (T, H, W, 3) or (T, H, W), got {frames.shape}")


def compute_flow(frames: np.ndarray, method: FlowMethod | None = None) -> np.ndarray:
    """Flow between consecutive frames: float32 (T - 1, H, W, 2), clipped and scaled to [-1, 1]."""
    gray = _gray(frames)
    if len(gray) < 2:
        raise ValueError(f"flow needs at least 2 frames, got {len(gray)}")
    algorithm = (method or default_method()).create()
    out = np.empty((len(gray) - 1, *gray.shape[1:], 2), np.float32)
    for t in range(len(gray) - 1):
        out[t] = algorithm.calc(gray[t], gray[t + 1], None)
    np.clip(out, -FLOW_BOUND, FLOW_BOUND, out=out)
    out /= FLOW_BOUND
    return out


def quantise_flow(flow: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scaled flow (..., 2) in [-1, 1] to uint8 u and v images where 128 is zero."""
    q = np.clip(np.rint(np.asarray(flow) * QUANT_SCALE + QUANT_ZERO), 0, 255).astype(np.uint8)
    return q[..., 0], q[..., 1]


def dequantise_flow(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """uint8 u and v images (128 is zero) to scaled float32 flow (..., 2)."""
    if u.shape != v.shape:
        raise ValueError(f"u and v flow differ in shape: {u.shape} vs {v.shape}")
    q = np.stack([u, v], axis=-1).astype(np.float32)
    return (q - QUANT_ZERO) / QUANT_SCALE


def save_flow(
    path: str | os.PathLike, flow: np.ndarray, method: FlowMethod, spec: FlowSpec | None = None
) -> Path:
    """Write flow as an uncompressed npz of uint8 u and v planes in one zstd frame, their shape
    and the method (and the whole spec when given), atomically; the same flow gives the same
    bytes (one-threaded compressor, zip entries dated 1980-01-01 by zipfile)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    u, v = quantise_flow(flow)
    compressor = zstandard.ZstdCompressor(level=FLOW_ZSTD_LEVEL)
    payload = np.frombuffer(compressor.compress(np.stack([u, v])), np.uint8)
    handle, tmp_name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".npz", dir=path.parent)
    try:
        with os.fdopen(handle, "wb") as f:
            extra = {"spec": np.array(json.dumps(spec.to_dict()))} if spec is not None else {}
            shape = np.array(u.shape, np.int64)
            np.savez(f, uv_zstd=payload, shape=shape, method=np.array(method.describe()), **extra)
        os.replace(tmp_name, path)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise
    return path


def _flow_planes(data: np.lib.npyio.NpzFile) -> tuple[np.ndarray, np.ndarray]:
    """The u and v planes of a flow file: its zstd frame, or the ``u`` and ``v`` arrays of a
    file written before (np.savez_compressed); ValueError when the frame does not fit the shape."""
    if "uv_zstd" not in data.files:
        return data["u"], data["v"]
    shape = tuple(int(n) for n in data["shape"])
    if len(shape) != 3 or min(shape) < 1:
        raise ValueError(f"flow shape {shape} is not (frames, height, width)")
    payload = data["uv_zstd"].tobytes()
    want = 2 * int(np.prod(shape))
    found = zstandard.frame_content_size(payload)
    if found != want:
        raise ValueError(f"zstd frame holds {found} bytes, u and v of shape {shape} need {want}")
    planes = np.frombuffer(zstandard.ZstdDecompressor().decompress(payload), np.uint8)
    planes = planes.reshape(2, *shape)
    return planes[0], planes[1]


def load_flow(path: str | os.PathLike) -> tuple[np.ndarray, str]:
    """Read a ``save_flow`` file, new or old: scaled float32 flow (T - 1, H, W, 2) and the
    method's JSON; VideoError naming the file when it is missing or unreadable."""
    path = Path(path)
    if not path.is_file():
        raise VideoError(f"flow {path}: file not found")
    try:
        with np.load(path) as data:
            return dequantise_flow(*_flow_planes(data)), str(data["method"])
    except _UNREADABLE as err:
        raise VideoError(f"flow {path}: unreadable ({type(err).__name__}: {err})") from err


class FlowCache:
    """Computes flow once per (key, method) and serves it from ``root`` afterwards.

    Files are ``root/{method.tag}/{key}.npz``: another method or parameter set never reads
    flow computed with different settings.
    """

    def __init__(self, root: str | os.PathLike, method: FlowMethod | None = None) -> None:
        self.root = Path(root)
        self.method = method or default_method()
        self.hits = 0
        self.misses = 0

    def path_for(self, key: str) -> Path:
        """Where the flow for ``key`` lives; keys are letters, digits, '.', '_' and '-'."""
        if not _KEY_PATTERN.match(key):
            raise ValueError(f"flow cache key {key!r}: use only letters, digits, '.', '_', '-'")
        return self.root / self.method.tag / f"{key}.npz"

    def get(self, key: str, frames: np.ndarray | Callable[[], np.ndarray]) -> np.ndarray:
        """Cached flow for ``key``, else computed from ``frames`` (an array or a loader), stored."""
        path = self.path_for(key)
        if path.is_file():
            try:
                flow, described = load_flow(path)
            except VideoError:
                flow, described = None, ""
            if flow is not None and described == self.method.describe():
                self.hits += 1
                return flow
        self.misses += 1
        frames = frames() if callable(frames) else frames
        flow = compute_flow(frames, self.method)
        save_flow(path, flow, self.method)
        # Return what a later hit returns: the quantised values, not the exact ones.
        return dequantise_flow(*quantise_flow(flow))


def read_flow_frames(
    u_paths: Sequence[str | os.PathLike], v_paths: Sequence[str | os.PathLike]
) -> np.ndarray:
    """Read EPIC-style u/ and v/ grayscale JPEG pairs into scaled float32 flow (N, H, W, 2)."""
    if len(u_paths) != len(v_paths):
        raise ValueError(f"{len(u_paths)} u flow frames but {len(v_paths)} v flow frames")
    if not u_paths:
        raise ValueError("no flow frames to read")
    us = np.stack([read_image(p, "flow frame", cv2.IMREAD_GRAYSCALE) for p in u_paths])
    vs = np.stack([read_image(p, "flow frame", cv2.IMREAD_GRAYSCALE) for p in v_paths])
    return dequantise_flow(us, vs)
