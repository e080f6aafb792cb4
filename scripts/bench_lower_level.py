"""Benchmark the lower level: where a walking solve's time goes, and its targets.

Writes one JSON file (default results/bench/lower_level.json) and prints each section as it
finishes.  All ratios are measured in this one run (these machines are noisy, +-30 %).

* ``startup``: a new process importing the compiled muscle code, with the compile cache
  filled and empty; a process that solves nothing (``mjgait info``).
* ``breakdown``: per IPOPT iteration at the default gait (25 intervals): the
  linearisation (``mjd_transitionFD`` per physics step and its share spent in the
  muscle's native code, the Jacobian chaining), the cost and its gradient, IPOPT's own
  linear algebra and Hessian update (from its timing statistics); 1 and 2 threads.
* ``commands``: whole ``mjgait predict`` processes as a user types them: the default
  (library start) at 25 and 50 intervals, twice and on 1 thread (the same J to the bit),
  from scratch (``--start pattern``), the rigid variant both ways (the elastic/rigid
  ratio), a warm re-solve (``--guess``, every weight x 1.1); the 25- vs 50-interval gaits'
  RMS distance over the stride.
* ``moco`` (``--moco``): OpenSim Moco's 2-D walking example (tracking, then prediction on
  50 mesh intervals from it) on ../shared/reference/opensim, beside ``mjgait predict
  --intervals 50``.

    python scripts/bench_lower_level.py [--quick] [--moco] [--out results/bench/lower_level.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
OSIM = SHARED / "reference" / "opensim"
MJGAIT = [sys.executable, "-c", "import sys; from mjgait.cli import main; sys.exit(main())"]



def _timed(cmd: list[str], env: dict | None = None, cwd: Path | None = None,
           check: bool = True) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, **(env or {})}, cwd=cwd)
    wall = time.perf_counter() - t0
    if check and proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return wall, proc


# ---------------------------------------------------------------- start-up
def startup() -> dict:
    code = [sys.executable, "-c", "import mjgait._native"]
    with tempfile.TemporaryDirectory() as empty:
        compile_s, _ = _timed(code, {"MJGAIT_CACHE_DIR": empty})
    cached_s, _ = _timed(code)
    info_s, _ = _timed(MJGAIT + ["info"])
    return {"import_native_empty_cache_s": compile_s, "import_native_cached_s": cached_s, "mjgait_info_s": info_s}


# ---------------------------------------------------------------- per-iteration breakdown
def _best(fn, repeats: int = 5) -> float:
    fn()
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _transition_fd_per_step(ms, X, U, T) -> dict:
    """One mjd_transitionFD call per physics step of interval 3, with and without the
    muscle's native callbacks (without them the muscles pull nothing: only the time counts)."""
    from mjgait import _native

    m = ms.dyn._model_nom
    m.opt.timestep = ms.dyn.timestep(T)
    d = mujoco.MjData(m)
    state = int(mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL | mujoco.mjtState.mjSTATE_ACT)
    nx = ms.nx
    A = np.empty((nx, nx))
    C = np.empty((m.nsensordata, nx))

    def run():
        mujoco.mj_setState(m, d, X[3], state)
        d.ctrl[:] = U[3]
        for _ in range(ms.S):
            mujoco.mjd_transitionFD(m, d, 1e-6, False, A, None, C, None)
            mujoco.mj_step(m, d)

    def step():
        mujoco.mj_setState(m, d, X[3], state)
        d.ctrl[:] = U[3]
        for _ in range(ms.S):
            mujoco.mj_step(m, d)

    with_muscles = _best(run) / ms.S
    steps = _best(step) / ms.S
    mujoco.set_mjcb_act_dyn(None)
    mujoco.set_mjcb_act_bias(None)
    try:
        without = _best(run) / ms.S
        steps_without = _best(step) / ms.S
    finally:
        _native.install()
    return {"transition_fd_per_step_s": with_muscles, "mj_step_s": steps,
            "transition_fd_in_steps": with_muscles / steps,
            "muscle_native_share_of_transition_fd": 1.0 - without / with_muscles,
            "muscle_native_share_of_mj_step": 1.0 - steps_without / steps}


