"""How the walking bilevel studies report their estimate (mjgait.studies.identify)."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from mjgait.bilevel import BilevelResult, CheckpointStore
from mjgait.errors import CheckpointError, ConfigError
from mjgait.studies import identify
from mjgait.studies.identify import _estimates, pick_target, weights_at_bounds

W_TRUE = np.array([10.0, 4.0, 30.0, 2.0])


def _result(mean_success: bool) -> BilevelResult:
    return BilevelResult(w=np.array([10.5, 4.0, 30.0, 2.0]), e=1e-5, success=True, message="maxiter",
                         generations=3, evaluations=24, failures=0, wall_s=1.0, history=[], records=[],
                         payload="best.npz", seed=1, out_dir=Path("."),
                         mean_w=np.array([10.1, 4.0, 30.0, 2.0]), mean_e=2e-5 if mean_success else math.nan,
                         mean_success=mean_success, mean_payload="mean.npz" if mean_success else None,
                         runs=[{"run": 0, "best_e": 3e-3}, {"run": 1, "best_e": 1e-5}], chosen_run=1)


def test_converged_mean_is_the_estimate_and_both_are_listed():
    out = _estimates(_result(True), W_TRUE)
    assert out["estimate"] == "distribution mean"
    assert out["w"] == pytest.approx([10.1, 4.0, 30.0, 2.0]) and out["e"] == 2e-5
    assert out["weight_error"] == pytest.approx(0.1)
    assert out["weight_error_best_evaluation"] == pytest.approx(0.5)
    assert out["e_best_evaluation"] == 1e-5 and out["distribution_mean_converged"] is True
    assert out["chosen_run"] == 1 and [r["run"] for r in out["runs"]] == [0, 1]  # restarts are reported


def test_failed_mean_falls_back_to_the_best_evaluation():
    out = _estimates(_result(False), W_TRUE)
    assert out["estimate"] == "best evaluation"
    assert out["w"] == pytest.approx([10.5, 4.0, 30.0, 2.0]) and out["e"] == 1e-5
    assert out["weight_error"] == pytest.approx(0.5)
    assert out["distribution_mean_converged"] is False


def test_without_true_weights_no_weight_error():
    assert "weight_error" not in _estimates(_result(True), None)


def test_weights_at_bounds_are_named():
    lo, hi = (0.1, 0.1, 0.1, 0.1), (200.0, 200.0, 200.0, 200.0)
    hits = weights_at_bounds([199.9, 81.3, 0.1005, 150.0], lo, hi)
    assert hits == {"w1_com_bos": "upper", "w3_jerk_x": "lower"}
    assert weights_at_bounds([10.0, 4.4, 31.5, 2.2], lo, hi) == {}


def test_target_is_the_converged_candidate_of_lowest_j():
    cands = [{"start": "fixed start", "success": True, "J": 0.5008, "message": ""},
             {"start": "built-in guess", "success": True, "J": 0.4449, "message": ""},
             {"start": "other", "success": False, "J": 0.1, "message": "max_iter"}]
    assert pick_target(cands)["start"] == "built-in guess"  # a lower J that did not converge does not count
    with pytest.raises(ConfigError, match="did not converge from any start"):
        pick_target([{**c, "success": False} for c in cands])


def test_make_target_copies_the_chosen_solve_and_records_the_choice(tmp_path, monkeypatch):
    costs = {"fixed_start": 0.50, "built-in_guess": 0.44}

    class FakeSolution:
        success, iterations, message = True, 7, "Optimal Solution Found."

        def __init__(self, cost):
            self.cost = cost

    def fake_predict(job, cost, weights):
        job.out.mkdir(parents=True)
        (job.out / "solution.npz").write_text(job.out.name)  # marks which solve it came from
        return FakeSolution(costs[job.out.name]), {}

    monkeypatch.setattr(identify, "predict", fake_predict)
    (tmp_path / "target").mkdir()  # left by an interrupted attempt
    job = identify.WalkingJob(out=tmp_path / "target", n_intervals=6, print_every=0)
    identify._make_target(tmp_path / "target", [1.0, 2.0, 3.0, 4.0], tmp_path / "start", job, io.StringIO())
    assert (tmp_path / "target" / "solution.npz").read_text() == "built-in_guess"
    choice = json.loads((tmp_path / "target" / identify.TARGET_CHOICE).read_text())
    assert choice["chosen"] == "built-in guess" and choice["J"] == 0.44
    assert [c["J"] for c in choice["candidates"]] == [0.50, 0.44]


class _Solve:
    """A stand-in lower level: each start gives a fixed (J, converged) result."""

    def __init__(self, results: dict[str, tuple[float, bool]]):
        self.results, self.calls = results, []

    def __call__(self, path: str):
        self.calls.append(path)
        cost, success = self.results[path]
        return type("Sol", (), {"cost": cost, "success": success, "iterations": 10, "start": path})()


def test_lowest_j_solve_keeps_the_converged_solve_of_lowest_cost():
    solve = _Solve({"best": (0.52, True), "target": (0.47, True), "fixed": (0.40, True)})
    sol, iterations = identify.lowest_j_solve(solve, ["best", "target"], "fixed")
    assert sol.start == "target" and iterations == 20
    assert solve.calls == ["best", "target"]  # the fallback is not solved while a start converged
    solve = _Solve({"best": (0.52, True), "target": (0.30, False), "fixed": (0.40, True)})
    assert identify.lowest_j_solve(solve, ["best", "target"], "fixed")[0].start == "best"  # unconverged J ignored


def test_lowest_j_solve_falls_back_only_when_no_start_converged():
    solve = _Solve({"best": (0.52, False), "target": (0.47, False), "fixed": (0.60, True)})
    sol, iterations = identify.lowest_j_solve(solve, ["best", "target"], "fixed")
    assert sol.start == "fixed" and iterations == 30
    solve = _Solve({"best": (0.52, False), "fixed": (0.60, False)})
    sol, _ = identify.lowest_j_solve(solve, ["best", "best"], "fixed")  # a repeated start is solved once
    assert sol.start == "fixed" and not sol.success and solve.calls == ["best", "fixed"]
    assert identify.lowest_j_solve(_Solve({"fixed": (0.6, True)}), [], "fixed")[0].start == "fixed"
    with pytest.raises(ConfigError, match="at least one start"):
        identify.lowest_j_solve(solve, [], None)


def _record(folder, fitness, resume=False, force=False):
    """What a study does before its first evaluation: guard the lower level's settings."""
    CheckpointStore(folder, resume=resume, force=force).guard(identify.LOWER_LEVEL,
                                                               identify._lower_level_settings(fitness))


