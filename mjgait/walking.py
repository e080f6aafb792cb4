"""The walking problem on the gait model and its starts.

A symmetric problem optimises half a gait cycle from node 0 to node N; the end state is the
start state mirrored (right <-> left) with the pelvis advanced by speed * T, so the full
stride is the half cycle followed by its mirror image (``symmetric=False``: a full stride,
periodic without the mirror).  Speed is prescribed, the final time free within bounds so
the model picks its own stride frequency.  The starts: the built-in stride pattern
(:func:`parametric_guess`, tracked through the model by :func:`default_guess`), a gait
cycle of data (:func:`cycle_guess`), a half cycle made a full stride
(:func:`full_stride_guess`).  What a solution measures is :mod:`mjgait.measures`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline

from .costs import ControlChange, SwingContact, WeightedCost
from .dynamics import SignalLayout
from .errors import ConfigError, ReferenceDataError
from .metrics import GROUP_SD, SdPolicy, sd_policy
from .model import Model, swap_side
from .ocp import Guess, NodeBounds, Periodicity, Problem, default_state_scale
from .ocp import substeps_for as ocp_substeps_for
from .ocp.remesh import remap_controls
from .reference import GaitCycle, periodic_interp
from .stride import is_full_stride

DEFAULT_SPEED = 1.3  # m/s (seed ch. 2-3)
DEFAULT_T_BOUNDS = (0.35, 0.85)  # half-cycle duration, s (stride frequency 0.59..1.43 Hz)
STEPS_PER_HALF_CYCLE = 150
"""Physics steps per half gait cycle (300 per stride) whatever the mesh: ~3.7 ms at the
typical 0.55 s half cycle.  Fixing the physics resolution makes meshes differ only in
their control resolution, so terms evaluated on the samples (jerk, GRF rates) mean the
same thing on every mesh (at a fixed number of steps per interval instead, measured
with J11: CoM-jerk terms grew from 0.067 to 0.089 to 0.26 when the step went from 5.4 to
2.7 to 1.4 ms, and 25 and 50 intervals settled in different gaits)."""
STOP_BOUND_MARGIN = float(np.radians(10.0))  # rad, NLP bound beyond a range MuJoCo enforces
FIBRE_BOUNDS = (0.4, 1.8)  # normalised fibre length of compliant muscles (active curve spans 0.44..1.81)


def state_bounds(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """Wide state bounds for walking: joint ranges of the model, generous velocities.

    A joint whose range MuJoCo enforces itself (``jnt_limited``: an exoskeleton's end
    stops) is bounded :data:`STOP_BOUND_MARGIN` beyond it, so the NLP does not bound what
    the physics already stops: the constraint lets the joint a little past its range."""
    lo = np.empty(model.nx)
    hi = np.empty(model.nx)
    for j, name in enumerate(model.joint_names):
        qi = model.qpos_index(name)
        vi = model.state_index("qvel", name)
        rlo, rhi = model.mj.jnt_range[j]
        if model.mj.jnt_limited[j]:
            rlo, rhi = rlo - STOP_BOUND_MARGIN, rhi + STOP_BOUND_MARGIN
        lo[qi], hi[qi] = rlo, rhi
        lo[vi], hi[vi] = -25.0, 25.0
    tx, ty = model.qpos_index("pelvis_tx"), model.qpos_index("pelvis_ty")
    lo[tx], hi[tx] = -0.5, 5.0
    lo[ty], hi[ty] = 0.7, 1.2
    vx, vy = model.state_index("qvel", "pelvis_tx"), model.state_index("qvel", "pelvis_ty")
    lo[vx], hi[vx] = -1.0, 4.0
    lo[vy], hi[vy] = -2.0, 2.0
    act = slice(model.nq + model.nv, model.nx)
    lo[act], hi[act] = 0.0, 1.0
    fib = model.fibre_indices  # compliant muscles: fibre length / L0 within the force-length curves
    lo[fib], hi[fib] = FIBRE_BOUNDS
    return lo, hi


def state_scale(model: Model) -> np.ndarray:
    """Typical magnitudes of the walking state: the default ones with the pelvis's own."""
    s = default_state_scale(model)
    for name, q, v in (("pelvis_tx", 1.0, 1.0), ("pelvis_ty", 0.2, 0.5), ("pelvis_tilt", 0.2, 1.0)):
        s[model.qpos_index(name)] = q
        s[model.state_index("qvel", name)] = v
    return s


