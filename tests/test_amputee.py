"""The transtibial amputee variant (seed ch. 5): its structure and mass budget, the
prosthesis's passive moments, the socket load signals against a hand computation, the
socket cost terms' gradients, and bad input."""

from __future__ import annotations

import io

import mujoco
import numpy as np
import pytest
from conftest import assert_gradient_matches_fd

from mjgait.costs import SocketLoad, SocketOverload, Trajectory, make_cost
from mjgait.dynamics import SignalLayout
from mjgait.errors import ConfigError
from mjgait.model import load_gait
from mjgait.variants import GAIT_VARIANTS, Prosthesis, ResidualLimb, amputee_variant, transtibial_amputation

G = 9.81


@pytest.fixture(scope="module")
def amputee():
    return load_gait(edits=GAIT_VARIANTS["amputee"])


@pytest.fixture(scope="module")
def intact():
    return load_gait(edits=GAIT_VARIANTS["compliant"])


def _body(model, name):
    return mujoco.mj_name2id(model.mj, mujoco.mjtObj.mjOBJ_BODY, name)


def _subtree_mass(model, root):
    mj, r = model.mj, _body(model, root)
    total = 0.0
    for b in range(mj.nbody):
        p = b
        while p not in (0, r):
            p = mj.body_parentid[p]
        total += mj.body_mass[b] if p == r else 0.0
    return total


def test_structure(amputee):
    assert len(amputee.muscle_names) == 15
    assert not {"gas_r", "sol_r", "dor_r"} & set(amputee.muscle_names)
    assert {"gas_l", "sol_l", "dor_l"} <= set(amputee.muscle_names)
    assert amputee.nq == amputee.nv == 10
    assert "mtp_angle_r" not in amputee.joint_names and "mtp_angle_l" in amputee.joint_names
    assert {"socket_force_r", "socket_torque_r", "grf_r", "grf_l"} <= set(amputee.sensor_slices)


def test_mass_budget(amputee, intact):
    p = Prosthesis()
    below_knee = _subtree_mass(intact, "tibia_r")
    shank = intact.mj.body_mass[_body(intact, "tibia_r")]
    assert _subtree_mass(amputee, "tibia_r") == pytest.approx(
        0.5 * shank + p.socket_mass + p.pylon_mass + p.foot_mass, rel=1e-9)
    deficit = below_knee - _subtree_mass(amputee, "tibia_r")
    assert 1.5 < deficit < 2.5  # ~2 kg, as reported for transtibial users
    assert intact.total_mass - amputee.total_mass == pytest.approx(deficit, rel=1e-9)
    assert _subtree_mass(amputee, "calcn_r") == pytest.approx(p.foot_mass, rel=1e-9)
    # the prosthetic foot's moment of inertia about the ankle axis
    mj = amputee.mj
    d = mujoco.MjData(mj)
    mujoco.mj_kinematics(mj, d)
    ankle = d.xanchor[amputee.joint_id("ankle_angle_r")]
    inertia = 0.0
    for name in ("calcn_r", "toes_r"):
        b = _body(amputee, name)
        r = d.xipos[b] - ankle
        inertia += mj.body_inertia[b][1] + mj.body_mass[b] * (r[0] ** 2 + r[2] ** 2)
    assert inertia == pytest.approx(p.foot_inertia, rel=1e-6)


def test_prosthetic_ankle_moments(amputee):
    """Springs of 500 N m/rad (dorsiflexion) and 100 N m/rad (plantarflexion), end stops
    beyond +-20 deg, no muscle crossing the prosthetic ankle."""
    mj = amputee.mj
    d = mujoco.MjData(mj)
    dof = amputee.dof_index("ankle_angle_r")

    def moment(deg):
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qpos[amputee.qpos_index("ankle_angle_r")] = np.radians(deg)
        mujoco.mj_forward(mj, d)
        return d.qfrc_actuator[dof]

    assert moment(10.0) == pytest.approx(-500.0 * np.radians(10.0), rel=0.02)
    assert moment(-10.0) == pytest.approx(100.0 * np.radians(10.0), rel=0.02)
    assert moment(24.0) < -500.0 * np.radians(24.0) - 0.8 * 1000.0 * np.radians(4.0)
    muscles_at_ankle = [amputee.actuator_names[i] for i in amputee.muscle_ids
                        if abs(_moment_arm(amputee, i, dof)) > 1e-9]
    assert muscles_at_ankle == []


