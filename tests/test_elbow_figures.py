"""Chapter 6's figures are drawn from the study's results and signals (no solve: synthetic
signals with the study's keys)."""

from __future__ import annotations

import numpy as np

from mjgait.studies.elbow import figures

CASES = ("NA", "IT", "DCM-15W", "DCM-30W", "DCM-70W", "DCM-30W J_m=0")


def _signals(task: str, case: str) -> dict:
    t = np.linspace(0.0, 1.0, 21)
    s = {"time_s": t, "device_control": np.sin(t), "act_biceps": 0.1 + 0.0 * t, "act_triceps": 0.2 + 0.0 * t}
    for j in ("r_shoulder_elev", "r_elbow_flex"):
        s[f"{j}_deg"], s[f"{j}_speed_deg_s"], s[f"{j}_target_deg"] = 10 * t, 10 + 0 * t, 9 * t
    if case != "NA":
        s["device_torque_nm"] = np.cos(t)
    if case.startswith("DCM"):
        s.update(output_torque_nm=np.cos(t), voltage_v=t, rotor_speed_rad_s=t, current_a=t,
                 rotor_inertia_torque_nm=0.1 * t)
    return s


def test_figures_draws_every_figure(tmp_path):
    keys = [(task, case) for task in ("tracking", "predictive") for case in CASES]
    results = {k: {"mean_activation_pct": 5.0, "success": k[1] != "IT"} for k in keys}
    paths = figures(tmp_path, results, {k: _signals(*k) for k in keys})
    names = sorted(p.name for p in paths)
    assert names == sorted(["mean_activation.png", "kinematics_tracking.png", "kinematics_predictive.png",
                            "device_tracking.png", "device_predictive.png", "motors_tracking.png",
                            "rotor_inertia.png"])
    assert all(p.stat().st_size > 10_000 for p in paths)
