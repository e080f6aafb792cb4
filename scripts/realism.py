"""Judge predicted gaits as a biomechanist would: landmarks against measured gait.

For each model variant and mesh, solves `mjgait predict` (J11, 1.3 m/s, the built-in
guess; the variant's default weights, or the seed's for an entry written ``VARIANT:seed``)
and reports the right leg's landmarks beside the data's: knee flexion at heel
strike, loading-response knee peak, swing knee peak, hip range and peak extension,
push-off plantarflexion, the vertical GRF's two peaks and valley, stance %, stride
frequency and cost of transport, gross and net of a 1.2 W/kg basal rate (humans at their
preferred speed: 0.92 +- 0.04 Hz; 3.4 +- 0.4 J/m/kg gross and 2.4 +- 0.4 net, Das Gupta et
al. 2019; the seed's CoT, Eq. 3.5, is the muscles' energy alone: set it beside the net),
E against the data, and how far apart the meshes' answers
are (RMS over the stride per joint angle), and which of the targets below each
default-weights solve meets.  Writes realism.json and realism.md.

    python scripts/realism.py --reference ../shared/data/falisse2019_subject1_gait_cycle.csv \
        --out results/realism [--variants compliant,compliant:seed] [--intervals 25,50] [--docs docs/realism.md]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mjgait import config
from mjgait.io import environment
from mjgait.measures import gait_measures
from mjgait.metrics import cycle_rms_deg
from mjgait.model import load_gait
from mjgait.reference import read_gait_csv
from mjgait.studies import write_report
from mjgait.studies.jobs import WalkingJob, predict
from mjgait.variants import GAIT_VARIANTS

HUMAN_STRIDE_FREQUENCY_HZ = (0.92, 0.04)
HUMAN_COT_J_PER_M_KG = (3.4, 0.4)  # gross, young adults (Das Gupta, Bobbert & Kistemaker 2019)
HUMAN_NET_COT_J_PER_M_KG = (2.4, 0.4)  # net of resting rate, same review
LANDMARKS = (  # (key in gait_measures, label, unit)
    ("heel_strike_knee_flexion_deg", "knee flexion at heel strike", "deg"),
    ("loading_knee_flexion_deg", "loading-response knee flexion (0-25 %)", "deg"),
    ("swing_knee_flexion_deg", "peak swing knee flexion", "deg"),
    ("hip_range_deg", "hip flexion range", "deg"),
    ("peak_hip_extension_deg", "peak hip extension", "deg"),
    ("heel_strike_ankle_deg", "ankle at heel strike (+ dorsiflexion)", "deg"),
    ("peak_plantarflexion_deg", "peak plantarflexion (push-off)", "deg"),
    ("vertical_grf_peaks_bw", "vertical GRF peaks", "BW"),
    ("vertical_grf_valley_bw", "vertical GRF mid-stance valley", "BW"),
    ("stance_pct_r", "stance", "% stride"),
    ("stride_frequency_hz", "stride frequency", "Hz"),
)
ANGLES = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
# Targets for the default model and weights (issue 18): (label, key, test on (value, data value))
WITHIN_DEG = 5.0
TARGETS = (
    ("E kinematics <= 1.0 SD (group)", "E_kinematics_sd", lambda v, d: v <= 1.0),
    ("E GRF <= 1.0 SD (group)", "E_grf_sd", lambda v, d: v <= 1.0),
    *((f"{label} within {WITHIN_DEG:g} deg of the data", key, lambda v, d: abs(v - d) <= WITHIN_DEG)
      for key, label, _ in LANDMARKS if key in ("heel_strike_knee_flexion_deg", "loading_knee_flexion_deg",
                                                 "swing_knee_flexion_deg", "hip_range_deg")),
    *((f"{label} within {WITHIN_DEG:g} deg of the data", key, lambda v, d: abs(v - d) <= WITHIN_DEG)
      for key, label, _ in LANDMARKS if key in ("heel_strike_ankle_deg", "peak_plantarflexion_deg")),
    ("vertical GRF mid-stance valley within 0.1 BW of the data", "vertical_grf_valley_bw",
     lambda v, d: abs(v - d) <= 0.1),
    ("gross cost of transport 3.0-3.8 J/m/kg", "cot_gross", lambda v, d: 3.0 <= v <= 3.8),
    ("stride frequency 0.85-0.98 Hz", "stride_frequency_hz", lambda v, d: 0.85 <= v <= 0.98),
)


def _entry(spec: str) -> tuple[str, str | None]:
    """'compliant' -> (compliant, default weights); 'compliant:seed' -> (compliant, 'seed')."""
    variant, _, weights = spec.partition(":")
    config.choice("--variants", variant, tuple(GAIT_VARIANTS))
    if weights not in ("", "seed"):
        raise SystemExit(f"--variants: {spec!r}: after ':' only 'seed' is understood")
    return variant, weights or None


def targets(report: dict) -> dict:
    """name -> {target label: (value, met)} for every solve with its variant's default weights."""
    out = {}
    for name, res in report["results"].items():
        if res.get("weights") == "seed":
            continue
        row, data = report["rows"][name], report["rows"]["data"]
        out[name] = {}
        for label, key, test in TARGETS:
            v = res[key] if key in res else row[key]
            out[name][label] = (v, bool(test(v, data.get(key))))
    return out


