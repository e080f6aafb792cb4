"""The walking jobs behind ``mjgait predict`` and ``mjgait track``.

Each job validates its inputs before touching the output folder, solves, and writes
``summary.json``, ``solution.npz``/``.json``, ``gait_cycle.csv``, ``motion.sto`` (the
stride's coordinates for OpenSim) and figures.  A solve
that does not converge is written too, marked ``success: false`` with IPOPT's status.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import metrics
from ..costs import Effort, Track, WeightedCost, make_cost
from ..errors import ConfigError
from ..io import ResultFolder, environment, write_json, write_sto
from ..measures import energy_budget, gait_measures, metabolic_cost, socket_loads
from ..metabolics import DEFAULT_METABOLICS, METABOLIC_MODELS
from ..model import Model, load_gait
from ..ocp import Guess, Solution, solve
from ..ocp.solver import COARSE_OPTIONS, options
from ..reference import GaitCycle, read_gait_csv, write_gait_csv
from ..starts import STARTS, library_start
from ..stride import Stride
from ..variants import DEFAULT_GAIT_VARIANT, GAIT_VARIANTS, SOCKET_SENSORS, SYMMETRIC_BASE
from ..walking import (
    DEFAULT_SPEED,
    cycle_guess,
    default_guess,
    full_stride_guess,
    half_cycle_time,
    map_states,
    tracking_targets,
    walking_problem,
)


@dataclass
class WalkingJob:
    """Settings shared by predict and track.

    Numbers and names are validated on construction (ConfigError naming the CLI flag);
    :meth:`check` also reads the input files (guess, reference) and proves the output
    folder writable and free of an earlier result (unless ``force``), so that every bad
    input fails in seconds, before a solve.
    """

    out: Path
    speed: float = DEFAULT_SPEED
    n_intervals: int = 25
    substeps: int | None = None
    variant: str = DEFAULT_GAIT_VARIANT
    stride: str = "half"  # "half": half a cycle with left/right symmetry; "full": the whole stride
    guess: Path | None = None
    reference: Path | None = None
    nthread: int | None = None
    processes: int | None = 1  # for the independent stages of a solve from scratch; None: one per stage (CLI)
    max_iter: int = 2000
    print_every: int = 10
    force: bool = False
    start: str = "library"  # without a guess: the library gait of the variant, or "pattern" (mjgait.starts)
    metabolics: str = DEFAULT_METABOLICS  # the metabolic model of the cost's terms and the summary
    edits: tuple = ()  # MjSpec edits applied after the variant's (ablations; the variant names the start and weights)
    options: dict = field(default_factory=dict)
    callback: object = None  # IterationCallback, e.g. a Rerun logger

    def __post_init__(self) -> None:
        from .. import config  # noqa: PLC0415
        from ..walking import STEPS_PER_HALF_CYCLE  # noqa: PLC0415

        self.out = Path(self.out)
        config.choice("--variant", self.variant, tuple(GAIT_VARIANTS))
        config.choice("--stride", self.stride, STRIDES)
        config.choice("--start", self.start, STARTS)
        config.choice("--metabolics", self.metabolics, tuple(METABOLIC_MODELS))
        if self.variant in SYMMETRIC_BASE and self.stride != "full":
            raise ConfigError(f"variant '{self.variant}' is not left/right symmetric: walk it with --stride full")
        self.speed = config.number("--speed", self.speed, minimum=0.2, maximum=3.0, hint="walking speeds are m/s")
        self.substeps = config.optional_integer("--substeps", self.substeps, minimum=1, maximum=1000)
        self.n_intervals = config.integer("--intervals", self.n_intervals, minimum=4)
        limit = config.max_intervals(STEPS_PER_HALF_CYCLE * (2 if self.full_stride else 1), self.substeps)
        if self.n_intervals > limit:
            raise ConfigError(f"--intervals {self.n_intervals} would need more than half of this machine's memory "
                              f"(at most {limit} intervals here)")
        self.nthread = config.threads("--threads", self.nthread)
        self.processes = config.optional_integer("--processes", self.processes, minimum=1, maximum=64)
        self.max_iter = config.integer("--max-iter", self.max_iter, minimum=0)
        self.print_every = config.integer("--print-every", self.print_every, minimum=0)
        if self.guess is not None:
            self.guess = Path(self.guess)
        if self.reference is not None:
            self.reference = Path(self.reference)

    def check(self) -> ResultFolder:
        """Read the inputs, claim the output folder; the folder to stage the result in."""
        from .. import config  # noqa: PLC0415

        if self.guess is not None:
            config.solution_file("--guess", self.guess)
        if self.reference is not None:
            config.reference_file("--reference", self.reference)
        return ResultFolder(self.out, force=self.force, what="a walking result")

    @property
    def full_stride(self) -> bool:
        return self.stride == "full"

    def model(self) -> Model:
        """The compiled model of the job's variant and ``edits`` (compiled once per job)."""
        key = (self.variant, tuple(self.edits))
        cached = self.__dict__.get("_model")
        if cached is None or cached[0] != key:
            self.__dict__["_model"] = cached = (key, load_gait(edits=(*GAIT_VARIANTS[self.variant], *self.edits)))
        return cached[1]

    def problem(self, model: Model, cost, n_intervals: int | None = None, *, name: str, **kw):
        """The walking problem of this job (its speed, stride and substeps) with ``cost``."""
        n = n_intervals or self.n_intervals
        return walking_problem(model, cost, speed=self.speed, n_intervals=n,
                               substeps=self.substeps if n == self.n_intervals else None,
                               symmetric=not self.full_stride, name=name, **kw)


