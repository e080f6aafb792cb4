"""mjgait render: a solution folder drawn by MuJoCo's offscreen renderer into a video."""

from __future__ import annotations

import numpy as np
import pytest

imageio = pytest.importorskip("imageio.v2", reason="the video extra (imageio) is not installed")

from mjgait.cli import main  # noqa: E402
from mjgait.errors import ConfigError  # noqa: E402
from mjgait.studies import walking as job_mod  # noqa: E402
from mjgait.viz.render import render_solution  # noqa: E402


def _can_render() -> str | None:
    import mujoco

    try:
        mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()
    except Exception as exc:  # no EGL/OSMesa/display
        return f"MuJoCo cannot render offscreen here: {exc}"
    return None


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    out = tmp_path_factory.mktemp("render") / "walk"
    job = job_mod.WalkingJob(out=out, n_intervals=4, substeps=4, max_iter=2, print_every=0, variant="rigid")
    job_mod.MESHES, saved = (), job_mod.MESHES
    try:
        job_mod.predict(job)
    finally:
        job_mod.MESHES = saved
    return out


def test_a_walking_solution_renders_as_a_gif_of_real_time(walk, tmp_path):
    reason = _can_render()
    if reason:
        pytest.skip(reason)
    out = render_solution(walk, tmp_path / "walk.gif", strides=1, fps=10, width=160, height=96)
    frames = imageio.mimread(out)
    from mjgait.ocp import Solution

    stride = 2 * Solution.load(walk / "solution.npz").T
    assert abs(len(frames) - stride * 10) <= 1  # real time at 10 fps
    middle = np.asarray(frames[len(frames) // 2])[..., :3].astype(float)
    assert middle.std() > 5  # a drawn scene, not a blank frame
    # the walker (light bodies) is in the central third of the picture, where the camera follows the pelvis
    h, w = middle.shape[:2]
    centre = middle[:, w // 3: 2 * w // 3].mean(axis=2)
    sides = np.concatenate([middle[:, : w // 6], middle[:, -w // 6:]], axis=1).mean(axis=2)
    assert (centre > 150).mean() > 3 * max((sides > 150).mean(), 1e-3)


def test_bad_render_requests_fail_in_one_line(walk, tmp_path, capsys):
    with pytest.raises(ConfigError, match=".mp4 or .gif"):
        render_solution(walk, tmp_path / "walk.avi")
    assert main(["render", str(tmp_path / "nothing"), "--out", str(tmp_path / "w.gif")]) == 2
    assert "solution file not found" in capsys.readouterr().err
