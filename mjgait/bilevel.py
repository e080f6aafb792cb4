"""Upper level of the bilevel identification: CMA-ES over bounded positive cost weights.

``min_w e(x*(w))`` with ``lower <= w <= upper``, where ``evaluate(w, warm_start)`` solves
the lower level and returns its gait error as an :class:`Evaluation`.  The seed used a
genetic algorithm (population 40, 140 generations); here CMA-ES (``cma``, ask/tell)
samples a generation, an executor evaluates it in parallel, and the run is checkpointed
after every generation so a crashed or pre-empted job resumes where it stopped.

Search space.  CMA-ES works on ``z = 10 (ln w - ln lower) / (ln upper - ln lower)``, the
log of each weight scaled onto the box ``[0, 10]``, handled by cma's ``bounds`` option
(a smooth bound transform: every evaluated ``w`` lies within the bounds).  Log scaling
because cost weights are positive and only their ratios matter, so a step should change a
weight by a factor, not by an amount; the seed's optimum spans 5 to 94 and the toy
bounds span four decades.  Scaling onto a common box because then one ``sigma0`` (in box
units, default 2.5 = a quarter of the box, cma's rule of thumb) suits every weight
however many decades its bounds span.  The default start is the box centre, the
geometric mean of the bounds.

Determinism.  cma draws its normal samples from a ``numpy.random.Generator`` owned by the
CMA-ES object (option ``randn``), not from numpy's global random state, so the whole
random stream is pickled with the checkpoint.  A generation's evaluations are assembled
in ask order whichever worker finishes first, penalties and warm starts are derived from
the recorded evaluations only, cma's stop test (which has side effects) runs exactly once
per generation, and cma's signals file and log files are disabled.  Resuming with the same
settings therefore continues bit for bit like an uninterrupted run; at most the
generation that was running is lost.

Failures.  An evaluation that fails (``success=False``, non-finite ``e``, an exception, a
dead worker) is recorded and ranked below every success: CMA-ES sees ``penalty`` (by
default the worst successful ``e`` so far plus its magnitude plus 1) plus the failure's
distance in the box from the best success, so failures point back to where the lower
level converges.  While nothing has succeeded, cma's f-value stop criteria are ignored.

Estimate.  When the run ends, the lower level is also solved once at the mean of the
search distribution (cma's ``xfavorite``), warm from the best solution; the result
reports both.  For a noisy fitness the mean, which averages the selected samples, is the
better estimate: in Problem 2 (seed 1, 120 generations) re-solving at the true weights
from the target's own solution gives e = 2.7e-5, more than the best evaluation's
1.9e-5 — the best is selected among values within the lower level's tolerance — and
the best evaluation lies 0.56 from w*, the final mean 0.15.

Restarts.  With ``restarts`` > 0 a CMA-ES run that meets cma's termination criteria, or
stalls (its best e flat while its step size stays large: stuck in a basin, not
converged), is followed by a new run from the start point with twice the population
(IPOP-CMA-ES, Auger & Hansen 2005); the estimate comes from the run with the lowest best
e.  Each run has ``maxiter`` generations; reaching them ends the whole search.  A new run
is independent of the old one in its warm starts too: they come from its own best
solution, or the given ``warm_start`` until it has one — a lower level carried over from
a run stuck far from the optimum would keep the new run on that run's branch of gaits.

Output folder (``out_dir``):

- ``checkpoint.pkl``: pickled dict (settings, the CMA-ES object, every evaluation, the
  per-generation history, the best evaluation and its payload, elapsed wall time),
  replaced atomically after every generation.
- ``evaluations.csv`` and ``evaluations.jsonl``: every evaluation so far, one per line.
- ``progress.log``: one line per generation (also printed when ``verbose``).
- ``result.json``: summary of a finished run, with the package versions it started under
  (``environment``; ``environment_resumed`` when a resume ran under others, which the
  log warns about: bit-for-bit continuation needs the same versions).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import math
import numbers
import os
import pickle
import secrets
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import CheckpointError, ConfigError
from .executors import Executor, ProcessExecutor, SerialExecutor, TaskFailure
from .io import environment

if TYPE_CHECKING:
    import cma

__all__ = ["BilevelResult", "Evaluation", "GenerationInfo", "Record", "optimize"]

BOX = 10.0  # CMA-ES searches the scaled log box [0, BOX]^n
CHECKPOINT = "checkpoint.pkl"
OUTPUT_FILES = (CHECKPOINT, "evaluations.csv", "evaluations.jsonl", "progress.log", "result.json")
_FORMAT = 1
_NO_SUCCESS_PENALTY = 1e30  # ranked value of failures while nothing has succeeded yet
# Settings cma must not take from ``cma_options`` because optimize() owns them.
_RESERVED_CMA_OPTIONS = {"bounds", "seed", "randn", "popsize", "maxiter", "tolfun", "tolx", "verbose",
                         "verb_disp", "verb_log", "verb_filenameprefix", "signals_filename"}
# cma's stop criteria that compare f-values: meaningless while every f is a failure's penalty.
_F_STOPS = {"tolfun", "tolfunrel", "tolfunhist", "tolflatfitness", "tolstagnation"}


@dataclass(frozen=True)
class Evaluation:
    """What one lower-level solve reports back to the upper level.

    ``payload`` is anything picklable the next generation can warm-start from (typically
    the path of a saved lower-level solution); ``wall_s`` left NaN is filled in with the
    measured time of the call.
    """

    e: float
    success: bool
    iterations: int = 0
    wall_s: float = math.nan
    message: str = ""
    payload: Any = None


@dataclass(frozen=True, eq=False)
class Record:
    """One evaluation as logged: ``f`` is the value CMA-ES ranked (``e``, or the penalty)."""

    generation: int  # 1-based
    index: int  # position in the generation's ask order
    w: np.ndarray
    e: float
    f: float
    success: bool
    iterations: int
    wall_s: float
    message: str


@dataclass(frozen=True, eq=False)
class GenerationInfo:
    """Summary of one finished generation, passed to the per-generation callback."""

    generation: int
    best_w: np.ndarray | None  # best successful w so far (None while nothing succeeded)
    best_e: float  # its e, NaN while nothing succeeded
    mean_w: np.ndarray  # mean of the search distribution after this generation
    sigma: float  # CMA-ES step size, in units of the scaled log box
    evaluations: int  # so far
    failures: int  # so far
    elapsed_s: float  # wall time so far, over all sessions of the run
    records: tuple[Record, ...]  # this generation's evaluations in ask order
    run: int = 0  # 0 for the first CMA-ES run, r after the r-th restart


@dataclass(frozen=True, eq=False)
class BilevelResult:
    """Outcome of :func:`optimize` (scipy-like).

    ``w``/``e`` are the best successful evaluation; ``success`` is False when no
    evaluation succeeded, and then ``w`` is the final mean of the search distribution.
    ``mean_w`` is that final mean (of run ``chosen_run``, the run with the lowest best e,
    when there were restarts) and ``mean_e``/``mean_success``/``mean_payload`` the lower
    level solved there (NaN/False/None when not evaluated).
    """

    w: np.ndarray
    e: float
    success: bool
    message: str
    generations: int
    evaluations: int
    failures: int
    wall_s: float
    history: list[GenerationInfo]
    records: list[Record]
    payload: Any
    seed: int
    out_dir: Path
    mean_w: np.ndarray | None = None
    mean_e: float = math.nan
    mean_success: bool = False
    mean_payload: Any = None
    runs: list[dict[str, Any]] = dataclasses.field(default_factory=list)  # one per CMA-ES run (restarts)
    chosen_run: int = 0  # the run mean_w comes from: the one with the lowest best e


class _Randn:
    """cma's normal sampler with its own generator, so the stream lives in the pickled state."""

    def __init__(self, seed: int | Sequence[int]):
        self.rng = np.random.default_rng(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


# ---------------------------------------------------------------------- settings
def _is_int(x: object) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, bool)