def sample_mirror(layout: SignalLayout) -> np.ndarray:
    """Column permutation continuing signal samples across the half-cycle boundary.

    State columns follow the model mirror; sensors swap with their _r/_l twin.  (Lateral
    components would also change sign, and fore-aft positions shift by the stride; the
    cost terms that difference samples use forces only.)
    """
    model = layout.model
    perm = np.arange(len(layout))
    perm[:model.nx] = model.mirror.state
    for name in model.sensor_slices:
        twin = swap_side(name)
        if twin != name and twin in model.sensor_slices:
            a, b = layout.sensor(name), layout.sensor(twin)
            perm[a] = np.arange(b.start, b.stop)
    return perm


def substeps_for(n_intervals: int, full_stride: bool = False) -> int:
    """Physics steps per interval: :data:`STEPS_PER_HALF_CYCLE` per half cycle (twice that
    per stride) spread over the intervals."""
    return ocp_substeps_for(n_intervals, STEPS_PER_HALF_CYCLE * (2 if full_stride else 1))


def walking_problem(model: Model, cost: WeightedCost, *, speed: float = DEFAULT_SPEED,
                    n_intervals: int = 25, substeps: int | None = None,
                    T_bounds: tuple[float, float] | None = None, regularise: float = 1e-3,
                    swing_contact: float = 10.0, symmetric: bool = True, name: str = "walking") -> Problem:
    """Walking at a prescribed average speed (pelvis_tx advances speed * T).

    ``symmetric``: half a gait cycle whose end is the mirrored start (the default);
    otherwise a full stride whose end is its start (for asymmetric models: one-sided
    devices, an amputation).  Two terms are added to ``cost``: a small control-change
    regulariser (``regularise``) and the swing-contact penalty (``swing_contact``, see
    costs.SwingContact), which is zero unless a fast-moving foot touches the floor.
    """
    if not (np.isfinite(speed) and 0.2 <= speed <= 3.0):
        raise ConfigError(f"walking speed must be within 0.2..3.0 m/s, got {speed}")
    if n_intervals < 4:
        raise ConfigError("walking needs at least 4 intervals")
    if T_bounds is None:
        T_bounds = DEFAULT_T_BOUNDS if symmetric else tuple(2.0 * t for t in DEFAULT_T_BOUNDS)
    S = substeps or substeps_for(n_intervals, full_stride=not symmetric)
    lo, hi = state_bounds(model)
    tx = model.qpos_index("pelvis_tx")
    x0_lo, x0_hi = lo.copy(), hi.copy()
    x0_lo[tx] = x0_hi[tx] = 0.0
    layout = SignalLayout(model)
    forward = [layout.index(c) for c in ("q:pelvis_tx", "com:0", "head:0", "heel_r:0", "toe_r:0",
                                          "heel_l:0", "toe_l:0")]
    if symmetric:
        perm, sample_perm, ctrl_perm = model.mirror.state, sample_mirror(layout), model.mirror.ctrl
    else:
        perm, sample_perm, ctrl_perm = np.arange(model.nx), np.arange(len(layout)), np.arange(model.nu)
    per = Periodicity(perm=perm, advance={tx: float(speed)}, sample_perm=sample_perm,
                      sample_advance={c: float(speed) for c in forward})
    terms = list(cost.terms)
    if regularise:
        terms.append((regularise, ControlChange(mirror_ctrl=ctrl_perm)))
    if swing_contact:
        terms.append((swing_contact, SwingContact()))
    ulo = np.where(np.isin(np.arange(model.nu), model.muscle_ids), 0.01, model.mj.actuator_ctrlrange[:, 0])
    uhi = model.mj.actuator_ctrlrange[:, 1].copy()
    ulo[model.limit_ids] = uhi[model.limit_ids] = 0.0  # passive limits have no control
    return Problem(model=model, n_intervals=n_intervals, substeps=S, cost=WeightedCost(terms),
                   x_lower=lo, x_upper=hi, u_lower=ulo, u_upper=uhi, T_bounds=T_bounds,
                   periodicity=per, node_bounds=[NodeBounds("first", x0_lo, x0_hi)],
                   x_scale=state_scale(model), u_scale=np.full(model.nu, 0.5), T_scale=0.5,
                   name=name)


