"""The predictive start from scratch (``--start pattern``): pattern tracking at each cadence
start, a predictive solve from each on the ladder's first mesh (the lower J kept), then
every further coarser mesh, each handing its solution to the next, and the summary says
which stages ran.  (The default start, the library gait: tests/test_starts.py.)"""

from __future__ import annotations

import io
import json

import mujoco
import numpy as np
import pytest

from mjgait.ocp import Solution
from mjgait.studies import jobs as job_mod


def test_cold_start_goes_through_the_mesh_ladder(tmp_path, monkeypatch):
    monkeypatch.setattr(job_mod, "TRACK_INTERVALS", 4)
    monkeypatch.setattr(job_mod, "MESHES", (4, 5, 8))
    assert job_mod.mesh_ladder(6) == [4, 5, 6] and job_mod.mesh_ladder(4) == [4] and job_mod.mesh_ladder(9) == [4, 5, 8, 9]
    out = tmp_path / "walk"
    job = job_mod.WalkingJob(out=out, n_intervals=6, substeps=4, max_iter=3, print_every=0, nthread=2,
                             start="pattern")
    log = io.StringIO()
    sol, summary = job_mod.predict(job, stream=log)
    text = log.getvalue()
    assert all(f"stage {k}/6" in text for k in range(1, 7))
    starts = summary["cadence_starts"]
    assert [s["start_half_cycle_s"] is None for s in starts] == [False, True]
    assert starts[0]["start_half_cycle_s"] == pytest.approx(0.9 * job_mod.half_cycle_time(job.speed))
    assert all(s["iterations"] <= 3 and not s["success"] for s in starts)
    brisk = f"half cycle {starts[0]['start_half_cycle_s']:.3f} s"
    kept = brisk if starts[0]["cost"] <= starts[1]["cost"] else "cadence free"  # neither converged: the lower J
    assert f"the lower J ({kept}) on 4 intervals" in summary["guess"]
    assert [m["n_intervals"] for m in summary["mesh_stages"]] == [5]
    assert all(m["iterations"] <= 3 for m in summary["mesh_stages"])
    assert sol.n_intervals == 6 and sol.iterations <= 3
    # three iterations cannot converge a walking problem: it must be reported as such
    assert summary["success"] is False and sol.success is False
    saved = json.loads((out / "summary.json").read_text())
    assert saved["guess"].endswith("then 5 intervals") and saved["success"] is False
    assert saved["environment"]["mujoco"] == mujoco.__version__  # what the result ran under
    assert Solution.load(out / "solution.npz").U.shape[0] == 6


def test_cadence_starts_side_by_side_give_the_serial_answer(tmp_path, monkeypatch):
    """Allowed processes and given a thread per start, the cadence starts run in two
    processes (one thread each); the numbers are those of the serial run on one thread, to
    the last digit, and every stage's progress line reaches the job's stream.  (By default a
    job from the Python API runs them in its own process, as in the tests above.)"""
    monkeypatch.setattr(job_mod, "TRACK_INTERVALS", 4)
    monkeypatch.setattr(job_mod, "MESHES", (4, 8))
    runs = {}
    for threads in (1, 2):
        job = job_mod.WalkingJob(out=tmp_path / f"t{threads}", n_intervals=4, substeps=4, max_iter=2, print_every=0,
                                 nthread=threads, start="pattern", processes=None)
        log = io.StringIO()
        sol, summary = job_mod.predict(job, stream=log)
        runs[threads] = (sol, summary, log.getvalue())
    (s1, sum1, log1), (s2, sum2, log2) = runs[1], runs[2]
    assert "side by side on 2 processes (1 thread each)" in log2 and "side by side" not in log1
    assert all(f"stage {k}/5" in log2 for k in range(1, 6))
    assert [c["cost"] for c in sum1["cadence_starts"]] == [c["cost"] for c in sum2["cadence_starts"]]
    assert [c["iterations"] for c in sum1["cadence_starts"]] == [c["iterations"] for c in sum2["cadence_starts"]]
    assert s1.cost == s2.cost and np.array_equal(s1.X, s2.X)


def test_cadence_starts_run_here_when_the_edits_cannot_travel(tmp_path, monkeypatch):
    """An ablation's closures cannot be pickled for a process: the starts run serially."""
    monkeypatch.setattr(job_mod, "TRACK_INTERVALS", 4)
    monkeypatch.setattr(job_mod, "MESHES", (4, 8))
    bump = 1.0

    def heavier(spec):  # a closure: not picklable
        spec.body("torso").mass = spec.body("torso").mass * bump

    job = job_mod.WalkingJob(out=tmp_path / "w", n_intervals=4, substeps=4, max_iter=2, print_every=0, nthread=2,
                             start="pattern", edits=(heavier,), processes=None)
    log = io.StringIO()
    _, summary = job_mod.predict(job, stream=log)
    assert "side by side" not in log.getvalue() and len(summary["cadence_starts"]) == 2


