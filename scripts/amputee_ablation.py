"""Chapter 5's amputee, one modelling change at a time (issue 32): each configuration walks
the J_A4 problem of `mjgait study amputee` (full stride, 30 intervals, 1.25 m/s, Table S-5
weights, from the amputee library start and the built-in pattern) and is scored against the
issue's targets; the last adds a socket-overload term (mjgait.costs.SocketOverload, its
threshold and scale assumed: below) to J_A4.  The able-bodied model walks the same problem
once for the metabolic comparison.  Writes
ablation.json and ablation.md; with --docs, the table into docs/results.md.

    python scripts/amputee_ablation.py --out results/amputee_ablation \
        [--reference ../shared/data/falisse2019_subject1_gait_cycle.csv] [--docs docs/results.md]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from mjgait.costs import SocketOverload, WeightedCost, make_cost
from mjgait.io import environment
from mjgait.model import load_gait
from mjgait.ocp import solve
from mjgait.stride import Stride
from mjgait.studies import lowest_converged, other_starts, write_report
from mjgait.studies.amputee import N_INTERVALS, SPEED, prosthesis_moment
from mjgait.studies.jobs import WalkingJob, full_stride_start, predict, read_reference, write_outputs
from mjgait.variants import RESIDUAL_LIMB, Prosthesis, ResidualLimb, amputee_variant
from mjgait.weights import resolve_weights

SOCKET_THRESHOLD_BW = 1.0
"""Assumed: compression above body weight (the load of standing on the prosthesis alone) is
what a user avoids."""
SOCKET_SCALE = 25.0
"""Assumed: an overload of 0.2 BW held for a whole stride costs 1 (25 * 0.2^2), about what
J_A4 charges for a whole stride of walking (1.01 on revision 3)."""

CONFIGS = {  # name -> (prosthesis, residual limb, socket term), each adding one change to the one before
    "before (full-strength residual limb, flat rigid foot)": (Prosthesis(rollover_radius=None), ResidualLimb(), False),
    "+ weaker residual limb": (Prosthesis(rollover_radius=None), RESIDUAL_LIMB, False),
    "+ roll-over keel (the default)": (Prosthesis(), RESIDUAL_LIMB, False),
    f"+ socket overload term (> {SOCKET_THRESHOLD_BW:g} BW, assumed scale)": (Prosthesis(), RESIDUAL_LIMB, True),
}


def _amputee_measures(sol, model, summary: dict, pros: Prosthesis) -> dict:
    """The issue's target quantities of one amputee solution (right = prosthetic side)."""
    g = summary["gait"]
    stride = Stride.of(sol, model)
    cycle = stride.cycle(model)
    q = np.asarray(cycle.mean["ankle_angle_r"])  # rad (GaitCycle: SI units)
    dq = np.gradient(q, cycle.pct / 100.0 * stride.duration)
    moment = prosthesis_moment(model, q, dq)
    stance = np.asarray(cycle.mean["grf_vertical_r"]) > 20.0  # N
    on_stop = np.abs(q) >= math.radians(pros.stop_deg)
    return {"success": summary["success"], "iterations": summary["iterations"],
            "stance_pct_prosthetic": g["stance_pct_r"], "stance_pct_intact": g["stance_pct_l"],
            "heel_strike_knee_prosthetic_deg": g["heel_strike_knee_flexion_deg"],
            "peak_prosthetic_ankle_moment_nm_per_kg": float(np.max(np.abs(moment))) / model.total_mass,
            "prosthetic_stance_on_end_stop_pct": 100.0 * float(np.mean(on_stop[stance])) if stance.any() else math.nan,
            "metabolic_rate_w": g["metabolic_rate_w"], "cot_gross": g["cost_of_transport_gross_j_per_m_kg"],
            "cot_gross_by_model": g["cost_of_transport_gross_j_per_m_kg_by_model"],
            "stride_frequency_hz": summary["stride_frequency_hz"],
            "socket_peak_pistoning_bw": g["socket_peak_pistoning_bw_r"]}


