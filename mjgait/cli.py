"""The ``mjgait`` command line: one sub-command per job, one-line errors, non-zero exits."""

from __future__ import annotations

import argparse
import contextlib
import os
import shlex
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from .errors import ConfigError, MjgaitError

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


def _weights(text: str):
    """``--weights``: numbers, 'seed', or a file path."""
    if text.strip().lower() == "seed" or text.strip().lower().endswith(".json"):
        return text.strip()
    return _floats(text)


def _walking_job(args: argparse.Namespace):
    from .studies.jobs import WalkingJob

    return WalkingJob(out=Path(args.out), speed=args.speed, n_intervals=args.intervals, substeps=args.substeps,
                      variant=args.variant, stride=args.stride, guess=args.guess, start=getattr(args, "start", "library"),
                      reference=args.reference, nthread=args.threads, processes=args.processes,
                      max_iter=args.max_iter, print_every=0 if args.quiet else args.print_every,
                      force=args.force, metabolics=args.metabolics)


def _with_logger(args: argparse.Namespace, name: str, run):
    """Run a walking job with an optional Rerun logger attached (``--rerun``)."""
    job = _walking_job(args)
    job.check()  # before loading the model: bad input fails cleanly, nothing written
    model = job.model()
    logger = logger_from_args(args, model, name)
    with logger or contextlib.nullcontext():
        if logger is not None and job.reference is not None:
            from .studies.jobs import read_reference

            logger.log_reference(read_reference(job.reference, model))
        job.callback = logger
        sol, summary = run(job)
        if logger is not None:
            logger.log_solution(sol)
    _report(summary, args.out)
    return 0 if sol.success else 1


def _predict(args: argparse.Namespace) -> int:
    from .studies.jobs import predict

    return _with_logger(args, f"predict {args.cost.upper()}", lambda job: predict(job, args.cost, args.weights))


def _track(args: argparse.Namespace) -> int:
    from .studies.jobs import DEFAULT_TRACKING_WEIGHT, track

    weight = DEFAULT_TRACKING_WEIGHT if args.weight is None else args.weight
    return _with_logger(args, "track", lambda job: track(job, weight=weight))


def _report(summary: dict, out) -> None:
    keys = ("success", "status", "iterations", "wall_s", "final_time_s", "stride_frequency_hz", "max_defect",
            "E_kinematics_sd", "E_grf_sd", "e")
    parts = [f"{k}={summary[k]:.4g}" if isinstance(summary.get(k), float) else f"{k}={summary.get(k)}"
             for k in keys if k in summary]
    print("result: " + ", ".join(parts))
    budget = summary.get("energy_budget_w")
    if budget:
        others = ", ".join(f"{name} {w:.0f}" for name, w in budget["metabolic_w_by_model"].items()
                           if name != budget["metabolics"])
        print(f"energy (W): metabolic {budget['metabolic_w']:.0f} ({budget['metabolics']}; {others}); "
              f"fibres +{budget['fibre_positive_power_w']:.0f} / "
              f"{budget['fibre_negative_power_w']:.0f}; dissipated in the fibre dampers {budget['fibre_damper_w']:.0f}, "
              f"in the joints' damping {budget['joint_damping_w']:.0f}, in the joint limits' dampers "
              f"{budget['joint_limit_damper_w']:.0f}")
    if summary.get("success") is False:
        print("the solver did NOT converge: the files are written, marked success: false; try --max-iter, "
              "another --guess, or fewer --intervals", file=sys.stderr)
    print(f"wrote {out}/summary.json, solution.npz, gait_cycle.csv, motion.sto, gait.png")


