"""Build the start library (mjgait/data/starts): the best known optimum of the default
walking problem of each model variant and mesh.

For each variant and mesh it solves the variant's default problem (J11, its default
weights, 1.3 m/s, half a cycle; the amputee's J_A4 at 1.25 m/s over a full stride,
mjgait.starts.PROBLEMS) from a portfolio of starts: the built-in stride pattern
(itself two cadence starts, ``mjgait predict --start pattern``), the entry it replaces (the
gait of the model before its last change, where it still fits), for an asymmetric variant
also its symmetric base's J11 half cycle mirrored (how ``mjgait study amputee`` starts),
and the best gait of every other mesh of the variant (continuation both ways); the best of these is
then re-solved from itself (a solve that stopped at IPOPT's acceptable level may still fall: the
entry must be a fixed point of the default solve).  The converged solve of lowest J is
written, with every candidate's J, iterations, time and gait landmarks in its
``meta["start"]``; a mesh whose candidates all fail is reported and not written.

    python scripts/build_starts.py [--variants compliant,rigid,table-s1] [--work DIR]

Takes ~20-30 min on 2 cores.  Run it after any change to the model or the default
problem (tests/test_starts.py fails when an entry no longer re-solves to itself).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from mjgait.errors import ModelError
from mjgait.io import environment
from mjgait.metrics import cycle_rms_deg
from mjgait.model import load_gait
from mjgait.ocp import Solution
from mjgait.starts import LIBRARY, default_problem, library_file
from mjgait.stride import Stride
from mjgait.studies.jobs import WalkingJob, predict
from mjgait.variants import GAIT_VARIANTS, SYMMETRIC_BASE

ENTRIES = {"compliant": (25, 50), "rigid": (25,), "table-s1": (25,), "amputee": (30,)}
"""Meshes the library holds per variant (50 intervals: the finer default, appendix A; the
amputee's full stride on chapter 5's 30)."""
PREVIOUS_MAX_ITER = 1000
"""Iterations allowed from the entry being replaced: after a change of the muscles' parameters
it may lie far from any optimum of the new model (the old gait with the calf slack 3 %
shorter wandered 2000 iterations without converging), and the pattern starts are there; after
the heel's contact spheres moved (revision 3) it converged in 657 iterations at 25 intervals,
to a lower J than the pattern's."""
LANDMARKS = ("heel_strike_knee_flexion_deg", "loading_knee_flexion_deg", "swing_knee_flexion_deg", "hip_range_deg",
             "stride_frequency_hz", "cost_of_transport_gross_j_per_m_kg")


def _job(variant: str, n: int, out: Path, threads, **kw) -> WalkingJob:
    """The default problem's job of ``variant`` on ``n`` intervals (mjgait.starts.default_problem)."""
    p = default_problem(variant)
    return WalkingJob(out=out, n_intervals=n, variant=variant, speed=p["speed"], stride=p["stride"], nthread=threads,
                      processes=None, print_every=0, force=True, **kw)


def _candidate(name: str, job: WalkingJob) -> dict:
    t0 = time.perf_counter()
    sol, summary = predict(job, default_problem(job.variant)["cost"])
    gait = summary.get("gait", {})
    return {"name": name, "success": bool(sol.success), "cost": float(sol.cost), "iterations": int(sol.iterations),
            "wall_total_s": time.perf_counter() - t0, "folder": str(job.out),
            "gait": {k: gait.get(k) for k in LANDMARKS}, "cadence_starts": summary.get("cadence_starts"),
            "weights": summary["weights"], "weights_source": summary["weights_source"]}


def _best(candidates: list[dict]) -> dict | None:
    """The converged candidate of lowest J; None if none converged."""
    return min((c for c in candidates if c["success"]), key=lambda c: c["cost"], default=None)


