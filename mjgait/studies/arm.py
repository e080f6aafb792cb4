"""Chapter 6: an arm lifting a 1 kg object with an elbow exoskeleton, two optimal control problems.

Both problems run 0.5 s on 50 shooting intervals (seed §6.2.4), start at rest in a fixed
posture and bound muscle excitations to [0.01, 1] (Thelen's minimum activation) and the
device control to [-1, 1] (ideal torque: torque / 5 N m; DC motor: voltage / nominal).

* **tracking** (Eq. 6.5): J = (1/m) sum_i int a_i^2 dt + (1/C) sum_k int e_k^2 dt, with
  e_k the shoulder and elbow angle errors in rad (C = 2).  The seed's target motion is
  "created synthetically" and not given; here it is a minimum-jerk lift (see
  :func:`target_motion`), at rest at both ends: elbow 10 -> 120 deg while the upper arm
  swings back, shoulder 0 -> -40 deg, so the object comes up close to the body and the
  elbow carries the load (the seed: "mainly movements of the elbow"; its ideal device
  runs at its 5 N m limit).  A curl with the shoulder held at 0 deg was tried first: the
  object forward of the shoulder then needs BIClong (arm26's only strong shoulder flexor
  there) at ~45 % whatever the device, the device ends up braking BIClong's elbow
  flexion instead of lifting, and every motor size gives the same activation.  Eq. 6.5
  as printed (unit weights, rad) tracks to ~9 deg RMS only; the angle term is weighted
  by TRACKING_WEIGHT = 100, which gives the seed's reported accuracy (RMS < 0.5 deg with
  a device, < 1 deg without).
* **predictive** (Eq. 6.6): J = sum_i int a_i^2 dt; initial posture and zero initial
  velocity, final posture fixed (the target motion's end posture); the path is free.  The
  seed leaves the final velocity free ("without constraints on the motion path or final
  joint velocities"); ``zero_final_velocity=True`` adds it as an option.

Node 0 fixes joint angles and speeds (and a zero motor current: the motor is off before
the movement; its electrical time constant L/R is 0.5-0.9 ms); muscle activations start
wherever the optimiser puts them (the arm may hold its posture at t = 0).  A small
device-control regulariser (``DEVICE_REGULARISATION`` * int u^2 dt; 0.2-1.4 % of the
optimal cost in the study) removes the non-uniqueness of an unpenalised device where it
does not affect the muscles (e.g. while they sit at their minimum excitation).

IPOPT: tracking uses the Gauss-Newton Hessian of the cost residuals (the cost is
residual-dominated; converges in tens of iterations), predictive uses L-BFGS (there the
dynamics' curvature, which the Gauss-Newton model leaves out, matters); a solve that
does not converge is retried once with the other (see :func:`solve_arm`).

Device quantities are read back from MuJoCo by replaying every signal sample (state and
its interval's control, ``mj_forward``): the device torque at the joint is
``actuator_force * gear`` (for the DC motor G K i), the motor's output torque
additionally loses the reflected rotor inertia and friction (seed Eq. 6.3, at the joint:
G K i - J_m G^2 qacc - b G^2 qvel); voltage = ctrl * V_n, current = act / V_n, rotor speed
= G * elbow speed.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from .. import config
from ..arm import (
    ARM_JOINTS,
    DEFAULT_MOTOR,
    DEVICE,
    ELBOW,
    DCMotor,
    arm_edits,
    get_motor,
    load_arm,
)
from ..costs import AngleTracking, CostTerm, DeviceControl, SquaredActivation, WeightedCost
from ..errors import ConfigError
from ..io import ResultFolder, atomic_write_text, write_json
from ..model import Model
from ..ocp import Guess, MultipleShooting, Problem, Solution, default_state_scale, solve
from ..ocp import substeps_for as ocp_substeps_for
from ..ocp.solver import ARM_OPTIONS as ARM_SOLVER_OPTIONS

TASKS = ("tracking", "predictive")
DURATION = 0.5  # s, the chapter's movement time
N_INTERVALS = 50  # the seed's 50 nodes
MAX_TIMESTEP = 0.002  # s, physics step (the model's own timestep)
MIN_EXCITATION = 0.01  # Thelen 2003 minimum activation, as the seed's OpenSim muscles
START_DEG = {"r_shoulder_elev": 0.0, "r_elbow_flex": 10.0}  # upper arm vertical, elbow nearly straight
END_DEG = {"r_shoulder_elev": -40.0, "r_elbow_flex": 120.0}  # object lifted close to the body
TRACKING_WEIGHT = 100.0  # on Eq. 6.5's angle term: gives the seed's < 0.5-1 deg RMS (1 gives ~9 deg)
MAX_SPEED = 20.0  # rad/s, joint-speed bound (never active: the seed's peak is ~10 rad/s)
DEVICE_REGULARISATION = 1e-5  # weight of int u_device^2 dt: removes an unpenalised device's null space

TASK_OPTIONS: dict[str, dict[str, object]] = {
    "tracking": {"hessian_approximation": "exact"},  # = the transcription's Gauss-Newton model
    "predictive": {"hessian_approximation": "limited-memory"},
}
HESSIAN_LABEL = {"exact": "gauss-newton", "limited-memory": "l-bfgs"}
FIRST_ATTEMPT_MAX_ITER = 600  # iteration cap of the first Hessian when a fallback follows


# ---------------------------------------------------------------- the problems
def min_jerk(t: np.ndarray, start: float, end: float, duration: float = DURATION) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-jerk position and velocity from ``start`` to ``end`` (rest at both ends)."""
    s = np.clip(np.asarray(t, float) / duration, 0.0, 1.0)
    pos = start + (end - start) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    vel = (end - start) / duration * (30 * s**2 - 60 * s**3 + 30 * s**4)
    return pos, vel


