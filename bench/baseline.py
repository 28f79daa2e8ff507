"""Run a benchmark on an older revision of this project in the same session, as its baseline.

A bench given ``--baseline REV`` exports that git revision into a temporary folder, runs its own
measurement (this checkout's bench file, so both sides are measured the same way) once on that
code and once on this checkout, alternating, and reports the ratios. ``--baseline-python`` runs
the baseline under another interpreter (e.g. a venv with the older MuJoCo).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
"""This checkout's root (the folder holding ``mcenv`` and ``bench``)."""


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo: absolute figures differ between machines, so
    every bench prints it beside them."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def export_revision(rev: str) -> Path:
    """The tree of git revision ``rev`` in a new temporary folder, runnable from source."""
    out = Path(tempfile.mkdtemp(prefix="bench-baseline-"))
    archive = out / "tree.tar"
    subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive), rev], check=True
    )
    with tarfile.open(archive) as tar:
        tar.extractall(out, filter="data")
    archive.unlink()
    link = out / "mcenv" / "assets"
    if not link.exists():
        link.symlink_to(Path("..") / "assets")
    return out


def run_measurement(python: str, root: Path, script: str, args: list[str]) -> dict:
    """Run ``bench/<script> --json ARGS`` with ``root``'s code first on the path; its JSON."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    done = subprocess.run(
        [python, str(ROOT / "bench" / script), "--json", *args],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        sys.stderr.write(done.stderr)
        raise SystemExit(f"{script} on {root} failed (exit {done.returncode})")
    return json.loads(done.stdout.strip().splitlines()[-1])
