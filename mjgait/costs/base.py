"""The frame of cost terms: what a term sees, what it returns, and their weighted sum.

A term sees a :class:`Trajectory` - uniform signal samples over the optimised time span,
the node states, the controls and the final time - and returns its value and gradient
with respect to those (``CostGrad``).  The transcription chains the sample gradient
through the rollout sensitivities, so a term never deals with the NLP variables.

Sample k sits at t = k*dt, k = 0..K-1, with K*dt = T, so (1/T) * integral f dt is the
mean of f over the samples.  Periodic problems (half a gait cycle with left/right
symmetry) continue sample K-1 into the mirrored sample 0; differencing terms (jerk, GRF
rate) use that wrap-around so the cycle has no artificial edge.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..dynamics import SignalLayout
from ..errors import ConfigError
from ..model import Model


@dataclass
class Trajectory:
    """What cost terms see (all SI).  ``samples`` is (K, nsig) with K = N*S."""

    model: Model
    layout: SignalLayout
    samples: np.ndarray
    X: np.ndarray  # (N+1, nx) node states
    U: np.ndarray  # (N, nu) interval controls
    T: float
    substeps: int
    mirror_samples: np.ndarray | None = None  # column permutation continuing the cycle

    @property
    def K(self) -> int:
        return self.samples.shape[0]

    @property
    def dt(self) -> float:
        return self.T / self.K

    @property
    def periodic(self) -> bool:
        return self.mirror_samples is not None

    def col(self, name: str) -> np.ndarray:
        return self.samples[:, self.layout.index(name)]

    def next_samples(self, cols: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """Value of the given columns at the sample after each sample, and the columns
        they were read from (for the gradient).  The last sample continues into the
        mirrored first one (periodic) or is repeated (open-ended: zero difference)."""
        cols = np.asarray(cols)
        nxt = np.empty((self.K, len(cols)))
        nxt[:-1] = self.samples[1:, cols]
        if self.periodic:
            src = self.mirror_samples[cols]
            nxt[-1] = self.samples[0, src]
        else:
            src = cols
            nxt[-1] = self.samples[-1, cols]
        return nxt, src


@dataclass
class CostGrad:
    """Gradient of a term: w.r.t. samples (K, nsig), controls (N, nu), node states, T."""

    samples: np.ndarray | None = None
    U: np.ndarray | None = None
    X: np.ndarray | None = None
    T: float = 0.0


@dataclass
class Residuals:
    """A Gauss-Newton model of a term: its Hessian is approximated by
    sum_j weight_j g_j g_j^T, where g_j is the gradient of the linear residual

        r_j = sum_e coef[j, e] * samples[sample[j, e], col[j, e]]  (+ dT[j] * T),

    i.e. the curvature of the term in its residuals is kept and the curvature of the
    samples as functions of the NLP variables is dropped (a positive semi-definite
    Hessian from first derivatives only).  Controls enter through ``u_index`` (flat
    index into U) with ``u_coef``.
    """

    sample: np.ndarray  # (R, m) int
    col: np.ndarray  # (R, m) int
    coef: np.ndarray  # (R, m)
    weight: np.ndarray  # (R,)
    dT: np.ndarray | None = None  # (R,)
    u_index: np.ndarray | None = None  # (R, mu) int
    u_coef: np.ndarray | None = None  # (R, mu)

    def scaled(self, factor: float) -> Residuals:
        return Residuals(self.sample, self.col, self.coef, self.weight * factor, self.dT, self.u_index, self.u_coef)


class CostTerm:
    """Base class of a cost term.  Subclasses implement ``value_grad`` and set ``name``;
    ``residuals`` (optional) gives a Gauss-Newton Hessian model.

    Binding: the transcription calls :meth:`bind` once per problem, before solving.  It
    checks that the model has what the term needs (:meth:`check`) and caches the signal
    columns the term reads (:meth:`columns`); ``value_grad`` gets them from
    :meth:`cols`, which binds on first use when a term is evaluated directly.
    """

    name = "term"

    def value_grad(self, traj: Trajectory) -> tuple[float, CostGrad]:
        raise NotImplementedError

    def residuals(self, traj: Trajectory) -> Residuals | None:
        return None

    def value(self, traj: Trajectory) -> float:
        return self.value_grad(traj)[0]

    def check(self, model: Model) -> None:
        """Raise ConfigError if the model lacks what the term needs."""

    def columns(self, model: Model, layout: SignalLayout) -> dict:
        """The signal columns the term reads, looked up once (name -> index or array)."""
        return {}

    def bind(self, model: Model, layout: SignalLayout) -> None:
        self.check(model)
        self._bound = (layout.columns, self.columns(model, layout))

    def cols(self, traj: Trajectory) -> dict:
        bound = getattr(self, "_bound", None)
        if bound is None or bound[0] is not traj.layout.columns:
            self.bind(traj.model, traj.layout)
            bound = self._bound
        return bound[1]


def muscle_columns(layout: SignalLayout, model: Model) -> np.ndarray:
    """The activation columns ('a:<muscle>') of the model's muscles, muscle order."""
    return np.array([layout.index(f"a:{m}") for m in model.muscle_names])


