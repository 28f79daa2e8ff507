"""The generator's Ray backend on a local Ray instance: the same bytes as the local backend."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from mcenv.dataset import GenerateConfig, generate

ray = pytest.importorskip("ray", reason="ray is not installed (extra 'ray'): backend untested")

RAY_OBJECT_STORE_BYTES = 100 * 1024 * 1024
"""A small object store (Ray's minimum is 75 MiB): four 32 px clips need a few hundred KiB, and
the default (30% of memory) would reserve gigabytes on a shared machine."""


def _cfg(out: Path) -> GenerateConfig:
    return GenerateConfig(out=str(out), clips=4, seed=5, size=32, tasks=("press", "cut"))


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def test_a_ray_instance_the_backend_starts_it_shuts_down(tmp_path, monkeypatch):
    assert not ray.is_initialized(), "run this before the module's shared Ray instance"
    monkeypatch.chdir(tmp_path)
    cfg = GenerateConfig(out="relative", clips=1, seed=5, size=32, tasks=("press",))
    manifest = generate(cfg, workers=1, backend="ray", show_progress=False)
    assert not ray.is_initialized()
    assert manifest == Path("relative") / "manifest.csv" and manifest.exists()
    assert len(list((tmp_path / "relative" / "videos").glob("*.mp4"))) == 1


@pytest.fixture(scope="module")
def local_ray():
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        object_store_memory=RAY_OBJECT_STORE_BYTES,
    )
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def both(local_ray, tmp_path_factory) -> tuple[Path, Path]:
    """(local backend's dataset, Ray backend's dataset) for the same arguments."""
    root = tmp_path_factory.mktemp("backends")
    local = generate(_cfg(root / "local"), workers=1, show_progress=False).parent
    remote = generate(_cfg(root / "ray"), workers=2, backend="ray", show_progress=False).parent
    return local, remote


def test_ray_backend_writes_the_local_backends_bytes(both):
    local, remote = both
    got, want = _files(remote), _files(local)
    assert sorted(got) == sorted(want)
    assert len([f for f in want if f.startswith("videos/")]) == 4
    assert [f for f in got if got[f] != want[f]] == []
    assert not list(remote.rglob("*.tmp"))
    assert ray.is_initialized(), "the backend shut down a Ray instance it did not start"


def test_ray_backend_resumes_a_partial_dataset(both, tmp_path):
    local, remote = both
    out = tmp_path / "partial"
    shutil.copytree(remote, out)
    sorted((out / "rows").glob("*.json"))[1].unlink()
    (out / "manifest.csv").unlink()
    generate(_cfg(out), backend="ray", show_progress=False)
    assert _files(out) == _files(local)


def test_a_workers_error_reaches_the_caller_as_itself(local_ray, tmp_path):
    bad = GenerateConfig(out=str(tmp_path), clips=1, size=32, cameras=("side",), tasks=("press",))
    with pytest.raises(ValueError, match="camera must be one of"):
        generate(bad, backend="ray", show_progress=False)
    assert not list((tmp_path / "rows").glob("*.json"))


def test_ray_backend_writes_code_first_clips_as_the_local_one_does(local_ray, tmp_path):
    codes = "000-0-01-00-0,111-0-01-00-1"
    cfg = GenerateConfig(out=str(tmp_path / "local"), clips=2, seed=5, size=32, codes=codes)
    local = generate(cfg, show_progress=False).parent
    remote = generate(
        GenerateConfig(out=str(tmp_path / "ray"), clips=2, seed=5, size=32, codes=codes),
        workers=2,
        backend="ray",
        show_progress=False,
    ).parent
    assert _files(remote) == _files(local)
    assert len([f for f in _files(local) if f.startswith("videos/")]) == 2
