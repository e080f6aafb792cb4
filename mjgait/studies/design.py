"""Device design by bilevel optimisation: the upper level searches device parameters,
the lower level predicts the gait with the device (the seed's "future work", ch. 7).

``mjgait design prosthesis``: the transtibial prosthesis's two ankle stiffnesses
(dorsiflexion, plantarflexion; 100-1500 N·m/rad) under J_A4, minimising the predicted
gait's net metabolic rate (``metabolic``, W, Umberger 2003) or its socket load
(``socket``: the RMS pistoning force over the stride in body weights).  The search is
the identification's machinery (mjgait.bilevel.optimize: CMA-ES on the log box,
executors, a checkpoint after every generation, ``--resume``); each evaluation starts
from the best solution so far (primal and dual), else from the fixed start (the default
prosthesis's J_A4 gait, solved first).  DIR receives the optimum (``design.json``), every
evaluation (``evaluations.csv``/``.jsonl``), and ``design.png``: the objective at every
evaluation over the searched parameters, and a sweep of each parameter through the optimum.

``mjgait design exo``: a bilateral ankle exoskeleton's torque limit (0.25-2.5 N·m/kg)
under J11 at 1.3 m/s, full stride, minimising the net metabolic rate, against a device
mass that grows with the limit: m = 0.40 kg + 0.43 kg per N·m/kg at each ankle
(:func:`exo_mass`; 0.83 kg at 1 N·m/kg, the seed's device — an assumption: motor and
gearbox mass roughly proportional to peak torque, on a fixed frame and cuff).
"""

from __future__ import annotations

import hashlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import config
from ..bilevel import Evaluation, make_executor, optimize
from ..costs import make_cost
from ..errors import ConfigError
from ..io import environment, write_json
from ..measures import metabolic_cost
from ..ocp import Solution, solve
from ..stride import Stride
from ..walking import walking_problem

OBJECTIVES = ("metabolic", "socket")
PARAMETERS = ("dorsiflexion_stiffness", "plantarflexion_stiffness")
BOUNDS = ((100.0, 100.0), (1500.0, 1500.0))  # N m/rad
SPEED = 1.25
EXO_PARAMETERS = ("torque_per_kg",)
EXO_BOUNDS = ((0.25,), (2.5,))  # N m/kg
EXO_SPEED = 1.3
EXO_MASS_FIXED, EXO_MASS_PER_NM_KG = 0.40, 0.43  # kg, kg per N m/kg, each ankle


def exo_mass(torque_per_kg: float) -> float:
    """Device mass at each assisted ankle (kg) for a torque limit (N m/kg): the mass model."""
    return EXO_MASS_FIXED + EXO_MASS_PER_NM_KG * float(torque_per_kg)


def prosthesis_model(w):
    """The amputee variant with prosthesis stiffnesses ``w`` = (dorsiflexion, plantarflexion)."""
    from ..model import load_gait  # noqa: PLC0415
    from ..variants import Prosthesis, amputee_variant  # noqa: PLC0415

    pros = Prosthesis(dorsiflexion_stiffness=float(w[0]), plantarflexion_stiffness=float(w[1]))
    return load_gait(edits=amputee_variant(pros))


def exo_model(w):
    """The default model with a bilateral ankle exoskeleton of torque limit ``w[0]`` N m/kg
    and the mass :func:`exo_mass` gives it."""
    from ..model import load_gait  # noqa: PLC0415
    from ..variants import DEFAULT_GAIT_VARIANT, GAIT_VARIANTS, ankle_exoskeleton  # noqa: PLC0415

    limit = float(w[0])
    return load_gait(edits=(*GAIT_VARIANTS[DEFAULT_GAIT_VARIANT], ankle_exoskeleton(("r", "l"), limit,
                                                                                   mass=exo_mass(limit))))


def objective_value(objective: str, sol: Solution, model) -> float:
    """The design objective of a solved gait: net metabolic rate (W) or RMS socket
    pistoning force (body weights)."""
    if objective == "metabolic":
        return float(metabolic_cost(sol, model)["metabolic_rate_w"])
    from ..measures import socket_loads  # noqa: PLC0415

    return socket_loads(Stride.of(sol, model))["socket_rms_pistoning_n_r"] / model.weight