def _write_entry(variant: str, n: int, candidates: list[dict], command: str) -> dict | None:
    best = _best(candidates)
    if best is None:
        print(f"{variant} {n}: no candidate converged; not written", flush=True)
        return None
    sol = Solution.load(Path(best["folder"]) / "solution.npz")
    sol.multipliers.pop("hessian", None)  # only the primal-dual point ships
    sol.history = {}
    p = default_problem(variant)
    sol.meta["start"] = {
        "problem": f"{p['cost']} ({best['weights_source']}) at {p['speed']:g} m/s, {p['stride']} "
                   f"{'cycle' if p['stride'] == 'half' else 'stride'}, {n} intervals, variant {variant}",
        **p, "weights": best["weights"], "kept": best["name"],
        "candidates": [{k: v for k, v in c.items() if k != "folder"} for c in candidates],
        "command": command, "environment": environment(), "date": time.strftime("%Y-%m-%d"),
    }
    path = library_file(variant, n)
    path.parent.mkdir(parents=True, exist_ok=True)
    sol.save(path)
    print(f"{variant} {n}: kept {best['name']} (J {best['cost']:.6f}) of "
          + ", ".join(f"{c['name']} {c['cost']:.6f}{'' if c['success'] else ' (failed)'}" for c in candidates),
          flush=True)
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", default=",".join(ENTRIES))
    p.add_argument("--work", type=Path, default=Path("results") / "build_starts")
    p.add_argument("--threads", type=int, default=None)
    args = p.parse_args()
    command = "python scripts/build_starts.py " + " ".join(sys.argv[1:])
    LIBRARY.mkdir(parents=True, exist_ok=True)
    for variant in [v.strip() for v in args.variants.split(",") if v.strip()]:
        meshes = ENTRIES[variant]
        found: dict[int, list[dict]] = {n: [] for n in meshes}
        for n in meshes:  # from scratch (a full stride: from the mirrored half cycle of its symmetric base)
            job = _job(variant, n, args.work / f"{variant}_{n}_pattern", args.threads, start="pattern")
            found[n].append(_candidate("stride pattern", job))
        for n in meshes:  # from the entry being replaced (a gait of the model before its last change)
            try:
                if library_file(variant, n).exists():
                    job = _job(variant, n, args.work / f"{variant}_{n}_previous", args.threads, start="library",
                               max_iter=PREVIOUS_MAX_ITER)
                    found[n].append(_candidate("the previous library gait", job))
            except ModelError as exc:  # its states or actuators no longer fit the model
                print(f"{variant} {n}: the previous library gait does not fit ({exc}); not tried", flush=True)
        if variant in SYMMETRIC_BASE:  # as `mjgait study` starts it: the base's J11 half cycle, mirrored
            for n in meshes:
                half = args.work / f"{variant}_{n}_half_cycle"
                base = WalkingJob(out=half, n_intervals=max(8, (n + 1) // 2), variant=SYMMETRIC_BASE[variant],
                                  speed=default_problem(variant)["speed"], nthread=args.threads, print_every=0,
                                  force=True)
                predict(base, "J11")
                job = _job(variant, n, args.work / f"{variant}_{n}_from_half_cycle", args.threads, guess=half)
                found[n].append(_candidate("the base's J11 half cycle, mirrored", job))
        for n in meshes:  # continuation from every other mesh's best
            for other in meshes:
                best = _best(found[other])
                if other == n or best is None:
                    continue
                job = _job(variant, n, args.work / f"{variant}_{n}_from_{other}", args.threads, guess=Path(best["folder"]))
                found[n].append(_candidate(f"from the {other}-interval best", job))
        for n in meshes:  # the best re-solved from itself: an entry must be a fixed point of the default solve
            best = _best(found[n])
            if best is not None:
                job = _job(variant, n, args.work / f"{variant}_{n}_re-solved", args.threads, guess=Path(best["folder"]))
                found[n].append(_candidate("the best, re-solved from itself", job))
        for n in meshes:
            _write_entry(variant, n, found[n], command)
        kept = [n for n in meshes if library_file(variant, n).exists()]
        model = load_gait(edits=GAIT_VARIANTS[variant])
        for a, b in zip(kept, kept[1:]):
            ca, cb = (Stride.of(Solution.load(library_file(variant, n)), model).cycle(model) for n in (a, b))
            rms = cycle_rms_deg(ca, cb)
            print(f"{variant}: the {a}- and {b}-interval gaits differ by {rms['all']:.2f} deg RMS "
                  f"(hip {rms['hip_flexion_r']:.2f}, knee {rms['knee_angle_r']:.2f}, ankle {rms['ankle_angle_r']:.2f})")
    shutil.rmtree(args.work / "probe", ignore_errors=True)


if __name__ == "__main__":
    main()
