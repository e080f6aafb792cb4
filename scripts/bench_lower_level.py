"""Benchmark the lower level: solve times, iterations, threading, sensitivity strategies.

Writes one JSON file (default bench/lower_level.json) with, for each number of intervals:
the cold predictive J11 solve from the built-in guess (both stages), a warm re-solve
after changing the J11 weights by +10 %, the tracking solve of the shared data, and the
time per NLP iteration; plus the 1- vs 2-thread ratio, rollout vs chained
mjd_transitionFD sensitivities, a speed sweep chained by warm starts and re-solves
with J11 weights drawn within x/÷3 of the seed's.  Ratios are measured in one run.

    python scripts/bench_lower_level.py [--intervals 15,25,50] [--variants compliant,rigid] [--quick] [--out FILE]

The solves per grid run for every listed model variant (cold, warm, tracking); the
sections after them use the first variant's 25-interval gait.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import mujoco
import numpy as np

from mjgait.costs import SEED_J11_WEIGHTS, j11
from mjgait.io import write_json
from mjgait.ocp import MultipleShooting, Solution
from mjgait.studies.walking import WalkingJob, predict, track
from mjgait.walking import parametric_guess, walking_problem

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "falisse2019_subject1_gait_cycle.csv"


def _solve_record(sol: Solution, summary: dict) -> dict:
    rec = {k: summary.get(k) for k in ("success", "status", "message", "termination", "iterations", "wall_s",
                                      "wall_total_s", "final_time_s", "stride_frequency_hz", "max_defect",
                                      "E_kinematics_sd", "E_grf_sd", "e")}
    rec["cost"] = summary["cost"]["total"]
    rec["seconds_per_iteration"] = sol.wall_s / max(sol.iterations, 1)
    for stage in ("cadence_starts", "mesh_stages", "coarse_stage"):
        if stage in summary:
            rec[stage] = summary[stage]
    rec["gait"] = summary.get("gait")
    return rec


def time_linearize(model, n_intervals: int, nthread: int, sensitivity: str, repeats: int = 5,
                   guess=None) -> float:
    """Best of ``repeats`` linearisations at the parametric guess or at ``guess`` (a gait
    with feet in contact costs more: the contact solver runs in every perturbed step)."""
    prob = walking_problem(model, j11(), n_intervals=n_intervals)
    ms = MultipleShooting(prob, nthread=nthread, sensitivity=sensitivity)
    y = ms.initial_point(parametric_guess(model, n_intervals) if guess is None else guess)
    X, U, T = ms.unpack(y)
    ms.dyn.linearize(X[:-1], U, T)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        ms.dyn.linearize(X[:-1], U, T)
        best = min(best, time.perf_counter() - t0)
    ms.close()
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--intervals", default="15,25,50")
    p.add_argument("--variants", default="compliant,rigid", help="model variants of the solves per grid")
    p.add_argument("--out", type=Path, default=ROOT / "bench" / "lower_level.json")
    p.add_argument("--quick", action="store_true", help="skip the sweep and random re-solves")
    p.add_argument("--random", type=int, default=10, help="re-solves with random J11 weights")
    p.add_argument("--gait", type=Path, default=None,
                   help="a converged 25-interval solve folder: skip the solves per grid and time threads there")
    args = p.parse_args()
    work = args.out.parent / "lower_level_runs"
    work.mkdir(parents=True, exist_ok=True)
    report: dict = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                                "mujoco": mujoco.__version__, "platform": platform.platform()}}

    job0 = WalkingJob(out=work / "probe")
    model = job0.model()
    # ------------------------------------------------------------ threads, strategies
    lin = {}
    for nthread in (1, 2):
        for sens in ("rollout", "transition_fd"):
            lin[f"{sens}_{nthread}thread_s"] = time_linearize(model, 25, nthread, sens)
    report["linearize_25_intervals"] = lin
    report["threads_ratio_rollout"] = lin["rollout_1thread_s"] / lin["rollout_2thread_s"]
    report["threads_ratio_transition_fd"] = lin["transition_fd_1thread_s"] / lin["transition_fd_2thread_s"]
    report["faster_sensitivity_2threads"] = min(("rollout", "transition_fd"),
                                               key=lambda s: lin[f"{s}_2thread_s"])
    print({k: round(v, 4) if isinstance(v, float) else v for k, v in lin.items()}, flush=True)
    write_json(args.out, report)

    # ------------------------------------------------------------ solves per grid and variant
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    report["variants"] = {}
    warm25 = args.gait
    for variant in [] if args.gait else variants:
        per_grid = report["variants"].setdefault(variant, {})
        for n in [int(v) for v in args.intervals.split(",")]:
            rec: dict = {}
            base = work / variant
            sol, summ = predict(WalkingJob(out=base / f"cold_{n}", n_intervals=n, print_every=0, variant=variant,
                                           reference=DATA if DATA.exists() else None, force=True))
            rec["cold"] = _solve_record(sol, summ)
            w10 = [1.1 * w for w in SEED_J11_WEIGHTS]
            sol_w, summ_w = predict(WalkingJob(out=base / f"warm_{n}", n_intervals=n, print_every=0, variant=variant,
                                               guess=base / f"cold_{n}", force=True), "J11", w10)
            rec["warm_plus10pct"] = _solve_record(sol_w, summ_w)
            if DATA.exists():
                sol_t, summ_t = track(WalkingJob(out=base / f"track_{n}", n_intervals=n, print_every=0,
                                                 variant=variant, reference=DATA, force=True))
                rec["tracking"] = _solve_record(sol_t, summ_t)
            per_grid[str(n)] = rec
            if n == 25 and warm25 is None:
                warm25 = base / f"cold_{n}"
            print(variant, n, {k: (v["success"], v["iterations"], round(v["wall_total_s"] or v["wall_s"], 1))
                               for k, v in rec.items()}, flush=True)
            write_json(args.out, report)
    if len(variants) > 1 and all("25" in report["variants"].get(v, {}) for v in variants[:2]):
        a, b = (report["variants"][v]["25"]["cold"] for v in variants[:2])
        report[f"cold_25_ratio_{variants[0]}_vs_{variants[1]}"] = a["wall_total_s"] / b["wall_total_s"]
        write_json(args.out, report)

    # ------------------------------------------------------------ 1 vs 2 threads, whole solve
    if warm25 is not None:
        gait = Solution.load(warm25 / "solution.npz").as_guess()
        lin = {f"{sens}_{nthread}thread_s": time_linearize(model, 25, nthread, sens, guess=gait)
               for nthread in (1, 2) for sens in ("rollout", "transition_fd")}
        report["linearize_25_intervals_at_gait"] = lin
        report["threads_ratio_transition_fd_at_gait"] = lin["transition_fd_1thread_s"] / lin["transition_fd_2thread_s"]
        report["threads_ratio_rollout_at_gait"] = lin["rollout_1thread_s"] / lin["rollout_2thread_s"]
        print("at the gait", {k: round(v, 4) for k, v in lin.items()}, flush=True)
        walls = {}
        for nthread in (1, 2):
            t0 = time.perf_counter()
            sol, _ = predict(WalkingJob(out=work / f"threads_{nthread}", n_intervals=25, print_every=0, force=True,
                                        guess=warm25, nthread=nthread, max_iter=40,
                                        options={"acceptable_iter": 1000}))
            # the solve's own wall (IPOPT + callbacks) and the whole job's (model
            # building, saving, figures: serial work that threads do not touch)
            walls[nthread] = {"wall_s": sol.wall_s, "job_wall_s": time.perf_counter() - t0,
                              "iterations": sol.iterations, **sol.meta.get("timing", {})}
        report["solve_40_iterations"] = walls
        report["threads_ratio_solve"] = (walls[1]["wall_s"] / walls[1]["iterations"]) / (
            walls[2]["wall_s"] / walls[2]["iterations"])
        report["threads_ratio_job"] = (walls[1]["job_wall_s"] / walls[1]["iterations"]) / (
            walls[2]["job_wall_s"] / walls[2]["iterations"])
        # Amdahl: IPOPT's own share of the 1-thread solve stays serial; even if every
        # callback (rollouts, sensitivities, Python glue) halved, the ratio is bounded by this.
        serial = walls[1]["ipopt_s"] / (walls[1]["ipopt_s"] + walls[1]["callbacks_s"])
        report["solve_ipopt_serial_fraction_1thread"] = serial
        report["threads_ratio_solve_ceiling"] = 1.0 / (serial + (1.0 - serial) / 2.0)
        write_json(args.out, report)

    if args.quick or warm25 is None:
        return
    # ------------------------------------------------------------ robustness: speed sweep
    sweep = []
    guess = warm25
    for speed in (1.3, 1.5, 1.7, 1.1, 0.9):
        if speed == 1.1:
            guess = warm25
        sol, summ = predict(WalkingJob(out=work / f"speed_{speed}", speed=speed, n_intervals=25, print_every=0, force=True,
                                       guess=guess))
        sweep.append({"speed_m_s": speed, **_solve_record(sol, summ)})
        guess = work / f"speed_{speed}"
        print("speed", speed, sol.success, sol.iterations, round(sol.wall_s, 1), flush=True)
        write_json(args.out, {**report, "speed_sweep": sweep})
    report["speed_sweep"] = sorted(sweep, key=lambda r: r["speed_m_s"])
    # ------------------------------------------------------------ robustness: random weights
    rng = np.random.default_rng(2026)
    rand = []
    for i in range(args.random):
        w = [float(v * 3.0 ** rng.uniform(-1, 1)) for v in SEED_J11_WEIGHTS]
        sol, summ = predict(WalkingJob(out=work / f"random_{i}", n_intervals=25, print_every=0, force=True, guess=warm25),
                            "J11", w)
        rand.append({"weights": w, **_solve_record(sol, summ)})
        print("random", i, [round(v, 2) for v in w], sol.success, sol.iterations, round(sol.wall_s, 1), flush=True)
        write_json(args.out, {**report, "random_weights": rand})
    report["random_weights"] = rand
    report["random_weights_converged"] = f"{sum(r['success'] for r in rand)}/{len(rand)}"
    write_json(args.out, report)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
