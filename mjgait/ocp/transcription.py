"""Multiple-shooting transcription of a :class:`Problem` into a scaled, sparse NLP.

Decision variables z = [x_0 .. x_N, u_0 .. u_{N-1}, T]; IPOPT sees y = z / s (s: the
typical magnitudes of states, controls and T), so defects in metres, rad/s and
activations are all O(1).  Constraints, all scaled by the state scale:

* defects        (F(x_k, u_k, T) - x_{k+1}) / s_x,            k = 0..N-1
* periodicity    (x_N - x_0[perm] - advance * T) / s_x         (if the problem has one)
* signal bounds  signal(node k) / scale                        (if any)

The Jacobian is block-sparse: each defect block depends on x_k, u_k, T (dense, from the
rollout sensitivities) and on x_{k+1} (minus the identity).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from ..costs import CostGrad, Trajectory
from ..dynamics import IntervalDynamics, Intervals, Linearization
from .hessian import BlockBFGS
from .problem import Guess, Problem, default_state_scale
from .remesh import remesh


@dataclass
class Evaluation:
    """Everything computed at one point y: intervals, trajectory, cost and its parts."""

    intervals: Intervals
    traj: Trajectory
    cost: float
    parts: dict[str, float]


class MultipleShooting:
    """The NLP of a problem: variable layout, bounds, and the callbacks IPOPT needs."""

    def __init__(self, problem: Problem, *, nthread: int | None = None, fd_step: float = 1e-6,
                 sensitivity: str = "transition_fd"):
        problem.validate()
        self.problem = problem
        m = problem.model
        self.model = m
        self.N, self.S = problem.n_intervals, problem.substeps
        self.nx, self.nu = m.nx, m.nu
        N, nx, nu = self.N, self.nx, self.nu
        self.sx = np.asarray(problem.x_scale if problem.x_scale is not None else default_state_scale(m), float)
        self.su = np.asarray(problem.u_scale if problem.u_scale is not None else np.ones(nu), float)
        self.sT = float(problem.T_scale)
        self.s_local = np.concatenate([self.sx, self.su, [self.sT]])
        self.dyn = IntervalDynamics(m, N, self.S, nthread=nthread, fd_step=fd_step, scale=self.s_local,
                                    sensitivity=sensitivity)
        self.layout = self.dyn.layout
        problem.cost.bind(m, self.layout)  # every term checked against the model, its columns cached
        self.n = (N + 1) * nx + N * nu + 1
        self.iX = np.arange((N + 1) * nx).reshape(N + 1, nx)
        self.iU = (N + 1) * nx + np.arange(N * nu).reshape(N, nu)
        self.iT = self.n - 1
        self.s = np.concatenate([np.tile(self.sx, N + 1), np.tile(self.su, N), [self.sT]])
        self._sample_perm = problem.periodicity.sample_perm if problem.periodicity else None
        self._build_constraints()
        self._cache_eval: tuple[bytes, Evaluation] | None = None
        self._cache_lin: tuple[bytes, Linearization, Evaluation] | None = None
        self._cache_grad: tuple[bytes, tuple[np.ndarray, np.ndarray]] | None = None
        self.bfgs: BlockBFGS | None = None
        self._bfgs_last: tuple | None = None
        self.n_evals = 0
        self.n_lins = 0

    # ------------------------------------------------------------------ layout
    def pack(self, X: np.ndarray, U: np.ndarray, T: float) -> np.ndarray:
        z = np.empty(self.n)
        z[self.iX] = X
        z[self.iU] = U
        z[self.iT] = T
        return z / self.s

    def unpack(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        z = np.asarray(y) * self.s
        return z[self.iX], z[self.iU], float(z[self.iT])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        p = self.problem
        lo = np.empty(self.n)
        hi = np.empty(self.n)
        lo[self.iX], hi[self.iX] = p.state_bounds_at(self.N + 1)
        lo[self.iU] = p.u_lower
        hi[self.iU] = p.u_upper
        lo[self.iT], hi[self.iT] = p.T_bounds
        return lo / self.s, hi / self.s

    def constraint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.cl.copy(), self.cu.copy()

    def initial_point(self, guess: Guess) -> np.ndarray:
        guess.check(self.model, self.N)
        lo, hi = self.bounds()
        y = self.pack(np.asarray(guess.X, float), np.asarray(guess.U, float), float(guess.T))
        return np.clip(y, lo, hi)

    # ------------------------------------------------------------------ constraints
    def _build_constraints(self) -> None:
        N, nx, nu = self.N, self.nx, self.nu
        nz = nx + nu + 1
        rows, cols = [], []
        # defect blocks: dense in (x_k, u_k, T), then -I in x_{k+1}
        local_cols = np.empty((N, nz), dtype=int)
        for k in range(N):
            local_cols[k] = np.concatenate([self.iX[k], self.iU[k], [self.iT]])
        r = np.arange(N * nx).reshape(N, nx)
        rows.append(np.repeat(r[:, :, None], nz, axis=2).ravel())
        cols.append(np.repeat(local_cols[:, None, :], nx, axis=1).ravel())
        self._n_dense = N * nx * nz
        rows.append(r.ravel())
        cols.append(self.iX[1:].ravel())
        self._local_cols = local_cols
        m = N * nx
        self.cl_parts, self.cu_parts = [np.zeros(m)], [np.zeros(m)]
        # periodicity
        per = self.problem.periodicity
        self._per_rows = None
        if per is not None:
            pr = m + np.arange(nx)
            rows += [pr, pr]
            cols += [self.iX[N], self.iX[0][per.perm]]
            self._per_vals = np.concatenate([np.ones(nx), -self.sx[per.perm] / self.sx])
            adv = np.zeros(nx)
            for i, rate in per.advance.items():
                adv[i] = rate
            self._adv = adv
            nzadv = np.flatnonzero(adv)
            rows.append(pr[nzadv])
            cols.append(np.full(len(nzadv), self.iT))
            self._per_vals = np.concatenate([self._per_vals, -adv[nzadv] * self.sT / self.sx[nzadv]])
            self._per_rows = pr
            self.cl_parts.append(np.zeros(nx))
            self.cu_parts.append(np.zeros(nx))
            m += nx
        # signal bounds at nodes 0..N-1
        self._sb = []
        for sb in self.problem.signal_bounds:
            col = self.layout.index(sb.column)
            br = m + np.arange(N)
            rows.append(np.repeat(br, nz))
            cols.append(local_cols.ravel())
            self._sb.append((col, sb.scale, br))
            self.cl_parts.append(np.full(N, sb.lower / sb.scale))
            self.cu_parts.append(np.full(N, sb.upper / sb.scale))
            m += N
        self.m = m
        self.jac_rows = np.concatenate(rows).astype(np.int64)
        self.jac_cols = np.concatenate(cols).astype(np.int64)
        self.cl = np.concatenate(self.cl_parts)
        self.cu = np.concatenate(self.cu_parts)

    # ------------------------------------------------------------------ evaluation
    @staticmethod
    def _key(y: np.ndarray) -> bytes:
        return hashlib.blake2b(np.ascontiguousarray(y).tobytes(), digest_size=16).digest()

    def _trajectory(self, iv: Intervals, X: np.ndarray, U: np.ndarray, T: float) -> Trajectory:
        return Trajectory(model=self.model, layout=self.layout,
                          samples=iv.samples.reshape(self.N * self.S, -1), X=X, U=U, T=T,
                          substeps=self.S, mirror_samples=self._sample_perm)

    def evaluate(self, y: np.ndarray) -> Evaluation:
        key = self._key(y)
        if self._cache_lin is not None and self._cache_lin[0] == key:
            return self._cache_lin[2]
        if self._cache_eval is not None and self._cache_eval[0] == key:
            return self._cache_eval[1]
        X, U, T = self.unpack(y)
        iv = self.dyn.evaluate(X[:-1], U, T)
        traj = self._trajectory(iv, X, U, T)
        cost, parts = self.problem.cost.value(traj)
        ev = Evaluation(iv, traj, cost, parts)
        self._cache_eval = (key, ev)
        self.n_evals += 1
        return ev

    def linearize(self, y: np.ndarray) -> tuple[Linearization, Evaluation]:
        key = self._key(y)
        if self._cache_lin is not None and self._cache_lin[0] == key:
            return self._cache_lin[1], self._cache_lin[2]
        X, U, T = self.unpack(y)
        lin = self.dyn.linearize(X[:-1], U, T)
        traj = self._trajectory(lin, X, U, T)
        cost, parts = self.problem.cost.value(traj)
        ev = Evaluation(lin, traj, cost, parts)
        self._cache_lin = (key, lin, ev)
        self.n_lins += 1
        return lin, ev

    def objective(self, y: np.ndarray) -> float:
        return self.evaluate(y).cost

    def gradient(self, y: np.ndarray) -> np.ndarray:
        return self._gradient(y)[0] * self.s

    def _gradient(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """dJ/dz and its parts per interval (see :meth:`_chain_gradient`), cached per point."""
        key = self._key(y)
        if self._cache_grad is not None and self._cache_grad[0] == key:
            return self._cache_grad[1]
        lin, ev = self.linearize(y)
        _, _, g = self.problem.cost.value_grad(ev.traj)
        out = self._chain_gradient(lin, g)
        self._cache_grad = (key, out)
        return out

    def _chain_gradient(self, lin: Linearization, g: CostGrad) -> tuple[np.ndarray, np.ndarray]:
        """dJ/dz from the cost's sample/control/state/T gradients, and the same gradient
        per interval over its local variables (x_k, u_k, T): (N, nz), the T column the
        interval's share (its samples', and 1/N of the direct T term)."""
        N, S, nx, nu = self.N, self.S, self.nx, self.nu
        gz = np.zeros(self.n)
        gs = g.samples.reshape(N, S, -1)
        local = np.einsum("ksi,ksiz->kz", gs, lin.dsamples)
        if g.U is not None:
            local[:, nx:nx + nu] += g.U
        if g.X is not None:
            local[:, :nx] += g.X[:-1]
            gz[self.iX[-1]] += g.X[-1]
        local[:, -1] += g.T / N
        gz[self.iX[:-1]] += local[:, :nx]
        gz[self.iU] += local[:, nx:nx + nu]
        gz[self.iT] += local[:, -1].sum()
        return gz, local

    def constraints(self, y: np.ndarray) -> np.ndarray:
        ev = self.evaluate(y)
        X, _, T = ev.traj.X, ev.traj.U, ev.traj.T
        out = [((ev.intervals.x_end - X[1:]) / self.sx).ravel()]
        per = self.problem.periodicity
        if per is not None:
            out.append((X[-1] - X[0][per.perm] - self._adv * T) / self.sx)
        node = ev.intervals.samples[:, 0, :]
        for col, scale, _ in self._sb:
            out.append(node[:, col] / scale)
        return np.concatenate(out)

    def jacobian_structure(self) -> tuple[np.ndarray, np.ndarray]:
        return self.jac_rows, self.jac_cols

    def jacobian(self, y: np.ndarray) -> np.ndarray:
        lin, _ = self.linearize(y)
        vals = [(lin.dx_end * self.s_local[None, None, :] / self.sx[None, :, None]).ravel(),
                -np.ones(self.N * self.nx)]
        if self.problem.periodicity is not None:
            vals.append(self._per_vals)
        for col, scale, _ in self._sb:
            vals.append((lin.dsamples[:, 0, col, :] * self.s_local[None, :] / scale).ravel())
        return np.concatenate(vals)

    # ------------------------------------------------------------------ Hessian
    def hessian_structure(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower triangle of a block-diagonal Hessian: one dense block per interval over
        (x_k, u_k), plus the row of T."""
        if not hasattr(self, "_hess_rows"):
            N, nx, nu = self.N, self.nx, self.nu
            n_loc = nx + nu
            tri_i, tri_j = np.tril_indices(n_loc)
            rows, cols = [], []
            for k in range(N):
                idx = np.concatenate([self.iX[k], self.iU[k]])
                a, b = idx[tri_i], idx[tri_j]
                rows.append(np.maximum(a, b))
                cols.append(np.minimum(a, b))
            for k in range(N):  # T row (T is the last variable: lower triangle)
                idx = np.concatenate([self.iX[k], self.iU[k]])
                rows.append(np.full(n_loc, self.iT))
                cols.append(idx)
            rows.append(np.array([self.iT]))
            cols.append(np.array([self.iT]))
            self._hess_tri = (tri_i, tri_j)
            self._hess_rows = np.concatenate(rows).astype(np.int64)
            self._hess_cols = np.concatenate(cols).astype(np.int64)
        return self._hess_rows, self._hess_cols

    # ------------------------------------------------------------------ block BFGS
    @property
    def bfgs_shape(self) -> tuple[int, int, int]:
        return (self.N, self.nx + self.nu + 1, self.nx + self.nu + 1)

    def start_block_bfgs(self, blocks: np.ndarray | None = None) -> BlockBFGS:
        """Use a partitioned BFGS model of the Lagrangian's Hessian (:mod:`.hessian`),
        one block per interval over (x_k, u_k, T) in scaled variables, starting from
        ``blocks`` (N, nz, nz; a previous solve's) or the identity."""
        self.bfgs = BlockBFGS(self.N, self.nx + self.nu + 1, blocks)
        self._bfgs_last = None
        return self.bfgs

    def _element_gradients(self, lin: Linearization, cost_local: np.ndarray, lagrange: np.ndarray,
                           obj_factor: float, ks=slice(None)) -> np.ndarray:
        """Each interval's part of the Lagrangian's gradient over its local variables
        (scaled), with the multipliers ``lagrange``: the cost's, its defect's and its
        signal bounds' (the linear terms, x_{k+1} and periodicity, carry no curvature);
        for the intervals ``ks`` (all)."""
        N, nx = self.N, self.nx
        lam = np.asarray(lagrange, float)
        defects = lam[:N * nx].reshape(N, nx)[ks] / self.sx
        g = obj_factor * cost_local[ks] + np.einsum("kr,krz->kz", defects, lin.dx_end[ks])
        for col, scale, br in self._sb:
            g += (lam[br[ks]] / scale)[:, None] * lin.dsamples[ks, 0, col, :]
        return g * self.s_local

    def initial_guess(self, guess: Guess) -> Guess:
        """``guess`` on this mesh: as it is where it has N intervals, else carried over by
        :func:`.remesh.remesh` (exactly along its own steps where the grids coincide)."""
        per = self.problem.periodicity
        return remesh(guess, self.N, self.S, periodic_rows=0 if per is None else self.nx,
                      signal_bounds=len(self._sb))

    def complete_multipliers(self, y: np.ndarray, mult: dict) -> dict:
        """``mult`` with its NaN defect multipliers (a node new to the mesh, :mod:`.remesh`)
        filled in from the Lagrangian's stationarity in the node that defect ends on:
        lambda_k = d(L without defect k)/dx_{k+1} - z_L + z_U, one backward pass at ``y``."""
        g = np.array(mult["g"], dtype=float)
        defects = g[:self.N * self.nx].reshape(self.N, self.nx)
        missing = np.flatnonzero(np.isnan(defects).any(axis=1))
        if missing.size == 0:
            return mult
        lin, _ = self.linearize(y)
        _, local = self._gradient(y)
        zl, zu = np.asarray(mult["x_L"], float), np.asarray(mult["x_U"], float)
        for k in missing[::-1]:  # node k+1 < N: its own interval k+1 is complete already
            if k + 1 >= self.N or np.isnan(defects[k + 1]).any():
                raise ValueError(f"defect {k}'s multiplier cannot be completed: the next is unknown")
            elem = self._element_gradients(lin, local, g, 1.0, ks=[k + 1])[0]
            idx = self.iX[k + 1]
            defects[k] = elem[:self.nx] - zl[idx] + zu[idx]
            g[k * self.nx:(k + 1) * self.nx] = defects[k]
        return {**mult, "g": g}

    def _hessian_block_bfgs(self, y: np.ndarray, lagrange: np.ndarray, obj_factor: float) -> np.ndarray:
        """Update the block BFGS model with the step to ``y`` and return its values."""
        if self.bfgs is None:
            self.start_block_bfgs()
        lin, _ = self.linearize(y)
        _, local = self._gradient(y)
        g_new = self._element_gradients(lin, local, lagrange, obj_factor)
        last = self._bfgs_last
        if last is not None and last[3] == obj_factor:  # restoration phases pose another Lagrangian
            y_old, lin_old, local_old, _ = last
            g_old = self._element_gradients(lin_old, local_old, lagrange, obj_factor)
            step = (np.asarray(y) - y_old)[self._local_cols]
            self.bfgs.update(step, g_new - g_old)
        self._bfgs_last = (np.array(y, dtype=float), lin, local, obj_factor)
        return self._hessian_values(self.bfgs.B)

    def _hessian_values(self, H: np.ndarray) -> np.ndarray:
        """Values in :meth:`hessian_structure`'s order of per-interval blocks H (N, nz, nz)."""
        nz = self.nx + self.nu + 1
        self.hessian_structure()
        tri_i, tri_j = self._hess_tri
        blocks = H[:, :nz - 1, :nz - 1][:, tri_i, tri_j].ravel()
        trow = H[:, -1, :nz - 1].ravel()
        tt = H[:, -1, -1].sum()
        return np.concatenate([blocks, trow, [tt]])

    def hessian(self, y: np.ndarray, obj_factor: float = 1.0, lagrange: np.ndarray | None = None) -> np.ndarray:
        """The Hessian model IPOPT asked for: the block BFGS model once
        :meth:`start_block_bfgs` chose it (needs ``lagrange``), else the Gauss-Newton one."""
        if self.bfgs is not None:
            return self._hessian_block_bfgs(y, lagrange, obj_factor)
        return self._hessian_gauss_newton(y, obj_factor)

    def _hessian_gauss_newton(self, y: np.ndarray, obj_factor: float = 1.0) -> np.ndarray:
        """Gauss-Newton model of the objective's Hessian (scaled variables), as IPOPT's values."""
        return obj_factor * self._hessian_values(self.gauss_newton_blocks(y))

    def gauss_newton_blocks(self, y: np.ndarray) -> np.ndarray:
        """Gauss-Newton model of the objective's Hessian (scaled variables), per interval (N, nz, nz).

        Each cost term describes itself by residuals that are linear in the signal
        samples; with the rollout sensitivities that gives a positive semi-definite
        Hessian from first derivatives only.  Constraint curvature is left out, and a
        residual spanning two intervals is split between them (block-diagonal model).
        """
        self.hessian_structure()
        lin, ev = self.linearize(y)
        N, S, nx, nu = self.N, self.S, self.nx, self.nu
        nz = nx + nu + 1
        pieces_v, pieces_w, pieces_k = [], [], []
        for res in self.problem.cost.residuals(ev.traj):
            R = res.weight.shape[0]
            tot_T = np.zeros(R) if res.dT is None else np.asarray(res.dT, float).copy()
            if res.sample.shape[1]:
                kk = res.sample // S
                ss = res.sample % S
                grads = res.coef[..., None] * lin.dsamples[kk, ss, res.col, :]  # (R, m, nz)
                k_lo = kk.min(axis=1)
                k_hi = kk.max(axis=1)
                in_lo = kk == k_lo[:, None]
                g_lo = np.where(in_lo[..., None], grads, 0.0).sum(axis=1)
                g_hi = np.where(~in_lo[..., None], grads, 0.0).sum(axis=1)
                tot_T += g_lo[:, -1] + g_hi[:, -1]
                cross = k_hi != k_lo
                g_lo[:, -1] = np.where(cross, 0.5, 1.0) * tot_T
                g_hi[:, -1] = 0.5 * tot_T
                pieces_v.append(g_lo)
                pieces_w.append(res.weight)
                pieces_k.append(k_lo)
                if cross.any():
                    pieces_v.append(g_hi[cross])
                    pieces_w.append(res.weight[cross])
                    pieces_k.append(k_hi[cross])
            if res.u_index is not None:
                for e in range(res.u_index.shape[1]):
                    k = res.u_index[:, e] // nu
                    v = np.zeros((R, nz))
                    v[np.arange(R), nx + res.u_index[:, e] % nu] = res.u_coef[:, e]
                    pieces_v.append(v)
                    pieces_w.append(res.weight)
                    pieces_k.append(k)
        H = np.zeros((N, nz, nz))
        if pieces_v:
            V = np.concatenate(pieces_v)
            W = np.concatenate(pieces_w)
            Kp = np.concatenate(pieces_k)
            order = np.argsort(Kp, kind="stable")
            V, W, Kp = V[order], W[order], Kp[order]
            bounds = np.searchsorted(Kp, np.arange(N + 1))
            for k in range(N):
                a, b = bounds[k], bounds[k + 1]
                if b > a:
                    Vk = V[a:b]
                    H[k] = Vk.T @ (W[a:b, None] * Vk)
        # to scaled variables: H_y = diag(s) H_z diag(s)
        s = self.s_local
        H *= s[None, :, None] * s[None, None, :]
        return H

    def defects(self, y: np.ndarray) -> np.ndarray:
        """Unscaled defects (N, nx): F(x_k, u_k, T) - x_{k+1}."""
        ev = self.evaluate(y)
        return ev.intervals.x_end - ev.traj.X[1:]

    def close(self) -> None:
        self.dyn.close()
