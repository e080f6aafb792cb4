"""The rest of the seed's cost library (J1-J13): gradients against finite differences,
known values, the named factories, and the chain through the multiple-shooting NLP."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import assert_gradient_matches_fd

from mjgait.costs import (
    COSTS,
    HAM_WEIGHT,
    MUSCLE_WEIGHT_GROUPS,
    BaseOfSupport,
    ComJerk,
    Effort,
    GrfRate,
    Metabolic,
    MuscleMeanEffort,
    Stress,
    Trajectory,
    WeightedCost,
    group_weights,
    j13,
    make_cost,
)
from mjgait.dynamics import SignalLayout
from mjgait.errors import ConfigError
from mjgait.metabolics import FAST_TWITCH_FRACTION, MetabolicsOptions
from mjgait.model import SPECIFIC_TENSION
from mjgait.walking import sample_mirror

N, S = 4, 3


@pytest.fixture(scope="module")
def traj(gait):
    """A random trajectory of the gait model's layout, with muscle quantities in range."""
    rng = np.random.default_rng(11)
    layout = SignalLayout(gait)
    K = N * S
    samples = rng.normal(0.0, 1.0, (K, len(layout)))
    samples[:, gait.nq + gait.nv:gait.nx] = rng.uniform(0.05, 0.9, (K, gait.na))
    p = gait.muscle_params
    n = len(p.names)
    cols = {k: [layout.index(f"{k}_{m}") for m in gait.muscle_names] for k in ("len", "vel", "frc")}
    # fibre lengths 0.6..1.5 L0, velocities -3..3 L0/s, forces up to 1.2 F0 (some pushing)
    samples[:, cols["len"]] = p.tendon_slack_length + rng.uniform(0.6, 1.5, (K, n)) * p.optimal_fiber_length
    samples[:, cols["vel"]] = rng.uniform(-3.0, 3.0, (K, n)) * p.optimal_fiber_length
    samples[:, cols["frc"]] = -rng.uniform(-0.05, 1.2, (K, n)) * p.max_isometric_force
    samples[:, layout.index("com_vel:0")] = rng.uniform(1.0, 1.6, K)
    X = rng.normal(size=(N + 1, gait.nx))
    tx = gait.qpos_index("pelvis_tx")
    X[0, tx], X[-1, tx] = 0.0, 0.7
    return Trajectory(model=gait, layout=layout, samples=samples, X=X, U=rng.uniform(0.01, 1, (N, gait.nu)),
                      T=0.53, substeps=S, mirror_samples=sample_mirror(layout))


def _with(traj: Trajectory, **changes) -> Trajectory:
    return dataclasses.replace(traj, **changes)


def _check_gradient(term, traj, rtol=1e-5, n_dirs=3):
    """Directional derivatives along random directions in samples, U, X and T."""
    val, g = term.value_grad(traj)
    assert val == pytest.approx(term.value(traj), rel=1e-12)
    rng = np.random.default_rng(2)
    for _ in range(n_dirs):
        ds = rng.normal(size=traj.samples.shape)
        dU = rng.normal(size=traj.U.shape)
        dX = rng.normal(size=traj.X.shape)
        dT = rng.normal()
        h = 1e-6

        def at(eps, ds=ds, dU=dU, dX=dX, dT=dT):
            return term.value(_with(traj, samples=traj.samples + eps * ds, U=traj.U + eps * dU,
                                    X=traj.X + eps * dX, T=traj.T + eps * dT))

        fd = (at(h) - at(-h)) / (2 * h)
        an = g.T * dT
        for part, d in ((g.samples, ds), (g.U, dU), (g.X, dX)):
            if part is not None:
                an += float(np.sum(part * d))
        assert an == pytest.approx(fd, rel=rtol, abs=1e-9 * max(1.0, abs(val))), term.name


WEIGHTS = group_weights((40.0, 300.0, 55.0, 43.0, 4.5, 5.5, 0.23, 88.0))


@pytest.mark.parametrize("term", [
    Stress(), Stress(muscle_weights=WEIGHTS), Stress(exponent=2.0, stress_unit=1e5, scale=0.5),
    Metabolic(), Metabolic(muscle_weights=WEIGHTS, basal=1.2), Metabolic(distance="com", scale=1e-3),
    Metabolic(options=MetabolicsOptions(include_negative_work=False, forbid_negative_total=True)),
    Metabolic(metabolics="umberger2003"), Metabolic(metabolics="uchida2016", basal=1.2),
    MuscleMeanEffort(exponent=3.0, scale=10.0),
    GrfRate(axis=2, exponent=4.0, scale=1e-9), GrfRate(axis=0, exponent=4.0, scale=1e-4),
], ids=lambda t: f"{type(t).__name__}-{t.name}")
def test_term_gradients(term, traj):
    _check_gradient(term, traj)


