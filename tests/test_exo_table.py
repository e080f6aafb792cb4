"""The exoskeleton study's results table (mjgait.studies.exo.report), from its JSON rows."""

from __future__ import annotations

from mjgait.studies.exo import report


def test_table_marks_missing_values_and_reports_failures():
    rows = {"no_device": {"success": True, "metabolic_rate_w": 347.04, "reduction_pct": 0.0},
            "uni-1": {"success": False, "metabolic_rate_w": 245.2, "reduction_pct": 29.34, "seed_reduction_pct": 16,
                      "peak_torque_nm_per_kg": 0.989, "peak_torque_pct": 54.4}}
    lines = report(rows).splitlines()
    assert len(lines) == 4
    assert lines[2] == "| no_device | yes | 347.0 | 0.0 % | — | — | — |"  # nothing to compare without a device
    assert lines[3] == "| uni-1 | NO | 245.2 | 29.3 % | 16 % | 0.99 | 54 |"