DEVICES = {"prosthesis": (prosthesis_model, "J_A4", SPEED, "amputee"), "exo": (exo_model, "J11", EXO_SPEED, "compliant")}
"""Per device: its model for parameters w, the cost it walks with, the speed, and the
named variant whose built-in full-stride start its default design starts from."""


@dataclass(frozen=True)
class DeviceEvaluation:
    """One lower level: walking with the device of parameters ``w`` (its cost, see
    :data:`DEVICES`), scored by ``objective`` (picklable, for process and Dask executors)."""

    device: str
    objective: str
    start: str  # solution file of the fixed start
    store: str  # folder for the evaluations' solutions
    n_intervals: int = 30
    speed: float = SPEED
    max_iter: int = 1000
    nthread: int | None = None
    substeps: int | None = None  # physics steps per interval (None: 300 per stride)

    def __call__(self, w: np.ndarray, warm_start) -> Evaluation:
        from ..weights import resolve_weights  # noqa: PLC0415

        t0 = time.perf_counter()
        build, cost_name, _, _ = DEVICES[self.device]
        model = build(w)
        values, _ = resolve_weights(cost_name, "compliant", None)
        prob = walking_problem(model, make_cost(cost_name, values or None), speed=self.speed,
                               n_intervals=self.n_intervals, substeps=self.substeps, symmetric=False,
                               name=f"{cost_name}, {self.device} design")
        iterations = 0
        sol = None
        for path in [p for p in (warm_start, self.start) if p]:
            start = Solution.load(Path(path))
            guess = start.as_guess(with_multipliers=True)  # on another mesh, the solve carries it over
            sol = solve(prob, guess, warm=True, nthread=self.nthread, print_every=0,
                        options={"max_iter": self.max_iter},
                        meta={self.device: [float(v) for v in w], "started_from": str(path)})
            iterations += sol.iterations
            if sol.success:
                break
        key = hashlib.blake2b(np.asarray(w, float).tobytes(), digest_size=8).hexdigest()
        Path(self.store).mkdir(parents=True, exist_ok=True)
        path = sol.save(Path(self.store) / f"w_{key}.npz")
        value = objective_value(self.objective, sol, model) if sol.success else float("nan")
        return Evaluation(e=value, success=bool(sol.success), iterations=iterations,
                          wall_s=time.perf_counter() - t0, message=sol.message[:80], payload=str(path))


TOLFUN = {"metabolic": 0.5, "socket": 1e-3}
"""CMA-ES stops when its best values of recent generations lie within this (W; BW); below
it, differences between designs are not resolved (docs/results.md measures how far the
lower level's local optima at one design spread)."""

DESIGN_PARAMETERS = {"prosthesis": (PARAMETERS, BOUNDS, (500.0, 100.0), OBJECTIVES),
                     "exo": (EXO_PARAMETERS, EXO_BOUNDS, (1.0,), ("metabolic",))}
"""Per device: parameter names, default bounds, the default design (the search's start)
and the objectives it can be scored by."""