def test_a_resumed_run_must_use_the_same_lower_level(tmp_path):
    fitness = identify.GaitFitness(target="t.npz", store="s", start="a.npz", reference_start="t.npz")
    _record(tmp_path, fitness)
    (tmp_path / "checkpoint.pkl").write_bytes(b"")
    moved = identify.GaitFitness(target="/elsewhere/t.npz", store="/elsewhere/s", start="/elsewhere/a.npz",
                                 reference_start="/elsewhere/t.npz")
    _record(tmp_path, moved, resume=True)  # same settings, other paths: fine
    other = identify.GaitFitness(target="t.npz", store="s", start="a.npz", n_intervals=25)
    with pytest.raises(CheckpointError, match="n_intervals: 15 then, 25 now.*reference_start: True then"):
        _record(tmp_path, other, resume=True)
    saved = json.loads((tmp_path / identify.LOWER_LEVEL).read_text())
    assert saved["n_intervals"] == 15 and saved["reference_start"] is True  # not overwritten by the refusal
    _record(tmp_path, other, force=True)  # --force: the new settings are recorded
    assert json.loads((tmp_path / identify.LOWER_LEVEL).read_text())["n_intervals"] == 25


def test_lower_level_starts_map_to_the_fitness_fields():
    ref = Path("out/target/solution.npz")
    assert identify._start_fields("both", ref) == {"warm_from_best": True, "reference_start": str(ref)}
    assert identify._start_fields("best", ref) == {"warm_from_best": True, "reference_start": None}
    assert identify._start_fields("reference", ref) == {"warm_from_best": False, "reference_start": str(ref)}
    with pytest.raises(ConfigError, match="unknown lower-level starts 'target'"):
        identify._start_fields("target", ref)


