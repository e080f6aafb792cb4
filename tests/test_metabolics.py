"""Umberger et al. (2003) metabolic model: limits, smoothing, MuJoCo mapping, OpenSim cross-check."""

from __future__ import annotations

import copy
import dataclasses
import itertools

import mujoco
import numpy as np
import pytest

from mjgait.errors import ConfigError
from mjgait.metabolics import (
    EXACT,
    FAST_TWITCH_FRACTION,
    METABOLIC_MODELS,
    MetabolicsOptions,
    MuscleCurves,
    basal_rate,
    fast_twitch_fractions,
    metabolic_energy,
    mujoco_fiber_state,
    mujoco_muscle_rates,
    total_rate,
    umberger2003,
)
from mjgait.metrics import cost_of_transport
from mjgait.model import GAIT_MUSCLES, MUSCLE_GROUPS

L0, MASS, FT = 0.1, 0.5, 0.6  # m, kg, fast-twitch fraction of a test muscle
H_AM = 128 * FT + 25  # W/kg, maintenance heat at full activation


def rate(u, a, lt, v, force=0.0, fiso=1.0, options=EXACT, mass=MASS, ft=FT):
    return umberger2003(u, a, lt, v, force, fiso, L0, mass, ft, options)


# --------------------------------------------------------------------------- limits
def test_isometric_at_optimal_length_is_activation_maintenance_only():
    r = rate(0.5, 0.5, 1.0, 0.0, force=1500.0)
    expected = MASS * 1.5 * 0.5**0.6 * H_AM
    assert r.shortening == 0.0 and r.work == 0.0
    assert r.activation_maintenance == pytest.approx(expected, rel=1e-12)
    assert r.total == pytest.approx(expected, rel=1e-12)


def test_excitation_activation_mix():
    rising = rate(0.8, 0.2, 1.0, 0.0)  # u > a: A = u
    falling = rate(0.2, 0.8, 1.0, 0.0)  # u <= a: A = (u + a)/2
    assert rising.total == pytest.approx(MASS * 1.5 * 0.8**0.6 * H_AM)
    assert falling.total == pytest.approx(MASS * 1.5 * 0.5**0.6 * H_AM)


def test_length_dependence_on_descending_limb():
    r = rate(1.0, 1.0, 1.3, 0.0, fiso=0.5)
    assert r.activation_maintenance == pytest.approx(MASS * 1.5 * H_AM * (0.4 + 0.6 * 0.5))
    # ascending limb: no length dependence even with F_iso < 1
    assert rate(1.0, 1.0, 0.8, 0.0, fiso=0.5).activation_maintenance == pytest.approx(MASS * 1.5 * H_AM)


def test_zero_excitation_and_activation():
    off = EXACT.__class__(smooth=False, heat_floor=None)
    assert rate(0.0, 0.0, 1.0, -0.2, options=off).total == 0.0
    assert rate(0.0, 0.0, 1.0, 0.0, options=dataclasses.replace(off, smooth=True)).total == pytest.approx(0.0, abs=1e-12)
    # with the 2003 floor an inactive muscle costs 1 W/kg
    assert rate(0.0, 0.0, 1.0, 0.0).total == pytest.approx(MASS * 1.0)
    assert rate(0.0, 0.0, 1.0, 0.0, options=MetabolicsOptions()).total == pytest.approx(MASS * 1.0, rel=1e-4)


def test_shortening_increases_the_rate():
    speeds = -np.linspace(0.0, 0.8, 9)  # m/s, shortening (v~ up to 8 L0/s, beyond the slow cap)
    r = rate(0.6, 0.6, 1.0, speeds, force=800.0)
    assert np.all(np.diff(r.total) > 0)
    assert np.all(np.diff(r.shortening) > 0)
    vt = 2.0  # L0/s, below the slow-twitch cap
    sl = rate(0.6, 0.6, 1.0, -vt * L0).shortening
    opts = EXACT
    expected = MASS * 1.5 * 0.36 * (opts.alpha_slow * vt * (1 - FT) + opts.alpha_fast * vt * FT)
    assert sl == pytest.approx(expected)