def design(device: str, out: Path, *, objective: str = "metabolic", n_intervals: int | None = None,
           lower=None, upper=None, popsize: int = 6, maxiter: int = 15, seed: int = 1, sweep_points: int = 5,
           executor: str | None = None, nthread: int | None = None, max_iter: int = 1000, resume: bool = False,
           force: bool = False, substeps: int | None = None, stream=None) -> dict:
    """Search ``device``'s parameters (:data:`DESIGN_PARAMETERS`); write the optimum
    (design.json), the evaluations (search/) and the figure (design.png) to ``out``.
    ``substeps``: physics steps per interval of the full stride (None: 300 per stride)."""
    stream = stream or sys.stdout
    config.choice("device", device, tuple(DEVICES))
    names, bounds, default, objectives = DESIGN_PARAMETERS[device]
    if objective not in objectives:
        raise ConfigError(f"--objective {objective!r}: the {device} design can minimise {', '.join(objectives)}")
    n = len(names)
    lower = [config.number("--lower", v, positive=True) for v in (bounds[0] if lower is None else lower)]
    upper = [config.number("--upper", v, positive=True) for v in (bounds[1] if upper is None else upper)]
    if len(lower) != n or len(upper) != n or any(lo >= hi for lo, hi in zip(lower, upper, strict=True)):
        raise ConfigError(f"design bounds must be {n} lower < upper values ({', '.join(names)}), "
                          f"got {lower} .. {upper}")
    n_intervals = config.integer("--intervals", n_intervals or (30 if device == "prosthesis" else 50), minimum=8)
    config.integer("--popsize", popsize, minimum=2, maximum=1000)
    config.scheduler("--scheduler", executor)
    config.integer("--generations", maxiter, minimum=1)
    config.integer("--seed", seed, minimum=0)
    config.integer("--sweep", sweep_points, minimum=0)
    config.threads("--threads", nthread)
    substeps = config.optional_integer("--substeps", substeps, minimum=1, maximum=1000)
    if resume and force:
        raise ConfigError("--resume and --force contradict each other; give one")
    build, cost_name, speed, _ = DEVICES[device]
    w0 = [min(max(v, lo), hi) for v, lo, hi in zip(default, lower, upper, strict=True)]
    out = Path(out)
    _claim_folder(out, device, objective, resume, force)
    start = out / "start" / "solution.npz"
    if not start.exists():
        _solve_start(device, build(w0), w0, cost_name, speed, n_intervals, start, nthread, stream, substeps=substeps)
    evaluate = DeviceEvaluation(device=device, objective=objective, start=str(start), store=str(out / "evaluations"),
                                n_intervals=n_intervals, speed=speed, max_iter=max_iter, nthread=nthread,
                                substeps=substeps)
    with make_executor(executor) as ex:
        res = optimize(evaluate, lower, upper, out / "search", w0=w0, sigma0=2.0, popsize=popsize, maxiter=maxiter,
                       seed=seed, tolfun=TOLFUN[objective], tolx=1e-2, names=names,
                       executor=ex, resume=resume, force=force, evaluate_mean=False)
    on_bound = [names[i] for i in range(n)
                if res.success and (res.w[i] <= lower[i] * 1.01 or res.w[i] >= upper[i] * 0.99)]
    sweep = _sweeps(evaluate, res, names, lower, upper, sweep_points, stream) if res.success and sweep_points else {}
    unit = {"metabolic": "W (net metabolic rate)", "socket": "BW (RMS socket pistoning force)"}[objective]
    data = {"device": device, "objective": objective, "objective_unit": unit, "cost": cost_name, "speed_m_s": speed,
            "n_intervals": n_intervals, "parameters": list(names), "lower": lower, "upper": upper,
            "w": [float(v) for v in res.w], "value": float(res.e), "success": bool(res.success),
            "converged": bool(res.converged), "message": res.message, "on_bound": on_bound, "generations": res.generations,
            "evaluations": res.evaluations, "failures": res.failures, "wall_s": res.wall_s,
            "default_design": w0, **_default_design(evaluate, w0, start, res.payload, objective, build(w0)),
            "sweep": sweep,
            "environment": environment()}
    if device == "exo":
        data["mass_model"] = {"fixed_kg": EXO_MASS_FIXED, "kg_per_nm_per_kg": EXO_MASS_PER_NM_KG,
                              "optimum_mass_kg_per_ankle": exo_mass(res.w[0])}
    write_json(out / "design.json", data)
    _figure(out / "design.png", res, data)
    return data


DESIGN_PRODUCTS = ("start", "evaluations", "search", "design.json", "design.png")
"""What a design writes in its folder (what --force removes)."""


def _claim_folder(out: Path, device: str, objective: str, resume: bool, force: bool) -> None:
    """Refuse a folder this design must not use before any work: a file; one holding
    something else than a design (whatever the flags); a design of another device or
    objective, or a finished one, unless ``force`` (which removes the old design's files,
    its start among them); ``resume`` where there is nothing to resume."""
    import shutil  # noqa: PLC0415

    from ..io import check_writable, design_label, folder_kind  # noqa: PLC0415

    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} is a file, not a folder")
    kind = folder_kind(out)
    mine = design_label(device, objective)
    if kind is not None and "design" not in kind:
        raise ConfigError(f"--out {out} holds {kind}, not a design; give another folder")
    if resume:
        if kind is None:
            raise ConfigError(f"--resume: {out} holds no design, so there is nothing to resume; run without --resume")
        if kind not in (mine, "an unfinished device design"):
            raise ConfigError(f"--resume: {out} holds {kind}, not {mine}; resume it with its own device and "
                              "--objective, or start over with --force")
    elif kind is not None and not force:
        raise ConfigError(f"{out} already holds {kind}: --resume to continue it, --force to replace it")
    elif force:
        for name in DESIGN_PRODUCTS:
            path = out / name
            shutil.rmtree(path) if path.is_dir() else path.unlink(missing_ok=True)
    check_writable(out)


