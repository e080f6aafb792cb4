"""Chapter 6 study: elbow exoskeleton as ideal torque, ideal torque with mass, DC motor.

Runs every case of the chapter with ``mjgait.studies.arm.run_arm`` and compares the mean
muscle activation with the seed's (§6.3, §6.4):

* tracking and predictive: NA (no device), IT, ITM, DCM with the 30 W motor;
* motor sizes (tracking): DCM 15 W, 30 W, 70 W;
* rotor inertia (both tasks): DCM 30 W re-solved with J_m = 0, and on the same motion
  the torque the rotor's inertia takes (J_m G^2 qacc, seed Fig. 6.8).

Writes, under ``out``: one folder per case (summary.json, solution, signals.csv,
figures), ``results.json``, ``results.md`` (tables, the seed's numbers as the
comparison column only) and comparison figures.  Every number in the tables is measured
by this run; a solve that did not converge is marked as such.

    mjgait study elbow --out results/elbow                  # 50 intervals
    mjgait study elbow --out /tmp/elbow --intervals 20      # a quicker, coarser run
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from ..io import ResultFolder, atomic_write_text, write_json
from .arm import (
    DURATION,
    END_DEG,
    N_INTERVALS,
    START_DEG,
    TRACKING_WEIGHT,
    read_signals_csv,
    run_arm,
)

# (task, device, motor, rotor inertia)
CASES = [
    ("tracking", "na", None, True), ("tracking", "it", None, True), ("tracking", "itm", None, True),
    ("tracking", "dcm", "30W", True), ("tracking", "dcm", "15W", True), ("tracking", "dcm", "70W", True),
    ("tracking", "dcm", "30W", False),
    ("predictive", "na", None, True), ("predictive", "it", None, True), ("predictive", "itm", None, True),
    ("predictive", "dcm", "30W", True), ("predictive", "dcm", "30W", False),
]
# Seed §6.3/§6.4, mean muscle activation in % (the comparison column only).
SEED_MEAN_ACTIVATION = {
    ("tracking", "NA"): 13.3, ("tracking", "IT"): 3.3, ("tracking", "ITM"): 3.5, ("tracking", "DCM-30W"): 5.9,
    ("tracking", "DCM-15W"): 13.6, ("tracking", "DCM-70W"): 4.8,
    ("predictive", "NA"): 6.5, ("predictive", "IT"): 1.7, ("predictive", "ITM"): 1.6, ("predictive", "DCM-30W"): 2.7,
}
SEED_INERTIA_PCT = 6.0  # "the maximum difference in torque output ... is less than 6 %"


def label(device: str, motor: str | None, rotor_inertia: bool) -> str:
    if device != "dcm":
        return device.upper()
    return f"DCM-{motor}" + ("" if rotor_inertia else " J_m=0")


def folder(task: str, case_label: str) -> str:
    return f"{task}_{case_label.replace(' ', '_').replace('=', '')}"


def _fmt(v, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(v)
    return f"{v:.{digits}f}"


# ---------------------------------------------------------------- comparisons
def inertia_comparison(results: dict, signals: dict) -> dict:
    """Rotor-inertia effect per task: re-solved (J_m vs J_m = 0) and on the same motion."""
    out = {}
    for task in ("tracking", "predictive"):
        with_j, without_j = (task, "DCM-30W"), (task, "DCM-30W J_m=0")
        if with_j not in results:
            continue
        entry = {"same_motion_pct": results[with_j].get("rotor_inertia_torque_pct"),
                 "converged": bool(results[with_j]["success"])}
        if without_j in results:
            a = signals[with_j]["output_torque_nm"]
            b = signals[without_j]["output_torque_nm"]
            peak = float(np.max(np.abs(a)))
            entry["resolved_pct"] = 100.0 * float(np.max(np.abs(a - b))) / peak
            entry["mean_activation_pct_with"] = results[with_j]["mean_activation_pct"]
            entry["mean_activation_pct_without"] = results[without_j]["mean_activation_pct"]
            entry["converged"] = entry["converged"] and bool(results[without_j]["success"])
        out[task] = entry
    return out


def markdown(results: dict, inertia: dict, meta: dict) -> str:
    """The tables of results.md."""
    lines = [
        "# Chapter 6: elbow exoskeleton models (mjgait)",
        "",
        f"{meta['n_intervals']} shooting intervals over {DURATION} s; target/end posture: shoulder "
        f"{START_DEG['r_shoulder_elev']:g} -> {END_DEG['r_shoulder_elev']:g} deg, elbow "
        f"{START_DEG['r_elbow_flex']:g} -> {END_DEG['r_elbow_flex']:g} deg (minimum jerk for tracking; "
        f"tracking weight {TRACKING_WEIGHT:g} on Eq. 6.5's angle term). Total wall time "
        f"{meta['wall_total_s']:.0f} s. Seed values: dissertation §6.3–6.4 (comparison only).",
        "",
        "## Mean muscle activation",
        "",
        "| task | case | mean activation % | seed % | converged | Hessian (attempts) | IPOPT iterations | solve s "
        "| tracking RMS deg | peak device torque N m | peak output torque N m | peak voltage V | peak current A "
        "| peak rotor speed rad/s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (task, case), s in results.items():
        seed = SEED_MEAN_ACTIVATION.get((task, case))
        conv = "yes" if s["success"] else f"**no** ({s['termination']})"
        hess = " then ".join(a["hessian"] for a in s["attempts"])
        lines.append(
            f"| {task} | {case} | {_fmt(s['mean_activation_pct'])} | {_fmt(seed, 1)} | {conv} | {hess} "
            f"| {s['iterations_total']} | {_fmt(s['wall_s_total_solves'], 1)} | {_fmt(s.get('tracking_rms_deg'), 3)} "
            f"| {_fmt(s.get('peak_device_torque_nm'))} "
            f"| {_fmt(s.get('peak_output_torque_nm'))} | {_fmt(s.get('peak_voltage_v'), 1)} "
            f"| {_fmt(s.get('peak_current_a'))} | {_fmt(s.get('peak_rotor_speed_rad_s'), 1)} |")
    lines += ["", "## Rotor inertia (DCM 30 W)", "",
              "| task | re-solved with J_m = 0: max abs output-torque difference / peak, % "
              "| same motion: max abs J_m G^2 qacc / peak output torque, % | seed | converged |",
              "|---|---|---|---|---|"]
    for task, e in inertia.items():
        lines.append(f"| {task} | {_fmt(e.get('resolved_pct'))} | {_fmt(e.get('same_motion_pct'))} "
                     f"| < {SEED_INERTIA_PCT:g} | {_fmt(e['converged'])} |")
    lines += ["", "## Mean activation per muscle, %", ""]
    muscles = list(next(iter(results.values()))["mean_activation_pct_per_muscle"])
    lines += ["| task | case | " + " | ".join(muscles) + " |", "|---|---|" + "---|" * len(muscles)]
    for (task, case), s in results.items():
        per = s["mean_activation_pct_per_muscle"]
        lines.append(f"| {task} | {case} | " + " | ".join(_fmt(per[m], 1) for m in muscles) + " |")
    not_conv = [f"{t} {c}" for (t, c), s in results.items() if not s["success"]]
    lines += ["", "Not converged: " + (", ".join(not_conv) if not_conv else "none") + "."]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- figures
def figures(out: Path, results: dict, signals: dict) -> list[Path]:
    """Comparison figures (seed Figs 6.2-6.10 analogues) into ``out``; their paths."""
    from mjgait.viz import figures as fig_mod

    plt = fig_mod.plt
    paths = []

    def save(fig, name):
        fig.tight_layout()
        path = out / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)

    _activation_figure(plt, save, results)
    for task in ("tracking", "predictive"):
        _task_figures(plt, save, task, results, signals)
    _motor_figure(plt, save, results, signals)
    _inertia_figure(plt, save, signals)
    return paths


def _activation_figure(plt, save, results: dict) -> None:
    """Mean muscle activation of every case beside the seed's."""
    keys = [k for k in results if "J_m" not in k[1]]
    fig, ax = plt.subplots(figsize=(10, 4))
    x = np.arange(len(keys))
    ax.bar(x - 0.2, [results[k]["mean_activation_pct"] for k in keys], 0.4, label="mjgait")
    ax.bar(x + 0.2, [SEED_MEAN_ACTIVATION.get(k, np.nan) for k in keys], 0.4, label="seed")
    ax.set_xticks(x, [f"{t[:5]}\n{c}" + ("" if results[(t, c)]["success"] else "\n(not conv.)") for t, c in keys],
                  fontsize=8)
    ax.set_ylabel("mean muscle activation (%)")
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    save(fig, "mean_activation.png")


