"""Cost terms: analytic gradients against finite differences, and known values."""

from __future__ import annotations

import numpy as np
import pytest

from mjgait.costs import (
    BaseOfSupport,
    ComJerk,
    ControlChange,
    Effort,
    GrfRate,
    ScaleFreeEffort,
    SwingContact,
    Track,
    Trajectory,
    j11,
    make_cost,
)
from mjgait.dynamics import SignalLayout
from mjgait.errors import ConfigError
from mjgait.walking import sample_mirror


@pytest.fixture(scope="module")
def traj(gait):
    rng = np.random.default_rng(1)
    layout = SignalLayout(gait)
    N, S = 4, 3
    K = N * S
    samples = rng.normal(0.0, 1.0, (K, len(layout)))
    samples[:, gait.nq + gait.nv:gait.nx] = rng.uniform(0.05, 0.9, (K, gait.na))
    return Trajectory(model=gait, layout=layout, samples=samples, X=rng.normal(size=(N + 1, gait.nx)),
                      U=rng.uniform(0, 1, (N, gait.nu)), T=0.53, substeps=S,
                      mirror_samples=sample_mirror(layout))


def _check_gradient(term, traj, rtol=1e-5):
    val, g = term.value_grad(traj)
    rng = np.random.default_rng(2)
    # directional derivative along random directions in samples, U and T
    for _ in range(3):
        ds = rng.normal(size=traj.samples.shape)
        dU = rng.normal(size=traj.U.shape)
        dT = rng.normal()
        h = 1e-6

        def at(eps, ds=ds, dU=dU, dT=dT):
            t = Trajectory(model=traj.model, layout=traj.layout, samples=traj.samples + eps * ds, X=traj.X,
                           U=traj.U + eps * dU, T=traj.T + eps * dT, substeps=traj.substeps,
                           mirror_samples=traj.mirror_samples)
            return term.value(t)

        fd = (at(h) - at(-h)) / (2 * h)
        an = 0.0
        if g.samples is not None:
            an += float(np.sum(g.samples * ds))
        if g.U is not None:
            an += float(np.sum(g.U * dU))
        an += g.T * dT
        assert an == pytest.approx(fd, rel=rtol, abs=1e-9 * max(1.0, abs(val))), term


@pytest.mark.parametrize("term", [
    Effort(exponent=3.0, scale=10.0),
    Effort(exponent=2.0, muscle_weights={"ham": 10.0, "vas": 0.5}),
    ScaleFreeEffort(exponent=13.6), ScaleFreeEffort(exponent=2.0, muscle_weights={"ham": 10.0, "vas": 0.5}),
    BaseOfSupport("com"), BaseOfSupport("head"),
    ComJerk(axis=0), ComJerk(axis=2),
    GrfRate(axis=2, exponent=2.0), GrfRate(axis=0, exponent=4.0, scale=1e-4),
    ControlChange(mirror_ctrl=None),
    SwingContact(),
], ids=lambda t: t.name)
def test_term_gradients(term, traj):
    _check_gradient(term, traj)


def test_control_change_gradient_with_mirror(traj):
    _check_gradient(ControlChange(mirror_ctrl=traj.model.mirror.ctrl), traj)


def test_track_gradient_and_value(traj):
    K = traj.K
    ref = np.linspace(0, 1, K)
    sd = np.full(K, 0.5)
    term = Track({"q:knee_angle_r": (ref, sd), "-grf_r:2": (ref * 700, sd * 100)},
                 weights={"q:knee_angle_r": 1 / 3, "-grf_r:2": 1 / 2})
    _check_gradient(term, traj)
    # a trajectory that matches the references exactly has zero tracking cost
    s = traj.samples.copy()
    s[:, traj.layout.index("q:knee_angle_r")] = ref
    s[:, traj.layout.index("grf_r:2")] = -ref * 700
    exact = Trajectory(model=traj.model, layout=traj.layout, samples=s, X=traj.X, U=traj.U, T=traj.T,
                       substeps=traj.substeps)
    assert term.value(exact) == pytest.approx(0.0, abs=1e-20)


def test_effort_value_is_time_average(traj):
    cols = [traj.layout.index(f"a:{m}") for m in traj.model.muscle_names]
    expected = np.mean(np.sum(traj.samples[:, cols] ** 3, axis=1))
    assert Effort(exponent=3.0).value(traj) == pytest.approx(expected)


def test_scale_free_effort_is_j2_at_three_and_keeps_its_size_as_p_grows(traj):
    cols = [traj.layout.index(f"a:{m}") for m in traj.model.muscle_names]
    s = traj.samples.copy()
    s[:, cols] = np.random.default_rng(3).uniform(0.02, 0.4, (traj.K, len(cols)))  # walking-like activations
    t = Trajectory(model=traj.model, layout=traj.layout, samples=s, X=traj.X, U=traj.U, T=traj.T,
                   substeps=traj.substeps)
    j2 = Effort(exponent=3.0).value(t)
    assert ScaleFreeEffort(exponent=3.0).value(t) == pytest.approx(j2, rel=1e-12)
    assert make_cost("J4N", [3.0]).value(t)[0] == pytest.approx(make_cost("J2").value(t)[0], rel=1e-12)
    expected = np.mean(np.sum(s[:, cols] ** 14.0, axis=1)) ** (3.0 / 14.0)
    assert ScaleFreeEffort(exponent=14.0).value(t) == pytest.approx(expected, rel=1e-12)
    # the seed's a^p shrinks by orders of magnitude from p = 3 to 14; the scale-free form
    # stays of J2's order
    assert Effort(exponent=14.0).value(t) < 1e-3 * j2
    assert 0.1 * j2 < ScaleFreeEffort(exponent=14.0).value(t) < 10.0 * j2


def test_com_jerk_of_constant_force_is_zero(traj):
    s = traj.samples.copy()
    for side in "rl":
        s[:, traj.layout.sensor(f"grf_{side}")] = [10.0, 0.0, -380.0]
    flat = Trajectory(model=traj.model, layout=traj.layout, samples=s, X=traj.X, U=traj.U, T=traj.T,
                      substeps=traj.substeps, mirror_samples=traj.mirror_samples)
    assert ComJerk(axis=2).value(flat) == pytest.approx(0.0, abs=1e-12)


def test_base_of_support_midpoint(traj):
    """With the CoM exactly between the rearmost heel and foremost toe the term is ~0."""
    s = traj.samples.copy()
    L = traj.layout
    s[:, L.index("heel_r:0")] = 0.0
    s[:, L.index("toe_r:0")] = 0.25
    s[:, L.index("heel_l:0")] = 0.5
    s[:, L.index("toe_l:0")] = 0.75
    s[:, L.index("com:0")] = 0.375
    t = Trajectory(model=traj.model, layout=L, samples=s, X=traj.X, U=traj.U, T=traj.T, substeps=traj.substeps)
    assert BaseOfSupport("com", width=1e-4).value(t) == pytest.approx(0.0, abs=1e-12)


def test_j11_composition_and_errors():
    cost = j11((1.0, 2.0, 3.0, 4.0))
    assert [round(w, 6) for w, _ in cost.terms] == [1.0, 1.0, 2.0, 3.0, 4.0]
    with pytest.raises(ConfigError, match="4 weights"):
        j11((1.0, 2.0))
    with pytest.raises(ConfigError, match="non-negative"):
        j11((1.0, -2.0, 3.0, 4.0))
    with pytest.raises(ConfigError, match="unknown cost"):
        make_cost("J99")
    with pytest.raises(ConfigError, match="takes 4 weights"):
        make_cost("J11", [1.0])