def _check_bilevel(args: argparse.Namespace, experimental: bool) -> None:
    """Every number and file of a bilevel command, by flag, before any work."""
    from . import config

    config.integer("--seed", args.seed, minimum=0)
    if args.strategy is not None:
        from .studies.identify import STRATEGIES

        config.choice("--strategy", args.strategy, STRATEGIES)
    config.integer("--generations", args.generations, minimum=1)
    config.optional_integer("--popsize", args.popsize, minimum=2, maximum=1000)
    config.integer("--restarts", args.restarts, minimum=0, maximum=20)
    config.integer("--intervals", args.intervals, minimum=4, maximum=config.max_intervals(150, args.substeps))
    config.optional_integer("--substeps", args.substeps, minimum=1, maximum=1000)
    config.number("--speed", args.speed, minimum=0.2, maximum=3.0, hint="walking speeds are m/s")
    lo, hi = _bounds(args, experimental)
    for flag in ("--start-weights",) + (() if experimental else ("--true-weights",)):
        values = getattr(args, flag[2:].replace("-", "_"))
        if values is not None:
            w = config.numbers_list(flag, values, count=len(lo), positive=True)
            outside = [i for i, v in enumerate(w) if not lo[i] <= v <= hi[i]]
            if outside:
                raise ConfigError(f"{flag} {list(w)} lie outside the search box (--lower/--upper) for weight(s) "
                                  f"{outside}")
    if args.scheduler is not None and "://" not in args.scheduler:
        raise ConfigError(f"--scheduler must be an address like tcp://host:8786, got {args.scheduler!r}")
    config.scheduler("--scheduler", args.scheduler)  # before the start solves, not after them
    if experimental:
        config.reference_file("--reference", args.reference)
        if args.tolx is not None:
            config.number("--tolx", args.tolx, positive=True)
        if args.tolfun is not None:
            config.number("--tolfun", args.tolfun, positive=True)
    else:
        if args.sd_reference is not None:
            config.reference_file("--sd-reference", args.sd_reference)
        config.optional_integer("--refine-generations", args.refine_generations, minimum=0)
    if args.resume and args.force:
        raise ConfigError("--resume and --force contradict each other; give one")


def _bilevel_synthetic(args: argparse.Namespace) -> int:
    from .studies.identify import run_synthetic

    _check_bilevel(args, experimental=False)

    logger = logger_from_args(args, _bilevel_model(args), "bilevel synthetic")
    with logger or contextlib.nullcontext():
        summary = run_synthetic(Path(args.out), true_weights=args.true_weights, start_weights=args.start_weights,
                                seed=args.seed, maxiter=args.generations, popsize=args.popsize,
                                restarts=args.restarts, n_intervals=args.intervals, substeps=args.substeps, speed=args.speed,
                                sd_reference=args.sd_reference, **({"starts": args.starts} if args.starts else {}),
                                **({} if args.refine_generations is None else
                                   {"refine_generations": args.refine_generations}),
                                **({"strategy": args.strategy} if args.strategy else {}),
                                scheduler=args.scheduler, resume=args.resume, force=args.force,
                                bounds=_bounds(args), callback=logger and logger.log_generation)
    print(f"w = {[round(v, 4) for v in summary['w']]} ({summary['estimate']}), "
          f"||w - w*|| = {summary['weight_error']:.4f}, e = {summary['e']:.4g} "
          f"(best evaluation: ||w - w*|| = {summary['weight_error_best_evaluation']:.4f}, "
          f"e = {summary['e_best_evaluation']:.4g}), {summary['evaluations']} evaluations in {summary['wall_s']:.0f} s")
    return 0 if summary["success"] else 1


def _bilevel_model(args: argparse.Namespace):
    """The model the bilevel lower levels walk, for the Rerun logger to draw the best gait
    on (None without --rerun)."""
    if getattr(args, "rerun", None) is None:
        return None
    from .model import load_gait
    from .variants import DEFAULT_GAIT_VARIANT, GAIT_VARIANTS

    return load_gait(edits=GAIT_VARIANTS[DEFAULT_GAIT_VARIANT])


def _bilevel_experimental(args: argparse.Namespace) -> int:
    from .studies.identify import run_experimental

    _check_bilevel(args, experimental=True)

    logger = logger_from_args(args, _bilevel_model(args), "bilevel experimental")
    with logger or contextlib.nullcontext():
        summary = run_experimental(Path(args.out), args.reference, cost=args.cost, seed=args.seed,
                                   maxiter=args.generations,
                                   popsize=args.popsize, restarts=args.restarts, n_intervals=args.intervals, substeps=args.substeps,
                                   speed=args.speed, **({"starts": args.starts} if args.starts else {}),
                                   **({"strategy": args.strategy} if args.strategy else {}),
                                   scheduler=args.scheduler, resume=args.resume, force=args.force,
                                   bounds=_bounds(args, experimental=True), callback=logger and logger.log_generation,
                                   **({"start_weights": args.start_weights} if args.start_weights else {}),
                                   **({"tolx": args.tolx} if args.tolx is not None else {}),
                                   **({"tolfun": args.tolfun} if args.tolfun is not None else {}),
                                   command=args.command_line)
    print(f"w = {[round(v, 4) for v in summary['w']]}, e = {summary['e']:.4g} "
          f"({'converged' if summary['converged'] else 'search NOT converged'}: {summary['message']}); "
          f"comparisons: {summary['comparisons']}; weights file: {Path(args.out) / 'weights.json'}")
    return 0 if summary["success"] else 1