def _ipopt_statistics(path: Path) -> dict:
    """IPOPT's own timing statistics from its output file (seconds, whole solve)."""
    text = path.read_text()
    out = {}
    for key in ("PDSystemSolverTotal", "LinearSystemFactorization", "LinearSystemBackSolve", "UpdateHessian",
                "Function Evaluations", "OverallAlgorithm"):
        m = re.search(rf"^\s*{key}\.*:\s+[\d.]+ \(sys:\s+[\d.]+ wall:\s+([\d.]+)\)", text, re.M)
        if m:
            out[key] = float(m.group(1))
    return out


def _breakdown_at(model, weights, guess, n_intervals: int, nthread: int) -> dict:
    from mjgait.costs import make_cost
    from mjgait.ocp import MultipleShooting, solve
    from mjgait.walking import walking_problem

    prob = walking_problem(model, make_cost("J11", weights), n_intervals=n_intervals)
    ms = MultipleShooting(prob, nthread=nthread)
    y = ms.initial_point(guess)
    X, U, T = ms.unpack(y)
    lin, ev = ms.linearize(y)
    rec = {"linearize_s": _best(lambda: ms.dyn.linearize(X[:-1], U, T)),
           "evaluate_s": _best(lambda: ms.dyn.evaluate(X[:-1], U, T)),
           "cost_value_grad_s": _best(lambda: prob.cost.value_grad(ev.traj)),
           "chain_gradient_s": _best(lambda: ms._chain_gradient(lin, prob.cost.value_grad(ev.traj)[2]))}
    if nthread == 1:
        rec.update(_transition_fd_per_step(ms, X, U, T))
        rec["physics_steps"] = ms.N * ms.S
        rec["transition_fd_total_s"] = rec["transition_fd_per_step_s"] * ms.N * ms.S
    ms.close()
    # a short solve (weights x 1.1) with IPOPT's timing statistics
    ms = MultipleShooting(walking_problem(model, make_cost("J11", [1.1 * w for w in weights]),
                                          n_intervals=n_intervals), nthread=nthread)
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "ipopt.txt"
        sol = solve(ms, guess, warm=True, print_every=0,
                    options={"output_file": str(log), "file_print_level": 5, "print_timing_statistics": "yes"})
        stats = _ipopt_statistics(log)
    it = max(sol.iterations, 1)
    rec["solve"] = {"iterations": sol.iterations, "wall_s": sol.wall_s, "success": sol.success,
                    "per_iteration_s": sol.wall_s / it,
                    "callbacks_per_iteration_s": sol.meta["timing"]["callbacks_s"] / it,
                    "ipopt_per_iteration_s": sol.meta["timing"]["ipopt_s"] / it,
                    "linearizations": ms.n_lins, "evaluations": ms.n_evals, "ipopt_statistics_s": stats}
    ms.close()
    return rec


def breakdown(n_intervals: int = 25) -> dict:
    from mjgait.model import load_gait
    from mjgait.starts import library_start
    from mjgait.variants import GAIT_VARIANTS
    from mjgait.weights import resolve_weights

    model = load_gait(edits=GAIT_VARIANTS["compliant"])
    weights, _ = resolve_weights("J11", "compliant", None)
    guess, _ = library_start(model, "compliant", n_intervals)
    out: dict = {"n_intervals": n_intervals}
    for nthread in (1, 2):
        out[f"{nthread}_thread"] = rec = _breakdown_at(model, weights, guess, n_intervals, nthread)
        print(f"breakdown, {nthread} thread(s):", json.dumps(rec, default=float), flush=True)
    out["linearize_threads_ratio"] = out["1_thread"]["linearize_s"] / out["2_thread"]["linearize_s"]
    return out


