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


def test_a_one_sided_device_stride_needs_no_mirror_twin():
    """A full stride of a model with one exoskeleton (no left twin of exo_r) reads as a
    cycle, and the row of the study's table is computed from it."""
    import numpy as np

    from mjgait.costs import j11
    from mjgait.model import load_gait
    from mjgait.ocp import Guess, solve
    from mjgait.variants import GAIT_VARIANTS, ankle_exoskeleton
    from mjgait.walking import parametric_guess, stride_cycle, walking_problem

    model = load_gait(edits=(*GAIT_VARIANTS["rigid"], ankle_exoskeleton(("r",))))
    prob = walking_problem(model, j11(), n_intervals=4, substeps=3, symmetric=False)
    g = parametric_guess(model, 4, T=1.1)
    sol = solve(prob, Guess(X=g.X, U=g.U, T=g.T), options={"max_iter": 1}, print_every=0)
    cycle = stride_cycle(sol, model, muscles=False)
    assert "torque_exo_r" in cycle.mean and "torque_exo_l" not in cycle.mean
    assert np.all(np.isfinite(cycle.mean["knee_angle_r"]))


def test_the_device_sets_its_range_on_the_assisted_ankle_only():
    import numpy as np
    import pytest

    from mjgait.errors import ConfigError
    from mjgait.model import load_gait
    from mjgait.variants import EXO_RANGE_DEG, EXO_STOP_STIFFNESS, GAIT_VARIANTS, ankle_exoskeleton

    mj = load_gait(edits=(*GAIT_VARIANTS["compliant"], ankle_exoskeleton(("r",)))).mj
    right, left = (mj.actuator(f"limit_ankle_angle_{s}").id for s in "rl")
    assert np.allclose(np.degrees(mj.actuator_gainprm[right, 1:3]), EXO_RANGE_DEG)
    assert mj.actuator_gainprm[right, 3] == EXO_STOP_STIFFNESS and mj.actuator_gainprm[left, 3] < EXO_STOP_STIFFNESS
    assert np.degrees(mj.actuator_gainprm[left, 1]) < EXO_RANGE_DEG[0]  # the other ankle keeps its own range
    with pytest.raises(ConfigError, match="range"):
        ankle_exoskeleton(("r",), range_deg=(10.0, 20.0))


def test_a_larger_device_starts_from_the_smaller_ones_torques():
    """uni-2 starts from uni-1's gait: the device control (torque over the limit) is halved,
    so the start applies the same torque and is feasible for the larger device."""
    import numpy as np

    from mjgait.model import load_gait
    from mjgait.ocp import Guess
    from mjgait.studies.exo import _rescaled_device_controls
    from mjgait.variants import GAIT_VARIANTS, ankle_exoskeleton

    model = load_gait(edits=(*GAIT_VARIANTS["compliant"], ankle_exoskeleton(("r", "l"), 2.0)))
    guess = Guess(X=np.zeros((5, model.nx)), U=np.full((4, model.nu), 0.8), T=0.55)
    out = _rescaled_device_controls(guess, model, 0.5)
    exo = [i for i, n in enumerate(model.actuator_names) if n.startswith("exo_")]
    assert len(exo) == 2 and np.allclose(out.U[:, exo], 0.4)
    others = [i for i in range(model.nu) if i not in exo]
    assert np.allclose(out.U[:, others], 0.8) and np.allclose(guess.U, 0.8)  # the original is untouched
