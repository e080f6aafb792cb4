"""Why the default gait's ankle lands dorsiflexed and pushes off little (issue 30): the
default prediction (J11, its identified weights, 25 intervals, 1.3 m/s) re-solved with one
modelling change at a time — the MTP joint's stiffness, the heel's contact spheres, the calf
and shin tendons' slack lengths, the joints' viscous damping, the fibres' damping — each
solved from the library gait and from scratch (the lower converged J kept) and scored on the
ankle's landmarks beside the data's.
Writes ablation.json and ablation.md; with --docs, the table into that Markdown file.
Each edit applies on top of the model as built now: the table in docs/realism.md was measured
on model revision 1, whose last two rows together are revision 2 (mjgait.variants.MODEL_REVISION);
the heel's row, measured again on revision 2 at 1.5, 1.55 and 2.5 cm, led to revision 3 (the
heel spheres at the heel marker, 1.55 cm back), so on revision 3 ``heel_back`` moves them
beyond it.

    python scripts/ankle_ablation.py --reference ../shared/data/falisse2019_subject1_gait_cycle.csv \
        --out results/ankle_ablation [--only NAME,NAME] [--docs docs/realism.md]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np

from mjgait.io import environment
from mjgait.ocp import Solution
from mjgait.reference import read_gait_csv
from mjgait.studies import lowest_converged, other_starts, write_report
from mjgait.studies.jobs import WalkingJob, predict


def _named(name: str, edit):
    edit.__name__ = name
    return edit


def _first(value, x: float):
    """``value`` (a scalar or MuJoCo's polynomial coefficients) with its first term ``x``."""
    if np.ndim(value) == 0:
        return x
    arr = np.array(value, dtype=float)
    arr.flat[0] = x
    return arr


def mtp_stiffness(k: float):
    def edit(spec: mujoco.MjSpec) -> None:
        for side in ("r", "l"):
            j = spec.joint(f"mtp_angle_{side}")
            j.stiffness = _first(j.stiffness, k)
    return _named(f"mtp_stiffness_{k:g}", edit)


def heel_back(dx: float):
    """Move both heel spheres of each foot ``dx`` m backwards (a longer heel lever)."""
    def edit(spec: mujoco.MjSpec) -> None:
        for side in ("r", "l"):
            for g in spec.body(f"calcn_{side}").geoms:
                if g.name.startswith("heel_"):
                    g.pos = [g.pos[0] - dx, g.pos[1], g.pos[2]]
    return _named(f"heel_back_{dx:g}", edit)


def slack_scale(groups: tuple[str, ...], factor: float):
    """Tendon slack lengths of ``groups`` (compliant muscles: gainprm[3]) times ``factor``."""
    from mjgait.muscles import MARKER

    def edit(spec: mujoco.MjSpec) -> None:
        for act in spec.actuators:
            if act.name.rsplit("_", 1)[0] in groups and act.dynprm[9] == MARKER:
                prm = np.array(act.gainprm, dtype=float)
                prm[3] *= factor
                act.gainprm = prm
    return _named(f"slack_{'_'.join(groups)}_{factor:g}", edit)


def joint_damping(b: float):
    def edit(spec: mujoco.MjSpec) -> None:
        for j in spec.joints:
            if j.type == mujoco.mjtJoint.mjJNT_HINGE and not j.name.startswith("pelvis"):
                j.damping = _first(j.damping, b)
    return _named(f"joint_damping_{b:g}", edit)


def fibre_damping(beta: float):
    from mjgait.muscles import MARKER

    def edit(spec: mujoco.MjSpec) -> None:
        for act in spec.actuators:
            if act.dynprm[9] == MARKER:
                prm = np.array(act.gainprm, dtype=float)
                prm[6] = beta
                act.gainprm = prm
    return _named(f"fibre_damping_{beta:g}", edit)


def knee_limit(damping: float | None = None, extension_deg: float | None = None):
    """The knee's passive extension limit (``mjgait.limits``, actuators ``limit_knee_angle_<s>``):
    its damping beyond the limits (N m s/rad; the model's 15) and/or the angle where the
    extension spring starts (deg of flexion, + hyperextension; the model's -2)."""
    def edit(spec: mujoco.MjSpec) -> None:
        for side in ("r", "l"):
            act = spec.actuator(f"limit_knee_angle_{side}")
            prm = np.array(act.gainprm, dtype=float)
            if damping is not None:
                prm[5] = damping
            if extension_deg is not None:
                prm[2] = np.radians(extension_deg)
            act.gainprm = prm
    return _named(f"knee_limit_{damping}_{extension_deg}", edit)


STARTS = ("library", "pattern")
"""Each model is solved from the library gait (warm) and from scratch; the lower converged J is kept."""
CONFIGS = {
    "default model": (),
    "MTP stiffness 30 -> 100 N m/rad": (mtp_stiffness(100.0),),
    "heel spheres 2.5 cm further back": (heel_back(0.025),),
    "SOL, GAS slack lengths -3 %": (slack_scale(("sol", "gas"), 0.97),),
    "DOR (tibialis anterior) slack length +3 %": (slack_scale(("dor",), 1.03),),
    "joint damping 0.5 -> 0.1 N m s/rad": (joint_damping(0.1),),
    "fibre damping 0.1 -> 0.05": (fibre_damping(0.05),),
    "both dampers down (0.1 N m s/rad and 0.05)": (joint_damping(0.1), fibre_damping(0.05)),
    "both dampers down and SOL/GAS slack -3 %": (joint_damping(0.1), fibre_damping(0.05),
                                                slack_scale(("sol", "gas"), 0.97)),
    # the knee's terminal-swing brake (issue 30): the damped extension limit absorbs ~5 J a step
    "knee limit undamped (15 -> 0 N m s/rad)": (knee_limit(damping=0.0),),
    "knee limit undamped and its extension stop at 0 deg (was 2 deg flexion)": (knee_limit(damping=0.0, extension_deg=0.0),),
}


def _at(cycle, name: str, pct: float) -> float:
    return float(np.degrees(np.interp(pct, cycle.pct, cycle.mean[name])))


def landmarks(out: Path, summary: dict, body_weight_n: float) -> dict:
    cycle = read_gait_csv(out / "gait_cycle.csv", body_weight_n=body_weight_n)
    g = summary["gait"]
    sol = Solution.load(out / "solution.npz")
    mtp = float(np.degrees(np.max(np.abs(sol.samples[:, list(sol.columns).index("q:mtp_angle_r")]))))
    return {"success": summary["success"], "J": summary["cost"]["total"],
            "ankle_heel_strike_deg": _at(cycle, "ankle_angle_r", 0.0), "ankle_10pct_deg": _at(cycle, "ankle_angle_r", 10.0),
            "peak_plantarflexion_deg": g["peak_plantarflexion_deg"], "ankle_swing_deg": _at(cycle, "ankle_angle_r", 85.0),
            "grf_valley_bw": g["vertical_grf_valley_bw"], "peak_mtp_deg": mtp,
            "cot_gross": g["cost_of_transport_gross_j_per_m_kg"],
            "E_kinematics_sd": summary.get("E_kinematics_sd"), "E_grf_sd": summary.get("E_grf_sd"),
            "fibre_damper_w": summary["energy_budget_w"]["fibre_damper_w"],
            "joint_damping_w": summary["energy_budget_w"]["joint_damping_w"],
            "joint_limit_damper_w": summary["energy_budget_w"]["joint_limit_damper_w"],
            "knee_heel_strike_deg": g["heel_strike_knee_flexion_deg"], "loading_knee_deg": g["loading_knee_flexion_deg"]}


def data_landmarks(reference: Path) -> dict:
    cycle = read_gait_csv(reference, body_weight_n=1.0)
    return {"ankle_heel_strike_deg": _at(cycle, "ankle_angle_r", 0.0), "ankle_10pct_deg": _at(cycle, "ankle_angle_r", 10.0),
            "peak_plantarflexion_deg": float(-np.degrees(np.min(cycle.mean["ankle_angle_r"]))),
            "ankle_swing_deg": _at(cycle, "ankle_angle_r", 85.0), "knee_heel_strike_deg": -_at(cycle, "knee_angle_r", 0.0),
            "loading_knee_deg": float(-np.degrees(np.min(cycle.mean["knee_angle_r"][cycle.pct <= 25.0])))}


def _other(row: dict) -> str:
    return f"{row['start']} ({other_starts(row['starts'], row['start'])})" if "starts" in row else "—"


def markdown(data: dict) -> str:
    d = data["data"]
    lines = ["Ankle and foot ablation (`python scripts/ankle_ablation.py`): the default prediction (J11, identified "
             "weights, 25 intervals, 1.3 m/s) re-solved with one change each, from the library gait and from scratch "
             "(`--start pattern`), the lower converged J kept; right leg, angles + dorsiflexion, from heel strike.",
             "",
             "| model | converged | J | knee at heel strike / loading (° flexion) | ankle at heel strike (°) | at 10 % (°) "
             "| push-off plantarflexion (°) | swing, 85 % (°) | vGRF valley (BW) | peak MTP (°) | gross CoT "
             "| E kin / GRF (SD) | dampers fibre / joint / joint limits (W) | kept start (the other's J) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
             f"| data | — | — | {d['knee_heel_strike_deg']:.1f} / {d['loading_knee_deg']:.1f} "
             f"| {d['ankle_heel_strike_deg']:.1f} | {d['ankle_10pct_deg']:.1f} | "
             f"{d['peak_plantarflexion_deg']:.1f} | {d['ankle_swing_deg']:.1f} | 0.68 | — | 3.4 ± 0.4 | — | — | — |"]
    for name, r in data["rows"].items():
        lines.append(f"| {name} | {'yes' if r['success'] else '**no**'} | {r['J']:.4f} | "
                     f"{r['knee_heel_strike_deg']:.1f} / {r['loading_knee_deg']:.1f} | "
                     f"{r['ankle_heel_strike_deg']:.1f} | "
                     f"{r['ankle_10pct_deg']:.1f} | {r['peak_plantarflexion_deg']:.1f} | {r['ankle_swing_deg']:.1f} | "
                     f"{r['grf_valley_bw']:.2f} | {r['peak_mtp_deg']:.0f} | {r['cot_gross']:.2f} | "
                     f"{r['E_kinematics_sd']:.2f} / {r['E_grf_sd']:.2f} | {r['fibre_damper_w']:.0f} / "
                     f"{r['joint_damping_w']:.0f} / {r['joint_limit_damper_w']:.0f} | {_other(r)} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--only", default=None, help="comma-separated configuration names (default: all)")
    ap.add_argument("--starts", default=",".join(STARTS), help="starts to solve each model from (default: both)")
    ap.add_argument("--docs", type=Path, default=None)
    args = ap.parse_args(argv)
    starts = [x.strip() for x in args.starts.split(",") if x.strip()]
    if not starts or set(starts) - set(STARTS):
        ap.error(f"--starts: choose from {', '.join(STARTS)}")
    names = list(CONFIGS) if args.only is None else [n.strip() for n in args.only.split(",")]
    unknown = [n for n in names if n not in CONFIGS]
    if unknown:
        ap.error(f"unknown configurations {unknown}; known: {list(CONFIGS)}")
    rows = {}
    for i, name in enumerate(names):
        tried = {}
        for start in starts:
            out = args.out / f"config{i}" / start
            job = WalkingJob(out=out, reference=args.reference, print_every=0, force=True, edits=CONFIGS[name],
                             start=start)
            print(f"{name}, from the {start} start", flush=True)
            _, summary = predict(job, "J11")
            tried[start] = landmarks(out, summary, job.model().weight)
            print(f"   {tried[start]}", flush=True)
        kept = lowest_converged(tried)
        rows[name] = {**tried[kept], "start": kept,
                      "starts": {k: {"success": r["success"], "J": r["J"]} for k, r in tried.items()}}
    data = {"rows": rows, "data": data_landmarks(args.reference), "environment": environment()}
    write_report(args.out, "ablation", data, markdown(data), args.docs, "ankle-ablation")
    return 0 if all(r["success"] for r in rows.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