STRIDES = ("half", "full")


def _solution_path(path: Path) -> Path:
    path = Path(path)
    return path / "solution.npz" if path.is_dir() else path.with_suffix(".npz")


def load_guess(path: Path, model: Model, n_intervals: int, full_stride: bool = False) -> Guess:
    """A solution file as a start on ``n_intervals``: a solution of the same model as it
    is, with its multipliers (on another mesh the solve carries it over exactly,
    :mod:`mjgait.ocp.remesh`); one of another variant (its joints and actuators a superset
    of the model's) mapped by state label (fibre lengths from static equilibrium, no
    multipliers).  For a full stride (``full_stride``) a half-cycle solution is continued
    by its mirror image first; a full stride cannot start a half cycle."""
    sol = Solution.load(_solution_path(path))
    from ..stride import is_full_stride  # noqa: PLC0415

    if is_full_stride(sol) and not full_stride:
        raise ConfigError(f"guess {path} is a full stride: start a half cycle from a half cycle (or use --stride full)")
    if full_stride and not is_full_stride(sol):
        variant = sol.meta.get("model_variant", DEFAULT_GAIT_VARIANT)
        if variant not in GAIT_VARIANTS or variant in SYMMETRIC_BASE:
            raise ConfigError(f"guess {path}: a half cycle of unknown variant '{variant}' cannot be mirrored")
        source = load_gait(edits=GAIT_VARIANTS[variant])
        if source.nx != sol.X.shape[1]:
            raise ConfigError(f"guess {path} does not match its variant '{variant}' (nx {sol.X.shape[1]})")
        full = full_stride_guess(sol, source, model).resampled(n_intervals)
        full.check(model, n_intervals)
        return full
    labels = tuple(sol.columns[:sol.X.shape[1]])
    same = sol.X.shape[1] == model.nx and labels == model.state_labels and sol.U.shape[1] == model.nu
    known = {lab for lab in model.state_labels if not lab.startswith("l:")}
    U = map_controls(sol.U, sol.meta.get("actuators"), model)
    if U is None or not (same or known <= set(labels)):
        raise ConfigError(f"guess {path} belongs to another model (nx {sol.X.shape[1]}, nu {sol.U.shape[1]}; "
                          f"this model has nx {model.nx}, nu {model.nu})")
    if same:  # on its own mesh: the solve carries it over, multipliers and all (mjgait.ocp.remesh)
        guess = sol.as_guess(with_multipliers=True)
        guess.check(model, sol.n_intervals)
        return guess
    guess = Guess(X=map_states(sol.X, labels, model), U=U, T=float(sol.T)).resampled(n_intervals)
    guess.check(model, n_intervals)
    return guess


