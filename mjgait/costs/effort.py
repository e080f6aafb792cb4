"""Effort terms: activations and muscle stresses (seed J2-J4, J6-J11, J13; the arm's Eq. 6.5-6.6)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..model import SPECIFIC_TENSION, Model
from .base import (
    CostGrad,
    CostTerm,
    Residuals,
    Trajectory,
    check_weights,
    muscle_columns,
    muscle_sensor_columns,
    muscle_weight_vector,
    require_muscle_sensors,
)

MUSCLE_WEIGHT_GROUPS = ("bfsh", "gmax", "il", "rf", "vas", "gas", "sol", "dor")
"""Order of the 8 free per-muscle weights of J5-J7 and J13 (left = right)."""
HAM_WEIGHT = 10.0  # the hamstrings' weight, fixed (seed ch. 3, before Eq. 3.9)


def group_weights(weights: Sequence[float]) -> dict[str, float]:
    """The 8 free weights (order :data:`MUSCLE_WEIGHT_GROUPS`) plus HAM = 10 as a dict."""
    w = check_weights("muscle weights", weights, len(MUSCLE_WEIGHT_GROUPS))
    return {"ham": HAM_WEIGHT, **dict(zip(MUSCLE_WEIGHT_GROUPS, w))}



@dataclass
class Effort(CostTerm):
    """(scale/T) * sum_i w_i * integral a_i^p dt  (J2: p=3, scale=1; J11's first term:
    scale 10).  Optional per-muscle weights (left = right) for J5–J7/J13."""

    exponent: float = 3.0
    scale: float = 1.0
    muscle_weights: dict[str, float] | None = None
    name: str = "effort"

    def columns(self, model, layout):
        return {"act": muscle_columns(layout, model)}

    def value_grad(self, traj):
        cols = self.cols(traj)["act"]
        a = np.clip(traj.samples[:, cols], 0.0, None)
        w = self._weights(traj.model)
        f = a ** self.exponent
        val = self.scale * float(np.mean(f @ w))
        g = np.zeros_like(traj.samples)
        g[:, cols] = self.scale / traj.K * self.exponent * a ** (self.exponent - 1) * w
        return val, CostGrad(samples=g)

    def residuals(self, traj):
        cols = self.cols(traj)["act"]
        K, n = traj.K, len(cols)
        a = np.clip(traj.samples[:, cols], 0.0, None)
        p = self.exponent
        curv = self.scale / K * p * (p - 1) * a ** max(p - 2, 0.0) * self._weights(traj.model)
        sample = np.repeat(np.arange(K), n)[:, None]
        col = np.tile(cols, K)[:, None]

        return Residuals(sample, col, np.ones_like(col, dtype=float), curv.ravel())

    def _weights(self, model: Model) -> np.ndarray:
        return muscle_weight_vector(model, self.muscle_weights)


@dataclass
class ScaleFreeEffort(Effort):
    """scale * ((1/T) sum_i w_i integral a_i^p dt)^(3/p): an :class:`Effort` of exponent p
    brought to the size of a^3 (J2) whatever p, with the same minimiser when it is the only
    term (a power of a positive number is monotone).  With other terms beside it (the
    walking problems' swing-contact penalty), plain a^p vanishes as p grows — activations
    lie below 1 — and those terms then shape the gait; this form keeps the effort in charge.
    At p = 3 it is J2's term exactly."""

    name: str = "effort_scale_free"

    def _inner(self, traj) -> tuple[Effort, float, CostGrad, float]:
        """The plain a^p term, its mean and gradient, and the outer power's slope there."""
        inner = Effort(exponent=self.exponent, scale=1.0, muscle_weights=self.muscle_weights)
        mean, g = inner.value_grad(traj)
        mean = max(mean, 1e-300)
        q = 3.0 / self.exponent
        return inner, mean, g, self.scale * q * mean ** (q - 1.0)

    def value_grad(self, traj):
        _, mean, g, slope = self._inner(traj)
        return self.scale * mean ** (3.0 / self.exponent), CostGrad(samples=g.samples * slope)

    def residuals(self, traj):
        # the curvature of the inner mean, scaled by the outer power's slope (its own
        # curvature, negative for p > 3, is dropped: the model stays positive semi-definite)
        inner, _, _, slope = self._inner(traj)
        return inner.residuals(traj).scaled(slope)


@dataclass
class MuscleMeanEffort(Effort):
    """(scale/m) * (1/T) sum_i w_i integral a_i^p dt with m the number of muscles: the
    first term of J8-J10 (seed Eq. 3.12-3.14, scale 10, p 3; m = 18 for gait2d)."""

    def _per_muscle(self, model: Model) -> Effort:
        return Effort(exponent=self.exponent, scale=self.scale / len(model.muscle_names),
                      muscle_weights=self.muscle_weights, name=self.name)

    def value_grad(self, traj):
        return self._per_muscle(traj.model).value_grad(traj)

    def residuals(self, traj):
        return self._per_muscle(traj.model).residuals(traj)


@dataclass
class Stress(CostTerm):
    """scale * (1/T) sum_i w_i integral (F_i / (PCSA_i * stress_unit))^p dt  (seed J3,
    Eq. 3.7: p = 3, w = 1; J7, Eq. 3.11: per-muscle weights).

    F_i is the muscle's contraction force, -(the 'frc_<muscle>' sensor) since MuJoCo
    reports a pulling muscle's force as negative; it is clipped at 0 (a muscle cannot
    push; MuJoCo's never does).  The seed gives no units; stresses here are measured in
    units of the specific tension (``stress_unit`` = 60 N/cm^2, so F/(PCSA*unit) = F/F0):
    a fully active isometric muscle at L0 scores 1, like a_i^3 in J2, instead of
    (6e5 Pa)^3 = 2e17 in SI, which would swamp the walking problem's regularisers.
    ``stress_unit=1`` gives the literal SI value (Pa^3).
    """

    exponent: float = 3.0
    scale: float = 1.0
    stress_unit: float = SPECIFIC_TENSION
    muscle_weights: dict[str, float] | None = None
    name: str = "stress"

    def __post_init__(self):
        if not (np.isfinite(self.exponent) and self.exponent >= 1.0):
            raise ConfigError(f"stress exponent must be finite and >= 1, got {self.exponent}")
        if not (np.isfinite(self.stress_unit) and self.stress_unit > 0):
            raise ConfigError(f"stress unit must be positive, got {self.stress_unit}")

    def check(self, model: Model) -> None:
        require_muscle_sensors(model, ("frc",))

    def columns(self, model, layout):
        return {"frc": muscle_sensor_columns(layout, model, "frc")}

    def _parts(self, traj: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        cols = self.cols(traj)["frc"]
        denom = traj.model.muscle_params.pcsa * self.stress_unit  # N per unit stress
        x = np.clip(-traj.samples[:, cols], 0.0, None) / denom  # (K, n) stresses
        return cols, denom, x, muscle_weight_vector(traj.model, self.muscle_weights)

    def value_grad(self, traj):
        cols, denom, x, w = self._parts(traj)
        p = self.exponent
        val = self.scale * float(np.mean((x**p) @ w))
        g = np.zeros_like(traj.samples)
        g[:, cols] = -self.scale / traj.K * p * x ** (p - 1) * w / denom
        return val, CostGrad(samples=g)

    def residuals(self, traj):
        """Exact curvature of the (separable) term in each force sample, like Effort."""
        cols, denom, x, w = self._parts(traj)
        K, n = traj.K, len(cols)
        p = self.exponent
        curv = self.scale / K * p * (p - 1) * x ** max(p - 2, 0.0) * w / denom**2
        sample = np.repeat(np.arange(K), n)[:, None]
        col = np.tile(cols, K)[:, None]
        return Residuals(sample, col, np.ones_like(col, dtype=float), curv.ravel())


@dataclass
class SquaredActivation(CostTerm):
    """scale * sum_i int a_i^2 dt over the muscles (seed Eq. 6.6, the arm's predictive cost;
    scale = 1/m gives Eq. 6.5's effort).  A quadratic: its Gauss-Newton residuals are exact."""

    scale: float = 1.0
    name: str = "activation_squared"

    def columns(self, model, layout):
        return {"act": muscle_columns(layout, model)}

    def value_grad(self, traj):
        cols = self.cols(traj)["act"]
        a = traj.samples[:, cols]
        val = self.scale * traj.dt * float(np.sum(a**2))
        g = np.zeros_like(traj.samples)
        g[:, cols] = 2.0 * self.scale * traj.dt * a
        return val, CostGrad(samples=g, T=val / traj.T)  # int ~ dt * sum, dt = T / K

    def residuals(self, traj):
        cols = self.cols(traj)["act"]
        K, n = traj.K, len(cols)
        sample = np.repeat(np.arange(K), n)[:, None]
        col = np.tile(cols, K)[:, None]
        return Residuals(sample, col, np.ones(col.shape), np.full(K * n, 2.0 * self.scale * traj.dt))
