"""Interval integration by batched rollouts and its forward-difference sensitivities."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest

from mjgait.dynamics import IntervalDynamics, SignalLayout
from mjgait.errors import ConfigError


@pytest.fixture(scope="module")
def setup(gait):
    N, S = 3, 4
    dyn = IntervalDynamics(gait, N, S, nthread=2)
    rng = np.random.default_rng(0)
    x = np.zeros(gait.nx)
    x[gait.qpos_index("pelvis_ty")] = 0.97
    x[gait.state_index("qvel", "pelvis_tx")] = 1.3
    x[gait.nq + gait.nv:] = 0.1
    X = x + rng.normal(0, 0.01, (N, gait.nx))
    U = rng.uniform(0.05, 0.4, (N, gait.nu))
    yield gait, dyn, X, U, 0.45
    dyn.close()


def test_evaluate_equals_plain_stepping(setup):
    model, dyn, X, U, T = setup
    r = dyn.evaluate(X, U, T)
    m = copy.copy(model.mj)
    m.opt.timestep = T / (dyn.N * dyn.S)
    d = mujoco.MjData(m)
    for k in range(dyn.N):
        model.set_state(d, X[k])
        d.ctrl[:] = U[k]
        for s in range(dyn.S):
            np.testing.assert_array_equal(r.samples[k, s, :model.nx], model.get_state(d))
            mujoco.mj_step(m, d)
            np.testing.assert_array_equal(r.samples[k, s, model.nx:], d.sensordata)
        np.testing.assert_array_equal(r.x_end[k], model.get_state(d))


def test_rollouts_are_deterministic(setup):
    model, dyn, X, U, T = setup
    a, b = dyn.evaluate(X, U, T), dyn.evaluate(X, U, T)
    np.testing.assert_array_equal(a.samples, b.samples)


def test_linearization_matches_central_differences(setup):
    model, dyn, X, U, T = setup
    lin = dyn.linearize(X, U, T)
    np.testing.assert_array_equal(lin.x_end, dyn.evaluate(X, U, T).x_end)
    nx, nu = model.nx, model.nu
    h = 1e-5
    for col in (model.qpos_index("knee_angle_r"), model.state_index("qvel", "hip_flexion_l"),
                model.state_index("act", "vas_r"), nx + model.actuator_id("sol_l"), nx + nu):
        if col < nx:
            dX = np.zeros_like(X)
            dX[:, col] = h
            p, m = dyn.evaluate(X + dX, U, T), dyn.evaluate(X - dX, U, T)
        elif col < nx + nu:
            dU = np.zeros_like(U)
            dU[:, col - nx] = h
            p, m = dyn.evaluate(X, U + dU, T), dyn.evaluate(X, U - dU, T)
        else:
            p, m = dyn.evaluate(X, U, T + h), dyn.evaluate(X, U, T - h)
        cd = (p.x_end - m.x_end) / (2 * h)
        scale = np.abs(cd).max() + 1.0
        assert np.abs(lin.dx_end[:, :, col] - cd).max() <= 1e-3 * scale, col
        cs = (p.samples - m.samples) / (2 * h)
        assert np.abs(lin.dsamples[..., col] - cs).max() <= 1e-3 * (np.abs(cs).max() + 1.0), col


def test_signal_layout_names(gait):
    layout = SignalLayout(gait)
    assert layout.columns[layout.index("q:knee_angle_r")] == "q:knee_angle_r"
    assert layout.sensor("grf_l").stop - layout.sensor("grf_l").start == 3
    with pytest.raises(ConfigError):
        layout.index("q:nonexistent")


def test_bad_shapes_and_time(setup):
    model, dyn, X, U, T = setup
    with pytest.raises(ConfigError):
        dyn.evaluate(X[:-1], U, T)
    with pytest.raises(ConfigError):
        dyn.evaluate(X, U, -1.0)


def test_transition_fd_strategy_agrees_with_rollouts(setup):
    model, dyn, X, U, T = setup
    other = IntervalDynamics(model, dyn.N, dyn.S, nthread=2, sensitivity="transition_fd")
    a, b = dyn.linearize(X, U, T), other.linearize(X, U, T)
    np.testing.assert_array_equal(a.x_end, b.x_end)
    np.testing.assert_array_equal(a.samples, b.samples)
    scale = np.abs(a.dx_end).max()
    assert np.median(np.abs(a.dx_end - b.dx_end)) < 1e-6 * scale
    assert np.abs(a.dx_end - b.dx_end).max() < 1e-2 * scale
    other.close()


def test_transition_fd_threads_agree_and_results_are_not_reused(setup):
    """The threaded tFD path equals the serial one bit for bit, and a later call (which
    reuses internal scratch buffers) leaves an earlier result untouched."""
    model, dyn, X, U, T = setup
    one = IntervalDynamics(model, dyn.N, dyn.S, nthread=1, sensitivity="transition_fd")
    two = IntervalDynamics(model, dyn.N, dyn.S, nthread=2, sensitivity="transition_fd")
    a, b = one.linearize(X, U, T), two.linearize(X, U, T)
    for name in ("x_end", "samples", "dx_end", "dsamples"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    kept = copy.deepcopy(b)
    two.linearize(X + 0.01, U * 0.5, T * 1.1)
    for name in ("x_end", "samples", "dx_end", "dsamples"):
        np.testing.assert_array_equal(getattr(kept, name), getattr(b, name))
    one.close()
    two.close()
