"""The local least-squares search of the upper level (mjgait.bilevel.local)."""

from __future__ import annotations

import json
import math
import pickle

import numpy as np
import pytest

from mjgait.bilevel import Evaluation, ProcessExecutor
from mjgait.bilevel.local import local_search
from mjgait.errors import CheckpointError

W_STAR = np.array([0.3, 4.0, 60.0])
LOWER, UPPER = [0.01, 0.1, 1.0], [10.0, 100.0, 1000.0]


class Residuals:
    """A nonlinear least-squares 'lower level': r(ln w), zero at W_STAR, its payload the
    w it was solved at; counts calls and records which payload each started from."""

    def __init__(self, fail_near=None):
        self.calls, self.starts, self.fail_near = 0, [], fail_near

    def __call__(self, w: np.ndarray, warm_start) -> Evaluation:
        self.calls += 1
        self.starts.append(warm_start)
        x = np.log(w) - np.log(W_STAR)
        r = np.concatenate([x + 0.3 * x ** 2, [x[0] * x[1], 0.5 * np.sin(x[2]) + 0.2 * x[0] * x[2]]])
        if self.fail_near is not None and np.linalg.norm(np.log(w) - np.log(self.fail_near)) < 0.05:
            return Evaluation(e=math.nan, success=False, message="did not converge", payload=None)
        return Evaluation(e=float(r @ r), success=True, iterations=5, payload=w.tolist(), residuals=r)


def test_local_search_converges_in_few_evaluations_and_states_why(tmp_path):
    fit = Residuals()
    res = local_search(fit, LOWER, UPPER, tmp_path, w0=[1.0, 1.0, 10.0], warm_start="start", verbose=False)
    np.testing.assert_allclose(res.w, W_STAR, rtol=1e-3)
    assert res.converged and res.local["stop"].split(":")[0] in ("ftol", "xtol", "gtol", "ftol and xtol")
    assert fit.calls == res.evaluations < 60  # CMA-ES needs hundreds here
    saved = json.loads((tmp_path / "result.json").read_text())
    assert saved["converged"] is True and saved["stop"] == res.local["stop"] and saved["strategy"] == "local"
    for iv in res.local["intervals"]:  # each weight's interval holds it, the data (a perfect fit) fix it
        assert iv["lower"] <= iv["w"] <= iv["upper"] and iv["determined"]
    assert fit.starts[0] == "start"  # the first lower level from the given start, the rest from evaluated points
    assert all(isinstance(s, list) for s in fit.starts[1:])


def test_each_lower_level_starts_from_the_nearest_earlier_point(tmp_path):
    fit = Residuals()
    local_search(fit, LOWER, UPPER, tmp_path, w0=[1.0, 1.0, 10.0], verbose=False)
    seen = []
    for w_start, (w, _) in zip(fit.starts, _calls(tmp_path), strict=True):
        if seen:
            d = [np.linalg.norm(_z(w) - _z(np.array(s))) for s in seen]
            assert np.allclose(w_start, seen[int(np.argmin(d))])
        seen.append(w)


def _calls(folder):
    rows = [json.loads(line) for line in (folder / "evaluations.jsonl").read_text().splitlines()]
    return [(np.array(r["w"]), r["e"]) for r in rows]


def _z(w):
    lo, hi = np.log(LOWER), np.log(UPPER)
    return 10 * (np.log(w) - lo) / (hi - lo)


def test_a_failed_trial_is_refused_not_passed_on_as_nan(tmp_path):
    fit = Residuals(fail_near=W_STAR * 1.02)
    res = local_search(fit, LOWER, UPPER, tmp_path, w0=[1.0, 1.0, 10.0], verbose=False)
    assert res.failures >= 0 and math.isfinite(res.e)
    assert np.all(np.isfinite(res.w))


def test_an_interrupted_search_resumes_to_the_same_w_bit_for_bit(tmp_path):
    full = local_search(Residuals(), LOWER, UPPER, tmp_path / "full", w0=[1.0, 1.0, 10.0], verbose=False)

    class Stop(Exception):
        pass

    class Interrupted(Residuals):
        def __call__(self, w, warm_start):
            if self.calls == 7:
                raise Stop  # the process dies during its 8th lower level
            return super().__call__(w, warm_start)

    with pytest.raises(Stop):
        local_search(Interrupted(), LOWER, UPPER, tmp_path / "part", w0=[1.0, 1.0, 10.0], verbose=False,
                     executor=_Raising())
    with pytest.raises(CheckpointError, match="resume"):
        local_search(Residuals(), LOWER, UPPER, tmp_path / "part", w0=[1.0, 1.0, 10.0], verbose=False)
    recorded = len(pickle.loads((tmp_path / "part" / "checkpoint.pkl").read_bytes()).log)
    assert 0 < recorded <= 7  # the batches finished before the kill (the one running is lost)
    again = Residuals()
    res = local_search(again, LOWER, UPPER, tmp_path / "part", w0=[1.0, 1.0, 10.0], resume=True, verbose=False)
    assert res.w.tolist() == full.w.tolist() and res.e == full.e
    assert again.calls == full.evaluations - recorded  # the recorded ones are not solved again
    with pytest.raises(CheckpointError, match="other settings"):
        local_search(Residuals(), LOWER, UPPER, tmp_path / "part", w0=[2.0, 1.0, 10.0], resume=True, verbose=False)


class _Raising:
    """A serial executor that lets the evaluation's exception through (a killed process)."""

    def map(self, fn, tasks):
        out = []
        for evaluate, w, warm in tasks:
            out.append(evaluate(w, warm))
        return out


def test_process_pool_gives_the_serial_answer(tmp_path):
    serial = local_search(Residuals(), LOWER, UPPER, tmp_path / "s", w0=[1.0, 1.0, 10.0], verbose=False)
    with ProcessExecutor(2) as pool:
        par = local_search(Residuals(), LOWER, UPPER, tmp_path / "p", w0=[1.0, 1.0, 10.0], verbose=False,
                           executor=pool)
    assert par.w.tolist() == serial.w.tolist() and par.evaluations == serial.evaluations


def test_a_sloppy_fit_names_the_one_combination_the_data_determine():
    """r depends on ln w1 + ln w2 only (plus noise-sized residuals): neither weight is
    determined, their product is — one direction of two, along (1, 1)/sqrt(2)."""
    from mjgait.bilevel.local import directions, intervals

    rng = np.random.default_rng(0)
    m = 300
    jac = np.zeros((m, 2))
    jac[:20, :] = 1.0  # the first 20 residuals move with ln w1 + ln w2, equally
    r = 0.05 * rng.standard_normal(m)
    w = np.array([2.0, 3.0])
    single = intervals(jac, r, w, ["w1", "w2"])
    assert not any(iv["determined"] for iv in single)
    got = directions(jac, r, ["w1", "w2"])
    assert got["n"] == 2 and got["determined"] == 1
    best, flat = got["directions"]
    assert best["determined"] and best["ln_half_width"] < 0.1 and math.isinf(flat["ln_half_width"])
    assert best["components"] == {"w1": pytest.approx(0.707, abs=1e-3), "w2": pytest.approx(0.707, abs=1e-3)}
