"""The console commands: help, the table, explain, and one-line errors with status 2."""

from __future__ import annotations

import subprocess
import sys

import pytest


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", *args], capture_output=True, text=True, timeout=120
    )


def test_codes_prints_the_table():
    r = run("mcenv", "codes")
    assert r.returncode == 0
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 21
    assert "101-0-01-01-0" in r.stdout and "turn over, flip" in r.stdout


def test_explain_describes_each_component():
    r = run("mcenv", "explain", "101001010")
    assert r.returncode == 0, r.stderr
    for word in ("interaction", "recurrence", "prismatic", "revolute", "passive", "flip"):
        assert word in r.stdout


@pytest.mark.parametrize("module", ["mcenv", "predictor"])
def test_help(module):
    r = run(module, "--help")
    assert r.returncode == 0
    assert "usage" in r.stdout


@pytest.mark.parametrize(
    "args,needle",
    [
        (("mcenv", "explain", "010-0-00-00-0"), "interaction '010'"),
        (("mcenv", "explain", "xyz"), "9 bits"),
        (("mcenv", "nonsense"), "invalid choice"),
        (("mcenv",), "required"),
        (("predictor", "nonsense"), "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_status_2(args, needle):
    r = run(*args)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1, r.stderr
    assert needle in r.stderr
    assert "Traceback" not in r.stderr


def test_main_passes_the_backbone_choices_to_the_job(monkeypatch):
    import mcenv.mainjob
    from mcenv.cli import main

    seen = []
    monkeypatch.setattr(mcenv.mainjob, "run_main", seen.append)
    assert main(["main", "--variant", "small", "--bf16", "--out", "x"]) == 0
    assert (seen[0].variant, seen[0].bf16, seen[0].out) == ("small", True, "x")
    main(["main"])
    assert (seen[1].variant, seen[1].bf16) == ("tiny", False)
    r = run("mcenv", "main", "--variant", "huge")
    assert r.returncode == 2 and "huge" in r.stderr