@pytest.mark.parametrize("name", sorted((k for k in COSTS if k[1:].isdigit()), key=lambda k: int(k[1:])))
def test_named_cost_gradients(name, traj):
    """Every named cost with its default weights, as the sum the NLP sees."""
    cost = make_cost(name)

    class Sum:
        def value_grad(self, t):
            v, _, g = cost.value_grad(t)
            return v, g

        def value(self, t):
            return cost.value(t)[0]

    term = Sum()
    term.name = name
    _check_gradient(term, traj, n_dirs=2)


# ---------------------------------------------------------------- known values
def _frc_cols(traj):
    return [traj.layout.index(f"frc_{m}") for m in traj.model.muscle_names]


def test_stress_of_a_constant_force(traj):
    p = traj.model.muscle_params
    s = traj.samples.copy()
    F = 0.4 * p.max_isometric_force
    s[:, _frc_cols(traj)] = -F  # MuJoCo: pulling force is negative
    t = _with(traj, samples=s)
    assert Stress(stress_unit=1.0).value(t) == pytest.approx(np.sum((F / p.pcsa) ** 3), rel=1e-12)
    # default unit (specific tension): F/(PCSA sigma) = F/F0 = 0.4 for every muscle
    assert Stress().value(t) == pytest.approx(len(F) * 0.4**3, rel=1e-12)
    w = np.array([WEIGHTS[m.rsplit("_", 1)[0]] for m in traj.model.muscle_names])
    assert Stress(muscle_weights=WEIGHTS).value(t) == pytest.approx(np.sum(w) * 0.4**3, rel=1e-12)
    # a pushing force (impossible for a muscle) costs nothing
    s[:, _frc_cols(traj)] = 100.0
    assert Stress().value(_with(traj, samples=s)) == 0.0
    assert SPECIFIC_TENSION == pytest.approx(60e4)


def _isometric_at_l0(traj, a=0.5):
    """Every muscle isometric at L0, activation = excitation = a (force a F0)."""
    m = traj.model
    p = m.muscle_params
    L = traj.layout
    s = traj.samples.copy()
    s[:, [L.index(f"len_{n}") for n in m.muscle_names]] = p.tendon_slack_length + p.optimal_fiber_length
    s[:, [L.index(f"vel_{n}") for n in m.muscle_names]] = 0.0
    s[:, _frc_cols(traj)] = -a * p.max_isometric_force
    s[:, [L.index(f"a:{n}") for n in m.muscle_names]] = a
    U = traj.U.copy()
    U[:, m.muscle_ids] = a
    return _with(traj, samples=s, U=U)


def test_metabolic_cot_of_isometric_trajectory(traj):
    """Isometric at L0: Edot = maintenance heat S A^0.6 (128 f_FT + 25) m per muscle (no
    shortening heat, no work; A = a since u = a), far above the 1 W/kg floor."""
    a = 0.5
    t = _isometric_at_l0(traj, a)
    m = traj.model
    p = m.muscle_params
    ft = np.array([FAST_TWITCH_FRACTION[n.rsplit("_", 1)[0]] for n in m.muscle_names])
    d = MetabolicsOptions().power_width
    a06 = a * (a * a + d * d) ** -0.2  # the smooth A^0.6 (0.002 % from 0.5^0.6)
    edot = 1.5 * a06 * (128.0 * ft + 25.0) * p.mass  # W per muscle
    M = m.total_mass
    distance = t.X[-1, m.qpos_index("pelvis_tx")] - t.X[0, m.qpos_index("pelvis_tx")]
    expected = edot.sum() * t.T / (M * distance)
    assert Metabolic(metabolics="umberger2003").value(t) == pytest.approx(expected, rel=1e-9)
    np.testing.assert_allclose(Metabolic(metabolics="umberger2003").rates(t), np.broadcast_to(edot, (t.K, len(edot))), rtol=1e-9)
    # basal rate (W/kg) adds basal * T / distance; weights weigh the muscles only
    assert Metabolic(metabolics="umberger2003", basal=1.2).value(t) == pytest.approx(expected + 1.2 * t.T / distance, rel=1e-9)
    w = np.array([WEIGHTS[n.rsplit("_", 1)[0]] for n in m.muscle_names])
    assert Metabolic(metabolics="umberger2003", muscle_weights=WEIGHTS).value(t) == pytest.approx(
        (edot @ w) * t.T / (M * distance), rel=1e-9)
    # the CoM distance: integral of the CoM velocity
    s = t.samples.copy()
    s[:, t.layout.index("com_vel:0")] = 1.3
    tc = _with(t, samples=s)
    assert Metabolic(metabolics="umberger2003", distance="com").value(tc) == pytest.approx(edot.sum() / (M * 1.3), rel=1e-9)
    # half the distance, twice the cost of transport
    X = t.X.copy()
    X[-1, m.qpos_index("pelvis_tx")] = X[0, m.qpos_index("pelvis_tx")] + distance / 2
    assert Metabolic(metabolics="umberger2003").value(_with(t, X=X)) == pytest.approx(2 * expected, rel=1e-9)