def run_config(out: Path, name: str, pros: Prosthesis, residual: ResidualLimb, socket: bool, reference,
               stream) -> dict:
    """J_A4 on the configuration's model from two starts — the amputee library gait and the
    built-in pattern (the able-bodied J11 half cycle, mirrored) — keeping the converged
    solve of lowest J; both starts' J are reported."""
    model = load_gait(edits=amputee_variant(pros, residual=residual))
    values, _ = resolve_weights("J_A4", "amputee", None)
    cost = make_cost("J_A4", values or None)
    if socket:
        cost = cost + WeightedCost([(1.0, SocketOverload(threshold=SOCKET_THRESHOLD_BW, scale=SOCKET_SCALE))])
    tried = {}
    for start in ("library", "pattern"):
        job = WalkingJob(out=out / start, speed=SPEED, n_intervals=N_INTERVALS, variant="amputee", stride="full",
                         reference=reference, print_every=0, force=True, start=start)
        extra: dict = {"cost_name": "J_A4", "weights": list(values)}
        if socket:
            extra["socket_overload"] = {"threshold_bw": SOCKET_THRESHOLD_BW, "scale": SOCKET_SCALE}
        guess = full_stride_start(job, model, "J_A4", cost, extra, stream)
        print(f"{name}: J_A4 from the {start} start", file=stream, flush=True)
        sol = solve(job.problem(model, cost, name=f"J_A4, {name}"), guess, warm=start == "library", print_every=0,
                    options={"max_iter": 2000}, meta={"problem": name})
        summary = write_outputs(job, sol, model, extra, read_reference(reference, model))
        tried[start] = (sol, summary)
        print(f"   {start}: converged {sol.success}, J {sol.cost:.6f}, {sol.iterations} iterations", file=stream,
              flush=True)
    starts = {k: {"success": bool(v[0].success), "J": float(v[0].cost)} for k, v in tried.items()}
    start = lowest_converged(starts)
    row = _amputee_measures(tried[start][0], model, tried[start][1], pros)
    row.update(start=start, J=starts[start]["J"], starts=starts)
    return row


def _starts(row: dict) -> str:
    return f"{row['J']:.4f} ({row['start']}; {other_starts(row['starts'], row['start'])})"


def markdown(data: dict) -> str:
    base = data["able_bodied_metabolic_rate_w"]
    lines = ["Chapter 5's amputee, one modelling change at a time (`python scripts/amputee_ablation.py`): J_A4, full "
             f"stride, {N_INTERVALS} intervals, {SPEED} m/s, each model from the amputee library gait and from the built-in "
             "pattern, the lower converged J kept; metabolic model "
             f"{data['metabolics']}; right = prosthetic.  Targets (issue 32) in the header.",
             "",
             "| model | converged | stance prosthetic / intact (%) (intact ≥ prosthetic) | metabolic vs able-bodied "
             "(0 to +30 %) | prosthetic knee at heel strike (≤ 20°) | peak prosthetic ankle moment (≤ 1.6 N·m/kg) "
             "| prosthetic stance on an end stop (< 50 %) | gross CoT (3.3-4.5 J/m/kg) | peak socket load (BW) "
             "| J_A4 (kept start; the other) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in data["rows"].items():
        pct = 100.0 * (r["metabolic_rate_w"] / base - 1.0)
        lines.append(f"| {name} | {'yes' if r['success'] else '**no**'} | {r['stance_pct_prosthetic']:.1f} / "
                     f"{r['stance_pct_intact']:.1f} | {pct:+.1f} % | {r['heel_strike_knee_prosthetic_deg']:.1f} | "
                     f"{r['peak_prosthetic_ankle_moment_nm_per_kg']:.2f} | {r['prosthetic_stance_on_end_stop_pct']:.0f} % "
                     f"| {r['cot_gross']:.2f} | {r['socket_peak_pistoning_bw']:.2f} | {_starts(r)} |")
    lines.append(f"\nAble-bodied model on the same problem: {base:.0f} W, converged: "
                 f"{'yes' if data['able_bodied_success'] else 'no'}.  Stride frequency (Hz): "
                 + ", ".join(f"{r['stride_frequency_hz']:.2f}" for r in data["rows"].values()) + ".")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--reference", type=Path, default=None)
    ap.add_argument("--docs", type=Path, default=None, help="publish the table into this Markdown file")
    args = ap.parse_args(argv)
    stream = sys.stdout
    args.out.mkdir(parents=True, exist_ok=True)
    print("able-bodied: J_A4", flush=True)
    _, able = predict(WalkingJob(out=args.out / "able_bodied", speed=SPEED, n_intervals=N_INTERVALS,
                                 variant="compliant", stride="full", reference=args.reference, print_every=0,
                                 force=True), "J_A4")
    rows = {}
    for i, (name, (pros, residual, socket)) in enumerate(CONFIGS.items()):
        rows[name] = run_config(args.out / f"config{i}", name, pros, residual, socket, args.reference, stream)
        print(f"   {rows[name]}", flush=True)
    data = {"rows": rows, "able_bodied_metabolic_rate_w": able["gait"]["metabolic_rate_w"],
            "able_bodied_success": able["success"], "metabolics": able["gait"]["metabolics"],
            "environment": environment()}
    write_report(args.out, "ablation", data, markdown(data), args.docs, "amputee-ablation")
    return 0 if all(r["success"] for r in rows.values()) and able["success"] else 1


if __name__ == "__main__":
    sys.exit(main())