def test_slow_twitch_cap():
    vt = 6.0  # L0/s > vmax_ST = 4 L0/s
    capped = rate(1.0, 1.0, 1.0, -vt * L0).shortening
    uncapped = rate(1.0, 1.0, 1.0, -vt * L0, options=dataclasses.replace(EXACT, slow_twitch_cap=None)).shortening
    assert capped == pytest.approx(MASS * 1.5 * (100.0 * (1 - FT) + EXACT.alpha_fast * vt * FT))
    assert uncapped > capped


def test_eccentric_contraction():
    v, force = 0.15, 2000.0  # lengthening at 1.5 L0/s
    r = rate(0.5, 0.5, 1.0, v, force=force)
    assert r.shortening == pytest.approx(MASS * 1.5 * 0.5 * 4.0 * EXACT.alpha_slow * v / L0)
    assert r.work == pytest.approx(-force * v)  # negative work is counted (2003)
    assert r.total == pytest.approx(r.heat + r.work)
    assert r.total < 0  # the 2003 model allows a net negative rate
    clamped = rate(0.5, 0.5, 1.0, v, force=force, options=dataclasses.replace(EXACT, forbid_negative_total=True))
    assert clamped.total == 0.0
    u2010 = dataclasses.replace(EXACT, include_negative_work=False, lengthening_coefficient=0.3)
    r2010 = rate(0.5, 0.5, 1.0, v, force=force, options=u2010)
    assert r2010.work == 0.0
    assert r2010.total == pytest.approx(0.3 / 4.0 * r.shortening + r.activation_maintenance)


def test_units_and_mass_scaling():
    one = rate(0.7, 0.4, 1.1, -0.2, force=900.0, fiso=0.95)
    two = rate(0.7, 0.4, 1.1, -0.2, force=900.0, fiso=0.95, mass=2 * MASS)
    assert two.heat == pytest.approx(2 * one.heat)  # heat is W/kg times mass
    assert two.work == pytest.approx(one.work)
    assert one.work == pytest.approx(900.0 * 0.2)  # W = N * m/s


def test_broadcasting_over_samples_and_muscles():
    n = len(GAIT_MUSCLES)
    ft = fast_twitch_fractions(GAIT_MUSCLES)
    u = np.linspace(0, 1, 5 * n).reshape(5, n)
    r = umberger2003(u, u[::-1], 1.0, -0.1, 100.0, 1.0, np.full(n, L0), np.full(n, MASS), ft)
    assert r.total.shape == r.work.shape == r.activation_maintenance.shape == (5, n)


# --------------------------------------------------------------------------- smoothing
def test_smooth_matches_exact_away_from_switches():
    rng = np.random.default_rng(0)
    n = 4000
    u = rng.uniform(0.1, 1.0, n)
    a = np.clip(u + rng.choice([-1, 1], n) * rng.uniform(0.05, 0.5, n), 0.1, 1.0)
    lt = 1.0 + rng.choice([-1, 1], n) * rng.uniform(0.05, 0.4, n)
    v = L0 * rng.choice([-1, 1], n) * rng.uniform(0.1, 3.0, n)
    fiso = np.where(lt > 1, rng.uniform(0.3, 1.0, n), rng.uniform(0.3, 1.0, n))
    force = rng.uniform(0.0, 3000.0, n)
    keep = np.abs(u - a) > 0.05
    args = (u[keep], a[keep], lt[keep], v[keep], force[keep], fiso[keep])
    exact = rate(*args)
    smooth = rate(*args, options=MetabolicsOptions())
    assert np.all(exact.heat > 2.0)  # away from the 1 W/kg floor
    np.testing.assert_allclose(smooth.heat, exact.heat, rtol=1e-3)
    np.testing.assert_allclose(smooth.total, exact.total, rtol=1e-3, atol=1e-3 * np.abs(exact.work).max())