def _task_figures(plt, save, task: str, results: dict, signals: dict) -> None:
    """One task's kinematics (Figs 6.2 / 6.5) and device signals (Figs 6.4 / 6.7)."""
    cases = [c for (t, c) in results if t == task and "J_m" not in c]
    # kinematics (Figs 6.2 / 6.5)
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for c in cases:
        s = signals[(task, c)]
        for col, j in enumerate(("r_shoulder_elev", "r_elbow_flex")):
            axes[0, col].plot(s["time_s"], s[f"{j}_deg"], label=c)
            axes[1, col].plot(s["time_s"], s[f"{j}_speed_deg_s"], label=c)
    any_sig = signals[(task, cases[0])]
    for col, j in enumerate(("r_shoulder_elev", "r_elbow_flex")):
        if f"{j}_target_deg" in any_sig:
            axes[0, col].plot(any_sig["time_s"], any_sig[f"{j}_target_deg"], "k--", lw=1, label="target")
        axes[0, col].set_title(f"{j} (deg)", fontsize=10)
        axes[1, col].set_title(f"{j} speed (deg/s)", fontsize=10)
        axes[1, col].set_xlabel("time (s)")
    for a in axes.flat:
        a.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{task}: kinematics", fontsize=11)
    save(fig, f"kinematics_{task}.png")
    # device (Figs 6.4 / 6.7)
    dev_cases = [c for c in cases if c != "NA" and c.startswith(("IT", "DCM-30W"))]
    fig, axes = plt.subplots(1, 5, figsize=(17, 3.4))
    for c in dev_cases:
        s = signals[(task, c)]
        axes[0].plot(s["time_s"], s["device_control"], label=c)
        axes[1].plot(s["time_s"], s.get("output_torque_nm", s["device_torque_nm"]), label=c)
        if "voltage_v" in s:
            axes[2].plot(s["time_s"], s["voltage_v"], label=c)
            axes[3].plot(s["time_s"], s["rotor_speed_rad_s"], label=c)
            axes[4].plot(s["time_s"], s["current_a"], label=c)
    for a, title in zip(axes, ("device control (-)", "device output torque (N m)", "DCM voltage (V)",
                               "DCM rotor speed (rad/s)", "DCM current (A)")):
        a.set_title(title, fontsize=10)
        a.set_xlabel("time (s)")
        a.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{task}: assistive device", fontsize=11)
    save(fig, f"device_{task}.png")


