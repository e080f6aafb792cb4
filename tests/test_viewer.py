"""The recording as a user first sees it, screenshotted in the real Rerun viewer."""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if shutil.which("xvfb-run") is None or shutil.which("rerun") is None:
    pytest.skip("no virtual display (apt-get install -y xvfb mesa-vulkan-drivers) or rerun viewer",
                allow_module_level=True)
imageio = pytest.importorskip("imageio.v2", reason="the video extra (imageio) reads the screenshot")


def _screenshot():
    spec = importlib.util.spec_from_file_location("screenshot_rerun", ROOT / "scripts" / "screenshot_rerun.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.screenshot


def test_walker_fills_the_model_view_and_no_panel_is_blank(tmp_path):
    from mjgait.costs import j11
    from mjgait.model import load_gait
    from mjgait.ocp import solve
    from mjgait.viz.rerun import RerunLogger
    from mjgait.walking import parametric_guess, walking_problem

    model = load_gait(edits=())
    prob = walking_problem(model, j11(), n_intervals=6, substeps=4)
    sol = solve(prob, parametric_guess(model, 6), options={"max_iter": 3}, print_every=0)
    rrd = tmp_path / "walk.rrd"
    with RerunLogger(model, name="viewer test", path=rrd) as logger:
        logger.log_solution(sol)
    png = _screenshot()(rrd, tmp_path / "shot.png", size="1600x1000")
    img = np.asarray(imageio.imread(png))[..., :3].astype(float)
    h, w = img.shape[:2]
    bright = img.mean(axis=2) > 150
    # the model view (upper left of the viewport): the light bodies and floor strip are there
    model_view = bright[int(0.08 * h): int(0.45 * h), int(0.14 * w): int(0.46 * w)]
    assert model_view.mean() > 0.03, model_view.mean()
    # every panel draws something: each quadrant of the viewport varies
    for rows, cols in (((0.08, 0.45), (0.14, 0.46)), ((0.5, 0.72), (0.14, 0.46)), ((0.08, 0.72), (0.48, 0.8))):
        part = img[int(rows[0] * h): int(rows[1] * h), int(cols[0] * w): int(cols[1] * w)]
        assert part.std() > 10, (rows, cols, part.std())