def map_controls(U: np.ndarray, actuators, model: Model) -> np.ndarray | None:
    """Controls (N, nu of the source) onto ``model``'s actuators: by name when the source
    named them, else in order over the model's actuators that have a control (passive
    limits have none); None when they cannot correspond."""
    out = np.zeros((U.shape[0], model.nu))
    if actuators is not None:
        index = {name: i for i, name in enumerate(actuators)}
        if len(actuators) != U.shape[1] or not all(model.actuator_names[i] in index
                                                   for i in np.concatenate([model.muscle_ids, model.device_ids])):
            return None
        for i, name in enumerate(model.actuator_names):
            if name in index:
                out[:, i] = U[:, index[name]]
        return out
    controlled = np.setdiff1d(np.arange(model.nu), model.limit_ids)
    if U.shape[1] == model.nu:
        return U.copy()
    if U.shape[1] != len(controlled):
        return None
    out[:, controlled] = U
    return out


def read_reference(path: Path | None, model: Model) -> GaitCycle | None:
    if path is None:
        return None
    return read_gait_csv(path, body_weight_n=model.weight)


def quality(cycle: GaitCycle, reference: GaitCycle) -> dict:
    """E (Eq. 3.18) and e (Eq. 2.9) under both SD conventions, the group one first."""
    out = {}
    for pol, suffix in ((metrics.GROUP_SD, ""), (metrics.DATA_SD, "_data_sd")):
        q = metrics.gait_quality(cycle, reference, pol)
        out[f"E_kinematics_sd{suffix}"] = q["E_kinematics_sd"]
        out[f"E_grf_sd{suffix}"] = q["E_grf_sd"]
        out[f"e{suffix}"] = metrics.gait_error(cycle, reference, pol)
    out["sd_policy"] = metrics.GROUP_SD.name
    out["sd_policy_description"] = metrics.GROUP_SD.description
    return out


def write_outputs(job: WalkingJob, sol: Solution, model: Model, extra: dict,
                  reference: GaitCycle | None, folder: ResultFolder | None = None) -> dict:
    """summary.json, solution.npz, gait_cycle.csv, motion.sto and figures, staged in a
    sibling folder that replaces ``job.out`` only once every file is written."""
    folder = folder or ResultFolder(job.out, force=job.force, what="a walking result")
    with folder.staging() as out:
        return _write_outputs(out, job, sol, model, extra, reference)