# ---------------------------------------------------------------- whole commands
def _predict(work: Path, name: str, *args: str) -> dict:
    out = work / name
    wall, _ = _timed(MJGAIT + ["predict", "--out", str(out), "--quiet", "--force", *args])
    s = json.loads((out / "summary.json").read_text())
    rec = {"args": list(args), "wall_process_s": wall, "success": s["success"], "J": s["cost"]["total"],
           "iterations": s["iterations"], "solve_s": s["wall_s"], "wall_total_s": s.get("wall_total_s"),
           "guess": s.get("guess")}
    for key in ("cadence_starts", "mesh_stages"):
        if key in s:
            rec[key] = s[key]
    print(f"{name}: {wall:.1f} s, J {rec['J']:.10g}, {rec['iterations']} iterations, success {rec['success']}",
          flush=True)
    return rec


def _rms(work: Path, a: str, b: str) -> dict:
    from mjgait.metrics import cycle_rms_deg
    from mjgait.model import load_gait
    from mjgait.ocp import Solution
    from mjgait.stride import Stride
    from mjgait.variants import GAIT_VARIANTS

    model = load_gait(edits=GAIT_VARIANTS["compliant"])
    ca, cb = (Stride.of(Solution.load(work / n), model).cycle(model) for n in (a, b))
    return cycle_rms_deg(ca, cb)


def commands(work: Path, quick: bool) -> dict:
    from mjgait.weights import resolve_weights

    out = {"cold_25": _predict(work, "cold_25")}
    out["cold_25_again"] = _predict(work, "cold_25_again")
    out["cold_25_one_thread"] = _predict(work, "cold_25_one_thread", "--threads", "1")
    out["cold_50"] = _predict(work, "cold_50", "--intervals", "50")
    w, _ = resolve_weights("J11", "compliant", None)
    out["warm_25_weights_x1.1"] = _predict(work, "warm_25", "--guess", str(work / "cold_25"),
                                           "--weights", ",".join(repr(1.1 * v) for v in w))
    out["rms_deg_25_vs_50"] = _rms(work, "cold_25", "cold_50")
    out["rigid_cold_25"] = _predict(work, "rigid_cold_25", "--variant", "rigid")
    if not quick:
        out["pattern_25"] = _predict(work, "pattern_25", "--start", "pattern")
        out["pattern_25_serial"] = _predict(work, "pattern_25_serial", "--start", "pattern", "--processes", "1")
        out["rigid_pattern_25"] = _predict(work, "rigid_pattern_25", "--variant", "rigid", "--start", "pattern")
        out["pattern_50"] = _predict(work, "pattern_50", "--start", "pattern", "--intervals", "50")
    return out