def test_metabolic_distance_floor(traj):
    """A non-advancing iterate gets a large finite cost, not a division by zero."""
    t = _isometric_at_l0(traj)
    X = t.X.copy()
    X[-1, t.model.qpos_index("pelvis_tx")] = X[0, t.model.qpos_index("pelvis_tx")] - 0.1
    v = Metabolic().value(_with(t, X=X))
    assert np.isfinite(v) and v > 100 * Metabolic().value(t)


def test_muscle_mean_effort_divides_by_muscle_count(traj):
    n = len(traj.model.muscle_names)
    assert MuscleMeanEffort(scale=10.0).value(traj) == pytest.approx(10.0 / n * Effort().value(traj), rel=1e-12)


def test_residual_models_have_the_exact_curvature(traj):
    """Stress is separable: its Gauss-Newton weights are the second derivatives."""
    term = Stress()
    res = term.residuals(traj)
    col = _frc_cols(traj)[3]
    k = 5
    h = 1e-3 * traj.model.muscle_params.max_isometric_force[3]

    def at(eps):
        s = traj.samples.copy()
        s[k, col] += eps
        return term.value(_with(traj, samples=s))

    fd2 = (at(h) - 2 * at(0.0) + at(-h)) / h**2
    j = np.flatnonzero((res.sample[:, 0] == k) & (res.col[:, 0] == col))
    assert len(j) == 1
    assert res.weight[j[0]] == pytest.approx(fd2, rel=1e-5)
    assert MuscleMeanEffort().residuals(traj).weight.sum() == pytest.approx(
        Effort().residuals(traj).weight.sum() / len(traj.model.muscle_names))


# ---------------------------------------------------------------- named costs
N_WEIGHTS = {"J1": 0, "J2": 0, "J3": 0, "J4": 1, "J4N": 1, "J5": 8, "J6": 8, "J7": 8, "J8": 2, "J9": 2, "J10": 2,
             "J11": 4, "J12": 4, "J13": 12, "J_A1": 0, "J_A2": 0, "J_A3": 0, "J_A4": 4, "J_A5": 2}


def test_every_seed_cost_is_registered():
    assert {k: len(spec.parameters) for k, spec in COSTS.items()} == N_WEIGHTS


@pytest.mark.parametrize("name", list(N_WEIGHTS))
def test_make_cost_weight_counts(name):
    nw = N_WEIGHTS[name]
    assert isinstance(make_cost(name), WeightedCost)  # defaults
    cost = make_cost(name.lower(), [2.0] * nw)
    assert isinstance(cost, WeightedCost)
    with pytest.raises(ConfigError, match=f"takes {nw} weights"):
        make_cost(name, [1.0] * (nw + 1))
    if nw:
        with pytest.raises(ConfigError, match=f"takes {nw} weights"):
            make_cost(name, [1.0] * (nw - 1))
        with pytest.raises(ConfigError, match="non-negative"):
            make_cost(name, [-1.0] + [1.0] * (nw - 1))
        with pytest.raises(ConfigError, match="finite"):
            make_cost(name, [float("nan")] * nw)


def _terms(cost):
    return [(w, type(t).__name__, t) for w, t in cost.terms]