def test_coarse_mesh_is_skipped_when_the_request_is_not_finer(tmp_path, monkeypatch):
    monkeypatch.setattr(job_mod, "TRACK_INTERVALS", 8)
    monkeypatch.setattr(job_mod, "MESHES", (8, 16))
    job = job_mod.WalkingJob(out=tmp_path / "walk", n_intervals=4, substeps=4, max_iter=2, print_every=0,
                             nthread=2, start="pattern")
    log = io.StringIO()
    _, summary = job_mod.predict(job, stream=log)
    assert "stage 5/5" in log.getvalue() and summary["mesh_stages"] == []


def test_full_stride_of_the_amputee_from_the_built_in_start(tmp_path, monkeypatch):
    """--stride full on an asymmetric variant from scratch: the able-bodied symmetric half
    cycle is the start, mirrored into a full stride and mapped onto the amputee; the summary
    gives each leg's measures and the socket loads (three iterations per stage: not
    converged, said so).  (By default the amputee starts from its own full-stride library gait.)"""
    monkeypatch.setattr(job_mod, "TRACK_INTERVALS", 4)
    job = job_mod.WalkingJob(out=tmp_path / "amp", n_intervals=8, variant="amputee", stride="full", speed=1.25,
                             max_iter=3, print_every=0, nthread=2, start="pattern")
    log = io.StringIO()
    sol, summary = job_mod.predict(job, "J_A4", stream=log)
    assert "symmetric half cycle (J11 on the compliant model" in log.getvalue()
    assert summary["half_cycle_start"]["variant"] == "compliant"
    assert summary["stride"] == "full" and summary["model_variant"] == "amputee"
    assert sol.n_intervals == 8 and sol.X.shape[1] == job.model().nx
    g = summary["gait"]
    for key in ("stance_pct_r", "stance_pct_l", "step_length_m_r", "step_length_m_l", "knee_range_deg_l",
                "peak_vertical_grf_bw_l", "socket_peak_pistoning_n_r", "socket_peak_moment_nm_r"):
        assert key in g and g[key] == g[key], key  # present, not NaN
    assert g["step_time_s_r"] + g["step_time_s_l"] == pytest.approx(g["stride_time_s"])
    assert summary["success"] is False
    saved = json.loads((tmp_path / "amp" / "summary.json").read_text())
    assert saved["gait"]["stance_pct_l"] == g["stance_pct_l"]


def test_single_support_is_the_share_of_the_stride_on_one_foot_alone():
    """Right foot down 0-60 %, left 50-100 % and 0-10 %: double support 0-10 and 50-60 %,
    single support 40 % on the right (10-50) and 40 % on the left (60-100)."""
    from mjgait.measures import gait_measures
    from mjgait.reference import GaitCycle

    pct = np.arange(100.0)
    down_r = pct < 60
    down_l = (pct >= 50) | (pct < 10)
    flat = np.zeros_like(pct)
    mean = {f"{k}_{s}": flat for k in ("knee_angle", "hip_flexion", "ankle_angle", "grf_foreaft") for s in "rl"}
    mean["grf_vertical_r"] = np.where(down_r, 700.0, 0.0)
    mean["grf_vertical_l"] = np.where(down_l, 700.0, 0.0) + 1e-3 * (pct == 75)  # one peak inside the stance
    g = gait_measures(GaitCycle(pct=pct, mean=mean, body_weight_n=700.0), 1.0, both_sides=True)
    assert g["stance_pct_r"] == pytest.approx(60) and g["stance_pct_l"] == pytest.approx(60)
    assert g["single_support_pct_r"] == pytest.approx(40) and g["single_support_pct_l"] == pytest.approx(40)
    mean["grf_vertical_l"] = np.where((pct >= 55) | (pct < 5), 700.0, 0.0) + 1e-3 * (pct == 75)  # later, shorter
    g = gait_measures(GaitCycle(pct=pct, mean=mean, body_weight_n=700.0), 1.0, both_sides=True)
    assert g["single_support_pct_r"] == pytest.approx(50) and g["single_support_pct_l"] == pytest.approx(40)


def test_a_job_applies_its_extra_edits_after_the_variant(tmp_path):
    """``WalkingJob.edits`` (ablations): the variant's model with the edits applied after
    its own, recompiled when they change."""
    from mjgait.studies.jobs import WalkingJob

    def stiff_mtp(spec):
        for side in ("r", "l"):
            j = spec.joint(f"mtp_angle_{side}")
            j.stiffness = [100.0, 0.0, 0.0]

    job = WalkingJob(out=tmp_path / "x")
    plain = job.model()
    job.edits = (stiff_mtp,)
    edited = job.model()
    mtp = edited.mj.joint("mtp_angle_r").id
    assert edited.mj.jnt_stiffness[mtp] == 100.0 and plain.mj.jnt_stiffness[mtp] == 30.0
    assert "stiff_mtp" in edited.edits[-1] and len(edited.muscle_names) == len(plain.muscle_names)


def test_a_several_start_solve_keeps_the_converged_lowest_j():
    from mjgait.studies import lowest_converged, other_starts

    tried = {"library": {"success": False, "J": 0.5}, "pattern": {"success": True, "J": 2.0},
             "half": {"success": True, "J": 1.5}}
    assert lowest_converged(tried) == "half"  # the failed lower J does not count
    assert lowest_converged({k: {**v, "success": False} for k, v in tried.items()}) == "library"  # none converged
    assert other_starts(tried, "half") == "library 0.5000 (not converged); pattern 2.0000"