def _fmt(v) -> str:
    if isinstance(v, list):
        return " / ".join(f"{x:.2f}" for x in v)
    return "—" if v is None else f"{v:.3g}" if abs(v) < 10 else f"{v:.1f}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reference", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--variants", default="compliant,compliant:seed",
                   help="comma-separated VARIANT or VARIANT:seed (the seed's weights)")
    p.add_argument("--intervals", default="25,50")
    p.add_argument("--docs", type=Path, default=None, help="Markdown file whose 'realism' section is replaced")
    p.add_argument("--reuse", action="store_true", help="read the solves already in --out instead of solving again")
    args = p.parse_args(argv)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    entries = {v: _entry(v) for v in variants}
    meshes = [config.integer("--intervals", int(n), minimum=4) for n in args.intervals.split(",")]
    config.reference_file("--reference", args.reference)
    model = load_gait()
    data = read_gait_csv(args.reference, body_weight_n=model.weight).with_left_from_right()
    rows = {"data": gait_measures(data, 1.0 / HUMAN_STRIDE_FREQUENCY_HZ[0])}
    rows["data"]["stride_frequency_hz"] = None  # not in the data file; the human reference is below
    cycles, results = {}, {}
    for variant in variants:
        for n in meshes:
            name = f"{variant} {n}"
            model_variant, weights = entries[variant]
            job = WalkingJob(out=args.out / f"{variant.replace(':', '_')}_{n}", n_intervals=n, variant=model_variant,
                             reference=args.reference, print_every=0, force=True)
            if args.reuse and (job.out / "summary.json").is_file():
                summ = json.loads((job.out / "summary.json").read_text())
            else:
                print(f"{name}: predicting", flush=True)
                _, summ = predict(job, "J11", weights)
            rows[name] = summ["gait"]
            results[name] = {"success": summ["success"], "iterations": summ["iterations"],
                             "wall_total_s": summ["wall_total_s"], "J": summ["cost"]["total"],
                             "E_kinematics_sd": summ["E_kinematics_sd"], "E_grf_sd": summ["E_grf_sd"],
                             "cot_gross": summ["gait"]["cost_of_transport_gross_j_per_m_kg"],
                             "cot_net": summ["gait"]["cost_of_transport_net_j_per_m_kg"],
                             "metabolics": summ["gait"].get("metabolics", "umberger2003"),
                             "cot_gross_by_model": summ["gait"].get("cost_of_transport_gross_j_per_m_kg_by_model"),
                             "weights": weights or "default", "weights_source": summ["weights_source"],
                             "J11_weights": summ["weights"]}
            cycles[name] = read_gait_csv(job.out / "gait_cycle.csv", body_weight_n=model.weight)
            print(f"  {json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in results[name].items()})}")
    mesh_rms = {}
    for variant in variants:
        for a, b in zip(meshes, meshes[1:]):
            mesh_rms[f"{variant} {a} vs {b}"] = cycle_rms_deg(cycles[f"{variant} {a}"], cycles[f"{variant} {b}"], ANGLES)
    report = {"rows": rows, "results": results, "mesh_rms_deg": mesh_rms, "reference": str(args.reference),
              "human": {"stride_frequency_hz": HUMAN_STRIDE_FREQUENCY_HZ, "cot_gross_j_per_m_kg": HUMAN_COT_J_PER_M_KG,
                        "cot_net_j_per_m_kg": HUMAN_NET_COT_J_PER_M_KG},
              "environment": environment()}
    report["targets"] = targets(report)
    write_report(args.out, "realism", report, markdown(report), args.docs)
    return 0 if all(r["success"] for r in results.values()) else 1