_X_FLOOR = (1.0 / (1.5 * H_AM)) ** (1 / 0.6)  # u = a where the exact heat reaches 1 W/kg
SWITCHES = {  # name: (rate as a function of x, x at the exact model's switch, difference step)
    "velocity": (lambda x, o: rate(0.5, 0.5, 1.0, x * L0, force=500.0, options=o).total, 0.0, 1e-6),
    "length": (lambda x, o: rate(0.5, 0.5, 1.0 + x, 0.0, fiso=1.0 - 2.0 * x, options=o).total, 0.0, 1e-6),
    "activation": (lambda x, o: rate(0.5 + x, 0.5, 1.0, 0.0, options=o).total, 0.0, 1e-6),
    # the floor is met at A ~ 2e-4, where the heat rises steeply: a finer step
    "floor": (lambda x, o: rate(x, x, 1.0, 0.0, options=o).total, _X_FLOOR, 1e-9),
}


@pytest.mark.parametrize("which", list(SWITCHES))
def test_smooth_version_is_differentiable_at_the_switches(which):
    f, x0, h = SWITCHES[which]

    def one_sided(options):
        return (f(x0 + h, options) - f(x0, options)) / h, (f(x0, options) - f(x0 - h, options)) / h

    right, left = one_sided(MetabolicsOptions())
    assert right == pytest.approx(left, rel=1e-3, abs=1e-3)
    right, left = one_sided(EXACT)
    assert abs(right - left) > 1e-2 * max(abs(right), abs(left))  # the exact model has a kink


def test_smooth_power_is_finite_at_zero_activation():
    o = dataclasses.replace(MetabolicsOptions(), heat_floor=None)
    h = 1e-8
    slope = (rate(h, h, 1.0, 0.0, options=o).total - rate(0.0, 0.0, 1.0, 0.0, options=o).total) / h
    assert np.isfinite(slope) and slope == pytest.approx(MASS * 1.5 * H_AM * o.power_width**-0.4, rel=1e-3)


def test_bad_inputs_raise_config_error():
    with pytest.raises(ConfigError):
        rate(0.5, 0.5, 1.0, 0.0, ft=1.5)
    with pytest.raises(ConfigError):
        rate(0.5, 0.5, 1.0, 0.0, mass=0.0)
    with pytest.raises(ConfigError):
        rate(np.zeros(3), np.zeros(4), 1.0, 0.0)
    with pytest.raises(ConfigError):
        MetabolicsOptions(velocity_width=0.0)
    with pytest.raises(ConfigError):
        fast_twitch_fractions(["ham_r", "tfl_r"])


# --------------------------------------------------------------------------- tables, totals
def test_fast_twitch_fractions_cover_the_gait_model():
    assert set(FAST_TWITCH_FRACTION) == set(MUSCLE_GROUPS)
    ft = fast_twitch_fractions(GAIT_MUSCLES)
    assert np.all((ft > 0) & (ft < 1))
    np.testing.assert_array_equal(ft[:9], ft[9:])  # left = right
    assert FAST_TWITCH_FRACTION["sol"] == pytest.approx(0.197)
    assert FAST_TWITCH_FRACTION["dor"] == pytest.approx(0.30)
    assert FAST_TWITCH_FRACTION["sol"] < FAST_TWITCH_FRACTION["gas"] < FAST_TWITCH_FRACTION["rf"]