def muscle_weight_vector(model: Model, weights: dict[str, float] | None) -> np.ndarray:
    """Per-muscle weights in muscle order from a dict keyed by muscle ('vas_r') or group
    ('vas'), 1 where absent."""
    names = model.muscle_names
    if not weights:
        return np.ones(len(names))
    return np.array([float(weights.get(m, weights.get(m.rsplit("_", 1)[0], 1.0))) for m in names])


def muscle_sensor_columns(layout: SignalLayout, model: Model, prefix: str) -> np.ndarray:
    """Columns of the per-muscle sensors '<prefix>_<muscle>' (len, vel, frc), muscle order."""
    return np.array([layout.index(f"{prefix}_{m}") for m in model.muscle_names])


def require_muscle_sensors(model: Model, prefixes: Sequence[str]) -> None:
    missing = [f"{p}_{m}" for p in prefixes for m in model.muscle_names if f"{p}_{m}" not in model.sensor_slices]
    if missing:
        raise ConfigError(f"model '{model.name}' lacks the muscle sensors {', '.join(missing[:4])}"
                          f"{' ...' if len(missing) > 4 else ''} (regenerate it with scripts/build_gait_model.py)")


@dataclass
class WeightedCost:
    """J = sum_i w_i J_i with a per-term breakdown."""

    terms: list[tuple[float, CostTerm]]

    def __add__(self, other: WeightedCost) -> WeightedCost:
        """Both costs' terms, weights kept: ``j11() + WeightedCost([(0.5, Effort())])``."""
        if not isinstance(other, WeightedCost):
            return NotImplemented
        return WeightedCost(list(self.terms) + list(other.terms))

    def bind(self, model: Model, layout: SignalLayout) -> None:
        """Bind every term (see :meth:`CostTerm.bind`): ConfigError names what a term lacks."""
        for _, term in self.terms:
            term.bind(model, layout)

    def value_grad(self, traj: Trajectory) -> tuple[float, dict[str, float], CostGrad]:
        total = 0.0
        parts: dict[str, float] = {}
        gs = np.zeros_like(traj.samples)
        gU = np.zeros_like(traj.U)
        gX = np.zeros_like(traj.X)
        gT = 0.0
        for w, term in self.terms:
            v, g = term.value_grad(traj)
            parts[term.name] = parts.get(term.name, 0.0) + w * v
            total += w * v
            if g.samples is not None:
                gs += w * g.samples
            if g.U is not None:
                gU += w * g.U
            if g.X is not None:
                gX += w * g.X
            gT += w * g.T
        return total, parts, CostGrad(samples=gs, U=gU, X=gX, T=gT)

    def residuals(self, traj: Trajectory) -> list[Residuals]:
        """Gauss-Newton models of every term that has one, weighted."""
        out = []
        for w, term in self.terms:
            r = term.residuals(traj)
            if r is not None and w:
                out.append(r.scaled(w))
        return out

    def value(self, traj: Trajectory) -> tuple[float, dict[str, float]]:
        total = 0.0
        parts: dict[str, float] = {}
        for w, term in self.terms:
            v = term.value(traj)
            parts[term.name] = parts.get(term.name, 0.0) + w * v
            total += w * v
        return total, parts


def check_weights(what: str, weights: Sequence[float], n: int) -> tuple[float, ...]:
    """n finite, non-negative weights as floats, else ConfigError."""
    w = tuple(weights)
    if len(w) != n:
        raise ConfigError(f"{what} takes {n} weights, got {len(w)}")
    try:
        out = tuple(float(v) for v in w)
    except (TypeError, ValueError):
        raise ConfigError(f"{what} weights must be numbers, got {list(w)}") from None
    if any((not np.isfinite(v)) or v < 0 for v in out):
        raise ConfigError(f"{what} weights must be finite and non-negative, got {list(out)}")
    return out
