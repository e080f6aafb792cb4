"""How far J11's optimum moves when one weight changes (issue 29): is a flat identification
error the lower level's stopping rule, or the gait's own insensitivity to the weights?

From a base gait at the default weights (the library gait on ``--intervals``, solved without
IPOPT's acceptable-level stop), each weight is scaled alone and re-solved warm twice: with the
solver's default options and without the acceptable stop (tol 1e-8, up to 200 iterations).
Prints and writes (JSON) the iterations, J and how far the gait moved (RMS over the cycle's
joint angles) for each.

    python scripts/weight_sensitivity.py [--intervals 15] [--fd-step 1e-6] [--out results/weight_sensitivity.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from mjgait.costs import make_cost
from mjgait.io import environment
from mjgait.metrics import cycle_rms_deg
from mjgait.model import load_gait
from mjgait.ocp import MultipleShooting, solve
from mjgait.starts import library_start
from mjgait.stride import Stride
from mjgait.variants import GAIT_VARIANTS
from mjgait.walking import walking_problem
from mjgait.weights import resolve_weights

NO_ACCEPTABLE_STOP = {"max_iter": 200, "acceptable_iter": 0, "tol": 1e-8, "dual_inf_tol": 1e-8}
CHANGES = ((0, 2.0), (0, 4.0), (1, 2.0), (2, 2.0), (3, 2.0))  # (weight index, factor)


def _solve(model, weights, n, guess, fd_step, options):
    ms = MultipleShooting(walking_problem(model, make_cost("J11", list(weights)), n_intervals=n), nthread=2,
                          fd_step=fd_step)
    try:
        t0 = time.perf_counter()
        sol = solve(ms, guess, warm=True, print_every=0, options=options)
        return sol, time.perf_counter() - t0
    finally:
        ms.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, default=15)
    ap.add_argument("--fd-step", type=float, default=1e-6)
    ap.add_argument("--out", type=Path, default=Path("results") / "weight_sensitivity.json")
    args = ap.parse_args(argv)
    model = load_gait(edits=GAIT_VARIANTS["compliant"])
    w, source = resolve_weights("J11", "compliant")
    guess, _ = library_start(model, "compliant", args.intervals)
    base, wall = _solve(model, w, args.intervals, guess, args.fd_step, {**NO_ACCEPTABLE_STOP, "max_iter": 300})
    inf = base.history.get("inf_du", [])
    out = {"weights": list(w), "weights_source": source, "n_intervals": args.intervals, "fd_step": args.fd_step,
           "base": {"J": base.cost, "iterations": base.iterations, "inf_du_min": min(inf) if inf else None,
                    "wall_s": wall}, "changes": {}, "environment": environment()}
    print("base", out["base"], flush=True)
    ref = Stride.of(base, model).cycle(model)
    for k, factor in CHANGES:
        changed = list(w)
        changed[k] *= factor
        for name, options in (("default", {"max_iter": 200}), ("no acceptable stop", NO_ACCEPTABLE_STOP)):
            sol, wall = _solve(model, changed, args.intervals, base.as_guess(with_multipliers=True), args.fd_step,
                               options)
            key = f"w{k + 1} x{factor:g}, {name}"
            out["changes"][key] = {"J": sol.cost, "iterations": sol.iterations, "success": sol.success,
                                   "moved_rms_deg": cycle_rms_deg(ref, Stride.of(sol, model).cycle(model))["all"],
                                   "wall_s": wall}
            print(key, out["changes"][key], flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