def test_basal_total_and_cost_of_transport():
    assert basal_rate(76.8) == pytest.approx(92.16)
    per_muscle = np.full((11, 18), 10.0)  # W
    assert total_rate(per_muscle, basal=5.0) == pytest.approx(np.full(11, 185.0))
    t = np.linspace(0.0, 0.5, 11)
    assert metabolic_energy(t, per_muscle) == pytest.approx(180.0 * 0.5)
    cot = cost_of_transport(metabolic_energy(t, per_muscle), 76.8, 0.65)
    assert cot == pytest.approx(90.0 / (0.65 * 76.8))
    gross = cost_of_transport(metabolic_energy(t, per_muscle, basal=basal_rate(76.8)), 76.8, 0.65)
    assert gross - cot == pytest.approx(1.2 * 0.5 / 0.65)
    with pytest.raises(ConfigError):
        cost_of_transport(metabolic_energy(t, per_muscle), 76.8, 0.0)
    with pytest.raises(ConfigError):
        metabolic_energy(t[::-1], per_muscle)


# --------------------------------------------------------------------------- MuJoCo mapping
def test_mujoco_curves_match_mujoco():
    x = np.linspace(0.3, 1.9, 321)
    curves = MuscleCurves()
    prm = np.array([0.75, 1.05, 1000.0, 200.0, 0.5, 1.6, 10.0, 1.3, 1.2])
    lr = np.array([0.2 + 0.75 * 0.1, 0.2 + 1.05 * 0.1])  # L0 = 0.1, LTS = 0.2
    for xi, fl, fp in zip(x, curves.active_force_length(x), curves.passive_force(x), strict=True):
        length = 0.2 + xi * 0.1
        assert -mujoco.mju_muscleGain(length, 0.0, lr, 1.0, prm) / 1000.0 == pytest.approx(fl, abs=1e-12)
        assert -mujoco.mju_muscleBias(length, lr, 1.0, prm) / 1000.0 == pytest.approx(fp, abs=1e-12)


def test_mujoco_muscle_rates(gait):
    mj = gait.mj
    data = mujoco.MjData(mj)
    rng = np.random.default_rng(1)
    ids = gait.muscle_ids
    params = gait.muscle_params
    curves = MuscleCurves.from_model(gait)
    rows = []
    for _ in range(4):
        mujoco.mj_resetData(mj, data)
        data.qpos[:] = mj.qpos0 + rng.uniform(-0.3, 0.3, mj.nq) * (np.arange(mj.nq) > 2)
        data.qvel[:] = rng.uniform(-2.0, 2.0, mj.nv)
        data.act[:] = rng.uniform(0.0, 1.0, mj.na)
        data.ctrl[:] = rng.uniform(0.0, 1.0, mj.nu)
        mujoco.mj_forward(mj, data)
        rows.append([data.actuator_length[ids].copy(), data.actuator_velocity[ids].copy(),
                     data.actuator_force[ids].copy(), data.ctrl[ids].copy(),
                     data.act[mj.actuator_actadr[ids]].copy()])
        # contractile force = -gain * act, as MuJoCo computes it
        lt, _ = mujoco_fiber_state(rows[-1][0], rows[-1][1], params)
        f_ce = np.array([-mujoco.mju_muscleGain(data.actuator_length[i], data.actuator_velocity[i],
                                                mj.actuator_lengthrange[i], mj.actuator_acc0[i],
                                                mj.actuator_gainprm[i, :9]) for i in ids]) * data.act[ids]
        f_pass = params.max_isometric_force * curves.passive_force(lt)
        np.testing.assert_allclose(-data.actuator_force[ids] - f_pass, f_ce, rtol=1e-9, atol=1e-9)
        # MuJoCo's own normalised length equals (l - LTS)/L0
        gain = mj.actuator_gainprm[ids]
        lr = mj.actuator_lengthrange[ids]
        np.testing.assert_allclose(gain[:, 0] + (data.actuator_length[ids] - lr[:, 0]) / params.optimal_fiber_length,
                                   lt, rtol=1e-12)
    length, vel, force, ctrl, act = (np.array(c) for c in zip(*rows, strict=True))
    r = mujoco_muscle_rates(length, vel, force, ctrl, act, params, curves=curves, options=EXACT)
    assert r.total.shape == (4, len(ids))
    lt = (length - params.tendon_slack_length) / params.optimal_fiber_length
    f_ce = -force - params.max_isometric_force * curves.passive_force(lt)
    ref = umberger2003(ctrl, act, lt, vel, f_ce, curves.active_force_length(lt), params.optimal_fiber_length,
                       params.mass, fast_twitch_fractions(params.names), EXACT)
    np.testing.assert_allclose(r.total, ref.total, rtol=1e-12)
    with pytest.raises(ConfigError):
        mujoco_muscle_rates(length[:, :5], vel, force, ctrl, act, params)