# ---------------------------------------------------------------- OpenSim Moco
MOCO = r'''
import math, re, sys, time
import opensim as osim
osim.Logger.setLevelString("warn")

def symmetry(model, goal):
    names = [model.getStateVariableNames().getitem(i) for i in range(model.getNumStateVariables())]
    for name in names:
        if name.startswith("/jointset") or name.endswith("/activation"):
            if "_r" in name:
                goal.addStatePair(osim.MocoPeriodicityGoalPair(name, re.sub("_r", "_l", name)))
            elif "_l" in name:
                goal.addStatePair(osim.MocoPeriodicityGoalPair(name, re.sub("_l", "_r", name)))
            elif "pelvis_tx/value" not in name and not name.endswith("/activation"):
                goal.addStatePair(osim.MocoPeriodicityGoalPair(name))
    goal.addControlPair(osim.MocoPeriodicityGoalPair("/lumbarAct"))

def bounds(problem):
    d = math.pi / 180
    for path, lo, hi in (("groundPelvis/pelvis_tilt", -20 * d, -10 * d), ("groundPelvis/pelvis_tx", 0, 1),
                         ("groundPelvis/pelvis_ty", 0.75, 1.25), ("hip_l/hip_flexion_l", -10 * d, 60 * d),
                         ("hip_r/hip_flexion_r", -10 * d, 60 * d), ("knee_l/knee_angle_l", -50 * d, 0),
                         ("knee_r/knee_angle_r", -50 * d, 0), ("ankle_l/ankle_angle_l", -15 * d, 25 * d),
                         ("ankle_r/ankle_angle_r", -15 * d, 25 * d), ("lumbar/lumbar", 0, 20 * d)):
        problem.setStateInfo(f"/jointset/{path}/value", [lo, hi])

t0 = time.perf_counter()
track = osim.MocoTrack()
track.setModel(osim.ModelProcessor("2D_gait.osim"))
coords = osim.TableProcessor("referenceCoordinates.sto")
coords.append(osim.TabOpLowPassFilter(6))
track.setStatesReference(coords)
track.set_allow_unused_references(True)
track.set_track_reference_position_derivatives(True)
track.set_apply_tracked_states_to_guess(True)
track.set_initial_time(0.0)
track.set_final_time(0.470089)  # the data end at 0.47008934 s
study = track.initialize()
problem = study.updProblem()
model = osim.ModelProcessor("2D_gait.osim").process()
model.initSystem()
goal = osim.MocoPeriodicityGoal("symmetry")
problem.addGoal(goal)
symmetry(model, goal)
osim.MocoControlGoal.safeDownCast(problem.updGoal("control_effort")).setWeight(10)
contact = osim.MocoContactTrackingGoal("contact", 1)
contact.setExternalLoadsFile("referenceGRF.xml")
for side in ("r", "l"):
    names = osim.StdVectorString()
    names.append(f"contactHeel_{side}")
    names.append(f"contactFront_{side}")
    contact.addContactGroup(names, "Right_GRF" if side == "r" else "Left_GRF")
contact.setProjection("plane")
contact.setProjectionVector(osim.Vec3(0, 0, 1))
problem.addGoal(contact)
bounds(problem)
tracking = study.solve()
t1 = time.perf_counter()

study = osim.MocoStudy()
problem = study.updProblem()
problem.setModelProcessor(osim.ModelProcessor("2D_gait.osim"))
goal = osim.MocoPeriodicityGoal("symmetry")
problem.addGoal(goal)
symmetry(model, goal)
speed = osim.MocoAverageSpeedGoal("speed")
speed.set_desired_average_speed(1.2)
problem.addGoal(speed)
effort = osim.MocoControlGoal("effort", 10)
effort.setExponent(3)
effort.setDivideByDisplacement(True)
problem.addGoal(effort)
problem.setTimeBounds(0, [0.4, 0.6])
bounds(problem)
solver = study.initCasADiSolver()
solver.set_num_mesh_intervals(50)
solver.set_optim_solver("ipopt")
solver.set_optim_convergence_tolerance(1e-4)
solver.set_optim_constraint_tolerance(1e-4)
solver.set_optim_max_iterations(1000)
solver.setGuess(tracking)
prediction = study.solve()
t2 = time.perf_counter()
print("MOCO", t1 - t0, t2 - t1, prediction.getNumIterations(), int(prediction.success()),
      int(tracking.success()), prediction.getObjective())
'''


def moco(work: Path) -> dict:
    folder = work / "moco"
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("2D_gait.osim", "referenceCoordinates.sto", "referenceGRF.sto", "referenceGRF.xml"):
        (folder / name).write_bytes((OSIM / name).read_bytes())  # a scratch copy to run in, not committed
    wall, proc = _timed([sys.executable, "-c", MOCO], cwd=folder, check=False)
    found = [ln for ln in proc.stdout.splitlines() if ln.startswith("MOCO ")]
    if not found:  # recorded, not raised: the rest of the report stands
        print(f"moco failed: {proc.stderr[-500:]}", flush=True)
        return {"wall_process_s": wall, "failed": True, "stderr_tail": proc.stderr[-2000:]}
    line = found[-1].split()
    rec = {"wall_process_s": wall, "tracking_s": float(line[1]), "prediction_s": float(line[2]),
           "prediction_iterations": int(line[3]), "prediction_success": bool(int(line[4])),
           "tracking_success": bool(int(line[5])), "prediction_objective": float(line[6])}
    print("moco:", json.dumps(rec), flush=True)
    return rec