def target_motion(t: np.ndarray, start_deg: dict[str, float] | None = None,
                  end_deg: dict[str, float] | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The synthetic lift tracked in Eq. 6.5: minimum jerk from ``start_deg`` to
    ``end_deg`` (default START_DEG, END_DEG) in DURATION.  Returns joint -> (angle, speed)
    in rad and rad/s.  An assumption: the seed says only that its target was created
    synthetically."""
    a, b = start_deg or START_DEG, end_deg or END_DEG
    return {j: min_jerk(t, math.radians(a[j]), math.radians(b[j])) for j in ARM_JOINTS}


def substeps_for(n_intervals: int) -> int:
    """Physics steps per interval so that the step is at most ``MAX_TIMESTEP``."""
    return ocp_substeps_for(n_intervals, round(DURATION / MAX_TIMESTEP))


@dataclass
class ArmCase:
    """One chapter-6 case: device, motor (DCM only) and task, validated by :meth:`check`."""

    device: str = "na"
    motor: str | DCMotor | None = None
    task: str = "tracking"
    n_intervals: int = N_INTERVALS
    rotor_inertia: bool = True  # False: the DCM motor with J_m = 0 (seed Fig. 6.8)
    zero_final_velocity: bool = False  # predictive only; the seed leaves it free
    device_regularisation: float = DEVICE_REGULARISATION
    tracking_weight: float = TRACKING_WEIGHT
    start_deg: dict[str, float] = field(default_factory=lambda: dict(START_DEG))
    end_deg: dict[str, float] = field(default_factory=lambda: dict(END_DEG))

    def check(self) -> None:
        """Raise ConfigError for an unknown device, motor or task, or bad settings."""
        if not isinstance(self.task, str) or self.task not in TASKS:
            raise ConfigError(f"unknown task {self.task!r}; choose one of {', '.join(TASKS)}")
        arm_edits(self.device, self.motor)  # names the unknown device or motor
        config.integer("--intervals", self.n_intervals, minimum=5, maximum=2000)
        if not self.rotor_inertia and self.device != "dcm":
            raise ConfigError("rotor inertia applies to device 'dcm' only")
        if self.zero_final_velocity and self.task != "predictive":
            raise ConfigError("a zero final velocity applies to the predictive task only")
        if not (math.isfinite(self.device_regularisation) and self.device_regularisation >= 0):
            raise ConfigError(f"device regularisation must be >= 0, got {self.device_regularisation!r}")
        if not (math.isfinite(self.tracking_weight) and self.tracking_weight > 0):
            raise ConfigError(f"tracking weight must be > 0, got {self.tracking_weight!r}")
        for label, pose in (("start", self.start_deg), ("end", self.end_deg)):
            if set(pose) != set(ARM_JOINTS) or not all(math.isfinite(float(v)) for v in pose.values()):
                raise ConfigError(f"{label} posture needs finite angles (deg) for exactly {', '.join(ARM_JOINTS)}")

    @property
    def dc_motor(self) -> DCMotor | None:
        """The motor of a DCM case (default 30 W), with J_m = 0 if so asked."""
        if self.device != "dcm":
            return None
        m = get_motor(DEFAULT_MOTOR if self.motor is None else self.motor)
        return m if self.rotor_inertia else dataclasses.replace(m, rotor_inertia=0.0)

    @property
    def motor_label(self) -> str | None:
        if self.device != "dcm":
            return None
        return self.motor if isinstance(self.motor, str) else (DEFAULT_MOTOR if self.motor is None else "custom")

    @property
    def label(self) -> str:
        """'NA', 'IT', 'ITM' or 'DCM-30W' (+ ' J_m=0')."""
        if self.device != "dcm":
            return self.device.upper()
        return f"DCM-{self.motor_label}" + ("" if self.rotor_inertia else " J_m=0")

    def model(self) -> Model:
        """The compiled arm of this case (a Table 6.1 motor by name where possible)."""
        return load_arm(self.device, self.motor if self.rotor_inertia else self.dc_motor)


def _bounds(model: Model, motor: DCMotor | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State bounds (joint ranges, +-MAX_SPEED, activations [0, 1], current +-4 stall) and scale."""
    lo, hi = np.empty(model.nx), np.empty(model.nx)
    scale = default_state_scale(model)
    for j, name in enumerate(model.joint_names):
        qi, vi = model.qpos_index(name), model.state_index("qvel", name)
        lo[qi], hi[qi] = model.mj.jnt_range[j]
        lo[vi], hi[vi] = -MAX_SPEED, MAX_SPEED
    for name in model.muscle_names:
        i = model.state_index("act", name)
        lo[i], hi[i] = 0.0, 1.0
    if motor is not None:  # state = V_n * i; stall current V_n / R
        i = model.state_index("act", DEVICE)
        stall = motor.nominal_voltage**2 / motor.resistance
        lo[i], hi[i], scale[i] = -4.0 * stall, 4.0 * stall, stall
    return lo, hi, scale


def arm_problem(case: ArmCase, model: Model, *, nthread: int | None = None
                ) -> tuple[MultipleShooting, dict[str, np.ndarray]]:
    """The transcribed problem of a case and its tracking targets (empty for predictive)."""
    case.check()
    N = case.n_intervals
    S = substeps_for(N)
    K = N * S
    motor = case.dc_motor
    t = np.arange(K) * DURATION / K
    lo, hi, sx = _bounds(model, motor)
    x0_lo, x0_hi = lo.copy(), hi.copy()
    for j in ARM_JOINTS:
        qi, vi = model.qpos_index(j), model.state_index("qvel", j)
        x0_lo[qi] = x0_hi[qi] = math.radians(case.start_deg[j])
        x0_lo[vi] = x0_hi[vi] = 0.0
    if motor is not None:  # motor off before the movement (L/R < 1 ms: no lag worth the name)
        i = model.state_index("act", DEVICE)
        x0_lo[i] = x0_hi[i] = 0.0
    m = len(model.muscle_names)
    targets: dict[str, np.ndarray] = {}
    if case.task == "tracking":
        targets = {f"q:{j}": q for j, (q, _) in target_motion(t, case.start_deg, case.end_deg).items()}
        terms: list[tuple[float, CostTerm]] = [(1.0, SquaredActivation(scale=1.0 / m)),
                                               (case.tracking_weight, AngleTracking(targets))]
    else:
        terms = [(1.0, SquaredActivation(scale=1.0))]
    dev = model.actuator_names.index(DEVICE) if DEVICE in model.actuator_names else None
    if dev is not None and case.device_regularisation > 0:
        terms.append((1.0, DeviceControl(index=dev, scale=case.device_regularisation)))
    ulo = model.mj.actuator_ctrlrange[:, 0].copy()
    uhi = model.mj.actuator_ctrlrange[:, 1].copy()
    ulo[model.muscle_ids] = MIN_EXCITATION
    prob = Problem(model=model, n_intervals=N, substeps=S, cost=WeightedCost(terms), x_lower=lo, x_upper=hi,
                   u_lower=ulo, u_upper=uhi, T_bounds=(DURATION, DURATION), x_scale=sx,
                   u_scale=np.full(model.nu, 0.5), T_scale=DURATION, name=f"{case.task} {case.label}")
    prob.bound_nodes("first", x0_lo, x0_hi)
    if case.task == "predictive":  # the lift ends at the target posture
        xN_lo, xN_hi = lo.copy(), hi.copy()
        for j in ARM_JOINTS:
            qi = model.qpos_index(j)
            xN_lo[qi] = xN_hi[qi] = math.radians(case.end_deg[j])
            if case.zero_final_velocity:
                vi = model.state_index("qvel", j)
                xN_lo[vi] = xN_hi[vi] = 0.0
        prob.bound_nodes("last", xN_lo, xN_hi)
    return MultipleShooting(prob, nthread=nthread), targets


def initial_guess(model: Model, n_intervals: int, activation: float = 0.05,
                  start_deg: dict[str, float] | None = None, end_deg: dict[str, float] | None = None) -> Guess:
    """The target motion at the nodes, constant activations, device off."""
    t = np.linspace(0.0, DURATION, n_intervals + 1)
    X = np.zeros((n_intervals + 1, model.nx))
    for j, (q, v) in target_motion(t, start_deg, end_deg).items():
        X[:, model.qpos_index(j)] = q
        X[:, model.state_index("qvel", j)] = v
    for name in model.muscle_names:
        X[:, model.state_index("act", name)] = activation
    U = np.zeros((n_intervals, model.nu))
    U[:, model.muscle_ids] = activation
    return Guess(X=X, U=U, T=DURATION)


# ---------------------------------------------------------------- reading the solution back
def replay_signals(model: Model, sol: Solution, motor: DCMotor | None = None) -> dict[str, np.ndarray]:
    """Device and joint quantities at every signal sample, computed by MuJoCo.

    Each sample's state and its interval's control go through ``mj_forward``; SI units.
    Keys: t, q:<joint>, v:<joint>, a:<muscle>; with a device ctrl, device_torque
    (actuator_force * gear at the elbow); with a DC motor also voltage, current,
    rotor_speed (motor side), output_torque (Eq. 6.3 at the joint) and
    rotor_inertia_torque (J_m G^2 qacc, the part the rotor's inertia takes).
    MuJoCo's dcmotor acts with the current at the end of the step (``actearly``), so the
    torque of sample k is G K i(t_k + dt) while ``current`` is i(t_k), the state.
    """
    mj = copy.copy(model.mj)  # own timestep, the caller's model untouched
    mj.opt.timestep = sol.dt
    d = mujoco.MjData(mj)
    K, S = sol.samples.shape[0], sol.substeps
    cols = {c: i for i, c in enumerate(sol.columns)}
    out: dict[str, np.ndarray] = {"t": sol.times}
    for j in ARM_JOINTS:
        out[f"q:{j}"] = sol.samples[:, cols[f"q:{j}"]].copy()
        out[f"v:{j}"] = sol.samples[:, cols[f"v:{j}"]].copy()
    for name in model.muscle_names:
        out[f"a:{name}"] = sol.samples[:, cols[f"a:{name}"]].copy()
    if DEVICE not in model.actuator_names:
        return out
    dev = model.actuator_id(DEVICE)
    gear = float(mj.actuator_gear[dev, 0])
    elbow = model.dof_index(ELBOW)
    torque, qacc = np.empty(K), np.empty(K)
    for k in range(K):
        model.set_state(d, sol.samples[k, :model.nx])
        d.ctrl[:] = sol.U[k // S]
        mujoco.mj_forward(mj, d)
        torque[k] = d.actuator_force[dev] * gear
        qacc[k] = d.qacc[elbow]
    ctrl = sol.U[np.arange(K) // S, dev]
    out["ctrl"] = ctrl
    out["device_torque"] = torque
    if motor is not None:
        w = out[f"v:{ELBOW}"]
        out["voltage"] = np.asarray(motor.voltage(ctrl))
        out["current"] = np.asarray(motor.current(sol.samples[:, cols[f"a:{DEVICE}"]]))
        out["rotor_speed"] = motor.gear_ratio * w
        out["rotor_inertia_torque"] = motor.rotor_inertia * motor.gear_ratio**2 * qacc
        out["output_torque"] = torque - out["rotor_inertia_torque"] - motor.viscous_friction * motor.gear_ratio**2 * w
    return out


def open_loop(model: Model, sol: Solution) -> np.ndarray:
    """Node states from x_0 and the controls alone (one rollout, no restarts at the nodes)."""
    mj = copy.copy(model.mj)
    mj.opt.timestep = sol.dt
    d = mujoco.MjData(mj)
    X = np.empty_like(sol.X)
    model.set_state(d, sol.X[0])
    X[0] = sol.X[0]
    for k in range(sol.n_intervals):
        d.ctrl[:] = sol.U[k]
        for _ in range(sol.substeps):
            mujoco.mj_step(mj, d)
        X[k + 1] = model.get_state(d)
    return X


def _peak(x: np.ndarray) -> float:
    return float(np.max(np.abs(x)))


def measures(case: ArmCase, model: Model, sol: Solution, signals: dict[str, np.ndarray],
             targets: dict[str, np.ndarray]) -> dict:
    """The numbers of the chapter: mean activation, tracking RMS, device peaks."""
    acts = np.stack([signals[f"a:{m}"] for m in model.muscle_names], axis=1)
    out: dict = {
        "mean_activation_pct": 100.0 * float(acts.mean()),
        "mean_activation_pct_per_muscle": {m: 100.0 * float(acts[:, i].mean())
                                           for i, m in enumerate(model.muscle_names)},
        "peak_activation_pct": 100.0 * float(acts.max()),
    }
    if targets:
        errs = {c[2:]: signals[c] - ref for c, ref in targets.items()}
        out["tracking_rms_deg"] = math.degrees(math.sqrt(np.mean([np.mean(e**2) for e in errs.values()])))
        out["tracking_rms_deg_per_joint"] = {j: math.degrees(math.sqrt(np.mean(e**2))) for j, e in errs.items()}
        out["tracking_max_error_deg"] = math.degrees(max(_peak(e) for e in errs.values()))
    out["final_angles_deg"] = {j: math.degrees(float(sol.X[-1, model.qpos_index(j)])) for j in ARM_JOINTS}
    out["final_speeds_deg_s"] = {j: math.degrees(float(sol.X[-1, model.state_index("qvel", j)]))
                                 for j in ARM_JOINTS}
    out["range_of_motion_deg"] = {j: math.degrees(float(np.ptp(np.append(signals[f"q:{j}"], sol.X[-1, i]))))
                                  for j, i in ((j, model.qpos_index(j)) for j in ARM_JOINTS)}
    out["peak_speed_deg_s"] = {j: math.degrees(_peak(signals[f"v:{j}"])) for j in ARM_JOINTS}
    if "device_torque" in signals:
        tau = signals["device_torque"]
        out["peak_device_torque_nm"] = _peak(tau)
        out["mean_abs_device_torque_nm"] = float(np.mean(np.abs(tau)))
        out["peak_device_control"] = _peak(signals["ctrl"])
    if "voltage" in signals:
        tau_out = signals["output_torque"]
        out["peak_output_torque_nm"] = _peak(tau_out)
        out["peak_voltage_v"] = _peak(signals["voltage"])
        out["peak_current_a"] = _peak(signals["current"])
        out["peak_rotor_speed_rad_s"] = _peak(signals["rotor_speed"])
        out["peak_rotor_speed_rpm"] = _peak(signals["rotor_speed"]) * 60.0 / (2.0 * math.pi)
        # with vs without the rotor's inertia on the same motion (J_m = 0 in Eq. 6.3)
        out["rotor_inertia_torque_pct"] = 100.0 * _peak(signals["rotor_inertia_torque"]) / max(_peak(tau_out), 1e-12)
    return out


# ---------------------------------------------------------------- files and figures
def write_signals_csv(path: Path, model: Model, signals: dict[str, np.ndarray],
                      targets: dict[str, np.ndarray]) -> Path:
    """Time series at the signal samples; angles in degrees (unit in the column name)."""
    cols: dict[str, np.ndarray] = {"time_s": signals["t"]}
    for j in ARM_JOINTS:
        cols[f"{j}_deg"] = np.degrees(signals[f"q:{j}"])
        if f"q:{j}" in targets:
            cols[f"{j}_target_deg"] = np.degrees(targets[f"q:{j}"])
        cols[f"{j}_speed_deg_s"] = np.degrees(signals[f"v:{j}"])
    for m in model.muscle_names:
        cols[f"act_{m}"] = signals[f"a:{m}"]
    for key, name in (("ctrl", "device_control"), ("device_torque", "device_torque_nm"),
                      ("output_torque", "output_torque_nm"), ("voltage", "voltage_v"), ("current", "current_a"),
                      ("rotor_speed", "rotor_speed_rad_s"), ("rotor_inertia_torque", "rotor_inertia_torque_nm")):
        if key in signals:
            cols[name] = signals[key]
    names = list(cols)
    lines = [",".join(names)]
    lines += [",".join(f"{cols[c][k]:.8g}" for c in names) for k in range(len(signals["t"]))]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def read_signals_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of a ``signals.csv`` as arrays."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    head, data = rows[0], np.array(rows[1:], dtype=float)
    return {h: data[:, i] for i, h in enumerate(head)}


def _save_figure(plt, fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def arm_figures(out: Path, case: ArmCase, model: Model, signals: dict[str, np.ndarray],
                targets: dict[str, np.ndarray], title: str) -> list[Path]:
    """kinematics.png (angles vs target, speeds), activations.png, device.png."""
    from ..viz import figures  # noqa: PLC0415  (selects the Agg backend)

    plt = figures.plt

    t = signals["t"]
    paths = []
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for c, j in enumerate(ARM_JOINTS):
        ax = axes[0, c]
        ax.plot(t, np.degrees(signals[f"q:{j}"]), label="simulation")
        if f"q:{j}" in targets:
            ax.plot(t, np.degrees(targets[f"q:{j}"]), "k--", lw=1, label="target")
        elif case.task == "predictive":
            ax.plot([t[0], DURATION], [case.start_deg[j], case.end_deg[j]], "ko", label="imposed")
        ax.set_title(f"{j} (deg)", fontsize=10)
        ax.legend(fontsize=8)
        axes[1, c].plot(t, np.degrees(signals[f"v:{j}"]))
        axes[1, c].set_title(f"{j} speed (deg/s)", fontsize=10)
        axes[1, c].set_xlabel("time (s)")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    paths.append(_save_figure(plt, fig, out / "kinematics.png"))

    fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True, sharey=True)
    for ax, m in zip(axes.flat, model.muscle_names):
        ax.plot(t, signals[f"a:{m}"])
        ax.set_title(m, fontsize=10)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(f"{title}: muscle activations", fontsize=11)
    fig.tight_layout()
    paths.append(_save_figure(plt, fig, out / "activations.png"))

    if "ctrl" in signals:
        panels = [("ctrl", "device control (-)"), ("device_torque", "device torque at elbow (N m)")]
        if "voltage" in signals:
            panels += [("voltage", "voltage (V)"), ("rotor_speed", "rotor speed (rad/s)"),
                       ("current", "current (A)")]
        fig, axes = plt.subplots(1, len(panels), figsize=(3.3 * len(panels), 3.3), squeeze=False)
        for ax, (key, label) in zip(axes[0], panels):
            ax.plot(t, signals[key], label="G K i" if key == "device_torque" and "voltage" in signals else None)
            if key == "device_torque" and "output_torque" in signals:
                ax.plot(t, signals["output_torque"], "--", label="output (Eq. 6.3)")
                ax.legend(fontsize=7)
            ax.set_title(label, fontsize=10)
            ax.set_xlabel("time (s)")
            ax.grid(alpha=0.3)
        fig.suptitle(f"{title}: device", fontsize=11)
        fig.tight_layout()
        paths.append(_save_figure(plt, fig, out / "device.png"))
    return paths


# ---------------------------------------------------------------- the job
@dataclass
class ArmResult:
    """What a solved case leaves behind besides its files."""

    case: ArmCase
    model: Model
    solution: Solution
    signals: dict[str, np.ndarray]
    targets: dict[str, np.ndarray]
    summary: dict


def solve_arm(case: ArmCase, *, guess: Guess | None = None, options: dict | None = None,
              nthread: int | None = None, print_every: int = 0, stream=None, fallback: bool = True,
              callback=None) -> ArmResult:
    """Build and solve one case; nothing is written (``callback``: an IPOPT iteration
    callback, e.g. a Rerun logger).

    The task's Hessian (TASK_OPTIONS) is tried first (at most FIRST_ATTEMPT_MAX_ITER
    iterations); if that solve does not converge and ``fallback`` is on, the other one is
    tried from the same guess (Gauss-Newton fails on
    the unassisted tracking case, where L-BFGS converges; L-BFGS crawls on the assisted
    ones).  Every attempt is listed in the summary's ``attempts``; the reported solution
    is the first that converged, else the last.  An explicit ``hessian_approximation`` in
    ``options`` disables the fallback.
    """
    case.check()
    model = case.model()
    ms, targets = arm_problem(case, model, nthread=nthread)
    if guess is None:
        guess = initial_guess(model, case.n_intervals, start_deg=case.start_deg, end_deg=case.end_deg)
    elif guess.X.shape != (case.n_intervals + 1, model.nx) or guess.U.shape != (case.n_intervals, model.nu):
        guess = adapt_guess(guess, model, case.n_intervals)
    options = dict(options or {})
    hessians = [TASK_OPTIONS[case.task]["hessian_approximation"]]
    if "hessian_approximation" in options:
        hessians = [options.pop("hessian_approximation")]
    elif fallback:
        hessians.append("limited-memory" if hessians[0] == "exact" else "exact")
    attempts = []
    try:
        for n, hessian in enumerate(hessians):
            opts = {**ARM_SOLVER_OPTIONS, "hessian_approximation": hessian, **options}
            if n == 0 and len(hessians) > 1:  # converging runs need < 200 (GN) / 600 (L-BFGS) here
                opts["max_iter"] = min(int(opts["max_iter"]), FIRST_ATTEMPT_MAX_ITER)
            sol = solve(ms, guess, options=opts, print_every=print_every, stream=stream or sys.stdout,
                        callback=callback, meta={"problem": ms.problem.name, "hessian": HESSIAN_LABEL[hessian]})
            attempts.append({"hessian": HESSIAN_LABEL[hessian], "success": sol.success, "status": sol.status,
                             "iterations": sol.iterations, "wall_s": sol.wall_s, "cost": sol.cost})
            if sol.success:
                break
    finally:
        ms.close()
    signals = replay_signals(model, sol, case.dc_motor)
    summary = sol.summary()
    summary["attempts"] = attempts
    summary["iterations_total"] = sum(a["iterations"] for a in attempts)
    summary["wall_s_total_solves"] = sum(a["wall_s"] for a in attempts)
    summary.update({"device": case.device, "motor": case.motor_label, "task": case.task, "case": case.label,
                    "rotor_inertia": case.rotor_inertia, "zero_final_velocity": case.zero_final_velocity,
                    "duration_s": DURATION, "start_deg": case.start_deg, "end_deg": case.end_deg,
                    "tracking_weight": case.tracking_weight,
                    "min_excitation": MIN_EXCITATION, "device_regularisation": case.device_regularisation,
                    "model_edits": list(model.edits), "total_mass_kg": model.total_mass})
    summary.update(measures(case, model, sol, signals, targets))
    return ArmResult(case, model, sol, signals, targets, summary)


def adapt_guess(guess: Guess, model: Model, n_intervals: int) -> Guess:
    """A guess from another case of the arm: joint states and muscle activations carried
    over by label position (the first nq + nv + 6 states are common), a device column
    added or dropped; then resampled to ``n_intervals``."""
    g = guess.resampled(n_intervals) if guess.U.shape[0] != n_intervals else guess
    X = np.zeros((n_intervals + 1, model.nx))
    common = min(X.shape[1], g.X.shape[1], model.nq + model.nv + len(model.muscle_names))
    X[:, :common] = g.X[:, :common]
    U = np.zeros((n_intervals, model.nu))
    cu = min(U.shape[1], g.U.shape[1])
    U[:, :cu] = g.U[:, :cu]
    return Guess(X=X, U=U, T=DURATION)


def run_arm(device: str, motor: str | DCMotor | None, task: str, out: str | Path, *,
            n_intervals: int = N_INTERVALS, rotor_inertia: bool = True, zero_final_velocity: bool = False,
            tracking_weight: float = TRACKING_WEIGHT, guess: Guess | None = None, options: dict | None = None,
            nthread: int | None = None, print_every: int = 0, force: bool = False, stream=None,
            logger=None) -> dict:
    """Solve one chapter-6 case and write summary.json, solution.npz/.json, signals.csv and
    figures (kinematics, activations, device, convergence) into ``out``; returns the summary.

    Unknown device/motor/task names, bad settings and an ``out`` that holds a result
    (unless ``force``) raise before any solve; the files are staged and moved into place.  A solve that does not converge is written too, marked ``success: false``.
    """
    case = ArmCase(device=device, motor=motor, task=task, n_intervals=n_intervals, rotor_inertia=rotor_inertia,
                   zero_final_velocity=zero_final_velocity, tracking_weight=tracking_weight)
    case.check()
    config.threads("--threads", nthread)
    config.integer("--print-every", print_every, minimum=0)
    if options and "max_iter" in options:
        config.integer("--max-iter", options["max_iter"], minimum=0)
    folder = ResultFolder(out, force=force, what="an arm result")
    t0 = time.perf_counter()
    res = solve_arm(case, guess=guess, options=options, nthread=nthread, print_every=print_every, stream=stream,
                    callback=logger)
    if logger is not None:  # a RerunLogger: the solved lift, its curves and the IPOPT history
        logger.log_solution(res.solution, res.model)
    with folder.staging() as staged:
        _write_arm(staged, case, res, t0)
    return res.summary


def _write_arm(out: Path, case: ArmCase, res: ArmResult, t0: float) -> None:
    res.solution.meta.update({"device": case.device, "motor": case.motor_label, "task": case.task})
    res.solution.save(out / "solution.npz")
    write_signals_csv(out / "signals.csv", res.model, res.signals, res.targets)
    from ..viz.figures import convergence_figure  # noqa: PLC0415

    status = "converged" if res.solution.success else f"NOT converged ({res.solution.message[:40]})"
    arm_figures(out, case, res.model, res.signals, res.targets, f"{case.task} {case.label}: {status}")
    convergence_figure(res.solution.history, out / "convergence.png")
    res.summary["wall_total_s"] = time.perf_counter() - t0
    write_json(out / "summary.json", res.summary)


