"""A local least-squares search of the upper level, beside CMA-ES.

The gait error is a sum of squares, ``e(w) = sum r(w)**2`` (``Evaluation.residuals``,
:func:`mjgait.metrics.gait_residuals`), so a Gauss-Newton method that models r, not e,
needs a handful of lower levels per step where CMA-ES samples hundreds.  This is SciPy's
trust-region-reflective least squares (``scipy.optimize.least_squares``, method ``trf``,
BSD) on the same scaled log box as CMA-ES (``z = 10 (ln w - ln lower) / (ln upper - ln
lower)``), with a forward-difference Jacobian whose n columns are lower levels solved in
parallel on the executor.  The variables are ``u = (z - z0) / radius``, so SciPy's first
trust region has radius ``radius`` box units (it would otherwise span the box).

Where each lower level starts: from the solution of the evaluated point nearest to it
(in box units) among those evaluated before it; a finite-difference column and a trial
step thus start from the current point's gait.  Given the evaluation log, that choice is
deterministic.

Failures never reach SciPy as NaN: a failed trial point returns the current point's
residuals scaled by ``FAILURE_FACTOR``, a larger error, so the step is refused and the
trust region shrinks; a failed Jacobian column is tried once on the other side of the
point, then taken as zero (that weight does not move this step).

Resume: every evaluation is recorded (w, e, residuals, payload) and the checkpoint is
written after each batch.  A resumed run repeats the same deterministic algorithm from the
start, taking every evaluation it already has from the record instead of solving it, so it
reaches the same w to the last digit and goes on from where it was stopped.

Stop criteria (SciPy's, stated in the summary with the one that stopped it): the relative
change of e below ``ftol``, the step below ``xtol`` (relative to the point, in u), the
scaled gradient below ``gtol``, or ``max_nfev`` evaluations of r (not converged).

Confidence: at the end, the Gauss-Newton model gives e's Hessian in ln w, H = 2 J'J
(J the Jacobian of r in ln w); the interval of weight i is where e, minimised over the
other weights, stays within ``delta_e`` of its minimum: ln w_i +- sqrt(2 delta_e (H^-1)_ii)
(a profile of the quadratic model).  ``delta_e`` is the F-test threshold
e* n/(m_eff - n) F(0.95; n, m_eff - n), m_eff the independent samples of the error
(:data:`SAMPLES_PER_VARIABLE` per compared variable: the gait cycle's samples are not
independent).  A weight whose interval spans less than a factor of 2 each way is
reported as determined by the data.  Where single weights are not, combinations may be
(a "sloppy" model): the eigen-directions of H, each with its half-width, say how many
combinations of the weights the data fix (:func:`directions`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import CheckpointError, ConfigError
from ..io import environment
from .executors import Executor, SerialExecutor
from .search import (
    BOX,
    BilevelResult,
    Evaluation,
    Record,
    _as_evaluation,
    _evaluate_task,
    _float_vector,
    _to_w,
    _to_z,
)
from .store import CheckpointStore

STATE_FORMAT = 1
FAILURE_FACTOR = 10.0
"""A failed trial point's residuals: the current point's times this (e 100x larger)."""
SAMPLES_PER_VARIABLE = 20
"""Independent samples per compared variable over a gait cycle, for the interval's F-test
(a stride's curves hold ~20 degrees of freedom: their spectra end near the 10th harmonic)."""
DEFAULTS = {"diff_step": 0.1, "radius": 1.0, "ftol": 1e-4, "xtol": 1e-3, "gtol": 1e-6, "max_nfev": 30}
"""``diff_step``: the forward-difference step in box units (0.1: 7-10 % of a weight on the
walking boxes, well above the lower levels' noise); ``radius``: the first trust region's
radius in box units; tolerances as in ``scipy.optimize.least_squares``; ``max_nfev``: its
evaluations of r (trial points; each Jacobian costs n lower levels more)."""


@dataclass(frozen=True, eq=False)
class Logged:
    """One evaluation of the local search as recorded (the checkpoint's unit)."""

    z: np.ndarray
    w: np.ndarray
    evaluation: Evaluation
    batch: int
    kind: str  # "point" (a trial or the start) or "column" (a finite-difference column)


@dataclass
class LocalState:
    """What a local search has evaluated; enough to repeat it bit for bit."""

    settings: dict[str, Any]
    log: list[Logged] = field(default_factory=list)
    batches: int = 0
    wall_s: float = 0.0
    environment: dict[str, str] | None = None
    result: dict[str, Any] | None = None
    format: int = STATE_FORMAT


def _settings(lower, upper, w0, names, options: dict) -> dict[str, Any]:
    lo, hi = _float_vector(lower, "lower bounds"), _float_vector(upper, "upper bounds")
    if lo.size != hi.size or np.any(lo <= 0) or np.any(lo >= hi):
        raise ConfigError(f"the bounds must be 0 < lower < upper, got {lo.tolist()} .. {hi.tolist()}")
    start = np.sqrt(lo * hi) if w0 is None else _float_vector(w0, "start weights w0")
    if start.size != lo.size or np.any(start < lo) or np.any(start > hi):
        raise ConfigError(f"w0 {start.tolist()} lies outside the bounds {lo.tolist()} .. {hi.tolist()}")
    opts = {**DEFAULTS, **{k: v for k, v in options.items() if v is not None}}
    unknown = set(opts) - set(DEFAULTS)
    if unknown:
        raise ConfigError(f"unknown local-search options {sorted(unknown)}; known: {', '.join(DEFAULTS)}")
    for key in ("diff_step", "radius", "ftol", "xtol", "gtol"):
        v = opts[key]
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ConfigError(f"local search: {key} must be a positive number, got {v!r}")
    if not (isinstance(opts["max_nfev"], int) and opts["max_nfev"] >= 1):
        raise ConfigError(f"local search: max_nfev must be a positive integer, got {opts['max_nfev']!r}")
    names = [str(i) for i in range(lo.size)] if names is None else [str(s) for s in names]
    if len(names) != lo.size:
        raise ConfigError(f"names must be {lo.size} labels, got {names}")
    return {"lower": lo.tolist(), "upper": hi.tolist(), "z0": _to_z(start, lo, hi).tolist(), "names": names,
            **{k: float(v) if k != "max_nfev" else int(v) for k, v in opts.items()}}


class _Evaluator:
    """Evaluations by z: from the record when it has them (a resume), else solved in
    batches on the executor, each from its nearest earlier evaluated point."""

    def __init__(self, evaluate, state: LocalState, store: CheckpointStore, runner: Executor, warm_start, lo, hi,
                 t_session: float, prior_wall: float):
        self.evaluate, self.state, self.store, self.runner = evaluate, state, store, runner
        self.warm_start, self.lo, self.hi = warm_start, lo, hi
        self.t_session, self.prior_wall = t_session, prior_wall
        self._replay = list(state.log)  # consumed in order by a resumed run
        self.new_log: list[Logged] = []
        self.batch = 0

    def _nearest_payload(self, z: np.ndarray) -> Any:
        ok = [g for g in self.new_log if g.evaluation.success and g.evaluation.payload is not None]
        if not ok:
            return self.warm_start
        d = [float(np.linalg.norm(g.z - z)) for g in ok]
        return ok[int(np.argmin(d))].evaluation.payload  # the earliest of equally near ones

    def batch_eval(self, zs: list[np.ndarray], kind: str) -> list[Evaluation]:
        self.batch += 1
        out: list[Evaluation | None] = [None] * len(zs)
        todo = []
        for i, z in enumerate(zs):
            if self._replay and np.array_equal(self._replay[0].z, z) and self._replay[0].kind == kind:
                out[i] = self._replay.pop(0).evaluation
            else:
                todo.append(i)
        if todo:
            if self._replay:  # the record and this run disagree: not the same search
                raise CheckpointError("the local search does not repeat its recorded evaluations; resume with the "
                                      "same settings, or start over with --force")
            tasks = [(self.evaluate, _to_w(zs[i], self.lo, self.hi), self._nearest_payload(zs[i])) for i in todo]
            for i, r in zip(todo, self.runner.map(_evaluate_task, tasks), strict=True):
                out[i] = _as_evaluation(r)
        for z, ev in zip(zs, out, strict=True):
            self.new_log.append(Logged(z.copy(), _to_w(z, self.lo, self.hi), ev, self.batch, kind))
        if todo:
            self.state.log = list(self.new_log)
            self.state.batches = self.batch
            self.state.wall_s = self.prior_wall + time.perf_counter() - self.t_session
            self.store.save(self.state)
            self._tables()
            best = min((g.evaluation.e for g in self.new_log if g.evaluation.success), default=math.nan)
            self.store.log(f"batch {self.batch:3d} ({kind}s: {len(zs)})  best_e {best:.6e}  "
                           f"evals {len(self.new_log):4d}  elapsed {self.state.wall_s:8.1f} s")
        return out  # type: ignore[return-value]

    def _tables(self) -> None:
        records = [Record(g.batch, i, g.w, g.evaluation.e, g.evaluation.e, g.evaluation.success,
                          g.evaluation.iterations, g.evaluation.wall_s, f"{g.kind}: {g.evaluation.message}")
                   for i, g in enumerate(self.new_log)]
        self.store.write_tables(records, self.state.settings["names"])


def _residuals(ev: Evaluation) -> np.ndarray | None:
    if not ev.success or ev.residuals is None:
        return None
    r = np.asarray(ev.residuals, dtype=float)
    return r if np.all(np.isfinite(r)) else None


def local_search(evaluate: Callable[[np.ndarray, Any], Evaluation], lower: Sequence[float], upper: Sequence[float],
                 out_dir, *, w0=None, warm_start: Any = None, names: Sequence[str] | None = None,
                 executor: Executor | None = None, resume: bool = False, force: bool = False, verbose: bool = True,
                 products: Sequence[str] = (), **options) -> BilevelResult:
    """Least squares on ``evaluate(w, warm_start).residuals`` over ``lower <= w <= upper``
    from ``w0`` (see the module docstring; ``options``: :data:`DEFAULTS`).  The result is
    a :class:`BilevelResult` (``converged``: SciPy stopped on ftol/xtol/gtol) whose
    ``local`` field holds the stop criterion, the intervals and the Jacobian."""
    from scipy.optimize import least_squares  # noqa: PLC0415

    settings = _settings(lower, upper, w0, names, options)
    store = CheckpointStore(out_dir, resume=resume, force=force, products=products, verbose=verbose)
    saved = store.load()
    if saved is not None:
        if not isinstance(saved, LocalState) or saved.format != STATE_FORMAT:
            raise CheckpointError(f"{store.checkpoint} is not a local-search checkpoint (format {STATE_FORMAT})")
        if saved.settings != settings:
            differ = ", ".join(f"{k}: {saved.settings.get(k)!r} -> {settings.get(k)!r}" for k in settings
                               if saved.settings.get(k) != settings.get(k))
            raise CheckpointError(f"{store.checkpoint} was made with other settings ({differ}); resume with the same "
                                  "settings or start over with --force")
        state = saved
        store.log(f"resumed: replaying {len(state.log)} recorded evaluations")
    else:
        state = LocalState(settings=settings, environment=environment())
        store.log(f"start: local least squares, {len(settings['lower'])} weights, from w "
                  f"{_to_w(np.array(settings['z0']), np.array(settings['lower']), np.array(settings['upper'])).tolist()}")
    runner: Executor = SerialExecutor() if executor is None else executor
    lo, hi = np.array(settings["lower"]), np.array(settings["upper"])
    z0, radius, h = np.array(settings["z0"]), settings["radius"], settings["diff_step"]
    ev = _Evaluator(evaluate, state, store, runner, warm_start, lo, hi, time.perf_counter(), float(state.wall_s))
    n = z0.size
    current: dict[str, Any] = {}
    jac_cache: dict[bytes, np.ndarray] = {}

    def z_of(u):
        return np.clip(z0 + radius * np.asarray(u, float), 0.0, BOX)

    seen: dict[bytes, np.ndarray] = {}  # the residuals SciPy was given at each z

    def fun(u):
        z = z_of(u)
        e = ev.batch_eval([z], "point")[0]
        r = _residuals(e)
        if r is None:
            if "r" not in current:
                raise ConfigError(f"the lower level at the local search's start failed ({e.message}); "
                                  "nothing to search from")
            r = FAILURE_FACTOR * current["r"]
        elif not current or float(r @ r) <= current["e"]:
            current.update(z=z, r=r, e=float(r @ r), payload=e.payload, evaluation=e)
        seen[z.tobytes()] = r
        return r

    def jac(u):
        z = z_of(u)
        key = z.tobytes()
        if key in jac_cache:
            return jac_cache[key]
        f = seen[key] if key in seen else fun(u)
        steps = [np.where(np.arange(n) == i, h if z[i] + h <= BOX else -h, 0.0) for i in range(n)]
        evs = ev.batch_eval([z + s for s in steps], "column")
        cols = []
        for i, (s, e) in enumerate(zip(steps, evs, strict=True)):
            r = _residuals(e)
            if r is None:  # once more, on the other side
                s = -s
                r = _residuals(ev.batch_eval([np.clip(z + s, 0.0, BOX)], "column")[0])
            cols.append(np.zeros_like(f) if r is None else (r - f) / (s[i] / radius))
        J = np.stack(cols, axis=1)
        jac_cache[key] = J
        return J

    res = least_squares(fun, np.zeros(n), jac=jac, bounds=((0.0 - z0) / radius, (BOX - z0) / radius), method="trf",
                        ftol=settings["ftol"], xtol=settings["xtol"], gtol=settings["gtol"],
                        max_nfev=settings["max_nfev"], x_scale=1.0)
    return _finish(res, current, ev, state, store, lo, hi, settings)


STOPS = {-1: "improper input", 0: "max_nfev (evaluations of r) reached", 1: "gtol: the scaled gradient is small",
         2: "ftol: e changes less than ftol", 3: "xtol: the step is smaller than xtol",
         4: "ftol and xtol"}


def _finish(res, current, ev: _Evaluator, state: LocalState, store: CheckpointStore, lo, hi, settings) -> BilevelResult:
    converged = res.status > 0
    z = current["z"]
    w = _to_w(z, lo, hi)
    jac_ln = res.jac / (settings["radius"] * BOX / (np.log(hi) - np.log(lo)))[None, :]  # d r / d ln w
    local = {"stop": STOPS.get(res.status, str(res.status)), "status": int(res.status), "nfev": int(res.nfev),
             "njev": int(res.njev), "converged": bool(converged),
             "intervals": intervals(jac_ln, current["r"], w, settings["names"]),
             "directions": directions(jac_ln, current["r"], settings["names"]),
             "options": {k: settings[k] for k in DEFAULTS}}
    records = [Record(g.batch, i, g.w, g.evaluation.e, g.evaluation.e, g.evaluation.success, g.evaluation.iterations,
                      g.evaluation.wall_s, g.evaluation.message) for i, g in enumerate(ev.new_log)]
    result = BilevelResult(
        w=w, e=current["e"], success=True, message=local["stop"], generations=ev.batch, evaluations=len(records),
        failures=sum(not r.success for r in records), wall_s=float(state.wall_s), history=[], records=records,
        payload=current["payload"], seed=0, out_dir=store.out, mean_w=w.copy(), mean_e=current["e"],
        mean_success=True, mean_payload=current["payload"], converged=bool(converged), local=local)
    summary = {"strategy": "local", "w": w.tolist(), "names": settings["names"], "e": current["e"],
               "success": True, "converged": bool(converged), "message": local["stop"], "batches": ev.batch,
               "evaluations": len(records), "failures": result.failures, "wall_s": result.wall_s, **local,
               "environment": state.environment}
    state.result = summary
    store.save(state)
    store.write_result(summary)
    store.log(f"done: {local['stop']}; e {current['e']:.6e} at w {w.tolist()} "
              f"({'converged' if converged else 'NOT converged'})")
    return result


def intervals(jac_ln: np.ndarray, r: np.ndarray, w: np.ndarray, names: Sequence[str],
              level: float = 0.95) -> list[dict[str, Any]]:
    """Each weight's interval from the Gauss-Newton model of e (see the module docstring):
    ``[w exp(-a), w exp(a)]``, a = sqrt(2 delta_e (H^-1)_ii), H = 2 J'J in ln w; with
    ``determined`` when the interval spans less than a factor of 2 each way."""
    e = float(r @ r)
    n = jac_ln.shape[1]
    delta_e = _delta_e(e, n, level)
    var = _profile_variances(2.0 * jac_ln.T @ jac_ln)
    out = []
    for i, name in enumerate(names):
        a = math.sqrt(2.0 * delta_e * var[i]) if np.isfinite(var[i]) else math.inf
        lo_w, hi_w = float(w[i] * math.exp(-a)), float(w[i] * math.exp(a)) if a < 700 else math.inf
        out.append({"name": name, "w": float(w[i]), "lower": lo_w, "upper": hi_w, "ln_half_width": a,
                    "determined": bool(a < math.log(2.0)), "delta_e": delta_e, "level": level})
    return out


def directions(jac_ln: np.ndarray, r: np.ndarray, names: Sequence[str], level: float = 0.95) -> dict[str, Any]:
    """What the data determine when single weights are not: the eigen-directions of the same
    Gauss-Newton H (in ln w), each with its half-width sqrt(2 delta_e / lambda) along the unit
    direction and its largest components; ``determined`` counts those narrower than ln 2 (a
    factor of 2 along the direction), of ``n`` in all.  Sorted best-determined first."""
    e = float(r @ r)
    n = jac_ln.shape[1]
    delta_e = _delta_e(e, n, level)
    lam, vec, null = _spectrum(2.0 * jac_ln.T @ jac_ln)
    rows = []
    for k in np.argsort(lam)[::-1]:
        a = math.inf if null[k] else math.sqrt(2.0 * delta_e / lam[k])
        v = vec[:, k] * (1.0 if vec[np.argmax(np.abs(vec[:, k])), k] > 0 else -1.0)
        top = np.argsort(np.abs(v))[::-1][:3]
        rows.append({"ln_half_width": a, "determined": bool(a < math.log(2.0)),
                     "components": {names[i]: round(float(v[i]), 3) for i in top}})
    return {"n": n, "determined": sum(d["determined"] for d in rows), "delta_e": delta_e, "level": level,
            "directions": rows}


def _spectrum(H: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """H's eigenvalues, eigenvectors (columns) and which eigenvalues count as zero (at most
    1e-12 of the largest): the one null-space rule of :func:`intervals` and :func:`directions`."""
    lam, vec = np.linalg.eigh(H)
    return lam, vec, lam <= 1e-12 * max(float(lam.max()), 0.0)


def _profile_variances(H: np.ndarray) -> np.ndarray:
    """diag(H^-1), infinite for a weight with a part in H's null space: e does not change
    along that direction, so profiling over the other weights leaves this one free.  (A
    pseudo-inverse would call it determined.)"""
    lam, vec, null = _spectrum(H)
    var = (vec[:, ~null] ** 2) @ (1.0 / lam[~null])
    free = np.any(np.abs(vec[:, null]) > 1e-6, axis=1)
    return np.where(free, np.inf, var)


def _delta_e(e: float, n: int, level: float) -> float:
    """The F-test threshold of e (the module docstring)."""
    from scipy.stats import f as f_dist  # noqa: PLC0415

    m_eff = SAMPLES_PER_VARIABLE * 5  # five compared variables (mjgait.metrics.gait_residuals)
    return e * n / (m_eff - n) * float(f_dist.ppf(level, n, m_eff - n))


__all__ = ["DEFAULTS", "LocalState", "Logged", "directions", "intervals", "local_search"]
