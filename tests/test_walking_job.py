"""The cold predictive start: pattern tracking, then a predictive solve on every coarser
mesh of the ladder, each handing its solution to the next, and the summary says which
stages ran."""

from __future__ import annotations

import io
import json

import mujoco

from mjgait.ocp import Solution
from mjgait.studies import walking as job_mod


def test_cold_start_goes_through_the_mesh_ladder(tmp_path, monkeypatch):
    monkeypatch.setattr(job_mod, "TRACK_INTERVALS", 4)
    monkeypatch.setattr(job_mod, "MESHES", (4, 5, 8))
    assert job_mod.mesh_ladder(6) == [4, 5, 6] and job_mod.mesh_ladder(4) == [4] and job_mod.mesh_ladder(9) == [4, 5, 8, 9]
    out = tmp_path / "walk"
    job = job_mod.WalkingJob(out=out, n_intervals=6, substeps=4, max_iter=3, print_every=0, nthread=2)
    log = io.StringIO()
    sol, summary = job_mod.predict(job, stream=log)
    text = log.getvalue()
    assert all(f"stage {k}/4" in text for k in (1, 2, 3, 4))
    assert [m["n_intervals"] for m in summary["mesh_stages"]] == [4, 5]
    assert all(m["iterations"] <= 3 for m in summary["mesh_stages"])
    assert sol.n_intervals == 6 and sol.iterations <= 3
    # three iterations cannot converge a walking problem: it must be reported as such
    assert summary["success"] is False and sol.success is False
    saved = json.loads((out / "summary.json").read_text())
    assert saved["guess"].endswith("4, 5 intervals") and saved["success"] is False
    assert saved["environment"]["mujoco"] == mujoco.__version__  # what the result ran under
    assert Solution.load(out / "solution.npz").U.shape[0] == 6


def test_coarse_mesh_is_skipped_when_the_request_is_not_finer(tmp_path, monkeypatch):
    monkeypatch.setattr(job_mod, "TRACK_INTERVALS", 8)
    monkeypatch.setattr(job_mod, "MESHES", (8, 16))
    job = job_mod.WalkingJob(out=tmp_path / "walk", n_intervals=4, substeps=4, max_iter=2, print_every=0,
                             nthread=2)
    log = io.StringIO()
    _, summary = job_mod.predict(job, stream=log)
    assert "stage 2/2" in log.getvalue() and summary["mesh_stages"] == []