def markdown(report: dict) -> str:
    names = [n for n in report["rows"] if n != "data"]
    head = "| landmark (right leg, from heel strike) | data | " + " | ".join(names) + " |"
    lines = [head, "|" + "---|" * (len(names) + 2)]
    for key, label, unit in LANDMARKS:
        cells = [_fmt(report["rows"][n].get(key)) for n in ["data"] + names]
        lines.append(f"| {label} ({unit}) | " + " | ".join(cells) + " |")
    f, fs = report["human"]["stride_frequency_hz"]
    c, cs = report["human"]["cot_gross_j_per_m_kg"]
    lines[-1] = lines[-1].replace("| — |", f"| {f} ± {fs} (humans) |", 1)
    model = "/".join(sorted({report["results"][n].get("metabolics", "umberger2003") for n in names}))
    lines.append(f"| gross cost of transport, {model} (J/m/kg) | {c} ± {cs} (humans) | "
                 + " | ".join(_fmt(report["results"][n]["cot_gross"]) for n in names) + " |")
    c, cs = report["human"]["cot_net_j_per_m_kg"]
    lines.append(f"| net cost of transport, muscles only (J/m/kg) | {c} ± {cs} (humans) | "
                 + " | ".join(_fmt(report["results"][n]["cot_net"]) for n in names) + " |")
    lines.append("| E kinematics / GRF (group SD) | — | "
                 + " | ".join(f"{report['results'][n]['E_kinematics_sd']:.2f} / {report['results'][n]['E_grf_sd']:.2f}"
                              for n in names) + " |")
    lines.append("| J11, converged, wall time | — | "
                 + " | ".join(f"{report['results'][n]['J']:.4f}, {'yes' if report['results'][n]['success'] else 'NO'}, "
                              f"{report['results'][n]['wall_total_s']:.0f} s" for n in names) + " |")
    lines += ["", "Distance between the meshes' answers (RMS over the stride, deg):", "",
              "| pair | hip | knee | ankle |", "|---|---|---|---|"]
    for pair, rms in report["mesh_rms_deg"].items():
        lines.append(f"| {pair} | " + " | ".join(f"{rms[k]:.2f}" for k in ANGLES) + " |")
    if report.get("targets"):
        tnames = list(report["targets"])
        lines += ["", "Targets (issue 18) for the default weights:", "",
                  "| target | " + " | ".join(tnames) + " |", "|" + "---|" * (len(tnames) + 1)]
        for label, _, _ in TARGETS:
            cells = []
            for n in tnames:
                v, met = report["targets"][n][label]
                cells.append(f"{_fmt(v)} {'met' if met else '**missed**'}")
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    env = report["environment"]
    by_entry = {n.rsplit(" ", 1)[0]: r for n, r in report["results"].items()}  # one per variant entry
    sources = "; ".join(f"{entry}: {r['weights_source']} {[round(w, 1) for w in r['J11_weights']]}"
                        for entry, r in by_entry.items())
    lines += ["", f"J11 at 1.3 m/s without --guess (from the start library, `mjgait.starts`); weights — {sources}; data: "
              f"{Path(report['reference']).name}; mujoco {env.get('mujoco')}, numpy {env.get('numpy')}. "
              "Written by `scripts/realism.py`."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