def _bounds(args: argparse.Namespace, experimental: bool = False):
    """The search box: --lower/--upper, else the problem's default (Problem 3: its cost's)."""
    from . import config
    from .studies.identify import DEFAULT_BOUNDS, experimental_defaults

    default = experimental_defaults(getattr(args, "cost", "J11"))[1] if experimental else DEFAULT_BOUNDS
    lo = args.lower if args.lower is not None else list(default[0])
    hi = args.upper if args.upper is not None else list(default[1])
    return config.box("--lower", lo, "--upper", hi, count=len(default[0]))


def _add_bilevel_common(p: argparse.ArgumentParser, *, experimental: bool) -> None:
    from .studies.identify import (  # noqa: PLC0415
        DEFAULT_RESTARTS,
        DEFAULT_STRATEGY,
        EXPERIMENTAL_INTERVALS,
        EXPERIMENTAL_RESTARTS,
        EXPERIMENTAL_STARTS,
        EXPERIMENTAL_STRATEGY,
        SYNTHETIC_INTERVALS,
        SYNTHETIC_STARTS,
    )

    restarts = EXPERIMENTAL_RESTARTS if experimental else DEFAULT_RESTARTS
    intervals = EXPERIMENTAL_INTERVALS if experimental else SYNTHETIC_INTERVALS
    starts = EXPERIMENTAL_STARTS if experimental else SYNTHETIC_STARTS
    strategy = EXPERIMENTAL_STRATEGY if experimental else DEFAULT_STRATEGY
    p.add_argument("--out", required=True, help="output folder (holds the checkpoint)")
    p.add_argument("--seed", type=int, default=1, help="CMA-ES seed")
    p.add_argument("--generations", type=int, default=120,
                   help="CMA-ES generations per run (maximum; default 120)")
    p.add_argument("--popsize", type=int, default=None, help="CMA-ES population (default 4 + 3 ln n)")
    p.add_argument("--restarts", type=int, default=restarts,
                   help=f"IPOP restarts, population doubled, when a run stalls or converges early (default {restarts})")
    p.add_argument("--start-weights", type=_floats, default=None, help="start of the search (one value per parameter)")
    p.add_argument("--lower", type=_floats, default=None, help="lower bounds (one per parameter, > 0; default 0.1 each, or the cost's Table S-3 box)")
    p.add_argument("--upper", type=_floats, default=None, help="upper bounds (one per parameter; default 200 each, 2000 for experimental J11)")
    p.add_argument("--intervals", type=int, default=intervals,
                   help=f"lower-level intervals (default {intervals}" + (", as `mjgait predict`)" if experimental
                                                                          else ", the seed's grid)"))
    p.add_argument("--substeps", type=int, default=None, help="physics steps per interval (default: 150 per half cycle)")
    p.add_argument("--speed", type=float, default=1.3)
    p.add_argument("--starts", default=None, choices=("both", "best", "reference", "nearest"),
                   help="where each lower level starts: the best solution so far, the reference gait (synthetic: "
                        "the target; experimental: the tracking solution), both (the lower J kept), or the "
                        f"evaluated point nearest to each sample (default {starts})")
    p.add_argument("--strategy", default=None, metavar="{cma,local,cma+local}",
                   help="the upper level's search: CMA-ES (the dissertation's method), local least squares on e's "
                        "residuals (parallel finite-difference Jacobian), or CMA-ES then local from its best "
                        f"(default {strategy})")
    p.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (tcp://host:port); default: local processes, one per core")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    p.add_argument("--force", action="store_true", help="start over, replacing the checkpoint in --out")
    add_rerun_argument(p)


def _add_walking_args(p: argparse.ArgumentParser) -> None:
    from .metabolics import DEFAULT_METABOLICS, METABOLIC_MODELS
    from .variants import DEFAULT_GAIT_VARIANT, GAIT_VARIANTS

    p.add_argument("--out", required=True, help="output folder (created if needed)")
    p.add_argument("--speed", type=float, default=1.3, help="walking speed, m/s (default 1.3)")
    p.add_argument("--intervals", type=int, default=25, help="shooting intervals per half cycle (default 25)")
    p.add_argument("--substeps", type=int, default=None, help="physics steps per interval (default: 150 per half cycle)")
    p.add_argument("--guess", type=Path, default=None, help="solution.npz (or its folder) to start from")
    p.add_argument("--reference", type=Path, default=None,
                   help="gait-cycle CSV to compare with (E, e in SD units; also plotted)")
    p.add_argument("--variant", default=DEFAULT_GAIT_VARIANT, metavar="{" + ",".join(GAIT_VARIANTS) + "}",
                   help=f"model variant (default {DEFAULT_GAIT_VARIANT}; 'table-s1' = Table S-1 slack lengths; "
                        "'amputee' = right transtibial amputation with a passive prosthesis, needs --stride full)")
    p.add_argument("--stride", default="half", metavar="{half,full}",
                   help="'half': half a gait cycle with left/right symmetry (default); 'full': the whole stride, "
                        "no symmetry (asymmetric variants)")
    p.add_argument("--metabolics", default=DEFAULT_METABOLICS, metavar="{" + ",".join(METABOLIC_MODELS) + "}",
                   help=f"metabolic model of the cost's metabolic terms and the summary's cost of transport "
                        f"(default {DEFAULT_METABOLICS}; the others are reported beside it; docs/model.md)")
    p.add_argument("--threads", type=int, default=None, help="rollout threads (default: all cores)")
    p.add_argument("--processes", type=int, default=None,
                   help="processes for the independent stages of a solve from scratch, sharing the threads "
                        "(default: one per stage; 1: all in this process; the answer is the same)")
    p.add_argument("--max-iter", type=int, default=2000, help="IPOPT iteration limit")
    p.add_argument("--print-every", type=int, default=10, help="progress line every N IPOPT iterations")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--force", action="store_true", help="replace a result already in --out")
    add_rerun_argument(p)


# ---------------------------------------------------------------- Rerun and the viewer
def add_rerun_argument(parser: argparse.ArgumentParser) -> None:
    """``--rerun [FILE.rrd|ADDRESS]`` and ``--rerun-every N`` on a solving sub-command."""
    parser.add_argument(
        "--rerun", nargs="?", const="spawn", default=None, metavar="FILE.rrd|ADDRESS",
        help="log the solve to Rerun: alone, spawn a live viewer; FILE.rrd, write a recording; "
             "otherwise a running viewer's address (HOST:PORT or rerun+http://HOST:PORT/proxy)")
    parser.add_argument("--rerun-every", type=int, default=10, metavar="N",
                        help="refresh the Rerun animation every N IPOPT iterations (default 10)")


def logger_from_args(args: argparse.Namespace, model, name: str):
    """The RerunLogger ``--rerun`` asks for, or None without the option."""
    value = getattr(args, "rerun", None)
    if value is None:
        return None
    from . import config
    from .viz.rerun import SPAWN, RerunLogger

    every = config.integer("--rerun-every", getattr(args, "rerun_every", 10), minimum=1)
    value = str(value)
    kw = {"name": name, "every": every, "bilevel": name.startswith("bilevel")}
    if value == SPAWN:
        return RerunLogger(model, spawn=True, **kw)
    if value.lower().endswith(".rrd"):
        return RerunLogger(model, path=value, **kw)
    return RerunLogger(model, connect=value, **kw)


def _check_port_free(flag: str, port: int) -> None:
    """Refuse a TCP port something already listens on (another web viewer, often) before
    the banner is printed and Rerun fails with its own error."""
    import socket  # noqa: PLC0415

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(("0.0.0.0", port))
        except OSError:
            raise ConfigError(f"{flag} {port} is in use (another `mjgait view --web`?); stop it or give "
                              f"another {flag}") from None


def _view(args: argparse.Namespace) -> int:
    """``mjgait view FILE.rrd`` opens the viewer; with ``--summary`` prints the entities
    and their sample counts per timeline instead (headless)."""

    from .viz.rerun import open_recording, read_summary, viewer_command

    if args.summary:
        print(read_summary(args.file).format())
        return 0
    open_recording(args.file)  # a clear error before any viewer starts
    if not args.web:
        return run_child(viewer_command(args.file))
    from . import config

    port = config.integer("--port", args.port, minimum=1024, maximum=65535)
    grpc = config.integer("--grpc-port", args.grpc_port, minimum=1024, maximum=65535)
    if port == grpc:
        raise ConfigError(f"--port and --grpc-port are both {port}; the web viewer needs two ports")
    for flag, number in (("--port", port), ("--grpc-port", grpc)):
        _check_port_free(flag, number)
    cmd = viewer_command(args.file) + ["--serve-web", "--web-viewer-port", str(port), "--port", str(grpc)]
    print(f"serving the web viewer: open http://localhost:{port}/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A{grpc}%2Fproxy\n"
          f"from another machine, tunnel both ports first: ssh -L {port}:localhost:{port} -L {grpc}:localhost:{grpc} "
          "THIS_HOST\nwithout WebGPU (headless or software-rendered browsers) add &renderer=webgl to the URL\n"
          "(Ctrl-C stops the server)", flush=True)
    return run_child(cmd)


def _render(args: argparse.Namespace) -> int:
    from .viz.render import render_solution

    out = render_solution(args.folder, args.out, strides=args.strides, fps=args.fps,
                          width=args.width, height=args.height)
    print(f"wrote {out}")
    return 0


# ---------------------------------------------------------------- arm (chapter 6, one case)
def _arm(args: argparse.Namespace) -> int:
    from .studies.arm import run_arm

    logger = logger_from_args(args, None, f"arm {args.task} {args.device}")
    with logger or contextlib.nullcontext():
        summary = run_arm(args.device, args.motor, args.task, Path(args.out), n_intervals=args.intervals,
                          rotor_inertia=not args.no_rotor_inertia, zero_final_velocity=args.zero_final_velocity,
                          options={"max_iter": args.max_iter}, nthread=args.threads,
                          print_every=0 if args.quiet else args.print_every, force=args.force, logger=logger)
    keys = ("success", "status", "iterations", "wall_s", "mean_activation_pct", "tracking_rms_deg",
            "peak_device_torque_nm", "peak_voltage_v", "peak_current_a", "peak_rotor_speed_rad_s")
    parts = [f"{k}={summary[k]:.4g}" if isinstance(summary[k], float) else f"{k}={summary[k]}"
             for k in keys if k in summary]
    print("result: " + ", ".join(parts))
    print(f"wrote {args.out}/summary.json, solution.npz, signals.csv, kinematics.png, activations.png"
          + (", device.png" if args.device != "na" else ""))
    return 0 if summary["success"] else 1


def _add_arm_parser(sub) -> None:
    from .arm import DEVICES, MOTORS
    from .studies.arm import ARM_SOLVER_OPTIONS, DEFAULT_MOTOR, N_INTERVALS, TASKS

    p = sub.add_parser("arm", help="chapter 6: arm26 lifting 1 kg with an elbow device (tracking/predictive)")
    p.add_argument("--device", required=True, help=f"elbow device: {', '.join(DEVICES)} (na = none)")
    p.add_argument("--motor", default=None, help=f"DC motor for --device dcm: {', '.join(MOTORS)} "
                   f"(default {DEFAULT_MOTOR})")
    p.add_argument("--task", required=True, help=f"{' or '.join(TASKS)}")
    p.add_argument("--out", required=True, help="output folder (created if needed)")
    p.add_argument("--intervals", type=int, default=N_INTERVALS, help=f"shooting intervals (default {N_INTERVALS})")
    p.add_argument("--no-rotor-inertia", action="store_true", help="DCM with J_m = 0 (seed Fig. 6.8)")
    p.add_argument("--zero-final-velocity", action="store_true",
                   help="predictive: also impose zero final joint speeds (the seed leaves them free)")
    p.add_argument("--threads", type=int, default=None, help="rollout threads (default: all cores)")
    p.add_argument("--max-iter", type=int, default=int(ARM_SOLVER_OPTIONS["max_iter"]), help="IPOPT iteration limit")
    p.add_argument("--print-every", type=int, default=10, help="progress line every N IPOPT iterations")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--force", action="store_true", help="replace a result already in --out")
    add_rerun_argument(p)
    p.set_defaults(func=_arm)


# ---------------------------------------------------------------- bilevel toy (Problem 1)
def _bilevel_toy(args: argparse.Namespace) -> int:
    from . import config
    from .bilevel import make_executor
    from .studies.toy import ToyLowerLevel, run_toy

    config.integer("--seed", args.seed, minimum=0)
    config.integer("--popsize", args.popsize, minimum=2, maximum=1000)
    config.integer("--maxiter", args.maxiter, minimum=1)
    config.integer("--intervals", args.intervals, minimum=2, maximum=100_000)
    lower = ToyLowerLevel(n_intervals=args.intervals)  # checks the settings before any worker starts
    with make_executor(args.scheduler) as executor:
        s = run_toy(args.seed, args.out, popsize=args.popsize, maxiter=args.maxiter, executor=executor,
                    resume=args.resume, force=args.force, lower=lower, verbose=True)
    print(f"result: w={s['w']:.8f} |w-1|={s['abs_error']:.2e} x1={s['x1']:.8f} "
          f"generations={s['generations']} evaluations={s['evaluations']} wall_s={s['wall_s']:.1f}")
    print(f"wrote {args.out}/summary.json, lower_level.json, checkpoint.pkl, evaluations.csv, progress.log, "
          "result.json")
    return 0 if s["success"] else 1


def _add_toy_parser(bsub) -> None:
    from .studies.toy import N_INTERVALS

    p = bsub.add_parser("toy", help="seed Problem 1: identify w of min int (x^2 + w u^2) dt (w* = 1)")
    p.add_argument("--seed", type=int, default=1, metavar="S", help="CMA-ES seed (default 1)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder (checkpoint, tables, summary.json)")
    p.add_argument("--resume", action="store_true", help="continue the checkpoint in --out")
    p.add_argument("--force", action="store_true", help="discard a checkpoint in --out and start over")
    p.add_argument("--scheduler", default="serial", metavar="ADDRESS",
                   help="where lower levels run: 'serial' (default), 'local', 'local:N' or a Dask tcp://host:port")
    p.add_argument("--popsize", type=int, default=14, metavar="N", help="CMA-ES population (default 14, as the seed)")
    p.add_argument("--maxiter", type=int, default=40, metavar="N", help="generations at most (default 40, as the seed)")
    p.add_argument("--intervals", type=int, default=N_INTERVALS, metavar="N",
                   help=f"shooting intervals of the lower level (default {N_INTERVALS}: x(1) bias -2.1e-6)")
    p.set_defaults(func=_bilevel_toy)


# ---------------------------------------------------------------- chapter studies
def _study(args: argparse.Namespace) -> int:
    """``mjgait study NAME``: one chapter's study, its table printed and written."""
    from . import config
    from .studies import publish

    cases = None if args.cases is None else [c.strip() for c in args.cases.split(",") if c.strip()]
    intervals = args.intervals
    if intervals is not None:
        config.integer("--intervals", intervals, minimum=4)  # 0 is not "the default"
    if args.docs is not None:  # the page to update is checked before the study, not after it
        _check_docs(args.docs)
    if args.name == "survey":
        from .studies import survey as mod

        if args.reference is None:
            raise ConfigError("the survey needs --reference (a gait-cycle CSV of means and SDs)")
        data = mod.run(args.out, args.reference, costs=cases or mod.CASES,
                       n_intervals=25 if intervals is None else intervals, nthread=args.threads, force=args.force)
    elif args.name == "amputee":
        from .studies import amputee as mod

        data = mod.run(args.out, cases=cases or mod.CASES, reference=args.reference,
                       n_intervals=mod.N_INTERVALS if intervals is None else intervals, nthread=args.threads,
                       force=args.force)
    elif args.name == "exoskeleton":
        from .studies import exo as mod

        data = mod.run(args.out, cases=cases or tuple(mod.CASES), n_intervals=50 if intervals is None else intervals,
                       nthread=args.threads, force=args.force)
    else:
        from .studies import elbow as mod

        if cases is not None:
            raise ConfigError("--cases: the elbow study runs all of its cases")
        data = mod.run(args.out, n_intervals=mod.N_INTERVALS if intervals is None else intervals,
                       nthread=args.threads, force=args.force)
    text = mod.report(data)
    print(text)
    if args.docs is not None:
        publish(config.existing_file("--docs", args.docs, "Markdown file"), args.name, text)
        print(f"updated the {args.name} section of {args.docs}")
    ok = data.get("success", all(r.get("success") for r in data.values() if isinstance(r, dict)))
    return 0 if ok else 1


def _check_docs(path: Path) -> None:
    """--docs: an existing, readable, writable text file (checked before a study runs)."""
    from . import config

    path = config.existing_file("--docs", path, "Markdown file")
    try:
        path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"--docs {path} is not a text (UTF-8 Markdown) file") from None
    if not os.access(path, os.W_OK):
        raise ConfigError(f"--docs {path} cannot be written (read-only); its section could not be updated")