def _is_real(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _float_vector(values: Sequence[float], what: str) -> np.ndarray:
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{what} must be a sequence of numbers: {exc}") from None
    if arr.ndim != 1 or arr.size == 0:
        raise ConfigError(f"{what} must be a non-empty 1-D sequence, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{what} must be finite, got {arr.tolist()}")
    return arr


def _settings(lower, upper, w0, sigma0, popsize, maxiter, seed, penalty, tolfun, tolx,
              names, cma_options, restarts=0, incpopsize=2.0, stall=(30, 0.01, 0.05)) -> dict[str, Any]:
    """Check every argument and return the settings a checkpoint must agree with."""
    lo = _float_vector(lower, "lower bounds")
    hi = _float_vector(upper, "upper bounds")
    n = lo.size
    if hi.size != n:
        raise ConfigError(f"lower has {n} bounds but upper has {hi.size}")
    if np.any(lo <= 0):
        raise ConfigError(f"lower bounds must be > 0 (the search is in log w), got {lo.tolist()}")
    if np.any(lo >= hi):
        bad = np.flatnonzero(lo >= hi).tolist()
        raise ConfigError(f"lower bound must be < upper bound, violated for weight(s) {bad}")
    if w0 is None:
        start = np.sqrt(lo * hi)
    else:
        start = _float_vector(w0, "start weights w0")
        if start.size != n:
            raise ConfigError(f"w0 has {start.size} weights but the bounds have {n}")
        if np.any(start < lo) or np.any(start > hi):
            raise ConfigError(f"w0 {start.tolist()} lies outside the bounds {lo.tolist()} .. {hi.tolist()}")
    if not (_is_real(sigma0) and 0 < sigma0 <= BOX):
        raise ConfigError(f"sigma0 must be in (0, {BOX:g}] (units of the scaled log box), got {sigma0!r}")
    if popsize is not None and not (_is_int(popsize) and popsize >= 2):
        raise ConfigError(f"popsize must be an integer >= 2, got {popsize!r}")
    if not (_is_int(maxiter) and maxiter >= 1):
        raise ConfigError(f"maxiter must be a positive integer, got {maxiter!r}")
    if seed is not None and not (_is_int(seed) and seed >= 0):
        raise ConfigError(f"seed must be a non-negative integer or None, got {seed!r}")
    if penalty is not None and not (_is_real(penalty) and math.isfinite(penalty)):
        raise ConfigError(f"penalty must be a finite number or None, got {penalty!r}")
    if not (_is_int(restarts) and restarts >= 0):
        raise ConfigError(f"restarts must be a non-negative integer, got {restarts!r}")
    if not (_is_real(incpopsize) and math.isfinite(incpopsize) and incpopsize >= 1):
        raise ConfigError(f"incpopsize must be a number >= 1, got {incpopsize!r}")
    try:
        stall_generations, stall_rtol, stall_sigma = stall
    except (TypeError, ValueError):
        raise ConfigError(f"stall must be (generations, rtol, sigma), got {stall!r}") from None
    if not (_is_int(stall_generations) and stall_generations >= 1):
        raise ConfigError(f"stall generations must be a positive integer, got {stall_generations!r}")
    if not (_is_real(stall_rtol) and 0 <= stall_rtol < 1):
        raise ConfigError(f"stall rtol must be in [0, 1), got {stall_rtol!r}")
    if not (_is_real(stall_sigma) and 0 <= stall_sigma < BOX):
        raise ConfigError(f"stall sigma must be in [0, {BOX:g}), got {stall_sigma!r}")
    for name, tol in (("tolfun", tolfun), ("tolx", tolx)):
        if not (_is_real(tol) and tol >= 0 and math.isfinite(tol)):
            raise ConfigError(f"{name} must be a finite number >= 0, got {tol!r}")
    if names is None:
        names = [str(i) for i in range(n)]
    names = [str(s) for s in names]
    if len(names) != n or len(set(names)) != n:
        raise ConfigError(f"names must be {n} distinct labels, got {names}")
    cma_options = dict(cma_options or {})
    if _RESERVED_CMA_OPTIONS & set(cma_options):
        raise ConfigError(f"cma_options may not set {sorted(_RESERVED_CMA_OPTIONS & set(cma_options))}; "
                          "use optimize()'s own arguments")
    return {
        "lower": lo.tolist(), "upper": hi.tolist(), "z0": _to_z(start, lo, hi).tolist(),
        "sigma0": float(sigma0), "popsize": None if popsize is None else int(popsize),
        "seed": None if seed is None else int(seed),
        "penalty": None if penalty is None else float(penalty),
        "tolfun": float(tolfun), "tolx": float(tolx), "names": names, "cma_options": cma_options,
        "incpopsize": float(incpopsize),
        "stall": (int(stall_generations), float(stall_rtol), float(stall_sigma)),
    }


def _to_z(w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    z = BOX * (np.log(w) - np.log(lo)) / (np.log(hi) - np.log(lo))
    return np.clip(z, 0.0, BOX)


def _to_w(z: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    w = np.exp(np.log(lo) + np.asarray(z, dtype=float) / BOX * (np.log(hi) - np.log(lo)))
    return np.clip(w, lo, hi)


def _new_strategy(settings: Mapping[str, Any], run: int = 0, popsize: int | None = None,
                  ) -> cma.CMAEvolutionStrategy:
    """CMA-ES from the start point; ``run`` > 0 is a restart with its own random stream."""
    import cma  # here, not at the top: workers import this module, and cma takes seconds

    n = len(settings["lower"])
    opts: dict[str, Any] = {
        **settings["cma_options"],
        "bounds": [[0.0] * n, [BOX] * n],
        "seed": math.nan,  # cma must not reseed numpy's global generator ...
        # ... because it samples from its own (the first run's stream as before restarts existed)
        "randn": _Randn(settings["seed"] if run == 0 else [settings["seed"], run]),
        "maxiter": math.inf,  # optimize() counts generations itself (maxiter may grow on resume)
        "tolfun": settings["tolfun"],
        "tolx": settings["tolx"],
        "verbose": -9, "verb_disp": 0, "verb_log": 0,
        "signals_filename": "",  # cma would otherwise read options from a file in the cwd
    }
    popsize = settings["popsize"] if popsize is None else popsize
    if popsize is not None:
        opts["popsize"] = popsize
    if n == 1 and "maxstd" not in opts:
        # cma 4.6 cannot rescale a 1-D step size into its bound-derived maxstd
        # (DiagonalDecoding.set_i raises "not yet initialized"); in 1-D no cap is needed.
        opts["maxstd"] = math.inf
    return cma.CMAEvolutionStrategy(list(settings["z0"]), settings["sigma0"], opts)


# ---------------------------------------------------------------------- evaluation
def _evaluate_task(task: tuple[Callable[[np.ndarray, Any], Evaluation], np.ndarray, Any]) -> Evaluation:
    """Run one lower level in a worker; an exception or a wrong return is a failed Evaluation."""
    evaluate, w, warm_start = task
    t0 = time.perf_counter()
    try:
        out = evaluate(w.copy(), warm_start)
    except Exception as exc:
        return Evaluation(math.nan, False, wall_s=time.perf_counter() - t0,
                          message=f"evaluate raised {type(exc).__name__}: {exc}")
    wall = time.perf_counter() - t0
    if not isinstance(out, Evaluation):
        return Evaluation(math.nan, False, wall_s=wall,
                          message=f"evaluate returned {type(out).__name__}, not an Evaluation")
    try:
        out = dataclasses.replace(out, e=float(out.e), success=bool(out.success), iterations=int(out.iterations),
                                  wall_s=float(out.wall_s), message=str(out.message))
    except (TypeError, ValueError) as exc:
        return Evaluation(math.nan, False, wall_s=wall, message=f"evaluate returned a malformed Evaluation: {exc}")
    if not math.isfinite(out.wall_s):
        out = dataclasses.replace(out, wall_s=wall)
    if out.success and not math.isfinite(out.e):
        out = dataclasses.replace(out, success=False, message=f"non-finite e ({out.e}); {out.message}")
    return out


def _as_evaluation(result: Evaluation | TaskFailure) -> Evaluation:
    if isinstance(result, TaskFailure):
        return Evaluation(math.nan, False, message=f"task failed: {result.error}")
    return result


def _ranked_values(zs: list[np.ndarray], ws: list[np.ndarray], evals: list[Evaluation], records: list[Record],
                   best: Record | None, penalty: float | None, lo: np.ndarray, hi: np.ndarray,
                   ) -> tuple[list[float], int | None]:
    """The values CMA-ES ranks for one generation, and the index of a new best success.

    A success is ranked by its ``e``.  A failure gets ``penalty`` (default: the worst
    successful ``e`` so far plus its magnitude plus 1, so it ranks below every success)
    plus its distance, in box units, from the best success so far: failures then rank
    among themselves by closeness to where the lower level converges, which points the
    search back there and keeps a generation's fitness from going flat.
    """
    cand = None  # this generation's best success, the first in ask order on ties
    for i, v in enumerate(evals):
        if v.success and (cand is None or v.e < evals[cand].e):
            cand = i
    if cand is not None and best is not None and not evals[cand].e < best.e:
        cand = None
    best_w = ws[cand] if cand is not None else (None if best is None else best.w)
    if penalty is None:
        successful_e = [r.e for r in records if r.success] + [v.e for v in evals if v.success]
        worst = max(successful_e, default=math.nan)
        penalty = worst + abs(worst) + 1.0 if successful_e else _NO_SUCCESS_PENALTY
    best_z = None if best_w is None else _to_z(best_w, lo, hi)
    fs = [v.e if v.success else
          penalty + (0.0 if best_z is None else float(np.linalg.norm(np.asarray(z) - best_z)))
          for z, v in zip(zs, evals, strict=True)]
    return fs, cand


# ---------------------------------------------------------------------- output folder
def _atomic_write(path: Path, data: bytes) -> None:
    """Write a file so that a crash leaves either the old or the new version, never half."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _json_float(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _write_tables(out: Path, records: list[Record], names: list[str]) -> None:
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(["generation", "index", *(f"w_{s}" for s in names),
                     "e", "f", "success", "iterations", "wall_s", "message"])
    for r in records:
        writer.writerow([r.generation, r.index, *(repr(float(x)) for x in r.w), repr(r.e), repr(r.f),
                         int(r.success), r.iterations, f"{r.wall_s:.6g}", r.message])
    _atomic_write(out / "evaluations.csv", text.getvalue().encode())
    lines = [json.dumps({"generation": r.generation, "index": r.index, "w": [float(x) for x in r.w],
                         "e": _json_float(r.e), "f": _json_float(r.f), "success": r.success,
                         "iterations": r.iterations, "wall_s": _json_float(r.wall_s), "message": r.message})
             for r in records]
    _atomic_write(out / "evaluations.jsonl", "".join(line + "\n" for line in lines).encode())


def _log(out: Path, line: str, verbose: bool) -> None:
    if verbose:
        print(line, flush=True)
    with open(out / "progress.log", "a", encoding="utf-8") as fh:
        fh.write(line + "\n")


def _open_folder(out: Path, resume: bool, force: bool) -> dict[str, Any] | None:
    """Create the output folder; return the checkpoint to resume from, or None for a fresh run."""
    if out.exists() and not out.is_dir():
        raise CheckpointError(f"output path {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CheckpointError(f"cannot create output folder {out}: {exc}") from exc
    for name in OUTPUT_FILES:  # temporary files of a write that was killed midway
        for stale in out.glob(f".{name}.*.tmp"):
            stale.unlink(missing_ok=True)
    path = out / CHECKPOINT
    if not path.exists():
        return None
    if force and not resume:
        for name in OUTPUT_FILES:
            (out / name).unlink(missing_ok=True)
        return None
    if not resume:
        raise CheckpointError(f"{out} already holds a checkpoint; pass resume=True to continue it "
                              "or force=True to start over")
    try:
        with open(path, "rb") as fh:
            state = pickle.load(fh)
    except Exception as exc:
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from exc
    if not isinstance(state, dict) or state.get("format") != _FORMAT:
        raise CheckpointError(f"{path} is not an mjgait bilevel checkpoint (format {_FORMAT})")
    return state


def _check_resumable(saved: Mapping[str, Any], settings: dict[str, Any], path: Path) -> None:
    if settings["seed"] is None:  # "the seed of the checkpoint"
        settings["seed"] = saved["seed"]
    differ = [k for k in saved if saved[k] != settings.get(k)]
    if differ:
        detail = ", ".join(f"{k}: {saved[k]!r} -> {settings.get(k)!r}" for k in differ)
        raise CheckpointError(f"checkpoint {path} was made with other settings ({detail}); "
                              "resume with the same settings (maxiter may change) or use force=True")


# ---------------------------------------------------------------------- the loop
def _stop_message(es: cma.CMAEvolutionStrategy, generation: int, maxiter: int, any_success: bool) -> str:
    """Why the current CMA-ES run ends now ('' to go on).  Called exactly once per
    generation: es.stop() has side effects (it counts flat-fitness generations), so resume
    must call it alike.  ``generation`` counts the generations of this run."""
    if generation >= maxiter:
        return f"maxiter ({maxiter} generations) reached"
    stop = dict(es.stop()) if generation > 0 else {}
    if not any_success:  # all f-values are the same penalty: keep exploring
        stop = {k: v for k, v in stop.items() if k not in _F_STOPS}
    return "; ".join(f"{k}={v}" for k, v in stop.items())


def _stall_message(run_best_e: Sequence[float], sigma: float, stall: tuple[int, float, float]) -> str:
    """'' unless the run is stuck: its best e improved by less than ``rtol`` (relative) over
    the last ``generations`` generations while the step size stayed above ``sigma``.

    A converged run has the first symptom too, but its step size has shrunk; a run whose
    step size stays large while nothing improves sits in a basin it cannot leave
    (measured in Problem 2: one seed of three, flat at e = 7.6e-3 for 60 generations with
    sigma 0.09-0.28, while the two converged seeds had sigma < 0.01 when they went flat).
    """
    generations, rtol, sigma_min = stall
    if len(run_best_e) <= generations or not math.isfinite(run_best_e[-1 - generations]):
        return ""
    before, now = run_best_e[-1 - generations], run_best_e[-1]
    if now > (1.0 - rtol) * before and sigma > sigma_min:
        return (f"stalled (best e {now:.4g} vs {before:.4g} {generations} generations ago, "
                f"sigma {sigma:.3g} > {sigma_min:g})")
    return ""


def _run_record(state: Mapping[str, Any], reason: str, lo: np.ndarray, hi: np.ndarray) -> dict[str, Any]:
    """What is kept of the current CMA-ES run when it ends (restart or end of the search)."""
    es = state["es"]
    return {"run": state["run"], "popsize": es.popsize, "generations": state["run_generation"],
            "reason": reason, "best": state["run_best"], "payload": state["run_best_payload"],
            "mean_w": _to_w(es.result.xfavorite, lo, hi)}


def _pick_run(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The run whose best successful e is lowest (the first one on ties or when none succeeded)."""
    return min(runs, key=lambda r: r["best"].e if r["best"] is not None else math.inf)


def optimize(
    evaluate: Callable[[np.ndarray, Any], Evaluation],
    lower: Sequence[float],
    upper: Sequence[float],
    out_dir: str | os.PathLike[str],
    *,
    w0: Sequence[float] | None = None,
    sigma0: float = 2.5,
    popsize: int | None = None,
    maxiter: int = 100,
    seed: int | None = None,
    tolfun: float = 1e-11,
    tolx: float = 1e-11,
    penalty: float | None = None,
    restarts: int = 0,
    incpopsize: float = 2.0,
    stall: tuple[int, float, float] = (30, 0.01, 0.05),
    warm_start: Any = None,
    names: Sequence[str] | None = None,
    cma_options: Mapping[str, Any] | None = None,
    executor: Executor | None = None,
    resume: bool = False,
    force: bool = False,
    callback: Callable[[GenerationInfo], None] | None = None,
    verbose: bool = True,
    evaluate_mean: bool = True,
) -> BilevelResult:
    """Minimise ``evaluate(w, warm_start).e`` over ``lower <= w <= upper`` with CMA-ES.

    ``evaluate`` must be picklable (a module-level function or an instance of a
    module-level class) when the executor uses other processes.  Every call of one
    generation gets the same ``warm_start``: the payload of the best successful
    evaluation so far in the current CMA-ES run, or the given ``warm_start`` while there
    is none or its payload is None.  A failed evaluation (``success=False``, non-finite
    ``e``, an exception, a dead worker) is logged and ranked with ``penalty`` (by default
    worse than every success so far) plus its distance in the box from the best success.

    ``sigma0`` is in units of the scaled log box ``[0, 10]`` (see the module docstring);
    ``popsize`` None is cma's default ``4 + 3 ln n``; ``seed`` None draws one, which is
    recorded.  ``tolfun``/``tolx`` are cma's termination tolerances (``tolx`` in box
    units); further cma options go in ``cma_options``.  A CMA-ES run ends after
    ``maxiter`` generations or when cma's termination criteria are met.

    Restarts (IPOP-CMA-ES): up to ``restarts`` times, a run that met cma's termination
    criteria or stalled (see ``stall = (generations, rtol, sigma)``: best e improved by
    less than ``rtol`` over ``generations`` generations while the step size stayed above
    ``sigma`` box units) is followed by a new run from ``w0`` and ``sigma0`` with the
    population multiplied by ``incpopsize``; each run has ``maxiter`` generations.  The
    result comes from the run with the lowest best e.  With ``restarts=0`` the stall test
    has no effect.

    ``out_dir`` receives a checkpoint after every generation.  A folder that already
    holds one is refused unless ``resume=True`` (continue it; the other settings must
    match, ``maxiter`` and ``restarts`` may change; without a checkpoint a new run
    starts) or ``force=True`` (delete this module's files there and start over).
    ``executor`` defaults to :class:`~mjgait.executors.SerialExecutor`; a given executor
    is used, not closed.  ``callback(info)`` runs after each generation's checkpoint; an
    exception from it stops the run and propagates, leaving a resumable checkpoint.
    """
    settings = _settings(lower, upper, w0, sigma0, popsize, maxiter, seed, penalty, tolfun, tolx,
                         names, cma_options, restarts, incpopsize, stall)
    if resume and force:
        raise ConfigError("resume=True and force=True exclude each other")
    if not callable(evaluate):
        raise ConfigError(f"evaluate must be callable, got {type(evaluate).__name__}")
    if isinstance(executor, ProcessExecutor):  # would otherwise fail every task, quietly
        try:
            pickle.dumps((evaluate, warm_start))
        except Exception as exc:
            raise ConfigError(f"evaluate and warm_start must be picklable for {executor!r} "
                              f"(a module-level function or class instance): {exc}") from exc
    out = Path(out_dir)
    lo, hi = np.array(settings["lower"]), np.array(settings["upper"])

    state = _open_folder(out, resume, force)
    versions = environment()  # this session's; a checkpoint keeps those it started under
    if state is not None:
        _check_resumable(state["settings"], settings, out / CHECKPOINT)
        _write_tables(out, state["records"], settings["names"])
        _log(out, f"resumed after generation {state['generation']} "
                  f"({len(state['records'])} evaluations, seed {settings['seed']})", verbose)
        before = state.get("environment")
        if before is not None and before != versions:
            changed = ", ".join(f"{k} {before.get(k)} -> {v}" for k, v in versions.items() if before.get(k) != v)
            _log(out, f"warning: resumed under other versions ({changed}); the continuation need not "
                      "repeat an uninterrupted run bit for bit", verbose)
    else:
        if settings["seed"] is None:
            settings["seed"] = secrets.randbelow(2**31)
        es = _new_strategy(settings)
        state = {"format": _FORMAT, "settings": settings, "es": es, "generation": 0, "records": [],
                 "history": [], "best": None, "best_payload": None, "wall_s": 0.0,
                 "environment": versions}
        _log(out, f"start: {len(lo)} weights, popsize {es.popsize}, seed {settings['seed']}, "
                  f"sigma0 {settings['sigma0']:g}, maxiter {maxiter}", verbose)
    # Per-run bookkeeping (absent from checkpoints written before restarts existed).
    state.setdefault("run", 0)
    state.setdefault("runs", [])  # finished runs: run, popsize, generations, reason, best, mean_w
    state.setdefault("run_generation", state["generation"])
    state.setdefault("run_best", state["best"])
    state.setdefault("run_best_e", [h.best_e for h in state["history"]])
    state.setdefault("run_best_payload", state["best_payload"])

    records: list[Record] = state["records"]
    history: list[GenerationInfo] = state["history"]
    t_session = time.perf_counter()
    prior_wall = float(state["wall_s"])
    runner: Executor = SerialExecutor() if executor is None else executor
    with contextlib.ExitStack() as stack:
        if executor is None:
            stack.enter_context(runner)
        while True:
            es: cma.CMAEvolutionStrategy = state["es"]
            stop = _stop_message(es, state["run_generation"], maxiter, state["best"] is not None)
            if not stop and state["run"] < restarts:
                stop = _stall_message(state["run_best_e"], float(es.sigma), settings["stall"])
            if (stop and state["run"] < restarts and state["best"] is not None
                    and state["run_generation"] < maxiter):  # the budget of a run ends everything
                popsize_next = max(2, round(es.popsize * settings["incpopsize"]))
                state["runs"].append(_run_record(state, stop, lo, hi))
                state["run"] += 1
                state["es"] = _new_strategy(settings, state["run"], popsize_next)
                state["run_generation"], state["run_best"], state["run_best_e"] = 0, None, []
                state["run_best_payload"] = None  # an independent run: lower levels start afresh
                _atomic_write(out / CHECKPOINT, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))
                _log(out, f"restart {state['run']} after generation {state['generation']}: {stop}; "
                          f"popsize {popsize_next}", verbose)
                continue
            if stop:
                break
            generation = state["generation"] + 1
            zs = es.ask()
            ws = [_to_w(z, lo, hi) for z in zs]
            warm = state["run_best_payload"] if state["run_best_payload"] is not None else warm_start
            results = runner.map(_evaluate_task, [(evaluate, w, warm) for w in ws])
            evals = [_as_evaluation(r) for r in results]

            fs, cand = _ranked_values(zs, ws, evals, records, state["best"], settings["penalty"], lo, hi)
            es.tell(zs, fs)

            new = tuple(Record(generation, i, w, v.e, f, v.success, v.iterations, v.wall_s, v.message)
                        for i, (w, v, f) in enumerate(zip(ws, evals, fs, strict=True)))
            records.extend(new)
            if cand is not None:
                state["best"], state["best_payload"] = new[cand], evals[cand].payload
            top = min((r for r in new if r.success), key=lambda r: r.e, default=None)
            if top is not None and (state["run_best"] is None or top.e < state["run_best"].e):
                state["run_best"], state["run_best_payload"] = top, evals[top.index].payload
            state["run_best_e"].append(math.nan if state["run_best"] is None else state["run_best"].e)
            best: Record | None = state["best"]
            elapsed = prior_wall + time.perf_counter() - t_session
            info = GenerationInfo(
                generation=generation,
                best_w=None if best is None else best.w,
                best_e=math.nan if best is None else best.e,
                mean_w=_to_w(es.result.xfavorite, lo, hi),
                sigma=float(es.sigma),
                evaluations=len(records),
                failures=sum(not r.success for r in records),
                elapsed_s=elapsed,
                records=new,
                run=state["run"],
            )
            history.append(info)
            state["generation"], state["wall_s"] = generation, elapsed
            state["run_generation"] += 1
            _atomic_write(out / CHECKPOINT, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))
            _write_tables(out, records, settings["names"])
            run_tag = (f"  run {state['run']} (its best e {state['run_best_e'][-1]:.6e})"
                       if state["run"] else "")
            _log(out, f"gen {generation:4d}  best_e {info.best_e:.6e}  sigma {info.sigma:.3e}  "
                      f"evals {info.evaluations:5d}  fails {info.failures:4d}  elapsed {elapsed:9.1f} s{run_tag}",
                 verbose)
            if callback is not None:
                callback(info)
        es = state["es"]
        runs = [*state["runs"], _run_record(state, stop, lo, hi)]
        chosen = _pick_run(runs)
        mean_w = chosen["mean_w"]
        done = state.get("mean_evaluation")
        if evaluate_mean and not (done and done[0] == state["generation"] and np.array_equal(done[1], mean_w)):
            # from the chosen run's own best solution (the global best's, for runs recorded before runs kept it)
            warm = chosen.get("payload", state["best_payload"])
            warm = warm if warm is not None else warm_start
            ev = _as_evaluation(runner.map(_evaluate_task, [(evaluate, mean_w, warm)])[0])
            state["mean_evaluation"] = (state["generation"], mean_w, ev)
            _atomic_write(out / CHECKPOINT, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))
            which = f" of run {chosen['run']}" if len(runs) > 1 else ""
            _log(out, f"final mean of the distribution{which}: e {ev.e:.6e} "
                      f"({'converged' if ev.success else 'FAILED'}) at w {mean_w.tolist()}", verbose)
    mean_ev = state.get("mean_evaluation", (None, None, None))[2] if evaluate_mean else None

    best = state["best"]
    result = BilevelResult(
        w=(best.w if best is not None else mean_w).copy(),
        e=math.nan if best is None else best.e,
        success=best is not None,
        message=stop if best is not None else f"no successful evaluation; {stop}",
        generations=state["generation"],
        evaluations=len(records),
        failures=sum(not r.success for r in records),
        wall_s=float(state["wall_s"]),
        history=list(history),
        records=list(records),
        payload=state["best_payload"],
        seed=settings["seed"],
        out_dir=out,
        mean_w=mean_w.copy(),
        mean_e=math.nan if mean_ev is None else float(mean_ev.e),
        mean_success=bool(mean_ev is not None and mean_ev.success),
        mean_payload=None if mean_ev is None else mean_ev.payload,
        runs=[{"run": r["run"], "popsize": int(r["popsize"]), "generations": int(r["generations"]),
               "reason": r["reason"], "best_e": math.nan if r["best"] is None else float(r["best"].e),
               "best_w": None if r["best"] is None else r["best"].w.tolist(), "mean_w": r["mean_w"].tolist()}
              for r in runs],
        chosen_run=int(chosen["run"]),
    )
    summary = {"w": result.w.tolist(), "names": settings["names"], "e": _json_float(result.e),
               "success": result.success, "message": result.message, "generations": result.generations,
               "evaluations": result.evaluations, "failures": result.failures, "wall_s": result.wall_s,
               "seed": result.seed, "mean_w": result.mean_w.tolist(), "mean_e": _json_float(result.mean_e),
               "mean_success": result.mean_success, "chosen_run": result.chosen_run,
               "runs": [{**r, "best_e": _json_float(r["best_e"])} for r in result.runs],
               "environment": state.get("environment", versions)}
    if summary["environment"] != versions:
        summary["environment_resumed"] = versions
    _atomic_write(out / "result.json", (json.dumps(summary, indent=1) + "\n").encode())
    _log(out, f"done: {result.message}; best e {result.e:.6e} at w {result.w.tolist()}", verbose)
    return result