def _write_outputs(out: Path, job: WalkingJob, sol: Solution, model: Model, extra: dict,
                   reference: GaitCycle | None) -> dict:
    from ..model import MUSCLE_GROUPS  # noqa: PLC0415
    from ..viz.figures import activation_figure, convergence_figure, emg_on_off, gait_figure  # noqa: PLC0415

    stride = Stride.of(sol, model)
    cycle = stride.cycle(model)
    summary = sol.summary()
    summary.update({
        "speed_m_s": job.speed, "stride_frequency_hz": 1.0 / stride.duration,
        "model_variant": job.variant, "model_edits": list(model.edits), "stride": job.stride,
    })
    summary.update(extra)
    summary["gait"] = gait_measures(cycle, stride.duration, both_sides=job.full_stride, speed=job.speed)
    if "socket_force_r" in model.sensor_slices:
        summary["gait"].update(socket_loads(stride, body_weight_n=model.weight))
    summary["energy_budget_w"] = budget = energy_budget(sol, model, job.metabolics)
    summary["gait"].update(metabolic_cost(sol, model, budget))
    if reference is not None:
        summary.update(quality(cycle, reference))
        summary["reference"] = str(job.reference)
        if job.full_stride:  # each leg on its own: an asymmetric gait's intact leg (amputee: left)
            summary["E_kinematics_sd_r"], summary["E_grf_sd_r"] = summary["E_kinematics_sd"], summary["E_grf_sd"]
            both = reference if "knee_angle_l" in reference.mean else reference.with_left_from_right()
            q = metrics.gait_quality(cycle, both, metrics.GROUP_SD, side="l")
            summary["E_kinematics_sd_l"], summary["E_grf_sd_l"] = q["E_kinematics_sd"], q["E_grf_sd"]
    sol.meta.update({"speed_m_s": job.speed, "model_variant": job.variant, "actuators": list(model.actuator_names)})
    sol.save(out / "solution.npz")
    acts = {k: v for k, v in cycle.mean.items() if k.startswith(("act_", "fibre_"))}
    write_gait_csv(cycle, out / "gait_cycle.csv", extra=acts)
    coords = {name: stride.col(f"q:{name}") for name in model.joint_names}
    write_sto(out / "motion.sto", stride.time, coords,
              name="mjgait stride from right heel strike (OpenSim coordinates, rad and m)")
    status = "converged" if sol.success else f"NOT converged ({sol.message[:40]})"
    leg = "right leg (prosthetic)" if f"{SOCKET_SENSORS[0]}_r" in model.sensor_slices else "right leg"
    gait_figure({"simulation": cycle}, out / "gait.png", reference=reference,
                title=f"{sol.meta.get('problem', 'walking')} at {job.speed:g} m/s, {job.variant} model, {leg}: {status}")
    convergence_figure(sol.history, out / "convergence.png")
    activation_figure({"simulation": cycle}, out / "activations.png", muscles=MUSCLE_GROUPS,
                      emg_on=emg_on_off(reference) if reference is not None and reference.emg else None)
    summary["environment"] = environment()
    write_json(out / "summary.json", summary)
    return summary


TRACK_INTERVALS = 15
"""Mesh on which a cold solve tracks the built-in stride pattern (the seed's grid)."""

MESHES = (25, 50, 100)
"""Meshes of the cold predictive continuation: the tracked pattern starts the first
predictive solve, on the first of these meshes that the request does not undercut, and
each finer mesh up to the requested one starts from the previous one's solution, so the
25- and 50-interval answers are one optimum resolved twice rather than two independent
searches (on landed main, searched separately, they settled in different gaits, hip range
50 vs 74 deg).  (A predictive solve on the tracking mesh first, as before, cost 25 s more
on the compliant model and ended at a higher J: 1.3877 vs 1.3772.)"""


def mesh_ladder(n_intervals: int) -> list[int]:
    """The predictive meshes of a cold solve: those of MESHES below ``n_intervals``, then it."""
    return [n for n in MESHES if n < n_intervals] + [n_intervals]


CADENCE_STARTS = (0.9, None)
"""Cadences of the built-in start: the stride pattern is tracked with its half-cycle time
fixed at 0.9 x :func:`mjgait.walking.half_cycle_time` (a brisk start) and with it free in
0.9..1.1 x (None); each starts the first predictive solve and the lower J is kept.  From
the free start alone, J11 reached worse local optima at the same mesh: with weights from
Problem 3 a slower gait (0.78 against 0.93 Hz, J 3.05 against 2.60), with the seed's a
higher J (1.384 against 1.374); docs/realism.md."""