def test_an_unknown_starts_name_is_refused_before_the_output_folder_is_made(tmp_path):
    with pytest.raises(ConfigError, match="unknown lower-level starts"):
        identify.run_synthetic(tmp_path / "out", starts="target", stream=io.StringIO())
    assert not (tmp_path / "out").exists()


def test_a_bad_refine_generations_is_refused_before_the_output_folder_is_made(tmp_path):
    for bad in (-1, 2.5, True):
        with pytest.raises(ConfigError, match="refine_generations must be a whole number"):
            identify.run_synthetic(tmp_path / "out", refine_generations=bad, stream=io.StringIO())
    assert not (tmp_path / "out").exists()


def test_a_resume_with_another_lower_level_tolerance_is_refused(tmp_path):
    fitness = identify.GaitFitness(target="t.npz", store="s", start="a.npz", reference_start="t.npz")
    _record(tmp_path, fitness)
    (tmp_path / "checkpoint.pkl").write_bytes(b"")
    tight = identify.GaitFitness(target="t.npz", store="s", start="a.npz", reference_start="t.npz",
                                 obj_change_tol=1e-6)
    with pytest.raises(CheckpointError, match="obj_change_tol: None then, 1e-06 now"):
        _record(tmp_path, tight, resume=True)


def _tiny_solution() -> identify.Solution:
    """A real (if tiny) Solution, so saving and loading it is exercised for real."""
    return identify.Solution(success=True, status=1, message="converged", iterations=479, wall_s=1.0,
                             X=np.zeros((3, 2)), U=np.zeros((2, 1)), T=0.5, samples=np.zeros((4, 2)),
                             columns=("a", "b"), cost=0.445, cost_terms={"effort": 0.445}, max_defect=1e-6,
                             max_defect_scaled=1e-6, substeps=2, model_name="tiny")


class _FakeEvaluation:
    """Stands in for GaitFitness.__call__: records the fitness it ran as and writes a solution."""

    def __init__(self, success: bool):
        self.success, self.calls = success, []

    def __call__(self, fitness, w, warm_start):
        self.calls.append((fitness, np.asarray(w).tolist(), warm_start))
        store = Path(fitness.store)
        store.mkdir(parents=True, exist_ok=True)
        path = _tiny_solution().save(store / "w_x.npz")
        return identify.Evaluation(e=2e-5, success=self.success, iterations=479, wall_s=1.0,
                                   message="converged" if self.success else "Maximum iterations", payload=str(path))


def test_the_refinement_target_is_the_tight_lower_level_at_w_star_from_the_first_target(tmp_path, monkeypatch):
    fake = _FakeEvaluation(success=True)
    monkeypatch.setattr(identify.GaitFitness, "__call__", lambda self, w, warm: fake(self, w, warm))
    first = tmp_path / "target" / "solution.npz"
    fitness = identify.GaitFitness(target=str(first), store=str(tmp_path / "evaluations"), start="a.npz",
                                   warm_from_best=True, reference_start=None)
    tight = identify.dataclasses.replace(fitness, obj_change_tol=1e-6, target=str(tmp_path / "refine/target/solution.npz"))
    identify._refined_target(tmp_path / "refine" / "target", tight, first, W_TRUE, io.StringIO())
    (ran, w, warm), = fake.calls
    assert w == W_TRUE.tolist() and warm is None
    # solved from the first target only, against it, with the tight tolerance
    assert (ran.reference_start, ran.target, ran.warm_from_best, ran.obj_change_tol) == (str(first), str(first), False, 1e-6)
    saved = identify.Solution.load(tmp_path / "refine/target/solution.npz")  # arrays and metadata both there
    assert saved.cost == 0.445 and saved.X.shape == (3, 2) and saved.model_name == "tiny"
    record = json.loads((tmp_path / "refine/target" / identify.TARGET_CHOICE).read_text())
    assert record["e_against_first_target"] == 2e-5 and record["iterations"] == 479 and record["J"] == 0.445
    identify._refined_target(tmp_path / "refine" / "target", tight, first, W_TRUE, io.StringIO())
    assert len(fake.calls) == 1  # an existing refinement target is reused (a resumed run)