def _motor_figure(plt, save, results: dict, signals: dict) -> None:
    """The DC motor sizes in tracking (Figs 6.9 / 6.10)."""
    motors = [c for c in ("DCM-15W", "DCM-30W", "DCM-70W") if ("tracking", c) in results]
    if motors:
        fig, axes = plt.subplots(1, 3, figsize=(13, 3.5))
        for c in motors:
            s = signals[("tracking", c)]
            axes[0].plot(s["time_s"], s["device_control"], label=c)
            axes[1].plot(s["time_s"], s["output_torque_nm"], label=c)
            acts = np.mean([s[k] for k in s if k.startswith("act_")], axis=0)
            axes[2].plot(s["time_s"], 100 * acts, label=c)
        if ("tracking", "IT") in results:
            s = signals[("tracking", "IT")]
            axes[1].plot(s["time_s"], s["device_torque_nm"], "k--", lw=1, label="IT")
        for a, title in zip(axes, ("control (-)", "output torque (N m)", "mean muscle activation (%)")):
            a.set_title(title, fontsize=10)
            a.set_xlabel("time (s)")
            a.grid(alpha=0.3)
        axes[1].legend(fontsize=7)
        fig.suptitle("tracking: DC motor sizes", fontsize=11)
        save(fig, "motors_tracking.png")