# ---------------------------------------------------------------- targets
def targets(report: dict) -> dict:
    c = report.get("commands", {})
    out = {}

    def put(name, value, ok):
        out[name] = {"value": value, "met": bool(ok)}

    if c:
        put("cold predict 25 intervals <= 60 s (process)", c["cold_25"]["wall_process_s"],
            c["cold_25"]["wall_process_s"] <= 60)
        put("cold predict 50 intervals <= 120 s (process)", c["cold_50"]["wall_process_s"],
            c["cold_50"]["wall_process_s"] <= 120)
        warm = c["warm_25_weights_x1.1"]
        put("warm re-solve (weights x 1.1) <= 5 s solve", warm["solve_s"], warm["solve_s"] <= 5)
        put("warm re-solve <= 15 s (process)", warm["wall_process_s"], warm["wall_process_s"] <= 15)
        ratio = c["cold_25"]["wall_process_s"] / c["rigid_cold_25"]["wall_process_s"]
        put("elastic/rigid cold ratio <= 1.5", ratio, ratio <= 1.5)
        if "pattern_25_serial" in c:
            ratio = c["pattern_25_serial"]["wall_process_s"] / c["pattern_25"]["wall_process_s"]
            same = c["pattern_25_serial"]["J"] == c["pattern_25"]["J"]
            put("from scratch: cadence starts one after the other / side by side (same J: "
                f"{'yes' if same else 'NO'})", ratio, same and ratio > 1.0)
        if "pattern_25" in c:
            ratio = c["pattern_25"]["wall_process_s"] / c["rigid_pattern_25"]["wall_process_s"]
            put("elastic/rigid ratio from scratch (--start pattern) <= 1.5", ratio, ratio <= 1.5)
        same = c["cold_25"]["J"] == c["cold_25_again"]["J"] == c["cold_25_one_thread"]["J"]
        put("the same J twice and on 1 and 2 threads", [c["cold_25"]["J"], c["cold_25_again"]["J"],
                                                        c["cold_25_one_thread"]["J"]], same)
        rms = c["rms_deg_25_vs_50"]["all"]
        put("25- and 50-interval gaits within 3 deg RMS", rms, rms <= 3.0)
    if "moco" in report and not report["moco"].get("failed") and c:
        ratio = report["moco"]["wall_process_s"] / c["cold_50"]["wall_process_s"]
        put("Moco 2-D walking (tracking + prediction, 50 intervals) / mjgait cold 50 >= 30", ratio, ratio >= 30)
        if "pattern_50" in c:
            ratio = report["moco"]["wall_process_s"] / c["pattern_50"]["wall_process_s"]
            put("Moco / mjgait from scratch (--start pattern, 50 intervals)", ratio, ratio >= 30)
    return out


COMMAND_ROWS = (
    ("cold_25", "`mjgait predict` (defaults: 25 intervals, library start)"),
    ("cold_25_again", "the same, again"),
    ("cold_25_one_thread", "the same, `--threads 1`"),
    ("cold_50", "`--intervals 50`"),
    ("warm_25_weights_x1.1", "`--guess` the 25-interval result, every weight x 1.1"),
    ("rigid_cold_25", "`--variant rigid`"),
    ("pattern_25", "`--start pattern` (from scratch)"),
    ("pattern_25_serial", "the same, `--processes 1` (its two cadence starts one after the other)"),
    ("rigid_pattern_25", "`--variant rigid --start pattern`"),
    ("pattern_50", "`--start pattern --intervals 50`"),
)