def _add_study_parser(sub) -> None:
    p = sub.add_parser("study", help="a chapter's study: survey (ch. 3), exoskeleton (ch. 4), amputee (ch. 5), "
                                     "elbow (ch. 6)")
    p.add_argument("name", choices=("survey", "exoskeleton", "amputee", "elbow"))
    p.add_argument("--out", required=True, type=Path, help="output folder (one sub-folder per case)")
    p.add_argument("--reference", type=Path, default=None,
                   help="survey: gait-cycle CSV for E; amputee: able-bodied data for the intact leg's E")
    p.add_argument("--cases", default=None,
                   help="comma-separated subset (survey: JT,J1..J13; exoskeleton: uni-1,uni-2,bi-1,bi-2; "
                        "amputee: J_A1..J_A5)")
    p.add_argument("--intervals", type=int, default=None,
                   help="shooting intervals (default: survey 25 per half cycle, exoskeleton 50 per stride, "
                        "amputee 30 per stride, elbow 50)")
    p.add_argument("--threads", type=int, default=None, help="rollout threads (default: all cores)")
    p.add_argument("--force", action="store_true", help="replace a study result already in --out")
    p.add_argument("--docs", type=Path, default=None,
                   help="Markdown file (e.g. docs/results.md) whose section for this study is replaced by the table")
    p.set_defaults(func=_study)


