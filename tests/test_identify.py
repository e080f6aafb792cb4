"""How the walking bilevel studies report their estimate (mjgait.studies.identify)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mjgait.bilevel import BilevelResult
from mjgait.studies.identify import _estimates, weights_at_bounds

W_TRUE = np.array([10.0, 4.0, 30.0, 2.0])


def _result(mean_success: bool) -> BilevelResult:
    return BilevelResult(w=np.array([10.5, 4.0, 30.0, 2.0]), e=1e-5, success=True, message="maxiter",
                         generations=3, evaluations=24, failures=0, wall_s=1.0, history=[], records=[],
                         payload="best.npz", seed=1, out_dir=Path("."),
                         mean_w=np.array([10.1, 4.0, 30.0, 2.0]), mean_e=2e-5 if mean_success else math.nan,
                         mean_success=mean_success, mean_payload="mean.npz" if mean_success else None,
                         runs=[{"run": 0, "best_e": 3e-3}, {"run": 1, "best_e": 1e-5}], chosen_run=1)


def test_converged_mean_is_the_estimate_and_both_are_listed():
    out = _estimates(_result(True), W_TRUE)
    assert out["estimate"] == "distribution mean"
    assert out["w"] == pytest.approx([10.1, 4.0, 30.0, 2.0]) and out["e"] == 2e-5
    assert out["weight_error"] == pytest.approx(0.1)
    assert out["weight_error_best_evaluation"] == pytest.approx(0.5)
    assert out["e_best_evaluation"] == 1e-5 and out["distribution_mean_converged"] is True
    assert out["chosen_run"] == 1 and [r["run"] for r in out["runs"]] == [0, 1]  # restarts are reported


def test_failed_mean_falls_back_to_the_best_evaluation():
    out = _estimates(_result(False), W_TRUE)
    assert out["estimate"] == "best evaluation"
    assert out["w"] == pytest.approx([10.5, 4.0, 30.0, 2.0]) and out["e"] == 1e-5
    assert out["weight_error"] == pytest.approx(0.5)
    assert out["distribution_mean_converged"] is False


def test_without_true_weights_no_weight_error():
    assert "weight_error" not in _estimates(_result(True), None)


def test_weights_at_bounds_are_named():
    lo, hi = (0.1, 0.1, 0.1, 0.1), (200.0, 200.0, 200.0, 200.0)
    hits = weights_at_bounds([199.9, 81.3, 0.1005, 150.0], lo, hi)
    assert hits == {"w1_com_bos": "upper", "w3_jerk_x": "lower"}
    assert weights_at_bounds([10.0, 4.4, 31.5, 2.2], lo, hi) == {}
