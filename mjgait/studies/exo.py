"""Chapter 4: predictive walking with a powered ankle exoskeleton.

An ideal plantarflexion torque (limit 1 or 2 N·m/kg) on one ankle or both, plus 0.83 kg
of device mass per assisted ankle; full stride (asymmetric for one-sided devices), J11
with the model variant's default weights (:func:`mjgait.weights.resolve_weights`), 1.3 m/s; the device torque is optimised with the gait at no
cost.  Reported: the net metabolic rate (Umberger 2003) and its reduction against the
same problem without a device, and the optimal torque profiles.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from ..costs import j11
from ..errors import ConfigError
from ..io import ResultFolder, atomic_write_text, write_json
from ..measures import gait_measures, metabolic_cost, stride_cycle
from ..metabolics import SECOND_METABOLICS
from ..model import load_gait
from ..ocp import Solution, solve
from ..variants import DEFAULT_GAIT_VARIANT, GAIT_VARIANTS, ankle_exoskeleton
from ..walking import full_stride_guess, walking_problem
from .jobs import WalkingJob, predict

CASES = {"uni-1": (("r",), 1.0), "uni-2": (("r",), 2.0), "bi-1": (("r", "l"), 1.0), "bi-2": (("r", "l"), 2.0)}
SEED_REDUCTION_PCT = {"uni-1": 16.0, "uni-2": 45.0, "bi-1": 21.0, "bi-2": 52.0}


def run(out: Path, *, cases=tuple(CASES), n_intervals: int = 50, speed: float = 1.3,
        weights=None, variant: str = DEFAULT_GAIT_VARIANT, max_iter: int = 1500,
        nthread: int | None = None, force: bool = False, stream=None) -> dict:
    """The no-device baseline and each case of ``cases`` into ``out``; writes
    exoskeleton.json / .md and exo_torque.png; returns the rows by case.  ``weights``: J11's,
    as ``mjgait predict --weights`` takes them (None: the variant's default)."""
    from .. import config  # noqa: PLC0415
    from ..weights import resolve_weights  # noqa: PLC0415

    stream = stream or sys.stdout
    unknown = [c for c in cases if c not in CASES]
    if unknown or not cases:
        raise ConfigError(f"--cases: unknown {', '.join(unknown) or '(none given)'}; known: {', '.join(CASES)}")
    config.integer("--intervals", n_intervals, minimum=8, maximum=config.max_intervals(300))
    config.integer("--max-iter", max_iter, minimum=0)
    config.threads("--threads", nthread)
    weights, weights_source = resolve_weights("J11", variant, weights)
    folder = ResultFolder(out, force=force, what="an exoskeleton study")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base_model = load_gait(edits=GAIT_VARIANTS[variant])
    half_dir = out / "half_cycle"
    if not _solved_with(half_dir, list(weights)):  # a half cycle from an earlier run is reused only for these weights
        print("symmetric half cycle without device (built-in guess)", file=stream, flush=True)
        predict(WalkingJob(out=half_dir, speed=speed, variant=variant, nthread=nthread, print_every=0, force=True),
                "J11", list(weights))
    rows_meta = {"weights": list(weights), "weights_source": weights_source}
    half = Solution.load(half_dir / "solution.npz")

    def full_solve(model, guess, label):
        prob = walking_problem(model, j11(list(weights)), speed=speed, n_intervals=n_intervals, symmetric=False,
                               name=label)
        # warm (primal): a cold start's barrier pushes the mirrored optimum away, and the full
        # stride then settled in a slower, higher-J gait (0.79 Hz, J 3.07 against 2.58 warm)
        sol = solve(prob, guess, warm=True, print_every=0, options={"max_iter": max_iter},
                    nthread=nthread, meta={"problem": label})
        sol.save(out / label / "solution.npz")
        return sol

    print("full stride without device", file=stream, flush=True)
    base = full_solve(base_model, full_stride_guess(half, base_model), "no_device")
    base_rate = metabolic_cost(base, base_model)["metabolic_rate_w_by_model"]
    rows = {"no_device": _row(base, base_model, base_rate)}
    profiles = {}
    solved: dict[tuple, tuple[float, Solution]] = {}  # sides -> (limit, solution) of the last case solved
    for case in sorted(cases, key=lambda c: CASES[c][1]):  # smaller limits first: they start the larger ones
        sides, limit = CASES[case]
        model = load_gait(edits=(*GAIT_VARIANTS[variant], ankle_exoskeleton(sides, limit)))
        print(f"{case}: {limit:g} N m/kg on {'+'.join(sides)}", file=stream, flush=True)
        if sides in solved:  # the smaller device's gait is feasible here: same torque, controls rescaled
            smaller, prev = solved[sides]
            guess = _rescaled_device_controls(prev.as_guess(with_multipliers=True), model, smaller / limit)
        else:
            guess = full_stride_guess(base, base_model, model)
        sol = full_solve(model, guess, case)
        solved[sides] = (limit, sol)
        rows[case] = _row(sol, model, base_rate)
        rows[case]["seed_reduction_pct"] = SEED_REDUCTION_PCT[case]
        cyc = stride_cycle(sol, model, muscles=False)
        profiles[case] = (np.asarray(cyc.pct), {s: -np.asarray(cyc.mean[f"torque_exo_{s}"]) / model.total_mass
                                                for s in sides})
        print("   ", {k: round(v, 3) if isinstance(v, float) else v for k, v in rows[case].items()}, file=stream,
              flush=True)
    rows = {"no_device": rows["no_device"], **{c: rows[c] for c in cases}}  # the table in the order asked
    _figure(out / "exo_torque.png", {c: profiles[c] for c in cases})
    with folder.staging() as staged:
        write_json(staged / "exoskeleton.json", rows)
        atomic_write_text(staged / "exoskeleton.md", report(rows))
        write_json(staged / "summary.json", {"study": "exoskeleton", "n_intervals": n_intervals,
                                             **rows_meta, "variant": variant,
                                             "success": all(r["success"] for r in rows.values())})
    return rows


def _rescaled_device_controls(guess, model, factor: float):
    """``guess`` with the exoskeleton controls multiplied by ``factor`` (a control is the
    torque over the device's limit, so a smaller device's gait keeps its torques)."""
    U = np.array(guess.U, float)
    U[:, list(model.device_ids)] *= factor
    return dataclasses.replace(guess, U=U)


def _solved_with(folder: Path, weights: list) -> bool:
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    return (folder / "solution.npz").exists() and summary.get("weights") == [float(w) for w in weights]


def _row(sol: Solution, model, base_rate: dict[str, float]) -> dict:
    """One case's row; ``base_rate``: the no-device rate by every metabolic model (W)."""
    cot = metabolic_cost(sol, model)
    cyc = stride_cycle(sol, model, muscles=False)
    reduction = {name: 100.0 * (1.0 - rate / base_rate[name]) for name, rate in cot["metabolic_rate_w_by_model"].items()}
    row = {"success": sol.success, "status": sol.status, "iterations": sol.iterations, "wall_s": sol.wall_s,
           "metabolics": cot["metabolics"], "metabolic_rate_w": cot["metabolic_rate_w"],
           "reduction_pct": reduction[cot["metabolics"]], "reduction_pct_by_model": reduction,
           "cost_of_transport_net": cot["cost_of_transport_net_j_per_m_kg"],
           "stride_frequency_hz": 1.0 / sol.T, "J11": sol.cost}
    row.update({k: gait_measures(cyc, sol.T)[k] for k in ("stance_knee_flexion_deg", "peak_plantarflexion_deg")})
    torques = [-np.asarray(v) for k, v in cyc.mean.items() if k.startswith("torque_exo_r")]
    if torques:
        t = torques[0] / model.total_mass
        row["peak_torque_nm_per_kg"] = float(t.max())
        row["peak_torque_pct"] = float(cyc.pct[int(np.argmax(t))])
    return row


def _figure(path: Path, profiles: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for case, (pct, sides) in profiles.items():
        for side, torque in sides.items():
            ax.plot(pct, torque, label=f"{case} ({side})")
    ax.set_xlabel("gait cycle (%) from right heel strike")
    ax.set_ylabel("plantarflexion torque (N·m/kg)")
    ax.set_xlim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(rows: dict) -> str:
    """The study's Markdown table: one row per case, "—" where a case has no such value."""
    model = next((r["metabolics"] for r in rows.values() if "metabolics" in r), "umberger2003")
    lines = [f"| case | converged | net metabolic rate, {model} (W) | reduction vs no device | "
             f"reduction, {SECOND_METABOLICS} | seed | peak torque (N·m/kg) | peak at (% cycle) |",
             "|---|---|---|---|---|---|---|---|"]

    def cell(r: dict, key: str, fmt: str, unit: str = "") -> str:
        return format(r[key], fmt) + unit if key in r else "—"

    for case, r in rows.items():
        other = r.get("reduction_pct_by_model", {}).get(SECOND_METABOLICS)
        lines.append(f"| {case} | {'yes' if r['success'] else 'NO'} | {r['metabolic_rate_w']:.1f} | "
                     f"{r['reduction_pct']:.1f} % | {'—' if other is None else f'{other:.1f} %'} | "
                     f"{cell(r, 'seed_reduction_pct', '.0f', ' %')} | "
                     f"{cell(r, 'peak_torque_nm_per_kg', '.2f')} | {cell(r, 'peak_torque_pct', '.0f')} |")
    return "\n".join(lines) + "\n"
