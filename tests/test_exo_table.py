"""The exoskeleton study's results table (mjgait.studies.exo.report), from its JSON rows."""

from __future__ import annotations

from mjgait.studies.exo import report


def test_table_marks_missing_values_and_reports_failures():
    rows = {"no_device": {"success": True, "metabolics": "bhargava2004", "metabolic_rate_w": 347.04,
                          "reduction_pct": 0.0, "reduction_pct_by_model": {"bhargava2004": 0.0, "umberger2003": 0.0}},
            "uni-1": {"success": False, "metabolics": "bhargava2004", "metabolic_rate_w": 245.2, "reduction_pct": 29.34,
                      "reduction_pct_by_model": {"bhargava2004": 29.34, "umberger2003": 21.06}, "seed_reduction_pct": 16,
                      "peak_torque_nm_per_kg": 0.989, "peak_torque_pct": 54.4},
            "old": {"success": True, "metabolic_rate_w": 300.0, "reduction_pct": 13.55}}  # a row from before the choice
    lines = report(rows).splitlines()
    assert len(lines) == 5
    assert "net metabolic rate, bhargava2004 (W)" in lines[0] and "reduction, umberger2003" in lines[0]
    assert lines[2] == "| no_device | yes | 347.0 | 0.0 % | 0.0 % | — | — | — |"  # nothing to compare without a device
    assert lines[3] == "| uni-1 | NO | 245.2 | 29.3 % | 21.1 % | 16 % | 0.99 | 54 |"
    assert lines[4] == "| old | yes | 300.0 | 13.6 % | — | — | — | — |"


def test_a_one_sided_device_stride_needs_no_mirror_twin():
    """A full stride of a model with one exoskeleton (no left twin of exo_r) reads as a
    cycle, and the row of the study's table is computed from it."""
    import numpy as np

    from mjgait.costs import j11
    from mjgait.measures import stride_cycle
    from mjgait.model import load_gait
    from mjgait.ocp import Guess, solve
    from mjgait.variants import GAIT_VARIANTS, ankle_exoskeleton
    from mjgait.walking import parametric_guess, walking_problem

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
    from mjgait.variants import EXO_RANGE_DEG, GAIT_VARIANTS, ankle_exoskeleton
    from mjgait.walking import state_bounds

    plain = load_gait(edits=GAIT_VARIANTS["compliant"])
    model = load_gait(edits=(*GAIT_VARIANTS["compliant"], ankle_exoskeleton(("r",))))
    mj = model.mj
    right, left = (mj.joint(f"ankle_angle_{s}").id for s in "rl")
    assert mj.jnt_limited[right] and not mj.jnt_limited[left]
    assert np.allclose(np.degrees(mj.jnt_range[right]), EXO_RANGE_DEG)
    # the ankles' own passive limits are kept as they are, on both sides
    limits = [f"limit_ankle_angle_{s}" for s in "rl"]
    assert np.array_equal(mj.actuator_gainprm[[mj.actuator(n).id for n in limits]],
                          plain.mj.actuator_gainprm[[plain.mj.actuator(n).id for n in limits]])
    # the optimiser's bound leaves the stop to the physics (it lets the joint a little past)
    lo, _ = state_bounds(model)
    assert np.degrees(lo[model.qpos_index("ankle_angle_r")]) < EXO_RANGE_DEG[0] - 5
    with pytest.raises(ConfigError, match="range"):
        ankle_exoskeleton(("r",), range_deg=(10.0, 20.0))


def test_the_end_stop_holds_the_ankle_at_the_walking_step():
    """Full device torque, soleus and gastrocnemius on a foot in the air, at the walking
    problems' ~3.7 ms step: the ankle comes to rest within ~1 deg of the 30 deg stop
    (the 1000 N m/rad spring stop used before rested 5.5 deg past it, oscillating)."""
    import mujoco
    import numpy as np

    from mjgait.model import load_gait
    from mjgait.variants import EXO_RANGE_DEG, GAIT_VARIANTS, ankle_exoskeleton

    mj = load_gait(edits=(*GAIT_VARIANTS["compliant"], ankle_exoskeleton(("r",)))).mj
    mj.opt.timestep = 0.0037
    mj.opt.gravity[:] = 0.0
    d = mujoco.MjData(mj)
    d.qpos[mj.joint("pelvis_ty").qposadr[0]] = 2.0
    qa = mj.joint("ankle_angle_r").qposadr[0]
    d.qpos[qa] = np.radians(-20.0)
    angle = []
    for _ in range(160):
        for name in ("exo_r", "sol_r", "gas_r"):
            d.ctrl[mj.actuator(name).id] = 1.0
        mujoco.mj_step(mj, d)
        angle.append(np.degrees(d.qpos[qa]))
    rest = np.array(angle[-50:])
    assert np.all(rest < EXO_RANGE_DEG[0]) and np.all(rest > EXO_RANGE_DEG[0] - 1.5), rest
    assert rest.std() < 0.1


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