def test_the_figures_prosthesis_moment_is_springs_stops_and_damping(amputee):
    from mjgait.studies.amputee import prosthesis_moment

    q = np.radians([10.0, -10.0, 10.0])
    m = prosthesis_moment(amputee, q, np.array([0.0, 0.0, 0.5]))
    assert m[0] == pytest.approx(-500.0 * q[0], rel=0.02)
    assert m[1] == pytest.approx(-100.0 * q[1], rel=0.02)
    assert m[2] - m[0] == pytest.approx(-Prosthesis().damping * 0.5, rel=1e-3)  # damping 2 N m s/rad


def _moment_arm(model, actuator, dof):
    d = mujoco.MjData(model.mj)
    mujoco.mj_forward(model.mj, d)
    dense = np.zeros((model.nu, model.nv))
    mujoco.mju_sparse2dense(dense, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
    return dense[actuator, dof]


@pytest.mark.parametrize("shank_deg", [0.0, 20.0])
def test_socket_load_standing_on_the_prosthesis(amputee, shank_deg):
    """Static, all the body weight through the prosthetic foot (an upward force at the
    ankle, no contacts, zero acceleration): the socket carries the weight above it, along
    the shank axis by cos(tilt), across by sin(tilt); its moment is the foot's weight
    about the socket."""
    mj = amputee.mj
    d = mujoco.MjData(mj)
    d.qpos[amputee.qpos_index("pelvis_ty")] = 0.95
    d.qpos[amputee.qpos_index("hip_flexion_r")] = np.radians(shank_deg + 15.0)
    d.qpos[amputee.qpos_index("knee_angle_r")] = -np.radians(15.0)
    mujoco.mj_kinematics(mj, d)
    mujoco.mj_comPos(mj, d)
    calcn, talus = _body(amputee, "calcn_r"), _body(amputee, "talus_r")
    W = amputee.weight
    ankle = d.xpos[talus].copy()
    d.xfrc_applied[calcn, 2] = W
    d.xfrc_applied[calcn, 3:] = np.cross(ankle - d.xipos[calcn], [0.0, 0.0, W])  # the force acts at the ankle
    d.qacc[:] = 0.0
    flags = mj.opt.disableflags
    mj.opt.disableflags = flags | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    try:
        mujoco.mj_inverse(mj, d)
    finally:
        mj.opt.disableflags = flags
    below = _subtree_mass(amputee, "talus_r")
    above = W - below * G
    tilt = np.radians(shank_deg)
    force = d.sensor("socket_force_r").data
    assert -force[2] == pytest.approx(above * np.cos(tilt), rel=1e-6)  # pistoning: compression positive
    assert abs(force[0]) == pytest.approx(above * np.sin(tilt), rel=1e-6, abs=1e-6)
    # moment about the socket: the upward force at the ankle and the gravity of the parts below
    site = d.site("socket_r").xpos
    torque = np.cross(ankle - site, [0.0, 0.0, W])
    for b in range(mj.nbody):
        p = b
        while p not in (0, talus):
            p = mj.body_parentid[p]
        if p == talus:
            torque += np.cross(d.xipos[b] - site, [0.0, 0.0, -mj.body_mass[b] * G])
    R = d.site("socket_r").xmat.reshape(3, 3)
    assert -d.sensor("socket_torque_r").data[1] == pytest.approx((R.T @ torque)[1], rel=1e-6, abs=1e-9)


@pytest.fixture(scope="module")
def amputee_traj(amputee):
    rng = np.random.default_rng(5)
    layout = SignalLayout(amputee)
    N, S = 4, 3
    samples = rng.normal(0.0, 1.0, (N * S, len(layout)))
    samples[:, layout.index("socket_force_r:2")] = rng.uniform(-1500.0, 100.0, N * S)
    samples[:, layout.index("socket_torque_r:1")] = rng.uniform(-80.0, 80.0, N * S)
    return Trajectory(model=amputee, layout=layout, samples=samples, X=rng.normal(size=(N + 1, amputee.nx)),
                      U=rng.uniform(0.01, 1, (N, amputee.nu)), T=1.1, substeps=S)


@pytest.mark.parametrize("term", [SocketLoad("pistoning", scale=1e-5), SocketLoad("flexion", scale=1e-2)],
                         ids=lambda t: t.name)
def test_socket_term_gradient_and_value(term, amputee_traj):
    val, g = term.value_grad(amputee_traj)
    col = amputee_traj.layout.index("socket_force_r:2" if term.load == "pistoning" else "socket_torque_r:1")
    assert val == pytest.approx(term.scale * np.mean(amputee_traj.samples[:, col] ** 2), rel=1e-12)
    ds = np.random.default_rng(1).normal(size=amputee_traj.samples.shape)
    h = 1e-4
    plus = Trajectory(**{**amputee_traj.__dict__, "samples": amputee_traj.samples + h * ds})
    minus = Trajectory(**{**amputee_traj.__dict__, "samples": amputee_traj.samples - h * ds})
    fd = (term.value(plus) - term.value(minus)) / (2 * h)
    assert float(np.sum(g.samples * ds)) == pytest.approx(fd, rel=1e-7)


def test_socket_overload_value_gradient_and_threshold(amputee_traj):
    """Only compression above the threshold counts, in body weights squared; the gradient
    (and its Gauss-Newton model) match finite differences away from the kink."""
    term = SocketOverload(threshold=1.0, scale=40.0)
    W = amputee_traj.model.weight
    col = amputee_traj.layout.index("socket_force_r:2")
    excess = np.maximum(0.0, -amputee_traj.samples[:, col] / W - 1.0)
    assert 0 < np.count_nonzero(excess) < excess.size  # the fixture loads both sides of the threshold
    val, g = term.value_grad(amputee_traj)
    assert val == pytest.approx(40.0 * np.mean(excess ** 2), rel=1e-12)
    ds = np.random.default_rng(2).normal(size=amputee_traj.samples.shape)
    h = 1e-3  # N: far below any sample's distance to the threshold
    plus = Trajectory(**{**amputee_traj.__dict__, "samples": amputee_traj.samples + h * ds})
    minus = Trajectory(**{**amputee_traj.__dict__, "samples": amputee_traj.samples - h * ds})
    assert float(np.sum(g.samples * ds)) == pytest.approx((term.value(plus) - term.value(minus)) / (2 * h), rel=1e-7)
    r = term.residuals(amputee_traj)
    assert np.array_equal(r.weight > 0, excess > 0)
    light = Trajectory(**{**amputee_traj.__dict__, "samples": np.where(np.arange(amputee_traj.samples.shape[1]) == col,
                                                                        -0.5 * W, amputee_traj.samples)})
    assert term.value(light) == 0.0


@pytest.mark.parametrize("kwargs, match", [({"threshold": -0.1}, "threshold"), ({"scale": 0.0}, "scale"),
                                           ({"threshold": float("nan")}, "threshold")])
def test_socket_overload_rejects_bad_parameters(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        SocketOverload(**kwargs)


def test_ja5_gradient(amputee_traj):
    cost = make_cost("J_A5")
    v, _, g = cost.value_grad(amputee_traj)
    rng = np.random.default_rng(3)
    ds = rng.normal(size=amputee_traj.samples.shape)
    h = 1e-6

    def at(eps):
        return cost.value(Trajectory(**{**amputee_traj.__dict__, "samples": amputee_traj.samples + eps * ds}))[0]

    fd = (at(h) - at(-h)) / (2 * h)
    assert float(np.sum(g.samples * ds)) == pytest.approx(fd, rel=1e-5)
    assert v > 0


def test_ja5_through_the_shooting_nlp(amputee, intact):
    """J_A5 chained through the rollout sensitivities of the socket sensors (full stride)."""
    from mjgait.ocp import MultipleShooting
    from mjgait.walking import full_stride_guess, parametric_guess, walking_problem

    prob = walking_problem(amputee, make_cost("J_A5"), n_intervals=4, substeps=2, symmetric=False)
    ms = MultipleShooting(prob, nthread=2)
    try:
        guess = full_stride_guess(parametric_guess(intact, 2, activation=0.2), intact, amputee)
        y = ms.initial_point(guess) + np.random.default_rng(3).normal(0, 1e-3, ms.n)
        assert_gradient_matches_fd(ms, y, n_dirs=3)
    finally:
        ms.close()


def test_socket_terms_need_a_socket(gait):
    with pytest.raises(ConfigError, match="socket"):
        make_cost("J_A5").bind(gait, SignalLayout(gait))


@pytest.mark.parametrize("kwargs, match", [
    ({"dorsiflexion_stiffness": -500.0}, "stiffness"),
    ({"plantarflexion_stiffness": float("nan")}, "stiffness"),
    ({"foot_mass": 0.0}, "positive"),
    ({"stop_deg": 90.0}, "stops"),
    ({"keel_length": 0.30}, "keel length 0.3 m must lie within 0.05..0.21"),
    ({"heel_length": -0.01}, "heel length"),
    ({"rollover_radius": 0.05}, "rollover radius must be >= 0.1"),
    ({"rollover_radius": float("inf")}, "rollover radius"),
    ({"rollover_centre": 0.25}, "rollover centre 0.25 m must lie on the sole"),
])
def test_bad_prosthesis(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        Prosthesis(**kwargs)


@pytest.mark.parametrize("strength, match", [
    ((("vas", 1.5),), "strength of vas must be in \\(0, 1\\]"),
    ((("vas", 0.0),), "strength of vas"),
    ((("vas", float("nan")),), "strength of vas"),
    ((("sol", 0.5),), "unknown muscle group 'sol'"),
])
def test_bad_residual_limb(strength, match):
    with pytest.raises(ConfigError, match=match):
        ResidualLimb(strength=strength)


def test_the_residual_limb_is_weaker_on_the_amputated_side_only(amputee):
    weak = load_gait(edits=amputee_variant(residual=ResidualLimb(strength=(("vas", 0.5), ("ham", 0.8)))))
    full = load_gait(edits=amputee_variant(residual=ResidualLimb()))
    f_weak, f_full = weak.muscle_params.max_isometric_force, full.muscle_params.max_isometric_force
    ratio = dict(zip(weak.muscle_names, f_weak / f_full, strict=True))
    assert ratio["vas_r"] == pytest.approx(0.5) and ratio["ham_r"] == pytest.approx(0.8)
    assert all(r == 1.0 for n, r in ratio.items() if n not in ("vas_r", "ham_r"))
    # an atrophied muscle: its mass (metabolic models) shrinks with F0; the compliant F0 is what MuJoCo uses
    i = weak.muscle_names.index("vas_r")
    assert weak.muscle_params.mass[i] == pytest.approx(0.5 * full.muscle_params.mass[i])
    from mjgait.muscles import compliant_parameters
    assert compliant_parameters(weak.mj, weak.muscle_ids[[i]])["F0"][0] == pytest.approx(0.5 * f_full[i])


def test_the_keel_rolls_over_an_arc_touching_the_intact_sole(amputee, intact):
    """The prosthetic foot's contact spheres: their lowest points on a circle of the given
    radius in the sagittal plane, the lowest at the intact foot's sole height, ahead of the ankle."""
    pros = Prosthesis()

    def sole(model, side):
        d = mujoco.MjData(model.mj)
        mujoco.mj_forward(model.mj, d)
        pts = []
        for g in range(model.mj.ngeom):
            body = model.mj.body(model.mj.geom_bodyid[g]).name
            if body in (f"calcn_{side}", f"toes_{side}") and model.mj.geom_contype[g]:
                pts.append((d.geom_xpos[g][0], d.geom_xpos[g][2] - model.mj.geom_size[g][0], model.mj.geom_size[g][0],
                            d.geom_xpos[g][2]))
        ankle = d.xanchor[model.mj.joint(f"ankle_angle_{side}").id]
        return np.array(pts), ankle

    keel, ankle = sole(amputee, "r")
    flat, _ = sole(intact, "r")
    assert len(keel) == 16
    lowest = keel[np.argmin(keel[:, 1])]
    assert lowest[1] == pytest.approx(flat[:, 1].min(), abs=2e-3)
    centre = np.array([ankle[0] + pros.rollover_centre, flat[:, 1].min() + pros.rollover_radius])
    # each sphere's centre is its radius inside the circle (the arc is the spheres' envelope)
    dist = np.hypot(keel[:, 0] - centre[0], keel[:, 3] - centre[1])
    np.testing.assert_allclose(dist, pros.rollover_radius - keel[:, 2], atol=1e-9)
    assert keel[:, 0].min() < ankle[0] < keel[:, 0].max() and keel[:, 0].max() - ankle[0] < pros.keel_length
    flat_pros = load_gait(edits=amputee_variant(Prosthesis(rollover_radius=None)))
    assert len(sole(flat_pros, "r")[0]) == 8  # the intact foot's spheres


def test_bad_side():
    with pytest.raises(ConfigError, match="side"):
        transtibial_amputation("x")


def test_amputee_walks_full_strides_only(tmp_path):
    from mjgait.studies.jobs import WalkingJob

    with pytest.raises(ConfigError, match="--stride full"):
        WalkingJob(out=tmp_path / "x", variant="amputee")
    with pytest.raises(ConfigError, match="--stride"):
        WalkingJob(out=tmp_path / "x", stride="quarter")
    WalkingJob(out=tmp_path / "x", variant="amputee", stride="full")


def test_the_table_gives_single_support_beside_stance_where_known():
    from mjgait.studies.amputee import _stance

    row = {"stance_pct_r": 63.3, "stance_pct_l": 59.0}
    assert _stance(row) == "63 / 59"
    assert _stance({**row, "single_support_pct_r": 41.0, "single_support_pct_l": 37.2}) == "63 / 59 (41 / 37)"


def test_the_table_gives_the_metabolic_increase_by_two_models():
    from mjgait.studies.amputee import _increase

    row = {"metabolics": "bhargava2004", "metabolic_increase_pct": 12.4,
           "metabolic_increase_pct_by_model": {"bhargava2004": 12.4, "umberger2003": -3.2}}
    assert _increase(row) == "+12 % (bhargava2004) / -3 % (umberger2003)"
    assert _increase({"metabolic_increase_pct": -20.2}) == "-20 %"  # a row from before the choice


def test_every_case_keeps_the_converged_start_of_lowest_j_and_reports_both(tmp_path, monkeypatch):
    """The study's two starts: the lower J wins only among converged solves; the table shows both."""
    from mjgait.studies import amputee

    results = {"half_cycle": (True, 1.19), "built_in": (False, 1.05)}  # the lower J did not converge

    def fake_predict(job, cost_name, **kw):
        ok, J = results[job.out.name]
        return None, {"success": ok, "status": 0, "iterations": 7, "cost": {"total": J}, "stride_frequency_hz": 0.9,
                      "gait": {"metabolic_rate_w": 200.0}}

    def job(name, variant, start):
        return amputee.WalkingJob(out=tmp_path / name / start, variant=variant, stride="full")

    monkeypatch.setattr(amputee, "predict", fake_predict)
    row = amputee._from_starts(job, "J_A4", "amputee", "J_A4", None, io.StringIO())
    assert row["start"] == "half_cycle" and row["J"] == 1.19
    assert row["starts"]["built_in"] == {"success": False, "J": 1.05, "iterations": 7, "stride_frequency_hz": 0.9}
    assert amputee._starts(row) == "1.1900 (half-cycle; built-in 1.0500 (not converged))"
    results["built_in"] = (True, 1.05)
    row = amputee._from_starts(job, "J_A4", "amputee", "J_A4", None, io.StringIO())
    assert row["start"] == "built_in" and amputee._kept_solution(tmp_path, {"J_A4": row}, "J_A4") == (
        tmp_path / "J_A4" / "built_in" / "solution.npz")