def _solve_start(device, model, w0, cost_name, speed, n_intervals, path: Path, nthread, stream,
                 max_iter: int = 2000, substeps: int | None = None) -> None:
    """The fixed start: the default design's gait from the walking jobs' built-in
    full-stride start (:func:`mjgait.studies.jobs.full_stride_start`); it must converge,
    so it has the solver's full iteration budget whatever the evaluations' ``max_iter``."""
    from ..weights import resolve_weights  # noqa: PLC0415
    from .jobs import WalkingJob, full_stride_start  # noqa: PLC0415

    print(f"start: {cost_name} with the default {device} {w0} (built-in guess)", file=stream, flush=True)
    job = WalkingJob(out=path.parent, speed=speed, n_intervals=n_intervals, variant=DEVICES[device][3], stride="full",
                     nthread=nthread, max_iter=max_iter, print_every=0)
    values, _ = resolve_weights(cost_name, "compliant", None)
    cost = make_cost(cost_name, values or None)
    guess = full_stride_start(job, model, cost_name, cost, {}, stream)
    prob = walking_problem(model, cost, speed=speed, n_intervals=n_intervals, substeps=substeps, symmetric=False,
                           name=f"{cost_name}, default {device}")
    sol = solve(prob, guess, nthread=nthread, print_every=0, options={"max_iter": max_iter}, meta={device: list(w0)})
    if not sol.success:
        raise ConfigError(f"the design's start ({cost_name}, default {device}) did not converge: {sol.message}")
    path.parent.mkdir(parents=True, exist_ok=True)
    sol.save(path)


def _default_design(evaluate, w0, start: Path, payload, objective: str, model) -> dict:
    """The default design's value, like for like with the optimum's: its gait from the
    built-in start (the search's fixed start) and re-solved from the optimum's gait; the
    converged one of lower J (the lower level's better answer) gives ``default_value``,
    both are listed in ``default_candidates``."""
    sol = Solution.load(start)
    cands = [{"from": "built-in start", "J": float(sol.cost), "value": objective_value(objective, sol, model)}]
    if payload:
        ev = evaluate(np.asarray(w0, dtype=float), payload)
        if ev.success:
            again = Solution.load(ev.payload)
            came = "the optimum's gait" if again.meta.get("started_from") == str(payload) else "built-in start (again)"
            cands.append({"from": came, "J": float(again.cost), "value": float(ev.e)})
    best = min(cands, key=lambda c: c["J"])
    return {"default_value": best["value"], "default_value_from": best["from"], "default_candidates": cands}


def _sweeps(evaluate, res, names, lower, upper, n, stream) -> dict:
    """Each parameter swept over its bounds (log-spaced) with the others at the optimum,
    every solve from the optimum's solution."""
    out = {}
    for i, name in enumerate(names):
        rows = []
        for v in np.geomspace(lower[i], upper[i], n):
            w = np.array(res.w, dtype=float)
            w[i] = v
            ev = evaluate(w, res.payload)
            rows.append({"w": [float(x) for x in w], "value": float(ev.e), "success": ev.success})
            print(f"sweep {name} {v:8.3f}: {ev.e:.4g} ({'converged' if ev.success else 'NOT converged'})",
                  file=stream, flush=True)
        out[name] = rows
    return out


UNITS = {"dorsiflexion_stiffness": "N·m/rad", "plantarflexion_stiffness": "N·m/rad", "torque_per_kg": "N·m/kg"}


def _label(name: str) -> str:
    return f"{name.replace('_', ' ')} ({UNITS.get(name, '')})"