def test_an_unconverged_refinement_target_is_refused_and_not_kept(tmp_path, monkeypatch):
    fake = _FakeEvaluation(success=False)
    monkeypatch.setattr(identify.GaitFitness, "__call__", lambda self, w, warm: fake(self, w, warm))
    tight = identify.GaitFitness(target="t.npz", store="s", obj_change_tol=1e-6)
    with pytest.raises(ConfigError, match="re-solved at w\\* did not converge \\(Maximum iterations\\)"):
        identify._refined_target(tmp_path / "refine" / "target", tight, tmp_path / "t.npz", W_TRUE, io.StringIO())
    assert not (tmp_path / "refine" / "target").exists()


def test_the_summary_reports_the_refined_estimate_and_keeps_the_first_stage(tmp_path):
    first = _result(True)
    ref = BilevelResult(w=np.array([10.05, 4.0, 30.0, 2.0]), e=3e-6, success=True, message="maxiter",
                        generations=25, evaluations=200, failures=1, wall_s=9.0, history=[], records=[],
                        payload="b.npz", seed=1, out_dir=tmp_path, mean_w=np.array([10.02, 4.0, 30.0, 2.0]),
                        mean_e=2e-6, mean_success=True, mean_payload="m.npz", runs=[{"run": 0}], chosen_run=0)
    (tmp_path / "target").mkdir()
    (tmp_path / "target" / identify.TARGET_CHOICE).write_text(json.dumps({"iterations": 479}))
    summary = {"problem": "synthetic", **_estimates(first, W_TRUE), "generations": 3, "evaluations": 24,
               "failures": 0, "wall_s": 1.0, "success": True, "message": "maxiter", "seed": 1}
    out = identify._with_refinement(summary, first, ref, W_TRUE, tmp_path)
    assert out["w"] == pytest.approx([10.02, 4.0, 30.0, 2.0]) and out["weight_error"] == pytest.approx(0.02)
    assert out["e"] == 2e-6 and out["estimate"] == "distribution mean"
    assert out["first_stage"]["weight_error"] == pytest.approx(0.1) and out["first_stage"]["evaluations"] == 24
    assert (out["generations"], out["evaluations"], out["failures"], out["wall_s"]) == (28, 224, 1, 10.0)
    assert out["refinement"]["target"] == {"iterations": 479} and out["refinement"]["evaluations"] == 200
    assert out["seed"] == 1 and out["message"] == "refinement: maxiter"


@pytest.mark.parametrize("tol", [None, 1e-6])
def test_the_fitness_hands_its_tolerance_to_ipopt(tol, monkeypatch):
    seen = {}

    class Stop(Exception):
        pass

    def fake_solve(prob, guess, **kw):
        seen.update(kw["options"])
        raise Stop

    start = type("Start", (), {"n_intervals": 15, "as_guess": lambda self, with_multipliers: self,
                               "resampled": lambda self, n: self})()
    monkeypatch.setattr(identify, "solve", fake_solve)
    monkeypatch.setattr(identify.Solution, "load", staticmethod(lambda p: start))
    fitness = identify.GaitFitness(target="t.npz", store="s", reference_start="t.npz", warm_from_best=False,
                                   max_iter=1000, obj_change_tol=tol)
    with pytest.raises(Stop):
        fitness(np.array([10.0, 4.0, 30.0, 2.0]), None)
    assert seen["max_iter"] == 1000
    assert seen.get("acceptable_obj_change_tol") == tol  # absent: the solver's default (1e-4)


def test_force_removes_the_studys_products_and_resume_keeps_them(tmp_path):
    out = tmp_path / "out"
    (out / "target").mkdir(parents=True)
    (out / "target" / "solution.npz").write_bytes(b"old target")
    (out / "refine" / "target").mkdir(parents=True)
    (out / identify.LOWER_LEVEL).write_text("{}")
    (out / "checkpoint.pkl").write_bytes(b"")
    (out / "notes.txt").write_text("mine")
    with pytest.raises(CheckpointError, match="--resume to continue it or --force"):
        identify._open(out, resume=False, force=False)
    identify._open(out, resume=True, force=False)
    assert (out / "target" / "solution.npz").exists() and (out / "refine").exists()
    identify._open(out, resume=False, force=True)
    # a forced new run solves its start and target afresh, under its own settings
    assert not (out / "target").exists() and not (out / "refine").exists() and not (out / identify.LOWER_LEVEL).exists()
    assert (out / "notes.txt").read_text() == "mine"  # only the study's own products go
    assert identify.LOWER_LEVEL in identify.STUDY_PRODUCTS and identify.REFINE_DIR in identify.STUDY_PRODUCTS