def markdown(report: dict) -> str:
    """The report as the tables docs/performance.md shows between its bench markers."""
    env = report["environment"]
    lines = [f"Last run: {report['machine']['cpus']} cores, "
             + ", ".join(f"{k} {v}" for k, v in env.items() if k in ("mujoco", "numpy", "cyipopt", "python")) + ".",
             "", "| command | whole process (s) | solve (s) | iterations | J |", "|---|---|---|---|---|"]
    c = report.get("commands", {})
    for key, label in COMMAND_ROWS:
        if key in c:
            r = c[key]
            lines.append(f"| {label} | {r['wall_process_s']:.1f} | {r['solve_s']:.1f} | {r['iterations']} | "
                         f"{r['J']:.9f}{'' if r['success'] else ' (not converged)'} |")
    if "moco" in report and not report["moco"].get("failed"):
        lines.append(f"| OpenSim Moco `example2DWalking`, tracking + prediction, 50 intervals | "
                     f"{report['moco']['wall_process_s']:.0f} | | | |")
    if "rms_deg_25_vs_50" in c:
        lines += ["", f"25- against 50-interval default gait: {c['rms_deg_25_vs_50']['all']:.2f} deg RMS over the "
                  "joint angles of the cycle."]
    if "startup" in report:
        st = report["startup"]
        lines += ["", f"Start-up: importing the muscle code {st['import_native_empty_cache_s']:.1f} s with an empty "
                  f"compile cache, {st['import_native_cached_s']:.1f} s cached; `mjgait info` {st['mjgait_info_s']:.1f} s."]
    if "breakdown" in report:
        b = report["breakdown"]
        for n in (1, 2):
            r = b.get(f"{n}_thread")
            if r:
                sv = r["solve"]
                lines.append(f"Per iteration, {n} thread(s): linearisation {1e3 * r['linearize_s']:.0f} ms, cost and "
                             f"gradient {1e3 * r['cost_value_grad_s']:.1f} ms, chaining {1e3 * r['chain_gradient_s']:.1f}"
                             f" ms; in a warm solve ({sv['iterations']} iterations) {1e3 * sv['per_iteration_s']:.0f} ms"
                             f" an iteration, {1e3 * sv['callbacks_per_iteration_s']:.0f} ms of it in mjgait's "
                             f"callbacks, {1e3 * sv['ipopt_per_iteration_s']:.0f} ms in IPOPT.")
    if report.get("note"):
        lines += ["", str(report["note"])]
    if report.get("targets"):
        lines += ["", "| target | measured | |", "|---|---|---|"]
        for name, t in report["targets"].items():
            v = t["value"]
            shown = (", ".join(f"{x:.9g}" for x in v) if isinstance(v, list) else f"{v:.3g}")
            lines.append(f"| {name} | {shown} | {'met' if t['met'] else '**missed**'} |")
    return "\n".join(lines)


def write_docs(path: Path, report: dict) -> None:
    """Replace the text between ``<!-- bench:lower_level -->`` markers in ``path``."""
    text = path.read_text()
    start, end = "<!-- bench:lower_level -->", "<!-- /bench:lower_level -->"
    if start not in text or end not in text:
        raise SystemExit(f"{path} has no {start} ... {end} markers")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    path.write_text(f"{head}{start}\n{markdown(report)}\n{end}{tail}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=ROOT / "results" / "bench" / "lower_level.json")
    p.add_argument("--quick", action="store_true", help="skip the solves from scratch")
    p.add_argument("--moco", action="store_true", help="also run OpenSim Moco's 2-D walking (~40 min)")
    p.add_argument("--sections", default="startup,breakdown,commands", help="comma-separated sections to run")
    p.add_argument("--docs", type=Path, default=None, help="write the summary into this page's bench markers")
    p.add_argument("--from-json", type=Path, default=None, help="run nothing: re-render this report (with --docs)")
    args = p.parse_args()
    if args.from_json is not None:
        report = json.loads(args.from_json.read_text())
        if args.docs is not None:
            write_docs(args.docs, report)
        print(markdown(report))
        return
    from mjgait.io import environment, write_json

    work = args.out.parent / "lower_level_runs"
    work.mkdir(parents=True, exist_ok=True)
    report: dict = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                                "platform": platform.platform()}, "environment": environment()}
    sections = [s.strip() for s in args.sections.split(",")]
    if "startup" in sections:
        report["startup"] = startup()
        print("startup:", json.dumps(report["startup"]), flush=True)
        write_json(args.out, report)
    if "breakdown" in sections:
        report["breakdown"] = breakdown()
        write_json(args.out, report)
    if "commands" in sections:
        report["commands"] = commands(work, args.quick)
        write_json(args.out, report)
    if args.moco:
        report["moco"] = moco(work)
    report["targets"] = targets(report)
    write_json(args.out, report)
    if args.docs is not None:
        write_docs(args.docs, report)
    for name, t in report["targets"].items():
        print(f"{'met   ' if t['met'] else 'MISSED'} {name}: {t['value']}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
