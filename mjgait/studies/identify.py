"""Bilevel identification of the J11 weights (chapter 2, Problems 2 and 3).

The upper level (``mjgait.bilevel.optimize``, CMA-ES) searches the four J11 weights; every
evaluation is a full lower-level predictive solve scored by the gait error e (Eq.
2.8/2.9) of its full stride against a target stride:

* Problem 2 (synthetic): the target is the model's own J11 gait for known weights w*,
  so a perfect match exists; success is recovering w*.
* Problem 3 (experimental): the target is measured gait data.

The SD convention of e is explicit (``sd_policy``; default the group-level floors, see
``mjgait.metrics``).  A lower level that does not converge is a penalised evaluation.

Where each lower level starts is a choice, ``starts`` (CLI ``--starts``): ``best`` the
best solution so far (primal and dual, as the upper level passes it), ``reference`` the
gait that best matches the target (Problem 2: the target itself; Problem 3: the tracking
solution), ``both`` both, the lower J kept (``lowest_j_solve``); a start that fails is
retried from the fixed start (the J11 optimum at the start weights).  Why this matters,
as measured: ``docs/notes/identification.md``.  Summaries record the package versions
(``environment``), since which optimum a lower level reaches depends on them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import shlex
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import metrics
from ..bilevel import CheckpointStore, Evaluation, make_executor, optimize
from ..costs import COSTS, SEED_J11_WEIGHTS, cost_spec, make_cost
from ..errors import ConfigError
from ..io import environment, write_json
from ..measures import stride_cycle
from ..model import load_gait
from ..ocp import Solution, solve
from ..reference import GaitCycle, read_gait_csv
from ..variants import DEFAULT_GAIT_VARIANT, GAIT_VARIANTS
from ..walking import DEFAULT_SPEED, walking_problem
from .jobs import WalkingJob, predict

TRUE_WEIGHTS = (10.2804, 4.4200, 31.4896, 2.1915)  # seed Problem 2, w*
WEIGHT_NAMES = ("w1_com_bos", "w2_head_bos", "w3_jerk_x", "w4_jerk_z")
DEFAULT_BOUNDS = ((0.1, 0.1, 0.1, 0.1), (200.0, 200.0, 200.0, 200.0))
# Problem 3 needs a wider box: with the upper bound 200 three weights end on it (e 3.06,
# E 1.26 / 1.13 SD after 1600 evaluations); with 2000, e 1.21 (E 0.78 / 0.74) after 46
# generations, no weight on a bound.  Effort's weight is fixed at 1, so large weights mean the
# data ask for little effort relative to stability and smoothness.
EXPERIMENTAL_BOUNDS = ((0.1, 0.1, 0.1, 0.1), (2000.0, 2000.0, 2000.0, 2000.0))
# One IPOP restart (population doubled) when a CMA-ES run stalls: in Problem 2 one seed of
# three sat for 60 generations in a basin 4.4 from w* with e 100x the converged seeds'.
DEFAULT_RESTARTS = 1
# Where each lower level starts: "best" the best solution so far (a continuation), "reference"
# the gait that best matches the target (Problem 2: the target; Problem 3: the tracking
# solution), "both" both, the lower J kept.  Every start falls back to the fixed start.
# Problem 2 under MuJoCo 4.1.0, ||w - w*|| for seeds 1 / 2 / 3: best 25.5 / - / 13.6 (old
# target), both 10.0 / 0.33 / 10.2 (stopped at generations 46 / 92 / 58), reference 0.45 / 0.29 /
# 0.35 (seed 3 after its IPOP restart; 960 / 960 / 2608 evaluations).
# Problem 3 used "best" until 2026-12-24 and now defaults to "nearest" (EXPERIMENTAL_STARTS).
# "nearest": each sample from the evaluated point nearest to it (CMA-ES's warm_from='nearest';
# the local search always starts its lower levels so).
LOWER_LEVEL_STARTS = ("both", "best", "reference", "nearest")
# "nearest" lower levels stop after NEAREST_MAX_ITER iterations and are not retried from the
# fixed start: one started next to an evaluated point converges in 10-50 (Problems 2 and 3,
# docs/notes/identification.md); one that needs hundreds is a sample far from every
# evaluated point, which held up a whole generation (110-170 s against 3-35 s for the
# rest), better ranked as a failure than waited for (an iteration count, not a wall time,
# so the result does not depend on the machine).
NEAREST_MAX_ITER = 200
# Problem 2's refinement: a second, short CMA-ES run from the first one's distribution mean,
# with lower levels converged 100x tighter (IPOPT's acceptable_obj_change_tol 1e-6 instead of
# 1e-4) against the target re-solved at w* by that same lower level (see ``refine_synthetic``).
# Seeds 1 / 2 / 3 under MuJoCo 4.1.0: ||w - w*|| 0.45 / 0.29 / 0.35 after the first stage,
# 0.17 / 0.32 / 0.18 after 15 refinement generations (120 evaluations each).
REFINE_GENERATIONS = 15
REFINE_SIGMA = 0.05  # box units: ~4 % in each weight (the first run's spread near w*)
REFINE_OBJ_CHANGE_TOL = 1e-6
REFINE_MAX_ITER = 1000
SYNTHETIC_STARTS = "reference"
SYNTHETIC_INTERVALS = 15  # the seed's grid
# Problem 3's stop criteria: the distribution narrower than 0.01 box units (about 1 % in
# each weight over the 0.1..2000 box) or best e flat to 1e-5 over cma's history window.
EXPERIMENTAL_TOLX = 0.01
EXPERIMENTAL_TOLFUN = 1e-5
# Problem 3's defaults, measured on model revision 3 from the seed's weights (docs/notes/
# identification.md): CMA-ES from nearest starts hands over to the local search, which stops
# on gtol — 38 min whole process on 2 cores.  The earlier defaults (CMA-ES alone, 'best'
# starts, one IPOP restart, 15 intervals) stalled unconverged after ~6 h on revision 1, and
# their 15-interval weights did not carry over to the 25-interval prediction.
EXPERIMENTAL_STARTS = "nearest"
EXPERIMENTAL_STRATEGY = "cma+local"
EXPERIMENTAL_RESTARTS = 0  # the local stage, not an IPOP restart, follows CMA-ES's stall
EXPERIMENTAL_INTERVALS = 25  # as `mjgait predict`, so the weights are identified on the mesh they are used on
STRATEGIES = ("cma", "local", "cma+local")
"""The upper level's search (``--strategy``): CMA-ES (the dissertation's method, a global
search), the local least-squares search on e's residuals (mjgait.bilevel.local), or
CMA-ES and then the local search from its estimate."""
DEFAULT_STRATEGY = "cma"
LOCAL_DIR = "local"  # the local stage of "cma+local", beside the CMA-ES files
HANDOVER = (10, 0.01)
"""'cma+local' hands over to the local search when CMA-ES's best e improved by less than 1 %
over 10 generations (or at cma's own stop).  Problem 3's e goes flat long before cma's tolx
while the weakly determined weights keep sigma wide (docs/notes/identification.md)."""


def lowest_j_solve(solve_from: Callable[[str], Solution], starts: Sequence[str],
                   fallback: str | None = None) -> tuple[Solution, int]:
    """Solve from every start and keep the converged solution of lowest J (the first on
    ties); only when none converged, solve from ``fallback``.  Returns the solution kept
    (the last solve when nothing converged) and the IPOPT iterations of all solves.

    Why several starts: walking has many local optima at the same weights, and the
    lower level of a bilevel problem is the *minimum* of J; the lowest J found from a few
    good starts is a better stand-in for it than one continuation (measured in
    ``GaitFitness``).
    """
    starts = list(dict.fromkeys(starts))
    if not starts:
        if fallback is None:
            raise ConfigError("the lower level needs at least one start")
        starts, fallback = [fallback], None
    sols = [solve_from(path) for path in starts]
    if fallback is not None and fallback not in starts and not any(s.success for s in sols):
        sols.append(solve_from(fallback))
    iterations = sum(int(s.iterations) for s in sols)
    ok = [s for s in sols if s.success]
    return (min(ok, key=lambda s: s.cost) if ok else sols[-1]), iterations


@dataclass(frozen=True)
class GaitFitness:
    """One lower-level evaluation (picklable: it is shipped to worker processes).

    Solves predictive J11 walking for weights w from the upper level's ``warm_start``
    (the best solution so far) when ``warm_from_best``, and from ``reference_start`` when
    given (the gait that best matches the target); keeps the converged solve of lowest J
    (``lowest_j_solve``), retrying from ``start`` only if none converged; saves the
    solution under ``store`` and returns e against the target stride.

    Why the reference start (Problem 2, MuJoCo 4.1.0, seed 1's run from the best solution
    so far only, which ended 25.5 from w*): at the best w of its generations 15, 30, 60 and
    124 the solve from the target reached a lower J than the run's own continuation (0.423
    / 0.495 / 0.485 / 0.467 against 0.480 / 0.565 / 0.560 / 0.525), and a much smaller e
    (0.05 / 0.10 / 0.08 / 0.04 against 0.67 / 0.59 / 0.59 / 0.41): the continuation had
    been following poor local optima.  Started from the target, e is smooth around w* (2e-5
    at w*, 2e-4, 2e-3, 4e-2 at log-normal perturbations of 5, 20, 50 %).  Keeping both
    starts did not cure it: the continuation still supplies low-J, low-e gaits away from w*
    (two seeds of three sat 10 from w*, where e from the target alone falls monotonically
    toward w*).
    """

    target: str  # solution.npz of a simulated target, or a gait-cycle CSV
    store: str
    start: str | None = None  # the fixed start (the fallback)
    warm_from_best: bool = True
    reference_start: str | None = None  # solution.npz solved from in every evaluation
    sd_policy: str = metrics.GROUP_SD.name
    sd_reference: str | None = None  # CSV whose SDs normalise the errors (Problem 2)
    n_intervals: int = 15
    substeps: int | None = None
    speed: float = DEFAULT_SPEED
    variant: str = DEFAULT_GAIT_VARIANT
    nthread: int = 1
    max_iter: int = 500
    obj_change_tol: float | None = None  # IPOPT's acceptable_obj_change_tol; None: the solver's default
    cost: str = "J11"  # the named cost (mjgait.costs.COSTS) whose parameters w are
    max_wall_s: float | None = None  # IPOPT's wall-time cap per lower-level solve (None: none)
    warm_max_iter: int | None = None  # IPOPT's iterations from the upper level's warm start (None: max_iter)
    retry_from_start: bool = True  # solve from ``start`` when no other start converged

    def _cycle(self, path: str, model) -> GaitCycle:
        p = Path(path)
        if p.suffix == ".csv":
            return read_gait_csv(p, body_weight_n=model.weight)
        return stride_cycle(Solution.load(p), model, muscles=False)

    def __call__(self, w: np.ndarray, warm_start) -> Evaluation:
        t0 = time.perf_counter()
        model = load_gait(edits=GAIT_VARIANTS[self.variant])
        prob = walking_problem(model, make_cost(self.cost, list(w)), speed=self.speed, n_intervals=self.n_intervals,
                               substeps=self.substeps)

        def solve_from(path: str) -> Solution:
            start = Solution.load(Path(path))
            guess = start.as_guess(with_multipliers=True)  # on another mesh, the solve carries it over
            warm = self.warm_max_iter is not None and path == warm_start and path != self.reference_start
            options = {"max_iter": self.warm_max_iter if warm else self.max_iter}
            if self.obj_change_tol is not None:
                options["acceptable_obj_change_tol"] = self.obj_change_tol
            if self.max_wall_s is not None:
                options["max_wall_time"] = float(self.max_wall_s)
            return solve(prob, guess, warm=True, nthread=self.nthread, print_every=0,
                         options=options,
                         meta={"weights": [float(v) for v in w], "started_from": str(path)})

        starts = [p for p in (warm_start if self.warm_from_best else None, self.reference_start) if p]
        sol, iterations = lowest_j_solve(solve_from, starts, self.start if self.retry_from_start else None)
        key = hashlib.blake2b(np.asarray(w, float).tobytes(), digest_size=8).hexdigest()
        store = Path(self.store)
        store.mkdir(parents=True, exist_ok=True)
        path = sol.save(store / f"w_{key}.npz")
        target = self._cycle(self.target, model)
        sd_from = self._cycle(self.sd_reference, model) if self.sd_reference else None
        cycle = stride_cycle(sol, model, muscles=False)
        r = metrics.gait_residuals(cycle, target, self.sd_policy, sd_from=sd_from)
        return Evaluation(e=float(r @ r), success=bool(sol.success), iterations=int(iterations),
                          wall_s=time.perf_counter() - t0, message=sol.message[:80], payload=str(path),
                          residuals=r)


def _check_weights(w, lower, upper, what: str) -> None:
    from .. import config  # noqa: PLC0415

    w = np.asarray(config.numbers_list(what, w, count=len(lower), positive=True))
    if np.any(w < np.asarray(lower)) or np.any(w > np.asarray(upper)):
        raise ConfigError(f"{what} {list(w)} lie outside the bounds {list(lower)}..{list(upper)}")


LOWER_LEVEL = "lower_level.json"
REFINE_DIR = "refine"
# What a study derives in its output folder besides the upper level's own files: a resumed
# run reuses them; --force removes them, so a new run with other settings cannot pick up a
# start, target or tracking gait solved under the old ones.
STUDY_PRODUCTS = ("start", "target", "target.tmp", "target_candidates", "tracking", "evaluations", REFINE_DIR,
                  LOWER_LEVEL, "summary.json", "convergence.png", "gait.png", "activations.png")


def _open(out: Path, resume: bool, force: bool) -> CheckpointStore:
    """The study's folder: refused if it holds a checkpoint unless resumed or forced; a
    forced run also loses the products of the old one (STUDY_PRODUCTS)."""
    return CheckpointStore(out, resume=resume, force=force, products=STUDY_PRODUCTS)


# the settings that decide what an evaluation computes (paths left out: --out may be given
# relative to another folder on resume)
_LOWER_LEVEL_KEYS = ("warm_from_best", "sd_policy", "n_intervals", "substeps", "speed", "variant", "max_iter",
                     "obj_change_tol", "max_wall_s")


def _lower_level_settings(fitness: GaitFitness) -> dict:
    out = {**{k: getattr(fitness, k) for k in _LOWER_LEVEL_KEYS},
           "reference_start": fitness.reference_start is not None, "sd_reference": fitness.sd_reference is not None}
    if fitness.cost != "J11":  # J11 runs keep the settings their checkpoints were written with
        out["cost"] = fitness.cost
    if fitness.warm_max_iter is not None or not fitness.retry_from_start:  # likewise
        out.update(warm_max_iter=fitness.warm_max_iter, retry_from_start=fitness.retry_from_start)
    return out


def _start_solution(out: Path) -> Path:
    """Where ``_initial_solution`` keeps the fixed start (known before it is solved)."""
    return out / "start" / "solution.npz"


def _initial_solution(out: Path, w0, n_intervals: int, substeps: int | None, speed: float, variant: str,
                      stream, cost: str = "J11") -> Path:
    """Predictive solution at the start weights (from the built-in guess): the first warm start."""
    path = _start_solution(out).parent
    if not (path / "solution.npz").exists():
        print(f"lower level at the start weights {[round(float(v), 4) for v in w0]} (built-in guess)", file=stream, flush=True)
        predict(WalkingJob(out=path, speed=speed, n_intervals=n_intervals, substeps=substeps, variant=variant,
                           print_every=0, force=True), cost, list(w0))
    return path / "solution.npz"


def run_synthetic(out: Path, *, true_weights=TRUE_WEIGHTS, start_weights=None, seed: int = 1,
                  lower_level_start=SEED_J11_WEIGHTS,
                  bounds=DEFAULT_BOUNDS, popsize: int | None = None, maxiter: int = 120, sigma0: float = 2.5,
                  restarts: int = DEFAULT_RESTARTS,
                  n_intervals: int = SYNTHETIC_INTERVALS, substeps: int | None = None, speed: float = DEFAULT_SPEED,
                  variant: str = DEFAULT_GAIT_VARIANT, sd_reference: Path | None = None, sd_policy: str = metrics.GROUP_SD.name,
                  starts: str = SYNTHETIC_STARTS, refine_generations: int = REFINE_GENERATIONS,
                  strategy: str = DEFAULT_STRATEGY, local_options: dict | None = None,
                  scheduler: str | None = None, resume: bool = False, force: bool = False, stream=None,
                  callback=None) -> dict:
    """Problem 2: generate the target gait with w*, recover w from a start far from it.

    Every lower level starts from the J11 gait at ``lower_level_start`` (default the seed's
    Problem 3 weights); the target is the lower-J one of the J11 gaits at w* solved from that
    start and from the built-in guess (see ``_make_target``), the same for every seed;
    the CMA-ES start ``start_weights`` is drawn per seed, at least x/÷3 from w* in every
    weight, unless given.  ``starts`` says where each lower level starts (``LOWER_LEVEL_STARTS``;
    the reference is the target gait).  Then, unless ``refine_generations`` is 0, a short
    second run refines the estimate with tighter lower levels (``refine_synthetic``); the
    summary reports the refined estimate and keeps the first run's under ``first_stage``.
    ``strategy`` (:data:`STRATEGIES`) picks the upper level's search; the refinement is
    CMA-ES's ('cma' only).
    """
    stream = stream or sys.stdout
    out = Path(out)
    lower, upper = bounds
    if isinstance(refine_generations, bool) or not isinstance(refine_generations, int) or refine_generations < 0:
        raise ConfigError(f"refine_generations must be a whole number >= 0, got {refine_generations!r}")
    _check_weights(true_weights, lower, upper, "true weights")
    rng = np.random.default_rng(seed)
    if start_weights is None:  # far from w*: log-uniform over the box, at least x/÷3 away
        while True:
            start_weights = np.exp(rng.uniform(np.log(lower), np.log(upper)))
            if np.all(np.abs(np.log(start_weights / np.asarray(true_weights))) > np.log(3.0)):
                break
    _check_weights(start_weights, lower, upper, "start weights")
    if sd_reference is not None and not Path(sd_reference).is_file():
        raise ConfigError(f"SD reference file not found: {sd_reference}")
    metrics.sd_policy(sd_policy)
    _check_weights(lower_level_start, lower, upper, "lower-level start weights")
    _check_starts(starts)
    _check_strategy(strategy)
    store = _open(out, resume, force)
    target_dir = out / "target"
    fitness = GaitFitness(target=str(target_dir / "solution.npz"), store=str(out / "evaluations"),
                          start=str(_start_solution(out)), sd_policy=sd_policy,
                          **_start_fields(starts, target_dir / "solution.npz"),
                          sd_reference=None if sd_reference is None else str(sd_reference),
                          n_intervals=n_intervals, substeps=substeps, speed=speed, variant=variant)
    store.guard(LOWER_LEVEL, _lower_level_settings(fitness))
    warm = _initial_solution(out, lower_level_start, n_intervals, substeps, speed, variant, stream)
    if not (target_dir / "solution.npz").exists():
        print(f"target gait with w* = {list(true_weights)}", file=stream, flush=True)
        _make_target(target_dir, true_weights, Path(warm).parent,
                     WalkingJob(out=target_dir, speed=speed, n_intervals=n_intervals, substeps=substeps,
                                variant=variant, print_every=0, force=True, nthread=1, max_iter=500), stream)
    with make_executor(scheduler) as ex:
        res = _search(fitness, lower, upper, out, strategy=strategy, w0=np.asarray(start_weights), warm=warm,
                      names=list(WEIGHT_NAMES), executor=ex, resume=resume, force=force, callback=callback,
                      stream=stream, cma={"sigma0": sigma0, "popsize": popsize, "maxiter": maxiter, "seed": seed,
                                          "restarts": restarts, **_warm_from(starts)}, local=local_options)
        w_true = np.asarray(true_weights, float)
        summary = {"problem": "synthetic", "strategy": strategy, "converged": bool(res.converged),
                   **_estimates(res, w_true), "true_weights": list(true_weights),
                   "start_weights": list(map(float, start_weights)),
                   "lower_level_start_weights": list(map(float, lower_level_start)), "generations": res.generations,
                   "evaluations": res.evaluations, "failures": res.failures, "wall_s": res.wall_s,
                   "success": res.success, "message": res.message, "sd_policy": sd_policy, "seed": seed,
                   "n_intervals": n_intervals, "substeps": substeps, "bounds": [list(lower), list(upper)],
                   "lower_level_starts": starts, "refine_generations": refine_generations}
        if (target_dir / TARGET_CHOICE).exists():
            summary["target"] = json.loads((target_dir / TARGET_CHOICE).read_text())
        if res.success and res.payload is not None:
            summary["target_check"] = check_target(fitness, w_true, res.payload, out / TARGET_CHECK_DIR, stream)
        summary["environment"] = environment()
        _warn_bounds(summary, lower, upper, stream)
        write_json(out / "summary.json", summary)  # the first stage is kept if the refinement fails
        _history_figure(out, res, true_weights)
        if refine_generations and strategy == "cma":
            ref = refine_synthetic(out, fitness, res, true_weights, bounds=bounds, popsize=popsize,
                                   generations=refine_generations, seed=seed, executor=ex, resume=resume,
                                   force=force, callback=callback, stream=stream)
            summary = _with_refinement(summary, res, ref, w_true, out / REFINE_DIR)
            _warn_bounds(summary, lower, upper, stream)
            write_json(out / "summary.json", summary)
            _history_figure(out / REFINE_DIR, ref, true_weights)
    return summary


TARGET_CHECK_DIR = "target_check"
# Another optimum at w*: a gait this far from the target (e; the same basin re-solved gives
# ~2e-4, the Problem 2 case of docs/notes/identification.md 0.057) whose J is not above the
# target's by more than the lower level's own tolerance (acceptable_obj_change_tol 1e-4).
TARGET_E_OTHER = 1e-2
TARGET_J_RTOL = 1e-4


def check_target(fitness: GaitFitness, w_true, best_gait: str, store: Path, stream) -> dict:
    """Whether the target (``fitness.target``, a solution) is still the lowest-J gait known
    at w*: the lower level at w* solved from the search's best gait.  If that reaches another gait (e above
    ``TARGET_E_OTHER``) with no higher J (``TARGET_J_RTOL``), the lower level has another
    optimum at w* (the target is one of several), e(w*) is not 0
    for searches that reach it, and ‖w - w*‖ does not measure the upper level; the summary
    says so (measured in docs/notes/identification.md)."""
    from_best = dataclasses.replace(fitness, warm_from_best=True, reference_start=None, store=str(store))
    ev = from_best(np.asarray(w_true, float), best_gait)
    j_target = Solution.load(Path(fitness.target)).cost
    j_best = Solution.load(Path(ev.payload)).cost if ev.success else math.nan
    lower = bool(ev.success and ev.e > TARGET_E_OTHER and j_best <= j_target * (1.0 + TARGET_J_RTOL))
    out = {"J_target": float(j_target), "J_at_w_true_from_best_gait": float(j_best), "e_of_that_gait": float(ev.e),
           "success": bool(ev.success), "target_is_lowest": not lower}
    if lower:
        print(f"warning: at w* the lower level started from the search's best gait reaches J {j_best:.6f} "
              f"(the target's {j_target:.6f}) with another gait, e {ev.e:.3g}: the target is not the lowest-J gait "
              "at w*, so "
              "||w - w*|| does not measure the search", file=stream, flush=True)
    return out


def refine_synthetic(out: Path, fitness: GaitFitness, first, true_weights, *, bounds, popsize: int | None,
                     generations: int, seed: int, executor, resume: bool, force: bool, callback=None,
                     stream=None):
    """Problem 2's second stage, in ``out/refine``: CMA-ES from the first run's estimate
    (``REFINE_SIGMA``, no restarts) with lower levels converged to ``REFINE_OBJ_CHANGE_TOL``,
    against the target re-solved at w* by exactly that lower level, so that e(w*) = 0.

    Why (MuJoCo 4.1.0, seed 1's run, which ended 0.45 from w*): at the first run's tolerance a
    solve from the target stops after the minimum 10 iterations wherever w is near w*, so e
    there measures ten steps, not an optimum: e(w*) was 2.1e-5 while the run's estimate had
    7e-6, and the three seeds' estimates all had w2 and w3 low by 0.06-0.17 and 0.15-0.25.
    With the tighter tolerance and the re-solved target, e along the line from w* to that
    estimate rose steadily, 0 / 2.9e-6 / 3.9e-6 / 6.9e-6 / 1.4e-5 / 2.1e-5 / 4.2e-5 at 0 / 0.1 /
    0.25 / 0.5 / 0.75 / 1 / 1.5 of the way; at the first run's tolerance it was not monotonic.
    The tight solves take a median 140-180 IPOPT iterations instead of ~10 (142 evaluations/h
    against 6130/h on 2 processes, scripts/bench_bilevel.py), hence a short second stage
    rather than a tight first one.
    """
    stream = stream or sys.stdout
    rdir = out / REFINE_DIR
    lower, upper = bounds
    tight = dataclasses.replace(fitness, obj_change_tol=REFINE_OBJ_CHANGE_TOL, max_iter=REFINE_MAX_ITER,
                                target=str(rdir / "target" / "solution.npz"), store=str(rdir / "evaluations"))
    CheckpointStore(rdir, resume=resume).guard(LOWER_LEVEL, _lower_level_settings(tight))
    _refined_target(rdir / "target", tight, Path(fitness.target), true_weights, stream)
    use_mean = bool(first.mean_success) and first.mean_w is not None
    w0 = np.asarray(first.mean_w if use_mean else first.w, float)
    print(f"refinement: {generations} generations from {[round(float(v), 4) for v in w0]} "
          f"(lower levels to acceptable_obj_change_tol {REFINE_OBJ_CHANGE_TOL:g})", file=stream, flush=True)
    return optimize(tight, lower, upper, rdir, w0=w0, sigma0=REFINE_SIGMA, popsize=popsize, maxiter=generations,
                    seed=seed, restarts=0, warm_start=fitness.start, names=list(WEIGHT_NAMES), executor=executor,
                    resume=resume, force=force, callback=callback)


def _refined_target(target_dir: Path, tight: GaitFitness, first_target: Path, true_weights, stream) -> None:
    """``target_dir/solution.npz``: the lower level ``tight`` at w*, started from the first
    target; refused (ConfigError) if that solve does not converge."""
    path = target_dir / "solution.npz"
    if path.exists():
        return
    print("refinement target: the target re-solved at w* with the tighter lower level", file=stream, flush=True)
    solver = dataclasses.replace(tight, target=str(first_target), warm_from_best=False,
                                 reference_start=str(first_target), store=str(target_dir.with_name("target_solve")))
    ev = solver(np.asarray(true_weights, float), None)
    if not ev.success:
        raise ConfigError(f"the target re-solved at w* did not converge ({ev.message}); cannot refine")
    tmp = target_dir.with_name(target_dir.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    sol = Solution.load(Path(ev.payload))
    sol.save(tmp / "solution.npz")  # arrays and their metadata file
    write_json(tmp / TARGET_CHOICE, {"solved_from": str(first_target), "e_against_first_target": ev.e,
                                     "iterations": ev.iterations, "J": float(sol.cost),
                                     "acceptable_obj_change_tol": tight.obj_change_tol})
    shutil.rmtree(target_dir, ignore_errors=True)
    os.replace(tmp, target_dir)


def _with_refinement(summary: dict, first, ref, w_true: np.ndarray, rdir: Path) -> dict:
    """The summary with the refined estimate on top and the first run's under ``first_stage``."""
    refined = _estimates(ref, w_true)
    keys = (*refined, "generations", "evaluations", "failures", "wall_s", "success", "message")
    out = {**summary, "first_stage": {k: summary[k] for k in keys if k in summary}}
    out.update(refined)
    out.update({"generations": first.generations + ref.generations, "evaluations": first.evaluations + ref.evaluations,
                "failures": first.failures + ref.failures, "wall_s": first.wall_s + ref.wall_s,
                "success": bool(ref.success), "message": f"refinement: {ref.message}"})
    out["refinement"] = {"generations": ref.generations, "evaluations": ref.evaluations, "failures": ref.failures,
                         "wall_s": ref.wall_s, "sigma0": REFINE_SIGMA, "obj_change_tol": REFINE_OBJ_CHANGE_TOL,
                         "max_iter": REFINE_MAX_ITER,
                         "target": json.loads((rdir / "target" / TARGET_CHOICE).read_text())}
    return out


TARGET_CHOICE = "target_choice.json"


def pick_target(candidates: list[dict]) -> dict:
    """The converged candidate of lowest J (the first on ties); ConfigError if none converged."""
    ok = [c for c in candidates if c["success"]]
    if not ok:
        detail = "; ".join(f"{c['start']}: {c['message']}" for c in candidates)
        raise ConfigError(f"the target gait did not converge from any start ({detail}); cannot identify weights")
    return min(ok, key=lambda c: c["J"])


def _make_target(target_dir: Path, true_weights, start_dir: Path, job: WalkingJob, stream) -> None:
    """The synthetic target: the lowest-J J11 gait at w* among two starts, the evaluations'
    fixed start and the built-in guess.

    Why not just the fixed start: walking at w* has several local optima, and a target that is
    not the lowest-J one found there is not what the identification's lower levels, which
    continue from gait to gait, converge to at w* — measured (15 intervals): from the fixed start
    J 0.5008, from the built-in guess 0.4449, and from the best gait of a Problem 2 run, at w*,
    0.4838 with e 0.37; that run ended 13.6 from w*.
    """
    candidates = []
    for name, guess in (("fixed start", start_dir), ("built-in guess", None)):
        folder = target_dir.parent / "target_candidates" / name.replace(" ", "_")
        sol, _ = predict(dataclasses.replace(job, out=folder, guess=guess), "J11", list(true_weights))
        candidates.append({"start": name, "success": bool(sol.success), "J": float(sol.cost),
                           "iterations": int(sol.iterations), "message": sol.message[:80], "folder": str(folder)})
        print(f"  target from the {name}: J {sol.cost:.6f} ({'converged' if sol.success else 'NOT converged'})",
              file=stream, flush=True)
    chosen = pick_target(candidates)
    tmp = target_dir.with_name(target_dir.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(chosen["folder"], tmp)
    write_json(tmp / TARGET_CHOICE, {"chosen": chosen["start"], "J": chosen["J"], "candidates": candidates})
    shutil.rmtree(target_dir, ignore_errors=True)  # an interrupted earlier attempt, without a solution
    os.replace(tmp, target_dir)


def experimental_defaults(cost: str) -> tuple[tuple[float, ...], tuple[tuple[float, ...], tuple[float, ...]],
                                              tuple[str, ...]]:
    """(start parameters, box, names) of Problem 3 for a named cost: J11's start and wide
    box (EXPERIMENTAL_BOUNDS); any other cost's seed values and the box the seed searched
    (mjgait.costs.COSTS)."""
    spec = cost_spec(cost)
    if not spec.parameters or spec.bounds is None:
        raise ConfigError(f"cost {spec.name} has no parameters to identify; costs with parameters: "
                          f"{', '.join(n for n, c in COSTS.items() if c.parameters)}")
    if spec.name == "J11":
        return tuple(SEED_J11_WEIGHTS), EXPERIMENTAL_BOUNDS, tuple(WEIGHT_NAMES)
    return tuple(spec.default), spec.bounds, tuple(spec.parameters)


def run_experimental(out: Path, reference: Path, *, cost: str = "J11", start_weights=None, seed: int = 1,
                     bounds=None, popsize: int | None = None, maxiter: int = 120, sigma0: float = 2.5,
                     restarts: int = EXPERIMENTAL_RESTARTS,
                     n_intervals: int = EXPERIMENTAL_INTERVALS, substeps: int | None = None,
                     speed: float = DEFAULT_SPEED,
                     variant: str = DEFAULT_GAIT_VARIANT, sd_policy: str = metrics.GROUP_SD.name,
                     starts: str = EXPERIMENTAL_STARTS, tolx: float = EXPERIMENTAL_TOLX,
                     tolfun: float = EXPERIMENTAL_TOLFUN, strategy: str = EXPERIMENTAL_STRATEGY,
                     local_options: dict | None = None, scheduler: str | None = None, resume: bool = False,
                     force: bool = False, stream=None, callback=None, command: str | None = None) -> dict:
    """Problem 3: fit a cost's parameters (J11's weights by default; any named cost with
    parameters, ``cost``, the seed's Table S-3 way) to measured gait; compare with
    tracking and J2.  ``start_weights``/``bounds`` None: :func:`experimental_defaults`.

    The tracking solution is solved first: it is the reference start of ``starts``
    (``LOWER_LEVEL_STARTS``).  ``tolx`` (box units) and ``tolfun`` are CMA-ES's own stop
    criteria (the defaults suit e's lower-level noise; cma's 1e-11 would never be met).
    The folder gets ``weights.json``, an identified-weights file (:func:`run_weights`;
    ``command`` is recorded in it) usable as ``mjgait predict --weights``.
    """
    stream = stream or sys.stdout
    out = Path(out)
    from .. import config  # noqa: PLC0415

    reference = config.existing_file("--reference", reference, "gait-cycle CSV")
    cost = cost_spec(cost).name
    default_start, default_box, names = experimental_defaults(cost)
    start_weights = default_start if start_weights is None else tuple(start_weights)
    lower, upper = default_box if bounds is None else bounds
    if not (len(start_weights) == len(lower) == len(upper) == len(names)):
        raise ConfigError(f"{cost} has {len(names)} parameters ({', '.join(names)}): the start and both bounds "
                          f"need {len(names)} values each")
    _check_weights(start_weights, lower, upper, "start weights")
    metrics.sd_policy(sd_policy)
    model = load_gait(edits=GAIT_VARIANTS[variant])
    config.reference_file("--reference", reference, body_weight_n=model.weight)  # fails early on a bad file
    _check_starts(starts)
    _check_strategy(strategy)
    store = _open(out, resume, force)
    fitness = GaitFitness(target=str(reference), store=str(out / "evaluations"),
                          start=str(_start_solution(out)),
                          sd_policy=sd_policy, n_intervals=n_intervals, substeps=substeps, speed=speed,
                          variant=variant, cost=cost, **_start_fields(starts, out / "tracking" / "solution.npz"))
    store.guard(LOWER_LEVEL, _lower_level_settings(fitness))
    warm = _initial_solution(out, start_weights, n_intervals, substeps, speed, variant, stream, cost)
    tsol, tsum = _tracking(WalkingJob(out=out / "tracking", speed=speed, n_intervals=n_intervals, substeps=substeps,
                                      variant=variant, reference=reference, print_every=0, force=True), stream)
    with make_executor(scheduler) as ex:
        res = _search(fitness, lower, upper, out, strategy=strategy, w0=np.asarray(start_weights), warm=warm,
                      names=list(names), executor=ex, resume=resume, force=force, callback=callback, stream=stream,
                      cma={"sigma0": sigma0, "popsize": popsize, "maxiter": maxiter, "seed": seed,
                           "restarts": restarts, "tolx": tolx, "tolfun": tolfun, **_warm_from(starts)},
                      local=local_options)
    summary = {"problem": "experimental", "cost": cost, "parameters": list(names), "strategy": strategy,
               **_estimates(res, None),
               "sd_policy": sd_policy,
               "tolx": tolx, "tolfun": tolfun, "n_intervals": n_intervals, "variant": variant,
               "lower_level_starts": starts,
               "generations": res.generations, "evaluations": res.evaluations, "failures": res.failures,
               "wall_s": res.wall_s, "success": res.success, "converged": res.converged, "message": res.message,
               "reference": str(reference),
               "bounds": [list(lower), list(upper)]}
    _warn_bounds(summary, lower, upper, stream)
    _warn_unmoved(summary, res, stream)
    # comparisons of Figure 2.4-2.6: the identified gait, a tracking solution, effort only (J2)
    comparisons = {}
    payload = res.mean_payload if summary["estimate"] == "distribution mean" else res.payload
    best = Solution.load(payload) if payload else None
    if best is not None:
        comparisons["bilevel"] = _compare(best, model, reference)
    comparisons["tracking"] = {k: tsum.get(k) for k in ("success", "e", "E_kinematics_sd", "E_grf_sd")}
    jsol, jsum = predict(WalkingJob(out=out / "effort_j2", speed=speed, n_intervals=n_intervals, substeps=substeps,
                                    variant=variant, reference=reference, print_every=0, force=True, guess=Path(warm).parent),
                         "J2")
    comparisons["effort_j2"] = {k: jsum.get(k) for k in ("success", "e", "E_kinematics_sd", "E_grf_sd")}
    summary["comparisons"] = comparisons
    summary["environment"] = environment()
    write_json(out / "summary.json", summary)
    if best is not None and best.success:
        from ..weights import write_weights_file  # noqa: PLC0415

        check = {**comparisons["bilevel"], "weights": summary["w"], "reference": str(reference)}
        write_weights_file(out / "weights.json",
                           run_weights(out, check, command or shlex.join(["python", *sys.argv])))
    _history_figure(out, res, None)
    _comparison_figure(out, model, reference, {"bilevel": best, "tracking": tsol, "J2 (effort)": jsol}, cost)
    return summary


_GENERATION_LINE = re.compile(r"^gen\s+(\d+)\s+best_e\s+(\S+)\s+sigma\s+(\S+)\s+evals\s+(\d+)")


def run_weights(out: Path, check: dict, command: str, evaluation: tuple[int, int] | None = None,
                selection: str | None = None) -> dict:
    """The identified-weights record (:func:`mjgait.weights.make_record`) of the
    identification run in ``out``: its estimate once the run has finished (its
    ``summary.json``), else its best successful evaluation so far (``evaluations.jsonl``),
    marked not converged with the generation and step size reached (``progress.log``).
    ``check`` is the summary of a solve with those weights (``mjgait predict``'s
    ``summary.json``, or the run's own comparison): its ``weights`` must be the record's,
    its e and E go into the record, its ``reference`` names the data file.  ``evaluation``
    (generation, index) exports that evaluation of the run instead, with ``selection``
    saying why it was chosen."""
    from ..weights import make_record  # noqa: PLC0415

    out = Path(out)
    try:
        lower = json.loads((out / LOWER_LEVEL).read_text())
    except (OSError, json.JSONDecodeError):
        raise ConfigError(f"{out} is not an identification run (no readable {LOWER_LEVEL})") from None
    cost = lower.get("cost", "J11")
    summary_path = out / "summary.json"
    if summary_path.is_file() and evaluation is None:
        summary = json.loads(summary_path.read_text())
        w = summary["w"]
        ident = {"converged": bool(summary.get("converged", False)), "status": summary["message"],
                 "estimate": summary["estimate"], "generations": summary["generations"],
                 "evaluations": summary["evaluations"], "e_search": summary["e"], "wall_s": summary["wall_s"],
                 "weights_at_bounds": summary.get("weights_at_bounds", {}), "bounds": summary.get("bounds"),
                 "strategy": summary.get("strategy")}
        if summary.get("intervals"):  # the local search's: which weights the data determine, and how well
            ident["intervals"] = summary["intervals"]
        if summary.get("directions"):  # ... and which combinations of them
            ident["directions"] = summary["directions"]
    else:
        rows = [json.loads(line) for line in (out / "evaluations.jsonl").read_text().splitlines() if line.strip()]
        done = [r for r in rows if r["success"] and r["e"] is not None]
        if not done:
            raise ConfigError(f"{out}: no successful evaluation yet")
        if evaluation is None:
            best = min(done, key=lambda r: r["e"])
        else:
            picked = [r for r in done if (r["generation"], r["index"]) == tuple(evaluation)]
            if not picked:
                raise ConfigError(f"{out}: no successful evaluation {evaluation[0]}:{evaluation[1]} (generation:index)")
            best = picked[0]
        w = best["w"]
        gens = [m for m in map(_GENERATION_LINE.match, (out / "progress.log").read_text().splitlines()) if m]
        last = gens[-1] if gens else None
        finished = summary_path.is_file()
        ident = {"converged": False,
                 "status": ("an evaluation of the finished search" if finished else
                            "search in progress, CMA-ES has not met its stop criteria"),
                 "estimate": "best evaluation" if evaluation is None else "chosen evaluation",
                 "best_generation": best["generation"], "best_index": best["index"],
                 "generations": int(last.group(1)) if last else None,
                 "sigma": float(last.group(3)) if last else None,
                 "evaluations": len(rows), "e_search": best["e"],
                 "rank_in_search": 1 + sum(r["e"] < best["e"] for r in done)}
    if selection:
        ident["selection"] = selection
    if len(check.get("weights", [])) != len(w) or not np.allclose(check["weights"], w, rtol=1e-9, atol=0):
        raise ConfigError(f"the check solve used weights {check.get('weights')}, not the run's {list(w)}")
    return make_record(cost, lower["variant"], w, data_file=check["reference"], sd_policy=lower["sd_policy"],
                       quality=check, identification={**ident, "n_intervals": lower["n_intervals"],
                                                      "speed": lower["speed"]},
                       command=command, environment=environment())


def _check_strategy(strategy: str) -> None:
    if strategy not in STRATEGIES:
        raise ConfigError(f"unknown --strategy {strategy!r}; choose from {', '.join(STRATEGIES)}")


def _search(fitness, lower, upper, out: Path, *, strategy: str, w0, warm, names, executor, resume: bool,
            force: bool, callback, stream, cma: dict, local: dict | None = None):
    """Run the upper level by ``strategy`` (:data:`STRATEGIES`) and return its
    BilevelResult; for 'cma+local' the local stage's, with the CMA-ES stage's under
    ``first_stage``."""
    from ..bilevel.local import local_search  # noqa: PLC0415
    from ..bilevel.store import CHECKPOINT  # noqa: PLC0415

    local = dict(local or {})
    if strategy == "local":
        return local_search(fitness, lower, upper, out, w0=w0, warm_start=str(warm), names=names,
                            executor=executor, resume=resume, force=force, **local)
    res = optimize(fitness, lower, upper, out, w0=w0, warm_start=str(warm), names=names, executor=executor,
                   resume=resume, force=force, callback=callback,
                   **({**cma, "handover": HANDOVER} if strategy == "cma+local" else cma))
    if strategy == "cma":
        return res
    use_mean = bool(res.mean_success) and res.mean_w is not None and not (res.mean_e > res.e)
    start_w, start = (res.mean_w, res.mean_payload) if use_mean else (res.w, res.payload)
    print(f"local least squares from CMA-ES's {'distribution mean' if use_mean else 'best evaluation'} "
          f"{[round(float(v), 4) for v in start_w]}", file=stream, flush=True)
    # a run resumed after CMA-ES handed over but before the local stage saved anything starts that stage afresh
    local_resume = resume and (out / LOCAL_DIR / CHECKPOINT).exists()
    loc = local_search(fitness, lower, upper, out / LOCAL_DIR, w0=start_w, warm_start=start or str(warm),
                       names=names, executor=executor, resume=local_resume, force=force, **local)
    loc.local["first_stage"] = {"strategy": "cma", "w": [float(v) for v in start_w], "e": float(
        res.mean_e if use_mean else res.e), "generations": res.generations, "evaluations": res.evaluations,
        "converged": res.converged, "message": res.message}
    return dataclasses.replace(loc, evaluations=loc.evaluations + res.evaluations, failures=loc.failures + res.failures,
                               wall_s=loc.wall_s + res.wall_s, history=res.history)


def _check_starts(starts: str) -> None:
    if starts not in LOWER_LEVEL_STARTS:
        raise ConfigError(f"unknown lower-level starts {starts!r}; choose from {', '.join(LOWER_LEVEL_STARTS)}")


def _warm_from(starts: str) -> dict:
    """CMA-ES's ``warm_from`` for a ``LOWER_LEVEL_STARTS`` name (given only where it is not
    the default, so that checkpoints of the other choices resume as before)."""
    return {"warm_from": "nearest"} if starts == "nearest" else {}


def _start_fields(starts: str, reference: Path) -> dict:
    """GaitFitness fields for a ``LOWER_LEVEL_STARTS`` name."""
    _check_starts(starts)
    if starts == "nearest":
        return {"warm_from_best": True, "reference_start": None, "warm_max_iter": NEAREST_MAX_ITER,
                "retry_from_start": False}
    return {"warm_from_best": starts in ("both", "best"),
            "reference_start": str(reference) if starts in ("both", "reference") else None}


def _tracking(job: WalkingJob, stream) -> tuple[Solution, dict]:
    """The tracking solution of Problem 3, solved once: a resumed run reuses it, so its
    evaluations keep the same second start."""
    from .jobs import track  # noqa: PLC0415

    path = job.out / "solution.npz"
    if path.exists() and (job.out / "summary.json").exists():
        return Solution.load(path), json.loads((job.out / "summary.json").read_text())
    print("tracking solution (second lower-level start and comparison)", file=stream, flush=True)
    return track(job)


def _estimates(res, w_true: np.ndarray | None) -> dict:
    """The reported weights: a local search's point (with its stop criterion and each
    weight's interval), or the final mean of the CMA-ES distribution, solved once at the
    end (robust to the lower level's tolerance noise, see mjgait.bilevel), or the best
    evaluation when that solve failed; both are listed."""
    use_mean = bool(res.mean_success) and res.mean_w is not None
    w = np.asarray(res.mean_w if use_mean else res.w, float)
    estimate = "distribution mean" if use_mean else "best evaluation"
    local = {}
    if res.local is not None:
        estimate = "local least squares"
        local = {"stop": res.local["stop"], "intervals": res.local["intervals"],
                 "directions": res.local.get("directions"), "local": res.local}
    out = {"w": w.tolist(), "e": float(res.mean_e if use_mean else res.e),
           "runs": res.runs, "chosen_run": res.chosen_run, **local,
           "estimate": estimate,
           "w_best_evaluation": list(map(float, res.w)), "e_best_evaluation": res.e,
           "w_distribution_mean": None if res.mean_w is None else list(map(float, res.mean_w)),
           "e_distribution_mean": res.mean_e, "distribution_mean_converged": bool(res.mean_success)}
    if w_true is not None:
        out["weight_error"] = float(np.linalg.norm(w - w_true))
        out["weight_error_best_evaluation"] = float(np.linalg.norm(np.asarray(res.w) - w_true))
        if res.mean_w is not None:
            out["weight_error_distribution_mean"] = float(np.linalg.norm(np.asarray(res.mean_w) - w_true))
    return out


def weights_at_bounds(w, lower, upper, tol: float = 0.01, names=WEIGHT_NAMES) -> dict[str, str]:
    """Parameters within ``tol`` (relative) of a bound, by name (``names``: J11's weights
    unless given): the box, not the data, may have stopped them."""
    out = {}
    for name, wi, lo, hi in zip(names, w, lower, upper, strict=True):
        if wi >= hi * (1.0 - tol):
            out[name] = "upper"
        elif wi <= lo * (1.0 + tol):
            out[name] = "lower"
    return out


def _warn_bounds(summary: dict, lower, upper, stream) -> None:
    hits = weights_at_bounds(summary["w"], lower, upper, names=summary.get("parameters", WEIGHT_NAMES))
    summary["weights_at_bounds"] = hits
    if hits:
        names = ", ".join(f"{k} ({v})" for k, v in hits.items())
        print(f"warning: estimate at the search bounds: {names}; widen them with --lower/--upper",
              file=stream, flush=True)


def _warn_unmoved(summary: dict, res, stream) -> None:
    """Count the converged lower levels that ended where they started (0 iterations): there
    the cost is flat to the solver's tolerance, and e cannot tell those parameters apart."""
    unmoved = sum(1 for r in res.records if r.success and r.iterations == 0)
    summary["unmoved_evaluations"] = unmoved
    if unmoved:
        print(f"warning: {unmoved} of {len(res.records)} lower levels ended where they started (0 iterations): "
              "the cost is flat there, so e does not tell those parameters apart", file=stream, flush=True)


def _compare(sol: Solution, model, reference: Path) -> dict:
    ref = read_gait_csv(reference, body_weight_n=model.weight)
    cyc = stride_cycle(sol, model, muscles=False)
    out = {"success": sol.success}
    for policy, tail in ((metrics.GROUP_SD, ""), (metrics.DATA_SD, "_data_sd")):
        q = metrics.gait_quality(cyc, ref, policy)
        out.update({f"e{tail}": metrics.gait_error(cyc, ref, policy), f"E_kinematics_sd{tail}": q["E_kinematics_sd"],
                    f"E_grf_sd{tail}": q["E_grf_sd"]})
    return out


def _history_figure(out: Path, res, true_weights) -> None:
    """The best e (and ||w - w*||) per CMA-ES generation, or per batch of lower levels of
    a local search."""
    from types import SimpleNamespace  # noqa: PLC0415

    from ..viz.figures import bilevel_figure  # noqa: PLC0415

    history = res.history
    if res.local is not None:  # best so far after each batch of the local search's evaluations
        history, best = [], None
        for batch in sorted({r.generation for r in res.records}):
            for r in (r for r in res.records if r.generation == batch and r.success):
                if best is None or r.e < best.e:
                    best = r
            if best is not None:
                history.append(SimpleNamespace(generation=batch, best_e=best.e, best_w=best.w, run=0))
    bilevel_figure(history, out / "convergence.png", true_weights=true_weights)


def _comparison_figure(out: Path, model, reference: Path, sols: dict, cost: str = "J11") -> None:
    from ..viz.figures import activation_figure, gait_figure  # noqa: PLC0415

    ref = read_gait_csv(reference, body_weight_n=model.weight)
    cycles = {k: stride_cycle(s, model) for k, s in sols.items() if s is not None}
    gait_figure(cycles, out / "gait.png", reference=ref, title=f"{cost} with identified parameters vs tracking and J2")
    activation_figure(cycles, out / "activations.png", muscles=("ham", "bfsh", "gmax", "il", "rf", "vas",
                                                               "gas", "sol", "dor"))
