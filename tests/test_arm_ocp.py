"""Chapter-6 optimal control problems on arm26: cost terms, a short tracking solve, replay."""

from __future__ import annotations

import copy
import json
import math

import mujoco
import numpy as np
import pytest

from mjgait.arm import DEVICE, MOTORS, load_arm
from mjgait.costs import Trajectory
from mjgait.dynamics import SignalLayout
from mjgait.errors import ConfigError
from mjgait.ocp import Solution
from mjgait.studies.arm import (
    END_DEG,
    START_DEG,
    AngleTracking,
    ArmCase,
    DeviceControl,
    SquaredActivation,
    arm_problem,
    initial_guess,
    open_loop,
    replay_signals,
    run_arm,
    solve_arm,
)

N = 20  # intervals: 25 ms each (13 physics steps of 1.9 ms)
REQUIRED = ("success", "status", "message", "iterations", "wall_s", "mean_activation_pct", "tracking_rms_deg",
            "peak_device_torque_nm")
DCM_REQUIRED = ("peak_voltage_v", "peak_rotor_speed_rad_s", "peak_current_a", "peak_output_torque_nm")


# ---------------------------------------------------------------- cost terms
def _trajectory(model, K=12, N=4, seed=0) -> Trajectory:
    rng = np.random.default_rng(seed)
    layout = SignalLayout(model)
    samples = rng.uniform(0.0, 1.0, (K, len(layout)))
    return Trajectory(model=model, layout=layout, samples=samples, X=np.zeros((N + 1, model.nx)),
                      U=rng.uniform(-1, 1, (N, model.nu)), T=0.5, substeps=K // N)


@pytest.mark.parametrize("term", [SquaredActivation(scale=0.5), DeviceControl(index=6, scale=0.3),
                                  AngleTracking({"q:r_shoulder_elev": np.linspace(0, 1, 12),
                                                 "q:r_elbow_flex": np.linspace(1, 0, 12)}, scale=2.0)])
def test_cost_gradients_and_exact_gauss_newton(term):
    """Quadratic terms: gradients match differences, and the residual model is the exact
    Hessian (0.5 * sum w r^2 reproduces the value up to the constant part)."""
    model = load_arm("it")
    traj = _trajectory(model)
    val, g = term.value_grad(traj)
    h = 1e-6
    rng = np.random.default_rng(1)
    dS, dU = rng.normal(size=traj.samples.shape), rng.normal(size=traj.U.shape)
    moved = Trajectory(model, traj.layout, traj.samples + h * dS, traj.X, traj.U + h * dU, traj.T, traj.substeps)
    back = Trajectory(model, traj.layout, traj.samples - h * dS, traj.X, traj.U - h * dU, traj.T, traj.substeps)
    fd = (term.value(moved) - term.value(back)) / (2 * h)
    an = (0.0 if g.samples is None else np.sum(g.samples * dS)) + (0.0 if g.U is None else np.sum(g.U * dU))
    assert an == pytest.approx(fd, rel=1e-6)
    # second derivative along (dS, dU) from the residuals = exact (the terms are quadratic)
    res = term.residuals(traj)
    r_dir = np.sum(res.coef * dS[res.sample, res.col], axis=1) if res.sample.shape[1] else np.zeros(len(res.weight))
    if res.u_index is not None:
        r_dir = r_dir + np.sum(res.u_coef * dU.ravel()[res.u_index], axis=1)
    curvature = float(np.sum(res.weight * r_dir**2))
    fd2 = (term.value(moved) - 2 * val + term.value(back)) / h**2
    assert curvature == pytest.approx(fd2, rel=1e-3)


def test_tracking_cost_is_eq_6_5_integral():
    """(1/C) sum_k int e_k^2 dt: a constant 0.1 rad error on both angles over 0.5 s gives 0.005."""
    model = load_arm("na")
    traj = _trajectory(model)
    targets = {f"q:{j}": traj.samples[:, traj.layout.index(f"q:{j}")] - 0.1 for j in START_DEG}
    assert AngleTracking(targets).value(traj) == pytest.approx(0.1**2 * 0.5)


# ---------------------------------------------------------------- names and settings
@pytest.mark.parametrize("device, motor, task, match", [
    ("exo", None, "tracking", "unknown device 'exo'"),
    ("dcm", "100W", "tracking", "unknown motor '100W'"),
    ("it", "30W", "tracking", "dcm' only"),
    ("it", None, "reach", "unknown task 'reach'"),
])
def test_unknown_names_raise_before_anything_is_written(tmp_path, device, motor, task, match):
    out = tmp_path / "run"
    with pytest.raises(ConfigError, match=match) as err:
        run_arm(device, motor, task, out, n_intervals=N)
    assert "\n" not in str(err.value)
    assert not out.exists()


def test_bad_settings_raise():
    with pytest.raises(ConfigError, match="rotor inertia"):
        ArmCase(device="it", rotor_inertia=False).check()
    with pytest.raises(ConfigError, match="predictive task only"):
        ArmCase(device="na", task="tracking", zero_final_velocity=True).check()
    with pytest.raises(ConfigError, match="intervals"):
        ArmCase(n_intervals=2).check()
    with pytest.raises(ConfigError, match="posture"):
        ArmCase(end_deg={"r_elbow_flex": 90.0}).check()


def test_problem_bounds_fix_the_start_and_the_predictive_end():
    model = load_arm("dcm")
    ms, targets = arm_problem(ArmCase(device="dcm", task="predictive", n_intervals=N), model)
    lo, hi = (b * ms.s for b in ms.bounds())
    x0 = slice(0, model.nx)
    xN = ms.iX[-1]
    q = [model.qpos_index(j) for j in START_DEG]
    v = [model.state_index("qvel", j) for j in START_DEG]
    np.testing.assert_allclose(lo[x0][q], np.radians(list(START_DEG.values())))
    np.testing.assert_allclose(hi[x0][q], lo[x0][q])
    np.testing.assert_allclose(lo[x0][v], 0.0)
    np.testing.assert_allclose(hi[x0][v], 0.0)
    np.testing.assert_allclose(lo[xN][q], np.radians(list(END_DEG.values())))
    np.testing.assert_allclose(hi[xN][q], lo[xN][q])
    assert np.all(hi[xN][v] > 10)  # final speeds free (seed §6.2.4)
    i = model.state_index("act", DEVICE)
    assert lo[x0][i] == hi[x0][i] == 0.0  # motor off before the movement
    ulo, uhi = lo[ms.iU[0]], hi[ms.iU[0]]
    np.testing.assert_allclose(ulo[model.muscle_ids], 0.01)
    assert (ulo[6], uhi[6]) == (-1.0, 1.0)
    assert targets == {}
    assert lo[ms.iT] == hi[ms.iT] == pytest.approx(0.5)
    ms.close()


# ---------------------------------------------------------------- a short tracking solve
@pytest.fixture(scope="module")
def tracking_it(tmp_path_factory):
    out = tmp_path_factory.mktemp("arm_it")
    summary = run_arm("it", None, "tracking", out, n_intervals=N, nthread=2)
    return out, summary


def _guess_rms_deg() -> float:
    """Tracking RMS of the initial guess's controls played open loop from x_0 (the muscles
    at 5 %, device off: the arm hardly lifts)."""
    model = load_arm("it")
    ms, targets = arm_problem(ArmCase(device="it", n_intervals=N), model)
    g = initial_guess(model, N)
    mj = copy.copy(model.mj)
    mj.opt.timestep = 0.5 / (N * ms.S)
    d = mujoco.MjData(mj)
    model.set_state(d, g.X[0])
    q = []
    for k in range(N):
        d.ctrl[:] = g.U[k]
        for _ in range(ms.S):
            q.append(d.qpos.copy())
            mujoco.mj_step(mj, d)
    q = np.array(q)
    ms.close()
    errs = [q[:, model.qpos_index(c[2:])] - ref for c, ref in targets.items()]
    return math.degrees(math.sqrt(np.mean([np.mean(e**2) for e in errs])))


def test_short_tracking_solve_converges_and_tracks(tracking_it):
    """Converged, and within the seed's accuracy: RMS < 0.5 deg with a device (§6.3.1;
    mjgait gets ~0.06 deg at 20 and at 50 intervals), from a guess whose controls miss the
    lift by tens of degrees."""
    out, s = tracking_it
    assert s["success"], s["message"]
    assert s["max_defect_scaled"] < 1e-5
    assert s["tracking_rms_deg"] < 0.5
    assert _guess_rms_deg() > 10 * s["tracking_rms_deg"]
    assert 0.0 < s["peak_device_torque_nm"] <= 5.0 + 1e-6  # the ideal torque's limit
    assert 1.0 <= s["mean_activation_pct"] <= 100.0  # excitations >= 1 %


def test_summary_and_files(tracking_it):
    out, s = tracking_it
    assert set(REQUIRED) <= set(s)
    on_disk = json.loads((out / "summary.json").read_text())
    assert set(REQUIRED) <= set(on_disk)
    assert on_disk["mean_activation_pct"] == pytest.approx(s["mean_activation_pct"])
    for name in ("solution.npz", "solution.json", "signals.csv", "kinematics.png", "activations.png",
                 "device.png", "convergence.png"):
        assert (out / name).is_file(), name


def test_open_loop_replay_reproduces_the_nodes(tracking_it):
    """x_0 and the controls alone, integrated without restarts, land on the node states."""
    out, _ = tracking_it
    sol = Solution.load(out / "solution.npz")
    model = load_arm("it")
    X = open_loop(model, sol)
    nq = model.nq
    assert np.abs(X[:, :nq] - sol.X[:, :nq]).max() < 1e-4  # rad
    assert np.abs(X[:, nq:2 * nq] - sol.X[:, nq:2 * nq]).max() < 1e-3  # rad/s
    assert np.abs(X[:, 2 * nq:] - sol.X[:, 2 * nq:]).max() < 1e-4  # activations


def test_dc_motor_quantities_from_the_replay():
    """DCM: device torque = G K i (end of step), voltage = ctrl V_n, rotor speed = G qdot, and the summary
    reports the motor's peaks."""
    res = solve_arm(ArmCase(device="dcm", motor="70W", n_intervals=N), nthread=2)
    assert res.solution.success, res.solution.message
    motor, sig = MOTORS["70W"], res.signals
    # MuJoCo's dcmotor acts with the current at the end of the step (actearly): sample k's
    # torque is G K i(t_k + dt), i.e. the next sample's current
    np.testing.assert_allclose(sig["device_torque"][:-1],
                               motor.gear_ratio * motor.torque_constant * sig["current"][1:], rtol=0, atol=1e-5)
    np.testing.assert_allclose(sig["voltage"], motor.nominal_voltage * sig["ctrl"])
    np.testing.assert_allclose(sig["rotor_speed"], motor.gear_ratio * sig["v:r_elbow_flex"])
    assert set(DCM_REQUIRED) <= set(res.summary)
    assert res.summary["peak_voltage_v"] <= motor.nominal_voltage + 1e-6
    again = replay_signals(res.model, res.solution, motor)
    np.testing.assert_array_equal(again["device_torque"], sig["device_torque"])


def test_short_predictive_solve_meets_the_end_posture():
    res = solve_arm(ArmCase(device="it", task="predictive", n_intervals=N), nthread=2)
    s = res.summary
    assert s["success"], s["message"]
    for joint, deg in END_DEG.items():
        assert s["final_angles_deg"][joint] == pytest.approx(deg, abs=1e-6)
    assert "tracking_rms_deg" not in s
    assert s["peak_device_torque_nm"] <= 5.0 + 1e-6


def test_cli_parser_runs_a_case(tmp_path):
    from mjgait.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["arm", "--device", "itm", "--task", "tracking", "--out", str(tmp_path / "cli"),
                              "--intervals", str(N), "--quiet"])
    assert args.func(args) == 0
    assert json.loads((tmp_path / "cli" / "summary.json").read_text())["success"]
