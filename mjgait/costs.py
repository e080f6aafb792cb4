"""Cost terms: small composable objects, combined as J = sum_i w_i J_i.

A term sees a :class:`Trajectory` — uniform signal samples over the optimised time span,
the node states, the controls and the final time — and returns its value and gradient
with respect to those (``CostGrad``).  The transcription chains the sample gradient
through the rollout sensitivities, so a term never deals with the NLP variables.

Sample k sits at t = k*dt, k = 0..K-1, with K*dt = T, so (1/T) * integral f dt is the
mean of f over the samples.  Periodic problems (half a gait cycle with left/right
symmetry) continue sample K-1 into the mirrored sample 0; differencing terms (jerk, GRF
rate) use that wrap-around so the cycle has no artificial edge.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .dynamics import SignalLayout
from .errors import ConfigError
from .metabolics import (
    MetabolicsOptions,
    MuscleCurves,
    fast_twitch_fractions,
    model_muscle_rates,
    sample_inputs,
)
from .model import SPECIFIC_TENSION, Model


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
    """Base class.  Subclasses implement ``value_grad`` and set ``name``; ``residuals``
    (optional) gives a Gauss-Newton Hessian model."""

    name = "term"

    def value_grad(self, traj: Trajectory) -> tuple[float, CostGrad]:
        raise NotImplementedError

    def residuals(self, traj: Trajectory) -> Residuals | None:
        return None

    def value(self, traj: Trajectory) -> float:
        return self.value_grad(traj)[0]

    def check(self, model: Model) -> None:
        """Raise ConfigError if the model lacks what the term needs."""


def _muscle_cols(traj_or_layout, model: Model) -> np.ndarray:
    layout = traj_or_layout.layout if isinstance(traj_or_layout, Trajectory) else traj_or_layout
    return np.array([layout.index(f"a:{m}") for m in model.muscle_names])


# ---------------------------------------------------------------- effort
@dataclass
class Effort(CostTerm):
    """(scale/T) * sum_i w_i * integral a_i^p dt  (J2: p=3, scale=1; J11's first term:
    scale 10).  Optional per-muscle weights (left = right) for J5–J7/J13."""

    exponent: float = 3.0
    scale: float = 1.0
    muscle_weights: dict[str, float] | None = None
    name: str = "effort"

    def value_grad(self, traj):
        cols = _muscle_cols(traj, traj.model)
        a = np.clip(traj.samples[:, cols], 0.0, None)
        w = self._weights(traj.model)
        f = a ** self.exponent
        val = self.scale * float(np.mean(f @ w))
        g = np.zeros_like(traj.samples)
        g[:, cols] = self.scale / traj.K * self.exponent * a ** (self.exponent - 1) * w
        return val, CostGrad(samples=g)

    def residuals(self, traj):
        cols = _muscle_cols(traj, traj.model)
        K, n = traj.K, len(cols)
        a = np.clip(traj.samples[:, cols], 0.0, None)
        p = self.exponent
        curv = self.scale / K * p * (p - 1) * a ** max(p - 2, 0.0) * self._weights(traj.model)
        sample = np.repeat(np.arange(K), n)[:, None]
        col = np.tile(cols, K)[:, None]

        return Residuals(sample, col, np.ones_like(col, dtype=float), curv.ravel())

    def _weights(self, model: Model) -> np.ndarray:
        if not self.muscle_weights:
            return np.ones(len(model.muscle_names))
        w = []
        for m in model.muscle_names:
            group = m.rsplit("_", 1)[0]
            w.append(self.muscle_weights.get(m, self.muscle_weights.get(group, 1.0)))
        return np.asarray(w, dtype=float)


# ---------------------------------------------------------------- stability (J11)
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

    def value_grad(self, traj):
        L = traj.layout
        fcols = np.array([L.index(f"{f}:0") for f in self.feet])
        pcol = L.index(f"{self.point}:0")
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
        L = traj.layout
        fcols = np.array([L.index(f"{f}:0") for f in self.feet])
        pcol = L.index(f"{self.point}:0")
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
class ComJerk(CostTerm):
    """scale * (1/T) integral (d^3 CoM_axis / dt^3)^2 dt  (J8, J11).

    The only external forces are gravity and the ground reaction, so the CoM jerk is
    d(GRF_total)/dt / M; it is taken from consecutive samples of the feet's contact
    force sensors ('grf_r', 'grf_l': force on the floor, hence the sign), which avoids
    differentiating a position three times.
    """

    axis: int = 0  # 0 fore-aft (x), 2 vertical (z)
    scale: float = 1e-6
    sensors: tuple[str, ...] = ("grf_r", "grf_l")
    name: str = ""

    def __post_init__(self):
        if not self.name:
            self.name = "com_jerk_" + {0: "x", 1: "y", 2: "z"}[self.axis]

    def value_grad(self, traj):
        L = traj.layout
        cols = np.array([L.index(f"{s}:{self.axis}") for s in self.sensors])
        mass = traj.model.total_mass
        f = traj.samples[:, cols]
        nxt, src = traj.next_samples(cols)
        # force on the body = -sensor; jerk = d/dt (sum of body forces) / M
        jerk = -(nxt - f).sum(axis=1) / (traj.dt * mass)
        val = self.scale * float(np.mean(jerk**2))
        c = 2.0 * self.scale / traj.K * jerk  # dval/djerk
        djerk_df = 1.0 / (traj.dt * mass)  # d jerk / d f_k (per column); d/d nxt = -that
        g = np.zeros_like(traj.samples)
        g[:, cols] += (c * djerk_df)[:, None]
        g[1:, cols] -= (c[:-1] * djerk_df)[:, None]
        g[0, src] -= c[-1] * djerk_df
        # d val / d T: jerk ∝ 1/dt ∝ 1/T, val ∝ jerk^2 -> -2 val / T
        return val, CostGrad(samples=g, T=-2.0 * val / traj.T)

    def residuals(self, traj):
        return _difference_residuals(traj, self.sensors, self.axis, 1.0 / (traj.dt * traj.model.total_mass),
                                     2.0 * self.scale / traj.K)


@dataclass
class GrfRate(CostTerm):
    """scale * (1/T) integral |d(GRF_axis)/dt / norm|^p dt for J9 (p=2, norm = Mg)
    and J10 (p=4).  Uses the summed force of both feet."""

    axis: int = 2
    exponent: float = 2.0
    scale: float = 1e-7
    normalise_by_weight: bool = True
    sensors: tuple[str, ...] = ("grf_r", "grf_l")
    name: str = ""

    def __post_init__(self):
        if not self.name:
            self.name = "grf_rate_" + {0: "x", 1: "y", 2: "z"}[self.axis]

    def value_grad(self, traj):
        L = traj.layout
        cols = np.array([L.index(f"{s}:{self.axis}") for s in self.sensors])
        norm = traj.model.weight if self.normalise_by_weight else 1.0
        f = traj.samples[:, cols]
        nxt, src = traj.next_samples(cols)
        rate = -(nxt - f).sum(axis=1) / (traj.dt * norm)
        p = self.exponent
        val = self.scale * float(np.mean(np.abs(rate) ** p))
        c = self.scale / traj.K * p * np.abs(rate) ** (p - 1) * np.sign(rate)
        d = 1.0 / (traj.dt * norm)
        g = np.zeros_like(traj.samples)
        g[:, cols] += (c * d)[:, None]
        g[1:, cols] -= (c[:-1] * d)[:, None]
        g[0, src] -= c[-1] * d
        return val, CostGrad(samples=g, T=-p * val / traj.T)

    def residuals(self, traj):
        if self.exponent != 2.0:
            return None
        norm = traj.model.weight if self.normalise_by_weight else 1.0
        return _difference_residuals(traj, self.sensors, self.axis, 1.0 / (traj.dt * norm),
                                     2.0 * self.scale / traj.K)


def _difference_residuals(traj: Trajectory, sensors, axis: int, gain: float, weight: float) -> Residuals:
    """Residuals r_k = -gain * sum_sensors (f_{k+1} - f_k) (a rate of the summed force),
    continuing across the period end like Trajectory.next_samples."""
    L = traj.layout
    cols = np.array([L.index(f"{s}:{axis}") for s in sensors])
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


# ---------------------------------------------------------------- physics guard
def smooth_step(x: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """0 -> 1 logistic step centred at 0 with ``width`` and its derivative."""
    z = np.clip(x / width, -60.0, 60.0)
    s = 1.0 / (1.0 + np.exp(-z))
    return s, s * (1.0 - s) / width


@dataclass
class SwingContact(CostTerm):
    """Penalty on ground force under a foot segment that moves fast: scale * mean_k of
    sum_segments Fz * step(|v_x| - speed) / body weight.

    A stance foot is still, so this is zero in normal walking; it removes a loophole of
    predictive solves, a swing foot stubbing or skimming the floor (a free brake for the
    leg).  Segments: the toes (force 'grf_toes_<s>', speed of the toe marker) and the
    rest of the foot (force 'grf_<s>' minus the toes', speed of the heel marker).
    """

    scale: float = 1.0
    speed: float = 1.5  # m/s: the swing foot moves 3-5 m/s, the stance foot ~0
    width: float = 0.2
    name: str = "swing_contact"

    def value_grad(self, traj):
        L = traj.layout
        bw = traj.model.weight
        g = np.zeros_like(traj.samples)
        total = 0.0
        for side in ("r", "l"):
            foot, toes = L.index(f"grf_{side}:2"), L.index(f"grf_toes_{side}:2")
            for force_cols, force_sign, vel in (((toes,), (1.0,), f"toe_vel_{side}:0"),
                                                ((foot, toes), (1.0, -1.0), f"heel_vel_{side}:0")):
                vc = L.index(vel)
                v = traj.samples[:, vc]
                # force on the foot = -sensor (sensors report the force on the floor)
                fz = -sum(sgn * traj.samples[:, c] for c, sgn in zip(force_cols, force_sign))
                speed = np.sqrt(v**2 + 1e-6)
                st, dst = smooth_step(speed - self.speed, self.width)
                c = self.scale / (traj.K * bw)
                total += c * float(np.sum(fz * st))
                for col, sgn in zip(force_cols, force_sign):
                    g[:, col] += -sgn * c * st
                g[:, vc] += c * fz * dst * v / speed
        return total, CostGrad(samples=g)


# ---------------------------------------------------------------- tracking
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

    def value_grad(self, traj):
        g = np.zeros_like(traj.samples)
        total = 0.0
        w = {e: (self.weights or {}).get(e, 1.0) for e in self.targets}
        wsum = sum(w.values()) or 1.0
        for expr, (ref, sd) in self.targets.items():
            sign = -1.0 if expr.startswith("-") else 1.0
            col = traj.layout.index(expr.lstrip("-"))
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
        for expr, (_, sd) in self.targets.items():
            sign = -1.0 if expr.startswith("-") else 1.0
            col = traj.layout.index(expr.lstrip("-"))
            K = traj.K
            parts.append((np.arange(K)[:, None], np.full((K, 1), col), (sign / np.asarray(sd))[:, None],
                          np.full(K, 2.0 * self.scale * w[expr] / wsum / K)))
        return Residuals(*(np.concatenate([p[i] for p in parts]) for i in range(4)))


# ---------------------------------------------------------------- regularisation
@dataclass
class ControlChange(CostTerm):
    """scale * mean over intervals of sum_i (u_{k+1,i} - u_{k,i})^2 — a small regulariser
    against chattering controls (periodic: the last interval continues into the
    mirrored first)."""

    scale: float = 1e-3
    name: str = "control_change"
    mirror_ctrl: np.ndarray | None = None

    def value_grad(self, traj):
        U = traj.U
        nxt = np.empty_like(U)
        nxt[:-1] = U[1:]
        nxt[-1] = U[0, self.mirror_ctrl] if self.mirror_ctrl is not None else U[-1]
        d = nxt - U
        val = self.scale * float(np.mean(np.sum(d**2, axis=1)))
        c = 2.0 * self.scale / U.shape[0] * d
        gU = -c
        gU[1:] += c[:-1]
        if self.mirror_ctrl is not None:
            gU[0, self.mirror_ctrl] += c[-1]
        return val, CostGrad(U=gU)

    def residuals(self, traj):
        N, nu = traj.U.shape
        k = np.arange(N)
        nxt_k = (k + 1) % N if self.mirror_ctrl is not None else np.minimum(k + 1, N - 1)
        j = np.arange(nu)
        nxt_j = np.tile(j, (N, 1))
        if self.mirror_ctrl is not None:
            nxt_j[-1] = self.mirror_ctrl
        cur = (k[:, None] * nu + j[None, :]).ravel()
        nxt = (nxt_k[:, None] * nu + nxt_j).ravel()
        R = N * nu
        empty = np.zeros((R, 0), dtype=int)
        return Residuals(empty, empty, np.zeros((R, 0)), np.full(R, 2.0 * self.scale / N),
                         u_index=np.stack([nxt, cur], axis=1), u_coef=np.tile([1.0, -1.0], (R, 1)))


# ---------------------------------------------------------------- combination
@dataclass
class WeightedCost:
    """J = sum_i w_i J_i with a per-term breakdown."""

    terms: list[tuple[float, CostTerm]]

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


# ---------------------------------------------------------------- named cost functions
SEED_J11_WEIGHTS = (93.72, 21.03, 5.13, 41.03)  # seed Problem 3 optimum, rounded (ch. 2)


def j11(weights: Sequence[float] = SEED_J11_WEIGHTS) -> WeightedCost:
    """Seed Eq. 2.7: activation cubed, CoM and head vs extended base of support, CoM jerk."""
    if len(weights) != 4:
        raise ConfigError(f"J11 takes 4 weights (w1..w4), got {len(weights)}")
    if any((not np.isfinite(w)) or w < 0 for w in weights):
        raise ConfigError(f"J11 weights must be finite and non-negative, got {list(weights)}")
    w1, w2, w3, w4 = (float(w) for w in weights)
    return WeightedCost([
        (1.0, Effort(exponent=3.0, scale=10.0)),
        (w1, BaseOfSupport("com", scale=0.1)),
        (w2, BaseOfSupport("head", scale=0.1)),
        (w3, ComJerk(axis=0, scale=1e-6)),
        (w4, ComJerk(axis=2, scale=1e-6)),
    ])


def j2() -> WeightedCost:
    """Seed J2: (1/T) sum_i integral a_i^3 dt."""
    return WeightedCost([(1.0, Effort(exponent=3.0, scale=1.0))])


COSTS = {"J11": (j11, 4), "J2": (lambda weights=(): j2(), 0)}


def make_cost(name: str, weights: Sequence[float] | None = None) -> WeightedCost:
    """A named cost function of the seed with its weights (defaults where it has them)."""
    key = name.upper()
    if key not in COSTS:
        raise ConfigError(f"unknown cost '{name}'; known: {', '.join(COSTS)}")
    factory, nw = COSTS[key]
    if weights is None:
        return factory() if nw else factory()
    if len(weights) != nw:
        raise ConfigError(f"cost {key} takes {nw} weights, got {len(weights)}")
    return factory(weights)


# ================================================================ the rest of the seed's library
# Chapter 3 of the seed (Eq. 3.5-3.17; SCIENCE.md §3): muscle stress, metabolic cost of
# transport, per-muscle weights and the smoothness/stability combinations J1-J13.

MUSCLE_WEIGHT_GROUPS = ("bfsh", "gmax", "il", "rf", "vas", "gas", "sol", "dor")
"""Order of the 8 free per-muscle weights of J5-J7 and J13 (left = right)."""
HAM_WEIGHT = 10.0  # the hamstrings' weight, fixed (seed ch. 3, before Eq. 3.9)


def muscle_weight_vector(model: Model, weights: dict[str, float] | None) -> np.ndarray:
    """Per-muscle weights in muscle order from a dict keyed by muscle ('vas_r') or group
    ('vas'), 1 where absent (the same lookup as :class:`Effort`)."""
    names = model.muscle_names
    if not weights:
        return np.ones(len(names))
    return np.array([float(weights.get(m, weights.get(m.rsplit("_", 1)[0], 1.0))) for m in names])


def group_weights(weights: Sequence[float]) -> dict[str, float]:
    """The 8 free weights (order :data:`MUSCLE_WEIGHT_GROUPS`) plus HAM = 10 as a dict."""
    w = _check_weights("muscle weights", weights, len(MUSCLE_WEIGHT_GROUPS))
    return {"ham": HAM_WEIGHT, **dict(zip(MUSCLE_WEIGHT_GROUPS, w))}


def _muscle_sensor_cols(layout: SignalLayout, model: Model, prefix: str) -> np.ndarray:
    """Columns of the per-muscle sensors '<prefix>_<muscle>' (len, vel, frc), muscle order."""
    return np.array([layout.index(f"{prefix}_{m}") for m in model.muscle_names])


def _require_muscle_sensors(model: Model, prefixes: Sequence[str]) -> None:
    missing = [f"{p}_{m}" for p in prefixes for m in model.muscle_names if f"{p}_{m}" not in model.sensor_slices]
    if missing:
        raise ConfigError(f"model '{model.name}' lacks the muscle sensors {', '.join(missing[:4])}"
                          f"{' ...' if len(missing) > 4 else ''} (regenerate it with scripts/build_gait_model.py)")


# ---------------------------------------------------------------- muscle stress (J3, J7)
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
        _require_muscle_sensors(model, ("frc",))

    def _parts(self, traj: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        cols = _muscle_sensor_cols(traj.layout, traj.model, "frc")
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


# ---------------------------------------------------------------- metabolic cost of transport (J1, J5, J12)
def _softplus(x: float, width: float) -> tuple[float, float]:
    """width * log(1 + exp(x / width)) (a smooth max(x, 0)) and its slope."""
    z = x / width
    return float(width * np.logaddexp(0.0, z)), float(0.5 * (1.0 + np.tanh(0.5 * z)))


@dataclass
class Metabolic(CostTerm):
    """Metabolic cost of transport, J/(m kg) (seed J1, Eq. 3.5; J5, Eq. 3.9 with per-muscle
    weights; J12's first term, Eq. 3.16, with scale 1e-3):

        scale * (sum_i w_i integral Edot_i dt + basal * M * T) / (M * D)

    Edot_i is the Umberger et al. (2003) rate of muscle i (W; ``mujoco_muscle_rates``,
    smooth by default) from the 'len_', 'vel_', 'frc_' sensors, the activation state and
    the excitation (the interval's control ``U[k // substeps]``).  M is the body mass;
    ``basal`` (W/kg, 0 = net muscle cost, 1.2 = Umberger's standing rate for a gross cost)
    is not weighted.  The integral is the rectangle rule over the samples (like every
    other term).  D is the forward distance X(T) - X(0):

    * ``distance='pelvis'`` (default): pelvis_tx of the last node minus the first.  At a
      feasible half cycle this is speed * T, and it equals the CoM advance X_cm(T) -
      X_cm(0) of Eq. 3.9/3.16 (the mirrored end posture has the same CoM offset).
    * ``distance='com'``: the integral of the CoM velocity sensor 'com_vel:0'.

    D enters through a softplus floor of ``distance_width`` (exact for D >> width) so a
    non-advancing iterate gets a large finite cost instead of a division by zero.

    Gradient: each Edot_ki depends only on the five inputs of sample k, muscle i, so its
    partial derivatives are central differences of the vectorised rate function (ten
    extra vectorised evaluations, steps ``fd_step`` times L0, L0/s, F0, 1, 1).  With
    ``options.smooth=False`` the exact model has kinks and this gradient is only
    piecewise valid.
    """

    scale: float = 1.0
    muscle_weights: dict[str, float] | None = None
    basal: float = 0.0
    distance: str = "pelvis"
    options: MetabolicsOptions = field(default_factory=MetabolicsOptions)
    distance_width: float = 0.01  # m
    fd_step: float = 1e-6
    name: str = "metabolic"

    DISTANCES = ("pelvis", "com")

    def __post_init__(self):
        if self.distance not in self.DISTANCES:
            raise ConfigError(f"unknown distance '{self.distance}'; use one of {self.DISTANCES}")
        if not (np.isfinite(self.basal) and self.basal >= 0):
            raise ConfigError(f"basal rate must be finite and non-negative (W/kg), got {self.basal}")
        if not (self.distance_width > 0 and self.fd_step > 0):
            raise ConfigError("distance_width and fd_step must be positive")

    def check(self, model: Model) -> None:
        _require_muscle_sensors(model, ("len", "vel", "frc"))
        if self.distance == "com" and "com_vel" not in model.sensor_slices:
            raise ConfigError(f"model '{model.name}' lacks the sensor 'com_vel' (distance='com')")

    # -------------------------------------------------------------- pieces
    def _inputs(self, traj: Trajectory) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """The rate function's inputs (K, n) and the sample columns they come from."""
        N = traj.U.shape[0]
        if N * traj.substeps != traj.K:
            raise ConfigError(f"{traj.K} samples do not match {N} intervals of {traj.substeps} substeps")
        return sample_inputs(traj.model, traj.layout.index, traj.samples, traj.U, traj.substeps)

    def _rate_function(self, model: Model, dt: float):
        curves = MuscleCurves.from_model(model)
        ft = fast_twitch_fractions(model.muscle_params.names)

        def rate(x: dict[str, np.ndarray], dt: float = dt) -> np.ndarray:
            return model_muscle_rates(model, x, dt, fast_twitch_fraction=ft, curves=curves,
                                      options=self.options).total
        return rate

    def rates(self, traj: Trajectory) -> np.ndarray:
        """Per-sample, per-muscle metabolic rates Edot (K, n_muscles), W (unweighted)."""
        x, _ = self._inputs(traj)
        return self._rate_function(traj.model, traj.dt)(x)

    def _distance(self, traj: Trajectory) -> float:
        if self.distance == "pelvis":
            tx = traj.model.qpos_index("pelvis_tx")
            return float(traj.X[-1, tx] - traj.X[0, tx])
        return float(traj.dt * np.sum(traj.col("com_vel:0")))

    # -------------------------------------------------------------- value and gradient
    def value(self, traj):
        model = traj.model
        M = model.total_mass
        w = muscle_weight_vector(model, self.muscle_weights)
        energy = traj.dt * float(np.sum(self.rates(traj) @ w)) + self.basal * M * traj.T
        d_eff, _ = _softplus(self._distance(traj), self.distance_width)
        return self.scale * energy / (M * d_eff)

    def value_grad(self, traj):
        model = traj.model
        M = model.total_mass
        w = muscle_weight_vector(model, self.muscle_weights)
        x, cols = self._inputs(traj)
        rate = self._rate_function(model, traj.dt)
        edot = rate(x)
        energy = traj.dt * float(np.sum(edot @ w)) + self.basal * M * traj.T
        d = self._distance(traj)
        d_eff, d_slope = _softplus(d, self.distance_width)
        val = self.scale * energy / (M * d_eff)

        # elementwise partial derivatives of Edot by central differences
        params = model.muscle_params
        steps = {"len": params.optimal_fiber_length, "vel": params.optimal_fiber_length,
                 "frc": params.max_isometric_force, "act": np.ones(len(w)), "ctrl": np.ones(len(w))}
        compliant = params.compliant
        if compliant.any():  # the fibre-length state of compliant muscles (their own column)
            steps["fib"] = np.where(compliant, 1.0, 0.0)
        c_rate = self.scale * traj.dt * w / (M * d_eff)  # dJ / dEdot_ki
        g = np.zeros_like(traj.samples)
        gU = np.zeros_like(traj.U)
        for key, scale in steps.items():
            h = self.fd_step * scale
            xp = dict(x)
            xm = dict(x)
            xp[key] = x[key] + h
            xm[key] = x[key] - h
            with np.errstate(invalid="ignore", divide="ignore"):
                dedx = np.where(h > 0, (rate(xp) - rate(xm)) / (2.0 * np.where(h > 0, h, 1.0)), 0.0)
            gk = c_rate * dedx
            if key == "ctrl":
                per_interval = gk.reshape(traj.U.shape[0], traj.substeps, -1).sum(axis=1)
                gU[:, model.muscle_ids] += per_interval
            elif key == "fib":
                np.add.at(g, (slice(None), cols[key][compliant]), gk[:, compliant])
            else:
                g[:, cols[key]] += gk

        # T: energy is proportional to T at fixed samples; D through its own T dependence;
        # compliant muscles' fibre states also depend on the timestep dt = T / K
        dval_dd = -val / d_eff * d_slope
        gT = val / traj.T
        if compliant.any():
            hd = 1e-4 * traj.dt
            dedt = (rate(x, traj.dt + hd) - rate(x, traj.dt - hd)) / (2.0 * hd)
            gT += float(np.sum(c_rate * dedt)) / traj.K
        gX = None
        if self.distance == "pelvis":
            tx = model.qpos_index("pelvis_tx")
            gX = np.zeros_like(traj.X)
            gX[-1, tx] = dval_dd
            gX[0, tx] = -dval_dd
        else:
            g[:, traj.layout.index("com_vel:0")] += dval_dd * traj.dt
            gT += dval_dd * d / traj.T
        return val, CostGrad(samples=g, U=gU, X=gX, T=gT)


# ---------------------------------------------------------------- effort per muscle (J8-J10)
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


# ---------------------------------------------------------------- named cost functions J1-J13
# Defaults: the seed's optimised parameters (Table S-3, appendix B), found for the seed's
# OpenSim model; for mjgait they are starting values, not results.
SEED_J4_EXPONENT = (13.59617,)
SEED_J5_WEIGHTS = (40.52879, 299.9031, 55.09868, 43.38198, 4.54392, 5.51777, 0.23440, 87.68812)
SEED_J6_WEIGHTS = (69.26643, 286.1793, 102.3467, 184.2599, 222.9037, 5.250276, 6.05857, 8.10807)
SEED_J7_WEIGHTS = (9.746648, 298.4637, 142.9181, 4.424738, 1.76867, 6.866336, 8.177789, 0.312561)
SEED_J8_WEIGHTS = (61.10911, 52.56731)
SEED_J9_WEIGHTS = (1.735149, 5.574622)
SEED_J10_WEIGHTS = (5.977725, 12.21293)
SEED_J12_WEIGHTS = (22.97422, 95.04991, 49.33517, 21.76314)
SEED_J13_WEIGHTS = (152.9006, 42.08093, 119.0059, 207.6781,  # w_s1..w_s4, then the muscles
                    5.017214, 36.25591, 49.63796, 49.97786, 24.58712, 5.212011, 37.7955, 49.6498)


def _check_weights(what: str, weights: Sequence[float], n: int) -> tuple[float, ...]:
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


def _stability_terms(weights: Sequence[float]) -> list[tuple[float, CostTerm]]:
    """The four stability/smoothness terms of J11-J13 (Eq. 3.15-3.17), weighted w_s1..w_s4."""
    w1, w2, w3, w4 = weights
    return [(w1, BaseOfSupport("com", scale=0.1)), (w2, BaseOfSupport("head", scale=0.1)),
            (w3, ComJerk(axis=0, scale=1e-6)), (w4, ComJerk(axis=2, scale=1e-6))]


def j1(weights: Sequence[float] = ()) -> WeightedCost:
    """Seed J1 (Eq. 3.5): metabolic cost of transport (1/M) integral Edot dt / (X(T) - X(0))."""
    _check_weights("J1", weights, 0)
    return WeightedCost([(1.0, Metabolic())])


def j3(weights: Sequence[float] = ()) -> WeightedCost:
    """Seed J3 (Eq. 3.7): (1/T) sum_i integral (F_i/PCSA_i)^3 dt (stress in units of 60 N/cm^2)."""
    _check_weights("J3", weights, 0)
    return WeightedCost([(1.0, Stress())])


def j4(weights: Sequence[float] = SEED_J4_EXPONENT) -> WeightedCost:
    """Seed J4 (Eq. 3.8): (1/T) sum_i integral a_i^p dt; the one weight is p (seed: 1..20)."""
    (p,) = _check_weights("J4", weights, 1)
    if p < 1.0:
        raise ConfigError(f"J4's exponent must be >= 1 (a^p has an infinite slope at 0 below), got {p}")
    return WeightedCost([(1.0, Effort(exponent=p, scale=1.0))])


def j5(weights: Sequence[float] = SEED_J5_WEIGHTS) -> WeightedCost:
    """Seed J5 (Eq. 3.9): J1 with a weight per muscle (8 weights, HAM = 10)."""
    return WeightedCost([(1.0, Metabolic(muscle_weights=group_weights(_check_weights("J5", weights, 8))))])


def j6(weights: Sequence[float] = SEED_J6_WEIGHTS) -> WeightedCost:
    """Seed J6 (Eq. 3.10): J2 with a weight per muscle (8 weights, HAM = 10)."""
    return WeightedCost([(1.0, Effort(exponent=3.0, scale=1.0,
                                      muscle_weights=group_weights(_check_weights("J6", weights, 8))))])


def j7(weights: Sequence[float] = SEED_J7_WEIGHTS) -> WeightedCost:
    """Seed J7 (Eq. 3.11): J3 with a weight per muscle (8 weights, HAM = 10)."""
    return WeightedCost([(1.0, Stress(muscle_weights=group_weights(_check_weights("J7", weights, 8))))])


def j8(weights: Sequence[float] = SEED_J8_WEIGHTS) -> WeightedCost:
    """Seed J8 (Eq. 3.12): (10/m)(1/T) sum_i integral a_i^3 + w_s1 1e-6 (1/T) integral
    (d^3 CoM_x/dt^3)^2 + w_s2 1e-6 (1/T) integral (d^3 CoM_vertical/dt^3)^2."""
    w1, w2 = _check_weights("J8", weights, 2)
    return WeightedCost([(1.0, MuscleMeanEffort(exponent=3.0, scale=10.0)),
                         (w1, ComJerk(axis=0, scale=1e-6)), (w2, ComJerk(axis=2, scale=1e-6))])


def j9(weights: Sequence[float] = SEED_J9_WEIGHTS) -> WeightedCost:
    """Seed J9 (Eq. 3.13): (10/m)(1/T) sum_i integral a_i^3 + w_s1 1e-7 (1/T) integral
    (d(VGRF/Mg)/dt)^2 + w_s2 1e-3 (1/T) integral (d(HGRF/Mg)/dt)^2 (GRF of both feet)."""
    w1, w2 = _check_weights("J9", weights, 2)
    return WeightedCost([(1.0, MuscleMeanEffort(exponent=3.0, scale=10.0)),
                         (w1, GrfRate(axis=2, exponent=2.0, scale=1e-7)),
                         (w2, GrfRate(axis=0, exponent=2.0, scale=1e-3))])


def j10(weights: Sequence[float] = SEED_J10_WEIGHTS) -> WeightedCost:
    """Seed J10 (Eq. 3.14): (10/m)(1/T) sum_i integral a_i^3 + w_s1 1e-9 (1/T) integral
    (d(VGRF/Mg)/dt)^4 + w_s2 1e-4 (1/T) integral (d(HGRF/Mg)/dt)^4.

    Eq. 3.14 prints the factor as 10^-9/Mg outside the integral of (dVGRF/dt)^4 in N/s;
    read literally, the HGRF term would be ~1e6 times the effort term at a normal gait
    (|dHGRF/dt| ~ 2000 N/s).  The rate of GRF/Mg (as in J9) gives terms of the same size
    as J9's, matching the seed's report that J9 and J10 give similar gaits (Table 3.1),
    so that reading is implemented."""
    w1, w2 = _check_weights("J10", weights, 2)
    return WeightedCost([(1.0, MuscleMeanEffort(exponent=3.0, scale=10.0)),
                         (w1, GrfRate(axis=2, exponent=4.0, scale=1e-9)),
                         (w2, GrfRate(axis=0, exponent=4.0, scale=1e-4))])


def j12(weights: Sequence[float] = SEED_J12_WEIGHTS) -> WeightedCost:
    """Seed J12 (Eq. 3.16): J11 with the effort term replaced by 1e-3 times the metabolic
    cost of transport (1/M) sum_i integral Edot_i dt / (X_cm(T) - X_cm(0))."""
    w = _check_weights("J12", weights, 4)
    return WeightedCost([(1.0, Metabolic(scale=1e-3)), *_stability_terms(w)])


def j13(weights: Sequence[float] = SEED_J13_WEIGHTS) -> WeightedCost:
    """Seed J13 (Eq. 3.17): (1/T) sum_i w_i integral a_i^3 dt plus J11's stability terms.

    12 weights: w_s1..w_s4 (as in J11), then the 8 muscle weights in the order of
    :data:`MUSCLE_WEIGHT_GROUPS` (HAM fixed at 10; the seed searched [5, 50]).  The effort
    term has no factor 10 (Eq. 3.17): HAM's weight 10 plays that role."""
    w = _check_weights("J13", weights, 12)
    return WeightedCost([(1.0, Effort(exponent=3.0, scale=1.0, muscle_weights=group_weights(w[4:]))),
                         *_stability_terms(w[:4])])


COSTS.update({
    "J1": (j1, 0), "J3": (j3, 0), "J4": (j4, 1), "J5": (j5, 8), "J6": (j6, 8), "J7": (j7, 8),
    "J8": (j8, 2), "J9": (j9, 2), "J10": (j10, 2), "J12": (j12, 4), "J13": (j13, 12),
})
