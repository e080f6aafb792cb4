"""The ``mjgait`` command line: one sub-command per job, one-line errors, non-zero exits."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from .errors import ConfigError, MjgaitError
from .viz.rerun import add_rerun_argument, add_view_parser, logger_from_args

Command = Callable[[argparse.Namespace], int]


def _info(args: argparse.Namespace) -> int:
    from .model import load_model

    model = load_model(args.model)
    print(f"model {model.name} ({model.source})")
    print(f"  mass {model.total_mass:.2f} kg, nq {model.nq}, nv {model.nv}, na {model.na}, nu {model.nu}")
    print(f"  joints: {', '.join(model.joint_names)}")
    p = model.muscle_params
    print(f"  {'muscle':8s} {'F0 N':>8s} {'L0 m':>7s} {'LTS m':>7s} {'mass kg':>8s}")
    for i, name in enumerate(p.names):
        print(f"  {name:8s} {p.max_isometric_force[i]:8.1f} {p.optimal_fiber_length[i]:7.3f} "
              f"{p.tendon_slack_length[i]:7.3f} {p.mass[i]:8.3f}")
    others = [model.actuator_names[i] for i in model.device_ids]
    if others:
        print(f"  devices: {', '.join(others)}")
    print(f"  sensors: {', '.join(model.sensor_slices)}")
    return 0


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got '{text}'") from None


def _walking_job(args: argparse.Namespace):
    from .studies.walking import WalkingJob

    return WalkingJob(out=Path(args.out), speed=args.speed, n_intervals=args.intervals, substeps=args.substeps,
                      variant=args.variant, guess=args.guess, reference=args.reference, nthread=args.threads,
                      max_iter=args.max_iter, print_every=0 if args.quiet else args.print_every)


def _with_logger(args: argparse.Namespace, name: str, run):
    """Run a walking job with an optional Rerun logger attached (``--rerun``)."""
    job = _walking_job(args)
    job.check()  # before loading the model: bad input fails cleanly, nothing written
    logger = logger_from_args(args, job.model(), name)
    with logger or contextlib.nullcontext():
        job.callback = logger
        sol, summary = run(job)
        if logger is not None:
            logger.log_solution(sol)
    _report(summary, args.out)
    return 0 if sol.success else 1


def _predict(args: argparse.Namespace) -> int:
    from .studies.walking import predict

    return _with_logger(args, f"predict {args.cost.upper()}", lambda job: predict(job, args.cost, args.weights))


def _track(args: argparse.Namespace) -> int:
    from .studies.walking import DEFAULT_TRACKING_WEIGHT, track

    weight = DEFAULT_TRACKING_WEIGHT if args.weight is None else args.weight
    return _with_logger(args, "track", lambda job: track(job, weight=weight))


def _report(summary: dict, out) -> None:
    keys = ("success", "status", "iterations", "wall_s", "final_time_s", "stride_frequency_hz", "max_defect",
            "E_kinematics_sd", "E_grf_sd", "e")
    parts = [f"{k}={summary[k]:.4g}" if isinstance(summary.get(k), float) else f"{k}={summary.get(k)}"
             for k in keys if k in summary]
    print("result: " + ", ".join(parts))
    print(f"wrote {out}/summary.json, solution.npz, gait_cycle.csv, gait.png")


def _bilevel_synthetic(args: argparse.Namespace) -> int:
    from .studies.identify import run_synthetic

    logger = logger_from_args(args, None, "bilevel synthetic")
    with logger or contextlib.nullcontext():
        summary = run_synthetic(Path(args.out), true_weights=args.true_weights, start_weights=args.start_weights,
                                seed=args.seed, maxiter=args.generations, popsize=args.popsize,
                                restarts=args.restarts, n_intervals=args.intervals, substeps=args.substeps, speed=args.speed,
                                sd_reference=args.sd_reference, **({"starts": args.starts} if args.starts else {}),
                                **({} if args.refine_generations is None else
                                   {"refine_generations": args.refine_generations}),
                                scheduler=args.scheduler, resume=args.resume, force=args.force,
                                bounds=_bounds(args), callback=logger and logger.log_generation)
    print(f"w = {[round(v, 4) for v in summary['w']]} ({summary['estimate']}), "
          f"||w - w*|| = {summary['weight_error']:.4f}, e = {summary['e']:.4g} "
          f"(best evaluation: ||w - w*|| = {summary['weight_error_best_evaluation']:.4f}, "
          f"e = {summary['e_best_evaluation']:.4g}), {summary['evaluations']} evaluations in {summary['wall_s']:.0f} s")
    return 0 if summary["success"] else 1


def _bilevel_experimental(args: argparse.Namespace) -> int:
    from .studies.identify import run_experimental

    logger = logger_from_args(args, None, "bilevel experimental")
    with logger or contextlib.nullcontext():
        summary = run_experimental(Path(args.out), args.reference, seed=args.seed, maxiter=args.generations,
                                   popsize=args.popsize, restarts=args.restarts, n_intervals=args.intervals, substeps=args.substeps,
                                   speed=args.speed, **({"starts": args.starts} if args.starts else {}),
                                   scheduler=args.scheduler, resume=args.resume, force=args.force,
                                   bounds=_bounds(args, experimental=True), callback=logger and logger.log_generation,
                                   **({"start_weights": args.start_weights} if args.start_weights else {}),
                                   **({"tolx": args.tolx} if args.tolx is not None else {}),
                                   **({"tolfun": args.tolfun} if args.tolfun is not None else {}))
    print(f"w = {[round(v, 4) for v in summary['w']]}, e = {summary['e']:.4g}; comparisons: "
          f"{summary['comparisons']}")
    return 0 if summary["success"] else 1


def _bounds(args: argparse.Namespace, experimental: bool = False):
    from .studies.identify import DEFAULT_BOUNDS, EXPERIMENTAL_BOUNDS

    default = EXPERIMENTAL_BOUNDS if experimental else DEFAULT_BOUNDS
    lo = args.lower if args.lower is not None else list(default[0])
    hi = args.upper if args.upper is not None else list(default[1])
    if len(lo) != 4 or len(hi) != 4:
        raise ConfigError("--lower and --upper need 4 comma-separated values (one per J11 weight)")
    if any(a <= 0 or a >= b for a, b in zip(lo, hi)):
        raise ConfigError(f"bounds must satisfy 0 < lower < upper, got {lo} .. {hi}")
    return (tuple(lo), tuple(hi))


def _add_bilevel_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="output folder (holds the checkpoint)")
    p.add_argument("--seed", type=int, default=1, help="CMA-ES seed")
    p.add_argument("--generations", type=int, default=120,
                   help="CMA-ES generations per run (maximum; default 120)")
    p.add_argument("--popsize", type=int, default=None, help="CMA-ES population (default 4 + 3 ln n)")
    p.add_argument("--restarts", type=int, default=1,
                   help="IPOP restarts, population doubled, when a run stalls or converges early (default 1)")
    p.add_argument("--start-weights", type=_floats, default=None, help="start of the search (4 values)")
    p.add_argument("--lower", type=_floats, default=None, help="lower bounds (4 values, > 0; default 0.1 each)")
    p.add_argument("--upper", type=_floats, default=None, help="upper bounds (4 values; default 200 each, 2000 for experimental)")
    p.add_argument("--intervals", type=int, default=15, help="lower-level intervals (default 15, the seed's grid)")
    p.add_argument("--substeps", type=int, default=None, help="physics steps per interval (default: 150 per half cycle)")
    p.add_argument("--speed", type=float, default=1.3)
    p.add_argument("--starts", default=None, choices=("both", "best", "reference"),
                   help="where each lower level starts: the best solution so far, the reference gait (synthetic: "
                        "the target; experimental: the tracking solution), or both, the lower J kept "
                        "(default: reference for synthetic, best for experimental)")
    p.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (tcp://host:port); default: local processes, one per core")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    p.add_argument("--force", action="store_true", help="start over, replacing the checkpoint in --out")
    add_rerun_argument(p)


def _add_walking_args(p: argparse.ArgumentParser) -> None:
    from .variants import DEFAULT_GAIT_VARIANT, GAIT_VARIANTS

    p.add_argument("--out", required=True, help="output folder (created if needed)")
    p.add_argument("--speed", type=float, default=1.3, help="walking speed, m/s (default 1.3)")
    p.add_argument("--intervals", type=int, default=25, help="shooting intervals per half cycle (default 25)")
    p.add_argument("--substeps", type=int, default=None, help="physics steps per interval (default: 150 per half cycle)")
    p.add_argument("--guess", type=Path, default=None, help="solution.npz (or its folder) to start from")
    p.add_argument("--reference", type=Path, default=None,
                   help="gait-cycle CSV to compare with (E, e in SD units; also plotted)")
    p.add_argument("--variant", default=DEFAULT_GAIT_VARIANT, choices=sorted(GAIT_VARIANTS),
                   help=f"model variant (default {DEFAULT_GAIT_VARIANT}; 'table-s1' = Table S-1 slack lengths)")
    p.add_argument("--threads", type=int, default=None, help="rollout threads (default: all cores)")
    p.add_argument("--max-iter", type=int, default=2000, help="IPOPT iteration limit")
    p.add_argument("--print-every", type=int, default=10, help="progress line every N IPOPT iterations")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_rerun_argument(p)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mjgait", description="Predictive simulation of human movement with MuJoCo.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="summarise a model: DOF, muscles (F0, L0, slack, mass), sensors")
    p.add_argument("model", nargs="?", default="gait2d", help="bundled model name or MJCF path")
    p.set_defaults(func=_info)

    p = sub.add_parser("predict", help="predictive walking simulation (half cycle, symmetric, free cadence)")
    p.add_argument("--cost", default="J11", help="cost function name (default J11)")
    p.add_argument("--weights", type=_floats, default=None,
                   help="comma-separated cost weights (J11: w1..w4, default 93.72,21.03,5.13,41.03)")
    _add_walking_args(p)
    p.set_defaults(func=_predict)

    bil = sub.add_parser("bilevel", help="bilevel identification of cost weights (CMA-ES over lower-level solves)")
    bsub = bil.add_subparsers(dest="problem", required=True, metavar="{toy,synthetic,experimental}")
    p = bsub.add_parser("synthetic", help="Problem 2: recover known J11 weights from their own gait")
    p.add_argument("--true-weights", type=_floats, default=[10.2804, 4.4200, 31.4896, 2.1915])
    p.add_argument("--sd-reference", type=Path, default=None,
                   help="gait CSV whose SDs normalise the errors (default: group-level SDs only)")
    p.add_argument("--refine-generations", type=int, default=None,
                   help="generations of the second, tighter-lower-level stage from the first run's estimate "
                        "(0: none; default 15)")
    _add_bilevel_common(p)
    p.set_defaults(func=_bilevel_synthetic)
    p = bsub.add_parser("experimental", help="Problem 3: fit J11 weights to measured gait")
    p.add_argument("--reference", type=Path, required=True, help="gait-cycle CSV (means and SDs)")
    p.add_argument("--tolx", type=float, default=None, help="CMA-ES stop: step size in box units (default 0.01)")
    p.add_argument("--tolfun", type=float, default=None, help="CMA-ES stop: flat best e (default 1e-5)")
    _add_bilevel_common(p)
    p.set_defaults(func=_bilevel_experimental)
    try:
        from .studies.toy import add_bilevel_toy_parser
    except ImportError:  # pragma: no cover - during development only
        pass
    else:
        add_bilevel_toy_parser(bsub)

    p = sub.add_parser("track", help="tracking simulation of measured joint angles and GRFs")
    p.add_argument("--weight", type=float, default=None,
                   help="weight of the tracking term vs effort (default 10)")
    _add_walking_args(p)
    p.set_defaults(func=_track)

    from .studies.arm import add_arm_parser

    add_arm_parser(sub)
    add_view_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except MjgaitError as exc:
        print(f"mjgait: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mjgait: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`: not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