# ---------------------------------------------------------------- built-in guess
# A typical adult walking pattern over one stride from right heel strike (percent of
# the cycle, degrees, OpenSim signs), shaped after textbook normal-gait curves.  It is
# only a starting point for the optimiser: kinematics with plausible timing.
_PATTERN = {
    "hip_flexion": [(0, 27), (15, 24), (50, -15), (57, -16), (70, 5), (85, 27), (100, 27)],
    "knee_angle": [(0, -5), (15, -20), (40, -8), (50, -15), (60, -35), (72, -62), (85, -40), (97, -5), (100, -5)],
    "ankle_angle": [(0, 2), (8, -5), (45, 12), (55, 5), (63, -17), (72, -10), (85, 0), (100, 2)],
    "mtp_angle": [(0, 0), (45, 10), (57, 30), (65, 20), (75, 0), (100, 0)],
}
# Stance of the right foot, as a fraction of the stride (the left one is shifted by half).
_STANCE = (0.0, 0.62)


def _periodic_spline(points: Sequence[tuple[float, float]]) -> CubicSpline:
    pct, deg = np.array(points, dtype=float).T
    return CubicSpline(pct / 100.0, np.radians(deg), bc_type="periodic")


AngleFunction = Callable[[str, np.ndarray], np.ndarray]


def kinematic_guess(model: Model, n_intervals: int, angles: AngleFunction, *, speed: float = DEFAULT_SPEED,
                    T: float = 0.55, stance: tuple[float, float] = _STANCE, activation: float = 0.05,
                    penetration: float = 0.003) -> Guess:
    """Half-cycle guess from joint-angle curves over the stride.

    ``angles(joint, phase)`` gives the right-side angle (rad) of 'hip_flexion',
    'knee_angle', 'ankle_angle', 'mtp_angle' at stride phases in [0, 1); the left side is
    shifted by half a stride.  The pelvis advances at ``speed``; its height puts the
    stance foot (right stance = ``stance`` fraction of the stride) on the floor.
    Activations and controls are constant.
    """
    N = n_intervals
    phase = np.linspace(0.0, 0.5, N + 1)  # fraction of the stride
    stride = 2.0 * T
    X = np.zeros((N + 1, model.nx))
    data = mujoco.MjData(model.mj)
    d_phase = 1e-4
    for joint in _PATTERN:
        for side, shift in (("r", 0.0), ("l", 0.5)):
            ph = (phase + shift) % 1.0
            X[:, model.qpos_index(f"{joint}_{side}")] = angles(joint, ph)
            rate = (angles(joint, (ph + d_phase) % 1.0) - angles(joint, (ph - d_phase) % 1.0)) / (2 * d_phase)
            X[:, model.state_index("qvel", f"{joint}_{side}")] = rate / stride
    tx, ty = model.qpos_index("pelvis_tx"), model.qpos_index("pelvis_ty")
    X[:, tx] = speed * phase * stride
    X[:, model.state_index("qvel", "pelvis_tx")] = speed
    feet = {side: [g for g in range(model.mj.ngeom) if model.mj.geom_contype[g]
                   and mujoco.mj_id2name(model.mj, mujoco.mjtObj.mjOBJ_GEOM, g).endswith("_" + side)]
            for side in ("r", "l")}
    for k in range(N + 1):
        data.qpos[:] = X[k, :model.nq]
        data.qpos[ty] = 1.0
        mujoco.mj_kinematics(model.mj, data)
        heights = []
        for side, shift in (("r", 0.0), ("l", 0.5)):
            ph = (phase[k] + shift) % 1.0
            if stance[0] <= ph <= stance[1]:  # the stance foot(s) set the pelvis height
                heights.append(min(data.geom_xpos[g][2] - model.mj.geom_size[g][0] for g in feet[side]))
        if not heights:
            heights = [min(data.geom_xpos[g][2] - model.mj.geom_size[g][0] for g in feet["r"] + feet["l"])]
        X[k, ty] = 1.0 - min(heights) - penetration
    X[:, model.state_index("qvel", "pelvis_ty")] = np.gradient(X[:, ty], T / N)
    X[:, model.activation_indices] = activation
    X = equilibrate_fibres(model, X)
    U = np.full((N, model.nu), activation)
    return Guess(X=X, U=U, T=T)


def equilibrate_fibres(model: Model, X: np.ndarray, only_missing: bool = False) -> np.ndarray:
    """States (n, nx) with the compliant muscles' fibre lengths set to static equilibrium
    at each state's posture and activation (all of them, or only the NaN ones)."""
    ids = model.compliant_ids
    X = np.array(X, dtype=float)
    if not len(ids):
        return X
    from .muscles import equilibrium_fibre_lengths  # noqa: PLC0415

    data = mujoco.MjData(model.mj)
    lmt = np.empty((X.shape[0], len(ids)))
    for k in range(X.shape[0]):
        data.qpos[:] = X[k, :model.nq]
        mujoco.mj_fwdPosition(model.mj, data)
        lmt[k] = data.actuator_length[ids]
    act = X[:, [model.state_index("act", model.actuator_names[i]) for i in ids]]
    fib = [model.state_index("fibre", model.actuator_names[i]) for i in ids]
    eq = equilibrium_fibre_lengths(model.mj, ids, lmt, np.nan_to_num(act, nan=0.05))
    X[:, fib] = np.where(np.isnan(X[:, fib]), eq, X[:, fib]) if only_missing else eq
    return X