def test_composition_and_scalings():
    j4 = make_cost("J4", [13.5]).terms[0][1]
    assert isinstance(j4, Effort) and j4.exponent == 13.5 and j4.scale == 1.0
    with pytest.raises(ConfigError, match=">= 1"):
        make_cost("J4", [0.5])
    # J5-J7: HAM fixed at 10, the others in MUSCLE_WEIGHT_GROUPS order, left = right
    w8 = [float(i + 1) for i in range(8)]
    for name, kind in (("J5", Metabolic), ("J6", Effort), ("J7", Stress)):
        (w, term), = make_cost(name, w8).terms
        assert w == 1.0 and type(term) is kind
        assert term.muscle_weights == {"ham": HAM_WEIGHT, **dict(zip(MUSCLE_WEIGHT_GROUPS, w8))}
    # J8-J10: 10/m effort plus two smoothness terms with the seed's scalings
    t8 = _terms(make_cost("J8", [3.0, 4.0]))
    assert [(w, k) for w, k, _ in t8] == [(1.0, "MuscleMeanEffort"), (3.0, "ComJerk"), (4.0, "ComJerk")]
    assert t8[0][2].scale == 10.0 and [(t.axis, t.scale) for _, _, t in t8[1:]] == [(0, 1e-6), (2, 1e-6)]
    for name, p, sz, sx in (("J9", 2.0, 1e-7, 1e-3), ("J10", 4.0, 1e-9, 1e-4)):
        t = _terms(make_cost(name, [3.0, 4.0]))
        assert [(w, k) for w, k, _ in t] == [(1.0, "MuscleMeanEffort"), (3.0, "GrfRate"), (4.0, "GrfRate")]
        assert [(g.axis, g.exponent, g.scale, g.normalise_by_weight) for _, _, g in t[1:]] == [
            (2, p, sz, True), (0, p, sx, True)]
    # J12 = J11 with 1e-3 CoT in place of the effort
    t12 = _terms(make_cost("J12", [1.0, 2.0, 3.0, 4.0]))
    assert t12[0][1] == "Metabolic" and t12[0][2].scale == 1e-3
    assert [(w, k) for w, k, _ in t12[1:]] == [(1.0, "BaseOfSupport"), (2.0, "BaseOfSupport"),
                                               (3.0, "ComJerk"), (4.0, "ComJerk")]
    # J13: w_s1..w_s4 first, then the muscle weights; effort scale 1 (HAM's 10 is the factor)
    cost = j13([1.0, 2.0, 3.0, 4.0] + w8)
    effort = cost.terms[0][1]
    assert type(effort) is Effort and effort.scale == 1.0 and effort.muscle_weights["gmax"] == 2.0
    assert [w for w, _ in cost.terms[1:]] == [1.0, 2.0, 3.0, 4.0]
    assert isinstance(cost.terms[1][1], BaseOfSupport) and isinstance(cost.terms[4][1], ComJerk)


def test_bad_term_options_and_missing_sensors(gait):
    with pytest.raises(ConfigError, match="distance"):
        Metabolic(distance="head")
    with pytest.raises(ConfigError, match="basal"):
        Metabolic(basal=-1.0)
    with pytest.raises(ConfigError, match="exponent"):
        Stress(exponent=0.5)
    Stress().check(gait)
    Metabolic(distance="com").check(gait)

    class NoSensors:
        name = "old"
        muscle_names = gait.muscle_names
        sensor_slices = {"com": slice(0, 3)}

    with pytest.raises(ConfigError, match="frc_ham_r"):
        Stress().check(NoSensors())


# ---------------------------------------------------------------- through the NLP
@pytest.mark.parametrize("name", ["J1", "J3"])
def test_shooting_gradient_matches_finite_differences(gait, name):
    """The cost gradient chained through the rollout sensitivities (samples, U, X, T).  The
    sensitivities are forward differences of each physics step (mjd_transitionFD), whose
    truncation error grows with the step and with the dynamics' curvature: on this coarse
    problem (~70 ms physics steps) it reaches ~1 % along some directions at the solver's default
    step 1e-6 and shrinks in proportion to it; the chaining is checked at 1e-7."""
    from mjgait.ocp import MultipleShooting
    from mjgait.walking import parametric_guess, walking_problem

    prob = walking_problem(gait, make_cost(name), n_intervals=4, substeps=2)
    ms = MultipleShooting(prob, nthread=2, fd_step=1e-7)
    try:
        y = ms.initial_point(parametric_guess(gait, 4, activation=0.2))
        y = y + np.random.default_rng(3).normal(0, 1e-3, y.shape)
        assert_gradient_matches_fd(ms, y)
    finally:
        ms.close()


def test_gait_model_has_the_muscle_sensors(gait):
    import mujoco

    data = mujoco.MjData(gait.mj)
    data.qpos[gait.qpos_index("pelvis_ty")] = 1.0
    data.act[:] = 0.3
    data.qvel[:] = np.random.default_rng(0).normal(size=gait.nv)
    mujoco.mj_forward(gait.mj, data)
    ids = gait.muscle_ids
    for prefix, ref in (("len", data.actuator_length), ("vel", data.actuator_velocity),
                        ("frc", data.actuator_force)):
        got = np.array([data.sensordata[gait.sensor(f"{prefix}_{m}")][0] for m in gait.muscle_names])
        np.testing.assert_array_equal(got, ref[ids])
    assert np.all(data.actuator_force[ids] < 0)  # pulling = negative