def _log_axis(ax, which: str, lo: float, hi: float, n: int = 5) -> None:
    """Axis ``which`` ('x' or 'y') of ``ax`` on a log scale over the search box [lo, hi],
    labelled at n plain numbers."""
    from matplotlib.ticker import NullFormatter  # noqa: PLC0415

    getattr(ax, f"set_{which}scale")("log")
    ticks = np.geomspace(lo, hi, n)
    getattr(ax, f"set_{which}ticks")(ticks, [f"{v:.3g}" if v < 1000 else f"{v:.0f}" for v in ticks])
    getattr(ax, f"{which}axis").set_minor_formatter(NullFormatter())
    getattr(ax, f"set_{which}lim")(lo / 1.05, hi * 1.05)


def _figure(path: Path, res, data) -> None:
    """The objective at every evaluation (2 parameters: over the plane, coloured; 1: as a
    curve) and each parameter's sweep through the optimum."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = data["parameters"]
    panels = 1 + (len(names) if data["sweep"] else 0)  # no sweep (--sweep 0): no empty sweep panels
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 4), squeeze=False)
    axes = axes[0]
    ok = [r for r in res.records if r.success]
    bad = [r for r in res.records if not r.success]
    ax = axes[0]
    if len(names) == 2:
        if ok:
            w = np.array([r.w for r in ok])
            sc = ax.scatter(w[:, 0], w[:, 1], c=[r.e for r in ok], cmap="viridis")
            fig.colorbar(sc, ax=ax, label=data["objective_unit"])
        if bad:
            wb = np.array([r.w for r in bad])
            ax.scatter(wb[:, 0], wb[:, 1], marker="x", c="r", label="not converged")
            ax.legend(fontsize=7)
        if data["success"]:
            ax.plot(*data["w"], "k*", ms=14)
        ax.set_ylabel(_label(names[1]))
    else:
        ax.plot([r.w[0] for r in ok], [r.e for r in ok], "o", label="evaluations")
        if bad:  # no value: marked on the axis
            ax.plot([r.w[0] for r in bad], [0.02] * len(bad), "rx", transform=ax.get_xaxis_transform(),
                    label="not converged")
        if data["success"]:
            ax.plot(data["w"][0], data["value"], "k*", ms=14, label="optimum")
        ax.set_ylabel(data["objective_unit"])
        ax.legend(fontsize=7)
    _log_axis(ax, "x", data["lower"][0], data["upper"][0])
    if len(names) == 2:
        _log_axis(ax, "y", data["lower"][1], data["upper"][1])
    ax.set_xlabel(_label(names[0]))
    ax.set_title("every evaluation" + ("" if data.get("converged") else " (search not converged: * its best)"))
    for ax, (i, name) in zip(axes[1:], enumerate(names), strict=False):
        rows = data["sweep"].get(name, [])
        ax.plot([r["w"][i] for r in rows if r["success"]], [r["value"] for r in rows if r["success"]], "o-")
        if data["success"]:
            ax.axvline(data["w"][i], color="k", ls=":")
        _log_axis(ax, "x", data["lower"][i], data["upper"][i])
        ax.set_xlabel(_label(name))
        ax.set_ylabel(data["objective_unit"])
        ax.set_title("sweep through the optimum")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def report(data: dict) -> str:
    """One paragraph: the optimum against the default design."""
    w = ", ".join(f"{name.replace('_', ' ')} {v:.4g}" for name, v in zip(data["parameters"], data["w"], strict=True))
    if not data.get("converged", True):  # the budget ended it: where it stands is not an optimum
        bound = "the search did NOT meet its stop criteria, so no optimum is established"
    elif data["on_bound"]:
        bound = f"on the bound: {', '.join(data['on_bound'])}"
    else:
        bound = "interior optimum"
    return (f"{data['device']} design, minimising {data['objective']} ({data['cost']}, {data['speed_m_s']:g} m/s, "
            f"{data['n_intervals']} intervals): {w}; objective {data['value']:.4g} {data['objective_unit']} against "
            f"{data['default_value']:.4g} for the default design {data['default_design']} "
            f"(its lower-J gait, from {data.get('default_value_from', 'built-in start')}) "
            f"({bound}; the search stopped: {data['message']}; "
            f"{'a converged lower level' if data['success'] else 'NO converged lower level'}, "
            f"{data['failures']} of {data['evaluations']} evaluations failed); "
            f"{data['generations']} generations, {data['wall_s'] / 60:.0f} min.\n")