def _inertia_figure(plt, save, signals: dict) -> None:
    """What the rotor inertia adds to the output torque (Fig 6.8)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.5))
    for a, task in zip(axes, ("tracking", "predictive")):
        if (task, "DCM-30W") not in signals:
            continue
        s = signals[(task, "DCM-30W")]
        a.plot(s["time_s"], s["output_torque_nm"], label="with J_m")
        a.plot(s["time_s"], s["output_torque_nm"] + s["rotor_inertia_torque_nm"], ":",
               label="J_m = 0, same motion")
        if (task, "DCM-30W J_m=0") in signals:
            s0 = signals[(task, "DCM-30W J_m=0")]
            a.plot(s0["time_s"], s0["output_torque_nm"], "--", label="J_m = 0, re-solved")
        a.set_title(f"{task}: DCM 30 W output torque (N m)", fontsize=10)
        a.set_xlabel("time (s)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    save(fig, "rotor_inertia.png")


# ---------------------------------------------------------------- main
def run(out: Path, *, n_intervals: int = N_INTERVALS, nthread: int | None = None, max_iter: int | None = None,
        force: bool = False, stream=None) -> dict:
    """Solve every case of CASES into ``out``; results.json, results.md and figures.

    Returns ``{"meta", "cases", "rotor_inertia"}`` as written to results.json.  ``out`` must
    not hold an earlier study result unless ``force``.
    """
    from .. import config  # noqa: PLC0415

    stream = stream or sys.stdout
    config.integer("--intervals", n_intervals, minimum=5, maximum=2000)
    config.threads("--threads", nthread)
    if max_iter is not None:
        config.integer("--max-iter", max_iter, minimum=0)
    result = ResultFolder(out, force=force, what="an elbow study")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    options = {"max_iter": max_iter} if max_iter else None
    results: dict[tuple[str, str], dict] = {}
    signals: dict[tuple[str, str], dict] = {}
    t0 = time.perf_counter()
    for task, device, motor, inertia in CASES:
        case = label(device, motor, inertia)
        sub = out / folder(task, case)
        t1 = time.perf_counter()
        s = run_arm(device, motor, task, sub, n_intervals=n_intervals, rotor_inertia=inertia, options=options,
                    nthread=nthread, force=True)
        results[(task, case)] = s
        signals[(task, case)] = read_signals_csv(sub / "signals.csv")
        print(f"{task:10s} {case:14s} {'converged' if s['success'] else 'NOT converged':13s} "
              f"{s['iterations_total']:4d} it {time.perf_counter() - t1:6.1f} s  mean activation "
              f"{s['mean_activation_pct']:6.2f} %  (seed {SEED_MEAN_ACTIVATION.get((task, case), float('nan')):.1f})",
              file=stream, flush=True)
    inertia = inertia_comparison(results, signals)
    meta = {"n_intervals": n_intervals, "wall_total_s": time.perf_counter() - t0, "duration_s": DURATION,
            "start_deg": START_DEG, "end_deg": END_DEG, "tracking_weight": TRACKING_WEIGHT}
    keep = ("success", "status", "termination", "iterations", "wall_s", "attempts", "iterations_total",
            "wall_s_total_solves", "max_defect", "cost", "mean_activation_pct",
            "mean_activation_pct_per_muscle", "peak_activation_pct", "tracking_rms_deg", "tracking_rms_deg_per_joint",
            "peak_device_torque_nm", "peak_output_torque_nm", "mean_abs_device_torque_nm", "peak_voltage_v",
            "peak_current_a", "peak_rotor_speed_rad_s", "peak_rotor_speed_rpm", "rotor_inertia_torque_pct",
            "range_of_motion_deg", "peak_speed_deg_s", "final_speeds_deg_s")
    table = [{"task": t, "case": c, "seed_mean_activation_pct": SEED_MEAN_ACTIVATION.get((t, c)),
              "folder": folder(t, c), **{k: s[k] for k in keep if k in s}} for (t, c), s in results.items()]
    data = {"meta": meta, "cases": table, "rotor_inertia": inertia, "seed_rotor_inertia_pct_below": SEED_INERTIA_PCT,
            "success": all(s["success"] for s in results.values())}
    figures(out, results, signals)
    with result.staging() as staged:  # the summary last: the folder holds a result once it is whole
        write_json(staged / "results.json", data)
        atomic_write_text(staged / "results.md", markdown(results, inertia, meta))
        write_json(staged / "summary.json", {"study": "elbow", "success": data["success"], "meta": meta})
    return data


def report(data: dict) -> str:
    """The study's Markdown tables from results.json's content."""
    results = {(c["task"], c["case"]): c for c in data["cases"]}
    return markdown(results, data["rotor_inertia"], data["meta"])
