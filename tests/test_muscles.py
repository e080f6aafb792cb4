"""The compliant-tendon muscle computed inside MuJoCo's step, and the damped joint limits."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mjgait import muscles
from mjgait.dynamics import IntervalDynamics
from mjgait.errors import ModelError
from mjgait.limits import limit_mask
from mjgait.model import load_gait, load_spec
from mjgait.variants import GAIT_MUSCLES, GAIT_VARIANTS, OSIM_MUSCLES, SLACK_CALIBRATION, compliant_tendons
from mjgait.walking import equilibrate_fibres, parametric_guess

SLIDER = """<mujoco><option timestep="0.002" integrator="implicitfast"><flag warmstart="disable"/></option>
<worldbody><site name="o" pos="0 0 0"/><body name="b" pos="0 0 0"><joint name="x" type="slide" axis="1 0 0"/>
<geom size=".02" mass="1"/><site name="i"/></body></worldbody>
<tendon><spatial name="mtu"><site site="o"/><site site="i"/></spatial></tendon>
<actuator><muscle name="m" tendon="mtu" force="{F0}" lengthrange="{lr0} {lr1}" range="0.75 1.05"
 timeconst="0.055 0.065" tausmooth="0.1"/></actuator></mujoco>"""


def slider_muscle(F0=6348.6, L0=0.044, LTS=0.2554, pennation=22.0, **options):
    """A compliant muscle between the origin and a body on a slider: l_MTU = qpos."""
    spec = mujoco.MjSpec.from_string(SLIDER.format(F0=F0, lr0=LTS + 0.75 * L0, lr1=LTS + 1.05 * L0))
    muscles.make_compliant(spec, ["m"], pennation_deg={"m": pennation}, **options)
    m = spec.compile()
    muscles.ensure_native(m)
    return m


def static_force(m, lmt, a):
    """Tendon force (N, pulling > 0) at static equilibrium of a slider muscle."""
    lt = muscles.equilibrium_fibre_lengths(m, np.array([0]), np.array([[lmt]]), np.array([[a]]))[0, 0]
    d = mujoco.MjData(m)
    d.qpos[0] = lmt
    d.act[:] = [a, lt]
    mujoco.mj_forward(m, d)
    return -d.actuator_force[0], lt


def osim_millard(F0, L0, LTS, pennation_deg):
    osim = pytest.importorskip("opensim", reason="opensim (dev extra) validates the muscle")
    model = osim.Model()
    model.setGravity(osim.Vec3(0))
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(0.1))
    model.addBody(body)
    joint = osim.SliderJoint("j", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0), osim.Vec3(0))
    model.addJoint(joint)
    mus = osim.Millard2012EquilibriumMuscle("m", F0, L0, LTS, math.radians(pennation_deg))
    mus.set_max_contraction_velocity(10.0)
    mus.set_fiber_damping(muscles.DAMPING)  # the model's (OpenSim's default is 0.1)
    mus.addNewPathPoint("o", model.getGround(), osim.Vec3(0))
    mus.addNewPathPoint("i", body, osim.Vec3(0))
    model.addForce(mus)
    state = model.initSystem()
    return model, state, mus, joint.getCoordinate()


@pytest.mark.parametrize("a", [0.01, 0.3, 1.0])  # 0.01 is OpenSim's minimum activation ("zero")
def test_static_force_matches_opensim_millard(a):
    F0, L0, LTS, pen = 6348.6, 0.044, 0.2554, 22.0
    model, state, mus, coord = osim_millard(F0, L0, LTS, pen)
    m = slider_muscle(F0, L0, LTS, pen)
    for lmt in np.linspace(LTS + 0.7 * L0, LTS + 1.5 * L0, 5):
        coord.setValue(state, lmt)
        coord.setSpeedValue(state, 0.0)
        mus.setActivation(state, a)
        model.equilibrateMuscles(state)
        model.realizeDynamics(state)
        f_osim, l_osim = mus.getTendonForce(state), mus.getNormalizedFiberLength(state)
        f, lt = static_force(m, lmt, a)
        # the same curves and equilibrium: agreement measured at 7e-9 F0 and 4e-9 L0
        assert abs(f - f_osim) <= 1e-6 * F0, (lmt, f, f_osim)
        assert abs(lt - l_osim) <= 1e-6, (lmt, lt, l_osim)


def test_fibre_velocity_matches_opensim_damped_equilibrium():
    F0, L0, LTS, pen = 4183.5, 0.063, 0.3884, 10.0
    model, state, mus, coord = osim_millard(F0, L0, LTS, pen)
    p = muscles.compliant_parameters(slider_muscle(F0, L0, LTS, pen), np.array([0]))
    from mjgait import _native

    rng = np.random.default_rng(3)
    for _ in range(8):
        a, lt, vmt = rng.uniform(0.05, 1.0), rng.uniform(0.6, 1.3), rng.uniform(-0.3, 0.3)
        lmt = L0 * math.sqrt(lt**2 - p["h"][0] ** 2) + LTS * (1.0 + rng.uniform(0.0, 0.04))
        coord.setValue(state, lmt)
        coord.setSpeedValue(state, vmt)
        mus.setActivation(state, a)
        mus.setFiberLength(state, lt * L0)
        model.realizeVelocity(state)
        v_osim = mus.getFiberVelocity(state) / (10.0 * L0)
        # dt = 0: the continuous equilibrium OpenSim solves (the step takes it at its end)
        v = _native.fibre_velocity(a, lt, lmt, vmt, L0, LTS, p["h"][0], 10.0, p["damping"][0], p["e0"][0],
                                   tuple(p["shape"][0]), 0.0)
        assert v == pytest.approx(v_osim, abs=1e-6)


def test_tendon_curve_is_opensims():
    from mjgait import _native

    strain = np.array([0.0, 0.01, 0.02, 0.0371, 0.049, 0.06])
    f = _native.curve_values(0, strain, (0.0,) * 6)[0]
    assert f[0] == pytest.approx(0.0, abs=1e-9) and f[4] == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.diff(f) > 0)  # monotonic
    assert f[3] == pytest.approx(2.0 / 3.0, abs=2e-3)  # the toe region ends at 2/3 F0
    assert f[5] == pytest.approx(1.0 + (0.06 - 0.049) * 1.375 / 0.049, rel=1e-6)  # linear beyond


def test_activation_dynamics_is_mujocos():
    from mjgait import _native

    for u, a in ((0.8, 0.3), (0.1, 0.6), (0.5, 0.5), (1.2, -0.1)):
        prm = np.array([0.055, 0.065, 0.1])
        assert _native.activation_rate(u, a, *prm) == pytest.approx(mujoco.mju_muscleDynamics(u, a, prm), rel=1e-12)


def test_transition_jacobian_matches_central_differences():
    model = load_gait(edits=GAIT_VARIANTS["compliant"])
    m = model.mj
    guess = parametric_guess(model, 10)
    x = guess.X[3]
    d = mujoco.MjData(m)
    model.set_state(d, x)
    d.ctrl[:] = 0.2
    nx = 2 * m.nv + m.na
    A = np.zeros((nx, nx))
    mujoco.mjd_transitionFD(m, d, 1e-6, True, A, None, None, None)

    def step(dx):
        d2 = mujoco.MjData(m)
        model.set_state(d2, x + dx)
        d2.ctrl[:] = 0.2
        mujoco.mj_step(m, d2)
        return model.get_state(d2)

    for i in list(model.fibre_indices[:4]) + [model.state_index("act", "sol_r"), model.qpos_index("ankle_angle_r")]:
        h = 1e-6
        e = np.zeros(model.nx)
        e[i] = h
        col = (step(e) - step(-e)) / (2 * h)
        assert np.allclose(A[:, i], col, rtol=1e-4, atol=1e-4), model.state_labels[i]


def test_rollout_is_the_same_on_one_and_two_threads():
    model = load_gait(edits=GAIT_VARIANTS["compliant"])
    guess = parametric_guess(model, 6)
    runs = []
    for threads in (1, 2):
        dyn = IntervalDynamics(model, 6, 4, nthread=threads)
        runs.append(dyn.linearize(guess.X[:-1], guess.U, guess.T))
        dyn.close()
    assert np.array_equal(runs[0].x_end, runs[1].x_end)
    assert np.array_equal(runs[0].dx_end, runs[1].dx_end)


def test_compliant_model_layout_and_parameters():
    model = load_gait(edits=GAIT_VARIANTS["compliant"])
    assert len(model.compliant_ids) == 18 and len(model.muscle_names) == 18
    assert model.nx == 11 + 11 + 36
    assert "l:sol_r" in model.state_labels and model.state_index("fibre", "sol_r") == model.state_index("act", "sol_r") + 1
    p = model.muscle_params
    i = model.muscle_names.index("gas_l")
    assert (p.max_isometric_force[i], p.optimal_fiber_length[i], p.tendon_slack_length[i]) == pytest.approx(
        GAIT_MUSCLES["gas"][:3])
    assert math.degrees(p.pennation[i]) == pytest.approx(OSIM_MUSCLES["gas"][3])
    # gait10dof18musc's values but the calibrated calf slack lengths
    assert p.tendon_slack_length[i] == pytest.approx(OSIM_MUSCLES["gas"][2] * SLACK_CALIBRATION["gas"])
    assert p.tendon_slack_length[model.muscle_names.index("vas_r")] == pytest.approx(OSIM_MUSCLES["vas"][2])
    # the mirror pairs both states of each muscle
    a, f = model.state_index("act", "gas_r"), model.state_index("fibre", "gas_r")
    mir = model.mirror.state
    assert model.state_labels[mir[a]] == "a:gas_l" and model.state_labels[mir[f]] == "l:gas_l"


def test_equilibrated_fibres_hold_still():
    """From static equilibrium with the skeleton held (no velocity), fibres barely move."""
    model = load_gait(edits=GAIT_VARIANTS["compliant"])
    x = equilibrate_fibres(model, parametric_guess(model, 4).X[:1])[0]
    x[model.nq:model.nq + model.nv] = 0.0
    d = mujoco.MjData(model.mj)
    model.set_state(d, x)
    d.ctrl[:] = x[model.activation_indices[0]]
    mujoco.mj_forward(model.mj, d)
    fib_rates = d.act_dot[model.fibre_indices - model.nq - model.nv]
    assert np.max(np.abs(fib_rates)) < 0.05  # L0/s


def test_bad_compliant_settings_fail_clearly():
    spec = load_spec("gait2d")
    with pytest.raises(ModelError, match="no muscles named"):
        muscles.make_compliant(spec, ["quadriceps"])
    with pytest.raises(ModelError, match="unknown muscle curves"):
        muscles.make_compliant(spec, ["sol"], curves="hill")
    with pytest.raises(ModelError, match="must be > 0|need vmax"):
        muscles.make_compliant(spec, ["sol"], tendon_strain=0.0)
    with pytest.raises(ModelError):
        load_gait(edits=[compliant_tendons(("sol",), parameters={"sol": (6000.0, 0.05, -0.2, 20.0)})])


def test_damped_limits_push_back_and_dissipate_only_beyond_the_range():
    model = load_gait(edits=GAIT_VARIANTS["compliant"])
    assert limit_mask(model.mj).sum() == 8 and len(model.device_ids) == 0
    i = model.actuator_id("limit_hip_flexion_r")
    lo, hi, k = model.mj.actuator_gainprm[i, 1:4]
    d = mujoco.MjData(model.mj)
    qi, vi = model.qpos_index("hip_flexion_r"), model.dof_index("hip_flexion_r")

    def moment(q, qd):
        d.qpos[:] = 0.0
        d.qpos[model.qpos_index("pelvis_ty")] = 1.0
        d.qpos[qi], d.qvel[:] = q, 0.0
        d.qvel[vi] = qd
        mujoco.mj_forward(model.mj, d)
        return d.actuator_force[i]

    assert abs(moment(0.5 * (lo + hi), 0.0)) < 1e-6 and abs(moment(0.5 * (lo + hi), 3.0)) < 1e-6
    assert moment(lo - 0.2, 0.0) == pytest.approx(k * 0.2, rel=1e-3)  # pushes back into the range
    assert moment(hi + 0.2, 0.0) == pytest.approx(-k * 0.2, rel=1e-3)
    assert moment(lo - 0.2, 1.0) < moment(lo - 0.2, 0.0)  # damping opposes the motion there


@pytest.mark.parametrize("integrator", ["RK4", "IMPLICIT"])
def test_an_integrator_the_compliant_muscle_cannot_run_under_is_refused(integrator):
    m = slider_muscle()
    m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    with pytest.raises(ModelError, match=f"Euler or implicitfast integrator; this model uses {integrator.lower()}"):
        muscles.ensure_native(m)
    from mjgait.model import Model

    with pytest.raises(ModelError, match="implicitfast"):  # a model is checked when it is built
        Model(mj=m, name="slider")


def test_compiled_muscle_code_is_cached_for_the_next_process(tmp_path, monkeypatch):
    """The ~15 s compile happens once per machine: a new process loads the cache (in a
    folder keyed by MuJoCo's struct layout, the curves and the versions)."""
    import subprocess
    import sys

    from mjgait import _native

    if _native.CACHE_DIR is None:
        pytest.skip("the compile cache is disabled here (MJGAIT_CACHE_DIR=off or no writable cache folder)")
    assert "native-" in _native.CACHE_DIR
    code = "import mjgait._native as n; print(n.CACHE_DIR, n.act_dyn.cache_hits, n.act_bias.cache_hits)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == [_native.CACHE_DIR, "1", "1"]
    monkeypatch.setenv("MJGAIT_CACHE_DIR", "off")
    assert _native._cache_dir() is None
    monkeypatch.setenv("MJGAIT_CACHE_DIR", str(tmp_path))
    assert _native._cache_dir().startswith(str(tmp_path / "native-"))
    monkeypatch.setenv("MJGAIT_CACHE_DIR", str(tmp_path / "file"))
    (tmp_path / "file").write_text("not a folder")
    assert _native._cache_dir() is None  # unwritable: compiled per process, never an unkeyed cache


def test_the_fibre_velocity_cache_returns_what_a_solve_would():
    """The cache in mjData.userdata (act_dyn) gives the same bits as solving afresh, for a
    repeated input and after an input changed, and a model without room for it solves."""
    spec = mujoco.MjSpec.from_string(SLIDER.format(F0=6348.6, lr0=0.2554 + 0.75 * 0.044, lr1=0.2554 + 1.05 * 0.044))
    muscles.make_compliant(spec, ["m"], pennation_deg={"m": 22.0})
    cached = spec.compile()
    spec.nuserdata = 0
    plain = spec.compile()
    muscles.ensure_native(cached)
    assert cached.nuserdata >= 13 and plain.nuserdata == 0
    dc, dp = mujoco.MjData(cached), mujoco.MjData(plain)
    for d in (dc, dp):
        d.act[:] = [0.4, 0.95]
        d.ctrl[:] = 0.6
    out = {}
    for name, m, d in (("cached", cached, dc), ("plain", plain, dp)):
        rows = []
        for q, v in ((0.29, 0.1), (0.29, 0.1), (0.291, -0.2), (0.29, 0.1)):
            d.qpos[0], d.qvel[0] = q, v
            mujoco.mj_forward(m, d)
            rows.append(d.act_dot.copy())
        out[name] = np.array(rows)
    np.testing.assert_array_equal(out["cached"], out["plain"])
    np.testing.assert_array_equal(out["cached"][0], out["cached"][3])
    assert out["cached"][0, 1] != out["cached"][2, 1]


def _sine_path(offset, amplitude, omega, phase=0.0):
    """x(t) = offset + amplitude sin(omega t + phase) and its rate, as OpenSim's Sine has them."""
    return (lambda t: offset + amplitude * math.sin(omega * t + phase),
            lambda t: amplitude * omega * math.cos(omega * t + phase))


@pytest.mark.parametrize("F0, L0, LTS, pen", [(6348.6, 0.044, 0.2554, 22.0),  # soleus
                                             (4183.5, 0.063, 0.3884, 10.0)])  # vastus
def test_tendon_force_in_time_matches_opensim_millard(F0, L0, LTS, pen):
    """Issue 30: a prescribed MTU length (1.5 Hz, +-15 % of the fibre's reach) and activation
    (2 Hz, 0.05-0.65) drive the muscle for 1 s in MuJoCo's step and in OpenSim's Millard
    muscle (integrated to 1e-9, activation = excitation): tendon force RMS <= 1 % F0 at 1, 2
    and 4 ms steps (measured 0.23 / 0.46 / 0.92 % on the soleus), first order in the step."""
    osim = pytest.importorskip("opensim", reason="opensim (dev extra) validates the muscle")
    osim.Logger.setLevelString("error")
    reach = L0 * math.cos(math.radians(pen))
    path = (LTS * 1.02 + reach, 0.15 * reach, 2 * math.pi * 1.5)
    excitation = (0.35, 0.3, 2 * math.pi * 2.0, 0.5)
    lmt, vmt = _sine_path(*path)
    act, _ = _sine_path(*excitation)
    model, state, mus, coord = osim_millard(F0, L0, LTS, pen)
    mus.set_fiber_damping(muscles.DAMPING)
    mus.set_ignore_activation_dynamics(True)
    coord.setPrescribedFunction(osim.Sine(path[1], path[2], 0.0, path[0]))
    coord.setDefaultIsPrescribed(True)
    controller = osim.PrescribedController()
    controller.addActuator(mus)
    controller.prescribeControlForActuator("m", osim.Sine(excitation[1], excitation[2], excitation[3], excitation[0]))
    model.addController(controller)
    state = model.initSystem()
    model.equilibrateMuscles(state)
    manager = osim.Manager(model)
    manager.setIntegratorAccuracy(1e-9)
    manager.initialize(state)
    times = np.arange(0.0, 1.0 + 1e-12, 0.004)
    theirs = []
    for t in times:
        if t > 0:
            state = manager.integrate(t)
        model.realizeDynamics(state)
        theirs.append(mus.getTendonForce(state))
    rms = []
    for dt in (0.001, 0.002, 0.004):
        m = slider_muscle(F0, L0, LTS, pen)
        m.opt.timestep = dt
        d = mujoco.MjData(m)
        d.act[:] = [act(0.0), muscles.equilibrium_fibre_lengths(m, np.array([0]), np.array([[lmt(0.0)]]),
                                                                np.array([[act(0.0)]]))[0, 0]]
        ours = []
        for k in range(int(round(1.0 / dt)) + 1):
            t = k * dt
            d.qpos[0], d.qvel[0], d.act[0] = lmt(t), vmt(t), act(t)  # the fibre length is the muscle's own
            mujoco.mj_forward(m, d)
            ours.append(-d.actuator_force[0])
            mujoco.mj_step(m, d)
        ours = np.interp(times, dt * np.arange(len(ours)), ours)
        rms.append(float(np.sqrt(np.mean((ours - np.array(theirs)) ** 2))) / F0)
    assert max(theirs) > 0.5 * F0 and min(theirs) < 0.1 * F0  # the test spans the force range
    assert all(r <= 0.01 for r in rms), rms
    assert 1.6 < rms[1] / rms[0] < 2.4 and 1.6 < rms[2] / rms[1] < 2.4, rms  # first order: the step's own error
