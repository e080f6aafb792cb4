"""Multiple-shooting transcription: derivatives, constraints, a small walking solve."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest

from mjgait.costs import j11
from mjgait.errors import ConfigError
from mjgait.measures import stride_cycle
from mjgait.ocp import Guess, MultipleShooting, Solution, solve
from mjgait.walking import parametric_guess, walking_problem


@pytest.fixture(scope="module")
def small(gait):
    prob = walking_problem(gait, j11(), n_intervals=4, substeps=2)
    ms = MultipleShooting(prob, nthread=2)
    y = ms.initial_point(parametric_guess(gait, 4))
    y = y + np.random.default_rng(3).normal(0, 1e-3, y.shape)
    yield ms, y
    ms.close()


def test_jacobian_matches_finite_differences(small):
    ms, y = small
    rows, cols = ms.jacobian_structure()
    J = np.zeros((ms.m, ms.n))
    J[rows, cols] = ms.jacobian(y)
    h = 1e-6
    Jfd = np.empty_like(J)
    for j in range(ms.n):
        e = np.zeros(ms.n)
        e[j] = h
        Jfd[:, j] = (ms.constraints(y + e) - ms.constraints(y - e)) / (2 * h)
    err = np.abs(J - Jfd)
    assert err.max() <= 1e-3 * np.abs(Jfd).max(), np.unravel_index(err.argmax(), err.shape)
    # the structure covers every nonzero of the finite-difference Jacobian
    mask = np.zeros_like(J, dtype=bool)
    mask[rows, cols] = True
    assert np.abs(Jfd[~mask]).max() <= 1e-9


def test_gradient_matches_finite_differences(small):
    ms, y = small
    g = ms.gradient(y)
    h = 1e-6
    rng = np.random.default_rng(4)
    for _ in range(5):
        d = rng.normal(size=ms.n)
        fd = (ms.objective(y + h * d) - ms.objective(y - h * d)) / (2 * h)
        # relative to the size of the summed contributions (the sum itself can cancel)
        assert abs(g @ d - fd) <= 2e-3 * np.abs(g * d).sum()


def test_bad_problem_inputs(gait):
    prob = walking_problem(gait, j11(), n_intervals=4, substeps=2)
    ms = MultipleShooting(prob)
    g = parametric_guess(gait, 4)
    X = g.X.copy()
    X[2, 3] = np.nan
    with pytest.raises(ConfigError, match="NaN"):
        ms.initial_point(Guess(X, g.U, g.T))
    with pytest.raises(ConfigError, match="expected"):
        ms.initial_point(Guess(g.X[:-1], g.U, g.T))
    prob.x_lower = prob.x_lower.copy()
    prob.x_lower[5], prob.x_upper[5] = 1.0, -1.0
    with pytest.raises(ConfigError, match="inverted"):
        MultipleShooting(prob)
    with pytest.raises(ConfigError, match="final-time"):
        walking_problem(gait, j11(), n_intervals=4, T_bounds=(0.6, 0.4)).validate()
    with pytest.raises(ConfigError, match="speed"):
        walking_problem(gait, j11(), speed=float("nan"))
    ms.close()


# ---------------------------------------------------------------- a small walking solve
@pytest.fixture(scope="module")
def walk(gait, tmp_path_factory):
    """A coarse predictive solve (J11, 10 intervals) from the bare model's library gait
    (variant table-s1, solved on 25 intervals; the pattern's start: tests/test_walking_job.py)."""
    from mjgait.starts import library_start

    N = 10
    g, _ = library_start(gait, "table-s1", N)
    prob = walking_problem(gait, j11(), n_intervals=N)
    sol = solve(prob, g, nthread=2, print_every=0, options={"max_iter": 600})
    path = sol.save(tmp_path_factory.mktemp("walk") / "solution.npz")
    return prob, sol, path


def test_small_predictive_solve_converges(walk):
    from mjgait.ocp.solver import DEFAULT_OPTIONS

    _, sol, _ = walk
    assert sol.success, (sol.status, sol.message)
    # a success is feasible to the tolerance of the rule that ended it (acceptable level: 1e-3
    # of each state's scale; the tolerance itself: 1e-5)
    tol = DEFAULT_OPTIONS["constr_viol_tol" if sol.status == 0 else "acceptable_constr_viol_tol"]
    assert sol.max_defect_scaled <= tol
    t = sol.meta["timing"]  # the split the benchmark's Amdahl bound uses
    assert 0 < t["callbacks_s"] < sol.wall_s and t["ipopt_s"] > 0
    assert t["callbacks_s"] + t["ipopt_s"] == pytest.approx(sol.wall_s)


def test_replay_reproduces_node_states(gait, walk):
    """Open-loop replay of the controls from x_0 passes through the node states."""
    prob, sol, _ = walk
    m = copy.copy(gait.mj)
    m.opt.timestep = sol.T / (prob.n_intervals * prob.substeps)
    d = mujoco.MjData(m)
    gait.set_state(d, sol.X[0])
    scale = np.concatenate([np.full(gait.nq, 0.5), np.full(gait.nv, 5.0), np.full(gait.na, 0.5)])
    for k in range(prob.n_intervals):
        d.ctrl[:] = sol.U[k]
        mujoco.mj_step(m, d, prob.substeps)
        err = np.abs(gait.get_state(d) - sol.X[k + 1]) / scale
        assert err.max() < 1e-3, (k, err.max())


def test_symmetry_and_speed_hold(gait, walk):
    prob, sol, _ = walk
    per = prob.periodicity
    tx = gait.qpos_index("pelvis_tx")
    expected = sol.X[0][per.perm]
    expected[tx] += 1.3 * sol.T
    np.testing.assert_allclose(sol.X[-1], expected, atol=1e-5)
    assert sol.X[0, tx] == 0.0
    assert (sol.X[-1, tx] - sol.X[0, tx]) / sol.T == pytest.approx(1.3, rel=1e-5)


def test_full_stride_is_continuous(gait, walk):
    _, sol, _ = walk
    _, full = sol.full_period(2)
    K = sol.samples.shape[0]
    for name in ("q:knee_angle_r", "q:hip_flexion_l", "q:pelvis_tx", "a:vas_r"):
        c = sol.columns.index(name)
        steps = np.abs(np.diff(full[:, c]))
        # the jump across the half-cycle boundary is like the steps around it
        assert steps[K - 1] <= 3 * max(steps[K - 3:K + 2].max(), 1e-6), name
    cycle = stride_cycle(sol, gait)
    assert len(cycle.pct) == 2 * K
    assert cycle.mean["grf_vertical_r"][0] > 0  # starts at right heel strike


def test_solution_round_trip(walk):
    _, sol, path = walk
    back = Solution.load(path)
    np.testing.assert_array_equal(back.X, sol.X)
    assert back.summary() == sol.summary()
    assert back.columns == sol.columns
    np.testing.assert_array_equal(back.full_period()[1], sol.full_period()[1])


def test_gauss_newton_hessian_is_exact_for_a_quadratic_cost(gait):
    """With one substep the samples' state part is the node state itself, so tracking and
    effort are exact quadratics/polynomials of the NLP variables: the Gauss-Newton model
    must equal the finite-difference Hessian of the objective."""
    from mjgait.costs import Effort, Track, WeightedCost

    N, S = 4, 1
    rng = np.random.default_rng(0)
    cost = WeightedCost([(2.0, Track({"q:knee_angle_r": (rng.normal(size=N * S), np.full(N * S, 0.3)),
                                      "v:hip_flexion_l": (rng.normal(size=N * S), np.full(N * S, 2.0))})),
                         (1.0, Effort(3.0, 1.0))])
    prob = walking_problem(gait, cost, n_intervals=N, substeps=S, regularise=0, swing_contact=0)
    ms = MultipleShooting(prob)
    y = ms.initial_point(parametric_guess(gait, N)) + rng.normal(0, 0.01, ms.n)
    rows, cols = ms.hessian_structure()
    assert len(set(zip(rows.tolist(), cols.tolist()))) == len(rows)  # no duplicate entries
    assert np.all(rows >= cols)  # lower triangle
    H = np.zeros((ms.n, ms.n))
    np.add.at(H, (rows, cols), ms.hessian(y))
    H = H + np.tril(H, -1).T
    h = 1e-6
    Hfd = np.empty_like(H)
    for j in range(ms.n):
        e = np.zeros(ms.n)
        e[j] = h
        Hfd[:, j] = (ms.gradient(y + e) - ms.gradient(y - e)) / (2 * h)
    np.testing.assert_allclose(H, 0.5 * (Hfd + Hfd.T), atol=1e-7 * np.abs(Hfd).max())
    ms.close()


# ---------------------------------------------------------------- the block BFGS Hessian model
def test_block_bfgs_update_meets_the_secant_condition_and_stays_positive_definite():
    from mjgait.ocp.hessian import BlockBFGS

    rng = np.random.default_rng(1)
    n, size = 3, 5
    Q = np.array([(lambda a: a @ a.T + size * np.eye(size))(rng.normal(size=(size, size))) for _ in range(n)])
    model = BlockBFGS(n, size)
    for _ in range(4):
        s = rng.normal(size=(n, size))
        y = np.einsum("kij,kj->ki", Q, s)  # gradient change of a quadratic: positive curvature
        model.update(s, y)
        np.testing.assert_allclose(np.einsum("kij,kj->ki", model.B, s), y, rtol=1e-9, atol=1e-9)
    s = rng.normal(size=(n, size))
    Bs_old = np.einsum("kij,kj->ki", model.B, s)
    model.update(s, -Bs_old)  # negative curvature: damped toward B s, never indefinite
    assert all(np.linalg.eigvalsh(b).min() > 0 for b in model.B)
    assert np.allclose(model.B, model.B.transpose(0, 2, 1))
    before = model.B.copy()
    model.update(np.zeros((n, size)), rng.normal(size=(n, size)))  # no step: no update
    np.testing.assert_array_equal(model.B, before)
    with pytest.raises(ValueError):
        BlockBFGS(n, size, blocks=np.ones((n, size, size + 1)))


def test_element_gradients_sum_to_the_lagrangian_gradient(small):
    """Each interval's part of the Lagrangian gradient (what the block BFGS model learns
    from) adds up to the Lagrangian's own gradient, less the linear constraint terms."""
    ms, y = small
    rng = np.random.default_rng(2)
    lam = rng.normal(size=ms.m)
    lam[ms.N * ms.nx:] = 0.0  # periodicity and signal bounds: no multipliers here
    rows, cols = ms.jacobian_structure()
    J = np.zeros((ms.m, ms.n))
    np.add.at(J, (rows, cols), ms.jacobian(y))
    grad_L = 0.7 * ms.gradient(y) + J.T @ lam
    lin, _ = ms.linearize(y)
    G = ms._element_gradients(lin, ms._gradient(y)[1], lam, 0.7)
    nx, nu = ms.nx, ms.nu
    np.testing.assert_allclose(G[:, nx:nx + nu], grad_L[ms.iU], rtol=1e-9, atol=1e-12)
    assert G[:, -1].sum() == pytest.approx(grad_L[ms.iT], rel=1e-9)
    defect_lam = lam[:ms.N * nx].reshape(ms.N, nx)
    np.testing.assert_allclose(G[1:, :nx] - defect_lam[:-1], grad_L[ms.iX[1:-1]], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(G[0, :nx], grad_L[ms.iX[0]], rtol=1e-9, atol=1e-12)


def test_a_warm_solve_starts_from_the_blocks_it_was_given(small, monkeypatch, tmp_path):
    ms, y = small
    X, U, T = ms.unpack(y)
    seen = []
    original = MultipleShooting.start_block_bfgs
    monkeypatch.setattr(MultipleShooting, "start_block_bfgs",
                        lambda self, blocks=None: seen.append(blocks) or original(self, blocks))
    cold = solve(ms, Guess(X=X, U=U, T=T), print_every=0, options={"max_iter": 3})
    assert not seen and cold.meta["hessian"] == "limited-memory"  # no dual warm start: IPOPT's L-BFGS
    sol = solve(ms, cold.as_guess(with_multipliers=True), warm=True, print_every=0, options={"max_iter": 3})
    assert seen[-1] is None and sol.meta["hessian"] == "block-bfgs"  # from the identity
    assert sol.multipliers["hessian"].shape == ms.bfgs_shape
    back = Solution.load(sol.save(tmp_path / "s.npz"))  # kept (in single precision) for the next start
    np.testing.assert_allclose(back.multipliers["hessian"], sol.multipliers["hessian"], rtol=1e-6)
    solve(ms, back.as_guess(with_multipliers=True), warm=True, print_every=0, options={"max_iter": 2})
    np.testing.assert_allclose(seen[-1], sol.multipliers["hessian"], rtol=1e-6)
    solve(ms, back.as_guess(with_multipliers=True), warm=True, print_every=0,
          options={"max_iter": 2, "hessian_approximation": "limited-memory"})
    assert ms.bfgs is None  # IPOPT's own model: no block model kept


def test_stationary_stop_waits_for_j_and_every_angle_to_settle():
    from mjgait.ocp.solver import StationaryStop

    def run(J, angles, inf_du=0.5, window=3):
        rule = StationaryStop(window=window, obj_tol=1e-5, angle_tol_deg=0.1)
        return [rule.met(j, 1e-6, inf_du, np.radians(np.full((2, 3), a))) for j, a in zip(J, angles)]

    still = [2.0] * 6
    assert run(still, [10.0] * 6) == [False] * 3 + [True] * 3  # needs window + 1 iterates
    assert not any(run([2.0, 2.0, 2.0, 2.0001, 2.0, 2.0], [10.0] * 6)[:5])  # J moved 5e-5 in the window
    assert not any(run(still, [10.0, 10.0, 10.0, 10.15, 10.15, 10.15]))  # 0.15 deg within every window
    assert not any(run(still, [10.0] * 6, inf_du=2.0))  # not stationary to the acceptable level
    assert not any(run(still, [10.0] * 6, window=0))  # off
    assert not any(run([2.0, 1.9] + [1.9] * 5, [10.0] * 7))  # J left the 1 % band: a search, IPOPT's rule ends it


def test_a_solve_from_its_own_optimum_stops_when_its_answer_is_stationary(gait, walk):
    """The stationary rule ("near" profile) ends a re-solve once J and the gait have settled,
    at the answer IPOPT's own acceptable rule (the default) reaches later (J within 1e-4,
    the gait within 0.1 deg)."""
    from mjgait.ocp.solver import NEAR_OPTIONS, options

    prob, sol, _ = walk
    start = sol.as_guess(with_multipliers=True)
    quick = solve(prob, start, warm=True, nthread=2, print_every=0, options=options("near"))
    ipopt = solve(prob, start, warm=True, nthread=2, print_every=0)
    assert quick.success and quick.termination == "stationary" and quick.status == 5, quick.message
    assert NEAR_OPTIONS["stationary_iter"] <= quick.iterations < ipopt.iterations
    assert ipopt.success and ipopt.termination != "stationary"
    assert quick.cost == pytest.approx(ipopt.cost, rel=1e-4)
    q = [c for c, name in enumerate(sol.columns) if name.startswith("q:") and "pelvis_t" not in name]
    assert np.degrees(np.abs(quick.X[:, q] - ipopt.X[:, q])).max() < 0.1
