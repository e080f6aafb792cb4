"""Solve a transcribed problem with IPOPT (cyipopt) and package the result.

IPOPT gets the exact sparse Jacobian structure, a Hessian model and an *acceptable-level*
termination rule: finite-difference noise where contacts switch keeps the dual
infeasibility from reaching tight tolerances, so a solve that has been feasible and
stationary to the acceptable tolerances for ``acceptable_iter`` iterations stops there
(status 1, reported as such).  The Hessian model (``hessian_approximation``) is the
transcription's block BFGS by default (:mod:`mjgait.ocp.hessian`; a warm start carries
its blocks in the guess's multipliers), IPOPT's L-BFGS ('limited-memory') or the
transcription's Gauss-Newton model ('exact').

Every IPOPT option set the package uses is a named profile here (:data:`PROFILES`,
:func:`options`): the one home of solver settings.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import cyipopt
import mujoco
import numpy as np

from ..errors import ConfigError, Terminated, terminate_as_interrupt
from .problem import Guess, Problem
from .solution import Solution
from .transcription import MultipleShooting

# IPOPT's return codes (ApplicationReturnStatus)
IPOPT_STATUS = {
    0: "Solve_Succeeded", 1: "Solved_To_Acceptable_Level", 2: "Infeasible_Problem_Detected",
    3: "Search_Direction_Becomes_Too_Small", 4: "Diverging_Iterates", 5: "User_Requested_Stop",
    6: "Feasible_Point_Found", -1: "Maximum_Iterations_Exceeded", -2: "Restoration_Failed",
    -3: "Error_In_Step_Computation", -4: "Maximum_CpuTime_Exceeded", -5: "Maximum_WallTime_Exceeded",
    -10: "Not_Enough_Degrees_Of_Freedom", -11: "Invalid_Problem_Definition", -12: "Invalid_Option",
    -13: "Invalid_Number_Detected", -100: "Unrecoverable_Exception", -101: "NonIpopt_Exception_Thrown",
    -102: "Insufficient_Memory", -199: "Internal_Error",
}

BLOCK_BFGS = "block-bfgs"
"""``hessian_approximation`` value of the transcription's partitioned BFGS model
(:mod:`mjgait.ocp.hessian`), the default; IPOPT's own values are 'limited-memory' (its
L-BFGS) and 'exact' (here: the transcription's Gauss-Newton model).  The block model is
used where the guess carries the multipliers of a solve of the same layout (a dual warm
start), else IPOPT's L-BFGS; the solution's ``meta["hessian"]`` says which.  Measured on
the compliant model (25 intervals): after a 10 % weight change with multipliers, 23
iterations against L-BFGS's 46 to the same J within 2e-5, and 16-17 with the previous
solve's blocks; IPOPT's own time per iteration 70 instead of 115-250 ms (no low-rank
back-solves).  Without multipliers the block model from the identity took bad first steps:
from the stride pattern's tracking 169 / 128 iterations against 81 / 73; from a coarse
predictive solution 16 iterations to J 2.5965, where L-BFGS reached 2.5792."""

DEFAULT_OPTIONS: dict[str, object] = {
    "hessian_approximation": BLOCK_BFGS,  # IPOPT's L-BFGS without a dual warm start (BLOCK_BFGS)
    "limited_memory_max_history": 20,
    "mu_strategy": "adaptive",
    "tol": 1e-4,
    "constr_viol_tol": 1e-5,
    "dual_inf_tol": 1e-3,
    # acceptable level: feasible to 1e-3 of each state's scale and the objective changing
    # by < 1e-4 (relative) for 10 iterations in a row; the dual infeasibility is bounded
    # loosely (acceptable_tol bounds the scaled overall error the same way) because
    # finite-difference kinks at contact switches keep it at ~1e-2..1.
    "acceptable_tol": 1.0,
    "acceptable_constr_viol_tol": 1e-3,
    "acceptable_dual_inf_tol": 1.0,
    "acceptable_compl_inf_tol": 1e-3,
    "acceptable_obj_change_tol": 1e-4,
    "acceptable_iter": 10,
    "max_iter": 2000,
    "print_level": 0,
    "sb": "yes",
    # mjgait's own stop (StationaryStop), judged by the answer; not passed to IPOPT; off
    # except in the "near" profile
    "stationary_iter": 0,
    "stationary_obj_tol": 3e-5,
    "stationary_angle_tol_deg": 0.1,
    "stationary_reach": 0.01,
}

# Options that suit a warm start from a nearby solution (primal variables only).
WARM_OPTIONS: dict[str, object] = {
    "mu_init": 1e-4,
    "bound_push": 1e-6,
    "bound_frac": 1e-6,
}


# Options for a warm start that also carries the previous solve's multipliers.
DUAL_WARM_OPTIONS: dict[str, object] = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-9,
    "warm_start_bound_frac": 1e-9,
    "warm_start_slack_bound_push": 1e-9,
    "warm_start_slack_bound_frac": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
    "mu_init": 1e-6,
}


STATIONARY_KEYS = ("stationary_iter", "stationary_obj_tol", "stationary_angle_tol_deg", "stationary_reach")


@dataclass
class StationaryStop:
    """Stop a solve once its answer has stopped changing, whatever IPOPT's tail would do.

    At iteration k >= ``window`` it stops when J has varied by at most ``obj_tol``
    (relative) over iterations k-window..k, no joint angle at any node has moved by more than
    ``angle_tol_deg`` between k-window and k, and iterate k is feasible and stationary to
    the acceptable level (``acceptable_constr_viol_tol``, ``acceptable_dual_inf_tol``) --
    as long as J has stayed within ``reach`` (relative) of the start's: a solve whose J has
    left that band is a search across the problem, whose plateaus are not its end, and
    IPOPT's rule alone ends it.  ``window`` 0 (the default options) turns it off; the
    "near" profile turns it on.  The returned point is iterate k; the solution says
    ``termination == "stationary"`` and counts as converged.  Why: IPOPT's acceptable rule
    restarts its count whenever one iterate's dual infeasibility (kept near 1 by
    finite-difference kinks) or a step's transient defect crosses its level, so warm
    solves ran 10-15 iterations after J and the gait had settled (docs/performance.md)."""

    window: int = 0
    obj_tol: float = 3e-5
    angle_tol_deg: float = 0.1
    reach: float = 0.01
    constr_viol_tol: float = 1e-3
    dual_inf_tol: float = 1.0
    objective: list[float] = field(default_factory=list)
    angles: list[np.ndarray] = field(default_factory=list)

    @classmethod
    def take(cls, opts: dict) -> StationaryStop:
        """The rule of an option set, its keys removed from ``opts`` (IPOPT does not know them)."""
        values = [opts.pop(k) for k in STATIONARY_KEYS]
        if any(float(v) < 0 for v in values):
            raise ConfigError(f"stationary stop options must be >= 0, got {dict(zip(STATIONARY_KEYS, values))}")
        window, obj_tol, angle_tol, reach = values
        return cls(int(window), float(obj_tol), float(angle_tol), float(reach),
                   float(opts["acceptable_constr_viol_tol"]), float(opts["acceptable_dual_inf_tol"]))

    def met(self, obj: float, inf_pr: float, inf_du: float, angles: np.ndarray) -> bool:
        """Record one iterate; True when the answer is stationary at it."""
        if self.window <= 0:
            return False
        if self.objective and abs(obj - self.objective[0]) > self.reach * max(abs(self.objective[0]), 1e-12):
            self.window = 0  # a search, not a confirmation: IPOPT's rule from here on
            return False
        self.objective.append(obj)
        self.angles.append(np.degrees(angles))
        k = self.window
        if len(self.objective) <= k or inf_pr > self.constr_viol_tol or inf_du > self.dual_inf_tol:
            return False
        recent = self.objective[-k - 1:]
        if max(recent) - min(recent) > self.obj_tol * max(abs(obj), 1e-12):
            return False
        return float(np.abs(self.angles[-1] - self.angles[-k - 1]).max(initial=0.0)) <= self.angle_tol_deg

    def describe(self) -> str:
        return (f"J within {self.obj_tol:g} (relative) and every joint angle within {self.angle_tol_deg:g} deg "
                f"over the last {self.window} iterations, J within {self.reach:g} of the start's")


def angle_columns(ms: MultipleShooting) -> np.ndarray:
    """Indices of the hinge joints' angles among the node states (radians)."""
    mj = ms.model.mj
    cols = ms.layout.columns
    names = [mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(mj.njnt)
             if mj.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    return np.array([cols.index(f"q:{n}") for n in names if f"q:{n}" in cols], int)


COARSE_OPTIONS: dict[str, object] = {"acceptable_obj_change_tol": 1e-3, "acceptable_iter": 5}
"""A stage that only seeds the next (pattern tracking, coarser meshes): its noisy tail is
cut short (compliant model, 15 intervals: tracking 74-78 instead of 102 iterations at the
same J to 1e-3)."""

TIGHT_OPTIONS: dict[str, object] = {"acceptable_obj_change_tol": 1e-6, "max_iter": 1000}
"""Lower levels converged 100x tighter than the default (Problem 2's refinement stage)."""

NEAR_OPTIONS: dict[str, object] = {"stationary_iter": 4}
"""A solve started at a converged gait (the start library, ``--guess``): where its J stays
within 1 % of the start's, it is confirming or adjusting that answer and stops once J and
the gait are stationary (:class:`StationaryStop`).  The default solve from the library: 4
iterations instead of 18, J within 2e-5.  Not for a chain from a crude start, which crosses
plateaus the rule would take for the end (hence also the 1 % band): on every solve it
stopped the stride pattern's first cadence start at J 1.9650 (185 iterations; 1.9563
without it, 214) and the 50-interval stage at J 2.0375 after 48 iterations (1.8990 without
it, 130) -- docs/performance.md."""

ARM_OPTIONS: dict[str, object] = {
    "obj_scaling_factor": 100.0,  # J is O(1e-3..1e-2): its gradients would pass any tolerance
    "tol": 1e-6,
    "constr_viol_tol": 1e-6,
    "dual_inf_tol": 1e-4,
    "acceptable_tol": 1e-2,
    "acceptable_constr_viol_tol": 1e-5,
    "acceptable_dual_inf_tol": 1e-2,
    "acceptable_compl_inf_tol": 1e-2,
    "acceptable_obj_change_tol": 1e-5,
    "acceptable_iter": 10,
    "max_iter": 1500,
}
"""The arm (no contact, so little finite-difference noise): tighter than walking's, and
the acceptable rule stops once the objective has settled (relative change < 1e-5 for 10
iterations, feasible to 1e-5 of the state scale) instead of letting L-BFGS wander on."""

TOY_OPTIONS: dict[str, object] = {
    "hessian_approximation": "exact",
    "tol": 1e-9,  # the dual infeasibility floor is ~3e-10 (forward-difference Jacobian)
    "constr_viol_tol": 1e-11,
    "dual_inf_tol": 1e-9,
    "compl_inf_tol": 1e-9,
    "acceptable_tol": 1e-7,
    "acceptable_constr_viol_tol": 1e-9,
    "acceptable_dual_inf_tol": 1e-7,
    "acceptable_compl_inf_tol": 1e-7,
    "acceptable_obj_change_tol": 1e-12,
    "acceptable_iter": 5,
    "max_iter": 200,
}
"""The linear-quadratic toy (Problem 1): exact Hessian and tolerances near round-off, so
the lower level adds no error to x(1) that matters."""

PROFILES: dict[str, dict[str, object]] = {
    "default": {}, "coarse": COARSE_OPTIONS, "tight": TIGHT_OPTIONS, "near": NEAR_OPTIONS, "arm": ARM_OPTIONS,
    "toy": TOY_OPTIONS,
}
"""Named option sets, each applied over :data:`DEFAULT_OPTIONS` by :func:`solve`."""


def options(profile: str = "default", **overrides) -> dict[str, object]:
    """The options of a named profile with ``overrides`` on top (``max_iter=...``)."""
    if profile not in PROFILES:
        raise ConfigError(f"unknown solver profile {profile!r}; known: {', '.join(PROFILES)}")
    return {**PROFILES[profile], **overrides}


@dataclass
class Progress:
    """Per-iteration record kept by the solver and shown to the user."""

    iteration: list[float] = field(default_factory=list)
    objective: list[float] = field(default_factory=list)
    inf_pr: list[float] = field(default_factory=list)
    inf_du: list[float] = field(default_factory=list)
    mu: list[float] = field(default_factory=list)
    wall_s: list[float] = field(default_factory=list)

    def as_dict(self) -> dict[str, list[float]]:
        return {k: list(v) for k, v in self.__dict__.items()}


IterationCallback = Callable[[int, dict, MultipleShooting, np.ndarray], None]


class _Nlp:
    """The object cyipopt calls; forwards to the transcription and records progress."""

    def __init__(self, ms: MultipleShooting, progress: Progress, t0: float, print_every: int,
                 callback: IterationCallback | None, stream, stop: StationaryStop | None = None):
        self.ms = ms
        self.stop = stop
        self.stopped = False  # the stationary rule ended the solve
        self._angles = angle_columns(ms) if stop is not None and stop.window > 0 else None
        self.progress = progress
        self.t0 = t0
        self.print_every = print_every
        self.callback = callback
        self.stream = stream
        self.last_y: np.ndarray | None = None
        self._y_seen: np.ndarray | None = None
        self.callback_s = 0.0  # wall time inside these callbacks; the rest of a solve is IPOPT's
        self.interrupted = False  # set by Ctrl-C: the next iteration tells IPOPT to stop

    def _timed(self, fn, *args):
        t = time.perf_counter()
        try:
            return fn(*args)
        finally:
            self.callback_s += time.perf_counter() - t

    def objective(self, y):
        self._y_seen = y
        return self._timed(self.ms.objective, y)

    def gradient(self, y):
        self._y_seen = y
        return self._timed(self.ms.gradient, y)

    def constraints(self, y):
        self._y_seen = y
        return self._timed(self.ms.constraints, y)

    def jacobianstructure(self):
        return self.ms.jacobian_structure()

    def jacobian(self, y):
        self._y_seen = y
        return self._timed(self.ms.jacobian, y)

    def hessianstructure(self):
        return self.ms.hessian_structure()

    def hessian(self, y, lagrange, obj_factor):
        self._y_seen = y
        return self._timed(self.ms.hessian, y, obj_factor, lagrange)

    def intermediate(self, alg_mod, iter_count, obj_value, inf_pr, inf_du, mu, d_norm,
                     regularization_size, alpha_du, alpha_pr, ls_trials):
        t_in = time.perf_counter()
        try:
            return self._intermediate(iter_count, obj_value, inf_pr, inf_du, mu)
        finally:
            self.callback_s += time.perf_counter() - t_in

    def _intermediate(self, iter_count, obj_value, inf_pr, inf_du, mu):
        wall = time.perf_counter() - self.t0
        p = self.progress
        p.iteration.append(iter_count)
        p.objective.append(obj_value)
        p.inf_pr.append(inf_pr)
        p.inf_du.append(inf_du)
        p.mu.append(mu)
        p.wall_s.append(wall)
        if self.print_every and (iter_count % self.print_every == 0):
            print(f"  iter {iter_count:4d}  objective {obj_value:11.5g}  inf_pr {inf_pr:8.2e}  "
                  f"inf_du {inf_du:8.2e}  {wall:6.1f} s", file=self.stream, flush=True)
        if self.callback is not None and self._y_seen is not None:
            info = {"iteration": iter_count, "objective": obj_value, "inf_pr": inf_pr,
                    "inf_du": inf_du, "mu": mu, "wall_s": wall}
            self.callback(iter_count, info, self.ms, self._y_seen)
        if self._angles is not None and self._y_seen is not None and not self.interrupted:
            X = self.ms.unpack(self._y_seen)[0]
            self.stopped = self.stop.met(obj_value, inf_pr, inf_du, X[:, self._angles])
        return not (self.interrupted or self.stopped)


@contextlib.contextmanager
def _stop_on_interrupt(nlp_obj: _Nlp):
    """While IPOPT runs, Ctrl-C asks it to stop at the end of the current iteration (IPOPT
    swallows a KeyboardInterrupt raised inside its callbacks); a second Ctrl-C interrupts
    at once.  SIGTERM does the same where the command line made it an interruption
    (:func:`mjgait.errors.terminate_as_interrupt`).  Outside the main thread, or for a
    signal that is ignored, nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    signals = [s for s in (signal.SIGINT,) if signal.getsignal(s) not in (signal.SIG_IGN, None)]  # `cmd &` jobs
    if signal.getsignal(signal.SIGTERM) is terminate_as_interrupt:
        signals.append(signal.SIGTERM)

    def handler(signum, frame):
        if nlp_obj.interrupted:
            raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt
        nlp_obj.interrupted = signum

    previous = {s: signal.signal(s, handler) for s in signals}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def solve(problem: Problem | MultipleShooting, guess: Guess, *, options: dict | None = None,
          warm: bool = False, nthread: int | None = None, print_every: int = 10,
          callback: IterationCallback | None = None, stream=None, meta: dict | None = None) -> Solution:
    """Solve from a guess.  ``warm`` adds options suited to starting near a solution."""
    owned = not isinstance(problem, MultipleShooting)
    ms = MultipleShooting(problem, nthread=nthread) if owned else problem
    try:
        return _solve(ms, guess, options=options, warm=warm, print_every=print_every, callback=callback,
                      stream=stream, meta=meta)
    finally:
        if owned:  # stop its worker threads now, also on Ctrl-C, not at interpreter exit
            ms.close()


def _solve(ms: MultipleShooting, guess: Guess, *, options, warm, print_every, callback, stream, meta) -> Solution:
    stream = stream or sys.stdout
    guess = ms.initial_guess(guess)  # a guess on another mesh carried over (mjgait.ocp.remesh)
    y0 = ms.initial_point(guess)
    lo, hi = ms.bounds()
    cl, cu = ms.constraint_bounds()
    opts = dict(DEFAULT_OPTIONS)
    if warm:
        opts.update(WARM_OPTIONS)
    opts.update(options or {})
    stop = StationaryStop.take(opts)
    progress = Progress()
    t0 = time.perf_counter()
    nlp_obj = _Nlp(ms, progress, t0, print_every, callback, stream, stop)
    nlp = cyipopt.Problem(n=ms.n, m=ms.m, problem_obj=nlp_obj, lb=lo, ub=hi, cl=cl, cu=cu)
    mult = guess.multipliers
    dual = warm and bool(mult) and all(k in mult and len(mult[k]) == n
                                       for k, n in (("g", ms.m), ("x_L", ms.n), ("x_U", ms.n)))
    if dual:
        mult = ms.complete_multipliers(y0, mult)
    hessian = opts["hessian_approximation"]
    if hessian == BLOCK_BFGS and not dual:
        hessian = opts["hessian_approximation"] = "limited-memory"  # see BLOCK_BFGS: needs a dual warm start
    if hessian == BLOCK_BFGS:  # ours: IPOPT sees an explicit ("exact") Hessian
        opts["hessian_approximation"] = "exact"
        blocks = mult.get("hessian")
        ms.start_block_bfgs(blocks if blocks is not None and blocks.shape == ms.bfgs_shape else None)
    else:
        ms.bfgs = None
    for k, v in opts.items():
        nlp.add_option(k, v)
    if dual:
        for k, v in DUAL_WARM_OPTIONS.items():
            if k not in (options or {}):
                nlp.add_option(k, v)
        with _stop_on_interrupt(nlp_obj):
            y, info = nlp.solve(y0, lagrange=mult["g"], zl=mult["x_L"], zu=mult["x_U"])
    else:
        with _stop_on_interrupt(nlp_obj):
            y, info = nlp.solve(y0)
    if nlp_obj.interrupted:
        raise Terminated if nlp_obj.interrupted == signal.SIGTERM else KeyboardInterrupt
    wall = time.perf_counter() - t0
    # Where the time went: model evaluations (parallel) vs IPOPT itself (serial).
    timing = {"callbacks_s": nlp_obj.callback_s, "ipopt_s": max(wall - nlp_obj.callback_s, 0.0)}
    meta = {**(meta or {}), "timing": timing, "hessian": hessian}
    status = int(info["status"])
    message = info["status_msg"].decode() if isinstance(info["status_msg"], bytes) else str(info["status_msg"])
    stationary = nlp_obj.stopped and status == 5  # IPOPT's "user requested stop" after our rule
    if stationary:
        message = f"stationary: {stop.describe()}"
    sol = package(ms, y, status=status, message=message, iterations=len(progress.iteration) - 1,
                  wall_s=wall, history=progress.as_dict(), meta=meta, stationary=stationary)
    sol.multipliers = {"g": np.asarray(info["mult_g"]), "x_L": np.asarray(info["mult_x_L"]),
                       "x_U": np.asarray(info["mult_x_U"])}
    if ms.bfgs is not None:  # what the Hessian model learnt starts the next warm solve
        sol.multipliers["hessian"] = ms.bfgs.B.copy()
    if print_every:
        rule = "answer stationary" if sol.termination == "stationary" else IPOPT_STATUS.get(status, status)
        print(f"  {'converged' if sol.success else 'NOT converged'}: {rule} "
              f"after {sol.iterations} iterations, {wall:.1f} s, cost {sol.cost:.5g}, "
              f"max defect {sol.max_defect:.2e}", file=stream, flush=True)
    return sol


def package(ms: MultipleShooting, y: np.ndarray, *, status: int, message: str, iterations: int,
            wall_s: float, history: dict | None = None, meta: dict | None = None,
            stationary: bool = False) -> Solution:
    """Evaluate the final point and build the Solution (the point IPOPT returned).
    ``stationary``: the :class:`StationaryStop` rule ended the solve (IPOPT's status 5),
    a converged solve."""
    ev = ms.evaluate(y)
    defects = ms.defects(y)
    scaled = defects / ms.sx
    termination = "stationary" if stationary else \
        {0: "tolerance", 1: "acceptable level"}.get(status, IPOPT_STATUS.get(status, str(status)))
    per = ms.problem.periodicity
    return Solution(
        success=status in (0, 1) or stationary, status=status, message=message, iterations=max(iterations, 0),
        wall_s=wall_s, X=ev.traj.X.copy(), U=ev.traj.U.copy(), T=ev.traj.T,
        samples=ev.traj.samples.copy(), columns=ms.layout.columns, cost=float(ev.cost),
        cost_terms=dict(ev.parts), max_defect=float(np.abs(defects).max()),
        max_defect_scaled=float(np.abs(scaled).max()), substeps=ms.S, model_name=ms.model.name,
        termination=termination, history=history or {}, meta=dict(meta or {}),
        mirror_columns=None if per is None or per.sample_perm is None else [int(i) for i in per.sample_perm],
        column_advance={} if per is None else {int(k): float(v) for k, v in per.sample_advance.items()},
    )