@pytest.mark.parametrize("cost, n", [("J4", 1), ("J6", 8), ("J8", 2), ("J11", 4), ("J13", 12)])
def test_problem_3_identifies_any_cost_with_parameters(cost, n, monkeypatch):
    """The lower level walks the named cost with the upper level's parameters; its start and
    box are the seed's (J11: the wide box), one name per parameter."""
    start, (lo, hi), names = identify.experimental_defaults(cost)
    assert len(start) == len(lo) == len(hi) == len(names) == n
    assert all(a <= s <= b for s, a, b in zip(start, lo, hi, strict=True))
    seen = {}

    class Stop(Exception):
        pass

    def fake_problem(model, cost_fn, **kw):
        seen["cost"] = cost_fn
        raise Stop

    monkeypatch.setattr(identify, "walking_problem", fake_problem)
    fitness = identify.GaitFitness(target="t.npz", store="s", cost=cost)
    with pytest.raises(Stop):
        fitness(np.asarray(start), None)
    expected = identify.make_cost(cost, list(start))
    assert [(w, type(t).__name__) for w, t in seen["cost"].terms] == [(w, type(t).__name__) for w, t in expected.terms]
    settings = identify._lower_level_settings(fitness)
    assert settings.get("cost") == (None if cost == "J11" else cost)  # J11 checkpoints keep their settings


@pytest.mark.parametrize("cost, match", [("J2", "no parameters to identify"), ("J99", "unknown cost")])
def test_problem_3_refuses_a_cost_without_parameters(tmp_path, cost, match):
    ref = tmp_path / "ref.csv"
    ref.write_text("x\n")
    with pytest.raises(ConfigError, match=match):
        identify.run_experimental(tmp_path / "out", ref, cost=cost, stream=io.StringIO())
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def j4_target(tmp_path_factory):
    """The gait J4 walks with p = 3 (6 intervals of J4_SUBSTEPS physics steps): a synthetic
    target for J4's exponent."""
    from mjgait.studies import jobs as walking

    out = tmp_path_factory.mktemp("j4") / "target"
    target, _ = walking.predict(walking.WalkingJob(out=out, n_intervals=6, substeps=J4_SUBSTEPS, variant=J4_VARIANT,
                                                   print_every=0, nthread=2), "J4", [3.0], stream=io.StringIO())
    assert target.success
    return str(out / "solution.npz")


J4_SUBSTEPS = 25
J4_VARIANT = "rigid"
"""The method's test problem: the rigid-tendon model, 6 intervals of 25 physics steps (the
default step).  On the default compliant model (revision 2) this small problem's e(p) is no
test of the method: e is ~0 at p = 3 and 0.3-0.6 on plateaus from p = 3.3 to 4.2 (lower
levels that stop on near-equal gaits), where the rigid model's e falls toward p = 3 (0.57 at
4.05, 0.15 at 3.74, 0.04 at 3.29).  (At 12 steps per interval the rigid model's e has a
spurious low at p = 4.2, and 8 steps take 1300 iterations to the target.)"""


def _j4_fitness(path: str, tmp_path) -> identify.GaitFitness:
    return identify.GaitFitness(target=path, store=str(tmp_path / "evals"), start=path, warm_from_best=False,
                                reference_start=path, n_intervals=6, substeps=J4_SUBSTEPS, variant=J4_VARIANT,
                                cost="J4")