# --------------------------------------------------------------------------- OpenSim
def _opensim_single_muscle(osim, f0, l0, lts, slow_ratio, mass, body_mass, *, negative_work, forbid_negative,
                           recruitment=False):
    """A slider body pulled by one rigid-tendon muscle, with an Umberger probe on it."""
    model = osim.Model()
    model.setGravity(osim.Vec3(0))
    body = osim.Body("b", body_mass, osim.Vec3(0), osim.Inertia(1))
    model.addBody(body)
    joint = osim.SliderJoint("slider", model.getGround(), body)
    joint.updCoordinate().setName("x")
    model.addJoint(joint)
    muscle = osim.DeGrooteFregly2016Muscle()
    muscle.setName("m")
    muscle.set_max_isometric_force(f0)
    muscle.set_optimal_fiber_length(l0)
    muscle.set_tendon_slack_length(lts)
    muscle.set_pennation_angle_at_optimal(0.0)
    muscle.set_ignore_tendon_compliance(True)
    muscle.set_max_contraction_velocity(10.0)
    muscle.set_fiber_damping(0.0)
    muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(muscle)
    probe = osim.Umberger2010MuscleMetabolicsProbe(True, True, True, True)
    probe.setName("umberger")
    model.addProbe(probe)
    probe.addMuscle("m", slow_ratio, mass)
    probe.set_use_Bhargava_recruitment_model(recruitment)
    probe.set_include_negative_mechanical_work(negative_work)
    probe.set_forbid_negative_total_power(forbid_negative)
    probe.set_enforce_minimum_heat_rate_per_muscle(True)
    probe.set_aerobic_factor(1.5)
    probe.set_basal_coefficient(1.2)
    probe.set_basal_exponent(1.0)
    probe.set_report_total_metabolics_only(False)
    state = model.initSystem()
    return model, probe, state


def _probe_grid(model, state, probe, grid, lts, l0):
    """The probe's outputs and the muscle's inputs (u, a, l~, v, F_CE, F_PE, f_L) at every
    (excitation, activation, l~, v~ in L0/s) of ``grid`` on the slider model."""
    coord = model.getCoordinateSet().get("x")
    muscle = model.getMuscles().get("m")
    outputs, inputs = [], []
    for u, a, lt, vt in grid:
        coord.setValue(state, lts + lt * l0)
        coord.setSpeedValue(state, vt * l0)
        muscle.setActivation(state, a)
        model.realizeVelocity(state)
        controls = model.updControls(state)
        controls.set(0, u)
        model.setControls(state, controls)
        model.realizeDynamics(state)
        out = probe.computeProbeInputs(state)
        outputs.append([out.get(i) for i in range(out.size())])
        inputs.append((muscle.getControl(state), muscle.getActivation(state), muscle.getNormalizedFiberLength(state),
                       muscle.getFiberVelocity(state), muscle.getActiveFiberForce(state),
                       muscle.getPassiveFiberForce(state), muscle.getActiveForceLengthMultiplier(state)))
    return np.array(outputs), np.array(inputs).T