# ---------------------------------------------------------------- device design
def _design(args: argparse.Namespace) -> int:
    """``mjgait design DEVICE``: bilevel search of device parameters."""
    from .studies import design as mod

    data = mod.design(args.device, args.out, objective=args.objective, n_intervals=args.intervals,
                      lower=args.lower, upper=args.upper, popsize=args.popsize, maxiter=args.generations,
                      seed=args.seed, sweep_points=args.sweep, executor=args.scheduler, nthread=args.threads,
                      resume=args.resume, force=args.force)
    print(mod.report(data), end="")
    print(f"wrote {args.out}/design.json, design.png, search/ (checkpoint, evaluations.csv, progress.log)")
    return 0 if data["success"] else 1


def _add_design_parser(sub) -> None:
    p = sub.add_parser("design", help="device design by bilevel optimisation: prosthesis stiffnesses (J_A4) or "
                                      "the exoskeleton's torque limit (J11), the gait predicted for each design")
    p.add_argument("device", choices=("prosthesis", "exo"))
    p.add_argument("--objective", default="metabolic",
                   help="what the design minimises: 'metabolic' (net metabolic rate) or, for the prosthesis, "
                        "'socket' (RMS socket pistoning force)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR")
    p.add_argument("--lower", type=_floats, default=None,
                   help="lower bounds (prosthesis: dorsi,plantar N m/rad, default 100,100; exo: N m/kg, default 0.25)")
    p.add_argument("--upper", type=_floats, default=None,
                   help="upper bounds (prosthesis default 1500,1500; exo default 2.5)")
    p.add_argument("--intervals", type=int, default=None,
                   help="shooting intervals per stride (default: prosthesis 30, exo 50)")
    p.add_argument("--popsize", type=int, default=6, help="CMA-ES population (default 6)")
    p.add_argument("--generations", type=int, default=15, help="generations at most (default 15)")
    p.add_argument("--seed", type=int, default=1, help="CMA-ES seed (default 1)")
    p.add_argument("--sweep", type=int, default=5, help="points of each parameter's sweep through the optimum (0: none)")
    p.add_argument("--scheduler", default="serial", metavar="ADDRESS",
                   help="where lower levels run: 'serial' (default), 'local', 'local:N' or a Dask tcp://host:port")
    p.add_argument("--threads", type=int, default=None, help="rollout threads per lower level (default: all cores)")
    p.add_argument("--resume", action="store_true", help="continue the search checkpointed in --out")
    p.add_argument("--force", action="store_true", help="discard a search in --out and start over")
    p.set_defaults(func=_design)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mjgait", description="Predictive simulation of human movement with MuJoCo.")
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="summarise a model: DOF, muscles (F0, L0, slack, mass), sensors")
    p.add_argument("model", nargs="?", default="gait2d", help="bundled model name or MJCF path")
    p.set_defaults(func=_info)

    p = sub.add_parser("predict", help="predictive walking simulation (half cycle, symmetric, free cadence)")
    p.add_argument("--cost", default="J11", help="cost function name (default J11)")
    p.add_argument("--weights", type=_weights, default=None,
                   help="cost weights: comma-separated numbers, 'seed' (the seed's), or an identified-weights "
                        "JSON file (default: the weights identified for the model variant where mjgait has "
                        "them, else the seed's)")
    p.add_argument("--start", default="library", metavar="{library,pattern}",
                   help="without --guess, start from the variant's library gait (default: the best known optimum "
                        "of the default problem) or from the built-in stride pattern (a solve from scratch)")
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
    _add_bilevel_common(p, experimental=False)
    p.set_defaults(func=_bilevel_synthetic)
    p = bsub.add_parser("experimental", help="Problem 3: fit a cost's parameters (J11's weights by default) to "
                                             "measured gait")
    p.add_argument("--reference", type=Path, required=True, help="gait-cycle CSV (means and SDs)")
    p.add_argument("--cost", default="J11",
                   help="the cost whose parameters are identified (J11 default; J4's exponent, J6/J13's muscle "
                        "weights, J8-J12's term weights: the box the seed searched, Table S-3)")
    p.add_argument("--tolx", type=float, default=None, help="CMA-ES stop: step size in box units (default 0.01)")
    p.add_argument("--tolfun", type=float, default=None, help="CMA-ES stop: flat best e (default 1e-5)")
    _add_bilevel_common(p, experimental=True)
    p.set_defaults(func=_bilevel_experimental)
    _add_toy_parser(bsub)

    p = sub.add_parser("track", help="tracking simulation of measured joint angles and GRFs")
    p.add_argument("--weight", type=float, default=None,
                   help="weight of the tracking term vs effort (default 10)")
    _add_walking_args(p)
    p.set_defaults(func=_track)

    _add_arm_parser(sub)
    _add_study_parser(sub)
    _add_design_parser(sub)
    p = sub.add_parser("render", help="a solution folder as a video (MuJoCo's offscreen renderer; .mp4 or .gif)")
    p.add_argument("folder", type=Path, help="folder written by predict, track or arm (solution.npz)")
    p.add_argument("--out", required=True, type=Path, help="video file, .mp4 or .gif")
    p.add_argument("--strides", type=int, default=3, help="walking: strides shown (default 3)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second, real time (default 30)")
    p.add_argument("--width", type=int, default=960)
    p.add_argument("--height", type=int, default=544)
    p.set_defaults(func=_render)
    p = sub.add_parser("view", help="open a Rerun recording (.rrd) in the viewer, or summarise it")
    p.add_argument("file", type=Path, help="recording written with --rerun FILE.rrd")
    p.add_argument("--summary", action="store_true",
                   help="print every entity and its number of samples per timeline (no viewer)")
    p.add_argument("--web", action="store_true",
                   help="serve Rerun's web viewer over HTTP instead (headless machines, clusters) and print its URL")
    p.add_argument("--port", type=int, default=9090, help="--web: HTTP port of the web viewer (default 9090)")
    p.add_argument("--grpc-port", type=int, default=9876, help="--web: port of the data server (default 9876)")
    p.set_defaults(func=_view)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.command_line = shlex.join(["mjgait", *(sys.argv[1:] if argv is None else argv)])
    previous = _sigterm_interrupts()
    args.entries_before = _entries(getattr(args, "out", None))
    try:
        return int(args.func(args))
    except BrokenPipeError:  # output piped into e.g. `head`: not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGINT, or SIGTERM (Terminated)
        from .errors import Terminated

        what = "stopped by SIGTERM" if isinstance(exc, Terminated) else "interrupted"
        print(f"mjgait: {what}; {_kept(args)}", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    except Exception as exc:  # one line for every error; --debug for the traceback
        if args.debug:
            raise
        print(f"mjgait: {_one_line(exc)}", file=sys.stderr)
        return 2 if isinstance(exc, MjgaitError) else 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _sigterm_interrupts():
    """Make SIGTERM stop a command as Ctrl-C does (its cleanup runs: workers and child
    processes are ended, a solve stops at its iteration's end); the previous handler, or
    None outside the main thread."""
    import threading

    from .errors import terminate_as_interrupt

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, terminate_as_interrupt)