def test_the_generalised_identification_recovers_j4s_exponent(tmp_path, j4_target):
    """Problem 2's method for a second cost: the gait J4 walks with p = 3 is the target;
    CMA-ES over p alone, started at p = 4, each lower level a coarse walking solve
    (6 intervals) started from the target, comes within 0.25 of p = 3 in two generations
    of four (e is 0 at p = 3 by construction, ~0.5 at p = 2 and 4, ~11 at 6)."""
    from mjgait.bilevel import ProcessExecutor, optimize

    (lo,), (hi,) = identify.experimental_defaults("J4")[1]
    with ProcessExecutor(2) as ex:
        res = optimize(_j4_fitness(j4_target, tmp_path), [lo], [hi], tmp_path / "search", w0=[4.0], sigma0=0.5,
                       popsize=4, maxiter=2, seed=1, warm_start=j4_target, names=["p"], executor=ex, verbose=False,
                       evaluate_mean=False)
    assert res.evaluations == 8
    assert abs(res.w[0] - 3.0) < 0.25, res.w


def _residual_fitness(w, warm_start):
    """A stand-in lower level with e's residual vector: zero at W_TRUE (log scale)."""
    from mjgait.bilevel import Evaluation

    x = np.log(w) - np.log(W_TRUE)
    r = np.concatenate([x + 0.2 * x ** 2, [0.3 * x[0] * x[1]]])
    return Evaluation(e=float(r @ r), success=True, iterations=4, payload=str(warm_start), residuals=r)


@pytest.mark.parametrize("strategy", ["local", "cma+local"])
def test_each_strategy_reports_its_estimate_stop_and_intervals(tmp_path, strategy):
    from mjgait.bilevel import SerialExecutor

    lo, hi = [0.1] * 4, [200.0] * 4
    with SerialExecutor() as ex:
        res = identify._search(_residual_fitness, lo, hi, tmp_path, strategy=strategy, w0=np.array([3.0, 12.0, 9.0, 6.0]),
                               warm="start.npz", names=list(identify.WEIGHT_NAMES), executor=ex, resume=False,
                               force=False, callback=None, stream=io.StringIO(),
                               cma={"sigma0": 1.0, "popsize": 6, "maxiter": 8, "seed": 2, "restarts": 0})
    out = _estimates(res, W_TRUE)
    assert out["estimate"] == "local least squares" and out["weight_error"] < 1e-3
    assert out["stop"].startswith(("ftol", "xtol", "gtol")) and res.converged
    assert [iv["name"] for iv in out["intervals"]] == list(identify.WEIGHT_NAMES)
    if strategy == "cma+local":  # the local stage starts where CMA-ES ended, in its own folder
        first = res.local["first_stage"]
        assert first["strategy"] == "cma" and first["evaluations"] == 48
        assert (tmp_path / identify.LOCAL_DIR / "result.json").is_file() and (tmp_path / "result.json").is_file()
        assert res.evaluations == first["evaluations"] + json.loads(
            (tmp_path / identify.LOCAL_DIR / "result.json").read_text())["evaluations"]


def test_cma_local_resumed_after_the_handover_starts_its_local_stage(tmp_path):
    """Killed after CMA-ES handed over but before the local stage saved a checkpoint, the
    run resumes: CMA-ES's checkpoint is complete, the local stage starts afresh and ends
    where the uninterrupted run ends."""
    import shutil

    from mjgait.bilevel import SerialExecutor

    lo, hi = [0.1] * 4, [200.0] * 4
    kw = dict(strategy="cma+local", w0=np.array([3.0, 12.0, 9.0, 6.0]), warm="start.npz",
              names=list(identify.WEIGHT_NAMES), force=False, callback=None, stream=io.StringIO(),
              cma={"sigma0": 1.0, "popsize": 6, "maxiter": 8, "seed": 2, "restarts": 0})
    with SerialExecutor() as ex:
        full = identify._search(_residual_fitness, lo, hi, tmp_path / "full", executor=ex, resume=False, **kw)
    shutil.copytree(tmp_path / "full", tmp_path / "cut")
    shutil.rmtree(tmp_path / "cut" / identify.LOCAL_DIR)  # the kill came before the local stage's first save
    with SerialExecutor() as ex:
        again = identify._search(_residual_fitness, lo, hi, tmp_path / "cut", executor=ex, resume=True, **kw)
    assert again.w.tolist() == full.w.tolist() and again.e == full.e


def test_an_unknown_strategy_is_refused_before_any_work(tmp_path):
    with pytest.raises(ConfigError, match=r"cma, local, cma\+local"):
        identify.run_synthetic(tmp_path / "out", strategy="newton", stream=io.StringIO())
    assert not (tmp_path / "out").exists()