def parametric_guess(model: Model, n_intervals: int, *, speed: float = DEFAULT_SPEED, T: float = 0.55,
                     activation: float = 0.05) -> Guess:
    """The built-in guess: the typical stride pattern of ``_PATTERN`` (needs no data)."""
    splines = {j: _periodic_spline(pts) for j, pts in _PATTERN.items()}
    return kinematic_guess(model, n_intervals, lambda j, ph: splines[j](ph), speed=speed, T=T,
                           activation=activation)


def cycle_guess(model: Model, cycle: GaitCycle, n_intervals: int, *, speed: float = DEFAULT_SPEED,
                T: float = 0.55, activation: float = 0.05) -> Guess:
    """Guess from a measured gait cycle's right-side joint angles (MTP from the pattern)."""
    mtp = _periodic_spline(_PATTERN["mtp_angle"])

    def angles(joint: str, ph: np.ndarray) -> np.ndarray:
        name = f"{joint}_r"
        if name in cycle.mean:
            return periodic_interp(cycle.pct, cycle.mean[name], ph * 100.0)
        return mtp(ph)

    grf = cycle.mean.get("grf_vertical_r")
    stance = _STANCE
    if grf is not None:
        on = np.flatnonzero(grf > 0.05 * np.max(grf))
        stance = (0.0, float(cycle.pct[on.max()] / 100.0))
    return kinematic_guess(model, n_intervals, angles, speed=speed, T=T, stance=stance, activation=activation)


# ---------------------------------------------------------------- tracking
TRACKED_ANGLES = ("hip_flexion", "knee_angle", "ankle_angle")


def tracking_targets(cycle: GaitCycle, model: Model, n_samples: int, policy: SdPolicy | str = GROUP_SD,
                     grf: bool = True, full_stride: bool = False) -> tuple[dict, dict]:
    """Track targets and weights for a half cycle (or ``full_stride``) of ``n_samples``
    samples from right heel strike: each side's variables over 0..50 % (0..100 %) of the
    cycle (the cycle's left variables, or the right ones shifted by half a cycle).
    Weights follow Eq. 2.9: 1/3 per joint angle, 1/2 per GRF component."""
    pol = sd_policy(policy)
    if not all(f"{v}_l" in cycle.mean for v in TRACKED_ANGLES):
        cycle = cycle.with_left_from_right()
    pct = (100.0 if full_stride else 50.0) * np.arange(n_samples) / n_samples
    targets, weights = {}, {}
    for side in ("r", "l"):
        for v in TRACKED_ANGLES + (("grf_vertical", "grf_foreaft") if grf else ()):
            name = f"{v}_{side}"
            if name not in cycle.mean:
                raise ReferenceDataError(f"reference '{cycle.source}' has no '{name}'")
            ref = periodic_interp(cycle.pct, cycle.mean[name], pct)
            sd = cycle.sd.get(name)
            sd = pol.apply(name, None if sd is None else periodic_interp(cycle.pct, sd, pct), n_samples)
            if v in TRACKED_ANGLES:
                targets[f"q:{name}"] = (ref, sd)
                weights[f"q:{name}"] = 1.0 / 3.0
            else:
                axis = 2 if v == "grf_vertical" else 0
                targets[f"-grf_{side}:{axis}"] = (ref, sd)
                weights[f"-grf_{side}:{axis}"] = 1.0 / 2.0
    return targets, weights


# ---------------------------------------------------------------- solve pipelines
def half_cycle_time(speed: float) -> float:
    """A typical half-cycle duration at a walking speed (cadence grows ~ speed^0.43)."""
    return 0.55 * (DEFAULT_SPEED / speed) ** 0.43