def run_child(cmd: list[str]) -> int:
    """Run a child process (a Rerun viewer or server) in its own process group and wait
    for it; if this process is interrupted (Ctrl-C, SIGINT or SIGTERM to it alone), the
    whole group is ended, grandchildren included (the viewer's launcher starts the real
    binary as its own child)."""
    import subprocess

    proc = subprocess.Popen(cmd, start_new_session=True)
    try:
        return int(proc.wait())
    except BaseException:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
        raise


def _entries(out) -> frozenset[str] | None:
    """The names in the folder ``out`` (None: no such folder), to tell afterwards what a run added."""
    if out is None or not Path(out).is_dir():
        return None
    return frozenset(p.name for p in Path(out).iterdir())


def _kept(args: argparse.Namespace) -> str:
    """What an interrupted command leaves behind."""
    out = getattr(args, "out", None)
    if out is None:
        return "nothing was written"
    out = Path(out)
    checkpoint = next((p for p in (out / "checkpoint.pkl", out / "search" / "checkpoint.pkl") if p.is_file()), None)
    if checkpoint is not None:
        return f"{checkpoint} holds every finished generation; add --resume to continue"
    if hasattr(args, "resume"):
        return "no generation had finished, so there is nothing to resume; run it again without --resume"
    now, before = _entries(out) or frozenset(), getattr(args, "entries_before", None) or frozenset()
    added = sorted(now - before)
    if added:
        return f"{out} keeps what finished before the interrupt: {', '.join(added)}"
    if now:
        return f"{out} is as it was before this run"
    return f"nothing was written to {out}"


def _one_line(exc: BaseException) -> str:
    """``<what>; <what to do>`` for an error that reaches the command line."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, MjgaitError):
        return text
    if isinstance(exc, MemoryError):
        return "out of memory; use fewer --intervals or --threads"
    if isinstance(exc, OSError):
        return f"{text}; check the path and its permissions"
    return (f"unexpected {type(exc).__name__}: {text}; this is a bug in mjgait - rerun with --debug "
            "and report the traceback")


if __name__ == "__main__":
    sys.exit(main())