def _library_guess(job: WalkingJob, model: Model, extra: dict, stream) -> Guess | None:
    """The library gait of the job's variant and stride (:func:`mjgait.starts.library_start`)
    on the job's mesh, recorded in ``extra``; None where there is none or the job asks for
    the pattern."""
    found = library_start(model, job.variant, job.n_intervals, job.stride) if job.start == "library" else None
    if found is None:
        return None
    guess, info = found
    mesh = "" if info["n_intervals"] == job.n_intervals else f", resampled from {info['n_intervals']} intervals"
    extra["guess"] = f"start library: {info['file']} (J {info['J']:.6g} of {info.get('problem', 'its problem')}{mesh})"
    extra["start"] = info
    print(f"start: the library gait {info['file']}{mesh}", file=stream, flush=True)
    return guess


def _cold_guess(job: WalkingJob, model: Model, cost, extra: dict, stream) -> Guess:
    """The start of a half cycle given no guess: the library gait of the job's variant, or
    the stride pattern (:func:`_pattern_guess`) where the job asks for it or the library has
    no gait for the variant."""
    guess = _library_guess(job, model, extra, stream)
    if guess is not None:
        return guess
    if job.start == "library":
        print(f"the start library has no gait for variant '{job.variant}': starting from the stride pattern",
              file=stream, flush=True)
    return _pattern_guess(job, model, cost, extra, stream)


def _pattern_guess(job: WalkingJob, model: Model, cost, extra: dict, stream) -> Guess:
    """The start from the built-in stride pattern: track it on TRACK_INTERVALS (or fewer) at each
    of CADENCE_STARTS, solve the predictive problem from each on the first mesh of
    :func:`mesh_ladder` and keep the lower J, then solve every further mesh but the last,
    each from the previous; returns the start for the requested mesh."""
    meshes = mesh_ladder(job.n_intervals)
    stages = 2 * len(CADENCE_STARTS) + len(meshes[1:-1]) + 1
    n0 = min(TRACK_INTERVALS, job.n_intervals)
    tried = _cadence_starts(job, model, cost, n0, meshes[0], stages, stream)
    best = min(tried, key=lambda t: (not t["success"], t["cost"]))  # a converged start first, then the lower J
    extra["cadence_starts"] = [{key: v for key, v in t.items() if key != "_solution"} for t in tried]
    kept = "cadence free" if best["start_half_cycle_s"] is None else f"half cycle {best['start_half_cycle_s']:.3f} s"
    extra["guess"] = (f"built-in stride pattern tracked on {n0} intervals at {len(tried)} cadences, the lower J "
                      f"({kept}) on {meshes[0]} intervals")
    guess = best["_solution"].as_guess(with_multipliers=True)  # a dual warm start for the next stage
    extra["mesh_stages"] = []
    k = 2 * len(CADENCE_STARTS)
    for n in meshes[1:-1]:
        k += 1
        s = _stage(job, model, cost, guess, n, f"stage {k}/{stages}", stream)
        extra["mesh_stages"].append({"n_intervals": n, "success": s.success, "iterations": s.iterations,
                                     "wall_s": s.wall_s, "cost": s.cost})
        guess = s.as_guess(with_multipliers=True)
    if len(meshes) > 2:
        extra["guess"] += ", then " + ", ".join(str(n) for n in meshes[1:-1]) + " intervals"
    print(f"stage {stages}/{stages}: predictive solve ({job.n_intervals} intervals)", file=stream, flush=True)
    return guess  # on the last stage's mesh: the solve carries it over (mjgait.ocp.remesh)


def _cadence_start(job: WalkingJob, model: Model | None, cost, factor: float | None, n0: int, n1: int,
                   stages: tuple[str, str], stream) -> dict:
    """One of CADENCE_STARTS: the stride pattern tracked on ``n0`` intervals at the cadence
    ``factor`` (None: free), then the predictive problem solved from it on ``n1``; what was
    tried, with the predictive Solution under ``"_solution"``.  ``stages``: the two stages'
    progress labels; ``model`` None: the job's."""
    model = job.model() if model is None else model
    fixed = None if factor is None else factor * half_cycle_time(job.speed)
    what = "cadence free" if fixed is None else f"half cycle {fixed:.3f} s"
    print(f"{stages[0]}: tracking the built-in stride pattern ({n0} intervals, {what})", file=stream, flush=True)
    g = default_guess(model, n0, speed=job.speed, nthread=job.nthread, print_every=job.print_every,
                      **({} if fixed is None else {"T_bounds": (fixed, fixed)}),
                      options={"max_iter": min(400, job.max_iter), **COARSE_OPTIONS})  # stages obey --max-iter
    s = _stage(job, model, cost, g.as_guess(), n1, stages[1], stream)
    return {"start_half_cycle_s": fixed, "tracking_success": g.success, "tracking_iterations": g.iterations,
            "success": s.success, "iterations": s.iterations, "wall_s": g.wall_s + s.wall_s,
            "cost": s.cost, "T": s.T, "_solution": s}


