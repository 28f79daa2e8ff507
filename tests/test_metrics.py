"""The paper's metrics and table layout, checked against hand-computed cases."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mcenv import MotionCode
from predictor.metrics import (
    ROW_NAMES,
    code_metrics,
    components_to_bits,
    confusion_matrices,
    plot_accuracy,
    plot_confusions,
    table_markdown,
    top_confusions,
    write_table,
)


def comps(*codes: str) -> np.ndarray:
    return np.array([MotionCode.parse(c).components for c in codes])


def test_components_to_bits_matches_motion_code():
    all_codes = MotionCode.all()
    bits = components_to_bits(np.array([c.components for c in all_codes]))
    assert bits.tolist() == [list(c.bits) for c in all_codes]


def test_whole_code_within_one_bit_and_components():
    true = comps("101-0-01-01-0", "101-0-01-01-0", "111-1-11-00-0", "000-0-00-01-0")
    pred = comps(
        "101-0-01-01-0",  # exact
        "101-0-01-01-1",  # one bit off (passive)
        "111-1-01-00-0",  # prismatic 11 -> 01: one bit off
        "111-0-00-01-0",  # interaction 000 -> 111: three bits off
    )
    m = code_metrics(pred, true)
    assert m["Entire code"] == pytest.approx(25.0)
    assert m["Entire code with 1 bit off"] == pytest.approx(75.0)
    assert m["Interaction"] == pytest.approx(75.0)
    assert m["Recurrence"] == pytest.approx(100.0)
    assert m["Prismatic trajectory"] == pytest.approx(75.0)
    assert m["Revolute trajectory"] == pytest.approx(100.0)
    assert m["Passive motion"] == pytest.approx(75.0)
    assert list(m) == list(ROW_NAMES)


def test_bad_shapes_are_rejected():
    with pytest.raises(ValueError, match=r"\(N, 5\)"):
        code_metrics(np.zeros((3, 4)), np.zeros((3, 4)))
    with pytest.raises(ValueError, match="at least one"):
        code_metrics(np.zeros((0, 5)), np.zeros((0, 5)))


def test_confusions_count_true_by_predicted():
    true = comps("101-0-01-01-0", "101-0-01-01-0", "000-0-00-01-0")
    pred = comps("101-0-01-01-1", "101-0-01-01-1", "000-0-00-01-0")
    cm = confusion_matrices(pred, true)
    assert cm["passive"].tolist() == [[1, 2], [0, 0]]
    assert cm["interaction"].sum() == 3
    assert top_confusions(pred, true) == [("101-0-01-01-0", "101-0-01-01-1", 2)]


def test_table_files_and_pictures(tmp_path):
    true = comps("101-0-01-01-0", "000-0-00-01-0")
    m = code_metrics(comps("101-0-01-01-0", "000-0-01-00-0"), true)
    table = {"Baseline": {"RGB": m, "Flow": m, "Fused": m}, "Nouns only": {"Fused": m}}
    md = table_markdown(table, 2)
    assert md.startswith("Motion prediction accuracy on 2 clips (%).")
    two_views = table_markdown(table, 2, ("ego", "third"))
    assert "on 2 episodes, each read from ego and third" in two_views
    assert "| **Baseline** | | | |" in md and "| Entire code | 50.0 | 50.0 | 50.0 |" in md
    assert "| Entire code |  |  | 50.0 |" in md
    paths = write_table(table, tmp_path, 2)
    assert json.loads((tmp_path / "results.json").read_text())["table"]["Baseline"]["RGB"] == m
    assert len(paths) == 3 and (tmp_path / "results.csv").read_text().startswith("block,metric")
    pngs = plot_confusions(
        confusion_matrices(comps("101-0-01-01-0", "000-0-00-01-0"), true), tmp_path
    )
    assert len(pngs) == 5
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    bars = plot_accuracy(table, tmp_path)
    assert bars.name == "accuracy.png" and bars.read_bytes()[:4] == b"\x89PNG"
