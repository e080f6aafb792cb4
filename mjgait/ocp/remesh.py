"""A start on another mesh: a solution carried over to N' intervals of S' physics steps.

A multiple-shooting solution integrates N intervals of S equal steps, so it holds its
trajectory at every step (the states before each step, in its samples).  Where the new
mesh has as many steps over the span (N' S' = N S), each new node lies on one of those
steps: its state is the solution's own, the new intervals integrate the same steps with
the same controls (exactly, where each new interval lies inside one old interval), and
the start is as feasible as the solution was and has its cost.  Linear interpolation of
the nodes, as :meth:`Guess.resampled` does, breaks every new interval's defect and,
without multipliers, IPOPT's first steps left the optimum altogether (a 25-interval
optimum at J 2.131 started a 50-interval solve that reached J 13.9 after 10 iterations
and settled at 2.593; docs/performance.md).

Where the new mesh refines the old one (N' = rN) the multipliers carry over too,
in the layout of :class:`~mjgait.ocp.transcription.MultipleShooting` (constraints: N
defects of nx rows, the periodicity's nx rows if any, then each signal bound's N node
rows; variables: the N+1 nodes, the N controls, T).  A defect ending on an old node
keeps its multiplier (the costate there); a new node's defect multiplier is left NaN for
the transcription to complete from the stationarity of the Lagrangian in that node
(:meth:`~mjgait.ocp.transcription.MultipleShooting.complete_multipliers`, one backward
pass), a control's bound multiplier is shared among the r controls that replace it, and the
Hessian model's blocks likewise.  A coarser mesh gets the primal start only: its
intervals average controls that the old mesh held apart, so it starts off its optimum
(50 -> 25 intervals of the library gait: J 2.37 against 2.09, defects 0.1 of the state
scale), where old multipliers do not fit.
"""

from __future__ import annotations

import numpy as np

from .problem import Guess


def remesh(guess: Guess, n_intervals: int, substeps: int, *, periodic_rows: int, signal_bounds: int) -> Guess:
    """``guess`` on ``n_intervals`` intervals of ``substeps`` steps (see the module).  The
    multipliers come along only where the step grids coincide, the new mesh refines the
    old and their lengths fit the layout (``periodic_rows`` of periodicity, that many
    ``signal_bounds``); else the start is primal only."""
    N0, N = guess.U.shape[0], int(n_intervals)
    if N == N0:
        return guess
    steps = guess.steps
    S0 = None if steps is None else (steps.shape[0] - 1) // N0
    if steps is None or steps.shape[0] - 1 != N * substeps or not _steps_fit(guess, S0):
        return guess.resampled(N)
    X = steps[np.arange(N + 1) * substeps].copy()
    per_step = np.repeat(np.asarray(guess.U, float), S0, axis=0)  # the control of every step
    U = per_step.reshape(N, substeps, -1).mean(axis=1)  # the mean over the new interval's steps
    mult = None
    if guess.multipliers and N % N0 == 0:
        mult = _refined_multipliers(guess.multipliers, N0, N // N0, X.shape[1], U.shape[1], periodic_rows,
                                    signal_bounds)
    return Guess(X=X, U=U, T=float(guess.T), multipliers=mult, steps=steps)


def _steps_fit(guess: Guess, S0: int) -> bool:
    """Whether ``guess.steps`` is the trajectory of its nodes (a guess whose nodes were edited
    after :meth:`Solution.as_guess` keeps stale steps: then its nodes are what counts)."""
    steps = guess.steps
    return steps.shape[0] - 1 == S0 * guess.U.shape[0] and np.array_equal(steps[::S0], np.asarray(guess.X))


def _refined_multipliers(m: dict, N0: int, r: int, nx: int, nu: int, periodic_rows: int, nsb: int) -> dict | None:
    """``m`` of N0 intervals on r N0 (old nodes are every r-th new node); None where its
    lengths do not fit the layout."""
    g0, zl0, zu0 = (np.asarray(m.get(k, ()), float) for k in ("g", "x_L", "x_U"))
    n0 = (N0 + 1) * nx + N0 * nu + 1
    if len(g0) != N0 * nx + periodic_rows + nsb * N0 or len(zl0) != n0 or len(zu0) != n0:
        return None
    N = r * N0
    defects = np.full((N, nx), np.nan)  # completed by the transcription
    defects[r - 1::r] = g0[:N0 * nx].reshape(N0, nx)  # the sub-interval that ends on an old node
    bounds = np.zeros((nsb, N))
    bounds[:, ::r] = g0[N0 * nx + periodic_rows:].reshape(nsb, N0)
    nodes = np.arange(N + 1) / r
    lo, hi = np.floor(nodes).astype(int), np.ceil(nodes).astype(int)

    def variables(z: np.ndarray) -> np.ndarray:
        zx = z[:(N0 + 1) * nx].reshape(N0 + 1, nx)
        zx = np.minimum(zx[lo], zx[hi])  # a new node between two old ones: active only where both are
        zu = np.repeat(z[(N0 + 1) * nx:-1].reshape(N0, nu), r, axis=0) / r  # each control's share
        return np.concatenate([zx.ravel(), zu.ravel(), z[-1:]])

    out = {"g": np.concatenate([defects.ravel(), g0[N0 * nx:N0 * nx + periodic_rows], bounds.ravel()]),
           "x_L": variables(zl0), "x_U": variables(zu0)}
    if m.get("hessian") is not None:  # each interval's curvature shared among its r parts
        out["hessian"] = np.repeat(np.asarray(m["hessian"], float), r, axis=0) / r
    return out


def remap_controls(mult: dict, n_intervals: int, nx: int, source: list[int | None]) -> dict | None:
    """Multipliers of a solve with other actuators, onto a model whose actuator ``i`` was the
    source's ``source[i]`` (None: new, its bound multipliers 0) and whose states are the
    source's: the constraint multipliers stay; the Hessian model's blocks, sized by the
    actuators, are left to start afresh.  None where the lengths do not fit."""
    N = int(n_intervals)
    zl, zu = (np.asarray(mult.get(k, ()), float) for k in ("x_L", "x_U"))
    n_nodes = (N + 1) * nx
    nu0 = (len(zl) - n_nodes - 1) / N
    if "g" not in mult or len(zu) != len(zl) or nu0 != int(nu0) or nu0 < 1:
        return None
    known = [i for i in source if i is not None]
    if known and max(known) >= nu0:
        return None

    def controls(z: np.ndarray) -> np.ndarray:
        zu0 = z[n_nodes:-1].reshape(N, int(nu0))
        out = np.zeros((N, len(source)))
        for i, j in enumerate(source):
            if j is not None:
                out[:, i] = zu0[:, j]
        return np.concatenate([z[:n_nodes], out.ravel(), z[-1:]])

    return {"g": np.asarray(mult["g"], float).copy(), "x_L": controls(zl), "x_U": controls(zu)}
