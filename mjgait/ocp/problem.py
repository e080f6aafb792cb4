"""The optimal control problem statement, independent of its transcription."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..costs import WeightedCost
from ..errors import ConfigError
from ..model import Model


@dataclass(frozen=True)
class Periodicity:
    """End condition x_N = x_0[perm] + advance * T.

    ``perm`` is a state permutation (the left/right mirror for a half gait cycle, the
    identity for a full one); ``advance`` maps state indices to a rate (e.g. pelvis_tx
    advances by speed * T).  ``sample_perm`` continues signal samples across the end
    (costs that difference consecutive samples use it); ``sample_advance`` gives the
    signal columns that advance with it (fore-aft positions), so the full period can be
    rebuilt from the optimised part.
    """

    perm: np.ndarray
    advance: dict[int, float] = field(default_factory=dict)
    sample_perm: np.ndarray | None = None
    sample_advance: dict[int, float] = field(default_factory=dict)  # column -> rate (x T)


def substeps_for(n_intervals: int, steps: int) -> int:
    """Physics steps per interval that give at least ``steps`` steps over the span."""
    if not (isinstance(n_intervals, int) and n_intervals >= 1):
        raise ConfigError(f"need at least one interval, got {n_intervals!r}")
    return max(1, math.ceil(steps / n_intervals - 1e-9))


def default_state_scale(model: Model) -> np.ndarray:
    """Typical magnitudes of [qpos, qvel, act]: 0.5 rad or m, 5 rad/s or m/s, 0.5 for an
    activation, 0.2 for a compliant fibre length / L0."""
    s = np.concatenate([np.full(model.nq, 0.5), np.full(model.nv, 5.0), np.full(model.na, 0.5)])
    s[model.fibre_indices] = 0.2
    return s


NodeSelector = str | int | Sequence[int]
"""Which nodes a bound holds at: 'first', 'last', 'all', a node index (negative counts
from the end) or a sequence of indices."""


@dataclass(frozen=True)
class NodeBounds:
    """lower <= x_k <= upper at the selected nodes (full state vectors; use the problem's
    all-node bounds where a component is free).  Later entries override earlier ones."""

    nodes: NodeSelector
    lower: np.ndarray
    upper: np.ndarray

    def indices(self, n_nodes: int) -> np.ndarray:
        sel = self.nodes
        if isinstance(sel, str):
            if sel not in ("first", "last", "all"):
                raise ConfigError(f"unknown node selector {sel!r}; use 'first', 'last', 'all' or indices")
            return {"first": np.array([0]), "last": np.array([n_nodes - 1]), "all": np.arange(n_nodes)}[sel]
        idx = np.atleast_1d(np.asarray(sel))
        if idx.dtype.kind not in "iu" or np.any(idx < -n_nodes) or np.any(idx >= n_nodes):
            raise ConfigError(f"node indices {idx.tolist()} are not within 0..{n_nodes - 1}")
        return np.mod(idx, n_nodes)


@dataclass(frozen=True)
class SignalBound:
    """lower <= signal column <= upper at every node (sample s = 0 of each interval)."""

    column: str
    lower: float
    upper: float
    scale: float = 1.0


@dataclass(frozen=True)
class Guess:
    """Node states X (N+1, nx), interval controls U (N, nu) and final time T; optionally
    the multipliers of a previous solve of the same NLP layout (for dual warm starts) and
    the states at every physics step of the trajectory, ``steps`` (N S + 1, nx), which let
    a transcription on another mesh start on that very trajectory (:mod:`.remesh`)."""

    X: np.ndarray
    U: np.ndarray
    T: float
    multipliers: dict[str, np.ndarray] | None = None
    steps: np.ndarray | None = None

    def check(self, model: Model, n_intervals: int) -> None:
        X, U = np.asarray(self.X), np.asarray(self.U)
        if X.shape != (n_intervals + 1, model.nx) or U.shape != (n_intervals, model.nu):
            raise ConfigError(f"guess has X {X.shape}, U {U.shape}; expected "
                              f"{(n_intervals + 1, model.nx)} and {(n_intervals, model.nu)}")
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(U)) and np.isfinite(self.T)):
            raise ConfigError("guess contains NaN or infinite values")
        if self.T <= 0:
            raise ConfigError(f"guess final time must be positive, got {self.T}")

    def resampled(self, n_intervals: int) -> Guess:
        """The nodes interpolated linearly in time onto another grid (controls held), primal
        only; a transcription carries a guess with ``steps`` over more exactly (:mod:`.remesh`)."""
        N0 = self.U.shape[0]
        if n_intervals == N0:
            return self
        t0 = np.linspace(0.0, 1.0, N0 + 1)
        t1 = np.linspace(0.0, 1.0, n_intervals + 1)
        X = np.stack([np.interp(t1, t0, self.X[:, i]) for i in range(self.X.shape[1])], axis=1)
        mid = (t1[:-1] + t1[1:]) / 2
        k = np.minimum((mid * N0).astype(int), N0 - 1)
        return Guess(X=X, U=self.U[k].copy(), T=self.T)  # multipliers do not carry over


@dataclass
class Problem:
    """min_{x, u, T} cost  s.t.  x_{k+1} = F(x_k, u_k, T), bounds, periodicity, signal bounds.

    ``x_lower``/``x_upper`` bound every node; ``node_bounds`` replace them at chosen nodes
    (:meth:`bound_nodes`: an initial state, pelvis_tx(0) = 0, a final posture).  The
    transcription binds ``cost`` to the model (every term checked, its columns cached)
    before solving.
    """

    model: Model
    n_intervals: int
    substeps: int
    cost: WeightedCost
    x_lower: np.ndarray
    x_upper: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray
    T_bounds: tuple[float, float]
    periodicity: Periodicity | None = None
    node_bounds: list[NodeBounds] = field(default_factory=list)
    signal_bounds: list[SignalBound] = field(default_factory=list)
    x_scale: np.ndarray | None = None
    u_scale: np.ndarray | None = None
    T_scale: float = 1.0
    name: str = "problem"

    def bound_nodes(self, nodes: NodeSelector, lower: np.ndarray, upper: np.ndarray) -> Problem:
        """Add bounds on the selected nodes (over any earlier ones); returns the problem."""
        self.node_bounds.append(NodeBounds(nodes, np.asarray(lower, float).copy(), np.asarray(upper, float).copy()))
        return self

    def state_bounds_at(self, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of every node (n_nodes, nx): the all-node bounds with node_bounds applied."""
        lo = np.tile(np.asarray(self.x_lower, float), (n_nodes, 1))
        hi = np.tile(np.asarray(self.x_upper, float), (n_nodes, 1))
        for nb in self.node_bounds:
            k = nb.indices(n_nodes)
            lo[k] = nb.lower
            hi[k] = nb.upper
        return lo, hi

    def validate(self) -> None:
        m = self.model
        if self.n_intervals < 1 or self.substeps < 1:
            raise ConfigError("n_intervals and substeps must be at least 1")
        for label, lo, hi, n in (("state", self.x_lower, self.x_upper, m.nx),
                                 ("control", self.u_lower, self.u_upper, m.nu)):
            lo, hi = np.asarray(lo, float), np.asarray(hi, float)
            if lo.shape != (n,) or hi.shape != (n,):
                raise ConfigError(f"{label} bounds must have {n} entries")
            bad = np.flatnonzero(lo > hi)
            if bad.size:
                raise ConfigError(f"{label} bounds inverted at index {bad.tolist()}")
        for nb in self.node_bounds:
            lo, hi = np.asarray(nb.lower, float), np.asarray(nb.upper, float)
            if lo.shape != (m.nx,) or hi.shape != (m.nx,):
                raise ConfigError(f"node bounds at {nb.nodes!r} must have {m.nx} entries")
            nb.indices(self.n_intervals + 1)
            bad = np.flatnonzero(lo > hi)
            if bad.size:
                raise ConfigError(f"state bounds at node(s) {nb.nodes!r} inverted at index {bad.tolist()}")
        lo, hi = self.T_bounds
        if not (0 < lo <= hi):
            raise ConfigError(f"final-time bounds must satisfy 0 < lower <= upper, got {self.T_bounds}")
        for sb in self.signal_bounds:
            if sb.lower > sb.upper:
                raise ConfigError(f"signal bound on '{sb.column}' inverted")
