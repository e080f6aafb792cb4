"""Compare the MJCF models' muscle geometry with the OpenSim reference models.

For every muscle and every joint it crosses: RMS difference of MTU length and moment
arm over the joint's sweep (other coordinates at zero).  For the default walking model's
elastic-tendon muscles also: tendon force at static equilibrium over each sweep at zero
(0.01) and full activation, against OpenSim's Millard2012EquilibriumMuscle of the
reference model, and the normalised fibre length along the measured mean gait (the shared
data, with ``--data``).  Needs the ``opensim`` package (``pip install -e ".[dev]"``) and the
reference ``.osim`` files.

    python scripts/validate_model.py [--reference-dir DIR] [--data CSV] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from mjgait.model import load_gait, load_model
from mjgait.reference import read_gait_csv
from mjgait.validation import (
    GAIT_NEUTRAL,
    GAIT_OPENSIM_MUSCLES,
    GAIT_SWEEPS,
    compare_fibre_lengths_over_cycle,
    compare_forces_with_opensim,
    compare_with_opensim,
)
from mjgait.variants import DEFAULT_GAIT_VARIANT, GAIT_VARIANTS

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_REFERENCE = ROOT.parent / "shared" / "reference" / "opensim"
DEFAULT_DATA = ROOT.parent / "shared" / "data" / "falisse2019_subject1_gait_cycle.csv"
FORCE_GOAL_F0 = 0.05  # elastic-tendon force within 5 % of F0 of OpenSim's

GOAL_RMS_M = 0.01


def cases(reference: Path):
    """(label, model, osim file, muscle map, sweeps, neutral) for each validated model."""
    yield ("gait2d", load_gait(), reference / "gait10dof18musc_subject01.osim",
           GAIT_OPENSIM_MUSCLES, GAIT_SWEEPS, GAIT_NEUTRAL)
    try:
        from mjgait.validation import ARM_NEUTRAL, ARM_OPENSIM_MUSCLES, ARM_SWEEPS
    except ImportError:
        return
    yield ("arm26", load_model("arm26"), reference / "arm26.osim",
           ARM_OPENSIM_MUSCLES, ARM_SWEEPS, ARM_NEUTRAL)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reference-dir", type=Path, default=DEFAULT_REFERENCE,
                   help=f"folder with the reference .osim files (default {DEFAULT_REFERENCE})")
    p.add_argument("--data", type=Path, default=DEFAULT_DATA, help="gait-cycle CSV for the fibre lengths")
    p.add_argument("--json", type=Path, help="write {model: {muscle: {joint: rms_m}}, max_rms_m} here")
    args = p.parse_args(argv)

    report: dict = {}
    length_report: dict = {}
    worst = 0.0
    print(f"{'model':7s} {'muscle':7s} {'joint':15s} {'arm RMS mm':>10s} {'max |d arm| mm':>14s} {'length RMS mm':>13s}")
    for label, model, osim_file, muscles, sweeps, neutral in cases(args.reference_dir):
        rows = compare_with_opensim(model, osim_file, muscles, sweeps, neutral)
        report[label] = {}
        length_report[label] = {}
        for r in rows:
            report[label].setdefault(r.muscle, {})[r.joint] = r.arm_rms
            length_report[label].setdefault(r.muscle, {})[r.joint] = r.length_rms
            worst = max(worst, r.arm_rms)
            dmax = float(abs(r.arm_mj - r.arm_os).max())
            flag = "" if r.arm_rms <= GOAL_RMS_M else "  > goal"
            print(f"{label:7s} {r.muscle:7s} {r.joint:15s} {r.arm_rms * 1e3:10.2f} {dmax * 1e3:14.2f} "
                  f"{r.length_rms * 1e3:13.2f}{flag}")
    report["max_rms_m"] = worst
    print(f"max moment-arm RMS: {worst * 1e3:.2f} mm (goal <= {GOAL_RMS_M * 1e3:.0f} mm)")
    report["elastic_tendon"] = elastic_tendon_tables(args.reference_dir / "gait10dof18musc_subject01.osim",
                                                     args.data)
    if args.json:
        out = dict(report)
        out["length_rms_m"] = length_report
        args.json.write_text(json.dumps(out, indent=2))
        print(f"wrote {args.json}")
    return 0


def elastic_tendon_tables(osim_file: Path, data: Path) -> dict:
    """Force and fibre-length agreement of the default model's muscles with OpenSim's."""
    model = load_gait(edits=GAIT_VARIANTS[DEFAULT_GAIT_VARIANT])
    out: dict = {"force_max_error_f0": {}, "fibre_length": {}}
    print(f"\n{DEFAULT_GAIT_VARIANT} model: tendon force at static equilibrium vs OpenSim Millard, "
          "largest |difference| over the sweep (% F0)")
    print(f"{'muscle':7s} {'joint':15s} {'a = 0.01':>9s} {'a = 1':>9s}")
    rows = compare_forces_with_opensim(model, osim_file, GAIT_OPENSIM_MUSCLES, GAIT_SWEEPS, GAIT_NEUTRAL)
    table: dict = {}
    for r in rows:
        table.setdefault((r.muscle, r.joint), {})[r.activation] = r.max_error_f0
    for (muscle, joint), errs in table.items():
        out["force_max_error_f0"].setdefault(muscle, {})[joint] = {str(a): e for a, e in errs.items()}
        flag = "" if max(errs.values()) <= FORCE_GOAL_F0 else "  > 5 % F0"
        print(f"{muscle:7s} {joint:15s} {100 * errs.get(0.01, np.nan):9.2f} {100 * errs.get(1.0, np.nan):9.2f}{flag}")
    if data.is_file():
        cycle = read_gait_csv(data)
        angles = {k: np.asarray(cycle.mean[k]) for k in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")}
        print("\nnormalised fibre length over the measured mean gait (a = 0.01): range ours / OpenSim, max |diff|")
        for a in (0.01, 1.0):
            lengths = compare_fibre_lengths_over_cycle(model, osim_file, GAIT_OPENSIM_MUSCLES, angles, activation=a,
                                                       neutral=GAIT_NEUTRAL)
            for m, v in lengths.items():
                diff = float(np.max(np.abs(v[:, 0] - v[:, 1])))
                out["fibre_length"].setdefault(m, {})[str(a)] = {
                    "ours": [float(v[:, 0].min()), float(v[:, 0].max())],
                    "opensim": [float(v[:, 1].min()), float(v[:, 1].max())], "max_abs_diff": diff}
                if a == 0.01:
                    print(f"{m:7s} {v[:, 0].min():.3f}-{v[:, 0].max():.3f} / {v[:, 1].min():.3f}-{v[:, 1].max():.3f}"
                          f"  {diff:.3f}")
    else:
        print(f"(no {data}: fibre lengths over the gait skipped)")
    return out


if __name__ == "__main__":
    sys.exit(main())