def _cadence_start_task(args: tuple) -> tuple[dict, str]:
    """:func:`_cadence_start` in a worker process; its progress lines come back as text."""
    import io  # noqa: PLC0415

    job, cost, factor, n0, n1, stages = args
    log = io.StringIO()
    return _cadence_start(job, None, cost, factor, n0, n1, stages, log), log.getvalue()


def _cadence_starts(job: WalkingJob, model: Model, cost, n0: int, n1: int, stages: int, stream) -> list[dict]:
    """Every start of CADENCE_STARTS (:func:`_cadence_start`), in order.  They are independent:
    where the job allows several ``processes`` (None: one per start) and has a thread per
    start, they run side by side, one fresh process each with its share of the threads (the
    interval rollouts give the same numbers on any thread count, so the answer is the serial
    one).  Fresh processes import the caller's main module again, so a script that allows
    them must guard its work with ``if __name__ == "__main__":`` (the CLI does).  Serially
    where the job's model edits cannot be sent to a process (e.g. an ablation's closures)."""
    import os  # noqa: PLC0415
    import pickle  # noqa: PLC0415

    labels = [(f"stage {2 * i + 1}/{stages}", f"stage {2 * i + 2}/{stages}") for i in range(len(CADENCE_STARTS))]
    threads = job.nthread or os.cpu_count() or 1
    workers = min(len(CADENCE_STARTS), threads, job.processes or len(CADENCE_STARTS))
    tasks = None
    if workers > 1:
        light = replace(job, callback=None, nthread=max(1, threads // workers))
        tasks = [(light, cost, f, n0, n1, lab) for f, lab in zip(CADENCE_STARTS, labels, strict=True)]
        try:
            pickle.dumps(tasks)
        except Exception:  # noqa: BLE001 — unpicklable edits: run them here
            tasks = None
    if tasks is None:
        return [_cadence_start(job, model, cost, f, n0, n1, lab, stream)
                for f, lab in zip(CADENCE_STARTS, labels, strict=True)]
    from ..bilevel.executors import ProcessExecutor, TaskFailure  # noqa: PLC0415

    print(f"stages 1-{2 * len(CADENCE_STARTS)}/{stages}: {len(tasks)} cadence starts side by side on {workers} "
          f"processes ({tasks[0][0].nthread} thread{'s' if tasks[0][0].nthread > 1 else ''} each)",
          file=stream, flush=True)
    with ProcessExecutor(workers, retries=0) as pool:
        results = pool.map(_cadence_start_task, tasks)
    tried = []
    for task, result, factor in zip(tasks, results, CADENCE_STARTS, strict=True):
        if isinstance(result, TaskFailure):  # say why, then run it here: the same error, raised here
            print(f"a cadence start failed in its process ({result.error}); running it here", file=stream, flush=True)
            tried.append(_cadence_start(job, model, cost, factor, n0, n1, task[-1], stream))
            continue
        entry, log = result
        what = "cadence free" if factor is None else f"cadence x{factor:g}"
        stream.write("".join(f"[{what}] {line}\n" for line in log.splitlines()))
        tried.append(entry)
    stream.flush()
    return tried


def _stage(job: WalkingJob, model: Model, cost, guess: Guess, n: int, label: str, stream) -> Solution:
    """One predictive stage of the built-in start on ``n`` intervals (coarse tolerances)."""
    print(f"{label}: predictive solve on {n} intervals", file=stream, flush=True)
    prob = walking_problem(model, cost, speed=job.speed, n_intervals=n, name=f"predictive, {n} intervals")
    return solve(prob, guess, warm=True, nthread=job.nthread, print_every=job.print_every,
                 options={"max_iter": job.max_iter, **COARSE_OPTIONS, **job.options}, stream=stream,
                 meta={"stage": f"mesh {n}"})


def full_stride_start(job: WalkingJob, model: Model, cost_name: str, cost, extra: dict, stream) -> Guess:
    """The built-in start of a full stride: the variant's full-stride library gait where
    the library has one (``extra["start"]`` then says which); else the symmetric half cycle
    (of the variant's symmetric base for an asymmetric variant, with J11 and that base's
    default weights, since its cost may need what the base lacks), solved on half the
    intervals, then continued by its mirror image and mapped by name onto ``model``."""
    from ..weights import resolve_weights  # noqa: PLC0415

    guess = _library_guess(job, model, extra, stream)
    if guess is not None:
        return guess

    base_variant = SYMMETRIC_BASE.get(job.variant, job.variant)
    n_half = max(8, (job.n_intervals + 1) // 2)
    half_job = WalkingJob(out=job.out, speed=job.speed, n_intervals=n_half, variant=base_variant, nthread=job.nthread,
                          max_iter=job.max_iter, print_every=job.print_every, start=job.start, options=job.options)
    base = half_job.model()
    if base_variant == job.variant:
        half_cost, label = cost, cost_name.upper()
    else:
        values, _ = resolve_weights("J11", base_variant, None)
        half_cost, label = make_cost("J11", values or None), f"J11 on the {base_variant} model"
    print(f"start of the full stride: a symmetric half cycle ({label}, {n_half} intervals)", file=stream, flush=True)
    half_extra: dict = {}
    guess = _cold_guess(half_job, base, half_cost, half_extra, stream)
    prob = half_job.problem(base, half_cost, name=f"half cycle start ({label})")
    half = solve(prob, guess, warm=True, nthread=job.nthread, print_every=job.print_every,
                 options={"max_iter": job.max_iter, **COARSE_OPTIONS, **job.options}, stream=stream,
                 meta={"stage": "half-cycle start"})
    extra["guess"] = (f"{half_extra['guess']}; half cycle {label} on {n_half} intervals "
                      f"({'converged' if half.success else 'NOT converged'}), mirrored into a full stride")
    extra["half_cycle_start"] = {"variant": base_variant, "cost": label, "n_intervals": n_half,
                                 "success": half.success, "iterations": half.iterations, "wall_s": half.wall_s}
    print(f"full stride ({job.n_intervals} intervals)", file=stream, flush=True)
    return full_stride_guess(half, base, model).resampled(job.n_intervals)


def predict(job: WalkingJob, cost_name: str = "J11", weights=None, *, stream=None) -> tuple[Solution, dict]:
    """Predictive walking: min cost at the prescribed speed, free stride frequency.

    ``weights``: None (the default for the model variant, :func:`mjgait.weights.resolve_weights`),
    ``"seed"``, a weights file, or the cost's parameters."""
    stream = stream or sys.stdout
    from ..weights import resolve_weights  # noqa: PLC0415

    folder = job.check()
    values, source = resolve_weights(cost_name, job.variant, weights)  # bad names, counts, files fail here
    cost = make_cost(cost_name, values or None, metabolics=job.metabolics)
    model = job.model()
    from ..dynamics import SignalLayout  # noqa: PLC0415

    cost.bind(model, SignalLayout(model))  # a term the model cannot evaluate fails here, before any solve
    reference = read_reference(job.reference, model)
    t0 = time.perf_counter()
    extra: dict = {"cost_name": cost_name.upper(), "weights": list(values), "weights_source": source}
    warm = True
    if job.guess is not None:
        guess = load_guess(job.guess, model, job.n_intervals, job.full_stride)
        extra["guess"] = str(job.guess)
        warm = bool(guess.multipliers) or not job.full_stride  # a mirrored half cycle starts cold
    elif job.full_stride:
        # the variant's own full-stride library gait; else its mirrored half-cycle optimum starts warm
        # (cold, its barrier pushed the start away and the stride settled in a slower, higher-J gait),
        # and a half cycle mapped onto another model starts cold
        guess = full_stride_start(job, model, cost_name, cost, extra, stream)
        warm = "start" in extra or job.variant not in SYMMETRIC_BASE
    else:
        guess = _cold_guess(job, model, cost, extra, stream)
    prob = job.problem(model, cost, name=f"predictive {cost_name.upper()}")
    near = job.guess is not None or "start" in extra  # a converged gait: its answer only settles
    opts = options("near" if near else "default", max_iter=job.max_iter, **job.options)
    sol = solve(prob, guess, warm=warm, nthread=job.nthread, print_every=job.print_every, options=opts,
                callback=job.callback, stream=stream, meta={"problem": prob.name})
    extra["wall_total_s"] = time.perf_counter() - t0
    return sol, write_outputs(job, sol, model, extra, reference, folder)


DEFAULT_TRACKING_WEIGHT = 10.0
"""Tracking term vs activation cubed.  At 25 intervals weight 5 left E_grf at 0.51 SD
(group floors); 10 gives E 0.38 (kinematics) / 0.49 (GRF)."""


def track(job: WalkingJob, *, weight: float = DEFAULT_TRACKING_WEIGHT, track_grf: bool = True, stream=None) -> tuple[Solution, dict]:
    """Tracking of measured joint angles and GRFs (group SD floors) plus activation
    cubed — the seed's "Tracking Sim"."""
    stream = stream or sys.stdout
    from .. import config  # noqa: PLC0415

    config.number("--weight", weight, positive=True)
    if job.reference is None:
        raise ConfigError("tracking needs --reference (a gait-cycle CSV of means and SDs)")
    folder = job.check()
    model = job.model()
    reference = read_reference(job.reference, model)
    from ..walking import substeps_for  # noqa: PLC0415

    S = job.substeps or substeps_for(job.n_intervals, job.full_stride)
    targets, w = tracking_targets(reference, model, job.n_intervals * S, metrics.GROUP_SD, grf=track_grf,
                                  full_stride=job.full_stride)
    cost = WeightedCost([(1.0, Effort(exponent=3.0, scale=1.0)), (weight, Track(targets, weights=w))])
    t0 = time.perf_counter()
    if job.guess is not None:
        guess, warm = load_guess(job.guess, model, job.n_intervals, job.full_stride), True
    else:
        if job.variant in SYMMETRIC_BASE:
            raise ConfigError(f"tracking the '{job.variant}' variant needs --guess (a solution to start from)")
        guess = cycle_guess(model, reference, job.n_intervals // (2 if job.full_stride else 1), speed=job.speed,
                            T=half_cycle_time(job.speed))
        if job.full_stride:
            guess = full_stride_guess(guess, model).resampled(job.n_intervals)
        warm = False
    prob = walking_problem(model, cost, speed=job.speed, n_intervals=job.n_intervals, substeps=S,
                           symmetric=not job.full_stride, name="tracking")
    sol = solve(prob, guess, warm=warm, nthread=job.nthread, print_every=job.print_every,
                options={"max_iter": job.max_iter, **job.options}, callback=job.callback, stream=stream,
                meta={"problem": prob.name})
    extra = {"cost_name": "tracking", "tracking_weight": weight, "guess": str(job.guess or "reference kinematics"),
             "wall_total_s": time.perf_counter() - t0}
    return sol, write_outputs(job, sol, model, extra, reference, folder)
