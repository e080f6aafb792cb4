"""A start carried over to another mesh (mjgait.ocp.remesh): exactly along the source's own
steps, with multipliers that satisfy the Lagrangian's stationarity at the new nodes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from mjgait.costs import make_cost
from mjgait.model import load_gait
from mjgait.ocp import Guess, MultipleShooting, Solution
from mjgait.starts import library_file
from mjgait.variants import GAIT_VARIANTS
from mjgait.walking import walking_problem
from mjgait.weights import resolve_weights


@pytest.fixture(scope="module")
def compliant():
    model = load_gait(edits=GAIT_VARIANTS["compliant"])
    weights, _ = resolve_weights("J11", "compliant", None)
    return model, weights


def _transcription(compliant, n):
    model, weights = compliant
    return MultipleShooting(walking_problem(model, make_cost("J11", weights), n_intervals=n), nthread=2)


def _lagrangian_gradient(ms, y, mult):
    rows, cols = ms.jacobian_structure()
    J = sp.coo_matrix((ms.jacobian(y), (rows, cols)), shape=(ms.m, ms.n)).tocsr()
    return ms.gradient(y) + J.T @ mult["g"] - mult["x_L"] + mult["x_U"]


def test_a_refined_start_is_the_same_trajectory_with_multipliers_stationary_at_the_new_nodes(compliant):
    sol = Solution.load(library_file("compliant", 25))  # 25 intervals of 6 steps -> 50 of 3
    ms = _transcription(compliant, 50)
    try:
        guess = ms.initial_guess(sol.as_guess(with_multipliers=True))
        assert guess.U.shape[0] == 50 and guess.multipliers is not None
        y = ms.initial_point(guess)
        assert ms.objective(y) == pytest.approx(sol.cost, rel=1e-6)  # the same steps, the same controls
        assert np.abs(ms.defects(y) / ms.sx).max() <= sol.max_defect_scaled * (1 + 1e-6) + 1e-12
        assert np.isnan(guess.multipliers["g"][:ms.N * ms.nx]).any()  # left for the transcription
        mult = ms.complete_multipliers(y, guess.multipliers)
        assert np.all(np.isfinite(mult["g"]))
        grad = _lagrangian_gradient(ms, y, mult)
        new_nodes = ms.iX[1:-1:2]  # odd nodes: new to the mesh
        old_nodes = ms.iX[2:-1:2]
        assert np.abs(grad[new_nodes]).max() < 1e-9
        # the old nodes keep the source optimum's own (finite-difference) dual residual
        assert np.abs(grad[old_nodes]).max() < 1.0
        if "hessian" in sol.multipliers:  # each interval's block shared among its two halves
            assert mult["hessian"].shape == ms.bfgs_shape
    finally:
        ms.close()


def test_a_coarser_or_unaligned_mesh_gets_the_nodes_on_the_steps_without_multipliers(compliant):
    fine = Solution.load(library_file("compliant", 50))
    ms = _transcription(compliant, 25)
    try:
        guess = ms.initial_guess(fine.as_guess(with_multipliers=True))
        assert guess.multipliers is None  # averaged controls leave the optimum: old duals would not fit
        np.testing.assert_array_equal(guess.X, fine.X[::2])
        np.testing.assert_allclose(guess.U, 0.5 * (fine.U[0::2] + fine.U[1::2]))  # the mean of the steps' controls
    finally:
        ms.close()
    edited = dataclasses.replace(fine.as_guess(), X=fine.X * 1.01)  # stale steps: its nodes count
    ms = _transcription(compliant, 25)
    try:
        np.testing.assert_array_equal(ms.initial_guess(edited).X, edited.resampled(25).X)
    finally:
        ms.close()
    bare = Guess(X=fine.X, U=fine.U, T=fine.T)  # no steps: nodes interpolated linearly, as before
    ms = _transcription(compliant, 20)
    try:
        moved = ms.initial_guess(bare)
        assert moved.U.shape[0] == 20 and moved.multipliers is None and moved.steps is None
    finally:
        ms.close()


def test_multipliers_follow_the_actuators_onto_a_model_with_a_device():
    from mjgait.ocp.remesh import remap_controls

    N, nx = 3, 2
    zl = np.arange((N + 1) * nx + N * 2 + 1, dtype=float)  # nodes 0..7, controls (3 x 2) 8..13, T 14
    mult = {"g": np.ones(N * nx + nx), "x_L": zl, "x_U": -zl}
    out = remap_controls(mult, N, nx, [1, None, 0])  # the source's 2nd, a new device, the source's 1st
    U = out["x_L"][(N + 1) * nx:-1].reshape(N, 3)
    np.testing.assert_array_equal(U, [[9, 0, 8], [11, 0, 10], [13, 0, 12]])
    np.testing.assert_array_equal(out["x_L"][:(N + 1) * nx], zl[:(N + 1) * nx])
    assert out["x_L"][-1] == 14 and out["x_U"][-1] == -14 and "hessian" not in out
    np.testing.assert_array_equal(out["g"], mult["g"])
    assert remap_controls(mult, N, nx, [5, None]) is None  # no 6th actuator in the source
