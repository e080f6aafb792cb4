"""Chapter 5: walking of a unilateral transtibial amputee with a passive prosthesis.

The right leg is amputated below the knee (mjgait.variants.transtibial_amputation: 15
muscles, 10 DOF, rigid socket, spring-damper "ankle" with end stops); full stride, no
symmetry, 1.25 m/s, 30 intervals (the seed's 31 nodes).  Every amputee cost J_A1-J_A5
(Table S-5 weights) is solved from two starts, the converged solve of lowest J kept (both
reported): an able-bodied symmetric half cycle (J11) mirrored into a full stride and mapped
onto the amputee, and the variant's built-in full-stride start (:data:`STARTS`).  The
able-bodied model walks the same full-stride J_A4 problem, from the same two starts, for the
metabolic comparison, and the
prosthesis's dorsiflexion stiffness is swept (J_A4, warm-started along the sweep).

No amputee gait data is available here: the table reports the asymmetry measures a
clinician reads (stance and step per side, peak vertical GRF per side, prosthetic ankle
excursion, intact-side knee and hip ranges, socket loads), and E against the
able-bodied data for the intact (left) leg only, where a reference is given.

    mjgait study amputee --out results/amputee [--reference DATA.csv] [--cases J_A2,J_A4]
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np

from .. import config
from ..errors import ConfigError
from ..io import ResultFolder, atomic_write_text, write_json
from ..metabolics import SECOND_METABOLICS
from ..model import load_gait
from ..ocp import Solution, solve
from ..stride import Stride
from ..variants import GAIT_VARIANTS, Prosthesis, amputee_variant
from . import lowest_converged, other_starts
from .jobs import WalkingJob, load_guess, predict, read_reference, write_outputs

SPEED = 1.25  # m/s (seed ch. 5)
N_INTERVALS = 30  # full stride, the seed's 31 nodes
CASES = ("J_A1", "J_A2", "J_A3", "J_A4", "J_A5")
SWEEP_STIFFNESS = (300.0, 500.0, 700.0, 900.0)  # N m/rad, dorsiflexion
SEED_TABLE_S4 = {"JT": (0.99, 0.658, 3.52, 0.77), "J_A1": (3.19, 1.75, 2.16, 0.91),
                 "J_A2": (2.97, 1.58, 2.64, 0.89), "J_A3": (3.12, 1.46, 2.96, 0.91),
                 "J_A4": (1.86, 1.27, 3.31, 0.82), "J_A5": (2.83, 1.44, 2.73, 0.85)}
"""Seed Table S-4: E kinematics, E GRF (SD units, against the amputees' data), CoT
(J/m/kg), stride frequency (Hz)."""
BASE_VARIANT = "compliant"


def amputee_model(dorsiflexion_stiffness: float | None = None):
    """The amputee variant, optionally with another prosthesis dorsiflexion stiffness."""
    if dorsiflexion_stiffness is None:
        return load_gait(edits=GAIT_VARIANTS["amputee"])
    return load_gait(edits=amputee_variant(Prosthesis(dorsiflexion_stiffness=float(dorsiflexion_stiffness))))


def run(out: Path, *, cases=CASES, reference: Path | None = None, n_intervals: int = N_INTERVALS,
        speed: float = SPEED, sweep=SWEEP_STIFFNESS, max_iter: int = 2000, nthread: int | None = None,
        force: bool = False, stream=None) -> dict:
    """Every case of ``cases`` into ``out/<case>``, the able-bodied comparison, the
    stiffness sweep; writes amputee.json / .md; returns the data."""
    stream = stream or sys.stdout
    names = [str(c).strip().upper() for c in cases if str(c).strip()]
    unknown = [n for n in names if n not in CASES]
    if unknown or not names:
        raise ConfigError(f"--cases: unknown {', '.join(unknown) or '(none given)'}; known: {', '.join(CASES)}")
    config.integer("--intervals", n_intervals, minimum=8, maximum=config.max_intervals(300))
    config.threads("--threads", nthread)
    sweep = tuple(config.number("sweep stiffness", k, positive=True) for k in sweep)
    if reference is not None:
        config.reference_file("--reference", reference)
    folder = ResultFolder(out, force=force, what="an amputee study")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    def job(name, variant, start):
        return WalkingJob(out=out / name / start, speed=speed, n_intervals=n_intervals, variant=variant, stride="full",
                          guess=half_dir if start == "half_cycle" else None, reference=reference, nthread=nthread,
                          max_iter=max_iter, print_every=0, force=True)

    half_dir = out / "half_cycle"
    if not (half_dir / "solution.npz").exists():
        print(f"able-bodied half cycle, J11 ({(n_intervals + 1) // 2} intervals, built-in guess)", file=stream, flush=True)
        predict(WalkingJob(out=half_dir, speed=speed, n_intervals=max(8, (n_intervals + 1) // 2), variant=BASE_VARIANT,
                           nthread=nthread, max_iter=max_iter, print_every=0, force=True), "J11")
    rows = {"able_bodied": _from_starts(job, "able_bodied", BASE_VARIANT, "J_A4", reference, stream)}
    for name in names:
        rows[name] = _from_starts(job, name, "amputee", name, reference, stream)
        rows[name]["seed"] = SEED_TABLE_S4.get(name)
    base_rate = rows["able_bodied"]["metabolic_rate_w_by_model"]
    for r in rows.values():
        r["metabolic_increase_pct_by_model"] = {n: 100.0 * (w / base_rate[n] - 1.0)
                                                for n, w in r["metabolic_rate_w_by_model"].items()}
        r["metabolic_increase_pct"] = r["metabolic_increase_pct_by_model"][r["metabolics"]]
    data = {"speed_m_s": speed, "n_intervals": n_intervals, "reference": None if reference is None else str(reference),
            "prosthesis": Prosthesis().__dict__, "rows": rows,
            "sweep": _sweep(out, _kept_solution(out, rows, "J_A4"), sweep, speed, n_intervals, max_iter, nthread,
                            reference, stream) if sweep else {}}
    data["success"] = all(r["success"] for r in rows.values()) and all(r["success"] for r in data["sweep"].values())
    _figure(out, [n for n in ("able_bodied", *names)], data)
    with folder.staging() as staged:
        write_json(staged / "amputee.json", data)
        atomic_write_text(staged / "amputee.md", report(data))
        write_json(staged / "summary.json", {"study": "amputee", "success": data["success"]})
    return data


STARTS = ("half_cycle", "built_in")
"""The starts of every solve of the study, the converged one of lowest J kept: the study's
able-bodied J11 half cycle mirrored (started cold), and the variant's built-in full-stride
start (:func:`mjgait.studies.jobs.full_stride_start`: the amputee's library gait; for the
able-bodied model a half cycle of the same cost, mirrored and started warm)."""


def _from_starts(job, name: str, variant: str, cost_name: str, reference, stream) -> dict:
    """``cost_name`` on ``variant`` from each of :data:`STARTS` into ``out/name/<start>``: the
    row of the converged solve of lowest J, with ``start`` (the kept one) and ``starts``
    (every start's J and convergence)."""
    tried, rows = {}, {}
    for start in STARTS:
        print(f"{name} ({variant} model, {cost_name}), from the {start.replace('_', '-')} start", file=stream,
              flush=True)
        _, summ = predict(job(name, variant, start), cost_name, stream=io.StringIO())  # the study prints its own
        tried[start] = {"success": bool(summ["success"]), "J": float(summ["cost"]["total"]),
                        "iterations": int(summ["iterations"]), "stride_frequency_hz": summ["stride_frequency_hz"]}
        rows[start] = _row(summ, reference)
        print(f"    converged {tried[start]['success']}, J {tried[start]['J']:.6f}, "
              f"{tried[start]['iterations']} iterations, {tried[start]['stride_frequency_hz']:.2f} Hz", file=stream,
              flush=True)
    kept = lowest_converged(tried)
    row = rows[kept]
    row.update(start=kept, starts=tried, J=tried[kept]["J"])
    print("   ", _short(row), file=stream, flush=True)
    return row


def _sweep(out: Path, first: Path | None, stiffness, speed, n_intervals, max_iter, nthread, reference,
           stream) -> dict:
    """J_A4 at each dorsiflexion stiffness, each solve started from the previous one
    (the first from ``first``, the default prosthesis's J_A4 solution, where the study has it)."""
    from ..costs import make_cost  # noqa: PLC0415
    from ..weights import resolve_weights  # noqa: PLC0415

    values, _ = resolve_weights("J_A4", "amputee", None)
    cost = make_cost("J_A4", values or None)
    start = Solution.load(first) if first is not None else None
    rows = {}
    for k in sorted(stiffness):
        model = amputee_model(k)
        name = f"sweep_k{k:g}"
        job = WalkingJob(out=out / name, speed=speed, n_intervals=n_intervals, variant="amputee", stride="full",
                         reference=reference, nthread=nthread, max_iter=max_iter, print_every=0, force=True)
        if start is None:  # the able-bodied half cycle, mirrored (as predict's --guess does)
            guess, warm = load_guess(out / "half_cycle", model, n_intervals, full_stride=True), False
        else:
            guess, warm = start.as_guess(with_multipliers=True), True
        prob = job.problem(model, cost, name=f"J_A4, prosthesis {k:g} N m/rad")
        print(f"sweep: dorsiflexion stiffness {k:g} N m/rad", file=stream, flush=True)
        sol = solve(prob, guess, warm=warm, nthread=nthread, print_every=0,
                    options={"max_iter": max_iter}, meta={"problem": prob.name})
        summ = write_outputs(job, sol, model, {"cost_name": "J_A4", "weights": list(values),
                                               "prosthesis_dorsiflexion_stiffness": k},
                             read_reference(reference, model))
        rows[f"{k:g}"] = _row(summ, reference)
        print("   ", _short(rows[f"{k:g}"]), file=stream, flush=True)
        start = sol
    return rows


def _kept_solution(out: Path, rows: dict, name: str) -> Path | None:
    """The solution file of case ``name``'s kept start, None where the study has no such row."""
    return out / name / rows[name]["start"] / "solution.npz" if name in rows else None


def _row(summ: dict, reference) -> dict:
    g = summ["gait"]
    keys = ("stance_pct_r", "stance_pct_l", "single_support_pct_r", "single_support_pct_l", "step_length_m_r",
            "step_length_m_l", "peak_vertical_grf_bw",
            "peak_vertical_grf_bw_l", "ankle_range_deg", "ankle_range_deg_l", "knee_range_deg_l", "hip_range_deg_l",
            "stance_knee_flexion_deg", "stance_knee_flexion_deg_l", "socket_peak_pistoning_n_r",
            "socket_peak_pistoning_bw_r", "socket_peak_moment_nm_r", "metabolic_rate_w", "metabolic_rate_w_by_model",
            "metabolics",
            "cost_of_transport_gross_j_per_m_kg", "cost_of_transport_net_j_per_m_kg")
    row = {"success": summ["success"], "status": summ["status"], "iterations": summ["iterations"],
           "stride_frequency_hz": summ["stride_frequency_hz"], **{k: g.get(k, float("nan")) for k in keys}}
    row["cot_gross"] = row.pop("cost_of_transport_gross_j_per_m_kg")
    row["cot_net"] = row.pop("cost_of_transport_net_j_per_m_kg")
    if reference is not None and "E_kinematics_sd_l" in summ:  # the intact leg against able-bodied data
        row["E_intact_kinematics_sd"] = summ["E_kinematics_sd_l"]
        row["E_intact_grf_sd"] = summ["E_grf_sd_l"]
    return row


def _short(row: dict) -> dict:
    keys = ("success", "cot_gross", "stride_frequency_hz", "stance_pct_r", "stance_pct_l", "socket_peak_pistoning_n_r")
    return {k: round(row[k], 3) if isinstance(row[k], float) else row[k] for k in keys}


def prosthesis_moment(model, q: np.ndarray, v: np.ndarray, side: str = "r") -> np.ndarray:
    """The passive moment (N m, on the foot about the prosthetic ankle, + dorsiflexing) of
    the prosthesis's springs, end stops and damping at ankle angles ``q`` and velocities
    ``v`` (rad, rad/s), evaluated by MuJoCo on ``model`` (an amputee variant)."""
    import mujoco  # noqa: PLC0415

    d = mujoco.MjData(model.mj)
    qa, dof = model.qpos_index(f"ankle_angle_{side}"), model.dof_index(f"ankle_angle_{side}")
    out = np.empty(len(q))
    for i, (qi, vi) in enumerate(zip(q, v, strict=True)):
        d.qpos[:] = model.mj.qpos0
        d.qvel[:] = 0.0
        d.qpos[qa], d.qvel[dof] = qi, vi
        mujoco.mj_forward(model.mj, d)
        out[i] = d.qfrc_actuator[dof] + d.qfrc_passive[dof]
    return out


def _figure(out: Path, names, data) -> None:
    """Joint angles and vertical GRF of both legs over the stride, the prosthesis angle
    and moment and the socket loads, one colour per case (amputee.png)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..costs.socket import socket_column  # noqa: PLC0415

    fig, axes = plt.subplots(3, 3, figsize=(12, 9))
    panels = [("hip_flexion", "hip flexion (deg)"), ("knee_angle", "knee angle (deg)"),
              ("ankle_angle", "ankle angle (deg)")]
    amputee = load_gait(edits=GAIT_VARIANTS["amputee"])
    for i, name in enumerate(names):
        path = _kept_solution(out, data["rows"], name)
        if path is None or not path.exists():
            continue
        colour = f"C{i}"
        model = load_gait(edits=GAIT_VARIANTS["compliant"]) if name == "able_bodied" else amputee
        sol = Solution.load(path)
        stride = Stride.of(sol, model)
        cyc = stride.cycle(model, muscles=False)
        pct = np.asarray(cyc.pct)
        for k, (var, label) in enumerate(panels):
            for side, ls in (("r", "-"), ("l", "--")):
                axes.flat[k].plot(pct, np.degrees(cyc.mean[f"{var}_{side}"]), ls, color=colour,
                                  label=name if side == "r" else None)
            axes.flat[k].set_ylabel(label)
        for side, ax in (("r", axes.flat[3]), ("l", axes.flat[4])):
            ax.plot(pct, np.asarray(cyc.mean[f"grf_vertical_{side}"]) / model.weight, color=colour)
            ax.set_ylabel(f"vertical GRF {'prosthetic (r)' if side == 'r' else 'intact (l)'} (BW)")
        if name != "able_bodied":
            t = stride.time / stride.duration * 100.0
            axes.flat[5].plot(t, -stride.col(socket_column("pistoning")) / model.weight, color=colour)
            axes.flat[6].plot(t, stride.col(socket_column("flexion")), color=colour)
            q, v = stride.col("q:ankle_angle_r"), stride.col("v:ankle_angle_r")
            axes.flat[7].plot(t, np.degrees(q), color=colour)
            axes.flat[8].plot(t, -prosthesis_moment(model, q, v), color=colour)
    axes.flat[5].set_ylabel("socket pistoning force (BW)")
    axes.flat[6].set_ylabel("socket sagittal moment (N·m)")
    axes.flat[7].set_ylabel("prosthetic ankle angle (deg, + dorsiflexion)")
    axes.flat[8].set_ylabel("prosthesis moment (N·m, + plantarflexing)")
    for ax in axes.flat:
        ax.set_xlabel("% stride from right (prosthetic) heel strike")
        ax.grid(alpha=0.3)
    fig.legend(*axes.flat[0].get_legend_handles_labels(), loc="upper center", ncol=len(names), fontsize=8,
               bbox_to_anchor=(0.5, 0.965), frameon=False)
    fig.suptitle("Transtibial amputee (right), passive prosthesis, 1.25 m/s; angles: solid = right (prosthetic), "
                 "dashed = left (intact)")
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(out / "amputee.png", dpi=100)
    plt.close(fig)


def _stance(row: dict) -> str:
    """Stance r / l, with single-limb support in brackets where the row has it."""
    cell = f"{row['stance_pct_r']:.0f} / {row['stance_pct_l']:.0f}"
    single = [row.get(f"single_support_pct_{s}", float("nan")) for s in "rl"]
    return cell if not np.isfinite(single).all() else f"{cell} ({single[0]:.0f} / {single[1]:.0f})"


def _increase(row: dict) -> str:
    """'+12 % (bhargava2004) / +20 % (umberger2003)', or the one model's of a row from before the choice."""
    other = row.get("metabolic_increase_pct_by_model", {}).get(SECOND_METABOLICS)
    first = f"{row['metabolic_increase_pct']:+.0f} %"
    if other is None or row.get("metabolics") == SECOND_METABOLICS:
        return first
    return f"{first} ({row['metabolics']}) / {other:+.0f} % ({SECOND_METABOLICS})"


def _starts(row: dict) -> str:
    """'1.0466 (built-in; half-cycle 1.1948)', or '—' for a row from before the two starts."""
    if "starts" not in row:
        return "—"
    others = other_starts(row["starts"], row["start"]).replace("_", "-")
    return f"{row['J']:.4f} ({row['start'].replace('_', '-')}; {others})"


def report(data: dict) -> str:
    """The study's Markdown tables: the costs beside the seed's Table S-4, the sweep."""
    ref = data.get("reference")
    lines = [f"Chapter 5, transtibial amputee (right) with a passive prosthesis, full stride, {data['n_intervals']} "
             f"intervals, {data['speed_m_s']:g} m/s, each solve from two starts (the able-bodied J11 half cycle "
             "mirrored; the variant's built-in full-stride start), the converged one of lowest J kept.  "
             "Side r = prosthetic, l = intact.  "
             "Metabolic increase against the able-bodied model on the same problem (J_A4), by the default metabolic "
             f"model and by {SECOND_METABOLICS}.", "",
             "| cost | converged | J (kept start; the other) | CoT gross / net (J/m/kg) | metabolic vs able-bodied | stride f (Hz) | stance r / l "
             "(single support) (%) "
             "| step length r / l (m) | peak vGRF r / l (BW) | prosthesis ankle range (deg) | intact knee / hip range "
             "(deg) | socket peak force (BW) / moment (N·m) |" + (" E intact leg kin / GRF (SD) |" if ref else "")
             + " seed: E kin, E GRF, CoT (muscles only: cf. net), f |",
             "|" + "---|" * (13 + (1 if ref else 0))]
    for name, r in data["rows"].items():
        seed = ", ".join(f"{v:.2f}" for v in r["seed"]) if r.get("seed") else "—"
        e = f" {r['E_intact_kinematics_sd']:.2f} / {r['E_intact_grf_sd']:.2f} |" if ref and "E_intact_kinematics_sd" in r \
            else (" — |" if ref else "")
        lines.append(
            f"| {name} | {'yes' if r['success'] else 'NO'} | {_starts(r)} | {r['cot_gross']:.2f} / {r['cot_net']:.2f} | "
            f"{_increase(r)} | {r['stride_frequency_hz']:.2f} | {_stance(r)} | {r['step_length_m_r']:.2f} / {r['step_length_m_l']:.2f} | "
            f"{r['peak_vertical_grf_bw']:.2f} / {r['peak_vertical_grf_bw_l']:.2f} | "
            + ("—" if name == "able_bodied" else f"{r['ankle_range_deg']:.0f}")
            + f" | {r['knee_range_deg_l']:.0f} / {r['hip_range_deg_l']:.0f} | "
            + ("—" if name == "able_bodied" else f"{r['socket_peak_pistoning_bw_r']:.2f} / {r['socket_peak_moment_nm_r']:.0f}")
            + f" |{e} {seed} |")
    if data.get("sweep"):
        lines += ["", "Prosthesis dorsiflexion stiffness sweep (J_A4, plantarflexion 100 N·m/rad, each solve from the "
                  "previous):", "",
                  "| k dorsiflexion (N·m/rad) | converged | CoT gross (J/m/kg) | metabolic rate (W) | stance r / l (%) "
                  "| prosthesis ankle range (deg) | socket peak force (BW) / moment (N·m) |",
                  "|---|---|---|---|---|---|---|"]
        for k, r in data["sweep"].items():
            lines.append(f"| {k} | {'yes' if r['success'] else 'NO'} | {r['cot_gross']:.2f} | "
                         f"{r['metabolic_rate_w']:.0f} | {r['stance_pct_r']:.0f} / {r['stance_pct_l']:.0f} | "
                         f"{r['ankle_range_deg']:.0f} | {r['socket_peak_pistoning_bw_r']:.2f} / "
                         f"{r['socket_peak_moment_nm_r']:.0f} |")
    return "\n".join(lines) + "\n"
