"""Tracking terms: measured gait in SD units (the seed's tracking simulation), joint angles
in radians (the arm's Eq. 6.5)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from .base import CostGrad, CostTerm, Residuals, Trajectory


@dataclass
class Track(CostTerm):
    """scale * sum_j w_j mean_k ((y_j(t_k) - ref_j(t_k)) / sd_j(t_k))^2 / sum_j w_j.

    ``targets`` maps a signal expression to (reference values per sample, SD per
    sample).  Expressions: a signal column ('q:knee_angle_r') or '-grf_r:2' for a
    negated sensor component (the GRF on the foot).  Reference arrays must have one
    value per sample (the caller resamples the data onto the optimisation grid).
    ``weights`` (default 1 each) weight the targets, e.g. the 1/3 and 1/2 of Eq. 2.9.
    """

    targets: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    scale: float = 1.0
    weights: dict[str, float] | None = None
    name: str = "tracking"

    def columns(self, model, layout):
        return {expr: layout.index(expr.lstrip("-")) for expr in self.targets}

    def value_grad(self, traj):
        g = np.zeros_like(traj.samples)
        total = 0.0
        w = {e: (self.weights or {}).get(e, 1.0) for e in self.targets}
        wsum = sum(w.values()) or 1.0
        cols = self.cols(traj)
        for expr, (ref, sd) in self.targets.items():
            sign = -1.0 if expr.startswith("-") else 1.0
            col = cols[expr]
            if len(ref) != traj.K or len(sd) != traj.K:
                raise ConfigError(f"tracking target '{expr}' has {len(ref)} samples, trajectory {traj.K}")
            r = (sign * traj.samples[:, col] - ref) / sd
            c = self.scale * w[expr] / wsum
            total += c * float(np.mean(r**2))
            g[:, col] += sign * 2.0 * c * r / sd / traj.K
        return total, CostGrad(samples=g)

    def residuals(self, traj):
        w = {e: (self.weights or {}).get(e, 1.0) for e in self.targets}
        wsum = sum(w.values()) or 1.0
        parts = []
        cols = self.cols(traj)
        for expr, (_, sd) in self.targets.items():
            sign = -1.0 if expr.startswith("-") else 1.0
            col = cols[expr]
            K = traj.K
            parts.append((np.arange(K)[:, None], np.full((K, 1), col), (sign / np.asarray(sd))[:, None],
                          np.full(K, 2.0 * self.scale * w[expr] / wsum / K)))
        return Residuals(*(np.concatenate([p[i] for p in parts]) for i in range(4)))


@dataclass
class AngleTracking(CostTerm):
    """(scale / C) sum_k int (q_k - ref_k)^2 dt over C tracked joint angles in rad (Eq. 6.5).

    ``targets`` maps a signal column ('q:<joint>') to its reference at every sample."""

    targets: dict[str, np.ndarray]
    scale: float = 1.0
    name: str = "tracking"

    def _check(self, traj: Trajectory) -> None:
        for col, ref in self.targets.items():
            if len(ref) != traj.K:
                raise ConfigError(f"tracking target '{col}' has {len(ref)} samples, trajectory {traj.K}")

    def value_grad(self, traj):
        self._check(traj)
        c = self.scale / len(self.targets)
        g = np.zeros_like(traj.samples)
        val = 0.0
        cols = self.cols(traj)
        for name, ref in self.targets.items():
            col = cols[name]
            e = traj.samples[:, col] - ref
            val += c * traj.dt * float(e @ e)
            g[:, col] += 2.0 * c * traj.dt * e
        return val, CostGrad(samples=g, T=val / traj.T)

    def columns(self, model, layout):
        return {name: layout.index(name) for name in self.targets}

    def residuals(self, traj):
        K = traj.K
        cols = np.array([self.cols(traj)[n] for n in self.targets])
        sample = np.tile(np.arange(K), len(cols))[:, None]
        col = np.repeat(cols, K)[:, None]
        w = 2.0 * self.scale / len(cols) * traj.dt
        return Residuals(sample, col, np.ones(col.shape), np.full(K * len(cols), w))
