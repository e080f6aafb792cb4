"""Write an identified-weights file from an identification run, finished or still running.

A finished `mjgait bilevel experimental` run writes `weights.json` itself.  This script
also exports a run that is still in progress (its best successful evaluation so far,
marked ``"converged": false``), checked against a solve with those weights:

    mjgait predict --weights W1,W2,W3,W4 --reference CSV --out check
    python scripts/export_weights.py RUN_DIR --check check --out mjgait/data/weights/j11_compliant.json \
        --command "mjgait bilevel experimental --reference ... --out RUN_DIR"

``--command`` is the command that produced the run (recorded in the file).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mjgait.errors import MjgaitError
from mjgait.studies.identify import run_weights
from mjgait.weights import write_weights_file


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="the identification run's folder")
    p.add_argument("--check", type=Path, required=True, help="folder of a predict solve with the run's weights")
    p.add_argument("--out", type=Path, required=True, help="the weights file to write")
    p.add_argument("--command", required=True, help="the command that produced the run")
    p.add_argument("--evaluation", default=None, metavar="GEN:INDEX",
                   help="export this evaluation instead of the best (evaluations.csv's generation and index)")
    p.add_argument("--selection", default=None, help="why that evaluation (recorded in the file)")
    args = p.parse_args(argv)
    try:
        check = json.loads((args.check / "summary.json").read_text())
        if not check.get("success"):
            raise MjgaitError(f"the check solve in {args.check} did not converge")
        evaluation = None
        if args.evaluation is not None:
            gen, _, index = args.evaluation.partition(":")
            evaluation = (int(gen), int(index))
        record = run_weights(args.run, check, args.command, evaluation, args.selection)
        write_weights_file(args.out, record)
    except (OSError, ValueError, MjgaitError) as exc:
        print(f"export_weights: {exc}", file=sys.stderr)
        return 2
    ident = record["identification"]
    print(f"wrote {args.out}: {record['cost']} on {record['model_variant']}, weights {record['weights']}, "
          f"{'converged' if ident['converged'] else 'NOT converged'} ({ident['status']}), "
          f"E {record['E_kinematics_sd']:.3g} / {record['E_grf_sd']:.3g} (group SD)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