@pytest.mark.parametrize("variant", ["2003", "2003_nonneg", "2010_work", "uchida2016", "umberger2010"])
def test_cross_check_opensim_umberger_probe(variant):
    """The named models of METABOLIC_MODELS ('uchida2016': the probe at OpenSim 4.6's
    defaults, fibre recruitment included) and two switch settings, against OpenSim's probe."""
    osim = pytest.importorskip("opensim", reason="opensim is not installed (dev extra)")
    osim.Logger.setLevelString("error")
    f0, l0, lts, ft, mass, body_mass = 3000.0, 0.08, 0.25, 0.45, 0.4, 76.8
    if variant in METABOLIC_MODELS:
        options = METABOLIC_MODELS[variant]
        negative_work, forbid_negative = options.include_negative_work, options.forbid_negative_total
    else:
        negative_work = variant != "2010_work"
        forbid_negative = variant == "2003_nonneg"
        options = dataclasses.replace(EXACT, forbid_negative_total=forbid_negative,
                                      include_negative_work=negative_work,
                                      lengthening_coefficient=4.0 if negative_work else 0.3)
    model, probe, state = _opensim_single_muscle(osim, f0, l0, lts, 1.0 - ft, mass, body_mass,
                                                 negative_work=negative_work, forbid_negative=forbid_negative,
                                                 recruitment=options.bhargava_recruitment)
    if variant == "uchida2016":  # the probe's own defaults, not our settings of them
        fresh = osim.Umberger2010MuscleMetabolicsProbe()
        assert (fresh.get_use_Bhargava_recruitment_model(), fresh.get_include_negative_mechanical_work(),
                fresh.get_forbid_negative_total_power(), fresh.get_enforce_minimum_heat_rate_per_muscle(),
                fresh.get_aerobic_factor()) == (True, True, True, True, 1.5)
    grid = itertools.product([0.0, 1e-4, 0.3, 0.9],  # excitation (1e-4: heat below the 1 W/kg floor)
                             [1e-4, 0.3, 0.9],  # activation
                             [0.8, 1.0, 1.15],  # normalised fibre length
                             [-6.0, -1.5, 0.0, 2.0])  # fibre velocity, L0/s (-6: slow-twitch cap)
    outputs, (u, a, lt, v, f_ce, _, fiso) = _probe_grid(model, state, probe, grid, lts, l0)
    basal, theirs = outputs[:, 1], outputs[:, 2]
    ours = umberger2003(u, a, lt, v, f_ce, fiso, l0, mass, ft, options).total
    np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(basal, basal_rate(body_mass), rtol=1e-12)
    theirs = np.array(theirs)
    # the grid exercises the floor, the slow-twitch cap and the eccentric branch
    heat = umberger2003(u, a, lt, v, f_ce, fiso, l0, mass, ft, dataclasses.replace(options, heat_floor=None)).heat
    assert np.any(heat < mass * 1.0) and np.any(heat > mass * 1.0)
    assert np.any(-v / l0 * options.alpha_slow > 100.0)
    if forbid_negative:
        assert np.any(theirs == 0.0)
    elif negative_work:
        assert np.any(theirs < 0.0)
    # smooth version stays close where no switch is nearby
    far = (np.abs(u - a) > 0.05) & (np.abs(lt - 1.0) > 0.05) & (np.abs(v) > 0.05 * l0) & (np.minimum(u, a) > 0.1)
    smooth = umberger2003(u, a, lt, v, f_ce, fiso, l0, mass, ft, dataclasses.replace(options, smooth=True)).total
    np.testing.assert_allclose(smooth[far], theirs[far], rtol=2e-3, atol=1e-2)


