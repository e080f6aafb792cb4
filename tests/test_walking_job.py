"""The cold predictive start: pattern tracking and a coarse-mesh solve hand a resampled
solution to the requested mesh, and the summary says which stages ran."""

from __future__ import annotations

import io
import json

import mujoco

from mjgait.ocp import Solution
from mjgait.studies import walking as job_mod


def test_cold_start_goes_through_the_coarse_mesh(tmp_path, monkeypatch):
    monkeypatch.setattr(job_mod, "COARSE_INTERVALS", 4)
    out = tmp_path / "walk"
    job = job_mod.WalkingJob(out=out, n_intervals=6, substeps=4, max_iter=3, print_every=0, nthread=2)
    log = io.StringIO()
    sol, summary = job_mod.predict(job, stream=log)
    text = log.getvalue()
    assert "stage 1/3" in text and "stage 2/3" in text and "stage 3/3" in text
    assert summary["coarse_stage"]["n_intervals"] == 4
    assert summary["coarse_stage"]["iterations"] <= 3
    assert sol.n_intervals == 6 and sol.iterations <= 3
    # three iterations cannot converge a walking problem: it must be reported as such
    assert summary["success"] is False and sol.success is False
    saved = json.loads((out / "summary.json").read_text())
    assert saved["guess"].endswith("refined") and saved["success"] is False
    assert saved["environment"]["mujoco"] == mujoco.__version__  # what the result ran under
    assert Solution.load(out / "solution.npz").U.shape[0] == 6


def test_coarse_mesh_is_skipped_when_the_request_is_not_finer(tmp_path, monkeypatch):
    monkeypatch.setattr(job_mod, "COARSE_INTERVALS", 8)
    job = job_mod.WalkingJob(out=tmp_path / "walk", n_intervals=4, substeps=4, max_iter=2, print_every=0,
                             nthread=2)
    log = io.StringIO()
    _, summary = job_mod.predict(job, stream=log)
    assert "stage 2/2" in log.getvalue() and "coarse_stage" not in summary
