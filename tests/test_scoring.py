"""Scoring any callable predictor on fresh simulated demos."""

from __future__ import annotations

import pytest

from mcenv import MotionCode
from mcenv.scoring import score
from mcenv.tasks import get_task


def test_score_any_callable_on_fresh_demos():
    pick = get_task("pick_place").code
    seen = []

    def always_pick(frames, nouns):
        seen.append((frames.shape, tuple(nouns)))
        return pick

    result = score(
        always_pick, clips=4, seed=2, tasks=("pick_place", "pour"), size=32, progress=False
    )
    assert len(result.clips) == 4 and len(seen) == 4
    assert all(shape[1:] == (32, 32, 3) for shape, _ in seen)
    right = [c for c in result.clips if c.true == pick]
    assert result.metrics["Entire code"] == pytest.approx(100 * len(right) / 4)
    assert result.per_task["pick_place"]["entire_code"] == pytest.approx(100.0)
    assert result.per_task["pour"]["entire_code"] == pytest.approx(0.0)
    pour = str(get_task("pour").code)
    assert result.confusions[0][:2] == (pour, str(pick))
    assert "per task" in result.report()


def test_a_bad_prediction_is_a_clear_error():
    with pytest.raises(ValueError, match="interaction"):
        score(lambda f, n: "010-0-00-00-0", clips=1, tasks=("press",), size=32, progress=False)
    assert MotionCode.parse("101-0-11-00-0")