def pattern_tracking_problem(model: Model, n_intervals: int, *, speed: float = DEFAULT_SPEED,
                             substeps: int | None = None,
                             T_bounds: tuple[float, float] = DEFAULT_T_BOUNDS) -> Problem:
    """Track the built-in stride pattern's joint angles (SD 5 deg) with a small effort
    term: the first continuation step of a cold predictive solve."""
    S = substeps or substeps_for(n_intervals)
    K = n_intervals * S
    phase = 0.5 * np.arange(K) / K
    targets, weights = {}, {}
    for joint in TRACKED_ANGLES:
        sp = _periodic_spline(_PATTERN[joint])
        for side, shift in (("r", 0.0), ("l", 0.5)):
            targets[f"q:{joint}_{side}"] = (sp((phase + shift) % 1.0), np.full(K, np.radians(5.0)))
    from .costs import Effort, Track  # noqa: PLC0415 - local to keep the module header short

    cost = WeightedCost([(1.0, Effort(exponent=3.0, scale=1.0)), (1.0, Track(targets, weights=weights))])
    T0 = half_cycle_time(speed)
    return walking_problem(model, cost, speed=speed, n_intervals=n_intervals, substeps=S,
                           T_bounds=(max(T_bounds[0], 0.9 * T0), min(T_bounds[1], 1.1 * T0)),
                           name="pattern tracking")


def default_guess(model: Model, n_intervals: int, *, speed: float = DEFAULT_SPEED, substeps: int | None = None,
                  T_bounds: tuple[float, float] = DEFAULT_T_BOUNDS, nthread: int | None = None,
                  print_every: int = 0, options: dict | None = None):
    """The built-in predictive guess, computed: the stride pattern tracked through the
    model (a dynamically consistent stepping gait).  Returns that tracking Solution."""
    from .ocp import solve  # noqa: PLC0415

    prob = pattern_tracking_problem(model, n_intervals, speed=speed, substeps=substeps, T_bounds=T_bounds)
    guess = parametric_guess(model, n_intervals, speed=speed, T=half_cycle_time(speed))
    opts = {"max_iter": 400}
    opts.update(options or {})
    return solve(prob, guess, nthread=nthread, print_every=print_every, options=opts,
                 meta={"stage": "pattern tracking"})


def map_states(X: np.ndarray, source: Model | Sequence[str], target: Model) -> np.ndarray:
    """States (n, nx of the source) mapped by label onto ``target``'s layout (``source``:
    a model or its state labels): states the source lacks are 0, except compliant fibre
    lengths, which start at static equilibrium (so a rigid-tendon gait can seed a
    compliant-tendon model and back)."""
    X = np.asarray(X, dtype=float)
    labels = source.state_labels if isinstance(source, Model) else tuple(source)
    if len(labels) != X.shape[1]:
        raise ConfigError(f"{X.shape[1]} state columns but {len(labels)} labels")
    Xt = np.zeros((X.shape[0], target.nx))
    Xt[:, target.fibre_indices] = np.nan
    index = {label: i for i, label in enumerate(labels)}
    for i, label in enumerate(target.state_labels):
        if label in index:
            Xt[:, i] = X[:, index[label]]
    return equilibrate_fibres(target, Xt, only_missing=True)


def full_stride_guess(sol, source: Model, target: Model | None = None) -> Guess:
    """A full-stride guess from a half-cycle solution (or Guess): its nodes and controls
    followed by their mirror image (pelvis advanced), mapped by name onto ``target``'s
    states and actuators (e.g. a model with devices; new actuators start at control 0).
    A full-stride solution onto a model with the same states keeps its multipliers
    (:func:`mjgait.ocp.remesh.remap_controls`)."""
    target = target or source
    full = getattr(sol, "mirror_columns", None) is not None and is_full_stride(sol)
    if full:
        X, U, T = sol.X, sol.U, sol.T
    else:
        mir = source.mirror
        tx = source.qpos_index("pelvis_tx")
        second = sol.X[1:, mir.state].copy()
        second[:, tx] += sol.X[-1, tx] - sol.X[0, tx]
        X = np.concatenate([sol.X, second])
        U = np.concatenate([sol.U, sol.U[:, mir.ctrl]])
        T = 2.0 * sol.T
    Xt = map_states(X, source, target)
    Ut = np.zeros((U.shape[0], target.nu))
    columns = [source.actuator_names.index(n) if n in source.actuator_names else None for n in target.actuator_names]
    for i, j in enumerate(columns):
        Ut[:, i] = U[:, j] if j is not None else np.clip(0.0, *target.mj.actuator_ctrlrange[i])
    mult = None
    if full and getattr(sol, "multipliers", None) and source.state_labels == target.state_labels:
        # a full stride of the same states (e.g. the model before a device was added): its
        # multipliers carry over, the new actuators' 0, so that the solve starts dual-warm
        mult = remap_controls(sol.multipliers, U.shape[0], source.nx, columns)
    return Guess(X=Xt, U=Ut, T=float(T), multipliers=mult)