def test_energy_budget_balances_the_muscles_power_over_the_default_gait():
    """Issue 30: the budget's parts are consistent with what MuJoCo's step did.  Over the
    half cycle (mirror-periodic: the elastic energy of all muscles returns) the power the
    muscle-tendon units deliver to the skeleton, sum of actuator force x velocity, is the
    contractile elements' power less the fibre dampers'; the joint damping is what MuJoCo's
    qfrc_damper takes out at the same states."""
    from mjgait.costs import make_cost
    from mjgait.measures import energy_budget, metabolic_cost
    from mjgait.model import load_gait
    from mjgait.ocp import solve
    from mjgait.starts import library_start
    from mjgait.variants import GAIT_VARIANTS
    from mjgait.walking import walking_problem
    from mjgait.weights import resolve_weights

    model = load_gait(edits=GAIT_VARIANTS["compliant"])
    guess, _ = library_start(model, "compliant", 25)
    weights, _ = resolve_weights("J11", "compliant", None)
    prob = walking_problem(model, make_cost("J11", weights), speed=1.3, n_intervals=25)
    sol = solve(prob, guess, warm=True, print_every=0, options={"max_iter": 0})
    b = energy_budget(sol, model)
    cols = {c: i for i, c in enumerate(sol.columns)}
    frc = sol.samples[:, [cols[f"frc_{m}"] for m in model.muscle_names]]
    vel = sol.samples[:, [cols[f"vel_{m}"] for m in model.muscle_names]]
    to_skeleton = float(np.mean(np.sum(frc * vel, axis=1)))
    inside = b["fibre_positive_power_w"] + b["fibre_negative_power_w"] - b["fibre_damper_w"]
    assert b["fibre_positive_power_w"] > 20 and b["fibre_damper_w"] > 1 and b["fibre_negative_power_w"] < 0
    assert abs(to_skeleton - inside) < 0.05 * b["fibre_positive_power_w"], (to_skeleton, inside, b)
    from mjgait.limits import limit_mask

    springs_only = copy.deepcopy(model.mj)  # the limits' springs alone: their dampers off
    limits = np.flatnonzero(limit_mask(model.mj))
    springs_only.actuator_gainprm[limits, 5] = 0.0
    data, data_springs = mujoco.MjData(model.mj), mujoco.MjData(springs_only)
    q = [cols[f"q:{n}"] for n in model.joint_names]
    v = [cols[f"v:{n}"] for n in model.joint_names]
    dissipated, in_limits = [], []
    for row in sol.samples:
        for d in (data, data_springs):
            d.qpos[:] = 0.0
            d.qvel[:] = 0.0
            for n, iq, iv in zip(model.joint_names, q, v, strict=True):
                j = model.mj.joint(n).id
                d.qpos[model.mj.jnt_qposadr[j]] = row[iq]
                d.qvel[model.mj.jnt_dofadr[j]] = row[iv]
        mujoco.mj_forward(model.mj, data)
        mujoco.mj_forward(springs_only, data_springs)
        dissipated.append(-float(data.qfrc_damper @ data.qvel))
        speed = data.qvel[model.mj.jnt_dofadr[model.mj.actuator_trnid[limits, 0]]]
        in_limits.append(-float((data.actuator_force[limits] - data_springs.actuator_force[limits]) @ speed))
    assert b["joint_damping_w"] == pytest.approx(np.mean(dissipated), rel=1e-9)
    assert b["joint_damping_w"] > 1
    # what the limits' dampers dissipate, as MuJoCo's own actuator forces say (the library gait's
    # terminal swing ends on the knee's extension limit)
    assert b["joint_limit_damper_w"] == pytest.approx(np.mean(in_limits), rel=1e-6)
    assert b["joint_limit_damper_w"] > 1
    # the metabolic rate of the summary is the budget's, by the named model, the others beside it
    cot = metabolic_cost(sol, model)
    assert cot["metabolic_rate_w"] == pytest.approx(b["metabolic_w"], rel=1e-12)
    assert b["metabolics"] == cot["metabolics"] == "bhargava2004" and set(b["metabolic_w_by_model"]) == set(
        METABOLIC_MODELS)
    by = b["metabolic_w_by_model"]
    assert by["bhargava2004"] == b["metabolic_w"]
    # Bhargava 2004 cheaper than Umberger 2003 at walking's low activations (A^0.6 against sin/cos
    # recruitment); Umberger 2010 counts no negative work and less lengthening heat than 2003
    assert 0.3 * by["umberger2003"] < by["bhargava2004"] < by["umberger2003"]
    assert by["umberger2010"] != by["umberger2003"] and by["uchida2016"] != by["umberger2003"]
    seed = metabolic_cost(sol, model, metabolics="umberger2003")
    assert seed["metabolic_rate_w"] == pytest.approx(by["umberger2003"], rel=1e-12)
    assert seed["cost_of_transport_gross_j_per_m_kg_by_model"] == cot["cost_of_transport_gross_j_per_m_kg_by_model"]
    assert cot["cost_of_transport_gross_j_per_m_kg"] < seed["cost_of_transport_gross_j_per_m_kg"]


