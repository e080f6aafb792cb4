"""Stability and smoothness terms: CoM and head over the base of support, CoM jerk, GRF
rates (seed J8-J13)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import CostGrad, CostTerm, Residuals, Trajectory


def smooth_max(x: np.ndarray, width: float, axis: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Log-sum-exp maximum (exceeds the max by at most width*log(n)) and its weights."""
    z = x / width
    zmax = z.max(axis=axis, keepdims=True)
    e = np.exp(z - zmax)
    s = e.sum(axis=axis, keepdims=True)
    val = width * (np.log(s) + zmax)
    return np.squeeze(val, axis), e / s


@dataclass
class BaseOfSupport(CostTerm):
    """scale * (1/T) integral (p_x - midBoS_x)^2 dt, p = CoM ('com') or head ('head').

    midBoS_x is the fore-aft centre of the extended base of support: the midpoint of the
    rearmost and foremost of the feet's heel and toe points, both feet, in or out of
    contact, so it is continuous through swing (seed Eq. 2.7).  The extremes are smooth
    (log-sum-exp, ``width`` metres) so the term is differentiable.
    """

    point: str = "com"
    scale: float = 0.1
    width: float = 0.01
    feet: tuple[str, ...] = ("heel_r", "toe_r", "heel_l", "toe_l")
    name: str = ""

    def __post_init__(self):
        if not self.name:
            self.name = f"{self.point}_bos"

    def columns(self, model, layout):
        return {"feet": np.array([layout.index(f"{f}:0") for f in self.feet]),
                "point": layout.index(f"{self.point}:0")}

    def value_grad(self, traj):
        c = self.cols(traj)
        fcols, pcol = c["feet"], c["point"]
        fx = traj.samples[:, fcols]
        hi, whi = smooth_max(fx, self.width)
        lo_neg, wlo = smooth_max(-fx, self.width)
        mid = 0.5 * (hi - lo_neg)
        r = traj.samples[:, pcol] - mid
        val = self.scale * float(np.mean(r**2))
        c = 2.0 * self.scale / traj.K * r
        g = np.zeros_like(traj.samples)
        g[:, pcol] += c
        g[:, fcols] += -0.5 * c[:, None] * (whi + wlo)
        return val, CostGrad(samples=g)

    def residuals(self, traj):
        c = self.cols(traj)
        fcols, pcol = c["feet"], c["point"]
        fx = traj.samples[:, fcols]
        _, whi = smooth_max(fx, self.width)
        _, wlo = smooth_max(-fx, self.width)
        K = traj.K
        col = np.concatenate([np.full((K, 1), pcol), np.tile(fcols, (K, 1))], axis=1)
        coef = np.concatenate([np.ones((K, 1)), -0.5 * (whi + wlo)], axis=1)
        sample = np.repeat(np.arange(K)[:, None], col.shape[1], axis=1)
        return Residuals(sample, col, coef, np.full(K, 2.0 * self.scale / K))


# ---------------------------------------------------------------- smoothness
@dataclass
class _ForceRate(CostTerm):
    """scale * (1/T) integral |d(sum of the feet's force on axis)/dt / norm|^p dt, the rate
    taken between consecutive samples of the contact force sensors (force on the floor,
    hence the sign).  Subclasses say the norm, the exponent and the name's prefix."""

    axis: int = 0
    scale: float = 1e-6
    sensors: tuple[str, ...] = ("grf_r", "grf_l")
    name: str = ""
    PREFIX = ""

    def __post_init__(self):
        if not self.name:
            self.name = self.PREFIX + {0: "x", 1: "y", 2: "z"}[self.axis]

    def columns(self, model, layout):
        return {"force": np.array([layout.index(f"{s}:{self.axis}") for s in self.sensors])}

    def _norm(self, model) -> float:
        raise NotImplementedError

    def _exponent(self) -> float:
        return 2.0

    def value_grad(self, traj):
        cols = self.cols(traj)["force"]
        norm = self._norm(traj.model)
        f = traj.samples[:, cols]
        nxt, src = traj.next_samples(cols)
        rate = -(nxt - f).sum(axis=1) / (traj.dt * norm)  # force on the body = -sensor
        d = 1.0 / (traj.dt * norm)  # d rate / d f_k (per column); d/d next = -d
        p = self._exponent()
        if p == 2.0:
            val = self.scale * float(np.mean(rate**2))
            c = 2.0 * self.scale / traj.K * rate  # d val / d rate
        else:
            val = self.scale * float(np.mean(np.abs(rate) ** p))
            c = self.scale / traj.K * p * np.abs(rate) ** (p - 1) * np.sign(rate)
        g = np.zeros_like(traj.samples)
        g[:, cols] += (c * d)[:, None]
        g[1:, cols] -= (c[:-1] * d)[:, None]
        g[0, src] -= c[-1] * d
        # d val / d T: rate ∝ 1/dt ∝ 1/T, val ∝ rate^p -> -p val / T
        return val, CostGrad(samples=g, T=-p * val / traj.T)

    def residuals(self, traj):
        if self._exponent() != 2.0:
            return None
        return _difference_residuals(traj, self.cols(traj)["force"], 1.0 / (traj.dt * self._norm(traj.model)),
                                     2.0 * self.scale / traj.K)


@dataclass
class ComJerk(_ForceRate):
    """scale * (1/T) integral (d^3 CoM_axis / dt^3)^2 dt  (J8, J11).

    The only external forces are gravity and the ground reaction, so the CoM jerk is
    d(GRF_total)/dt / M: the rate of the summed contact force over the body mass, which
    avoids differentiating a position three times.
    """

    PREFIX = "com_jerk_"

    def _norm(self, model) -> float:
        return model.total_mass


@dataclass
class GrfRate(_ForceRate):
    """scale * (1/T) integral |d(GRF_axis)/dt / norm|^p dt for J9 (p=2, norm = Mg)
    and J10 (p=4).  Uses the summed force of both feet."""

    axis: int = 2
    exponent: float = 2.0
    scale: float = 1e-7
    normalise_by_weight: bool = True
    PREFIX = "grf_rate_"

    def _norm(self, model) -> float:
        return model.weight if self.normalise_by_weight else 1.0

    def _exponent(self) -> float:
        return self.exponent


def _difference_residuals(traj: Trajectory, cols: np.ndarray, gain: float, weight: float) -> Residuals:
    """Residuals r_k = -gain * sum_cols (f_{k+1} - f_k) (a rate of the summed force),
    continuing across the period end like Trajectory.next_samples."""
    K, n = traj.K, len(cols)
    nxt = np.arange(1, K + 1)
    nxt_cols = np.tile(cols, (K, 1))
    if traj.periodic:
        nxt[-1] = 0
        nxt_cols[-1] = traj.mirror_samples[cols]
    else:
        nxt[-1] = K - 1
    sample = np.concatenate([np.repeat(np.arange(K)[:, None], n, axis=1), np.repeat(nxt[:, None], n, axis=1)], axis=1)
    col = np.concatenate([np.tile(cols, (K, 1)), nxt_cols], axis=1)
    coef = np.concatenate([np.full((K, n), gain), np.full((K, n), -gain)], axis=1)
    f = traj.samples[:, cols].sum(axis=1)
    fn = np.array([traj.samples[nxt[k], nxt_cols[k]].sum() for k in range(K)])
    dT = -(-gain * (fn - f)) / traj.T  # r ∝ 1/T
    return Residuals(sample, col, coef, np.full(K, weight), dT=dT)