def test_bounds_are_checked_by_the_costs_own_parameter_names():
    """A one-parameter cost (J4's exponent) at its upper bound: named p, not J11's first weight."""
    summary = {"w": [19.9], "parameters": ["p"]}
    identify._warn_bounds(summary, [1.0], [20.0], io.StringIO())
    assert summary["weights_at_bounds"] == {"p": "upper"}
    assert weights_at_bounds([5.0], [1.0], [20.0], names=("p",)) == {}


def test_lower_levels_that_never_moved_are_counted_and_warned_of():
    from mjgait.bilevel import Record

    recs = [Record(1, i, np.array([p]), 19.3, 19.3, True, it, 1.0, "") for i, (p, it) in
            enumerate([(15.0, 0), (17.0, 0), (5.0, 443), (9.0, 0)])]
    recs[3] = Record(1, 3, np.array([9.0]), math.nan, 30.0, False, 0, 1.0, "failed")  # a failure is not counted
    summary, log = {}, io.StringIO()
    identify._warn_unmoved(summary, type("R", (), {"records": recs})(), log)
    assert summary["unmoved_evaluations"] == 2
    assert "2 of 4 lower levels ended where they started" in log.getvalue()


def test_problem_2_says_when_its_target_is_not_the_lowest_j_gait_at_w_star(tmp_path, j4_target):
    """Issue 29: a search can reach a gait that, re-solved at w*, has a lower J than the target
    (the target is one optimum of several); the summary's target_check says so."""
    from mjgait.ocp import Solution, solve
    from mjgait.walking import walking_problem

    fitness = _j4_fitness(j4_target, tmp_path)
    ok = identify.check_target(fitness, [3.0], j4_target, tmp_path / "check1", io.StringIO())
    assert ok["target_is_lowest"] and ok["e_of_that_gait"] < 1e-3, ok
    # a worse target, another gait: the same problem stopped after 2 iterations from a perturbed start
    from mjgait.costs import make_cost
    from mjgait.model import load_gait
    from mjgait.variants import GAIT_VARIANTS

    model = load_gait(edits=GAIT_VARIANTS[J4_VARIANT])
    prob = walking_problem(model, make_cost("J4", [3.0]), speed=1.3, n_intervals=6, substeps=J4_SUBSTEPS)
    guess = Solution.load(Path(j4_target)).as_guess()
    guess.X[:, :] = guess.X * 1.02
    worse = solve(prob, guess, warm=False, print_every=0, options={"max_iter": 2})
    bad = tmp_path / "bad"
    bad.mkdir()
    worse.save(bad / "solution.npz")
    assert worse.cost > Solution.load(Path(j4_target)).cost
    msg = io.StringIO()
    out = identify.check_target(_j4_fitness(str(bad / "solution.npz"), tmp_path), [3.0], j4_target,
                                tmp_path / "check2", msg)
    assert not out["target_is_lowest"], out
    assert out["J_at_w_true_from_best_gait"] < out["J_target"] and out["e_of_that_gait"] > identify.TARGET_E_OTHER
    assert "not the lowest-J gait" in msg.getvalue()


def test_nearest_lower_levels_have_their_own_iteration_budget_and_no_retry(tmp_path, j4_target):
    """--starts nearest: a lower level from the upper level's warm start stops at its budget
    and is not solved again from the fixed start (a sample far from every evaluated point
    must not hold up its generation)."""
    import dataclasses

    fields = identify._start_fields("nearest", tmp_path / "unused.npz")
    assert fields["warm_max_iter"] == identify.NEAREST_MAX_ITER and fields["retry_from_start"] is False
    fitness = dataclasses.replace(_j4_fitness(j4_target, tmp_path), reference_start=None, warm_from_best=True,
                                  start=str(tmp_path / "missing_fixed_start.npz"), warm_max_iter=1,
                                  retry_from_start=False)
    ev = fitness(np.array([4.5]), j4_target)
    assert ev.iterations == 1 and not ev.success  # one iteration, no retry (the fixed start does not even exist)
    assert identify._lower_level_settings(fitness)["warm_max_iter"] == 1
    assert "warm_max_iter" not in identify._lower_level_settings(_j4_fitness(j4_target, tmp_path))