@pytest.mark.parametrize("force_dependent, negative_work, forbid_negative",
                         [(False, False, False), (True, False, False), (True, True, False), (True, True, True)])
def test_cross_check_opensim_bhargava_probe(force_dependent, negative_work, forbid_negative):
    """Issue 30: Bhargava et al. (2004) against OpenSim's Bhargava2004MuscleMetabolicsProbe
    on one rigid-tendon muscle over a grid of excitation, activation, length and velocity."""
    osim = pytest.importorskip("opensim", reason="opensim is not installed (dev extra)")
    from mjgait.metabolics import Bhargava2004Options, bhargava2004

    osim.Logger.setLevelString("error")
    f0, l0, lts, ft, mass, body_mass = 3000.0, 0.08, 0.25, 0.45, 0.4, 76.8
    model, _, state = _opensim_single_muscle(osim, f0, l0, lts, 1.0 - ft, mass, body_mass,
                                             negative_work=False, forbid_negative=False)
    probe = osim.Bhargava2004MuscleMetabolicsProbe(True, True, True, True, True)
    probe.setName("bhargava")
    model.addProbe(probe)
    probe.addMuscle("m", 1.0 - ft, 40.0, 133.0, 74.0, 111.0, mass)
    probe.set_use_force_dependent_shortening_prop_constant(force_dependent)
    probe.set_include_negative_mechanical_work(negative_work)
    probe.set_forbid_negative_total_power(forbid_negative)
    probe.set_enforce_minimum_heat_rate_per_muscle(True)
    probe.set_basal_rate_on(False)
    probe.set_report_total_metabolics_only(True)
    state = model.initSystem()
    grid = itertools.product([0.0, 0.01, 0.3, 0.9], [1e-3, 0.3, 0.9], [0.6, 1.0, 1.3, 1.8], [-6.0, -1.5, 0.0, 2.0])
    outputs, (u, a, lt, v, f_ce, f_pe, fl) = _probe_grid(model, state, probe, grid, lts, l0)
    theirs = outputs[:, 0]
    options = Bhargava2004Options(force_dependent_shortening=force_dependent, include_negative_work=negative_work,
                                  forbid_negative_total=forbid_negative)
    ours = bhargava2004(u, a, lt, v, f_ce, f_pe, fl, f0, mass, ft, options)
    np.testing.assert_allclose(ours.total, theirs, rtol=1e-9, atol=1e-9)
    # the grid reaches the heat floor, both velocity branches and each part of the length curve
    assert np.any(ours.activation_maintenance + ours.shortening < mass) and np.any(v > 0) and np.any(v < 0)
    assert np.any(f_pe > 0) and {0.6, 1.3, 1.8} <= set(np.round(lt, 6))
    # the smooth version (cost terms) stays close where no switch or kink is near
    smooth = bhargava2004(u, a, lt, v, f_ce, f_pe, fl, f0, mass, ft, dataclasses.replace(options, smooth=True))
    far = (np.abs(v) > 0.05 * l0) & np.all([np.abs(lt - k) > 0.05 for k in (0.5, 1.0, 1.5)], axis=0)
    heat = ours.activation_maintenance + ours.shortening
    clamp = 5 * options.rate_width * mass  # five softplus widths from the floor and the non-negative clamp
    far &= (np.abs(heat - mass) > clamp) & (np.abs(ours.total) > clamp)
    assert far.sum() > 20
    np.testing.assert_allclose(smooth.total[far], ours.total[far], rtol=1e-3, atol=1e-3)
